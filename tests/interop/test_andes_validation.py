"""pssynth against an independent simulator: ANDES on its bundled Kundur two-area case.

Both tools read the same file (``kundur_full.xlsx``: GENROU, EXDC2, TGOV1, two PQ loads;
also ``kundur.raw`` + ``kundur_full.dyr``); ANDES runs in the same session through its
public API (see :mod:`tests.interop.andes_runs`). Tolerances (issue 11):

- bus voltages, pssynth power flow vs ANDES PFlow: 1e-4 pu (magnitude), 1e-4 rad;
- electromechanical modes: frequency within 1 %, damping ratio within 0.01;
- Pg of every machine after a 3-phase bus fault (10 s): within 2 % of its swing.

The named model differences, each measured by a test below:

1. ANDES's Line adds 1e-8 to r and x (power-flow gap ~2.5e-7 pu; with the same
   regularisation on the pssynth side the voltages agree to 1e-9).
2. ANDES's EXDC2 applies Efd = ω·vp, pssynth's dc1a Efd = vp. With that one rank-one
   term added to pssynth's A matrix, all 52 eigenvalues agree to 1e-6 relative; without
   it the electromechanical modes differ by < 0.1 % and a real exciter mode by ~8 %.
3. EXDC2's limits: ANDES 2.0.0 does *not* multiply VRMAX/VRMIN by Vt (PSS/E's EXDC2
   does), so dc1a's fixed limits are exact relative to ANDES (the xlsx import report
   says so and names difference 2 instead). Against PSS/E's form the fixed limits
   matter here: during the bolted fault VR of G2–G4 exceeds VRMAX·Vt by up to 2.9 pu
   for up to 0.2 s.
4. Loads: ANDES's PQ is constant impedance in TDS/EIG; the xlsx importer already maps
   it so; the raw importer keeps constant power (the test sets constant impedance).
5. Exciter saturation: ANDES's quadratic fit vs pssynth's exponential fit through the
   same two points (Kundur has none; on a variant with E1/SE1 = 2.5/0.05, E2/SE2 =
   3.5/0.3 the electromechanical modes still agree to 0.02 %, the exciter modes move
   by up to 2.5 %; not a test, the figures are in the issue report).

IEEE 14 (ANDES's ``ieee14.raw`` and ``ieee14_full.xlsx``): the power flow is compared
here, its modes (ESST3A, EXST1) in ``test_andes_models.py``. IEEE 39 (``ieee39_full.xlsx``):
its modes there, a 20 s fault run here (slow: ANDES's TDS takes ~25 s).
"""

from __future__ import annotations


import numpy as np
import pytest

pytest.importorskip("andes")

from pssynth.interop import load_any  # noqa: E402
from pssynth.powersys import initialize, solve_power_flow  # noqa: E402
from pssynth.powersys.linearize import linearize_equilibrium  # noqa: E402
from tests.interop import andes_runs as ar  # noqa: E402

V_TOL = 1e-4
F_REL_TOL = 0.01
ZETA_TOL = 0.01
PG_SWING_TOL = 0.02

FAULT = dict(bus=8, t_on_s=1.0, duration_s=0.1, xf=1e-4, t_end_s=10.0)


@pytest.fixture(scope="module")
def kundur_xlsx(andes_cases):
    return andes_cases / "kundur" / "kundur_full.xlsx"


@pytest.fixture(scope="module")
def xlsx_pair(kundur_xlsx):
    """(ANDES system after PFlow and EIG, its modes, pssynth case, pf, eq, linear model)."""
    ss = ar.load_andes(kundur_xlsx)
    # the static generators' results are zeroed once TDS initialises (EIG does)
    snap = dict(v=np.array(ss.Bus.v.v), a=np.array(ss.Bus.a.v),
                q={**{int(b): q for b, q in zip(ss.PV.bus.v, ss.PV.q.v)},
                   int(ss.Slack.bus.v[0]): float(ss.Slack.q.v[0])},
                p_slack=float(ss.Slack.p.v[0]))
    modes = ar.andes_modes(ss)
    case, rep = load_any(kundur_xlsx)
    exdc2 = [e for e in rep.entries if e.record.startswith("EXDC2")]
    assert exdc2 and all("ω·vp" in e.detail for e in exdc2)   # difference 2 is reported
    pf = solve_power_flow(case, tol=1e-12)
    eq = initialize(case, pf)
    lin = linearize_equilibrium(eq)
    return snap, ss, modes, case, pf, eq, lin


