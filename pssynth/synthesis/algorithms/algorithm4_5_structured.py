"""Algorithms IV + V: structure-constrained decentralized H2/H-infinity design
(Section 5.4 of the dissertation).

Every local controller has a fixed structure (:mod:`pssynth.synthesis.structure`): a
known dynamic part that produces the extended measurement y~_i and a masked gain K~_i.
Appending the fixed parts to the plant (eqs. 5.56-5.59) turns the design into a
decentralized *static* output feedback u = K~ y~ with K~ = bd(K~_i) (5.60-5.61) on the
augmented plant; the closed loop is (5.62).

Channels
--------
``w = [w0; w1]``: the first ``n_w0`` columns of B1 (and of D11, D21) are the H2 channel
w0, the rest the H-infinity channel w1 (or give ``h2_channels`` / ``hinf_channels``
explicitly as column indices). The H2 norm is finite only if
D_cl0 = D10 + D12 K~ Dy0 = 0; the design enforces it as an equality on K~.

Method
------
The bounded real lemma is used as ``[[A'P+PA+2aP, PB1, C'], [B1'P, -g^2 I, D'],
[C, D, -I]] < 0`` so that the same P bounds the H2 norm: ||T_zw0||_2^2 <=
tr(B0' P B0) < tr(Y) (eqs. 5.71-5.74).

1. **Algorithm IV** (when the augmented plant has at most ``alg4_max_states`` states):
   eliminating K~ (elimination lemma) gives LMIs in P and Q (5.64, 5.65, 5.74) with
   [[P, I], [I, Q]] >= 0 (5.67); PQ = I is reached by the sequential linearisation
   min tr(P_k Q + Q_k P) + h2_weight tr(Y) with the exact line search (5.75-5.76).
2. **Algorithm V**: with P*, Y* fixed, the LMI in the masked, block-diagonal K~
   minimising tau with [[tau I, K~], [K~', I]] > 0 (least-norm gains, 5.77-5.78).
3. **Structure-keeping refinement** when Algorithm V is infeasible (elimination forgets
   the structure) or when Algorithm IV is skipped for size: alternate an exact P-step
   (the stabilising solution of the bounded-real Riccati equation, the least P for the
   fixed K~) with a K~-step (a small LMI with P fixed) in three phases: stabilise
   (Lyapunov shift), descend gamma to the target, then lower the H2 bound. Each phase
   is monotone. It starts from the best point that Algorithm V found. When the
   P-K alternation stalls while the true norm still decreases (the Riccati P-step is
   then tight in many directions; measured on the two-area PSS plants, where it stopped
   at K~ = 0), a descent on the independently computed norm (scipy's BFGS with a
   central-difference gradient) continues; the route is then
   ``"refinement + norm descent"`` and the log has ``phase = "norm descent"`` entries.

The result reports the route taken (``"algorithm V"``, ``"refinement"`` or
``"refinement + norm descent"``), the
independently computed ||T_zw1||_inf and ||T_zw0||_2 (SLICOT AB13DD and the Gramian),
closed-loop eigenvalues, the gains per subsystem (mask respected exactly: fixed entries
are never variables) and the recovered physical parameters.

K~-steps are solved by a dense log-det barrier method in the few gain variables
(:mod:`pssynth.synthesis._smalllmi`); Algorithm IV's LMIs in P and Q by cvxpy
(Clarabel by default), compiled once with ``cp.Parameter`` and re-solved.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Sequence

import numpy as np
import scipy.linalg as sla

from pssynth.errors import InfeasibleError, SynthesisInputError
from pssynth.options import with_overrides
from pssynth.synthesis._closedloop import (StaticLoop, brl_are, brl_certificate,
                                           lyap_shift_P, require_decentralized_plant)
from pssynth.synthesis._smalllmi import LMIBlock, min_eig, solve_barrier
from pssynth.synthesis.algorithms._decentral import binding_lmi
from pssynth.synthesis.lmi import DEFAULT_MARGIN, negdef, posdef, sym, sym_bmat
from pssynth.synthesis.norms import h2_norm, hinf_norm, spectral_abscissa
from pssynth.synthesis.plant import GeneralizedPlant, block_diag, require_continuous
from pssynth.synthesis.results import (Certificate, DecentralizedController,
                                       SynthesisResult, package_versions)
from pssynth.synthesis.structure import (FixedStructure, LocalStructure,
                                         lead_lag2_parameters, lead_lag_parameters,
                                         pid_parameters)

__all__ = ["StructuredResult", "structured_h2hinf", "augment_with_structure"]


@dataclass(frozen=True, eq=False)
class StructuredResult(SynthesisResult):
    """Result of :func:`structured_h2hinf` (fields beyond :class:`SynthesisResult`).

    Parameters
    ----------
    route : str
        ``"algorithm V"`` (least-norm gains with Algorithm IV's P*), ``"refinement"``
        (structure-keeping alternation), ``"refinement + norm descent"`` (the
        alternation, continued by a descent on the true norm) or ``"none"`` (failed).
    gains : tuple of ndarray
        K~_i per subsystem.
    parameters : tuple of dict
        Recovered physical parameters per subsystem (e.g. K, T1 for a lead-lag).
    hinf_norm : float
        ||T_zw1||_inf of the closed loop, computed independently (AB13DD).
    h2_norm : float or None
        ||T_zw0||_2 computed from the Gramian (None without an H2 channel).
    h2_bound : float or None
        sqrt(tr(B0' P B0)) with the certifying P (an upper bound of ``h2_norm``).
    closed_loop_eigs : ndarray
        Eigenvalues of the augmented closed loop.
    stop_reason : str
        Why the iterations stopped.
    """

    route: str = "none"
    gains: tuple = ()
    parameters: tuple = ()
    hinf_norm: float | None = None
    h2_norm: float | None = None
    h2_bound: float | None = None
    closed_loop_eigs: np.ndarray | None = None
    stop_reason: str = ""


# ----------------------------------------------------------------------------- set-up

def _channels(nw, n_w0, h2_channels, hinf_channels):
    if h2_channels is None and hinf_channels is None:
        if not 0 <= n_w0 <= nw:
            raise SynthesisInputError(f"n_w0: expected 0 <= n_w0 <= nw = {nw}, got {n_w0}",
                                      field="n_w0", expected=f"0..{nw}", got=n_w0)
        return np.arange(n_w0), np.arange(n_w0, nw)
    h2 = np.array([] if h2_channels is None else list(h2_channels), dtype=int)
    hi = (np.setdiff1d(np.arange(nw), h2) if hinf_channels is None
          else np.array(list(hinf_channels), dtype=int))
    for name, ch in (("h2_channels", h2), ("hinf_channels", hi)):
        if ch.size and (ch.min() < 0 or ch.max() >= nw):
            raise SynthesisInputError(f"{name}: expected column indices in 0..{nw - 1}, "
                                      f"got {ch.tolist()}", field=name,
                                      expected=f"0..{nw - 1}", got=ch.tolist())
    return h2, hi


def augment_with_structure(gplant: GeneralizedPlant, structure: FixedStructure
                           ) -> StaticLoop:
    """Append the fixed controller parts to the plant (eqs. 5.56-5.59).

    States are ordered [x; x_f] (all plant states, then all fixed-part states by
    subsystem). Requires D22 = 0.

    Returns
    -------
    StaticLoop
        The augmented plant for u = K~ y~.
    """
    AF, BF, CF, DF = structure.fixed_dynamics()
    g = gplant
    n, nf = g.n, AF.shape[0]
    A = np.block([[g.A, np.zeros((n, nf))], [BF @ g.C2, AF]])
    Bw = np.vstack([g.B1, BF @ g.D21])
    Bu = np.vstack([g.B2, np.zeros((nf, g.nu))])
    Cz = np.hstack([g.C1, np.zeros((g.nz, nf))])
    Cy = np.hstack([DF @ g.C2, CF])
    Dyw = DF @ g.D21
    return StaticLoop(A=A, Bw=Bw, Bu=Bu, Cz=Cz, Dzw=np.array(g.D11), Dzu=np.array(g.D12),
                      Cy=Cy, Dyw=Dyw)


def _no_controller(m_i: int, p_i: int) -> LocalStructure:
    """The empty local structure of a station without measurements or actuators."""
    return LocalStructure(A_f=np.zeros((0, 0)), B_f=np.zeros((0, p_i)),
                          C_f=np.zeros((0, 0)), D_f=np.zeros((0, p_i)),
                          mask=np.zeros((m_i, 0), bool), kind="none")


def _validate(gplant, structure):
    require_decentralized_plant(gplant)
    if isinstance(structure, LocalStructure):
        structure = FixedStructure.uniform(structure, len(gplant.partition))
    if not isinstance(structure, FixedStructure):
        structure = FixedStructure(tuple(structure))
    if structure.N != len(gplant.partition):
        raise SynthesisInputError(
            f"structure: expected {len(gplant.partition)} local structures (one per "
            f"subsystem), got {structure.N}", field="structure",
            expected=len(gplant.partition), got=structure.N)
    # a station with no measurement (p_i = 0) or no actuator (m_i = 0) gets no
    # controller, whatever structure was given for it
    loc = [(_no_controller(m_i, p_i) if (m_i == 0 or p_i == 0) else s)
           for s, (_, m_i, p_i) in zip(structure.local, gplant.partition)]
    if all(s.kind == "none" for s in loc):
        raise SynthesisInputError("gplant.partition: expected at least one station with "
                                  "both a measurement and an actuator, got none",
                                  field="partition", expected=">= 1 controlled station",
                                  got=gplant.partition)
    structure = FixedStructure(tuple(loc))
    for i, (s, (_, m_i, p_i)) in enumerate(zip(structure.local, gplant.partition)):
        if s.kind == "none":
            continue
        if s.n_in != p_i or s.n_out != m_i:
            raise SynthesisInputError(
                f"structure[{i}]: expected {p_i} measurements in and {m_i} controls out, "
                f"got {s.n_in} in and {s.n_out} out", field=f"structure[{i}]",
                expected=(m_i, p_i), got=(s.n_out, s.n_in))
        if s.n_free == 0:
            raise SynthesisInputError(f"structure[{i}]: expected at least one free gain, "
                                      "got an all-False mask", field=f"structure[{i}].mask",
                                      expected=">= 1 free entry", got=0)
    return structure


class _Gains:
    """Map between the vector of free gains theta and the block-diagonal K~."""

    def __init__(self, structure: FixedStructure):
        self.structure = structure
        self.K_const = block_diag([s.fixed_values for s in structure.local])
        lo_l, hi_l, rows, cols, owner = [], [], [], [], []
        r0 = c0 = 0
        for i, s in enumerate(structure.local):
            rr, cc = np.nonzero(s.mask)
            rows += list(rr + r0)
            cols += list(cc + c0)
            lo_l += list(s.lower[rr, cc])
            hi_l += list(s.upper[rr, cc])
            owner += [i] * len(rr)
            r0 += s.n_out
            c0 += s.n_ext
        self.rows, self.cols = np.array(rows, int), np.array(cols, int)
        self.lower, self.upper = np.array(lo_l, float), np.array(hi_l, float)
        self.owner = np.array(owner, int)
        self.m = len(rows)

    def K(self, theta) -> np.ndarray:
        K = np.array(self.K_const)
        K[self.rows, self.cols] += np.asarray(theta, float)[:self.m]
        return K

    def entries(self, offset=0):
        return [(int(a), int(b), offset + j, 1.0)
                for j, (a, b) in enumerate(zip(self.rows, self.cols))]

    def local(self, K) -> tuple:
        out, r0, c0 = [], 0, 0
        for s in self.structure.local:
            out.append(np.array(K[r0:r0 + s.n_out, c0:c0 + s.n_ext]))
            r0 += s.n_out
            c0 += s.n_ext
        return tuple(out)

    def start(self):
        """A strictly interior starting theta (0 projected into the bounds)."""
        th = np.zeros(self.m)
        for j in range(self.m):
            lo, hi = self.lower[j], self.upper[j]
            if th[j] <= lo or th[j] >= hi:
                th[j] = (0.5 * (lo + hi) if np.isfinite(lo) and np.isfinite(hi)
                         else (lo + 1.0 if np.isfinite(lo) else hi - 1.0))
        return th

    def project_inside(self, th, frac=1e-6):
        lo, hi = self.lower, self.upper
        span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
        return np.clip(th, lo + frac * span, hi - frac * span)


def _recover(structure, gains):
    out = []
    for s, K in zip(structure.local, gains):
        if s.kind == "lead_lag":
            out.append(lead_lag_parameters(K[0, 0], K[0, 1], s.params["T2_s"]))
        elif s.kind == "lead_lag2":
            out.append(lead_lag2_parameters(K[0, 0], K[0, 1], K[0, 2], s.params["T2_s"],
                                            s.params["T4_s"]))
        elif s.kind == "pid":
            out.append(pid_parameters(K[0], s.params["Tf_s"], s.params["integral"]))
        else:
            out.append({"K_tilde": K.tolist()})
    return tuple(out)


# ----------------------------------------------------------------------------- problem

class _Problem:
    """The augmented plant with its channels and the K~-step LMIs."""

    def __init__(self, loop: StaticLoop, gains: _Gains, h2, hi, alpha):
        self.loop, self.gains, self.h2, self.hi, self.alpha = loop, gains, h2, hi, alpha
        self.n = loop.n
        self.n0 = len(h2)
        # equality D10 + D12 K Dy0 = 0 on theta
        self.A_eq = None
        if self.n0:
            D10 = loop.Dzw[:, h2]
            Dy0 = loop.Dyw[:, h2]
            rhs = -(D10 + loop.Dzu @ gains.K_const @ Dy0).ravel()
            cols = [np.outer(loop.Dzu[:, a], Dy0[b, :]).ravel()
                    for a, b in zip(gains.rows, gains.cols)]
            Aeq = np.array(cols).T if cols else np.zeros((rhs.size, 0))
            if np.max(np.abs(rhs), initial=0) > 0 or np.any(Aeq):
                keep = np.any(np.abs(Aeq) > 0, axis=1) | (np.abs(rhs) > 0)
                Aeq, rhs = Aeq[keep], rhs[keep]
                sol, *_ = np.linalg.lstsq(Aeq, rhs, rcond=None)
                if np.max(np.abs(Aeq @ sol - rhs), initial=0) > 1e-9 * (1 + np.abs(rhs).max()):
                    raise SynthesisInputError(
                        "D11/D21: the H2 channel has a direct feedthrough D10 + D12 K~ Dy0 "
                        "that no gain of the given structure removes; the H2 norm would "
                        "be infinite. Move w0 to the H-infinity channel or filter it",
                        field="D11", expected="D_cl0 = 0 reachable", got="nonzero")
                self.A_eq, self.theta_p = Aeq, sol

    def closed(self, theta, cols):
        return self.loop.closed(self.gains.K(theta), cols)

    def acl(self, theta):
        return self.closed(theta, self.hi)[0] + self.alpha * np.eye(self.n)

    def hinf(self, theta):
        A, B, C, D = self.closed(theta, self.hi)
        return hinf_norm((A + self.alpha * np.eye(self.n), B, C, D))

    def h2norm(self, theta):
        if not self.n0:
            return None
        A, B, C, D = self.closed(theta, self.h2)
        return h2_norm((A, B, C, D))

    def feasible_theta(self, theta):
        """Project theta onto the equality (least change) and inside the bounds."""
        th = np.array(theta, float)
        if self.A_eq is not None:
            Aq = self.A_eq
            th = th - np.linalg.pinv(Aq) @ (Aq @ th - Aq @ self.theta_p)
        return self.gains.project_inside(th)

    def h2_block(self, theta_const_K, P, Y_index0, name="h2"):
        """Block [[Y, B_cl0'P], [P B_cl0, P]] > 0 with K = K_const + entries, Y variable
        (entries of Y start at ``Y_index0``) or fixed (``Y_index0`` an array)."""
        loop, n0, n = self.loop, self.n0, self.n
        B0 = loop.Bw[:, self.h2]
        Dy0 = loop.Dyw[:, self.h2]
        Bc = B0 + loop.Bu @ self.gains.K_const @ Dy0
        if isinstance(Y_index0, np.ndarray):
            Y0 = Y_index0
        else:
            Y0 = np.zeros((n0, n0))
        G0 = np.block([[Y0, Bc.T @ P], [P @ Bc, P]])
        blk = LMIBlock(G0, name=name)
        if np.any(Dy0):
            PBu = P @ loop.Bu
            for j, (a, b) in enumerate(zip(self.gains.rows, self.gains.cols)):
                u = np.r_[np.zeros(n0), PBu[:, a]]
                v = np.r_[Dy0[b, :], np.zeros(n)]
                if np.any(u) and np.any(v):
                    blk.add_rank2(j, u, v)
        if not isinstance(Y_index0, np.ndarray):
            k = Y_index0
            for r in range(n0):
                for c in range(r, n0):
                    E = np.zeros((n0 + n, n0 + n))
                    E[r, c] = E[c, r] = 1.0
                    blk.add_dense(k, E)
                    k += 1
        return blk

    def n_Y(self):
        return self.n0 * (self.n0 + 1) // 2

    def Y_from(self, x, k0):
        Y = np.zeros((self.n0, self.n0))
        k = k0
        for r in range(self.n0):
            for c in range(r, self.n0):
                Y[r, c] = Y[c, r] = x[k]
                k += 1
        return Y

    def Y_vec(self, Y):
        return np.array([Y[r, c] for r in range(self.n0) for c in range(r, self.n0)])


# ----------------------------------------------------------------------------- Alg IV

def _null(M, rows):
    if M.size == 0:
        return np.eye(rows)
    return sla.null_space(M)


def _alg4_constraints(prob: _Problem, gamma, margin, lyap_bound):
    """The eliminated LMIs (5.64), (5.65), the H2 bound (5.74) and the coupling (5.67)
    of Algorithm IV in P, Q (and Y), at the level gamma (a variable when None), as named
    LMIs built symmetric from their lower triangles.
    Returns (named LMIs, P, Q, Y or None, g)."""
    import cvxpy as cp
    L = prob.loop
    n, n0 = prob.n, prob.n0
    a = prob.alpha
    A = L.A
    B1 = L.Bw[:, prob.hi]
    D11 = L.Dzw[:, prob.hi]
    Dy1 = L.Dyw[:, prob.hi]
    nw1, nz = B1.shape[1], L.Cz.shape[0]
    NV = _null(np.hstack([L.Cy, Dy1]), n + nw1)
    W = _null(np.hstack([L.Bu.T, L.Dzu.T]), n + nz)
    NU = np.block([[W[:n], np.zeros((n, nw1))], [np.zeros((nw1, W.shape[1])),
                   np.eye(nw1)], [W[n:], np.zeros((nz, nw1))]])
    P = cp.Variable((n, n), symmetric=True)
    Q = cp.Variable((n, n), symmetric=True)
    g = cp.Variable(nonneg=True) if gamma is None else gamma ** 2
    In = np.eye(n)
    named = [posdef("Lyapunov P > 0 (5.67)", P, margin),
             posdef("Q > 0 (5.67)", Q, margin),
             posdef("P < lyap_bound I (numerical bound)", lyap_bound * In - P, 0.0),
             posdef("Q < lyap_bound I (numerical bound)", lyap_bound * In - Q, 0.0),
             posdef("coupling [[P, I], [I, Q]] >= 0 (5.67)", sym_bmat([[P], [In, Q]]),
                    0.0)]
    # (5.65) in P, null space of [Cy Dy1 0]
    if NV.shape[1]:
        M11 = sym_bmat([[A.T @ P + P @ A + 2 * a * P], [B1.T @ P, -g * np.eye(nw1)]])
        CD = np.hstack([L.Cz, D11])
        named.append(negdef("eliminated LMI in P (5.65)",
                            sym_bmat([[NV.T @ M11 @ NV], [CD @ NV, -np.eye(nz)]]), margin))
    # (5.64) in Q, null space of [Bu' 0 Dzu']
    if NU.shape[1]:
        MQ = sym_bmat([[A @ Q + Q @ A.T + 2 * a * Q], [B1.T, -g * np.eye(nw1)],
                       [L.Cz @ Q, D11, -np.eye(nz)]])
        named.append(negdef("eliminated LMI in Q (5.64)", sym(NU.T @ MQ @ NU), margin))
    Y = None
    if n0:
        B0 = L.Bw[:, prob.h2]
        Dy0 = L.Dyw[:, prob.h2]
        Y = cp.Variable((n0, n0), symmetric=True)
        NR = _null(Dy0, n0)
        NS = _null(L.Bu.T, n)
        if NR.shape[1]:
            named.append(posdef("H2 bound in P, Y (5.74)",
                                sym_bmat([[NR.T @ Y @ NR], [P @ B0 @ NR, P]]), margin))
        named.append(posdef("H2 bound in Q, Y (5.74)",
                            sym_bmat([[Y], [NS.T @ B0, NS.T @ Q @ NS]]), margin))
    return named, P, Q, Y, g


def _alg4_values(named, P, Q, Y, Pk, Qk, Yk) -> dict:
    """Each named LMI of Algorithm IV re-evaluated at the returned point (P*, Q*, Y*)
    (the line search's convex combination of solver points): name -> signed extreme
    eigenvalue, ``>= margin`` where it holds."""
    P.value, Q.value = sym(Pk), sym(Qk)
    if Y is not None:
        Y.value = sym(Yk)
    return {L_.name: L_.check() for L_ in named}


def _algorithm_iv(prob: _Problem, gamma, h2_weight, *, max_iter, tol, margin, solver,
                  lyap_bound, log, progress, lmis_out: dict | None = None):
    """Sequential linearisation of tr(PQ) (5.75-5.76); returns (P, Q, Y, gamma_full).
    ``lmis_out`` (at a given gamma) receives the named LMIs at the returned point."""
    import cvxpy as cp
    n = prob.n
    named, P, Q, Y, g = _alg4_constraints(prob, gamma, margin, lyap_bound)
    cons = [L_.constraint for L_ in named]
    kw = {"solver": solver or "CLARABEL"}
    gamma_full = None

    def solve(pr):
        """Solve; a solver crash counts as a failed solve (status 'solver_error')."""
        import warnings
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                pr.solve(**kw)
            return pr.status
        except cp.error.SolverError:
            return "solver_error"

    t0 = time.perf_counter()
    if gamma is None:
        pr = cp.Problem(cp.Minimize(g + 1e-6 * (cp.trace(P) + cp.trace(Q))), cons)
        st = solve(pr)
        if st not in ("optimal", "optimal_inaccurate") or g.value is None:
            worst = binding_lmi(named)
            raise InfeasibleError(f"Algorithm IV: least-gamma LMIs are {st}"
                                  + (f"; most violated: {worst}" if worst else ""),
                                  status=st, binding="elimination LMIs (5.64-5.65)")
        gamma_full = float(np.sqrt(g.value))
        return None, None, None, gamma_full
    trY = cp.trace(Y) if Y is not None else 0.0
    pr0 = cp.Problem(cp.Minimize(cp.trace(P) + cp.trace(Q) + h2_weight * trY), cons)
    st0 = solve(pr0)
    if st0 not in ("optimal", "optimal_inaccurate") or P.value is None:
        worst = binding_lmi(named)
        raise InfeasibleError(
            f"Algorithm IV: the eliminated LMIs (5.64), (5.65), (5.74), (5.67) are "
            f"{st0} at gamma = {gamma:.4g}"
            + (f" (most violated: {worst})" if worst else "")
            + "; even a full-order controller cannot reach it: raise gamma or lower "
            "alpha", status=st0,
            binding="gamma / alpha (elimination LMIs)")
    Pk, Qk = P.value.copy(), Q.value.copy()
    Yk = Y.value.copy() if Y is not None else np.zeros((0, 0))
    Pp = cp.Parameter((n, n), symmetric=True)
    Qp = cp.Parameter((n, n), symmetric=True)
    pr = cp.Problem(cp.Minimize(cp.trace(Pp @ Q) + cp.trace(Qp @ P) + h2_weight * trY),
                    cons)
    log.append({"phase": "alg IV", "iter": 0, "trPQ_minus_n": float(np.trace(Pk @ Qk) - n),
                "trY": float(np.trace(Yk)), "time_s": time.perf_counter() - t0})
    stop = "max_iter"
    prev = np.inf
    for k in range(1, max_iter + 1):
        Pp.value, Qp.value = 0.5 * (Pk + Pk.T), 0.5 * (Qk + Qk.T)
        st = solve(pr)
        if st not in ("optimal", "optimal_inaccurate") or P.value is None:
            stop = f"solver {st}"
            break
        dP, dQ = P.value - Pk, Q.value - Qk
        dY = (Y.value - Yk) if Y is not None else np.zeros((0, 0))
        qa = float(np.trace(dP @ dQ))
        qb = float(np.trace(dP @ Qk + Pk @ dQ)) + h2_weight * float(np.trace(dY))
        if qa > 0:
            t = float(np.clip(-qb / (2 * qa), 0.0, 1.0))
        else:
            t = 1.0 if qa + qb < 0 else 0.0
        Pk, Qk = Pk + t * dP, Qk + t * dQ
        if Y is not None:
            Yk = Yk + t * dY
        gap = float(np.trace(Pk @ Qk) - n)
        entry = {"phase": "alg IV", "iter": k, "trPQ_minus_n": gap, "t": t,
                 "trY": float(np.trace(Yk)), "status": pr.status,
                 "solve_s": float(pr.solver_stats.solve_time or 0.0),
                 "time_s": time.perf_counter() - t0}
        log.append(entry)
        if progress:
            progress(entry)
        obj = gap + h2_weight * float(np.trace(Yk))
        if gap < tol * n:
            stop = "tr(PQ) - n below tolerance"
            break
        if prev - obj < 1e-6 * max(1.0, abs(obj)):
            stop = "no progress"
            break
        prev = obj
    if lmis_out is not None:
        lmis_out.update(_alg4_values(named, P, Q, Y, Pk, Qk, Yk))
    return 0.5 * (Pk + Pk.T), 0.5 * (Qk + Qk.T), Yk, stop


# ----------------------------------------------------------------------------- Alg V

def _algorithm_v(prob: _Problem, P, Y, gamma, margin, log):
    """Least-norm structured K~ with P*, Y* fixed (5.77); returns (theta, feasible)."""
    G, m = prob.gains, prob.gains.m
    n0 = prob.n0
    # phase 1: min t  s.t.  -Phi - margin I + t I > 0,  H2 block + t I > 0
    it = m
    blocks = [prob.loop.brl_block(P, G.K_const, G.entries(), prob.hi, gamma ** 2, 1.0,
                                  prob.alpha, margin=margin, t_index=it)]
    if n0:
        hb = prob.h2_block(None, P, np.array(Y))
        hb.G0 = hb.G0 - margin * np.eye(hb.size)
        hb.add_dense(it, np.eye(hb.size))
        blocks.append(hb)
    th0 = prob.feasible_theta(G.start())
    x0 = np.r_[th0, 0.0]
    x0[it] = max(0.0, max(-min_eig(b.freeze().value(x0)) for b in blocks)) + 1.0
    c = np.zeros(m + 1)
    c[it] = 1.0
    lo = np.r_[G.lower, -np.inf]
    hi = np.r_[G.upper, np.inf]
    reg = np.r_[np.full(m, 1e-8), 0.0]
    Aeq = None if prob.A_eq is None else np.hstack([prob.A_eq, np.zeros((prob.A_eq.shape[0], 1))])
    r1 = solve_barrier(c, blocks, x0, lower=lo, upper=hi, reg=reg, A_eq=Aeq,
                       stop_when=lambda x: x[it] < -1e-3 * max(1.0, margin * 1e3))
    theta = r1.x[:m]
    log.append({"phase": "alg V", "step": "feasibility", "t": float(r1.x[it]),
                "newton": r1.newton_steps, "status": r1.status})
    if r1.x[it] >= 0:
        return theta, False
    # phase 2: min tau  s.t. blocks (strict) and [[tau I, K], [K', I]] > 0
    itau = m
    b1 = prob.loop.brl_block(P, G.K_const, G.entries(), prob.hi, gamma ** 2, 1.0,
                             prob.alpha, margin=margin)
    blocks = [b1]
    if n0:
        hb = prob.h2_block(None, P, np.array(Y))
        hb.G0 = hb.G0 - margin * np.eye(hb.size)
        blocks.append(hb)
    nu, ny = G.K_const.shape
    Kc = G.K_const
    nb = LMIBlock(np.block([[np.zeros((nu, nu)), Kc], [Kc.T, np.eye(ny)]]), name="norm")
    for j, (a, b) in enumerate(zip(G.rows, G.cols)):
        u = np.zeros(nu + ny)
        v = np.zeros(nu + ny)
        u[a], v[nu + b] = 1.0, 1.0
        nb.add_rank2(j, u, v)
    E = np.zeros((nu + ny, nu + ny))
    E[:nu, :nu] = np.eye(nu)
    nb.add_dense(itau, E)
    blocks.append(nb)
    K0 = G.K(theta)
    x0 = np.r_[theta, np.linalg.norm(K0, 2) ** 2 + 1.0]
    c = np.zeros(m + 1)
    c[itau] = 1.0
    r2 = solve_barrier(c, blocks, x0, lower=np.r_[G.lower, 0.0], upper=np.r_[G.upper, np.inf],
                       A_eq=Aeq)
    log.append({"phase": "alg V", "step": "least norm", "tau": float(r2.x[itau]),
                "newton": r2.newton_steps, "status": r2.status})
    if r2.status == "infeasible_start":
        return theta, True
    return r2.x[:m], True


# ----------------------------------------------------------------------------- refinement

def _stabilise(prob, theta, *, max_iter, log, progress, t0):
    """Lyapunov-shift K~-steps until the loop is stable: with P from the shifted
    Lyapunov equation of the current loop, the LMI in K~ and a shift s. ``prob`` may be a
    sequence of scenario problems sharing the gains (the multi-model form): one block per
    unstable scenario, one common shift."""
    multi = isinstance(prob, (list, tuple))
    probs = list(prob) if multi else [prob]
    G, m = probs[0].gains, probs[0].gains.m
    A_eq = probs[0].A_eq
    for k in range(max_iter):
        absc = [spectral_abscissa(p.acl(theta)) for p in probs]
        bad = [i for i, a in enumerate(absc) if a >= -1e-6]
        if not bad:
            return theta, True
        shifts = {i: absc[i] + max(0.1 * abs(absc[i]), 0.05) for i in bad}
        shift = max(shifts.values())
        blocks = []
        for i in bad:
            p, L = probs[i], probs[i].loop
            P = lyap_shift_P(p.acl(theta), shifts[i])
            P /= np.linalg.norm(P, 2)
            A0 = L.A + p.alpha * np.eye(p.n) + L.Bu @ G.K_const @ L.Cy
            blk = LMIBlock(-(A0.T @ P + P @ A0), name=f"lyapunov[{i}]" if multi
                           else "lyapunov")
            PB = P @ L.Bu
            for j, (r, c) in enumerate(zip(G.rows, G.cols)):
                blk.add_rank2(j, -PB[:, r], L.Cy[c, :])
            blk.add_dense(m, 2.0 * P)
            blocks.append(blk)
        x0 = np.r_[theta, shift]
        cc = np.zeros(m + 1)
        cc[m] = 1.0
        Aeq = (None if A_eq is None else np.hstack([A_eq, np.zeros((A_eq.shape[0], 1))]))
        res = solve_barrier(cc, blocks, x0, lower=np.r_[G.lower, -np.inf],
                            upper=np.r_[G.upper, np.inf], reg=np.r_[np.full(m, 1e-6), 0],
                            A_eq=Aeq, stop_when=lambda x: x[m] < -0.05)
        theta = res.x[:m]
        entry = {"phase": "stabilise (all scenarios)" if multi else "stabilise", "iter": k,
                 "abscissa": max(absc), "s": float(res.x[m]),
                 "newton": res.newton_steps, "time_s": time.perf_counter() - t0}
        if multi:
            entry["unstable"] = bad
        log.append(entry)
        if progress:
            progress(entry)
        if res.x[m] >= shift - 1e-9:
            break
    if all(spectral_abscissa(p.acl(theta)) < -1e-6 for p in probs):
        return theta, True
    # the Lyapunov-shift steps stalled (measured: a random 2-station plant whose
    # abscissa they drove from 0.125 to 0.081 and then up again, while a static
    # decentralized gain with abscissa -0.106 exists): descend the abscissa itself
    # the abscissa is not convex in the gains: the current point, K~ = 0, then seeded
    # random starts of growing scale (the multi-start of HIFOO-type methods)
    rng = np.random.default_rng(0)
    starts = [theta, probs[0].feasible_theta(G.start())]
    starts += [probs[0].feasible_theta(sc * rng.standard_normal(m))
               for sc in (1.0, 3.0, 10.0) for _ in range(3)]
    for start in starts:
        th, a = _abscissa_descent(probs, start, max(4 * max_iter, 200))
        entry = {"phase": "stabilise (abscissa descent)", "abscissa": float(a),
                 "time_s": time.perf_counter() - t0}
        log.append(entry)
        if progress:
            progress(entry)
        if a < -1e-6:
            return th, True
    return theta, False


def _abscissa_descent(probs, theta, iters, target=-1e-2):
    """BFGS on the largest real part of A_cl + alpha I over the scenario problems, with
    the exact eigenvalue sensitivities (:meth:`StaticLoop.eig_sensitivities`); gains
    kept feasible by ``feasible_theta``, the best point returned. The abscissa is
    nonsmooth where eigenvalues coalesce; BFGS is known to work well on it (the HIFOO
    approach). Returns ``(theta, abscissa)``."""
    from pssynth.synthesis.algorithms._descent import bfgs_best
    G = probs[0].gains

    def f(x):
        K = G.K(probs[0].feasible_theta(x))
        worst, grad = -np.inf, np.zeros(G.m)
        for p in probs:
            lam, a, b = p.loop.eig_sensitivities(K)
            k = int(np.argmax(lam.real))
            if lam[k].real + p.alpha > worst:
                worst = float(lam[k].real + p.alpha)
                grad = np.real(a[k, G.rows] * b[G.cols, k])
        return worst, grad

    x, a, _ = bfgs_best(f, probs[0].feasible_theta(theta), iters, stop_below=target,
                        keep=probs[0].feasible_theta)
    return x, a

def _riccati_p_step(A, B, C, D, level, alpha, eps):
    """The P-step: the stabilising solution of the bounded-real Riccati equation of the
    loop (A, B, C, D) at ``level`` (strictness ``eps``, degree ``alpha``), the level
    raised by 1 % (up to five times) while there is none. Returns ``(P or None,
    level)``."""
    P = None
    for _ in range(6):
        P = brl_are(A, B, C, D, level ** 2, 1.0, alpha, eps=eps)
        if P is not None:
            break
        level *= 1.01
    return P, level


def _descend_gamma(prob, theta, target, *, max_iter, log, progress, t0,
                   p_ladder=((1.001, 1e-7), (1.02, 1e-4), (1.1, 1e-2), (1.3, 1e-1))):
    """Alternate ARE P-steps and least-gamma K-steps until ||T_zw1|| < target.

    P-step: the stabilising solution of the bounded-real Riccati equation at a level
    gk = f * ||T_zw1|| with a strictness term eps (``p_ladder`` of (f, eps)). At the
    tightest level (f -> 1, eps -> 0) Phi(K, P) is singular in n directions and the
    K-step with that P fixed can hardly move K (measured on the two-area PSS plants:
    relative decrease 1e-12 per step from K = 0 while the true norm falls by 20 % along
    the same direction), so the P-K alternation stalls where it started. Remedy: (1)
    extrapolate along the K-step, K + s (K_new - K) with s = 2, 4, 8, ..., keeping the
    best point by the true closed-loop norm (an independent AB13DD evaluation, never
    the LMI value); (2) if that still gives less than 0.1 % decrease, retry with a
    looser P (next rung of the ladder), which leaves the K-step room to move.
    """
    G, m = prob.gains, prob.gains.m
    gcl = prob.hinf(theta)
    stall = 0
    Aeq = (None if prob.A_eq is None
           else np.hstack([prob.A_eq, np.zeros((prob.A_eq.shape[0], 1))]))
    cc = np.zeros(m + 1)
    cc[m] = 1.0
    for k in range(max_iter):
        if gcl < target:
            return theta, gcl, "gamma target reached"
        A, B, C, D = prob.closed(theta, prob.hi)
        best = (theta, gcl, None, None, 0, 1.0)
        for f, eps in p_ladder:
            P, gk = _riccati_p_step(A, B, C, D, gcl * f, prob.alpha, eps)
            if P is None:
                continue
            blk = prob.loop.brl_block(P, G.K_const, G.entries(), prob.hi, None, 1.0,
                                      prob.alpha, gw_index=m)
            x0 = np.r_[theta, gk ** 2]
            res = solve_barrier(cc, [blk], x0, lower=np.r_[G.lower, 0.0],
                                upper=np.r_[G.upper, np.inf],
                                reg=np.r_[np.full(m, 1e-9), 0], A_eq=Aeq,
                                gap_tol=1e-7 * gk ** 2)
            new = prob.feasible_theta(res.x[:m])
            gnew = prob.hinf(new)
            scale = 1.0
            d = new - theta
            if np.any(d) and np.isfinite(gnew):
                s_ = 2.0
                while s_ <= 2.0 ** 40:
                    cand = prob.feasible_theta(theta + s_ * d)
                    gc = prob.hinf(cand)
                    if not (np.isfinite(gc) and gc < gnew):
                        break
                    new, gnew, scale = cand, gc, s_
                    s_ *= 2.0
            if np.isfinite(gnew) and gnew < best[1]:
                best = (new, gnew, float(np.sqrt(max(res.x[m], 0))), (f, eps),
                        res.newton_steps, scale)
            if best[1] < gcl * (1 - 1e-3):
                break
        new, gnew, glmi, rung, newton, scale = best
        entry = {"phase": "gamma descent", "iter": k, "gamma_cl": gcl,
                 "gamma_lmi": glmi, "gamma_new": gnew, "p_level": rung,
                 "step_scale": scale, "newton": newton,
                 "time_s": time.perf_counter() - t0}
        log.append(entry)
        if progress:
            progress(entry)
        if rung is None:
            return theta, gcl, ("gamma descent stalled" if k else
                                "Riccati P-step failed or no descent from the start")
        stall = stall + 1 if gnew > gcl * (1 - 1e-3) else 0
        theta, gcl = new, gnew
        if stall >= 3:
            return theta, gcl, "gamma descent stalled"
    return theta, gcl, "gamma descent: max_iter"


def _descend_norm_gradient(prob, theta, target, *, max_iter, log, progress, t0,
                           h=1e-4, rtol=1e-4):
    """Descent on the true closed-loop norm ||T_zw1||_inf in the free gains.

    The fallback when the P-K alternation of :func:`_descend_gamma` stalls although the
    norm still decreases (it happens when the Riccati P-step is tight in many
    directions). scipy's BFGS (:func:`~pssynth.synthesis.algorithms._descent.bfgs_best`,
    at most ``max_iter`` iterations) on the independent norm (AB13DD) of the feasible
    gains (bounds and the H2 equality kept by ``feasible_theta``), its gradient by
    central differences (relative step ``h``); unstable trial points are pulled back
    and the best point seen is returned, so the result is a stable closed loop whose
    computed norm is no larger than the start's. It stops when a new best point lowers
    the norm by less than ``rtol`` (relative). No LMI value is trusted here (the final
    certificate is the bounded-real lemma from the Riccati equation, as for every
    route). Returns ``(theta, norm, stop)``; each new best point is logged.
    """
    from pssynth.synthesis.algorithms._descent import bfgs_best
    m = prob.gains.m
    g0 = prob.hinf(theta)
    if g0 < target:
        return theta, g0, "gamma target reached"
    seen = {"best": g0, "k": 0, "small": False}

    def value(x):
        return prob.hinf(prob.feasible_theta(x))

    def fun(x):
        g = value(x)
        if not np.isfinite(g):
            return g, None
        grad = np.zeros(m)
        for j in range(m):
            e = np.zeros(m)
            e[j] = h * max(1.0, abs(x[j]))
            gp, gm = value(x + e), value(x - e)
            if np.isfinite(gp) and np.isfinite(gm):
                grad[j] = (gp - gm) / (2 * e[j])
        if g < seen["best"]:
            entry = {"phase": "norm descent", "iter": seen["k"], "gamma_cl": seen["best"],
                     "gamma_new": g, "grad_norm": float(np.linalg.norm(grad)),
                     "time_s": time.perf_counter() - t0}
            log.append(entry)
            if progress:
                progress(entry)
            seen["small"] = seen["best"] - g < rtol * abs(seen["best"])
            seen["best"], seen["k"] = g, seen["k"] + 1
        return g, grad

    x0 = prob.feasible_theta(np.asarray(theta, float))
    x, gcl, _ = bfgs_best(fun, x0, max_iter, stop_below=target, keep=prob.feasible_theta,
                          stop=lambda _x: seen["small"], pull_back=True)
    if gcl < target:
        return x, gcl, "gamma target reached"
    if not gcl < g0:
        return theta, g0, "norm descent: no decrease along the gradient"
    return x, gcl, "norm descent converged"


def _local_optimum(prob, theta, *, iters, tol, rounds, log, progress, t0):
    """Run ||T_zw1||_inf to a local optimum in the free gains (stop on progress).

    Rounds of quasi-Newton (BFGS with the exact peak-frequency gradient of the largest
    singular value) and the nonsmooth steepest descent on the near-active peaks (the
    least-norm element of their gradients' convex hull; the HIFOO / hinfstruct kind of
    local method), the same routines as Algorithm VI's polish
    (:func:`pssynth.synthesis.algorithms.algorithm6_homotopy._bfgs_corrector`,
    :func:`~pssynth.synthesis.algorithms.algorithm6_homotopy._nonsmooth_corrector`), until a
    round lowers the independently computed norm by less than ``tol`` (relative). Gains are
    kept inside their bounds and on the H2 feedthrough equality by ``feasible_theta``; every
    accepted point is a stable loop with a lower norm (the start is never worsened). Returns
    ``(theta, norm, rounds)``.
    """
    from pssynth.synthesis.algorithms.algorithm6_homotopy import (
        _bfgs_corrector, _nonsmooth_corrector)
    L, G = prob.loop, prob.gains
    hi = prob.hi
    sloop = StaticLoop(A=L.A + prob.alpha * np.eye(prob.n), Bw=L.Bw[:, hi], Bu=L.Bu,
                       Cz=L.Cz, Dzw=L.Dzw[:, hi], Dzu=L.Dzu, Cy=L.Cy, Dyw=L.Dyw[:, hi])
    entries = list(zip(G.rows.tolist(), G.cols.tolist()))

    def Kof(_lam, x):
        return G.K(prob.feasible_theta(x))

    th = prob.feasible_theta(theta)
    h = prob.hinf(th)
    k = 0
    if G.m == 0 or not np.isfinite(h):
        return th, h, 0
    for k in range(1, max(1, int(rounds)) + 1):
        h0 = h
        x, h1, _ = _bfgs_corrector(sloop, Kof, 1.0, th, entries, iters)
        x, h1, _ = _nonsmooth_corrector(sloop, Kof, 1.0, prob.feasible_theta(x), entries,
                                        iters)
        x, h1, _ = _bfgs_corrector(sloop, Kof, 1.0, prob.feasible_theta(x), entries,
                                   iters)
        cand = prob.feasible_theta(x)
        hc = prob.hinf(cand)
        if np.isfinite(hc) and hc < h:
            th, h = cand, hc
        entry = {"phase": "local optimum", "iter": k, "gamma_cl": h0, "gamma_new": h,
                 "time_s": time.perf_counter() - t0}
        log.append(entry)
        if progress:
            progress(entry)
        if not h < h0 * (1 - tol):
            break
    return th, h, k


def _improve_h2(prob, theta, gamma, h2_weight, *, max_iter, tol, log, progress, t0):
    """Lower the H2 bound tr(B0'PB0) with ||T_zw1|| < gamma kept (P-step = ARE)."""
    G, m, n0, n = prob.gains, prob.gains.m, prob.n0, prob.n
    L = prob.loop
    prev = np.inf
    reason = "h2: max_iter"
    for k in range(max_iter):
        A, B, C, D = prob.closed(theta, prob.hi)
        P = brl_are(A, B, C, D, gamma ** 2, 1.0, prob.alpha, eps=1e-8)
        if P is None:
            return theta, "h2: Riccati P-step failed"
        B0 = prob.closed(theta, prob.h2)[1]
        h = float(np.trace(B0.T @ P @ B0))
        entry = {"phase": "h2", "iter": k, "h2_bound": float(np.sqrt(max(h, 0))),
                 "h2": prob.h2norm(theta), "time_s": time.perf_counter() - t0}
        log.append(entry)
        if progress:
            progress(entry)
        if prev - h < tol * max(h, 1e-12):
            return theta, "h2 bound converged"
        prev = h
        # first-order weight of a margin mu in the Riccati inequality on tr(B0'PB0)
        Rm = gamma ** 2 * np.eye(B.shape[1]) - D.T @ D
        Ah = A + prob.alpha * np.eye(n) + B @ np.linalg.solve(Rm, B.T @ P + D.T @ C)
        try:
            X = sla.solve_continuous_lyapunov(Ah, -B0 @ B0.T)
            wmu = max(float(np.trace(X)), 0.0)
        except (np.linalg.LinAlgError, ValueError):
            wmu = 0.0
        nY = prob.n_Y()
        imu = m
        iy = m + 1
        b1 = L.brl_block(P, G.K_const, G.entries(), prob.hi, gamma ** 2, 1.0, prob.alpha)
        Emu = np.zeros((b1.size, b1.size))
        Emu[:n, :n] = -np.eye(n)
        b1.add_dense(imu, Emu)
        b2 = prob.h2_block(None, P, iy)
        phi_max = -min_eig(b1.freeze().value(np.r_[theta, 0.0, np.zeros(nY)]))
        mu0 = 0.5 * max(-phi_max, 0.0) if phi_max < 0 else 0.0
        if mu0 <= 0:
            return theta, "h2: no strict margin at the ARE point"
        Y0 = B0.T @ P @ B0 + 1e-6 * max(1.0, h) * np.eye(n0)
        x0 = np.r_[theta, mu0, prob.Y_vec(Y0)]
        cvec = np.zeros(m + 1 + nY)
        cvec[imu] = -wmu
        diag_idx = [iy + j for j, (r, c) in enumerate((r, c) for r in range(n0)
                                                      for c in range(r, n0)) if r == c]
        cvec[diag_idx] = 1.0
        Aeq = None
        if prob.A_eq is not None:
            Aeq = np.hstack([prob.A_eq, np.zeros((prob.A_eq.shape[0], 1 + nY))])
        res = solve_barrier(h2_weight * cvec, [b1, b2], x0,
                            lower=np.r_[G.lower, 0.0, np.full(nY, -np.inf)],
                            upper=np.r_[G.upper, np.inf, np.full(nY, np.inf)],
                            reg=np.r_[np.full(m, 1e-9), 0.0, np.zeros(nY)], A_eq=Aeq,
                            gap_tol=1e-6 * max(h, 1e-9))
        new = res.x[:m]
        if not (prob.hinf(new) < gamma):
            return theta, "h2: step left the gamma bound"
        theta = new
    return theta, reason


# ----------------------------------------------------------------------------- main

@dataclass(frozen=True)
class StructuredOptions:
    """Options of :func:`structured_h2hinf` (Algorithms IV + V); every field can also be
    given to it by name.

    Parameters
    ----------
    n_w0 : int
        Number of leading disturbance columns forming the H2 channel w0; the rest is
        the H-infinity channel w1. Ignored if ``h2_channels``/``hinf_channels`` given.
    gamma : float, optional
        Required bound ||T_zw1||_inf < gamma; the design stops once it is met (as
        hinfstruct's target). Default (None): the design runs to a local optimum of
        ||T_zw1||_inf (``optimize``), and ``gamma`` is ``(1 + gamma_backoff)`` times it.
    gamma_factor : float
        Level of Algorithm IV-V (relaxed LMIs) relative to the full-order optimum of
        the augmented plant, when ``gamma`` is None; only the start of the local
        optimisation, not a stopping rule.
    optimize : bool, optional
        Run the local optimisation of :func:`_local_optimum` after Algorithm V or the
        refinement (BFGS and nonsmooth descent on the true norm, rounds until one
        gains less than ``opt_tol`` relative, at most ``opt_rounds`` rounds of
        ``opt_iter`` iterations). Default: True when ``gamma`` is None.
    opt_tol, opt_iter, opt_rounds : float, int, int
        Stop test and budget of the local optimisation.
    gamma_backoff : float
        The certified level is ``(1 + gamma_backoff)`` times the locally optimal norm
        (room for the bounded-real certificate and the H2 refinement).
    h2_weight : float
        Weight of tr(Y) (the H2 bound) against tr(PQ) in (5.75); 0 ignores H2.
    hinf_channels, h2_channels : sequence of int, optional
        Explicit disturbance columns of the two channels (instead of ``n_w0``).
    alpha : float
        Required degree of stability: closed-loop eigenvalues left of -alpha (Remark 5.8).
    max_iter, tol : int, float
        Algorithm IV iterations and its stop test tr(PQ) - n < tol n; ``tol`` is also
        the relative stop test of the H2 refinement.
    margin : float
        Strictness margin of the LMIs (``< -margin I``; default
        :data:`~pssynth.synthesis.lmi.DEFAULT_MARGIN`); the bounded-real certificate
        must hold with it too.
    alg4_max_states : int
        Run Algorithm IV only if the augmented plant has at most this many states
        (full n x n LMIs are slow beyond about 40 states); otherwise go straight to the
        structure-keeping refinement from K~ = 0.
    refine_iter : int
        Iterations per refinement phase.
    lyap_bound : float
        P, Q <= lyap_bound I in Algorithm IV (keeps the Lyapunov variables bounded).
    polish : bool
        After a successful Algorithm V, also run the H2 refinement.
    solver : str, optional
        cvxpy solver for Algorithm IV (default Clarabel).
    progress : callable, optional
        Called with each log entry.
    raise_on_failure : bool
        Raise :class:`InfeasibleError` on failure (else return a failed result).
    """

    n_w0: int = 0
    gamma: float | None = None
    gamma_factor: float = 2.0
    optimize: bool | None = None
    opt_tol: float = 1e-4
    opt_iter: int = 200
    opt_rounds: int = 20
    gamma_backoff: float = 1e-2
    h2_weight: float = 1.0
    hinf_channels: Sequence[int] | None = None
    h2_channels: Sequence[int] | None = None
    alpha: float = 0.0
    max_iter: int = 30
    tol: float = 1e-3
    margin: float = DEFAULT_MARGIN
    alg4_max_states: int = 24
    refine_iter: int = 60
    lyap_bound: float = 1e5
    polish: bool = False
    solver: str | None = None
    progress: Callable[[dict], None] | None = None
    raise_on_failure: bool = True

    def check(self) -> None:
        """Raise :class:`SynthesisInputError` for a value out of range."""
        for name in ("gamma", "alpha", "h2_weight"):
            v = getattr(self, name)
            if v is not None and (not np.isfinite(v) or v < 0
                                  or (name == "gamma" and v == 0)):
                raise SynthesisInputError(f"{name}: expected a finite value > 0 (>= 0 for "
                                          f"alpha/h2_weight), got {v}", field=name,
                                          expected="finite, positive", got=v)


def structured_options(options: StructuredOptions | None = None,
                       **overrides) -> StructuredOptions:
    """``options`` (default :class:`StructuredOptions`) with the named fields replaced;
    an unknown name raises :class:`~pssynth.errors.OptionError` listing the valid ones."""
    return with_overrides(StructuredOptions, options, overrides, "structured_h2hinf")


@dataclass
class _Run:
    """What every phase of one structured design shares (and the result records)."""

    structure: Any
    settings: dict
    log: list
    timings: dict
    t_start: float
    notes: list
    margin: float
    lmis: dict = field(default_factory=dict)   # Algorithm IV's named LMIs at P*, Q*, Y*


def structured_h2hinf(gplant: GeneralizedPlant, structure,
                      options: StructuredOptions | None = None,
                      **overrides) -> StructuredResult:
    """Structure-constrained decentralized H2/H-infinity design (Algorithms IV + V).

    Parameters
    ----------
    gplant : GeneralizedPlant
        Plant (5.55)/(5.59) with ``partition`` ((n_i, m_i, p_i), ...) and D22 = 0.
    structure : FixedStructure or LocalStructure or sequence of LocalStructure
        Fixed part and mask per subsystem (a single LocalStructure is used for all).
        A station with no measurement (p_i = 0) or no actuator (m_i = 0) gets no
        controller (an empty local structure, whatever was given for it).
    options : StructuredOptions, optional
        Every option of the design (channels, target, local optimisation, Algorithm IV
        budget, refinement, progress); see :class:`StructuredOptions`.
    **overrides
        Any field of :class:`StructuredOptions` by name (``n_w0=2``, ``gamma=1.5``, ...).

    Returns
    -------
    StructuredResult

    Raises
    ------
    SynthesisInputError
        Shapes, NaN, missing partition, D22 != 0, structure mismatch, an H2 channel
        with an unremovable feedthrough.
    OptionError
        An unknown option name.
    InfeasibleError
        No certified design (``binding`` names the constraint family: ``"gamma"``,
        ``"stability / alpha"``, ``"elimination LMIs"``).

    Notes
    -----
    Eqs. (5.53)-(5.62) set up the augmented static problem, (5.63)-(5.67) the
    elimination, (5.69)-(5.74) the H2 bound, (5.75)-(5.76) Algorithm IV, (5.77)-(5.78)
    Algorithm V. The phases are :func:`_run_algorithm_iv`, :func:`_run_algorithm_v`,
    :func:`_refine`, :func:`_local_optimum` and :func:`_result`.

    Examples
    --------
    >>> import numpy as np
    >>> from pssynth.synthesis.plant import GeneralizedPlant
    >>> from pssynth.synthesis.structure import lead_lag
    >>> g = GeneralizedPlant(A=[[-1.0, 1.0], [0.0, -2.0]], B1=[[1.0, 0.0], [0.0, 1.0]],
    ...                      B2=[[0.0], [1.0]], C1=[[1.0, 0.0], [0.0, 0.0]],
    ...                      C2=[[1.0, 0.0]], D12=[[0.0], [1.0]], D21=[[0.0, 0.1]],
    ...                      partition=((2, 1, 1),))
    >>> r = structured_h2hinf(g, lead_lag(0.5), n_w0=1, gamma=2.0)
    >>> r.success, r.hinf_norm < 2.0
    (True, True)
    """
    t_start = time.perf_counter()
    opts = structured_options(options, **overrides)
    require_continuous(gplant, "structured_h2hinf")
    structure = _validate(gplant, structure)
    h2c, hic = _channels(gplant.nw, int(opts.n_w0), opts.h2_channels, opts.hinf_channels)
    if hic.size == 0:
        raise SynthesisInputError("hinf_channels: expected at least one H-infinity "
                                  "disturbance column, got none", field="hinf_channels",
                                  expected=">= 1", got=0)
    opts.check()
    loop = augment_with_structure(gplant, structure)
    gains = _Gains(structure)
    prob = _Problem(loop, gains, h2c, hic, float(opts.alpha))
    if prob.n0 == 0:
        opts = replace(opts, h2_weight=0.0)
    settings = {"n_w0": int(opts.n_w0), "gamma": opts.gamma,
                "gamma_factor": opts.gamma_factor, "h2_weight": opts.h2_weight,
                "h2_channels": h2c.tolist(), "hinf_channels": hic.tolist(),
                "alpha": opts.alpha, "max_iter": opts.max_iter, "tol": opts.tol,
                "margin": opts.margin, "alg4_max_states": opts.alg4_max_states,
                "refine_iter": opts.refine_iter, "polish": opts.polish,
                "optimize": opts.optimize, "opt_tol": opts.opt_tol,
                "opt_iter": opts.opt_iter, "opt_rounds": opts.opt_rounds,
                "gamma_backoff": opts.gamma_backoff,
                "no_controller": [i for i, s_ in enumerate(structure.local)
                                  if s_.kind == "none"],
                "structure": structure.describe()}
    run = _Run(structure=structure, settings=settings, log=[],
               timings={"compile_s": 0.0}, t_start=t_start, notes=[], margin=opts.margin)
    t4 = time.perf_counter()
    alg4 = _run_algorithm_iv(prob, opts, run)
    run.timings["alg4_s"] = time.perf_counter() - t4
    if isinstance(alg4, Exception):
        return _fail(alg4, opts.raise_on_failure, settings, run.log, run.timings, t_start)
    P_star, Q_star, Y_star, gamma_target = alg4
    tv = time.perf_counter()
    theta, feasible_v = _run_algorithm_v(prob, P_star, Q_star, Y_star, gamma_target,
                                         opts.margin, run.log)
    route, stop = ("algorithm V", "Algorithm V feasible") if feasible_v else ("none", "")
    run.timings["alg5_s"] = time.perf_counter() - tv
    tr = time.perf_counter()
    if not feasible_v:
        out = _refine(prob, theta, gamma_target, opts, run)
        if isinstance(out, StructuredResult):
            return out
        theta, gamma_target, route, stop = out
    optimize = opts.gamma is None if opts.optimize is None else opts.optimize
    if optimize:
        theta, gamma_target, stop = _optimise(prob, theta, gamma_target, stop, opts, run)
    if prob.n0 and opts.h2_weight > 0 and (route.startswith("refinement") or opts.polish):
        theta, stop2 = _improve_h2(prob, theta, gamma_target, opts.h2_weight,
                                   max_iter=opts.refine_iter, tol=opts.tol, log=run.log,
                                   progress=opts.progress, t0=t_start)
        stop = f"{stop}; {stop2}"
        if route == "algorithm V":
            route = "algorithm V + refinement"
    run.timings["refine_s"] = time.perf_counter() - tr
    res = _result(prob, run, theta, gamma_target, route, stop, success=True)
    if not res.success and opts.raise_on_failure:
        raise InfeasibleError(f"structured_h2hinf: certificate failed: "
                              f"{res.certificate.summary()}", status="certificate",
                              binding="gamma", partial=res)
    return res


def _run_algorithm_iv(prob, opts: StructuredOptions, run: _Run):
    """Algorithm IV (5.75)-(5.76) where the augmented plant is small enough: at the
    target level (``gamma_factor`` x the full-order optimum when ``gamma`` is None).
    Returns (P*, Q*, Y*, target level) - the first three None when it was skipped or
    failed - or the InfeasibleError to raise when even the full-order relaxation is
    infeasible at a given ``gamma``."""
    gamma, log, notes = opts.gamma, run.log, run.notes
    gamma_target = gamma
    if prob.loop.n > opts.alg4_max_states:
        notes.append(f"note: Algorithm IV skipped (augmented plant has {prob.loop.n} > "
                     f"alg4_max_states = {opts.alg4_max_states} states)")
        return None, None, None, gamma_target
    kw = dict(max_iter=opts.max_iter, tol=opts.tol, margin=opts.margin,
              solver=opts.solver, lyap_bound=opts.lyap_bound, log=log,
              progress=opts.progress)
    try:
        if gamma is None:
            _, _, _, gfull = _algorithm_iv(prob, None, opts.h2_weight, **kw)
            gamma_target = opts.gamma_factor * gfull
            notes.append(f"note: full-order optimum of the augmented plant "
                         f"{gfull:.4g}; gamma = {opts.gamma_factor} x that")
        P_star, Q_star, Y_star, stop4 = _algorithm_iv(prob, gamma_target, opts.h2_weight,
                                                      lmis_out=run.lmis, **kw)
        notes.append(f"note: Algorithm IV stopped: {stop4}")
        return P_star, Q_star, Y_star, gamma_target
    except InfeasibleError as exc:
        notes.append(f"note: Algorithm IV failed ({exc}); refinement from K~ = 0")
        if gamma is not None and exc.status in ("infeasible", "infeasible_inaccurate"):
            # even the full-order relaxation is infeasible: gamma is the binding family
            return exc
        return None, None, None, gamma_target


def _run_algorithm_v(prob, P_star, Q_star, Y_star, gamma_target, margin, log):
    """Algorithm V (5.77)-(5.78) from Algorithm IV's P* (then Q*^-1). Returns the
    gains and whether they meet the level with a stable loop (the start of the
    refinement otherwise: K~ = 0 when Algorithm IV did not run)."""
    theta = prob.feasible_theta(prob.gains.start())
    if P_star is None:
        return theta, False
    best = None
    for Pc in (P_star, np.linalg.inv(Q_star)):
        th, ok = _algorithm_v(prob, 0.5 * (Pc + Pc.T),
                              Y_star if prob.n0 else np.zeros((0, 0)),
                              gamma_target, margin, log)
        if ok and prob.hinf(th) < gamma_target and spectral_abscissa(prob.acl(th)) < 0:
            best = th
            break
        if best is None:
            best = th
    theta = prob.feasible_theta(best)
    return theta, bool(prob.hinf(theta) < gamma_target
                       and spectral_abscissa(prob.acl(theta)) < 0)


def _refine(prob, theta, gamma_target, opts: StructuredOptions, run: _Run):
    """The structure-keeping refinement: stabilise (with the degree alpha), then descend
    the level (Lyapunov P-K steps) and, where that stalls, the norm's gradient.
    Returns (theta, target level, route, stop) or the failed result (raised with
    ``raise_on_failure``)."""
    kw = dict(max_iter=opts.refine_iter, log=run.log, progress=opts.progress,
              t0=run.t_start)
    route = "refinement"
    theta, stab = _stabilise(prob, theta, **kw)
    if not stab:
        res = _result(prob, run, theta, gamma_target, "none", "stabilisation failed",
                      success=False)
        if opts.raise_on_failure:
            raise InfeasibleError("structured_h2hinf: the structure-keeping "
                                  "refinement could not stabilise the loop with the "
                                  f"given structure and alpha = {opts.alpha}",
                                  status="not stabilised", binding="stability / alpha",
                                  partial=res)
        return res
    target = gamma_target if gamma_target is not None else 0.0
    theta, gcl, stop = _descend_gamma(prob, theta, target, **kw)
    if not gcl < target and "stalled" in stop or "no descent" in stop:
        theta, gcl, stop_g = _descend_norm_gradient(prob, theta, target, **kw)
        stop = f"{stop}; {stop_g}"
        route = "refinement + norm descent"
    if gamma_target is None or (opts.gamma is None and gcl >= gamma_target):
        gamma_target = gcl * 1.05
        run.notes.append(f"note: gamma set to 1.05 x the least gamma reached ({gcl:.4g})")
    if not gcl < gamma_target:
        res = _result(prob, run, theta, gamma_target, "none", stop, success=False)
        if opts.raise_on_failure:
            raise InfeasibleError(
                f"structured_h2hinf: the structure reaches ||T_zw1|| = {gcl:.4g}, "
                f"not below gamma = {gamma_target:.4g} ({stop}); raise gamma or "
                "free more gains", status=stop, binding="gamma", partial=res)
        return res
    return theta, gamma_target, route, stop


def _optimise(prob, theta, gamma_target, stop, opts: StructuredOptions, run: _Run):
    """The local optimisation of the true norm (:func:`_local_optimum`); with no
    required ``gamma`` the certified level becomes (1 + gamma_backoff) x the optimum.
    Returns (theta, target level, stop)."""
    g_before = prob.hinf(theta)
    theta, gopt, nr = _local_optimum(prob, theta, iters=opts.opt_iter, tol=opts.opt_tol,
                                     rounds=opts.opt_rounds, log=run.log,
                                     progress=opts.progress, t0=run.t_start)
    run.notes.append(f"note: local optimum ||T_zw1||_inf = {gopt:.6g} after {nr} "
                     f"round(s) (from {g_before:.6g})")
    if opts.gamma is None:
        gamma_target = (1.0 + opts.gamma_backoff) * gopt
    run.settings["local_optimum"] = {"hinf_before": float(g_before),
                                     "hinf": float(gopt), "rounds": nr}
    return theta, gamma_target, f"{stop}; local optimum after {nr} round(s)"


def _fail(exc, raise_on_failure, settings, log, timings, t_start):
    timings["total_s"] = time.perf_counter() - t_start
    res = StructuredResult(algorithm="structured H2/Hinf (Algorithms IV+V, Sec. 5.4)",
                           settings=settings, iterations=tuple(log), timings=timings,
                           versions=package_versions(), success=False, message=str(exc),
                           stop_reason=str(exc))
    if raise_on_failure:
        exc.partial = res
        raise exc
    return res


def _result(prob, run: _Run, theta, gamma, route, stop, *, success):
    """Assemble the result and its independent certificate."""
    structure, settings, log, timings = run.structure, run.settings, run.log, run.timings
    t_start, notes, margin = run.t_start, run.notes, run.margin
    G = prob.gains
    K = G.K(theta)
    gains = G.local(K)
    A, B1, C, D1 = prob.closed(theta, prob.hi)
    n = prob.n
    eigs = np.linalg.eigvals(A) if n else np.zeros(0, complex)
    sa = float(np.max(eigs.real)) if n else -np.inf
    wn = np.abs(eigs)
    osc = np.abs(eigs.imag) > 1e-9
    zeta = float(np.min(-eigs.real[osc] / wn[osc])) if np.any(osc) else 1.0
    hinf = prob.hinf(theta)
    h2 = prob.h2norm(theta)
    reasons = list(notes)
    lmi = {}
    h2_bound = None
    cert_ok = success
    if gamma is None or not np.isfinite(hinf) or sa + prob.alpha >= 0:
        reasons.append(f"closed loop not stable with degree alpha = {prob.alpha}: "
                       f"spectral abscissa {sa:.4g}")
        cert_ok = False
    elif not hinf < gamma:
        reasons.append(f"||T_zw1||_inf = {hinf:.6g} >= gamma = {gamma:.6g}")
        cert_ok = False
    else:
        P, e = brl_certificate(A, B1, C, D1, gamma ** 2, 1.0, prob.alpha,
                               hinf=hinf)
        if P is None:
            reasons.append("no bounded-real certificate P found")
            cert_ok = False
        else:
            lmi["brl (5.63)"] = -e
            lmi["P > 0"] = min_eig(P)
            if -e < margin:
                reasons.append(f"BRL margin {-e:.3g} below margin {margin:.3g}")
                cert_ok = False
            if prob.n0:
                Ah = prob.closed(theta, prob.h2)
                Pm = brl_are(A, B1, C, D1, gamma ** 2, 1.0, prob.alpha, eps=1e-9)
                Pb = P if Pm is None else Pm
                h2_bound = float(np.sqrt(max(np.trace(Ah[1].T @ Pb @ Ah[1]), 0)))
                if h2 is not None and h2 > h2_bound * (1 + 1e-6) + 1e-12:
                    reasons.append(f"H2 bound {h2_bound:.4g} below the H2 norm {h2:.4g}")
                    cert_ok = False
    # mask and bounds, exactly
    fullmask = structure.mask()
    if np.any(K[~fullmask] != block_diag([s.fixed_values for s in structure.local])[~fullmask]):
        reasons.append("mask violated")
        cert_ok = False
    th = K[G.rows, G.cols]
    if np.any(th < G.lower) or np.any(th > G.upper):
        reasons.append("gain bounds violated")
        cert_ok = False
    cert = Certificate(certified=cert_ok, reasons=tuple(reasons), spectral_abscissa=sa,
                       min_damping=zeta, hinf_norm=hinf, h2_norm=h2,
                       lmi_min_eigs={**lmi, **{f"Algorithm IV at (P*, Q*, Y*): {k}": v
                                               for k, v in run.lmis.items()}},
                       margin=margin,
                       details={"gamma": gamma, "route": route,
                                "n_augmented": n})
    ctrl = DecentralizedController(tuple(s.controller(Ki, name=f"K{i}")
                                         for i, (s, Ki) in enumerate(zip(structure.local,
                                                                         gains))))
    timings = dict(timings)
    timings["total_s"] = time.perf_counter() - t_start
    timings.setdefault("solve_s", timings["total_s"])
    msg = (f"{route}: ||T_zw1||_inf = {hinf:.4g} < gamma = {gamma:.4g}"
           + (f", ||T_zw0||_2 = {h2:.4g}" if h2 is not None else "")
           if cert_ok else f"failed ({stop}): " + cert.summary())
    return StructuredResult(
        algorithm="structured H2/Hinf (Algorithms IV+V, Sec. 5.4)", controller=ctrl,
        gamma=gamma, bounds={"h2_bound": h2_bound},
        solver={"name": "barrier (K-steps) + " + ("cvxpy/CLARABEL (Alg. IV)"),
                "margin": margin},
        iterations=tuple(log), timings=timings, certificate=cert, settings=settings,
        versions=package_versions(), variables={"K_tilde": K}, success=cert_ok,
        message=msg, route=route if cert_ok else "none", gains=gains,
        parameters=_recover(structure, gains), hinf_norm=hinf, h2_norm=h2,
        h2_bound=h2_bound, closed_loop_eigs=eigs, stop_reason=stop)
