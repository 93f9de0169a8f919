"""Tests of Algorithm VI (homotopy from a centralized to a decentralized controller)."""

from __future__ import annotations

import numpy as np
import pytest

from pssynth.errors import ConvergenceError, InfeasibleError, SynthesisInputError
from pssynth.synthesis.algorithms.algorithm6_homotopy import (
    HomotopyResult, hinf_optimum, homotopy_hinf)
from pssynth.synthesis.plant import GeneralizedPlant

from ._checks import close_loop, linf
from ._randplants import random_interconnected


def _two_by_two():
    return GeneralizedPlant(
        A=[[-1.0, 0.5], [0.2, -2.0]], B1=np.hstack([np.eye(2), np.zeros((2, 2))]),
        B2=np.eye(2), C1=np.vstack([np.eye(2), np.zeros((2, 2))]), C2=np.eye(2),
        D12=np.vstack([np.zeros((2, 2)), 0.5 * np.eye(2)]),
        D21=np.hstack([np.zeros((2, 2)), 0.1 * np.eye(2)]),
        partition=((1, 1, 1), (1, 1, 1)))


def _check(g, r, orders):
    """Independent truths about a finished homotopy."""
    assert isinstance(r, HomotopyResult)
    assert r.lambda_reached == 1.0 and r.success
    ctrl = r.controller
    assert tuple(k.order for k in ctrl.local) == tuple(orders)
    full = ctrl.to_full()
    # block diagonal: u_i reads only y_i, controller states of block i only
    off = 0
    for i, k in enumerate(ctrl.local):
        assert k.n_inputs == g.partition[i][2] and k.n_outputs == g.partition[i][1]
    A, B, C, D = close_loop(g, (full.A, full.B, full.C, full.D))
    assert np.max(np.linalg.eigvals(A).real) < 0
    nrm = linf(A, B, C, D)
    assert nrm < r.gamma
    assert nrm == pytest.approx(r.hinf_norm, rel=1e-5)
    # the centralized optimum is a lower bound of every decentralized norm
    assert nrm >= r.gamma_star * (1 - 2e-3)
    # the certified level is a real one: above the norm, never above gamma_max (a
    # polish that returned its penalty value as the norm once certified gamma = 1000)
    assert r.hinf_norm < r.gamma <= r.settings["gamma_max"] * (1 + 1e-9)
    assert all(np.isfinite(it["hinf"]) and it["hinf"] < 10 * r.settings["gamma_max"]
               for it in r.iterations if it.get("accepted"))


def test_small_example_reaches_lambda_one_with_mixed_orders():
    g = _two_by_two()
    r = homotopy_hinf(g, [1, 0])
    _check(g, r, (1, 0))
    assert r.ratio == pytest.approx(r.hinf_norm / r.gamma_star)
    assert r.iterations[0]["lambda"] == 0.0 and r.iterations[-1]["lambda"] == 1.0


def test_static_decentralized_controller():
    g = _two_by_two()
    r = homotopy_hinf(g, 0)
    _check(g, r, (0, 0))


@pytest.mark.parametrize("seed", [0, 2])
def test_random_interconnected_plants(seed):
    g, _ = random_interconnected(seed, N=2, n_i=3, stable=True)
    r = homotopy_hinf(g, [1, 1])
    # both instances reach lambda = 1 (raise_on_failure: a failure raises)
    assert r.success and r.lambda_reached == 1.0, r.stop_reason
    _check(g, r, (1, 1))


def test_lower_bound_never_violated_on_random_plants():
    for seed in range(4):
        g, _ = random_interconnected(50 + seed, N=2, n_i=2, stable=True)
        r = homotopy_hinf(g, [1, 1], gamma_factor=3.0, raise_on_failure=False)
        assert r.success, (seed, r.stop_reason)          # all four reach lambda = 1
        A, B, C, D = close_loop(g, tuple(getattr(r.controller.to_full(), k)
                                         for k in "ABCD"))
        assert linf(A, B, C, D) >= r.gamma_star * (1 - 2e-3)


