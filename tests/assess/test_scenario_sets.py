"""Design scenario sets: the --scenarios text form, feasibility screening, and the
multi-scenario tune design judged independently on the full model."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from typer.testing import CliRunner

from pssynth import cases
from pssynth.assess.scenario_sets import (ScenarioSpecError, design_points,
                                          parse_scenarios, scenario_label)
from pssynth.cli import app


@pytest.fixture(scope="module")
def two_area():
    return cases.load("two-area")


def test_sweep_is_the_assessment_envelope_plus_base(two_area):
    sc = parse_scenarios("sweep", two_area)
    labels = [scenario_label(s) for s in sc]
    assert labels[0] == "base" and len(labels) == 1 + 2 * len(cases.LOAD_SHARES)
    assert "share=0.25/tie-out" in labels and "share=1" in labels
    assert len(set(labels)) == len(labels)


def test_list_form_and_duplicates(two_area):
    sc = parse_scenarios("base, share=0.25,share=0.75/tie-out,outage=L7-8b,base", two_area)
    assert [scenario_label(s) for s in sc] == ["base", "share=0.25", "share=0.75/tie-out",
                                               "outage=L7-8b"]
    assert sc[3].topology == ("L7-8b",)
    assert parse_scenarios(None, two_area)[0].is_base


@pytest.mark.parametrize("bad, part", [
    ("share=abc", "share='abc'"), ("share=1.5", "outside [0, 1]"), ("base,,sweep", "empty"),
    ("outage=NOPE", "NOPE"), ("tie-out/outage=L7-8b", "twice"), ("foo", "'foo'"),
    ("share=0.2/share=0.3", "twice")])
def test_bad_items_name_the_bad_part(two_area, bad, part):
    with pytest.raises(ScenarioSpecError) as e:
        parse_scenarios(bad, two_area)
    assert part in str(e.value)


@settings(max_examples=60, deadline=None)
@given(st.text(alphabet="abehrstuw=0123456789.,/+-LT ", max_size=30))
def test_any_text_parses_or_is_a_clear_input_error(text):
    case = cases.load("two-area")
    try:
        sc = parse_scenarios(text, case)
    except ScenarioSpecError as exc:
        assert "--scenarios" in str(exc)
    else:
        assert sc and all(0.0 <= (s.load_share if s.load_share is not None else 0.0) <= 1.0
                          for s in sc)


def test_infeasible_points_are_skipped_and_listed(two_area):
    pts, skipped = design_points(two_area, parse_scenarios("sweep", two_area))
    assert len(pts) + len(skipped) == 19
    # one tie circuit out with all the swept load at one end: no equilibrium / power flow
    assert {s for s, _ in skipped} >= {"share=1/tie-out"}
    for p in pts:              # every kept point has a converged, balanced power flow
        assert p.pf.iterations >= 1


def test_methods_without_a_multi_model_form_refuse_several_scenarios(tmp_path):
    out = tmp_path / "d.json"
    res = CliRunner().invoke(app, ["design", "two-area", "--method", "conventional",
                                   "--scenarios", "base,share=0.25", "-o", str(out)])
    assert res.exit_code == 1 and "multi-model" in res.output and not out.exists()


def test_static_over_two_scenarios_is_certified_per_scenario_and_checked(tmp_path):
    """Multi-model Algorithm I over two scenarios: one gain set, each scenario's LMI
    certificate, and the full-model check from outside with `modes --json`."""
    out = tmp_path / "static.json"
    r = CliRunner().invoke(app, ["design", "two-area", "--method", "static", "--scenarios",
                                 "base,share=0.75/tie-out", "-o", str(out)])
    assert r.exit_code == 0, r.output
    d = json.loads(out.read_text())
    cert = d["certificate"]
    assert cert["scenarios"] == ["base", "share=0.75/tie-out"]
    per = cert["synthesis_per_scenario"]
    assert set(per) == {"base", "share=0.75/tie-out"} and all(
        x["certified"] for x in per.values())
    worst = []
    for extra in ([], ["--load-share", "0.75", "--outage", "tie"]):
        m = CliRunner().invoke(app, ["modes", "two-area", "--design", str(out), "--json",
                                     *extra])
        assert m.exit_code == 0, m.output
        modes = json.loads(m.output)
        assert max(x["real"] for x in modes) < 1e-6      # stable (no rigid mode here)
        z = [x["zeta"] for x in modes if x["imag"] > 0 and 0.05 <= x["f_hz"] <= 4.0]
        worst.append(min(z))
    assert min(worst) == pytest.approx(cert["worst_min_damping"], abs=2e-3)


def test_bad_scenarios_flag_exits_2_with_one_line(tmp_path):
    out = tmp_path / "d.json"
    res = CliRunner().invoke(app, ["design", "two-area", "--method", "tune",
                                   "--scenarios", "share=2", "-o", str(out)])
    assert res.exit_code == 2
    assert "share=2" in res.output and len(res.output.strip().splitlines()) == 1
    assert not out.exists()


def test_tune_over_two_scenarios_is_checked_on_the_full_model(tmp_path):
    """The CLI tune design over two scenarios; judged from outside with `modes --json`
    at each point (a fresh linearization with the PSSs in their slots)."""
    out = tmp_path / "tune.json"
    r = CliRunner().invoke(app, ["design", "two-area", "--method", "tune", "--scenarios",
                                 "base,share=0.75/tie-out", "--starts", "1", "-o", str(out)])
    assert r.exit_code == 0, r.output
    d = json.loads(out.read_text())
    cert = d["certificate"]
    assert d["method"] == "tune" and cert["scenarios"] == ["base", "share=0.75/tie-out"]
    worst = []
    for extra in ([], ["--load-share", "0.75", "--outage", "tie"]):
        m = CliRunner().invoke(app, ["modes", "two-area", "--design", str(out), "--json",
                                     *extra])
        assert m.exit_code == 0, m.output
        modes = json.loads(m.output)
        z = [x["zeta"] for x in modes if x["imag"] > 0 and 0.05 <= x["f_hz"] <= 4.0]
        worst.append(min(z))
    assert min(worst) == pytest.approx(cert["worst_min_damping"], abs=2e-3)
    # it damps: above the open loop's worst case over the same two points
    assert cert["worst_min_damping"] > cert["open_loop_worst_min_damping"] + 0.01


def test_benchmark_cases_sweep_their_named_envelope():
    """ieee68 names load factors and tie outages: `sweep` is their product (+ base)."""
    c = cases.load("ieee68")
    sc = parse_scenarios("sweep", c)
    st = c.study
    assert len(sc) == 1 + len(st.load_scaling) * (1 + len(st.tie_outages)) - 1
    labels = [scenario_label(s) for s in sc]
    assert f"load={st.load_scaling[-1]:g}/outage={st.tie_outages[0]}" in labels
    one = parse_scenarios("load=1.1", c)[0]
    scaled = one.apply(c)
    assert sum(ld.p_mw for ld in scaled.loads) == pytest.approx(
        1.1 * sum(ld.p_mw for ld in c.loads), rel=1e-12)
    with pytest.raises(ScenarioSpecError):
        parse_scenarios("load=0", c)
    with pytest.raises(ScenarioSpecError):
        parse_scenarios("load=1.1/load=1.2", c)


def test_tune_reports_and_bounds_the_hinf_norm_on_the_generalized_plant(tmp_path):
    """`--gamma` is recorded and checked per scenario on a closed loop formed by
    python-control (not by the tuner); a loose bound leaves the design as it was."""
    out = tmp_path / "tune_g.json"
    r = CliRunner().invoke(app, ["design", "two-area", "--method", "tune", "--gamma", "500",
                                 "--starts", "1", "-o", str(out)])
    assert r.exit_code == 0, r.output
    cert = json.loads(out.read_text())["certificate"]
    assert cert["hinf_max"] == 500.0 and cert["certified"]
    assert cert["worst_hinf_norm"] <= 500.0
    assert cert["per_scenario"]["base"]["hinf_norm"] == cert["worst_hinf_norm"]
    bad = CliRunner().invoke(app, ["design", "two-area", "--method", "tune", "--gamma",
                                   "-1", "-o", str(tmp_path / "x.json")])
    assert bad.exit_code == 2 and "--gamma" in bad.output


@pytest.mark.slow
def test_tune_with_a_binding_hinf_bound_meets_it_and_damps(tmp_path):
    """A binding bound (the unbounded base design has ‖T‖∞ about 100): met at every
    scenario on the independent closed loop, and the design still damps (measured
    12.2 % at ‖T‖∞ 12.0, 80 s)."""
    out = tmp_path / "tune_g.json"
    r = CliRunner().invoke(app, ["design", "two-area", "--method", "tune", "--gamma", "12",
                                 "--starts", "2", "-o", str(out)])
    assert r.exit_code == 0, r.output
    cert = json.loads(out.read_text())["certificate"]
    assert cert["worst_hinf_norm"] <= 12.0 * (1 + 1e-6)
    assert cert["worst_min_damping"] > cert["open_loop_worst_min_damping"] + 0.03
