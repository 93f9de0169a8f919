"""The compiled engine (numba) against the NumPy reference: residual, Jacobian and whole
trajectories; its guards (twins checked against their kernels, clear refusals)."""

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pssynth.errors import OptionError
from pssynth.powersys import (BranchTrip, Fault, GeneratorTrip, LoadStep, initialize,
                              simulate, solve_power_flow)
from pssynth.powersys.compiled import plan as cplan
from pssynth.powersys.compiled import twins
from pssynth.powersys.simulation import integrate

from tests.powersys.dyn_helpers import case_pf, model_variants
from tests.powersys.test_models import _fd_jacobian, _mixed_case
from tests.powersys.test_simulation import _LinearDae


def _models(name):
    c = _mixed_case() if name == "mixed" else case_pf(name)[0]
    eq = initialize(c, solve_power_flow(c))
    return eq, model_variants(eq)


def _compiled_eval(model, w):
    cp = cplan.compiled_plan(model)
    assert cp is not None
    ws = cplan.Workspace(cp)
    return ws.raw_residual(w), ws.jacobian_z(w), cp


@pytest.mark.parametrize("name", ["two-area", "kundur", "mixed"])
def test_compiled_residual_and_jacobian_equal_the_numpy_plan(name):
    """Every model (5th order, GENROU with both saturation forms, classical; DC1A, ST1A;
    ZIP loads with all shares; frozen controls; a tripped machine), at random points,
    below the loads' threshold and inside its smoothing band: the compiled residual and
    Jacobian equal the NumPy plan to round-off and the finite-difference Jacobian."""
    eq, models = _models(name)
    rng = np.random.default_rng(3)
    m = models[0]
    points = [np.array(eq.w0) + rng.normal(scale=s, size=len(eq.w0)) for s in (0.03, 0.3)]
    for scale in (0.4, 0.7):
        w = np.array(eq.w0)
        w[m.bus_vr] *= scale
        w[m.bus_vi] *= scale
        points.append(w + rng.normal(scale=0.003, size=len(w)))
    for model in models:
        for w in points:
            r, d, cp = _compiled_eval(model, w)
            np.testing.assert_allclose(r, model.plan.raw_residual(w), rtol=1e-11, atol=1e-11)
            np.testing.assert_allclose(d, model.plan.jacobian_data(w)[:cp.nnz_z],
                                       rtol=1e-11, atol=1e-11)
            J = np.zeros((model.n, model.n))
            J[cp.pat_rows, cp.pat_cols] = d
            Jfd = _fd_jacobian(model, w)[:, :model.n]
            assert np.max(np.abs(J - Jfd) / np.maximum(1.0, np.abs(Jfd))) < 1e-6


_MIXED = {}


def _mixed_eq():
    if "eq" not in _MIXED:
        c = _mixed_case()
        _MIXED["eq"] = initialize(c, solve_power_flow(c))
    return _MIXED["eq"]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1), spread=st.floats(0.0, 0.5),
       vscale=st.floats(0.0, 1.3))
def test_compiled_residual_matches_numpy_at_random_points(seed, spread, vscale):
    """Random points of the mixed model, bus voltages scaled from 0 (a bolted fault) to
    1.3 pu: the compiled residual and Jacobian equal the NumPy plan's."""
    eq = _mixed_eq()
    m = eq.model
    w = np.array(eq.w0) + np.random.default_rng(seed).normal(scale=spread, size=len(eq.w0))
    w[m.bus_vr] *= vscale
    w[m.bus_vi] *= vscale
    w[m.bus_vr] += 1e-3          # |V| > 0 (the exciters' transducer divides by it)
    r, d, cp = _compiled_eval(m, w)
    ref_r = m.plan.raw_residual(w)
    np.testing.assert_allclose(r, ref_r, rtol=1e-10, atol=1e-10 * (1 + np.abs(ref_r).max()))
    ref_d = m.plan.jacobian_data(w)[:cp.nnz_z]
    np.testing.assert_allclose(d, ref_d, rtol=1e-10, atol=1e-10 * (1 + np.abs(ref_d).max()))


def _compare(a, b, pg_tol, omega_tol):
    """Largest differences of two trajectories (machine-base Pg, ω): point by point on
    the same grid, else on a's grid by interpolation away from the event instants (where
    a trajectory holds two points, before and after)."""
    assert a.t_s[-1] == pytest.approx(b.t_s[-1])
    same = a.t_s.size == b.t_s.size and np.allclose(a.t_s, b.t_s, atol=1e-12)
    keep = np.ones(a.t_s.size, dtype=bool)
    if not same:
        ev = np.concatenate([t[1:][np.diff(t) < 1e-12] for t in (a.t_s, b.t_s)])
        keep = np.min(np.abs(a.t_s[:, None] - ev[None, :]), axis=1, initial=1.0) > 1e-3
    for g in a.generators:
        for name, base, tol in (("Pg", "machine", pg_tol), ("omega", "system", omega_tol)):
            qa = a.quantity(f"{g}.{name}", base=base)
            qb = b.quantity(f"{g}.{name}", base=base)
            if not same:
                qb = np.interp(a.t_s, b.t_s, qb)
            assert np.abs(qa - qb)[keep].max() < tol, (g, name)


