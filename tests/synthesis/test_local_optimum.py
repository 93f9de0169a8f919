"""Algorithms IV-V and VI run to a local optimum by default, and accept stations without
measurements or actuators. The reference optimum is computed here by a multi-start
derivative-free search on the same static decentralized gain; every norm is recomputed
independently on the closed loop."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize

from pssynth.synthesis.algorithms.algorithm4_5_structured import structured_h2hinf
from pssynth.synthesis.algorithms.algorithm6_homotopy import homotopy_hinf
from pssynth.synthesis.norms import hinf_norm_hamiltonian
from pssynth.synthesis.plant import GeneralizedPlant
from pssynth.synthesis.structure import lead_lag, static_gain

from ._checks import close_loop, linf
from ._randplants import random_interconnected


def _static(g, x):
    """Closed loop of g with the diagonal static gain diag(x) (1 x 1 blocks)."""
    K = np.diag(x)
    return close_loop(g, (np.zeros((0, 0)), np.zeros((0, g.ny)), np.zeros((g.nu, 0)), K))


def _multistart(g, m, starts=4, seed=0):
    """Least ||T_zw||_inf over diagonal static gains, Nelder-Mead from several starts
    (the Hamiltonian-iteration norm, an algorithm independent of AB13DD)."""
    rng = np.random.default_rng(seed)

    def f(x):
        A, B, C, D = _static(g, x)
        if np.max(np.linalg.eigvals(A).real) >= 0:
            return 1e6
        return hinf_norm_hamiltonian((A, B, C, D), rtol=1e-7)[0]

    best = np.inf
    for k in range(starts):
        x0 = rng.standard_normal(m) * (0.5 if k else 0.0)
        r = minimize(f, x0, method="Nelder-Mead",
                     options={"xatol": 1e-6, "fatol": 1e-8, "maxiter": 400})
        best = min(best, r.fun)
    return best


@pytest.mark.parametrize("seed", [0, 2])
def test_structured_default_reaches_the_multistart_optimum(seed):
    g, _ = random_interconnected(seed, N=2, n_i=3, stable=True)
    r = structured_h2hinf(g, static_gain())
    assert r.success
    k = np.array([r.gains[0][0, 0], r.gains[1][0, 0]])
    A, B, C, D = _static(g, k)
    assert np.max(np.linalg.eigvals(A).real) < 0
    nrm = linf(A, B, C, D)
    assert nrm == pytest.approx(r.hinf_norm, rel=1e-5) and nrm < r.gamma
    ref = _multistart(g, 2)
    # a local optimum: within 1 % of the multi-start optimum (the old default stopped
    # at 2 x the full-order optimum, 7.6 % above it on seed 0)
    assert nrm <= 1.01 * ref, (nrm, ref)
    assert r.settings["local_optimum"]["hinf"] <= r.settings["local_optimum"]["hinf_before"]


def test_structured_explicit_gamma_still_stops_at_the_target():
    g, _ = random_interconnected(0, N=2, n_i=3, stable=True)
    r = structured_h2hinf(g, static_gain(), gamma=3.0)
    assert r.success and r.gamma == 3.0 and "local_optimum" not in r.settings


def _station_without(which):
    """Two stations; station 1 has no measurement (p = 0) or no actuator (m = 0)."""
    g, _ = random_interconnected(6, N=2, n_i=2, stable=True)
    if which == "measurement":
        return GeneralizedPlant(A=g.A, B1=g.B1, B2=g.B2, C1=g.C1, C2=g.C2[[0]],
                                D11=g.D11, D12=g.D12, D21=g.D21[[0]],
                                partition=((2, 1, 1), (2, 1, 0)))
    return GeneralizedPlant(A=g.A, B1=g.B1, B2=g.B2[:, [0]], C1=g.C1, C2=g.C2,
                            D11=g.D11, D12=g.D12[:, [0]], D21=g.D21,
                            partition=((2, 1, 1), (2, 0, 1)))


@pytest.mark.parametrize("which", ["measurement", "actuator"])
def test_structured_accepts_a_station_without(which):
    g = _station_without(which)
    r = structured_h2hinf(g, lead_lag(0.3))
    assert r.success and r.settings["no_controller"] == [1]
    ctrl = r.controller
    assert ctrl.local[1].order == 0 and not np.any(ctrl.local[1].D)
    full = ctrl.to_full()
    A, B, C, D = close_loop(g, (full.A, full.B, full.C, full.D))
    assert np.max(np.linalg.eigvals(A).real) < 0
    assert linf(A, B, C, D) == pytest.approx(r.hinf_norm, rel=1e-5)


@pytest.mark.parametrize("which", ["measurement", "actuator"])
def test_homotopy_accepts_a_station_without(which):
    g = _station_without(which)
    r = homotopy_hinf(g, 1, raise_on_failure=False)
    assert r.orders == (1, 0)
    assert r.lambda_reached == 1.0 and r.success
    full = r.controller.to_full()
    A, B, C, D = close_loop(g, (full.A, full.B, full.C, full.D))
    assert np.max(np.linalg.eigvals(A).real) < 0
    nrm = linf(A, B, C, D)
    assert nrm == pytest.approx(r.hinf_norm, rel=1e-5) and nrm < r.gamma
    assert nrm >= r.gamma_star * (1 - 2e-3)


def test_homotopy_static_result_is_a_local_optimum():
    """At lambda = 1 the static decentralized gain is polished to a local optimum: no
    derivative-free search from it finds a lower norm (beyond 0.5 %)."""
    g, _ = random_interconnected(0, N=2, n_i=3, stable=True)
    r = homotopy_hinf(g, 0)
    k = np.array([r.controller.local[0].D[0, 0], r.controller.local[1].D[0, 0]])
    nrm = linf(*_static(g, k))
    assert nrm == pytest.approx(r.hinf_norm, rel=1e-5)

    def f(x):
        A, B, C, D = _static(g, x)
        if np.max(np.linalg.eigvals(A).real) >= 0:
            return 1e6
        return hinf_norm_hamiltonian((A, B, C, D), rtol=1e-7)[0]

    loc = minimize(f, k, method="Nelder-Mead", options={"xatol": 1e-6, "maxiter": 400})
    assert nrm <= loc.fun * 1.005


def _hard_variant(which: str):
    """An unstable open loop (seed 3: spectral abscissa +0.155) with D21 = 0 or a
    rank-deficient D12 (station 2's effort not penalised), or neither."""
    g, _ = random_interconnected(3, N=2, n_i=3, stable=False)
    kw = dict(A=g.A, B1=g.B1, B2=g.B2, C1=g.C1, C2=g.C2, D11=g.D11, D12=g.D12,
              D21=g.D21, partition=g.partition)
    if which == "D21=0":
        kw["D21"] = np.zeros_like(g.D21)
    elif which == "D12 rank-deficient":
        D12 = g.D12.copy()
        D12[:, 1] = 0.0
        kw["D12"] = D12
    return GeneralizedPlant(**kw)


@pytest.mark.parametrize("which", ["unstable", "D21=0", "D12 rank-deficient"])
def test_static_designs_start_and_reach_the_optimum_on_hard_plants(which):
    """VI (order 0) and IV-V on an unstable open loop, with D21 = 0 or a rank-deficient
    D12: both start, certify, and land within 5 % of the multi-start optimum of the same
    static decentralized gain (measured: within 0.01 %)."""
    g = _hard_variant(which)
    assert np.max(np.linalg.eigvals(g.A).real) > 0.1
    ref = _multistart(g, 2, starts=6)
    r6 = homotopy_hinf(g, 0)
    r45 = structured_h2hinf(g, static_gain())
    for r, k in ((r6, [r6.controller.local[i].D[0, 0] for i in range(2)]),
                 (r45, [r45.gains[i][0, 0] for i in range(2)])):
        assert r.success
        A, B, C, D = _static(g, np.array(k))
        assert np.max(np.linalg.eigvals(A).real) < 0
        nrm = linf(A, B, C, D)
        assert nrm == pytest.approx(r.hinf_norm, rel=1e-5)
        assert nrm <= 1.05 * ref


def test_homotopy_level_floats_past_three_gamma_star_to_the_static_optimum():
    """An unstable plant (seed 1) whose static decentralized optimum is 4.26 gamma*: the
    path used to stall at lambda = 0.33 under a 3 gamma* ceiling; the level now floats
    as far as the path makes progress, and VI ends where IV-V does."""
    g, _ = random_interconnected(1, N=2, n_i=3, stable=False)
    r6 = homotopy_hinf(g, 0)
    r45 = structured_h2hinf(g, static_gain())
    assert r6.success and r6.lambda_reached == 1.0
    k = np.array([r6.controller.local[i].D[0, 0] for i in range(2)])
    A, B, C, D = _static(g, k)
    assert np.max(np.linalg.eigvals(A).real) < 0
    nrm = linf(A, B, C, D)
    assert nrm == pytest.approx(r6.hinf_norm, rel=1e-5)
    assert nrm > 3.0 * r6.gamma_star                 # beyond the former ceiling
    assert nrm <= 1.05 * r45.hinf_norm
