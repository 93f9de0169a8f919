"""Multi-model Algorithm VI: the homotopy on the nominal plant, then the worst case over
the scenario plants (algorithms/algorithm6_homotopy_multi.py)."""

from __future__ import annotations

import numpy as np
import pytest

from pssynth.errors import SynthesisInputError
from pssynth.synthesis.algorithms.algorithm6_homotopy import homotopy_hinf
from pssynth.synthesis.algorithms.algorithm6_homotopy_multi import homotopy_hinf_multi
from pssynth.synthesis.plant import GeneralizedPlant

from ._checks import close_loop


def _plant(a12=0.5, a21=0.2, d=-1.0):
    return GeneralizedPlant(
        A=[[d, a12], [a21, -2.0]], B1=np.hstack([np.eye(2), np.zeros((2, 2))]),
        B2=np.eye(2), C1=np.vstack([np.eye(2), np.zeros((2, 2))]), C2=np.eye(2),
        D12=np.vstack([np.zeros((2, 2)), 0.5 * np.eye(2)]),
        D21=np.hstack([np.zeros((2, 2)), 0.1 * np.eye(2)]),
        partition=((1, 1, 1), (1, 1, 1)))


def _norm(g, ctrl):
    """The closed loop's norm on a dense frequency grid (a lower bound of the sup,
    within 1e-4 of it here), inf if unstable; no AB13DD: the descent can make two
    peaks equal, where AB13DD was seen to return the lower one."""
    full = ctrl.to_full()
    A, B, C, D = close_loop(g, (full.A, full.B, full.C, full.D))
    if np.max(np.linalg.eigvals(A).real) >= 0:
        return np.inf
    n = A.shape[0]
    w = np.concatenate([[0.0], np.logspace(-3, 5, 4000)])
    sv = [np.linalg.norm(C @ np.linalg.solve(1j * wk * np.eye(n) - A, B) + D, 2)
          for wk in w]
    return max(max(sv), float(np.linalg.norm(D, 2)))


def test_identical_scenarios_keep_the_single_model_norm():
    g = _plant()
    single = homotopy_hinf(g, [1, 0])
    multi = homotopy_hinf_multi([g, g], [1, 0])
    assert multi.success and len(multi.per_scenario) == 2
    # the worst case of identical scenarios is the nominal norm; stage 2 may only
    # lower it (it starts at the homotopy's end point)
    assert multi.hinf_norm <= single.hinf_norm * (1 + 1e-4)
    assert multi.hinf_norm >= single.gamma_star * (1 - 2e-3)


def test_worst_case_certificate_is_per_scenario_and_independent():
    plants = [_plant(), _plant(a12=1.5, a21=0.8), _plant(d=0.3)]
    r = homotopy_hinf_multi(plants, [1, 1], labels=["a", "b", "c"])
    assert r.success and r.certified
    norms = [_norm(g, r.controller) for g in plants]
    assert all(np.isfinite(norms))                  # stable everywhere
    for x, nrm in zip(r.per_scenario, norms):
        assert nrm <= x["hinf_norm"] * (1 + 1e-7)     # the reported norm is the sup
        assert x["hinf_norm"] == pytest.approx(nrm, rel=1e-3)
        assert x["hinf_norm"] < r.gamma
        assert x["certified"] and x["brl_margin"] > 0
    assert r.hinf_norm == pytest.approx(max(norms), rel=1e-3)
    assert r.per_scenario[r.binding_scenario]["label"] == ["a", "b", "c"][
        int(np.argmax(norms))]
    # the scenario stage improved on the nominal design's worst case
    nominal_worst = max(_norm(g, r.nominal.controller) for g in plants)
    assert r.hinf_norm <= nominal_worst * (1 + 1e-3)


def test_a_scenario_the_nominal_design_leaves_unstable_is_stabilised():
    g0 = _plant()
    # a strongly unstable second scenario: the nominal design is not enough for it
    g1 = _plant(d=8.0)
    nominal = homotopy_hinf(g0, [1, 1])
    assert not np.isfinite(_norm(g1, nominal.controller))
    r = homotopy_hinf_multi([g0, g1], [1, 1])
    assert r.success
    assert np.isfinite(_norm(g1, r.controller)) and np.isfinite(_norm(g0, r.controller))
    assert any(e.get("stage") == "stabilise the scenarios" for e in r.iterations)


