"""Algorithm VI: homotopy from a centralized to a reduced-order decentralized
H-infinity controller (Section 5.5 of the dissertation).

Plant (5.79): a :class:`GeneralizedPlant` with a ``partition`` ((n_i, m_i, p_i), ...)
and D22 = 0. The controller parameter of order n_c is the matrix
``K = [[A_c, B_c], [C_c, D_c]]`` acting as a static gain on the augmented plant
(states [x; x_c], measurements [x_c; y], controls [x_c'; u]).

0. A centralized full-order controller K_F with ||T_zw||_inf < gamma from SLICOT SB10FD
   or SB10AD (suboptimal mode; the one with the lower verified closed-loop norm), and
   the centralized optimum gamma* by bisection on SB10FD with every controller's closed
   loop verified (:mod:`pssynth.synthesis.riccati`; a stated minimal regularisation
   where D12/D21 are rank deficient), and P~_0 > 0 certifying it (bounded real lemma,
   from its Riccati equation).
1. Reduced-order embedding (5.90): the decentralized parameter of order n is
   ``K_D = [[A^_D, 0, B^_D], [0, -f I_{n-n_c}, 0], [C^_D, 0, D^_D]]`` with
   block-diagonal A^_D, B^_D, C^_D, D^_D of orders n_ci (``f = filler_pole``, 1 in the
   dissertation); the -f I block is decoupled, so K_D is an n_c-order decentralized
   controller. Orders may differ per channel, including static (n_ci = 0).
2. Homotopy K(lambda) = (1 - lambda) K_F + lambda K_D (5.85). From lambda = 0, with the
   step dlambda: (1) with P~_k fixed, an LMI in the structured entries of K_D with
   Phi(K(lambda_k+1), P~_k) < 0 (maximising its margin); (2) with that K_D fixed, a new
   P~_k+1 from the bounded-real Riccati equation solved at an intermediate level
   between the loop's own norm and gamma (the "least gamma" choice, which leaves room
   for the next step). If (1) fails the step is halved (Remark 5.10); below
   ``min_step`` the run stops and reports the lambda reached.
3. At lambda = 1 the local controllers (A_ci, B_ci, C_ci, D_ci) are extracted
   (Table 5.5 format: transfer functions via ``controller.local[i].transfer_function()``).

The bounded real lemma is used in the symmetric form of ``docs/algorithms.md``,
``[[A'P + PA, PB, C'], [B'P, -gamma I, D'], [C, D, -gamma I]] < 0``.
"""

from __future__ import annotations

import functools
import logging
import time
from dataclasses import dataclass, fields
from typing import Callable, Sequence

import numpy as np

from pssynth.errors import ConvergenceError, InfeasibleError, SynthesisInputError
from pssynth.options import with_overrides
from pssynth.synthesis._closedloop import (StaticLoop, brl_are, brl_certificate,
                                           brl_matrix, require_decentralized_plant)
from pssynth.synthesis._smalllmi import LMIBlock, min_eig, solve_barrier
from pssynth.synthesis.certify import closed_loop
from pssynth.synthesis.lmi import BRL_MARGIN
from pssynth.synthesis.norms import (damping_sensitivities, hinf_norm, hinf_peak,
                                    spectral_abscissa)
from pssynth.synthesis.plant import GeneralizedPlant, require_continuous
from pssynth.synthesis.results import (Certificate, DecentralizedController,
                                       StateSpaceController, SynthesisResult,
                                       package_versions)

__all__ = ["HomotopyResult", "HomotopyOptions", "homotopy_hinf", "homotopy_options",
           "centralized_hinf", "hinf_optimum"]

#: Default ceiling of the floating level, in multiples of gamma* (``gamma_max``).
GAMMA_CEILING = 100.0


@dataclass(frozen=True, eq=False)
class HomotopyResult(SynthesisResult):
    """Result of :func:`homotopy_hinf` (fields beyond :class:`SynthesisResult`).

    Parameters
    ----------
    lambda_reached : float
        The homotopy parameter reached (1.0 on success).
    gamma_star : float
        Centralized optimum gamma* (a lower bound of any decentralized norm).
    gamma_central : float
        ||T_zw||_inf of the centralized start K_F (independent).
    hinf_norm : float
        ||T_zw||_inf of the final decentralized closed loop, computed independently.
    ratio : float
        hinf_norm / gamma_star.
    orders : tuple of int
        n_ci per subsystem.
    closed_loop_eigs : ndarray
        Eigenvalues of the plant closed with the reduced decentralized controller.
    stop_reason : str
        Why the homotopy stopped.
    gamma_path : float
        The largest level the path's certificates floated to (between the target and
        ``gamma_max``); ``gamma`` is the level finally certified (at lambda = 1 just
        above the final norm when the target was not met).
    """

    lambda_reached: float = 0.0
    gamma_star: float | None = None
    gamma_central: float | None = None
    hinf_norm: float | None = None
    ratio: float | None = None
    orders: tuple = ()
    closed_loop_eigs: np.ndarray | None = None
    stop_reason: str = ""
    gamma_path: float | None = None


_log = logging.getLogger(__name__)

# ----------------------------------------------------------------------------- centralized

def centralized_hinf(g: GeneralizedPlant, gamma: float, *,
                     design: GeneralizedPlant | None = None):
    """Full-order centralized controller with ||T_zw|| < gamma, verified.

    SB10FD and SB10AD (suboptimal mode) are both asked for a controller at ``gamma``
    on ``design`` (default ``g``; a regularised plant when D12/D21 are rank deficient,
    see :func:`pssynth.synthesis.riccati.regularised_plant`); each closed loop with
    ``g`` is formed and its norm computed independently, a controller whose loop is
    unstable or not below ``gamma`` is rejected (logged), and the verified one with the
    lower norm is kept (:func:`pssynth.synthesis.riccati.central_controller`).

    Returns ``(controller, closed-loop norm)`` or ``(None, inf)`` if no routine gives a
    verified controller at this level.
    """
    from pssynth.synthesis.riccati import _require_slycot, central_controller
    _require_slycot("Algorithm VI (its centralized start)")
    K, nrm, _ = central_controller(g, gamma, design=design)
    return K, nrm


def hinf_optimum(g: GeneralizedPlant, *, rtol: float = 1e-3, gamma_hi=None,
                 regularize: bool | str = "auto") -> float:
    """Centralized optimum gamma* (the package's one Riccati gamma* routine).

    A thin wrapper of :func:`pssynth.synthesis.riccati.riccati_optimum`: bisection on
    SB10FD with every trial controller's closed loop verified independently. It used
    to bisect on SB10AD in suboptimal mode, which rejected admissible levels and
    overestimated gamma* (two-area-weak: 4.05 against a closed-loop norm of 3.59).
    With ``regularize="auto"`` a rank-deficient D12/D21 (e.g. D21 = 0) is regularised
    minimally and the original plant's norm of the regularised optimal controller
    returned (an upper estimate). ``gamma_hi`` is accepted for compatibility and unused.
    """
    from pssynth.synthesis.riccati import riccati_optimum
    return riccati_optimum(g, rtol=rtol, regularize=regularize,
                           routine="hinf_optimum").gamma_star


# ----------------------------------------------------------------------------- structure

def _augmented(g: GeneralizedPlant, nc: int) -> StaticLoop:
    """The augmented plant (5.26-5.28) for a controller parameter of order nc."""
    n, nu, ny = g.n, g.nu, g.ny
    Z = np.zeros
    A = np.block([[g.A, Z((n, nc))], [Z((nc, n)), Z((nc, nc))]])
    Bu = np.block([[Z((n, nc)), g.B2], [np.eye(nc), Z((nc, nu))]])
    Cy = np.block([[Z((nc, n)), np.eye(nc)], [g.C2, Z((ny, nc))]])
    return StaticLoop(A=A, Bw=np.vstack([g.B1, Z((nc, g.nw))]), Bu=Bu,
                      Cz=np.hstack([g.C1, Z((g.nz, nc))]), Dzw=np.array(g.D11),
                      Dzu=np.hstack([Z((g.nz, nc)), g.D12]),
                      Cy=Cy, Dyw=np.vstack([Z((nc, g.nw)), g.D21]))


def _balanced(K: StateSpaceController) -> StateSpaceController:
    """Balanced realization of a stable, minimal K (python-control ``balred`` at full
    order, Slycot AB09AD); K itself otherwise.

    The homotopy keeps the first n_c controller states of K_F's realization in the
    decentralized part; in balanced coordinates these are the states with the largest
    Hankel singular values.
    """
    if K.order == 0 or spectral_abscissa(K.A) >= -1e-9:
        return K
    return _balred(K, K.order, "truncate") or K


def _balred(K: StateSpaceController, r: int, method: str):
    """python-control ``balred`` of K to order r (``"truncate"``: balanced truncation,
    ``"matchdc"``: balanced residualization, DC gain kept); None when it fails or
    returns another order (a non-minimal K)."""
    import control
    try:
        red = control.balred(control.ss(K.A, K.B, K.C, K.D), r, method=method)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):
        return None
    if red.nstates != r or not np.all(np.isfinite(red.A)):
        return None
    return StateSpaceController(A=np.asarray(red.A), B=np.asarray(red.B),
                                C=np.asarray(red.C), D=np.asarray(red.D), name=K.name)


