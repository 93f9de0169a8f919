"""The ST2CUT stabilizer (ANDES / PSS/E ST2CUT) with one input, as a PSS slot controller.

ST2CUT sums two transducer lags K1/(1 + sT1)·u1 + K2/(1 + sT2)·u2, then a washout
T3·s/(1 + sT4), three lead-lags and an output limit (``docs/models.md``, "Power system
stabilizer slot"). With its second input disabled (MODE2 = 0, the case of the ANDES and
PSS/E files seen) it is one transfer function of one signal: the slot's washout Tw = T4,
followed by (T3/T4)·K1/(1 + sT1)·(1 + sT5)/(1 + sT6)·(1 + sT7)/(1 + sT8)·(1 + sT9)/(1 + sT10);
the input signal is that of its input code (:mod:`pssynth.powersys.models.pss_input`).
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from pssynth.errors import CaseDataError


def _poly(c1: float) -> np.ndarray:
    return np.trim_zeros(np.array([float(c1), 1.0]), "f")


def st2cut_controller(v: Mapping[str, float]):
    """The :class:`~pssynth.powersys.models.pss.PssController` of an ``st2cut`` PSS.

    Raises
    ------
    CaseDataError
        A lead without its lag (an improper transfer function).
    """
    from scipy.signal import tf2ss

    from pssynth.powersys.models.pss import PssController

    num = np.array([1.0])
    den = _poly(v["t1_s"])
    for lead, lag, nm in (("t5_s", "t6_s", "T5/T6"), ("t7_s", "t8_s", "T7/T8"),
                          ("t9_s", "t10_s", "T9/T10")):
        if v[lag] <= 0.0 and v[lead] > 0.0:
            raise CaseDataError(f"pss st2cut: lead-lag {nm} = {v[lead]:g}/{v[lag]:g} s has a "
                                "lead without its lag (improper)", field=f"pss.{lag}",
                                value=v[lag])
        if v[lag] > 0.0:
            num = np.polymul(num, _poly(v[lead]))
            den = np.polymul(den, _poly(v[lag]))
    k = v["k1"] * v["t3_s"] / v["t4_s"]
    lim = dict(vs_min=v["vs_min_pu"], vs_max=v["vs_max_pu"])
    if len(den) == 1:
        return PssController.static_gain(v["t4_s"], k * num[0] / den[0], **lim)
    A, B, C, D = tf2ss(k * num, den)
    return PssController(tw_s=v["t4_s"], A=A, B=B, C=C, D=D, **lim)