def _verified_norm(g, K):
    """Closed-loop ||T_zw||_inf of a controller (A, B, C, D), computed independently."""
    return linf(*close_loop(g, K))


def test_gamma_star_routes_agree_and_lie_below_every_verified_controller():
    """gamma* three ways (SB10AD bisection, SB10FD bisection, LMI (4.16) phase 1) agree;
    each is a lower estimate of what any verified controller achieves (the Riccati and
    LMI controllers at a back-off, python-control's included), and 2 % below it the
    Riccati and LMI conditions fail (a lower bound)."""
    import control

    from pssynth.synthesis.riccati import _exists as _sb10_exists
    from pssynth.synthesis.hinf import (hinf_optimum_riccati,
                                        hinf_output_feedback, hinfsyn_riccati)
    g = _two_by_two()
    routes = {"homotopy.hinf_optimum (SB10AD)": hinf_optimum(g, rtol=1e-4),
              "hinf_optimum_riccati (SB10FD)": hinf_optimum_riccati(g, rtol=1e-5)}
    lmi = hinf_output_feedback(g)
    routes["LMI (4.16) phase 1"] = lmi.bounds["gamma_min_lmi"]
    ref = routes["hinf_optimum_riccati (SB10FD)"]
    for name, gs in routes.items():
        assert gs == pytest.approx(ref, rel=3e-3), name
    ric = hinfsyn_riccati(g, gamma=1.01 * ref)
    pc = control.hinfsyn(g.to_statespace(), g.ny, g.nu)[0]
    achieved = [_verified_norm(g, tuple(getattr(r.controller, k) for k in "ABCD"))
                for r in (ric, lmi)]
    achieved.append(_verified_norm(g, (pc.A, pc.B, pc.C, pc.D)))
    for gs in routes.values():
        assert all(gs <= a * (1 + 1e-4) for a in achieved), (gs, achieved)
    # the lower bound: neither the Riccati nor the LMI conditions hold 2 % below
    assert not _sb10_exists(g, 0.98 * ref)
    with pytest.raises(InfeasibleError):
        hinf_output_feedback(g, gamma=0.98 * ref)


@pytest.mark.xfail(strict=False, reason="python-control 0.10.2 / Slycot 0.7.1 hinfsyn "
                   "reports gamma = 0.156 on this plant, whose optimum is 0.456 and "
                   "whose hinfsyn controller achieves 1.075; an XPASS here means the "
                   "library was fixed")
def test_python_control_hinfsyn_reports_what_its_controller_achieves():
    import control

    from pssynth.synthesis.hinf import hinf_optimum_riccati
    g = _two_by_two()
    K, _, reported, _ = control.hinfsyn(g.to_statespace(), g.ny, g.nu)
    achieved = _verified_norm(g, (K.A, K.B, K.C, K.D))
    gs = hinf_optimum_riccati(g)
    # the truth whatever the library says: no controller beats the optimum
    assert achieved >= gs * (1 - 1e-4)
    # the library's claim: its reported gamma bounds its own closed loop, above gamma*
    assert reported >= gs * (1 - 1e-3), f"reported {reported:.4g} < gamma* {gs:.4g}"
    assert achieved <= reported * (1 + 1e-4), f"achieved {achieved:.4g} > {reported:.4g}"


def test_riccati_wrapper_replaces_a_wrong_library_gamma(caplog):
    """hinfsyn_riccati(method='hinfsyn') never returns a gamma below what its controller
    achieves, and logs the replacement when the library's figure is wrong."""
    from pssynth.synthesis.hinf import hinfsyn_riccati
    g = _two_by_two()
    with caplog.at_level("WARNING", logger="pssynth.synthesis.hinf"):
        r = hinfsyn_riccati(g, method="hinfsyn")
    achieved = _verified_norm(g, tuple(getattr(r.controller, k) for k in "ABCD"))
    assert r.certified
    assert r.gamma >= achieved * (1 - 1e-6)
    assert r.bounds["gamma_achieved"] == pytest.approx(achieved, rel=1e-5)
    rep = r.bounds["gamma_reported_control_hinfsyn"]
    if rep < achieved * (1 - 1e-4):
        assert any("hinfsyn reported gamma" in m for m in caplog.messages)


