"""H-inf / H2 synthesis (Lemma 4.2, Theorem 4.2) against Riccati references.

Reference for output feedback: bisection on the existence of a Riccati (Glover-Doyle,
Slycot SB10FD) controller whose closed loop is verified to have ||T_zw||_inf <= gamma
(python-control's hinfsyn returns a suboptimal gamma from a 1e100 start, so it is not
used as "the optimum"). Reference for state feedback: bisection on the solvability of
the H-inf state-feedback ARE (Hamiltonian without imaginary-axis eigenvalues,
stabilising X >= 0). The LMI gamma must lie within 1 % above the reference optimum and
never below it by more than the bisection tolerance, and the independently computed
closed-loop norm must not exceed the returned gamma by more than 1e-6 (relative).

Plant class (documented restriction): regular plants (D12 = [0; I], D21 = [0, I],
D11 = 0, D22 = 0) with reference optimum gamma* <= 50. Plants with a nearly
uncontrollable or unobservable mode (gamma* in the hundreds or more) make cond(P_cl)
exceed ~1e6 and the controller LMI (4.26) numerically unreliable with Clarabel; such
designs come back NOT certified rather than wrong (see test_ill_conditioned_not_success).
"""

from __future__ import annotations

import dataclasses
import warnings

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from pssynth.errors import InfeasibleError, SynthesisInputError
from pssynth.synthesis.certify import closed_loop, state_feedback_plant
from pssynth.synthesis.hinf import (h2_sf_riccati, h2_state_feedback,
                                    hinf_optimum_riccati, hinf_output_feedback,
                                    hinf_sf_optimum_riccati, hinf_state_feedback,
                                    hinfsyn_riccati)
from pssynth.synthesis.norms import h2_norm, hinf_norm, spectral_abscissa
from pssynth.synthesis.plant import GeneralizedPlant
from pssynth.synthesis.results import SynthesisResult

from tests.synthesis._plants import random_plant

warnings.filterwarnings("ignore", message="Solution may be inaccurate")

GAMMA_MAX = 50.0
REL = 0.01          # LMI gamma within 1 % of the Riccati optimum
NORM_TOL = 1e-6     # closed-loop norm <= gamma (1 + NORM_TOL)

HYP = settings(max_examples=50, deadline=None, derandomize=True,
               suppress_health_check=[HealthCheck.filter_too_much,
                                      HealthCheck.too_slow])


def _claims_hold(r, cl):
    """Whatever the reference says: a certified result's claims are true."""
    if r.certified:
        assert spectral_abscissa(cl[0]) < 0
        assert hinf_norm(cl) <= r.gamma * (1 + NORM_TOL)


def _reference(fn, g, rtol):
    """The Riccati optimum, or None where the Riccati reference itself cannot decide
    (no gamma up to 4^60 passes its residual/definiteness tests: a nearly uncontrollable
    or unobservable mode makes the CARE solution numerically meaningless)."""
    try:
        return fn(g, rtol=rtol)
    except InfeasibleError:
        return None


def _check_of(g: GeneralizedPlant):
    gopt = _reference(hinf_optimum_riccati, g, 1e-5)
    if gopt is None or gopt > GAMMA_MAX:      # outside the compared class: claims only
        try:
            r = hinf_output_feedback(g, raise_on_failure=False)
        except (InfeasibleError, SynthesisInputError):
            r = None                                   # refused: a typed error is fine
        if r is not None and r.controller is not None:
            _claims_hold(r, closed_loop(g, r.controller))
        assume(False)
    r = hinf_output_feedback(g)
    assert r.certified, r.certificate.reasons
    assert r.success
    # direction-aware: the LMI cannot beat the true optimum (bisection tol 1e-5)
    assert r.gamma >= gopt * (1 - 2e-5)
    assert r.gamma <= gopt * (1 + REL)
    cl = closed_loop(g, r.controller)
    assert spectral_abscissa(cl[0]) < 0
    assert hinf_norm(cl) <= r.gamma * (1 + NORM_TOL)
    return r


