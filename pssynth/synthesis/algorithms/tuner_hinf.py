"""The H-infinity term of the tuner: the norm of a performance channel w -> z of the
decentralized closed loop and its exact gradient in the local controller parameters.

One scenario's plant with performance channels (the generalized plant of Sec. 5.4,
eqs. 5.53-5.55, restricted to fixed local controllers u_i = K_i(s; p_i) y_i)::

    x' = A x + B1 w + B u,     z = C1 x + D11 w + D12 u,     y = C x + D21 w,

closed with the block-diagonal controller (A_K, B_K, C_K, D_K) (``tuner._assemble``; the loop is
formed by :func:`pssynth.synthesis.certify.closed_loop`)::

    A_cl = [[A + B D_K C, B C_K], [B_K C, A_K]],   B_cl = [[B1 + B D_K D21], [B_K D21]],
    C_cl = [C1 + D12 D_K C, D12 C_K],              D_cl = D11 + D12 D_K D21.

At the peak frequency w0 of ||T_zw||_inf (AB13DD through :func:`norms.hinf_peak`), with
R = (j w0 I - A_cl)^-1 and the leading singular triplet T(j w0) v = s u, a simple
largest singular value has the derivative ds = Re(u* dT v) (the peak frequency moves
too, but d s / d w = 0 there), and

    u* dT v = u* dC_cl X + Y dA_cl X + Y dB_cl v + u* dD_cl v,   X = R B_cl v,
    Y = u* C_cl R.

The closed-loop derivatives of station i's parameters enter only through its block of
(A_K, B_K, C_K, D_K); with b_i = Y_x B_i + u* D12_i (a row) and c_i = C_i X_x + D21_i v
(a column), the derivative is

    Re( b_i dD_i c_i + b_i dC_i X_i + Y_i dB_i c_i + Y_i dA_i X_i ),

the same contraction as the eigenvalue sensitivities of the damping terms. Plain
matrices only; never imports the power-system side.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from pssynth.errors import SynthesisInputError
from pssynth.synthesis.certify import closed_loop
from pssynth.synthesis.norms import hinf_norm_verified, hinf_peak
from pssynth.synthesis.plant import GeneralizedPlant
from pssynth.synthesis.results import StateSpaceController

__all__ = ["Performance", "closed_loop_performance", "hinf_value_grad",
           "worst_hinf_verified"]


@dataclass(frozen=True, eq=False)
class Performance:
    """The performance channel w -> z of one scenario plant (B1, C1, D11, D12, D21).

    Shapes: B1 (n, nw), C1 (nz, n), D11 (nz, nw), D12 (nz, nu), D21 (ny, nw), with n,
    nu, ny the plant's states, station inputs and station outputs.
    """

    B1: np.ndarray
    C1: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray

    @classmethod
    def checked(cls, perf, n: int, nu: int, ny: int, where: str) -> "Performance":
        """``perf`` (a Performance or a 5-tuple) as float arrays, shapes checked."""
        mats = (perf.B1, perf.C1, perf.D11, perf.D12, perf.D21) \
            if isinstance(perf, Performance) else tuple(perf)
        if len(mats) != 5:
            raise SynthesisInputError(f"{where}: expected (B1, C1, D11, D12, D21), got "
                                      f"{len(mats)} matrices", field=where,
                                      expected="5 matrices", got=len(mats))
        B1, C1, D11, D12, D21 = (np.atleast_2d(np.asarray(M, float)) for M in mats)
        nw, nz = B1.shape[1], C1.shape[0]
        want = {"B1": (n, nw), "C1": (nz, n), "D11": (nz, nw), "D12": (nz, nu),
                "D21": (ny, nw)}
        got = {"B1": B1.shape, "C1": C1.shape, "D11": D11.shape, "D12": D12.shape,
               "D21": D21.shape}
        bad = {k: got[k] for k in want if got[k] != want[k]}
        if bad:
            raise SynthesisInputError(
                f"{where}: expected shapes {want} for n = {n}, {nu} station inputs, {ny} "
                f"station outputs, got {got}", field=where, expected=want, got=got)
        if not all(np.all(np.isfinite(M)) for M in (B1, C1, D11, D12, D21)):
            raise SynthesisInputError(f"{where}: non-finite entries", field=where,
                                      expected="finite", got="nan/inf")
        return cls(B1, C1, D11, D12, D21)


def closed_loop_performance(plant, perf: Performance, K):
    """(A_cl, B_cl, C_cl, D_cl) of w -> z with the assembled controller ``K`` (module
    docstring), formed by the package's closed-loop builder :func:`certify.closed_loop`
    on the generalized plant (A, [B1 B], [C1; C], [[D11 D12], [D21 0]])."""
    A, B, C = plant[:3]
    g = GeneralizedPlant(A=A, B1=perf.B1, B2=B, C1=perf.C1, C2=C, D11=perf.D11,
                         D12=perf.D12, D21=perf.D21)
    return closed_loop(g, StateSpaceController(*K))


def hinf_value_grad(plant, perf: Performance, structure, K, derivs,
                    gradient: bool = True):
    """||T_zw||_inf of one scenario and its exact gradient in p (flattened station by
    station; module docstring).

    ``derivs`` is ``tuner._realization_derivs(structure, P)``. Returns (norm, gradient
    or None); the norm is ``inf`` (gradient None) for an unstable closed loop.
    """
    sysm = closed_loop_performance(plant, perf, K)
    h, w0 = hinf_peak(sysm)
    if not np.isfinite(h) or not gradient:
        return float(h), None
    Acl, Bcl, Ccl, Dcl = sysm
    N = Acl.shape[0]
    if np.isfinite(w0):
        M = 1j * float(w0) * np.eye(N) - Acl
        with warnings.catch_warnings():
            # a trial point with a closed-loop pole within round-off of j w0 (met on
            # two-area-weak in a random start, rcond 1e-17..1e-21): the solve is
            # ill-conditioned there by nature; the norm is AB13DD's, and the result is
            # checked again independently
            warnings.simplefilter("ignore", sla.LinAlgWarning)
            RB = sla.solve(M, Bcl.astype(complex))
        T = Ccl @ RB + Dcl
    else:                                   # the supremum is the feedthrough's
        M, RB, T = None, None, Dcl.astype(complex)
    U, s, Vh = np.linalg.svd(T)
    u, v = U[:, 0], Vh[0].conj()
    if M is not None:
        X = RB @ v
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sla.LinAlgWarning)
            Y = sla.solve(M.T, Ccl.T @ u.conj())      # Y^T = R^T C_cl^T conj(u)
    else:
        X = Y = np.zeros(N, complex)
    A, B, C = plant[:3]
    n = A.shape[0]
    ni, no, m_i, npar = structure.n_in, structure.n_out, structure.order, \
        structure.n_params
    g = np.zeros(len(derivs) * npar)
    for i, (dA, dB, dC, dD) in enumerate(derivs):
        cols, rows = slice(i * no, (i + 1) * no), slice(i * ni, (i + 1) * ni)
        b = Y[:n] @ B[:, cols] + u.conj() @ perf.D12[:, cols]          # (no,)
        c = C[rows] @ X[:n] + perf.D21[rows] @ v                        # (ni,)
        d = np.einsum("o,joi,i->j", b, dD, c)
        if m_i:
            Xi, Yi = X[n + i * m_i:n + (i + 1) * m_i], Y[n + i * m_i:n + (i + 1) * m_i]
            d = d + np.einsum("o,jom,m->j", b, dC, Xi) \
                + np.einsum("m,jmi,i->j", Yi, dB, c) \
                + np.einsum("m,jml,l->j", Yi, dA, Xi)
        g[i * npar:(i + 1) * npar] = d.real
    return float(h), g


def worst_hinf_verified(plants, perfs, K) -> tuple[float, list[float]]:
    """Independent check: the worst-case and per-scenario ||T_zw||_inf as the larger of
    AB13DD's and the Hamiltonian iteration's value (:func:`norms.hinf_norm_verified`)."""
    per = [float(hinf_norm_verified(closed_loop_performance(pl, pf, K)))
           for pl, pf in zip(plants, perfs)]
    return (max(per) if per else float("nan")), per


#: Relative excess counted for a scenario whose closed loop is unstable (norm infinite).
UNSTABLE_EXCESS = 1.0e3


@dataclass(frozen=True, eq=False)
class HinfTerm:
    """The tuner's H-infinity term: the bound ``gamma`` on every scenario's
    ||T_zw||_inf (None: reported, not imposed), enforced as an exact penalty
    ``weight * sum_s max(0, h_s / gamma - 1)`` in the smooth stages and as the
    constraints ``1 - h_s / gamma >= 0`` in the epigraph SQP."""

    perfs: tuple
    gamma: float | None
    weight: float = 1.0

    def values(self, plants, structure, P, K, derivs=None):
        """Per scenario (norm, gradient or None); ``derivs`` None: norms only."""
        out = []
        for pl, pf in zip(plants, self.perfs):
            out.append(hinf_value_grad(pl, pf, structure, K, derivs,
                                       gradient=derivs is not None))
        return out

    def penalty(self, plants, structure, P, K, derivs=None):
        """(penalty, its gradient in p or None)."""
        if self.gamma is None:
            return 0.0, (np.zeros(P.size) if derivs is not None else None)
        pen, grad = 0.0, (np.zeros(P.size) if derivs is not None else None)
        for h, g in self.values(plants, structure, P, K, derivs):
            if not np.isfinite(h):
                # an unstable loop: the norm grows without bound on the way there, so
                # the far side must not look better (a constant, no gradient)
                pen += self.weight * UNSTABLE_EXCESS
                continue
            excess = h / self.gamma - 1.0
            if excess > 0:
                pen += self.weight * excess
                if grad is not None:
                    grad += (self.weight / self.gamma) * g
        return pen, grad
