"""Private helpers shared by the decentralized algorithms (Sections 5.2 and 5.3).

Nothing here is public API: state scaling, structured null spaces, the modal summary and
the coverage notes of Algorithms I-III. Solving goes through the one LMI layer,
:mod:`pssynth.synthesis.lmi` (solver names, default tolerances, versions, the solve
itself); :func:`solve` only adds the Clarabel retry without equilibration and the
dictionary these algorithms log. Their LMIs are :class:`~pssynth.synthesis.lmi.NamedLMI`;
:func:`with_named_lmis` lists them in a certificate and :func:`binding_lmi` names the
most violated one at a failed solver point.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from typing import Sequence

import numpy as np
import scipy.linalg as sla

from pssynth.errors import SynthesisInputError
from pssynth.synthesis import lmi
from pssynth.synthesis.lmi import min_eig, solver_version, sym  # noqa: F401 (used as dc.*)
from pssynth.synthesis.plant import block_diag  # noqa: F401  (re-exported)

__all__: list[str] = []

#: statuses of cvxpy that carry a usable primal point
OK_STATUSES = ("optimal", "optimal_inaccurate")


# ------------------------------------------------------------------------ named LMIs

def with_named_lmis(cert, lmis: Sequence[lmi.NamedLMI]):
    """``cert`` with each named LMI's signed extreme eigenvalue at the solver's point
    (:meth:`~pssynth.synthesis.lmi.NamedLMI.check`) added to ``lmi_min_eigs`` by name
    (those the solver left without a value are skipped); the certificate's own verdict is
    unchanged (it rests on its numpy checks)."""
    if cert is None or not lmis:
        return cert
    vals = {L.name: L.check() for L in lmis if L.expr.value is not None}
    return dataclasses.replace(cert, lmi_min_eigs={**cert.lmi_min_eigs, **vals})


def sym_bmat(lower):
    """:func:`pssynth.synthesis.lmi.sym_bmat` without the block rows and columns of size
    zero (a station whose null-space basis is empty): the same matrix, but one whose
    value cvxpy can evaluate (it cannot stack zero-height rows)."""
    keep = [i for i, row in enumerate(lower) if np.shape(row[i])[0] > 0]
    return lmi.sym_bmat([[lower[i][j] for j in keep if j <= i] for i in keep])


def binding_lmi(lmis: Sequence[lmi.NamedLMI]) -> str | None:
    """Name of the named LMI most violated (least ``check() - margin``) at the solver's
    point, or None when the solver returned no point or every LMI holds."""
    worst, name = 0.0, None
    for L in lmis:
        v = L.check() - L.margin
        if np.isfinite(v) and v < worst:
            worst, name = v, L.name
    return name


# ------------------------------------------------------------------------ linear algebra

def max_eig(S: np.ndarray) -> float:
    """Largest eigenvalue of the symmetric part of ``S`` (``-inf`` for an empty S)."""
    if S.size == 0:
        return -np.inf
    return float(np.linalg.eigvalsh(sym(S))[-1])


def state_scales(plant, scaling, blocks) -> list[np.ndarray]:
    """Per-subsystem diagonal state scales from a ``scaling`` argument.

    ``None``/``False``: ones; ``"balance"``: LAPACK balancing of each A_i;
    otherwise an (n,) array of positive scales.
    """
    if scaling is None or scaling is False:
        return [np.ones(p[0]) for p in plant.partition]
    if isinstance(scaling, str) and scaling == "balance":
        return balance_scaling([b[0] for b in blocks])
    tv = np.asarray(scaling, dtype=float).ravel()
    if tv.shape != (plant.n,) or np.any(tv <= 0) or not np.all(np.isfinite(tv)):
        raise SynthesisInputError(
            f"scaling: expected None, 'balance' or {plant.n} positive state scales, "
            f"got shape {np.shape(scaling)}", field="scaling", expected=f"({plant.n},) > 0",
            got=np.shape(scaling))
    return [tv[s] for s in plant.state_slices]


def sym_zero(X: np.ndarray, plant, which: str) -> np.ndarray:
    """``X`` (a transformed B_D or C_D) with its off-block entries set to exact zeros
    (a block-diagonal similarity leaves only rounding there)."""
    X = np.array(X, dtype=float)
    mask = np.ones(X.shape, dtype=bool)
    rows, cols = (plant.state_slices, plant.input_slices) if which == "B" else \
        (plant.output_slices, plant.state_slices)
    for r, c in zip(rows, cols):
        mask[r, c] = False
    X[mask] = 0.0
    return X


def structured_null_space(G: np.ndarray, rtol: float = 1e-10) -> np.ndarray:
    """A sparse, structured basis of null(G).

    With r = rank(G) pivot columns S chosen by QR with column pivoting, a vector x lies
    in the null space iff ``x_S = -G_S^+ G_R x_R``; the basis is the permuted
    ``[-G_S^+ G_R; I]``. For a selection-like G (one nonzero per row, e.g. an input
    matrix B_i' = e_k') this is a set of unit vectors, which keeps the compiled LMIs
    small (see ``docs/algorithms.md``, "Numerical practice").

    Parameters
    ----------
    G : (r, n) ndarray
    rtol : float
        Relative threshold on the diagonal of R for the numerical rank.

    Returns
    -------
    (n, n - rank) ndarray
    """
    G = np.atleast_2d(np.asarray(G, dtype=float))
    n = G.shape[1]
    if G.size == 0 or not np.any(G):
        return np.eye(n)
    _, R, piv = sla.qr(G, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    rank = int(np.sum(d > rtol * max(d[0], 1e-300)))
    S, Rest = piv[:rank], piv[rank:]
    GS, GR = G[:, S], G[:, Rest]
    # least-squares solve (exact: G has rank r on the pivot columns)
    coef = -np.linalg.lstsq(GS, GR, rcond=None)[0]
    N = np.zeros((n, n - rank))
    N[S, :] = coef
    N[Rest, :] = np.eye(n - rank)
    if N.size:
        N[np.abs(N) < 1e-14 * max(1.0, np.max(np.abs(N)))] = 0.0
    return N


def compress_rows(H: np.ndarray, rtol: float = 1e-12) -> np.ndarray:
    """Return H_c with H_c' H_c = H' H and as few rows as rank(H) (eigen square root).

    The bound ||h_i|| <= xi_i ||H_i x|| only depends on the Gram H_i' H_i, so the
    compressed matrix defines exactly the same uncertainty class with smaller LMIs.
    """
    if H.shape[0] == 0 or not np.any(H):
        return np.zeros((0, H.shape[1]))
    if H.shape[0] <= H.shape[1]:
        # economic SVD: H = U S V', H'H = V S^2 V'
        _, s, Vt = np.linalg.svd(H, full_matrices=False)
    else:
        _, s, Vt = np.linalg.svd(H, full_matrices=False)
    keep = s > rtol * s[0]
    return s[keep, None] * Vt[keep, :]


def balance_scaling(blocks: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Per-block diagonal similarity t_i with t_i^-1 A_i t_i balanced (LAPACK gebal).

    Only scaling (no permutation) so that the subsystem structure and the order of
    states are kept. Returned as the diagonal vectors of T_i.
    """
    out = []
    for Ai in blocks:
        if Ai.shape[0] <= 1:
            out.append(np.ones(Ai.shape[0]))
            continue
        _, (scale, _perm) = sla.matrix_balance(Ai, permute=False, separate=True)
        out.append(np.asarray(scale, dtype=float))
    return out


