"""The device models added for the ANDES / PSS/E importers (issue 20), without ANDES.

EXST1 (rate feedback), ESST3A (compound source) and the PSS slot input signals of IEEEST
codes 2–6 (``docs/models.md``, "Exciters" and "PSS slot"), on the built-in Kundur case
(GENROU machines). Truths checked: the initialisation is an equilibrium (residuals below
1e-9), the analytic Jacobian equals a central finite difference of the residual away from
the equilibrium, a run without disturbance stays at rest, and the linear models have the
transfer functions the equations say.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pssynth import cases
from pssynth.errors import CaseDataError
from pssynth.powersys import initialize, simulate, solve_power_flow
from pssynth.powersys.case import Device
from pssynth.powersys.linearize import linearize_equilibrium

ESST3A = dict(tr_s=0.02, vi_max_pu=0.2, vi_min_pu=-0.2, km=8.0, tc_s=1.0, tb_s=5.0, ka=20.0,
              ta_s=0.0, vr_max_pu=99.0, vr_min_pu=-99.0, kg=1.0, kp=3.67, ki=0.435,
              vb_max_pu=5.48, kc=0.01, xl_pu=0.0098, vg_max_pu=3.86, theta_p_deg=3.33,
              tm_s=0.4, vm_max_pu=99.0, vm_min_pu=0.0)
EXST1 = dict(tr_s=0.02, tc_s=0.0, tb_s=0.02, ka=50.0, ta_s=0.02, vr_max_pu=9999.0,
             vr_min_pu=-9999.0, kf=0.01, tf_s=1.0, vi_max_pu=0.5, vi_min_pu=-0.5)
IEEEST = dict(a1=0.0, a2=0.0, a3=0.0, a4=0.0, a5=0.0, a6=0.0, t1_s=0.2, t2_s=0.05, t3_s=0.0,
              t4_s=0.75, t5_s=1.0, t6_s=4.2, ks=-2.0, vs_max_pu=0.1, vs_min_pu=-0.1)


def _case(code: int):
    """Kundur with G1 on ESST3A, G2 on EXST1, and IEEEST of input ``code`` on G1–G3."""
    c = cases.load("kundur")
    gens = []
    for k, g in enumerate(c.generators):
        ch = {}
        if k == 0:
            ch["exciter"] = Device("exciter", "esst3a", ESST3A, label="G1.exciter")
        if k == 1:
            ch["exciter"] = Device("exciter", "exst1", EXST1, label="G2.exciter")
        if k < 3:
            v = dict(IEEEST, input_code=float(code))
            if code == 4:
                v["pacc_te"] = 1.0
            ch["pss"] = Device("pss", "ieeest", v, label=f"{g.name}.pss")
        gens.append(dataclasses.replace(g, **ch))
    return c.replace(generators=tuple(gens))


def _fd_jacobian(model, w):
    J = np.zeros((model.n, len(w)))
    for k in range(len(w)):
        h = 1e-6 * max(1.0, abs(w[k]))
        wp, wm = w.copy(), w.copy()
        wp[k] += h
        wm[k] -= h
        J[:, k] = (model.residual(wp) - model.residual(wm)) / (2 * h)
    return J


@pytest.fixture(scope="module", params=[2, 3, 4, 5, 6])
def equilibrium(request):
    case = _case(request.param)
    pf = solve_power_flow(case, tol=1e-12)
    return request.param, case, pf, initialize(case, pf, tol=1e-9)


def test_initialisation_is_an_equilibrium_with_the_signals(equilibrium):
    code, case, pf, eq = equilibrium
    assert eq.f_max < 1e-9 and eq.g_max < 1e-9
    names = eq.model.names
    assert "G1.exc.vmx" in names and "G2.exc.xf" in names       # ESST3A VM, EXST1 VF
    for g in ("G1", "G2", "G3"):
        assert eq.value(f"{g}.pss.sig") == pytest.approx(1.0, abs=1e-12)
    assert "G4.pss.sig" not in names


def test_jacobian_is_the_derivative_of_the_residual(equilibrium):
    code, case, pf, eq = equilibrium
    rng = np.random.default_rng(code)
    w = np.array(eq.w0) + 1e-3 * rng.standard_normal(len(eq.w0))
    J = eq.model.jacobian(w).toarray()
    Jfd = _fd_jacobian(eq.model, w)
    assert np.max(np.abs(J - Jfd)) < 1e-5 * max(1.0, np.max(np.abs(J)))


def test_undisturbed_run_stays_at_rest(equilibrium):
    code, case, pf, eq = equilibrium
    tr = simulate(case, pf, t_end_s=1.0, step_s=0.01)
    for g in ("G1", "G2", "G3"):
        assert np.max(np.abs(np.asarray(tr[f"{g}.omega"]) - 1.0)) < 1e-8
        assert np.max(np.abs(np.asarray(tr[f"{g}.pss.sig"]) - 1.0)) < 1e-8


def test_dvdt_signal_is_a_filtered_derivative():
    """Code 6: sig − 1 = s/(1 + s·Td)·|V| in the linear model (Td = 0.02 s)."""
    case = _case(6)
    eq = initialize(case, solve_power_flow(case, tol=1e-12))
    m = eq.model
    J = m.jacobian(eq.w0).toarray()
    i_sig, i_xv = m.index["G1.pss.sig"], m.index["G1.pss.xv"]
    td = 0.02
    assert J[i_sig, i_xv] == pytest.approx(-1.0 / td)
    assert J[i_xv, i_xv] == pytest.approx(-1.0 / td)      # f row: (|V| − xv)/Td
    vt_row = J[i_sig]
    for part in ("bus1.vr", "bus1.vi"):      # sig's |V| partials are 1/Td times xv's
        k = m.index[part]
        assert vt_row[k] == pytest.approx(J[i_xv, k], rel=1e-12)


def test_exst1_rate_feedback_is_in_the_linear_model():
    """EXST1 with KF = 0 and KF = 0.01: the xf state exists and its feedback changes A."""
    c1 = _case(5)
    g2 = c1.generators[1]
    no_kf = dataclasses.replace(g2, exciter=Device("exciter", "exst1", dict(EXST1, kf=0.0),
                                                   label="G2.exciter"))
    c0 = c1.replace(generators=(c1.generators[0], no_kf) + c1.generators[2:])
    ev = []
    for c in (c0, c1):
        lin = linearize_equilibrium(initialize(c, solve_power_flow(c, tol=1e-12)))
        ev.append(np.sort_complex(np.linalg.eigvals(lin.A)))
    assert np.max(np.abs(ev[0] - ev[1])) > 1e-3


def test_bad_parameters_are_one_line_errors():
    c = _case(3)
    g = c.generators[1]
    bad = dataclasses.replace(g, exciter=Device("exciter", "exst1", dict(EXST1, tf_s=0.0),
                                                label="G2.exciter"))
    c2 = c.replace(generators=(c.generators[0], bad) + c.generators[2:])
    with pytest.raises(CaseDataError, match="rate feedback KF"):
        initialize(c2, solve_power_flow(c2))
    g1 = c.generators[0]
    m = g1.machine
    cls = dataclasses.replace(g1, machine=Device("machine", "fifth_order", dict(
        h_s=m.values["h_s"], xd=1.8, xq=1.7, xd_p=0.3, xd_pp=0.25, xq_pp=0.25, td0_p_s=8.0,
        td0_pp_s=0.03, tq0_pp_s=0.05), label="G1.machine"))
    c3 = c.replace(generators=(cls,) + c.generators[1:])
    with pytest.raises(CaseDataError, match="GENROU"):
        initialize(c3, solve_power_flow(c3))
