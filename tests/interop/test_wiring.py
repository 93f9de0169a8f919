"""cases.load / load_with_report accept imported files; powerflow --dyr warns on stderr."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from pssynth import cases
from pssynth.cli import app
from pssynth.errors import CaseDataError


def test_cases_load_accepts_import_files(kundur_raw, pst_kundur, andes_cases, capsys):
    c = cases.load(kundur_raw)
    assert c.name == "kundur" and len(c.buses) == 10
    assert cases.load(pst_kundur).name == "kundur_two_area_pst"
    assert cases.load(andes_cases / "kundur" / "kundur_full.xlsx").f_hz == 60.0
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""


def test_load_with_report(kundur_raw, kundur_dyr):
    c, rep = cases.load_with_report(kundur_raw, dyr=kundur_dyr)
    assert len(rep.substituted) == 4
    c2, rep2 = cases.load_with_report("kundur")
    assert len(rep2) == 0 and c2.name == "kundur"
    with pytest.raises(CaseDataError, match="built-in case"):
        cases.load_with_report("kundur", dyr=kundur_dyr)


def test_powerflow_cli_with_dyr_prints_warnings_to_stderr(kundur_raw, kundur_dyr):
    varnames = CliRunner.__init__.__code__.co_varnames
    runner = CliRunner(mix_stderr=False) if "mix_stderr" in varnames else CliRunner()
    res = runner.invoke(app, ["powerflow", str(kundur_raw), "--dyr", str(kundur_dyr),
                              "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["converged"] and len(data["buses"]) == 10
    err = res.stderr
    assert "4 record(s) substituted, 1 refused" in err
    assert err.count("warning: kundur_full.dyr:") == 5 and "EXDC2" in err


def test_powerflow_cli_dyr_for_a_builtin_case_is_bad_input(kundur_dyr):
    runner = CliRunner()
    res = runner.invoke(app, ["powerflow", "kundur", "--dyr", str(kundur_dyr)])
    assert res.exit_code == 2
