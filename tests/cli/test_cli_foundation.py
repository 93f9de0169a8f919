"""CLI: cases and powerflow, exit codes and one-line errors."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from pssynth.cli import app

runner = CliRunner()


def test_cases_lists_the_built_ins():
    res = runner.invoke(app, ["cases"])
    assert res.exit_code == 0
    for name in ("two-area", "kundur"):
        assert name in res.stdout


def test_powerflow_table_and_json():
    res = runner.invoke(app, ["powerflow", "two-area"])
    assert res.exit_code == 0
    assert "converged" in res.stdout
    res = runner.invoke(app, ["powerflow", "two-area", "--json"])
    assert res.exit_code == 0
    data = json.loads(res.stdout)
    assert data["converged"] is True
    assert {"bus", "v_pu", "va_deg", "p_mw", "q_mvar"} <= set(data["buses"][0])
    assert {"name", "bus", "p_mw", "q_mvar"} <= set(data["generators"][0])
    assert {"from", "to", "p_from_mw", "q_from_mvar"} <= set(data["branches"][0])
    assert data["losses_mw"] > 0


def test_powerflow_variants():
    res = runner.invoke(app, ["powerflow", "two-area", "--load-share", "0.25", "--outage",
                              "tie", "--json"])
    assert res.exit_code == 0
    data = json.loads(res.stdout)
    assert data["case"].endswith("tie-out")


def test_nonconvergence_exits_1_with_one_line():
    res = runner.invoke(app, ["powerflow", "two-area", "--load-share", "1", "--outage", "tie"])
    assert res.exit_code == 1
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and "bus" in lines[0]


@pytest.mark.parametrize("args", [["powerflow", "no-such-case"],
                                  ["powerflow", "two-area", "--load-share", "2"],
                                  ["powerflow", "two-area", "--outage", "L99"]])
def test_bad_input_exits_2_with_one_line(args):
    res = runner.invoke(app, args)
    assert res.exit_code == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:")


def test_bad_case_file_exits_2(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('format = "pssynth-case"\nversion = 1\nname = "x"\nbase_mva = -1\nf_hz = 50\n')
    res = runner.invoke(app, ["powerflow", str(p)])
    assert res.exit_code == 2
    assert "base_mva" in res.stderr


def test_case_file_path_works(tmp_path):
    from pssynth import cases
    from pssynth.powersys.casefile import save_case

    p = save_case(cases.load("kundur"), tmp_path / "k.toml")
    res = runner.invoke(app, ["powerflow", str(p), "--json"])
    assert res.exit_code == 0
    assert json.loads(res.stdout)["case"] == "kundur"
