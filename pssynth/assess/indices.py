"""Transient performance indices (eq. 5.22), ratios (5.23) and normalised indices (5.52).

Pure functions of sampled signals: time ``t_s`` (s) and, per generator, arrays of Pg,
Vt and Efd (pu). The reference value of every signal is its pre-disturbance
equilibrium (the value at ``t_ref_s``, default the first sample), so that indices of
different operating points compare deviations, not levels.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Mapping

import numpy as np

from pssynth.errors import PssynthError

Kind = Literal["abs", "squared"]
QUANTITIES = ("Pg", "Vt", "Efd")


class IndexInputError(PssynthError, ValueError):
    """Signals that cannot be integrated (bad shapes, non-finite values, empty window)."""


def _window(t_s: np.ndarray, t0_s: float, tf_s: float | None) -> np.ndarray:
    tf = t_s[-1] if tf_s is None else tf_s
    if not (t_s[0] <= t0_s < tf <= t_s[-1] + 1e-12):
        raise IndexInputError(f"index window [{t0_s}, {tf}] s must lie inside the signal "
                              f"time span [{t_s[0]}, {t_s[-1]}] s and be non-empty")
    return (t_s >= t0_s - 1e-12) & (t_s <= tf + 1e-12)


def deviation_integral(t_s, x, *, t0_s: float, tf_s: float | None = None,
                       x_ref: float | None = None, kind: Kind = "abs") -> float:
    """∫_{t0}^{tf} |x(t) − x_ref| dt (or the squared deviation), trapezoidal rule.

    Parameters
    ----------
    t_s : array_like
        Sample times (s), increasing.
    x : array_like
        Samples of the signal (pu).
    t0_s, tf_s : float
        Integration window; ``tf_s`` defaults to the last sample.
    x_ref : float, optional
        Reference value; default the first sample (the pre-disturbance equilibrium).
    kind : {"abs", "squared"}
        Absolute deviation (eq. 5.22 as assumed in the spec) or squared (Appendix B).

    Returns
    -------
    float
        The integral in pu·s (or pu²·s).

    Examples
    --------
    >>> t = np.linspace(0.0, 40.0, 40001)
    >>> round(deviation_integral(t, np.exp(-0.5 * t), t0_s=0.0, x_ref=0.0), 4)
    2.0
    """
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(x, dtype=float)
    if t.ndim != 1 or v.shape != t.shape or t.size < 2:
        raise IndexInputError(f"expected 1-D time and signal of equal length >= 2, got "
                              f"shapes {t.shape} and {v.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
        raise IndexInputError("signal or time contains NaN/inf; the trajectory is not valid")
    if np.any(np.diff(t) <= 0):
        raise IndexInputError("time samples must be strictly increasing")
    ref = v[0] if x_ref is None else float(x_ref)
    mask = _window(t, t0_s, tf_s)
    d = v[mask] - ref
    y = np.abs(d) if kind == "abs" else d * d
    return float(np.trapezoid(y, t[mask]))


@dataclass(frozen=True)
class TransientIndices:
    """I_Pg, I_Vt, I_Efd of eq. (5.22), summed over generators (pu·s)."""

    Pg: float
    Vt: float
    Efd: float
    kind: str = "abs"

    def as_dict(self) -> dict[str, float]:
        return {"I_Pg": self.Pg, "I_Vt": self.Vt, "I_Efd": self.Efd}

    def ratio(self, baseline: "TransientIndices") -> dict[str, float]:
        """IR = I / I_baseline per index (eq. 5.23); below 1 beats the baseline."""
        return {f"IR_{q}": _safe_ratio(getattr(self, q), getattr(baseline, q))
                for q in QUANTITIES}

    def normalised(self, base_point: "TransientIndices") -> dict[str, float]:
        """IN = I(point) / I(base point) per index (eq. 5.52); near or below 1 is robust."""
        return {f"IN_{q}": _safe_ratio(getattr(self, q), getattr(base_point, q))
                for q in QUANTITIES}


def _safe_ratio(a: float, b: float) -> float:
    if b == 0.0:
        return float("inf") if a > 0 else float("nan")
    return a / b


def transient_indices(t_s, signals: Mapping[str, Mapping[str, np.ndarray]], *,
                      t0_s: float, tf_s: float | None = None,
                      references: Mapping[str, Mapping[str, float]] | None = None,
                      kind: Kind = "abs") -> TransientIndices:
    """The indices of eq. (5.22) over all generators.

    Parameters
    ----------
    t_s : array_like
        Sample times (s).
    signals : mapping
        ``{generator: {"Pg": array, "Vt": array, "Efd": array}}``.
    t0_s, tf_s : float
        The disturbance time and the end of the window (default: last sample).
    references : mapping, optional
        ``{generator: {"Pg": value, ...}}``; default the first samples (equilibrium).
    kind : {"abs", "squared"}

    Returns
    -------
    TransientIndices
    """
    if not signals:
        raise IndexInputError("no generator signals given")
    sums = dict.fromkeys(QUANTITIES, 0.0)
    for gen, sig in signals.items():
        for q in QUANTITIES:
            if q not in sig:
                raise IndexInputError(f"generator {gen!r}: signal {q!r} missing; expected "
                                      f"{list(QUANTITIES)}")
            ref = None if references is None else references[gen][q]
            sums[q] += deviation_integral(t_s, sig[q], t0_s=t0_s, tf_s=tf_s, x_ref=ref,
                                          kind=kind)
    return TransientIndices(Pg=sums["Pg"], Vt=sums["Vt"], Efd=sums["Efd"], kind=kind)


def first_swing_peak(t_s, x, *, t_clear_s: float, window_s: float = 1.5,
                     x_ref: float | None = None) -> float:
    """Largest |x − x_ref| within ``window_s`` after fault clearing (the first swing).

    Parameters
    ----------
    t_s, x : array_like
        Time (s) and signal (pu).
    t_clear_s : float
        Fault clearing time (s).
    window_s : float
        Length of the first-swing window (s); 1.5 s covers the first half period of
        electromechanical modes down to about 0.33 Hz.
    x_ref : float, optional
        Reference (default: first sample).
    """
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(x, dtype=float)
    ref = v[0] if x_ref is None else float(x_ref)
    mask = (t >= t_clear_s) & (t <= t_clear_s + window_s)
    if not np.any(mask):
        raise IndexInputError(f"no samples in the first-swing window after t = {t_clear_s} s")
    return float(np.max(np.abs(v[mask] - ref)))


def settled(t_s, x, *, tail_s: float = 5.0, tol: float = 1e-3,
            x_ref: float | None = None) -> bool:
    """True when the signal stays within ``tol`` of a constant over the last ``tail_s``.

    The constant is the tail's mean (a new equilibrium is allowed: after a load step
    Pg may settle elsewhere); a sustained or growing oscillation is not settled.
    """
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(x, dtype=float)
    mask = t >= t[-1] - tail_s
    if np.count_nonzero(mask) < 2 or not np.all(np.isfinite(v)):
        return False
    tail = v[mask]
    centre = tail.mean() if x_ref is None else float(x_ref)
    return bool(np.max(np.abs(tail - centre)) <= tol)
