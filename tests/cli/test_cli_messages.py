"""CLI messages: a flag that does not parse is one line (not click's usage box), a
near-zero impedance is refused without library warnings, output-path errors name the
path the user gave."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from pssynth.cli import app

runner = CliRunner()


def _one_line(r, code: int) -> str:
    assert r.exit_code == code, r.output
    lines = r.output.splitlines()
    assert len(lines) == 1, r.output                 # no blank line, no usage box
    assert lines[0].startswith("error: ") and "╭" not in r.output and "Usage" not in r.output
    return lines[0]


@pytest.mark.parametrize("args, needles", [
    (["simulate", "two-area", "--t-end", "abc"], ["simulate", "'--t-end'", "got 'abc'"]),
    (["simulate", "two-area", "--t-end=1x"], ["'--t-end'", "got '1x'"]),
    (["design", "two-area", "--method", "static", "--order", "two", "-o", "d.json"],
     ["'--order'", "valid integer", "got 'two'"]),
    (["simulate", "two-area", "--frobnicate"], ["No such option: --frobnicate"]),
    (["simulate"], ["Missing argument"]),
    (["simulat", "two-area"], ["No such command 'simulat'"]),
    (["cct", "two-area"], ["Missing option '--bus'"]),
])
def test_a_flag_that_does_not_parse_is_one_line_exit_2(args, needles):
    line = _one_line(runner.invoke(app, args), 2)
    for n in needles:
        assert n in line, line
    assert "--help" in line


def test_no_arguments_still_print_the_help():
    r = runner.invoke(app, [])
    assert "Usage" in r.output and "simulate" in r.output


def _tiny_branch_case(tmp_path, value: float):
    from dataclasses import replace

    from pssynth import cases
    from pssynth.powersys.casefile import case_to_dict, dumps_case

    c = cases.load("two-area")
    ln = c.lines[2]
    text = dumps_case(replace(c, lines=(*c.lines[:2], replace(ln, x_ohm_per_km=1.0,
                                                              r_ohm_per_km=0.0),
                                        *c.lines[3:])))
    # written as text: the Case refuses to be built with the tiny value itself
    text = text.replace("x_ohm_per_km = 1.0", f"x_ohm_per_km = {value!r}", 1)
    p = tmp_path / "tiny.toml"
    p.write_text(text)
    assert case_to_dict  # the layout the text follows
    return p


@pytest.mark.parametrize("value", [1e-300, 1e-15, 1e-9])
@pytest.mark.parametrize("cmd", [["powerflow"], ["simulate", "--t-end", "1"], ["modes"]])
def test_a_near_zero_impedance_is_one_line_without_library_warnings(tmp_path, value, cmd):
    p = _tiny_branch_case(tmp_path, value)
    r = runner.invoke(app, [cmd[0], str(p), *cmd[1:]])
    line = _one_line(r, 2)
    assert line.startswith(f"error: {p}: line['L7-8a']: expected a series impedance of at "
                           "least 1e-06 pu")
    assert "Warning" not in r.output


def test_a_near_zero_impedance_in_a_raw_file(kundur_raw_text, tmp_path):
    lines = kundur_raw_text.splitlines()
    # the first branch record after "END OF GENERATOR DATA": R, X set to ~0
    k = next(i for i, ln in enumerate(lines) if "begin branch data" in ln.lower()) + 1
    f = lines[k].split(",")
    f[3], f[4] = "0.0", "1e-12"
    lines[k] = ",".join(f)
    p = tmp_path / "tiny.raw"
    p.write_text("\n".join(lines) + "\n")
    line = _one_line(runner.invoke(app, ["powerflow", str(p)]), 2)
    assert "expected a series impedance of at least 1e-06 pu" in line


@pytest.fixture
def kundur_raw_text():
    andes = pytest.importorskip("andes")
    from pathlib import Path

    return (Path(andes.__file__).parent / "cases" / "kundur" / "kundur.raw").read_text()


@pytest.mark.parametrize("args, flag", [
    (["simulate", "two-area", "--t-end", "1", "--csv", "{d}/no/run.csv"], "--csv"),
    (["simulate", "two-area", "--t-end", "1", "--plot", "{d}/no/p.png"], "--plot"),
    (["modes", "two-area", "--plot", "{d}/no/m.png"], "--plot"),
    (["design", "two-area", "--method", "static", "-o", "{d}/no/d.json"], "-o"),
    (["reduce", "two-area", "--keep", "A", "--order", "8", "-o", "{d}/no/r.json"], "-o"),
])
def test_output_path_errors_name_the_given_path_before_the_run(tmp_path, args, flag):
    args = [a.format(d=tmp_path) for a in args]
    given = args[args.index(flag) + 1]
    line = _one_line(runner.invoke(app, args), 2)
    assert line.startswith(f"error: {flag} {given}: cannot write there: no folder")
    assert ".tmp" not in line


def test_a_write_failing_midway_names_the_given_path(tmp_path, monkeypatch):
    """A folder that vanishes between the check and the write (or a full disk)."""
    import pssynth.fileio as fio

    def boom(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(fio.tempfile, "mkstemp", boom)
    out = tmp_path / "run.csv"
    r = runner.invoke(app, ["simulate", "two-area", "--t-end", "0.5", "--no-fault", "--csv",
                            str(out)])
    line = _one_line(r, 2)
    assert line == (f"error: {out}: cannot write the trajectory CSV (No space left on "
                    "device); give a path in an existing, writable folder")