def test_damping_region_over_scenarios():
    # lightly damped oscillatory scenarios; zeta_min must hold in every one
    plants = _osc_plants()
    r = homotopy_hinf_multi(plants, [1, 1], zeta_min=0.15, raise_on_failure=False)
    z = []
    for g in plants:
        full = r.controller.to_full()
        A = close_loop(g, (full.A, full.B, full.C, full.D))[0]
        lam = np.linalg.eigvals(A)
        lam = lam[lam.imag > 1e-9]
        z.append(float(np.min(-lam.real / np.abs(lam))) if lam.size else 1.0)
    assert r.success
    assert min(z) >= 0.15 * (1 - 1e-3)             # by eigenvalues, not by the solver
    assert r.worst_damping == pytest.approx(min(z), abs=1e-6)


def test_bad_scenario_sets_are_refused():
    g = _plant()
    h = GeneralizedPlant(A=g.A, B1=g.B1[:, :2], B2=g.B2, C1=g.C1, C2=g.C2, D12=g.D12,
                         D21=g.D21[:, :2], partition=g.partition)
    with pytest.raises(SynthesisInputError, match="channels"):
        homotopy_hinf_multi([g, h], [1, 0])
    with pytest.raises(SynthesisInputError, match="at least one"):
        homotopy_hinf_multi([], [1, 0])
    with pytest.raises(SynthesisInputError, match="labels"):
        homotopy_hinf_multi([g, g], [1, 0], labels=["only one"])


def _osc_plants():
    def osc(w):
        return GeneralizedPlant(
            A=[[-0.05, w, 0.2, 0.0], [-w, -0.05, 0.0, 0.0], [0.1, 0.0, -0.05, 1.0],
               [0.0, 0.0, -1.0, -0.05]],
            B1=np.eye(4)[:, :2], B2=np.array([[0, 0], [1.0, 0], [0, 0], [0, 1.0]]),
            C1=np.vstack([np.eye(4)[:2], np.zeros((2, 4))]),
            C2=np.array([[0, 1.0, 0, 0], [0, 0, 0, 1.0]]),
            D12=np.vstack([np.zeros((2, 2)), 0.3 * np.eye(2)]),
            D21=0.1 * np.eye(2), partition=((2, 1, 1), (2, 1, 1)))
    return [osc(2.0), osc(2.6)]


def _scenario_loops(plants, orders):
    from pssynth.synthesis.algorithms.algorithm6_homotopy import (
        _augmented, _decentralized_pattern)
    from pssynth.synthesis.algorithms.algorithm6_homotopy_multi import _theta_of
    nominal = homotopy_hinf(plants[0], orders)
    n = sum(orders)
    entries, K_fix = _decentralized_pattern(plants[0], orders, n, 1.0)

    def Kof(_lam, th):
        K = K_fix.copy()
        for j, (r, c) in enumerate(entries):
            K[r, c] += th[j]
        return K
    th = _theta_of(nominal.controller, plants[0], orders, n, entries)
    return [_augmented(g, n) for g in plants], Kof, th, entries


def test_sector_damping_gradients_equal_finite_differences():
    from pssynth.synthesis.algorithms.algorithm6_homotopy_multi import _sector_values
    loops, Kof, th, entries = _scenario_loops(_osc_plants(), (1, 1))
    z, dz = _sector_values(loops, Kof(1.0, th), entries, 0.1, 3)
    rng = np.random.default_rng(0)
    d = rng.standard_normal(th.size)
    eps = 1e-6
    zp, _ = _sector_values(loops, Kof(1.0, th + eps * d), entries, 0.1, 3)
    zm, _ = _sector_values(loops, Kof(1.0, th - eps * d), entries, 0.1, 3)
    # the same modes in the same order at +-eps (no crossing at this point)
    assert np.allclose((zp - zm) / (2 * eps), dz @ d, rtol=1e-4, atol=1e-7)