def _gen_of_andes(ss):
    num = {f"GENROU {i}": f"G{g}" for i, g in zip(ss.GENROU.idx.v, ss.GENROU.gen.v)}

    def gen_of(name: str):
        if not ar.andes_is_mech(name):
            return None
        return num[" ".join(name.split()[1:])]
    return gen_of


def _gen_of_pssynth(name: str):
    return name.split(".")[0] if ar.pssynth_is_mech(name) else None


# ------------------------------------------------------------------- power flow
def test_power_flow_voltages_match_andes(xlsx_pair):
    snap, ss, _, case, pf, _, _ = xlsx_pair
    assert [b.number for b in case.buses] == [int(i) for i in ss.Bus.idx.v]
    dv = np.abs(snap["v"] - pf.v_pu)
    da = np.abs(snap["a"] - pf.va_rad)
    assert dv.max() < V_TOL and da.max() < V_TOL
    # the generators' outputs too (slack P, every Q), pu on 100 MVA
    for g, p_mw, q_mvar in zip(case.generators, pf.gen_p_mw, pf.gen_q_mvar):
        assert abs(q_mvar / 100.0 - snap["q"][g.bus]) < V_TOL
        if g.slack:
            assert abs(p_mw / 100.0 - snap["p_slack"]) < V_TOL


def test_power_flow_gap_is_andes_branch_regularisation(xlsx_pair):
    """The ~2.5e-7 pu gap closes to 1e-9 with ANDES's r + 1e-8, x + 1e-8 (difference 1)."""
    snap, _, _, case, pf, _, _ = xlsx_pair
    gap = np.abs(snap["v"] - pf.v_pu).max()
    pf2 = solve_power_flow(ar.with_andes_branch_regularisation(case), tol=1e-12)
    gap2 = np.abs(snap["v"] - pf2.v_pu).max()
    gap2_a = np.abs(snap["a"] - pf2.va_rad).max()
    assert gap > 1e-8                  # there is a gap to explain ...
    assert gap2 < 1e-9 and gap2_a < 1e-9  # ... and this is all of it


# ------------------------------------------------------------------------ modes
def _em_pairs(modes_a, modes_p, ss):
    ia = ar.electromechanical(modes_a, ar.andes_is_mech)
    ip = ar.electromechanical(modes_p, ar.pssynth_is_mech)
    return ia, ip


def test_electromechanical_modes_match_andes(xlsx_pair):
    _, ss, modes_a, case, _, _, lin = xlsx_pair
    assert len(modes_a.eigenvalues) == lin.A.shape[0] == 52   # same state count
    modes_p = ar.matrix_modes(lin.A, lin.state_names)
    ia, ip = _em_pairs(modes_a, modes_p, ss)
    # one inter-area and two local modes on both sides (4 machines, 2 areas)
    assert len(ia) == len(ip) == 3
    gen_a, area = _gen_of_andes(ss), {g.name: case.bus(g.bus).area for g in case.generators}
    for i, j in zip(ia, ip):
        la, lp = modes_a.eigenvalues[i], modes_p.eigenvalues[j]
        fa, fp = la.imag / (2 * np.pi), lp.imag / (2 * np.pi)
        za, zp = -la.real / abs(la), -lp.real / abs(lp)
        assert abs(fp - fa) / fa < F_REL_TOL, (fa, fp)
        assert abs(zp - za) < ZETA_TOL, (za, zp)
        # identified alike: the same two machines dominate on both sides
        top_a = set(modes_a.top_generators(i, gen_a))
        top_p = set(modes_p.top_generators(j, _gen_of_pssynth))
        assert top_a == top_p
    # the lowest one is inter-area (its two dominant machines in different areas), the
    # others local; pssynth's own classification agrees
    kinds = []
    for j in ip:
        a1, a2 = (area[g] for g in modes_p.top_generators(j, _gen_of_pssynth))
        kinds.append("inter-area" if a1 != a2 else "local")
    assert kinds == ["inter-area", "local", "local"]
    from pssynth.powersys.modal import modal_analysis

    m = modal_analysis(lin, areas=area)
    em = sorted((i for i in m.electromechanical() if m.eigenvalues[i].imag > 0),
                key=lambda i: m.f_hz[i])
    assert [m.kind[i] for i in em] == kinds


