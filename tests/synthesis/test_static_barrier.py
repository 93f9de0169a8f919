"""Algorithm I by the structured barrier route (``_blocklmi``) against Clarabel.

Truths checked: the two solvers of the same convex problem reach the same optimum of
sum gamma_i (to a stated tolerance); every result passes the numpy certificate
(eigenvalues of the full closed loop, the LMI (5.19) re-evaluated at F_D C_D); the
per-station coordinates of ``local_coordinates`` are a similarity (eigenvalues kept)
under which output gains act identically.
"""

import numpy as np
import pytest

from pssynth.synthesis import _blocklmi as bl
from pssynth.synthesis.algorithms.algorithm1_static import (
    BARRIER_MIN_SIZE, apply_coordinates, local_coordinates, local_feasible,
    static_output_feedback)
from pssynth.synthesis.algorithms.algorithm1_static_multi import (
    static_output_feedback_multi)
from pssynth.synthesis.testing import random_stabilisable_plant


def _plant(seed, N=3, n=5, **kw):
    rng = np.random.default_rng(seed)
    return random_stabilisable_plant(rng, [(n, 1, 1)] * N, coupling=0.8, **kw).plant


def _rel(a, b):
    return abs(a - b) / max(abs(a), abs(b))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_barrier_matches_clarabel_optimum(seed):
    p = _plant(seed)
    rc = static_output_feedback(p, solver="CLARABEL")
    rb = static_output_feedback(p, solver="barrier")
    assert rc.certified and rb.certified
    assert rb.solver["name"] == "BARRIER"
    assert _rel(rc.gamma, rb.gamma) < 1e-4
    # the closed loop with the barrier's gain is stable by its eigenvalues
    F = rb.F
    assert np.max(np.linalg.eigvals(p.A + p.B @ F @ p.C).real) < 0


def test_barrier_with_gain_bounds_and_xi_min():
    p = _plant(3, N=2, n=4)
    kw = dict(gain_bounds=(50.0, 50.0), xi_min=0.05)
    rc = static_output_feedback(p, solver="CLARABEL", **kw)
    rb = static_output_feedback(p, solver="barrier", **kw)
    assert rc.certified and rb.certified
    assert _rel(rc.gamma, rb.gamma) < 1e-4
    lim = np.sqrt(50.0) * 50.0
    assert all(v < lim for v in rb.certificate.details["gain_norms_K_i"])
    assert min(rb.xi) >= 0.05 * (1 - 1e-6)


def test_barrier_binding_gain_bound_is_reported():
    p = _plant(4, N=2, n=4)
    with pytest.raises(Exception) as exc:
        static_output_feedback(p, solver="barrier", gain_bounds=(1e-4, 1.0))
    assert "gain_bounds" in str(exc.value) or getattr(exc.value, "binding", "") in (
        "gain_bounds", "structure")


def test_barrier_multi_model_matches_clarabel():
    p1 = _plant(5, N=2, n=4)
    p2 = type(p1)(A=p1.A + 0.05 * np.diag(np.r_[np.ones(4), -np.ones(4)]), B=p1.B,
                  C=p1.C, partition=p1.partition)
    rc = static_output_feedback_multi([p1, p2], solver="CLARABEL")
    rb = static_output_feedback_multi([p1, p2], solver="barrier")
    assert rc.certified and rb.certified
    assert _rel(rc.gamma, rb.gamma) < 1e-3


def test_given_U_by_barrier():
    # the U of the state-feedback heuristic (from Clarabel), then the output LMI by
    # both routes: the same optimum
    p = _plant(6, N=2, n=4)
    rc = static_output_feedback(p, solver="CLARABEL", U="state_feedback")
    U = np.zeros((p.n, p.q))
    for Ui, sx, sy in zip(rc.variables["U_i"], p.state_slices, p.output_slices):
        U[sx, sy] = Ui
    rb = static_output_feedback(p, solver="barrier", U=U)
    assert rb.certified and rc.certified
    assert _rel(rc.gamma, rb.gamma) < 1e-3


def test_default_route_switches_on_size():
    small = _plant(7, N=2, n=4)
    assert static_output_feedback(small).solver["name"] == "CLARABEL"
    assert BARRIER_MIN_SIZE >= 2 * 8


def test_local_coordinates_are_a_similarity():
    p = _plant(8, N=3, n=5, time_scales=10.0)
    q, Ts = local_coordinates(p)
    ev_p = np.sort_complex(np.linalg.eigvals(p.A))
    ev_q = np.sort_complex(np.linalg.eigvals(q.A))
    assert np.allclose(ev_p, ev_q, atol=1e-8 * max(1.0, np.abs(ev_p).max()))
    # an output gain acts the same on both plants
    F = np.diag(np.random.default_rng(0).standard_normal(3))
    a = np.sort_complex(np.linalg.eigvals(p.A + p.B @ F @ p.C))
    b = np.sort_complex(np.linalg.eigvals(q.A + q.B @ F @ q.C))
    assert np.allclose(a, b, atol=1e-7 * max(1.0, np.abs(a).max()))
    # every station is locally feasible with U = C_D' there
    assert all(local_feasible(q))
    assert np.allclose(apply_coordinates(p, Ts).A, q.A)


def test_local_U_design_certified():
    p = _plant(9, N=3, n=5)
    r = static_output_feedback(p, U="local")
    assert r.certified
    assert np.max(np.linalg.eigvals(p.A + p.B @ r.F @ p.C).real) < 0


def test_block_model_small_sdp_against_analytic():
    # minimise t subject to [[t, 1], [1, x]] > 0, [[2 - x]] > 0:  t > 1/x, x < 2,
    # optimum t = 1/2 at x = 2
    M = bl.BlockModel()
    t = M.scalar(5.0)
    x = M.scalar(1.0)
    b1 = M.lmi(np.array([[0.0, 1.0], [1.0, 0.0]]), "b1")
    M.add_scaled_identity(b1, t, [0])
    M.add_scaled_identity(b1, x, [1])
    b2 = M.lmi(np.array([[2.0]]), "b2")
    M.add_scaled_identity(b2, x, [0], sign=-1.0)
    c = np.zeros(M.n)
    c[t] = 1.0
    sol = bl.solve_model(M, c)
    assert sol.status == "optimal"
    assert abs(sol.x[t] - 0.5) < 1e-5 and abs(sol.x[x] - 2.0) < 1e-4


def test_block_model_reports_infeasible():
    # x > 1 and x < 0
    M = bl.BlockModel()
    x = M.scalar(0.5)
    b1 = M.lmi(np.array([[-1.0]]), "x > 1")
    M.add_scaled_identity(b1, x, [0])
    b2 = M.lmi(np.array([[0.0]]), "x < 0")
    M.add_scaled_identity(b2, x, [0], sign=-1.0)
    sol = bl.solve_model(M, np.zeros(1))
    assert sol.status == "infeasible"
    assert sol.phase1_tau > 0.4


@pytest.mark.slow
def test_barrier_scales_to_n96():
    rng = np.random.default_rng(0)
    p = random_stabilisable_plant(rng, [(12, 1, 1)] * 8, coupling=0.8).plant
    r = static_output_feedback(p)
    assert r.solver["name"] == "BARRIER" and r.certified
    assert r.timings["total_s"] < 300