def _channel_coordinates(K: StateSpaceController, g: GeneralizedPlant, orders):
    """Coordinates of a stable K_F in which states of block i carry channel i.

    For each subsystem i the diagonal channel y_i -> u_i of K_F is balanced (its own
    Gramians); its n_ci dominant left directions W_i become the controller states of
    block i, and the remaining states span the complement of the dominant right
    directions. The homotopy then keeps, in each local block, what K_F itself does
    from y_i to u_i. An unstable K_F uses Gramians of A_F - sigma I (sigma just above
    its spectral abscissa). Returns K unchanged when T is ill-conditioned.
    """
    import scipy.linalg as sla
    n = K.order
    if n == 0:
        return K
    a = spectral_abscissa(K.A)
    # an unstable K_F is balanced with shifted Gramians (A - sigma I Hurwitz)
    sigma = 0.0 if a < -1e-9 else a + max(0.1 * abs(a), 0.1)
    As = K.A - sigma * np.eye(n)
    Ws, Vs = [], []
    urow = ycol = 0
    try:
        for (_, m_i, p_i), nci in zip(g.partition, orders):
            Bi = K.B[:, ycol:ycol + p_i]
            Ci = K.C[urow:urow + m_i, :]
            urow += m_i
            ycol += p_i
            if nci == 0:
                continue
            Wc = sla.solve_continuous_lyapunov(As, -Bi @ Bi.T)
            Wo = sla.solve_continuous_lyapunov(As.T, -Ci.T @ Ci)
            Lc = sla.cholesky(0.5 * (Wc + Wc.T) + 1e-12 * np.trace(Wc) * np.eye(n) / n
                              + 1e-300 * np.eye(n), lower=True)
            Lo = sla.cholesky(0.5 * (Wo + Wo.T) + 1e-12 * np.trace(Wo) * np.eye(n) / n
                              + 1e-300 * np.eye(n), lower=True)
            U, sv, Vt = np.linalg.svd(Lo.T @ Lc)
            S = np.diag(sv[:nci] ** -0.5)
            Ws.append(Lo @ U[:, :nci] @ S)
            Vs.append(Lc @ Vt.T[:, :nci] @ S)
    except (np.linalg.LinAlgError, ValueError):
        return K
    if not Ws:
        return K
    W = np.hstack(Ws)
    V = np.hstack(Vs)
    comp = sla.null_space(V.T)
    T = np.vstack([W.T, comp.T])
    if not np.all(np.isfinite(T)) or np.linalg.cond(T) > 1e8:
        return K
    Ti = np.linalg.inv(T)
    return StateSpaceController(A=T @ K.A @ Ti, B=T @ K.B, C=K.C @ Ti, D=K.D,
                                name=K.name)


def _pack(K: StateSpaceController, nc: int, nu: int, ny: int) -> np.ndarray:
    M = np.zeros((nc + nu, nc + ny))
    M[:nc, :nc], M[:nc, nc:], M[nc:, :nc], M[nc:, nc:] = K.A, K.B, K.C, K.D
    return M


def _decentralized_pattern(g: GeneralizedPlant, orders, n: int, filler: float):
    """Free entries and fixed part of K_D in (5.90)."""
    part = g.partition
    nc_tot = sum(orders)
    entries, owner = [], []
    off = urow = ycol = 0
    for i, ((_, m_i, p_i), nci) in enumerate(zip(part, orders)):
        xs = range(off, off + nci)
        ys = range(n + ycol, n + ycol + p_i)
        us = range(n + urow, n + urow + m_i)
        for r in list(xs) + list(us):
            for c in list(xs) + list(ys):
                entries.append((r, c))
                owner.append(i)
        off += nci
        urow += m_i
        ycol += p_i
    K_fix = np.zeros((n + g.nu, n + g.ny))
    for j in range(nc_tot, n):
        K_fix[j, j] = -filler
    return entries, K_fix


def _extract(g: GeneralizedPlant, orders, n: int, KD: np.ndarray):
    loc = []
    off = urow = ycol = 0
    for i, ((_, m_i, p_i), nci) in enumerate(zip(g.partition, orders)):
        xs = slice(off, off + nci)
        ys = slice(n + ycol, n + ycol + p_i)
        us = slice(n + urow, n + urow + m_i)
        loc.append(StateSpaceController(
            A=KD[xs, xs], B=KD[xs, ys], C=KD[us, xs], D=KD[us, ys], name=f"K{i}",
            input_names=g.y_names[ycol:ycol + p_i],
            output_names=g.u_names[urow:urow + m_i]))
        off += nci
        urow += m_i
        ycol += p_i
    return DecentralizedController(tuple(loc))


def _validate(g, orders):
    require_decentralized_plant(g)
    N = len(g.partition)
    if np.isscalar(orders):
        orders = [int(orders)] * N
    orders = tuple(int(o) for o in orders)
    if len(orders) == N:
        # a station without measurements or without actuators gets no controller
        orders = tuple(0 if (m_i == 0 or p_i == 0) else o
                       for o, (_, m_i, p_i) in zip(orders, g.partition))
    if len(orders) != N or min(orders) < 0 or sum(orders) > g.n:
        raise SynthesisInputError(
            f"orders: expected {N} non-negative controller orders with sum <= n = {g.n}, "
            f"got {orders}", field="orders", expected=f"{N} orders, sum <= {g.n}",
            got=orders)
    return orders


# ----------------------------------------------------------------------------- start

def _reduced_start(g: GeneralizedPlant, KF: StateSpaceController, nc: int, nrm: float,
                   bound: float):
    """The least-order balanced residualization of K_F that keeps its performance.

    Orders r = nc, nc + 1, ... are tried on the balanced K_F (states by decreasing
    Hankel singular value); the first whose closed loop is stable with a norm at most
    ``max(1.05 nrm, ...)`` and below ``bound`` is returned (re-balanced). The homotopy
    then only has to decouple r - nc filler states, and its closed loop has n + r
    instead of 2n states. Returns ``(K, norm)``; K_F itself if no order qualifies.
    """
    if KF.order == 0 or spectral_abscissa(KF.A) >= -1e-9:
        return KF, nrm
    Kb = _balanced(KF)
    limit = min(1.05 * nrm, bound)
    for r in range(nc, KF.order):
        Kr = _balred(KF, r, "matchdc")       # balanced residualization
        if Kr is None:
            continue
        h = hinf_norm(closed_loop(g, Kr))
        if h <= limit:
            return _balanced(Kr), h
    return Kb, nrm


# ----------------------------------------------------------------------------- steps

def _peak(A, B, C, D):
    """(||T||_inf, peak frequency) of a closed loop (:func:`~pssynth.synthesis.norms.
    hinf_peak`); (inf, nan) if A is not Hurwitz."""
    return hinf_peak((A, B, C, D))


def _norm_grad(loop: StaticLoop, K: np.ndarray, entries):
    """||T_zw||_inf of the loop closed by K and its gradient in the listed entries.

    The gradient is that of the largest singular value at the peak frequency
    (:meth:`StaticLoop.hinf_grad`). Returns ``(norm, grad)``, grad ``None`` when the
    loop is unstable or the supremum is at infinity (the feedthrough's: measured on
    random plants, letting BFGS follow that gradient ends at worse points, and the
    nonsmooth corrector handles such kinks).
    """
    h, w, G = loop.hinf_grad(K)
    if G is None or not np.isfinite(w):
        return h, None
    return h, _at(G, entries)


def _at(G: np.ndarray, entries) -> np.ndarray:
    """The entries (r, c) of a gradient matrix, in order."""
    if not len(entries):
        return np.zeros(0)
    rows, cols = zip(*entries)
    return G[list(rows), list(cols)]


