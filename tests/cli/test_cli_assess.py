"""CLI assess / report / demo: a small real run, saved results, the report, bad input."""

from __future__ import annotations

import json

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
                            "-o", str(out)])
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
    for png in ("response_all.png", "response_00.png", "splane_00.png"):
        assert (rep / png).read_bytes()[:4] == b"\x89PNG"
        assert png in page


def test_assess_bad_input(tmp_path, design_file):
    r = runner.invoke(app, ["assess", "two-area", str(design_file), "--topology", "sideways",
                            "-o", str(tmp_path / "x")])
    assert r.exit_code == 2
    assert "--topology" in r.output
    r = runner.invoke(app, ["assess", "two-area", str(tmp_path / "missing.json"),
                            "-o", str(tmp_path / "x")])
    assert r.exit_code == 2
    r = runner.invoke(app, ["report", str(tmp_path / "nothing"), "-o", str(tmp_path / "r")])
    assert r.exit_code == 2 and "settings.json" in r.output
    r = runner.invoke(app, ["assess", "two-area", "--baseline", "nbo", "--sweep", "none",
                            "--topology", "intact", "-o", str(tmp_path / "y")])
    assert r.exit_code == 2 and "baseline" in r.output


@pytest.mark.slow
def test_demo_quick(tmp_path):
    r = runner.invoke(app, ["demo", "--quick", "-o", str(tmp_path / "demo")])
    assert r.exit_code == 0, r.output
    s = json.loads((tmp_path / "demo" / "demo.json").read_text())
    assert {x["case"] for x in s["designs"]} == {"two-area", "two-area-weak"}
    for rep in s["reports"]:
        assert (tmp_path / "demo" / rep["report"]).exists()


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
