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

Norms for certificates are computed without any LMI, by :mod:`pssynth.synthesis.norms`
(H-infinity by SLICOT AB13DD with the Hamiltonian iteration as fallback, H2 from the
observability Gramian, eqs. 5.69-5.70).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from pssynth.errors import SynthesisInputError
from pssynth.synthesis._smalllmi import LMIBlock, min_eig
from pssynth.synthesis.norms import eig_left_right, hinf_norm, hinf_peak, spectral_abscissa
from pssynth.synthesis.plant import GeneralizedPlant

__all__ = ["StaticLoop", "brl_matrix", "brl_are", "brl_certificate", "lyap_shift_P"]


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
        hinf = hinf_norm((A + alpha * np.eye(n), B, C, D))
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

    def sigma_grad(self, K, w: float, w_cols=None, shift: float = 0.0):
        """sigma_max(T_zw(j w)) of the loop closed by K and its gradient dsigma/dK.

        T is taken with A_cl + shift I (``shift`` > 0 for a decay-shifted norm). The
        gradient of a simple largest singular value, with u, v its singular vectors:
        dsigma/dK_rc = Re(conj(a_r) b_c), a = L(jw)^H u, b = R(jw) v,
        L = D_zu + C_cl (jwI - A_cl)^-1 B_u, R = C_y (jwI - A_cl)^-1 B_cl + D_yw; at
        w = inf the feedthrough's (L = D_zu, R = D_yw). Returns (sigma, gradient as a
        nu x ny matrix)."""
        A, B, C, D = self.closed(K, w_cols)
        Dyw = self.Dyw if w_cols is None else self.Dyw[:, w_cols]
        if np.isfinite(w):
            n = A.shape[0]
            R = np.linalg.solve(1j * w * np.eye(n) - A - shift * np.eye(n),
                                np.hstack([B, self.Bu]))
            RB, RBu = R[:, :B.shape[1]], R[:, B.shape[1]:]
            T, L, Rr = C @ RB + D, self.Dzu + C @ RBu, self.Cy @ RB + Dyw
        else:
            T, L, Rr = D, self.Dzu, Dyw
        U, S, Vh = np.linalg.svd(T)
        a = L.conj().T @ U[:, 0]
        b = Rr @ Vh[0].conj()
        return float(S[0]), np.real(np.outer(a.conj(), b))

    def hinf_grad(self, K, w_cols=None, shift: float = 0.0):
        """||T_zw||_inf (with A_cl + shift I), its peak frequency and its gradient in K
        (:meth:`sigma_grad` at the peak; the gradient is None for an unstable loop).
        Returns ``(norm, peak frequency, gradient)``."""
        A, B, C, D = self.closed(K, w_cols)
        h, w = hinf_peak((A + shift * np.eye(A.shape[0]), B, C, D))
        if not np.isfinite(h):
            return h, w, None
        return h, w, self.sigma_grad(K, w, w_cols, shift)[1]

    def eig_sensitivities(self, K):
        """Eigenvalues of A_cl = A + Bu K Cy and their first-order sensitivities.

        Returns ``(lam, a, b)`` with d lam_k / d K_rc = a[k, r] * b[c, k],
        a = W^H Bu and b = Cy V for right eigenvectors V and left eigenvectors W
        normalised to w_k^H v_k = 1 (:func:`~pssynth.synthesis.norms.eig_left_right`).
        """
        lam, W, V = eig_left_right(self.closed(K)[0])
        return lam, W.conj().T @ self.Bu, self.Cy @ V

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
