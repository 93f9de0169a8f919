"""Algorithm VI: homotopy from a centralized to a reduced-order decentralized
H-infinity controller (Section 5.5 of the dissertation).

Plant (5.79): a :class:`GeneralizedPlant` with a ``partition`` ((n_i, m_i, p_i), ...)
and D22 = 0. The controller parameter of order n_c is the matrix
``K = [[A_c, B_c], [C_c, D_c]]`` acting as a static gain on the augmented plant
(states [x; x_c], measurements [x_c; y], controls [x_c'; u]).

0. A centralized full-order controller K_F with ||T_zw||_inf < gamma from SLICOT SB10AD
   in suboptimal mode (the Riccati formulas; bisection on the same routine gives the
   centralized optimum gamma*), checked on its closed loop, and P~_0 > 0 certifying it
   (bounded real lemma, from its Riccati equation).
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

The bounded real lemma is used in the symmetric form of the specification,
``[[A'P + PA, PB, C'], [B'P, -gamma I, D'], [C, D, -gamma I]] < 0``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from pssynth.errors import ConvergenceError, InfeasibleError, SynthesisInputError
from pssynth.synthesis._closedloop import (StaticLoop, brl_are, brl_certificate,
                                           brl_matrix, hinf_norm, spectral_abscissa)
from pssynth.synthesis._smalllmi import min_eig, solve_barrier
from pssynth.synthesis.plant import GeneralizedPlant
from pssynth.synthesis.results import (Certificate, DecentralizedController,
                                       StateSpaceController, SynthesisResult,
                                       package_versions)

__all__ = ["HomotopyResult", "homotopy_hinf", "centralized_hinf", "hinf_optimum"]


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
    """

    lambda_reached: float = 0.0
    gamma_star: float | None = None
    gamma_central: float | None = None
    hinf_norm: float | None = None
    ratio: float | None = None
    orders: tuple = ()
    closed_loop_eigs: np.ndarray | None = None
    stop_reason: str = ""


# ----------------------------------------------------------------------------- centralized

def _sb10ad(g: GeneralizedPlant, gamma: float):
    from slycot import sb10ad
    n, nw, nu, nz, ny = g.n, g.nw, g.nu, g.nz, g.ny
    out = sb10ad(n, nw + nu, nz + ny, nu, ny, float(gamma), np.array(g.A),
                 np.array(g.B), np.array(g.C), np.array(g.D), job=4)
    _, Ak, Bk, Ck, Dk = out[:5]
    return StateSpaceController(A=Ak, B=Bk, C=Ck, D=Dk, name="central")


def _closed_with(g: GeneralizedPlant, K: StateSpaceController):
    """Closed loop of the plant with u = K(s) y (D22 = 0)."""
    nc = K.order
    A = np.block([[g.A + g.B2 @ K.D @ g.C2, g.B2 @ K.C],
                  [K.B @ g.C2, K.A]]) if nc else g.A + g.B2 @ K.D @ g.C2
    B = np.vstack([g.B1 + g.B2 @ K.D @ g.D21, K.B @ g.D21]) if nc else \
        g.B1 + g.B2 @ K.D @ g.D21
    C = np.hstack([g.C1 + g.D12 @ K.D @ g.C2, g.D12 @ K.C]) if nc else \
        g.C1 + g.D12 @ K.D @ g.C2
    D = g.D11 + g.D12 @ K.D @ g.D21
    return A, B, C, D


def centralized_hinf(g: GeneralizedPlant, gamma: float):
    """Full-order centralized controller with ||T_zw|| < gamma (SB10AD, suboptimal).

    Returns ``(controller, closed-loop norm)`` or ``(None, inf)`` if SB10AD fails or its
    closed loop does not pass the independent check.
    """
    try:
        K = _sb10ad(g, gamma)
    except Exception:
        return None, float("inf")
    A, B, C, D = _closed_with(g, K)
    nrm = hinf_norm(A, B, C, D)
    if not nrm < gamma:
        return None, nrm
    return K, nrm