@pytest.mark.parametrize("name", ["two-area", "kundur"])
def test_compiled_trajectory_equals_the_numpy_one(name):
    """The 30 s fault run: the same steps, and Pg, ω equal to the Newton tolerance; the
    compiled stepper takes the ordinary steps (all but those at the fault, its clearing
    and limit hits and releases)."""
    c, pf = case_pf(name)
    ev = [Fault(bus=c.study.fault_bus, t_on_s=c.study.fault_t_s,
                duration_s=c.study.fault_duration_s)]
    a = simulate(c, pf, events=ev, t_end_s=30.0, engine="numpy")
    b = simulate(c, pf, events=ev, t_end_s=30.0, engine="compiled")
    assert a.stats["engine"] == "numpy" and b.stats["engine"] == "compiled"
    assert b.t_s.size == a.t_s.size and np.allclose(a.t_s, b.t_s, atol=1e-12)
    _compare(a, b, pg_tol=1e-6, omega_tol=1e-8)
    assert b.stats["compiled_steps"] >= 0.95 * b.stats["steps"]
    assert b.stats["limit_switches"] == a.stats["limit_switches"] > 0


def test_compiled_trajectory_with_every_event_equals_the_numpy_one():
    """Fault, branch trip and reclose, load step and generator trip (frozen controls) on
    the mixed model (every kernel and limit kind): compiled = NumPy to the tolerance."""
    c = _mixed_case()
    pf = solve_power_flow(c)
    ev = [Fault(bus=8, t_on_s=0.5, duration_s=0.1), BranchTrip("L7-8b", 1.0, reclose_t_s=1.5),
          LoadStep("L9", t_s=2.0, dp_mw=80.0, dq_mvar=10.0), GeneratorTrip("G3", t_s=3.0)]
    a = simulate(c, pf, events=ev, t_end_s=6.0, engine="numpy")
    b = simulate(c, pf, events=ev, t_end_s=6.0, engine="compiled")
    assert a.events == b.events and len(a.events) == 6
    _compare(a, b, pg_tol=1e-6, omega_tol=1e-8)
    assert b.stats["compiled_steps"] > 0.8 * b.stats["steps"]


@pytest.mark.parametrize("name", ["two-area", "kundur"])
def test_step_control_in_compiled_code_takes_the_same_steps(name):
    """With step control the compiled stepper takes most steps, and the same steps as the
    NumPy engine (estimates, rejections, growth) up to a decision that round-off can tip
    (on two-area one step near 1.35 s differs by 0.4 ms, and the grids stay shifted):
    the trajectories agree well inside the error control's tolerance (rtol 1e-4)."""
    c, pf = case_pf(name)
    ev = [Fault(bus=c.study.fault_bus, t_on_s=1.0, duration_s=0.15)]
    opts = dict(step_control=True, max_step_s=0.05, rtol=1e-4, atol=1e-5)
    a = simulate(c, pf, events=ev, t_end_s=15.0, engine="numpy", **opts)
    b = simulate(c, pf, events=ev, t_end_s=15.0, engine="compiled", **opts)
    assert b.stats["engine"] == "compiled"
    assert b.stats["compiled_steps"] > 0.5 * b.stats["steps"]
    assert abs(b.stats["rejected_steps"] - a.stats["rejected_steps"]) <= 2
    assert abs(b.t_s.size - a.t_s.size) <= 0.02 * a.t_s.size
    _compare(a, b, pg_tol=2e-5, omega_tol=1e-6)     # (atol 1e-5 on the states)


def test_engine_option_is_checked():
    c, pf = case_pf("two-area")
    with pytest.raises(OptionError, match="engine must be one of"):
        simulate(c, pf, t_end_s=0.1, engine="fortran")
    dae = _LinearDae()
    w0 = np.array([1.0, 0.0, 0.4])
    raw = integrate(dae, w0, t_end_s=0.2, step_s=0.05)          # auto: NumPy for it
    assert raw.stats["engine"] == "numpy"
    with pytest.raises(OptionError, match="no evaluation plan"):
        integrate(dae, w0, t_end_s=0.2, step_s=0.05, engine="compiled")


def test_kernel_without_twin_runs_on_numpy_or_is_refused(monkeypatch):
    monkeypatch.delitem(twins.TWINS, "exciter.dc1a")
    c, pf = case_pf("two-area")
    tr = simulate(c, pf, t_end_s=0.2)
    assert tr.stats["engine"] == "numpy"
    with pytest.raises(OptionError, match="no compiled twin"):
        simulate(c, pf, t_end_s=0.2, engine="compiled")


def test_a_twin_that_disagrees_with_its_kernel_is_caught(monkeypatch):
    """A twin reading the wrong parameters (here the load threshold and band swapped)
    is caught when the compiled plan is built, never used."""
    t = twins.TWINS["load.zip"]
    monkeypatch.setitem(twins.TWINS, "load.zip", replace(t, params=("vband", "vth")))
    c = _mixed_case()                   # (the two-area loads are constant impedance)
    m = initialize(c, solve_power_flow(c)).model
    with pytest.raises(AssertionError, match="compiled (residual|Jacobian)"):
        cplan.compiled_plan(m)
