"""Time-domain simulation: flat runs, accuracy, power balance, events, limits, errors."""

from types import SimpleNamespace

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from pssynth.errors import CaseDataError, ConvergenceError, OptionError
from pssynth.powersys import (BranchTrip, Fault, GeneratorTrip, LoadStep, PssController,
                              simulate)
from pssynth.powersys.simulation import integrate

from tests.powersys.dyn_helpers import case_pf, fault_run


@pytest.mark.parametrize("name", ["two-area", "kundur"])
def test_flat_run_of_30_s_stays_at_equilibrium(name):
    c, pf = case_pf(name)
    tr = simulate(c, pf, t_end_s=30.0)
    assert tr.t_s[-1] == pytest.approx(30.0)
    assert np.max(np.abs(tr.x - tr.x[0])) < 1e-6
    assert tr.stats["init_f_max"] < 1e-8 and tr.stats["init_g_max"] < 1e-8


class _LinearDae:
    """x' = A x + B y, 0 = y − C x (a test DAE with the solution x(t) = e^{(A+BC)t} x0)."""

    def __init__(self):
        self.A = np.array([[-0.3, 2.0], [-2.0, -0.3]])
        self.B = np.array([[0.0], [0.5]])
        self.C = np.array([[0.4, -0.2]])
        self.nx, self.n = 2, 3
        self.names = ("x1", "x2", "y")
        self.limit_idx = np.zeros(0, dtype=np.int64)
        self.limit_lo = self.limit_hi = np.zeros(0)
        J = np.block([[self.A, self.B], [-self.C, np.eye(1)]])
        self._J = sp.csc_matrix(J)

    def owner(self, k):
        return self.names[k]

    def residual(self, w):
        x, y = w[:2], w[2:3]
        return np.concatenate([self.A @ x + self.B @ y, y - self.C @ x])

    def jacobian(self, w):
        return self._J

    def exact(self, t, x0):
        return sla.expm((self.A + self.B @ self.C) * t) @ x0


def test_trapezoidal_rule_is_second_order_on_a_linear_dae():
    dae = _LinearDae()
    x0 = np.array([1.0, 0.0])
    w0 = np.concatenate([x0, dae.C @ x0])
    errors = []
    for h in (0.1, 0.05, 0.025):
        raw = integrate(dae, w0, t_end_s=4.0, step_s=h, newton_tol=1e-13)
        errors.append(np.max(np.abs(raw.z[-1, :2] - dae.exact(4.0, x0))))
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(3.6 < r < 4.4 for r in ratios), ratios


def test_step_control_keeps_accuracy_with_fewer_steps():
    dae = _LinearDae()
    x0 = np.array([1.0, 0.0])
    w0 = np.concatenate([x0, dae.C @ x0])
    errs, steps = [], []
    for rtol in (1e-4, 1e-6):
        raw = integrate(dae, w0, t_end_s=4.0, step_s=0.01, step_control=True, rtol=rtol,
                        atol=rtol / 100, max_step_s=0.5, newton_tol=1e-13)
        assert raw.t_s[-1] == pytest.approx(4.0)
        errs.append(np.max(np.abs(raw.z[-1, :2] - dae.exact(4.0, x0))))
        steps.append(raw.stats["steps"])
    assert steps[0] < 200 and errs[0] < 5e-3          # fixed 10 ms would take 400 steps
    assert errs[1] < errs[0] / 5 and steps[1] > steps[0]


def _pg_difference(coarse, fine, g):
    # compare on the coarse grid (both contain the event times exactly); at the event
    # times both grids hold a pre- and a post-event point, which interp cannot tell apart
    d = np.abs(coarse[f"{g}.Pg"] - np.interp(coarse.t_s, fine.t_s, fine[f"{g}.Pg"]))
    d[np.isin(np.round(coarse.t_s, 9), [1.0, 1.15])] = 0.0
    return d.max()


