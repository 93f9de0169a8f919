"""Input signals of a PSS slot other than rotor speed (IEEEST input codes 2–6).

The PSS slot of a generator (``docs/models.md``, "Power system stabilizer slot" and
"Slot input signals (IEEEST input codes)") reads a speed-like input u
whose equilibrium value is 1: rotor speed ω by default. An IEEEST stabilizer of the case
with another input code reads instead the algebraic variable ``G.pss.sig`` of one of the
kernels below, defined as

    sig = 1 + (s − s0)

with s the signal and s0 its value at the operating point (a parameter set at
initialisation), so that the slot's washout, controller and limits are unchanged. The
signals follow ANDES 2.0's IEEEST (``andes/models/pss/ieeest.py``):

====  ===========================  ==================================================
code  signal s                      kernel
====  ===========================  ==================================================
1     rotor speed ω                 (none: the slot reads ω)
2     bus frequency (BusFreq)       ``freq``: Tf L' = θ − θ0 − L, Tw W' = L − W,
                                    s = (L − W)/(Tw·ωb)
3     electrical torque Te          ``te``: Te = vd id + vq iq + ra (id² + iq²)
      (machine base)
4     accelerating power            ``tm``: s = k·(Tm − c·Te): ANDES Tm − Tm0 on the
                                    system base (c = 0), PSS/E Tm − Te (c = 1)
5     bus voltage magnitude         ``vt``: s = |V|
6     dV/dt                         ``dvdt``: Td xv' = |V| − xv, s = (|V| − xv)/Td
====  ===========================  ==================================================

Ports (by name): ``v_re``, ``v_im`` (the generator's bus), ``delta``, ``id``, ``iq``
(its machine), ``tm`` (the machine's torque input). θ − θ0 is the angle of
V·e^{−jθ0}, continuous while the bus angle stays within ±π of its initial value.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from pssynth.errors import CaseDataError
from pssynth.powersys.models.base import JacobianBuilder, Kernel

#: IEEEST input code → kernel name (code 1, speed, has none).
CODE_KERNEL = {2: "freq", 3: "te", 4: "tm", 5: "vt", 6: "dvdt"}
#: what each input code measures (for reports and errors)
CODE_NAMES = {1: "rotor speed", 2: "bus frequency", 3: "electrical power (torque)",
              4: "accelerating power (ANDES: Tm − Tm0)", 5: "bus voltage",
              6: "derivative of the bus voltage"}


def _one(p):
    return np.ones_like(p["s0"])


class _Signal(Kernel):
    """sig = 1 + s(v) − s0 for an algebraic signal s (subclasses give s and ds)."""

    own = ("sig",)

    def time_constants(self, p):
        return {"sig": np.zeros_like(p["s0"])}

    def signal(self, v, p):  # pragma: no cover - abstract
        raise NotImplementedError

    def residual(self, v, p):
        s, _ = self.signal(v, p)
        return [1.0 + s - p["s0"] - v["sig"]]

    def jacobian(self, v, p):
        _, ds = self.signal(v, p)
        jb = JacobianBuilder()
        jb.add_row("sig", ds)
        jb.add("sig", "sig", -_one(p))
        return jb.entries


def _te(v, p):
    """Te = vd id + vq iq + ra (id² + iq²) (machine base) and its partials."""
    s, c = np.sin(v["delta"]), np.cos(v["delta"])
    vd = v["v_re"] * s - v["v_im"] * c
    vq = v["v_re"] * c + v["v_im"] * s
    i_d, i_q = v["id"], v["iq"]
    ra = p["ra"]
    te = vd * i_d + vq * i_q + ra * (i_d * i_d + i_q * i_q)
    ds = {"id": vd + 2.0 * ra * i_d, "iq": vq + 2.0 * ra * i_q,
          "v_re": s * i_d + c * i_q, "v_im": -c * i_d + s * i_q,
          "delta": vq * i_d - vd * i_q}
    return te, ds


class TeSignal(_Signal):
    """Input code 3: electrical torque Te = vd id + vq iq + ra (id² + iq²), machine base
    (the air-gap torque of the swing equation of every machine model)."""

    model = "pss_input.te"
    ports = ("v_re", "v_im", "delta", "id", "iq")

    def signal(self, v, p):
        return _te(v, p)


class TmSignal(_Signal):
    """Input code 4: k·(Tm − c·Te) with Tm the mechanical torque input (machine base).

    ANDES defines code 4 as Tm − Tm0 on the system base (c = 0, k = S_machine/S_system,
    ``input_scale``); PSS/E as the accelerating power Tm − Te (c = 1, ``pacc_te``, k = 1).
    """

    model = "pss_input.tm"
    ports = ("v_re", "v_im", "delta", "id", "iq", "tm")

    def signal(self, v, p):
        te, dte = _te(v, p)
        k, c = p["scale"], p["pacc_te"]
        ds = {nm: -k * c * d for nm, d in dte.items()}
        ds["tm"] = k * _one(p)
        return k * (v["tm"] - c * te), ds


class VtSignal(_Signal):
    """Input code 5: the bus voltage magnitude."""

    model = "pss_input.vt"
    ports = ("v_re", "v_im")

    def signal(self, v, p):
        vt = np.hypot(v["v_re"], v["v_im"])
        return vt, {"v_re": v["v_re"] / vt, "v_im": v["v_im"] / vt}


class DvdtSignal(Kernel):
    """Input code 6: dV/dt through a derivative filter s/(1 + s·Td).

    ::

        Td xv' = |V| − xv,    sig = 1 + (|V| − xv)/Td
    """

    model = "pss_input.dvdt"
    own = ("xv", "sig")
    ports = ("v_re", "v_im")

    def time_constants(self, p):
        return {"xv": p["td_s"], "sig": np.zeros_like(p["td_s"])}

    def residual(self, v, p):
        vt = np.hypot(v["v_re"], v["v_im"])
        return [vt - v["xv"], 1.0 + (vt - v["xv"]) / p["td_s"] - v["sig"]]

    def jacobian(self, v, p):
        vt = np.hypot(v["v_re"], v["v_im"])
        one = np.ones_like(p["td_s"])
        dv = {"v_re": v["v_re"] / vt, "v_im": v["v_im"] / vt}
        jb = JacobianBuilder()
        jb.add_row("xv", dv)
        jb.add("xv", "xv", -one)
        jb.add_row("sig", dv, 1.0 / p["td_s"])
        jb.add("sig", "xv", -1.0 / p["td_s"])
        jb.add("sig", "sig", -one)
        return jb.entries


class FreqSignal(Kernel):
    """Input code 2: bus frequency deviation as ANDES's BusFreq measures it.

    ::

        Tf fl' = ∠(V e^{−jθ0}) − fl,   Tw fw' = fl − fw,
        sig = 1 + (fl − fw)/(Tw·ωb)          (ωb = 2π·f_nominal)
    """

    model = "pss_input.freq"
    own = ("fl", "fw", "sig")
    ports = ("v_re", "v_im")

    def time_constants(self, p):
        return {"fl": p["tf_s"], "fw": p["tw_s"], "sig": np.zeros_like(p["tw_s"])}

    @staticmethod
    def _angle(v, p):
        c0, s0 = np.cos(p["s0"]), np.sin(p["s0"])
        vr, vi = v["v_re"], v["v_im"]
        a, b = vr * c0 + vi * s0, vi * c0 - vr * s0        # V·e^{−jθ0}
        m2 = vr * vr + vi * vi
        # d∠(a + jb) = (a db − b da)/|V|²
        return np.arctan2(b, a), {"v_re": (a * -s0 - b * c0) / m2,
                                   "v_im": (a * c0 - b * s0) / m2}

    def residual(self, v, p):
        th, _ = self._angle(v, p)
        k = 1.0 / (p["tw_s"] * p["wb"])
        return [th - v["fl"], v["fl"] - v["fw"], 1.0 + k * (v["fl"] - v["fw"]) - v["sig"]]

    def jacobian(self, v, p):
        _, dth = self._angle(v, p)
        one = np.ones_like(p["tw_s"])
        k = 1.0 / (p["tw_s"] * p["wb"])
        jb = JacobianBuilder()
        jb.add_row("fl", dth)
        jb.add("fl", "fl", -one)
        jb.add("fw", "fl", one)
        jb.add("fw", "fw", -one)
        jb.add("sig", "fl", k)
        jb.add("sig", "fw", -k)
        jb.add("sig", "sig", -one)
        return jb.entries


KERNELS: dict[str, Kernel] = {"te": TeSignal(), "tm": TmSignal(), "vt": VtSignal(),
                              "dvdt": DvdtSignal(), "freq": FreqSignal()}


def input_model(g) -> str | None:
    """The signal kernel name of generator ``g``'s case PSS, or None (speed input)."""
    if g.pss.model not in ("ieeest", "st2cut"):
        return None
    code = int(round(g.pss.values.get("input_code", 1.0)))
    if code == 1:
        return None
    if code not in CODE_KERNEL:
        raise CaseDataError(f"generator[{g.name!r}].pss.input_code: expected 1..6 (IEEEST "
                            f"input codes), got {code}", field=f"generator[{g.name!r}]."
                            "pss.input_code", value=code)
    return CODE_KERNEL[code]


