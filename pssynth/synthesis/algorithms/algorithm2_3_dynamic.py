"""Algorithms II + III: robust decentralized dynamic output feedback by sequential LMIs.

Section 5.3 of the dissertation. A local controller of order n_ci,

    x_ci' = A_ci x_ci + B_ci y_i,   u_i = C_ci x_ci + D_ci y_i,

is a static gain K_i = [[A_ci, B_ci], [C_ci, D_ci]] of the extended subsystem
(eqs. 5.26-5.28)::

    A~_i = [[A_i, 0], [0, 0]],  B~_i = [[0, B_i], [I, 0]],  C~_i = [[0, I], [C_i, 0]],

with closed loop A~_D + B~_D K_D C~_D and padded bounding matrices H~_i. The BMI
(5.35) with Q = bd(Q_i) > 0 and Gamma = bd(gamma_i I) is::

    [[(A~ + B~ K C~) Q + Q (A~ + B~ K C~)' + I,  Q H~'],
     [H~ Q,                                      -Gamma]]  < 0.

Eliminating K (Theorem 5.3) leaves LMI-B in Y = Q and LMI-C in X = Q^-1, coupled by
X = Y^-1, i.e. [[Y, I], [I, X]] >= 0 and tr(XY) = n~ (eqs. 5.39-5.47). Algorithm II
minimises tr(XY) by cone-complementarity linearisation,

    min tr(Y_k X + X_k Y) + c tr(Gamma)   s.t. LMI-B, LMI-C, coupling,

with the exact line search (5.49) t_k = argmin_{t in [0,1]} tr((Y_k + t dY)(X_k + t dX))
(a quadratic in t). Algorithm III fixes Q = Y* and solves the BMI, now an LMI in the
block-diagonal K_D. X, Y, the null-space bases N_B, N_C and K_D are all block diagonal,
so the problem has sum_i n~_i (n~_i + 1) Lyapunov unknowns, and both problems are
compiled once (cvxpy Parameters for X_k, Y_k and for Q) and re-solved. Above
:data:`~pssynth.synthesis.algorithms.algorithm1_static.BARRIER_MIN_SIZE` (the largest
LMI, :func:`lmi_size`) or with ``solver="barrier"`` the same LMIs are solved by the
structured log-det barrier of ``_blocklmi`` instead
(:mod:`pssynth.synthesis.algorithms._dynamic_barrier`); the certificate is the same
numpy check on either route.

Public entry point: :func:`dynamic_output_feedback`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from pssynth.errors import InfeasibleError, SynthesisInputError
from pssynth.synthesis.algorithms import _decentral as dc
from pssynth.synthesis.algorithms import _dynamic_barrier as db
from pssynth.synthesis.algorithms.algorithm1_static import (
    _route, _solver_version, closed_loop_lmi, nominal_cover_ratio, schur_lmi_value)
from pssynth.synthesis.coupled import extended_subsystem
from pssynth.synthesis.fixed_modes import require_no_unstable_fixed_modes
from pssynth.synthesis.lmi import CERTIFIED_LMI_MARGIN, negdef, posdef, sym_bmat
from pssynth.synthesis.plant import InterconnectedPlant, require_continuous
from pssynth.synthesis.results import (Certificate, DecentralizedController,
                                       StateSpaceController, SynthesisResult,
                                       package_versions)

__all__ = ["dynamic_output_feedback", "DynamicOptions", "DynamicOFResult",
           "extended_subsystem",
           "line_search_trace", "full_closed_loop"]

ALGORITHM = ("Algorithms II+III: decentralized dynamic output feedback by sequential "
             "LMIs (cone complementarity with line search (5.49), Theorem 5.3)")


# ----------------------------------------------------------------------------- result

@dataclass(frozen=True, eq=False)
class DynamicOFResult(SynthesisResult):
    """Result of :func:`dynamic_output_feedback` (Algorithms II + III).

    In addition to the fields of :class:`~pssynth.synthesis.results.SynthesisResult`
    (``controller`` is a :class:`DecentralizedController`; ``iterations`` is the
    Table 5.3 log):

    Parameters
    ----------
    orders : tuple of int
        Controller orders n_ci.
    xi : tuple of float
        Interconnection bounds xi_i = gamma_i^-1/2 certified in numpy (eq. 5.29).
    nominal_certified_by : str
        ``"lyapunov"`` (xi_i cover M: the BMI proves stability of the nominal full
        plant), ``"eigenvalues"`` (stable by eigenvalues only) or ``"none"``.
    stop_reason : str
        Why Algorithm II stopped (converged, controller found, no progress, iteration
        or time limit, solver failure).
    unstable_controllers : tuple of int
        Indices of local controllers whose own A_ci has an eigenvalue with Re >= 0.
    tf_coefficients : tuple of dict
        Per local controller and (output, input) channel: numerator and denominator
        coefficients (highest power first) of its transfer function.
    per_scenario : tuple of dict
        The multi-model form
        (:func:`~pssynth.synthesis.algorithms.algorithm2_3_dynamic_multi.dynamic_output_feedback_multi`):
        per scenario its certificate's figures.
    """

    orders: tuple = ()
    xi: tuple = ()
    nominal_certified_by: str = ""
    stop_reason: str = ""
    unstable_controllers: tuple = ()
    tf_coefficients: tuple = ()
    per_scenario: tuple = ()

    def __post_init__(self):
        super().__post_init__()
        object.__setattr__(self, "orders", tuple(int(v) for v in self.orders))
        object.__setattr__(self, "xi", tuple(float(v) for v in self.xi))
        object.__setattr__(self, "unstable_controllers",
                           tuple(int(v) for v in self.unstable_controllers))
        object.__setattr__(self, "tf_coefficients", tuple(self.tf_coefficients))

    @property
    def local_controllers(self) -> tuple:
        """The local controllers (A_ci, B_ci, C_ci, D_ci) as StateSpaceController."""
        return () if self.controller is None else self.controller.local

    def transfer_functions(self) -> list:
        """The local controllers as ``control.TransferFunction`` objects."""
        return [k.transfer_function() for k in self.local_controllers]


# ----------------------------------------------------------------------------- helpers

def line_search_trace(Xk, Yk, dX, dY) -> tuple[float, float]:
    """Exact line search of eq. (5.49) on block lists.

    Minimises f(t) = tr((Y_k + t dY)(X_k + t dX)) = a + b t + c t^2 over t in [0, 1].

    Returns
    -------
    (t, f(t)) : tuple of float
    """
    a = sum(float(np.sum(y * x)) for x, y in zip(Xk, Yk))
    b = sum(float(np.sum(dy * x) + np.sum(y * dx)) for x, y, dx, dy in
            zip(Xk, Yk, dX, dY))
    c = sum(float(np.sum(dy * dx)) for dx, dy in zip(dX, dY))
    f = lambda t: a + b * t + c * t * t
    cands = [0.0, 1.0]
    if c > 0:
        cands.append(min(1.0, max(0.0, -b / (2.0 * c))))
    t = min(cands, key=f)
    return float(t), float(f(t))


def full_closed_loop(plant: InterconnectedPlant, controller: DecentralizedController
                     ) -> np.ndarray:
    """Closed loop of the FULL plant (A = A_D + M) with a decentralized controller.

    State [x; x_c] (all plant states, then all controller states)::

        [[A + B D_c C, B C_c], [B_c C, A_c]].
    """
    full = controller.to_full()
    A, B, C = plant.A, plant.B, plant.C
    return np.block([[A + B @ full.D @ C, B @ full.C], [full.B @ C, full.A]])


def _orders(orders, N: int) -> list[int]:
    if np.isscalar(orders):
        orders = [orders] * N
    try:
        out = [int(o) for o in orders]
    except (TypeError, ValueError):
        raise SynthesisInputError(f"orders: expected {N} integers >= 0, got {orders!r}",
                                  field="orders", expected=f"({N},) ints",
                                  got=orders) from None
    if len(out) != N or min(out) < 0 or any(o != float(v) for o, v in zip(out, orders)):
        raise SynthesisInputError(f"orders: expected {N} integers >= 0, got {orders!r}",
                                  field="orders", expected=f"({N},) ints >= 0", got=orders)
    return out


# ----------------------------------------------------------------------------- data

@dataclass
class _Ext:
    """Extended, scaled data (plant states scaled by T_i, controller states not)."""
    N: int
    nc: list
    ne: list
    n: list
    m: list
    q: list
    A: list          # A~_i scaled
    B: list          # B~_i scaled
    C: list          # C~_i scaled
    w: list          # diagonal of W~_i (the "I" of (5.35) in scaled coordinates)
    t: list          # diagonal of T~_i (ones on controller states)
    Hc: list         # per k: compressed, padded, scaled H~_k (h_k x sum ne)
    NB: list         # per i: structured basis of null(B~_i')
    NC: list         # per i: structured basis of null(C~_i)
    esl: list        # slices of the extended state

    @property
    def hk(self):
        return [h.shape[0] for h in self.Hc]

    def Hblock(self, k, i):
        return self.Hc[k][:, self.esl[i]]


def _prepare(plant: InterconnectedPlant, nc: list, scaling, alpha: float = 0.0,
             H_ext: list | None = None) -> _Ext:
    """The extended, scaled data; ``H_ext``: bounding matrices already on the extended
    state (a :class:`~pssynth.synthesis.coupled.CoupledPlant`'s, with controller-state
    columns) instead of plant.H_list() padded."""
    N = plant.N
    part = plant.partition
    blocks = [plant.block(i) for i in range(N)]
    ts = dc.state_scales(plant, scaling, blocks)
    A, B, C, w, t, esl, ne = [], [], [], [], [], [], []
    k = 0
    for i, ((Ai, Bi, Ci), nci) in enumerate(zip(blocks, nc)):
        At, Bt, Ct = extended_subsystem(Ai, Bi, Ci, nci)
        tt = np.concatenate([ts[i], np.ones(nci)])
        # + alpha I on the whole extended state: (5.35) with + 2 alpha Q (Remark 5.1);
        # the controller's A_ci is shifted back after Algorithm III
        A.append((At * tt[None, :]) / tt[:, None] + alpha * np.eye(len(tt)))
        B.append(Bt / tt[:, None])
        C.append(Ct * tt[None, :])
        w.append(1.0 / tt ** 2)
        t.append(tt)
        ne.append(part[i][0] + nci)
        esl.append(slice(k, k + ne[-1]))
        k += ne[-1]
    Hc = []
    for h in (plant.H_list() if H_ext is None else ()):
        hc = dc.compress_rows(np.asarray(h))
        He = np.zeros((hc.shape[0], k))
        for i, s in enumerate(plant.state_slices):
            He[:, esl[i].start:esl[i].start + part[i][0]] = hc[:, s] * ts[i][None, :]
        Hc.append(He)
    if H_ext is not None:
        tall = np.concatenate(t)
        Hc = [dc.compress_rows(np.asarray(h)) * tall[None, :] for h in H_ext]
    NB = [dc.structured_null_space(Bt.T) for Bt in B]
    NC = [dc.structured_null_space(Ct) for Ct in C]
    return _Ext(N, list(nc), ne, [p[0] for p in part], [p[1] for p in part],
                [p[2] for p in part], A, B, C, w, t, Hc, NB, NC, esl)


# ----------------------------------------------------------------------------- Algorithm II

@dataclass
class _CCL:
    prob: Any
    X: list
    Y: list
    gam: list
    Xk: list
    Yk: list
    lmiB: Any
    lmiC: Any
    c: Any
    named: list = field(default_factory=list)   # every LMI, as lmi.NamedLMI


def _zeros(r, c):
    return np.zeros((r, c))


def _lmi_B(e: _Ext, Y: list, gam: list):
    """LMI-B (5.45) from its lower triangle:
    [[N_B'(A Y + Y A' + W) N_B, N_B' Y H'], [H Y N_B, -Gamma]]; None if it is empty."""
    N, hk = e.N, e.hk
    act = [k for k in range(N) if hk[k]]
    rB = [e.NB[i].shape[1] for i in range(N)]
    lower = []
    for i in range(N):
        row = [_zeros(rB[i], rB[j]) for j in range(i)]
        if rB[i]:
            NB = e.NB[i]
            core = e.A[i] @ Y[i] + Y[i] @ e.A[i].T + np.diag(e.w[i])
            row.append(NB.T @ core @ NB)
        else:
            row.append(_zeros(0, 0))
        lower.append(row)
    for k in act:
        row = []
        for i in range(N):
            Hik = e.Hblock(k, i)
            row.append((e.NB[i].T @ Y[i] @ Hik.T).T if np.any(Hik) and rB[i]
                       else _zeros(hk[k], rB[i]))
        row += [_zeros(hk[k], hk[l]) for l in act if l < k]
        row.append(-gam[k] * np.eye(hk[k]))
        lower.append(row)
    if not sum(rB) + sum(hk[k] for k in act):
        return None
    return dc.sym_bmat(lower)


def _lmi_C(e: _Ext, X: list, gam: list):
    """LMI-C (5.40) from its lower triangle: [[N_C'(X A + A' X) N_C, N_C' H',
    N_C' X W^1/2], [H N_C, -Gamma, 0], [W^1/2 X N_C, 0, -I]]."""
    N, hk = e.N, e.hk
    act = [k for k in range(N) if hk[k]]
    rC = [e.NC[i].shape[1] for i in range(N)]
    lower = []
    for i in range(N):
        NC = e.NC[i]
        row = [_zeros(rC[i], rC[j]) for j in range(i)]
        row.append(NC.T @ (X[i] @ e.A[i] + e.A[i].T @ X[i]) @ NC if rC[i]
                   else _zeros(0, 0))
        lower.append(row)
    for k in act:
        row = [e.Hblock(k, i) @ e.NC[i] for i in range(N)]
        row += [_zeros(hk[k], hk[l]) for l in act if l < k]
        row.append(-gam[k] * np.eye(hk[k]))
        lower.append(row)
    for j in range(N):
        row = []
        for i in range(N):
            row.append((e.NC[i].T @ X[i] @ np.diag(np.sqrt(e.w[i]))).T
                       if i == j and rC[i] else _zeros(e.ne[j], rC[i]))
        row += [_zeros(e.ne[j], hk[k]) for k in act]
        row += [_zeros(e.ne[j], e.ne[l]) for l in range(j)]
        row.append(-np.eye(e.ne[j]))
        lower.append(row)
    return dc.sym_bmat(lower)


def _build_ccl(e: _Ext, *, gamma_weight: float, xi_min, margin: float) -> _CCL:
    """LMI-B (5.45), LMI-C (5.40), coupling (5.47); objective of Algorithm II."""
    import cvxpy as cp
    N = e.N
    hk = e.hk
    X = [cp.Variable((e.ne[i], e.ne[i]), symmetric=True, name=f"X{i}") for i in range(N)]
    Y = [cp.Variable((e.ne[i], e.ne[i]), symmetric=True, name=f"Y{i}") for i in range(N)]
    Xk = [cp.Parameter((e.ne[i], e.ne[i]), symmetric=True, name=f"Xk{i}",
                       value=np.eye(e.ne[i])) for i in range(N)]
    Yk = [cp.Parameter((e.ne[i], e.ne[i]), symmetric=True, name=f"Yk{i}",
                       value=np.eye(e.ne[i])) for i in range(N)]
    gam = [cp.Variable(nonneg=True, name=f"gamma{k}") if hk[k] else None
           for k in range(N)]
    named = []
    for i in range(N):
        I = np.eye(e.ne[i])
        named.append(posdef(f"station {i} coupling [[Y_{i}, I], [I, X_{i}]] >= 0 (5.47)",
                            sym_bmat([[Y[i]], [I, X[i]]]), 0.0))
        named.append(posdef(f"station {i} Lyapunov Y_{i} > 0 (5.45)", Y[i], margin))
    act = [k for k in range(N) if hk[k]]
    lmiB = _lmi_B(e, Y, gam)
    if lmiB is not None:
        named.append(negdef("LMI-B in Y (5.45)", lmiB, margin))
    lmiC = _lmi_C(e, X, gam)
    named.append(negdef("LMI-C in X (5.40)", lmiC, margin))
    cons = [L.constraint for L in named]
    if xi_min is not None:
        for k in act:
            cons.append(gam[k] <= (1.0 - 1e-7) / xi_min[k] ** 2)
    obj = sum(cp.trace(Yk[i] @ X[i]) + cp.trace(Xk[i] @ Y[i]) for i in range(N))
    c = cp.Parameter(nonneg=True, value=float(gamma_weight), name="c")
    if act:
        obj = obj + c * sum(hk[k] * gam[k] for k in act)
    prob = cp.Problem(cp.Minimize(obj), cons)
    return _CCL(prob, X, Y, gam, Xk, Yk, lmiB, lmiC, c, named)


def _lmiC_numpy(e: _Ext, X: list, gam: list) -> float:
    """Largest eigenvalue of LMI-C at given X blocks and gammas (numpy)."""
    N = e.N
    act = [k for k in range(N) if e.hk[k]]
    NC = dc.block_diag(e.NC)
    Ab = dc.block_diag(e.A)
    Xb = dc.block_diag(X)
    Hall = np.vstack([e.Hc[k] for k in act]) if act else np.zeros((0, sum(e.ne)))
    g = np.concatenate([np.full(e.hk[k], gam[k]) for k in act]) if act else np.zeros(0)
    Wh = np.diag(np.sqrt(np.concatenate(e.w)))
    top = NC.T @ (Xb @ Ab + Ab.T @ Xb) @ NC
    M = np.block([[top, NC.T @ Hall.T, NC.T @ Xb @ Wh],
                  [Hall @ NC, -np.diag(g), np.zeros((len(g), Xb.shape[0]))],
                  [Wh @ Xb @ NC, np.zeros((Xb.shape[0], len(g))), -np.eye(Xb.shape[0])]])
    return dc.max_eig(M)


# ----------------------------------------------------------------------------- Algorithm III

@dataclass
class _KStep:
    prob: Any
    K: list
    gam: list
    tau: Any
    Q: list
    wg: Any
    wt: Any
    cap: list
    s_m: Any = None
    prob_mm: Any = None
    tau_cap: Any = None
    named: list = field(default_factory=list)   # the LMIs of prob, as lmi.NamedLMI
    named_mm: Any = None                        # prob_mm's shifted BMI (5.35)


def _kstep_bmi(e: _Ext, Q: list, K: list, gam: list):
    """The matrix of the BMI (5.35) for fixed Q (Parameters or arrays), affine in the
    block-diagonal K_D and the gamma_k, from its lower triangle. Returns (matrix
    expression, dimension)."""
    N = e.N
    hk = e.hk
    act = [k for k in range(N) if hk[k]]
    lower = []
    CQ = [e.C[i] @ Q[i] for i in range(N)]
    for i in range(N):
        BKCQ = e.B[i] @ K[i] @ CQ[i]
        row = [_zeros(e.ne[i], e.ne[j]) for j in range(i)]
        row.append(e.A[i] @ Q[i] + Q[i] @ e.A[i].T + BKCQ + BKCQ.T + np.diag(e.w[i]))
        lower.append(row)
    for k in act:
        row = []
        for i in range(N):
            Hik = e.Hblock(k, i)
            row.append((Q[i] @ Hik.T).T if np.any(Hik) else _zeros(hk[k], e.ne[i]))
        row += [_zeros(hk[k], hk[l]) for l in act if l < k]
        row.append(-gam[k] * np.eye(hk[k]))
        lower.append(row)
    return dc.sym_bmat(lower), sum(e.ne) + sum(hk[k] for k in act)


def _gain_norm_lmi(Ki, tau, i: int):
    """||K_i||^2 <= tau as the named LMI [[tau I, K_i], [K_i', I]] >= 0 (Algorithm III's
    least-norm K_D), or None for an empty K_i."""
    r, c = Ki.shape
    if not (r and c):
        return None
    return posdef(f"station {i} gain norm [[tau I, K_{i}], [K_{i}', I]] >= 0 (Alg. III)",
                  sym_bmat([[tau * np.eye(r)], [Ki.T, np.eye(c)]]), 0.0)


def _gain_max_kstep(e: _Ext, K: list, kap, alpha: float) -> list:
    """||K_i||_2 <= kappa_i on the returned realization K_i - alpha bd(I_nc, 0) (the
    alpha shift is undone on A_ci) as [[kappa I, K_i], [K_i', kappa I]] >= 0: exact,
    K_D being Algorithm III's own variable."""
    out = []
    for i, Ki in enumerate(K):
        r, c = Ki.shape
        if not (r and c) or kap is None:
            continue
        shift = np.zeros((r, c))
        shift[:e.nc[i], :e.nc[i]] = alpha * np.eye(e.nc[i])
        Kr = Ki - shift if alpha else Ki
        out.append(posdef(f"station {i} gain bound ||K_{i}|| <= {kap[i]:.4g} "
                          f"[[kappa I, K_{i}], [K_{i}', kappa I]] >= 0 (gain_max)",
                          sym_bmat([[kap[i] * np.eye(r)], [Kr.T, kap[i] * np.eye(c)]]),
                          0.0))
    return out


def _build_kstep(e: _Ext, *, margin: float, gain_max=None, alpha: float = 0.0
                 ) -> _KStep:
    """The BMI (5.35) as an LMI in block-diagonal K_D for Q fixed (a Parameter);
    ``gain_max``: kappa_i of :func:`_gain_max_kstep`."""
    import cvxpy as cp
    N = e.N
    hk = e.hk
    act = [k for k in range(N) if hk[k]]
    Q = [cp.Parameter((e.ne[i], e.ne[i]), symmetric=True, name=f"Q{i}",
                      value=np.eye(e.ne[i])) for i in range(N)]
    K = [cp.Variable((e.nc[i] + e.m[i], e.nc[i] + e.q[i]), name=f"K{i}")
         for i in range(N)]
    gam = [cp.Variable(nonneg=True, name=f"g{k}") if hk[k] else None for k in range(N)]
    cap = [cp.Parameter(nonneg=True, name=f"cap{k}", value=1e6) if hk[k] else None
           for k in range(N)]
    tau = cp.Variable(nonneg=True, name="tau")
    wg = cp.Parameter(nonneg=True, value=1.0, name="wg")
    wt = cp.Parameter(nonneg=True, value=1e-6, name="wt")
    # the max-margin stage (its own problem, same variables and parameters): maximise s
    # in BMI(K) <= -(margin + s) I, 0 <= s <= 1, with tau <= tau_cap (||K_i||^2 bound)
    s_m = cp.Variable(name="s_margin")
    tau_cap = cp.Parameter(nonneg=True, value=1e4, name="tau_cap")
    bmi, dim = _kstep_bmi(e, Q, K, gam)
    named = [negdef("BMI (5.35) in K_D at Q = Y*", bmi, margin)]
    cons = [named[0].constraint]
    named_mm = negdef("BMI (5.35) + s I in K_D at Q = Y* (max-margin stage)",
                      bmi + s_m * np.eye(dim), margin)
    cons_mm = [named_mm.constraint, s_m >= 0, s_m <= 1, tau <= tau_cap]
    for i in range(N):
        L = _gain_norm_lmi(K[i], tau, i)
        if L is not None:
            named.append(L)
            cons.append(L.constraint)
    for L in _gain_max_kstep(e, K, gain_max, alpha):
        named.append(L)
        cons.append(L.constraint)
    for k in act:
        cons.append(gam[k] <= cap[k])
    gsum = sum(hk[k] * gam[k] for k in act) if act else 0
    prob = cp.Problem(cp.Minimize(wg * gsum + wt * tau), cons)
    prob_mm = cp.Problem(cp.Maximize(s_m), cons[1:] + cons_mm)
    return _KStep(prob, K, gam, tau, Q, wg, wt, cap, s_m, prob_mm, tau_cap, named,
                  named_mm)


def _kstep_solve(ks: _KStep, e: _Ext, Qs: list, *, xi_min, name, opts, relax: float,
                 k_step: str = "least_norm", k_bound: float = 100.0):
    """Algorithm III at Q = Y*: least tr(Gamma), then, with Gamma relaxed by ``relax``,
    either the least-norm K_D (``k_step="least_norm"``) or the K_D of largest margin
    of (5.35), ||K_i|| <= ``k_bound`` (``"max_margin"``, the well-centred point a
    feasibility solver such as the LMI Toolbox's feasp returns).

    Returns (ok, K blocks, gammas, infos, message).
    """
    N = e.N
    act = [k for k in range(N) if e.hk[k]]
    for i in range(N):
        ks.Q[i].value = dc.sym(Qs[i])
    base_cap = [1e6 if xi_min is None else (1.0 - 1e-7) / xi_min[k] ** 2
                for k in range(N)]
    for k in act:
        ks.cap[k].value = base_cap[k]
    ks.wg.value, ks.wt.value = 1.0, 1e-6
    info1 = _solve(ks.prob, name, opts)
    infos = [info1]
    if info1["status"] not in dc.OK_STATUSES:
        worst = dc.binding_lmi(ks.named)
        return False, None, None, infos, (f"Algorithm III: the LMI in K_D at Q = Y* is "
                                          f"infeasible (status {info1['status']})"
                                          + (f"; most violated: {worst}" if worst else ""))
    g1 = [None if ks.gam[k] is None else float(ks.gam[k].value) for k in range(N)]
    K1 = [np.asarray(K.value, dtype=float) for K in ks.K]
    # secondary aim: least-norm K_D with Gamma relaxed slightly
    for k in act:
        ks.cap[k].value = min(base_cap[k], g1[k] * (1.0 + relax) + 1e-9)
    if k_step == "max_margin":
        ks.tau_cap.value = float(k_bound) ** 2
        what = "max-margin K_D (||K_i|| <= %g, Gamma relaxed by %.0e)" % (k_bound, relax)
        info2 = _solve(ks.prob_mm, name, opts)
    else:
        ks.wg.value, ks.wt.value = 0.0, 1.0
        what = "least-norm K_D (Gamma relaxed by %.0e)" % relax
        info2 = _solve(ks.prob, name, opts)
    infos.append(info2)
    if info2["status"] in dc.OK_STATUSES:
        g = [None if ks.gam[k] is None else float(ks.gam[k].value) for k in range(N)]
        Kb = [np.asarray(K.value, dtype=float) for K in ks.K]
        if k_step == "max_margin":
            what += f", margin {float(ks.s_m.value):.3g}"
        return True, Kb, g, infos, what
    return True, K1, g1, infos, f"least-Gamma K_D ({k_step} stage failed)"


# ----------------------------------------------------------------------------- certificate

def _controllers(plant, e: _Ext, Kb: list) -> DecentralizedController:
    local = []
    for i in range(e.N):
        nc = e.nc[i]
        Ki = Kb[i]
        Ac, Bc = Ki[:nc, :nc], Ki[:nc, nc:]
        Cc, Dc = Ki[nc:, :nc], Ki[nc:, nc:]
        sy, su = plant.output_slices[i], plant.input_slices[i]
        local.append(StateSpaceController(
            A=Ac, B=Bc, C=Cc, D=Dc, name=plant.subsystem_names[i],
            state_names=tuple(f"{plant.subsystem_names[i]}.xc{j}" for j in range(nc)),
            input_names=plant.output_names[sy], output_names=plant.input_names[su]))
    return DecentralizedController(tuple(local))


def _tf_coeffs(ctrl: DecentralizedController) -> tuple:
    out = []
    for k in ctrl.local:
        chans = []
        if k.n_inputs and k.n_outputs:
            tf = k.transfer_function()
            for r in range(k.n_outputs):
                for c in range(k.n_inputs):
                    chans.append({"output": r, "input": c,
                                  "num": np.asarray(tf.num[r][c], dtype=float),
                                  "den": np.asarray(tf.den[r][c], dtype=float)})
        out.append({"name": k.name, "channels": tuple(chans)})
    return tuple(out)


def _cover_and_gains(plant, e: _Ext, Kb: list, Hc_orig: list, kap, reasons: list):
    """rho_i of the certificate: nominal_cover_ratio of M, or on a CoupledPlant the
    cover ratios of the actual coupling M~_eff(K) by the H~_i of the LMIs; with
    ``kap`` the bound ||K_i|| <= kappa_i checked on the returned gains."""
    from pssynth.synthesis.coupled import CoupledPlant
    if kap is not None:
        for i, K in enumerate(Kb):
            nk = float(np.linalg.norm(K, 2)) if K.size else 0.0
            if nk > kap[i] * (1 + 1e-6):
                reasons.append(f"gain_max: ||K_{i}|| = {nk:.6g} exceeds kappa_{i} = "
                               f"{kap[i]:.6g}")
    if isinstance(plant, CoupledPlant):
        return plant.cover_ratios(Kb, e.nc, Hc_orig)
    return nominal_cover_ratio(plant)


def _certify(plant, e: _Ext, Qs: list, Kb: list, gam: list, X: list | None,
             Y: list | None, *, margin, xi_min, alpha=0.0, kap=None):
    N = e.N
    reasons: list[str] = []
    thr = 0.1 * margin
    ctrl = _controllers(plant, e, Kb)
    # original coordinates: Q = T~ Q_s T~'
    Qo = [(Q * tt[:, None]) * tt[None, :] for Q, tt in zip(Qs, e.t)]
    At, Bt, Ct = [], [], []
    for i in range(N):
        a, b, c = extended_subsystem(*plant.block(i), e.nc[i])
        At.append(a)
        Bt.append(b)
        Ct.append(c)
    Acl_D = dc.block_diag([a + b @ K @ c for a, b, c, K in zip(At, Bt, Ct, Kb)])
    tall = np.concatenate(e.t)
    Hc_orig = [h / tall[None, :] for h in e.Hc]
    hk = e.hk
    g = np.array([1.0 if hk[k] == 0 else gam[k] for k in range(N)])
    Qb = dc.block_diag(Qo)
    val = None
    for bump in (0.0, 1e-9, 1e-7, 1e-5, 1e-3):
        gb = g * (1.0 + bump)
        val = -dc.max_eig(closed_loop_lmi(Acl_D, Qb, Hc_orig, gb, alpha=alpha))
        if val >= thr:
            g = gb
            break
    lmi = {"bmi_5_35 (-max eig)": val, "Q (min eig)": min(dc.min_eig(Q) for Q in Qo)}
    if val < thr and np.all(g > 0):
        # the same inequality by its Schur complement: with gamma_k near 1e15 (xi_k near
        # 1e-8, e.g. Q_s from the damping stage's Lyapunov equations) the full matrix's
        # eigenvalues are lost to round-off (error ~ eps gamma), Psi's are not
        sval = schur_lmi_value(Acl_D, Qb, Hc_orig, g, alpha=alpha)
        lmi["bmi_5_35 Schur complement (-max eig)"] = sval
        val = max(val, sval)
    if X is not None and Y is not None:
        lmi["coupling [[Y,I],[I,X]] (min eig)"] = min(
            dc.min_eig(np.block([[y, np.eye(len(y))], [np.eye(len(y)), x]]))
            for x, y in zip(X, Y))
        lmi["lmi_C at X (-max eig)"] = -_lmiC_numpy(e, X, [
            1.0 if gg is None else gg for gg in gam])
    xi = np.array([np.inf if hk[k] == 0 else 1.0 / np.sqrt(g[k]) for k in range(N)])
    lmi_ok = val >= thr and lmi["Q (min eig)"] > 0
    if not lmi_ok:
        reasons.append(f"BMI (5.35) not satisfied at the returned point (max eig {-val:.3g})")
    ms = dc.modal_summary(full_closed_loop(plant, ctrl))
    rho = _cover_and_gains(plant, e, Kb, Hc_orig, kap, reasons)
    covered = bool(lmi_ok and np.all(xi >= rho * (1 + 1e-9)))
    stable = ms["spectral_abscissa"] < 0
    by = "lyapunov" if covered and stable else ("eigenvalues" if stable else "none")
    if not stable:
        reasons.append(f"full-plant closed loop with the controllers is unstable "
                       f"(spectral abscissa {ms['spectral_abscissa']:.4g})")
    reasons += dc.coverage_notes(xi, rho, by, xi_min, alpha, covered,
                                 ms["spectral_abscissa"], inequality="the BMI (5.35)")
    unstable = tuple(i for i, k in enumerate(ctrl.local) if not k.is_stable)
    if unstable:
        reasons.append(f"note: local controllers {list(unstable)} are open-loop unstable "
                       "(their A_ci has eigenvalues with Re >= 0)")
    fails = [r for r in reasons if not r.startswith("note:")]
    details = {"eigenvalues": ms["eigenvalues"],
               "min_damping_oscillatory": ms["min_damping_oscillatory"],
               "nominal_cover_ratio": tuple(float(v) for v in rho),
               "nominal_certified_by": by,
               "cond_Q_i": tuple(float(np.linalg.cond(Q)) for Q in Qo),
               "gamma_certified": tuple(float(v) for v in g),
               "controller_poles": tuple(k.poles for k in ctrl.local),
               "unstable_controllers": unstable,
               "gain_norms_K_i": tuple(float(np.linalg.norm(K, 2)) if K.size else 0.0
                                       for K in Kb)}
    if X is not None and Y is not None:
        details["trace_XY_minus_n"] = float(sum(np.sum(x * y) for x, y in zip(X, Y))
                                            - sum(e.ne))
    cert = Certificate(certified=not fails, reasons=tuple(reasons),
                       spectral_abscissa=ms["spectral_abscissa"],
                       min_damping=ms["min_damping"], xi=tuple(xi), lmi_min_eigs=lmi,
                       margin=thr, details=details)
    return cert, ctrl, Qo, xi, by, unstable


# ----------------------------------------------------------------------------- options

@dataclass(frozen=True)
class DynamicOptions:
    """Options of :func:`dynamic_output_feedback` (Algorithms II + III) and of
    :func:`~pssynth.synthesis.algorithms.algorithm2_3_dynamic_multi.dynamic_output_feedback_multi`;
    every field can also be given to them by name.

    Parameters
    ----------
    gamma_weight : float
        Weight c of tr(Gamma) in the Algorithm II objective
        tr(Y_k X + X_k Y) + c tr(Gamma) (eq. 5.48); larger values favour larger xi_i.
        When an iteration reduces tr(X_k Y_k) - n~ by less than 1 % (the c tr(Gamma) term
        absorbing the decrease, so that (5.49) gives t ~ 0), c is divided by 10
        (eventually 0) for the next iterations,
        so that tr(X_k Y_k) keeps decreasing; each log entry records the c used.
    alpha : float
        alpha-degree of stability (Remark 5.1): (5.35) with + 2 alpha Q, implemented as
        the shift A~_i -> A~_i + alpha I of the extended subsystems (controller states
        included) and undone on A_ci; with xi_i >= 1 the full closed loop then has all
        eigenvalues with Re < -alpha.
    max_iter : int
        Limit on the outer iterations of Algorithm II.
    tol : float
        Stop when tr(X_k Y_k) - n~ < tol (n~ = sum n~_i).
    time_limit_s : float, optional
        Wall-time limit for Algorithm II (checked between iterations).
    margin : float
        Strictness margin ("< 0" as "<= -margin I"); the certificate needs margin / 10
        (default :data:`~pssynth.synthesis.lmi.CERTIFIED_LMI_MARGIN`).
    solver : str or dict, optional
        ``"barrier"``: the structured log-det barrier of ``_blocklmi`` for LMI-B
        (5.45), LMI-C (5.40), the couplings (5.47) and Algorithm III's LMI in K_D
        (:mod:`pssynth.synthesis.algorithms._dynamic_barrier`; its
        ``solver_options`` are ``box``, ``gap_rtol``, ``max_newton``); a cvxpy solver
        name or dict with "name". Default: Clarabel (tolerances 1e-8) while the
        largest LMI (:func:`lmi_size`) is at most
        :data:`~pssynth.synthesis.algorithms.algorithm1_static.BARRIER_MIN_SIZE`,
        the barrier above.
    progress : callable, optional
        Called with each iteration's log entry (a dict, Table 5.3 columns).
    raise_on_failure : bool
        Raise :class:`~pssynth.errors.InfeasibleError` on failure (``binding`` says
        which stage failed), else return a result with ``success=False``.
    xi_min : float or sequence of float, optional
        Least interconnection bounds: gamma_i <= 1 / xi_min_i^2 in LMI-B, LMI-C and in
        Algorithm III. ``xi_min=1`` insists on a Lyapunov proof of the nominal loop.
    scaling : None, "balance" or (n,) array
        Diagonal scaling of the plant states (exact transformation of every LMI, as in
        :func:`~pssynth.synthesis.algorithms.algorithm1_static.static_output_feedback`).
    relax : float
        Relative relaxation of Gamma* in Algorithm III's second stage.
    k_step : {"least_norm", "max_margin"}
        Algorithm III's second stage (after least tr(Gamma) at Q = Y*): the least-norm
        K_D (the secondary aim of ``docs/algorithms.md``, "Algorithms II and III"), or
        the K_D that maximises the margin s of
        (5.35) <= -s I with ||K_i||_2 <= ``k_bound`` (the well-centred point that a
        feasibility solver returns; the dissertation used the LMI Toolbox).
    k_bound : float
        Bound on ||K_i||_2 in the ``"max_margin"`` stage.
    solver_options : dict, optional
        Extra solver options.
    gain_max : float or sequence of float, optional
        kappa_i: ||K_i||_2 <= kappa_i on each returned realization K_i = [[A_ci, B_ci],
        [C_ci, D_ci]], an exact LMI of Algorithm III (both of its stages) checked by the
        certificate; on a :class:`~pssynth.synthesis.coupled.CoupledPlant` it also
        sizes the bound of the gain-dependent couplings (replacing the plant's).
    zeta_min : float, optional
        Damping requirement: the least damping ratio of every scenario's closed-loop
        modes in ``damping_band_rad_s`` (:mod:`pssynth.synthesis.damping_band`, the
        guard below the band on). The criterion (5.35) bounds the interconnection and
        does not damp, so a damping stage follows Algorithm III when its K_D falls
        short: the max-min damping of the multi-scenario tuner on the free entries of
        K_D (the stations' realizations) over every scenario's full and decoupled loops,
        from Algorithm III's K_D (and ``damping_starts`` - 1 random starts), then a
        P-step of (5.35) per scenario at the damped K_D, which the certificate needs. The
        certificate also checks the requirement by eigenvalues. Given to
        :func:`dynamic_output_feedback`, the design runs as the multi-model form with
        one scenario.
    damping_band_rad_s : (float, float), optional
        The band of the requirement (rad/s); None: every oscillatory mode.
    damping_iter : int
        Iterations of each phase of the damping stage.
    damping_starts : int
        Starts of the damping stage: Algorithm III's K_D, then seeded random ones (the
        best is kept).
    """

    gamma_weight: float = 0.1
    alpha: float = 0.0
    max_iter: int = 50
    tol: float = 1e-6
    time_limit_s: float | None = None
    margin: float = CERTIFIED_LMI_MARGIN
    solver: Any = None
    progress: Callable[[dict], Any] | None = None
    raise_on_failure: bool = True
    xi_min: Any = None
    scaling: Any = None
    relax: float = 1e-2
    k_step: str = "least_norm"
    k_bound: float = 100.0
    solver_options: dict | None = None
    gain_max: Any = None
    zeta_min: float | None = None
    damping_band_rad_s: tuple[float, float] | None = None
    damping_iter: int = 200
    damping_starts: int = 2


def _check_k_step(k_step) -> None:
    if k_step not in ("least_norm", "max_margin"):
        raise SynthesisInputError(f"k_step: expected 'least_norm' or 'max_margin', got "
                                  f"{k_step!r}", field="k_step",
                                  expected="least_norm | max_margin", got=k_step)


def _xi_vector(xi_min, N: int):
    """``xi_min`` as N values (a scalar is repeated), or None."""
    if xi_min is None:
        return None
    xi_v = np.atleast_1d(np.asarray(xi_min, dtype=float))
    return np.full(N, float(xi_v[0])) if xi_v.size == 1 else xi_v


def _validate(plant, orders, o: DynamicOptions):
    """Checked inputs of Algorithms II + III: (controller orders n_ci, xi_min vector)."""
    from pssynth.synthesis.coupled import CoupledPlant
    require_continuous(plant, "dynamic_output_feedback")
    if not isinstance(plant, (InterconnectedPlant, CoupledPlant)):
        raise SynthesisInputError(
            f"plant: expected an InterconnectedPlant, got {type(plant).__name__}",
            field="plant", expected="InterconnectedPlant", got=type(plant).__name__)
    N = plant.N
    nc = _orders(orders, N)
    _check_k_step(o.k_step)
    require_no_unstable_fixed_modes(plant, "dynamic_output_feedback", max(0.0, o.alpha))
    for name_, lo in (("gamma_weight", 0.0), ("alpha", 0.0), ("tol", 0.0),
                      ("margin", 0.0), ("relax", 0.0), ("k_bound", 0.0)):
        v = getattr(o, name_)
        if not np.isfinite(v) or v < lo or (name_ in ("margin", "k_bound") and v <= 0):
            raise SynthesisInputError(f"{name_}: expected a finite value >= {lo}, got {v}",
                                      field=name_, expected=f">= {lo}", got=v)
    if int(o.max_iter) < 0:
        raise SynthesisInputError(f"max_iter: expected >= 0, got {o.max_iter}",
                                  field="max_iter", expected=">= 0", got=o.max_iter)
    xi_v = _xi_vector(o.xi_min, N)
    if xi_v is not None and (xi_v.shape != (N,) or np.any(xi_v <= 0)):
        raise SynthesisInputError(f"xi_min: expected a positive scalar or {N} values, "
                                  f"got {o.xi_min!r}", field="xi_min",
                                  expected=f"({N},)", got=o.xi_min)
    return nc, xi_v


# ----------------------------------------------------------------------------- run state

@dataclass
class _Run:
    """The state one run of Algorithms II + III shares between its phases: the inputs,
    the compiled problems (LMI-B/LMI-C of Algorithm II, the LMI in K_D of Algorithm
    III), the Table 5.3 log and the timings; also the context of :func:`_fail`."""
    plant: Any
    o: DynamicOptions
    nc: list
    xi_v: Any
    name: str
    opts: dict
    e: _Ext
    settings: dict
    t_start: float
    ccl: Any = None
    ks: Any = None
    kap: Any = None
    gain_fail_Y: list = field(default_factory=list)
    log: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    kinfo: list = field(default_factory=list)
    last_fail: str = ""

    def record(self, entry: dict) -> None:
        """Append a log entry and report it to ``progress``."""
        self.log.append(entry)
        if self.o.progress is not None:
            self.o.progress(dict(entry))

    def add_solve(self, info: dict) -> None:
        """Add a solve's compile and solve times."""
        self.timings["compile_s"] += info["compile_s"]
        self.timings["solve_s"] += info["solve_s"]


def _settings(nc, o: DynamicOptions, xi_v, name, opts) -> dict:
    return {"orders": tuple(nc), "gamma_weight": o.gamma_weight, "alpha": o.alpha,
            "max_iter": int(o.max_iter), "tol": o.tol, "time_limit_s": o.time_limit_s,
            "margin": o.margin, "xi_min": None if xi_v is None else tuple(xi_v),
            "scaling": o.scaling if isinstance(o.scaling, (str, type(None))) else "given",
            "relax": o.relax, "k_step": o.k_step, "k_bound": o.k_bound, "solver": name,
            "solver_options": opts}


def _setup(plant, nc, xi_v, o: DynamicOptions, t_start: float, e: _Ext | None = None
           ) -> _Run:
    """Prepare the extended, scaled data (eqs. 5.26-5.28; unless ``e`` is given) and
    compile both problems once: LMI-B (5.45), LMI-C (5.40) with the coupling (5.47) of
    Algorithm II, and the LMI in K_D of Algorithm III."""
    kap = _kappa(plant, o)
    if e is None:
        e = _prepare(plant, nc, o.scaling, o.alpha, H_ext=_coupled_H(plant, nc))
    name, opts = _route(o.solver, o.solver_options, lmi_size(e))
    if name == "BARRIER" and kap is not None:
        # the barrier route has no gain bound: Clarabel where the size chose it, a
        # refusal where the caller asked for the barrier
        if str(o.solver or "").upper() == "BARRIER":
            raise SynthesisInputError(
                "gain_max: not available with solver='barrier' (the structured barrier "
                "route has no gain-norm LMI); use the default solver",
                field="gain_max", expected="solver != 'barrier'", got=o.solver)
        name, opts = dc.resolve_solver(None, o.solver_options)
    if name == "BARRIER":
        opts = db.check_options(opts)
    run = _Run(plant=plant, o=o, nc=nc, xi_v=xi_v, name=name, opts=opts, e=e,
               settings=_settings(nc, o, xi_v, name, opts), t_start=t_start, kap=kap)
    run.settings["gain_max"] = None if kap is None else tuple(float(v) for v in kap)
    t0 = time.perf_counter()
    if name == "BARRIER":
        run.ccl = db.BarrierCCL(e, gamma_weight=o.gamma_weight, xi_min=xi_v,
                                margin=o.margin)
        run.ks = db.BarrierKStep(e, margin=o.margin)
    else:
        run.ccl = _build_ccl(e, gamma_weight=o.gamma_weight, xi_min=xi_v,
                             margin=o.margin)
        run.ks = _build_kstep(e, margin=o.margin, gain_max=kap, alpha=o.alpha)
    run.timings = {"build_s": time.perf_counter() - t0, "compile_s": 0.0, "solve_s": 0.0}
    return run


def _kappa(plant, o: DynamicOptions):
    """kappa_i: the CoupledPlant's (set from gain_max by :func:`_coupled_plant`) or
    ``o.gain_max``; None without a bound."""
    from pssynth.synthesis.coupled import CoupledPlant, gain_max_vector
    if isinstance(plant, CoupledPlant):
        return None if plant.gain_max is None else np.asarray(plant.gain_max, float)
    return gain_max_vector(o.gain_max, plant.N)


def _coupled_H(plant, nc):
    """A CoupledPlant's bounding matrices on the extended state (None otherwise, and
    where no coupling depends on the gains: then its H_list() bounds M as before)."""
    from pssynth.synthesis.coupled import CoupledPlant
    return plant.extended_H(nc) if isinstance(plant, CoupledPlant) and \
        plant.has_gain_couplings else None


def _coupled_plant(plant, o: DynamicOptions):
    """A GeneralizedPlant as a CoupledPlant (w -> z kept), a CoupledPlant with
    ``o.gain_max`` applied; other plants unchanged."""
    from dataclasses import replace

    from pssynth.synthesis.coupled import CoupledPlant
    from pssynth.synthesis.plant import GeneralizedPlant
    if isinstance(plant, GeneralizedPlant):
        return CoupledPlant.from_generalized(plant, o.gain_max)
    if isinstance(plant, CoupledPlant) and o.gain_max is not None:
        return replace(plant, gain_max=o.gain_max)
    return plant


def lmi_size(e: _Ext) -> int:
    """Largest LMI of Algorithms II + III: LMI-C (5.40), of size
    sum_i (rank N_C,i + n~_i) + sum_k h_k, or the BMI (5.35), sum_i n~_i + sum_k h_k.
    Above :data:`~pssynth.synthesis.algorithms.algorithm1_static.BARRIER_MIN_SIZE` the
    default solver is the structured barrier
    (:mod:`pssynth.synthesis.algorithms._dynamic_barrier`)."""
    h = sum(e.hk)
    return int(max(sum(nc.shape[1] for nc in e.NC) + sum(e.ne) + h, sum(e.ne) + h))


def _solve(prob, name: str, opts: dict) -> dict:
    """``dc.solve`` for a cvxpy problem; the barrier route's problems
    (:mod:`pssynth.synthesis.algorithms._dynamic_barrier`) solve themselves (the same
    info dict)."""
    if name == "BARRIER":
        return prob.solve(opts)
    return dc.solve(prob, name, opts)


def _values(vs) -> list:
    return [dc.sym(np.asarray(v.value, dtype=float)) for v in vs]


def _gamma_values(gs) -> list:
    return [None if g is None else float(g.value) for g in gs]


def _trace(Xk, Yk) -> float:
    return sum(float(np.sum(x * y)) for x, y in zip(Xk, Yk))


# ----------------------------------------------------------------------------- Algorithm II

def _initial_point(run: _Run):
    """Step 0 of Algorithm II: a feasible point of LMI-B, LMI-C and the coupling
    (objective tr(X) + tr(Y) + c tr(Gamma)). Returns ``(X_0, Y_0, gamma_0, tr(X_0 Y_0))``
    or a failed result (binding ``"lmi_B_C"``, or ``"numerical"`` on solver_error)."""
    t0 = time.perf_counter()
    info = _solve(run.ccl.prob, run.name, run.opts)
    run.add_solve(info)
    status = info["status"]
    if status not in dc.OK_STATUSES:
        run.record({"iteration": 0, "inner_iterations": info["iterations"],
                    "trace_XY": None, "objective": None, "t": None,
                    "time_s": time.perf_counter() - t0, "status": status})
        if status == "solver_error":
            return _fail(run, "numerical", status,
                         "LMI-B/LMI-C/coupling could not be solved (solver_error, also "
                         "without equilibration): infeasibility is NOT proven; try "
                         "scaling='balance' or another solver")
        return _fail(run, "lmi_B_C", status,
                     f"LMI-B/LMI-C with the coupling [[Y, I], [I, X]] >= 0 are "
                     f"infeasible (status {status}): no decentralized controller "
                     f"satisfies the robust condition (5.35)"
                     + (" with this xi_min; lower xi_min" if run.xi_v is not None else
                        "; check stabilisability/detectability of each subsystem"))
    Xk, Yk, gk = _values(run.ccl.X), _values(run.ccl.Y), _gamma_values(run.ccl.gam)
    trk = _trace(Xk, Yk)
    run.record({"iteration": 0, "inner_iterations": info["iterations"], "trace_XY": trk,
                "objective": float(run.ccl.prob.value), "t": None,
                "time_s": time.perf_counter() - t0, "status": status})
    return Xk, Yk, gk, trk


def _ccl_step(run: _Run, k: int, Xk, Yk, gk, trk):
    """One cone-complementarity iteration k of Algorithm II: the linearised problem
    min tr(Y_k X + X_k Y) + c tr(Gamma) (eq. 5.48), the exact line search (5.49), and
    the weakening of c when the c tr(Gamma) term took the decrease.

    Returns ``(X_k+1, Y_k+1, gamma_k+1, tr, stop)``; ``stop`` is non-empty when the
    solver failed (then the point is unchanged)."""
    ccl, ntil = run.ccl, sum(run.e.ne)
    t0 = time.perf_counter()
    for i in range(run.e.N):
        ccl.Xk[i].value = Xk[i]
        ccl.Yk[i].value = Yk[i]
    info = _solve(ccl.prob, run.name, run.opts)
    run.add_solve(info)
    if info["status"] not in dc.OK_STATUSES:
        run.record({"iteration": k, "inner_iterations": info["iterations"],
                    "trace_XY": trk, "objective": None, "t": None,
                    "time_s": time.perf_counter() - t0, "status": info["status"]})
        return Xk, Yk, gk, trk, f"solver failed at iteration {k} (status {info['status']})"
    Xs, Ys, gs = _values(ccl.X), _values(ccl.Y), _gamma_values(ccl.gam)
    dX = [a - b for a, b in zip(Xs, Xk)]
    dY = [a - b for a, b in zip(Ys, Yk)]
    t, fnew = line_search_trace(Xk, Yk, dX, dY)
    c_used = float(ccl.c.value)
    slow = (trk - fnew) < 0.01 * max(trk - ntil, 0.0)
    if slow and c_used > 0:
        # the c tr(Gamma) term took (almost) the whole decrease of the linearised
        # objective, so (5.49) gives t ~ 0 and the next subproblem is nearly the
        # same: weaken c so that tr(XY) can decrease
        ccl.c.value = (c_used * 0.1 if c_used > 1e-6 * max(run.o.gamma_weight, 1e-300)
                       else 0.0)
    Xk = [a + t * d for a, d in zip(Xk, dX)]
    Yk = [a + t * d for a, d in zip(Yk, dY)]
    gk = [None if a is None else a + t * (b - a) for a, b in zip(gk, gs)]
    trk = _trace(Xk, Yk)
    run.record({"iteration": k, "inner_iterations": info["iterations"],
                "trace_XY": trk, "objective": float(ccl.prob.value), "t": t,
                "sum_gamma": float(sum(g for g in gk if g is not None)),
                "gamma_weight": c_used,
                "time_s": time.perf_counter() - t0, "status": info["status"]})
    return Xk, Yk, gk, trk, ""


def _run_algorithm_ii(run: _Run, Xk, Yk, gk, trk):
    """Algorithm II (Section 5.3, eqs. 5.39-5.49) from the step-0 point, trying
    Algorithm III whenever tr(XY) - n~ < tol or X = Y_k^-1 satisfies LMI-C.

    Returns ``(best, stop, X_k, Y_k)``: ``best`` the certified design of
    :func:`_run_algorithm_iii` (None without one), ``stop`` why the iteration ended."""
    o, ntil = run.o, sum(run.e.ne)
    best, stall, k = None, 0, 0
    while True:
        gap = trk - ntil
        if gap < o.tol:
            best = _run_algorithm_iii(run, Yk, Xk, k)
            stop = f"converged: tr(XY) - n~ = {gap:.3g} < tol = {o.tol:g}"
            break
        # cheap numpy test: does X = Y_k^-1 satisfy LMI-C? then K exists (unstructured)
        Xinv = [np.linalg.inv(y) for y in Yk]
        if _lmiC_numpy(run.e, Xinv, [1.0 if g is None else g for g in gk]) < -0.1 * o.margin:
            best = _run_algorithm_iii(run, Yk, Xk, k)
            if best is not None:
                stop = (f"controller found at iteration {k}: X = Y_k^-1 satisfies LMI-C "
                        f"(tr(XY) - n~ = {gap:.3g})")
                break
        if k >= int(o.max_iter):
            stop = f"iteration limit max_iter = {o.max_iter} reached (tr(XY) - n~ = {gap:.3g})"
            break
        if o.time_limit_s is not None and time.perf_counter() - run.t_start > o.time_limit_s:
            stop = f"time limit {o.time_limit_s:g} s reached (tr(XY) - n~ = {gap:.3g})"
            break
        k += 1
        prev = trk
        Xk, Yk, gk, trk, stop = _ccl_step(run, k, Xk, Yk, gk, trk)
        if stop:
            break
        tiny = prev - trk < max(1e-9 * ntil, 1e-3 * o.tol)
        stall = stall + 1 if tiny and float(run.ccl.c.value) == 0.0 else 0
        if stall >= 3:
            stop = f"no progress: tr(XY) decreased by < {max(1e-9 * ntil, 1e-3 * o.tol):.1g} " \
                   f"in 3 iterations (tr(XY) - n~ = {trk - ntil:.3g})"
            break
    if best is None and not stop.startswith("converged"):
        # last attempt at the final point
        best = _run_algorithm_iii(run, Yk, Xk, k)
    return best, stop, Xk, Yk


# ----------------------------------------------------------------------------- Algorithm III

def _run_algorithm_iii(run: _Run, Y_, X_, at: int):
    """Algorithm III at Q = Y_ (Theorem 5.3: the BMI (5.35) as an LMI in K_D), the
    alpha shift undone on A_ci, then the numpy certificate.

    Returns ``(certificate tuple, K blocks, gammas, message, at)`` of a certified
    design, or None (the reason in ``run.last_fail``)."""
    o, e = run.o, run.e
    ok, Kb, gam, infos, msg = _kstep_solve(run.ks, e, Y_, xi_min=run.xi_v, name=run.name,
                                           opts=run.opts, relax=o.relax, k_step=o.k_step,
                                           k_bound=o.k_bound)
    if ok and o.alpha:
        Kb = [np.array(Kq) for Kq in Kb]
        for i_, Kq in enumerate(Kb):
            Kq[:e.nc[i_], :e.nc[i_]] -= o.alpha * np.eye(e.nc[i_])
    for inf in infos:
        run.add_solve(inf)
    run.kinfo.append({"at_iteration": at, "stage": "Algorithm III", "message": msg,
                      "statuses": [i_["status"] for i_ in infos],
                      "inner_iterations": [i_["iterations"] for i_ in infos],
                      "wall_s": sum(i_["wall_s"] for i_ in infos)})
    if not ok:
        run.last_fail = msg
        if run.kap is not None and len(run.gain_fail_Y) < 3:
            run.gain_fail_Y.append([np.array(y) for y in Y_])
        return None
    cert = _certify(run.plant, e, Y_, Kb, gam, X_, Y_, margin=o.margin, xi_min=run.xi_v,
                    alpha=o.alpha, kap=run.kap)
    # the named LMIs at the solvers' last points: LMI-B/C and the coupling (5.40)-(5.47)
    # at Algorithm II's last subproblem, (5.35) and the gain norms at Algorithm III's
    named = run.ccl.named + ([] if "stage failed" in msg else run.ks.named + (
        [run.ks.named_mm] if msg.startswith("max-margin") else []))
    cert = (dc.with_named_lmis(cert[0], named),) + cert[1:]
    if not cert[0].certified:
        run.last_fail = "Algorithm III K_D failed the numpy certificate: " + \
            cert[0].summary()
        return None
    return (cert, Kb, gam, msg, at)


# ----------------------------------------------------------------------------- result

def _result(run: _Run, best, stop: str, Xk, Yk) -> DynamicOFResult:
    """The result of a run: the certified design ``best`` with its certificate, or the
    failure (binding ``"certificate"`` or ``"coupling"``) when there is none."""
    run.timings["total_s"] = time.perf_counter() - run.t_start
    log, nc = run.log, run.nc
    solver_info = {"name": run.name, "version": _solver_version(run.name),
                   "status": log[-1]["status"] if log else "", "tolerances": run.opts,
                   "algorithm_III": tuple(run.kinfo)}
    if best is None:
        reason = run.last_fail or "Algorithm III was not reached"
        binding = "certificate" if "certificate" in reason else "coupling"
        if run.kap is not None and run.last_fail:
            binding, reason = _gain_max_diagnosis(run, Yk, binding, reason)
        return _fail(run, binding, solver_info["status"],
                     f"no certified decentralized controller of orders {nc}: {reason}; "
                     f"Algorithm II stopped: {stop}. Try more iterations (max_iter), a "
                     f"larger controller order, a smaller gamma_weight or dropping xi_min",
                     variables={"X_i": tuple(Xk), "Y_i": tuple(Yk)}, stop=stop,
                     solver_info=solver_info)
    (cert, ctrl, Qo, xi, by, unstable), Kb, gam, kmsg, at = best
    hinf = _hinf_bounds(run, ctrl, Kb)
    msg = (f"certified: orders {tuple(nc)}, xi = [{', '.join(f'{v:.4g}' for v in xi)}], "
           f"spectral abscissa {cert.spectral_abscissa:.4g}; nominal stability by "
           f"{'the BMI (xi_i >= 1)' if by == 'lyapunov' else 'eigenvalues only'}; "
           f"{len(log) - 1} iterations ({stop}); {kmsg}"
           + (f"; unstable local controllers {list(unstable)}" if unstable else "")
           + _hinf_msg(hinf))
    return DynamicOFResult(
        algorithm=ALGORITHM, controller=ctrl,
        gamma=float(sum(g for g in gam if g is not None)),
        bounds={"xi": tuple(xi), "gamma_i": cert.details["gamma_certified"], **hinf},
        solver=solver_info, iterations=tuple(log), timings=run.timings, certificate=cert,
        settings=run.settings, versions=package_versions(),
        variables={"X_i": tuple(Xk), "Y_i": tuple(Yk), "Q_i": tuple(Qo),
                   "K_i": tuple(Kb), "algorithm_III_at_iteration": at},
        success=bool(cert.certified), message=msg, orders=tuple(nc), xi=tuple(xi),
        nominal_certified_by=by, stop_reason=stop, unstable_controllers=unstable,
        tf_coefficients=_tf_coeffs(ctrl))


def _gain_max_diagnosis(run: _Run, Yk, binding: str, reason: str) -> tuple:
    """(binding, reason) of a failed run with ``gain_max``: ``"gain_max"`` if Algorithm
    III is feasible without the bound, and only with some ||K_i|| > kappa_i, at one of
    the first Q = Y_k where it failed with it, or at the last one (naming the least
    ||K_i|| found there), else the given ones."""
    ks0 = _build_kstep(run.e, margin=run.o.margin)
    for Y in run.gain_fail_Y + [Yk]:
        ok, Kb, _, infos, _ = _kstep_solve(ks0, run.e, Y, xi_min=run.xi_v,
                                           name=run.name, opts=run.opts,
                                           relax=run.o.relax)
        for inf in infos:
            run.add_solve(inf)
        if ok and any(np.linalg.norm(K, 2) > kp * (1 + 1e-6)
                      for K, kp in zip(Kb, run.kap) if K.size):
            break
        ok = False
    if not ok:
        return binding, reason
    nrm = [float(f"{np.linalg.norm(K, 2):.4g}") if K.size else 0.0 for K in Kb]
    return "gain_max", (
        f"{reason}; without gain_max Algorithm III is feasible at the same Q = Y* with "
        f"least-norm ||K_i|| = {nrm} > gain_max = {[float(v) for v in run.kap]}: the "
        "bound is not attainable at the Lyapunov matrix Algorithm II found; raise "
        "gain_max (a larger gain_max also enlarges the coupling bound of a plant with "
        "off-block couplings)")


def _hinf_msg(hinf: dict) -> str:
    from pssynth.synthesis.coupled import hinf_message
    return hinf_message(hinf)


def _hinf_bounds(run: _Run, ctrl, Kb) -> dict:
    """The H-infinity figures of a design: ``hinf_norm`` (w -> z of a CoupledPlant
    with channels, else None) and ``hinf_interconnection``
    (:func:`~pssynth.synthesis.coupled.interconnection_hinf`)."""
    from pssynth.synthesis.coupled import CoupledPlant, interconnection_hinf
    tall = np.concatenate(run.e.t)
    H = [h / tall[None, :] for h in run.e.Hc]
    if isinstance(run.plant, CoupledPlant):
        return run.plant.hinf_report(ctrl, Kb, run.nc, H)
    Ad = dc.block_diag([a + b @ K @ c for K, (a, b, c) in zip(Kb, (
        extended_subsystem(*run.plant.block(i), run.nc[i]) for i in range(run.e.N)))])
    return {"hinf_norm": None, "hinf_interconnection": interconnection_hinf(Ad, H)}


def _fail(run: _Run, binding: str, status: str, message: str, variables=None, stop="",
          solver_info=None) -> DynamicOFResult:
    """Raise :class:`~pssynth.errors.InfeasibleError` (``raise_on_failure``) or return
    the failed result of ``run``."""
    timings = dict(run.timings)
    timings["total_s"] = time.perf_counter() - run.t_start
    if run.o.raise_on_failure:
        raise InfeasibleError(message, status=status, binding=binding,
                              partial=tuple(run.log))
    return DynamicOFResult(
        algorithm=ALGORITHM, controller=None, solver=solver_info or
        {"name": run.name, "version": _solver_version(run.name), "status": status,
         "tolerances": run.opts}, iterations=tuple(run.log), timings=timings,
        certificate=None, settings=run.settings, versions=package_versions(),
        variables=variables or {}, success=False,
        message=f"failed ({binding}): {message}", orders=tuple(run.nc),
        stop_reason=stop or message)


# ----------------------------------------------------------------------------- main

def _design(plant, nc, xi_v, o: DynamicOptions, t_start: float, e: _Ext | None = None
            ) -> tuple[DynamicOFResult, _Ext]:
    """Algorithms II + III on checked inputs; also returns the extended data (shared
    with :mod:`pssynth.synthesis.algorithms.algorithm2_3_dynamic_multi`, which then need not prepare it)."""
    run = _setup(plant, nc, xi_v, o, t_start, e)
    start = _initial_point(run)
    if isinstance(start, DynamicOFResult):
        return start, run.e
    best, stop, Xk, Yk = _run_algorithm_ii(run, *start)
    return _result(run, best, stop, Xk, Yk), run.e


def dynamic_output_feedback(plant: InterconnectedPlant, orders,
                            options: DynamicOptions | None = None,
                            **overrides) -> DynamicOFResult:
    """Robust decentralized dynamic output feedback (Algorithms II + III, Section 5.3).

    Parameters
    ----------
    plant : InterconnectedPlant, CoupledPlant or GeneralizedPlant
        The interconnected plant (eqs. 5.1-5.2); a CoupledPlant (or a partitioned
        GeneralizedPlant) may have off-block B and C, bounded on the extended state
        (``docs/algorithms.md``, "Off-block input and output couplings").
    orders : int or sequence of int
        Controller order n_ci per subsystem (0 gives a static gain D_ci).
    options : DynamicOptions, optional
        The options (default ``DynamicOptions()``): ``gamma_weight`` (c of eq. 5.48),
        ``alpha`` (Remark 5.1), ``max_iter``, ``tol``, ``time_limit_s``, ``margin``,
        ``solver``, ``progress``, ``raise_on_failure``, ``xi_min``, ``scaling``,
        ``relax``, ``k_step``, ``k_bound``, ``solver_options``, ``gain_max``; see
        :class:`DynamicOptions` and ``docs/algorithms.md``, "Algorithms II and III".
    **overrides
        Any field of :class:`DynamicOptions` by name (``xi_min=1.0``,
        ``k_step="max_margin"``, ...), replacing the value in ``options``; an unknown
        name raises :class:`~pssynth.errors.OptionError`.

    Returns
    -------
    DynamicOFResult
        Frozen. ``controller`` (DecentralizedController of StateSpaceController
        (A_ci, B_ci, C_ci, D_ci)), ``transfer_functions()``, ``tf_coefficients``,
        ``xi``, ``nominal_certified_by``, ``stop_reason``, ``unstable_controllers``,
        ``iterations`` (Table 5.3: iteration, inner solver iterations, tr(Y_k X_k),
        objective, time), ``certificate`` (full-plant eigenvalues with the controllers,
        xi_i, BMI eigenvalue at the returned point), ``timings`` (compile_s, solve_s,
        total_s), ``variables`` (X_i, Y_i, Q_i, K_i). ``bounds`` has ``hinf_norm``
        (w -> z of a plant with channels, else None) and ``hinf_interconnection``
        (:func:`~pssynth.synthesis.coupled.interconnection_hinf`).

    Raises
    ------
    InfeasibleError
        ``binding="lmi_B_C"`` if LMI-B/LMI-C/coupling are infeasible (no controller
        of any order for this robust condition: lower xi_min or gamma_weight does not
        help), ``"coupling"`` if tr(XY) did not reach n~ closely enough for Algorithm III
        (more iterations or a different order), ``"gain_max"`` if Algorithm III is
        feasible only without the bound, ``"certificate"`` if the numpy check failed.

    Notes
    -----
    The phases: :func:`_setup` (extended data, both problems compiled once),
    :func:`_initial_point` (step 0), :func:`_run_algorithm_ii` (the cone-complementarity
    loop, :func:`_ccl_step`), :func:`_run_algorithm_iii` (the LMI in K_D and the numpy
    certificate) and :func:`_result`.

    Elimination (Theorem 5.3) gives LMI-B and LMI-C for an unstructured K; with
    block-diagonal X, Y, N_B, N_C the LMIs keep the subsystem structure, but Algorithm
    III can still fail for a block-diagonal K_D at the Q* found. In that case the
    iteration continues (up to the limits) and the failure is reported. The iteration
    also stops early as soon as X = Y_k^-1 satisfies LMI-C (the coupling is then exact
    enough) and Algorithm III produces a certified controller.

    Examples
    --------
    >>> from pssynth.synthesis.testing import two_unstable_stations
    >>> r = dynamic_output_feedback(two_unstable_stations(), orders=[1, 0])
    >>> bool(r.success), r.orders
    (True, (1, 0))
    """
    from pssynth.options import with_overrides

    t_start = time.perf_counter()
    o = with_overrides(DynamicOptions, options, overrides, "dynamic_output_feedback")
    if o.zeta_min is not None:           # the damping stage lives in the multi-model form
        from pssynth.synthesis.algorithms.algorithm2_3_dynamic_multi import (
            dynamic_output_feedback_multi)

        return dynamic_output_feedback_multi([plant], orders, o)
    plant = _coupled_plant(plant, o)
    nc, xi_v = _validate(plant, orders, o)
    return _design(plant, nc, xi_v, o, t_start)[0]
