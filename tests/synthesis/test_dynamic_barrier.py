"""Algorithms II + III by the structured barrier route (``_dynamic_barrier``) against
Clarabel.

Truths checked: the two solvers of the same convex problems reach the same optimum -
Algorithm II's subproblem (5.48) at step 0 and Algorithm III's least tr(Gamma) in K_D
at a fixed Q (to a stated tolerance); a design by the barrier passes the independent
checks (python-control poles of the full closed loop, the BMI (5.35) rebuilt from the
returned controllers); the pooled derivatives of ``_blocklmi`` are those of the plain
rank-two terms; bad solver options are rejected by name.
"""

import numpy as np
import pytest

from pssynth.errors import SynthesisInputError
from pssynth.synthesis import _blocklmi as bl
from pssynth.synthesis._smalllmi import _block_derivs
from pssynth.synthesis.algorithms import _decentral as dc
from pssynth.synthesis.algorithms import _dynamic_barrier as db
from pssynth.synthesis.algorithms import algorithm2_3_dynamic as a23
from pssynth.synthesis.algorithms.algorithm1_static import BARRIER_MIN_SIZE, _route
from pssynth.synthesis.testing import random_stabilisable_plant, two_unstable_stations

from .test_algorithm2_3_dynamic import independent_check


def _plant(seed, N=3, n=4, **kw):
    rng = np.random.default_rng(seed)
    return random_stabilisable_plant(rng, [(n, 1, 1)] * N, coupling=0.8, **kw).plant


def _rel(a, b):
    return abs(a - b) / max(abs(a), abs(b))


def test_step0_badly_scaled_is_not_declared_infeasible():
    # states rescaled by up to 10: the feasible Lyapunov matrices are far from the
    # start, where a phase 1 weighted by the objective stalls at tau > 0
    p = _plant(0, N=3, n=6, time_scales=10.0)
    e, cv, ic, br, ib = _both_ccl(p, [1] * p.N)
    assert ic["status"] == "optimal" and ib["status"] == "optimal"
    assert _rel(cv.prob.value, br.prob.value) < 1e-4


def _both_ccl(p, nc, xi_min=None):
    e = a23._prepare(p, nc, None)
    xi = a23._xi_vector(xi_min, p.N)
    cv = a23._build_ccl(e, gamma_weight=0.1, xi_min=xi, margin=1e-6)
    name, opts = dc.resolve_solver(None)
    info_c = dc.solve(cv.prob, name, opts)
    br = db.BarrierCCL(e, gamma_weight=0.1, xi_min=xi, margin=1e-6)
    info_b = br.solve({})
    return e, cv, info_c, br, info_b


@pytest.mark.parametrize("seed,nc,xi_min", [(0, 1, None), (1, 1, None), (2, [1, 0, 2], None),
                                            (3, 1, 1.0)])
def test_step0_subproblem_same_optimum(seed, nc, xi_min):
    p = _plant(seed)
    nc = [nc] * p.N if np.isscalar(nc) else nc
    e, cv, ic, br, ib = _both_ccl(p, nc, xi_min)
    assert ic["status"] == "optimal" and ib["status"] == "optimal"
    assert _rel(cv.prob.value, br.prob.value) < 1e-4
    # the barrier's point is strictly feasible for every named LMI (checked in numpy)
    for L in br.named:
        assert L.check() >= L.margin, L.name
    if xi_min is not None:
        assert all(h.value <= 1.0 / xi_min ** 2 for h in br.gam if h is not None)


@pytest.mark.parametrize("seed", [0, 4])
def test_kstep_same_least_gamma_at_fixed_q(seed):
    p = _plant(seed)
    e, cv, _, _, _ = _both_ccl(p, [1] * p.N)
    Q = a23._values(cv.Y)
    ks_c = a23._build_kstep(e, margin=1e-6)
    ks_b = db.BarrierKStep(e, margin=1e-6)
    name, opts = dc.resolve_solver(None)
    sums = []
    for ks, solve in ((ks_c, lambda ks: dc.solve(ks.prob, name, opts)),
                      (ks_b, lambda ks: ks.prob.solve({}))):
        for i in range(e.N):
            ks.Q[i].value = dc.sym(Q[i])
        ks.wg.value, ks.wt.value = 1.0, 1e-6
        assert solve(ks)["status"] == "optimal"
        sums.append(sum(e.hk[k] * float(ks.gam[k].value) for k in range(e.N) if e.hk[k]))
    assert _rel(*sums) < 1e-4


