"""Export of designed PSSs: dyr (IEEEST) round trip through pssynth's reader, json/text."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from pssynth.assess.design import Design
from pssynth.cli import app
from pssynth.errors import CaseDataError
from pssynth.interop import load_any
from pssynth.interop.dynmap import pss_ieeest
from pssynth.interop.dyr import parse_dyr
from pssynth.interop.export import (ExportError, generator_keys, ieeest_of, ieeest_transfer,
                                    read_json, read_text, to_dyr, to_json, to_text,
                                    transfer_function)
from pssynth.powersys.models.pss import PssController, controller_from_device

S = 1j * np.logspace(-3, 3, 61)       # rad/s, beyond the band the exporter checks


def _rel(a, b):
    return float(np.max(np.abs(a - b) / np.abs(b)))


def _lead_lag_design(names):
    ks = {}
    for k, g in enumerate(names):
        ks[g] = PssController.lead_lag(tw_s=10.0, k=20.0 + 3 * k, t1_s=0.05 + 0.01 * k,
                                       t2_s=0.02, t3_s=3.0, t4_s=5.4, vs_min=-0.2,
                                       vs_max=0.2)
    return Design(method="conventional", case="kundur", controllers=ks,
                  parameters={g: {"K": 20.0 + 3 * k} for k, g in enumerate(names)})


def _general():
    """A 2nd-order controller with complex poles and zeros (not two real lead-lags)."""
    return PssController(tw_s=2.0, A=[[-1.0, -4.0], [1.0, 0.0]], B=[[1.0], [0.0]],
                         C=[[0.5, 3.0]], D=[[0.1]], vs_min=-0.1, vs_max=0.15)


# ------------------------------------------------------------------------------ dyr
def test_dyr_round_trip_through_the_pssynth_reader(kundur_raw, kundur_dyr, tmp_path):
    """Export → kundur_full.dyr + IEEEST records → load_any → the same slot TF (1e-9)."""
    case, _ = load_any(kundur_raw, dyr=kundur_dyr)
    names = [g.name for g in case.generators]
    design = _lead_lag_design(names)
    text = to_dyr(design, case)
    dyr = tmp_path / "kundur_pss.dyr"
    dyr.write_text(kundur_dyr.read_text() + text)
    back, rep = load_any(kundur_raw, dyr=dyr)
    ieeest = [e for e in rep.entries if e.record.startswith("IEEEST")]
    assert len(ieeest) == 4 and all(e.action == "mapped" for e in ieeest)
    for g in back.generators:
        got = controller_from_device(g.pss)
        want = design.controllers[g.name]
        assert _rel(got.transfer_function(S), want.transfer_function(S)) < 1e-9
        assert (got.vs_min, got.vs_max) == (want.vs_min, want.vs_max)
        assert got.tw_s == want.tw_s


def test_dyr_records_name_bus_and_machine_id(kundur_raw, kundur_dyr):
    case, _ = load_any(kundur_raw, dyr=kundur_dyr)
    keys = generator_keys(case)
    assert keys == {g.name: (g.bus, g.name.split("-")[1]) for g in case.generators}
    recs = parse_dyr(to_dyr(_lead_lag_design(list(keys)), case), file="x.dyr")
    assert [(r.bus, r.gen_id, r.model) for r in recs] == [
        (b, i, "IEEEST") for b, i in keys.values()]
    for r in recs:
        assert r.params["IC"] == 1 and r.params["T5"] == r.params["T6"] == 10.0


def _ieeest(p, s):
    """PSS/E's IEEEST (speed input, no limits), written out here independently."""
    filt = (1 + p["A5"] * s + p["A6"] * s ** 2) / (
        (1 + p["A1"] * s + p["A2"] * s ** 2) * (1 + p["A3"] * s + p["A4"] * s ** 2))
    return (p["KS"] * filt * (1 + p["T1"] * s) / (1 + p["T2"] * s) * (1 + p["T3"] * s)
            / (1 + p["T4"] * s) * s * p["T5"] / (1 + s * p["T6"]))


def test_ieeest_records_are_exact_also_for_a_general_second_order():
    """The IEEEST formula with the exported parameters vs the controller."""
    for k in (PssController.lead_lag(tw_s=1.4, k=5.0, t1_s=0.154, t2_s=0.033),
              PssController.lead_lag(tw_s=3.0, k=-2.0, t1_s=0.0, t2_s=0.1, t3_s=0.3,
                                     t4_s=0.1),
              PssController.static_gain(3.0, 5.0), _general()):
        r = ieeest_of(k)
        assert _rel(_ieeest(r.params, S), k.transfer_function(S)) < 1e-9
        assert _rel(ieeest_transfer(r.params, S), _ieeest(r.params, S)) < 1e-14
        assert r.max_rel_error < 1e-12


def test_general_second_order_goes_to_the_filter_and_reads_back_exactly():
    """The filter form exported is read back (pss model ieeest) as the same controller."""
    from pssynth.powersys.models.pss import controller_from_device

    k = _general()
    r = ieeest_of(k)
    assert r.uses_filter and r.params["T2"] == r.params["T4"] == 0.0
    assert r.params["A1"] == pytest.approx(0.25) and r.params["A2"] == pytest.approx(0.25)
    m = pss_ieeest({n: v for n, v in r.params.items()})
    assert m.action == "mapped" and m.device.model == "ieeest"
    back = controller_from_device(m.device)
    assert _rel(back.transfer_function(S), k.transfer_function(S)) < 1e-9