def _active_peaks(loop, K, entries, rel=0.05, n_grid=160):
    """||T||_inf of the loop closed by K and the gradients of its near-active peaks.

    sigma_max(T(jw)) is evaluated on a log grid (through the eigen-decomposition of
    A_cl) and at the exact AB13DD peak; every local maximum within ``rel`` of the norm
    gives a gradient in the free entries (as in :func:`_norm_grad`). Returns
    ``(norm, values, gradients)``; ``(inf, None, None)`` when unstable.
    """
    A, B, C, D = loop.closed(K)
    h, wp = _peak(A, B, C, D)
    if not np.isfinite(h):
        return h, None, None
    n = A.shape[0]
    lam_, V = np.linalg.eig(A)
    try:
        Vi = np.linalg.inv(V)
    except np.linalg.LinAlgError:
        Vi = None
    wmax = 10.0 * max(1.0, float(np.max(np.abs(lam_))))
    w = np.logspace(-3, np.log10(wmax), n_grid)
    sv = np.zeros(w.size)
    if Vi is not None and np.linalg.cond(V) < 1e10:
        CV, ViB = C @ V, Vi @ B
        for i, wk in enumerate(w):
            sv[i] = np.linalg.norm((CV / (1j * wk - lam_)) @ ViB + D, 2)
    import scipy.optimize as so

    def sig(wk):
        return np.linalg.norm(C @ np.linalg.solve(1j * wk * np.eye(n) - A, B) + D, 2)

    # local maxima of the grid and the frequencies of lightly damped modes (narrow
    # peaks the grid can miss), each refined by a bounded scalar search
    starts = [w[i] for i in range(1, w.size - 1)
              if sv[i] >= sv[i - 1] and sv[i] >= sv[i + 1] and sv[i] > (1 - 2 * rel) * h]
    osc = lam_[(lam_.imag > 1e-6) & (-lam_.real < 0.3 * np.abs(lam_))]
    starts += list(osc.imag)
    cand = [wp] if np.isfinite(wp) else []
    for w0 in starts:
        r = so.minimize_scalar(lambda lw: -sig(np.exp(lw)),
                               bounds=(np.log(w0) - 0.1, np.log(w0) + 0.1),
                               method="bounded", options={"xatol": 1e-7})
        wk, vk = float(np.exp(r.x)), -float(r.fun)
        if vk > (1 - rel) * h and (not cand or np.min(np.abs(np.log(
                wk / np.maximum(np.array(cand), 1e-12)))) > 1e-4):
            cand.append(wk)
    vals, grads = [], []
    for wk in cand:
        sg, G = loop.sigma_grad(K, wk)
        vals.append(sg)
        grads.append(_at(G, entries))
    return h, np.array(vals), np.array(grads)


def _nonsmooth_corrector(loop, Kof, lam, thp, entries, iters, rel=0.05, peaks=None):
    """Descent of the true norm for a max of peaks (nonsmooth) at fixed lambda.

    Each iteration takes the least-norm element of the convex hull of the gradients of
    the near-active peaks (linearised to the norm: g_i + (h - sigma_i) weight, a small
    NNLS problem) as the descent direction, then an Armijo backtracking on the true
    norm. This is the steepest-descent step of the max function, which does not stall
    at a kink where two peaks are equal (where BFGS and plain gradient steps do).
    ``peaks`` replaces :func:`_active_peaks` (e.g. the peaks of several scenario loops,
    :mod:`pssynth.synthesis.algorithms.algorithm6_homotopy_multi`). Returns ``(th', norm,
    evaluations)``.
    """
    import scipy.optimize as so
    peaks = peaks or _active_peaks
    th = np.asarray(thp, float)
    h, _, G = peaks(loop, Kof(lam, th), entries, rel)
    ev = 1
    if not np.isfinite(h) or G is None or not len(G) or th.size == 0:
        return th, h, ev
    t = 1e-2 * max(1.0, float(np.max(np.abs(th))))
    for _ in range(iters):
        k = len(G)
        # min || sum a_i g_i || + the linearisation gaps, sum a = 1, a >= 0
        rho = 1e3 * max(1.0, float(np.max(np.abs(G))))
        Mq = np.vstack([G.T, rho * np.ones((1, k))])
        a, _ = so.nnls(Mq, np.r_[np.zeros(G.shape[1]), rho])
        a = a / max(a.sum(), 1e-300)
        d = -(G.T @ a)
        dn = float(np.linalg.norm(d))
        if dn < 1e-10:
            break
        ok = False
        while t * dn > 1e-10 * max(1.0, float(np.linalg.norm(th))):
            hn, _, Gn = peaks(loop, Kof(lam, th + t * d / dn), entries, rel)
            ev += 1
            if hn < h - 1e-4 * t * dn:
                ok = True
                break
            t *= 0.5
        if not ok:
            break
        dec = h - hn
        th, h, G = th + t * d / dn, hn, Gn
        t *= 2.0
        if dec < 1e-5 * h or G is None or not len(G):
            # no finite-frequency peak left to descend (the supremum is at infinity)
            break
    return th, h, ev


def _bfgs_corrector(loop, Kof, lam, thp, entries, iters, norm_grad=None):
    """Quasi-Newton (BFGS) descent of the true norm in the free entries at fixed lambda.

    The H-infinity norm is nonsmooth where peaks coalesce, but BFGS with a Wolfe line
    search is known to work well on such functions (the HIFOO approach); here it is
    scipy's (:func:`~pssynth.synthesis.algorithms._descent.bfgs_best`). Unstable trial
    points are given a large value, and the best point seen is returned (never worse
    than the start). ``norm_grad`` replaces :func:`_norm_grad`. Returns ``(th', norm,
    evaluations)``.
    """
    from pssynth.synthesis.algorithms._descent import bfgs_best
    norm_grad = norm_grad or _norm_grad
    x0 = np.asarray(thp, float)

    def f(x):
        return norm_grad(loop, Kof(lam, x), entries)

    h0, g0 = f(x0)
    stable = g0 is not None and np.isfinite(h0)
    if not stable or iters <= 0 or thp.size == 0:
        # no descent from an unstable start (its norm is inf), or none asked for
        return x0, (float(h0) if stable else float("inf")), 1
    x, h, n = bfgs_best(f, x0, iters, pull_back=True, gtol=1e-8)
    return x, h, n + 1


def _in_region_band(lam: np.ndarray, band) -> np.ndarray:
    """Mask of the oscillatory eigenvalues (Im > 0) that the damping region covers:
    all of them, or those with Im within ``band`` = (lo, hi) in rad/s."""
    osc = lam.imag > 1e-9
    if band is not None:
        osc &= (lam.imag >= band[0]) & (lam.imag <= band[1])
    return osc


def _sector_damping(A, shift: float = 0.0, band=None) -> float:
    """Least damping ratio of the oscillatory eigenvalues of A (within ``band``, rad/s,
    if given) measured from s = shift (1.0 when there is none)."""
    lam = np.linalg.eigvals(A)
    mu = lam[_in_region_band(lam, band)] - shift
    if mu.size == 0:
        return 1.0
    return float(np.min(-mu.real / np.abs(mu)))


def _sector_modes(loop: StaticLoop, K: np.ndarray, entries, shift: float, band=None):
    """The sector damping zeta = -x / |mu - s| of every oscillatory eigenvalue mu of
    A_cl (x + jy = mu - s, s = ``shift``; only those with Im mu within ``band``, rad/s,
    if given) and its gradient in the listed entries (first-order eigenvalue
    sensitivity, :meth:`StaticLoop.eig_sensitivities`;
    :func:`~pssynth.synthesis.norms.damping_sensitivities` of mu - s). Returns a list of
    (zeta, gradient) in eigenvalue order."""
    lam, a, b = loop.eig_sensitivities(K)
    rows = [r for r, _ in entries]
    cols = [c for _, c in entries]
    osc = np.flatnonzero(_in_region_band(lam, band))
    dmu = a[osc][:, rows] * b[cols][:, osc].T
    z, dz = damping_sensitivities(lam[osc] - shift, dmu)
    return list(zip(z, dz))


def _damping_penalty(loop: StaticLoop, K: np.ndarray, entries, zeta_min: float,
                     shift: float, band=None):
    """sum max(0, zeta_min - zeta_i)^2 over the oscillatory eigenvalues of A_cl (within
    ``band``, rad/s, if given) and its gradient in the listed entries
    (:func:`_sector_modes`)."""
    p, g = 0.0, np.zeros(len(entries))
    for z, dz in _sector_modes(loop, K, entries, shift, band):
        if z >= zeta_min:
            continue
        p += (zeta_min - z) ** 2
        g += -2.0 * (zeta_min - z) * dz
    return p, g