# ------------------------------------------------------------------------ closed loop

def modal_summary(Acl: np.ndarray) -> dict:
    """Eigenvalues, spectral abscissa and least damping ratio of a closed loop.

    The least damping is taken over all modes (a real stable mode has damping 1, an
    unstable real mode -1); ``min_damping_oscillatory`` only over modes with
    |Im| > 1e-6.
    """
    ev = np.linalg.eigvals(Acl) if Acl.size else np.zeros(0, complex)
    if ev.size == 0:
        return {"eigenvalues": ev, "spectral_abscissa": -np.inf, "min_damping": 1.0,
                "min_damping_oscillatory": 1.0}
    mag = np.abs(ev)
    zeta = np.where(mag > 0, -ev.real / np.where(mag > 0, mag, 1.0), 1.0)
    osc = np.abs(ev.imag) > 1e-6
    return {"eigenvalues": ev, "spectral_abscissa": float(np.max(ev.real)),
            "min_damping": float(np.min(zeta)),
            "min_damping_oscillatory": float(np.min(zeta[osc])) if np.any(osc) else 1.0}


# ------------------------------------------------------------------------ solver

def resolve_solver(solver, solver_options=None) -> tuple[str, dict]:
    """Normalise the ``solver`` argument to (name, options).

    ``None`` means Clarabel (the default SDP solver of the package); a string names an
    installed cvxpy SDP solver (:func:`pssynth.synthesis.lmi.resolve_solver`); a dict
    ``{"name": ..., **options}`` adds options. The default tolerances are the LMI
    layer's (:func:`pssynth.synthesis.lmi.default_tolerances`; ``docs/algorithms.md``,
    "Numerical practice"); ``solver_options`` override them.
    """
    opts: dict = {}
    if solver is None or isinstance(solver, str):
        name = solver
    elif isinstance(solver, dict):
        d = dict(solver)
        name = d.pop("name", None)
        opts.update(d)
    else:
        raise SynthesisInputError(
            f"solver: expected None, a solver name or a dict with 'name', got "
            f"{type(solver).__name__}", field="solver", expected="str|dict|None",
            got=type(solver).__name__)
    name = lmi.resolve_solver(name)
    opts = {**lmi.default_tolerances(name), **opts, **(solver_options or {})}
    return name, opts


