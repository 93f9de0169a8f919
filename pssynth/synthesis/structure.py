"""Fixed controller structures for the structure-constrained design (Section 5.4).

A fixed-structure local controller is written as a static gain on an extended
measurement (the "extraction" of eqs. 5.54-5.58): a fixed, known dynamic part::

    x_f' = A_f x_f + B_f y_i,     y~_i = C_f x_f + D_f y_i

produces y~_i from the measurement y_i, and the free parameters enter affinely as
u_i = K~_i y~_i. A boolean mask says which entries of K~_i are designed (the others keep
``fixed_values``); optional elementwise bounds limit them (Remark 5.10, gain limits).

Constructors
------------
- :func:`lead_lag` - K (1 + s T1) / (1 + s T2) with T2 fixed, eqs. (5.53)-(5.58):
  K~ = [K1 K2], K1 = K T1/T2, K2 = K (1 - T1/T2), x_c' = (-x_c + y)/T2, y~ = [y; x_c].
- :func:`lead_lag2` - K (1 + s T1)(1 + s T3) / ((1 + s T2)(1 + s T4)), T2 and T4 fixed.
- :func:`pid` - Kp + Ki/s + Kd s/(1 + s Tf) with the derivative filter Tf fixed.
- :func:`static_gain` - u = K y (no fixed dynamics).

Recovery of the physical parameters: :func:`lead_lag_parameters` (Table 5.4 format),
:func:`lead_lag2_parameters`, :func:`pid_parameters`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from pssynth.errors import SynthesisInputError
from pssynth.synthesis.plant import as_matrix, block_diag
from pssynth.synthesis.results import StateSpaceController

__all__ = ["LocalStructure", "FixedStructure", "lead_lag", "lead_lag2", "pid",
           "static_gain", "lead_lag_parameters", "lead_lag2_parameters",
           "pid_parameters"]


@dataclass(frozen=True, eq=False)
class LocalStructure:
    """The fixed part and the free gains of one local controller.

    Parameters
    ----------
    A_f, B_f, C_f, D_f : array_like
        Fixed dynamics, shapes (n_f, n_f), (n_f, p), (q, n_f), (q, p): p measurements
        in, q extended measurements out. n_f may be 0.
    mask : (m, q) array_like of bool
        True where K~ is designed.
    lower, upper : (m, q) array_like, optional
        Elementwise bounds on the free entries (``-inf``/``inf`` for none).
    fixed_values : (m, q) array_like, optional
        Values of the entries that are not free (default 0).
    kind : str
        Label (``"lead_lag"``, ``"pid"``, ...), used by the parameter recovery.
    params : dict
        The fixed parameters (e.g. ``{"T2_s": 0.29}``).
    """

    A_f: np.ndarray
    B_f: np.ndarray
    C_f: np.ndarray
    D_f: np.ndarray
    mask: np.ndarray
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    fixed_values: np.ndarray | None = None
    kind: str = "custom"
    params: dict = field(default_factory=dict)

    def __post_init__(self):
        D_f = as_matrix("D_f", self.D_f)
        q, p = D_f.shape
        A_f = np.asarray(self.A_f, float)
        nf = A_f.shape[0] if A_f.ndim == 2 else 0
        A_f = as_matrix("A_f", A_f.reshape(nf, nf), (nf, nf))
        B_f = as_matrix("B_f", np.asarray(self.B_f, float).reshape(nf, p), (nf, p))
        C_f = as_matrix("C_f", np.asarray(self.C_f, float).reshape(q, nf), (q, nf))
        mask = np.array(self.mask, dtype=bool)
        if mask.ndim != 2 or mask.shape[1] != q:
            raise SynthesisInputError(
                f"mask: expected shape (m, {q}) matching the {q} extended measurements, "
                f"got {mask.shape}", field="mask", expected=("m", q), got=mask.shape)
        mask.setflags(write=False)
        m = mask.shape[0]
        lo = _bounds("lower", self.lower, (m, q), -np.inf)
        hi = _bounds("upper", self.upper, (m, q), np.inf)
        if np.any(lo[mask] >= hi[mask]):
            raise SynthesisInputError("lower/upper: expected lower < upper on free "
                                      "entries", field="lower", expected="lower < upper",
                                      got="lower >= upper")
        fv = (np.zeros((m, q)) if self.fixed_values is None
              else np.array(as_matrix("fixed_values", self.fixed_values, (m, q))))
        fv[mask] = 0.0
        fv.setflags(write=False)
        for k, v in (("A_f", A_f), ("B_f", B_f), ("C_f", C_f), ("D_f", D_f),
                     ("mask", mask), ("lower", lo), ("upper", hi), ("fixed_values", fv)):
            object.__setattr__(self, k, v)
        object.__setattr__(self, "params", dict(self.params))

    @property
    def n_f(self) -> int:
        """Order of the fixed dynamics."""
        return self.A_f.shape[0]

    @property
    def n_in(self) -> int:
        """Measurements read (p_i)."""
        return self.D_f.shape[1]

    @property
    def n_ext(self) -> int:
        """Extended measurements (q~_i)."""
        return self.D_f.shape[0]

    @property
    def n_out(self) -> int:
        """Controls set (m_i)."""
        return self.mask.shape[0]

    @property
    def n_free(self) -> int:
        """Number of designed gains."""
        return int(self.mask.sum())

    def controller(self, K_tilde, name: str = "") -> StateSpaceController:
        """The local controller (A_f, B_f, K~ C_f, K~ D_f) for a gain ``K_tilde``."""
        K = np.asarray(K_tilde, float)
        return StateSpaceController(A=self.A_f, B=self.B_f, C=K @ self.C_f,
                                    D=K @ self.D_f, name=name)

    def describe(self) -> dict:
        """JSON-friendly description (kind, params, mask)."""
        return {"kind": self.kind, "params": dict(self.params), "n_f": self.n_f,
                "mask": self.mask.astype(int).tolist()}


def _bounds(name, value, shape, default):
    if value is None:
        return np.full(shape, default)
    arr = np.array(np.broadcast_to(np.asarray(value, float), shape))
    if np.any(np.isnan(arr)):
        raise SynthesisInputError(f"{name}: expected numbers or +-inf, got NaN",
                                  field=name, expected="no NaN", got="NaN")
    return arr


@dataclass(frozen=True, eq=False)
class FixedStructure:
    """One :class:`LocalStructure` per subsystem (in partition order)."""

    local: tuple

    def __post_init__(self):
        loc = tuple(self.local)
        if not loc or not all(isinstance(s, LocalStructure) for s in loc):
            raise SynthesisInputError("local: expected a non-empty sequence of "
                                      "LocalStructure", field="local",
                                      expected="LocalStructure", got=loc)
        object.__setattr__(self, "local", loc)

    @classmethod
    def uniform(cls, local: LocalStructure, N: int) -> "FixedStructure":
        """The same local structure for N subsystems."""
        return cls(tuple(local for _ in range(N)))

    @property
    def N(self) -> int:
        return len(self.local)

    def mask(self) -> np.ndarray:
        """Block-diagonal mask of the full K~ (entries outside the blocks are False)."""
        return block_diag([s.mask.astype(float) for s in self.local]).astype(bool)

    def fixed_dynamics(self):
        """(A_F, B_F, C_F, D_F): block-diagonal fixed parts of all subsystems."""
        return tuple(block_diag([getattr(s, k) for s in self.local])
                     for k in ("A_f", "B_f", "C_f", "D_f"))

    def describe(self) -> list:
        return [s.describe() for s in self.local]


# ----------------------------------------------------------------------------- constructors

def _check_T(name, T):
    T = float(T)
    if not np.isfinite(T) or T <= 0:
        raise SynthesisInputError(f"{name}: expected a positive time constant in s, "
                                  f"got {T}", field=name, expected="> 0", got=T)
    return T


def lead_lag(T2_s: float, *, K1_bounds=(-np.inf, np.inf), K2_bounds=(-np.inf, np.inf)
             ) -> LocalStructure:
    """First-order lead-lag K (1 + s T1)/(1 + s T2) with T2 fixed (eqs. 5.53-5.58).

    Rewritten (5.54) as ``[K1 K2] [1; 1/(1 + s T2)]``; the fixed part (5.58) is
    ``x_c' = (-x_c + y)/T2``, ``y~ = [y; x_c]``, and K~ = [K1 K2] is free.

    Parameters
    ----------
    T2_s : float
        Fixed lag time constant (s).
    K1_bounds, K2_bounds : (float, float)
        Optional bounds on K1 and K2.

    Examples
    --------
    >>> s = lead_lag(0.29)
    >>> s.n_f, s.n_ext, s.n_free
    (1, 2, 2)
    """
    T2 = _check_T("T2_s", T2_s)
    return LocalStructure(A_f=[[-1.0 / T2]], B_f=[[1.0 / T2]], C_f=[[0.0], [1.0]],
                          D_f=[[1.0], [0.0]], mask=[[True, True]],
                          lower=[[K1_bounds[0], K2_bounds[0]]],
                          upper=[[K1_bounds[1], K2_bounds[1]]],
                          kind="lead_lag", params={"T2_s": T2})


def lead_lag2(T2_s: float, T4_s: float, *, bounds=(-np.inf, np.inf)) -> LocalStructure:
    """Two-stage lead-lag K (1+sT1)(1+sT3)/((1+sT2)(1+sT4)) with T2, T4 fixed.

    Fixed part: the cascade ``x1 = y/(1+sT2)``, ``x2 = x1/(1+sT4)``,
    ``y~ = [y; x1; x2]``; then ``u = a0 y + a1 x1 + a2 x2`` has numerator
    ``a0 (1+sT2)(1+sT4) + a1 (1+sT4) + a2``, which spans every numerator of degree 2,
    so K~ = [a0 a1 a2] parametrises the structure affinely (also for T2 = T4).
    """
    T2 = _check_T("T2_s", T2_s)
    T4 = _check_T("T4_s", T4_s)
    A = [[-1.0 / T2, 0.0], [1.0 / T4, -1.0 / T4]]
    B = [[1.0 / T2], [0.0]]
    C = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
    D = [[1.0], [0.0], [0.0]]
    return LocalStructure(A_f=A, B_f=B, C_f=C, D_f=D, mask=[[True, True, True]],
                          lower=bounds[0], upper=bounds[1], kind="lead_lag2",
                          params={"T2_s": T2, "T4_s": T4})


def pid(Tf_s: float, *, integral: bool = True, bounds=(-np.inf, np.inf)
        ) -> LocalStructure:
    """PID-type Kp + Ki/s + Kd s/(1 + s Tf) with a fixed derivative filter Tf.

    Fixed part: integrator ``x_i' = y`` (omitted if ``integral=False``) and filter
    ``x_d' = (-x_d + y)/Tf``; ``y~ = [y; x_i; (y - x_d)/Tf]``, K~ = [Kp Ki Kd].
    """
    Tf = _check_T("Tf_s", Tf_s)
    if integral:
        A = [[0.0, 0.0], [0.0, -1.0 / Tf]]
        B = [[1.0], [1.0 / Tf]]
        C = [[0.0, 0.0], [1.0, 0.0], [0.0, -1.0 / Tf]]
        D = [[1.0], [0.0], [1.0 / Tf]]
        mask = [[True, True, True]]
    else:
        A, B = [[-1.0 / Tf]], [[1.0 / Tf]]
        C, D = [[0.0], [-1.0 / Tf]], [[1.0], [1.0 / Tf]]
        mask = [[True, True]]
    return LocalStructure(A_f=A, B_f=B, C_f=C, D_f=D, mask=mask, lower=bounds[0],
                          upper=bounds[1], kind="pid",
                          params={"Tf_s": Tf, "integral": bool(integral)})


def static_gain(m: int = 1, p: int = 1, *, mask=None, bounds=(-np.inf, np.inf)
                ) -> LocalStructure:
    """Static output feedback u = K y (optionally with a sparsity mask)."""
    mask = np.ones((m, p), bool) if mask is None else mask
    return LocalStructure(A_f=np.zeros((0, 0)), B_f=np.zeros((0, p)),
                          C_f=np.zeros((p, 0)), D_f=np.eye(p), mask=mask,
                          lower=bounds[0], upper=bounds[1], kind="static")


# ----------------------------------------------------------------------------- recovery

def lead_lag_parameters(K1: float, K2: float, T2_s: float) -> dict:
    """K = K1 + K2, T1 = T2 K1 / K (Table 5.4 format).

    Examples
    --------
    >>> d = lead_lag_parameters(1.5, 0.5, 0.29)
    >>> round(d["K"], 6), round(d["T1_s"], 6)
    (2.0, 0.2175)
    """
    K = float(K1) + float(K2)
    T1 = float(T2_s) * float(K1) / K if K != 0 else float("nan")
    return {"K": K, "T1_s": T1, "T2_s": float(T2_s), "K1": float(K1), "K2": float(K2)}


def lead_lag2_parameters(a0: float, a1: float, a2: float, T2_s: float, T4_s: float
                         ) -> dict:
    """Gain and zeros of the two-stage lead-lag from K~ = [a0 a1 a2].

    The numerator ``a0 (1+sT2)(1+sT4) + a1 (1+sT4) + a2`` is ``K (1+sT1)(1+sT3)``;
    T1, T3 are returned as complex numbers when the zeros are complex.
    """
    T2, T4 = float(T2_s), float(T4_s)
    c2 = a0 * T2 * T4
    c1 = a0 * (T2 + T4) + a1 * T4
    c0 = a0 + a1 + a2
    K = c0
    out = {"K": float(K), "T2_s": T2, "T4_s": T4, "numerator": [c2, c1, c0]}
    if K == 0:
        out.update(T1_s=float("nan"), T3_s=float("nan"))
        return out
    roots = np.roots([c2, c1, c0]) if c2 != 0 else (np.roots([c1, c0]) if c1 else [])
    Ts = [-1.0 / r if r != 0 else float("inf") for r in roots]
    Ts = [complex(t) if abs(np.imag(t)) > 1e-12 else float(np.real(t)) for t in Ts]
    Ts += [0.0] * (2 - len(Ts))
    out.update(T1_s=Ts[0], T3_s=Ts[1])
    return out


def pid_parameters(K_tilde: Sequence[float], Tf_s: float, integral: bool = True) -> dict:
    """Kp, Ki, Kd from K~ (see :func:`pid`)."""
    k = list(np.ravel(K_tilde))
    if integral:
        return {"Kp": k[0], "Ki": k[1], "Kd": k[2], "Tf_s": float(Tf_s)}
    return {"Kp": k[0], "Ki": 0.0, "Kd": k[1], "Tf_s": float(Tf_s)}