def hinf_optimum(g: GeneralizedPlant, *, rtol: float = 1e-3, gamma_hi=None) -> float:
    """Centralized optimum gamma* by bisection on SB10AD (suboptimal mode).

    Each trial level is accepted only if the controller's closed loop is stable with
    norm below the level (checked independently). Accuracy ``rtol`` (relative).
    """
    hi = gamma_hi or max(1.0, float(np.linalg.norm(g.D11, 2)) * 2 + 1e-3)
    for _ in range(60):
        K, nrm = centralized_hinf(g, hi)
        if K is not None:
            break
        hi *= 4.0
    else:
        raise InfeasibleError("hinf_optimum: SB10AD found no stabilising H-infinity "
                              "controller (check stabilisability/detectability and the "
                              "rank of D12, D21)", status="sb10ad", binding="plant")
    hi = min(hi, nrm * (1 + 1e-9))
    lo = max(float(np.linalg.norm(g.D11, 2)), 0.0)
    lo = max(lo, hi / 1e6)
    while hi - lo > rtol * hi:
        mid = np.sqrt(lo * hi) if lo > 0 else 0.5 * hi
        K, nrm = centralized_hinf(g, mid)
        if K is not None:
            hi = min(mid, nrm * (1 + 1e-9)) if nrm > lo else mid
        else:
            lo = mid
    return float(hi)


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
    """Balanced realization of a stable K (square-root method); K itself otherwise.

    The homotopy keeps the first n_c controller states of K_F's realization in the
    decentralized part; in balanced coordinates these are the states with the largest
    Hankel singular values.
    """
    import scipy.linalg as sla
    if K.order == 0 or spectral_abscissa(K.A) >= -1e-9:
        return K
    try:
        Wc = sla.solve_continuous_lyapunov(K.A, -K.B @ K.B.T)
        Wo = sla.solve_continuous_lyapunov(K.A.T, -K.C.T @ K.C)
        Lc = sla.cholesky(0.5 * (Wc + Wc.T) + 1e-14 * np.eye(K.order), lower=True)
        Lo = sla.cholesky(0.5 * (Wo + Wo.T) + 1e-14 * np.eye(K.order), lower=True)
        U, sv, Vt = np.linalg.svd(Lo.T @ Lc)
        S = np.diag(sv ** -0.5)
        T = S @ U.T @ Lo.T          # z = T x
        Ti = Lc @ Vt.T @ S
    except (np.linalg.LinAlgError, ValueError):
        return K
    if not np.all(np.isfinite(T)) or np.linalg.cond(T) > 1e10:
        return K
    return StateSpaceController(A=T @ K.A @ Ti, B=T @ K.B, C=K.C @ Ti, D=K.D,
                                name=K.name)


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
    if not isinstance(g, GeneralizedPlant):
        raise SynthesisInputError("gplant: expected a GeneralizedPlant, got "
                                  f"{type(g).__name__}", field="gplant",
                                  expected="GeneralizedPlant", got=type(g).__name__)
    if g.partition is None:
        raise SynthesisInputError("gplant.partition: expected ((n_i, m_i, p_i), ...), "
                                  "got None", field="partition", expected="partition",
                                  got=None)
    if np.any(g.D22 != 0):
        raise SynthesisInputError("D22: expected 0, got a nonzero matrix", field="D22",
                                  expected="zero", got="nonzero")
    N = len(g.partition)
    if np.isscalar(orders):
        orders = [int(orders)] * N
    orders = tuple(int(o) for o in orders)
    if len(orders) != N or min(orders) < 0 or sum(orders) > g.n:
        raise SynthesisInputError(
            f"orders: expected {N} non-negative controller orders with sum <= n = {g.n}, "
            f"got {orders}", field="orders", expected=f"{N} orders, sum <= {g.n}",
            got=orders)
    return orders


