"""Shared helpers for building and solving LMIs with cvxpy.

- Symmetric block matrices by construction (:func:`sym_bmat`), Schur complements
  (:func:`schur_complement`), the elimination lemma's null-space bases
  (:func:`null_space_basis`, structured and sparse by preference; orthonormal fallback,
  :func:`block_null_space`).
- Block-diagonal variables with a given partition (:func:`block_diag_variable`).
- Named strict inequalities ``>> margin*I`` / ``<< -margin*I``
  (:class:`NamedLMI`, :func:`posdef`, :func:`negdef`) that can be re-evaluated in numpy
  at the returned point (:meth:`NamedLMI.check`).
- Solver selection by name (:func:`resolve_solver`) and one solve with timings
  (:func:`solve_problem`); a compile-once / solve-many wrapper for the sequential
  algorithms (:class:`CompiledProblem`).
- Structure-preserving block-diagonal state scaling (:class:`StateScaling`).

Notes
-----
Strict inequalities (eq. 4.11, Lemma 4.2, Theorem 4.2) are implemented as
``X << -margin*I``. The margins of the package (one vocabulary, see
:mod:`pssynth.synthesis`):

- :data:`DEFAULT_MARGIN` (1e-7, 10x the Clarabel tolerances used here, 1e-8; 1e-9 was
  tried and made Clarabel fail more often near the optimum): the strictness of an LMI
  solved by an SDP solver whose certificate does not rest on the LMI's value (the
  full-order H-inf / H2 designs, Algorithms IV + V: their certificates are independent
  norms and a bounded-real P from the Riccati equation);
- :data:`CERTIFIED_LMI_MARGIN` (1e-6): the same strictness where the LMI at the solver's
  point *is* the certificate (Algorithms I-III): it is re-evaluated in numpy and must
  hold with a tenth of the margin, which stays 10x above the solver's tolerance;
- :data:`BRL_MARGIN` (1e-9): the least margin -max eig Phi of a bounded-real inequality
  that no SDP solver touches (Algorithm VI: the package's own barrier K-step and a
  Riccati certificate checked in numpy), so no solver tolerance to stay above.

cvxpy's ``>>`` constrains the symmetric part, so every block matrix here is built
symmetric so that the numpy check evaluates the same matrix.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import cvxpy as cp
import numpy as np
import scipy.linalg as sla

from pssynth.errors import InfeasibleError, SynthesisInputError
from pssynth.synthesis.plant import GeneralizedPlant, block_diag

__all__ = ["DEFAULT_MARGIN", "CERTIFIED_LMI_MARGIN", "BRL_MARGIN", "sym", "sym_bmat",
           "schur_complement", "null_space_basis",
           "block_null_space", "block_diag_variable", "NamedLMI", "posdef", "negdef",
           "resolve_solver", "solver_version", "default_tolerances", "SolveInfo",
           "solve_problem", "CompiledProblem", "StateScaling", "min_eig"]

#: Strictness of an SDP-solved LMI (``X << -margin I``) certified independently of it.
DEFAULT_MARGIN = 1e-7
#: Strictness of an SDP-solved LMI that is its own certificate (checked at a tenth of it).
CERTIFIED_LMI_MARGIN = 1e-6
#: Least margin of a bounded-real inequality solved and checked without an SDP solver.
BRL_MARGIN = 1e-9

# ------------------------------------------------------------------------ block matrices


def sym(X):
    """Symmetric part (X + X')/2 of a cvxpy expression or numpy array."""
    return (X + X.T) / 2


def _shape(x):
    return tuple(x.shape) if hasattr(x, "shape") else np.shape(x)


def sym_bmat(lower: Sequence[Sequence[Any]]):
    """Symmetric block matrix from its lower triangle.

    Parameters
    ----------
    lower : list of lists
        Row ``i`` holds blocks ``(i, 0) ... (i, i)``; entries above the diagonal are
        not given (they are the transposes). A block may be ``None`` or ``0`` for a zero
        block; its shape is inferred from the diagonal blocks, which must all be given.
        Diagonal blocks are symmetrised, so the result is symmetric by construction.

    Returns
    -------
    cvxpy.Expression or numpy.ndarray
        A cvxpy expression if any block is one, else a numpy array.

    Examples
    --------
    >>> import numpy as np
    >>> sym_bmat([[np.eye(2)], [np.ones((1, 2)), -np.eye(1)]])
    array([[ 1.,  0.,  1.],
           [ 0.,  1.,  1.],
           [ 1.,  1., -1.]])
    """
    k = len(lower)
    for i, row in enumerate(lower):
        if len(row) != i + 1:
            raise SynthesisInputError(
                f"lower[{i}]: expected {i + 1} blocks (lower triangle), got {len(row)}",
                field=f"lower[{i}]", expected=i + 1, got=len(row))
    sizes = []
    for i in range(k):
        d = lower[i][i]
        if d is None or (np.isscalar(d) and d == 0):
            raise SynthesisInputError(f"lower[{i}][{i}]: diagonal block must be given",
                                      field=f"lower[{i}][{i}]")
        sizes.append(_shape(d)[0])
    use_cp = any(isinstance(b, cp.Expression) for row in lower for b in row)

    def blk(i, j):
        if i >= j:
            b = lower[i][j]
            tr = False
        else:
            b = lower[j][i]
            tr = True
        if b is None or (np.isscalar(b) and b == 0):
            return np.zeros((sizes[i], sizes[j]))
        if i == j:
            return sym(b) if use_cp else (np.asarray(b) + np.asarray(b).T) / 2
        if _shape(b) != ((sizes[j], sizes[i]) if tr else (sizes[i], sizes[j])):
            raise SynthesisInputError(
                f"block ({max(i, j)}, {min(i, j)}): expected shape "
                f"{(sizes[max(i, j)], sizes[min(i, j)])}, got {_shape(b)}",
                field=f"lower[{max(i, j)}][{min(i, j)}]",
                expected=(sizes[max(i, j)], sizes[min(i, j)]), got=_shape(b))
        return b.T if tr else b

    rows = [[blk(i, j) for j in range(k)] for i in range(k)]
    if use_cp:
        return cp.bmat(rows)
    return np.block([[np.asarray(b, dtype=float) for b in r] for r in rows])


def schur_complement(Mtx: np.ndarray, k: int, *, which: str = "lower") -> np.ndarray:
    """Schur complement of a symmetric block matrix [[P, S], [S', Q]] (eq. 4.19).

    Parameters
    ----------
    Mtx : (n, n) array
    k : int
        Size of the leading block P.
    which : {"lower", "upper"}
        ``"lower"``: P - S Q^-1 S' (complement of Q); ``"upper"``: Q - S' P^-1 S.
    """
    P, S, Q = Mtx[:k, :k], Mtx[:k, k:], Mtx[k:, k:]
    if which == "lower":
        return P - S @ np.linalg.solve(Q, S.T)
    return Q - S.T @ np.linalg.solve(P, S)


def min_eig(X) -> float:
    """Smallest eigenvalue of the symmetric part of X (``inf`` for an empty X)."""
    X = np.asarray(X, dtype=float)
    if X.size == 0:
        return float("inf")
    return float(np.linalg.eigvalsh((X + X.T) / 2)[0])


# ------------------------------------------------------------------------ null spaces

def null_space_basis(Mtx, *, method: str = "structured", pivot_columns=None,
                     rtol: float = 1e-10, max_cond: float = 1e8) -> np.ndarray:
    """A basis W of the right null space of Mtx (Mtx W = 0), for the elimination lemma
    (Lemma 4.3, eqs. 4.17-4.18).

    Parameters
    ----------
    Mtx : (r, c) array_like
    method : {"structured", "orthonormal"}
        ``"structured"`` picks r independent "pivot" columns P and returns
        W = Pi [ -Mtx_P^-1 Mtx_F ; I ] (rows permuted back): the free coordinates carry an
        identity, so W is as sparse as Mtx allows (for [B2' D12'] with D12 = [0; I] this
        is [I; -B2'] on the state/z rows). It falls back to the orthonormal basis when
        the pivot block is ill-conditioned (cond > ``max_cond``).
        ``"orthonormal"`` is ``scipy.linalg.null_space`` (dense).
    pivot_columns : sequence of int, optional
        Preferred pivot columns (e.g. the columns of D12' in [B2' D12']); used if they
        give a well-conditioned block, else column-pivoted QR chooses.
    rtol : float
        Relative rank tolerance on singular values.
    max_cond : float
        Largest acceptable condition number of the pivot block.

    Returns
    -------
    (c, c - rank) array
    """
    Mtx = np.atleast_2d(np.asarray(Mtx, dtype=float))
    r, c = Mtx.shape
    if r == 0 or not np.any(Mtx):
        return np.eye(c)
    if method == "orthonormal":
        return sla.null_space(Mtx, rcond=rtol)
    if method != "structured":
        raise SynthesisInputError(
            f"method: expected 'structured' or 'orthonormal', got {method!r}",
            field="method", expected=("structured", "orthonormal"), got=method)
    U, s, _ = np.linalg.svd(Mtx, full_matrices=False)
    rank = int(np.sum(s > rtol * s[0]))
    if rank == c:
        return np.zeros((c, 0))
    Mr = Mtx if rank == r else U[:, :rank].T @ Mtx   # row space, full row rank
    piv = None
    if pivot_columns is not None and len(pivot_columns) >= rank:
        cols = list(pivot_columns)[:]
        # choose `rank` of the preferred columns by QR pivoting on that submatrix
        _, _, pp = sla.qr(Mr[:, cols], pivoting=True, mode="economic")
        cand = [cols[k] for k in pp[:rank]]
        if np.linalg.cond(Mr[:, cand]) < max_cond:
            piv = cand
    if piv is None:
        _, _, pp = sla.qr(Mr, pivoting=True, mode="economic")
        piv = list(pp[:rank])
        if np.linalg.cond(Mr[:, piv]) >= max_cond:
            return sla.null_space(Mtx, rcond=rtol)
    free = [k for k in range(c) if k not in set(piv)]
    W = np.zeros((c, len(free)))
    W[free, :] = np.eye(len(free))
    W[piv, :] = -np.linalg.solve(Mr[:, piv], Mr[:, free])
    W[np.abs(W) < 1e-14 * max(1.0, np.max(np.abs(W)))] = 0.0
    return W


def block_null_space(blocks: Sequence[np.ndarray], **kw) -> np.ndarray:
    """Block-diagonal null-space basis of bd(blocks): bd(null_space_basis(block_i)).

    Used for the decentralized LMIs (Theorem 5.3), where N_B and N_C are block diagonal.
    """
    return block_diag([null_space_basis(b, **kw) for b in blocks])


# ------------------------------------------------------------------------ variables

def block_diag_variable(row_sizes: Sequence[int], col_sizes: Sequence[int] | None = None,
                        *, symmetric: bool = True, name: str = "X"):
    """A block-diagonal cvxpy variable bd(X_1, ..., X_N).

    Parameters
    ----------
    row_sizes : sequence of int
        Block row sizes.
    col_sizes : sequence of int, optional
        Block column sizes (rectangular blocks, e.g. L_D = bd(m_i x n_i)); default
        square blocks (and then ``symmetric`` applies).
    symmetric : bool
        Symmetric diagonal blocks (only for square blocks).
    name : str
        Base name; block i is named ``f"{name}_{i}"``.

    Returns
    -------
    (expr, blocks) : cvxpy.Expression, list of cvxpy.Variable
        The full matrix and its blocks (zero-size blocks are numpy zeros).
    """
    square = col_sizes is None
    col_sizes = list(row_sizes) if square else list(col_sizes)
    if len(col_sizes) != len(row_sizes):
        raise SynthesisInputError(
            f"col_sizes: expected {len(row_sizes)} entries, got {len(col_sizes)}",
            field="col_sizes", expected=len(row_sizes), got=len(col_sizes))
    blocks = []
    for i, (r, c) in enumerate(zip(row_sizes, col_sizes)):
        if r == 0 or c == 0:
            blocks.append(np.zeros((r, c)))
        else:
            blocks.append(cp.Variable((r, c), symmetric=(square and symmetric),
                                      name=f"{name}_{i}"))
    if len(blocks) == 1 and isinstance(blocks[0], cp.Variable):
        return blocks[0], blocks
    rows = []
    for i, r in enumerate(row_sizes):
        row = []
        for j, c in enumerate(col_sizes):
            row.append(blocks[i] if i == j else np.zeros((r, c)))
        rows.append(row)
    rows = [rw for rw, r in zip(rows, row_sizes) if r > 0]
    keep = [j for j, c in enumerate(col_sizes) if c > 0]
    rows = [[rw[j] for j in keep] for rw in rows]
    return cp.bmat(rows), blocks


# ------------------------------------------------------------------------ named LMIs

@dataclass(eq=False)
class NamedLMI:
    """A strict LMI with a name, a family and a margin.

    ``sense=+1`` means ``expr >> margin*I`` (positive definite), ``sense=-1`` means
    ``expr << -margin*I`` (negative definite). After solving, :meth:`check` evaluates
    the symmetric matrix in numpy and returns ``sense * (extreme eigenvalue)``, which
    must be ``>= margin`` (up to the caller's tolerance) for the LMI to hold.

    Parameters
    ----------
    name : str
        e.g. ``"projected_X (4.16)"``.
    expr : cvxpy.Expression
        A symmetric affine matrix expression.
    sense : {+1, -1}
    margin : float
    family : str
        Constraint family used to report the binding family when infeasible.
    """

    name: str
    expr: Any
    sense: int
    margin: float = DEFAULT_MARGIN
    family: str = ""
    constraint: Any = field(init=False)

    def __post_init__(self):
        if self.sense not in (1, -1):
            raise SynthesisInputError(f"sense: expected +1 or -1, got {self.sense}",
                                      field="sense", expected=(1, -1), got=self.sense)
        k = self.expr.shape[0]
        if self.sense > 0:
            self.constraint = self.expr >> self.margin * np.eye(k)
        else:
            self.constraint = self.expr << -self.margin * np.eye(k)
        if not self.family:
            self.family = self.name

    def value(self) -> np.ndarray:
        """The matrix at the current variable values (symmetric part)."""
        v = np.asarray(self.expr.value, dtype=float)
        return (v + v.T) / 2

    def check(self) -> float:
        """sense * extreme eigenvalue at the current point (>= margin means satisfied)."""
        if self.expr.value is None:
            return float("-inf")
        ev = np.linalg.eigvalsh(self.value())
        return float(ev[0]) if self.sense > 0 else float(-ev[-1])


def posdef(name: str, expr, margin: float = DEFAULT_MARGIN, family: str = "") -> NamedLMI:
    """``expr >> margin*I`` as a :class:`NamedLMI`."""
    return NamedLMI(name, expr, +1, margin, family)


def negdef(name: str, expr, margin: float = DEFAULT_MARGIN, family: str = "") -> NamedLMI:
    """``expr << -margin*I`` as a :class:`NamedLMI`."""
    return NamedLMI(name, expr, -1, margin, family)


# ------------------------------------------------------------------------ solvers

_ALIASES = {"clarabel": "CLARABEL", "scs": "SCS", "cvxopt": "CVXOPT", "mosek": "MOSEK",
            "copt": "COPT", "sdpa": "SDPA", "scip": "SCIP"}


def _sdp_solvers() -> list[str]:
    """Names of the cvxpy conic solvers that accept PSD constraints."""
    from cvxpy.constraints import PSD
    from cvxpy.reductions.solvers.defines import SOLVER_MAP_CONIC
    try:
        from cvxpy.constraints import SvecPSD
        kinds = (PSD, SvecPSD)
    except ImportError:  # older cvxpy
        kinds = (PSD,)
    return [k for k, v in SOLVER_MAP_CONIC.items()
            if any(c in v.SUPPORTED_CONSTRAINTS for c in kinds)]


def solver_key(name: str) -> str:
    """cvxpy's name of a solver given case-insensitively or by alias."""
    return _ALIASES.get(str(name).lower(), str(name).upper())


def installed_sdp_solvers() -> list[str]:
    """The installed cvxpy solvers that accept PSD constraints (every LMI design's)."""
    sdp_all = _sdp_solvers()
    return [s for s in cp.installed_solvers() if s in sdp_all]


def resolve_solver(name: str | None) -> str:
    """Map a solver name to an installed cvxpy SDP solver (default Clarabel).

    Parameters
    ----------
    name : str or None
        Case-insensitive cvxpy solver name (``"clarabel"``, ``"scs"``, ``"cvxopt"``,
        ``"mosek"``, ...). ``None`` means Clarabel.

    Raises
    ------
    SynthesisInputError
        If the name is unknown, not installed, or the solver cannot do SDPs.
    """
    if name is None:
        name = "CLARABEL"
    key = solver_key(name)
    installed = cp.installed_solvers()
    sdp_all = _sdp_solvers()
    sdp_installed = installed_sdp_solvers()
    if key not in sdp_all:
        raise SynthesisInputError(
            f"solver: expected an SDP solver, one of installed {sdp_installed}, "
            f"got {name!r}", field="solver", expected=sdp_installed, got=name)
    if key not in installed:
        raise SynthesisInputError(
            f"solver: {name!r} is an SDP solver known to cvxpy but not installed; "
            f"installed SDP solvers: {sdp_installed}", field="solver",
            expected=sdp_installed, got=name)
    return key


def solver_version(name: str) -> str:
    """Version string of the package behind a cvxpy solver name."""
    import importlib.metadata as md
    pkg = {"CLARABEL": "clarabel", "SCS": "scs", "CVXOPT": "cvxopt", "MOSEK": "Mosek",
           "COPT": "coptpy", "SDPA": "sdpa-python", "SCIP": "PySCIPOpt"}.get(name,
                                                                              name.lower())
    try:
        return md.version(pkg)
    except md.PackageNotFoundError:
        return "unknown"


def default_tolerances(name: str) -> dict:
    """Tight default tolerances per solver (``docs/algorithms.md``, "Numerical practice")."""
    if name == "CLARABEL":
        return {"tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8, "tol_feas": 1e-8,
                "max_iter": 500}
    if name == "SCS":
        return {"eps_abs": 1e-6, "eps_rel": 1e-6, "max_iters": 200000}
    if name == "CVXOPT":
        return {"abstol": 1e-9, "reltol": 1e-9, "feastol": 1e-9}
    return {}


@dataclass(frozen=True)
class SolveInfo:
    """What one solve did: solver, version, status, tolerances and timings (s)."""

    solver: str
    version: str
    status: str
    tolerances: dict
    compile_s: float
    solve_s: float
    iterations: int | None
    objective: float | None

    @property
    def ok(self) -> bool:
        """True for status optimal or optimal_inaccurate."""
        return self.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)

    def as_dict(self) -> dict:
        """Dict for :attr:`SynthesisResult.solver`."""
        return {"name": self.solver, "version": self.version, "status": self.status,
                "tolerances": dict(self.tolerances), "iterations": self.iterations}


