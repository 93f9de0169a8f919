"""Tests of Algorithms IV + V (structured H2/H-infinity design) and its helpers."""

from __future__ import annotations

import json

import cvxpy as cp
import numpy as np
import pytest

from pssynth.errors import InfeasibleError, SynthesisInputError
from pssynth.synthesis._smalllmi import LMIBlock, min_eig, solve_barrier
from pssynth.synthesis.algorithms.algorithm4_5_structured import (
    StructuredResult, structured_h2hinf)
from pssynth.synthesis.results import SynthesisResult
from pssynth.synthesis.structure import (FixedStructure, lead_lag, lead_lag2,
                                         lead_lag_parameters, pid, static_gain)

from ._checks import close_loop, h2, linf
from ._randplants import random_interconnected


# ----------------------------------------------------------------------------- helpers

def _random_lmi(seed, s, m):
    """G0 + sum_i x_i sym(u_i v_i') + x_m I > 0 with random G0, u_i, v_i (s x s, m + 1
    unknowns), the cost x_m and a strictly feasible start. Returns (blk, c, x0, U, V, G0)."""
    rng = np.random.default_rng(seed)
    U, V = rng.standard_normal((s, m)), rng.standard_normal((s, m))
    G0 = np.eye(s) + 0.2 * (lambda M: M + M.T)(rng.standard_normal((s, s)))
    blk = LMIBlock(G0)
    for i in range(m):
        blk.add_rank2(i, U[:, i], V[:, i])
    blk.add_dense(m, np.eye(s))
    c = np.r_[np.zeros(m), 1.0]
    x0 = np.r_[np.zeros(m), 1 - min_eig(G0)]
    return blk, c, x0, U, V, G0


def test_barrier_matches_cvxpy_on_a_random_lmi():
    s, m = 12, 5
    blk, c, x0, U, V, G0 = _random_lmi(3, s, m)
    reg = np.r_[np.full(m, 0.02), 0.0]
    res = solve_barrier(c, [blk], x0, reg=reg)
    x = cp.Variable(m + 1)
    G = G0 + sum(x[i] * (np.outer(U[:, i], V[:, i]) + np.outer(V[:, i], U[:, i]))
                 for i in range(m)) + x[m] * np.eye(s)
    pr = cp.Problem(cp.Minimize(x[m] + 0.01 * cp.sum_squares(x[:m])), [G >> 0])
    pr.solve(solver="CLARABEL")
    assert res.status == "optimal"
    assert abs(res.objective - pr.value) < 1e-5 * max(1, abs(pr.value))
    assert min_eig(blk.value(res.x)) > -1e-9


@pytest.mark.parametrize("T1,T2", [(0.6, 0.29), (0.1, 0.5)])
def test_lead_lag_realises_the_transfer_function(T1, T2):
    K = 2.3
    K1, K2 = K * T1 / T2, K * (1 - T1 / T2)           # eq. (5.54)
    ctrl = lead_lag(T2).controller([[K1, K2]])
    for w in (0.0, 0.7, 5.0, 40.0):
        s = 1j * w
        got = (ctrl.C @ np.linalg.solve(s * np.eye(1) - ctrl.A, ctrl.B) + ctrl.D)[0, 0]
        assert abs(got - K * (1 + s * T1) / (1 + s * T2)) < 1e-12 * (1 + abs(got))
    rec = lead_lag_parameters(K1, K2, T2)
    assert rec["K"] == pytest.approx(K) and rec["T1_s"] == pytest.approx(T1)


def test_two_stage_and_pid_structures():
    c = lead_lag2(0.3, 0.05).controller([[1.0, -2.0, 0.5]])
    s = 2j
    x1 = 1 / (1 + 0.3 * s)
    want = 1.0 - 2.0 * x1 + 0.5 * x1 / (1 + 0.05 * s)
    got = (c.C @ np.linalg.solve(s * np.eye(2) - c.A, c.B) + c.D)[0, 0]
    assert abs(got - want) < 1e-12
    c = pid(0.02).controller([[1.0, 0.5, 0.1]])
    got = (c.C @ np.linalg.solve(s * np.eye(2) - c.A, c.B) + c.D)[0, 0]
    assert abs(got - (1.0 + 0.5 / s + 0.1 * s / (1 + 0.02 * s))) < 1e-12


