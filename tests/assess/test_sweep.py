"""Scenarios and sweeps: records, indices against the stored trajectories, ratios,
failures kept with their reasons, save/load, local processes against Dask."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pssynth import cases
from pssynth.assess.design import Design
from pssynth.assess.scenarios import (Disturbance, Scenario, base_scenario,
                                      standard_sweep)
from pssynth.assess.sweep import NO_PSS, SweepResult, add_ratios, evaluate
from pssynth.powersys.models.pss import PssController

T_END = 3.0  # short runs keep the default tests fast; the indices are over [t_fault, T_END]


@pytest.fixture(scope="module")
def case():
    return cases.load("two-area")


@pytest.fixture(scope="module")
def design():
    k = {g: PssController.lead_lag(tw_s=1.4, k=-2.0, t1_s=0.154, t2_s=0.033)
         for g in ("G1", "G2", "G3", "G4")}
    return Design(method="manual", case="two-area", controllers=k, label="K-2",
                  parameters={g: {"K": -2.0, "T1_s": 0.154, "T2_s": 0.033, "Tw_s": 1.4}
                              for g in k})


@pytest.fixture(scope="module")
def sweep(case, design):
    sc = standard_sweep(case, shares=[0.0, 0.125, 0.75], topologies=["tie-out"])
    return evaluate(case, [design], sc, t_end_s=T_END, executor="serial",
                    keep_trajectories="all")


def test_standard_sweep_is_nine_shares_by_two_topologies(case):
    sc = standard_sweep(case)
    assert len(sc) == 18 and len(set(sc)) == 18
    assert {s.topology for s in sc} == {"intact", "tie-out"}
    assert sorted({s.load_share for s in sc}) == list(cases.LOAD_SHARES)
    d = sc[0].disturbance
    assert (d.kind, d.bus, d.t_s, d.duration_s) == ("fault", 6, 1.0, 0.15)
    tie = sc[-1].apply(case)
    out = {ln.name for ln in tie.lines if not ln.in_service}
    assert out == set(case.study.tie_circuits)
    b = base_scenario(case)
    assert b.is_base and b.apply(case) is case
    with pytest.raises(ValueError):
        Scenario(disturbance=d, load_share=1.5)
    with pytest.raises(ValueError):
        Disturbance(kind="fault")


def test_every_pair_is_a_row_and_base_point_added(sweep):
    t = sweep.table
    assert len(t) == 4 * 2                       # (3 scenarios + base) × (no PSS + K3)
    assert set(t["design"]) == {NO_PSS, "K-2"}
    assert t["is_base"].sum() == 2
    assert sweep.settings["base_point"]["scenario"] == "base/intact"
    assert sweep.settings["baseline"] == NO_PSS


def test_failing_scenarios_are_kept_with_their_reason(sweep):
    t = sweep.table.set_index(["scenario", "design"])
    for d in (NO_PSS, "K-2"):
        r = t.loc[("share=0/tie-out", d)]
        assert r["status"] == "pf-diverged" and "did not converge" in r["reason"]
        assert np.isnan(r["I_Pg"]) and np.isnan(r["IN_Pg"])
        r = t.loc[("share=0.125/tie-out", d)]
        assert r["status"] == "no-equilibrium" and "governor" in r["reason"]
        assert np.isnan(r["min_damping"])


def _index(t, x, t0):
    # independent recomputation with np.trapezoid over [t0, end], reference the first
    # (equilibrium) sample; the repeated event times are intervals of width 0
    m = t >= t0
    return float(np.trapezoid(np.abs(x[m] - x[0]), t[m]))


def test_indices_equal_recomputation_from_stored_trajectories(sweep, case):
    t = sweep.table
    t0 = case.study.fault_t_s
    for scen in ("base/intact", "share=0.75/tie-out"):
        for d in (NO_PSS, "K-2"):
            row = t[(t["scenario"] == scen) & (t["design"] == d)].iloc[0]
            assert row["status"] == "ok", row["reason"]
            tr = sweep.trajectory(scen, d)
            tt = tr["t_s"].to_numpy()
            for q in ("Pg", "Vt", "Efd"):
                ref = sum(_index(tt, tr[f"{g}.{q}"].to_numpy(), t0)
                          for g in ("G1", "G2", "G3", "G4"))
                assert row[f"I_{q}"] == pytest.approx(ref, rel=1e-9)
            pg = tr["G2.Pg"].to_numpy()
            tc = t0 + case.study.fault_duration_s
            k = np.flatnonzero(tt == tc)[-1]
            win = (tt >= tc) & (tt <= tc + 1.5)
            win[:k] = False
            assert row["peak_dPg"] == pytest.approx(np.max(np.abs(pg[win] - pg[0])))
            assert row["peak_dPg"] < 0.9 * abs(pg[0])    # not the faulted-network sample
    # IR (5.23) and IN (5.52) are the ratios of the table's own indices
    key = t.set_index(["scenario", "design"])
    for q in ("Pg", "Vt", "Efd"):
        a = key.loc[("share=0.75/tie-out", "K-2"), f"I_{q}"]
        assert key.loc[("share=0.75/tie-out", "K-2"), f"IR_{q}"] == pytest.approx(
            a / key.loc[("share=0.75/tie-out", NO_PSS), f"I_{q}"])
        assert key.loc[("share=0.75/tie-out", "K-2"), f"IN_{q}"] == pytest.approx(
            a / key.loc[("base/intact", "K-2"), f"I_{q}"])
        assert key.loc[("base/intact", "K-2"), f"IN_{q}"] == 1.0
    # the design damps: a stronger PSS beats no PSS on I_Pg at the base point
    assert key.loc[("base/intact", "K-2"), "IR_Pg"] < 1.0
    assert key.loc[("base/intact", "K-2"), "min_damping"] > key.loc[("base/intact", NO_PSS),
                                                                    "min_damping"]


def test_ratios_are_nan_when_the_reference_failed():
    t = pd.DataFrame({
        "scenario": ["b", "b", "s", "s"], "design": ["none", "x", "none", "x"],
        "is_base": [True, True, False, False], "status": ["ok", "ok", "sim-failed", "ok"],
        "I_Pg": [2.0, 1.0, np.nan, 3.0], "I_Vt": [1.0, 1.0, 1.0, 1.0],
        "I_Efd": [1.0, 2.0, 4.0, 4.0]})
    r = add_ratios(t, "none").set_index(["scenario", "design"])
    assert r.loc[("b", "x"), "IR_Pg"] == 0.5
    assert np.isnan(r.loc[("s", "x"), "IR_Pg"])           # baseline failed there
    assert np.isnan(r.loc[("s", "x"), "IR_Efd"])
    assert r.loc[("s", "x"), "IN_Efd"] == 2.0
    assert np.isnan(r.loc[("s", "none"), "IN_Efd"])       # its own run failed


def test_save_load_round_trip(sweep, tmp_path):
    d = sweep.save(tmp_path / "res")
    for f in ("results.csv", "results.parquet", "settings.json", "trajectories.csv",
              "case.toml"):
        assert (d / f).exists(), f
    back = SweepResult.load(d)
    pd.testing.assert_frame_equal(back.table, sweep.table)
    pd.testing.assert_frame_equal(back.trajectories, sweep.trajectories, check_exact=False,
                                  rtol=1e-9)
    assert back.settings["scenarios"] == sweep.settings["scenarios"]
    assert [x.name for x in back.designs] == ["K-2"]
    assert back.case.name == sweep.case.name
    (d / "results.parquet").unlink()                      # the CSV alone reloads too
    csv = SweepResult.load(d).table
    pd.testing.assert_frame_equal(csv, sweep.table, check_dtype=False)
    with pytest.raises(ValueError):
        SweepResult.load(tmp_path / "nothing-here")


_TIMING = ["wall_s", "cpu_s", "worker_pid"]


def test_dask_local_cluster_gives_the_local_table(case, design):
    distributed = pytest.importorskip("distributed")
    sc = [base_scenario(case), Scenario(disturbance=Disturbance.standard(case),
                                        load_share=0.75, topology="tie-out")]
    kw = dict(t_end_s=2.0, keep_trajectories="none")
    local = evaluate(case, [design], sc, executor="processes", workers=2, **kw)
    with distributed.LocalCluster(n_workers=2, processes=False, threads_per_worker=1,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = evaluate(case, [design], sc, executor=client, **kw)
        address = cluster.scheduler_address
        by_address = evaluate(case, [design], sc[:1], executor=address,
                              **kw)
    assert len(local.table) == 4 and (local.table["status"] == "ok").all()
    pd.testing.assert_frame_equal(local.table.drop(columns=_TIMING),
                                  remote.table.drop(columns=_TIMING))
    assert remote.settings["executor"].startswith("dask client")
    assert by_address.settings["executor"] == f"dask scheduler {address}"
    pd.testing.assert_frame_equal(by_address.table.drop(columns=_TIMING),
                                  local.table.drop(columns=_TIMING).iloc[:2])


def test_report_from_a_sweep(sweep, tmp_path):
    from pssynth.assess.report import write_report

    page = write_report(sweep, tmp_path / "rep", failed_designs={"dynamic": "solver error"})
    html = page.read_text()
    for png in ("response_all.png", "response_00.png", "ir_sweep.png", "in_sweep.png",
                "damping_sweep.png", "splane_00.png"):
        assert (tmp_path / "rep" / png).read_bytes()[:4] == b"\x89PNG", png
        assert png in html
    assert "solver error" in html                       # failed designs are listed
    assert "did not converge" in html and "governor" in html   # failed scenarios too
    assert "K-2" in html and "C(s) after washout" in html


def test_load_step_with_a_branch_out(case):
    d = Disturbance(kind="load-step", load="L7", t_s=0.5, dp_mw=100.0)
    sc = Scenario(disturbance=d, load_share=0.5, topology=("L7-8b",))
    assert sc.name == "share=0.5/out(L7-8b)/load-step"
    assert not next(ln for ln in sc.apply(case).lines if ln.name == "L7-8b").in_service
    r = evaluate(case, [], [sc], t_end_s=2.0, executor="serial", keep_trajectories="all")
    row = r.table[r.table["scenario"] == sc.name].iloc[0]
    assert row["status"] == "ok", row["reason"]
    assert row["I_Pg"] > 0 and row["peak_dPg"] > 0
    # the base point was added, with the same disturbance
    assert r.table["is_base"].sum() == 1
    assert r.settings["base_point"]["scenario"] == "base/intact/load-step"


def test_a_run_that_loses_synchronism_is_unstable_transient():
    """A 0.8 s fault at bus 6 slips poles: the row says unstable-transient, with when and
    which machine, and its indices are left out of the ratios."""
    from pssynth import cases as _cases
    from pssynth.assess.scenarios import Disturbance, Scenario
    from pssynth.assess.sweep import STATUSES, SweepSettings, evaluate_task

    c = _cases.load("two-area")
    rows = {}
    for dur in (0.15, 0.8):
        sc = Scenario(disturbance=Disturbance(kind="fault", bus=6, t_s=1.0, duration_s=dur),
                      load_share=None, topology="intact")
        rec = evaluate_task({"case": c, "scenario": sc, "design": "no PSS",
                             "controllers": None,
                             "settings": SweepSettings(t_end_s=6.0, step_s=0.01),
                             "keep_trajectory": False})["record"]
        rows[dur] = rec
    assert "unstable-transient" in STATUSES
    assert rows[0.15]["status"] == "ok"
    bad = rows[0.8]
    assert bad["status"] == "unstable-transient"
    assert "lost synchronism" in bad["reason"] and "centre of inertia" in bad["reason"]
    assert bad["sim_t_end_s"] == pytest.approx(6.0)
