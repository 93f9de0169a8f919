"""Dynamic model mapping of every supported dyr model (synthetic records on Kundur's raw)."""

from __future__ import annotations

import math

import pytest

from pssynth.interop.dynmap import fit_saturation
from pssynth.interop.psse import parse_raw

DYR = """\
 1 'GENSAL' 1  5.0 0.05 0.1  4.0 0.0  1.1 0.7 0.3 0.2 0.15 0.1 0.3 /
 1 'IEEEX1' 1  0.0 40.0 0.06 0.0 0.0 1.0 -1.0  0.0 0.46 0.1 1.0 0.0
               3.1 0.33 2.3 0.1 /
 1 'IEEEG1' 1  0 0  20.0 0.0 0.0 0.2 0.1 -0.1 1.0 0.0  0.3 0.3 0.0 7.0 0.7 0.0
               0.6 0.0 0.0 0.05 0.0 0.0 /
 2 'GENCLS' 1  6.0 1.0 /
 2 'SEXS'   1  0.1 10.0 100.0 0.05 -3.0 4.0 /
 3 'GENROU' 1  8.0 0.03 0.4 0.05 6.175 0.0 1.8 1.7 0.3 0.55 0.25 0.2 0.05 0.3 /
 3 'ESST1A' 1  1 1  0.01 99.0 -99.0 1.0 10.0 0.0 0.0 200.0 0.0 99.0 -99.0 5.0 -5.0
               0.0 0.0 1.0 0.0 0.0 /
 3 'IEEEST' 1  1 0  0 0 0 0 0 0  0.05 0.02 3.0 5.4  10.0 10.0  20.0 0.2 -0.2 0 0 /
 4 'GENROU' 1  8.0 0.03 0.4 0.05 6.175 0.0 1.8 1.7 0.3 0.55 0.25 0.2 0.0 0.0 /
 4 'ESDC1A' 1  0.05 20.0 0.055 0.0 0.0 5.0 -3.0 0.0 0.36 0.125 1.8 0
               3.0 0.0 4.0 0.0 /
 4 'TGOV1'  1  0.05 0.5 1.0 0.0 2.0 7.0 0.0 /
 4 'IEEEST' 1  2 0  0 0 0 0 0 0  0.05 0.02 3.0 5.4  1.0 10.0  20.0 0.2 -0.2 1.2 0.8 /
"""


@pytest.fixture(scope="module")
def imported(kundur_raw):
    return parse_raw(kundur_raw.read_text(), file="kundur.raw", dyr_text=DYR,
                     dyr_file="syn.dyr")


def _entry(rep, model, bus):
    return next(e for e in rep.entries if e.record == f"{model} at bus {bus} '1'")


def test_gensal_is_substituted_by_fifth_order(imported):
    case, rep = imported
    m = case.generator("G1-1").machine
    assert m.model == "fifth_order"
    assert dict(m.params) == {"h_s": 4.0, "d_pu": 0.0, "ra_pu": 0.0, "xd": 1.1, "xq": 0.7,
                              "xd_p": 0.3, "xd_pp": 0.2, "xq_pp": 0.2, "xl": 0.15,
                              "td0_p_s": 5.0, "td0_pp_s": 0.05, "tq0_pp_s": 0.1}
    e = _entry(rep, "GENSAL", 1)
    assert e.action == "substituted" and "S(1.0) = 0.1, S(1.2) = 0.3 dropped" in e.detail


def test_ieeex1_saturation_is_fitted_through_both_points(imported):
    case, rep = imported
    v = case.generator("G1-1").exciter.values
    se = lambda e: v["aex"] * math.exp(v["bex"] * e)  # noqa: E731
    assert se(3.1) == pytest.approx(0.33) and se(2.3) == pytest.approx(0.1)
    assert v["ke_computed"] == 1.0          # KE = 0: computed
    assert _entry(rep, "IEEEX1", 1).action == "mapped"


