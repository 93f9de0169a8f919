"""Governor kernels: the thermal governor of Appendix C and a TGOV1-type governor.

Ports: ``omega`` (machine speed, pu), ``pref`` (power reference input). The output is the
mechanical torque Tm on the machine base (Tm = Pm with ω ≈ 1; ``docs/models.md``,
"Governors").
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from pssynth.errors import CaseDataError
from pssynth.powersys.models import governor_pst as _pst
from pssynth.powersys.models.base import JacobianBuilder, Kernel, lead_ratio


class Thermal(Kernel):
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

    def linear(self, p, probe):        # the governor is linear
        return self.constant_partials(p, probe, self.jacobian(probe, p))

    def nonlinear_equations(self, p):
        return ()


class TGOV1(Kernel):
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

    def linear(self, p, probe):        # the governor is linear
        return self.constant_partials(p, probe, self.jacobian(probe, p))

    def nonlinear_equations(self, p):
        return ()


KERNELS: dict[str, Kernel] = {"thermal": Thermal(), "tgov1": TGOV1()}
KERNELS.update(_pst.KERNELS)             # pst_tg (models/governor_pst.py)


def governor_params(model: str, gens: Sequence) -> dict[str, np.ndarray]:
    """Parameter arrays of the governors of ``gens`` (all of one ``model``)."""
    if model in _pst.KERNELS:
        return _pst.governor_params(model, gens)
    rows = [dict(g.governor.values) for g in gens]
    out = {k: np.array([r[k] for r in rows], dtype=float) for k in rows[0]}
    if model == "thermal":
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