def solve_problem(problem: cp.Problem, *, solver: str | None = None,
                  solver_options: dict | None = None, verbose: bool = False,
                  warm_start: bool = False) -> SolveInfo:
    """Solve a cvxpy problem with a named solver; return status and timings.

    Compile time (cvxpy canonicalisation) and solve time (the solver call) are
    recorded separately. Solver errors are turned into a status ``"solver_error"``
    rather than an exception: the caller decides what to raise.
    """
    name = resolve_solver(solver)
    opts = default_tolerances(name)
    opts.update(solver_options or {})
    t0 = time.perf_counter()
    status = None
    try:
        problem.solve(solver=name, verbose=verbose, warm_start=warm_start, **opts)
        status = problem.status
    except cp.error.SolverError as exc:
        status = f"solver_error: {exc}"
    wall = time.perf_counter() - t0
    comp = problem.compilation_time or 0.0
    solve_s = getattr(problem, "_solve_time", None)
    if solve_s is None:
        solve_s = max(wall - comp, 0.0)
    stats = problem.solver_stats if status and not status.startswith("solver_error") \
        else None
    tol = {k: v for k, v in opts.items() if "tol" in k or "eps" in k}
    obj = problem.value if stats is not None else None
    return SolveInfo(name, solver_version(name), str(status), tol, float(comp),
                     float(solve_s), getattr(stats, "num_iters", None) if stats else None,
                     float(obj) if obj is not None and np.isfinite(obj) else None)


