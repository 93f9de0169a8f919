"""Diagnostics of a failed simulation: the equation and device of the largest mismatch,
and whether the network equations lost their solution (a fold of the algebraic
Jacobian g_y: a voltage collapse, not a step-size problem).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from pssynth.powersys.dae import DaeModel


def _largest_mismatch(model: DaeModel, R: np.ndarray) -> tuple[str, str, float]:
    if R is None or not np.any(np.isfinite(R)):
        return "(not finite)", "(unknown)", float("nan")
    a = np.abs(np.where(np.isfinite(R), R, np.inf))
    k = int(np.argmax(a))
    return model.names[k], model.owner(k), float(a[k])


#: A Newton failure is reported as a loss of the network solution when the smallest
#: singular value of the algebraic Jacobian g_y at the last accepted point is below this
#: fraction of its value at the initial equilibrium.
_FOLD_RATIO = 0.1


def _smallest_singular(gy: sp.spmatrix) -> tuple[float, np.ndarray]:
    """Smallest singular value of ``gy`` and its right singular vector (inverse iteration
    on gyᵀ·gy with one sparse LU; 0 and a unit vector when gy is exactly singular)."""
    m = gy.shape[0]
    try:
        lu = splu(sp.csc_matrix(gy))
    except RuntimeError:
        return 0.0, np.full(m, 1.0 / math.sqrt(m))
    x = np.ones(m) / math.sqrt(m)
    s = math.inf
    for _ in range(30):
        y = lu.solve(lu.solve(x, trans="T"))
        ny = float(np.linalg.norm(y))
        if not ny < math.inf:
            return 0.0, x
        s_new = 1.0 / math.sqrt(ny)
        x = y / ny
        if abs(s_new - s) <= 1e-6 * s_new:
            return s_new, x
        s = s_new
    return s, x


def _loss_of_solution(model, w: np.ndarray, model0, w0: np.ndarray) -> str | None:
    """A description of a nearly singular network Jacobian at ``w`` (a fold: the algebraic
    solution the trajectory follows ends), or None when g_y is as regular as at t = 0."""
    nx, n = model.nx, model.n
    if n == nx or not hasattr(model, "jacobian"):
        return None
    try:
        s1, v = _smallest_singular(model.jacobian(w)[nx:n, nx:n])
        s0, _ = _smallest_singular(model0.jacobian(w0)[nx:n, nx:n])
    except Exception:  # pragma: no cover - a diagnosis must not mask the failure
        return None
    if not s1 < _FOLD_RATIO * s0:
        return None
    bus_vr = getattr(model, "bus_vr", None)
    if bus_vr is not None and bus_vr.size:
        # the bus whose voltage moves most along the singular direction
        j = int(np.argmax(np.hypot(v[bus_vr - nx], v[model.bus_vi - nx])))
        where = (f"bus {model.case.buses[j].number} (|V| = "
                 f"{math.hypot(w[bus_vr[j]], w[model.bus_vi[j]]):.3g} pu)")
    else:
        where = model.owner(nx + int(np.argmax(np.abs(v))))
    return (f"the network equations lose their solution here (loss of equilibrium, not a "
            f"step-size problem): their Jacobian g_y is nearly singular, smallest singular "
            f"value {s1:.2g} against {s0:.2g} at t = 0, most at {where}; a voltage "
            "collapse (e.g. constant-power load beyond what the network can deliver): "
            "reduce the constant-power share or the disturbance")
