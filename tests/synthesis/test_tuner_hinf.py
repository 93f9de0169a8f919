"""The tuner's H-infinity term: exact gradients, an analytic bound, the certificate."""

from __future__ import annotations

import numpy as np
import pytest

from pssynth.errors import SynthesisInputError
from pssynth.synthesis.norms import hinf_norm_hamiltonian
from pssynth.synthesis.algorithms.tuner import (FreeLocalStructure, LeadLagStructure,
                                                _assemble, _local_blocks,
                                                _realization_derivs, closed_loop_matrix,
                                                tune_decentralized)
from pssynth.synthesis.algorithms.tuner_hinf import Performance, hinf_value_grad

from tests.synthesis.test_tuner import _oscillator, _random_plant


def _random_perf(seed: int, n: int, nu: int, ny: int, nw: int = 3, nz: int = 2):
    rng = np.random.default_rng(100 + seed)
    return Performance(B1=rng.normal(0, 1, (n, nw)), C1=rng.normal(0, 1, (nz, n)),
                       D11=0.1 * rng.normal(0, 1, (nz, nw)),
                       D12=rng.normal(0, 1, (nz, nu)), D21=0.3 * rng.normal(0, 1, (ny, nw)))


def _stable_plant(seed: int):
    """A random two-station plant shifted to be stable (decay 0.3 1/s at least)."""
    A, B, C = _random_plant(seed)
    shift = max(0.0, np.linalg.eigvals(A).real.max() + 0.3)
    return A - shift * np.eye(A.shape[0]), B, C


def _norm(pl, pf, s, P):
    P = np.asarray(P, float)
    K = _assemble(_local_blocks(s, P, P.shape[0]))
    return hinf_value_grad(pl, pf, s, K, _realization_derivs(s, P))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gradient_equals_central_differences(seed):
    pl = _stable_plant(seed)
    pf = _random_perf(seed, pl[0].shape[0], 2, 2)
    s = LeadLagStructure()
    rng = np.random.default_rng(seed)
    P = np.column_stack([rng.uniform(-0.3, 0.3, 2), rng.uniform(0.5, 3, 2),
                         rng.uniform(0.03, 0.4, 2), rng.uniform(0.5, 3, 2),
                         rng.uniform(0.03, 0.4, 2)])
    h, g = _norm(pl, pf, s, P)
    assert np.isfinite(h)
    fd = np.zeros(P.size)
    for j in range(P.size):
        d = 1e-6 * max(1.0, abs(P.flat[j]))
        Q = P.copy().ravel()
        Q[j] += d
        hp = _norm(pl, pf, s, Q.reshape(P.shape))[0]
        Q[j] -= 2 * d
        hm = _norm(pl, pf, s, Q.reshape(P.shape))[0]
        fd[j] = (hp - hm) / (2 * d)
    assert np.allclose(g, fd, rtol=1e-3, atol=1e-5), (g, fd)


def test_norm_equals_an_independent_closed_loop():
    # the closed loop built here by hand (static gains, u = K y with y = C x + D21 w)
    pl = _stable_plant(4)
    A, B, C = pl
    pf = _random_perf(4, A.shape[0], 2, 2)
    s = FreeLocalStructure(order=0, bound=5.0)
    P = np.array([[0.4], [-0.7]])
    h, _ = _norm(pl, pf, s, P)
    Kd = np.diag(P[:, 0])
    Acl = A + B @ Kd @ C
    sysm = (Acl, pf.B1 + B @ Kd @ pf.D21, pf.C1 + pf.D12 @ Kd @ C,
            pf.D11 + pf.D12 @ Kd @ pf.D21)
    assert h == pytest.approx(hinf_norm_hamiltonian(sysm)[0], rel=1e-6)


