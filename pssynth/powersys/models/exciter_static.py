"""Static exciter kernels of the IEEE ST family beyond ST1A: EXST1 and ESST3A.

Ports of both: ``v_re``, ``v_im`` (terminal bus voltage), ``vref``, ``vs_pss``,
``vs_in`` (as the exciters of :mod:`pssynth.powersys.models.exciter`); ESST3A also reads
its machine's rotor angle, stator currents and (GENROU) flux states, from which it forms
the compound source voltage VE and the field current XadIfd. Per unit on the machine
base. Equations in ``docs/models.md``, "Exciters".
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from pssynth.errors import CaseDataError
from pssynth.powersys.models.base import JacobianBuilder, Kernel, lead_ratio, stack_rows
from pssynth.powersys.models.exciter_blocks import (PORTS as _PORTS, lead_lag_gain_rows,
                                                    transducer_rows, vs_signal as _vs)

#: machine variables ESST3A reads (GENROU names; the assembly wires them to the machine)
MACHINE_PORTS = ("delta", "id", "iq", "eq_p", "psi_kd", "ed_p", "psi_kq")


class EXST1(Kernel):
    """IEEE EXST1 static exciter with its rate feedback (ANDES / PSS/E EXST1).

    Notes
    -----
    See ``docs/models.md``, "Exciters"::

        TR vm' = Vt − vm
        vi = Vref − vm + VS − VF,   VF = (KF/TF)(Efd − xf)   (= sKF/(1 + sTF) Efd)
        vil = clip(vi, VIMIN, VIMAX)
        TB xll' = vil − xll,  yll = xll + (TC/TB)(vil − xll)
        TA Efd' = KA yll − Efd,   VRMIN ≤ Efd ≤ VRMAX (non-windup; TA = 0: a clamp)
        TF xf' = Efd − xf
    """

    model = "exciter.exst1"
    own = ("vm", "xll", "efd", "xf")
    ports = _PORTS

    def time_constants(self, p):
        return {"vm": p["tr_s"], "xll": p["tb_s"], "efd": p["ta_s"], "xf": p["tf_s"]}

    def limits(self, p):
        return {"efd": (p["vr_min_pu"], p["vr_max_pu"])}

    @staticmethod
    def _verr(v, p):
        return v["vref"] - v["vm"] + _vs(v, p) - p["kf_tf"] * (v["efd"] - v["xf"])

    def verr(self, v, p):
        """Voltage error at the regulator input (output ``verr`` of the linear model)."""
        return self._verr(v, p)

    def residual(self, v, p):
        vt = np.hypot(v["v_re"], v["v_im"])
        vil = np.clip(self._verr(v, p), p["vi_min_pu"], p["vi_max_pu"])
        yll = v["xll"] + p["ratio"] * (vil - v["xll"])
        return [vt - v["vm"], vil - v["xll"], p["ka"] * yll - v["efd"], v["efd"] - v["xf"]]

    def jacobian(self, v, p):
        one = np.ones_like(p["ka"])
        vi = self._verr(v, p)
        inside = ((vi > p["vi_min_pu"]) & (vi < p["vi_max_pu"])).astype(float)
        k = p["kf_tf"]
        dvil = {"vref": inside, "vm": -inside, "vs_pss": p["has_pss"] * inside,
                "vs_in": inside, "efd": -k * inside, "xf": k * inside}
        jb = JacobianBuilder()
        transducer_rows(jb, v, one)
        lead_lag_gain_rows(jb, dvil, p, "efd", one)
        jb.add("xf", "efd", one)
        jb.add("xf", "xf", -one)
        return jb.entries


def _fex(i_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rectifier regulation FEX(IN) of IEEE 421.5 and its derivative."""
    seg2 = np.sqrt(np.maximum(0.75 - i_n * i_n, 1e-12))
    f = np.select([i_n <= 0.0, i_n <= 0.433, i_n <= 0.75, i_n <= 1.0],
                  [np.ones_like(i_n), 1.0 - 0.577 * i_n, seg2, 1.732 * (1.0 - i_n)], 0.0)
    d = np.select([i_n <= 0.0, i_n <= 0.433, i_n <= 0.75, i_n <= 1.0],
                  [np.zeros_like(i_n), np.full_like(i_n, -0.577), -i_n / seg2,
                   np.full_like(i_n, -1.732)], 0.0)
    return f, d


