"""Governor kernels: the thermal governor of Appendix C, TGOV1-type and IEEEG1 governors.

Ports: ``omega`` (machine speed, pu), ``pref`` (power reference input). The output is the
mechanical torque Tm on the machine base (Tm = Pm with ω ≈ 1; ``docs/models.md``,
"Governors").
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from pssynth.errors import CaseDataError
from pssynth.powersys.models import governor_pst as _pst
from pssynth.powersys.models.base import (JacobianBuilder, Kernel, LinearKernel,
                                          lead_ratio, stack_rows)


class Thermal(LinearKernel):
    """Thermal governor (dissertation Appendix C; ``docs/models.md``, "Governors").

    Notes
    -----
    ::

        Pin = Pref + (1 − ω)/R
        T1 xg' = Pin − xg,   y = xg + (T2/T1)(Pin − xg)     (lead-lag (1+sT2)/(1+sT1))
        TG Pm' = y − Pm,     Pmin ≤ Pm ≤ Pmax (non-windup),  Tm = Pm
    """

    model = "governor.thermal"
    own = ("xg", "pm")
    ports = ("omega", "pref")
    output = "pm"

    def time_constants(self, p):
        return {"xg": p["t1_s"], "pm": p["tg_s"]}

    def limits(self, p):
        return {"pm": (p["p_min_pu"], p["p_max_pu"])}

    def residual(self, v, p):
        pin = v["pref"] + (1.0 - v["omega"]) / p["r_pu"]
        r = p["ratio"]
        y = v["xg"] + r * (pin - v["xg"])
        return [pin - v["xg"], y - v["pm"]]

    def jacobian(self, v, p):
        one = np.ones_like(p["r_pu"])
        dpin = {"pref": one, "omega": -1.0 / p["r_pu"]}
        r = p["ratio"]
        jb = JacobianBuilder()
        jb.add_row("xg", dpin)
        jb.add("xg", "xg", -one)
        jb.add_row("pm", dpin, r)
        jb.add("pm", "xg", 1.0 - r)
        jb.add("pm", "pm", -one)
        return jb.entries


class TGOV1(LinearKernel):
    """TGOV1-type steam governor.

    Notes
    -----
    ::

        Pin = Pref + (1 − ω)/R
        T1 valve' = Pin − valve,    Vmin ≤ valve ≤ Vmax (non-windup)
        T3 xr' = valve − xr,        Tm = xr + (T2/T3)(valve − xr) − Dt (ω − 1)
    """

    model = "governor.tgov1"
    own = ("valve", "xr", "tm")
    ports = ("omega", "pref")
    output = "tm"

    def time_constants(self, p):
        return {"valve": p["t1_s"], "xr": p["t3_s"], "tm": np.zeros_like(p["t1_s"])}

    def limits(self, p):
        return {"valve": (p["v_min_pu"], p["v_max_pu"])}

    def residual(self, v, p):
        pin = v["pref"] + (1.0 - v["omega"]) / p["r_pu"]
        r = p["ratio"]
        tm = v["xr"] + r * (v["valve"] - v["xr"]) - p["dt_pu"] * (v["omega"] - 1.0)
        return [pin - v["valve"], v["valve"] - v["xr"], tm - v["tm"]]

    def jacobian(self, v, p):
        one = np.ones_like(p["r_pu"])
        r = p["ratio"]
        jb = JacobianBuilder()
        jb.add("valve", "pref", one)
        jb.add("valve", "omega", -1.0 / p["r_pu"])
        jb.add("valve", "valve", -one)
        jb.add("xr", "valve", one)
        jb.add("xr", "xr", -one)
        jb.add("tm", "xr", 1.0 - r)
        jb.add("tm", "valve", r)
        jb.add("tm", "omega", -p["dt_pu"])
        jb.add("tm", "tm", -one)
        return jb.entries


class IEEEG1(LinearKernel):
    """IEEEG1 steam governor (PSS/E, ANDES): the high-pressure shaft's power.

    Notes
    -----
    ::

        Δ = K (1 − ω)
        T1 xl' = (1 − T2/T1) Δ − xl,        y = xl + (T2/T1) Δ    (lead-lag, T1 = 0: y = Δ)
        T3 gate' = Pref + y − gate,          Pmin ≤ gate ≤ Pmax (non-windup)
        T4 x4' = gate − x4,  T5 x5' = x4 − x5,  T6 x6' = x5 − x6,  T7 x7' = x6 − x7
        Tm = f1 x4 + f2 x5 + f3 x6 + f4 x7   (f_k = K_{2k−1} / (K1 + … + K8))

    A zero time constant makes that stage algebraic (it passes its input). The servo's
    rate limits UO/UC are not modelled (the importer says so).
    """

    model = "governor.ieeeg1"
    own = ("xl", "gate", "x4", "x5", "x6", "x7", "tm")
    ports = ("omega", "pref")
    output = "tm"

    def time_constants(self, p):
        return {"xl": p["t1_s"], "gate": p["t3_s"], "x4": p["t4_s"], "x5": p["t5_s"],
                "x6": p["t6_s"], "x7": p["t7_s"], "tm": np.zeros_like(p["t1_s"])}

    def limits(self, p):
        return {"gate": (p["p_min_pu"], p["p_max_pu"])}

    def residual(self, v, p):
        r = p["ratio"]
        d = p["k_pu"] * (1.0 - v["omega"])
        return [(1.0 - r) * d - v["xl"],
                v["pref"] + v["xl"] + r * d - v["gate"],
                v["gate"] - v["x4"],
                v["x4"] - v["x5"],
                v["x5"] - v["x6"],
                v["x6"] - v["x7"],
                p["f1"] * v["x4"] + p["f2"] * v["x5"] + p["f3"] * v["x6"]
                + p["f4"] * v["x7"] - v["tm"]]

    def jacobian(self, v, p):
        one = np.ones_like(p["k_pu"])
        r = p["ratio"]
        jb = JacobianBuilder()
        jb.add("xl", "omega", -(1.0 - r) * p["k_pu"])
        jb.add("xl", "xl", -one)
        jb.add("gate", "pref", one)
        jb.add("gate", "xl", one)
        jb.add("gate", "omega", -r * p["k_pu"])
        jb.add("gate", "gate", -one)
        for a, b in (("x4", "gate"), ("x5", "x4"), ("x6", "x5"), ("x7", "x6")):
            jb.add(a, b, one)
            jb.add(a, a, -one)
        for f, x in (("f1", "x4"), ("f2", "x5"), ("f3", "x6"), ("f4", "x7")):
            jb.add("tm", x, p[f])
        jb.add("tm", "tm", -one)
        return jb.entries


KERNELS: dict[str, Kernel] = {"thermal": Thermal(), "tgov1": TGOV1(), "ieeeg1": IEEEG1()}
KERNELS.update(_pst.KERNELS)             # pst_tg (models/governor_pst.py)


def governor_params(model: str, gens: Sequence) -> dict[str, np.ndarray]:
    """Parameter arrays of the governors of ``gens`` (all of one ``model``)."""
    if model in _pst.KERNELS:
        return _pst.governor_params(model, gens)
    out = stack_rows(g.governor.values for g in gens)
    if model in ("thermal", "ieeeg1"):
        out["ratio"] = lead_ratio(out["t2_s"], out["t1_s"])
    else:
        out["ratio"] = lead_ratio(out["t2_s"], out["t3_s"])
    return out


def initial_state(model: str, p, tm0: np.ndarray, names: Sequence[str]
                  ) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Steady state of governors delivering ``tm0`` at ω = 1; returns (values, pref).

    Raises
    ------
    CaseDataError
        When the required output is outside the governor's limits.
    """
    if model in _pst.KERNELS:
        return _pst.initial_state(model, p, tm0, names)
    if model == "thermal":
        lo, hi, what = p["p_min_pu"], p["p_max_pu"], "p_max_pu"
        vals = {"xg": tm0.copy(), "pm": tm0.copy()}
        pref = tm0.copy()
        out = tm0
    elif model == "tgov1":
        valve = tm0  # Dt(ω − 1) = 0 at ω = 1
        lo, hi, what = p["v_min_pu"], p["v_max_pu"], "v_max_pu"
        vals = {"valve": valve.copy(), "xr": valve.copy(), "tm": tm0.copy()}
        pref = valve.copy()
        out = valve
    elif model == "ieeeg1":
        lo, hi, what = p["p_min_pu"], p["p_max_pu"], "p_max_pu"
        gate = tm0 / (p["f1"] + p["f2"] + p["f3"] + p["f4"])
        vals = {"xl": np.zeros_like(tm0), "gate": gate, "x4": gate.copy(),
                "x5": gate.copy(), "x6": gate.copy(), "x7": gate.copy(), "tm": tm0.copy()}
        pref = gate.copy()
        out = gate
    else:
        raise CaseDataError(f"governor model {model!r}: no dynamic model",
                            field="governor.model", value=model)
    bad = (out < lo - 1e-9) | (out > hi + 1e-9)
    if np.any(bad):
        who = [n for n, b in zip(names, bad) if b]
        raise CaseDataError(f"governor of {who}: steady-state output {out[bad]} pu outside "
                            f"its limits [{lo[bad]}, {hi[bad]}] (machine base); change the "
                            "dispatch or the limits", field=f"governor.{what}", value=out[bad])
    return vals, pref
