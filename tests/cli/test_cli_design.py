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
    assert design_summary_line({}) == "certified: None"
    assert "gamma" not in design_summary_line({"gamma": True})    # not a number


@pytest.mark.parametrize("bad", ["-0.1", "1.5", "nan"])
def test_zeta_min_out_of_range_is_a_clear_input_error(tmp_path, bad):
    out = tmp_path / "d.json"
    res = CliRunner().invoke(app, ["design", "two-area-weak", "--method", "homotopy",
                                   "--zeta-min", bad, "-o", str(out)])
    assert res.exit_code == 2, res.output
    assert "zeta_min" in res.output and not out.exists()
