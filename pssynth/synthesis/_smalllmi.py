"""A dense barrier method for LMIs with few variables and large matrices (private).

The controller-parameter steps of Algorithms V and VI (and of the structure-keeping
refinement) have the Lyapunov matrix fixed: their variables are tens of controller
entries, but their matrices are as large as the closed loop (about 116 x 116 for the
four-machine PSS plant). A primal-dual solver working on the full cone (Clarabel through
cvxpy) factors a dense block of size s(s+1)/2 per iteration, O(s^6): measured here at
about 1 s per interior-point iteration for s = 72 and 9 s for s = 116 (single thread).
A barrier method in the few variables only needs, per Newton step, one Cholesky factor
of each s x s block and the Gram matrices of the low-rank terms, O(s^3 + s^2 m + s m^2).

Every matrix that the controller entries contribute to an LMI of the form
``Phi0 + sym(U' K V)`` is rank two, ``u v' + v u'``; the code stores such terms as the
vector pair (u, v) and never forms them.

Problem solved::

    minimise    c' x + 1/2 x' diag(r) x
    subject to  G_b(x) = G_b0 + sum_i x_i F_bi  > 0      (every block b)
                lower < x < upper,   A_eq x = b_eq

from a strictly feasible start ``x0`` (the callers always have one: the previous point
with a relaxation variable). The result is re-checked in numpy by the caller; nothing
here is a certificate.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps

from pssynth.options import with_overrides

__all__ = ["LMIBlock", "BarrierResult", "BarrierSettings", "solve_barrier", "min_eig"]


def min_eig(G: np.ndarray) -> float:
    """Least eigenvalue of the symmetric part of ``G``."""
    if G.size == 0:
        return float("inf")
    return float(np.linalg.eigvalsh(0.5 * (G + G.T))[0])


@dataclass
class LMIBlock:
    """One constraint ``G0 + sum_i x_i F_i > 0``; terms are added with the methods.

    Parameters
    ----------
    G0 : (s, s) array
        Constant part (symmetrised on use).
    name : str
        Name for logs and certificates.
    """

    G0: np.ndarray
    name: str = "lmi"
    r2_idx: list = field(default_factory=list)
    r2_u: list = field(default_factory=list)
    r2_v: list = field(default_factory=list)
    dn_idx: list = field(default_factory=list)
    dn_mat: list = field(default_factory=list)

    def __post_init__(self):
        self.G0 = 0.5 * (np.asarray(self.G0, float) + np.asarray(self.G0, float).T)

    @property
    def size(self) -> int:
        return self.G0.shape[0]

    def add_rank2(self, index: int, u: np.ndarray, v: np.ndarray) -> None:
        """Add ``x[index] * (u v' + v u')``."""
        self.r2_idx.append(int(index))
        self.r2_u.append(np.asarray(u, float).ravel())
        self.r2_v.append(np.asarray(v, float).ravel())

    def add_dense(self, index: int, F: np.ndarray) -> None:
        """Add ``x[index] * F`` for a symmetric ``F``."""
        F = np.asarray(F, float)
        self.dn_idx.append(int(index))
        self.dn_mat.append(0.5 * (F + F.T))

    def freeze(self):
        s = self.size
        self._U = np.array(self.r2_u).T if self.r2_u else np.zeros((s, 0))
        self._V = np.array(self.r2_v).T if self.r2_v else np.zeros((s, 0))
        self._ridx = np.array(self.r2_idx, dtype=int)
        self._didx = np.array(self.dn_idx, dtype=int)
        return self

    def value(self, x: np.ndarray) -> np.ndarray:
        """G(x) as a dense symmetric matrix."""
        G = self.G0.copy()
        if self._ridx.size:
            a = x[self._ridx]
            M = (self._U * a) @ self._V.T
            G += M + M.T
        for i, F in zip(self.dn_idx, self.dn_mat):
            G += x[i] * F
        return G


@dataclass
class BarrierResult:
    """Outcome of :func:`solve_barrier`."""

    x: np.ndarray
    status: str
    objective: float
    newton_steps: int
    outer: int
    gap: float
    stopped_early: bool = False


def _chol(G):
    try:
        return sla.cho_factor(G, lower=True, check_finite=False)
    except (np.linalg.LinAlgError, ValueError):
        return None


def add_dense_terms(g, H, A, idx) -> None:
    """Add the dense terms' part of the barrier's gradient and Hessian in place:
    g[i_a] -= tr(W F_a) and H[i_a, i_b] += tr(W F_a W F_b), with ``A[a] = W F_a`` and
    ``idx[a]`` the unknown of term a (several terms may share an unknown)."""
    for a, (i, Ai) in enumerate(zip(idx, A)):
        g[i] -= np.trace(Ai)
        for b in range(a, len(A)):
            j = idx[b]
            h = float(np.sum(Ai * A[b].T))
            H[i, j] += h
            if b != a:
                H[j, i] += h


def _block_derivs(blk: LMIBlock, G: np.ndarray, cf, m: int):
    """Gradient and Hessian of -log det G(x) with respect to x."""
    W = sla.cho_solve(cf, np.eye(G.shape[0]), check_finite=False)
    W = 0.5 * (W + W.T)
    g = np.zeros(m)
    H = np.zeros((m, m))
    k = blk._ridx.size
    if k:
        WU = W @ blk._U
        WV = W @ blk._V
        Guv = blk._U.T @ WV
        Guu = blk._U.T @ WU
        Gvv = blk._V.T @ WV
        gp = -2.0 * np.diag(Guv)
        Hp = 2.0 * (Guv * Guv.T + Guu * Gvv)
        np.add.at(g, blk._ridx, gp)
        # H += E Hp E' with E the (m, k) 0/1 map from terms to unknowns (sparse: the
        # structured LMIs of Algorithm I have k of about twice m, in the thousands)
        E = sps.csr_matrix((np.ones(k), (blk._ridx, np.arange(k))), shape=(m, k))
        H += np.asarray((E @ (E @ Hp).T).T)
    if blk._didx.size:
        A = [W @ F for F in blk.dn_mat]
        add_dense_terms(g, H, A, blk._didx)
        for i, Ai in zip(blk._didx, A) if k else ():     # dense x rank-two terms
            WDW = Ai @ W
            hp = 2.0 * np.einsum("ij,ji->i", blk._U.T @ WDW, blk._V)
            np.add.at(H[i], blk._ridx, hp)
            np.add.at(H[:, i], blk._ridx, hp)
    return g, H


@dataclass
class _Barrier:
    """The data of one barrier run: objective ``c'x + x'diag(r)x/2``, the frozen LMI
    blocks, the bounds and the null-space basis of the equalities; ``nu`` is the
    barrier parameter (sum of block sizes and finite bounds)."""
    c: np.ndarray
    r: np.ndarray
    blocks: list
    lo: np.ndarray
    hi: np.ndarray
    N: np.ndarray | None

    def __post_init__(self):
        self.m = self.c.size
        self.has_lo, self.has_hi = np.isfinite(self.lo), np.isfinite(self.hi)
        self.nu = sum(b.size for b in self.blocks) + int(self.has_lo.sum()
                                                         + self.has_hi.sum())

    def fobj(self, x) -> float:
        """The objective ``c'x + x'diag(r)x/2``."""
        return float(self.c @ x + 0.5 * np.sum(self.r * x * x))

    def value(self, x):
        """The barrier ``-sum log det G_b(x) - sum log(bound slacks)`` and the blocks'
        (G, Cholesky factor); ``(None, None)`` outside the domain."""
        val = 0.0
        facs = []
        for b in self.blocks:
            G = b.value(x)
            cf = _chol(G)
            if cf is None:
                return None, None
            val -= 2.0 * np.sum(np.log(np.abs(np.diag(cf[0]))))
            facs.append((G, cf))
        lo, hi, has_lo, has_hi = self.lo, self.hi, self.has_lo, self.has_hi
        dl, dh = x[has_lo] - lo[has_lo], hi[has_hi] - x[has_hi]
        if np.any(dl <= 0) or np.any(dh <= 0):
            return None, None
        val -= np.sum(np.log(dl)) + np.sum(np.log(dh))
        return val, facs

    def newton(self, x, facs, tau: float):
        """The Newton step of ``tau f(x) + barrier(x)`` (in the null space of the
        equalities) and its decrement ``-g'dz``."""
        c, r, m = self.c, self.r, self.m
        lo, hi, has_lo, has_hi, N = self.lo, self.hi, self.has_lo, self.has_hi, self.N
        g = tau * (c + r * x)
        H = tau * np.diag(r)
        for b, (G, cf) in zip(self.blocks, facs):
            gb, Hb = _block_derivs(b, G, cf, m)
            g += gb
            H += Hb
        dl, dh = x[has_lo] - lo[has_lo], hi[has_hi] - x[has_hi]
        g[has_lo] -= 1.0 / dl
        g[has_hi] += 1.0 / dh
        H[has_lo, has_lo] += 1.0 / dl ** 2
        H[has_hi, has_hi] += 1.0 / dh ** 2
        if N is not None:
            gz, Hz = N.T @ g, N.T @ H @ N
        else:
            gz, Hz = g, H
        ridge = 1e-13 * max(1.0, float(np.max(np.abs(np.diag(Hz)))) if Hz.size else 1.0)
        try:
            dz = -sla.solve(Hz + ridge * np.eye(Hz.shape[0]), gz, assume_a="pos",
                            check_finite=False)
        except (np.linalg.LinAlgError, ValueError):
            dz = -np.linalg.lstsq(Hz + ridge * np.eye(Hz.shape[0]), gz, rcond=None)[0]
        dx = N @ dz if N is not None else dz
        return dx, float(-gz @ dz)

    def centre(self, x, phi, facs, tau: float, steps: int, max_newton: int):
        """Centring at ``tau`` by damped Newton (backtracking, Armijo factor 1/4), at most
        60 steps. Returns ``(x, phi, facs, steps)``."""
        for _ in range(60):
            dx, dec = self.newton(x, facs, tau)
            steps += 1
            if dec < 1e-10 or not np.isfinite(dec):
                break
            psi0 = tau * self.fobj(x) + phi
            t = 1.0
            while t > 1e-12:
                xn = x + t * dx
                phin, facsn = self.value(xn)
                if phin is not None and tau * self.fobj(xn) + phin <= psi0 - 0.25 * t * dec:
                    break
                t *= 0.5
            else:
                break
            x, phi, facs = xn, phin, facsn
            if dec < 1e-7 or steps >= max_newton:
                break
        return x, phi, facs, steps


