"""The compiled engine at the size of the benchmark systems: the bordered block LU of
the iteration matrix (:mod:`pssynth.powersys.compiled.lu`) against a dense solve, its
dense fallback, and whole trajectories of ``ieee68`` / ``ieee145`` against the NumPy
engine (which factors with SuperLU there)."""

import numpy as np
import pytest

from pssynth import cases
from pssynth.powersys import (BranchTrip, Fault, GeneratorTrip, LoadStep, initialize,
                              simulate, solve_power_flow)
from pssynth.powersys.compiled import lu as clu
from pssynth.powersys.compiled.plan import Workspace, compiled_plan

_EQ = {}


def _eq(name):
    if name not in _EQ:
        c = cases.load(name)
        pf = solve_power_flow(c)
        _EQ[name] = (c, pf, initialize(c, pf))
    return _EQ[name]


def _iteration_matrix(cp, d, h, clamp):
    """[[I − h/2·fx, −h/2·fy], [gx, gy]] with clamped rows z = bound, assembled dense."""
    v = d * np.where(cp.pat_rows < cp.nx, -0.5 * h, 1.0)
    v[clamp[cp.pat_rows]] = 0.0
    A = np.zeros((cp.n, cp.n))
    np.add.at(A, (cp.pat_rows, cp.pat_cols), v)
    A[np.arange(cp.nx), np.arange(cp.nx)] += 1.0
    A[clamp, clamp] = 1.0
    return A


def _setup(name):
    _, _, eq = _eq(name)
    m = eq.model
    cp = compiled_plan(m)
    rng = np.random.default_rng(7)
    w = np.array(eq.w0) + rng.normal(scale=0.02, size=len(eq.w0))
    return m, cp, Workspace(cp).jacobian_z(w), rng


@pytest.mark.parametrize("name", ["ieee68", "ieee145"])
@pytest.mark.parametrize("h", [0.0, 0.005, 0.05])
def test_bordered_lu_solves_the_iteration_matrix(name, h):
    """The bordered factorization (blocks, then the sparse 2 × 2-block Schur complement)
    solves A·x = r to round-off, with and without clamped rows; its layout covers every
    variable once and borders every bus voltage."""
    m, cp, d, rng = _setup(name)
    lay = clu.layout(m, cp)
    assert cp.n > clu.DENSE_MAX
    allv = np.concatenate([lay.border, lay.blk_vars])
    assert np.array_equal(np.sort(allv), np.arange(cp.n))
    assert set(m.bus_vr.tolist()) | set(m.bus_vi.tolist()) <= set(lay.border.tolist())
    assert np.diff(lay.blk_var_o).max() <= clu.BLOCK_MAX
    lu = clu.lu_work(m, cp)
    for clamp_rows in ([], [int(m.limit_idx[0]), int(m.bus_vr[3])]):
        clamp = np.zeros(cp.n, dtype=np.bool_)
        clamp[clamp_rows] = True
        assert clu.factor(cp, lu, d, h, clamp)
        assert lu.mode[0] == clu.MODE_BORDERED
        A = _iteration_matrix(cp, d, h, clamp)
        r = rng.normal(size=cp.n)
        x = r.copy()
        clu.solve(lu, x)
        x_ref = np.linalg.solve(A, r)
        assert np.max(np.abs(A @ x - r)) < 1e-9 * np.max(np.abs(A)) * np.max(np.abs(x))
        assert np.max(np.abs(x - x_ref)) < 1e-8 * max(1.0, np.max(np.abs(x_ref)))


def test_a_device_block_singular_on_its_own_falls_back_to_the_dense_lu():
    """A device row that only couples to the network (its block of D is singular, the
    whole matrix is not) makes the factorization take the dense route, which solves."""
    m, cp, d, rng = _setup("ieee68")
    lay = clu.layout(m, cp)
    # an algebraic device variable whose equation reads the network (a stator current)
    row = next(int(r) for r in lay.blk_vars if r >= cp.nx
               and np.any((cp.pat_rows == r) & (lay.ent_kind == 1)))
    d = d.copy()
    in_row = cp.pat_rows == row
    d[in_row & (lay.ent_kind == 0)] = 0.0                 # its entries in D_0
    to_border = in_row & (lay.ent_kind == 1)
    assert to_border.any()
    d[to_border] += 1.0
    lu = clu.lu_work(m, cp)
    clamp = np.zeros(cp.n, dtype=np.bool_)
    assert clu.factor(cp, lu, d, 0.005, clamp)
    assert lu.mode[0] == clu.MODE_DENSE
    A = _iteration_matrix(cp, d, 0.005, clamp)
    r = rng.normal(size=cp.n)
    x = r.copy()
    clu.solve(lu, x)
    np.testing.assert_allclose(x, np.linalg.solve(A, r), rtol=1e-8, atol=1e-10)