def test_all_modes_agree_once_exdc2_speed_term_is_added(xlsx_pair):
    """Difference 2 is the only linear-model difference: all eigenvalues to 1e-6."""
    _, _, modes_a, case, _, eq, lin = xlsx_pair
    la = modes_a.eigenvalues
    raw = np.linalg.eigvals(lin.A)
    fixed = np.linalg.eigvals(ar.exdc2_speed_term(case, eq, lin.A, lin.state_names))
    rel = {}
    for key, lp in (("raw", raw), ("fixed", fixed)):
        i, j = ar.match_eigenvalues(la, lp)
        rel[key] = np.max(np.abs(la[i] - lp[j]) / np.maximum(np.abs(la[i]), 1.0))
    assert rel["fixed"] < 1e-6
    assert rel["raw"] > 1e-3        # the term matters (a real exciter mode moves ~8 %)


def test_raw_dyr_import_matches_andes_with_constant_impedance_loads(kundur_raw, kundur_dyr):
    """Same system from PSS/E files; ANDES converts PQ loads to impedances (difference 4)."""
    ss = ar.load_andes(kundur_raw, dyr=kundur_dyr)
    modes_a = ar.andes_modes(ss)
    case, _ = load_any(kundur_raw, dyr=kundur_dyr)
    assert all(ld.p_p == 1.0 for ld in case.loads)     # raw: constant power kept
    case_z = ar.with_constant_impedance_loads(case)
    pf = solve_power_flow(case_z, tol=1e-12)
    assert np.abs(np.asarray(ss.Bus.v.v) - pf.v_pu).max() < V_TOL
    out = {}
    for key, c in (("P", case), ("Z", case_z)):
        lin = linearize_equilibrium(initialize(c, solve_power_flow(c, tol=1e-12)))
        modes_p = ar.matrix_modes(lin.A, lin.state_names)
        ia, ip = _em_pairs(modes_a, modes_p, ss)
        assert len(ia) == len(ip) == 3
        out[key] = [(modes_a.eigenvalues[i], modes_p.eigenvalues[j]) for i, j in zip(ia, ip)]
    for la, lp in out["Z"]:
        assert abs(lp.imag - la.imag) / la.imag < F_REL_TOL
        assert abs(-lp.real / abs(lp) + la.real / abs(la)) < ZETA_TOL
    # constant-power loads would move the inter-area mode by more than the tolerance
    la, lp = out["P"][0]
    assert abs(lp.imag - la.imag) / la.imag > F_REL_TOL