def _flux_terms(v, p):
    """GENROU ψ''d·Sat(|ψ''|) and its partials (the saturation part of XadIfd)."""
    from pssynth.powersys.models.machine import saturation_increment

    psd = p["m_a1"] * v["eq_p"] + p["m_a2"] * v["psi_kd"]
    psq = -p["m_b1"] * v["ed_p"] + p["m_b2"] * v["psi_kq"]
    psi = np.maximum(np.hypot(psd, psq), 1e-6)
    sp = {"psi_t1": p["m_psi_t1"], "sat_a": p["m_sat_a"], "sat_b": p["m_sat_b"],
          "sat_qa": p["m_sat_qa"], "sat_qb": p["m_sat_qb"]}
    psi_i, dpsi_i = saturation_increment(psi, sp)
    sat = psi_i / psi
    dsat = (dpsi_i * psi - psi_i) / (psi * psi)
    s_d = sat + psd * dsat * psd / psi          # d(psd·sat)/d psd
    s_q = psd * dsat * psq / psi                # d(psd·sat)/d psq
    d = {"eq_p": s_d * p["m_a1"], "psi_kd": s_d * p["m_a2"], "ed_p": -s_q * p["m_b1"],
         "psi_kq": s_q * p["m_b2"]}
    return psd * sat, d


def _source(v, p):
    """VE, XadIfd and their partials (dicts by variable)."""
    s, c = np.sin(v["delta"]), np.cos(v["delta"])
    vd = v["v_re"] * s - v["v_im"] * c
    vq = v["v_re"] * c + v["v_im"] * s
    kpr, kpi, k2r, k2i = p["kpr"], p["kpi"], p["k2r"], p["k2i"]
    i_d, i_q = v["id"], v["iq"]
    cr = kpr * vd - kpi * vq - k2i * i_d - k2r * i_q
    ci = kpr * vq + kpi * vd + k2r * i_d - k2i * i_q
    ve = np.maximum(np.hypot(cr, ci), 1e-9)
    dvd = {"v_re": s, "v_im": -c, "delta": vq}
    dvq = {"v_re": c, "v_im": s, "delta": -vd}
    dve = {}
    for var in ("v_re", "v_im", "delta"):
        dcr = kpr * dvd[var] - kpi * dvq[var]
        dci = kpr * dvq[var] + kpi * dvd[var]
        dve[var] = (cr * dcr + ci * dci) / ve
    dve["id"] = (cr * -k2i + ci * k2r) / ve
    dve["iq"] = (cr * -k2r + ci * -k2i) / ve
    sat, dsat = _flux_terms(v, p)
    kd1, xl = p["m_kd1"], p["m_xl"]
    x = (v["eq_p"] + (p["m_xd"] - p["m_xd_p"]) * i_d
         - kd1 * (v["psi_kd"] + (p["m_xd_p"] - xl) * i_d - v["eq_p"]) + sat)
    dx = {"eq_p": 1.0 + kd1 + dsat["eq_p"], "psi_kd": -kd1 + dsat["psi_kd"],
          "id": (p["m_xd"] - p["m_xd_p"]) - kd1 * (p["m_xd_p"] - xl),
          "ed_p": dsat["ed_p"], "psi_kq": dsat["psi_kq"]}
    return ve, dve, x, dx


