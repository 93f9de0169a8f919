"""summary.json: the worst case per design recomputed from a table by hand."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd

from pssynth.assess.design import Design
from pssynth.assess.summary import case_summary, ranked, write_summary
from pssynth.assess.sweep import NO_PSS, SweepResult
from pssynth.powersys.models.pss import PssController


def _design(method, certified):
    k = {"G1": PssController.lead_lag(tw_s=10.0, k=1.0, t1_s=0.1, t2_s=0.02)}
    return Design(method=method, case="x", controllers=k,
                  certificate={} if certified is None else {"certified": certified})


def _table():
    rows = []
    # scenario, is_base, status, zeta of (no PSS, a, b), spectral abscissa of (no PSS, a, b)
    data = [("base/intact", True, ("ok",) * 3, (0.03, 0.08, 0.12), (-0.1, -0.2, -0.3)),
            ("share=0/intact", False, ("pf-diverged",) * 3, (np.nan,) * 3, (np.nan,) * 3),
            ("share=0.5/intact", False, ("ok", "unstable", "ok"), (0.02, -0.01, 0.09),
             (-0.05, 0.02, -0.2)),
            ("share=0.5/tie-out", False, ("unstable", "unstable-transient", "sim-failed"),
             (0.01, 0.04, 0.07), (0.0, -0.01, -0.1)),
            ("share=1/tie-out", False, ("no-equilibrium",) * 3, (np.nan,) * 3,
             (np.nan,) * 3)]
    for sc, base, st, z, sa in data:
        for d, s_, zz, a in zip((NO_PSS, "a", "b"), st, z, sa):
            rows.append({"scenario": sc, "is_base": base, "design": d, "status": s_,
                         "min_damping": zz, "spectral_abscissa": a})
    return pd.DataFrame(rows)


def test_summary_figures_from_the_table(tmp_path):
    t = _table()
    # the designs of a SweepResult are named by their method
    res = SweepResult(table=t.replace({"design": {"a": "static", "b": "nbo"}}),
                      settings={"case": "x"},
                      designs=(_design("static", True), _design("nbo", None)))
    cs = case_summary(res, {"static": "designs/static.json"})
    by = {e["name"]: e for e in cs["designs"]}
    assert list(by) == [NO_PSS, "static", "nbo"]
    assert list(by["static"]) == ["name", "method", "file", "worst_least_damping",
                                  "binding_scenario", "base_least_damping",
                                  "feasible_scenarios", "unstable_scenarios", "certified"]
    # independent: feasible = with an operating point (3 of 5 scenarios)
    for name, col in ((NO_PSS, 0), ("static", 1), ("nbo", 2)):
        z = {sc: v for sc, v in [("base/intact", (0.03, 0.08, 0.12)[col]),
                                 ("share=0.5/intact", (0.02, -0.01, 0.09)[col]),
                                 ("share=0.5/tie-out", (0.01, 0.04, 0.07)[col])]}
        e = by[name]
        assert e["feasible_scenarios"] == 3
        assert math.isclose(e["worst_least_damping"], min(z.values()))
        assert e["binding_scenario"] == min(z, key=z.get)
        assert math.isclose(e["base_least_damping"], z["base/intact"])
    assert by[NO_PSS]["unstable_scenarios"] == ["share=0.5/tie-out"]     # abscissa 0
    assert by["static"]["unstable_scenarios"] == ["share=0.5/intact"]
    assert by["nbo"]["unstable_scenarios"] == []
    assert (by[NO_PSS]["certified"], by["static"]["certified"], by["nbo"]["certified"]) \
        == (None, True, None)
    assert by["static"]["file"] == "designs/static.json" and by["nbo"]["file"] is None
    assert [e["name"] for e in ranked(cs["designs"])] == ["nbo", NO_PSS, "static"]
    p = write_summary(tmp_path / "summary.json", {"x": cs})
    assert json.loads(p.read_text())["cases"]["x"] == cs


def test_no_feasible_point_gives_nulls():
    t = _table()
    t = t[t["status"].isin(("pf-diverged", "no-equilibrium"))]
    cs = case_summary(SweepResult(table=t, settings={"case": "x"}))
    for e in cs["designs"]:
        assert e["worst_least_damping"] is None and e["binding_scenario"] is None
        assert e["base_least_damping"] is None and e["feasible_scenarios"] == 0