def signal_groups(gens: Sequence, controllers, overridden) -> dict[str, list]:
    """Generators whose PSS slot reads a signal other than speed, by signal kernel: those
    with a case IEEEST of input code 2..6 whose slot is not overridden (a controller
    given to the simulation or a design always reads speed)."""
    out: dict[str, list] = {}
    for g in gens:
        if controllers.get(g.name) is None or g.name in overridden:
            continue
        m = input_model(g)
        if m is not None:
            out.setdefault(m, []).append(g)
    return out


def signal_params(model: str, gens: Sequence, f_hz: float) -> dict[str, np.ndarray]:
    """Parameter arrays of the input signals of ``gens`` (``s0`` set at initialisation).

    Raises
    ------
    CaseDataError
        A non-positive derivative or washout time constant.
    """
    vals = [g.pss.values for g in gens]
    out = {"s0": np.zeros(len(gens)),
           "ra": np.array([g.machine.values.get("ra_pu", 0.0) for g in gens], dtype=float),
           "wb": np.full(len(gens), 2.0 * np.pi * f_hz),
           "scale": np.array([v.get("input_scale", 1.0) for v in vals], dtype=float),
           "pacc_te": np.array([v.get("pacc_te", 0.0) for v in vals], dtype=float)}
    for key, need in (("td_s", model == "dvdt"), ("freq_tw_s", model == "freq")):
        arr = np.array([v.get(key, 0.0) for v in vals], dtype=float)
        if need and np.any(arr <= 0.0):
            who = gens[int(np.flatnonzero(arr <= 0.0)[0])].name
            raise CaseDataError(f"generator[{who!r}].pss.{key}: expected a positive time "
                                f"constant for input signal {model!r}, got {arr.min():g}",
                                field=f"generator[{who!r}].pss.{key}", value=float(arr.min()))
        out[key] = arr
    out["tw_s"] = out.pop("freq_tw_s")
    out["tf_s"] = np.array([v.get("freq_tf_s", 0.0) for v in vals], dtype=float)
    return out


def initial_state(model: str, p, v) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Own values and the ``s0`` update of input signals at the equilibrium ``v``."""
    one = np.ones_like(p["s0"])
    if model == "dvdt":
        vt = np.hypot(v["v_re"], v["v_im"])
        return {"xv": vt, "sig": one}, {}
    if model == "freq":
        th0 = np.arctan2(v["v_im"], v["v_re"])
        z = np.zeros_like(th0)
        return {"fl": z, "fw": z, "sig": one}, {"s0": th0}
    s, _ = KERNELS[model].signal(v, p)
    return {"sig": one}, {"s0": np.asarray(s, dtype=float)}