class CompiledProblem:
    """A parameterised (DPP) cvxpy problem compiled once and re-solved.

    The sequential algorithms (II, IV, VI) change only data between iterations; put the
    data in ``cp.Parameter`` objects, keep the problem DPP, and call :meth:`solve` with
    new parameter values. The first call compiles (``compile_s`` recorded in
    :attr:`log`); later calls reuse cvxpy's cached parameter-to-data map, so their
    compile time is the (small) parameter substitution only.

    Parameters
    ----------
    problem : cvxpy.Problem
        Must be DPP (``problem.is_dcp(dpp=True)``).
    solver : str, optional
        Solver name (see :func:`resolve_solver`).
    solver_options : dict, optional
        Passed to the solver on every call.
    """

    def __init__(self, problem: cp.Problem, *, solver: str | None = None,
                 solver_options: dict | None = None):
        if not problem.is_dcp(dpp=True):
            raise SynthesisInputError(
                "problem: expected a DPP problem (parameters enter affinely, never as "
                "P @ X @ P.T); it would be recompiled at every solve",
                field="problem", expected="DPP", got="not DPP")
        self.problem = problem
        self.solver = resolve_solver(solver)
        self.solver_options = dict(solver_options or {})
        self.params = {p.name(): p for p in problem.parameters()}
        self.log: list[SolveInfo] = []
        self.compile_s = None

    def compile(self) -> float:
        """Canonicalise once (without solving); returns the compile time (s)."""
        for p in self.params.values():
            if p.value is None:
                p.value = np.zeros(p.shape)
        t0 = time.perf_counter()
        self.problem.get_problem_data(self.solver)
        self.compile_s = time.perf_counter() - t0
        return self.compile_s

    def solve(self, values: dict | None = None, *, warm_start: bool = True) -> SolveInfo:
        """Set parameter values (by name) and solve."""
        for k, v in (values or {}).items():
            if k not in self.params:
                raise SynthesisInputError(
                    f"values: unknown parameter {k!r}; known {sorted(self.params)}",
                    field="values", expected=sorted(self.params), got=k)
            self.params[k].value = v
        if self.compile_s is None:
            self.compile()
        info = solve_problem(self.problem, solver=self.solver,
                             solver_options=self.solver_options, warm_start=warm_start)
        self.log.append(info)
        return info

    @property
    def total_compile_s(self) -> float:
        """Initial compile plus per-solve parameter substitution time (s)."""
        return (self.compile_s or 0.0) + sum(i.compile_s for i in self.log)

    @property
    def total_solve_s(self) -> float:
        """Sum of solver times (s)."""
        return sum(i.solve_s for i in self.log)