def _barrier_problem(c, blocks, lower, upper, reg, A_eq) -> _Barrier:
    """The inputs of :func:`solve_barrier` as arrays (bounds ``-inf``/``inf`` when
    absent, the equalities as a null-space basis)."""
    c = np.asarray(c, float)
    m = c.size
    lo = np.full(m, -np.inf) if lower is None else np.asarray(lower, float)
    hi = np.full(m, np.inf) if upper is None else np.asarray(upper, float)
    r = np.zeros(m) if reg is None else np.asarray(reg, float)
    N = None
    if A_eq is not None and np.size(A_eq):
        N = sla.null_space(np.atleast_2d(A_eq))
    return _Barrier(c=c, r=r, blocks=[b.freeze() for b in blocks], lo=lo, hi=hi, N=N)


@dataclass(frozen=True)
class BarrierSettings:
    """Path settings of :func:`solve_barrier` (each also accepted by keyword).

    Parameters
    ----------
    gap_tol : float
        Stop when the barrier's duality-gap bound ``nu / tau`` is below this.
    max_newton : int
        Limit on the Newton steps over all centrings.
    stop_when : callable, optional
        ``stop_when(x) -> bool`` checked after each centring; ``True`` ends early
        (e.g. a feasibility phase that reached its target).
    tau0 : float, optional
        First barrier weight (default ``0.1 max(1, nu / max(1, |f(x0)|))``).
    tau_factor : float
        Increase of the weight after each centring.
    """

    gap_tol: float = 1e-8
    max_newton: int = 400
    stop_when: Callable | None = None
    tau0: float | None = None
    tau_factor: float = 15.0


