"""ANDES spreadsheets: the same system as the raw/dyr import where the formats overlap."""

from __future__ import annotations

import numpy as np
import pytest

from pssynth.interop import load_any
from pssynth.powersys.powerflow import solve_power_flow


def test_kundur_xlsx_matches_the_raw_and_dyr_import(andes_cases, kundur_raw, kundur_dyr):
    x, rep = load_any(andes_cases / "kundur" / "kundur_full.xlsx")
    r, _ = load_any(kundur_raw, dyr=kundur_dyr)
    a, b = solve_power_flow(x), solve_power_flow(r)
    assert np.max(np.abs(a.v_pu - b.v_pu)) < 1e-9
    assert np.max(np.abs(a.va_deg - b.va_deg)) < 1e-7
    for gx, gr in zip(x.generators, r.generators):
        assert gx.machine == gr.machine           # M/2 → H, S10 = 0 → no saturation
        assert gx.exciter == gr.exciter and gx.governor == gr.governor
        assert gx.mva_base == gr.mva_base == 900.0
    exdc2 = [e for e in rep.entries if e.record.startswith("EXDC2")]
    assert len(exdc2) == 4 and all(e.action == "substituted" for e in exdc2)
    assert any(e.record == "system base" and e.action == "substituted" for e in rep.entries)
    assert any(e.record == "sheet Toggler" and e.action == "ignored" for e in rep.entries)


def test_ieee14_xlsx_matches_the_raw_network(andes_cases, ieee14_raw):
    x, rep = load_any(andes_cases / "ieee14" / "ieee14_full.xlsx")
    r, _ = load_any(ieee14_raw)
    a, b = solve_power_flow(x), solve_power_flow(r)
    assert np.max(np.abs(a.v_pu - b.v_pu)) < 1e-8
    assert np.max(np.abs(a.va_deg - b.va_deg)) < 1e-6
    assert not rep.refused                       # ESST3A and EXST1 are models now


@pytest.mark.parametrize("fname, model, expect", [
    ("kundur_sexs.xlsx", "SEXS", ("st1a", "mapped")),
    ("kundur_ieeeg1.xlsx", "IEEEG1", ("ieeeg1", "substituted")),   # UO/UC dropped
    ("kundur_exst1.xlsx", "EXST1", ("exst1", "substituted")),     # KC = 0.2
    ("kundur_ieeest.xlsx", "IEEEST", ("ieeest", "substituted")),   # VCU/VCL dropped
])
def test_andes_control_sheets(andes_cases, fname, model, expect):
    case, rep = load_any(andes_cases / "kundur" / fname)
    e = next(e for e in rep.entries if e.record.startswith(model))
    assert e.action == expect[1], e.detail
    if expect[0]:
        fams = {"st1a": "exciter", "exst1": "exciter", "tgov1": "governor", "ieeeg1": "governor",
                "ieeest": "pss"}
        assert getattr(case.generators[0], fams[expect[0]]).model == expect[0]
    if model == "EXST1":
        ex = case.generators[0].exciter.values      # its rate feedback and input limits
        assert ex["kf"] > 0 and ex["tf_s"] > 0 and ex["vi_max_pu"] == 0.2
    if model == "SEXS":
        sexs = dict(case.generators[0].exciter.params)
        # the sheet: TATB = 0.4, TB = 5, K = 20, TE = 0.83, EMIN = 0, EMAX = 5
        assert sexs == {"ka": 20.0, "ta_s": 0.83, "tb_s": 5.0, "tc_s": pytest.approx(2.0),
                        "efd_max_pu": 5.0, "efd_min_pu": 0.0, "tr_s": 0.0}


def test_openpyxl_is_a_runtime_dependency():
    """``.xlsx`` import works on a plain ``pip install .`` (pandas.read_excel needs it)."""
    import tomllib
    from pathlib import Path

    meta = tomllib.loads((Path(__file__).parents[2] / "pyproject.toml").read_text())
    deps = [d.replace(" ", "") for d in meta["project"]["dependencies"]]
    assert any(d.startswith("openpyxl>=") for d in deps)


def test_ieee39_full_genrou_xl_above_xd2_and_tgov1n(andes_cases):
    """G10's xl > x''d is kept with a warning (as ANDES's GENROU); TGOV1N → tgov1."""
    import warnings

    from pssynth.errors import PssynthWarning
    from pssynth.powersys import initialize

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PssynthWarning)
        case, rep = load_any(andes_cases / "ieee39" / "ieee39_full.xlsx")
    assert any("G10" in str(w.message) and "xl" in str(w.message) for w in caught)
    g10 = next(g for g in case.generators if g.name == "G10")
    assert g10.machine.values["xl"] > g10.machine.values["xd_pp"]
    assert all(g.governor.model == "tgov1" for g in case.generators)
    tg = [e for e in rep.entries if e.record.startswith("TGOV1N")]
    assert len(tg) == 10 and all(e.action == "mapped" for e in tg)
    assert not any(e.record.startswith(("sheet TGOV1N", "sheet ACEc")) and
                   e.action == "refused" for e in rep.entries)
    initialize(case, solve_power_flow(case))          # the dynamics accept G10
