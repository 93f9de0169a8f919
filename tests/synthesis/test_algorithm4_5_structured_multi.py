"""The multi-model form of Algorithms IV-V
(pssynth.synthesis.algorithms.algorithm4_5_structured_multi): one structured controller for
several plants, per-scenario certificates checked by independent closed-loop norms and
eigenvalues."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pssynth.errors import InfeasibleError, SynthesisInputError
from pssynth.synthesis.algorithms.algorithm4_5_structured import (
    _Gains, _Problem, augment_with_structure, _validate)
from pssynth.synthesis.algorithms.algorithm4_5_structured_multi import (
    _damping_and_grad, _norm_and_grad, structured_h2hinf_multi)
from pssynth.synthesis.damping_band import least_band_damping
from pssynth.synthesis.plant import GeneralizedPlant
from pssynth.synthesis.structure import lead_lag

from ._checks import close_loop, linf
from ._randplants import random_interconnected


def _perturbed(g, seed, size=0.15):
    """The same plant at another 'operating point': A moved by a random matrix."""
    rng = np.random.default_rng(seed)
    return dataclasses.replace(g, A=g.A + size * rng.standard_normal(g.A.shape))


def _loops(g, r):
    full = r.controller.to_full()
    return close_loop(g, (full.A, full.B, full.C, full.D))


def test_every_scenario_is_certified_by_its_own_independent_norm():
    g, n0 = random_interconnected(7, N=2, n_i=3, stable=True)
    plants = [g, _perturbed(g, 1), _perturbed(g, 2)]
    r = structured_h2hinf_multi(plants, lead_lag(0.3), n_w0=n0)
    assert r.certified and len(r.per_scenario) == 3
    hic = np.arange(n0, g.nw)
    worst = 0.0
    for gs, per in zip(plants, r.per_scenario):
        A, B, C, D = _loops(gs, r)
        nrm = linf(A, B[:, hic], C, D[:, hic])
        assert nrm == pytest.approx(per["hinf_norm"], rel=1e-5)
        assert nrm < r.gamma
        worst = max(worst, nrm)
    assert r.hinf_norm == pytest.approx(worst, rel=1e-5)


def test_identical_scenarios_equal_one_scenario():
    g, n0 = random_interconnected(11, N=2, n_i=2, stable=True)
    one = structured_h2hinf_multi([g], lead_lag(0.3), n_w0=n0)
    two = structured_h2hinf_multi([g, g], lead_lag(0.3), n_w0=n0)
    # the same problem; the doubled LMI blocks and constraints change the barrier's
    # central path and SLSQP's active set, not the optimum (to the descent's tolerance)
    assert one.certified and two.certified
    assert two.hinf_norm == pytest.approx(one.hinf_norm, rel=1e-3)
    assert two.per_scenario[0]["hinf_norm"] == pytest.approx(
        two.per_scenario[1]["hinf_norm"], rel=1e-12)


def test_damping_region_holds_by_eigenvalues():
    g, n0 = random_interconnected(3, N=2, n_i=3, stable=True, damping=0.05)
    plants = [g, _perturbed(g, 4, 0.1)]
    r = structured_h2hinf_multi(plants, lead_lag(0.3), n_w0=n0, zeta_min=0.2,
                                raise_on_failure=False)
    for gs in plants:
        A = _loops(gs, r)[0]
        lam = np.linalg.eigvals(A)
        osc = lam[lam.imag > 1e-9]
        zeta = float(np.min(-osc.real / np.abs(osc))) if osc.size else 1.0
        if r.certified:
            assert zeta >= 0.2 - 1e-9
    if r.certified:
        assert r.worst_damping >= 0.2 - 1e-9
    else:
        assert any("damping region" in s or "scenario" in s
                   for s in r.certificate.reasons)


def test_certificate_fails_on_a_scenario_no_controller_stabilizes():
    g, n0 = random_interconnected(7, N=2, n_i=3, stable=True)
    # an unstable state that neither input reaches nor output sees
    n = g.n
    Z = np.zeros
    last = g.partition[-1]
    bad = GeneralizedPlant(
        A=np.block([[g.A, Z((n, 1))], [Z((1, n)), np.array([[0.4]])]]),
        B1=np.vstack([g.B1, Z((1, g.nw))]), B2=np.vstack([g.B2, Z((1, g.nu))]),
        C1=np.hstack([g.C1, Z((g.nz, 1))]), C2=np.hstack([g.C2, Z((g.ny, 1))]),
        D11=g.D11, D12=g.D12, D21=g.D21,
        partition=(*g.partition[:-1], (last[0] + 1, *last[1:])))
    r = structured_h2hinf_multi([g, bad], lead_lag(0.3), n_w0=n0, raise_on_failure=False)
    assert not r.certified
    assert any(s.startswith("scenario 1") for s in r.certificate.reasons)
    assert r.per_scenario[1]["spectral_abscissa"] >= 0.4 - 1e-9
    with pytest.raises(InfeasibleError):
        structured_h2hinf_multi([g, bad], lead_lag(0.3), n_w0=n0, refine_iter=5)


def test_exact_gradients_equal_central_differences():
    g, n0 = random_interconnected(5, N=2, n_i=3, stable=True)
    st = _validate(g, lead_lag(0.3))
    p = _Problem(augment_with_structure(g, st), _Gains(st), np.arange(n0),
                 np.arange(n0, g.nw), 0.0)
    theta = np.array([-0.4, 0.3, 0.5, -0.2])[:p.gains.m]
    f0, gr = _norm_and_grad(p, theta)
    z0, gz = _damping_and_grad(p, theta, None, 2)
    h = 1e-6
    for j in range(theta.size):
        e = np.zeros(theta.size)
        e[j] = h
        fd = (_norm_and_grad(p, theta + e)[0] - _norm_and_grad(p, theta - e)[0]) / (2 * h)
        assert fd == pytest.approx(gr[j], rel=1e-4, abs=1e-7)
        zd = (_damping_and_grad(p, theta + e, None, 2)[0]
              - _damping_and_grad(p, theta - e, None, 2)[0]) / (2 * h)
        assert np.allclose(zd, gz[:, j], rtol=1e-4, atol=1e-7)


def test_guard_below_the_band_counts_a_slow_mode_at_the_edge_damping():
    """A mode under the band's lower edge w_lo counts, with the guard, with the damping
    of Re(lambda) + j w_lo (checked on the eigenvalues, computed again), and its exact
    gradient equals central differences; without the guard it is not seen."""
    g, n0 = random_interconnected(5, N=2, n_i=3, stable=True)
    st = _validate(g, lead_lag(0.3))
    p = _Problem(augment_with_structure(g, st), _Gains(st), np.arange(n0),
                 np.arange(n0, g.nw), 0.0)
    theta = np.array([-0.4, 0.3, 0.5, -0.2])[:p.gains.m]
    lam = np.linalg.eigvals(p.closed(theta, p.hi)[0])
    osc = np.sort(lam[lam.imag > 1e-9].imag)
    assert osc.size >= 2
    w_lo = 0.5 * (osc[0] + osc[1])               # the slowest mode is under the band
    hi = osc[-1] + 1.0
    slow = lam[(lam.imag > 1e-9) & (lam.imag < w_lo)]
    inb = lam[(lam.imag >= w_lo) & (lam.imag <= hi)]
    z_band = float(np.min(-inb.real / np.abs(inb)))
    z_edge = float(np.min(-slow.real / np.hypot(slow.real, w_lo)))
    A = p.closed(theta, p.hi)[0]
    assert least_band_damping(A, (w_lo, hi, True)) == pytest.approx(min(z_band, z_edge),
                                                                rel=1e-9)
    assert least_band_damping(A, (w_lo, hi, False)) == pytest.approx(z_band, rel=1e-9)
    assert least_band_damping(A, (w_lo, hi)) == pytest.approx(z_band, rel=1e-9)
    band = (w_lo, hi, True)
    n_low = inb.size + slow.size
    z0, gz = _damping_and_grad(p, theta, band, n_low)
    assert z0.min() == pytest.approx(min(z_band, z_edge), rel=1e-9)
    h = 1e-6
    for j in range(theta.size):
        e = np.zeros(theta.size)
        e[j] = h
        zd = (_damping_and_grad(p, theta + e, band, n_low)[0]
              - _damping_and_grad(p, theta - e, band, n_low)[0]) / (2 * h)
        assert np.allclose(zd, gz[:, j], rtol=1e-4, atol=1e-7)


def test_bad_input():
    g, n0 = random_interconnected(7, N=2, n_i=3, stable=True)
    with pytest.raises(SynthesisInputError):
        structured_h2hinf_multi([], lead_lag(0.3))
    with pytest.raises(SynthesisInputError):
        structured_h2hinf_multi([g], lead_lag(0.3), zeta_min=1.5)
    g3, _ = random_interconnected(7, N=3, n_i=2, stable=True)
    with pytest.raises(SynthesisInputError):
        structured_h2hinf_multi([g, g3], lead_lag(0.3), n_w0=n0)


def test_brl_certificate_of_a_badly_scaled_loop():
    """A diagonal similarity does not change the norm; the certificate must be found
    in either coordinates and hold in the original ones (Phi(P) < 0, P > 0 by
    eigenvalues)."""
    from pssynth.synthesis._closedloop import brl_certificate, brl_matrix, min_eig
    from pssynth.synthesis.norms import hinf_norm
    rng = np.random.default_rng(2)
    n = 6
    A = rng.standard_normal((n, n)) - 3.0 * np.eye(n)
    B, C, D = rng.standard_normal((n, 2)), rng.standard_normal((2, n)), np.zeros((2, 2))
    s = 10.0 ** np.linspace(-3, 3, n)           # x = S x~ with wildly different scales
    As, Bs, Cs = A * s[None, :] / s[:, None], B / s[:, None], C * s[None, :]
    h = hinf_norm((As, Bs, Cs, D))
    assert h == pytest.approx(hinf_norm((A, B, C, D)), rel=1e-6)
    P, e = brl_certificate(As, Bs, Cs, D, (1.05 * h) ** 2, 1.0, hinf=h)
    assert P is not None and e < 0
    assert min_eig(P) > 0
    assert np.max(np.linalg.eigvalsh(brl_matrix(As, Bs, Cs, D, P, (1.05 * h) ** 2, 1.0))) < 0