@pytest.mark.parametrize("k_step", ["least_norm", "max_margin"])
def test_barrier_design_certified_independently(k_step):
    p = _plant(5)
    r = a23.dynamic_output_feedback(p, 1, solver="barrier", k_step=k_step)
    assert r.solver["name"] == "BARRIER" and r.settings["solver"] == "BARRIER"
    independent_check(p, r)
    eigs = r.certificate.lmi_min_eigs
    for name in ("LMI-B in Y (5.45)", "LMI-C in X (5.40)", "BMI (5.35) in K_D at Q = Y*"):
        assert eigs[name] >= r.certificate.margin, name
    # the solver's point of (5.35) is the numpy certificate's (the same K_D and Q)
    assert eigs["BMI (5.35) in K_D at Q = Y*"] == pytest.approx(
        eigs["bmi_5_35 (-max eig)"], rel=1e-6, abs=1e-9)
    if k_step == "max_margin":
        assert max(r.certificate.details["gain_norms_K_i"]) <= 100.0 * (1 + 1e-6)


def test_barrier_design_mixed_orders_small_plant():
    p = two_unstable_stations()
    r = a23.dynamic_output_feedback(p, [1, 0], solver="barrier")
    independent_check(p, r)


def test_default_route_switches_on_size():
    small = _plant(6, N=2, n=3)
    assert a23.dynamic_output_feedback(small, 1).solver["name"] == "CLARABEL"
    big = _plant(6, N=4, n=12)
    e = a23._prepare(big, [1] * 4, None)
    assert a23.lmi_size(e) > BARRIER_MIN_SIZE
    assert _route(None, None, a23.lmi_size(e))[0] == "BARRIER"


def test_unknown_barrier_option_rejected():
    with pytest.raises(SynthesisInputError, match="solver_options"):
        a23.dynamic_output_feedback(_plant(7, N=2, n=3), 1, solver="barrier",
                                    solver_options={"max_iters": 5})


def test_pooled_derivatives_equal_plain_terms():
    rng = np.random.default_rng(0)
    s, p = 9, 3
    M = bl.BlockModel()
    S = M.symmetric(p)
    X = M.matrix(2, 2)
    t = M.scalar()
    blk = M.lmi(4.0 * np.eye(s), "b")
    M.add_sym(blk, S, rng.standard_normal((s, p)), rng.standard_normal((s, p)))
    M.add_matrix(blk, X, rng.standard_normal((s, 2)), rng.standard_normal((s, 2)))
    M.add_scaled_identity(blk, t, range(3))
    blk.add_dense(t, np.diag(rng.random(s)))
    blk.freeze()
    x = 0.05 * rng.standard_normal(M.n)
    G = blk.value(x)
    cf = bl.sla.cho_factor(G, lower=True)
    g0, H0 = _block_derivs(blk, G, cf, M.n)
    pb = bl._Pooled(blk)
    assert np.allclose(pb.value(x), G, atol=1e-12)
    g1, H1 = pb.derivs(G, cf)
    g, H = np.zeros(M.n), np.zeros((M.n, M.n))
    g[pb.loc] = g1
    H[np.ix_(pb.loc, pb.loc)] = H1
    assert np.allclose(g, g0, atol=1e-10) and np.allclose(H, H0, atol=1e-10)
    assert pb.Pu.shape[1] < len(blk.r2_u)          # the pools are smaller


@pytest.mark.slow
def test_barrier_scales_to_n96():
    p = _plant(0, N=8, n=12)
    r = a23.dynamic_output_feedback(p, 1)
    assert r.solver["name"] == "BARRIER"
    independent_check(p, r)
    assert r.timings["total_s"] < 300
