"""Exciter kernels: IEEE DC1A and a static ST1A-type (PST "type 0") exciter.

Ports of both: ``v_re``, ``v_im`` (terminal bus voltage), ``vref`` (input),
``vs_pss`` (the PSS output, weighted by the parameter ``has_pss``), ``vs_in`` (an
additive stabilizing-signal input, the PSS slot of the linear model). Per unit on the
machine base.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from pssynth.errors import CaseDataError
from pssynth.powersys.models import exciter_static as _static
from pssynth.powersys.models.base import JacobianBuilder, Kernel, lead_ratio, stack_rows
from pssynth.powersys.models.exciter_blocks import (PORTS as _PORTS, lead_lag_gain_rows,
                                                    transducer_rows, vs_signal as _vs)


def _vt_only(v):
    vr, vi = v["v_re"], v["v_im"]
    return np.sqrt(vr * vr + vi * vi)


class DC1A(Kernel):
    """IEEE DC1A (IEEE 421.5) with exponential saturation and a non-windup VR limit.

    Notes
    -----
    See ``docs/models.md``, "Exciters"::

        TR vm' = Vt − vm
        verr = Vref − vm + VS − VF,   VF = (KF/TF)(Efd − xf)   (= sKF/(1+sTF) Efd)
        TB xll' = verr − xll,         yll = xll + (TC/TB)(verr − xll)
        TA VR' = KA yll − VR,         VRmin ≤ VR ≤ VRmax (non-windup)
        TE Efd' = VR − (KE + SE(Efd)) Efd,   SE = AEX exp(BEX Efd)
        TF xf' = Efd − xf
    """

    model = "exciter.dc1a"
    own = ("vm", "xll", "vr", "efd", "xf")
    ports = _PORTS

    def time_constants(self, p):
        return {"vm": p["tr_s"], "xll": p["tb_s"], "vr": p["ta_s"], "efd": p["te_s"],
                "xf": p["tf_s"]}

    def limits(self, p):
        return {"vr": (p["vr_min_pu"], p["vr_max_pu"])}

    @staticmethod
    def _verr(v, p):
        kf = p["kf"] / p["tf_s"]
        return v["vref"] - v["vm"] + _vs(v, p) - kf * (v["efd"] - v["xf"])

    def residual(self, v, p):
        vt = _vt_only(v)
        verr = self._verr(v, p)
        r = p["ratio"]
        yll = v["xll"] + r * (verr - v["xll"])
        se = p["aex"] * np.exp(p["bex"] * v["efd"])
        return [vt - v["vm"], verr - v["xll"], p["ka"] * yll - v["vr"],
                v["vr"] - (p["ke"] + se) * v["efd"], v["efd"] - v["xf"]]

    def jacobian(self, v, p):
        one = np.ones_like(p["ka"])
        kf = p["kf"] / p["tf_s"]
        dverr = {"vref": one, "vm": -one, "vs_pss": p["has_pss"], "vs_in": one,
                 "efd": -kf, "xf": kf}
        se = p["aex"] * np.exp(p["bex"] * v["efd"])
        jb = JacobianBuilder()
        transducer_rows(jb, v, one)
        lead_lag_gain_rows(jb, dverr, p, "vr", one)
        jb.add("efd", "vr", one)
        jb.add("efd", "efd", -(p["ke"] + se) - p["bex"] * se * v["efd"])
        jb.add("xf", "efd", one)
        jb.add("xf", "xf", -one)
        return jb.entries

    def verr(self, v, p):
        """Voltage error at the regulator input (output ``verr`` of the linear model)."""
        return self._verr(v, p)

    def linear(self, p, probe):
        keys = [k for k in self.jacobian(probe, p) if k[0] != "vm" or k[1] == "vm"]
        out = self.constant_partials(p, probe, [k for k in keys if k != ("efd", "efd")])
        out[("efd", "efd")] = -p["ke"]        # without the saturation term
        return out

    def nonlinear_equations(self, p):
        return ("vm", "efd")

    def prepare(self, p):
        return dict(p, sat_any=bool(np.any(p["aex"] != 0.0)), zeros=np.zeros(p["aex"].size))

    def residual_nonlinear(self, v, q):
        vt = _vt_only(v)
        efd = v["efd"]
        if q["sat_any"]:
            return [vt, -(q["aex"] * np.exp(q["bex"] * efd)) * efd]
        return [vt, np.zeros_like(efd)]

    def residual_nonlinear_stacked(self, W, q):
        vt = np.hypot(W[5], W[6])                 # v_re, v_im (after the 5 own)
        if q["sat_any"]:
            efd = W[3]
            return [vt, -(q["aex"] * np.exp(q["bex"] * efd)) * efd]
        return [vt, q["zeros"]]

    def jacobian_nonlinear(self, v, q):
        vt = _vt_only(v)
        se = q["aex"] * np.exp(q["bex"] * v["efd"])
        return {("vm", "v_re"): v["v_re"] / vt, ("vm", "v_im"): v["v_im"] / vt,
                ("efd", "efd"): -(se + q["bex"] * se * v["efd"])}


class ST1A(Kernel):
    """Static exciter, ST1A type (PST exciter "type 0").

    Notes
    -----
    See ``docs/models.md``, "Exciters"::

        TR vm' = Vt − vm
        verr = Vref − vm + VS
        TB xll' = verr − xll,  yll = xll + (TC/TB)(verr − xll)   (transient gain reduction)
        TA Efd' = KA yll − Efd,   Efdmin ≤ Efd ≤ Efdmax (non-windup; TA = 0: a clamp)
    """

    model = "exciter.st1a"
    own = ("vm", "xll", "efd")
    ports = _PORTS

    def time_constants(self, p):
        return {"vm": p["tr_s"], "xll": p["tb_s"], "efd": p["ta_s"]}

    def limits(self, p):
        return {"efd": (p["efd_min_pu"], p["efd_max_pu"])}

    @staticmethod
    def _verr(v, p):
        return v["vref"] - v["vm"] + _vs(v, p)

    def residual(self, v, p):
        vt = _vt_only(v)
        verr = self._verr(v, p)
        r = p["ratio"]
        yll = v["xll"] + r * (verr - v["xll"])
        return [vt - v["vm"], verr - v["xll"], p["ka"] * yll - v["efd"]]

    def jacobian(self, v, p):
        one = np.ones_like(p["ka"])
        dverr = {"vref": one, "vm": -one, "vs_pss": p["has_pss"], "vs_in": one}
        jb = JacobianBuilder()
        transducer_rows(jb, v, one)
        lead_lag_gain_rows(jb, dverr, p, "efd", one)
        return jb.entries

    def verr(self, v, p):
        return self._verr(v, p)

    def linear(self, p, probe):
        return self.constant_partials(
            p, probe, [k for k in self.jacobian(probe, p) if k[0] != "vm" or k[1] == "vm"])

    def nonlinear_equations(self, p):
        return ("vm",)

    def residual_nonlinear(self, v, q):
        return [_vt_only(v)]

    def residual_nonlinear_stacked(self, W, q):
        return [np.hypot(W[3], W[4])]             # v_re, v_im (after the 3 own)

    def jacobian_nonlinear(self, v, q):
        vt = _vt_only(v)
        return {("vm", "v_re"): v["v_re"] / vt, ("vm", "v_im"): v["v_im"] / vt}


KERNELS: dict[str, Kernel] = {"dc1a": DC1A(), "st1a": ST1A()}
KERNELS.update(_static.KERNELS)          # exst1, esst3a (models/exciter_static.py)
# the fixed rows of the stacked residuals
assert DC1A().variables.index("v_re") == 5 and DC1A().variables.index("efd") == 3
assert ST1A().variables.index("v_re") == 3


def exciter_params(model: str, gens: Sequence) -> dict[str, np.ndarray]:
    """Parameter arrays of the exciters of ``gens`` (all of one ``model``).

    ``has_pss`` is set by the assembly; ``ke`` of a DC1A with ``ke_computed`` is set at
    initialisation.

    Raises
    ------
    CaseDataError
        A lead without a lag (TC > 0 with TB = 0 is improper).
    """
    if model in _static.KERNELS:
        return _static.exciter_params(model, gens)
    rows = []
    for g in gens:
        v = dict(g.exciter.values)
        where = f"generator[{g.name!r}].exciter"
        if v["tb_s"] == 0.0 and v["tc_s"] > 0.0:
            raise CaseDataError(f"{where}.tb_s: a lead TC = {v['tc_s']} needs a lag TB > 0 "
                                "(the block would be improper)", field=f"{where}.tb_s",
                                value=v["tb_s"])
        if model == "st1a" and v["efd_max_pu"] <= v["efd_min_pu"]:
            raise CaseDataError(f"{where}.efd_max_pu: must exceed efd_min_pu",
                                field=f"{where}.efd_max_pu", value=v["efd_max_pu"])
        v["has_pss"] = 0.0
        rows.append(v)
    out = stack_rows(rows)
    out["ratio"] = lead_ratio(out["tc_s"], out["tb_s"])
    return out


def initial_state(model: str, p, vt0: np.ndarray, efd0: np.ndarray, vs0: np.ndarray,
                  ports=None) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray],
                                       np.ndarray]:
    """Steady state of exciters holding ``efd0`` at terminal voltage ``vt0``.

    Returns
    -------
    values : dict
        Own variables.
    param_updates : dict
        ``ke`` of DC1A exciters with ``ke_computed`` (KE = −SE(Efd0), so VR = 0).
    vref : ndarray
        The voltage reference that holds the equilibrium.

    Raises
    ------
    CaseDataError
        When the steady state violates a limit (VR or Efd outside its range).

    ``ports`` (the kernel's variables at the machines' equilibrium) is read by the
    exciters of :mod:`pssynth.powersys.models.exciter_static` that need it (ESST3A).
    """
    if model in _static.KERNELS:
        return _static.initial_state(model, p, vt0, efd0, vs0, ports)
    updates: dict[str, np.ndarray] = {}
    if model == "dc1a":
        se = p["aex"] * np.exp(p["bex"] * efd0)
        ke = np.where(p["ke_computed"] > 0.0, -se, p["ke"])
        updates["ke"] = ke
        vr = (ke + se) * efd0
        lo, hi = p["vr_min_pu"], p["vr_max_pu"]
        bad = (vr < lo - 1e-9) | (vr > hi + 1e-9)
        if np.any(bad):
            raise CaseDataError(f"exciter dc1a: steady-state VR = {vr[bad]} outside its "
                                f"limits [{lo[bad]}, {hi[bad]}]; check KE or the operating point",
                                field="exciter.vr_max_pu", value=vr[bad])
        yll = vr / p["ka"]
        vals = {"vm": vt0.copy(), "xll": yll, "vr": vr, "efd": efd0.copy(), "xf": efd0.copy()}
        vref = yll + vt0 - vs0
        return vals, updates, vref
    if model == "st1a":
        lo, hi = p["efd_min_pu"], p["efd_max_pu"]
        bad = (efd0 < lo - 1e-9) | (efd0 > hi + 1e-9)
        if np.any(bad):
            raise CaseDataError(f"exciter st1a: steady-state Efd = {efd0[bad]} outside its "
                                f"limits [{lo[bad]}, {hi[bad]}]", field="exciter.efd_max_pu",
                                value=efd0[bad])
        yll = efd0 / p["ka"]
        vals = {"vm": vt0.copy(), "xll": yll, "efd": efd0.copy()}
        return vals, updates, yll + vt0 - vs0
    raise CaseDataError(f"exciter model {model!r}: no dynamic model", field="exciter.model",
                        value=model)
