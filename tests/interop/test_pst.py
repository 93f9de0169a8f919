"""PST data files: the Kundur two-area file written from the book data, parser rules."""

from __future__ import annotations

import numpy as np
import pytest

from pssynth import cases
from pssynth.interop import load_any
from pssynth.interop._mfile import eval_number, parse_mfile, split_elements
from pssynth.interop.pst import parse_pst
from pssynth.powersys.powerflow import solve_power_flow


def test_pst_kundur_has_the_power_flow_of_the_builtin_kundur_case(pst_kundur):
    """Same network (book data) → same solution. Both are solved by the same Newton code
    from the same data, so the tolerance is tight: 1e-8 pu and 1e-6 deg."""
    case, rep = load_any(pst_kundur)
    ref = cases.load("kundur")
    a, b = solve_power_flow(case), solve_power_flow(ref)
    assert [x.number for x in case.buses] == [x.number for x in ref.buses]
    assert np.max(np.abs(a.v_pu - b.v_pu)) < 1e-8
    assert np.max(np.abs(a.va_deg - b.va_deg)) < 1e-6
    np.testing.assert_allclose(sorted(a.gen_p_mw), sorted(b.gen_p_mw), atol=1e-6)
    # and the book's load flow (Example 12.6): G1 700 MW 185 Mvar, G2 235, G3 176, G4 202
    q = dict(zip([g.name for g in case.generators], a.gen_q_mvar))
    assert q["G1"] == pytest.approx(185, abs=2) and q["G2"] == pytest.approx(235, abs=2)
    assert q["G3"] == pytest.approx(176, abs=2) and q["G4"] == pytest.approx(202, abs=2)
    assert not rep.refused


def test_pst_kundur_devices_match_the_book_and_the_builtin_case(pst_kundur):
    case, rep = load_any(pst_kundur)
    ref = cases.load("kundur")
    for g, gr in zip(case.generators, ref.generators):
        m, mr = g.machine.values, gr.machine.values
        for k in ("h_s", "ra_pu", "xd", "xq", "xd_p", "xq_p", "xd_pp", "xl", "td0_p_s",
                  "tq0_p_s", "td0_pp_s", "tq0_pp_s"):
            assert m[k] == mr[k], k
        assert g.exciter.model == "st1a" and g.exciter.values["ka"] == 200.0
        assert g.exciter.values["tr_s"] == 0.01
        assert g.pss.model == "leadlag"
        assert dict(g.pss.params) == {"k_pu": 20.0, "tw_s": 10.0, "t1_s": 0.05, "t2_s": 0.02,
                                      "t3_s": 3.0, "t4_s": 5.4, "vs_max_pu": 0.2,
                                      "vs_min_pu": -0.2}
    loads = {ld.name: ld for ld in case.loads}
    assert (loads["D7"].p_i, loads["D7"].q_z, loads["D7"].p_mw) == (1.0, 1.0, 967.0)
    assert sorted(s.b_mvar for s in case.shunts) == [200.0, 350.0]
    assert len([t for t in case.transformers]) == 4 and len(case.lines) == 8


def test_matlab_row_and_element_rules():
    assert split_elements("1 -2") == ["1", "-2"]
    assert split_elements("1 - 2") == ["1-2"]     # blanks inside an element dropped
    assert split_elements("1-2") == ["1-2"]
    assert split_elements("1, 2 ,3") == ["1", "2", "3"]
    assert split_elements(" 0.15/9  1/0.05 (1 + 2)*3 ") == ["0.15/9", "1/0.05", "(1+2)*3"]
    assert split_elements("2 * 3 4") == ["2*3", "4"]
    assert eval_number("1/0.05") == pytest.approx(20.0)
    assert eval_number("2^3") == 8.0 and eval_number("-1.5e-2") == -0.015
    assert eval_number("2*pi") == pytest.approx(2 * np.pi)
    for bad in ("basmva*2", "1/0", "exp(1)", "9^9^9", "", "1e999"):
        with pytest.raises(ValueError):
            eval_number(bad)
    text = ("a = [1 2 % comment\n 3 4; 5 ...\n 6];\nbasmva = 100; % base\n"
            "b = [1, 2;\n\n 3, 4];")
    mats, scal = parse_mfile(text, file="t.m")
    assert [r for _, r in mats["a"].rows] == [("1", "2"), ("3", "4"), ("5", "6")]
    assert [ln for ln, _ in mats["a"].rows] == [1, 2, 2]
    assert [ln for ln, _ in mats["b"].rows] == [5, 7]
    assert scal["basmva"].text == "100"