def test_bound_gives_the_analytic_optimum():
    # oscillator, y = x', u = k y: zeta = zeta0 - b k / (2 w) rises with -k; with the
    # channel w = noise on y, z = u, T_zw = k S and ||T||_inf = |k| (at 0 and infinity),
    # so the bound gamma is the gain's: the optimum is k = -gamma
    zeta0, f, gamma = 0.02, 1.0, 1.5
    A, B, C = _oscillator(f, zeta0)
    pf = Performance(B1=np.zeros((2, 1)), C1=np.zeros((1, 2)), D11=np.zeros((1, 1)),
                     D12=np.ones((1, 1)), D21=np.ones((1, 1)))
    s = FreeLocalStructure(order=0, bound=5.0)
    free = tune_decentralized([(A, B, C)], s, starts=2, seed=0, performance=[pf])
    assert free.parameters[0]["D"][0][0] == pytest.approx(-5.0, abs=1e-6)
    assert free.certificate.hinf_norm == pytest.approx(5.0, rel=1e-6)   # reported
    r = tune_decentralized([(A, B, C)], s, starts=2, seed=0, performance=[pf],
                           hinf_max=gamma)
    k = r.parameters[0]["D"][0][0]
    # the tuner aims 1e-4 inside the bound (tuner._HINF_INSIDE)
    assert k == pytest.approx(-gamma, rel=3e-4) and -k <= gamma
    assert r.worst_damping == pytest.approx(zeta0 + gamma / (4 * np.pi * f), rel=3e-4)
    assert r.certified and r.certificate.hinf_norm <= gamma * (1 + 1e-6)


def test_certificate_fails_when_the_bound_cannot_be_met():
    # ||T||_inf >= |D11| whatever the controller: a bound below it fails, with the reason
    A, B, C = _oscillator(1.0, 0.05)
    pf = Performance(B1=np.zeros((2, 1)), C1=np.zeros((1, 2)), D11=2.0 * np.ones((1, 1)),
                     D12=np.zeros((1, 1)), D21=np.zeros((1, 1)))
    r = tune_decentralized([(A, B, C)], FreeLocalStructure(order=0, bound=1.0), starts=1,
                           performance=[pf], hinf_max=1.0)
    assert not r.certified
    assert any("H-infinity" in x for x in r.certificate.reasons)


def test_bad_performance_input():
    A, B, C = _oscillator(1.0, 0.05)
    s = FreeLocalStructure(order=0, bound=1.0)
    with pytest.raises(SynthesisInputError, match="needs the performance channels"):
        tune_decentralized([(A, B, C)], s, hinf_max=1.0)
    with pytest.raises(SynthesisInputError, match="one channel per plant"):
        tune_decentralized([(A, B, C)], s, performance=[])
    bad = (np.zeros((3, 1)), np.zeros((1, 2)), np.zeros((1, 1)), np.zeros((1, 1)),
           np.zeros((1, 1)))
    with pytest.raises(SynthesisInputError, match="expected shapes"):
        tune_decentralized([(A, B, C)], s, performance=[bad])
    with pytest.raises(SynthesisInputError, match="hinf_max"):
        tune_decentralized([(A, B, C)], s, performance=[bad], hinf_max=-1.0)


def test_gain_scaling_reaches_the_bound_from_a_point_above_it():
    """The fallback of a stuck continuation: the PSS gains scaled down (bisection, the
    open loop meets the bound) and the SQP from there end inside the bound and keep at
    least the open loop's damping."""
    from pssynth.synthesis.algorithms.tuner import (TuneOptions, _gain_scaled_start,
                                                    _Objective, _worst_norm)
    from pssynth.synthesis.algorithms.tuner_hinf import HinfTerm

    zeta0 = 0.02
    A, B, C = _oscillator(1.0, zeta0)
    pf = Performance(B1=np.zeros((2, 1)), C1=np.zeros((1, 2)), D11=np.zeros((1, 1)),
                     D12=np.ones((1, 1)), D21=np.ones((1, 1)))
    s = LeadLagStructure(gain_bounds=(-10.0, 10.0))
    obj = _Objective([(A, B, C)], s, 1, (0.05, 4.0), 0.0, HinfTerm((pf,), 1.5))
    z = s.to_unit(np.array([-8.0, 0.2, 0.05, 0.2, 0.05]))
    assert _worst_norm(obj, z) > 1.5                      # the start violates the bound
    log: list = []
    z2, _ = _gain_scaled_start(obj, z, TuneOptions(), log, 0.0, 0)
    assert _worst_norm(obj, z2) <= 1.5
    P = obj.to_P(z2)
    K = _assemble(_local_blocks(s, P, 1))
    lam = np.linalg.eigvals(closed_loop_matrix((A, B, C), assembled=K))
    osc = lam[lam.imag > 0.1]
    assert np.max(lam.real) < 0
    assert np.min(-osc.real / np.abs(osc)) >= zeta0 - 1e-9
    assert 0.0 <= log[-1]["gain_scale"] < 1.0
