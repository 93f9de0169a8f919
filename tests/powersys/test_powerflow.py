"""Power flow: cross-checks against pandapower, the book's load flow, invariants."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from pssynth import cases
from pssynth.errors import ConvergenceError
from pssynth.powersys.powerflow import solve_power_flow
from tests.helpers.pandapower_bridge import from_pandapower, solve_pandapower, to_pandapower

#: The cross-checks against pandapower (a test extra); the other tests need only pssynth.
needs_pandapower = pytest.mark.skipif(importlib.util.find_spec("pandapower") is None,
                                      reason="pandapower (the test extra) is not installed")


def _compare_with_pandapower(case):
    pf = solve_power_flow(case)
    net, pidx = to_pandapower(case)
    vm, va = solve_pandapower(net)
    order = [pidx[b.number] for b in case.buses]
    np.testing.assert_allclose(pf.v_pu, vm[order], atol=1e-6)
    np.testing.assert_allclose(pf.va_deg, va[order], atol=1e-4)
    return pf


@needs_pandapower
@pytest.mark.parametrize("name", ["two-area", "kundur"])
def test_agrees_with_pandapower(name):
    _compare_with_pandapower(cases.load(name))


@needs_pandapower
def test_agrees_with_pandapower_on_a_shipped_standard_case():
    import pandapower.networks as pn

    net = pn.case9()
    case = from_pandapower(net, "case9")
    pf = solve_power_flow(case)
    vm, va = solve_pandapower(net)
    np.testing.assert_allclose(pf.v_pu, vm, atol=1e-6)
    np.testing.assert_allclose(pf.va_deg - pf.va_deg[0], va - va[0], atol=1e-4)
    # and the other way round, through our own bridge
    _compare_with_pandapower(case)


def test_two_area_base_case_sends_about_400_mw_from_a_to_b():
    pf = solve_power_flow(cases.load("two-area"))
    tie = sum(b["p_from_mw"] for b in pf.branch_flows if b["name"] in ("L7-8a", "L7-8b"))
    assert 380.0 < tie < 440.0


def test_kundur_reproduces_the_book_load_flow():
    """Kundur Example 12.6 load flow, within the rounding of the book."""
    pf = solve_power_flow(cases.load("kundur"))
    book = {"G1": (700, 185, 1.03, 20.2), "G2": (700, 235, 1.01, 10.5),
            "G3": (719, 176, 1.03, -6.8), "G4": (700, 202, 1.01, -17.0)}
    case = pf.case
    for k, g in enumerate(case.generators):
        p, q, v, ang = book[g.name]
        bi = case.bus_index[g.bus]
        assert abs(pf.gen_p_mw[k] - p) < 1.0
        assert abs(pf.gen_q_mvar[k] - q) < 1.0
        assert abs(pf.v_pu[bi] - v) < 5e-3
        assert abs(pf.va_deg[bi] - ang) < 0.15


@pytest.mark.parametrize("name", ["two-area", "kundur"])
def test_power_balance(name):
    pf = solve_power_flow(cases.load(name))
    case = pf.case
    p_load = sum(ld.p_mw for ld in case.loads)
    q_load = sum(ld.q_mvar for ld in case.loads)
    assert pf.gen_p_mw.sum() == pytest.approx(p_load + pf.losses_mw, abs=1e-6)
    # reactive: generation + shunt injection = load + branch reactive losses
    q_branch = sum(b["q_from_mvar"] + b["q_to_mvar"] for b in pf.branch_flows)
    q_shunt = sum(sh.b_mvar * pf.v_pu[case.bus_index[sh.bus]] ** 2 for sh in case.shunts)
    assert pf.gen_q_mvar.sum() + q_shunt == pytest.approx(q_load + q_branch, abs=1e-6)
    # Kirchhoff at every bus: injection equals the sum of branch flows leaving it
    for k, b in enumerate(case.buses):
        out = sum(f["p_from_mw"] for f in pf.branch_flows if f["from"] == b.number)
        out += sum(f["p_to_mw"] for f in pf.branch_flows if f["to"] == b.number)
        out += sum(sh.g_mw * pf.v_pu[k] ** 2 for sh in case.shunts if sh.bus == b.number)
        assert pf.p_inj_pu[k] * case.base_mva == pytest.approx(out, abs=1e-6)


def test_mismatch_history_falls_quadratically():
    pf = solve_power_flow(cases.load("two-area"), flat_start=True)
    h = np.array(pf.mismatch_history)
    assert h[-1] < 1e-10
    # Newton: each of the last steps at least squares the error (with a constant)
    assert h[-1] < 1e-3 * h[-2] or h[-2] < 1e-7


SWEEP_EXPECTED_FAIL = {(0.0, "tie-out"), (1.0, "tie-out")}


@needs_pandapower
@pytest.mark.parametrize("share", cases.LOAD_SHARES)
@pytest.mark.parametrize("topology", ["intact", "tie-out"])
def test_load_sweep_converges_or_fails_clearly(share, topology):
    """All 9 load distributions x {intact, one tie circuit out} of two-area.

    The two extremes with one tie circuit out ask a single 220 km 380 kV circuit to
    carry about 2000 MW; there is no power-flow solution there (pandapower agrees), and
    the failure must be a ConvergenceError naming the bus.
    """
    case = cases.with_load_share(cases.load("two-area"), share)
    if topology == "tie-out":
        case = cases.with_tie_circuit_out(case)
    if (share, topology) in SWEEP_EXPECTED_FAIL:
        with pytest.raises(ConvergenceError, match=r"did not converge.*at bus \d+"):
            solve_power_flow(case)
        from pandapower import LoadflowNotConverged

        net, _ = to_pandapower(case)
        with pytest.raises(LoadflowNotConverged):
            solve_pandapower(net)
    else:
        _compare_with_pandapower(case)
        total = sum(ld.p_mw for ld in case.loads)
        assert total == pytest.approx(4000.0)


def test_q_limits_switch_pv_to_pq():
    from dataclasses import replace

    case = cases.load("two-area")
    gens = tuple(replace(g, q_max_mvar=100.0) if g.name == "G3" else g for g in case.generators)
    case = replace(case, generators=gens)
    pf = solve_power_flow(case, enforce_q_limits=True)
    k = [g.name for g in case.generators].index("G3")
    assert pf.q_limited == ("G3",)
    assert pf.gen_q_mvar[k] == pytest.approx(100.0, abs=1e-6)
    assert pf.v_pu[case.bus_index[3]] < 1.03  # lost its voltage set point
    # with no limits enforced the set point holds
    pf0 = solve_power_flow(case)
    assert pf0.v_pu[case.bus_index[3]] == pytest.approx(1.03)


def test_result_is_frozen():
    pf = solve_power_flow(cases.load("two-area"))
    with pytest.raises(Exception):
        pf.v_pu[0] = 2.0
    with pytest.raises(Exception):
        pf.converged = False