def _pg_difference_on(coarse, fine, g, base):
    a, b = coarse.quantity(f"{g}.Pg", base=base), fine.quantity(f"{g}.Pg", base=base)
    d = np.abs(a - np.interp(coarse.t_s, fine.t_s, b))
    d[np.isin(np.round(coarse.t_s, 9), [1.0, 1.15])] = 0.0
    return d.max()


def test_fault_5ms_agrees_with_1ms_in_pg_over_30_s():
    fine = fault_run("two-area", 0.001, 30.0)
    coarse = fault_run("two-area", 0.005, 30.0)
    for g in fine.generators:
        # 1e-3 pu on the generator's own base, the base of the dissertation's ΔPg figures
        # (Figure 5.2: ΔPg of G2 in pu within −0.6…1.0 after the 150 ms fault). On the
        # 100 MVA system base the same difference reads 12.35 times larger (~1.8e-3): it
        # is the trapezoidal rule's global error, largest mid-swing (t ≈ 2.8–3.6 s), not
        # at the switching instants; against a 0.5 ms run it falls 4.1x from 5 to 2.5 ms
        # and 8.1x from 2.5 to 1 ms (h²), in every second of the run alike.
        d = _pg_difference_on(coarse, fine, g, "machine")
        assert d < 1e-3, (g, d)
        d_sys = _pg_difference_on(coarse, fine, g, "system")
        assert d_sys == pytest.approx(d * coarse.generator_mva[g] / coarse.base_mva)
        assert d_sys < 2.5e-3, (g, d_sys)


def test_error_falls_fourfold_when_the_step_halves_on_two_area():
    fine = fault_run("two-area", 0.001, 4.0)
    e5 = _pg_difference(fault_run("two-area", 0.005, 4.0), fine, "G2")
    e25 = _pg_difference(fault_run("two-area", 0.0025, 4.0), fine, "G2")
    # against a 1 ms reference (itself in error by ~(1/2.5)² of e25): ratio ≈ 4–5
    assert 3.0 < e5 / e25 < 6.0, (e5, e25)


def test_power_balance_at_every_step(two_area_fault):
    tr = two_area_fault
    bal = tr["p_gen_total"] - tr["p_load_total"] - tr["losses"]
    assert np.max(np.abs(bal)) < 1e-6
    # and it is not trivially satisfied: the generation moved by several pu
    assert np.ptp(tr["G2.Pg"]) > 5.0


def test_dissertation_fault_shows_decaying_interarea_swing(two_area_fault):
    tr = two_area_fault
    dpg = tr.delta_of("G2.Pg")
    during = (tr.t_s > 1.0) & (tr.t_s < 1.15)
    # bolted fault at bus 6 next to G2: its electrical power collapses
    assert np.max(tr["G2.Pg"][during]) < 0.1 * tr["G2.Pg"][0]
    early = np.ptp(dpg[(tr.t_s > 2) & (tr.t_s < 6)])
    late = np.ptp(dpg[tr.t_s > 25])
    assert early > 1.0 and late < 0.05 * early          # swings, and the swing decays
    # G1/G2 swing against G3/G4 (inter-area): speeds in antiphase in the first seconds
    w = {g: tr[f"{g}.omega"] - tr["G4.omega"] for g in tr.generators}
    seg = (tr.t_s > 1.3) & (tr.t_s < 4)
    assert np.corrcoef(w["G1"][seg], w["G2"][seg])[0, 1] > 0.5
    # stays in synchronism: the angle between the areas stays bounded
    assert np.max(np.abs(tr["G1.delta"] - tr["G3.delta"])) < np.pi / 2


def test_fault_with_impedance_is_milder_than_bolted(two_area_fault):
    c, pf = case_pf("two-area")
    tr = simulate(c, pf, events=[Fault(bus=6, t_on_s=1.0, t_clear_s=1.15, z_pu=0.01j)],
                  t_end_s=2.0)
    during = (tr.t_s > 1.0) & (tr.t_s < 1.15)
    v_bolted = two_area_fault["bus6.v"][(two_area_fault.t_s > 1.0)
                                        & (two_area_fault.t_s < 1.15)]
    assert v_bolted.max() < 1e-3
    assert tr["bus6.v"][during].min() > 10 * v_bolted.max()
    assert tr.events == ("1 s: fault at bus 6 on", "1.15 s: fault at bus 6 cleared")


