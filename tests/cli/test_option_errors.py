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

