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


def test_pst_governor_is_pst_tg_with_its_transfer_function():
    """PST's tg → pst_tg with the file's parameters; its linear model (from ω to Tm) is
    PST's cascade −1/R · 1/(1 + sTs) · (1 + sT3)/(1 + sTc) · (1 + sT4)/(1 + sT5)."""
    case, rep = parse_pst(PST_SMALL.format(tc=0.5, t3=0.2, t4=2.0, t5=7.0), file="s.m")
    g1 = case.generator("G1").governor
    assert g1.model == "pst_tg"
    assert dict(g1.params) == {"r_pu": 1 / 20, "t_max_pu": 1.2, "ts_s": 0.2, "tc_s": 0.5,
                               "t3_s": 0.2, "t4_s": 2.0, "t5_s": 7.0}
    e = [x for x in rep.entries if x.record.startswith("tg_con")]
    assert all(x.action == "mapped" and "pst_tg" in x.detail for x in e)
    from pssynth.powersys.models.governor import KERNELS, governor_params

    k = KERNELS["pst_tg"]
    p = governor_params("pst_tg", [case.generator("G1")])
    v = {n: np.array([0.5]) for n in k.variables}
    J = k.jacobian(v, p)
    tc = k.time_constants(p)
    own, n = k.own, len(k.own)
    A = np.zeros((n, n))
    b = np.zeros(n)
    for (eq, var), val in J.items():
        if var in own:
            A[own.index(eq), own.index(var)] += float(val[0])
        elif var == "omega":
            b[own.index(eq)] += float(val[0])
    T = np.array([float(tc[o][0]) for o in own])
    dyn = [i for i in range(n) if T[i] > 0]
    alg = [i for i in range(n) if T[i] == 0]
    for s in 1j * np.array([0.1, 1.0, 5.0]):
        M = np.diag(np.where(T > 0, s * T, 0.0)) - A      # (sT − A) z = b·Δω
        z = np.linalg.solve(M, b)
        want = (-20 / (1 + 0.2 * s) * (1 + 0.2 * s) / (1 + 0.5 * s)
                * (1 + 2.0 * s) / (1 + 7.0 * s))
        assert abs(z[own.index("tm")] - want) < 1e-12 * abs(want)
    assert dyn and alg
    # a lead without its lag is refused (PST divides by the lag)
    _, rep2 = parse_pst(PST_SMALL.format(tc=0.0, t3=0.2, t4=2.0, t5=7.0), file="s.m")
    assert {x.record for x in rep2.refused} == {"tg_con machine 1"}
    assert case.base_mva == 100.0 and case.f_hz == 50.0
    assert case.transformers[0].tap_ratio == 1.05
    assert case.slack_generator.name == "G1"


def test_pst_load_modulation_rows_are_inactive_inputs():
    text = PST_SMALL.format(tc=0.5, t3=0.0, t4=2.0, t5=7.0) + """
lmod_con = [1 2 100 1 -1 1 0.05];
rlmod_con = [1 2 100 1 -1 1 0.05];
"""
    case, rep = parse_pst(text, file="s.m")
    assert not rep.refused
    notes = {e.record: e for e in rep.entries if "mod_con" in e.record}
    assert set(notes) == {"lmod_con matrix", "rlmod_con matrix"}
    assert all(e.action == "ignored" and "inactive" in e.detail for e in notes.values())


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


# ------------------------------------------------ the PST distribution's two-area data

def _pst_two_area():
    from pathlib import Path
    return Path(__file__).parent / "data" / "pst_d2asbegp_two_area.m"


def test_pst_two_area_power_flow_reproduces_pst_solved_load_flow():
    """The bus matrix of the PST file holds PST's own solved load flow. pssynth's Newton
    solution reproduces it at the 4 printed digits at 12 of the 13 buses (angles to
    0.03 deg, PST prints 3-4 decimals). Bus 13's stored V is not a solution of the file's
    data: with the stored voltages the network needs ~0.95 pu reactive injection there."""
    case, rep = load_any(_pst_two_area())
    assert not rep.refused
    pf = solve_power_flow(case)
    nums = [b.number for b in case.buses]
    v_pst = np.array([b.v_pu for b in case.buses])
    a_pst = np.array([b.va_deg for b in case.buses])
    ok = np.array([n != 13 for n in nums])
    assert np.max(np.abs(pf.v_pu - v_pst)[ok]) < 1e-4
    assert np.max(np.abs(pf.va_deg - a_pst)) < 0.03
    Y = case.ybus()
    V = v_pst * np.exp(1j * np.deg2rad(a_pst))
    S = V * np.conj(Y @ V)
    k13 = nums.index(13)
    assert S[k13].imag > 0.5                     # the stored point is inconsistent at 13
    k4 = nums.index(4)                           # … and consistent at tapped load bus 4
    assert abs(S[k4] - complex(-9.76, -1.0)) < 0.01
    # PSS gains: column 3 is K*T_w in PST's convention (100 / 10 s)
    assert all(g.pss.values["k_pu"] == pytest.approx(10.0) for g in case.generators)