def test_damping_epigraph_raises_the_least_damping_within_the_norm_bound():
    """The epigraph step never ends with a worse least damping, and every scenario's
    norm (independent, on a frequency grid) stays below gamma_max."""
    from pssynth.synthesis.algorithms.algorithm6_homotopy import _extract
    from pssynth.synthesis.algorithms.algorithm6_homotopy_multi import (
        _damping_epigraph, _least_sector)
    plants = _osc_plants()
    loops, Kof, th, entries = _scenario_loops(plants, (1, 1))
    z0 = _least_sector(loops, Kof(1.0, th), 0.0)
    h0 = max(_norm(g, _extract(plants[0], (1, 1), 2, Kof(1.0, th))) for g in plants)
    gmax = 1.5 * h0
    th1, h1, _ = _damping_epigraph(loops, Kof, th, entries, 0.5, 0.0, gmax, 100)
    z1 = _least_sector(loops, Kof(1.0, th1), 0.0)
    assert z1 >= z0 and z1 > z0 + 1e-3          # it moves, and up
    ctrl = _extract(plants[0], (1, 1), 2, Kof(1.0, th1))
    assert max(_norm(g, ctrl) for g in plants) <= gmax * (1 + 1e-6)
    assert h1 <= gmax


def _with_fixed_mode(g: GeneralizedPlant, w: float = 30.0, zeta: float = 0.05):
    """g with a lightly damped mode (w rad/s, damping zeta) appended to the last
    station, reachable from no input and seen by no output: no controller moves it."""
    n = g.A.shape[0]
    s = -zeta * w
    wd = w * np.sqrt(1 - zeta ** 2)
    A = np.zeros((n + 2, n + 2))
    A[:n, :n] = g.A
    A[n:, n:] = [[s, wd], [-wd, s]]
    z = np.zeros
    part = tuple(g.partition[:-1]) + ((g.partition[-1][0] + 2,) + tuple(
        g.partition[-1][1:]),)
    return GeneralizedPlant(A=A, B1=np.vstack([g.B1, z((2, g.nw))]),
                            B2=np.vstack([g.B2, z((2, g.nu))]),
                            C1=np.hstack([g.C1, z((g.nz, 2))]),
                            C2=np.hstack([g.C2, z((g.ny, 2))]), D11=g.D11, D12=g.D12,
                            D21=g.D21, D22=g.D22, partition=part)


def test_damping_region_within_a_band_ignores_modes_outside_it():
    # a fixed 30 rad/s mode at 5 % damping: no controller meets zeta_min = 0.15 on every
    # oscillatory mode, but the region over 0-10 rad/s covers only the modes it can move
    plants = [_with_fixed_mode(g) for g in _osc_plants()]
    whole = homotopy_hinf_multi(plants, [1, 1], zeta_min=0.15, raise_on_failure=False)
    assert not whole.certified
    assert any("damping region" in r for r in whole.certificate.reasons)
    r = homotopy_hinf_multi(plants, [1, 1], zeta_min=0.15, raise_on_failure=False,
                            damping_band_rad_s=(0.0, 10.0))
    assert r.success and r.certified
    for g in plants:
        full = r.controller.to_full()
        lam = np.linalg.eigvals(close_loop(g, (full.A, full.B, full.C, full.D))[0])
        fixed = lam[np.abs(lam - (-1.5 + 30j * np.sqrt(1 - 0.0025))) < 1e-6]
        assert fixed.size == 1                       # the fixed mode is still there
        band = lam[(lam.imag > 1e-9) & (lam.imag <= 10.0)]
        assert np.min(-band.real / np.abs(band)) >= 0.15 * (1 - 1e-3)   # by eigenvalues
    with pytest.raises(SynthesisInputError, match="damping_band_rad_s"):
        homotopy_hinf_multi(plants, [1, 1], zeta_min=0.15, damping_band_rad_s=(5.0, 1.0))