def test_dyr_refusals_say_why():
    integ = PssController(tw_s=1.0, A=[[0.0]], B=[[1.0]], C=[[1.0]], D=[[0.0]])
    with pytest.raises(ExportError, match="s = 0"):
        ieeest_of(integ)
    unstable = PssController(tw_s=1.0, A=[[0.5]], B=[[1.0]], C=[[1.0]], D=[[1.0]])
    with pytest.raises(ExportError, match="unstable pole"):
        ieeest_of(unstable)
    big = PssController(tw_s=1.0, A=-np.diag([1.0, 2.0, 3.0, 4.0, 5.0]),
                        B=np.ones((5, 1)), C=np.ones((1, 5)), D=[[1.0]])
    with pytest.raises(ExportError, match="more than IEEEST"):
        ieeest_of(big)
    with pytest.raises(ExportError, match="identically zero"):
        ieeest_of(PssController.washout_only(1.0))


def test_dyr_export_refuses_as_a_whole_and_unknown_generators(kundur_raw, kundur_dyr):
    case, _ = load_any(kundur_raw, dyr=kundur_dyr)
    g = case.generators
    unstable = PssController(tw_s=1.0, A=[[0.5]], B=[[1.0]], C=[[1.0]], D=[[1.0]])
    with pytest.raises(ExportError, match=g[1].name):
        to_dyr({g[0].name: _general(), g[1].name: unstable}, case)
    with pytest.raises(CaseDataError, match="G99"):
        to_dyr({"G99": _general()}, case)


# ------------------------------------------------------------------ json and text
def _mixed():
    return {"G1": PssController.lead_lag(tw_s=10.0, k=20.0, t1_s=0.05, t2_s=0.02,
                                         t3_s=3.0, t4_s=5.4, vs_min=-0.2, vs_max=0.2),
            "G2": _general(),
            "G3": PssController.static_gain(3.0, 5.0),
            "G4": PssController(tw_s=1.0, A=np.array([[-2.0, 1.0, 0.3], [0.0, -3.0, 1.0],
                                                       [0.1, 0.0, -7.0]]) / 3.0,
                                B=[[1.0], [0.2], [1.0 / 3.0]], C=[[0.1, -2.0, 1e-3]],
                                D=[[0.7]])}


@pytest.mark.parametrize("fmt", ["json", "text"])
def test_state_space_export_rereads_to_the_same_controllers(fmt, tmp_path):
    ks = _mixed()
    p = tmp_path / f"pss.{fmt}"
    p.write_text(to_json(ks) if fmt == "json" else to_text(ks))
    back = read_json(p) if fmt == "json" else read_text(p)
    assert back.keys() == ks.keys()
    for g in ks:
        assert back[g] == ks[g]          # bit-identical matrices, Tw and limits


def test_transfer_function_coefficients_match_the_state_space():
    data = json.loads(to_json(_mixed()))
    for g, k in _mixed().items():
        rec = data["controllers"][g]
        for key, washout in (("controller_tf", False), ("slot_tf", True)):
            num, den = np.array(rec[key]["num"]), np.array(rec[key]["den"])
            tf = np.polyval(num, S) / np.polyval(den, S)
            want = k.transfer_function(S) if washout else (
                k.transfer_function(S) * (1 + S * k.tw_s) / (S * k.tw_s))
            assert _rel(tf, want) < 1e-9
        assert len(transfer_function(k)[1]) == k.order + 1


def test_text_reader_reports_malformed_lines(tmp_path):
    p = tmp_path / "bad.txt"
    p.write_text("[G1]\ntw_s = 1.0\nA = 1, x\norder = 1\n")
    with pytest.raises(CaseDataError, match="G1"):
        read_text(p)
    p.write_text("tw_s = 1.0\n")
    with pytest.raises(CaseDataError, match="expected"):
        read_text(p)


# ------------------------------------------------------------------------------ CLI
runner = CliRunner()


def test_cli_export_formats_and_exit_codes(kundur_raw, kundur_dyr, tmp_path):
    case, _ = load_any(kundur_raw, dyr=kundur_dyr)
    d = _lead_lag_design([g.name for g in case.generators])
    dj = d.save(tmp_path / "d.json")
    for fmt in ("json", "text"):
        out = tmp_path / f"o.{fmt}"
        res = runner.invoke(app, ["export", str(dj), "--format", fmt, "-o", str(out)])
        assert res.exit_code == 0, res.output
        back = read_json(out) if fmt == "json" else read_text(out)
        assert back == dict(d.controllers)
    out = tmp_path / "o.dyr"
    res = runner.invoke(app, ["export", str(dj), "--format", "dyr", "-o", str(out),
                              "--case", str(kundur_raw), "--dyr", str(kundur_dyr)])
    assert res.exit_code == 0, res.output
    assert len(parse_dyr(out.read_text(), file="o.dyr")) == 4
    # bad input: dyr without the case, an unknown format, a broken design file
    res = runner.invoke(app, ["export", str(dj), "--format", "dyr", "-o", str(out)])
    assert res.exit_code == 2 and "--case" in res.output
    res = runner.invoke(app, ["export", str(dj), "--format", "xml", "-o", str(out)])
    assert res.exit_code == 2
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    res = runner.invoke(app, ["export", str(bad), "--format", "json", "-o", str(out)])
    assert res.exit_code == 2
    # a controller IEEEST cannot hold: run failed (1), nothing written
    g0 = case.generators[0].name
    integ = PssController(tw_s=1.0, A=[[0.0]], B=[[1.0]], C=[[1.0]], D=[[0.0]])
    di = Design(method="dynamic", case="kundur", controllers={g0: integ}).save(
        tmp_path / "di.json")
    out2 = tmp_path / "never.dyr"
    res = runner.invoke(app, ["export", str(di), "--format", "dyr", "-o", str(out2),
                              "--case", str(kundur_raw), "--dyr", str(kundur_dyr)])
    assert res.exit_code == 1 and "s = 0" in res.output and not out2.exists()
