"""ANDES models imported exactly, checked against ANDES's EIG on its bundled cases.

Tolerances: every eigenvalue within 1e-5 relative once the named EXDC2 difference (ANDES's
Efd = ω·vp, see :mod:`tests.interop.andes_runs`) is added to pssynth's A; the
electromechanical modes within 0.5 % in frequency and 0.005 in ζ without it.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("andes")

from pssynth.errors import CaseDataError  # noqa: E402
from pssynth.interop import load_any  # noqa: E402
from pssynth.powersys import initialize, solve_power_flow  # noqa: E402
from pssynth.powersys.linearize import linearize_equilibrium  # noqa: E402
from pssynth.powersys.models.pss import PssController, ieeest_controller  # noqa: E402
from tests.interop import andes_runs as ar  # noqa: E402


def _ieeest(**kw):
    v = dict(a1=0.0, a2=0.0, a3=0.0, a4=0.0, a5=0.0, a6=0.0, t1_s=0.0, t2_s=0.0, t3_s=0.0,
             t4_s=0.0, t5_s=1.0, t6_s=2.0, ks=3.0, vs_max_pu=0.1, vs_min_pu=-0.1)
    v.update(kw)
    return v


def test_ieeest_controller_is_the_ieeest_transfer_function():
    v = _ieeest(a1=0.3, a2=0.02, a3=0.1, a4=0.01, a5=0.2, a6=0.005, t1_s=0.2, t2_s=0.05,
                t3_s=0.3, t4_s=0.1)
    s = 1j * np.array([0.5, 3.0, 10.0, 40.0])
    want = (v["ks"] * s * v["t5_s"] / (1 + s * v["t6_s"])
            * (1 + v["a5"] * s + v["a6"] * s ** 2)
            / ((1 + v["a1"] * s + v["a2"] * s ** 2) * (1 + v["a3"] * s + v["a4"] * s ** 2))
            * (1 + s * v["t1_s"]) / (1 + s * v["t2_s"]) * (1 + s * v["t3_s"]) / (1 + s * v["t4_s"]))
    k = ieeest_controller(v)
    assert k.order == 6 and k.tw_s == v["t6_s"]
    assert np.max(np.abs(k.transfer_function(s) - want) / np.abs(want)) < 1e-10
    # without a filter: the leadlag form
    ll = PssController.lead_lag(tw_s=2.0, k=1.5, t1_s=0.2, t2_s=0.05)
    k2 = ieeest_controller(_ieeest(t1_s=0.2, t2_s=0.05))
    assert np.allclose(k2.transfer_function(s), ll.transfer_function(s), rtol=1e-12)
    with pytest.raises(CaseDataError, match="improper"):
        ieeest_controller(_ieeest(a5=0.1))
    with pytest.raises(CaseDataError, match="improper"):
        ieeest_controller(_ieeest(t1_s=0.1))


def test_kundur_ieeest_with_filter_matches_andes(andes_cases):
    """``kundur_ieeest.xlsx``: IEEEST on speed with A1..A6 = 1 (refused before)."""
    path = andes_cases / "kundur" / "kundur_ieeest.xlsx"
    case, rep = load_any(path)
    ent = [e for e in rep.entries if e.record.startswith("IEEEST")]
    assert ent and all(e.action != "refused" for e in ent)
    assert sum(g.pss.model == "ieeest" for g in case.generators) == 1
    ss = ar.load_andes(path)
    ma = ar.andes_modes(ss)
    eq = initialize(case, solve_power_flow(case, tol=1e-12))
    lin = linearize_equilibrium(eq)
    # ANDES adds BusFreq devices for IEEEST (2 states, decoupled when the input is speed)
    assert len(ma.eigenvalues) == lin.A.shape[0] + 2
    lp = np.linalg.eigvals(ar.exdc2_speed_term(case, eq, lin.A, lin.state_names))
    i, j = ar.match_eigenvalues(ma.eigenvalues, lp)
    assert np.max(np.abs(ma.eigenvalues[i] - lp[j]) / np.maximum(np.abs(ma.eigenvalues[i]),
                                                                 1.0)) < 1e-5
    mp = ar.matrix_modes(lin.A, lin.state_names)
    ia = ar.electromechanical(ma, ar.andes_is_mech)
    ip = ar.electromechanical(mp, ar.pssynth_is_mech)
    assert len(ia) == len(ip) == 3
    for a, p in zip(ia, ip):
        la, lq = ma.eigenvalues[a], mp.eigenvalues[p]
        assert abs(lq.imag - la.imag) / la.imag < 0.005
        assert abs(-lq.real / abs(lq) + la.real / abs(la)) < 0.005


def _em_within(ma, lin, n_expected):
    mp = ar.matrix_modes(lin.A, lin.state_names)
    ia = ar.electromechanical(ma, ar.andes_is_mech)
    ip = ar.electromechanical(mp, ar.pssynth_is_mech)
    assert len(ia) == len(ip) == n_expected
    worst = (0.0, 0.0)
    for a, p in zip(ia, ip):
        la, lq = ma.eigenvalues[a], mp.eigenvalues[p]
        df = abs(lq.imag - la.imag) / la.imag
        dz = abs(-lq.real / abs(lq) + la.real / abs(la))
        worst = (max(worst[0], df), max(worst[1], dz))
    return worst


def _import_quiet(path):
    import warnings

    from pssynth.errors import PssynthWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PssynthWarning)
        return load_any(path)


def test_ieee39_full_with_its_pss_matches_andes(andes_cases):
    """``ieee39_full.xlsx`` (GENROU with xl > x''d, TGOV1N, IEEEX1, IEEEST on electrical
    power): imported with no refusal; the nine electromechanical modes within 0.5 % /
    0.005 of ANDES's EIG once its degenerate IEEEST filter blocks are regularised
    (:func:`tests.interop.andes_runs.ieeest_filter_regularised`; measured 0.05 %, 3e-4)."""
    path = andes_cases / "ieee39" / "ieee39_full.xlsx"
    case, rep = _import_quiet(path)
    assert not [e for e in rep.refused if not e.record.startswith("Toggler")]
    assert sum(g.pss.model == "ieeest" and g.pss.values["input_code"] == 3
               for g in case.generators) == 10
    lin = linearize_equilibrium(initialize(case, solve_power_flow(case, tol=1e-12)))
    ss = ar.load_andes(path, prepare=ar.ieeest_filter_regularised(1e-4))
    df, dz = _em_within(ar.andes_modes(ss), lin, 9)
    assert df < 0.005 and dz < 0.005


def test_ieee14_full_esst3a_exst1_match_andes(andes_cases):
    """``ieee14_full.xlsx``: four ESST3A and one EXST1 (with its rate feedback) imported
    as models of their own; the five electromechanical modes within 0.5 % / 0.005 of
    ANDES's EIG (measured 0.02 %, 1e-4)."""
    path = andes_cases / "ieee14" / "ieee14_full.xlsx"
    case, rep = _import_quiet(path)
    assert not rep.refused
    assert sorted(g.exciter.model for g in case.generators) == ["esst3a"] * 4 + ["exst1"]
    exst1 = next(g for g in case.generators if g.exciter.model == "exst1")
    assert exst1.exciter.values["kf"] == pytest.approx(0.01)
    lin = linearize_equilibrium(initialize(case, solve_power_flow(case, tol=1e-12)))
    df, dz = _em_within(ar.andes_modes(ar.load_andes(path)), lin, 5)
    assert df < 0.005 and dz < 0.005


