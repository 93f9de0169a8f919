"""CLI simulate: CSV columns, plot, design option, bad input."""

from __future__ import annotations

import pandas as pd
import pytest
from typer.testing import CliRunner

from pssynth.cli import app

runner = CliRunner()


def test_simulate_writes_csv_and_png(tmp_path):
    csv, png = tmp_path / "t.csv", tmp_path / "t.png"
    res = runner.invoke(app, ["simulate", "two-area", "--fault", "6:0.5:0.1", "--t-end", "2",
                              "--csv", str(csv), "--plot", str(png)])
    assert res.exit_code == 0, res.output
    df = pd.read_csv(csv)
    assert list(df.columns[:5]) == ["t", "G1.Pg", "G1.Qg", "G1.omega", "G1.delta"]
    for g in ("G1", "G2", "G3", "G4"):
        for q in ("Pg", "omega", "Vt", "Efd"):
            assert f"{g}.{q}" in df.columns
    assert df["t"].iloc[-1] == 2.0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_csv_on_the_machine_base(tmp_path):
    from pssynth import cases

    c = cases.load("two-area")
    paths = {b: tmp_path / f"{b}.csv" for b in ("system", "machine")}
    for b, p in paths.items():
        res = runner.invoke(app, ["simulate", "two-area", "--fault", "6:0.2:0.05", "--t-end",
                                  "0.5", "--csv", str(p), "--base", b])
        assert res.exit_code == 0, res.output
        assert f"{b} base" in res.output
    sys_, mach = (pd.read_csv(paths[b]) for b in ("system", "machine"))
    for g in ("G1", "G2", "G3", "G4"):
        ratio = c.base_mva / c.generator(g).mva_base
        for q in ("Pg", "Qg"):   # S_pu,machine = S_pu,system · S_base / S_machine
            assert mach[f"{g}.{q}"].to_numpy() == pytest.approx(
                sys_[f"{g}.{q}"].to_numpy() * ratio, rel=1e-9, abs=1e-12)
        for q in ("omega", "Vt", "Efd", "delta"):   # not power: the same on both bases
            assert mach[f"{g}.{q}"].to_numpy() == pytest.approx(sys_[f"{g}.{q}"].to_numpy())
    res = runner.invoke(app, ["simulate", "two-area", "--t-end", "0.1", "--base", "kva"])
    assert res.exit_code == 2 and "--base" in res.stderr and "machine" in res.stderr


def test_simulate_engines_give_the_same_csv(tmp_path):
    paths = {e: tmp_path / f"{e}.csv" for e in ("numpy", "compiled")}
    for e, p in paths.items():
        res = runner.invoke(app, ["simulate", "kundur", "--t-end", "3", "--csv", str(p),
                                  "--engine", e])
        assert res.exit_code == 0, res.output
        assert f"{e} engine" in res.output
    a, b = (pd.read_csv(paths[e]) for e in ("numpy", "compiled"))
    assert a.shape == b.shape
    assert (a - b).abs().to_numpy().max() < 1e-6
    res = runner.invoke(app, ["simulate", "two-area", "--t-end", "0.1", "--engine", "gpu"])
    assert res.exit_code == 2 and "--engine" in res.stderr and "numpy" in res.stderr


def test_simulate_with_a_design_file(tmp_path):
    from pssynth.assess.design import Design
    from pssynth.powersys.models.pss import PssController

    k = {g: PssController.lead_lag(tw_s=1.4, k=2.0, t1_s=0.154, t2_s=0.033)
         for g in ("G1", "G2", "G3", "G4")}
    p = Design(method="manual", case="two-area", controllers=k).save(tmp_path / "d.json")
    res = runner.invoke(app, ["simulate", "two-area", "--t-end", "2", "--design", str(p),
                              "--csv", str(tmp_path / "x.csv")])
    assert res.exit_code == 0, res.output


def test_simulate_bad_input():
    for args in (["simulate", "two-area", "--fault", "six"],
                 ["simulate", "two-area", "--outage-at", "L7-8b"],
                 ["simulate", "two-area", "--design", "/no/such/file.json"],
                 ["simulate", "two-area", "--fault", "99:1:0.1", "--t-end", "1"]):
        res = runner.invoke(app, args)
        assert res.exit_code == 2, (args, res.output)
        assert res.stderr.strip().startswith("error:")
        assert len(res.stderr.strip().splitlines()) == 1


def test_modes_json_and_plot(tmp_path):
    import json

    png = tmp_path / "m.png"
    res = runner.invoke(app, ["modes", "two-area", "--json", "--plot", str(png)])
    assert res.exit_code == 0, res.output
    modes = json.loads(res.stdout)
    kinds = [m["kind"] for m in modes]
    assert kinds.count("inter-area") == 1 and kinds.count("local") == 2
    for m in modes:
        assert {"real", "imag", "f_hz", "zeta", "kind", "participation"} <= set(m)
        assert m["participation"][0]["state"].startswith("G")
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_modes_with_design_changes_the_damping(tmp_path):
    import json

    from pssynth.assess.design import Design
    from pssynth.powersys.models.pss import PssController

    k = {g: PssController.lead_lag(tw_s=1.4, k=3.0, t1_s=0.154, t2_s=0.033)
         for g in ("G1", "G2", "G3", "G4")}
    p = Design(method="manual", case="two-area-weak", controllers=k).save(tmp_path / "d.json")
    base = json.loads(runner.invoke(app, ["modes", "two-area-weak", "--json"]).stdout)
    res = runner.invoke(app, ["modes", "two-area-weak", "--json", "--design", str(p)])
    assert res.exit_code == 0, res.output
    closed = json.loads(res.stdout)
    ia0 = next(m for m in base if m["kind"] == "inter-area")
    ia1 = next(m for m in closed if m["kind"] == "inter-area")
    assert ia1["zeta"] != pytest.approx(ia0["zeta"], abs=1e-4)


def test_every_command_takes_a_psse_case_with_its_dyr(tmp_path):
    andes = pytest.importorskip("andes")
    from pathlib import Path

    d = Path(andes.__file__).parent / "cases" / "kundur"
    raw, dyr = str(d / "kundur.raw"), str(d / "kundur_full.dyr")
    res = runner.invoke(app, ["modes", raw, "--dyr", dyr, "--json"])
    assert res.exit_code == 0, res.output
    assert "substituted" in res.stderr
    res = runner.invoke(app, ["simulate", raw, "--dyr", dyr, "--no-fault",
                              "--t-end", "1.0", "--csv", str(tmp_path / "k.csv")])
    assert res.exit_code == 0, res.output
