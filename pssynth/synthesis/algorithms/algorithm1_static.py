"""Algorithm I: robust decentralized static output feedback by BBD clustering.

Section 5.2 of the dissertation. For the interconnected plant (eqs. 5.1-5.2)::

    x_i' = A_i x_i + B_i u_i + h_i(t, x),   y_i = C_i x_i,
    h_i' h_i <= xi_i^2 x' H_i' H_i x,

Theorem 5.1 gives a decentralized state feedback K_D = L_D Q_D^-1 from the LMI::

    [[Psi,      Q_D H_1', ..., Q_D H_N'],
     [H_1 Q_D, -gamma_1 I,            ],        < 0,
     [ ...                  ...       ],
     [H_N Q_D,            , -gamma_N I]]

    Psi = A_D Q_D + Q_D A_D' + B_D L_D + L_D' B_D' + I (+ 2 alpha Q_D),

with gamma_i = 1 / xi_i^2 (eq. 5.19). The clustering of eqs. (5.15)-(5.18) restricts
the variables to::

    Q_D = Q_O + U Q_C U',   L_D = L_C U',   Q_O C_D' = U,

so that K_D = F_D C_D with the output gain F_D = L_C (I + C_D U Q_C)^-1. Every
variable is block diagonal, so the problem has sum_i n_i (n_i + 1) / 2 Lyapunov unknowns
instead of n (n + 1) / 2.

The public entry point is :func:`static_output_feedback`; it returns a frozen
:class:`StaticOFResult` whose certificate is computed in numpy without the solver.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from pssynth.errors import InfeasibleError, SynthesisInputError
from pssynth.synthesis import _blocklmi as bl
from pssynth.synthesis.algorithms import _decentral as dc
from pssynth.synthesis.coupled import hinf_message, interconnection_hinf
from pssynth.synthesis.fixed_modes import require_no_unstable_fixed_modes
from pssynth.synthesis.lmi import CERTIFIED_LMI_MARGIN, negdef, posdef, sym_bmat
from pssynth.synthesis.plant import InterconnectedPlant, require_continuous
from pssynth.synthesis.results import (Certificate, DecentralizedController,
                                       StateSpaceController, SynthesisResult,
                                       package_versions)

__all__ = ["static_output_feedback", "StaticOFResult", "nominal_cover_ratio",
           "closed_loop_lmi", "local_lyapunov_U", "local_feasible", "local_coordinates",
           "apply_coordinates", "local_decay_bound", "require_local_stabilisable",
           "schur_lmi_value", "lyapunov_point"]

ALGORITHM = "Algorithm I: decentralized static output feedback, BBD clustering " \
            "(Theorem 5.1, eqs. 5.15-5.20)"


# ----------------------------------------------------------------------------- result

@dataclass(frozen=True, eq=False)
class StaticOFResult(SynthesisResult):
    """Result of :func:`static_output_feedback` (Algorithm I).

    In addition to the fields of :class:`~pssynth.synthesis.results.SynthesisResult`:

    Parameters
    ----------
    F : (m, q) ndarray or None
        The output gain F_D (u = F_D y); block diagonal unless a ``pattern`` allowed
        overlapping entries.
    local_gains : tuple of ndarray
        The block rows F_i of F_D restricted to the outputs subsystem i reads
        (the diagonal block (m_i, q_i) for a block-diagonal pattern).
    xi : tuple of float
        The interconnection bounds xi_i = 1 / sqrt(gamma_i) certified in numpy at the
        returned point (eq. 5.19); ``inf`` where H_i = 0.
    nominal_certified_by : str
        ``"lyapunov"`` if xi_i covers the nominal interconnection M for every i (the
        LMI then proves stability of A_D + M + B_D F_D C_D), ``"eigenvalues"`` if the
        full-plant closed loop is stable only by its eigenvalues, ``"none"`` if it is
        not stable.
    per_scenario : tuple of dict
        The multi-model form (:func:`~pssynth.synthesis.algorithms.algorithm1_static_multi.
        static_output_feedback_multi`): per scenario its certificate's figures.
    """

    F: Any = None
    local_gains: tuple = ()
    xi: tuple = ()
    nominal_certified_by: str = ""
    per_scenario: tuple = ()

    def __post_init__(self):
        super().__post_init__()
        if self.F is not None:
            F = np.array(self.F, dtype=float)
            F.setflags(write=False)
            object.__setattr__(self, "F", F)
        gains = []
        for g in self.local_gains:
            g = np.array(g, dtype=float)
            g.setflags(write=False)
            gains.append(g)
        object.__setattr__(self, "local_gains", tuple(gains))
        object.__setattr__(self, "xi", tuple(float(v) for v in self.xi))


# ----------------------------------------------------------------------------- numpy checks

def nominal_cover_ratio(plant: InterconnectedPlant, H: Sequence[np.ndarray] | None = None
                        ) -> np.ndarray:
    """Smallest xi_i for which the bound (5.2) covers the nominal interconnection.

    rho_i = max_x ||M_i x|| / ||H_i x|| with M_i the i-th block row of M (``inf`` if
    M_i x can be nonzero where H_i x = 0). xi_i >= rho_i for all i means that the LMI of
    eq. (5.19) proves stability of the nominal closed loop. With the default
    H_i = M_i, rho_i = 1 (or 0 for M_i = 0).

    Parameters
    ----------
    plant : InterconnectedPlant
    H : sequence of ndarray, optional
        Bounding matrices; default ``plant.H_list()``.
    """
    H = plant.H_list() if H is None else H
    M = plant.M
    out = np.zeros(plant.N)
    for i, s in enumerate(plant.state_slices):
        Mi = M[s, :]
        if not np.any(Mi):
            out[i] = 0.0
            continue
        Hc = dc.compress_rows(np.asarray(H[i]))
        if Hc.shape[0] == 0:
            out[i] = np.inf
            continue
        # split x = Hc^+ z + N w; M_i must vanish on null(Hc)
        N = dc.structured_null_space(Hc) if Hc.shape[0] < Hc.shape[1] else \
            np.zeros((Hc.shape[1], 0))
        scale = max(np.linalg.norm(Mi, 2), 1e-300)
        if N.shape[1] and np.linalg.norm(Mi @ N, 2) > 1e-9 * scale * max(
                1.0, np.linalg.norm(N, 2)):
            out[i] = np.inf
            continue
        out[i] = np.linalg.norm(Mi @ np.linalg.pinv(Hc), 2)
    return out


def closed_loop_lmi(Acl: np.ndarray, Q: np.ndarray, Hc: Sequence[np.ndarray],
                    gammas: Sequence[float], *, alpha: float = 0.0,
                    W: np.ndarray | None = None) -> np.ndarray:
    """The matrix of eq. (5.19) for a given closed loop A_cl = A_D + B_D K_D (numpy).

    ::

        [[A_cl Q + Q A_cl' + W + 2 alpha Q, Q H'],
         [H Q,                              -Gamma]],   Gamma = bd(gamma_i I),

    with W = I in the original coordinates. Negative definite means the design is
    certified for the class (5.2) with xi_i = gamma_i^-1/2.
    """
    n = Acl.shape[0]
    W = np.eye(n) if W is None else W
    Hall = np.vstack([np.asarray(h).reshape(-1, n) for h in Hc]) if len(Hc) else \
        np.zeros((0, n))
    g = np.concatenate([np.full(h.shape[0], float(gm)) for h, gm in zip(Hc, gammas)]) \
        if len(Hc) else np.zeros(0)
    Psi = Acl @ Q + Q @ Acl.T + W + 2.0 * alpha * Q
    R = Q @ Hall.T
    return np.block([[Psi, R], [R.T, -np.diag(g)]])


def schur_lmi_value(Acl: np.ndarray, Q: np.ndarray, Hc: Sequence[np.ndarray],
                    gammas: Sequence[float], *, alpha: float = 0.0,
                    W: np.ndarray | None = None) -> float:
    """-max eig of Psi + sum_k Q H_k' H_k Q / gamma_k: (5.19) by its Schur complement
    (gamma_k > 0), positive iff the matrix of :func:`closed_loop_lmi` is negative
    definite. Its scale is that of Psi, so it stays exact where gamma_k is so large
    that the full matrix's eigenvalues are lost to round-off."""
    n = Acl.shape[0]
    W = np.eye(n) if W is None else W
    S = Acl @ Q + Q @ Acl.T + W + 2.0 * alpha * Q
    for h, gm in zip(Hc, gammas):
        h = np.asarray(h).reshape(-1, n)
        if h.shape[0]:
            R = Q @ h.T
            S = S + (R @ R.T) / float(gm)
    return -dc.max_eig(dc.sym(S))


def lyapunov_point(plant: InterconnectedPlant, F: np.ndarray, *, alpha: float = 0.0):
    """A certificate of (5.19) for a given decentralized output gain F_D (numpy only).

    Q_i solves (A_cl,i + alpha I) Q_i + Q_i (A_cl,i + alpha I)' + 2 I = 0 with
    A_cl,i = A_i + B_i F_i C_i (so Psi = -I), and gamma_k = 2 N' ||Q_D H_k'||^2 + margin
    (N' the number of nonzero H_k) makes sum_k Q_D H_k' H_k Q_D / gamma_k <= I / 2: the
    P-step of a fixed controller by Lyapunov equations ("Numerical practice"). Returns
    (Q_i list, gamma list) or None if some A_cl,i + alpha I is not stable.
    """
    import scipy.linalg as sla_
    F = np.asarray(F, dtype=float)
    Acl = plant.A_D + plant.B @ F @ plant.C
    Qs = []
    for s in plant.state_slices:
        Ai = Acl[s, s] + alpha * np.eye(s.stop - s.start)
        if Ai.size and np.max(np.linalg.eigvals(Ai).real) >= 0:
            return None
        Qs.append(dc.sym(sla_.solve_continuous_lyapunov(Ai, -2.0 * np.eye(Ai.shape[0]))))
    Q = dc.block_diag(Qs)
    Hc = [dc.compress_rows(np.asarray(h)) for h in plant.H_list()]
    act = sum(1 for h in Hc if h.shape[0])
    gam = [None if not h.shape[0] else
           2.0 * act * float(np.linalg.norm(Q @ h.T, 2)) ** 2 * (1.0 + 1e-6) + 1e-12
           for h in Hc]
    return Qs, gam


# ----------------------------------------------------------------------------- inputs