@pytest.mark.parametrize("code", [2, 3, 4, 5])
def test_ieeest_input_codes_match_andes_on_every_eigenvalue(andes_cases, code):
    """``kundur_ieeest.xlsx`` with its IEEEST input switched to ``code`` in both tools:
    every eigenvalue within 1e-5 relative (EXDC2 term added; ANDES's two BusFreq states
    are decoupled unless the input is bus frequency, code 2)."""
    import dataclasses

    from pssynth.powersys.case import Device

    path = andes_cases / "kundur" / "kundur_ieeest.xlsx"

    def prepare(ss):
        for i in range(ss.IEEEST.n):
            ss.IEEEST.MODE.v[i] = code

    ma = ar.andes_modes(ar.load_andes(path, prepare=prepare))
    case, _ = load_any(path)
    gens = []
    for g in case.generators:
        if g.pss.model == "ieeest":
            v = dict(g.pss.values, input_code=float(code))
            if code == 4:       # ANDES's Tm − Tm0 on the system base
                v.update(input_scale=g.mva_base / case.base_mva, pacc_te=0.0)
            g = dataclasses.replace(g, pss=Device("pss", "ieeest", v, label=g.pss.label))
        gens.append(g)
    case = case.replace(generators=tuple(gens))
    eq = initialize(case, solve_power_flow(case, tol=1e-12))
    lin = linearize_equilibrium(eq)
    assert len(ma.eigenvalues) == lin.A.shape[0] + (0 if code == 2 else 2)
    lp = np.linalg.eigvals(ar.exdc2_speed_term(case, eq, lin.A, lin.state_names))
    i, j = ar.match_eigenvalues(ma.eigenvalues, lp)
    assert np.max(np.abs(ma.eigenvalues[i] - lp[j]) / np.maximum(
        np.abs(ma.eigenvalues[i]), 1.0)) < 1e-5


