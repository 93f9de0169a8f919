"""CLI assess / report / demo: a small real run, saved results, the report, bad input."""

from __future__ import annotations

import json
import re

import pandas as pd
import pytest
from typer.testing import CliRunner

from pssynth.assess.design import Design
from pssynth.cli import app
from pssynth.powersys.models.pss import PssController

runner = CliRunner()


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    k = {g: PssController.lead_lag(tw_s=1.4, k=-2.0, t1_s=0.154, t2_s=0.033)
         for g in ("G1", "G2", "G3", "G4")}
    d = Design(method="manual", case="two-area", controllers=k, label="manual",
               parameters={g: {"K": -2.0, "T1_s": 0.154, "T2_s": 0.033, "Tw_s": 1.4}
                           for g in k})
    return d.save(tmp_path_factory.mktemp("d") / "manual.json")


def test_assess_then_report(tmp_path, design_file):
    out = tmp_path / "res"
    r = runner.invoke(app, ["assess", "two-area", str(design_file), "--sweep", "none",
                            "--topology", "intact,tie-out", "--t-end", "2", "--workers", "1",
                            "--trajectories", "all", "-o", str(out)])
    assert r.exit_code == 0, r.output
    t = pd.read_csv(out / "results.csv")
    assert sorted(set(t["scenario"])) == ["base/intact", "base/tie-out"]
    assert sorted(set(t["design"])) == ["manual", "no PSS"]
    assert (t["status"] == "ok").all()
    assert json.loads((out / "settings.json").read_text())["t_end_s"] == 2.0
    assert "manual" in r.output
    rep = tmp_path / "rep"
    r = runner.invoke(app, ["report", str(out), "-o", str(rep)])
    assert r.exit_code == 0, r.output
    page = (rep / "index.html").read_text()
    assert "manual" in page and "IN_Pg" in page
    assert "no load sweep" in page
    for png in ("response_all.png", "response_00.png", "splane_00.png", "heatmap.png"):
        assert (rep / png).read_bytes()[:4] == b"\x89PNG"
        assert png in page
    assert "certified None" not in page and "not applicable" in page
    # the summary beside the page: figures from the table, the design file relative
    summ = json.loads((rep / "summary.json").read_text())["cases"]["two-area"]["designs"]
    assert [e["name"] for e in summ] == ["no PSS", "manual"]
    for e in summ:
        rows = t[t["design"] == e["name"]]
        assert e["worst_least_damping"] == pytest.approx(rows["min_damping"].min())
        assert e["binding_scenario"] == rows.loc[rows["min_damping"].idxmin(), "scenario"]
        assert e["feasible_scenarios"] == 2 and e["certified"] is None
    assert Design.load(rep / summ[1]["file"]).method == "manual"
    _browser_check(rep / "index.html", tmp_path / "shot.png")


def _browser_check(page, shot):
    """The page in a real browser (headless Chromium): it loads, every image resolves,
    the verdict table and the heat map's links are in the rendered DOM; every link of
    the page and of its responses page resolves."""
    from tests.helpers.pages import browser_probe, check_links, not_flat

    got = browser_probe(page, shot)
    assert got["broken"] == "" and int(got["images"]) >= 3
    assert int(got["verdict"]) >= 2 and int(got["hm_links"]) >= 4   # 2 runs x 2 points
    not_flat(shot)
    check_links(page)
    check_links(page.parent / "responses.html")


def test_assess_bad_input(tmp_path, design_file):
    r = runner.invoke(app, ["assess", "two-area", str(design_file), "--topology", "sideways",
                            "-o", str(tmp_path / "x")])
    assert r.exit_code == 2
    assert "--topology" in r.output
    r = runner.invoke(app, ["assess", "two-area", str(design_file), "--trajectories",
                            "sometimes", "-o", str(tmp_path / "x")])
    assert r.exit_code == 2 and "--trajectories" in r.output
    assert not (tmp_path / "x").exists()
    r = runner.invoke(app, ["assess", "two-area", str(tmp_path / "missing.json"),
                            "-o", str(tmp_path / "x")])
    assert r.exit_code == 2
    r = runner.invoke(app, ["report", str(tmp_path / "nothing"), "-o", str(tmp_path / "r")])
    assert r.exit_code == 2 and "settings.json" in r.output
    r = runner.invoke(app, ["assess", "two-area", "--baseline", "nbo", "--sweep", "none",
                            "--topology", "intact", "-o", str(tmp_path / "y")])
    assert r.exit_code == 2 and "baseline" in r.output