def _xi_vector(xi_min, N: int) -> np.ndarray | None:
    if xi_min is None:
        return None
    v = np.atleast_1d(np.asarray(xi_min, dtype=float))
    if v.size == 1:
        v = np.full(N, float(v[0]))
    if v.shape != (N,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise SynthesisInputError(
            f"xi_min: expected a positive scalar or {N} positive values, got {xi_min!r}",
            field="xi_min", expected=f"scalar or ({N},)", got=xi_min)
    return v


def _gain_bounds(gain_bounds) -> tuple[float, float] | None:
    if gain_bounds is None:
        return None
    try:
        kL, kQ = (float(v) for v in gain_bounds)
    except (TypeError, ValueError):
        raise SynthesisInputError(
            f"gain_bounds: expected (kappa_L, kappa_Q), got {gain_bounds!r}",
            field="gain_bounds", expected="(kappa_L, kappa_Q)", got=gain_bounds) from None
    if not (kL > 0 and kQ > 0 and np.isfinite(kL) and np.isfinite(kQ)):
        raise SynthesisInputError(
            f"gain_bounds: expected two positive finite numbers, got {gain_bounds!r}",
            field="gain_bounds", expected="> 0", got=gain_bounds)
    return kL, kQ


def _pattern(plant: InterconnectedPlant, pattern) -> np.ndarray:
    m, q = plant.m, plant.q
    if pattern is None:
        P = np.zeros((m, q), dtype=bool)
        for su, sy in zip(plant.input_slices, plant.output_slices):
            P[su, sy] = True
        return P
    P = np.asarray(pattern)
    if P.shape != (m, q):
        raise SynthesisInputError(
            f"pattern: expected a boolean mask of shape (m, q) = {(m, q)}, got {P.shape}",
            field="pattern", expected=(m, q), got=P.shape)
    return P.astype(bool)


def _U_blocks(plant: InterconnectedPlant, U) -> list[np.ndarray]:
    sx, sy = plant.state_slices, plant.output_slices
    C = plant.C
    if U is None:
        return [np.array(C[y, x].T) for x, y in zip(sx, sy)]
    Ua = np.asarray(U, dtype=float)
    if Ua.shape != (plant.n, plant.q):
        raise SynthesisInputError(
            f"U: expected shape (n, q) = {(plant.n, plant.q)}, got {Ua.shape}",
            field="U", expected=(plant.n, plant.q), got=Ua.shape)
    mask = np.ones(Ua.shape, dtype=bool)
    for x, y in zip(sx, sy):
        mask[x, y] = False
    if np.any(Ua[mask] != 0):
        raise SynthesisInputError(
            "U: expected block diagonal with (n_i, q_i) blocks (eq. 5.15), got nonzero "
            "off-block entries", field="U", expected="block diagonal",
            got="off-block entries")
    return [np.array(Ua[x, y]) for x, y in zip(sx, sy)]


def _check_plant(plant) -> None:
    require_continuous(plant, "static_output_feedback")
    if not isinstance(plant, InterconnectedPlant):
        raise SynthesisInputError(
            f"plant: expected an InterconnectedPlant, got {type(plant).__name__}",
            field="plant", expected="InterconnectedPlant", got=type(plant).__name__)


def _alpha_margin(alpha, margin) -> tuple[float, float]:
    """Validated alpha (>= 0) and strictness margin (> 0)."""
    alpha, margin = float(alpha), float(margin)
    if not np.isfinite(alpha) or alpha < 0:
        raise SynthesisInputError(f"alpha: expected a finite value >= 0, got {alpha}",
                                  field="alpha", expected=">= 0", got=alpha)
    if not (margin > 0 and np.isfinite(margin)):
        raise SynthesisInputError(f"margin: expected > 0, got {margin}", field="margin",
                                  expected="> 0", got=margin)
    return alpha, margin


def _inputs(plant, *, U, alpha, margin, xi_min, gain_bounds, pattern, scaling, solver,
            solver_options):
    """The validated inputs of a design on ``plant`` (for the multi-model form, the first
    scenario's) and the solver for its LMI's size.

    Returns ``(alpha, margin, xi_v, gain_bounds, pattern, solver name, solver options,
    settings)``, the settings recording U, xi_min, the gain bounds, alpha, the pattern
    and the margin."""
    alpha, margin = _alpha_margin(alpha, margin)
    xi_v = _xi_vector(xi_min, plant.N)
    gb = _gain_bounds(gain_bounds)
    P = _pattern(plant, pattern)
    d_probe = _prepare(plant, _U_blocks(plant, None), P, scaling)
    name, opts = _route(solver, solver_options, lmi_size(d_probe))
    settings = {"U": "C_D'" if U is None else (U if isinstance(U, str) else "given"),
                "xi_min": None if xi_v is None else tuple(xi_v), "gain_bounds": gb,
                "alpha": alpha, "pattern": P, "margin": margin}
    return alpha, margin, xi_v, gb, P, name, opts, settings


def _resolve_U(plant, U, P, scaling, *, alpha, xi_min, margin, name, opts, log):
    """The clustering blocks U_i of eq. (5.15): given, C_D' (None) or from the
    state-feedback LMI of Theorem 5.1 (``"state_feedback"``), checked."""
    if isinstance(U, str):
        if U not in ("state_feedback", "local"):
            raise SynthesisInputError(
                f"U: expected None, an (n, q) matrix, 'state_feedback' or 'local', got "
                f"{U!r}", field="U", expected="None|array|'state_feedback'|'local'", got=U)
        if U == "local":
            Ub = local_lyapunov_U(plant)
            _check_U(plant, Ub)
            return Ub
        d0 = _prepare(plant, _U_blocks(plant, None), P, scaling)
        Ub = _state_feedback_U(plant, d0, alpha=alpha, xi_min=xi_min, margin=margin,
                               name=name, opts=opts, log=log)
    else:
        Ub = _U_blocks(plant, U)
    _check_U(plant, Ub)
    return Ub


def _local_abscissa_gain(A, B, C, starts: int = 12, seed: int = 0) -> tuple:
    """A local static gain F_i minimising the spectral abscissa of A_i + B_i F_i C_i
    (Nelder-Mead from F = 0 and from random starts of growing size; a local search)."""
    from scipy.optimize import minimize

    from pssynth.synthesis.norms import spectral_abscissa
    m, q = B.shape[1], C.shape[0]
    if m == 0 or q == 0:
        return np.zeros((m, q)), spectral_abscissa(A)
    scale = 1.0 / max(np.linalg.norm(B, 2) * np.linalg.norm(C, 2), 1e-12)
    f = lambda v: spectral_abscissa(A + B @ v.reshape(m, q) @ C)
    rng = np.random.default_rng(seed)
    best = (np.zeros(m * q), f(np.zeros(m * q)))
    for k in range(starts):
        v0 = np.zeros(m * q) if k == 0 else \
            rng.standard_normal(m * q) * scale * 10.0 ** (k % 4)
        r = minimize(f, v0, method="Nelder-Mead",
                     options={"xatol": 1e-6 * scale, "fatol": 1e-9, "maxiter": 400 * m * q})
        if r.fun < best[1]:
            best = (r.x, float(r.fun))
    return best[0].reshape(m, q), best[1]


def local_lyapunov_U(plant: InterconnectedPlant) -> list[np.ndarray]:
    """U_i = Q_i C_i' from the Lyapunov matrix of a locally stabilised subsystem.

    For each station a static gain F_i minimising the spectral abscissa of
    A_cl,i = A_i + B_i F_i C_i (:func:`_local_abscissa_gain`), then Q_i > 0 solving
    A_cl,i Q_i + Q_i A_cl,i' + I = 0. With this U the clustered LMI (5.15)-(5.19) has,
    for every station, the local point Q_D,i = c Q_i (c > 1) of that gain, so the
    clustering no longer excludes the stations whose subsystem A_i is unstable on its
    own (with U = C_D' the local LMI can be infeasible even though a local static gain
    stabilises A_i). ``docs/algorithms.md``, "Algorithm I".

    Raises
    ------
    InfeasibleError
        If some A_i + B_i F_i C_i stays unstable for the best F_i found (no local
        static gain stabilises that station: the method does not apply).
    """
    import scipy.linalg as sla_
    out = []
    for i in range(plant.N):
        A, B, C = plant.block(i)
        if C.shape[0] == 0:
            out.append(np.zeros((A.shape[0], 0)))
            continue
        F, ab = _local_abscissa_gain(A, B, C)
        if not ab < 0:
            raise InfeasibleError(
                f"U='local': no static gain on station {i}'s own input and output "
                f"stabilises its subsystem A_{i} (least spectral abscissa found {ab:.4g} "
                ">= 0); Algorithm I needs every subsystem locally stabilisable - use "
                "dynamic output feedback or put the destabilising coupling in A_i",
                status="infeasible", binding="structure")
        Acl = A + B @ F @ C
        Q = sla_.solve_continuous_lyapunov(Acl, -np.eye(A.shape[0]))
        Q = dc.sym(Q)
        Q = Q / max(dc.min_eig(Q), 1e-300)        # Q_O >= Q on range(C_i')^perp
        out.append(Q @ C.T)
    return out


def local_coordinates(plant: InterconnectedPlant):
    """The plant in per-station coordinates where a local closed loop has Q_i = I.

    For each station the local static gain F_i of :func:`_local_abscissa_gain` and the
    Lyapunov matrix Q_i of A_i + B_i F_i C_i (A_cl Q_i + Q_i A_cl' + I = 0) give
    x_i = T_i x~_i with T_i the real modal basis of A_cl,i (unit vectors), so that
    T_i^-1 A_cl,i T_i is real block diagonal: its symmetric part is diag(Re lambda),
    negative definite, and Q~_i = c I is a local Lyapunov point of the LMI (5.19) with
    its "I" in the new coordinates (the Cholesky factor of the Lyapunov matrix of
    A_cl,i where A_cl,i is nearly defective). The similarity is block diagonal, so B_D, C_D stay block
    diagonal and output-feedback gains F_D (u = F_D y) are the same for both plants;
    the LMI (5.19) then has a well-conditioned local point where the subsystem is
    strongly non-normal (measured on ieee68: cond(Q_i) up to 1e9 in the balanced
    coordinates, where Clarabel and the barrier both end "infeasible"). The default
    H_i (block rows of M~), the xi_i and the gain bounds (5.20) refer to the new
    coordinates.

    Returns
    -------
    (InterconnectedPlant, list of ndarray)
        The transformed plant and the blocks s_i T_i.

    Raises
    ------
    InfeasibleError
        If no local static gain stabilises some subsystem.
    """
    Ts = []
    for i in range(plant.N):
        A, B, C = plant.block(i)
        F, ab = _local_abscissa_gain(A, B, C)
        if not ab < 0:
            raise InfeasibleError(
                f"local coordinates: no static gain on station {i}'s own input and "
                f"output stabilises its subsystem A_{i} (least spectral abscissa found "
                f"{ab:.4g} >= 0); Algorithm I needs every subsystem locally "
                "stabilisable - use dynamic output feedback", status="infeasible",
                binding="structure")
        Ts.append(_modal_basis(A + B @ F @ C))
    return apply_coordinates(plant, Ts), Ts


def _modal_basis(Acl: np.ndarray) -> np.ndarray:
    """Real modal basis T of A_cl (T^-1 A_cl T real block diagonal, unit vectors),
    falling back to the Cholesky factor of its Lyapunov matrix if A_cl is defective."""
    import scipy.linalg as sla_
    ev, V = np.linalg.eig(Acl)
    T = np.zeros(V.shape)
    k = 0
    while k < len(ev):
        if abs(ev[k].imag) > 1e-12 * max(1.0, abs(ev[k])) and k + 1 < len(ev):
            # one scale for the pair keeps the block [[a, b], [-b, a]] (symmetric
            # part a I)
            v = V[:, k] / np.linalg.norm(V[:, k])
            T[:, k], T[:, k + 1] = v.real * np.sqrt(2), v.imag * np.sqrt(2)
            k += 2
        else:
            T[:, k] = V[:, k].real / max(np.linalg.norm(V[:, k].real), 1e-300)
            k += 1
    if np.linalg.cond(T) > 1e10:
        Q = dc.sym(sla_.solve_continuous_lyapunov(Acl, -np.eye(Acl.shape[0])))
        return np.linalg.cholesky(Q)
    return T


def apply_coordinates(plant: InterconnectedPlant, Ts) -> InterconnectedPlant:
    """The plant in the block-diagonal coordinates x = bd(T_i) x~ (see
    :func:`local_coordinates`; e.g. the nominal scenario's T_i for every scenario)."""
    T = dc.block_diag(list(Ts))
    Ti = np.linalg.inv(T)
    H = None
    if plant.H is not None:
        H = [np.linalg.norm(np.linalg.inv(Ts[i]), 2) * (np.asarray(h) @ T)
             for i, h in enumerate(plant.H_list())]
    out = InterconnectedPlant(A=Ti @ plant.A @ T, B=dc.sym_zero(Ti @ plant.B, plant, "B"),
                              C=dc.sym_zero(plant.C @ T, plant, "C"),
                              partition=plant.partition, H=H,
                              input_names=plant.input_names,
                              output_names=plant.output_names,
                              subsystem_names=plant.subsystem_names)
    return out


def local_feasible(plant: InterconnectedPlant, U=None, *,
                   margin: float = CERTIFIED_LMI_MARGIN) -> list:
    """Per station: is the local LMI (5.19) with H = 0 (the station alone) feasible
    with this U? Small Clarabel problems; a necessary condition of the full LMI
    (with gamma_i free, (5.19) needs Psi_i < 0 for every i)."""
    Ub = _U_blocks(plant, U) if not isinstance(U, list) else U
    out = []
    for i in range(plant.N):
        A, B, C = plant.block(i)
        q = InterconnectedPlant(A=A, B=B, C=C, partition=(plant.partition[i],))
        d = _prepare(q, [Ub[i]], _pattern(q, None), None)
        b, info = _solve_lmi(d, mode="output", alpha=0.0, xi_min=None, gain_bounds=None,
                             margin=margin, name="CLARABEL",
                             opts=dc.resolve_solver(None)[1])
        out.append(info["status"] in dc.OK_STATUSES)
    return out


def local_decay_bound(plant: InterconnectedPlant, U=None, *, stations=None,
                      tol: float = 1e-3) -> list:
    """Per station: the largest alpha for which the station-alone LMI (5.19) (H = 0)
    with this U and the shift + 2 alpha Q_i (Remark 5.1) is feasible.

    alpha* > 0: the clustering (5.15) with this U certifies a local loop decaying
    faster than alpha*; alpha* < 0: no loop it can represent is certified stable (the
    best certificate allows growth at rate -alpha*), which is what
    :func:`local_feasible` reports as infeasible. With U = C_D' the family (5.15)
    forces Q_i C_i' = C_i' (I + C_i C_i' Q_C,i): C_i' must span an invariant subspace
    of the Lyapunov matrix. Bisection to ``tol`` on small Clarabel problems; ``None``
    for stations not asked for (``stations``: indices) or without outputs.
    """
    Ub = _U_blocks(plant, U) if not isinstance(U, list) else U
    want = range(plant.N) if stations is None else stations
    out: list = [None] * plant.N
    opts = dc.resolve_solver(None)[1]
    for i in want:
        A, B, C = plant.block(i)
        if C.shape[0] == 0:
            continue
        q = InterconnectedPlant(A=A, B=B, C=C, partition=(plant.partition[i],))
        d = _prepare(q, [Ub[i]], _pattern(q, None), None)

        def ok(a):
            _, info = _solve_lmi(d, mode="output", alpha=a, xi_min=None,
                                 gain_bounds=None, margin=1e-6, name="CLARABEL",
                                 opts=opts)
            return info["status"] in dc.OK_STATUSES
        # feasible with Q = I, F = 0 below -lambda_max(sym A_i) (Q_O = I solves
        # Q_O C' = U only for U = C'; otherwise start lower until feasible)
        lo = -dc.max_eig(dc.sym(A)) - 1.0
        for _ in range(20):
            if ok(lo):
                break
            lo = 2.0 * lo - 1.0
        else:
            continue
        hi = abs(_local_abscissa_gain(A, B, C)[1]) + 1.0
        while hi - lo > tol * max(1.0, abs(lo)):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        out[i] = lo
    return out


def require_local_stabilisable(plant: InterconnectedPlant) -> list:
    """The local static gains F_i (least spectral abscissa of A_i + B_i F_i C_i) of
    every station, or a one-line :class:`SynthesisInputError` naming every station that
    no gain on its own input and output stabilises (a necessary condition of
    Algorithm I for any U: (5.19) needs Psi_i < 0, i.e. a stable local loop).
    Returns [(F_i, abscissa_i)].

    Raises
    ------
    SynthesisInputError
        The plant is outside the method (like a non-stabilisable plant elsewhere).
    """
    res = [_local_abscissa_gain(*plant.block(i)) for i in range(plant.N)]
    bad = [f"{plant.subsystem_names[i]} (least local spectral abscissa {ab:.4g})"
           for i, (_, ab) in enumerate(res) if not ab < 0]
    if bad:
        raise SynthesisInputError(
            "Algorithm I: no static gain on its own input and output stabilises the "
            f"subsystem of {', '.join(bad)}; every subsystem must be stabilisable by "
            "local static output feedback (LMI (5.19) needs a stable local loop for any "
            "U) - use dynamic output feedback", field="plant",
            expected="every subsystem stabilisable by local static output feedback",
            got=bad)
    return res


def _check_U(plant, Ub):
    for i, (Ui, y, x) in enumerate(zip(Ub, plant.output_slices, plant.state_slices)):
        Ci = plant.C[y, x]
        if Ci.shape[0] == 0:
            continue
        CU = Ci @ Ui
        scale = max(np.abs(CU).max(), 1e-300)
        if np.abs(CU - CU.T).max() > 1e-9 * scale or dc.min_eig(CU) <= 1e-12 * scale:
            raise SynthesisInputError(
                f"U[{i}]: expected C_i U_i symmetric positive definite (Q_O C_D' = U with "
                f"Q_O > 0 forces C_i U_i = C_i Q_O C_i' > 0, eq. 5.18), got C_i U_i = "
                f"{np.array2string(CU, precision=3)}; use U_i = P_i C_i' with P_i > 0",
                field=f"U[{i}]", expected="C_i U_i > 0", got=CU)


# ----------------------------------------------------------------------------- builder

@dataclass
class _Data:
    """Scaled problem data (x = T x_s, T = bd(T_i) diagonal)."""
    A: list            # scaled A_i
    B: list            # scaled B_i
    C: list            # scaled C_i
    U: list            # scaled U_i = T_i^-1 U_i
    W: list            # T_i^-1 T_i^-T (the "I" of eq. 5.19 in scaled coordinates)
    t: list            # diagonal of T_i
    Hc: list           # compressed, scaled H_k (rows_k x n)
    pattern: np.ndarray
    qc_kind: list      # per output block: "full" | "diag" | "zero"
    part: tuple
    sx: tuple
    su: tuple
    sy: tuple


def _prepare(plant, Ub, pattern, scaling) -> _Data:
    part = plant.partition
    sx, su, sy = plant.state_slices, plant.input_slices, plant.output_slices
    blocks = [plant.block(i) for i in range(plant.N)]
    t = dc.state_scales(plant, scaling, blocks)
    tall = np.concatenate(t)
    A = [(b[0] * ti[None, :]) / ti[:, None] for b, ti in zip(blocks, t)]
    B = [b[1] / ti[:, None] for b, ti in zip(blocks, t)]
    C = [b[2] * ti[None, :] for b, ti in zip(blocks, t)]
    U = [Ui / ti[:, None] for Ui, ti in zip(Ub, t)]
    W = [np.diag(1.0 / ti ** 2) for ti in t]
    Hc = [dc.compress_rows(np.asarray(h)) * tall[None, :] for h in plant.H_list()]
    qc_kind = []
    for j, y in enumerate(sy):
        cols = pattern[:, y]
        if cols.shape[1] == 0:
            qc_kind.append("zero")
        elif np.all(cols.all(axis=1) | (~cols).all(axis=1)):
            qc_kind.append("full")
        else:
            CU = C[j] @ U[j]
            qc_kind.append("diag" if np.allclose(CU, np.diag(np.diag(CU))) else "zero")
    return _Data(A, B, C, U, W, t, Hc, pattern, qc_kind, part, sx, su, sy)


@dataclass
class _Built:
    prob: Any
    Qi: list          # per-block cvxpy expressions (scaled), first scenario
    QO: list
    QC: list          # per output block: variable / expression / None (shared)
    LC: dict          # (i, j) -> masked expression (m_i x q_j) (shared)
    Ld: dict          # (i, j) -> L block expression (state-feedback mode)
    gamma: list       # per subsystem: variable or None (H_k empty), first scenario
    lmi: Any
    mode: str
    Qi_s: list = None     # per scenario: the Qi list
    gamma_s: list = None  # per scenario: the gamma list
    named: list = None    # every LMI of the problem, as lmi.NamedLMI


def _scenario_label(tag: str) -> str:
    """" [scenario s]" for a multi-model tag "_s<s>", "" for one plant."""
    return f" [scenario {tag[2:]}]" if tag else ""


def _lyapunov_blocks(d: _Data, mode: str, margin: float, QC: list | None, tag: str):
    """Per-scenario Lyapunov blocks Q_i = Q_O,i + U_i Q_C,i U_i' (eq. 5.15) and their
    constraints (the definite ones also as named LMIs, appended to the returned list);
    ``QC`` (shared over scenarios) is created on the first call."""
    import cvxpy as cp
    N = len(d.part)
    nn = [p[0] for p in d.part]
    qq = [p[2] for p in d.part]
    cons, QO, Qi, named = [], [], [], []
    new_qc = QC is None
    QC = [] if new_qc else QC
    sl = _scenario_label(tag)

    def add(L):
        named.append(L)
        cons.append(L.constraint)
    for i in range(N):
        if mode == "state":
            Qv = cp.Variable((nn[i], nn[i]), symmetric=True, name=f"Q{i}{tag}")
            QO.append(Qv)
            Qi.append(Qv)
            add(posdef(f"station {i} Lyapunov Q_{i} > 0 (Theorem 5.1){sl}", Qv, margin))
            continue
        Qo = cp.Variable((nn[i], nn[i]), symmetric=True, name=f"QO{i}{tag}")
        if qq[i]:
            cons.append(Qo @ d.C[i].T == d.U[i])
        add(posdef(f"station {i} Q_O,{i} > 0 (5.15){sl}", Qo, margin))
        if new_qc:
            kind = d.qc_kind[i]
            if kind == "full":
                Qc = cp.Variable((qq[i], qq[i]), symmetric=True, name=f"QC{i}")
            elif kind == "diag":
                Qc = cp.diag(cp.Variable(qq[i], name=f"QC{i}"))
            else:
                Qc = None
            QC.append(Qc)
        Qc = QC[i]
        QO.append(Qo)
        Q = Qo if Qc is None else Qo + d.U[i] @ Qc @ d.U[i].T
        Qi.append(Q)
        if Qc is not None:
            add(posdef(f"station {i} Lyapunov Q_{i} = Q_O,{i} + U_{i} Q_C,{i} U_{i}' > 0 "
                       f"(5.15){sl}", Q, margin))
    return cons, QO, Qi, QC, named


def _gain_blocks(d: _Data, mode: str):
    """The L_D blocks: L_C U' (eq. 5.16, masked by the pattern) or the free L_i of
    Theorem 5.1 (``mode="state"``). Shared by every scenario."""
    import cvxpy as cp
    N = len(d.part)
    nn = [p[0] for p in d.part]
    mm = [p[1] for p in d.part]
    qq = [p[2] for p in d.part]
    LC: dict = {}
    Ld: dict = {}
    Lblk: dict = {}
    for i in range(N):
        if mode == "state":
            if mm[i]:
                Lv = cp.Variable((mm[i], nn[i]), name=f"L{i}")
                Ld[(i, i)] = Lv
                Lblk[(i, i)] = Lv
            continue
        for j in range(N):
            mask = d.pattern[d.su[i], d.sy[j]]
            if mm[i] == 0 or qq[j] == 0 or not mask.any():
                continue
            V = cp.Variable((mm[i], qq[j]), name=f"LC{i}_{j}")
            Lc = V if mask.all() else cp.multiply(mask.astype(float), V)
            LC[(i, j)] = Lc
            Lblk[(i, j)] = Lc @ d.U[j].T
    return LC, Ld, Lblk


def _robust_lmi(d: _Data, Qi: list, Lblk: dict, alpha: float, tag: str):
    """The LMI (5.19) of one scenario: Psi with the coupling columns Q_D H_k' and the
    -gamma_k I blocks, symmetric by construction from its lower triangle. Returns
    (matrix expression, gamma list, dimension)."""
    import cvxpy as cp
    N = len(d.part)
    nn = [p[0] for p in d.part]
    lower = []
    for i in range(N):
        row = []
        for j in range(i + 1):
            terms = []
            if i == j:
                terms.append(d.A[i] @ Qi[i] + Qi[i] @ d.A[i].T + d.W[i])
                if alpha:
                    terms.append(2.0 * alpha * Qi[i])
            if (i, j) in Lblk:
                terms.append(d.B[i] @ Lblk[(i, j)])
            if (j, i) in Lblk:
                terms.append((d.B[j] @ Lblk[(j, i)]).T)
            row.append(sum(terms[1:], terms[0]) if terms else np.zeros((nn[i], nn[j])))
        lower.append(row)
    hk = [h.shape[0] for h in d.Hc]
    gam = [cp.Variable(name=f"gamma{k}{tag}", nonneg=True) if hk[k] else None
           for k in range(N)]
    act = [k for k in range(N) if hk[k]]
    for k in act:
        row = []
        for i in range(N):
            Hik = d.Hc[k][:, d.sx[i]]
            row.append((Qi[i] @ Hik.T).T if np.any(Hik) else np.zeros((hk[k], nn[i])))
        row += [np.zeros((hk[k], hk[l])) for l in act if l < k]
        row.append(-gam[k] * np.eye(hk[k]))
        lower.append(row)
    return sym_bmat(lower), gam, sum(nn) + sum(hk)


def _gain_max_lmis(d: _Data, LC: dict, QC: list, kap, Z: list) -> list:
    """The bound ||F_i||_2 <= kappa_i on the output gain F_i = L_C,i R^-1, R = bd(R_j),
    R_j = I + C_j U_j Q_C,j (eq. 5.18), as the LMI (``docs/algorithms.md``, "A bound on
    the gain itself")::

        [[kappa_i^2 (R' Z + Z' R - Z' Z), L_C,i'], [L_C,i, I]] >= 0,

    sufficient for L_C,i' L_C,i <= kappa_i^2 R' R because R' R >= R' Z + Z' R - Z' Z
    for any Z ((R - Z)' (R - Z) >= 0), exact at R = Z (and for Q_C = 0, Z = I).
    ``Z``: per output block j a fixed (q_j, q_j) matrix. Shared by every scenario."""
    import cvxpy as cp
    out = []
    N = len(d.part)
    for i in range(N):
        cols = [j for j in range(N) if (i, j) in LC]
        if not cols or not d.part[i][1]:
            continue
        L = cp.hstack([LC[(i, j)] for j in cols])
        blocks = []
        for j in cols:
            qj = d.part[j][2]
            R = np.eye(qj) if QC[j] is None else np.eye(qj) + d.C[j] @ d.U[j] @ QC[j]
            blocks.append(R.T @ Z[j] + Z[j].T @ R - Z[j].T @ Z[j])
        T = blocks[0] if len(blocks) == 1 else cp.bmat(
            [[blocks[a] if a == b else np.zeros((d.part[cols[a]][2], d.part[cols[b]][2]))
              for b in range(len(cols))] for a in range(len(cols))])
        out.append(posdef(f"station {i} gain bound ||F_{i}|| <= {kap[i]:.4g} "
                          f"[[kappa^2 (R'Z + Z'R - Z'Z), L_C']], [L_C, I]] >= 0",
                          sym_bmat([[kap[i] ** 2 * T], [L, np.eye(L.shape[0])]]), 0.0))
    return out


def _build(d, *, mode: str, alpha: float, xi_min, gain_bounds, margin: float,
           gain_max=None) -> _Built:
    """Build the LMI problem of eqs. (5.19)-(5.20) in scaled coordinates.

    ``mode="output"`` is the clustered output-feedback problem (5.15)-(5.18);
    ``mode="state"`` is Theorem 5.1 itself (Q_i, L_i free), used to choose U.

    ``d`` may be a list of scenario data sets (the multi-model form): L_C and Q_C (hence
    F_D) are shared, Q_O and gamma are per scenario, every scenario's LMI (5.19) holds,
    and the objective is the worst scenario's sum of gamma_i.
    """
    import cvxpy as cp
    ds = list(d) if isinstance(d, (list, tuple)) else [d]
    d0 = ds[0]
    N = len(d0.part)
    nn = [p[0] for p in d0.part]
    mm = [p[1] for p in d0.part]
    cons = []
    LC, Ld, Lblk = _gain_blocks(d0, mode)
    QC = None
    Qi_s, gam_s, QO0, lmis, named = [], [], None, [], []
    for s, ds_ in enumerate(ds):
        tag = "" if len(ds) == 1 else f"_s{s}"
        c_, QO, Qi, QC, nl = _lyapunov_blocks(ds_, mode, margin, QC, tag)
        cons += c_
        named += nl
        QO0 = QO if QO0 is None else QO0
        big, gam, _ = _robust_lmi(ds_, Qi, Lblk, alpha, tag)
        L = negdef("robust Lyapunov LMI (5.19)" + (" (Theorem 5.1 state feedback)" if
                                                  mode == "state" else "")
                   + _scenario_label(tag), big, margin)
        cons.append(L.constraint)
        named.append(L)
        lmis.append(big)
        if xi_min is not None:
            for k in range(N):
                if gam[k] is not None:
                    cons.append(gam[k] <= (1.0 - 1e-7) / xi_min[k] ** 2)
        Qi_s.append(Qi)
        gam_s.append(gam)
    if gain_bounds is not None:
        kL, kQ = gain_bounds
        for i in range(N):
            # original coordinates: L_i = L_s,i T', Q_i = T_i Q_s,i T_i'
            Lrow = [Lblk[(i, j)] @ np.diag(d0.t[j]) for j in range(N) if (i, j) in Lblk]
            if mm[i] and Lrow:
                Lfull = cp.hstack(Lrow)
                cols = Lfull.shape[1]
                L = posdef(f"station {i} gain bound [[kappa_L I, L_{i}], [L_{i}', I]] > 0 "
                           "(5.20)", sym_bmat([[kL * np.eye(mm[i])],
                                               [Lfull.T, np.eye(cols)]]), margin)
                cons.append(L.constraint)
                named.append(L)
            for s, (ds_, Qi) in enumerate(zip(ds, Qi_s)):
                Ti = np.diag(ds_.t[i])
                Qorig = Ti @ Qi[i] @ Ti
                L = posdef(f"station {i} Lyapunov bound [[Q_{i}, I], [I, kappa_Q I]] > 0 "
                           "(5.20)" + _scenario_label("" if len(ds) == 1 else f"_s{s}"),
                           sym_bmat([[Qorig], [np.eye(nn[i]), kQ * np.eye(nn[i])]]),
                           margin)
                cons.append(L.constraint)
                named.append(L)
    if gain_max is not None and mode == "output":
        for L in _gain_max_lmis(d0, LC, QC or [None] * N, *gain_max):
            cons.append(L.constraint)
            named.append(L)
    sums = [cp.sum(cp.hstack([g for g in gam if g is not None]))
            for gam in gam_s if any(g is not None for g in gam)]
    if not sums:
        obj = cp.Minimize(0)
    elif len(sums) == 1:
        obj = cp.Minimize(sums[0])
    else:
        tmax = cp.Variable(name="worst_sum_gamma")
        cons += [sm <= tmax for sm in sums]
        obj = cp.Minimize(tmax)
    prob = cp.Problem(obj, cons)
    return _Built(prob, Qi_s[0], QO0, QC or [], LC, Ld, gam_s[0], lmis[0], mode,
                  Qi_s=Qi_s, gamma_s=gam_s, named=named)


# ----------------------------------------------------------------------------- extraction

def _extract(d: _Data, b: _Built, N: int, m: int, q: int, scenario: int = 0):
    """Numeric Q_D, F_D (original coordinates), gamma from a solved problem (of the
    given scenario of a multi-model problem; F_D is shared)."""
    Qs = [np.asarray(Q.value, dtype=float) for Q in b.Qi_s[scenario]]
    Qs = [dc.sym(Q) for Q in Qs]
    Qorig = [(Q * ti[:, None]) * ti[None, :] for Q, ti in zip(Qs, d.t)]
    gam = [None if g is None else float(g.value) for g in b.gamma_s[scenario]]
    if b.mode == "state":
        return Qorig, None, gam
    F = np.zeros((m, q))
    for j in range(N):
        qj = d.part[j][2]
        if qj == 0:
            continue
        Qc = b.QC[j]
        Qc_val = np.zeros((qj, qj)) if Qc is None else dc.sym(np.asarray(Qc.value, float))
        Rj = np.linalg.inv(np.eye(qj) + d.C[j] @ d.U[j] @ Qc_val)   # (5.18), block j
        for i in range(N):
            if (i, j) in b.LC:
                F[d.su[i], d.sy[j]] = np.asarray(b.LC[(i, j)].value, float) @ Rj
    F[~d.pattern] = 0.0
    return Qorig, F, gam


def _state_feedback_U(plant, d0: _Data, *, alpha, xi_min, margin, name, opts, log):
    """U = Q_sf C_D' from the state-feedback LMI of Theorem 5.1 (block diagonal)."""
    b, info = _solve_lmi(d0, mode="state", alpha=alpha, xi_min=None, gain_bounds=None,
                         margin=margin, name=name, opts=opts)
    log.append({"stage": "choose U (Theorem 5.1 state feedback)", **_loginfo(info, b)})
    if info["status"] not in dc.OK_STATUSES:
        raise InfeasibleError(
            "U='state_feedback': the decentralized state-feedback LMI of Theorem 5.1 is "
            f"infeasible (status {info['status']}); the subsystems cannot be stabilised "
            "by this robust LMI even with full state - give U explicitly",
            status=info["status"], binding="structure")
    Qorig, _, _ = _extract(d0, b, plant.N, plant.m, plant.q)
    return [Q @ plant.C[y, x].T for Q, x, y in
            zip(Qorig, plant.state_slices, plant.output_slices)]


def _solver_version(name: str) -> str:
    return "pssynth._blocklmi" if name == "BARRIER" else dc.solver_version(name)


def _loginfo(info, b) -> dict:
    val = b.prob.value
    return {"status": info["status"], "inner_iterations": info["iterations"],
            "objective": None if val is None or not np.isfinite(val) else float(val),
            "compile_s": info["compile_s"], "solve_s": info["solve_s"],
            "wall_s": info["wall_s"], "error": info["error"],
            "retried": info.get("retried")}


# ----------------------------------------------------------------------------- certificate

def _true_loop(plant, F, K, coupled, kap, reasons: list):
    """(modal summary of the full closed loop, rho_i) of a static design: A + B F C and
    the cover ratios of M, or, on a :class:`~pssynth.synthesis.coupled.CoupledPlant`,
    A + (B_D + B_off) F (C_D + C_off) and the cover ratios of the actual coupling
    M + B_D F C_off + B_off F C by the H_i of the LMI; ||F_i|| <= kappa_i checked."""
    if kap is not None:
        for i, (su, sy) in enumerate(zip(plant.input_slices, plant.output_slices)):
            nf = float(np.linalg.norm(F[su, :], 2)) if F[su, :].size else 0.0
            if nf > kap[i] * (1 + 1e-6):
                reasons.append(f"gain_max: ||F_{i}|| = {nf:.6g} exceeds kappa_{i} = "
                               f"{kap[i]:.6g}")
    if coupled is None:
        return dc.modal_summary(plant.A + plant.B @ K), nominal_cover_ratio(plant)
    Fb = [F[su, sy] for su, sy in zip(plant.input_slices, plant.output_slices)]
    nc = [0] * plant.N
    return (dc.modal_summary(coupled.closed_loop(Fb, nc)),
            coupled.cover_ratios(Fb, nc, plant.H_list()))


def _certify(plant, Qorig, F, gam, *, alpha, xi_min, gain_bounds, margin, pattern,
             coupled=None, kap=None):
    """Independent numpy check of a static design (no solver involved); ``coupled``,
    ``kap``: see :func:`_true_loop`."""
    N = plant.N
    reasons: list[str] = []
    Q = dc.block_diag(Qorig)
    K = F @ plant.C
    Acl_D = plant.A_D + plant.B @ K
    Hc = [dc.compress_rows(np.asarray(h)) for h in plant.H_list()]
    hk = [h.shape[0] for h in Hc]
    lmi_eigs: dict = {}
    # certified gammas: the returned ones, bumped by a tiny factor if rounding in the
    # recovery of F made the LMI lose its last digits
    g = np.array([1.0 if hk[k] == 0 else gam[k] for k in range(N)], dtype=float)
    thr = 0.1 * margin
    val = None
    for bump in (0.0, 1e-9, 1e-7, 1e-5, 1e-3):
        gb = g * (1.0 + bump)
        val = -dc.max_eig(closed_loop_lmi(Acl_D, Q, [Hc[k] for k in range(N)], gb,
                                          alpha=alpha))
        if val >= thr:
            g = gb
            break
    lmi_eigs["lmi_5_19 (-max eig)"] = val
    if val < thr and np.all(g > 0):
        # the same inequality by its Schur complement: with gamma_k near 1e15 the full
        # matrix's eigenvalues are lost to round-off (error ~ eps gamma), Psi's are not
        sval = schur_lmi_value(Acl_D, Q, Hc, g, alpha=alpha)
        lmi_eigs["lmi_5_19 Schur complement (-max eig)"] = sval
        val = max(val, sval)
    lmi_eigs["Q_D (min eig)"] = min(dc.min_eig(Qi) for Qi in Qorig)
    xi = np.array([np.inf if hk[k] == 0 else 1.0 / np.sqrt(g[k]) for k in range(N)])
    lmi_ok = val >= thr and lmi_eigs["Q_D (min eig)"] > 0
    if not lmi_ok:
        reasons.append(f"LMI (5.19) not satisfied at the returned point: max eig "
                       f"{-val:.3g} >= -{thr:.1g}, or Q_D not positive definite")
    # nominal full plant: eigenvalues, independent of the LMI
    ms, rho = _true_loop(plant, F, K, coupled, kap, reasons)
    covered = bool(lmi_ok and np.all(xi >= rho * (1 + 1e-9)))
    eig_stable = ms["spectral_abscissa"] < 0
    if covered and eig_stable:
        by = "lyapunov"
    elif eig_stable:
        by = "eigenvalues"
    else:
        by = "none"
        reasons.append(f"full-plant closed loop A + B F_D C is unstable "
                       f"(spectral abscissa {ms['spectral_abscissa']:.4g})")
    if covered and not eig_stable:
        reasons.append("inconsistent: xi_i cover M but the closed loop has an eigenvalue "
                       "with Re >= 0 (numerical trouble)")
    reasons += dc.coverage_notes(xi, rho, by, xi_min, alpha, covered,
                                 ms["spectral_abscissa"], inequality="the LMI (5.19)")
    # gain bounds (eq. 5.20) in numpy
    local_norms = []
    for i, (su, sx) in enumerate(zip(plant.input_slices, plant.state_slices)):
        local_norms.append(float(np.linalg.norm(K[su, :], 2)) if K[su, :].size else 0.0)
    if gain_bounds is not None:
        kL, kQ = gain_bounds
        lim = np.sqrt(kL) * kQ
        Lfull = K @ Q
        for i, (su, sx) in enumerate(zip(plant.input_slices, plant.state_slices)):
            Li = Lfull[su, :]
            if Li.size:
                lmi_eigs[f"gain_L[{i}] (kappa_L - ||L_i||^2)"] = \
                    kL - float(np.linalg.norm(Li, 2)) ** 2
            lmi_eigs[f"gain_Q[{i}] (lambda_min(Q_i) - 1/kappa_Q)"] = \
                dc.min_eig(Qorig[i]) - 1.0 / kQ
            if local_norms[i] > lim * (1 + 1e-6):
                reasons.append(f"||K_{i}|| = {local_norms[i]:.4g} exceeds sqrt(kappa_L) "
                               f"kappa_Q = {lim:.4g}")
    if np.any(F[~pattern] != 0):
        reasons.append("F has entries outside the requested pattern")
    fails = [r for r in reasons if not r.startswith("note:")]
    conds = [float(np.linalg.cond(Qi)) for Qi in Qorig]
    details = {"eigenvalues": ms["eigenvalues"],
               "min_damping_oscillatory": ms["min_damping_oscillatory"],
               "nominal_cover_ratio": tuple(float(v) for v in rho),
               "nominal_certified_by": by, "cond_Q_i": tuple(conds),
               "gain_norms_K_i": tuple(local_norms),
               "gamma_certified": tuple(float(v) for v in g),
               "decentralized_spectral_abscissa":
                   float(np.max(np.linalg.eigvals(Acl_D).real))}
    cert = Certificate(certified=not fails, reasons=tuple(reasons),
                       spectral_abscissa=ms["spectral_abscissa"],
                       min_damping=ms["min_damping"], xi=tuple(xi),
                       lmi_min_eigs=lmi_eigs, margin=thr, details=details)
    return cert, xi, by


# ----------------------------------------------------------------------------- main

def static_output_feedback(plant, *, U=None, xi_min=None,
                           gain_bounds=None, alpha: float = 0.0, pattern=None,
                           margin: float = CERTIFIED_LMI_MARGIN, solver=None,
                           raise_on_failure: bool = True,
                           scaling=None, solver_options: dict | None = None,
                           gain_max=None) -> StaticOFResult:
    """Robust decentralized static output feedback (Algorithm I, Section 5.2).

    Solves::

        minimise  sum_i gamma_i   subject to  LMI (5.19), (5.20),
        Q_D = Q_O + U Q_C U',  L_D = L_C U',  Q_O C_D' = U            (5.15)-(5.16)

    and returns F_D = L_C (I + C_D U Q_C)^-1 (eq. 5.18), so that u = F_D y and
    K_D = F_D C_D. gamma_i = 1 / xi_i^2 bounds the interconnection of subsystem i:
    h_i' h_i <= xi_i^2 x' H_i' H_i x (eq. 5.2).

    Parameters
    ----------
    plant : InterconnectedPlant, CoupledPlant or GeneralizedPlant
        The plant (A = A_D + M, B_D, C_D, H_i). A CoupledPlant (or a partitioned
        GeneralizedPlant, via ``CoupledPlant.from_generalized``) may have off-block B,
        C: the H_i then also bound B_D F C_off + B_off F C (``docs/algorithms.md``,
        "Off-block input and output couplings").
    U : (n, q) array_like or "state_feedback", optional
        The block-diagonal clustering matrix of eq. (5.15); each C_i U_i must be
        symmetric positive definite. Default U = C_D'. ``"state_feedback"`` first solves
        the state-feedback LMI of Theorem 5.1 and takes U_i = Q_i C_i' (a heuristic
        that often enlarges the feasible set). ``"local"`` takes U_i = Q_i C_i' from the
        Lyapunov matrix of each subsystem closed by a local static gain that minimises
        its spectral abscissa (:func:`local_lyapunov_U`): use it when some A_i is
        unstable on its own (with U = C_D' the LMI is then often infeasible).
    xi_min : float or sequence of float, optional
        Prescribed least bounds xi_bar_i: gamma_i < 1 / xi_bar_i^2 (eq. 5.20). Use
        ``xi_min=1`` to insist on a Lyapunov proof of the nominal interconnected loop.
    gain_bounds : (kappa_L, kappa_Q), optional
        Gain limits of eq. (5.20): ||L_i||^2 < kappa_L and Q_i > I / kappa_Q, hence
        ||K_i|| < sqrt(kappa_L) kappa_Q (in the original state coordinates).
    alpha : float
        alpha-degree of stability: Psi gets + 2 alpha Q_D (Remark 5.1).
    pattern : (m, q) bool array_like, optional
        Sparsity pattern of F (Remark 5.3; default block diagonal). Off-block entries
        give an overlapping decentralization: L_C gets the pattern; where it is not
        uniform over a subsystem's outputs Q_C^(j) is restricted (diagonal or 0) so
        that F_D = L_C (I + C_D U Q_C)^-1 keeps it exactly.
    margin : float
        Strictness margin: "< 0" is imposed as "<= -margin I". The numpy certificate
        requires at least margin / 10 (default
        :data:`~pssynth.synthesis.lmi.CERTIFIED_LMI_MARGIN`).
    solver : str or dict, optional
        ``"barrier"``: the structured log-det barrier of ``_blocklmi`` (block
        variables and rank-two terms, O(s^3 + s k^2) per Newton step); a cvxpy solver
        name or dict with "name". Default: Clarabel (tolerances 1e-8) for LMIs (5.19)
        up to :data:`BARRIER_MIN_SIZE`, the barrier above.
    raise_on_failure : bool
        Raise :class:`~pssynth.errors.InfeasibleError` (with the binding constraint
        family) on failure; otherwise return a result with ``success=False``.
    scaling : None, "balance" or (n,) array
        Diagonal state scaling x = T x_s ("balance": LAPACK balancing of each A_i;
        default None), an exact transformation of the LMI (its "I" becomes T^-1 T^-');
        it did not help the solver on the benchmark plants, hence the default.
    solver_options : dict, optional
        Extra solver options.
    gain_max : float or sequence of float, optional
        ||F_i||_2 <= kappa_i, imposed (:func:`_solve_gain_max`) and certified; on a
        CoupledPlant it replaces the plant's kappa.

    Returns
    -------
    StaticOFResult
        Frozen; ``F``, ``local_gains``, ``xi``, ``nominal_certified_by``, ``controller``
        (:func:`controller_from_F`), ``certificate`` (numpy: full-plant eigenvalues,
        xi_i, LMI eigenvalues), ``solver``, ``timings``, ``iterations``, ``variables``.
        ``bounds`` has ``hinf_norm`` (w -> z closed loop of a plant with channels,
        else None) and ``hinf_interconnection`` (:func:`~pssynth.synthesis.coupled.
        interconnection_hinf`: 1 / it bounds the interconnection by small gain).

    Raises
    ------
    InfeasibleError
        If the LMI is infeasible or the certificate fails; ``binding`` names the family
        whose removal restores feasibility ("gain_bounds", "xi_min", "alpha", a
        combination, "gain_max" (feasible without it), "structure" (infeasible even
        with all of them dropped), "numerical" (the solver failed, infeasibility not
        proven) or "certificate").
    SynthesisInputError
        Bad arguments or a plant outside the method (the reason named).

    Notes
    -----
    Q_O C_D' = U makes K_D = F_D C_D: U' Q_D^-1 = (I + C_D U Q_C)^-1 C_D (5.18) for
    any symmetric Q_C with Q_D > 0. The certificate re-evaluates (5.19) with
    K_D = F_D C_D (not the solver's L_D) and the eigenvalues of A_D + M + B_D F_D C_D.

    Examples
    --------
    >>> import numpy as np
    >>> from pssynth.synthesis.testing import two_unstable_stations
    >>> r = static_output_feedback(two_unstable_stations())
    >>> bool(r.success), r.nominal_certified_by, bool(np.all(np.array(r.xi) > 1))
    (True, 'lyapunov', True)
    """
    t_start = time.perf_counter()
    plant, coupled, kap = _coupled_inputs(plant, gain_max, pattern)   # checked
    alpha, margin, xi_v, gb, P, name, opts, settings = _inputs(
        plant, U=U, alpha=alpha, margin=margin, xi_min=xi_min, gain_bounds=gain_bounds,
        pattern=pattern, scaling=scaling, solver=solver, solver_options=solver_options)
    # the true loop's B and C (with their off-block couplings) on a coupled plant
    require_no_unstable_fixed_modes(coupled if coupled is not None else plant,
                                    "static_output_feedback", alpha)
    name, opts = _gain_max_route(kap, solver, name, opts, solver_options)
    log: list[dict] = []
    settings.update({
        "scaling": scaling if isinstance(scaling, (str, type(None))) else "given",
        "solver": name, "solver_options": opts, "gain_max": _tuple_or_none(kap)})
    Ub = _resolve_U(plant, U, P, scaling, alpha=alpha, xi_min=xi_v, margin=margin,
                    name=name, opts=opts, log=log)
    d = _prepare(plant, Ub, P, scaling)
    attempt = _attempt_fn(d, log, margin, name, opts, kap)
    b, info = attempt(xi_v, gb, alpha, "main")
    run = _Run(plant, d, b, info, log, attempt, settings, name, opts, t_start, Ub, P,
               coupled, kap)
    return _finish(run, xi_v, gb, alpha, margin, raise_on_failure)


def _attempt_fn(d: _Data, log: list, margin: float, name: str, opts: dict, kap):
    """attempt(xi_min, gain_bounds, alpha, stage, kap_=kap) -> (built, info): one
    logged solve of the LMI (5.19)-(5.20), or with kappa the sequence of
    :func:`_solve_gain_max` (each solve logged)."""
    def attempt(xi_, gb_, alpha_, stage, kap_=kap):
        def solve(gm, tag=""):
            b, info = _solve_lmi(d, mode="output", alpha=alpha_, xi_min=xi_,
                                 gain_bounds=gb_, margin=margin, name=name, opts=opts,
                                 gain_max=gm)
            log.append({"stage": stage + tag, **_loginfo(info, b)})
            return b, info
        return solve(None) if kap_ is None else _solve_gain_max(d, kap_, solve)
    return attempt


def _coupled_inputs(plant, gain_max, pattern):
    """(plant the LMI is solved on, CoupledPlant or None, kappa vector or None).

    A :class:`~pssynth.synthesis.plant.GeneralizedPlant` (with a partition) becomes a
    :class:`~pssynth.synthesis.coupled.CoupledPlant` (its w -> z channels kept for the
    H-infinity report); a CoupledPlant is solved on its block-diagonal part ``base``,
    whose H_i bound the gain-dependent couplings with kappa (``gain_max`` given here
    replaces the plant's)."""
    from dataclasses import replace

    from pssynth.synthesis.coupled import CoupledPlant, gain_max_vector
    from pssynth.synthesis.plant import GeneralizedPlant
    if isinstance(plant, GeneralizedPlant):
        plant = CoupledPlant.from_generalized(plant, gain_max)
    if not isinstance(plant, CoupledPlant):
        _check_plant(plant)
        return plant, None, (None if gain_max is None else
                             gain_max_vector(gain_max, plant.N))
    if gain_max is not None:
        plant = replace(plant, gain_max=gain_max)
    if pattern is not None and plant.has_gain_couplings:
        raise SynthesisInputError(
            "pattern: an overlapping pattern is not supported on a plant with off-block "
            f"couplings ({plant.first_coupling()}): the coupling bound assumes "
            "block-diagonal local gains F_i; drop pattern", field="pattern",
            expected=None, got="given")
    _check_plant(plant.base)
    return plant.base, plant, (None if plant.gain_max is None
                               else np.asarray(plant.gain_max, float))


def _tuple_or_none(v):
    return None if v is None else tuple(float(x) for x in v)


def _gain_max_route(kap, solver, name, opts, solver_options):
    """The solver for a design with ``gain_max``: the bound is an LMI of the cvxpy route
    only, so the default barrier route of large LMIs falls back to Clarabel; an
    explicit ``solver="barrier"`` is refused."""
    if kap is None or name != "BARRIER":
        return name, opts
    if solver is not None:
        raise SynthesisInputError(
            "solver: gain_max is imposed on the cvxpy route only (the structured barrier "
            "has no term for it); use solver=None or 'CLARABEL'", field="solver",
            expected="a cvxpy solver", got=solver)
    return dc.resolve_solver(None, solver_options)


def _r_values(d: _Data, b: _Built) -> list:
    """R_j = I + C_j U_j Q_C,j at a solved point (eq. 5.18), per output block."""
    out = []
    for j, p in enumerate(d.part):
        Qc = b.QC[j] if j < len(b.QC) else None
        out.append(np.eye(p[2]) if Qc is None else
                   np.eye(p[2]) + d.C[j] @ d.U[j] @ np.asarray(Qc.value, float))
    return out


def _solve_gain_max(d: _Data, kap, solve, max_refine: int = 4):
    """The LMI (5.19) with ||F_i|| <= kappa_i by the tangent bound of
    :func:`_gain_max_lmis`: first at Z = I (exact where Q_C = 0), else at the R of the
    design without the bound; then re-linearised at the solution (Z = R), a
    convex-concave sequence whose points stay feasible and whose objective cannot rise;
    stops when sum gamma improves by < 1e-4 relatively. Returns the best (built, info)."""
    Z = [np.eye(p[2]) for p in d.part]
    b, info = solve((kap, Z), ": gain_max at Z = I")
    if info["status"] not in dc.OK_STATUSES:
        b0, i0 = solve(None, ": gain_max start (no bound)")
        if i0["status"] not in dc.OK_STATUSES:
            return b, info
        b, info = solve((kap, _r_values(d, b0)), ": gain_max at Z = R(no bound)")
        if info["status"] not in dc.OK_STATUSES:
            return b, info
    for k in range(max_refine):
        b2, i2 = solve((kap, _r_values(d, b)), f": gain_max refine {k + 1}")
        if i2["status"] not in dc.OK_STATUSES:
            break
        old, new = float(b.prob.value), float(b2.prob.value)
        b, info = b2, i2
        if old - new <= 1e-4 * max(abs(old), 1e-12):
            break
    return b, info


@dataclass(frozen=True)
class _Run:
    """What :func:`_finish` needs of a solved Algorithm I problem."""
    plant: Any
    d: Any
    b: Any
    info: dict
    log: list
    attempt: Callable
    settings: dict
    name: str
    opts: dict
    t_start: float
    Ub: list
    P: np.ndarray
    coupled: Any = None
    kap: Any = None


def _finish(run: _Run, xi_v, gb, alpha, margin, raise_on_failure) -> StaticOFResult:
    """Certificate, diagnosis and result of :func:`static_output_feedback`."""
    plant, info, log, P = run.plant, run.info, run.log, run.P
    cert = None
    failure = ""
    binding = None
    Qorig = F = gam = None
    if info["status"] in dc.OK_STATUSES:
        Qorig, F, gam = _extract(run.d, run.b, plant.N, plant.m, plant.q)
        cert, xi, by = _certify(plant, Qorig, F, gam, alpha=alpha, xi_min=xi_v,
                                gain_bounds=gb, margin=margin, pattern=P,
                                coupled=run.coupled, kap=run.kap)
        if not cert.certified:
            Qorig, gam, cert = _recertify(run, Qorig, F, gam, cert, alpha=alpha,
                                          xi_min=xi_v, gain_bounds=gb, margin=margin)
        cert = dc.with_named_lmis(cert, run.b.named)
        if not cert.certified:
            worst = dc.binding_lmi(run.b.named or ())
            failure = ("solver reported " + info["status"] + " but the numpy certificate "
                       "failed: " + cert.summary() + (
                           f"; most violated LMI at the solver's point: {worst}"
                           if worst else ""))
            binding = "certificate"
    else:
        binding, failure = _diagnose_gain_max(run, info, xi_v, gb, alpha) \
            if run.kap is not None else (None, "")
        if not failure:
            binding, failure = _diagnose(run.attempt, info, xi_v, gb, alpha)
    solver_info = {"name": run.name, "version": _solver_version(run.name),
                   "status": info["status"], "tolerances": run.opts,
                   "iterations": info["iterations"]}
    timings = {"compile_s": info["compile_s"], "solve_s": info["solve_s"],
               "total_s": time.perf_counter() - run.t_start,
               "diagnosis_s": sum(e["wall_s"] for e in log if e["stage"] not in
                                  ("main",) and e["stage"].startswith("diagnose"))}
    common = dict(algorithm=ALGORITHM, solver=solver_info, iterations=tuple(log),
                  timings=timings, certificate=cert, settings=run.settings,
                  versions=package_versions(), F=F)
    if failure:
        if raise_on_failure:
            raise InfeasibleError(failure, status=info["status"], binding=binding,
                                  partial=tuple(log))
        return StaticOFResult(controller=None, bounds={}, success=False,
                              message=f"failed ({binding}): {failure}", local_gains=(),
                              xi=() if cert is None else cert.xi,
                              nominal_certified_by="none" if cert is None else
                              cert.details.get("nominal_certified_by", "none"), **common)
    local, controller = controller_from_F(plant, P, F)
    hinf = {"hinf_norm": None, "hinf_interconnection": interconnection_hinf(
        plant.A_D + plant.B @ F @ plant.C, plant.H_list())} if run.coupled is None \
        else run.coupled.hinf_report(controller, local, [0] * plant.N, plant.H_list())
    xi = cert.xi
    by = cert.details["nominal_certified_by"]
    msg = (f"certified: xi = [{', '.join(f'{v:.4g}' for v in xi)}], spectral abscissa "
           f"{cert.spectral_abscissa:.4g}; nominal stability by "
           f"{'the Lyapunov LMI (xi_i >= 1)' if by == 'lyapunov' else 'eigenvalues only (some xi_i < 1)'}"
           + hinf_message(hinf))
    return StaticOFResult(
        controller=controller, gamma=float(sum(g for g in gam if g is not None)),
        bounds={"xi": tuple(xi), "gamma_i": tuple(cert.details["gamma_certified"]),
                **hinf},
        variables={"Q_i": tuple(Qorig), "U_i": tuple(run.Ub), "scaling_t": tuple(run.d.t)},
        success=True, message=msg, local_gains=tuple(local), xi=tuple(xi),
        nominal_certified_by=by, **common)


def _diagnose_gain_max(run: _Run, info: dict, xi_v, gb, alpha) -> tuple:
    """(binding, message) when the design without ``gain_max`` (the other families
    kept) is feasible (the bound is then what fails), else (None, "")."""
    b0, i0 = run.attempt(xi_v, gb, alpha, "diagnose: without gain_max", kap_=None)
    if i0["status"] not in dc.OK_STATUSES:
        return None, ""
    _, F, _ = _extract(run.d, b0, run.plant.N, run.plant.m, run.plant.q)
    nrm = [float(np.linalg.norm(F[su, :], 2)) if F[su, :].size else 0.0
           for su in run.plant.input_slices]
    return "gain_max", (
        f"the LMI (5.19) with ||F_i|| <= gain_max = {[float(v) for v in run.kap]} is "
        f"infeasible (solver status {info['status']}) but feasible without the bound "
        f"(there ||F_i|| = {[float(f'{v:.4g}') for v in nrm]}): the bound is not "
        "attainable by this method (the tangent bound on R = I + C_i U_i Q_C,i is "
        "conservative); raise gain_max" + (
            " - on a plant with off-block couplings a larger gain_max also enlarges the "
            "coupling bound H_i" if run.coupled is not None and
            run.coupled.has_gain_couplings else ""))


def _recertify(run, Qorig, F, gam, cert, *, alpha, xi_min, gain_bounds, margin):
    """The returned F_D certified by :func:`lyapunov_point` where the solver's own point
    fails the numpy check (an inexact stop of the solver, measured on ieee68 with
    gamma near 1e17); kept only if that certificate passes (with xi_min and the gain
    bounds checked as before). Returns (Q_i, gamma, certificate)."""
    t0 = time.perf_counter()
    pt = lyapunov_point(run.plant, F, alpha=alpha)
    if pt is None:
        return Qorig, gam, cert
    c2, _, _ = _certify(run.plant, pt[0], F, pt[1], alpha=alpha, xi_min=xi_min,
                        gain_bounds=gain_bounds, margin=margin, pattern=run.P,
                        coupled=run.coupled, kap=run.kap)
    run.log.append({"stage": "re-certify F_D by Lyapunov equations", "status":
                    "certified" if c2.certified else "failed", "inner_iterations": 0,
                    "objective": float(sum(g for g in pt[1] if g is not None)),
                    "compile_s": 0.0, "solve_s": 0.0,
                    "wall_s": time.perf_counter() - t0,
                    "error": "" if c2.certified else c2.summary(), "retried": None})
    if not c2.certified:
        return Qorig, gam, cert
    return pt[0], pt[1], c2


def controller_from_F(plant: InterconnectedPlant, P: np.ndarray, F: np.ndarray):
    """The local gains F_i and the controller object of an output gain F_D (u = F_D y):
    a :class:`DecentralizedController` of static gains when F_D is block diagonal,
    else one overlapping :class:`StateSpaceController`. Returns (local, controller)."""
    local = []
    block_diag_F = bool(np.all(P == _pattern(plant, None)) or not np.any(
        F[~_pattern(plant, None)]))
    for i, (su, sy) in enumerate(zip(plant.input_slices, plant.output_slices)):
        if block_diag_F:
            Fi = F[su, sy]
        else:
            cols = np.any(P[su, :], axis=0) | (np.arange(plant.q) >= sy.start) & \
                (np.arange(plant.q) < sy.stop)
            Fi = F[su, :][:, cols]
        local.append(Fi)
    if block_diag_F:
        controller = DecentralizedController(tuple(
            StateSpaceController.static(Fi, input_names=plant.output_names[sy],
                                        output_names=plant.input_names[su],
                                        name=plant.subsystem_names[i])
            for i, (Fi, su, sy) in enumerate(zip(local, plant.input_slices,
                                                 plant.output_slices))))
    else:
        controller = StateSpaceController.static(
            F, input_names=plant.output_names, output_names=plant.input_names,
            name="overlapping static output feedback")
    return local, controller


def _diagnose(attempt: Callable, info: dict, xi_v, gb, alpha) -> tuple[str, str]:
    """Find the constraint family whose removal makes the LMI feasible.

    Re-solves with each active family dropped in turn (gain bounds, xi_min, alpha), then
    all of them. Returns (binding, message).
    """
    fams = []
    if gb is not None:
        fams.append("gain_bounds")
    if xi_v is not None:
        fams.append("xi_min")
    if alpha:
        fams.append("alpha")
    base = (f"the LMI (5.19)-(5.20) is infeasible (solver status {info['status']})"
            if info["status"] != "solver_error" else
            "the LMI (5.19)-(5.20) could not be solved (solver status solver_error)")
    hints = {"gain_bounds": "raise kappa_L / kappa_Q or drop gain_bounds",
             "xi_min": "lower xi_min (a smaller guaranteed interconnection bound)",
             "alpha": "lower alpha (a smaller degree of stability)"}

    def args(drop):
        return (None if "xi_min" in drop else xi_v, None if "gain_bounds" in drop else gb,
                0.0 if "alpha" in drop else alpha)

    numerical = info["status"] == "solver_error"
    for f in fams:
        _, inf2 = attempt(*args({f}), f"diagnose: without {f}")
        if inf2["status"] in dc.OK_STATUSES:
            return f, f"{base}; it becomes feasible without {f}: {hints[f]}"
        numerical = numerical or inf2["status"] == "solver_error"
    if len(fams) > 1:
        _, inf2 = attempt(*args(set(fams)), "diagnose: without " + ", ".join(fams))
        if inf2["status"] in dc.OK_STATUSES:
            return ("+".join(fams), f"{base}; no single family is binding but it becomes "
                    f"feasible without all of {fams}: " + "; ".join(hints[f] for f in fams))
        numerical = numerical or inf2["status"] == "solver_error"
    if numerical:
        return ("numerical", f"{base}: the solver failed numerically (also without "
                "equilibration and with the families relaxed), so infeasibility is NOT "
                "proven; try scaling=None/'balance', another solver (solver='SCS'), or "
                "rescale the model")
    return ("structure", f"{base}, and it stays infeasible without gain bounds, xi_min "
            "and alpha: the decentralized static output structure (with this U) admits no "
            "common block-diagonal Lyapunov certificate; try U='local' (with U = C_D' a "
            "station that a local static gain stabilises can still be excluded), "
            "U='state_feedback' or another U, an overlapping pattern, or dynamic output "
            "feedback (Algorithm II-III)")


# ----------------------------------------------------------------------------- barrier route

#: LMI (5.19) sizes above which the default solver is the structured barrier method
#: (Clarabel's cost grows as the cube of the cone dimension s (s + 1) / 2: 29 s at
#: s = 96 and out of reach at s = 192, measured on the random plants of
#: ``pssynth.synthesis.testing``)
BARRIER_MIN_SIZE = 64


class _Val:
    """A solved unknown in the shape the cvxpy route exposes (``.value``)."""

    def __init__(self, value):
        self.value = value


def lmi_size(d: _Data) -> int:
    """Dimension of the LMI (5.19) of one scenario: n + sum_k rank(H_k)."""
    return int(sum(p[0] for p in d.part) + sum(h.shape[0] for h in d.Hc))


def _route(solver, solver_options, size: int) -> tuple[str, dict]:
    """(name, options): "BARRIER" (the structured log-det barrier of ``_blocklmi``)
    when asked for by name or, for ``solver=None``, when the LMI is larger than
    :data:`BARRIER_MIN_SIZE`; otherwise the cvxpy solver of ``dc.resolve_solver``."""
    if isinstance(solver, str) and solver.upper() == "BARRIER":
        return "BARRIER", dict(solver_options or {})
    if solver is None and size > BARRIER_MIN_SIZE:
        return "BARRIER", dict(solver_options or {})
    return dc.resolve_solver(solver, solver_options)


def _solve_lmi(d, *, mode, alpha, xi_min, gain_bounds, margin, name, opts,
               gain_max=None):
    """Build and solve the LMI (5.19)-(5.20) by the chosen route; returns (built, info)
    with the same fields for both routes. ``gain_max``: (kappa, Z) of
    :func:`_gain_max_lmis` (cvxpy route only)."""
    if name != "BARRIER":
        b = _build(d, mode=mode, alpha=alpha, xi_min=xi_min, gain_bounds=gain_bounds,
                   margin=margin, gain_max=gain_max)
        return b, dc.solve(b.prob, name, opts)
    import time as _t
    t0 = _t.perf_counter()
    model, c, keep = _barrier_model(d, mode=mode, alpha=alpha, xi_min=xi_min,
                                    gain_bounds=gain_bounds, margin=margin)
    compile_s = _t.perf_counter() - t0
    sol = bl.solve_model(model, c, **{k: v for k, v in opts.items()
                                      if k in ("box", "gap_rtol", "max_newton")})
    b = keep(sol.x, sol.objective)
    info = {"status": sol.status, "compile_s": compile_s, "solve_s": sol.solve_s,
            "wall_s": _t.perf_counter() - t0, "iterations": sol.newton_steps,
            "error": "" if sol.status in dc.OK_STATUSES else sol.message,
            "retried": None, "barrier": sol.message}
    return b, info


def _q_param(d: _Data, i: int, mode: str):
    """Affine parametrisation of Q_O,i: Q_O = Q0 + V2 S V2' with S free symmetric
    solves Q_O C_i' = U_i (eq. 5.15) exactly. Returns (Q0, V2, S0) with S0 making
    Q_O positive definite (Schur complement I)."""
    n = d.part[i][0]
    Ci = d.C[i]
    if mode == "state" or Ci.shape[0] == 0:
        return np.zeros((n, n)), np.eye(n), np.eye(n)
    Uq, sv, Vt = np.linalg.svd(Ci.T, full_matrices=True)      # C' = V1 R
    r = Ci.shape[0]
    V1, V2 = Uq[:, :r], Uq[:, r:]
    R = V1.T @ Ci.T
    G = d.U[i] @ np.linalg.inv(R)                             # Q V1 = G
    Q11 = dc.sym(V1.T @ G)
    Q21 = V2.T @ G
    V = np.hstack([V1, V2])
    Q0 = V @ np.block([[Q11, Q21.T], [Q21, np.zeros((n - r, n - r))]]) @ V.T
    S0 = np.eye(n - r) + Q21 @ np.linalg.solve(Q11, Q21.T)
    return dc.sym(Q0), V2, dc.sym(S0)


def _barrier_model(d, *, mode, alpha, xi_min, gain_bounds, margin):
    """The LMI (5.19)-(5.20) (one or several scenarios) as a ``_blocklmi.BlockModel``.

    Returns (model, objective c, keep) with ``keep(x, value)`` building the ``_Built``
    holder that :func:`_extract` reads."""
    ds = list(d) if isinstance(d, (list, tuple)) else [d]
    d0 = ds[0]
    N = len(d0.part)
    nn, mm, qq = ([p[k] for p in d0.part] for k in range(3))
    M = bl.BlockModel()
    # shared gain unknowns: L_C (output) or L_i (state) and Q_C
    Lidx: dict = {}
    for i in range(N):
        if mode == "state":
            if mm[i]:
                Lidx[(i, i)] = M.matrix(mm[i], nn[i])
            continue
        for j in range(N):
            mask = d0.pattern[d0.su[i], d0.sy[j]]
            if mm[i] and qq[j] and mask.any():
                Lidx[(i, j)] = M.matrix(mm[i], qq[j], mask)
    QCidx = [None] * N
    if mode == "output":
        for i in range(N):
            if d0.qc_kind[i] in ("full", "diag") and qq[i]:
                QCidx[i] = M.symmetric(qq[i], diagonal=d0.qc_kind[i] == "diag")
    par = [_q_param(d0, i, mode) for i in range(N)]
    per = [_barrier_scenario(M, ds_, s, par, Lidx, QCidx, alpha, xi_min, margin, mode)
           for s, ds_ in enumerate(ds)]
    if gain_bounds is not None:
        _barrier_gain_bounds(M, ds, par, per, Lidx, QCidx, gain_bounds, margin, mode)
    _warm_start(M, ds, mode, alpha, gain_bounds, margin, par, Lidx, QCidx, per)
    gsum = [[g for g in gam if g is not None] for _, gam in per]
    if len(ds) > 1 and any(gsum):
        tmax = M.scalar(2.0 * max(sum(g2 * M.start[k] for k, g2 in g) for g in gsum))
        c = np.zeros(M.n)
        c[tmax] = 1.0
        for g in gsum:
            blk = M.lmi(np.zeros((1, 1)), "worst sum gamma")
            M.add_scaled_identity(blk, tmax, [0])
            for k, g2 in g:
                M.add_scaled_identity(blk, k, [0], sign=-g2)
    else:
        c = np.zeros(M.n)
        for k, g2 in (gsum[0] if gsum else []):
            c[k] = g2

    def keep(x, value):
        QC = [None if QCidx[i] is None else _Val(M.values(x, QCidx[i])) for i in range(N)]
        LC = {key: _Val(M.values(x, idx)) for key, idx in Lidx.items()}
        Qi_s, gam_s = [], []
        for (Sidx, gam) in per:
            Qi = []
            for i in range(N):
                Q0, V2, _ = par[i]
                Q = Q0 + V2 @ M.values(x, Sidx[i]) @ V2.T
                if QC[i] is not None:
                    Q = Q + d0.U[i] @ QC[i].value @ d0.U[i].T
                Qi.append(_Val(Q))
            Qi_s.append(Qi)
            gam_s.append([None if g is None else _Val(float(x[g[0]]) * g[1]) for g in gam])
        return _Built(_Val(value), Qi_s[0], None, QC, LC, {}, gam_s[0], None, mode,
                      Qi_s=Qi_s, gamma_s=gam_s)
    return M, c, keep


def _barrier_scenario(M, d, s, par, Lidx, QCidx, alpha, xi_min, margin, mode):
    """One scenario's unknowns S_i, gamma_k and blocks: Q_O,i > 0, Q_i > 0 and the
    LMI (5.19) as G = -(5.19) - margin I > 0. Returns (S indices, gamma indices)."""
    N = len(d.part)
    nn = [p[0] for p in d.part]
    hk = [h.shape[0] for h in d.Hc]
    Sidx = [M.symmetric(par[i][1].shape[1], par[i][2]) for i in range(N)]
    gam = []
    for k in range(N):
        if not hk[k]:
            gam.append(None)
            continue
        # gamma_k = g_k^2 * unknown, g_k = ||H_k||: the same problem with unknowns of
        # order one (the box of the barrier is per unknown)
        g2 = max(float(np.linalg.norm(d.Hc[k], 2)) ** 2, 1e-300)
        up = np.inf if xi_min is None else (1.0 - 1e-7) / xi_min[k] ** 2 / g2
        gam.append((M.scalar(min(1.0, 0.5 * up), lower=0.0, upper=up), g2))
    for i in range(N):
        Q0, V2, _ = par[i]
        if mode == "output":
            b = M.lmi(Q0 - margin * np.eye(nn[i]), f"Q_O[{i}]{s}")
            M.add_congruence(b, Sidx[i], V2)
        if QCidx[i] is not None or mode == "state":
            b = M.lmi(Q0 - margin * np.eye(nn[i]), f"Q[{i}]{s}")
            M.add_congruence(b, Sidx[i], V2)
            if QCidx[i] is not None:
                M.add_congruence(b, QCidx[i], d.U[i])
    # LMI (5.19): rows [states of 1..N | H rows of the k with h_k > 0]
    off = np.cumsum([0] + nn + hk)
    size = int(off[-1])
    E = [np.eye(size)[:, off[i]:off[i + 1]] for i in range(N)]
    Eh = [np.eye(size)[:, off[N + k]:off[N + k + 1]] for k in range(N)]
    G0 = -margin * np.eye(size)
    Z = []
    for i in range(N):
        sl = slice(off[i], off[i + 1])
        G0[sl, sl] -= d.W[i]
        Zi = E[i] @ (d.A[i] + alpha * np.eye(nn[i]))
        for k in range(N):
            if hk[k]:
                # rows of H_k scaled by 1/||H_k|| with gamma_k = ||H_k||^2 * unknown:
                # a congruence of (5.19), the same inequality, better conditioned
                Zi = Zi + Eh[k] @ d.Hc[k][:, d.sx[i]] / np.sqrt(gam[k][1])
        Z.append(Zi)
        Q0, V2, _ = par[i]
        G0 -= Zi @ Q0 @ E[i].T + E[i] @ Q0 @ Zi.T
    blk = M.lmi(G0, f"LMI (5.19){s}")
    for i in range(N):
        V2 = par[i][1]
        M.add_sym(blk, Sidx[i], Z[i] @ V2, E[i] @ V2, sign=-1.0)
        if QCidx[i] is not None:
            M.add_sym(blk, QCidx[i], Z[i] @ d.U[i], E[i] @ d.U[i], sign=-1.0)
    for (i, j), idx in Lidx.items():
        R = E[j] if mode == "state" else E[j] @ d.U[j]
        M.add_matrix(blk, idx, E[i] @ d.B[i], R, sign=-1.0)
    for k in range(N):
        if gam[k] is not None:
            M.add_scaled_identity(blk, gam[k][0], range(off[N + k], off[N + k + 1]))
    return Sidx, gam


def _barrier_gain_bounds(M, ds, par, per, Lidx, QCidx, gain_bounds, margin, mode):
    """Eq. (5.20) in the original coordinates: [[kappa_L I, L_i], [L_i', I]] > 0 per
    station and [[Q_i, I], [I, kappa_Q I]] > 0 per station and scenario."""
    kL, kQ = gain_bounds
    d0 = ds[0]
    N = len(d0.part)
    nn, mm = [p[0] for p in d0.part], [p[1] for p in d0.part]
    for i in range(N):
        cols = [(j, idx) for (a, j), idx in sorted(Lidx.items()) if a == i]
        if mm[i] and cols:
            widths = [nn[j] for j, _ in cols]
            size = mm[i] + sum(widths)
            G0 = np.eye(size)
            G0[:mm[i], :mm[i]] *= kL
            blk = M.lmi(G0 - margin * np.eye(size), f"gain_L[{i}]")
            Et = np.eye(size)[:, :mm[i]]
            o = mm[i]
            for (j, idx), w in zip(cols, widths):
                Ec = np.eye(size)[:, o:o + w]
                T = np.diag(d0.t[j])
                R = Ec @ T if mode == "state" else Ec @ T @ d0.U[j]
                M.add_matrix(blk, idx, Et, R)
                o += w
        for s, (d, (Sidx, _)) in enumerate(zip(ds, per)):
            n = nn[i]
            T = np.diag(d.t[i])
            Q0, V2, _ = par[i]
            G0 = np.block([[T @ Q0 @ T, np.eye(n)], [np.eye(n), kQ * np.eye(n)]])
            blk = M.lmi(G0 - margin * np.eye(2 * n), f"gain_Q[{i}]{s}")
            Et = np.eye(2 * n)[:, :n]
            M.add_congruence(blk, Sidx[i], Et @ T @ V2)
            if QCidx[i] is not None:
                M.add_congruence(blk, QCidx[i], Et @ T @ d.U[i])


def _station_data(d: _Data, i: int, wfac: float, coupling: bool = False) -> _Data:
    """Station i of ``d`` alone, with its "I" term W_i multiplied by wfac and H = 0,
    or (``coupling``) one bound H = [H_k,i / ||H_k||]_k stacking the unit-norm
    columns of station i in every H_k (its share of the coupling columns of (5.19))."""
    n, m, q = d.part[i]
    H = np.zeros((0, n))
    if coupling:
        cols = [h[:, d.sx[i]] / max(np.linalg.norm(h, 2), 1e-300) for h in d.Hc
                if h.shape[0]]
        H = dc.compress_rows(np.vstack(cols)) if cols else H
    return _Data([d.A[i]], [d.B[i]], [d.C[i]], [d.U[i]], [wfac * d.W[i]], [d.t[i]],
                 [H], d.pattern[d.su[i], d.sy[i]], [d.qc_kind[i]],
                 (d.part[i],), (slice(0, n),), (slice(0, m),), (slice(0, q),))


def _warm_start(M, ds, mode, alpha, gain_bounds, margin, par, Lidx, QCidx, per):
    """A strictly feasible start for the barrier from the stations alone.

    Each station's LMI with H = 0 and its "I" term W_i taken 10 times (a small
    Clarabel problem; every scenario of the station at once) gives Q_i, Q_C,i, L_i
    with Psi_i <= -9 W_i; the gamma_k are then raised (x4 at a time) until the
    coupling columns Q_D H_k' fit, which they do for large gamma_k since
    Psi + sum_k Q_D H_k' H_k Q_D / gamma_k < 0 as gamma_k grows (eq. 5.19). A station
    whose local problem fails keeps the default start (phase 1 then starts there).
    """
    N = len(ds[0].part)
    opts = dc.resolve_solver(None)[1]
    for i in range(N):
        if len(ds) == 1 and _analytic_start(M, ds[0], i, mode, par, Lidx, QCidx, per):
            continue
        loc = [_station_data(d, i, 10.0, coupling=True) for d in ds]
        b, info = _solve_lmi(loc if len(loc) > 1 else loc[0], mode=mode, alpha=alpha,
                             xi_min=None, gain_bounds=gain_bounds, margin=10 * margin,
                             name="CLARABEL", opts=opts)
        if info["status"] not in dc.OK_STATUSES:
            continue
        if (i, i) in Lidx:
            key = (0, 0)
            val = b.Ld[key].value if mode == "state" else b.LC[key].value
            _set_start(M, Lidx[(i, i)], np.asarray(val, float))
        if QCidx[i] is not None and b.QC and b.QC[0] is not None:
            _set_start(M, QCidx[i], dc.sym(np.asarray(b.QC[0].value, float)))
        Q0, V2, _ = par[i]
        Ui = loc[0].U[0]
        Qc = None if not b.QC or b.QC[0] is None else np.asarray(b.QC[0].value, float)
        for s, (Sidx, _) in enumerate(per):
            Qo = np.asarray(b.Qi_s[s][0].value, float)
            if mode == "output" and Qc is not None:
                Qo = Qo - Ui @ Qc @ Ui.T          # Q_O^s = Q_i^s - U_i Q_C,i U_i'
            _set_start(M, Sidx[i], dc.sym(V2.T @ (dc.sym(Qo) - Q0) @ V2))
    n_state = sum(p[0] for p in ds[0].part)
    for s, (Sidx, gam) in enumerate(per):
        act = [g for g in gam if g is not None]
        blk = [b_ for b_ in M.blocks if b_.name == f"LMI (5.19){s}"][0].freeze()
        G = blk.value(np.array(M.start))
        lam = dc.min_eig(G[:n_state, :n_state])
        if lam <= 0 or not act:
            continue          # Psi itself is not negative: no gamma helps
        # gamma_k - margin >= 2 N ||R_k||^2 / lam (R_k the coupling columns of H_k)
        # makes -Psi - sum_k R_k R_k' / (gamma_k - margin) >= lam / 2 > 0
        o = n_state
        hk = [g is not None for g in gam]
        sizes = [ds[0].Hc[j].shape[0] for j in range(N) if hk[j]]
        for (k, _g2), h in zip(act, sizes):
            Rk = G[:n_state, o:o + h]
            need = 2.0 * len(act) * float(np.linalg.norm(Rk, 2)) ** 2 / lam + 2 * margin
            M.start[k] = min(max(M.start[k], need), 0.5 * (M.upper[k] + M.start[k]))
            o += h


def _analytic_start(M, d, i, mode, par, Lidx, QCidx, per) -> bool:
    """Station i's start from a local gain: F_i minimising the spectral abscissa of
    A_i + B_i F_i C_i, Q the solution of A_cl Q + Q A_cl' + W_i = 0 (or Q = I where
    A_cl + A_cl' < 0), Q_D,i = c Q with c (A_cl Q + Q A_cl') <= -2 W_i. It fits the
    clustering (5.15) when U_i = r Q C_i' (as for ``U="local"``, or with U = C_D' in
    the coordinates of :func:`local_coordinates`): then
    Q_C = (c / r - 1) / (r C Q C'), Q_O = c Q - U Q_C U', L_C = c F / r. Single
    output, output mode only; returns False where it does not apply."""
    import scipy.linalg as sla_
    n, m, q = d.part[i]
    if mode != "output" or q != 1 or m == 0 or (i, i) not in Lidx or \
            any(key[0] == i and key != (i, i) for key in Lidx):
        return False
    A, B, C, U = d.A[i], d.B[i], d.C[i], d.U[i]
    F, ab = _local_abscissa_gain(A, B, C)
    if not ab < 0:
        return False
    Acl = A + B @ F @ C
    for Q in (dc.sym(sla_.solve_continuous_lyapunov(Acl, -d.W[i])), np.eye(n)):
        v = Q @ C.T
        r = float((v.T @ U).item() / (v.T @ v).item())
        Nq = -dc.sym(Acl @ Q + Q @ Acl.T)
        if r > 0 and np.linalg.norm(U - r * v) <= 1e-3 * np.linalg.norm(U) and \
                dc.min_eig(Nq) > 0:
            break
    else:
        return False
    # c N >= 2 W makes Psi_i = -c N + W <= -W; c >= r keeps Q_O > 0
    c = max(2.0 * dc.max_eig(d.W[i]) / dc.min_eig(Nq), 2.0 * r)
    S = float((C @ Q @ C.T).item())
    Qc = np.array([[(c / r - 1.0) / (r * S)]])
    if QCidx[i] is None and abs(Qc[0, 0]) > 0:
        return False
    Qo = c * Q - U @ Qc @ U.T
    Q0, V2, _ = par[i]
    _set_start(M, Lidx[(i, i)], c * F / r)
    if QCidx[i] is not None:
        _set_start(M, QCidx[i], Qc)
    for Sidx, _ in per:
        _set_start(M, Sidx[i], dc.sym(V2.T @ (dc.sym(Qo) - Q0) @ V2))
    return True


def _set_start(M, idx: np.ndarray, val: np.ndarray) -> None:
    ok = idx >= 0
    for k, v in zip(idx[ok].ravel(), val[ok].ravel()):
        M.start[int(k)] = float(v)