def solve(prob, name: str, opts: dict, *, retry: bool = True) -> dict:
    """Solve a cvxpy problem, never raising on solver failure.

    If Clarabel stops with a numerical error, the solve is repeated once without its
    Ruiz equilibration (measured: on badly scaled decentralized LMIs Clarabel's
    equilibration, bounded to [1e-4, 1e4], makes the first KKT factorisation fail while
    the unequilibrated problem solves to "optimal"). The retry is recorded.

    Returns
    -------
    dict
        ``status`` (str), ``compile_s``, ``solve_s``, ``wall_s``, ``iterations`` (inner
        solver iterations or None), ``error`` (message if the solver raised),
        ``retried`` (the options changed for the retry, or None).
    """
    out = _solve_once(prob, name, opts)
    out["retried"] = None
    if retry and out["status"] == "solver_error" and name == "CLARABEL" and \
            opts.get("equilibrate_enable", True):
        o2 = dict(opts, equilibrate_enable=False)
        second = _solve_once(prob, name, o2)
        second["compile_s"] += out["compile_s"]
        second["solve_s"] += out["solve_s"]
        second["wall_s"] += out["wall_s"]
        second["retried"] = {"equilibrate_enable": False}
        second["first_error"] = out["error"]
        out = second
    return out


def _solve_once(prob, name: str, opts: dict) -> dict:
    """One solve through :func:`pssynth.synthesis.lmi.solve_problem`, as a dict."""
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        # "optimal_inaccurate" is recorded in the status; the certificate decides
        warnings.filterwarnings("ignore", message="Solution may be inaccurate")
        info = lmi.solve_problem(prob, solver=name, solver_options=opts)
    wall = time.perf_counter() - t0
    status, err = info.status, ""
    if status.startswith("solver_error"):     # numerical trouble inside the solver
        msg = status.partition(":")[2].strip()
        status, err = "solver_error", (msg.splitlines()[0] if msg else "error")
    solve_s = info.solve_s if status != "solver_error" else max(wall - info.compile_s, 0.0)
    return {"status": status, "compile_s": info.compile_s, "solve_s": solve_s,
            "wall_s": wall, "iterations": info.iterations, "error": err}


def coverage_notes(xi, rho, by: str, xi_min, alpha: float, covered: bool,
                   spectral_abscissa: float, *, inequality: str) -> list[str]:
    """Certificate notes shared by Algorithms I and II-III (Theorems 5.1 and 5.3).

    Parameters
    ----------
    xi, rho : ndarray
        Achieved interconnection bounds xi_i and the nominal cover ratios rho_i.
    by : {"lyapunov", "eigenvalues", "none"}
        What proves nominal stability.
    xi_min : ndarray or None
        Prescribed least xi_i.
    alpha : float
        Claimed degree of stability.
    covered : bool
        Whether every xi_i covers the nominal interconnection.
    spectral_abscissa : float
        Of the full closed loop (independent).
    inequality : str
        Name of the matrix inequality in the messages, e.g. ``"the LMI"``.
    """
    N = len(xi)
    low = [i for i in range(N) if xi[i] < rho[i]]
    notes = []
    if by == "lyapunov":
        notes.append("note: xi_i >= 1 (covers the nominal interconnection) for every "
                     f"subsystem: {inequality} proves stability of the nominal full plant")
    elif by == "eigenvalues":
        notes.append(f"note: xi_i < {'1' if np.allclose(np.asarray(rho)[low], 1) else 'rho_i'}"
                     f" for subsystems {low}: {inequality} does NOT cover the nominal "
                     "interconnection; nominal stability rests on the eigenvalue check only")
    if xi_min is not None:
        bad = [i for i in range(N) if xi[i] < xi_min[i] * (1 - 1e-6)]
        if bad:
            notes.append(f"xi_i below the prescribed xi_min for subsystems {bad}")
    if alpha and covered and spectral_abscissa > -alpha * (1 - 1e-6):
        notes.append(f"alpha-degree of stability claimed but spectral abscissa "
                     f"{spectral_abscissa:.4g} > -alpha")
    return notes