class ESST3A(Kernel):
    """IEEE ESST3A static exciter with compound source (ANDES / PSS/E ESST3A).

    Notes
    -----
    See ``docs/models.md``, "Exciters"::

        TR vm' = Vt − vm
        vi = Vref − vm + VS,   vil = clip(vi, VIMIN, VIMAX)
        TB xll' = vil − xll,   VA = xll + (TC/TB)(vil − xll)
        TA VR' = KA VA − VR,   VRMIN ≤ VR ≤ VRMAX (non-windup; TA = 0: a clamp)
        VG = min(KG Efd, VGMAX),   TM VM' = KM (VR − VG) − VM,  VMMIN ≤ VM ≤ VMMAX
        VE = |KP e^{jθP} (vd + j vq) + j (KI + KP e^{jθP} XL)(id + j iq)|
        IN = KC XadIfd / VE,   VB = min(VE FEX(IN), VBMAX),   0 = VB VM − Efd

    XadIfd is the machine's field current (GENROU: the term T'd0 e'q' = Efd − XadIfd of
    its field equation, saturation included).
    """

    model = "exciter.esst3a"
    own = ("vm", "xll", "vr", "vmx", "efd")
    ports = _PORTS + MACHINE_PORTS

    def time_constants(self, p):
        return {"vm": p["tr_s"], "xll": p["tb_s"], "vr": p["ta_s"], "vmx": p["tm_s"],
                "efd": np.zeros_like(p["ka"])}

    def limits(self, p):
        return {"vr": (p["vr_min_pu"], p["vr_max_pu"]),
                "vmx": (p["vm_min_pu"], p["vm_max_pu"])}

    @staticmethod
    def _vi(v, p):
        return v["vref"] - v["vm"] + _vs(v, p)

    def verr(self, v, p):
        """Voltage error at the regulator input (output ``verr`` of the linear model)."""
        return self._vi(v, p)

    @staticmethod
    def _vb(v, p):
        ve, dve, x, dx = _source(v, p)
        i_n = p["kc"] * x / ve
        fex, dfex = _fex(i_n)
        raw = ve * fex
        inside = raw < p["vb_max_pu"]
        vb = np.where(inside, raw, p["vb_max_pu"])
        dvb = {}
        for var in set(dve) | set(dx):
            din = p["kc"] * (dx.get(var, 0.0) / ve - x / (ve * ve) * dve.get(var, 0.0))
            dvb[var] = np.where(inside, fex * dve.get(var, 0.0) + ve * dfex * din, 0.0)
        return vb, dvb

    def residual(self, v, p):
        vt = np.hypot(v["v_re"], v["v_im"])
        vil = np.clip(self._vi(v, p), p["vi_min_pu"], p["vi_max_pu"])
        va = v["xll"] + p["ratio"] * (vil - v["xll"])
        vg = np.minimum(p["kg"] * v["efd"], p["vg_max_pu"])
        vb, _ = self._vb(v, p)
        return [vt - v["vm"], vil - v["xll"], p["ka"] * va - v["vr"],
                p["km"] * (v["vr"] - vg) - v["vmx"], vb * v["vmx"] - v["efd"]]

    def jacobian(self, v, p):
        one = np.ones_like(p["ka"])
        vi = self._vi(v, p)
        inside = ((vi > p["vi_min_pu"]) & (vi < p["vi_max_pu"])).astype(float)
        dvi = {"vref": inside, "vm": -inside, "vs_pss": p["has_pss"] * inside,
               "vs_in": inside}
        jb = JacobianBuilder()
        transducer_rows(jb, v, one)
        lead_lag_gain_rows(jb, dvi, p, "vr", one)
        g_in = (p["kg"] * v["efd"] < p["vg_max_pu"]).astype(float)
        jb.add("vmx", "vr", p["km"])
        jb.add("vmx", "efd", -p["km"] * p["kg"] * g_in)
        jb.add("vmx", "vmx", -one)
        vb, dvb = self._vb(v, p)
        jb.add("efd", "vmx", vb)
        jb.add("efd", "efd", -one)
        for var in MACHINE_PORTS + ("v_re", "v_im"):
            jb.add("efd", var, v["vmx"] * dvb.get(var, np.zeros_like(one)))
        return jb.entries


def _machine_constants(gens: Sequence) -> dict[str, np.ndarray]:
    """The GENROU constants ESST3A needs for XadIfd, prefixed ``m_``."""
    from pssynth.powersys.models.machine import machine_params

    bad = [g.name for g in gens if g.machine.model != "genrou"]
    if bad:
        raise CaseDataError(f"generator {bad[0]!r}: exciter esst3a reads the field current of "
                            f"a GENROU machine, got machine model {gens[0].machine.model!r}; "
                            "use a genrou machine or another exciter model",
                            field=f"generator[{bad[0]!r}].exciter.model", value="esst3a")
    mp = machine_params("genrou", gens, 1.0, 60.0)
    keys = ("a1", "a2", "b1", "b2", "kd1", "xd", "xd_p", "xl", "psi_t1", "sat_a", "sat_b",
            "sat_qa", "sat_qb")
    return {f"m_{k}": mp[k] for k in keys}