def _fault_runs(name, t_end):
    c, pf, _ = _eq(name)
    st = c.study
    ev = [Fault(bus=st.fault_bus, t_on_s=st.fault_t_s, duration_s=st.fault_duration_s)]
    return [simulate(c, pf, events=ev, t_end_s=t_end, engine=e)
            for e in ("compiled", "numpy")]


def _max_difference(a, b, t_grid):
    worst = {}
    for q in ("omega", "delta", "Vt", "Efd", "Pg"):
        keys = [k for k in a.quantities if k.endswith("." + q)]
        worst[q] = max(np.max(np.abs(np.interp(t_grid, a.t_s, a.quantities[k])
                                     - np.interp(t_grid, b.t_s, b.quantities[k])))
                       for k in keys)
    return worst


def _check_equal(a, b, t_end):
    assert a.stats["engine"] == "compiled" and a.stats["compiled_steps"] > 0.4 * a.stats["steps"]
    assert b.stats["engine"] == "numpy"
    worst = _max_difference(a, b, np.arange(0.0, t_end, 0.01))
    # both engines solve every step to the Newton tolerance 1e-8; angles and speeds
    # agree to 1e-7, exciter outputs (gains of 200-400) to 1e-5
    assert worst["omega"] < 1e-8 and worst["delta"] < 1e-6, worst
    assert worst["Vt"] < 1e-6 and worst["Efd"] < 1e-4 and worst["Pg"] < 1e-4, worst


def test_compiled_engine_on_ieee68_equals_the_numpy_engine():
    """``ieee68`` (312 equations, bordered LU) through the case's study fault: the same
    trajectory as the NumPy engine (SuperLU) on a 10 ms grid over 10 s."""
    a, b = _fault_runs("ieee68", 10.0)
    _check_equal(a, b, 10.0)


def test_compiled_engine_on_ieee68_holds_the_equilibrium():
    """Without a disturbance the compiled run stays at the initial point and its power
    balances at every sample: generation = load + losses."""
    c, pf, eq = _eq("ieee68")
    tr = simulate(c, pf, t_end_s=2.0, engine="compiled")
    assert tr.stats["engine"] == "compiled"
    assert eq.g_max < 1e-8 and eq.f_max < 1e-8
    assert np.max(np.abs(tr.w - tr.w[0])) < 1e-9
    q = tr.quantities
    balance = q["p_gen_total"] - q["p_load_total"] - q["losses"]
    assert np.max(np.abs(balance)) < 1e-8


def test_compiled_engine_on_ieee145_equals_the_numpy_engine():
    """``ieee145`` (543 equations, its exciters chattering between their limits after
    the fault): the same trajectory as the NumPy engine over 5 s."""
    a, b = _fault_runs("ieee145", 5.0)
    _check_equal(a, b, 5.0)


def test_compiled_engine_on_ieee68_with_every_event_and_step_control():
    """Branch trip and reclose, load step, generator trip (frozen controls: identity rows
    in its device block) on ieee68, fixed step and with step control: the bordered
    factorization gives the NumPy engine's trajectory."""
    c, pf, _ = _eq("ieee68")
    tie = c.study.tie_circuits[0]
    load = c.study.sweep_loads[0]
    ev = [BranchTrip(tie, 0.2, reclose_t_s=0.6), LoadStep(load, t_s=0.8, dp_mw=50.0,
                                                          dq_mvar=10.0),
          GeneratorTrip("G16", t_s=1.2)]
    for opts in ({}, dict(step_control=True, max_step_s=0.05)):
        a, b = (simulate(c, pf, events=ev, t_end_s=3.0, engine=e, **opts)
                for e in ("compiled", "numpy"))
        assert a.events == b.events and len(a.events) == 4
        assert a.stats["engine"] == "compiled" and a.stats["compiled_steps"] > 0
        worst = _max_difference(a, b, np.arange(0.0, 3.0, 0.01))
        assert worst["omega"] < 1e-8 and worst["delta"] < 1e-6, (opts, worst)
        assert worst["Pg"] < 1e-4 and worst["Vt"] < 1e-6, (opts, worst)