def test_pst_two_area_modes_inter_area_and_local():
    """Modes of the imported file: an inter-area mode near 0.6 Hz, unstable without PSS
    with these high-gain static exciters (KA = 200) and damped by PST's PSSs; two local
    modes at 1.1-1.4 Hz. Ranges, not digits: the classic data's published behaviour."""
    import dataclasses

    from pssynth.powersys.case import Device
    from pssynth.powersys.linearize import linearize
    from pssynth.powersys.modal import modal_analysis

    case, _ = load_any(_pst_two_area())
    areas = {"G1": "1", "G2": "1", "G3": "2", "G4": "2"}
    bare = dataclasses.replace(case, generators=tuple(
        dataclasses.replace(g, pss=Device("pss", "none", {})) for g in case.generators))
    out = {}
    for nm, c in (("pss", case), ("bare", bare)):
        m = modal_analysis(linearize(c, solve_power_flow(c)), areas=areas)
        em = [i for i in m.electromechanical() if m.eigenvalues[i].imag > 0]
        ia = m.interarea()
        loc = sorted(m.f_hz[i] for i in em if i != ia and abs(m.f_hz[i] - m.f_hz[ia]) > 0.1)
        out[nm] = (m.f_hz[ia], m.zeta[ia], loc, set(m.groups[ia][0]) | set(m.groups[ia][1]))
    for f, z, loc, members in out.values():
        assert 0.5 < f < 0.75 and len(loc) == 2 and all(1.0 < x < 1.5 for x in loc)
        assert members == {"G1", "G2", "G3", "G4"}
    assert out["bare"][1] < 0.0 < 0.1 < out["pss"][1]


# ------------------------------------------- the PSTess benchmark files (PST conventions)

def _pstess(name):
    from pathlib import Path
    return Path(__file__).parent / "data" / "pstess" / name


def test_transposed_matrix_is_read_as_its_transpose():
    from pssynth.interop._mfile import parse_mfile
    mats, _ = parse_mfile("a = [1 2 3]';\nb = [1 2; 3 4]';\n", file="t.m")
    assert [r for _, r in mats["a"].rows] == [("1",), ("2",), ("3",)]
    assert [r for _, r in mats["b"].rows] == [("1", "3"), ("2", "4")]


@pytest.mark.parametrize("name, n_mac, n_bus", [("data16m.m", 16, 68),
                                                ("datane_hiskens.m", 10, 39),
                                                ("data50m.m", 50, 145)])
def test_pstess_benchmark_files_import_without_refusals(name, n_mac, n_bus):
    from pssynth.interop.pst import read_pst
    case, rep = read_pst(_pstess(name))
    assert not rep.refused, [(e.record, e.detail) for e in rep.refused]
    assert len(case.buses) == n_bus
    assert len(case.generators) == n_mac


def test_pst_zero_q_axis_time_constants_reduce_as_pst_does():
    """data16m G1: x"_q = 0 and T"_qo = 0 → x"_q = x"_d, x'_q = x"_q, T"_qo = 999 s (mac_sub);
    datane G10: T'_qo = 0 → 999 s, its x'_q (0.096 < x_l) replaced by x_q."""
    from pssynth.interop.pst import read_pst
    g1 = read_pst(_pstess("data16m.m"))[0].generator("G1").machine.values
    assert g1["tq0_pp_s"] == 999.0 and g1["xq_p"] == g1["xd_pp"] == 0.147
    assert g1["tq0_p_s"] == 0.035
    g10 = read_pst(_pstess("datane_hiskens.m"))[0].generator("G10").machine.values
    assert g10["tq0_p_s"] == 999.0 and g10["xq_p"] == g10["xq"] == 0.828


def test_pst_inactive_governors_are_dropped_with_a_note():
    from pssynth.interop.pst import read_pst
    case, rep = read_pst(_pstess("datane_hiskens.m"))
    off = {g.name for g in case.generators if g.governor.model == "none"}
    assert off == {"G2", "G3", "G6", "G8", "G9"}         # 1/R = 0.00*20.0 in the file
    notes = {e.record: e.detail for e in rep.entries if e.record.startswith("tg_con")}
    assert "inactive governor" in notes["tg_con machine 2"]
    g10 = case.generator("G10").governor           # hydro: PST's negative lead kept
    assert g10.model == "pst_tg" and g10.values["t4_s"] == -1.0


# ------------------------------------- the PSTess two-area files against PST's own modes
#: PST's electromechanical modes (f Hz, ζ) and largest real part (1/s) of svm_mgen (the
#: state matrix by perturbation) on the PSTess files, computed under GNU Octave with PST
#: 3.0 (RPI, archived in PSTess as pstess/archive_pstV3p0/): its mac_sub is pssynth's
#: GENROU. PSTess 1.1's own mac_sub adds two speed terms (ψ''·ω in the stator, P_m/ω as
#: the torque) and gives other numbers (docs/validation.md).
PST3_MODES = {
    "d2asb": (((0.56738, 0.03406), (1.08647, 0.07700), (1.09477, 0.07770)), None),
    "d2asbe": (((0.62088, -0.01717), (1.12570, 0.01278), (1.15979, 0.07998)), 0.06699),
    "d2asbeg": (((0.64123, -0.01102), (1.16134, 0.07580), (1.17428, 0.07505)), 0.04441),
}