def _modes_worst(case, design_file, scenarios):
    """The worst least damping of the 0.05–4 Hz modes over ``scenarios``, each from
    ``pssynth modes CASE [--design FILE] [--load-share S] [--outage tie] --json``."""
    worst = {}
    for sc in scenarios:
        op, topo = sc.split("/")[:2]
        args = ["modes", case] + (["--design", str(design_file)] if design_file else [])
        if op != "base":
            args += ["--load-share", op.split("=")[1]]
        if topo == "tie-out":
            args += ["--outage", "tie"]
        r = runner.invoke(app, args + ["--json"])
        assert r.exit_code == 0, r.output
        z = [m["zeta"] for m in json.loads(r.output) if m["imag"] > 0
             and 0.05 <= m["f_hz"] <= 4.0]
        worst[sc] = min(z)
    return worst


def _images_resolve(page_path):
    page = page_path.read_text()
    srcs = re.findall(r"<img src='([^']+)'", page)
    assert srcs
    for src in srcs:
        f = page_path.parent / src
        assert f.read_bytes()[:4] == b"\x89PNG", src
    return page, srcs


@pytest.mark.slow
def test_demo_quick_prints_the_verdict_and_the_page(quick_demo):
    out, output = quick_demo["out"], quick_demo["output"]
    s = json.loads((out / "demo.json").read_text())
    assert {x["case"] for x in s["designs"]} == {"two-area", "two-area-weak"}
    for rep in s["reports"]:
        assert (out / rep["report"]).exists()
    # the verdict lines (one per case: best design, its worst case, where it binds) and
    # the page, at the end of the run
    tail = output.replace("\n", " ")
    summ = json.loads((out / "summary.json").read_text())
    for case, cs in summ["cases"].items():
        from pssynth.assess.summary import ranked

        best = next(e for e in ranked(cs["designs"]) if e["name"] != "no PSS"
                    and e["worst_least_damping"] is not None)
        assert (f"{case}: best {best['name']}, worst-case least damping "
                f"{100 * best['worst_least_damping']:.2f} % at {best['binding_scenario']}"
                in tail)
    assert tail.rstrip().endswith(str(out / "index.html")) or \
        str(out / "index.html") in tail[-400:]


@pytest.mark.slow
def test_demo_quick_summary_equals_an_independent_recomputation(quick_demo):
    """Acceptance of #23: summary.json against results.csv and, within 0.002, against
    'pssynth modes CASE --design FILE --load-share S [--outage tie] --json' over the
    grid."""
    out = quick_demo["out"]
    summ = json.loads((out / "summary.json").read_text())
    assert set(summ["cases"]) == {"two-area", "two-area-weak"}
    for case, cs in summ["cases"].items():
        t = pd.read_csv(out / case / "results" / "results.csv")
        scen = list(dict.fromkeys(t["scenario"]))
        assert len(scen) == 5
        for e in cs["designs"]:
            rows = t[t["design"] == e["name"]].set_index("scenario")
            feas = rows[~rows["status"].isin(["pf-diverged", "no-equilibrium", "error"])]
            assert e["feasible_scenarios"] == len(feas)
            assert e["worst_least_damping"] == pytest.approx(feas["min_damping"].min())
            assert rows.loc[e["binding_scenario"], "min_damping"] == pytest.approx(
                e["worst_least_damping"])
            assert e["base_least_damping"] == pytest.approx(
                rows.loc["base/intact", "min_damping"])
            assert e["unstable_scenarios"] == list(
                feas.index[feas["spectral_abscissa"] >= 0])
            design = None
            if e["name"] == "no PSS":
                assert e["file"] is None and e["certified"] is None
            else:
                design = Design.load(out / e["file"])
                c = design.certificate.get("certified")
                assert e["certified"] == (c if isinstance(c, bool) else None)
                assert e["method"] == design.method
            # independent: the full model's modes with the design, per scenario
            got = _modes_worst(case, out / e["file"] if e["file"] else None, list(feas.index))
            assert min(got.values()) == pytest.approx(e["worst_least_damping"], abs=0.002)
            assert got[e["binding_scenario"]] == pytest.approx(min(got.values()), abs=0.002)
            assert got["base/intact"] == pytest.approx(e["base_least_damping"], abs=0.002)
        # the report's own summary, beside its page, with files relative to it
        rep = out / case / "report"
        rs = json.loads((rep / "summary.json").read_text())["cases"][case]
        for e, f in zip(rs["designs"], cs["designs"]):
            assert {k: v for k, v in e.items() if k != "file"} == \
                {k: v for k, v in f.items() if k != "file"}
            assert e["file"] is None or (rep / e["file"]).resolve() == (out / f["file"]).resolve()