PST_SMALL = """
basmva = 100; sys_freq = 50;
bus = [1 1.02 0 0 0 0 0 0 0 1 9 -9 110;
       2 1.0  0 0 0 0.5 0.1 0 0 3 0 0 110;
       3 1.01 0 0.3 0 0 0 0 0 2 9 -9 20];
line = [1 2 0.01 0.1 0.02 0 0;
        3 2 0 0.1 0 1.05 0];
mac_con = [1 1 100 0.1 0 1.8 0.3 0.25 8 0.03 1.7 0.55 0.25 0.4 0.05 5 0 0 1 0 0;
           2 3 100 0.1 0 1.8 0.3 0.25 8 0.03 1.7 0.55 0.25 0.4 0.05 5 0 0 3 0 0];
tg_con = [1 1 1 20 1.2 0.2 {tc} {t3} 2.0 7.0;
          1 2 1 25 1.2 0.1 0.5 0 {t4} {t5}];
"""


def test_pst_governor_mapping_exact_or_stated():
    case, rep = parse_pst(PST_SMALL.format(tc=0.5, t3=0.5, t4=2.0, t5=7.0), file="s.m")
    g1 = case.generator("G1").governor.params
    assert dict(g1) == {"r_pu": 1 / 20, "t1_s": 0.2, "t2_s": 2.0, "t3_s": 7.0,
                        "v_max_pu": 1.2, "v_min_pu": 0.0}
    e = [x for x in rep.entries if x.record.startswith("tg_con")]
    assert e[0].action == "mapped" and "cancels" in e[0].detail
    # G2: T3 = 0, Ts = 0.1, Tc = 0.5 and a turbine lead-lag 2/7: lumped
    g2 = case.generator("G2").governor.params
    assert g2["t1_s"] == pytest.approx(0.6) and g2["r_pu"] == pytest.approx(0.04)
    assert e[1].action == "substituted" and "lumped" in e[1].detail
    assert case.base_mva == 100.0 and case.f_hz == 50.0
    assert case.transformers[0].tap_ratio == 1.05
    assert case.slack_generator.name == "G1"


def test_pst_bus_without_rated_voltage_and_no_machine_are_stated():
    text = """bus = [1 1.0 0 0 0 0 0 0 0 1; 2 1.0 0 0 0 0.2 0 0 0 3];
              line = [1 2 0.0 0.1 0];"""
    case, rep = parse_pst(text, file="tiny.m")
    assert all(b.base_kv == 1.0 for b in case.buses)
    subs = {e.record for e in rep.substituted}
    assert {"bus 1", "bus 2", "generator at bus 1", "basmva", "sys_freq"} <= subs
    assert case.generators[0].machine.model == "classical"


def test_pst_dc_exciter_and_power_input_pss():
    text = PST_SMALL.format(tc=0.5, t3=0.5, t4=2.0, t5=7.0) + """
exc_con = [1 1 0.05 20 0.055 0 0 5 -3 0 0.36 3.1 0.33 2.3 0.1 0.125 1.8;
           3 2 0.05 20 0.055 0 0 5 -3 0 0.36 3.1 0.33 2.3 0.1 0.125 1.8];
pss_con = [2 1 20 10 0.05 0.02 3 5.4 0.2 -0.2];
"""
    case, rep = parse_pst(text, file="s.m")
    e = case.generator("G1").exciter
    assert e.model == "dc1a" and e.values["ke_computed"] == 1.0
    assert e.values["aex"] * np.exp(e.values["bex"] * 3.1) == pytest.approx(0.33)
    assert case.generator("G2").exciter.model == "none"
    assert case.generator("G1").pss.model == "none"
    refused = {e.record for e in rep.refused}
    assert refused == {"exc_con machine 2", "pss_con machine 1"}