def test_failure_reports_lambda_and_raises():
    g, _ = random_interconnected(5, N=2, n_i=3, stable=False)
    r = homotopy_hinf(g, [1, 1], raise_on_failure=False, min_step=0.02, max_steps=30)
    # an unstable plant on which the path stalls half-way (lambda = 0.5)
    assert not r.success and not r.certificate.certified
    assert 0.0 <= r.lambda_reached < 1.0
    with pytest.raises((ConvergenceError, InfeasibleError)) as ei:
        homotopy_hinf(g, [1, 1], min_step=0.02, max_steps=30)
    if isinstance(ei.value, ConvergenceError):
        assert ei.value.partial.lambda_reached == pytest.approx(r.lambda_reached)


def test_input_errors():
    g = _two_by_two()
    with pytest.raises(SynthesisInputError):
        homotopy_hinf(g, [1, 1, 1])
    with pytest.raises(SynthesisInputError):
        homotopy_hinf(g, [2, 1])            # sum > n
    with pytest.raises(SynthesisInputError):
        homotopy_hinf(g.with_matrices(D22=np.eye(2)), [1, 0])
    with pytest.raises(InfeasibleError):
        homotopy_hinf(g, [1, 0], gamma=1e-3)


def test_reduced_start_keeps_the_norm_within_its_tolerance():
    from pssynth.synthesis.algorithms.algorithm6_homotopy import (
        _reduced_start, centralized_hinf)
    g, _ = random_interconnected(1, N=2, n_i=3, stable=True)
    gs = hinf_optimum(g)
    KF, nrm = centralized_hinf(g, 1.2 * gs)
    assert KF is not None and nrm < 1.2 * gs
    Kr, hr = _reduced_start(g, KF, 2, nrm, 1.5 * gs)
    assert 2 <= Kr.order <= KF.order
    A, B, C, D = close_loop(g, (Kr.A, Kr.B, Kr.C, Kr.D))
    assert np.max(np.linalg.eigvals(A).real) < 0
    # independent norm of the reduced start: within 5 % of K_F's and below the bound
    h = linf(A, B, C, D)
    assert h == pytest.approx(hr, rel=1e-5)
    assert h <= 1.05 * nrm * (1 + 1e-9) and h < 1.5 * gs


def test_floating_gamma_is_reported_and_certified():
    g, _ = random_interconnected(1, N=2, n_i=3, stable=True)
    r = homotopy_hinf(g, [1, 1], gamma_factor=1.25, polish_iters=20, raise_on_failure=False)
    target, gmax = 1.25 * r.gamma_star, r.settings["gamma_max"]
    levels = [e["gamma"] for e in r.iterations]
    assert levels[0] == pytest.approx(target)
    assert all(b >= a for a, b in zip(levels, levels[1:]))        # the level only rises
    assert target <= r.gamma_path <= gmax * (1 + 1e-12)
    assert r.gamma_path == pytest.approx(max(levels))
    assert r.certificate.details["gamma_path"] == r.gamma_path
    assert r.success, r.stop_reason                    # this instance reaches lambda = 1
    _check(g, r, (1, 1))
    assert r.gamma <= gmax