def solve_barrier(c, blocks, x0, *, lower=None, upper=None, reg=None, A_eq=None,
                  settings: BarrierSettings | None = None, **overrides) -> BarrierResult:
    """Minimise ``c'x + x'diag(reg)x/2`` subject to LMI blocks, by a log-det barrier.

    Parameters
    ----------
    c : (m,) array
        Linear objective.
    blocks : sequence of LMIBlock
        Constraints ``G_b(x) > 0``.
    x0 : (m,) array
        Strictly feasible start (every block positive definite, strictly inside the
        bounds, and ``A_eq x0 = b_eq``); the equality is kept along the whole path.
    lower, upper : (m,) arrays, optional
        Bounds (``-inf``/``inf`` for none).
    reg : (m,) array, optional
        Diagonal quadratic regularisation.
    A_eq : (k, m) array, optional
        Equality constraints, kept through the null-space parametrisation.
    settings : BarrierSettings, optional
        ``gap_tol``, ``max_newton``, ``stop_when``, ``tau0``, ``tau_factor``.
    **overrides
        Any field of :class:`BarrierSettings` by name (``gap_tol=1e-9``), replacing
        the value in ``settings``; an unknown name raises
        :class:`~pssynth.errors.OptionError`.

    Returns
    -------
    BarrierResult

    Notes
    -----
    The phases: the start (``x0`` must be strictly feasible: there is no phase 1 here,
    the callers' relaxation variable makes their start feasible), the centring
    (:meth:`_Barrier.centre`, damped Newton steps of :meth:`_Barrier.newton`) and the
    outer loop that raises ``tau`` until the gap bound ``nu / tau`` is below ``gap_tol``.
    """
    st = with_overrides(BarrierSettings, settings, overrides, "solve_barrier")
    gap_tol, max_newton, stop_when = st.gap_tol, st.max_newton, st.stop_when
    pb = _barrier_problem(c, blocks, lower, upper, reg, A_eq)
    x = np.array(x0, float)
    phi, facs = pb.value(x)
    if phi is None:
        return BarrierResult(x, "infeasible_start", pb.fobj(x), 0, 0, np.inf)
    if st.tau0 is None:
        tau = max(1.0, pb.nu / max(1.0, abs(pb.fobj(x)))) * 0.1
    else:
        tau = st.tau0
    steps = outer = 0
    status = "max_newton"
    early = False
    while steps < max_newton:
        outer += 1
        x, phi, facs, steps = pb.centre(x, phi, facs, tau, steps, max_newton)
        gap = pb.nu / tau
        if stop_when is not None and stop_when(x):
            status, early = "target", True
            break
        if gap < gap_tol:
            status = "optimal"
            break
        tau *= st.tau_factor
    return BarrierResult(x=x, status=status, objective=pb.fobj(x), newton_steps=steps,
                         outer=outer, gap=pb.nu / tau, stopped_early=early)
