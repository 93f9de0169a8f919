"""The power system stabilizer slot: washout, then any controller in state-space form.

Every generator has a PSS slot (``docs/models.md``, "Power system stabilizer slot")::

    Tw xw' = Δω − xw,        yw = Δω − xw          (washout sTw/(1 + sTw) on Δω = ω − 1)
    xc' = Ac xc + Bc yw,     VS = sat(Cc xc + Dc yw)   within [vs_min, vs_max]

A designed controller plugs into the slot unchanged as a :class:`PssController`, for the
nonlinear simulation and for the linearization alike; the case's ``leadlag`` PSS model is
converted into one by :func:`controller_from_device`. The slot is linear (the limit is
handled by the integrator as a clamp), so the assembly stores it as constant sparse
rows rather than a kernel.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from pssynth.errors import CaseDataError


def _matrix(value: Any, shape: tuple[int | None, int | None], what: str) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.ndim == 0:
        a = a.reshape(1, 1)
    if a.ndim == 1:
        a = a.reshape(1, -1) if shape[0] == 1 else a.reshape(-1, 1)
    if a.size == 0:
        a = a.reshape(shape[0] or 0, shape[1] or 0)
    if a.ndim != 2 or any(s is not None and a.shape[k] != s for k, s in enumerate(shape)):
        raise CaseDataError(f"PssController.{what}: expected shape {shape}, got {a.shape}",
                            field=f"pss.{what}", value=a.shape)
    if not np.all(np.isfinite(a)):
        raise CaseDataError(f"PssController.{what}: entries must be finite",
                            field=f"pss.{what}", value=value)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class PssController:
    """A controller in the PSS slot of one generator.

    Parameters
    ----------
    tw_s : float
        Washout time constant Tw (s), > 0.
    A, B, C, D : array_like
        Controller from the washout output yw (pu speed) to VS (pu, machine base):
        A (n × n), B (n × 1), C (1 × n), D (1 × 1). ``n = 0`` is a static gain.
    vs_min, vs_max : float
        Output limits (pu); the default is unlimited.

    Examples
    --------
    >>> k = PssController.lead_lag(tw_s=1.4, k=5.0, t1_s=0.154, t2_s=0.033)
    >>> k.order
    1
    >>> round(k.dc_gain, 6)   # K·(1 + 0)/(1 + 0) at s = 0
    5.0
    """

    tw_s: float
    A: Any = field(default_factory=lambda: np.zeros((0, 0)))
    B: Any = field(default_factory=lambda: np.zeros((0, 1)))
    C: Any = field(default_factory=lambda: np.zeros((1, 0)))
    D: Any = 0.0
    vs_min: float = -np.inf
    vs_max: float = np.inf

    def __post_init__(self) -> None:
        tw = self.tw_s
        if isinstance(tw, bool) or not isinstance(tw, (int, float)) or not np.isfinite(tw) \
                or tw <= 0:
            raise CaseDataError(f"PssController.tw_s: expected a positive washout time "
                                f"constant (s), got {tw!r}", field="pss.tw_s", value=tw)
        A = _matrix(self.A, (None, None), "A")
        if A.shape[0] != A.shape[1]:
            raise CaseDataError(f"PssController.A: expected a square matrix, got {A.shape}",
                                field="pss.A", value=A.shape)
        n = A.shape[0]
        object.__setattr__(self, "tw_s", float(tw))
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", _matrix(self.B, (n, 1), "B"))
        object.__setattr__(self, "C", _matrix(self.C, (1, n), "C"))
        object.__setattr__(self, "D", _matrix(self.D, (1, 1), "D"))
        lo, hi = float(self.vs_min), float(self.vs_max)
        if not lo < hi:
            raise CaseDataError(f"PssController.vs_min: expected vs_min < vs_max, got "
                                f"{lo} >= {hi}", field="pss.vs_min", value=lo)
        if lo > 0.0 or hi < 0.0:
            raise CaseDataError("PssController.vs_min: the limits must contain 0 (the "
                                f"steady-state output), got [{lo}, {hi}]", field="pss.vs_min",
                                value=(lo, hi))
        object.__setattr__(self, "vs_min", lo)
        object.__setattr__(self, "vs_max", hi)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, PssController):
            return NotImplemented
        return (self.tw_s == other.tw_s and self.vs_min == other.vs_min
                and self.vs_max == other.vs_max
                and all(np.array_equal(getattr(self, k), getattr(other, k)) for k in "ABCD"))

    def __hash__(self) -> int:
        return hash((self.tw_s, self.A.tobytes(), self.B.tobytes(), self.C.tobytes(),
                     self.D.tobytes(), self.vs_min, self.vs_max))

    @property
    def order(self) -> int:
        """Number of controller states (the washout not counted)."""
        return int(self.A.shape[0])

    @property
    def dc_gain(self) -> float:
        """Gain of the controller (without washout) at s = 0."""
        if self.order == 0:
            return float(self.D[0, 0])
        return float((self.D - self.C @ np.linalg.solve(self.A, self.B))[0, 0])

    @classmethod
    def washout_only(cls, tw_s: float) -> "PssController":
        """An open slot: washout present (its output observable), VS = 0."""
        return cls(tw_s=tw_s, D=0.0)

    @classmethod
    def static_gain(cls, tw_s: float, k: float, **limits: float) -> "PssController":
        return cls(tw_s=tw_s, D=k, **limits)

    @classmethod
    def lead_lag(cls, tw_s: float, k: float, t1_s: float = 0.0, t2_s: float = 0.0,
                 t3_s: float = 0.0, t4_s: float = 0.0, **limits: float) -> "PssController":
        """K·(1 + sT1)/(1 + sT2)·(1 + sT3)/(1 + sT4) after the washout.

        A stage with lag 0 is absent (its lead must be 0 too).
        """
        a = np.zeros((0, 0))
        b = np.zeros((0, 1))
        c = np.zeros((1, 0))
        d = np.array([[float(k)]])
        for lead, lag, nm in ((t1_s, t2_s, "t2_s"), (t3_s, t4_s, "t4_s")):
            if lag <= 0.0:
                if lead > 0.0:
                    raise CaseDataError(f"pss.{nm}: a lead {lead} s needs a lag > 0 (an "
                                        "improper transfer function)", field=f"pss.{nm}",
                                        value=lag)
                continue
            # stage (1 + s·lead)/(1 + s·lag): x' = (u − x)/lag, y = (1 − r) x + r u
            r = lead / lag
            n = a.shape[0]
            a2 = np.zeros((n + 1, n + 1))
            a2[:n, :n] = a
            a2[n, :n] = c[0] / lag          # stage input u = c x + d yw
            a2[n, n] = -1.0 / lag
            b2 = np.vstack([b, d / lag])
            c2 = np.hstack([r * c, [[1.0 - r]]])
            d2 = r * d
            a, b, c, d = a2, b2, c2, d2
        return cls(tw_s=tw_s, A=a, B=b, C=c, D=d, **limits)

    def transfer_function(self, s: complex | np.ndarray) -> np.ndarray:
        """Frequency response of washout × controller at the complex points ``s``."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        out = np.empty(s.shape, dtype=complex)
        n = self.order
        for k, sk in enumerate(s):
            ctrl = self.D[0, 0] + (self.C @ np.linalg.solve(sk * np.eye(n) - self.A, self.B)
                                   )[0, 0] if n else self.D[0, 0]
            out[k] = sk * self.tw_s / (1.0 + sk * self.tw_s) * ctrl
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (the inverse is :meth:`from_dict`)."""
        return {"tw_s": self.tw_s, "A": self.A.tolist(), "B": self.B.tolist(),
                "C": self.C.tolist(), "D": self.D.tolist(),
                "vs_min": None if np.isinf(self.vs_min) else self.vs_min,
                "vs_max": None if np.isinf(self.vs_max) else self.vs_max}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "PssController":
        n = len(d.get("A", []))
        return cls(tw_s=d["tw_s"], A=np.array(d.get("A", []), dtype=float).reshape(n, n),
                   B=np.array(d.get("B", []), dtype=float).reshape(n, 1),
                   C=np.array(d.get("C", []), dtype=float).reshape(1, n),
                   D=d.get("D", 0.0),
                   vs_min=-np.inf if d.get("vs_min") is None else d["vs_min"],
                   vs_max=np.inf if d.get("vs_max") is None else d["vs_max"])


def _poly(*coeffs: float) -> np.ndarray:
    """Polynomial 1 + c1 s + c2 s² + ... in descending powers, leading zeros trimmed."""
    c = np.array([1.0, *coeffs], dtype=float)[::-1]
    return np.trim_zeros(c, "f")


def ieeest_controller(v: Mapping[str, float]) -> PssController:
    """The PSS slot controller of an IEEE ST stabilizer on rotor speed.

    Parameters
    ----------
    v : mapping
        The ``ieeest`` parameters (:data:`pssynth.powersys.schema.PSS_MODELS`).

    Returns
    -------
    PssController
        Washout Tw = T6, then KS·T5/T6 · F(s) · (1 + sT1)/(1 + sT2) · (1 + sT3)/(1 + sT4)
        in controllable canonical form, with the filter
        F(s) = (1 + A5 s + A6 s²)/((1 + A1 s + A2 s²)(1 + A3 s + A4 s²)); together
        KS·sT5/(1 + sT6) · F · lead-lags, the IEEEST transfer function.

    Raises
    ------
    CaseDataError
        An improper transfer function (more zeros than poles, e.g. a lead without its
        lag, or A5, A6 without A1..A4 of at least the same degree).
    """
    from scipy.signal import tf2ss

    num = np.polymul(np.polymul(_poly(v["a5"], v["a6"]), _poly(v["t1_s"])), _poly(v["t3_s"]))
    den = np.polymul(np.polymul(_poly(v["a1"], v["a2"]), _poly(v["a3"], v["a4"])),
                     np.polymul(_poly(v["t2_s"]), _poly(v["t4_s"])))
    if len(num) > len(den):
        raise CaseDataError(
            f"pss ieeest: improper transfer function (numerator degree {len(num) - 1} > "
            f"denominator degree {len(den) - 1}): a lead or A5, A6 needs a lag of at least "
            "the same order", field="pss.t2_s", value=(v["t1_s"], v["t2_s"]))
    k = v["ks"] * v["t5_s"] / v["t6_s"]
    if len(den) == 1:
        return PssController.static_gain(v["t6_s"], k * num[0] / den[0],
                                          vs_min=v["vs_min_pu"], vs_max=v["vs_max_pu"])
    A, B, C, D = tf2ss(k * num, den)
    return PssController(tw_s=v["t6_s"], A=A, B=B, C=C, D=D, vs_min=v["vs_min_pu"],
                         vs_max=v["vs_max_pu"])


def controller_from_device(device) -> PssController | None:
    """The :class:`PssController` of a case PSS device (``None`` for model ``"none"``)."""
    if device.model == "none":
        return None
    if device.model == "ieeest":
        return ieeest_controller(device.values)
    if device.model == "st2cut":                 # models/pss_st2cut.py
        from pssynth.powersys.models.pss_st2cut import st2cut_controller

        return st2cut_controller(device.values)
    if device.model == "leadlag":
        v = device.values
        return PssController.lead_lag(tw_s=v["tw_s"], k=v["k_pu"], t1_s=v["t1_s"],
                                      t2_s=v["t2_s"], t3_s=v["t3_s"], t4_s=v["t4_s"],
                                      vs_min=v["vs_min_pu"], vs_max=v["vs_max_pu"])
    raise CaseDataError(f"pss model {device.model!r}: no conversion to the PSS slot",
                        field="pss.model", value=device.model)


def slot_controllers(case, pss: Mapping[str, PssController | None] | None
                     ) -> dict[str, PssController | None]:
    """The controller of every in-service generator: the case's, overridden by ``pss``.

    Parameters
    ----------
    pss : mapping of generator name to PssController or None, optional
        ``None`` as a value empties that slot.

    Raises
    ------
    CaseDataError
        An unknown generator name or a value that is not a PssController.
    """
    out = {g.name: controller_from_device(g.pss) for g in case.generators if g.in_service}
    for name, ctrl in dict(pss or {}).items():
        if name not in out:
            raise CaseDataError(f"pss: unknown or out-of-service generator {name!r}; known: "
                                f"{sorted(out)}", field="pss", value=name)
        if ctrl is not None and not isinstance(ctrl, PssController):
            raise CaseDataError(f"pss[{name!r}]: expected a PssController or None, got "
                                f"{type(ctrl).__name__}", field=f"pss[{name}]", value=ctrl)
        out[name] = ctrl
    return out