def _em_modes(case):
    from pssynth.powersys import initialize
    from pssynth.powersys.linearize import linearize_equilibrium
    from tests.interop import andes_runs as ar

    lin = linearize_equilibrium(initialize(case, solve_power_flow(case, tol=1e-12)))
    m = ar.matrix_modes(lin.A, lin.state_names)
    return m.eigenvalues, [m.eigenvalues[i] for i in ar.electromechanical(m, ar.pssynth_is_mech)]


@pytest.mark.parametrize("stem", ["d2asb", "d2asbe", "d2asbeg"])
def test_pst_two_area_files_have_no_invented_machine(stem):
    """Generation without machine data (bus 101) is PST's constant admittance, not a
    machine: four generators, three electromechanical modes (no extra mode), PST's tg as
    pst_tg in d2asbeg."""
    from pssynth.interop.pst import read_pst

    case, rep = read_pst(_pstess(f"{stem}.m"))
    assert not rep.refused
    assert [g.name for g in case.generators] == ["G1", "G2", "G3", "G4"]
    assert all(g.machine.model == "genrou" for g in case.generators)
    if stem != "d2asb":
        assert any(s.name == "GI101" for s in case.shunts)
    if stem == "d2asbeg":
        assert all(g.governor.model == "pst_tg" for g in case.generators)
    _, em = _em_modes(case)
    assert len(em) == 3


@pytest.mark.parametrize("stem", ["d2asb", "d2asbe", "d2asbeg"])
def test_pst_two_area_modes_match_pst(stem):
    """Issue 20's target: within 0.1 % in frequency and 0.001 in ζ of PST's svm_mgen
    (PST 3.0 values above; measured ≤ 0.07 % and ≤ 0.0004, d2asbe 1e-5: the residue is
    PST 3.0's saturation quadratic in e'q, which PSTess's mac_sub and this import leave
    out), the largest real part (the unstable inter-area mode) within 1e-3."""
    from pssynth.interop.pst import read_pst

    case, _ = read_pst(_pstess(f"{stem}.m"))
    lam, em = _em_modes(case)
    ref, max_real = PST3_MODES[stem]
    assert len(em) == len(ref)
    for lq, (f, z) in zip(em, ref):
        assert abs(lq.imag / (2 * np.pi) - f) / f < 0.001
        assert abs(-lq.real / abs(lq) - z) < 0.001
    if max_real is not None:
        assert abs(max(lam.real) - max_real) < 1e-3


def test_pst_saturation_not_applied_unless_asked():
    """PSTess's mac_sub computes no saturation: S(1.0), S(1.2) are read, stated and not
    applied; read_pst(saturation=True) makes them GENROU's s10, s12."""
    from pssynth.interop.pst import read_pst

    case, rep = read_pst(_pstess("d2asbeg.m"))
    assert all(g.machine.values["s10"] == 0.0 == g.machine.values["s12"]
               for g in case.generators)
    detail = next(e.detail for e in rep.entries if e.record == "mac_con machine 1")
    assert "S(1.0) = 0.0654, S(1.2) = 0.5743 not applied" in detail
    sat, _ = read_pst(_pstess("d2asbeg.m"), saturation=True)
    assert all(g.machine.values["s10"] == 0.0654 and g.machine.values["s12"] == 0.5743
               for g in sat.generators)


def test_pstess_wscc_nine_bus_two_axis_machines_import_as_classical():
    """data3m9b.m (WSCC 3 machines, 9 buses) has two-axis machines (x"_d = 0, PST's
    mac_tra), which pssynth imports as classical behind x'_d; their exciters are refused
    with the reason instead of failing the case. The classical WSCC system's
    electromechanical modes are the textbook ones (Anderson & Fouad; Sauer & Pai,
    example 8.1 data: 13.36 and 8.69 rad/s, undamped with D = 0), and the power flow
    equals the file's stored solution."""
    from pssynth.interop.pst import read_pst
    from pssynth.powersys.linearize import linearize
    from pssynth.powersys.powerflow import solve_power_flow

    case, rep = read_pst(_pstess("data3m9b.m"))
    refused = [e for e in rep.refused]
    assert len(refused) == 3 and all("exciter" in e.detail and "classical" in e.detail
                                     for e in refused)
    assert all(g.machine.model == "classical" and g.exciter.model == "none"
               for g in case.generators)
    pf = solve_power_flow(case)
    assert max(abs(b.v_pu - pf.v_pu[i]) for i, b in enumerate(case.buses)) < 1e-3
    ev = np.linalg.eigvals(linearize(case, pf).A)
    w = np.sort(ev.imag[ev.imag > 1.0])
    assert w == pytest.approx([8.69, 13.36], rel=5e-3)
    assert np.all(np.abs(ev.real[ev.imag > 1.0]) < 1e-6)