def test_genrou_saturation_agrees_with_andes(kundur_xlsx, tmp_path):
    """A variant with S(1.0) = 0.1, S(1.2) = 0.3: initial field voltage and modes."""
    import pandas as pd

    book = pd.read_excel(kundur_xlsx, sheet_name=None)
    book["GENROU"]["S10"] = 0.1
    book["GENROU"]["S12"] = 0.3
    path = tmp_path / "kundur_sat.xlsx"
    with pd.ExcelWriter(path) as w:
        for name, df in book.items():
            df.to_excel(w, sheet_name=name, index=False)
    ss = ar.load_andes(path)
    modes_a = ar.andes_modes(ss)
    case, _ = load_any(path)
    assert all(g.machine.values["s10"] == 0.1 for g in case.generators)
    eq = initialize(case, solve_power_flow(case, tol=1e-12))
    w = dict(zip(eq.model.names, eq.w0))
    efd = np.array([w[f"G{g}.exc.efd"] for g in ss.GENROU.gen.v])
    vf0 = np.asarray(ss.GENROU.vf0.v)
    assert np.abs(ss.GENROU.Se0.v).min() > 0.05        # saturation is active
    assert np.max(np.abs(efd - vf0)) < 1e-5             # PF gap only (difference 1)
    lin = linearize_equilibrium(eq)
    lp = np.linalg.eigvals(ar.exdc2_speed_term(case, eq, lin.A, lin.state_names))
    la = modes_a.eigenvalues
    i, j = ar.match_eigenvalues(la, lp)
    assert np.max(np.abs(la[i] - lp[j]) / np.maximum(np.abs(la[i]), 1.0)) < 1e-5


# ----------------------------------------------------------------------- faults
def _compare_fault(path, case, *, step_s, **fault):
    a = ar.andes_fault_run(path, step_s=step_s, **fault)
    p = ar.pssynth_fault_run(case, step_s=step_s, **fault)
    events = (fault["t_on_s"], fault["t_on_s"] + fault["duration_s"])
    out = {}
    for bus in a.pg:
        _, pa, pp = ar.on_common_grid(a, p, "pg", bus, events)
        _, wa, wp = ar.on_common_grid(a, p, "omega", bus, events)
        out[bus] = dict(pg_err=np.abs(pa - pp).max(), pg_swing=np.ptp(pa),
                        w_err=np.abs(wa - wp).max(), w_swing=np.ptp(wa), pg0=(pa[0], pp[0]))
    return out


def test_fault_trajectories_match_andes(kundur_xlsx):
    """Bolted 3-phase fault at bus 8 (x_f = 1e-4 pu), cleared after 0.1 s; 10 s, h = 10 ms.

    Measured: Pg within 0.4–0.75 % of the swing (bigger for the machines of area 1 whose
    exciters hit VRMAX; shrinks with the step, see the slow test); speed within 2.5 %.
    """
    case, _ = load_any(kundur_xlsx)
    out = _compare_fault(kundur_xlsx, case, step_s=0.01, **FAULT)
    assert len(out) == 4
    for bus, r in out.items():
        assert abs(r["pg0"][0] - r["pg0"][1]) < V_TOL
        assert r["pg_swing"] > 2.0                      # a real disturbance
        assert r["pg_err"] < PG_SWING_TOL * r["pg_swing"], (bus, r)
        assert r["w_err"] < 0.05 * r["w_swing"], (bus, r)


@pytest.mark.slow
def test_fault_trajectories_converge_with_the_step(kundur_xlsx):
    """At h = 2.5 ms the gap is smaller than at 10 ms (integration error is part of it)."""
    case, _ = load_any(kundur_xlsx)
    coarse = _compare_fault(kundur_xlsx, case, step_s=0.01, **FAULT)
    fine = _compare_fault(kundur_xlsx, case, step_s=0.0025, **FAULT)
    for bus in coarse:
        assert fine[bus]["pg_err"] < coarse[bus]["pg_err"]
        assert fine[bus]["pg_err"] < 0.01 * fine[bus]["pg_swing"]


@pytest.mark.slow
def test_mild_fault_without_limits_matches_closer(kundur_xlsx):
    """x_f = 0.1 pu: no regulator reaches a limit; Pg within 0.5 % of the swing."""
    case, _ = load_any(kundur_xlsx)
    out = _compare_fault(kundur_xlsx, case, step_s=0.01, **dict(FAULT, xf=0.1))
    for bus, r in out.items():
        assert r["pg_err"] < 0.005 * r["pg_swing"], (bus, r)


