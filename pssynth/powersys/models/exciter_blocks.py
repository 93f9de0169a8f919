"""Blocks shared by the exciter kernels (:mod:`.exciter`, :mod:`.exciter_static`): the
ports, the PSS signal at the summing junction, and the Jacobian rows of the voltage
transducer and of the lead-lag stage feeding the regulator gain. Equations in
``docs/models.md``, "Exciters"."""

from __future__ import annotations

import numpy as np

from pssynth.powersys.models.base import JacobianBuilder

#: Ports of every exciter (stacked rows: v_re, v_im first).
PORTS = ("v_re", "v_im", "vref", "vs_pss", "vs_in")


def vs_signal(v, p):
    """VS at the summing junction: the PSS slot's output (where a PSS is wired) plus
    the external input."""
    return p["has_pss"] * v["vs_pss"] + v["vs_in"]


def transducer_rows(jb: JacobianBuilder, v, one) -> None:
    """Rows of TR vm' = |V| - vm."""
    vt = np.sqrt(v["v_re"] ** 2 + v["v_im"] ** 2)
    jb.add_row("vm", {"v_re": v["v_re"] / vt, "v_im": v["v_im"] / vt})
    jb.add("vm", "vm", -one)


def lead_lag_gain_rows(jb: JacobianBuilder, d_in: dict, p, out: str, one) -> None:
    """Rows of TB xll' = u - xll and T out' = KA (xll + (TC/TB)(u - xll)) - out, the
    input u having the partials ``d_in`` (r = TC/TB is ``p["ratio"]``)."""
    r = p["ratio"]
    jb.add_row("xll", d_in)
    jb.add("xll", "xll", -one)
    jb.add_row(out, d_in, p["ka"] * r)
    jb.add(out, "xll", p["ka"] * (1.0 - r))
    jb.add(out, out, -one)
