"""PST's turbine-governor ``tg`` (type 1): servo, governor lead-lag and reheat stage.

Ports ``omega`` (machine speed, pu) and ``pref`` (power reference input); output the
mechanical torque Tm on the machine base (``docs/models.md``, "Governors").
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from pssynth.errors import CaseDataError
from pssynth.powersys.models.base import (JacobianBuilder, Kernel, LinearKernel,
                                          lead_ratio, stack_rows)


class PstTg(LinearKernel):
    """PST ``tg``: 1/R · 1/(1 + sTs) · (1 + sT3)/(1 + sTc) · (1 + sT4)/(1 + sT5).

    Notes
    -----
    See ``docs/models.md``, "Governors"::

        demand = Pref + (1 − ω)/R,       0 ≤ demand ≤ Tmax (a clamp)
        Ts tg1' = demand − tg1
        Tc tg2' = (1 − T3/Tc) tg1 − tg2
        T5 tg3' = (1 − T4/T5)(tg2 + (T3/Tc) tg1) − tg3
        Tm      = tg3 + (T4/T5)(tg2 + (T3/Tc) tg1)

    A zero Ts, Tc or T5 makes that stage algebraic (its lead-lag then passes its input).
    """

    model = "governor.pst_tg"
    own = ("demand", "tg1", "tg2", "tg3", "tm")
    ports = ("omega", "pref")
    output = "tm"

    def time_constants(self, p):
        z = np.zeros_like(p["r_pu"])
        return {"demand": z, "tg1": p["ts_s"], "tg2": p["tc_s"], "tg3": p["t5_s"], "tm": z}

    def limits(self, p):
        return {"demand": (np.zeros_like(p["t_max_pu"]), p["t_max_pu"])}

    def residual(self, v, p):
        r3, r4 = p["r3"], p["r4"]
        u = v["tg2"] + r3 * v["tg1"]
        return [v["pref"] + (1.0 - v["omega"]) / p["r_pu"] - v["demand"],
                v["demand"] - v["tg1"],
                (1.0 - r3) * v["tg1"] - v["tg2"],
                (1.0 - r4) * u - v["tg3"],
                v["tg3"] + r4 * u - v["tm"]]

    def jacobian(self, v, p):
        one = np.ones_like(p["r_pu"])
        r3, r4 = p["r3"], p["r4"]
        jb = JacobianBuilder()
        jb.add("demand", "pref", one)
        jb.add("demand", "omega", -1.0 / p["r_pu"])
        jb.add("demand", "demand", -one)
        jb.add("tg1", "demand", one)
        jb.add("tg1", "tg1", -one)
        jb.add("tg2", "tg1", 1.0 - r3)
        jb.add("tg2", "tg2", -one)
        jb.add("tg3", "tg2", 1.0 - r4)
        jb.add("tg3", "tg1", (1.0 - r4) * r3)
        jb.add("tg3", "tg3", -one)
        jb.add("tm", "tg3", one)
        jb.add("tm", "tg2", r4)
        jb.add("tm", "tg1", r4 * r3)
        jb.add("tm", "tm", -one)
        return jb.entries


KERNELS: dict[str, Kernel] = {"pst_tg": PstTg()}


def governor_params(model: str, gens: Sequence) -> dict[str, np.ndarray]:
    """Parameter arrays of the PST ``tg`` governors of ``gens``."""
    out = stack_rows(g.governor.values for g in gens)
    out["r3"] = lead_ratio(out["t3_s"], out["tc_s"])
    out["r4"] = lead_ratio(out["t4_s"], out["t5_s"])
    return out


def initial_state(model: str, p, tm0: np.ndarray, names: Sequence[str]
                  ) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Steady state delivering ``tm0`` at ω = 1; returns (values, pref).

    Raises
    ------
    CaseDataError
        ``tm0`` outside [0, Tmax] (PST's tg refuses to initialise there too).
    """
    bad = (tm0 < -1e-9) | (tm0 > p["t_max_pu"] + 1e-9)
    if np.any(bad):
        who = [n for n, b in zip(names, bad) if b]
        raise CaseDataError(f"governor of {who}: steady-state output {tm0[bad]} pu outside "
                            f"[0, Tmax = {p['t_max_pu'][bad]}] (machine base); change the "
                            "dispatch or Tmax", field="governor.t_max_pu", value=tm0[bad])
    vals = {"demand": tm0.copy(), "tg1": tm0.copy(), "tg2": (1.0 - p["r3"]) * tm0,
            "tg3": (1.0 - p["r4"]) * tm0, "tm": tm0.copy()}
    return vals, tm0.copy()