def test_ieeeg1_is_ieeeg1_with_its_blocks(imported):
    """K, T1..T7, PMAX/PMIN as given, the high-pressure fractions K1, K3, K5, K7 as f1..f4
    (the low-pressure K2.. drive a second machine: stated); rate limits UO/UC dropped."""
    case, rep = imported
    gov = case.generator("G1-1").governor
    p = gov.params
    assert gov.model == "ieeeg1"
    assert p["k_pu"] == 20.0 and p["t3_s"] == 0.2 and p["t4_s"] == 0.3
    assert p["t5_s"] == 7.0 and (p["f1"], p["f2"]) == (pytest.approx(0.3), pytest.approx(0.7))
    assert (p["p_max_pu"], p["p_min_pu"]) == (1.0, 0.0)
    e = _entry(rep, "IEEEG1", 1)
    assert e.action == "substituted" and "UO/UC" in e.detail


def test_gencls_and_sexs(imported):
    case, rep = imported
    g = case.generator("G2-1")
    assert dict(g.machine.params) == {"h_s": 6.0, "d_pu": 1.0, "xd_p": 0.25, "ra_pu": 0.0}
    assert dict(g.exciter.params) == {"ka": 100.0, "ta_s": 0.05, "tb_s": 10.0,
                                      "tc_s": pytest.approx(1.0), "efd_max_pu": 4.0,
                                      "efd_min_pu": -3.0, "tr_s": 0.0}
    assert _entry(rep, "GENCLS", 2).action == "mapped"
    assert _entry(rep, "SEXS", 2).action == "mapped"


def test_esst1a_and_ieeest(imported):
    case, rep = imported
    g = case.generator("G3-1")
    assert g.machine.params["s10"] == 0.05 and g.machine.params["s12"] == 0.3
    assert dict(g.exciter.params) == {"tr_s": 0.01, "ka": 200.0, "ta_s": 0.0,
                                      "efd_max_pu": 5.0, "efd_min_pu": -5.0, "tb_s": 10.0,
                                      "tc_s": 1.0}
    e = _entry(rep, "ESST1A", 3)
    assert e.action == "substituted" and "Vt" in e.detail
    assert dict(g.pss.params) == {"tw_s": 10.0, "k_pu": 20.0, "t1_s": 0.05, "t2_s": 0.02,
                                  "t3_s": 3.0, "t4_s": 5.4, "vs_max_pu": 0.2,
                                  "vs_min_pu": -0.2}
    assert _entry(rep, "IEEEST", 3).action == "mapped"
    # IC = 2 (bus frequency, measured as ANDES's BusFreq) with a Vt cut-off (dropped:
    # substituted); the washout T5/T6 = 1/10 and KS = 20 give K·sT6/(1 + sT6), K = 2
    g4 = case.generator("G4-1")
    v4 = g4.pss.values
    assert g4.pss.model == "ieeest" and v4["input_code"] == 2.0
    assert v4["ks"] * v4["t5_s"] / v4["t6_s"] == pytest.approx(2.0) and v4["t6_s"] == 10.0
    assert (v4["freq_tf_s"], v4["freq_tw_s"]) == (0.02, 0.1)
    e4 = _entry(rep, "IEEEST", 4)
    assert e4.action == "substituted" and "frequency" in e4.detail and "VCU" in e4.detail


def test_esdc1a_without_saturation_and_tgov1(imported):
    case, rep = imported
    g = case.generator("G4-1")
    v = g.exciter.values
    assert (v["ka"], v["ta_s"], v["kf"], v["tf_s"], v["aex"]) == (20.0, 0.055, 0.125, 1.8, 0.0)
    assert v["ke_computed"] == 1.0
    assert g.governor.model == "tgov1" and g.governor.params["t3_s"] == 7.0


def test_saturation_fit_edge_cases():
    assert fit_saturation(0.0, 0.0, 1.0, 1.0)[:2] == (0.0, 0.0)        # E1 = 0: none
    a, b, problem = fit_saturation(1.0, 0.0, 2.0, 0.5)
    assert (a, b) == (0.0, 0.0) and "cannot be fitted" in problem
    a, b, problem = fit_saturation(1.0, 0.5, 2.0, 0.1)
    assert problem and "falls" in problem