def raise_if_failed(info: SolveInfo, lmis: Sequence[NamedLMI], what: str,
                    hint: str = "") -> None:
    """Raise :class:`InfeasibleError` for a non-optimal status, naming the family.

    The binding family is the one whose evaluated LMI is most violated at the returned
    point (if any point was returned), else the first family.
    """
    if info.ok:
        return
    binding = None
    worst = float("inf")
    for L in lmis:
        try:
            v = L.check() - L.margin
        except Exception:
            continue
        if v < worst:
            worst, binding = v, L.family
    if binding is None and lmis:
        binding = lmis[0].family
    raise InfeasibleError(
        f"{what}: solver {info.solver} returned status {info.status!r}"
        + (f"; binding constraint family: {binding}" if binding else "")
        + (f"; {hint}" if hint else ""), status=info.status, binding=binding)


# ------------------------------------------------------------------------ scaling

@dataclass(frozen=True, eq=False)
class StateScaling:
    """A block-diagonal state similarity x = T x_s that keeps the subsystem structure.

    With T diagonal (the default from :meth:`balance`) it is block diagonal for any
    partition, so block-diagonal Lyapunov variables and decentralized structure survive.
    Lyapunov variables transform as P = T^-T P_s T^-1 (for V = x'Px) and
    Q = T Q_s T' (for Q = P^-1); state-feedback gains as K = K_s T^-1.

    Parameters
    ----------
    T : (n, n) array
        Invertible block-diagonal matrix.
    """

    T: np.ndarray

    @property
    def Tinv(self) -> np.ndarray:
        """T^-1."""
        return np.linalg.inv(self.T)

    @classmethod
    def identity(cls, n: int) -> "StateScaling":
        """No scaling."""
        return cls(np.eye(n))

    @classmethod
    def balance(cls, A, B=None, C=None, *, partition: Sequence[int] | None = None
                ) -> "StateScaling":
        """Diagonal (power-of-two) balancing of [[A, B], [C, 0]] restricted to states.

        Diagonal scaling is block diagonal for every partition, so the subsystem
        structure is kept; ``partition`` is accepted for symmetry with block scalings
        and only checked.
        """
        A = np.asarray(A, dtype=float)
        n = A.shape[0]
        if partition is not None and sum(partition) != n:
            raise SynthesisInputError(
                f"partition: expected sizes summing to {n}, got {sum(partition)}",
                field="partition", expected=n, got=sum(partition))
        B = np.zeros((n, 0)) if B is None else np.asarray(B, dtype=float)
        C = np.zeros((0, n)) if C is None else np.asarray(C, dtype=float)
        # Balance only the state coordinates: scale B, C columns/rows by their norms so
        # that the input/output channels do not dominate.
        aug = np.zeros((n + 1, n + 1))
        aug[:n, :n] = np.abs(A)
        aug[:n, n] = np.linalg.norm(B, axis=1) if B.size else 0.0
        aug[n, :n] = np.linalg.norm(C, axis=0) if C.size else 0.0
        if not np.any(aug[:n, n]) and not np.any(aug[n, :n]):
            aug = aug[:n, :n]
        _, (d, _) = sla.matrix_balance(aug, permute=False, separate=True)
        d = d[:n] / (d[n] if d.size > n else 1.0)
        return cls(np.diag(d))

    def plant(self, g: GeneralizedPlant) -> GeneralizedPlant:
        """The scaled generalized plant (T^-1 A T, T^-1 B, C T)."""
        Ti = self.Tinv
        return g.with_matrices(A=Ti @ g.A @ self.T, B1=Ti @ g.B1, B2=Ti @ g.B2,
                               C1=g.C1 @ self.T, C2=g.C2 @ self.T)

    def unscale_gain(self, Ks: np.ndarray) -> np.ndarray:
        """State-feedback gain in original coordinates, K = K_s T^-1."""
        return Ks @ self.Tinv

    def unscale_P(self, Ps: np.ndarray) -> np.ndarray:
        """Lyapunov matrix of V = x'Px in original coordinates: T^-T P_s T^-1."""
        Ti = self.Tinv
        return Ti.T @ Ps @ Ti

    def unscale_Q(self, Qs: np.ndarray) -> np.ndarray:
        """Inverse-Lyapunov matrix Q = P^-1 in original coordinates: T Q_s T'."""
        return self.T @ Qs @ self.T.T
