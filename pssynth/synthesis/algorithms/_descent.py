"""Small shared pieces of the nonsmooth local descents (private).

- :func:`bfgs_best`: scipy's BFGS on a function with its gradient, the best point seen
  kept and returned (never worse than the start), optionally stopped as soon as the
  value falls below a target or a condition holds, unstable trial points optionally
  pulled back: the one quasi-Newton descent of the algorithms (the nonsmooth steepest
  descent on the active peaks of Algorithm VI is another method). BFGS with a line
  search works well on nonsmooth functions such as the spectral abscissa or the
  H-infinity norm of a loop (the HIFOO approach).
- :func:`last_point_cache`: memoise a function for its last argument (SLSQP asks for a
  constraint's value and its Jacobian at the same point).
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.optimize as so

__all__ = ["bfgs_best", "last_point_cache"]


class _Reached(Exception):
    """The target was reached: stop the minimiser."""


def bfgs_best(fun, x0, iters: int, stop_below: float = -np.inf, keep=None, *,
              stop=None, pull_back: bool = False, gtol: float = 1e-12):
    """BFGS on ``fun(x) -> (value, gradient)`` from ``x0``; the best point is returned.

    Parameters
    ----------
    fun : callable
        Value and gradient at x.
    x0 : array
        Start.
    iters : int
        BFGS iterations.
    stop_below : float
        Stop as soon as a value below it is seen.
    keep : callable, optional
        ``keep(x) -> x'``: the point stored as the best for the value at x (e.g. its
        projection onto the feasible set); default x itself.
    stop : callable, optional
        ``stop(x) -> bool``, asked after each evaluation: when it holds the minimiser
        stops and that point is returned (e.g. a constraint met); default never.
    pull_back : bool
        A point where ``fun`` has no finite value (or no gradient: None), e.g. an
        unstable loop, gets a large value and a gradient back towards the best point
        (the line search then shortens the step); default off (the value as it is).
    gtol : float
        scipy's gradient tolerance (the default runs to ``iters`` or a failed line
        search).

    Returns
    -------
    (x_best, f_best, evaluations)
    """
    best = {"f": np.inf, "x": np.array(x0, float), "n": 0}

    def f(x):
        best["n"] += 1
        v, g = fun(x)
        if pull_back and (g is None or not np.isfinite(v)):
            big = 1e3 * (1.0 + (abs(best["f"]) if np.isfinite(best["f"]) else 1.0))
            return big, 1e3 * (x - best["x"])
        if v < best["f"]:
            best["f"], best["x"] = float(v), np.array(keep(x) if keep else x, float)
        if stop is not None and stop(x):
            best["f"], best["x"] = float(v), np.array(keep(x) if keep else x, float)
            raise _Reached
        if v < stop_below:
            raise _Reached
        return v, g

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            so.minimize(f, best["x"], jac=True, method="BFGS",
                        options={"maxiter": int(iters), "gtol": float(gtol)})
        except _Reached:
            pass
        except (ValueError, np.linalg.LinAlgError, FloatingPointError):
            pass
    return best["x"], best["f"], best["n"]


def last_point_cache(fn):
    """fn(x) memoised for the last x."""
    cache: dict = {}

    def ev(x):
        key = np.asarray(x).tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = fn(x)
        return cache[key]
    return ev
