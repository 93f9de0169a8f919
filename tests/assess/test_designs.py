"""Designs wired to the power model: Algorithm I on two-area, checked independently."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from pssynth import cases
from pssynth.assess.design import Design
from pssynth.assess.designs import closed_loop_check, design_static
from pssynth.cli import app
from pssynth.powersys import linearize, solve_power_flow


@pytest.fixture(scope="module")
def static_design():
    return design_static(cases.load("two-area"))


def test_static_design_is_decentralized_bounded_and_stable(static_design):
    d = static_design
    assert set(d.controllers) == {"G1", "G2", "G3", "G4"}
    gains = np.array([p["K"] for p in d.parameters.values()])
    assert np.sum(gains ** 2) < 4 * 5 ** 2          # ‖K‖² < κL κQ² (Table 5.1 bounds)
    # every controller is the fixed lead-lag with the designed gain
    for g, k in d.controllers.items():
        assert k.order == 1 and k.tw_s == 1.4
        assert k.dc_gain == pytest.approx(d.parameters[g]["K"])
    # independent: linearise the full model with the PSSs in their slots
    c = cases.load("two-area")
    pf = solve_power_flow(c)
    lin = linearize(c, pf, pss=dict(d.controllers), angle_reference="G1")
    assert np.max(np.linalg.eigvals(lin.A).real) < 0
    chk = closed_loop_check(c, d.controllers, pf=pf)
    assert chk == d.certificate["full_model_check"]
    assert d.certificate["certified"] is True
    assert len(d.certificate["xi"]) == 4 and all(x > 0 for x in d.certificate["xi"])
    # ξ_i >= 1 is stated plainly, whichever way it comes out
    assert d.certificate["xi_at_least_1"] == (min(d.certificate["xi"]) >= 1)


def test_static_design_raises_the_least_damping_of_the_slowest_mode(static_design):
    c = cases.load("two-area")
    open_loop = closed_loop_check(c, None)
    chk = static_design.certificate["full_model_check"]
    assert chk["spectral_abscissa"] < open_loop["spectral_abscissa"]
    assert chk["min_damping"] >= open_loop["min_damping"] - 1e-9


def test_design_cli_writes_a_loadable_file(tmp_path):
    out = tmp_path / "static.json"
    res = CliRunner().invoke(app, ["design", "two-area", "--method", "static", "-o", str(out)])
    assert res.exit_code == 0, res.output
    d = Design.load(out)
    assert d.method == "static" and d.certificate["certified"] is True
    data = json.loads(out.read_text())
    for key in ("certified", "spectral_abscissa", "min_damping", "xi", "lmi_min_eigs"):
        assert key in data["certificate"]
    assert "cvxpy" in data["versions"] and data["settings"]["gain_bounds"] == [4.0, 5.0]
    res = CliRunner().invoke(app, ["simulate", "two-area", "--design", str(out), "--t-end", "2"])
    assert res.exit_code == 0, res.output


@pytest.mark.parametrize("args", [["--method", "magic"], ["--method", "static",
                                                          "--gain-bounds", "x"]])
def test_design_cli_bad_input(tmp_path, args):
    out = tmp_path / "d.json"
    res = CliRunner().invoke(app, ["design", "two-area", "-o", str(out), *args])
    assert res.exit_code == 2
    assert not out.exists()


def test_dynamic_design_refuses_an_unknown_option():
    from pssynth.assess.designs import DynamicDesignOptions, design_dynamic
    from pssynth.errors import OptionError

    with pytest.raises(OptionError, match="oder"):
        design_dynamic(cases.load("two-area"), oder=1)
    with pytest.raises(OptionError, match="options"):
        design_dynamic(cases.load("two-area"), options={"order": 1})
    assert DynamicDesignOptions().max_iter == 30


def test_the_check_reports_the_slow_modes_under_the_band():
    """closed_loop_check leaves the modes under 0.05 Hz out of its least damping and
    reports how fast they decay: zeta of Re(lambda) + j 2 pi 0.05, here recomputed from
    the eigenvalues of an independent linearization (two-area-weak's open loop has a
    0.044 Hz mode)."""
    c = cases.load("two-area-weak")
    pf = solve_power_flow(c)
    chk = closed_loop_check(c, None, pf=pf)
    lam = np.linalg.eigvals(linearize(c, pf, angle_reference=c.slack_generator.name).A)
    w_lo = 2 * np.pi * 0.05
    slow = lam[(lam.imag > 1e-3 * w_lo) & (lam.imag < w_lo)]
    assert slow.size
    edge = -slow.real / np.hypot(slow.real, w_lo)
    k = int(np.argmin(edge))
    assert chk["below_band_edge_damping"] == pytest.approx(edge[k], rel=1e-6)
    assert chk["below_band_f_hz"] == pytest.approx(slow[k].imag / (2 * np.pi), rel=1e-6)


def test_a_slow_mode_less_damped_than_the_band_is_noted():
    from pssynth.assess.designs import _below_band_note

    quick = {"below_band_edge_damping": 0.30, "below_band_f_hz": 0.04}
    slow = {"below_band_edge_damping": 0.01, "below_band_f_hz": 0.047}
    assert _below_band_note({}, quick, 0.08) is None
    note = _below_band_note({"per_scenario": {"base": quick, "share=0.25": slow}}, quick,
                            0.08)
    assert note.startswith("note:") and "0.047 Hz" in note and "share=0.25" in note
    assert _below_band_note({}, {"below_band_edge_damping": None}, 0.08) is None