# ----------------------------------------------------------------------------- design

def _check_design(g, r, structure):
    """Independent truths about a successful structured design."""
    assert isinstance(r, StructuredResult) and r.success
    full = r.controller.to_full()
    # mask respected exactly: every local controller is (A_f, B_f, K~ C_f, K~ D_f)
    for loc, Ki, st_i in zip(r.controller.local, r.gains, structure.local):
        assert np.all(Ki[~st_i.mask] == st_i.fixed_values[~st_i.mask])
        np.testing.assert_array_equal(loc.A, st_i.A_f)
        np.testing.assert_allclose(loc.C, Ki @ st_i.C_f, rtol=0, atol=0)
    A, B, C, D = close_loop(g, (full.A, full.B, full.C, full.D))
    assert np.max(np.linalg.eigvals(A).real) < 0
    hi = r.settings["hinf_channels"]
    nrm = linf(A, B[:, hi], C, D[:, hi])
    assert nrm <= r.gamma * (1 + 1e-6)
    assert nrm == pytest.approx(r.hinf_norm, rel=1e-5)
    if r.settings["h2_channels"]:
        h2c = r.settings["h2_channels"]
        assert np.max(np.abs(D[:, h2c])) < 1e-12
        assert h2(A, B[:, h2c], C) == pytest.approx(r.h2_norm, rel=1e-5)
        assert r.h2_norm <= r.h2_bound * (1 + 1e-6)


@pytest.mark.parametrize("seed, N, n_i, stable, route", [
    (3, 2, 2, True, "algorithm V"),
    (17, 2, 3, False, "refinement + norm descent"),
    (101, 3, 2, True, "refinement + norm descent"),
    # the Lyapunov-shift steps fail here; the multi-start abscissa descent stabilises it
    (777, 3, 3, False, "refinement + norm descent"),
])
def test_structured_random_plants(seed, N, n_i, stable, route):
    """Each instance's known outcome: a certified design by the named route, or (the
    last) a failure that says why and certifies nothing."""
    g, n0 = random_interconnected(seed, N=N, n_i=n_i, stable=stable)
    structure = FixedStructure.uniform(lead_lag(0.3), N)
    r = structured_h2hinf(g, structure, n_w0=n0, raise_on_failure=False, max_iter=15)
    assert r.route == route, r.message
    if route == "none":
        assert not r.success and not r.certificate.certified
        assert "stabilisation failed" in r.message
    else:
        assert r.success, r.message
        _check_design(g, r, structure)


def test_refinement_route_for_large_plants_and_static_gains():
    g, n0 = random_interconnected(7, N=2, n_i=3, stable=True)
    structure = FixedStructure.uniform(static_gain(1, 1), 2)
    r = structured_h2hinf(g, structure, n_w0=n0, alg4_max_states=0)
    _check_design(g, r, structure)
    assert r.route in ("refinement", "refinement + norm descent")
    assert any(e.get("phase") == "gamma descent" or e.get("phase") == "h2"
               for e in r.iterations)


def test_bounds_are_respected():
    g, n0 = random_interconnected(11, N=2, n_i=2, stable=True)
    s = lead_lag(0.3, K1_bounds=(-0.2, 0.2), K2_bounds=(-0.3, 0.3))
    r = structured_h2hinf(g, s, n_w0=n0)
    assert r.success
    for Ki in r.gains:
        assert abs(Ki[0, 0]) <= 0.2 and abs(Ki[0, 1]) <= 0.3
    # the bounds bind: the unbounded design would take larger gains
    assert max(abs(Ki[0, 0]) for Ki in r.gains) >= 0.99 * 0.2
    assert max(abs(Ki[0, 1]) for Ki in r.gains) >= 0.99 * 0.3