def _check_sf(g: GeneralizedPlant):
    gopt = _reference(hinf_sf_optimum_riccati, g, 1e-6)
    if gopt is None or gopt > GAMMA_MAX:
        try:
            r = hinf_state_feedback(g, raise_on_failure=False)
        except (InfeasibleError, SynthesisInputError):
            r = None
        if r is not None and r.controller is not None:
            _claims_hold(r, closed_loop(state_feedback_plant(g), r.controller))
        assume(False)
    r = hinf_state_feedback(g)
    assert r.certified, r.certificate.reasons
    assert gopt * (1 - 1e-5) <= r.gamma <= gopt * (1 + REL)
    cl = closed_loop(state_feedback_plant(g), r.controller)
    assert hinf_norm(cl) <= r.gamma * (1 + NORM_TOL)
    return r


@HYP
@given(n=st.integers(2, 6), nu=st.integers(1, 2), ny=st.integers(1, 2),
       seed=st.integers(0, 10 ** 6))
def test_output_feedback_matches_riccati_small(n, nu, ny, seed):
    _check_of(random_plant(n, seed, nu=nu, ny=ny))


@HYP
@given(n=st.integers(2, 10), nu=st.integers(1, 3), seed=st.integers(0, 10 ** 6))
def test_state_feedback_matches_riccati_small(n, nu, seed):
    _check_sf(random_plant(n, seed, nu=nu))


@pytest.mark.slow
@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(n=st.integers(10, 40), seed=st.integers(0, 10 ** 6))
# n = 37, seed 45014 ended 1.25 % above the optimum: the controller LMI (4.26) failed
# (Clarabel NumericalError, cond(P_cl) ~ 1e7) at back-offs 0.2 % and 0.5 %; the
# refined back-off now lands at 0.92 % (measured, one thread)
@example(n=37, seed=45014)
def test_output_feedback_matches_riccati_large(n, seed):
    _check_of(random_plant(n, seed, nu=2, ny=2))


@pytest.mark.slow
@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(n=st.integers(10, 40), seed=st.integers(0, 10 ** 6))
def test_state_feedback_matches_riccati_large(n, seed):
    _check_sf(random_plant(n, seed, nu=2))


def test_h2_state_feedback_matches_riccati():
    for seed in range(5):
        g = random_plant(5, seed, nu=2)
        g = g.with_matrices(D21=np.zeros((g.ny, g.nw)))
        _, h2opt = h2_sf_riccati(g)
        r = h2_state_feedback(g)
        assert r.certified, r.certificate.reasons
        assert h2opt * (1 - 1e-6) <= r.gamma <= h2opt * (1 + REL)
        cl = closed_loop(state_feedback_plant(g), r.controller)
        assert h2_norm(cl) <= r.gamma * (1 + 1e-5)


def test_alpha_degree_of_stability():
    g = random_plant(4, 7, nu=2, ny=2)
    alpha = 0.5
    r = hinf_state_feedback(g, alpha=alpha)
    assert r.certified
    cl = closed_loop(state_feedback_plant(g), r.controller)
    assert spectral_abscissa(cl[0]) < -alpha
    r2 = hinf_output_feedback(g, alpha=alpha)
    assert r2.certified
    assert spectral_abscissa(closed_loop(g, r2.controller)[0]) < -alpha
    # the shifted problem is harder: gamma can only grow
    assert r2.gamma >= hinf_output_feedback(g).bounds["gamma_min_lmi"] * (1 - 1e-4)


def test_fixed_gamma_feasible_and_below_optimum_raises():
    g = random_plant(4, 11)
    gopt = hinf_optimum_riccati(g)
    r = hinf_output_feedback(g, gamma=1.05 * gopt)
    assert r.certified and r.gamma == pytest.approx(1.05 * gopt)
    with pytest.raises(InfeasibleError) as ei:
        hinf_output_feedback(g, gamma=0.9 * gopt)
    assert ei.value.status is not None and ei.value.binding
    gs = hinf_sf_optimum_riccati(g)
    with pytest.raises(InfeasibleError):
        hinf_state_feedback(g, gamma=0.9 * gs)
    res = hinf_state_feedback(g, gamma=0.9 * gs, raise_on_failure=False)
    assert not res.success and res.controller is None and "infeasible" in res.message


def test_unstabilisable_plant_rejected_before_solve():
    # mode at +1 not reachable from u
    A = np.diag([1.0, -2.0])
    g = GeneralizedPlant(A, B1=[[1.0], [1.0]], B2=[[0.0], [1.0]],
                         C1=[[1.0, 1.0], [0.0, 0.0]], C2=[[1.0, 1.0]],
                         D12=[[0.0], [1.0]], D21=[[1.0]])
    for f in (hinf_state_feedback, hinf_output_feedback, h2_state_feedback):
        with pytest.raises(SynthesisInputError, match="not stabilisable"):
            f(g)