# ----------------------------------------------------------------------------- main

def _p_step(loop, K, gamma, hinf=None, light=False):
    A, B, C, D = loop.closed(K)
    if light:
        P, e = brl_certificate(A, B, C, D, gamma, gamma, hinf=hinf, levels=(0.5,),
                               eps_list=(1e-6, 1e-2))
    else:
        P, e = brl_certificate(A, B, C, D, gamma, gamma, hinf=hinf)
    return P, e


def homotopy_hinf(gplant: GeneralizedPlant, orders: int | Sequence[int], *,
                  gamma: float | None = None, gamma_factor: float = 1.5,
                  central_gamma: float | None = None, step: float = 0.1,
                  min_step: float = 1e-3, max_steps: int = 400, margin: float = 1e-7,
                  filler_pole: float = 1.0, realization: str = "balanced",
                  solver: str | None = None,
                  progress: Callable[[dict], None] | None = None,
                  raise_on_failure: bool = True) -> HomotopyResult:
    """Reduced-order decentralized H-infinity design by homotopy (Algorithm VI).

    Parameters
    ----------
    gplant : GeneralizedPlant
        Plant (5.79) with ``partition`` and D22 = 0; SB10AD's assumptions (D12 full
        column rank, D21 full row rank, no imaginary-axis zeros) must hold.
    orders : int or sequence of int
        Local controller orders n_ci (one per subsystem; 0 = static), sum <= n.
    gamma : float, optional
        Required ||T_zw||_inf < gamma. Default ``gamma_factor`` x gamma*.
    gamma_factor : float
        Default gamma relative to the centralized optimum gamma*.
    central_gamma : float, optional
        Level at which K_F is designed (default sqrt(gamma* gamma): between the
        optimum, where K_F's gains blow up, and gamma, where no room would be left).
    step, min_step : float
        Initial homotopy step and the least step before giving up (Remark 5.10).
    max_steps : int
        Maximum number of K-step attempts.
    margin : float
        Required margin ``max eig Phi < -margin`` of every accepted step.
    filler_pole : float
        f in the decoupled -f I block of (5.90) (rad/s).
    realization : {"balanced", "as_is"}
        Coordinates of K_F: the homotopy keeps K_F's first n_c states in the
        decentralized part, so the balanced realization (states by decreasing Hankel
        singular value; used when K_F is stable) is the default.
    solver : str, optional
        Unused (the K-steps use the built-in barrier method); kept for symmetry.
    progress : callable, optional
        Called with each step's log entry.
    raise_on_failure : bool
        Raise :class:`ConvergenceError` (lambda stalled) or :class:`InfeasibleError`
        (no centralized start, failed certificate) instead of returning a failed result.

    Returns
    -------
    HomotopyResult

    Notes
    -----
    Eqs. (5.79)-(5.83) plant and closed loop, (5.84) Theorem 5.5 (the BRL), (5.85)-(5.89)
    the homotopy, (5.90)-(5.91) the reduced-order embedding, Remark 5.10 the step
    control. Each accepted step satisfies Phi(K(lambda), P~) < 0 exactly as checked in
    numpy; the final design is certified on the reduced closed loop independently.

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
    g = gplant
    orders = _validate(g, orders)
    for name, v in (("gamma", gamma), ("step", step), ("min_step", min_step),
                    ("gamma_factor", gamma_factor), ("filler_pole", filler_pole)):
        if v is not None and (not np.isfinite(v) or v <= 0):
            raise SynthesisInputError(f"{name}: expected a finite value > 0, got {v}",
                                      field=name, expected="> 0", got=v)
    n, nu, ny = g.n, g.nu, g.ny
    settings = {"orders": list(orders), "gamma": gamma, "gamma_factor": gamma_factor,
                "central_gamma": central_gamma, "step": step, "min_step": min_step,
                "max_steps": max_steps, "margin": margin, "filler_pole": filler_pole,
                "realization": realization}
    timings = {"compile_s": 0.0}
    tc = time.perf_counter()
    gstar = hinf_optimum(g)
    timings["gamma_star_s"] = time.perf_counter() - tc
    if gamma is None:
        gamma = gamma_factor * gstar
    if gamma <= gstar * (1 + 1e-6):
        raise InfeasibleError(f"homotopy_hinf: gamma = {gamma:.4g} is not above the "
                              f"centralized optimum gamma* = {gstar:.4g}; no controller "
                              "(decentralized or not) reaches it", status="gamma < gamma*",
                              binding="gamma")
    gF = central_gamma or float(np.sqrt(gstar * gamma))
    gF = min(gF, gamma * (1 - 1e-6))
    tc = time.perf_counter()
    KF, gcent = centralized_hinf(g, gF)
    if KF is None:
        KF, gcent = centralized_hinf(g, 0.5 * (gF + gamma))
    if KF is None:
        raise InfeasibleError(f"homotopy_hinf: SB10AD gave no certified centralized "
                              f"controller at gamma = {gF:.4g}", status="sb10ad",
                              binding="centralized start")
    timings["central_s"] = time.perf_counter() - tc
    if realization == "balanced":
        KF = _balanced(KF)
    elif realization == "channel":
        KF = _channel_coordinates(KF, g, orders)
    elif realization != "as_is":
        raise SynthesisInputError(f"realization: expected 'balanced' or 'as_is', got "
                                  f"{realization!r}", field="realization",
                                  expected=("balanced", "as_is"), got=realization)
    loop = _augmented(g, n)
    KFm = _pack(KF, n, nu, ny)
    entries, K_fix = _decentralized_pattern(g, orders, n, filler_pole)
    m = len(entries)
    P, e = _p_step(loop, KFm, gamma, hinf=gcent)
    if P is None:
        raise InfeasibleError("homotopy_hinf: no bounded-real certificate P~_0 for the "
                              "centralized controller", status="P0", binding="P0")
    e_last = e
    log = [{"k": 0, "lambda": 0.0, "dlambda": 0.0, "max_eig_phi": e, "accepted": True,
            "hinf": gcent, "time_s": time.perf_counter() - t0}]
    if progress:
        progress(log[-1])
    lam, dlam = 0.0, float(step)
    theta = np.zeros(m)
    stop = "max_steps"
    th_start = time.perf_counter()
    newton = 0
    succ = 0
    for k in range(1, max_steps + 1):
        lam1 = min(1.0, lam + dlam)
        Kc = (1 - lam1) * KFm + lam1 * K_fix
        ents = [(r, c, j, lam1) for j, (r, c) in enumerate(entries)]
        blk = loop.brl_block(P, Kc, ents, slice(None), gamma, gamma, 0.0, margin=0.0,
                             t_index=m)
        # maximise s with -Phi - s I > 0  (t = -s)
        G0 = blk.freeze().value(np.r_[theta, 0.0])
        x0 = np.r_[theta, max(0.0, -min_eig(G0)) + 1e-3 * gamma]
        cvec = np.zeros(m + 1)
        cvec[m] = 1.0
        scale = 1e-8 / max(1.0, float(np.max(np.abs(KFm))))
        res = solve_barrier(cvec, [blk], x0, reg=np.r_[np.full(m, scale), 0.0],
                            gap_tol=1e-4 * gamma,
                            stop_when=lambda x: x[m] < -0.25 * gamma)
        newton += res.newton_steps
        th_new = res.x[:m]
        KD = K_fix.copy()
        for j, (r, c) in enumerate(entries):
            KD[r, c] = th_new[j]
        Klam = (1 - lam1) * KFm + lam1 * KD
        A, B, C, D = loop.closed(Klam)
        phi = -min_eig(-brl_matrix(A, B, C, D, P, gamma, gamma))
        ok = phi < -margin
        Pn = None
        if ok:
            hn = hinf_norm(A, B, C, D)
            Pn, en = _p_step(loop, Klam, gamma, hinf=hn)
            ok = Pn is not None
        entry = {"k": k, "lambda": lam1 if ok else lam, "dlambda": dlam, "max_eig_phi": phi,
                 "accepted": bool(ok), "newton": res.newton_steps,
                 "time_s": time.perf_counter() - t0}
        if ok:
            entry["hinf"] = hn
        log.append(entry)
        if progress:
            progress(entry)
        if ok:
            lam, theta, P, e_last = lam1, th_new, Pn, en
            succ += 1
            if lam >= 1.0:
                stop = "lambda = 1 reached"
                break
            if succ >= 2:
                dlam = min(step, 1.5 * dlam)
        else:
            succ = 0
            dlam *= 0.5
            if dlam < min_step:
                stop = (f"step below min_step = {min_step} at lambda = {lam:.4g} (last "
                        f"certificate P~: max eig Phi = {e_last:.3g}, ||P~|| = "
                        f"{np.linalg.norm(P, 2):.3g}, ||K_F||_max = "
                        f"{float(np.max(np.abs(KFm))):.3g}: the fixed-P~ K-step only "
                        "certifies a neighbourhood of size ~ margin / (||P~|| ||K_F - K_D||))")
                break
    timings["homotopy_s"] = time.perf_counter() - th_start
    KD = K_fix.copy()
    for j, (r, c) in enumerate(entries):
        KD[r, c] = theta[j]
    ctrl = _extract(g, orders, n, KD)
    return _finish(g, ctrl, orders, gamma, gstar, gcent, lam, stop, settings, log,
                   timings, t0, margin, newton, raise_on_failure)


def _finish(g, ctrl, orders, gamma, gstar, gcent, lam, stop, settings, log, timings, t0,
            margin, newton, raise_on_failure):
    reasons = []
    A, B, C, D = _closed_with(g, ctrl.to_full())
    eigs = np.linalg.eigvals(A)
    sa = float(np.max(eigs.real))
    osc = np.abs(eigs.imag) > 1e-9
    zeta = float(np.min(-eigs.real[osc] / np.abs(eigs[osc]))) if np.any(osc) else 1.0
    hn = hinf_norm(A, B, C, D)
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
        P, e = brl_certificate(A, B, C, D, gamma, gamma, hinf=hn)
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
                                "orders": list(orders),
                                "unstable_local": [i for i, k in enumerate(ctrl.local)
                                                   if not k.is_stable]})
    timings["total_s"] = time.perf_counter() - t0
    timings["solve_s"] = timings.get("homotopy_s", 0.0)
    msg = (f"lambda = 1: decentralized ||T_zw||_inf = {hn:.4g} < gamma = {gamma:.4g} "
           f"({hn / gstar:.3g} x gamma*)" if ok else "failed: " + cert.summary())
    res = HomotopyResult(
        algorithm="homotopy Hinf (Algorithm VI, Sec. 5.5)", controller=ctrl, gamma=gamma,
        bounds={"gamma_star": gstar}, solver={"name": "SB10AD + barrier K-steps + ARE "
                                              "P-steps", "newton_steps": newton},
        iterations=tuple(log), timings=timings, certificate=cert, settings=settings,
        versions=package_versions(), success=ok, message=msg, lambda_reached=float(lam),
        gamma_star=gstar, gamma_central=gcent, hinf_norm=hn,
        ratio=float(hn / gstar), orders=tuple(orders), closed_loop_eigs=eigs,
        stop_reason=stop)
    if not ok and raise_on_failure:
        if lam < 1.0:
            raise ConvergenceError(f"homotopy_hinf: {stop}; raise gamma, raise the "
                                   "orders or lower min_step", partial=res)
        raise InfeasibleError(f"homotopy_hinf: certificate failed: {cert.summary()}",
                              status="certificate", binding="gamma", partial=res)
    return res