def test_unreachable_gamma_raises_with_binding_family():
    g, n0 = random_interconnected(2, N=2, n_i=3, stable=True)
    with pytest.raises(InfeasibleError) as exc:
        structured_h2hinf(g, lead_lag(0.3), n_w0=n0, gamma=1e-3)
    assert exc.value.binding in ("gamma", "gamma / alpha (elimination LMIs)")


def test_input_errors():
    g, n0 = random_interconnected(1, N=2, n_i=2)
    with pytest.raises(SynthesisInputError):
        structured_h2hinf(g, [lead_lag(0.3)], n_w0=n0)          # one structure for 2
    with pytest.raises(SynthesisInputError):
        structured_h2hinf(g, lead_lag(0.3), n_w0=99)
    with pytest.raises(SynthesisInputError):
        structured_h2hinf(g.with_matrices(D22=np.ones((2, 2))), lead_lag(0.3))
    with pytest.raises(SynthesisInputError):
        g.with_matrices(A=np.full((4, 4), np.nan))
    with pytest.raises(SynthesisInputError):
        lead_lag(-1.0)


def test_result_json_round_trip(tmp_path):
    g, n0 = random_interconnected(0, N=2, n_i=2)
    r = structured_h2hinf(g, lead_lag(0.3), n_w0=n0)
    r.save(tmp_path / "d.json")
    back = SynthesisResult.load(tmp_path / "d.json")
    assert isinstance(back, StructuredResult)
    assert back.route == r.route and back.hinf_norm == r.hinf_norm
    json.loads(r.to_json())


@pytest.mark.slow
def test_structured_success_statistics():
    """>= 30 random instances: success rate and routes (figures printed)."""
    stats = {"algorithm V": 0, "refinement": 0, "refinement + norm descent": 0, "none": 0}
    ratios = []
    for seed in range(36):
        N, n_i = 2 + seed % 2, 2 + seed % 3
        g, n0 = random_interconnected(1000 + seed, N=N, n_i=n_i, stable=seed % 3 != 0)
        structure = FixedStructure.uniform(lead_lag(0.3), N)
        r = structured_h2hinf(g, structure, n_w0=n0, raise_on_failure=False)
        stats[r.route if r.success else "none"] += 1
        if r.success:
            _check_design(g, r, structure)
            ratios.append(r.hinf_norm / r.gamma)
    print("\nstructured routes:", stats, "mean ||T||/gamma:", np.mean(ratios))
    assert stats["none"] <= 0.2 * 36


def _independent_norm(g, r):
    full = r.controller.to_full()
    A, B, C, D = close_loop(g, (full.A, full.B, full.C, full.D))
    hic = r.settings["hinf_channels"]
    return np.max(np.linalg.eigvals(A).real), linf(A, B[:, hic], C, D[:, hic])


def test_open_loop_unstable_plant_the_lyapunov_steps_cannot_stabilise():
    """Seed 3 is open-loop unstable (abscissa +0.125); the Lyapunov-shift K-steps stall
    at +0.08 there, although a static decentralized gain with abscissa -0.106 exists
    (found by Nelder-Mead). The multi-start abscissa descent must stabilise it, and the
    design must then certify, checked by eigenvalues and an independent norm."""
    g, _ = random_interconnected(3, N=2, n_i=3, stable=True)
    assert np.max(np.linalg.eigvals(g.A).real) > 0.1
    for structure in (static_gain(), lead_lag(0.3)):
        r = structured_h2hinf(g, structure)
        assert r.success and r.certified
        sa, nrm = _independent_norm(g, r)
        assert sa < 0 and nrm < r.gamma
        assert nrm == pytest.approx(r.hinf_norm, rel=1e-5)