@pytest.mark.slow
def test_demo_quick_pages(quick_demo, tmp_path):
    """The pages lead with the verdict, every link and image resolves (also in headless
    Chromium), every heat-map cell of a run links to its condition's responses, the
    figures are not flat."""
    from pssynth.assess.report import scenario_anchor
    from tests.helpers.pages import browser_probe, check_links, not_flat

    out = quick_demo["out"]
    summ = json.loads((out / "summary.json").read_text())
    for case in summ["cases"]:
        rep = out / case / "report"
        page, srcs = _images_resolve(rep / "index.html")
        assert page.index("id='verdict'") < page.index("id='heatmap'") < \
            page.index("id='response'") < page.index("id='slow'") < page.index("id='details'")
        assert "certified None" not in page
        assert "<table class='t hm'>" in page and "<table class='t slow'>" in page
        for png in ("heatmap.png", "response_all.png", "response_00.png"):
            not_flat(rep / png)
        assert "machine base" in page and "too short after the clearing" in page
        check_links(rep / "index.html")
        check_links(rep / "responses.html")
        # every run that reached its end: its heat-map cell links to its condition
        t = pd.read_csv(out / case / "results" / "results.csv")
        ended = t[t["status"].isin(["ok", "unstable", "unstable-transient"])]
        for sc, d in ended[["scenario", "design"]].itertuples(index=False, name=None):
            assert f"title='{d} at {sc}: " in page
        hrefs = re.findall(r"<td [^>]*><a href='responses.html#([^']+)'>", page)
        assert len(hrefs) == len(ended)
        assert set(hrefs) == {scenario_anchor(x) for x in ended["scenario"]}
        for sc in set(ended["scenario"]):
            sec = (rep / "responses.html").read_text().split(
                f"id='{scenario_anchor(sc)}'")[1].split("<h2")[0]
            not_flat(rep / re.findall(r"<img src='([^']+)'", sec)[0])
        got = browser_probe(rep / "index.html")
        assert got["broken"] == "" and int(got["hm_links"]) == len(ended)
        assert int(got["verdict"]) == 1 + len(summ["cases"][case]["designs"])
        got = browser_probe(rep / "responses.html")
        assert got["broken"] == "" and int(got["images"]) == ended["scenario"].nunique()
    index, srcs = _images_resolve(out / "index.html") if "<img" in (
        out / "index.html").read_text() else ((out / "index.html").read_text(), [])
    assert "certified None" not in index and "runs: {" not in index
    assert "class='t verdict'" in index and "not applicable" in index
    assert index.count("<table class='t hm'>") == 2
    assert index.count("<b>Slow modes</b>") == 2 and "report/index.html#slow" in index
    check_links(out / "index.html")
    got = browser_probe(out / "index.html", tmp_path / "index.png")
    n_runs = sum(len(pd.read_csv(out / c / "results" / "results.csv").query(
        "status in ['ok', 'unstable', 'unstable-transient']")) for c in summ["cases"])
    assert got["broken"] == "" and int(got["hm_links"]) == n_runs
    assert int(got["verdict"]) == sum(1 + len(cs["designs"]) for cs in summ["cases"].values())
    not_flat(tmp_path / "index.png")


def test_scheduler_without_dask_names_the_extra(tmp_path, monkeypatch):
    import builtins

    real = builtins.__import__

    def no_dask(name, *a, **k):
        if name.split(".")[0] in ("distributed", "dask"):
            raise ImportError(f"No module named {name!r}")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_dask)
    for args in (["assess", "two-area", "--sweep", "none", "--topology", "intact",
                  "--scheduler", "tcp://127.0.0.1:1", "-o", str(tmp_path / "x")],
                 ["demo", "--quick", "--scheduler", "tcp://127.0.0.1:1", "-o",
                  str(tmp_path / "d")]):
        r = runner.invoke(app, args)
        assert r.exit_code == 2, r.output
        lines = r.output.strip().splitlines()
        assert len(lines) == 1 and 'pip install "pssynth[dask]"' in lines[0]
    assert not (tmp_path / "x").exists()


def test_report_on_a_damaged_folder_exits_2_naming_the_file(tmp_path):
    d = tmp_path / "res"
    d.mkdir()
    (d / "settings.json").write_text("[" * 5000 + "]" * 5000)
    r = runner.invoke(app, ["report", str(d), "-o", str(tmp_path / "r")])
    assert r.exit_code == 2
    assert r.output.strip().count("\n") == 0 and "settings.json" in r.output
    (d / "settings.json").write_text(json.dumps({"case": "two-area"}))
    r = runner.invoke(app, ["report", str(d), "-o", str(tmp_path / "r")])
    assert r.exit_code == 2 and "settings.json: designs: expected a list" in r.output