def exciter_params(model: str, gens: Sequence) -> dict[str, np.ndarray]:
    """Parameter arrays of the ``exst1`` / ``esst3a`` exciters of ``gens``.

    Raises
    ------
    CaseDataError
        A lead without its lag, rate feedback without its time constant, or an ESST3A
        on a machine that is not GENROU.
    """
    rows = []
    for g in gens:
        v = dict(g.exciter.values)
        where = f"generator[{g.name!r}].exciter"
        if v["tb_s"] == 0.0 and v["tc_s"] > 0.0:
            raise CaseDataError(f"{where}.tb_s: a lead TC = {v['tc_s']} needs a lag TB > 0 "
                                "(the block would be improper)", field=f"{where}.tb_s",
                                value=v["tb_s"])
        if model == "exst1" and v["kf"] != 0.0 and v["tf_s"] <= 0.0:
            raise CaseDataError(f"{where}.tf_s: rate feedback KF = {v['kf']} needs TF > 0",
                                field=f"{where}.tf_s", value=v["tf_s"])
        v["has_pss"] = 0.0
        rows.append(v)
    out = stack_rows(rows)
    out["ratio"] = lead_ratio(out["tc_s"], out["tb_s"])
    if model == "exst1":
        out["kf_tf"] = np.where(out["tf_s"] > 0.0, out["kf"] / np.where(
            out["tf_s"] > 0.0, out["tf_s"], 1.0), 0.0)
        return out
    th = np.radians(out["theta_p_deg"])
    out["kpr"], out["kpi"] = out["kp"] * np.cos(th), out["kp"] * np.sin(th)
    out["k2r"] = out["ki"] + out["kpr"] * out["xl_pu"]
    out["k2i"] = out["kpi"] * out["xl_pu"]
    out.update(_machine_constants(gens))
    return out


def _check(name: str, val, lo, hi, what: str) -> None:
    bad = (val < lo - 1e-9) | (val > hi + 1e-9)
    if np.any(bad):
        raise CaseDataError(f"exciter {name}: steady-state {what} = {val[bad]} outside its "
                            f"limits [{lo[bad]}, {hi[bad]}] at the operating point",
                            field=f"exciter.{what}", value=val[bad])


def initial_state(model: str, p, vt0: np.ndarray, efd0: np.ndarray, vs0: np.ndarray,
                  ports=None) -> tuple[dict[str, np.ndarray], dict, np.ndarray]:
    """Steady state of EXST1 / ESST3A exciters holding ``efd0`` at ``vt0``.

    ``ports`` are the kernel's variables at the machines' equilibrium (ESST3A reads VE and
    XadIfd from them). Returns (own values, parameter updates, vref).

    Raises
    ------
    CaseDataError
        A limit violated at the operating point.
    """
    if model == "exst1":
        _check("exst1", efd0, p["vr_min_pu"], p["vr_max_pu"], "efd")
        yll = efd0 / p["ka"]
        _check("exst1", yll, p["vi_min_pu"], p["vi_max_pu"], "vi")
        vals = {"vm": vt0.copy(), "xll": yll, "efd": efd0.copy(), "xf": efd0.copy()}
        return vals, {}, yll + vt0 - vs0
    ve, _, x, _ = _source(ports, p)
    fex, _ = _fex(p["kc"] * x / ve)
    vb = np.minimum(ve * fex, p["vb_max_pu"])
    vmx = efd0 / vb
    _check("esst3a", vmx, p["vm_min_pu"], p["vm_max_pu"], "vm")
    vr = vmx / p["km"] + np.minimum(p["kg"] * efd0, p["vg_max_pu"])
    _check("esst3a", vr, p["vr_min_pu"], p["vr_max_pu"], "vr")
    va = vr / p["ka"]
    _check("esst3a", va, p["vi_min_pu"], p["vi_max_pu"], "vi")
    vals = {"vm": vt0.copy(), "xll": va, "vr": vr, "vmx": vmx, "efd": efd0.copy()}
    return vals, {}, va + vt0 - vs0


KERNELS: dict[str, Kernel] = {"exst1": EXST1(), "esst3a": ESST3A()}
