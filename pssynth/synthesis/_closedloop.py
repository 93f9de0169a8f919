"""Closed loops of a static gain on an augmented plant, independent norms, and the
bounded-real-lemma P-step and K-step shared by Algorithms IV-VI (private).

Both the structure-constrained design (Section 5.4) and the homotopy (Section 5.5)
reduce to a *static* gain K on an augmented plant::

    x' = A x + Bw w + Bu u,   z = Cz x + Dzw w + Dzu u,   y = Cy x + Dyw w,   u = K y

(the fixed filter states, resp. the controller states, are part of x). The closed loop
is (A + Bu K Cy, Bw + Bu K Dyw, Cz + Dzu K Cy, Dzw + Dzu K Dyw).

The bounded real lemma is used in the scaled form::

    Phi(K, P) = [[A'P + P A + 2 alpha P, P B, C'],
                 [B'P,                  -gw I, D'],
                 [C,                     D,   -gz I]]  < 0

which certifies ||T||_inf < sqrt(gw * gz) with A + alpha I stable. Algorithm IV/V uses
gw = gamma^2, gz = 1 (then P >= the observability Gramian and tr(B0'P B0) bounds the
squared H2 norm, eq. 5.71); Algorithm VI uses gw = gz = gamma (the symmetric form of
``docs/algorithms.md``, "Algorithm VI"). With P fixed, Phi is affine in K:
Phi = Phi0(P) + sym(U(P)' K V), U = [Bu'P, 0, Dzu'], V = [Cy, Dyw, 0].

Norms for certificates are computed without any LMI: H-infinity by SLICOT AB13DD
(through slycot) with a Hamiltonian-bisection fallback, H2 from the observability
Gramian (eqs. 5.69-5.70).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from pssynth.errors import SynthesisInputError
from pssynth.synthesis._smalllmi import LMIBlock, min_eig
from pssynth.synthesis.plant import GeneralizedPlant

__all__ = ["StaticLoop", "hinf_norm", "h2_norm", "spectral_abscissa", "brl_matrix",
           "brl_are", "brl_certificate", "lyap_shift_P"]


def require_decentralized_plant(gplant) -> None:
    """The input checks shared by the decentralized generalized-plant designs
    (Algorithms IV-V and VI): a GeneralizedPlant with a partition and D22 = 0."""
    if not isinstance(gplant, GeneralizedPlant):
        raise SynthesisInputError("gplant: expected a GeneralizedPlant, got "
                                  f"{type(gplant).__name__}", field="gplant",
                                  expected="GeneralizedPlant", got=type(gplant).__name__)
    if gplant.partition is None:
        raise SynthesisInputError("gplant.partition: expected ((n_i, m_i, p_i), ...) for "
                                  "a decentralized design, got None",
                                  field="partition", expected="partition", got=None)
    if np.any(gplant.D22 != 0):
        raise SynthesisInputError("D22: expected 0 (strictly proper measurement path); "
                                  "absorb D22 into the plant first", field="D22",
                                  expected="zero", got="nonzero")


def spectral_abscissa(A: np.ndarray) -> float:
    """max Re(eig(A)) (``-inf`` for an empty matrix)."""
    if A.size == 0:
        return -np.inf
    return float(np.max(np.linalg.eigvals(A).real))


def _hinf_bisection(A, B, C, D, rtol=1e-9):
    """||C (sI-A)^-1 B + D||_inf of a stable system by Hamiltonian bisection."""
    def has_imag_eig(g):
        R = g * g * np.eye(B.shape[1]) - D.T @ D
        Ri = np.linalg.inv(R)
        Ah = A + B @ Ri @ D.T @ C
        Hm = np.block([[Ah, B @ Ri @ B.T],
                       [-C.T @ (np.eye(C.shape[0]) + D @ Ri @ D.T) @ C, -Ah.T]])
        ev = np.linalg.eigvals(Hm)
        return np.any(np.abs(ev.real) < 1e-8 * max(1.0, np.max(np.abs(ev))))
    w = np.r_[0.0, np.logspace(-3, 4, 200)]
    lo = max(np.linalg.norm(C @ np.linalg.solve(1j * wk * np.eye(A.shape[0]) - A, B) + D, 2)
             for wk in w)
    lo = max(lo, np.linalg.norm(D, 2)) + 1e-300
    hi = 2 * lo + 1.0
    while has_imag_eig(hi):
        hi *= 2
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if has_imag_eig(mid):
            lo = mid
        else:
            hi = mid
    return hi


def hinf_norm(A, B, C, D) -> float:
    """Independent H-infinity norm of (A, B, C, D); ``inf`` if A is not Hurwitz.

    Uses SLICOT AB13DD through slycot (with equilibration); falls back to a Hamiltonian
    bisection when slycot is missing or fails.
    """
    A, B, C, D = (np.atleast_2d(np.asarray(v, float)) for v in (A, B, C, D))
    n = A.shape[0]
    if n and spectral_abscissa(A) >= 0:
        return float("inf")
    if B.shape[1] == 0 or C.shape[0] == 0:
        return 0.0
    if n == 0:
        return float(np.linalg.norm(D, 2))
    try:
        from slycot import ab13dd
        g, _ = ab13dd("C", "I", "S", "D", n, B.shape[1], C.shape[0], A, np.eye(n), B, C,
                      D, 1e-10)
        return float(g)
    except Exception:  # slycot missing or AB13DD failure: independent fallback
        return float(_hinf_bisection(A, B, C, D))


def h2_norm(A, B, C, D=None) -> float:
    """H2 norm from the observability Gramian, ``sqrt(tr(B' L B))`` (eqs. 5.69-5.70).

    ``inf`` if A is not Hurwitz or the feedthrough D is nonzero.
    """
    A, B, C = (np.atleast_2d(np.asarray(v, float)) for v in (A, B, C))
    if D is not None and np.size(D) and np.max(np.abs(D)) > 1e-12:
        return float("inf")
    if A.shape[0] == 0:
        return 0.0
    if spectral_abscissa(A) >= 0:
        return float("inf")
    L = sla.solve_continuous_lyapunov(A.T, -C.T @ C)
    return float(np.sqrt(max(np.trace(B.T @ L @ B), 0.0)))


def brl_matrix(A, B, C, D, P, gw, gz, alpha=0.0) -> np.ndarray:
    """The bounded-real-lemma matrix Phi of the module docstring."""
    nw, nz = B.shape[1], C.shape[0]
    M11 = A.T @ P + P @ A + 2 * alpha * P
    Phi = np.block([[M11, P @ B, C.T],
                    [B.T @ P, -gw * np.eye(nw), D.T],
                    [C, D, -gz * np.eye(nz)]])
    return 0.5 * (Phi + Phi.T)


def brl_are(A, B, C, D, gw, gz, alpha=0.0, eps=1e-7):
    """The least P > 0 with Phi(P) < 0, from the bounded-real Riccati equation.

    Solves ``A'P + PA + 2aP + C'C/gz + eps*s*I + (PB + C'D/gz) R^-1 (B'P + D'C/gz) = 0``,
    ``R = gw I - D'D/gz``, for its stabilising solution (``s`` scales eps to the data).
    That solution is the least element of the Riccati inequality's solution set, so it
    also gives the smallest H2 bound ``tr(B0' P B0)`` for a fixed controller. Returns
    ``None`` if ``R`` is not positive definite, the Hamiltonian has imaginary-axis
    eigenvalues (norm >= sqrt(gw gz) or A + aI not Hurwitz) or the solution is not
    positive definite.
    """
    n = A.shape[0]
    if n == 0:
        return np.zeros((0, 0))
    R = gw * np.eye(B.shape[1]) - D.T @ D / gz
    if B.shape[1] and min_eig(R) <= 0:
        return None
    if spectral_abscissa(A + alpha * np.eye(n)) >= 0:
        return None
    scale = max(1.0, np.linalg.norm(C, 2) ** 2 / gz)
    Q = C.T @ C / gz + eps * scale * np.eye(n)
    S = C.T @ D / gz
    try:
        if B.shape[1] == 0:
            X = -sla.solve_continuous_lyapunov((A + alpha * np.eye(n)).T, -Q)
        else:
            X = sla.solve_continuous_are(A + alpha * np.eye(n), B, -Q, R, s=-S)
    except (np.linalg.LinAlgError, ValueError):
        return None
    P = -0.5 * (X + X.T)
    if not np.all(np.isfinite(P)) or min_eig(P) <= 0:
        return None
    if B.shape[1]:
        Acl = A + alpha * np.eye(n) + B @ np.linalg.solve(R, B.T @ P + S.T)
        if spectral_abscissa(Acl) >= -1e-9:
            return None
    if min_eig(-brl_matrix(A, B, C, D, P, gw, gz, alpha)) <= 0:
        return None
    return P


def brl_certificate(A, B, C, D, gw, gz, alpha=0.0, hinf=None, levels=(0.25, 0.5, 0.75),
                    eps_list=(1e-6, 1e-3, 1e-1, 1e-9), balance: bool = True):
    """A P with a clear margin for Phi(P) < 0, and that margin (both from AREs).

    The ARE is solved at intermediate levels between the closed loop's own norm
    (``hinf``, computed if not given) and the target sqrt(gw gz), and with a few values
    of the strictness term; the P with the most negative ``max eig(Phi)`` relative to
    ``1 + ||P||`` wins. Returns ``(P, max_eig)`` or ``(None, inf)``. The smallest
    strictness term (1e-9) is for loops with a direction the channel hardly sees
    (cond(P) ~ 1e14, measured on multi-scenario PSS designs), where the larger terms
    leave the Riccati equation without a stabilising solution.
    """
    n = A.shape[0]
    if hinf is None:
        hinf = hinf_norm(A + alpha * np.eye(n), B, C, D)
    target = np.sqrt(gw * gz)
    if not np.isfinite(hinf) or hinf >= target:
        return None, float("inf")
    best, best_score, best_eig = None, -np.inf, float("inf")
    for f in levels:
        g = hinf + f * (target - hinf)
        for eps in eps_list:
            P = brl_are(A, B, C, D, gw * g / target, gz * g / target, alpha, eps=eps)
            if P is None:
                continue
            e = -min_eig(-brl_matrix(A, B, C, D, P, gw, gz, alpha))
            score = -e / (1.0 + np.linalg.norm(P, 2))
            if e < 0 and score > best_score:
                best, best_score, best_eig = P, score, e
    if best is None and balance and n:
        # badly scaled loops (||C|| ~ 1e3 next to states of size 1e-3, measured on
        # two-stage multi-scenario PSS designs): the same test in balanced coordinates
        # x~ = S^-1 x (a diagonal similarity, exact), P = S^-T P~ S^-1; the margin
        # returned is that of the balanced LMI, congruent to the original one
        _, (sc, _) = sla.matrix_balance(A, permute=False, separate=True)
        if not np.allclose(sc, 1.0):
            Si = 1.0 / sc
            Pb, eb = brl_certificate(Si[:, None] * A * sc[None, :], Si[:, None] * B,
                                     C * sc[None, :], D, gw, gz, alpha, hinf=hinf,
                                     levels=levels, eps_list=eps_list, balance=False)
            if Pb is not None:
                return (Si[:, None] * Pb * Si[None, :]), eb
    return best, best_eig


def lyap_shift_P(A, shift):
    """P > 0 with (A - shift I)'P + P(A - shift I) = -I (A - shift I Hurwitz)."""
    n = A.shape[0]
    As = A - shift * np.eye(n)
    P = sla.solve_continuous_lyapunov(As.T, -np.eye(n))
    return 0.5 * (P + P.T)


@dataclass(frozen=True)
class StaticLoop:
    """An augmented plant closed by a static gain u = K y (see module docstring)."""

    A: np.ndarray
    Bw: np.ndarray
    Bu: np.ndarray
    Cz: np.ndarray
    Dzw: np.ndarray
    Dzu: np.ndarray
    Cy: np.ndarray
    Dyw: np.ndarray

    @property
    def n(self):
        return self.A.shape[0]

    @property
    def nu(self):
        return self.Bu.shape[1]

    @property
    def ny(self):
        return self.Cy.shape[0]

    def closed(self, K, w_cols=None):
        """(A_cl, B_cl, C_cl, D_cl) for u = K y; ``w_cols`` selects disturbance columns."""
        K = np.asarray(K, float)
        Bw, Dzw, Dyw = self.Bw, self.Dzw, self.Dyw
        if w_cols is not None:
            Bw, Dzw, Dyw = Bw[:, w_cols], Dzw[:, w_cols], Dyw[:, w_cols]
        return (self.A + self.Bu @ K @ self.Cy, Bw + self.Bu @ K @ Dyw,
                self.Cz + self.Dzu @ K @ self.Cy, Dzw + self.Dzu @ K @ Dyw)

    def brl_UV(self, P, w_cols):
        """U(P) and V of Phi = Phi0 + sym(U' K V) for the disturbance columns w_cols."""
        nw = len(range(self.Bw.shape[1])[w_cols]) if isinstance(w_cols, slice) else len(w_cols)
        nz = self.Cz.shape[0]
        U = np.hstack([self.Bu.T @ P, np.zeros((self.nu, nw)), self.Dzu.T])
        V = np.hstack([self.Cy, self.Dyw[:, w_cols], np.zeros((self.ny, nz))])
        return U, V

    def brl_block(self, P, K_const, entries, w_cols, gw, gz, alpha=0.0, margin=0.0,
                  name="brl", gw_index=None, t_index=None):
        """The LMI block ``-Phi(K(x), P) - margin I (+ t I) > 0`` for the K-step.

        Parameters
        ----------
        P : (n, n) array
            Fixed Lyapunov matrix.
        K_const : (nu, ny) array
            Constant part of K.
        entries : sequence of (row, col, var_index, coef)
            K[row, col] += coef * x[var_index].
        w_cols : slice or index array
            Disturbance columns of this H-infinity channel.
        gw, gz : float
            BRL weights (ignored for gw if ``gw_index`` makes gw a variable x[gw_index]).
        gw_index : int, optional
            Variable index of gw (for least-gamma steps); then gw enters with +I in the
            w block of -Phi.
        t_index : int, optional
            Variable index of a relaxation t: the block is ``-Phi - margin I + t I``.
        """
        A, B, C, D = self.closed(K_const, w_cols)
        Phi0 = brl_matrix(A, B, C, D, P, 0.0 if gw_index is not None else gw, gz, alpha)
        s = Phi0.shape[0]
        blk = LMIBlock(-Phi0 - margin * np.eye(s), name=name)
        U, V = self.brl_UV(P, w_cols)
        for (a, b, idx, coef) in entries:
            blk.add_rank2(idx, -coef * U[a], V[b])
        nx, nw = A.shape[0], B.shape[1]
        if gw_index is not None:
            E = np.zeros((s, s))
            E[nx:nx + nw, nx:nx + nw] = np.eye(nw)
            blk.add_dense(gw_index, E)
        if t_index is not None:
            blk.add_dense(t_index, np.eye(s))
        return blk