def test_kundur_exst1_every_eigenvalue_matches_andes(andes_cases):
    """``kundur_exst1.xlsx``: EXST1 with rate feedback (KF = 0.1) on all four machines;
    every eigenvalue of pssynth's A within 1e-5 relative of ANDES's EIG (the rate
    feedback was dropped before, when EXST1 became st1a)."""
    path = andes_cases / "kundur" / "kundur_exst1.xlsx"
    case, rep = _import_quiet(path)
    assert all(g.exciter.model == "exst1" for g in case.generators)
    ma = ar.andes_modes(ar.load_andes(path))
    lin = linearize_equilibrium(initialize(case, solve_power_flow(case, tol=1e-12)))
    lp = np.linalg.eigvals(lin.A)
    assert len(ma.eigenvalues) == len(lp)
    i, j = ar.match_eigenvalues(ma.eigenvalues, lp)
    assert np.max(np.abs(ma.eigenvalues[i] - lp[j]) / np.maximum(
        np.abs(ma.eigenvalues[i]), 1.0)) < 1e-5


def test_kundur_st2cut_every_eigenvalue_matches_andes(andes_cases):
    """``kundur_st2cut.xlsx``: ST2CUT on speed (K1/(1 + sT1), washout T3·s/(1 + sT4),
    three lead-lags); every eigenvalue within 1e-5 relative of ANDES's EIG once the EXDC2
    term is added. ANDES has three decoupled states more: its BusFreq pair and the
    transducer lag of the disabled second input (real eigenvalues −1/Tf, −1/Tw, −1/T2)."""
    path = andes_cases / "kundur" / "kundur_st2cut.xlsx"
    case, rep = _import_quiet(path)
    assert [g.pss.model for g in case.generators].count("st2cut") == 1
    assert not rep.refused
    ma = ar.andes_modes(ar.load_andes(path))
    eq = initialize(case, solve_power_flow(case, tol=1e-12))
    lin = linearize_equilibrium(eq)
    lp = np.linalg.eigvals(ar.exdc2_speed_term(case, eq, lin.A, lin.state_names))
    assert len(ma.eigenvalues) == len(lp) + 3
    i, j = ar.match_eigenvalues(ma.eigenvalues, lp)
    assert np.max(np.abs(ma.eigenvalues[i] - lp[j]) / np.maximum(
        np.abs(ma.eigenvalues[i]), 1.0)) < 1e-5
    extra = np.delete(ma.eigenvalues, i)
    assert np.all(extra.real <= -1.0 + 1e-9) and not np.any(extra.imag)   # decoupled lags


def test_st2cut_second_input_is_refused_with_the_reason():
    from pssynth.interop import dynmap

    p = dict(MODE=1, BUSR=0, MODE2=3, BUSR2=0, K1=1, K2=1, T1=0.1, T2=0.1, T3=1, T4=1,
             T5=0.2, T6=0.05, T7=0, T8=0, T9=0, T10=0, LSMAX=0.1, LSMIN=-0.1, VCU=0, VCL=0)
    m = dynmap.pss_st2cut(p)
    assert m.device is None and m.action == "refused" and "MODE2 = 3" in m.detail
    m1 = dynmap.pss_st2cut(dict(p, MODE2=0))
    k = m1.device and __import__("pssynth.powersys.models.pss_st2cut",
                                 fromlist=["x"]).st2cut_controller(m1.device.values)
    s = 1j * np.array([0.5, 5.0])
    want = (1 / (1 + 0.1 * s)) * (1.0 * s / (1 + s)) * (1 + 0.2 * s) / (1 + 0.05 * s)
    assert np.allclose(k.transfer_function(s), want, rtol=1e-12)
