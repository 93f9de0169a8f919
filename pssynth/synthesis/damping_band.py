"""The damping region over a band of frequencies, as the multi-scenario designs judge it.

A damping requirement ``zeta_min`` over the band [w_lo, w_hi] (rad/s) asks every
oscillatory closed-loop eigenvalue lambda = x + jy with w_lo <= y <= w_hi to have
zeta = -x/|lambda| >= zeta_min. With the guard below the band, an oscillatory
eigenvalue under w_lo must also decay as a zeta_min mode at the edge would:
zeta(x + j w_lo) = -x / sqrt(x^2 + w_lo^2) >= zeta_min, i.e. -x >= zeta_min w_lo /
sqrt(1 - zeta_min^2). Without the guard an optimiser can let a mode leave the region
by sliding under the band, undamped (a slow oscillation, and a large H-infinity norm).

A band is ``None`` (every oscillatory eigenvalue), ``(w_lo, w_hi)`` or
``(w_lo, w_hi, guard)``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["band_modes", "least_band_damping"]


def band_modes(lam: np.ndarray, band) -> tuple[np.ndarray, np.ndarray, float]:
    """Masks of the eigenvalues the damping region covers.

    Parameters
    ----------
    lam : (n,) complex array
        Eigenvalues.
    band : None or (w_lo, w_hi) or (w_lo, w_hi, guard)
        The band (rad/s); None: every oscillatory eigenvalue.

    Returns
    -------
    osc, below : (n,) bool arrays
        ``osc``: oscillatory (Im > 0) within the band; ``below``: oscillatory under its
        lower edge, when the guard is on.
    w_lo : float
        The lower edge (0 without a band).
    """
    lam = np.asarray(lam)
    osc = lam.imag > 1e-9
    if band is None:
        return osc, np.zeros(lam.shape, bool), 0.0
    lo, hi = float(band[0]), float(band[1])
    guard = len(band) > 2 and bool(band[2]) and lo > 0
    below = ((lam.imag > 1e-3 * lo) & (lam.imag < lo) if guard
             else np.zeros(lam.shape, bool))
    return osc & (lam.imag >= lo) & (lam.imag <= hi), below, lo


def least_band_damping(A_or_lam, band) -> float:
    """The least damping ratio the region covers (a guarded mode under the band counts
    with its damping at the lower edge); minus the spectral abscissa when unstable, and
    1 when no eigenvalue is covered.

    Parameters
    ----------
    A_or_lam : (n, n) array or (n,) complex array
        A closed-loop matrix, or its eigenvalues.
    band : None or (w_lo, w_hi) or (w_lo, w_hi, guard)
        As for :func:`band_modes`.
    """
    a = np.asarray(A_or_lam)
    lam = np.linalg.eigvals(a) if a.ndim == 2 else a
    if lam.real.max() >= 0:
        return min(-float(lam.real.max()), -1e-12)
    osc, below, w_lo = band_modes(lam, band)
    z = np.concatenate([-lam.real[osc] / np.abs(lam[osc]),
                        -lam.real[below] / np.hypot(lam.real[below], w_lo)])
    return float(z.min()) if z.size else 1.0