def test_robust_p_step_certifies_the_segment_independently():
    from pssynth.synthesis._closedloop import brl_matrix
    from pssynth.synthesis._smalllmi import min_eig
    from pssynth.synthesis.algorithms.algorithm6_homotopy import (
        _augmented, _balanced, _decentralized_pattern, _factor, _pack, _robust_P,
        centralized_hinf)
    g = _two_by_two()
    gs = hinf_optimum(g)
    KF, h = centralized_hinf(g, 1.2 * gs)
    KF = _balanced(KF)
    n = KF.order
    loop = _augmented(g, n)
    KFm = _pack(KF, n, g.nu, g.ny)
    entries, K_fix = _decentralized_pattern(g, [1, 0], n, 1.0)
    KD = K_fix.copy()
    for (r_, c_) in entries:
        KD[r_, c_] = KFm[r_, c_]
    d = KD - KFm
    gam = 1.5 * gs
    LR = _factor(d)
    from pssynth.synthesis.norms import hinf_norm
    tzq = hinf_norm((loop.closed(KFm)[0], loop.Bu @ LR[0], loop.closed(KFm)[2],
                     loop.Dzu @ LR[0]))
    rho = 2.0 * tzq ** 2 / (gam * (1.0 - (h / gam) ** 2))
    delta, P = 0.2, None
    while P is None and delta > 1e-6:
        P = _robust_P(loop, KFm, d, gam, rho, delta, LR)
        delta = delta if P is not None else 0.5 * delta
    assert P is not None and min_eig(P) > 0
    for s in (-delta, -0.5 * delta, 0.5 * delta, delta):
        A, B, C, D = loop.closed(KFm + s * d)
        assert min_eig(-brl_matrix(A, B, C, D, P, gam, gam)) > 0
        assert linf(A, B, C, D) < gam                  # independent of the LMI


def test_failure_reports_the_lambda_reached():
    g, _ = random_interconnected(1, N=2, n_i=3, stable=True)
    gs = hinf_optimum(g)
    kw = dict(gamma=1.25 * gs, central_gamma=1.2 * gs, max_steps=12, polish_iters=0)
    r = homotopy_hinf(g, [1, 1], raise_on_failure=False, **kw)
    assert not r.success and not r.certificate.certified
    assert 0.0 < r.lambda_reached < 1.0
    assert r.gamma_path == pytest.approx(r.gamma)                 # explicit: no floating
    assert any(f"lambda = {r.lambda_reached:.4g}" in x for x in r.certificate.reasons)
    accepted = [e["lambda"] for e in r.iterations if e.get("accepted")]
    assert max(accepted) == pytest.approx(r.lambda_reached)
    with pytest.raises(ConvergenceError) as ei:
        homotopy_hinf(g, [1, 1], **kw)
    assert ei.value.partial.lambda_reached == pytest.approx(r.lambda_reached)


def test_lmi_route_is_still_available():
    g = _two_by_two()
    r = homotopy_hinf(g, [1, 0], k_step="lmi", p_step="plain")
    _check(g, r, (1, 0))
    assert {e.get("route") for e in r.iterations[1:] if e.get("accepted")} <= {"lmi",
                                                                               "polish"}
    with pytest.raises(SynthesisInputError):
        homotopy_hinf(g, [1, 0], k_step="newton")


@pytest.mark.slow
def test_homotopy_statistics():
    """>= 30 random instances: success rate and gamma/gamma* (figures printed)."""
    out = []
    for seed in range(32):
        N, n_i = 2 + seed % 2, 2 + seed % 2
        g, _ = random_interconnected(2000 + seed, N=N, n_i=n_i, stable=seed % 4 != 0)
        r = homotopy_hinf(g, [1] * N, raise_on_failure=False)
        if r.success:
            _check(g, r, (1,) * N)
        out.append((r.success, r.lambda_reached, r.ratio))
    ok = [o for o in out if o[0]]
    print(f"\nhomotopy: {len(ok)}/{len(out)} reached lambda = 1; gamma/gamma* median "
          f"{np.median([o[2] for o in ok]) if ok else float('nan'):.3f}; lambda reached "
          f"median {np.median([o[1] for o in out]):.3f}")
    assert len(out) >= 30