def test_undetectable_plant_rejected_before_solve():
    A = np.diag([1.0, -2.0])
    g = GeneralizedPlant(A, B1=[[1.0, 0.0], [1.0, 0.0]], B2=[[1.0], [1.0]],
                         C1=[[1.0, 1.0], [0.0, 0.0]], C2=[[0.0, 1.0]],
                         D12=[[0.0], [1.0]], D21=[[0.0, 1.0]])
    with pytest.raises(SynthesisInputError, match="not detectable"):
        hinf_output_feedback(g)
    hinf_state_feedback(g)   # state feedback only needs stabilisability


def test_bad_inputs():
    g = random_plant(3, 1)
    with pytest.raises(SynthesisInputError):
        hinf_output_feedback(g, gamma=-1.0)
    with pytest.raises(SynthesisInputError):
        hinf_output_feedback(g, gamma=float("nan"))
    with pytest.raises(SynthesisInputError, match="solver"):
        hinf_state_feedback(g, solver="nosuchsolver")
    with pytest.raises(SynthesisInputError):
        hinf_state_feedback("not a plant")
    with pytest.raises(SynthesisInputError, match="D22"):
        hinf_output_feedback(g.with_matrices(D22=np.ones((g.ny, g.nu))))


def test_scs_solver_selectable():
    g = random_plant(3, 5)
    r = hinf_state_feedback(g, solver="scs", solver_options={"eps_abs": 1e-7,
                                                             "eps_rel": 1e-7})
    assert r.solver["name"] == "SCS"
    # SCS is less accurate than Clarabel, and on this plant still certified within REL
    # of the Riccati optimum; the independent closed-loop norm backs the certificate
    assert r.certified and r.success, r.certificate.reasons
    gopt = hinf_sf_optimum_riccati(g, rtol=1e-6)
    assert gopt * (1 - 1e-5) <= r.gamma <= gopt * (1 + REL)
    cl = closed_loop(state_feedback_plant(g), r.controller)
    assert hinf_norm(cl) <= r.gamma * (1 + NORM_TOL)


def test_riccati_wrapper_checks_closed_loop():
    g = random_plant(5, 3, nu=2, ny=2)
    gopt = hinf_optimum_riccati(g)
    r = hinfsyn_riccati(g)
    assert r.certified
    assert r.gamma == pytest.approx(gopt * 1.01, rel=1e-3)
    assert hinf_norm(closed_loop(g, r.controller)) <= r.gamma * (1 + 1e-5)
    r2 = hinfsyn_riccati(g, gamma=2 * gopt)
    assert r2.certified
    with pytest.raises(InfeasibleError):
        hinfsyn_riccati(g, gamma=0.5 * gopt)
    r3 = hinfsyn_riccati(g, method="hinfsyn")
    # hinfsyn's gamma is suboptimal: never below the optimum
    assert r3.gamma >= gopt * (1 - 1e-4)


def test_structured_and_orthonormal_nullspace_agree():
    g = random_plant(4, 21, nu=2, ny=2)
    a = hinf_output_feedback(g, nullspace="structured")
    b = hinf_output_feedback(g, nullspace="orthonormal")
    assert a.certified and b.certified
    assert a.gamma == pytest.approx(b.gamma, rel=2e-3)


def test_result_json_roundtrip(tmp_path):
    g = random_plant(3, 2)
    r = hinf_output_feedback(g)
    path = tmp_path / "design.json"
    r.save(path)
    r2 = SynthesisResult.load(path)
    assert type(r2) is type(r)
    assert r2.gamma == r.gamma and r2.certified == r.certified
    np.testing.assert_array_equal(r2.controller.A, r.controller.A)
    assert r2.certificate.lmi_min_eigs == r.certificate.lmi_min_eigs
    assert r2.timings["compile_s"] == r.timings["compile_s"]
    assert r2.iterations == r.iterations
    np.testing.assert_array_equal(r2.variables["X"], r.variables["X"])
    assert list(tmp_path.iterdir()) == [path]   # no temp files left