def _damping_polish(loop, Kof, thp, entries, iters, zeta_min, shift, gamma_max,
                    norm_grad=None, penalty=None):
    """The damping region at lambda = 1: the least ||T||_inf with the damping penalty at
    its tolerance, by scipy.

    First SLSQP on  min ||T||_inf  s.t.  penalty <= (1e-3 zeta_min)^2  (exact gradients:
    the peak singular value's, :func:`_norm_grad`, and the eigenvalue sensitivities',
    :func:`_damping_penalty`), at most ``iters`` iterations; its point is kept when it
    is stable, meets the region and has a norm below ``gamma_max``. Otherwise the exact
    penalty ||T||_inf + rho * penalty by BFGS
    (:func:`~pssynth.synthesis.algorithms._descent.bfgs_best`; unstable trial points and
    those above ``gamma_max`` pulled back), rho x4 per round while the region is not
    met. ``norm_grad`` and ``penalty`` replace :func:`_norm_grad` and
    :func:`_damping_penalty` (several scenario loops). Returns (th, norm, evals, rho),
    rho 0 when SLSQP met the region."""
    import warnings

    import scipy.optimize as so

    from pssynth.synthesis.algorithms._descent import bfgs_best
    norm_grad = norm_grad or _norm_grad
    penalty = penalty or _damping_penalty
    x = np.asarray(thp, float)
    h0, _ = norm_grad(loop, Kof(1.0, x), entries)
    if not np.isfinite(h0) or x.size == 0:
        return x, h0, 1, 0.0
    met = (1e-3 * zeta_min) ** 2
    rho = max(1.0, float(h0))
    if penalty(loop, Kof(1.0, x), entries, zeta_min, shift)[0] <= met:
        return x, float(h0), 2, rho
    n = {"ev": 2}

    def norm(xx):
        n["ev"] += 1
        hh, gr = norm_grad(loop, Kof(1.0, xx), entries)
        if not np.isfinite(hh):
            return float("inf"), None
        return float(hh), (np.zeros(len(entries)) if gr is None else gr)

    def pen(xx):
        return penalty(loop, Kof(1.0, xx), entries, zeta_min, shift)

    def slsqp_fun(xx):
        hh, gr = norm(xx)
        # an unstable trial point: a large value, the gradient back towards the start
        return (hh, gr) if gr is not None else (1e3 * (1.0 + h0), 1e3 * (xx - x))

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            region = {"type": "ineq", "fun": lambda xx: met - pen(xx)[0],
                      "jac": lambda xx: -pen(xx)[1]}
            r = so.minimize(slsqp_fun, x, jac=True, method="SLSQP", constraints=[region],
                            options={"maxiter": int(iters)})
            xs = np.asarray(r.x, float)
        except (ValueError, np.linalg.LinAlgError, FloatingPointError):
            xs = x
    hs, gs = norm(xs)
    if gs is not None and hs < gamma_max and pen(xs)[0] <= met:
        return xs, hs, n["ev"], 0.0

    def obj(xx, rho_):
        hh, gr = norm(xx)
        if gr is None or not hh < gamma_max:
            return float("inf"), None
        p_, gp = pen(xx)
        return hh + rho_ * p_, gr + rho_ * gp

    h = float(h0)
    for _ in range(8):
        x, _, ev = bfgs_best(lambda xx, r_=rho: obj(xx, r_), x, int(iters), pull_back=True)
        n["ev"] += ev
        h = norm(x)[0]
        if pen(x)[0] <= met:
            break
        rho *= 4.0
    return x, h, n["ev"], rho


def _factor(d):
    """d = L R with L = U sqrt(S), R = sqrt(S) V' over d's nonzero singular values."""
    U, sv, Vt = np.linalg.svd(d)
    k = int(np.sum(sv > 1e-12 * max(sv[0], 1e-300))) if sv.size else 0
    k = max(k, 1)
    r = np.sqrt(sv[:k])
    return U[:, :k] * r, r[:, None] * Vt[:k]


def _robust_P(loop: StaticLoop, K, d, gamma, rho, delta, LR=None):
    """P~ certifying ||T_zw|| < gamma for every K + s d with |s| <= delta (an ARE).

    With d = L R (balanced factors), Young's inequality gives
    sym(U' s d V) <= U'L L'U / rho + rho s^2 V'R'R V, so the bounded real lemma of the
    loop augmented with the channel q -> B_u L q, D_zu L q (weight 1/sqrt(rho)) and the
    output p = R (C_y x + D_yw w) (weight delta sqrt(rho)), at unit level, implies
    Phi(K + s d, P~) < 0 at level gamma. Its stabilising Riccati solution is the least
    such P~: a certificate centred on the path direction d, so that the next fixed-P~
    K-step can move about delta along d (and more, with the free entries).
    """
    A, B, C, D = loop.closed(K)
    L, R = _factor(d) if LR is None else LR
    BuL, DzuL = loop.Bu @ L, loop.Dzu @ L
    sg, sr = 1.0 / np.sqrt(gamma), 1.0 / np.sqrt(rho)
    pw = delta * np.sqrt(rho)
    Ba = np.hstack([B * sg, BuL * sr])
    Ca = np.vstack([C * sg, (R @ loop.Cy) * pw])
    Da = np.block([[D * sg * sg, DzuL * sg * sr],
                   [(R @ loop.Dyw) * pw * sg, np.zeros((R.shape[0], L.shape[1]))]])
    P = brl_are(A, Ba, Ca, Da, 1.0 - 1e-6, 1.0 - 1e-6, eps=1e-9)
    if P is None:
        return None
    # the certificate is checked on the unperturbed loop in numpy
    if min_eig(-brl_matrix(A, B, C, D, P, gamma, gamma)) <= 0:
        return None
    return P


def _brl_cert(A, B, C, D, gamma, hinf, need=0.0):
    """A bounded-real certificate P~ for ||T|| < gamma with the largest margin found.

    First :func:`brl_certificate` (Riccati equations in the given coordinates); if its
    margin ``-max eig Phi`` is not above ``10 need``, the Riccati equations are solved
    again in diagonally balanced state coordinates (``docs/algorithms.md``, "Numerical
    conditioning": per-unit states and controller states of very different size
    make the unscaled equation return no stabilising solution near the peak) for a range
    of strictness terms, each P~ mapped back and Phi checked in the original
    coordinates. Returns ``(P, max eig Phi)`` (``(None, inf)`` if none).
    """
    import scipy.linalg as sla
    P, e = brl_certificate(A, B, C, D, gamma, gamma, hinf=hinf)
    if P is not None and -e > 10.0 * need:
        return P, e
    try:
        _, (sc, _) = sla.matrix_balance(A, permute=False, separate=True)
    except (ValueError, np.linalg.LinAlgError):
        return P, e
    Ti = 1.0 / sc                              # x = diag(sc) x_s
    As, Bs, Cs = (A * sc) * Ti[:, None], B * Ti[:, None], C * sc
    for f in (0.5, 0.25, 0.75):
        lev = hinf + f * (gamma - hinf)
        for eps in (1e-9, 1e-8, 1e-7, 1e-6, 3e-6, 1e-5, 1e-4, 1e-3):
            Ps = brl_are(As, Bs, Cs, D, lev, lev, eps=eps)
            if Ps is None:
                continue
            Pn = Ps * Ti[:, None] * Ti[None, :]
            en = -min_eig(-brl_matrix(A, B, C, D, Pn, gamma, gamma))
            if en < e:
                P, e = Pn, en
        if P is not None and -e > 10.0 * need:
            break
    return P, e


def _trial_step(loop, Kof, entries, lam, thp, theta_dir, lam1, gamma, iters, margin):
    """Secant predictor to lambda_1 and quasi-Newton corrector, certified or rejected.

    The point is accepted only if its closed loop, computed independently, has
    ||T_zw||_inf < gamma and a bounded-real certificate P~ (Riccati, then the BRL
    matrix checked in numpy) with Phi(K(lambda_1), P~) < -margin I: the pair (K_D, P~)
    satisfies steps (1) and (2) of the algorithm at lambda_1. Returns a dict with
    ``ok``, the point ``th``, its norm ``h``, ``P`` and the reason of a rejection
    (``fail`` = "level" when the norm is at or above gamma).
    """
    # secant predictor; if it leaves the stable set, the free entries kept, then scaled
    cands = [thp + (lam1 - lam) * theta_dir, thp]
    if lam > 0:
        cands.append(thp * (lam1 / lam))
    th, ev = cands[0], 0
    for c in cands:
        ev += 1
        if spectral_abscissa(loop.closed(Kof(lam1, c))[0]) < 0:
            th = c
            break
    th, hc, ev1 = _bfgs_corrector(loop, Kof, lam1, th, entries, iters)
    ev += ev1
    out = {"ok": False, "th": th, "h": hc, "evals": ev, "P": None, "fail": "",
           "reason": ""}
    if not np.isfinite(hc):
        out.update(fail="unstable", reason="no stabilising point found by the corrector")
        return out
    A, B, C, D = loop.closed(Kof(lam1, th))
    hn = hinf_norm((A, B, C, D))
    out["h"] = hn
    if not hn < gamma:
        out.update(fail="level", reason=f"norm {hn:.4g} >= level {gamma:.4g}")
        return out
    Pn, e = _brl_cert(A, B, C, D, gamma, hn, need=margin)
    if Pn is None or not -e > margin:
        out.update(fail="certificate", reason="no bounded-real certificate with margin")
        return out
    out.update(ok=True, P=Pn, P_norm=float(np.linalg.norm(Pn, 2)), margin=float(-e))
    return out


def _predictor(loop, P, KFm, K_fix, entries, gamma, lam, thp, lam_cap, margin):
    """Largest lambda <= lam_cap with Phi(K(lambda), P~) < -margin I (one LMI).

    K(lambda) = (1 - lambda) K_F + lambda K_D is bilinear in (lambda, K_D), but with
    the free entries written as th' = lambda theta it is affine in (lambda, th'):
    K = (1 - lambda) K_F + lambda K_fix + Z(th'). So one barrier solve with P~ fixed
    gives the furthest lambda this certificate reaches (Remark 5.10 without trial and
    error). Returns ``(lambda_max, th'_max, newton steps)``.
    """
    m = len(entries)
    A, B, C, D = loop.closed(KFm)
    Phi0 = brl_matrix(A, B, C, D, P, gamma, gamma)
    s = Phi0.shape[0]
    blk = LMIBlock(-Phi0 - margin * np.eye(s), name="brl (5.84)")
    U, V = loop.brl_UV(P, slice(None))
    for j, (r, c) in enumerate(entries):
        blk.add_rank2(j, -U[r], V[c])
    M = U.T @ (K_fix - KFm) @ V
    blk.add_dense(m, -(M + M.T))
    x0 = np.r_[thp, lam]
    if min_eig(blk.freeze().value(x0)) <= 0:
        return lam, thp, 0
    cvec = np.zeros(m + 1)
    cvec[m] = -1.0
    hi = np.full(m + 1, np.inf)
    hi[m] = lam_cap + 1e-12
    if not lam < hi[m]:
        return lam, thp, 0
    sc = max(1.0, float(np.max(np.abs(KFm))))
    res = solve_barrier(cvec, [blk], x0, upper=hi, reg=np.r_[np.full(m, 1e-10 / sc), 0.0],
                        gap_tol=1e-4 * max(lam_cap - lam, 1e-6))
    lm = float(min(res.x[m], lam_cap))
    return lm, res.x[:m], res.newton_steps