def test_load_step_lowers_frequency_and_governors_pick_up():
    c, pf = case_pf("two-area")
    tr = simulate(c, pf, events=[LoadStep("L9", t_s=0.5, dp_mw=100.0, dq_mvar=0.0)],
                  t_end_s=20.0)
    assert tr["L9.P"][-1] > tr["L9.P"][0] + 0.5          # +100 MW ≈ +1 pu (V dependent)
    assert tr["G1.omega"][-1] < 1.0 - 1e-4               # droop: a lower frequency
    for g in tr.generators:
        assert tr[f"{g}.gov.pm"][-1] > tr[f"{g}.gov.pm"][0]


def test_generator_trip_and_branch_trip_with_reclose():
    c, pf = case_pf("two-area")
    tr = simulate(c, pf, events=[GeneratorTrip("G4", t_s=0.5)], t_end_s=5.0)
    after = tr.t_s > 0.5
    assert np.max(np.abs(tr["G4.Pg"][after][1:])) < 1e-9
    assert tr["G3.Pg"][-1] > tr["G3.Pg"][0] + 0.5          # the others take the load
    tr2 = simulate(c, pf, events=[BranchTrip("L7-8b", t_s=0.5, reclose_t_s=1.0)],
                   t_end_s=20.0)
    assert len(tr2.events) == 2
    # back to the same operating point (absolute angles may shift together)
    for g in tr2.generators:
        assert abs(tr2[f"{g}.Pg"][-1] - tr2[f"{g}.Pg"][0]) < 0.05
        assert abs(tr2[f"{g}.omega"][-1] - 1.0) < 1e-3
        assert abs((tr2[f"{g}.delta"] - tr2["G1.delta"])[-1]
                   - (tr2[f"{g}.delta"] - tr2["G1.delta"])[0]) < 5e-3


def test_generator_trip_freezes_the_units_controls():
    c, pf = case_pf("two-area")
    k = PssController.lead_lag(tw_s=10.0, k=20.0, t1_s=0.05, t2_s=0.02)
    tr = simulate(c, pf, events=[Fault(bus=7, t_on_s=0.2, duration_s=0.05),
                                 GeneratorTrip("G4", t_s=0.5)],
                  t_end_s=3.0, pss={"G4": k, "G3": k})
    after = tr.t_s >= 0.5
    ctrl = [nm for nm in tr.names[:tr.nx + tr.ny]
            if nm.startswith(("G4.exc.", "G4.gov.", "G4.pss."))]
    assert {"G4.exc.vr", "G4.gov.pm", "G4.pss.xw", "G4.pss.vs"} <= set(ctrl)
    for nm in ctrl:
        v = tr[nm][after]
        assert np.ptp(v) < 1e-12, nm                       # frozen from the trip on
    # they were moving before the trip, and the other units' controls still move
    assert np.ptp(tr["G4.exc.vr"][(tr.t_s > 0.2) & (tr.t_s < 0.5)]) > 1e-3
    assert np.ptp(tr["G3.exc.vr"][after]) > 1e-3 and np.ptp(tr["G3.pss.vs"][after]) > 1e-4
    assert np.max(np.abs(tr["G4.Pg"][after][1:])) < 1e-9
    bal = tr["p_gen_total"] - tr["p_load_total"] - tr["losses"]
    assert np.max(np.abs(bal)) < 1e-6