# ---------------------------------------------------------------- inexact solver paths

def _is_phase1(prob):
    """The gamma minimisation: no parameters, objective = the variable named gamma."""
    obj = prob.objective.expr
    return (not prob.parameters() and isinstance(obj, cp.Variable)
            and obj.name() == "gamma")


def _inexact_phase1(monkeypatch, factor):
    """Let the real phase-1 solve run, then report it as Clarabel's "AlmostSolved" at a
    gamma ``factor`` times the one found (factor > 1: not tight; < 1: infeasible)."""
    from pssynth.synthesis.lmi import CompiledProblem
    real = CompiledProblem.solve

    def solve(self, values=None, **kw):
        info = real(self, values, **kw)
        if _is_phase1(self.problem) and info.ok:
            g = self.problem.objective.expr
            g.value = np.array(factor * float(g.value))
            info = dataclasses.replace(info, status=cp.OPTIMAL_INACCURATE)
        return info
    monkeypatch.setattr(CompiledProblem, "solve", solve)


@pytest.mark.parametrize("factor", [1.03, 0.97])
def test_inexact_phase1_gamma_is_tightened(monkeypatch, tmp_path, factor):
    # before the fix the inexact phase-1 gamma was used as is: 3 % above the optimum,
    # or (0.97) every back-off below the optimum and the design failed
    g = random_plant(6, 4, nu=2, ny=2)
    gopt = hinf_optimum_riccati(g)
    _inexact_phase1(monkeypatch, factor)
    r = hinf_output_feedback(g)
    assert r.certified, r.certificate.reasons
    assert gopt * (1 - 2e-5) <= r.gamma <= gopt * (1 + REL)
    assert hinf_norm(closed_loop(g, r.controller)) <= r.gamma * (1 + NORM_TOL)
    phases = [it["phase"] for it in r.iterations]
    assert phases[0] == "minimise gamma (X, Y bounded)"
    assert r.iterations[0]["status"] == cp.OPTIMAL_INACCURATE
    tight = [it for it in r.iterations if it["phase"].startswith("tighten gamma")]
    assert len(tight) >= 2 and any(it["feasible"] for it in tight)
    assert any(not it["feasible"] for it in tight)
    r.save(tmp_path / "r.json")           # the extra log fields stay serialisable
    assert SynthesisResult.load(tmp_path / "r.json").iterations == r.iterations
    # state feedback takes the same route
    gs = hinf_sf_optimum_riccati(g)
    rs = hinf_state_feedback(g)
    assert rs.certified
    assert gs * (1 - 1e-5) <= rs.gamma <= gs * (1 + REL)
    assert any(it["phase"].startswith("tighten gamma") for it in rs.iterations)


def test_exact_phase1_not_tightened():
    g = random_plant(5, 1, nu=2, ny=2)      # Clarabel solves its phase 1 exactly
    r = hinf_output_feedback(g)
    assert r.certified and r.iterations[0]["status"] == cp.OPTIMAL
    assert not any(it["phase"].startswith("tighten") for it in r.iterations)


def test_backoff_refined_after_downstream_failure(monkeypatch):
    # the controller LMI (4.26) fails below 0.6 % above the optimum (as Clarabel's
    # inexact solves with cond(P_cl) ~ 1e7 can): the 2.5x back-off steps 0.2 % ->
    # 0.5 % -> 1.25 % overshot the 1 % before the refined step
    import pssynth.synthesis.hinf as H
    g = random_plant(6, 4, nu=2, ny=2)
    gopt = hinf_optimum_riccati(g)
    real = H._controller_lmi

    def controller_lmi(gg, A, P, gamma, *a, **kw):
        info, Km, val, orig = real(gg, A, P, gamma, *a, **kw)
        if gamma < 1.006 * gopt:
            return dataclasses.replace(info, status="solver_error: injected"), \
                None, None, None
        return info, Km, val, orig
    monkeypatch.setattr(H, "_controller_lmi", controller_lmi)
    r = hinf_output_feedback(g)
    assert r.certified, r.certificate.reasons
    assert 1.006 * gopt <= r.gamma <= gopt * (1 + REL)
    assert any(it["phase"].endswith("refined back-off") for it in r.iterations)
    assert hinf_norm(closed_loop(g, r.controller)) <= r.gamma * (1 + NORM_TOL)
