"""Block-structured LMI problems solved by the package's barrier method (private).

Algorithm I's LMI (5.19) has few unknowns (the block-diagonal Q_i, L_C, Q_C and one
gamma_i per station, sum_i n_i (n_i + 1) / 2 + ... in all) but a matrix of size
n + sum_k rank(H_k), 2n for a dense interconnection. A primal-dual solver working on the
whole cone (Clarabel through cvxpy) factors a dense block of the cone's dimension
s (s + 1) / 2 per iteration: O(s^6) time and O(s^4) memory, measured at 29 s and
0.54 GB for n = 48 (s = 96) and out of reach for n = 96 (s = 192). The log-det barrier
in the unknowns only (:func:`pssynth.synthesis._smalllmi.solve_barrier`) needs per Newton
step one Cholesky factor of each block and the Gram matrices of its rank-two terms,
O(s^3 + s^2 k + s k^2) with k about twice the number of unknowns, and memory O(s k).

This module lets a caller declare scalar, symmetric and rectangular block variables and
add them to LMI blocks as the congruence terms ``P S R' + R S' P'`` in which they
appear (never forming the s x s matrix of an unknown), and runs the two phases:

1. feasibility: ``G_b(x) + tau I > 0`` for every strict block, minimise tau from any
   start until tau < 0 (every variable kept inside a wide box so that the phase is
   bounded);
2. optimisation of the linear objective from that strictly feasible point.

Nothing here is a certificate; callers re-check the result in numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps

from pssynth.synthesis._smalllmi import LMIBlock, _Barrier, add_dense_terms

__all__: list[str] = []



@dataclass
class BlockModel:
    """Variables (scalar indices) and LMI blocks ``G0 + sum x_i F_i > 0``."""

    n: int = 0
    blocks: list = field(default_factory=list)
    start: list = field(default_factory=list)
    lower: list = field(default_factory=list)
    upper: list = field(default_factory=list)

    # ---------------------------------------------------------------- variables
    def scalar(self, x0: float = 0.0, lower: float = -np.inf,
               upper: float = np.inf) -> int:
        """A new scalar unknown; returns its index."""
        self.start.append(float(x0))
        self.lower.append(float(lower))
        self.upper.append(float(upper))
        self.n += 1
        return self.n - 1

    def symmetric(self, p: int, x0: np.ndarray | None = None,
                  diagonal: bool = False) -> np.ndarray:
        """A symmetric p x p unknown: its (p, p) matrix of indices (i, j) = (j, i);
        ``diagonal``: a diagonal unknown (off-diagonal indices -1, fixed at 0)."""
        idx = -np.ones((p, p), dtype=int)
        S0 = np.zeros((p, p)) if x0 is None else np.asarray(x0, float)
        for a in range(p):
            for b in range(a, a + 1 if diagonal else p):
                idx[a, b] = idx[b, a] = self.scalar(S0[a, b])
        return idx

    def matrix(self, r: int, c: int, mask: np.ndarray | None = None) -> np.ndarray:
        """A rectangular r x c unknown (entries with ``mask`` False fixed at 0: -1)."""
        idx = -np.ones((r, c), dtype=int)
        for a in range(r):
            for b in range(c):
                if mask is None or mask[a, b]:
                    idx[a, b] = self.scalar(0.0)
        return idx

    def lmi(self, G0: np.ndarray, name: str, strict: bool = True) -> LMIBlock:
        """A new block ``G0 + ... > 0``; ``strict`` blocks get tau I in phase 1."""
        blk = LMIBlock(np.asarray(G0, float), name=name)
        blk.strict = strict
        self.blocks.append(blk)
        return blk

    # ---------------------------------------------------------------- terms
    @staticmethod
    def add_sym(blk: LMIBlock, idx: np.ndarray, P: np.ndarray, R: np.ndarray,
                sign: float = 1.0) -> None:
        """Add ``sign (P S R' + R S P')`` for the symmetric unknown S (indices idx)."""
        p = idx.shape[0]
        P = sign * np.asarray(P, float)
        R = np.asarray(R, float)
        nzP = np.any(P != 0, axis=0)
        nzR = np.any(R != 0, axis=0)
        for a in range(p):
            if idx[a, a] >= 0 and nzP[a] and nzR[a]:
                blk.add_rank2(idx[a, a], P[:, a], R[:, a])
            for b in range(a + 1, p):
                if idx[a, b] < 0:
                    continue
                if nzP[a] and nzR[b]:
                    blk.add_rank2(idx[a, b], P[:, a], R[:, b])
                if nzP[b] and nzR[a]:
                    blk.add_rank2(idx[a, b], P[:, b], R[:, a])

    @staticmethod
    def add_congruence(blk: LMIBlock, idx: np.ndarray, P: np.ndarray,
                       sign: float = 1.0) -> None:
        """Add ``sign P S P'`` for the symmetric unknown S."""
        BlockModel.add_sym(blk, idx, P, 0.5 * np.asarray(P, float), sign)

    @staticmethod
    def add_matrix(blk: LMIBlock, idx: np.ndarray, P: np.ndarray, R: np.ndarray,
                   sign: float = 1.0) -> None:
        """Add ``sign (P X R' + R X' P')`` for the rectangular unknown X."""
        P = sign * np.asarray(P, float)
        R = np.asarray(R, float)
        nzP = np.any(P != 0, axis=0)
        nzR = np.any(R != 0, axis=0)
        for a in range(idx.shape[0]):
            for b in range(idx.shape[1]):
                if idx[a, b] >= 0 and nzP[a] and nzR[b]:
                    blk.add_rank2(idx[a, b], P[:, a], R[:, b])

    @staticmethod
    def add_scaled_identity(blk: LMIBlock, index: int, rows: np.ndarray,
                            sign: float = 1.0) -> None:
        """Add ``sign x[index] I`` on the diagonal entries ``rows`` of the block."""
        s = blk.size
        for r in rows:
            u = np.zeros(s)
            u[r] = 1.0
            blk.add_rank2(index, u, 0.5 * sign * u)

    # ---------------------------------------------------------------- evaluation
    def values(self, x: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """The numeric matrix of an unknown at x (0 where idx < 0)."""
        out = np.zeros(idx.shape)
        ok = idx >= 0
        out[ok] = x[idx[ok]]
        return out


@dataclass
class BlockSolution:
    """Outcome of :func:`solve_model`: status in the cvxpy vocabulary."""

    x: np.ndarray
    status: str
    objective: float
    newton_steps: int
    phase1_tau: float
    solve_s: float
    message: str = ""


@dataclass
class _Path:
    """Outcome of :func:`_follow`."""

    x: np.ndarray
    status: str
    steps: int
    gap: float
    tau: float


class _Pooled:
    """A frozen :class:`~pssynth.synthesis._smalllmi.LMIBlock` with the distinct
    vectors of its rank-two terms pooled.

    A block unknown S (p x p) enters as the p^2 terms ``S_ab (P_a R_b' + R_b P_a')``
    built from only the p columns of P and of R, so the terms' Gram matrices
    ``U' W V`` (k x k, k ~ p^2 per station) are gathers from the pools' Gram
    matrices ``Pu' W Pv`` (n_u x n_v): per Newton step O(s^3 + s^2 n_v + s n_u n_v +
    k^2) instead of O(s^2 k + s k^2), and G(x) = G0 + Pu A Pv' + (...)' with the
    n_u x n_v matrix A of the term coefficients. The Hessian is accumulated on the
    block's own unknowns ``loc`` only.
    """

    def __init__(self, blk: LMIBlock):
        self.blk, self.size, self.G0 = blk, blk.size, blk.G0
        k = len(blk.r2_idx)
        self.Pu, self.iu = self._pool(blk.r2_u, blk.size)
        self.Pv, self.iv = self._pool(blk.r2_v, blk.size)
        ridx = np.array(blk.r2_idx, dtype=int)
        didx = np.array(blk.dn_idx, dtype=int)
        self.ridx, self.didx = ridx, didx
        self.loc, inv = np.unique(np.r_[ridx, didx], return_inverse=True)
        self.jr, self.jd = inv[:k], inv[k:]
        self.E = sps.csr_matrix((np.ones(k), (self.jr, np.arange(k))),
                                shape=(self.loc.size, k))
        # flat gather indices of the k x k term Gram matrices in the pools' ones
        nu, nv = self.Pu.shape[1], self.Pv.shape[1]
        self.fuv = (self.iu[:, None] * nv + self.iv[None, :]).ravel()
        self.fvu = (self.iu[None, :] * nv + self.iv[:, None]).ravel()
        self.fuu = (self.iu[:, None] * nu + self.iu[None, :]).ravel()
        self.fvv = (self.iv[:, None] * nv + self.iv[None, :]).ravel()

    @staticmethod
    def _pool(cols, s):
        if not cols:
            return np.zeros((s, 0)), np.zeros(0, dtype=int)
        seen: dict = {}
        idx = np.empty(len(cols), dtype=int)
        pool = []
        for t, c in enumerate(cols):
            key = c.tobytes()
            j = seen.get(key)
            if j is None:
                j = seen[key] = len(pool)
                pool.append(c)
            idx[t] = j
        return np.array(pool).T, idx

    def value(self, x: np.ndarray) -> np.ndarray:
        """G(x) as a dense symmetric matrix."""
        G = self.G0.copy()
        if self.ridx.size:
            A = np.zeros((self.Pu.shape[1], self.Pv.shape[1]))
            np.add.at(A, (self.iu, self.iv), x[self.ridx])
            T = self.Pu @ (A @ self.Pv.T)
            G += T + T.T
        for i, F in zip(self.didx, self.blk.dn_mat):
            G += x[i] * F
        return G

    def derivs(self, G, cf):
        """Gradient and Hessian of -log det G(x) in the block's unknowns ``loc``."""
        W = sla.cho_solve(cf, np.eye(G.shape[0]), check_finite=False)
        W = 0.5 * (W + W.T)
        ml = self.loc.size
        g = np.zeros(ml)
        H = np.zeros((ml, ml))
        iu, iv = self.iu, self.iv
        if self.ridx.size:
            WPu, WPv = W @ self.Pu, W @ self.Pv
            Cuv = self.Pu.T @ WPv
            Cuu = self.Pu.T @ WPu
            Cvv = self.Pv.T @ WPv
            np.add.at(g, self.jr, -2.0 * Cuv[iu, iv])
            k = iu.size
            cuv, cuu, cvv = Cuv.ravel(), Cuu.ravel(), Cvv.ravel()
            Hp = np.take(cuv, self.fuv) * np.take(cuv, self.fvu)
            Hp += np.take(cuu, self.fuu) * np.take(cvv, self.fvv)
            Hp = 2.0 * Hp.reshape(k, k)
            H += np.asarray((self.E @ (self.E @ Hp).T).T)
        if self.didx.size:
            A = [W @ F for F in self.blk.dn_mat]
            add_dense_terms(g, H, A, self.jd)
            for i, Ai in zip(self.jd, A) if self.ridx.size else ():   # dense x rank-two
                WDW = Ai @ W
                hp = 2.0 * (self.Pu.T @ WDW @ self.Pv)[iu, iv]
                np.add.at(H[i], self.jr, hp)
                np.add.at(H[:, i], self.jr, hp)
        return g, H


def _barrier(blocks, lo, hi):
    """The log-det barrier of the blocks (pooled, :class:`_Pooled`) and the bounds:
    the one of :class:`pssynth.synthesis._smalllmi._Barrier` (its ``value(x)`` gives
    ``-sum log det - sum log slacks`` and the factors, ``(None, None)`` outside)."""
    z = np.zeros(len(lo))
    return _Barrier(c=z, r=z, blocks=[_Pooled(b) for b in blocks], lo=lo, hi=hi, N=None)


def _newton_step(blocks, facs, lo, hi, x, g0):
    """Newton direction of tau c'x + barrier (g0 = tau c), solved with the Hessian
    scaled to unit diagonal (the unknowns differ by orders of magnitude; the step is
    the same, the factorisation is not ruined by the spread)."""
    m = x.size
    g = g0.copy()
    H = np.zeros((m, m))
    for b, (G, cf) in zip(blocks, facs):
        gb, Hb = b.derivs(G, cf)
        g[b.loc] += gb
        H[np.ix_(b.loc, b.loc)] += Hb
    fl, fh = np.isfinite(lo), np.isfinite(hi)
    dl, dh = x[fl] - lo[fl], hi[fh] - x[fh]
    g[fl] -= 1.0 / dl
    g[fh] += 1.0 / dh
    H[fl, fl] += 1.0 / dl ** 2
    H[fh, fh] += 1.0 / dh ** 2
    d = np.sqrt(np.maximum(np.diag(H), 1e-300))
    Hs = H / d[:, None] / d[None, :]
    gs = g / d
    try:
        cf = sla.cho_factor(Hs + 1e-12 * np.eye(m), lower=True, check_finite=False)
        dz = -sla.cho_solve(cf, gs, check_finite=False)
    except (np.linalg.LinAlgError, ValueError):
        w, V = np.linalg.eigh(Hs)
        keep = w > 1e-12 * w[-1]
        dz = -V[:, keep] @ ((V[:, keep].T @ gs) / w[keep])
    return dz / d, float(-gs @ dz)


def _centre(bar, x, phi, facs, g0, c_tau, stop, budget):
    """Damped Newton on tau c'x + barrier from x (at most ``budget`` steps).
    Returns (x, phi, facs, decrement, steps, stuck)."""
    dec, steps = np.inf, 0
    while steps < budget:
        dx, dec = _newton_step(bar.blocks, facs, bar.lo, bar.hi, x, g0)
        steps += 1
        if not np.isfinite(dec) or dec < 1e-6:
            return x, phi, facs, dec, steps, False
        psi0 = c_tau(x) + phi
        t = 1.0
        while t > 1e-10:
            xn = x + t * dx
            phin, facsn = bar.value(xn)
            if phin is not None and c_tau(xn) + phin <= psi0 - 0.25 * t * dec:
                break
            t *= 0.5
        else:
            return x, phi, facs, dec, steps, True
        x, phi, facs = xn, phin, facsn
        if stop is not None and stop(x):
            break
    return x, phi, facs, dec, steps, False


def _follow(c, blocks, x, lo, hi, *, tau, gap_tol, max_newton, mu=20.0, stop=None,
            stall_rtol=0.0, positive_stop=False) -> _Path:
    """Barrier path following: centre on tau c'x + barrier (damped Newton), then
    tau *= mu, until nu / tau < gap_tol at a centred point (or ``stop(x)``).

    The gap bound nu / tau holds at (near) central points only, so it is tested after
    a centring that converged (Newton decrement < 1e-2); an uncentred point is centred
    further at the same tau. ``stall_rtol``: also stop when two successive centred
    values differ by less than stall_rtol |c'x| (at large tau the Hessian's
    conditioning, not the path, limits the Newton steps). ``positive_stop``: also stop
    ("optimal") once a centred point proves the optimum positive, c'x - nu / tau > 0
    (a pure phase 1: infeasible within the box).
    """
    bar = _barrier([b.freeze() for b in blocks], lo, hi)
    nu = bar.nu
    phi, facs = bar.value(x)
    if phi is None:
        return _Path(x, "infeasible_start", 0, np.inf, tau)
    steps = 0
    f_prev = np.inf
    while True:
        x, phi, facs, dec, k, stuck = _centre(
            bar, x, phi, facs, tau * c, lambda z: tau * float(c @ z), stop,
            min(60, max_newton - steps))
        steps += k
        if stop is not None and stop(x):
            return _Path(x, "target", steps, nu / tau, tau)
        f = float(c @ x)
        centred = dec < 1e-2
        if centred and positive_stop and f - nu / tau > 0.0:
            return _Path(x, "optimal", steps, nu / tau, tau)
        if centred and (nu / tau < gap_tol or
                        (stall_rtol and abs(f_prev - f) <= stall_rtol * abs(f))):
            return _Path(x, "optimal", steps, nu / tau, tau)
        if steps >= max_newton:
            return _Path(x, "max_newton", steps, nu / tau, tau)
        if stuck and not centred:
            return _Path(x, "stalled", steps, nu / tau, tau)
        if centred:
            f_prev = f
            tau *= mu


def _min_eig_all(model: BlockModel, x: np.ndarray, strict_only: bool = True) -> float:
    vals = [np.linalg.eigvalsh(b.freeze().value(x))[0] for b in model.blocks
            if b.strict or not strict_only]
    return float(min(vals)) if vals else np.inf


def _phase1(model: BlockModel, c, x0, lo0, hi0, width: float, max_newton: int,
            share: float = 1e-3):
    """Minimise tau (plus ``share`` of the objective, see below) with
    G_b(x) + tau I > 0 (strict blocks) within |x - x0| < width, stopping at the first
    tau < 0. Returns (path, Newton steps)."""
    n = model.n
    lo = np.maximum(lo0, x0 - width)
    hi = np.minimum(hi0, x0 + width)
    lam = _min_eig_all(model, x0)
    if lam > 0 and np.all(x0 > lo) and np.all(x0 < hi):
        return _Path(np.append(x0, -lam), "target", 0, np.inf, 0.0), 0   # feasible
    tau0 = max(0.0, -lam) + 1.0
    blocks1 = []
    for b in model.blocks:
        nb = LMIBlock(b.G0, name=b.name)
        nb.r2_idx, nb.r2_u, nb.r2_v = list(b.r2_idx), list(b.r2_u), list(b.r2_v)
        nb.dn_idx, nb.dn_mat = list(b.dn_idx), list(b.dn_mat)
        if b.strict:
            nb.add_dense(n, np.eye(b.size))
        blocks1.append(nb)
    c1 = np.zeros(n + 1)
    c1[n] = 1.0
    # a small share of the objective keeps phase 1 from walking the objective's
    # unknowns (gamma_i, a worst-case bound) far up along directions of no cost
    # (relative to |c|' max(|x0|, 1) where c'x0 is near 0: a margin s started at 0
    # would otherwise get a weight that outweighs tau)
    c = np.asarray(c, float)
    f0 = max(abs(float(c @ x0)), float(np.abs(c) @ np.maximum(np.abs(x0), 1.0)), 1e-6)
    c1[:n] = share * c * tau0 / f0
    r1 = _follow(c1, blocks1, np.append(x0, tau0), np.append(lo, -np.inf),
                 np.append(hi, np.inf), tau=1.0, gap_tol=1e-9, max_newton=max_newton,
                 stop=lambda x: x[n] < 0.0, positive_stop=share == 0.0)
    return r1, r1.steps


def solve_model(model: BlockModel, c: np.ndarray, *, box: float = 1e6,
                gap_rtol: float = 1e-6, max_newton: int = 600) -> BlockSolution:
    """Phase 1 (strict feasibility) then phase 2 (minimise c' x) by the barrier method.

    Parameters
    ----------
    model : BlockModel
    c : (n,) array
        Linear objective.
    box : float
        Phase 2 keeps every unknown within box * max(1, ||x1||_inf) of the phase-1
        point x1 (phase 1 the same around the start), so that the barrier
        problems are bounded; a solution on that box is ``optimal_inaccurate``.
    gap_rtol : float
        Phase 2 stops when the barrier's gap bound is below gap_rtol max(|c' x|, 1e-6).
    max_newton : int
        Newton steps per phase.

    Returns
    -------
    BlockSolution
        ``status``: "optimal", "optimal_inaccurate" (feasible, not converged),
        "infeasible" (phase 1 converged with tau > 0 inside the box) or
        "solver_error" (phase 1 did not reach tau < 0).
    """
    import time
    t0 = time.perf_counter()
    x0 = np.array(model.start, float)
    lo0, hi0 = np.array(model.lower, float), np.array(model.upper, float)
    n = model.n
    scale = max(1.0, float(np.max(np.abs(x0))) if x0.size else 1.0)
    # phase 1 (it stops at the first tau < 0) first in a tight box around the start:
    # a wide one lets the barrier walk unknowns of no cost far out (measured: a
    # Lyapunov matrix at 1e9 from which phase 2 no longer moves); then wider
    steps = 0
    # the objective's share can hold phase 1 at tau > 0 where the feasible set is far
    # out (badly scaled data: Lyapunov matrices 100 times the start), so infeasibility
    # is only concluded by the pure phase 1 (share 0), from where the wide one ended
    r1 = None
    for width, share in ((1e2 * scale, 1e-3), (box * scale, 1e-3), (box * scale, 0.0)):
        xs = x0 if r1 is None or share or r1.status == "infeasible_start" else r1.x[:n]
        r1, steps1 = _phase1(model, c, xs, lo0, hi0, width, max_newton, share)
        steps += steps1
        if r1.x[n] < 0.0:
            break
    tau = float(r1.x[n])
    if tau >= 0.0:
        status = "infeasible" if r1.status == "optimal" else "solver_error"
        return BlockSolution(r1.x[:n], status, np.inf, steps, tau,
                             time.perf_counter() - t0,
                             f"phase 1 ended with tau = {tau:.3g} ({r1.status}) within "
                             f"{box:.0e} x the start's size")
    x = r1.x[:n]
    w2 = box * max(1.0, float(np.max(np.abs(x))) if x.size else 1.0)
    lo = np.maximum(lo0, np.minimum(x - w2, x - 1e-3 * np.abs(x - lo0)))
    hi = np.minimum(hi0, np.maximum(x + w2, x + 1e-3 * np.abs(hi0 - x)))
    c = np.asarray(c, float)
    f1 = abs(float(c @ x))
    # phase 2; the gap target is relative to the value reached (phase 1 may end far
    # above the optimum), so the path is continued while the target tightens
    r2 = None
    # objective-weighted from the start: the feasible set of (5.19) is unbounded
    # (its analytic centre is at infinity), so a barrier-dominated first centring
    # walks the Lyapunov matrices out to the box
    tau_b = 10.0 * sum(b.size for b in model.blocks) / max(f1, 1e-6)
    for _ in range(4):
        gap = gap_rtol * max(abs(float(c @ x)), 1e-6)
        r2 = _follow(c, model.blocks, x, lo, hi, tau=tau_b, gap_tol=gap,
                     max_newton=max(max_newton - steps, 1), stall_rtol=gap_rtol)
        steps += r2.steps
        x, tau_b = r2.x, r2.tau
        if r2.status != "optimal" or r2.gap <= gap_rtol * max(abs(float(c @ x)), 1e-6):
            break
    x1 = r1.x[:n]
    on_box = bool(np.any(np.abs(x - x1) > 0.99 * w2))
    status = "optimal" if r2.status == "optimal" and not on_box else "optimal_inaccurate"
    return BlockSolution(x, status, float(c @ x), steps, tau, time.perf_counter() - t0,
                         f"phase 1 tau = {tau:.3g}; phase 2 {r2.status}, gap {r2.gap:.2g}, "
                         f"{steps} Newton steps"
                         + ("; an unknown is on the box" if on_box else ""))