def test_trajectory_and_linear_model_pickle():
    import pickle

    from pssynth.powersys import linearize

    c, pf = case_pf("two-area")
    tr = simulate(c, pf, events=[Fault(bus=6, t_on_s=0.1, duration_s=0.05)], t_end_s=0.3)
    tr2 = pickle.loads(pickle.dumps(tr))
    np.testing.assert_array_equal(tr2.w, tr.w)
    np.testing.assert_array_equal(tr2["G2.Pg"], tr["G2.Pg"])
    assert tr2.events == tr.events and dict(tr2.stats) == dict(tr.stats)
    assert dict(tr2.generator_mva) == dict(tr.generator_mva) and tr2.base_mva == tr.base_mva
    np.testing.assert_array_equal(tr2.quantity("G2.Pg", base="machine"),
                                  tr.quantity("G2.Pg", base="machine"))
    assert not tr2.w.flags.writeable
    with pytest.raises(TypeError):
        tr2.quantities["x"] = tr2.t_s                      # still read-only
    lin = linearize(c, pf)
    lin2 = pickle.loads(pickle.dumps(lin))
    np.testing.assert_array_equal(lin2.A, lin.A)
    assert lin2.state_names == lin.state_names and dict(lin2.partition) == dict(lin.partition)
    with pytest.raises(TypeError):
        lin2.partition["G9"] = ()


def test_sparse_lu_path_agrees_with_the_dense_one(monkeypatch):
    import pssynth.powersys.integrator_step as step

    c, pf = case_pf("two-area-weak")         # with regulator limits hit and left
    ev = [Fault(bus=6, t_on_s=0.2, duration_s=0.15)]
    dense = simulate(c, pf, events=ev, t_end_s=3.0)
    monkeypatch.setattr(step, "DENSE_MAX", 0)
    sparse = simulate(c, pf, events=ev, t_end_s=3.0)
    assert sparse.t_s.shape == dense.t_s.shape
    assert np.max(np.abs(sparse.w - dense.w)) < 1e-6
    assert dense.stats["limit_switches"] > 0


def test_regulator_limit_holds_without_windup():
    c, pf = case_pf("two-area-weak")
    tr = fault_run("two-area-weak", 0.005, 8.0)
    vr = tr["G2.exc.vr"]
    assert vr.max() <= 1.7 + 1e-7 and vr.min() >= -1.7 - 1e-7
    at_max = np.isclose(vr, 1.7, atol=1e-9)
    assert at_max.sum() > 5                                   # the limit was active
    first = np.flatnonzero(at_max)[0]
    assert np.any(~at_max[first:])                            # and it was left again
    assert tr.stats["limit_switches"] > 0


def test_book_pss_in_the_slot_stabilises_kundur():
    """Kundur Example 12.6: unstable inter-area mode without PSS, damped with the book's PSS."""
    c, pf = case_pf("kundur")
    k = PssController.lead_lag(tw_s=10.0, k=20.0, t1_s=0.05, t2_s=0.02, t3_s=3.0, t4_s=5.4,
                               vs_min=-0.2, vs_max=0.2)
    ev = [Fault(bus=6, t_on_s=1.0, duration_s=0.1)]
    with_pss = simulate(c, pf, events=ev, t_end_s=15.0, pss={g.name: k for g in c.generators})
    without = simulate(c, pf, events=ev, t_end_s=15.0)
    late_with = np.ptp(with_pss["G2.Pg"][with_pss.t_s > 10.0])
    late_without = np.ptp(without["G2.Pg"][without.t_s > 10.0])
    assert late_with < 0.2 * late_without
    vs = with_pss["G2.pss.vs"]
    assert vs.max() <= 0.2 + 1e-7 and vs.min() >= -0.2 - 1e-7


def test_bad_events_raise_case_data_error_and_bad_options_option_error():
    c, pf = case_pf("two-area")
    with pytest.raises(CaseDataError, match="bus"):
        simulate(c, pf, events=[Fault(bus=99, t_on_s=1.0, duration_s=0.1)], t_end_s=2.0)
    with pytest.raises(CaseDataError):
        simulate(c, pf, events=[BranchTrip("nope", 1.0)], t_end_s=2.0)
    with pytest.raises(CaseDataError):
        simulate(c, pf, events=[BranchTrip("T1-5", 0.5)], t_end_s=1.0)   # islands G1
    with pytest.raises(CaseDataError):
        simulate(c, pf, events=["fault"], t_end_s=1.0)
    with pytest.raises(OptionError, match="step_s"):
        simulate(c, pf, step_s=-0.1)
    with pytest.raises(CaseDataError):
        Fault(bus=6, t_on_s=1.0, duration_s=0.1, t_clear_s=1.2)


