"""Run-length bounds and event checks of simulate / assess: refused before the run, one
line, exit 2 (never a hang)."""

from __future__ import annotations

import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from pssynth import cases
from pssynth.cli import app
from pssynth.errors import CaseDataError, OptionError
from pssynth.powersys import Fault, simulate, solve_power_flow
from pssynth.powersys.simulation import MAX_STEPS, MAX_T_END_S, MIN_STEP_S, check_run_bounds

runner = CliRunner()


def _one_error_line(r, *needles):
    assert r.exit_code == 2, r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.output
    for n in needles:
        assert n in lines[0], lines[0]


@pytest.mark.parametrize("args, needles", [
    (["--t-end", "1e9"], ["--t-end", f"at most {MAX_T_END_S:g} s"]),
    (["--step", "1e-9"], ["--step", f"at least {MIN_STEP_S:g} s"]),
    (["--t-end", "1000", "--step", "0.001"], ["1000000 steps", f"limit of {MAX_STEPS}"]),
    (["--t-end", "-1"], ["--t-end", "positive"]),
    (["--t-end", "nan"], ["--t-end", "positive"]),
    (["--t-end", "inf"], ["--t-end"]),
    (["--step", "0"], ["--step", "positive"]),
    (["--t-end", "1", "--step", "2"], ["--step = 2 s exceeds --t-end = 1 s"]),
])
def test_simulate_refuses_unbounded_runs_at_once(args, needles):
    t0 = time.perf_counter()
    r = runner.invoke(app, ["simulate", "two-area", *args])
    _one_error_line(r, *needles)
    assert time.perf_counter() - t0 < 5.0


def test_the_step_bound_uses_the_case_study_length():
    # no --t-end: the case's own study length (two-area: 30 s) with a tiny step
    r = runner.invoke(app, ["simulate", "two-area", "--step", "1e-4"])
    _one_error_line(r, "300000 steps")


@pytest.mark.parametrize("args, needles", [
    (["--t-end", "-1"], ["assess: --t-end", "positive"]),
    (["--t-end", "1e9"], ["assess: --t-end"]),
    (["--step", "-0.01"], ["assess: --step"]),
])
def test_assess_refuses_bad_run_flags(tmp_path, args, needles):
    r = runner.invoke(app, ["assess", "two-area", "--sweep", "none", "--topology", "intact",
                            "--workers", "1", *args, "-o", str(tmp_path / "o")])
    _one_error_line(r, *needles)
    assert not (tmp_path / "o").exists()


@settings(max_examples=200, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True),
       st.floats(allow_nan=True, allow_infinity=True))
def test_check_run_bounds_admits_exactly_the_bounded_runs(t_end, step):
    ok = (all(x == x and abs(x) != float("inf") and x > 0 for x in (t_end, step))
          and t_end <= MAX_T_END_S and MIN_STEP_S <= step <= t_end)
    try:
        n = check_run_bounds(t_end, step)
    except OptionError as exc:
        assert "\n" not in str(exc)
        assert not ok or t_end / step > MAX_STEPS * (1 - 1e-12)
    else:
        assert ok and 1 <= n <= MAX_STEPS and n >= t_end / step - 1e-6


def test_api_simulate_checks_the_bounds_before_the_power_flow_is_used():
    c = cases.load("two-area")
    pf = solve_power_flow(c)
    with pytest.raises(OptionError, match="t_end_s: expected at most"):
        simulate(c, pf, events=[Fault(6, 1.0, 0.1)], t_end_s=1e9)


# ---------------------------------------------------------------- events and flags


def test_zero_duration_fault_is_refused():
    r = runner.invoke(app, ["simulate", "two-area", "--fault", "6:1.0:0", "--t-end", "2"])
    _one_error_line(r, "--fault 6:1.0:0", "duration > 0")
    with pytest.raises(CaseDataError, match="duration > 0"):
        Fault(bus=6, t_on_s=1.0, duration_s=0.0)


def test_fault_after_the_end_is_refused():
    r = runner.invoke(app, ["simulate", "two-area", "--fault", "6:50:0.1", "--t-end", "3"])
    _one_error_line(r, "at 50 s is after the end", "[0, 3] s")


def test_fault_still_on_at_the_end_warns():
    r = runner.invoke(app, ["simulate", "two-area", "--fault", "6:1:5", "--t-end", "2"])
    assert r.exit_code == 0, r.output
    warn = [ln for ln in r.output.splitlines() if ln.startswith("warning:")]
    assert len(warn) == 1 and "cleared at 6 s, after the end" in warn[0]
    c = cases.load("two-area")
    with pytest.warns(UserWarning, match="the run ends with the fault on"):
        tr = simulate(c, solve_power_flow(c), events=[Fault(6, 0.5, 5.0)], t_end_s=1.0)
    assert tr.stats["warnings"] and "fault on" in tr.stats["warnings"][0]


def test_permanent_fault_said_so_does_not_warn(recwarn):
    c = cases.load("two-area")
    tr = simulate(c, solve_power_flow(c), events=[Fault(6, 0.5, z_pu=0.5j)], t_end_s=0.7)
    assert not tr.stats["warnings"]
    assert not [w for w in recwarn if "fault on" in str(w.message)]


@pytest.mark.parametrize("tol", ["-1", "0", "nan"])
def test_reduce_refuses_a_non_positive_tolerance(tol):
    r = runner.invoke(app, ["reduce", "two-area", "--keep", "A", "--tol", tol])
    _one_error_line(r, "--tol", "positive")


def test_reduce_api_refuses_a_negative_tolerance():
    from pssynth.powersys.reduction import reduce_external

    c = cases.load("two-area")
    with pytest.raises(OptionError, match="tol: expected a positive"):
        reduce_external(c, solve_power_flow(c), keep=["A"], tol=-1.0)


def test_assess_t_end_before_the_disturbance_is_refused(tmp_path):
    r = runner.invoke(app, ["assess", "two-area", "--sweep", "none", "--topology", "intact",
                            "--workers", "1", "--t-end", "0.5", "-o", str(tmp_path / "o")])
    _one_error_line(r, "ends before the disturbance")


@pytest.mark.parametrize("value, needle", [("1e308", "base_mva: expected a system base up to"),
                                           ("1e7", "base_mva"), ("-100", "positive")])
def test_absurd_base_mva_is_refused_at_case_validation(tmp_path, value, needle):
    from pssynth.powersys.casefile import dumps_case

    text = dumps_case(cases.load("two-area"))
    p = tmp_path / "c.toml"
    p.write_text(text.replace("base_mva = 100.0", f"base_mva = {value}", 1))
    assert f"base_mva = {value}" in p.read_text()
    r = runner.invoke(app, ["powerflow", str(p)])
    _one_error_line(r, str(p), needle)


def test_absurd_f_hz_is_refused(tmp_path):
    from pssynth.powersys.casefile import dumps_case

    text = dumps_case(cases.load("two-area"))
    p = tmp_path / "c.toml"
    p.write_text(text.replace("f_hz = 50.0", "f_hz = 1e9", 1))
    r = runner.invoke(app, ["powerflow", str(p)])
    _one_error_line(r, "f_hz")