# ----------------------------------------------------------------------------- main

@dataclass(frozen=True)
class HomotopyOptions:
    """Options of :func:`homotopy_hinf` (Algorithm VI); every field can also be given to
    it by name.

    Parameters
    ----------
    gamma : float, optional
        Target level of ||T_zw||_inf; default ``gamma_factor`` x gamma*. The path
        starts with certificates at this level.
    gamma_factor : float
        Default target relative to the centralized optimum gamma*.
    gamma_max : float, optional
        Largest level the certificates may float up to when the path stalls at the
        current level (default: ``gamma`` if it is given, else ``max(gamma,
        GAMMA_CEILING gamma*)`` with GAMMA_CEILING = 100: the path stops on progress,
        not on a multiple of gamma*).
        The result's ``gamma`` is the level finally certified, at most ``gamma_max``.
    central_gamma : float, optional
        Level at which K_F is designed (default 1.2 gamma*: relaxed, so that its gains
        are moderate; raised if SB10AD fails there).
    reduce : bool
        Start from K_F reduced (balanced residualization) to the least order >= sum
        n_ci that keeps its norm within 5 % (so the path only changes the structure
        and the closed loop is smaller); ``False`` uses the full-order K_F of (5.90).
    step, min_step : float
        Initial cap on the homotopy step (doubled after a step that reached it) and the
        least step before the level is raised or the run stops (Remark 5.10).
    max_steps : int
        Maximum number of homotopy iterations.
    brl_margin : float
        The least margin -max eig Phi(K, P~) of the bounded-real inequality: imposed in
        the fixed-P~ K-step (``Phi < -brl_margin I``, the package's barrier method) and
        required of every certificate (a Riccati P~ checked in numpy). No SDP solver is
        involved, hence its own default :data:`~pssynth.synthesis.lmi.BRL_MARGIN`, far
        below the SDP margin of the other algorithms.
    filler_pole : float
        f in the decoupled -f I block of (5.90) (rad/s).
    realization : {"balanced", "channel", "as_is"}
        Coordinates of K_F: the homotopy keeps K_F's first n_c states in the
        decentralized part (balanced: states by decreasing Hankel singular value).
    backoff : float
        Fraction of the furthest certified lambda taken (keeps the new point inside
        the region of P~ so the next P-step has room).
    corrector_iters, polish_iters : int
        Quasi-Newton (BFGS) iterations on the true norm in the free entries at each
        step, and the iterations of the BFGS / nonsmooth (active-peak least-norm
        subgradient) polish at lambda = 1 (0 disables; the certificates never depend
        on them).
    k_step : {"corrector", "lmi"}
        ``"corrector"`` (default): each step is a secant predictor to lambda + dlambda
        and the BFGS corrector; the point is accepted only with an independent norm
        below the level and a bounded-real certificate P~ (Riccati, checked in numpy)
        for it, i.e. (K_D, P~) satisfies steps (1)-(2) at the new lambda. Rejected
        steps are halved down to ``trial_min_step``, then the level floats (if the
        norm binds) or the fixed-P~ LMI K-step below is used. ``"lmi"``: only the
        LMI steps of Algorithm VI (P-step, then the lambda-maximising K-step).
        Measured on two-area-weak (order 2): "corrector" reaches lambda = 1 in about
        25 s CPU, "lmi" stalls at lambda = 0.66.
    p_step : {"robust", "plain"}
        P-step of the LMI route: the Riccati P~ robust along the path direction, or the
        plain bounded-real certificate.
    trial_min_step : float
        Least predictor-corrector step before the LMI route is used.
    regularize : bool or "auto"
        Where the Riccati assumptions fail (D12 not of full column rank, D21 not of
        full row rank - e.g. D21 = 0 - or imaginary-axis zeros), the centralized start
        and gamma* come from the plant with the stated minimal regularisation of
        :func:`pssynth.synthesis.riccati.regularised_plant` (eps reported, with its
        estimated effect on gamma*, in ``settings["centralized"]``); the path and all
        certificates are on the original plant. ``False`` raises instead.
    polish_tol, polish_rounds : float, int
        The polish at lambda = 1 runs to a local optimum: rounds of (BFGS, nonsmooth,
        BFGS) are repeated until one lowers the norm by less than ``polish_tol``
        (relative), at most ``polish_rounds`` rounds. If the polished point has lost
        its bounded-real certificate numerically, the point is moved back towards the
        pre-polish one until it is certified again.
    zeta_min, zeta_shift : float
        Optional damping region for the final controller (a conic sector, the
        D-stability region of Chilali and Gahinet): every oscillatory closed-loop
        eigenvalue mu should satisfy -Re(mu - s) >= zeta_min |mu - s| with
        s = ``zeta_shift`` (use the shift of a shifted plant, so that the sector applies
        to the real loop). Enforced after the polish at lambda = 1 by a monotone descent
        of ||T||_inf + rho * sum max(0, zeta_min - zeta_i)^2 (rho x4 per round until the
        sector holds; the norm is kept below gamma_max); the result reports the least
        sector damping reached (``settings["damping_region"]``). 0 (default): no region.
    damping_band_rad_s : (float, float), optional
        The region covers only the oscillatory eigenvalues whose imaginary part lies in
        this band (rad/s), as the damping checks of the power side (0.05-4 Hz) do;
        None (default): every oscillatory eigenvalue.
    progress : callable, optional
        Called with each iteration's log entry (lambda, step, gamma, hinf, margin,
        P_norm, delta).
    raise_on_failure : bool
        Raise :class:`ConvergenceError` (lambda stalled) or :class:`InfeasibleError`
        (no centralized start, failed certificate) instead of returning a failed result.
    """

    gamma: float | None = None
    gamma_factor: float = 1.5
    gamma_max: float | None = None
    central_gamma: float | None = None
    reduce: bool = True
    step: float = 0.25
    min_step: float = 1e-4
    max_steps: int = 400
    brl_margin: float = BRL_MARGIN
    filler_pole: float = 1.0
    realization: str = "balanced"
    backoff: float = 0.8
    corrector_iters: int = 30
    polish_iters: int = 200
    k_step: str = "corrector"
    p_step: str = "robust"
    trial_min_step: float = 0.02
    regularize: bool | str = "auto"
    polish_tol: float = 1e-4
    polish_rounds: int = 20
    zeta_min: float = 0.0
    zeta_shift: float = 0.0
    damping_band_rad_s: tuple[float, float] | None = None
    progress: Callable[[dict], None] | None = None
    raise_on_failure: bool = True

    def check(self) -> None:
        """Raise :class:`SynthesisInputError` for a value out of range."""
        zm, zs = self.zeta_min, self.zeta_shift
        if not (np.isfinite(zm) and 0.0 <= zm < 1.0) or not np.isfinite(zs):
            raise SynthesisInputError(f"zeta_min: expected a damping ratio in [0, 1) and "
                                      f"a finite zeta_shift, got zeta_min = {zm!r}, "
                                      f"zeta_shift = {zs!r}", field="zeta_min",
                                      expected="[0, 1)", got=zm)
        b = self.damping_band_rad_s
        if b is not None and not (len(b) == 2 and np.all(np.isfinite(b))
                                  and 0.0 <= b[0] < b[1]):
            raise SynthesisInputError(f"damping_band_rad_s: expected (lo, hi) rad/s with "
                                      f"0 <= lo < hi, got {b!r}",
                                      field="damping_band_rad_s", expected="0 <= lo < hi",
                                      got=b)
        for name in ("gamma", "step", "min_step", "gamma_factor", "filler_pole",
                     "gamma_max", "backoff"):
            v = getattr(self, name)
            if v is not None and (not np.isfinite(v) or v <= 0):
                raise SynthesisInputError(f"{name}: expected a finite value > 0, got {v}",
                                          field=name, expected="> 0", got=v)
        for name, allowed in (("k_step", ("corrector", "lmi")),
                              ("p_step", ("robust", "plain")),
                              ("realization", ("balanced", "channel", "as_is"))):
            v = getattr(self, name)
            if v not in allowed:
                raise SynthesisInputError(f"{name}: expected one of {allowed}, got {v!r}",
                                          field=name, expected=allowed, got=v)

    def settings(self) -> dict:
        """The options as the result's ``settings`` record them."""
        skip = ("progress", "raise_on_failure")
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in skip}