def test_newton_failure_names_time_equation_and_device():
    c, pf = case_pf("two-area")
    with pytest.raises(ConvergenceError) as info:
        simulate(c, pf, events=[Fault(bus=6, t_on_s=0.5, duration_s=0.1)], t_end_s=1.0,
                 max_newton=1)
    msg = str(info.value)
    assert "t = 0.5" in msg and "equation" in msg and "device" in msg
    part = info.value.partial
    assert part.status == "failed" and part.t_s[-1] <= 0.5 + 1e-12


def test_progress_callback_and_tables(tmp_path, two_area_fault):
    c, pf = case_pf("two-area")
    seen = []
    tr = simulate(c, pf, t_end_s=0.1, progress=seen.append, engine="numpy")
    assert seen[-1] == pytest.approx(0.1) and len(seen) == 20     # after every step
    # compiled: after every block of ordinary steps and every Python step, increasing
    seen = []
    simulate(c, pf, t_end_s=3.0, progress=seen.append, engine="compiled")
    assert seen[-1] == pytest.approx(3.0) and 2 <= len(seen) <= 20
    assert all(b > a for a, b in zip(seen, seen[1:]))
    p = two_area_fault.to_csv(tmp_path / "out.csv")
    import pandas as pd
    df = pd.read_csv(p)
    assert list(df.columns[:4]) == ["t", "G1.Pg", "G1.Qg", "G1.omega"]
    assert {"G4.Vt", "G4.Efd", "G2.delta"} <= set(df.columns)
    assert len(df) == len(two_area_fault.t_s)
    full = tr.to_dataframe(variables=True)
    assert "G2.exc.vr" in full.columns and "bus6.v" in full.columns
    fig = two_area_fault.plot("Pg")
    assert fig.axes[0].get_xlabel() == "time (s)"
    assert "system base" in fig.axes[0].get_ylabel()
    fig = two_area_fault.plot("Pg", base="machine")
    assert "machine base" in fig.axes[0].get_ylabel()
    g2 = c.generator("G2").mva_base
    np.testing.assert_allclose(two_area_fault.delta_of("G2.Pg", base="machine"),
                               two_area_fault.delta_of("G2.Pg") * c.base_mva / g2,
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(two_area_fault.quantity("G2.omega", base="machine"),
                                  two_area_fault["G2.omega"])
    with pytest.raises(OptionError, match="base must be one of"):
        two_area_fault.quantity("G2.Pg", base="kVA")
    with pytest.raises(CaseDataError):
        tr["G9.Pg"]


def _constant_power_two_area(q_p: float = 1.0, v_threshold_pu: float = 0.7):
    from dataclasses import replace

    c, _ = case_pf("two-area")
    loads = tuple(replace(ld, p_z=0.0, p_i=0.0, p_p=1.0, q_z=1.0 - q_p, q_i=0.0, q_p=q_p,
                          v_threshold_pu=v_threshold_pu) for ld in c.loads)
    c = replace(c, name="two-area-constant-power", loads=loads)
    from pssynth.powersys import solve_power_flow
    return c, solve_power_flow(c)


@pytest.mark.parametrize("q_p, bus, duration_s", [(1.0, 8, 0.15), (0.0, 9, 0.1)])
def test_bolted_fault_with_constant_power_loads_completes_with_power_balance(q_p, bus,
                                                                            duration_s):
    """100 % constant-power P loads (and Q constant power or impedance), bolted faults
    that took the load voltages through the P → Z threshold and made Newton fail (at the
    clearing re-solve, resp. at a later threshold crossing) while the conversion had a
    kink."""
    c, pf = _constant_power_two_area(q_p)
    ev = [Fault(bus=bus, t_on_s=1.0, duration_s=duration_s)]
    tr = simulate(c, pf, events=ev, t_end_s=8.0)
    assert tr.status == "completed" and tr.t_s[-1] == pytest.approx(8.0)
    from pssynth.powersys.models.load import THRESHOLD_BAND_PU

    v_load = np.minimum(tr["bus7.v"], tr["bus9.v"])
    assert v_load.min() < 0.7 - THRESHOLD_BAND_PU          # through the conversion
    for ld in c.loads:                # constant power wherever V is above the band
        above = tr[f"bus{ld.bus}.v"] > 0.7 + THRESHOLD_BAND_PU
        assert above.sum() > 100
        np.testing.assert_allclose(tr[f"{ld.name}.P"][above], ld.p_mw / c.base_mva,
                                   rtol=1e-9)
    # power balance at every step, to the accuracy Newton is asked for (its tolerance on
    # voltages times the network admittances sets the mismatch: 1e-10 -> ~1e-9 pu)
    tight = simulate(c, pf, events=ev, t_end_s=8.0, newton_tol=1e-10)
    bal = tight["p_gen_total"] - tight["p_load_total"] - tight["losses"]
    assert np.max(np.abs(bal)) < 1e-6
    assert np.ptp(tight["p_gen_total"]) > 1.0


def test_fault_on_solution_hidden_behind_a_fold_is_found_by_continuation():
    """Constant-power loads down to 0.3 pu: from the pre-fault voltages Newton meets the
    nose of the P characteristic and diverges; the continuation from impedance loads finds
    the faulted solution, and the run completes with its power balance."""
    c, pf = _constant_power_two_area(1.0, v_threshold_pu=0.3)
    # (1e-9: a bolted fault's 1e6 pu admittance puts round-off near 1e-10 in the
    # faulted network's voltages)
    tr = simulate(c, pf, events=[Fault(bus=7, t_on_s=0.5, duration_s=0.2)], t_end_s=3.0,
                  newton_tol=1e-9)
    assert tr.stats["event_continuations"] >= 1
    assert tr["bus7.v"][(tr.t_s > 0.5) & (tr.t_s < 0.7)].max() < 1e-3
    bal = tr["p_gen_total"] - tr["p_load_total"] - tr["losses"]
    assert np.max(np.abs(bal)) < 1e-6


def _andes_kundur_raw(v_threshold_pu=None):
    andes = pytest.importorskip("andes")
    from dataclasses import replace
    from pathlib import Path

    from pssynth.interop import load_any
    from pssynth.powersys import solve_power_flow

    raw = Path(andes.get_case("kundur/kundur.raw"))
    case, _ = load_any(raw, dyr=raw.parent / "kundur_full.dyr")
    if v_threshold_pu is not None:
        case = replace(case, loads=tuple(replace(ld, v_threshold_pu=v_threshold_pu)
                                         for ld in case.loads))
    return case, solve_power_flow(case)


def test_psse_kundur_constant_power_fault_completes():
    """The reported failure: PSS/E Kundur (1575 MW constant power at bus 8), bolted
    fault at bus 8 for 50 ms; the bus voltage recovered to 0.7 pu after clearing, and
    Newton stalled on the kink of the P → Z conversion there."""
    case, pf = _andes_kundur_raw()
    assert all(ld.p_p == 1.0 for ld in case.loads)
    tr = simulate(case, pf, events=[Fault(bus=8, t_on_s=0.5, duration_s=0.05)], t_end_s=5.0)
    after = tr.t_s > 0.56
    assert tr["bus8.v"][after].min() < 0.72 and tr["bus8.v"][-1] > 0.9


def test_loss_of_equilibrium_is_reported_as_such():
    """The same case with constant power kept down to 0.6 pu: bus 8 cannot recover, the
    network Jacobian becomes singular (a fold) and the error says so."""
    case, pf = _andes_kundur_raw(v_threshold_pu=0.6)
    with pytest.raises(ConvergenceError) as info:
        simulate(case, pf, events=[Fault(bus=8, t_on_s=0.5, duration_s=0.05)], t_end_s=5.0)
    msg = str(info.value)
    assert info.value.details["loss_of_equilibrium"]
    assert "loss of equilibrium" in msg and "bus 8" in msg and "singular" in msg
    assert info.value.partial.t_s[-1] > 1.0
