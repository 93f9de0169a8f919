"""Tests of the multi-scenario tuner (pssynth.synthesis.algorithms.tuner): analytic optima,
exact gradients against finite differences, multi-model consistency and the
per-scenario certificate (eigenvalues computed again, without the tuner)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from pssynth.errors import SynthesisInputError
from pssynth.synthesis.algorithms.tuner import (FreeLocalStructure, LeadLagStructure,
                                                TuneResult, closed_loop_matrix,
                                                damping_values, tune_decentralized,
                                                worst_damping, worst_damping_grad)


def _oscillator(f_hz: float, zeta0: float, b: float = 1.0):
    """x'' + 2 zeta0 w x' + w^2 x = b u, y = x' : with u = k y, zeta = zeta0 - b k / (2w)."""
    w = 2 * np.pi * f_hz
    A = np.array([[0.0, 1.0], [-w * w, -2 * zeta0 * w]])
    return A, np.array([[0.0], [b]]), np.array([[0.0, 1.0]])


def _zeta_of(A):
    lam = np.linalg.eigvals(A)
    lam = lam[lam.imag > 0]
    return float(np.min(-lam.real / np.abs(lam)))


def test_static_gain_reaches_the_analytic_optimum_at_the_bound():
    # zeta(k) = zeta0 - k/(2w): the best gain within |k| <= 2 is k = -2
    P = _oscillator(1.0, 0.02)
    s = FreeLocalStructure(order=0, bound=2.0)
    r = tune_decentralized([P], s, starts=2, seed=1)
    w = 2 * np.pi
    assert isinstance(r, TuneResult) and r.certified
    assert r.parameters[0]["D"][0][0] == pytest.approx(-2.0, abs=1e-6)
    assert r.worst_damping == pytest.approx(0.02 + 2.0 / (2 * w), rel=1e-6)


def test_two_scenarios_meet_at_the_analytic_kink():
    # scenario 1 gains damping with -k, scenario 2 loses it: the max-min is where the two
    # damping ratios are equal, an interior nonsmooth optimum
    P1, P2 = _oscillator(1.0, 0.02, b=1.0), _oscillator(0.5, 0.10, b=-1.0)
    w1, w2 = 2 * np.pi, np.pi
    k_star = -(0.10 - 0.02) / (1 / (2 * w1) + 1 / (2 * w2))
    z_star = 0.02 - k_star / (2 * w1)
    r = tune_decentralized([P1, P2], FreeLocalStructure(order=0, bound=5.0), starts=3,
                           seed=0)
    assert r.parameters[0]["D"][0][0] == pytest.approx(k_star, rel=1e-4)
    assert r.worst_damping == pytest.approx(z_star, rel=1e-4)
    # the certificate's figures are the eigenvalues of the closed loops, recomputed
    K = r.parameters[0]["D"][0][0]
    for P, z in zip((P1, P2), [d["least_damping"] for d in r.per_scenario]):
        assert _zeta_of(P[0] + P[1] * K @ P[2] if np.ndim(K) else P[0] + K * P[1] @ P[2]) \
            == pytest.approx(z, rel=1e-9)


def _random_plant(seed: int, n_st: int = 2, n_i: int = 3):
    rng = np.random.default_rng(seed)
    n = n_st * n_i
    A = rng.normal(0, 1, (n, n)) - 3.5 * np.eye(n)
    for i in range(n_st):           # one lightly damped oscillator per station
        k = i * n_i
        A[k:k + 2, k:k + 2] = [[-0.1, 2.0 + i], [-(2.0 + i), -0.1]]
    B = np.zeros((n, n_st))
    C = np.zeros((n_st, n))
    for i in range(n_st):
        B[i * n_i:(i + 1) * n_i, i] = rng.normal(0, 1, n_i)
        C[i, i * n_i:(i + 1) * n_i] = rng.normal(0, 1, n_i)
    return A, B, C


def _central_differences(fn, P):
    """Central differences of the scalar fn(P) in every entry of P (flattened), with a
    step 1e-6 relative to the entry."""
    fd = np.zeros(P.size)
    for j in range(P.size):
        h = 1e-6 * max(1.0, abs(P.flat[j]))
        Q = P.copy().ravel()
        Q[j] += h
        fp = fn(Q.reshape(P.shape))
        Q[j] -= 2 * h
        fd[j] = (fp - fn(Q.reshape(P.shape))) / (2 * h)
    return fd


@pytest.mark.parametrize("beta", [None, 60.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gradient_equals_central_differences(seed, beta):
    pl = [_random_plant(seed), _random_plant(seed + 10)]
    s = LeadLagStructure()
    rng = np.random.default_rng(seed)
    P = np.column_stack([rng.uniform(-3, 3, 2), rng.uniform(0.05, 1, 2),
                         rng.uniform(0.03, 0.4, 2), rng.uniform(0.05, 1, 2),
                         rng.uniform(0.03, 0.4, 2)])
    f, g = worst_damping_grad(pl, s, P, beta=beta)
    fd = _central_differences(lambda Q: worst_damping_grad(pl, s, Q, beta=beta)[0], P)
    assert np.allclose(g, fd, rtol=1e-4, atol=1e-6), (g, fd)


@pytest.mark.parametrize("seed", [0, 1])
def test_guard_below_the_band_counts_slow_modes_at_the_edge(seed):
    """With band_hz = (lo, hi, True) every oscillatory mode under lo counts with the
    damping of Re(lambda) + j 2 pi lo (eigenvalues computed again); the exact gradient
    of that value equals central differences."""
    pl = [_random_plant(seed), _random_plant(seed + 10)]
    s = LeadLagStructure()
    P = np.array([[-2.0, 0.3, 0.05, 0.2, 0.04], [1.5, 0.1, 0.2, 0.4, 0.1]])
    band = (0.6, 4.0, True)            # the stations' 2-3 rad/s oscillators are under it
    ref = []
    for A, B, C in pl:
        lam = np.linalg.eigvals(closed_loop_matrix((A, B, C), [s.realize(p) for p in P]))
        f = lam.imag / (2 * np.pi)
        inb = lam[(lam.imag > 0) & (f >= 0.6) & (f <= 4.0)]
        low = lam[(lam.imag > 1e-3 * 2 * np.pi * 0.6) & (f < 0.6)]
        assert low.size
        seen = ((lam.imag > 0) & (f >= 0.6) & (f <= 4.0)) | (
            (lam.imag > 1e-3 * 2 * np.pi * 0.6) & (f < 0.6))
        rest = lam[~seen & (lam.real > 0) & (lam.imag >= 0)]     # unstable, counted -Re
        ref += list(-inb.real / np.abs(inb)) + list(-low.real / np.hypot(low.real,
                                                                          2 * np.pi * 0.6))
        ref += list(-rest.real)
    assert worst_damping(pl, s, P, band_hz=band) == pytest.approx(min(ref), rel=1e-9)
    f, g = worst_damping_grad(pl, s, P, band_hz=band)
    fd = _central_differences(lambda Q: worst_damping_grad(pl, s, Q, band_hz=band)[0], P)
    assert np.allclose(g, fd, rtol=1e-4, atol=1e-6), (g, fd)


def test_tuning_with_the_guard_damps_a_mode_under_the_band():
    # a 0.03 Hz oscillator under the 0.05 Hz edge: unguarded it is not in the objective
    # (no band mode: f = 1); guarded, the best gain is at the bound, as for a band mode
    P = _oscillator(0.03, 0.02)
    s = FreeLocalStructure(order=0, bound=0.1)
    r = tune_decentralized([P], s, starts=2, seed=1, guard_below_band=True)
    assert r.parameters[0]["D"][0][0] == pytest.approx(-0.1, abs=1e-6)
    w = 2 * np.pi * 0.03
    sigma = (0.02 + 0.1 / (2 * w)) * w            # the decay at k = -0.1
    lam = np.linalg.eigvals(P[0] - 0.1 * P[1] @ P[2])
    assert -lam.real.max() == pytest.approx(sigma, rel=1e-9)


def test_values_and_gradients_of_one_scenario_match_eigenvalues():
    pl = _random_plant(3)
    s = LeadLagStructure()
    P = np.array([[-2.0, 0.3, 0.05, 0.2, 0.04], [1.5, 0.1, 0.2, 0.4, 0.1]])
    v, G, lam = damping_values(pl, s, P)
    Acl = closed_loop_matrix(pl, [s.realize(p) for p in P])
    ref = np.sort(np.linalg.eigvals(Acl))
    assert np.allclose(np.sort(lam), ref, atol=1e-9)
    assert G.shape == (v.size, P.size)
    assert worst_damping([pl], s, P) == pytest.approx(float(v.min()))


def test_lead_lag_realization_has_the_pss1a_transfer_function():
    s = LeadLagStructure()
    K, T1, T2, T3, T4 = -7.0, 0.4, 0.05, 0.2, 0.03
    A, B, C, D = s.realize(s.internal([K, T1, T2, T3, T4]))
    assert s.describe(s.internal([K, T1, T2, T3, T4]))["T3_s"] == pytest.approx(T3)
    for w in (0.1, 3.0, 40.0):
        jw = 1j * w
        G = (C @ np.linalg.solve(jw * np.eye(2) - A, B) + D)[0, 0]
        assert G == pytest.approx(K * (1 + jw * T1) / (1 + jw * T2) * (1 + jw * T3)
                                  / (1 + jw * T4), rel=1e-12)


def test_identical_scenarios_equal_the_single_model():
    pl = _random_plant(4)
    s = LeadLagStructure()
    one = tune_decentralized([pl], s, starts=1, seed=3, max_iter=40, polish_iter=20)
    two = tune_decentralized([pl, pl], s, starts=1, seed=3, max_iter=40, polish_iter=20)
    assert two.worst_damping == pytest.approx(one.worst_damping, abs=1e-6)
    assert len(two.per_scenario) == 2
    assert two.per_scenario[0]["least_damping"] == pytest.approx(
        two.per_scenario[1]["least_damping"], abs=1e-12)


def test_certificate_fails_on_a_scenario_the_controller_cannot_stabilize():
    P1 = _oscillator(1.0, 0.02)
    A, B, C = _oscillator(1.0, 0.02)
    # an unstable state no input reaches: no controller stabilizes scenario 2
    A2 = np.block([[A, np.zeros((2, 1))], [np.zeros((1, 2)), np.array([[0.3]])]])
    P2 = (A2, np.vstack([B, [[0.0]]]), np.hstack([C, [[0.0]]]))
    r = tune_decentralized([P1, P2], FreeLocalStructure(order=0, bound=2.0), starts=1)
    assert not r.certified and not r.success
    assert "scenarios [1]" in r.certificate.reasons[0]
    assert r.per_scenario[1]["spectral_abscissa"] == pytest.approx(0.3, abs=1e-9)
    assert r.worst_damping < 0 or r.per_scenario[1]["spectral_abscissa"] > 0


def test_zeta_min_is_checked_by_the_certificate():
    P = _oscillator(1.0, 0.02)
    r = tune_decentralized([P], FreeLocalStructure(order=0, bound=2.0), starts=1,
                           zeta_min=0.5)
    assert not r.certified and "below zeta_min" in r.certificate.reasons[0]


def test_result_round_trips_through_json(tmp_path):
    from pssynth.synthesis.results import SynthesisResult
    r = tune_decentralized([_oscillator(1.0, 0.02)], FreeLocalStructure(order=0, bound=2.0),
                           starts=1)
    path = tmp_path / "t.json"
    r.save(path)
    r2 = SynthesisResult.load(path)
    assert isinstance(r2, TuneResult) and r2.worst_damping == pytest.approx(r.worst_damping)


def test_reproducible_with_a_seed():
    pl = [_random_plant(5)]
    a = tune_decentralized(pl, LeadLagStructure(), starts=2, seed=11, max_iter=30,
                           polish_iter=10)
    b = tune_decentralized(pl, LeadLagStructure(), starts=2, seed=11, max_iter=30,
                           polish_iter=10)
    assert a.parameters == b.parameters


def test_bad_input():
    P = _oscillator(1.0, 0.02)
    with pytest.raises(SynthesisInputError):
        tune_decentralized([], FreeLocalStructure(order=0))
    with pytest.raises(SynthesisInputError):
        tune_decentralized([(P[0], P[1], P[2], np.eye(1))], FreeLocalStructure(order=0))
    with pytest.raises(SynthesisInputError):
        tune_decentralized([P], FreeLocalStructure(order=0), starts=0)
    with pytest.raises(SynthesisInputError):
        tune_decentralized([P], FreeLocalStructure(order=0), band_hz=(2.0, 1.0))
    with pytest.raises(SynthesisInputError):
        LeadLagStructure(lag_bounds_s=(0.0, 1.0))
    with pytest.raises(SynthesisInputError):
        LeadLagStructure(ratio_bounds=(2.0, 1.0))
    with pytest.raises(SynthesisInputError):
        tune_decentralized([(P[0], np.ones((2, 2)), P[2])], FreeLocalStructure(order=0),
                           n_stations=1)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_random_plants_objective_is_the_least_band_damping(seed):
    """On random plants and parameters f equals the least band damping ratio of the
    closed-loop eigenvalues computed independently (when the loop is stable)."""
    pl = _random_plant(seed)
    rng = np.random.default_rng(seed)
    s = LeadLagStructure()
    P = np.array([s.from_unit(rng.uniform(0, 1, 5)) for _ in range(2)])
    Acl = closed_loop_matrix(pl, [s.realize(p) for p in P])
    lam = np.linalg.eigvals(Acl)
    f = worst_damping([pl], s, P)
    if lam.real.max() < 0:
        band = lam[(lam.imag > 0) & (lam.imag / (2 * np.pi) >= 0.05)
                   & (lam.imag / (2 * np.pi) <= 4.0)]
        ref = float(np.min(-band.real / np.abs(band))) if band.size else 1.0
        assert f == pytest.approx(ref, abs=1e-10)
    else:
        assert f <= 0.0 + 1e-12


def test_other_methods_structures_have_their_transfer_functions():
    from pssynth.synthesis.algorithms.tuner import GainStructure, LeadLag1Structure
    s1 = LeadLag1Structure(t2_s=0.29)
    g = GainStructure.lead_lag(0.154, 0.033)
    for w in (0.2, 5.0, 60.0):
        jw = 1j * w
        for st, p, ref in ((s1, s1.internal([-3.0, 0.6]), -3.0 * (1 + 0.6 * jw) / (1 + 0.29 * jw)),
                           (g, g.internal([2.5]), 2.5 * (1 + 0.154 * jw) / (1 + 0.033 * jw))):
            A, B, C, D = st.realize(p)
            G = (C @ np.linalg.solve(jw * np.eye(A.shape[0]) - A, B) + D)[0, 0]
            assert G == pytest.approx(ref, rel=1e-12)
    assert s1.describe(s1.internal([-3.0, 0.6]))["T1_s"] == pytest.approx(0.6)


@pytest.mark.parametrize("make", ["lead1", "gain"])
def test_gradients_of_the_other_structures(make):
    from pssynth.synthesis.algorithms.tuner import GainStructure, LeadLag1Structure
    s = LeadLag1Structure(0.3) if make == "lead1" else GainStructure.lead_lag(0.2, 0.05)
    pl = [_random_plant(8)]
    P = np.array([s.from_unit(np.full(s.n_params, 0.4)), s.from_unit(np.full(s.n_params, 0.6))])
    f, g = worst_damping_grad(pl, s, P, beta=40.0)
    for j in range(P.size):
        Q = P.copy().ravel()
        h = 1e-6 * max(1.0, abs(Q[j]))
        Q[j] += h
        fp = worst_damping_grad(pl, s, Q.reshape(P.shape), beta=40.0)[0]
        Q[j] -= 2 * h
        fm = worst_damping_grad(pl, s, Q.reshape(P.shape), beta=40.0)[0]
        assert (fp - fm) / (2 * h) == pytest.approx(g[j], rel=1e-4, abs=1e-6)


def test_equal_lags_give_correct_gradients():
    """T2 = T4 makes the controller's pole defective (a Jordan block); the band modes'
    sensitivities must still be exact (left vectors not taken from an ill-conditioned
    V^-1)."""
    pl = [_random_plant(9)]
    s = LeadLagStructure(fixed_lags_s=(0.1, 0.1))
    P = np.array([s.internal([-2.0, 0.3, 0.2]), s.internal([1.5, 0.15, 0.4])])
    f, g = worst_damping_grad(pl, s, P, beta=None)
    for j in range(P.size):
        Q = P.copy().ravel()
        h = 1e-6 * max(1.0, abs(Q[j]))
        Q[j] += h
        fp = worst_damping(pl, s, Q.reshape(P.shape))
        Q[j] -= 2 * h
        fm = worst_damping(pl, s, Q.reshape(P.shape))
        assert (fp - fm) / (2 * h) == pytest.approx(g[j], rel=1e-4, abs=1e-6)


def test_decay_shift_is_met_and_checked():
    """With sigma the tuned loop has every eigenvalue left of -sigma (eigenvalues
    recomputed), and the certificate refuses a sigma the structure cannot reach."""
    P = _oscillator(1.0, 0.02)
    r = tune_decentralized([P], FreeLocalStructure(order=0, bound=2.0), starts=1,
                           sigma=0.5)
    K = r.parameters[0]["D"][0][0]
    lam = np.linalg.eigvals(P[0] + K * P[1] @ P[2])
    assert r.certified and lam.real.max() <= -0.5 + 1e-9
    # |K| <= 0.1: the decay rate zeta0 w - K/2 stays below 0.2: not reachable
    r2 = tune_decentralized([P], FreeLocalStructure(order=0, bound=0.1), starts=1,
                            sigma=0.5)
    assert not r2.certified and "decay shift" in r2.certificate.reasons[0]
    with pytest.raises(SynthesisInputError):
        tune_decentralized([P], FreeLocalStructure(order=0), sigma=-1.0)