def test_local_optimum_ends_where_the_supremum_moves_to_infinity():
    """Seed 0 with a lead-lag: the nonsmooth descent reaches a point whose only peak is
    at infinity (no finite-frequency peak left) - it used to crash with a zero-size
    max(); the design now ends there, certified."""
    g, _ = random_interconnected(0, N=2, n_i=3, stable=True)
    r = structured_h2hinf(g, lead_lag(0.3))
    assert r.success
    sa, nrm = _independent_norm(g, r)
    assert sa < 0 and nrm < r.gamma


def test_unstabilisable_plant_is_an_honest_failure():
    """An unstable mode no actuator reaches: every stabilisation route fails, and the
    result says so and certifies nothing."""
    from pssynth.synthesis.plant import GeneralizedPlant

    g = GeneralizedPlant(A=[[1.0, 0.0], [0.0, -1.0]], B1=np.eye(2),
                         B2=[[0.0, 0.0], [0.0, 1.0]], C1=np.eye(2), C2=np.eye(2),
                         D12=np.zeros((2, 2)), D21=0.1 * np.eye(2),
                         partition=((1, 1, 1), (1, 1, 1)))
    r = structured_h2hinf(g, static_gain(), raise_on_failure=False)
    assert r.route == "none" and not r.success and not r.certificate.certified
    assert "stabilisation failed" in r.message
    with pytest.raises(InfeasibleError, match="could not stabilise"):
        structured_h2hinf(g, static_gain())


def test_barrier_keeps_bounds_and_equalities_and_stops_at_a_target():
    s, m = 10, 4
    blk, c, x0, _, _, _ = _random_lmi(4, s, m)
    lo, hi = np.r_[np.full(m, -0.5), -np.inf], np.r_[np.full(m, 0.5), np.inf]
    A_eq = np.r_[1.0, -1.0, np.zeros(m - 1)][None, :]
    res = solve_barrier(c, [blk], x0, lower=lo, upper=hi, reg=np.r_[np.full(m, 0.02), 0.0],
                        A_eq=A_eq)
    assert res.status == "optimal" and abs(res.x[0] - res.x[1]) < 1e-12
    assert np.all(res.x[:m] > -0.5) and np.all(res.x[:m] < 0.5)
    assert min_eig(blk.value(res.x)) > -1e-9
    early = solve_barrier(c, [blk], x0, stop_when=lambda x: x[m] < x0[m] - 0.1)
    assert early.status == "target" and early.stopped_early
    assert early.x[m] < x0[m] - 0.1
    bad = solve_barrier(c, [blk], np.r_[np.zeros(m), -10.0])
    assert bad.status == "infeasible_start"


def test_certificate_lists_algorithm_iv_named_lmis():
    """Algorithm IV's LMIs are named LMIs, re-evaluated at its returned (P*, Q*, Y*) in
    the certificate (issue 22): the strict ones hold with half the margin (the
    certificate's acceptance of an SDP-solved LMI), the coupling to the solver's
    tolerance."""
    g, n0 = random_interconnected(3, N=2, n_i=2, stable=True)
    r = structured_h2hinf(g, FixedStructure.uniform(lead_lag(0.3), 2), n_w0=n0,
                          max_iter=15)
    assert r.route == "algorithm V"
    eigs, margin = r.certificate.lmi_min_eigs, r.certificate.margin
    pre = "Algorithm IV at (P*, Q*, Y*): "
    for name in ["Lyapunov P > 0 (5.67)", "Q > 0 (5.67)", "eliminated LMI in P (5.65)",
                 "eliminated LMI in Q (5.64)", "H2 bound in P, Y (5.74)",
                 "H2 bound in Q, Y (5.74)"]:
        assert pre + name in eigs and eigs[pre + name] >= 0.5 * margin, (name, eigs)
    for name in ["coupling [[P, I], [I, Q]] >= 0 (5.67)",
                 "P < lyap_bound I (numerical bound)",
                 "Q < lyap_bound I (numerical bound)"]:
        assert pre + name in eigs and eigs[pre + name] >= -1e-7, (name, eigs)