def homotopy_options(options: HomotopyOptions | None = None, **overrides) -> HomotopyOptions:
    """``options`` (default :class:`HomotopyOptions`) with the named fields replaced;
    an unknown name raises :class:`~pssynth.errors.OptionError` listing the valid ones."""
    return with_overrides(HomotopyOptions, options, overrides, "homotopy_hinf")


@dataclass(frozen=True)
class _Start:
    """The centralized start of the path (step 0)."""

    gstar: float
    gamma: float
    gamma_max: float
    KF: StateSpaceController
    gcent: float
    order_full: int
    #: the norm ceiling of the damping polish and of the final level: ``gamma_max``
    #: when given, else max(gamma, 3 gamma*) (raised to just above the norm reached
    #: where the path floated beyond it)
    polish_ceiling: float = float("inf")

    def ceiling(self, h: float) -> float:
        """The polish ceiling, at least just above the norm ``h`` reached."""
        return max(self.polish_ceiling, 1.01 * float(h)) if np.isfinite(h) \
            else self.polish_ceiling


@dataclass
class _Path:
    """The homotopy's parametrisation (5.85)/(5.90) and its mutable state."""

    loop: StaticLoop
    KFm: np.ndarray
    K_fix: np.ndarray
    entries: list
    theta_F: np.ndarray
    lam: float = 0.0
    thp: np.ndarray | None = None
    h: float = float("inf")
    theta_dir: np.ndarray | None = None
    gpath: float = 0.0
    dlam: float = 0.0
    delta: float = 0.1
    stop: str = "max_steps"
    newton: int = 0
    evals: int = 0

    def Kof(self, lam, thp):
        """K(lambda) = (1 - lambda) K_F + lambda K_D(theta) (5.85)."""
        K = (1.0 - lam) * self.KFm + lam * self.K_fix
        for j, (r, c) in enumerate(self.entries):
            K[r, c] += thp[j]
        return K


class _Log:
    """The iteration log, timed from ``t0``, forwarded to ``progress``."""

    def __init__(self, t0: float, progress):
        self.t0, self.progress, self.entries = t0, progress, []

    def __call__(self, entry: dict) -> None:
        entry["time_s"] = time.perf_counter() - self.t0
        self.entries.append(entry)
        if self.progress:
            self.progress(entry)


def homotopy_hinf(gplant: GeneralizedPlant, orders: int | Sequence[int],
                  options: HomotopyOptions | None = None, **overrides) -> HomotopyResult:
    """Reduced-order decentralized H-infinity design by homotopy (Algorithm VI).

    Parameters
    ----------
    gplant : GeneralizedPlant
        Plant (5.79) with ``partition`` and D22 = 0. (A, B2) stabilisable and
        (C2, A) detectable; the other Riccati assumptions (D12 full column rank, D21
        full row rank, no imaginary-axis zeros) are regularised if they fail
        (``regularize``).
    orders : int or sequence of int
        Local controller orders n_ci (one per subsystem; 0 = static), sum <= n. A
        station with no measurements (p_i = 0) or no actuators (m_i = 0) gets no
        controller (its order is set to 0 and its gain is empty).
    options : HomotopyOptions, optional
        Every option of the algorithm (targets, step control, polish, damping region,
        progress callback); see :class:`HomotopyOptions`.
    **overrides
        Any field of :class:`HomotopyOptions` by name (``gamma_factor=2.0``,
        ``zeta_min=0.05``, ...), replacing the value in ``options``.

    Returns
    -------
    HomotopyResult

    Notes
    -----
    Eqs. (5.79)-(5.83) plant and closed loop, (5.84) Theorem 5.5 (the BRL), (5.85)-(5.89)
    the homotopy, (5.90)-(5.91) the reduced-order embedding, Remark 5.10 the step
    control. Each iteration: (2) P-step, a P~ from the Riccati equation of the loop
    augmented with a perturbation channel along the path direction (it certifies the
    level for a whole segment of controllers, so it is centred where the next step
    goes); (1) K-step, one LMI in (lambda, lambda K_D) with P~ fixed that maximises
    lambda; then a descent of the true norm in the free entries (keeps the norm, and so
    the room for the next step, low). Every accepted point has an independently
    computed norm below the current level; the final design is certified on the
    reduced closed loop independently. The phases are :func:`_centralized_start`,
    :func:`_run_path` (:func:`_trial_route`, :func:`_lmi_route`),
    :func:`_polish_at_one`, :func:`_damping_phase` and :func:`_finish`.

    Examples
    --------
    >>> import numpy as np
    >>> from pssynth.synthesis.plant import GeneralizedPlant
    >>> g = GeneralizedPlant(A=[[-1.0, 0.5], [0.2, -2.0]], B1=[[1.0, 0, 0, 0], [0, 1.0, 0, 0]],
    ...                      B2=np.eye(2), C1=np.vstack([np.eye(2), np.zeros((2, 2))]),
    ...                      C2=np.eye(2), D12=np.vstack([np.zeros((2, 2)), 0.5 * np.eye(2)]),
    ...                      D21=np.hstack([np.zeros((2, 2)), 0.1 * np.eye(2)]),
    ...                      partition=((1, 1, 1), (1, 1, 1)))
    >>> r = homotopy_hinf(g, [1, 0])
    >>> r.success, r.lambda_reached, r.hinf_norm < r.gamma
    (True, 1.0, True)
    """
    t0 = time.perf_counter()
    opts = homotopy_options(options, **overrides)
    g = gplant
    require_continuous(g, "homotopy_hinf")
    orders = _validate(g, orders)
    opts.check()
    settings = {"orders": list(orders), **opts.settings()}
    timings = {"compile_s": 0.0}
    start = _centralized_start(g, orders, opts, settings, timings)
    n = start.KF.order
    entries, K_fix = _decentralized_pattern(g, orders, n, opts.filler_pole)
    KFm = _pack(start.KF, n, g.nu, g.ny)
    path = _Path(loop=_augmented(g, n), KFm=KFm, K_fix=K_fix, entries=entries,
                 theta_F=np.array([KFm[r, c] for (r, c) in entries]))
    log = _Log(t0, opts.progress)
    log({"k": 0, "lambda": 0.0, "step": 0.0, "gamma": float(start.gamma),
         "hinf": start.gcent, "accepted": True, "start_order": n,
         "central_order": start.order_full})
    th_start = time.perf_counter()
    _run_path(path, start, opts, log)
    timings["homotopy_s"] = time.perf_counter() - th_start
    if path.lam >= 1.0 and opts.polish_iters:
        _polish_at_one(path, start, opts, log, timings)
    if path.lam >= 1.0 and opts.zeta_min > 0.0:
        _damping_phase(path, start, opts, log, timings, settings)
    timings["norm_evaluations"] = path.evals
    lam, thp = path.lam, path.thp
    KD = path.Kof(1.0, thp) if lam >= 1.0 else K_fix + 0.0
    if lam < 1.0:
        for j, (r, c) in enumerate(entries):
            KD[r, c] = thp[j] / lam if lam > 0 else path.theta_F[j]
    ctrl = _extract(g, orders, n, KD)
    gam_final = path.gpath
    if lam >= 1.0 and np.isfinite(path.h):
        gam_final = _final_level(path.h, start)
    settings["gamma_max"] = start.ceiling(path.h)
    settings["path_gamma_ceiling"] = start.gamma_max
    return _finish(g, ctrl, orders, gam_final, start, path, settings, log.entries,
                   timings, t0, opts)


