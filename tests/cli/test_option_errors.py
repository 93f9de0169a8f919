"""A bad option or flag value is an :class:`~pssynth.errors.OptionError` (a
``ValueError``, not a :class:`~pssynth.errors.CaseDataError`); the CLI exits 2 with one
``error:`` line naming the flag."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from typer.testing import CliRunner

from pssynth import cases
from pssynth.cli import app
from pssynth.errors import CaseDataError, OptionError, PssynthError

runner = CliRunner()


def test_option_error_is_a_value_error_apart_from_case_data():
    assert issubclass(OptionError, ValueError) and issubclass(OptionError, PssynthError)
    assert not issubclass(OptionError, CaseDataError)
    assert not issubclass(CaseDataError, OptionError)


@pytest.mark.parametrize("args, flag", [
    (["design", "two-area", "--method", "bogus", "-o", "x.json"], "--method"),
    (["simulate", "two-area", "--engine", "gpu"], "--engine"),
    (["simulate", "two-area", "--base", "kVA"], "--base"),
    (["simulate", "two-area", "--fault", "6:1.0"], "--fault"),
    (["simulate", "two-area", "--t-end", "-1"], "--t-end"),
    (["export", "no-such.json", "--format", "xml", "-o", "x.txt"], "--format"),
    (["reduce", "two-area", "--keep", "A", "--tol", "-1"], "--tol"),
    (["design", "two-area", "--method", "static", "--solver", "NOPE", "-o", "x.json"],
     "--solver"),
    (["design", "two-area", "--method", "tune", "--scenarios", "share=9", "-o", "x.json"],
     "--scenarios"),
    (["design", "two-area", "--method", "tune", "--scenarios", "base,,sweep", "-o",
      "x.json"], "--scenarios"),
    (["design", "two-area", "--method", "tune", "--scenarios", "base,volts=3", "-o",
      "x.json"], "--scenarios"),
])
def test_cli_bad_flag_value_exits_2_with_one_line(args, flag, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, args)
    assert r.exit_code == 2, r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.output
    assert flag in lines[0], lines[0]
    assert isinstance(r.exception, SystemExit)
    assert not list(tmp_path.iterdir()), "nothing is written on a bad flag"


def test_api_bad_option_values_raise_option_error():
    from pssynth.assess.designs import run_design
    from pssynth.assess.sweep import _run
    from pssynth.powersys.modal import modal_analysis
    from pssynth.powersys.simulation import check_run_bounds

    c = cases.load("two-area")
    with pytest.raises(OptionError, match="method: expected one of") as info:
        run_design(c, "bogus")
    assert info.value.field == "method" and info.value.value == "bogus"
    with pytest.raises(OptionError, match="step_s"):
        check_run_bounds(10.0, -0.01)
    with pytest.raises(OptionError, match="executor: expected"):
        _run([], object(), 2, lambda i, r: None)
    with pytest.raises(OptionError, match="method must be auto, dense or arnoldi"):
        modal_analysis(SimpleNamespace(A=[[-1.0]], state_names=("x",)), method="qr")



def test_scenario_and_solver_errors_are_option_errors():
    from pssynth.assess.scenario_sets import ScenarioSpecError, parse_scenarios

    assert issubclass(ScenarioSpecError, OptionError)
    with pytest.raises(OptionError, match="--scenarios: .*share=9.*outside"):
        parse_scenarios("share=9", cases.load("two-area"))
    r = runner.invoke(app, ["design", "two-area", "--method", "static", "--solver", "NOPE",
                            "-o", "x.json"])
    assert "expected one of the installed cvxpy solvers" in r.output
    assert "CLARABEL" in r.output, "the message names what is expected"
    from pssynth.assess.designs import run_design

    with pytest.raises(OptionError, match="solver: expected one of the installed"):
        run_design(cases.load("two-area"), "static", solver="NOPE")


def test_design_option_objects_refuse_unknown_names_and_bad_values():
    from pssynth.assess.designs_hinf import HomotopyDesignOptions, design_homotopy
    from pssynth.assess.designs_tune import TuneDesignOptions, design_tune
    from pssynth.powersys.stability import CctOptions, critical_clearing_time

    c = cases.load("two-area")
    with pytest.raises(ValueError, match="unknown option.*'startz'"):
        design_tune(c, startz=1)
    with pytest.raises(ValueError, match="unknown option.*'ordr'"):
        design_homotopy(c, ordr=2)
    with pytest.raises(OptionError, match="structure: expected"):
        design_tune(c, TuneDesignOptions(structure="pid"))
    with pytest.raises(OptionError, match="unknown option.*'tol'"):
        critical_clearing_time(c, 6, tol=0.1)
    # keywords replace the options object's values: min_s >= max_s either way
    with pytest.raises(OptionError, match="min_s < max_s"):
        critical_clearing_time(c, 6, CctOptions(min_s=0.5), max_s=0.2)
    assert HomotopyDesignOptions().sigma == 0.2 and TuneDesignOptions().starts == 2
