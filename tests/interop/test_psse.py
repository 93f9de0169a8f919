"""PSS/E raw/dyr import: round trip, power flow against the file and pandapower, mapping."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from pssynth.interop import load_any
from pssynth.interop.psse import parse_raw, read_raw
from pssynth.powersys.casefile import load_case, save_case
from pssynth.powersys.powerflow import solve_power_flow


# ------------------------------------------------------------------ round trip
@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_imported_kundur_round_trips_through_the_pssynth_format(kundur_raw, kundur_dyr,
                                                                tmp_path, suffix):
    case, _ = load_any(kundur_raw, dyr=kundur_dyr)
    path = save_case(case, tmp_path / f"kundur{suffix}")
    again = load_case(path)
    assert again == case
    # and through load_any as a pssynth file, with an empty report
    c2, rep2 = load_any(path)
    assert c2 == case and len(rep2) == 0


# ----------------------------------------------------- power flow vs the raw file
def _stored(case):
    return np.array([b.v_pu for b in case.buses]), np.array([b.va_deg for b in case.buses])


@pytest.mark.parametrize("name, q_limits", [("kundur", False), ("ieee14", True)])
def test_power_flow_reproduces_the_solution_stored_in_the_raw_file(andes_cases, name,
                                                                   q_limits):
    """The raw files print VM to 5 decimals and VA to 4, but their stored solutions were
    converged only to PSS/E's default Newton tolerance (0.1 MW/Mvar; checked below),
    which moves angles by up to ~2.5e-3 deg in these files. Tolerances: 1.5e-5 pu (half a
    printed digit plus that convergence) and 3e-3 deg. IEEE 14's PV units sit at their Q
    limits in the stored solution, so limits are enforced."""
    case, _ = read_raw(andes_cases / name / f"{name}.raw", find_dyr=False)
    pf = solve_power_flow(case, enforce_q_limits=q_limits)
    vm, va = _stored(case)
    assert pf.converged
    assert np.max(np.abs(pf.v_pu - vm)) < 1.5e-5
    assert np.max(np.abs(pf.va_deg - va)) < 3e-3
    # The residual mismatch of the stored solution in the imported model is small:
    # the remaining differences come from the file's own convergence, not the import.
    Y = case.ybus()
    V = vm * np.exp(1j * np.radians(va))
    S_net = V * np.conj(Y @ V) * case.base_mva
    load = np.zeros(len(case.buses), complex)
    idx = case.bus_index
    for ld in case.loads:
        load[idx[ld.bus]] += complex(ld.p_mw, ld.q_mvar)
    pq = [idx[b.number] for b in case.buses
          if b.number not in {g.bus for g in case.generators}]
    assert np.max(np.abs((S_net + load)[pq])) < 0.1      # MVA: PSS/E's default TOLN


@pytest.mark.parametrize("name", ["kundur", "ieee14"])
def test_power_flow_agrees_with_pandapower(andes_cases, name):
    pytest.importorskip("pandapower")
    from tests.interop._ppc import solve_with_pandapower

    case, _ = read_raw(andes_cases / name / f"{name}.raw", find_dyr=False)
    pf = solve_power_flow(case)
    vm, va = solve_with_pandapower(case)
    assert np.max(np.abs(pf.v_pu - vm)) < 1e-6
    assert np.max(np.abs(pf.va_deg - va)) < 1e-6 * 180 / math.pi


# -------------------------------------------------------------------- mapping
def test_kundur_dyr_models_are_mapped_with_their_numbers(kundur_raw, kundur_dyr):
    case, rep = load_any(kundur_raw, dyr=kundur_dyr)
    g = case.generator("G1-1")
    m = g.machine
    assert m.model == "genrou"
    assert dict(m.params) == {"h_s": 6.5, "d_pu": 0.0, "ra_pu": 0.0, "xd": 1.8, "xq": 1.7,
                              "xd_p": 0.3, "xq_p": 0.55, "xd_pp": 0.25, "xl": 0.06,
                              "td0_p_s": 8.0, "tq0_p_s": 0.4, "td0_pp_s": 0.03,
                              "tq0_pp_s": 0.05, "s10": 0.0, "s12": 0.0}
    assert g.governor.model == "tgov1"
    assert dict(g.governor.params) == {"r_pu": 0.05, "t1_s": 0.49, "v_max_pu": 33.0,
                                       "v_min_pu": 0.4, "t2_s": 2.1, "t3_s": 7.0,
                                       "dt_pu": 0.0}
    e = g.exciter
    assert e.model == "dc1a"
    v = e.values
    assert (v["ka"], v["ta_s"], v["tr_s"], v["te_s"], v["kf"], v["tf_s"]) == (
        20.0, 0.02, 0.02, 0.83, 0.0754, 1.246)
    assert (v["vr_max_pu"], v["vr_min_pu"], v["ke"], v["ke_computed"]) == (5.2, -4.16, 1.0, 0.0)
    assert v["aex"] == 0.0 and v["bex"] == 0.0    # E1 = 0: no saturation
    assert case.generator("G3-1").machine.params["h_s"] == 6.175
    assert case.slack_generator.name == "G1-1"
    assert case.generator("G1-1").mva_base == 900.0


def test_report_lists_every_dyr_record_and_exdc2_as_substituted(kundur_raw, kundur_dyr):
    _, rep = load_any(kundur_raw, dyr=kundur_dyr)
    text = kundur_dyr.read_text()
    n_records = text.count("/")
    dyr_entries = [e for e in rep.entries if e.file == "kundur_full.dyr"]
    assert len(dyr_entries) == n_records == 13
    exdc2 = [e for e in dyr_entries if e.record.startswith("EXDC2")]
    assert [e.line for e in exdc2] == [4, 13, 22, 31]
    for e in exdc2:
        assert e.action == "substituted"
        assert "Vt" in e.detail and "fixed limits" in e.detail
    toggle = [e for e in dyr_entries if "TOGGLE" in e.record]
    assert len(toggle) == 1 and toggle[0].action == "refused" and toggle[0].line == 37
    # every substituted/refused record is in the filtered table
    table = rep.table(actions=("substituted", "refused"))
    for e in rep.substituted + rep.refused:
        assert e.where in table
    dicts = rep.to_dicts()
    assert {"file", "line", "record", "action", "detail"} == set(dicts[0])
    assert sum(d["action"] == "substituted" for d in dicts) == len(rep.substituted)


def test_same_stem_dyr_is_found_beside_the_raw_file(ieee14_raw):
    case, rep = load_any(ieee14_raw)      # ieee14.dyr sits beside ieee14.raw
    assert "ieee14.dyr" in rep.source
    assert case.generator("G1-1").machine.model == "genrou"
    g2 = case.generator("G2-1")
    assert g2.exciter.model == "exst1"
    refused = {e.record.split()[0] for e in rep.refused}
    assert refused == {"TOGGLE"}                 # events only: every dynamic model is read
    assert case.generator("G1-1").exciter.model == "esst3a"
    assert case.generator("G1-1").pss.model == "st2cut"
    g3 = case.generator("G3-1").pss
    assert g3.model == "ieeest" and g3.values["input_code"] == 3.0
    assert g3.values["pacc_te"] == 0.0 or g3.values["input_code"] != 4
    gv = g2.governor.params                      # IEEEG1 → ieeeg1, its own blocks
    assert g2.governor.model == "ieeeg1"
    assert gv["k_pu"] == 20.0 and gv["t1_s"] == 0.1 and gv["t3_s"] == 0.2
    assert gv["t4_s"] == 0.1 and gv["t7_s"] == pytest.approx(8.72)
    assert (gv["f3"], gv["f4"]) == (pytest.approx(0.3), pytest.approx(0.7))
    sw = [e for e in rep.substituted if e.record.startswith("switched shunt")]
    assert len(sw) == 2 and "BINIT" in sw[0].detail
    assert {s.name: s.b_mvar for s in case.shunts} == {"SW9": 19.0, "SW14": 15.0}


def test_without_dynamic_data_generators_are_substituted_classical(kundur_raw):
    case, rep = read_raw(kundur_raw, find_dyr=False)
    for g in case.generators:
        assert g.machine.model == "classical"
        assert g.machine.params["xd_p"] == 0.25          # ZX of the raw record
        assert g.exciter.model == "none"
    subs = [e for e in rep.substituted if e.record.startswith("generator")]
    assert len(subs) == 4 and all("no dynamic data" in e.detail for e in subs)


def test_three_winding_transformer_is_refused_with_its_line(andes_cases):
    from pssynth.errors import CaseDataError

    with pytest.raises(CaseDataError, match=r"wscc9_3wxfr\.raw:\d+: transformer record line "
                                            r"1: field K: three-winding"):
        load_any(andes_cases / "wscc9" / "wscc9_3wxfr.raw")


# ------------------------------------------------------------ synthetic records
RAW3 = """0, 100.0, {rev}, 0, 1, 50.0 / synthetic test case
SYNTHETIC THREE-BUS CASE
WRITTEN FOR THE PSSYNTH TESTS
1,'A', 110.0, 3, 1, 1, 1, 1.02, 0.0
2,'B', 110.0, 1, 1, 1, 1, {vm2}, -2.0
3,'C', 20.0, 2, 1, 1, 1, 1.01, 1.0
0 / END OF BUS DATA
2,'1',1,1,1, {pl}, {ql}, {ip}, {iq}, {yp}, {yq}, 1,1
0 / END OF LOAD DATA
0 / END OF FIXED SHUNT DATA
1,'1', 0, 0, 999, -999, 1.02, 0, 100, 0, 0.3, 0,0,1, 1, 100, 200, 0
3,'1', 30, 0, 999, -999, 1.01, 0, 100, 0, 0.3, 0,0,1, 1, 100, 200, 0
0 / END OF GENERATOR DATA
1, 2, '1', 0.01, 0.1, 0.02
0 / END OF BRANCH DATA
3, 2, 0, '1', {cw}, {cz}, {cm}, {mag1}, {mag2}, 2, 'T', 1
{r12}, {x12}, {sb12}
{windv1}, {nomv1}, {ang1}
{windv2}, {nomv2}
0 / END OF TRANSFORMER DATA
Q
"""
BASE = dict(rev=33, vm2=1.0, pl=50.0, ql=10.0, ip=0.0, iq=0.0, yp=0.0, yq=0.0, cw=1, cz=1,
            cm=1, mag1=0.0, mag2=0.0, r12=0.0, x12=0.1, sb12=100.0, windv1=1.0, nomv1=0.0,
            ang1=0.0, windv2=1.0, nomv2=0.0)


def _raw3(**kw):
    return parse_raw(RAW3.format(**{**BASE, **kw}), file="three.raw")


def _two_port(case):
    br = next(b for b in case.branch_admittances() if b["name"].startswith("T"))
    return np.array([[br["yff"], br["yft"]], [br["ytf"], br["ytt"]]])


def _ideal_pair(z, t1, t2, shift_deg=0.0):
    """Two-port of ideal transformers t1·e^{jφ}:1 and 1:t2 around the series z."""
    y = 1 / z
    a = t1 * np.exp(1j * np.radians(shift_deg))
    return np.array([[y / abs(a) ** 2, -y / (np.conj(a) * t2)], [-y / (a * t2), y / t2 ** 2]])


@pytest.mark.parametrize("kw, t1, t2, z", [
    (dict(), 1.0, 1.0, 0.1j),
    (dict(windv1=1.05), 1.05, 1.0, 0.1j),
    (dict(windv1=1.0, windv2=0.95), 1.0, 0.95, 0.1j),                  # winding-2 ratio
    (dict(cw=2, windv1=21.0, windv2=115.5), 21 / 20, 115.5 / 110, 0.1j),  # kV
    (dict(cw=3, windv1=1.0, nomv1=21.0, windv2=1.0, nomv2=110.0), 21 / 20, 1.0, 0.1j),
    (dict(cz=2, x12=0.05, sb12=50.0), 1.0, 1.0, 0.1j),                  # own base
    (dict(cz=2, x12=0.05, sb12=50.0, nomv1=22.0, cw=3, windv1=1.0), 1.1, 1.0,
     0.1j * 1.21),                                                     # winding base
    (dict(cz=3, r12=100e3, x12=math.hypot(0.002, 0.05), sb12=50.0), 1.0, 1.0,
     complex(0.004, 0.1)),                              # load loss in W, |Z| on 50 MVA
])
def test_transformer_codes_give_the_two_port_of_the_psse_model(kw, t1, t2, z):
    case, rep = _raw3(**kw)
    np.testing.assert_allclose(_two_port(case), _ideal_pair(z, t1, t2), rtol=1e-12,
                               atol=1e-12)


def test_phase_shift_and_magnetizing_admittance():
    case, rep = _raw3(ang1=30.0, mag1=0.001, mag2=-0.02)
    tr = case.transformers[0]
    assert tr.shift_deg == 30.0
    np.testing.assert_allclose(_two_port(case), _ideal_pair(0.1j, 1.0, 1.0, 30.0), atol=1e-12)
    sh = next(s for s in case.shunts if s.name == "T3-2-1@3")
    assert (sh.bus, sh.g_mw, sh.b_mvar) == (3, pytest.approx(0.1), pytest.approx(-2.0))
    e = next(e for e in rep.entries if e.record.startswith("transformer"))
    assert "magnetizing" in e.detail


def test_load_parts_constant_power_current_and_admittance():
    case, rep = _raw3(vm2=0.98, pl=50.0, ql=10.0, ip=20.0, iq=5.0, yp=4.0, yq=-3.0)
    (ld,) = case.loads
    assert ld.p_mw == pytest.approx(50.0 + 20.0 * 0.98)
    assert ld.p_i == pytest.approx(19.6 / 69.6) and ld.p_p == pytest.approx(50 / 69.6)
    assert ld.q_mvar == pytest.approx(10.0 + 5.0 * 0.98)
    assert ld.p_z == 0.0 and ld.q_z == 0.0
    y = next(s for s in case.shunts if s.name == "Y2-1")
    assert (y.g_mw, y.b_mvar) == (4.0, -3.0)
    e = next(e for e in rep.entries if e.record.startswith("load"))
    assert e.action == "substituted" and "raw voltage 0.98" in e.detail
    # mixed signs: two loads, each with its own shares
    case2, _ = _raw3(vm2=1.0, pl=50.0, ip=-10.0)
    assert sorted((x.name, x.p_mw, x.p_i) for x in case2.loads) == [
        ("D2-1", 50.0, 0.0), ("D2-1-I", -10.0, 1.0)]


def _to_v34(text: str, v35: bool = False) -> str:
    """Rewrite a v32/v33 raw text in the v34/v35 layout (test helper)."""
    lines = text.splitlines()
    head = lines[0].split(",")
    head[2] = " 35" if v35 else " 34"
    out = [",".join(head)] + lines[1:3]
    out += ["GENERAL, THRSHZ=0.0001, PQBRAK=0.7, BLOWUP=5.0",
            "RATING, 1, 'RATE1 ', 'RATING SET 1'", "0 / END OF SYSTEM-WIDE DATA"]
    sec, tr_line = 0, 0
    names = ["bus", "load", "fixed shunt", "generator", "branch", "transformer"]
    for line in lines[3:]:
        s = line.strip()
        if s.startswith("0 ") or s == "0" or s.startswith("0,"):
            out.append(line)
            if sec < len(names) and names[sec] == "branch":
                out.append("0 / END OF SYSTEM SWITCHING DEVICE DATA")
            sec += 1
            continue
        kind = names[sec] if sec < len(names) else "other"
        f = [x.strip() for x in line.split(",")]
        if kind == "generator":
            f = f[:8] + ["0"] + f[8:18] + ["0"] + f[18:]
        elif kind == "load" and v35:
            f = f + [""] * (14 - len(f)) + ["0.0", "0.0", "0"]
        elif kind == "branch":
            f = f[:6] + ["'NAME'"] + f[6:9] + ["0.0"] * 9 + f[9:]
        elif kind == "transformer":
            if tr_line == 2:
                f = f[:6] + ["0.0"] * 9 + f[6:]
            tr_line = (tr_line + 1) % 4
        elif sec == 16 and v35:          # switched shunt: ID after I
            f = f[:1] + ["'1'"] + f[1:7] + ["0"] + f[7:]
        elif sec == 16:
            f = f[:7] + ["0"] + f[7:]
        out.append(", ".join(f))
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("v35", [False, True])
@pytest.mark.parametrize("name", ["kundur", "ieee14"])
def test_v34_and_v35_layouts_give_the_same_case(andes_cases, name, v35):
    text = (andes_cases / name / f"{name}.raw").read_text()
    ref, _ = parse_raw(text, file=f"{name}.raw")
    new, rep = parse_raw(_to_v34(text, v35), file=f"{name}.raw")
    assert new.buses == ref.buses
    assert new.lines == ref.lines and new.transformers == ref.transformers
    assert new.loads == ref.loads and new.generators == ref.generators
    assert sorted(s.b_mvar for s in new.shunts) == sorted(s.b_mvar for s in ref.shunts)
    assert any(e.record == "system-wide data" and e.action == "ignored" for e in rep.entries)


def test_raw_versions_below_32_are_refused():
    from pssynth.errors import CaseDataError

    with pytest.raises(CaseDataError, match=r"three\.raw:1: .*field REV: raw version 31 is "
                                            r"not supported"):
        _raw3(rev=31)


def test_load_any_dispatches_on_the_suffix(kundur_raw, pst_kundur, andes_cases, tmp_path):
    from pssynth.errors import CaseDataError

    assert load_any(kundur_raw)[0].name == "kundur"
    assert load_any(pst_kundur)[0].name == "kundur_two_area_pst"
    assert load_any(andes_cases / "kundur" / "kundur_full.xlsx")[0].name == "kundur_full"
    bad = tmp_path / "case.xyz"
    bad.write_text("x")
    with pytest.raises(CaseDataError, match="unknown case file type"):
        load_any(bad)
    with pytest.raises(CaseDataError, match="goes with a PSS/E .raw"):
        load_any(pst_kundur, dyr=tmp_path / "x.dyr")
    assert re.search(r"v32", load_any(kundur_raw)[0].description)