def _centralized_start(g, orders, opts: HomotopyOptions, settings, timings) -> _Start:
    """Step 0: gamma* (verified Riccati bisection), the target levels, and the
    centralized controller K_F (SB10FD/SB10AD at a relaxed level, verified), reduced
    and brought into the chosen coordinates."""
    tc = time.perf_counter()
    from pssynth.synthesis.riccati import _require_slycot, riccati_optimum
    _require_slycot("Algorithm VI (its centralized start)")
    ropt = riccati_optimum(g, rtol=1e-4, regularize=opts.regularize,
                           routine="homotopy_hinf")
    gstar = ropt.gamma_star
    settings["centralized"] = ropt.report()
    if ropt.regularisation:
        _log.info("homotopy_hinf: Riccati assumptions fail (%s); centralized start from "
                  "the plant regularised with eps = %.3g, gamma* estimate %.6g (effect of "
                  "eps on gamma* about %s)",
                  "; ".join(ropt.regularisation["conditions_failed"]),
                  ropt.regularisation["eps"], gstar, ropt.regularisation["gamma_effect"])
    timings["gamma_star_s"] = time.perf_counter() - tc
    gamma = opts.gamma if opts.gamma is not None else opts.gamma_factor * gstar
    if gamma <= gstar * (1 + 1e-6):
        raise InfeasibleError(f"homotopy_hinf: gamma = {gamma:.4g} is not above the "
                              f"centralized optimum gamma* = {gstar:.4g}; no controller "
                              "(decentralized or not) reaches it", status="gamma < gamma*",
                              binding="gamma")
    gamma_max = opts.gamma_max
    polish = (float(gamma_max) if gamma_max is not None else
              (gamma if opts.gamma is not None else max(gamma, 3.0 * gstar)))
    if gamma_max is None:
        # no fixed multiple of gamma* as the stop: the level floats (x1.25 per stall)
        # as far as the path makes progress (min_step, max_steps); 100 gamma* only
        # keeps the certificates' Riccati data finite. Measured on a random unstable
        # 2-station plant: the static decentralized optimum is 4.26 gamma*, beyond the
        # former 3 gamma* ceiling, where the path stalled at lambda = 0.33.
        gamma_max = gamma if opts.gamma is not None else max(gamma, GAMMA_CEILING * gstar)
    gamma_max = max(float(gamma_max), float(gamma))
    tc = time.perf_counter()
    KF, gcent = None, float("inf")
    # the level is set relative to the optimum of the plant the formulas are applied to
    gdes = ropt.regularisation.get("gamma_star_eps", gstar) if ropt.regularisation \
        else gstar
    gF = opts.central_gamma or 1.2 * gdes
    for lev in (gF, 1.5 * gF, 2.0 * gF, 4.0 * gF):
        KF, gcent = centralized_hinf(g, lev, design=ropt.plant)
        if KF is not None and gcent < gamma:
            break
        KF = None
    if KF is None and ropt.controller is not None and ropt.hinf_norm < gamma:
        KF, gcent = ropt.controller, ropt.hinf_norm    # the verified near-optimal one
    if KF is None:
        raise InfeasibleError(f"homotopy_hinf: SB10FD/SB10AD gave no verified "
                              f"centralized controller with norm below gamma = "
                              f"{gamma:.4g} (levels {gF:.4g} .. {4 * gF:.4g})",
                              status="riccati", binding="centralized start")
    order_full = KF.order
    if opts.reduce:
        KF, gcent = _reduced_start(g, KF, sum(orders), gcent, gamma)
    if opts.realization == "balanced":
        KF = _balanced(KF)
    elif opts.realization == "channel":
        KF = _channel_coordinates(KF, g, orders)
    timings["central_s"] = time.perf_counter() - tc
    return _Start(gstar=gstar, gamma=float(gamma), gamma_max=gamma_max, KF=KF,
                  gcent=gcent, order_full=order_full,
                  polish_ceiling=max(float(polish), float(gamma)))


def _run_path(path: _Path, start: _Start, opts: HomotopyOptions, log: _Log) -> None:
    """Steps (1)-(2) from lambda = 0 until lambda = 1, a stall or ``max_steps``: the
    certified predictor-corrector step where it succeeds, the LMI steps of Algorithm VI
    otherwise; the level floats up to gamma_max where it binds (Remark 5.10)."""
    path.thp, path.h = np.zeros(len(path.entries)), start.gcent
    path.theta_dir = path.theta_F.copy()
    path.gpath, path.dlam = float(start.gamma), float(min(opts.step, 1.0))
    use_trial = opts.k_step == "corrector"
    for k in range(1, opts.max_steps + 1):
        if use_trial and path.dlam >= opts.trial_min_step:
            verdict = _trial_route(path, start, opts, log, k)
            if verdict == "done":
                return
            if verdict == "next":
                continue
        verdict = _lmi_route(path, start, opts, log, k, use_trial)
        if verdict == "done":
            return


def _trial_route(path: _Path, start: _Start, opts: HomotopyOptions, log: _Log,
                 k: int) -> str:
    """One certified predictor-corrector step. Returns ``"done"`` (lambda = 1),
    ``"next"`` (go on with the next iteration) or ``"lmi"`` (use the LMI route now)."""
    lam, thp = path.lam, path.thp
    lam1 = min(1.0, lam + path.dlam)
    tr = _trial_step(path.loop, path.Kof, path.entries, lam, thp, path.theta_dir, lam1,
                     path.gpath, opts.corrector_iters, opts.brl_margin)
    path.evals += tr["evals"]
    entry = {"k": k, "route": "corrector", "gamma": path.gpath, "dlambda": path.dlam,
             "evals": tr["evals"]}
    if tr["ok"]:
        path.theta_dir = (tr["th"] - thp) / (lam1 - lam)
        entry.update({"lambda": lam1, "step": lam1 - lam, "hinf": tr["h"],
                      "accepted": True, "P_norm": tr["P_norm"], "margin": tr["margin"]})
        log(entry)
        path.lam, path.thp, path.h = lam1, tr["th"], tr["h"]
        path.dlam = min(1.0, 1.5 * path.dlam)
        if path.lam >= 1.0:
            path.stop = "lambda = 1 reached"
            return "done"
        return "next"
    entry.update({"lambda": lam, "hinf": path.h, "accepted": False,
                  "reason": tr["reason"], "trial_hinf": tr["h"]})
    log(entry)
    path.dlam *= 0.5
    if path.dlam >= opts.trial_min_step:
        return "next"
    if tr["fail"] == "level" and path.gpath < start.gamma_max * (1 - 1e-9):
        # the level binds (the corrector's norm is above it): let it float
        path.gpath = min(start.gamma_max, 1.25 * path.gpath)
        path.dlam = float(min(opts.step, 1.0))
        return "next"
    return "lmi"


def _lmi_p_step(path: _Path, opts: HomotopyOptions, K, d):
    """(2) P-step of the LMI route: the Riccati P~ robust along the path direction d
    (``p_step="robust"``), else the plain bounded-real certificate."""
    loop, gpath, h = path.loop, path.gpath, path.h
    A, B, C, D = loop.closed(K)
    P = None
    if opts.p_step == "robust":
        LR = _factor(d)
        tzq = hinf_norm((A, loop.Bu @ LR[0], C, loop.Dzu @ LR[0]))
        rho = 2.0 * tzq ** 2 / (gpath * max(1.0 - (h / gpath) ** 2, 1e-6)) + 1e-12
        for _ in range(24):
            P = _robust_P(loop, K, d, gpath, rho, path.delta, LR)
            if P is not None:
                break
            path.delta *= 0.5
    if P is None:
        # the plain certificate (also the fallback of an ill-conditioned robust ARE)
        P, _ = brl_certificate(A, B, C, D, gpath, gpath, hinf=h)
        path.delta = 1e-3
    return P


def _lmi_route(path: _Path, start: _Start, opts: HomotopyOptions, log: _Log, k: int,
               use_trial: bool) -> str:
    """The LMI steps of Algorithm VI: (2) P-step, (1) the lambda-maximising K-step with
    P~ fixed, then the corrector. Returns ``"done"`` (lambda = 1 or a stall) or
    ``"next"``."""
    loop, lam, thp, gpath, dlam = path.loop, path.lam, path.thp, path.gpath, path.dlam
    K = path.Kof(lam, thp)
    KD_dir = path.K_fix.copy()
    for j, (r, c) in enumerate(path.entries):
        KD_dir[r, c] = path.theta_dir[j]
    P = _lmi_p_step(path, opts, K, KD_dir - path.KFm)
    A, B, C, D = loop.closed(K)
    entry = {"k": k, "route": "lmi", "lambda": lam, "gamma": gpath, "hinf": path.h,
             "delta": path.delta, "accepted": False}
    lmax, thp_max, ns = lam, thp, 0
    cap = min(1.0, lam + (dlam if not use_trial else max(dlam, opts.trial_min_step)))
    if P is not None:
        entry["P_norm"] = float(np.linalg.norm(P, 2))
        entry["margin"] = float(min_eig(-brl_matrix(A, B, C, D, P, gpath, gpath)))
        lmax, thp_max, ns = _predictor(loop, P, path.KFm, path.K_fix, path.entries,
                                       gpath, lam, thp, cap, opts.brl_margin)
        path.newton += ns
    # the bound lambda <= cap is active when the barrier ends within its gap of cap
    hit_cap = P is not None and lmax >= cap - 2e-3 * (cap - lam)
    if lmax - lam < opts.min_step and not hit_cap:
        log(entry)
        if gpath < start.gamma_max * (1 - 1e-9):
            path.gpath = min(start.gamma_max, 1.25 * gpath)   # let the level float
            path.delta = 0.1
            path.dlam = float(min(opts.step, 1.0))
            return "next"
        path.stop = (f"lambda stalled at {lam:.4g}: the fixed-P~ K-step gained "
                     f"{lmax - lam:.2g} < min_step = {opts.min_step} at the largest level "
                     f"gamma_max = {start.gamma_max:.4g} (true norm {path.h:.4g}"
                     + ("" if P is not None else "; no P~ found") + ")")
        return "done"
    b = 1.0 if hit_cap else opts.backoff
    # at the cap 1 the point is moved onto lambda = 1 (checked independently below)
    lam1 = (1.0 if cap >= 1.0 else lmax) if hit_cap else lam + b * (lmax - lam)
    thp1 = thp + b * (thp_max - thp)
    h1 = hinf_norm(loop.closed(path.Kof(lam1, thp1)))
    if not h1 < gpath:
        # cannot happen if the LMI holds; treat as a failed step
        path.dlam = max(0.5 * dlam, opts.min_step)
        entry["reason"] = f"norm {h1:.4g} >= level {gpath:.4g} after the K-step"
        log(entry)
        return "next"
    if opts.corrector_iters:
        thp1, h1, ev = _bfgs_corrector(loop, path.Kof, lam1, thp1, path.entries,
                                       opts.corrector_iters)
        path.evals += ev
    if lam1 > lam:
        path.theta_dir = (thp1 - thp) / (lam1 - lam)   # secant of the path
    entry.update({"lambda": lam1, "step": lam1 - lam, "dlambda": dlam, "hinf": h1,
                  "accepted": True, "newton": ns})
    log(entry)
    dl = lam1 - lam
    path.lam, path.thp, path.h = lam1, thp1, h1
    if use_trial:
        path.dlam = 2.0 * opts.trial_min_step
    else:
        path.dlam = min(1.0, 2.0 * dlam) if hit_cap else min(1.0, max(2.0 * dl,
                                                                      opts.min_step))
    path.delta *= 2.0
    if path.lam >= 1.0:
        path.stop = "lambda = 1 reached"
        return "done"
    return "next"


