"""Compiled evaluation and stepping of the DAE (numba), beside the NumPy reference.

The simulator's fixed-step cost on the small systems of stabilizer studies is per-call
overhead: tens of small NumPy calls per Newton iteration. This package evaluates the
same split residual and Jacobian as :class:`pssynth.powersys.dae._Plan` in compiled
loops and runs the ordinary steps of the trapezoidal integrator (predictor, simplified
Newton with Jacobian refreshes, limit checks) in one compiled call, handing every other
step (events, limit hits and releases, step splitting, Newton failures) back to the
Python integrator, which stays the definition of the method.

- :mod:`.twins`: compiled twins of the kernels' nonlinear auxiliaries and their
  partials (one per kernel model; a model without a twin runs on NumPy);
- :mod:`.plan`: the arrays of one assembled model and the compiled residual and
  Jacobian, checked against the NumPy plan when built;
- :mod:`.stepper`: LAPACK getrf/getrs called from compiled code, and the step loop.

``available()`` says whether numba imports; the engine is then used unless the caller
asks for ``engine="numpy"``.
"""

from __future__ import annotations

try:
    import numba as _numba  # noqa: F401
    NUMBA_ERROR: str | None = None
except Exception as exc:  # pragma: no cover - numba is a dependency
    NUMBA_ERROR = f"{type(exc).__name__}: {exc}"

ENGINES = ("auto", "compiled", "numpy")


def available() -> bool:
    """True when numba imports (the compiled engine can run)."""
    return NUMBA_ERROR is None
