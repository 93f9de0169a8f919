"""The design command's summary line and its input checks (no synthesis run)."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from pssynth.cli import app, design_summary_line


def test_summary_line_without_xi_and_with_norms():
    """Methods without interconnection bounds (homotopy, h2hinf) carry xi = None."""
    cert = {"certified": True, "xi": None, "gamma": 6.164, "hinf_norm": 6.103,
            "gamma_over_gamma_star": 1.72,
            "full_model_check": {"spectral_abscissa": -0.5867, "min_damping": 0.0503,
                                 "interarea_f_hz": 1.285, "interarea_zeta": 0.0943}}
    line = design_summary_line(cert)
    assert "xi" not in line and "gamma = 6.164" in line and "least damping 0.0503" in line
    line = design_summary_line({"certified": True, "xi": [0.0472, 0.04379]})
    assert "xi = [0.0472, 0.0438]" in line
    assert "xi = [2.2e-06]" in design_summary_line({"certified": True, "xi": [2.2e-6]})
    assert design_summary_line({}) == "certified: None"
    assert "gamma" not in design_summary_line({"gamma": True})    # not a number


@pytest.mark.parametrize("bad", ["-0.1", "1.5", "nan"])
def test_zeta_min_out_of_range_is_a_clear_input_error(tmp_path, bad):
    out = tmp_path / "d.json"
    res = CliRunner().invoke(app, ["design", "two-area-weak", "--method", "homotopy",
                                   "--zeta-min", bad, "-o", str(out)])
    assert res.exit_code == 2, res.output
    assert "zeta_min" in res.output and not out.exists()


@pytest.mark.parametrize("method", ["static", "dynamic"])
@pytest.mark.parametrize("bad", ["-0.1", "1.5", "nan"])
def test_zeta_min_of_the_lmi_methods_is_checked_before_any_design(tmp_path, method, bad):
    out = tmp_path / "d.json"
    res = CliRunner().invoke(app, ["design", "two-area", "--method", method,
                                   "--zeta-min", bad, "-o", str(out)])
    assert res.exit_code == 2, res.output
    assert "zeta_min" in res.output and not out.exists()


@pytest.mark.parametrize("method", ["nbo", "conventional"])
def test_zeta_min_is_refused_by_the_baselines(tmp_path, method):
    out = tmp_path / "d.json"
    res = CliRunner().invoke(app, ["design", "two-area", "--method", method,
                                   "--zeta-min", "0.05", "-o", str(out)])
    assert res.exit_code == 2, res.output
    assert "--zeta-min" in res.output and not out.exists()


def test_static_damping_requirement_is_checked_on_the_full_model(tmp_path):
    """Algorithm I's LMIs have no damping region: --zeta-min is a requirement the
    certificate checks on a fresh full-model linearization. Below the damping the design
    reaches it is certified and recorded; above it the design is refused (exit 1, no
    file) with the measured figure in the reason."""
    import json

    from pssynth import cases
    from pssynth.assess.designs import closed_loop_check

    ok = tmp_path / "ok.json"
    res = CliRunner().invoke(app, ["design", "two-area", "--method", "static",
                                   "--zeta-min", "0.01", "-o", str(ok)])
    assert res.exit_code == 0, res.output
    d = json.loads(ok.read_text())
    cert = d["certificate"]
    assert cert["certified"] and cert["zeta_min"] == 0.01
    from pssynth.assess.design import Design

    design = Design.load(ok)
    zeta = closed_loop_check(cases.load("two-area"), design.controllers)["min_damping"]
    assert zeta == pytest.approx(cert["full_model_check"]["min_damping"], rel=1e-6)
    bad = tmp_path / "bad.json"
    res = CliRunner().invoke(app, ["design", "two-area", "--method", "static",
                                   "--zeta-min", f"{zeta + 0.01:.4f}", "-o", str(bad)])
    assert res.exit_code == 1, res.output
    assert "damping requirement" in res.output and not bad.exists()


def test_barrier_solver_is_refused_outside_the_lmi_methods(tmp_path):
    out = tmp_path / "d.json"
    res = CliRunner().invoke(app, ["design", "two-area", "--method", "h2hinf",
                                   "--solver", "barrier", "-o", str(out)])
    assert res.exit_code == 2, res.output
    assert "barrier" in res.output and not out.exists()
