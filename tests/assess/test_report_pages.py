"""The report's pages: every condition's responses, the clickable heat map, the slow
modes, every link and image resolving (also in headless Chromium)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from pssynth import cases
from pssynth.assess.design import Design
from pssynth.assess.report import base_modes, scenario_anchor, write_report
from pssynth.assess.scenarios import standard_sweep
from pssynth.assess.slow_modes import (MOVE_ABS, MOVE_REL, slow_indices, slow_mode_table,
                                       slow_mode_words)
from pssynth.assess.sweep import NO_PSS, SweepResult, evaluate, thin_indices
from pssynth.powersys.models.pss import PssController
from tests.helpers.pages import browser_probe, check_links, not_flat

STEP = 0.05


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """A small real sweep (two-area, shares 0 and 1 × intact / tie-out + the base point,
    no PSS and one lead-lag design, 4 s) with every trajectory kept, and its report."""
    case = cases.load("two-area")
    k = {g: PssController.lead_lag(tw_s=1.4, k=-2.0, t1_s=0.154, t2_s=0.033)
         for g in ("G1", "G2", "G3", "G4")}
    d = Design(method="manual", case="two-area", controllers=k, label="manual")
    res = evaluate(case, [d], standard_sweep(case, shares=(0.0, 1.0)), t_end_s=4.0,
                   executor="serial", keep_trajectories="all", trajectory_step_s=STEP)
    root = tmp_path_factory.mktemp("rep")
    res.save(root / "results")
    res = SweepResult.load(root / "results")
    page = write_report(res, root / "report")
    return res, page


def test_thin_indices_keeps_events_and_the_end():
    t = np.r_[np.arange(0, 1.0, 0.01), 1.0, 1.0, np.arange(1.01, 2.0001, 0.01)]
    ix = thin_indices(t, 0.05)
    k = int(np.flatnonzero(np.diff(t) == 0)[0])
    assert k in ix and k + 1 in ix and ix[-1] == len(t) - 1 and ix[0] == 0
    assert np.all(np.diff(ix) > 0)
    # one sample per 0.05 s besides the event pair and the end
    assert abs(len(ix) - (2.0 / 0.05 + 3)) <= 2
    assert np.array_equal(thin_indices(t, None), np.arange(len(t)))


def test_every_run_that_ended_keeps_its_thinned_trajectory(report):
    res, _ = report
    t = res.table
    ended = t[t["status"].isin(("ok", "unstable", "unstable-transient"))]
    kept = set(res.trajectories[["scenario", "design"]].itertuples(index=False, name=None))
    assert kept == set(ended[["scenario", "design"]].itertuples(index=False, name=None))
    assert (t["status"] == "pf-diverged").any()       # share=0 and 1 with the tie out
    for (sc, des) in kept:
        tr = res.trajectory(sc, des)
        n = len(tr)
        if sc == res.settings["base_point"]["scenario"]:
            assert n >= 4.0 / 0.01                     # whole
        else:
            assert n <= 4.0 / STEP + 6                 # thinned
        assert tr["t_s"].iloc[-1] == pytest.approx(4.0)


def test_every_link_and_image_resolves(report):
    res, page = report
    rp = page.parent / "responses.html"
    for p in (page, rp):
        assert check_links(p) >= 5


def test_heat_map_cells_link_to_their_condition(report):
    res, page = report
    text = page.read_text()
    hm = text[text.index("<table class='t hm'>"):]
    hm = hm[:hm.index("</table>")]
    rows = re.findall(r"<tr><th class='l'>([^<]+)</th>(.*?)</tr>", hm)
    assert [r[0] for r in rows] and {r[0] for r in rows} == {NO_PSS, "manual"}
    from pssynth.assess.report_figures import scenario_order

    scen = scenario_order(res.table)
    t = res.table.set_index(["design", "scenario"])
    for name, cells in rows:
        tds = re.findall(r"<td [^>]*>(.*?)</td>", cells)
        assert len(tds) == len(scen)
        for sc, td in zip(scen, tds):
            st = t.loc[(name, sc), "status"]
            if st == "pf-diverged":
                assert td == "pf"                       # no operating point, no link
                continue
            m = re.fullmatch(r"<a href='responses.html#([^']+)'>([^<]+)</a>", td)
            assert m, (name, sc, td)
            assert m.group(1) == scenario_anchor(sc)
            assert float(m.group(2).rstrip("!")) == pytest.approx(
                100 * t.loc[(name, sc), "min_damping"], abs=0.051)
    # each condition's section has its figure, a PNG with drawn traces
    rp = (page.parent / "responses.html").read_text()
    for sc in scen:
        if (res.table[res.table["scenario"] == sc]["status"] == "pf-diverged").all():
            assert "No response kept" in rp.split(f"id='{scenario_anchor(sc)}'")[1][:2000]
            continue
        sec = rp.split(f"id='{scenario_anchor(sc)}'")[1].split("<h2")[0]
        png = re.findall(r"<img src='([^']+)'", sec)
        assert len(png) == 1
        not_flat(page.parent / png[0])


def _key(z: complex) -> tuple[float, float]:
    return (z.real, z.imag)


def test_slow_modes_follow_the_open_loop(report):
    res, page = report
    modes = base_modes(res)
    tab = slow_mode_table(modes, NO_PSS)
    m0, m1 = modes[NO_PSS], modes["manual"]
    # the rows are exactly the open loop's slow modes
    ref = sorted((complex(m0.eigenvalues[i]) for i in slow_indices(m0)), key=_key)
    assert sorted((r["reference"] for r in tab["rows"]), key=_key) == pytest.approx(ref)
    assert any(abs(z.imag) < 1e-9 for z in ref)         # the governors' real modes
    lam1 = np.asarray(m1.eigenvalues)
    followed = []
    for r in tab["rows"]:
        e = r["designs"]["manual"]
        # an eigenvalue of the design's closed loop, moved as the threshold says
        assert np.min(np.abs(lam1 - e["eigenvalue"])) < 1e-9
        d = abs(e["eigenvalue"] - r["reference"])
        assert e["moved"] == (d > max(MOVE_ABS, MOVE_REL * abs(r["reference"])))
        followed.append(e["eigenvalue"])
    assert len(set(followed)) == len(followed)           # one design mode per row
    # the added ones: the design's slow modes that follow none (its washouts, 1.4 s)
    slow1 = [complex(m1.eigenvalues[j]) for j in slow_indices(m1)]
    assert sorted(tab["added"]["manual"] + [z for z in followed if z in slow1],
                  key=_key) == sorted(slow1, key=_key)
    assert any(abs(-1 / z.real - 1.4) < 0.2 for z in tab["added"]["manual"] if not z.imag)
    # the same loop against itself moves and adds nothing
    same = slow_mode_table({NO_PSS: m0, "copy": m0}, NO_PSS)
    assert same["moved"] == {} and same["added"] == {"copy": []}
    assert slow_mode_words(same) == ["No design moves a slow mode or adds an oscillatory "
                                     "or unstable one."]
    # at a glance (the demo index): only what is damped below the concern
    full = slow_mode_words(tab)
    assert slow_mode_words(tab, concern=1.01) == [x for x in full if "better damped" not in x]
    low = slow_mode_words(tab, concern=0.0)
    assert low == ["No design moves a slow mode below ζ 0 % or adds one."] or \
        all("unstable" in x for x in low)
    assert "id='slow'" in page.read_text() and "added by the design" in page.read_text()


def test_pages_in_a_browser(report, tmp_path):
    res, page = report
    got = browser_probe(page, tmp_path / "shot.png")
    assert got["broken"] == "" and int(got["images"]) >= 5
    n_cells = len(res.trajectories[["scenario", "design"]].drop_duplicates())
    assert int(got["hm_links"]) == n_cells
    assert int(got["verdict"]) == 1 + 2                  # head + no PSS + manual
    not_flat(tmp_path / "shot.png")
    got = browser_probe(page.parent / "responses.html")
    assert got["broken"] == "" and int(got["images"]) == \
        res.trajectories["scenario"].nunique()