# ---------------------------------------------------------------------- IEEE 14
@pytest.mark.parametrize("fname", ["ieee14.raw", "ieee14_full.xlsx"])
def test_ieee14_power_flow_matches_andes(andes_cases, fname):
    """IEEE 14: the network and its power flow (its ESST3A / EXST1 dynamics are compared
    in ``test_andes_models.py``)."""
    path = andes_cases / "ieee14" / fname
    ss = ar.load_andes(path)
    case, rep = load_any(path)
    assert [b.number for b in case.buses] == [int(i) for i in ss.Bus.idx.v]
    v, a = np.asarray(ss.Bus.v.v), np.asarray(ss.Bus.a.v)
    pf = solve_power_flow(case, tol=1e-12)
    assert np.abs(v - pf.v_pu).max() < V_TOL and np.abs(a - pf.va_rad).max() < V_TOL
    pf2 = solve_power_flow(ar.with_andes_branch_regularisation(case), tol=1e-12)
    assert np.abs(v - pf2.v_pu).max() < 1e-12 and np.abs(a - pf2.va_rad).max() < 1e-12
    assert not any("ESST3A" in e.record for e in rep.refused)


@pytest.mark.slow
def test_ieee39_full_fault_run_matches_andes(andes_cases):
    """``ieee39_full.xlsx``, 20 s through the fault of ``docs/validation.md`` (bus 16,
    x_f = 1e-4 pu, 0.1 s): Pg, ω, δ − δ(bus 39) and Vt of every machine within 2 % of the
    ANDES swing (measured at most 1 %)."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "make_validation", Path(__file__).resolve().parents[2] / "docs" / "make_validation.py")
    mv = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mv)
    path = andes_cases / "ieee39" / "ieee39_full.xlsx"
    case, _ = load_any(path)
    a = ar.andes_fault_run(path, **mv.FAULT)
    p = ar.pssynth_fault_run(case, **mv.FAULT)
    err = mv.fault_errors(a, p, 39)
    assert len(err) == 10
    for bus, r in err.items():
        assert r["omega_swing"] > 1e-3                 # a real disturbance
        keys = ("pg", "omega", "vt") + (("delta",) if bus != 39 else ())
        assert all(r[k] < mv.TRAJ_TOL for k in keys), (bus, r)


def test_ieee14_raw_dyr_ieeeg1_modes_match_andes(andes_cases):
    """ieee14.raw + ieee14.dyr (IEEEG1 on G2, G3; ESST3A, EXST1, ST2CUT, IEEEST) with
    constant-impedance loads against ANDES's EIG (its IEEEST filter regularised, see
    ``andes_runs.ieeest_filter_regularised``): the four electromechanical modes within
    0.05 % and 5e-4 in ζ (measured 0.015 %, 8e-5). The former TGOV1 equivalent of IEEEG1
    (three lags lumped into one) was 0.28 % and 0.023 off; with IEEEG1 switched off in
    both tools the modes agree as closely as now."""
    from pssynth import cases

    raw, dyr = andes_cases / "ieee14" / "ieee14.raw", andes_cases / "ieee14" / "ieee14.dyr"
    ss = ar.load_andes(raw, dyr=dyr, prepare=ar.ieeest_filter_regularised(1e-4))
    ma = ar.andes_modes(ss)
    ea = [ma.eigenvalues[i] for i in ar.electromechanical(ma, ar.andes_is_mech)]
    case, _ = load_any(raw, dyr=dyr)
    case = cases.with_load_model(case, "impedance")
    assert [g.governor.model for g in case.generators].count("ieeeg1") == 2
    lin = linearize_equilibrium(initialize(case, solve_power_flow(case, tol=1e-12)))
    mp = ar.matrix_modes(lin.A, lin.state_names)
    ep = [mp.eigenvalues[i] for i in ar.electromechanical(mp, ar.pssynth_is_mech)]
    assert len(ea) == len(ep) == 4
    for la, lp in zip(ea, ep):
        assert abs(lp.imag - la.imag) / la.imag < 5e-4
        assert abs(-lp.real / abs(lp) + la.real / abs(la)) < 5e-4
