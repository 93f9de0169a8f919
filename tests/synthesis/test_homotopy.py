"""Tests of Algorithm VI (homotopy from a centralized to a decentralized controller)."""

from __future__ import annotations

import numpy as np
import pytest

from pssynth.errors import ConvergenceError, InfeasibleError, SynthesisInputError
from pssynth.synthesis.homotopy import HomotopyResult, hinf_optimum, homotopy_hinf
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
    r = homotopy_hinf(g, [1, 1], raise_on_failure=False)
    if r.lambda_reached == 1.0:
        _check(g, r, (1, 1))
    else:
        assert not r.success and "lambda" in r.stop_reason


def test_lower_bound_never_violated_on_random_plants():
    for seed in range(4):
        g, _ = random_interconnected(50 + seed, N=2, n_i=2, stable=True)
        r = homotopy_hinf(g, [1, 1], gamma_factor=3.0, raise_on_failure=False)
        if r.success:
            A, B, C, D = close_loop(g, tuple(getattr(r.controller.to_full(), k)
                                             for k in "ABCD"))
            assert linf(A, B, C, D) >= r.gamma_star * (1 - 2e-3)


def test_gamma_star_is_a_centralized_optimum():
    g = _two_by_two()
    gs = hinf_optimum(g, rtol=1e-4)
    import control
    P = g.to_statespace()
    K, _, gam, _ = control.hinfsyn(P, g.ny, g.nu)
    assert gs == pytest.approx(gam, rel=2e-3)


def test_failure_reports_lambda_and_raises():
    g, _ = random_interconnected(5, N=2, n_i=3, stable=False)
    r = homotopy_hinf(g, [1, 1], raise_on_failure=False, min_step=0.02, max_steps=30)
    if not r.success:
        assert 0.0 <= r.lambda_reached < 1.0 or r.hinf_norm >= r.gamma
        with pytest.raises((ConvergenceError, InfeasibleError)):
            homotopy_hinf(g, [1, 1], min_step=0.02, max_steps=30)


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