def _final_level(hh: float, start: _Start) -> float:
    """The level finally certified: the target if met, else just above the norm."""
    if hh < start.gamma * (1 - 1e-6):
        return float(start.gamma)
    return min(1.01 * hh, 0.5 * (hh + start.ceiling(hh)))


def _certifiable(path: _Path, start: _Start, margin: float, th):
    """(certified with the margin at lambda = 1, norm) for the free entries th."""
    A_, B_, C_, D_ = path.loop.closed(path.Kof(1.0, th))
    hh = hinf_norm((A_, B_, C_, D_))
    if not np.isfinite(hh):
        return False, hh
    P_, e_ = _brl_cert(A_, B_, C_, D_, _final_level(hh, start), hh, need=margin)
    return P_ is not None and -e_ >= margin, hh


def _polish_at_one(path: _Path, start: _Start, opts: HomotopyOptions, log: _Log,
                   timings: dict) -> None:
    """Polish to a local optimum of the true norm at lambda = 1: rounds of BFGS /
    nonsmooth (active-peak) / BFGS until a round gains less than ``polish_tol``
    (relative); back along the segment to the pre-polish point if the polished point
    lost its bounded-real certificate numerically."""
    tp = time.perf_counter()
    loop, Kof, entries, iters = path.loop, path.Kof, path.entries, opts.polish_iters
    h_before, h, thp = path.h, path.h, path.thp
    th_pre, rounds = thp.copy(), 0
    for rounds in range(1, max(1, int(opts.polish_rounds)) + 1):
        h_round = h
        thp, h, ev = _bfgs_corrector(loop, Kof, 1.0, thp, entries, iters)
        path.evals += ev
        thp, h, ev = _nonsmooth_corrector(loop, Kof, 1.0, thp, entries, iters)
        path.evals += ev
        thp, h, ev = _bfgs_corrector(loop, Kof, 1.0, thp, entries, iters)
        path.evals += ev
        if not h < h_round * (1 - opts.polish_tol):
            break
    # the polish may run to a point (e.g. ever higher gains where D21 = 0) whose
    # bounded-real certificate is numerically lost: go back along the segment to
    # the pre-polish point until a certificate is found
    ok_cert, _ = _certifiable(path, start, opts.brl_margin, thp)
    back = 0.0
    if not ok_cert:
        for t in (0.5, 0.75, 0.9, 1.0):
            tht = thp + t * (th_pre - thp)
            ok_t, h_t = _certifiable(path, start, opts.brl_margin, tht)
            if ok_t:
                thp, h, back = tht, h_t, t
                break
    path.thp, path.h = thp, h
    timings["polish_s"] = time.perf_counter() - tp
    log({"k": len(log.entries), "route": "polish", "lambda": 1.0, "gamma": path.gpath,
         "hinf": float(h), "hinf_before": float(h_before), "accepted": True,
         "rounds": rounds, "backtracked": back})


def _damping_phase(path: _Path, start: _Start, opts: HomotopyOptions, log: _Log,
                   timings: dict, settings: dict) -> None:
    """The optional damping region at lambda = 1 (:func:`_damping_polish`), its least
    sector damping before and after recorded in ``settings["damping_region"]``."""
    tp = time.perf_counter()
    loop, Kof = path.loop, path.Kof
    zeta_min, zeta_shift, band = opts.zeta_min, opts.zeta_shift, opts.damping_band_rad_s
    z0 = _sector_damping(loop.closed(Kof(1.0, path.thp))[0], zeta_shift, band)
    thp, h, ev, rho = _damping_polish(loop, Kof, path.thp, path.entries,
                                      max(opts.polish_iters, 50), zeta_min, zeta_shift,
                                      start.ceiling(path.h),
                                      penalty=functools.partial(_damping_penalty,
                                                                band=band))
    path.thp, path.h = thp, h
    path.evals += ev
    z1 = _sector_damping(loop.closed(Kof(1.0, thp))[0], zeta_shift, band)
    timings["damping_polish_s"] = time.perf_counter() - tp
    settings["damping_region"] = {"zeta_min": zeta_min, "shift": zeta_shift,
                                  "band_rad_s": None if band is None else list(band),
                                  "least_zeta_before": z0, "least_zeta": z1,
                                  "met": bool(z1 >= zeta_min * (1 - 1e-3)), "rho": rho}
    log({"k": len(log.entries), "route": "damping region", "lambda": 1.0,
         "gamma": path.gpath, "hinf": float(h), "least_zeta_before": z0,
         "least_zeta": z1, "accepted": True})


def _finish(g, ctrl, orders, gamma, start: _Start, path: _Path, settings, log, timings,
            t0, opts: HomotopyOptions):
    """The independent certificate of the final decentralized loop and the result."""
    gstar, gcent, lam, stop = start.gstar, start.gcent, path.lam, path.stop
    margin, newton = opts.brl_margin, path.newton
    raise_on_failure, gamma_path = opts.raise_on_failure, path.gpath
    reasons = []
    A, B, C, D = closed_loop(g, ctrl.to_full())
    eigs = np.linalg.eigvals(A)
    sa = float(np.max(eigs.real))
    osc = np.abs(eigs.imag) > 1e-9
    zeta = float(np.min(-eigs.real[osc] / np.abs(eigs[osc]))) if np.any(osc) else 1.0
    hn = hinf_norm((A, B, C, D))
    lmi = {}
    ok = lam >= 1.0
    if not ok:
        reasons.append(f"homotopy stopped at lambda = {lam:.4g} ({stop})")
    if not sa < 0:
        reasons.append(f"closed loop unstable: spectral abscissa {sa:.4g}")
        ok = False
    elif not hn < gamma:
        reasons.append(f"||T_zw||_inf = {hn:.6g} >= gamma = {gamma:.6g}")
        ok = False
    else:
        P, e = _brl_cert(A, B, C, D, gamma, hn, need=margin)
        if P is None or -e < margin:
            reasons.append("no bounded-real certificate with the required margin")
            ok = False
        else:
            lmi["brl (5.84)"] = -e
            lmi["P > 0"] = min_eig(P)
    if hn < gstar * (1 - 1e-3):
        reasons.append(f"note: norm {hn:.4g} below gamma* {gstar:.4g} (gamma* is only "
                       "accurate to the bisection tolerance)")
    cert = Certificate(certified=ok, reasons=tuple(reasons), spectral_abscissa=sa,
                       min_damping=zeta, hinf_norm=hn, lmi_min_eigs=lmi, margin=margin,
                       details={"gamma": gamma, "gamma_star": gstar,
                                "gamma_path": gamma_path,
                                "orders": list(orders),
                                "unstable_local": [i for i, k in enumerate(ctrl.local)
                                                   if not k.is_stable]})
    timings["total_s"] = time.perf_counter() - t0
    timings["solve_s"] = timings.get("homotopy_s", 0.0)
    msg = (f"lambda = 1: decentralized ||T_zw||_inf = {hn:.4g} < gamma = {gamma:.4g} "
           f"({hn / gstar:.3g} x gamma*)" if ok else "failed: " + cert.summary())
    res = HomotopyResult(
        algorithm="homotopy Hinf (Algorithm VI, Sec. 5.5)", controller=ctrl, gamma=gamma,
        bounds={"gamma_star": gstar}, solver={"name": "SB10FD/SB10AD (verified) + barrier "
                                              "K-steps + ARE P-steps",
                                              "newton_steps": newton},
        iterations=tuple(log), timings=timings, certificate=cert, settings=settings,
        versions=package_versions(), success=ok, message=msg, lambda_reached=float(lam),
        gamma_star=gstar, gamma_central=gcent, hinf_norm=hn,
        ratio=float(hn / gstar), orders=tuple(orders), closed_loop_eigs=eigs,
        stop_reason=stop, gamma_path=gamma_path)
    if not ok and raise_on_failure:
        if lam < 1.0:
            raise ConvergenceError(f"homotopy_hinf: {stop}; raise gamma, raise the "
                                   "orders or lower min_step", partial=res)
        raise InfeasibleError(f"homotopy_hinf: certificate failed: {cert.summary()}",
                              status="certificate", binding="gamma", partial=res)
    return res