def test_damping_penalty_gradient_matches_finite_differences():
    """The eigenvalue-sensitivity gradient of the sector penalty against central
    differences, on a random stable loop with lightly damped modes."""
    from pssynth.synthesis._closedloop import StaticLoop
    from pssynth.synthesis.algorithms.algorithm6_homotopy import (
        _damping_penalty, _sector_damping)

    rng = np.random.default_rng(3)
    n, nu, ny = 6, 2, 2
    A = rng.normal(size=(n, n))
    A = A - (np.max(np.linalg.eigvals(A).real) + 0.05) * np.eye(n)   # lightly damped
    loop = StaticLoop(A=A, Bw=np.zeros((n, 1)), Bu=rng.normal(size=(n, nu)),
                      Cz=np.zeros((1, n)), Dzw=np.zeros((1, 1)), Dzu=np.zeros((1, nu)),
                      Cy=rng.normal(size=(ny, n)), Dyw=np.zeros((ny, 1)))
    entries = [(r, c) for r in range(nu) for c in range(ny)]
    K = 0.05 * rng.normal(size=(nu, ny))
    zmin = 0.5
    assert _sector_damping(loop.closed(K)[0]) < zmin          # the penalty is active
    p, g = _damping_penalty(loop, K, entries, zmin, 0.0)
    assert p > 0
    h = 1e-6
    for j, (r, c) in enumerate(entries):
        Kp, Km = K.copy(), K.copy()
        Kp[r, c] += h
        Km[r, c] -= h
        fd = (_damping_penalty(loop, Kp, entries, zmin, 0.0)[0]
              - _damping_penalty(loop, Km, entries, zmin, 0.0)[0]) / (2 * h)
        assert g[j] == pytest.approx(fd, rel=1e-4, abs=1e-8)


def test_damping_region_raises_the_least_damping_and_keeps_the_certificate():
    """Random plant whose norm-optimal controller leaves a mode at zeta 0.48: with the
    region zeta >= 0.7 the least damping rises, the design stays certified (independent
    norm below gamma) and the reported damping equals the independent eigenvalues'."""
    g, *_ = random_interconnected(2)
    r = homotopy_hinf(g, 1, zeta_min=0.7)
    _check(g, r, (1, 1))
    reg = r.settings["damping_region"]
    A, *_ = close_loop(g, tuple(getattr(r.controller.to_full(), k) for k in "ABCD"))
    mu = np.linalg.eigvals(A)
    mu = mu[mu.imag > 1e-9]
    z = 1.0 if mu.size == 0 else float(np.min(-mu.real / np.abs(mu)))
    assert z == pytest.approx(reg["least_zeta"], abs=1e-6)
    assert reg["least_zeta_before"] < 0.7
    assert reg["least_zeta"] > reg["least_zeta_before"] + 0.05


def test_missing_slycot_is_named_not_reported_as_infeasible(monkeypatch):
    """Without Slycot the centralized start cannot be computed: the error says so
    (it used to come out as 'SB10AD found no stabilising controller')."""
    import sys

    from pssynth.errors import PssynthError
    from pssynth.synthesis.algorithms.algorithm6_homotopy import centralized_hinf

    monkeypatch.setitem(sys.modules, "slycot", None)       # import slycot -> ImportError
    with pytest.raises(PssynthError, match="pip install slycot") as ei:
        centralized_hinf(_two_by_two(), 10.0)
    assert not isinstance(ei.value, InfeasibleError)


def test_options_object_and_keywords_are_one_thing():
    """HomotopyOptions and the keyword overrides give the same design; an unknown option
    name is refused with the valid names listed (no silent typo)."""
    from pssynth.synthesis.algorithms.algorithm6_homotopy import HomotopyOptions

    g = _two_by_two()
    a = homotopy_hinf(g, [1, 0], gamma_factor=2.0, polish_iters=0)
    b = homotopy_hinf(g, [1, 0], HomotopyOptions(gamma_factor=2.0, polish_iters=0))
    assert a.hinf_norm == pytest.approx(b.hinf_norm, rel=1e-12)
    assert a.gamma == pytest.approx(b.gamma, rel=1e-12)
    assert a.settings["gamma_factor"] == 2.0 and a.settings["polish_iters"] == 0
    from pssynth.errors import OptionError
    with pytest.raises(OptionError, match="unknown option.*gama_factor.*gamma_factor"):
        homotopy_hinf(g, [1, 0], gama_factor=2.0)
    with pytest.raises(OptionError, match="options: expected a HomotopyOptions"):
        homotopy_hinf(g, [1, 0], {"gamma_factor": 2.0})
