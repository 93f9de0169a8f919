"""Decentralized plants whose B and C are not block diagonal (off-block couplings).

A :class:`CoupledPlant` is the plant of eqs. (5.1)-(5.2) with general input and output
matrices split by station::

    x' = A x + (B_D + B_off) u,   y = (C_D + C_off) x,   u_i = K_i y~_i  (decentralized),

B_off: station j's input driving station i's states (j != i), C_off: station i's output
seeing station j's states. With a decentralized controller the couplings B_D K C_off and
B_off K C depend on the gains; they are moved into the interconnection of Algorithms I
and II-III and bounded a priori with a bound kappa_i on the gain of each local
controller (``gain_max``), which the designs then impose as an LMI and the certificate
checks on the returned gains. The derivation is in ``docs/algorithms.md``, "Off-block
input and output couplings".

Everything is written on the extended state x~ = [x_1; x_c1; ...; x_N; x_cN] of eqs.
(5.26)-(5.28) (controller orders n_ci; n_ci = 0 everywhere is Algorithm I).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from pssynth.errors import SynthesisInputError
from pssynth.synthesis.plant import (GeneralizedPlant, InterconnectedPlant,
                                     PartitionedSizes, _offsets, _psd_sqrt_rows, as_matrix,
                                     check_dt)

__all__ = ["CoupledPlant", "cover_ratio", "gain_max_vector", "hinf_message",
           "interconnection_hinf"]


#: largest closed loop (states) whose interconnection gain the designs compute (its
#: cost, one core: 3 s at 192 states, 26 s at 400)
INTERCONNECTION_HINF_MAX_N = 200


def interconnection_hinf(Ad: np.ndarray, H: Sequence[np.ndarray]) -> float | None:
    """||H (sI - A_cl,D)^-1||_inf (``norms.hinf_norm_verified``), H = [H_1; ...; H_N]:
    the gain from the interconnection inputs h to H x of the decentralized closed loop
    A_cl,D. By small gain the loop is stable for every interconnection h = Delta(H x)
    with ||Delta||_inf < 1 / this; the LMI (5.19) / BMI (5.35) prove
    ||diag(xi_i) H (sI - A_cl,D)^-1||_inf < 1 (bounded-real lemma), so
    min_i xi_i <= 1 / this. None when H = 0, A_cl,D is not stable, the loop has more
    than :data:`INTERCONNECTION_HINF_MAX_N` states, or the norm routine fails."""
    from pssynth.synthesis.norms import hinf_norm_verified
    rows = [np.asarray(h) for h in H if np.asarray(h).shape[0]]
    n = Ad.shape[0]
    if not rows or n > INTERCONNECTION_HINF_MAX_N or not \
            np.max(np.linalg.eigvals(Ad).real) < 0:
        return None
    Hs = np.vstack(rows)
    try:
        return float(hinf_norm_verified((Ad, np.eye(n), Hs, np.zeros((Hs.shape[0], n)))))
    except Exception:  # noqa: BLE001 - a report, never a reason to fail a design
        return None


def hinf_message(bounds: dict) -> str:
    """"; ||T_wz||_inf = ..." for a result's message when ``bounds`` has the norm."""
    v = bounds.get("hinf_norm")
    return "" if v is None else f"; closed-loop ||T_wz||_inf = {v:.6g}"


def gain_max_vector(gain_max, N: int) -> np.ndarray | None:
    """``gain_max`` as N positive finite values (a scalar is repeated), or None."""
    if gain_max is None:
        return None
    v = np.atleast_1d(np.asarray(gain_max, dtype=float)).ravel()
    if v.size == 1:
        v = np.full(N, float(v[0]))
    if v.shape != (N,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise SynthesisInputError(
            f"gain_max: expected a positive finite scalar or {N} such values (a bound on "
            f"||K_i||_2 per station), got {gain_max!r}", field="gain_max",
            expected=f"> 0, scalar or ({N},)", got=gain_max)
    return v


def cover_ratio(rows: np.ndarray, H: np.ndarray) -> float:
    """max_x ||R x|| / ||H x|| (0 for R = 0, ``inf`` if R x != 0 somewhere H x = 0).

    The least xi for which ||R x|| <= xi ||H x|| for every x: with the actual coupling
    rows R = M_eff,i of a closed loop, xi_i >= this ratio means the LMI's bound (5.2)
    covers the actual interconnection.
    """
    import scipy.linalg as sla
    R, H = np.atleast_2d(rows), np.atleast_2d(H)
    scale = float(np.linalg.norm(R, 2)) if R.size else 0.0
    if scale == 0.0:
        return 0.0
    Hc = _psd_sqrt_rows(H.T @ H) if H.size else np.zeros((0, R.shape[1]))
    if Hc.shape[0] == 0:
        return float("inf")
    Nn = sla.null_space(Hc, rcond=1e-12)
    if Nn.shape[1] and np.linalg.norm(R @ Nn, 2) > 1e-9 * scale:
        return float("inf")
    return float(np.linalg.norm(R @ np.linalg.pinv(Hc), 2))


def _off_mask(shape, rows, cols) -> np.ndarray:
    mask = np.ones(shape, dtype=bool)
    for r, c in zip(rows, cols):
        mask[r, c] = False
    return mask


@dataclass(frozen=True, eq=False)
class CoupledPlant(PartitionedSizes):
    """A decentralized plant with general (not block-diagonal) B and C.

    Parameters
    ----------
    A : (n, n) array_like
        State matrix A = A_D + M.
    B : (n, m) array_like
        Input matrix; its off-block part B_off (station j's inputs driving station i's
        states) is allowed.
    C : (q, n) array_like
        Output matrix; its off-block part C_off (station i's outputs reading station j's
        states) is allowed.
    partition : sequence of (n_i, m_i, q_i)
        Per station: states, inputs, outputs.
    gain_max : float or sequence of float, optional
        kappa_i, a bound on ||K_i||_2 of each local controller (for a static design the
        output gain F_i, u_i = F_i y_i; for a dynamic one its realization
        [[A_ci, B_ci], [C_ci, D_ci]]). Required when B or C has off-block entries: the
        gain-dependent couplings are bounded with it (:meth:`extended_H`).
    H : sequence of (h_i, n) arrays, optional
        Bounding matrices of the state interconnection M alone (eq. 5.2; default the
        block rows of M).
    generalized : GeneralizedPlant, optional
        The plant's performance channels (set by :meth:`from_generalized`); the designs
        then report the closed loop's w -> z H-infinity norm.
    state_names, input_names, output_names, subsystem_names : sequence of str, optional
    dt : float, optional
        Kept for the message: Algorithms I and II-III refuse a discrete plant.

    Examples
    --------
    >>> import numpy as np
    >>> p = CoupledPlant(A=[[1.0, 0.1], [0.1, 1.0]], B=[[1.0, 0.2], [0.0, 1.0]],
    ...                  C=np.eye(2), partition=((1, 1, 1), (1, 1, 1)), gain_max=5.0)
    >>> p.B_off.tolist()
    [[0.0, 0.2], [0.0, 0.0]]
    >>> p.has_gain_couplings
    True
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    partition: tuple
    gain_max: tuple | None = None
    H: tuple | None = None
    generalized: GeneralizedPlant | None = None
    state_names: tuple = ()
    input_names: tuple = ()
    output_names: tuple = ()
    subsystem_names: tuple = ()
    dt: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "dt", check_dt(self.dt))
        B = as_matrix("B", self.B)
        C = as_matrix("C", self.C)
        part = tuple(tuple(int(v) for v in p) for p in self.partition)
        # the block-diagonal part validates A, the partition, H and the names
        zB, zC = np.array(B), np.array(C)
        base = InterconnectedPlant(
            A=self.A, B=np.zeros_like(zB), C=np.zeros_like(zC), partition=part, H=self.H,
            state_names=self.state_names, input_names=self.input_names,
            output_names=self.output_names, subsystem_names=self.subsystem_names)
        sx, su, sy = base.state_slices, base.input_slices, base.output_slices
        mB, mC = _off_mask(B.shape, sx, su), _off_mask(C.shape, sy, sx)
        for name, v in (("B_D", np.where(mB, 0.0, B)), ("C_D", np.where(mC, 0.0, C)),
                        ("B_off", np.where(mB, B, 0.0)), ("C_off", np.where(mC, C, 0.0))):
            v.setflags(write=False)
            object.__setattr__(self, "_" + name, v)
        kap = gain_max_vector(self.gain_max, base.N)
        for k, v in (("A", base.A), ("B", B), ("C", C), ("partition", base.partition),
                     ("H", base.H), ("state_names", base.state_names),
                     ("input_names", base.input_names),
                     ("output_names", base.output_names),
                     ("subsystem_names", base.subsystem_names),
                     ("gain_max", None if kap is None else tuple(kap))):
            object.__setattr__(self, k, v)
        if self.has_gain_couplings and kap is None:
            raise SynthesisInputError(
                f"gain_max: the plant has gain-dependent couplings ({self.first_coupling()})"
                "; they are bounded with a bound kappa_i on each local controller's gain "
                "||K_i||_2, so give gain_max (e.g. a few times the gain a design on the "
                "block-diagonal part needs)", field="gain_max", expected="> 0", got=None)
        object.__setattr__(self, "_base", InterconnectedPlant(
            A=base.A, B=self._B_D, C=self._C_D, partition=part,
            H=tuple(self.extended_H([0] * base.N)) if self.has_gain_couplings else base.H,
            state_names=base.state_names,
            input_names=base.input_names, output_names=base.output_names,
            subsystem_names=base.subsystem_names, dt=self.dt))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_generalized(cls, g: GeneralizedPlant, gain_max=None, *, partition=None,
                         H=None) -> "CoupledPlant":
        """The decentralized plant (A, B2, C2) of a generalized plant, keeping w -> z.

        Parameters
        ----------
        g : GeneralizedPlant
            With a decentralized ``partition`` (n_i, m_i, p_i) over (x, u, y), or give
            ``partition``. D22 must be 0 (a feedthrough from u to y would make the
            decentralized loop algebraic and the couplings rational in K).
        gain_max : float or sequence, optional
            See :class:`CoupledPlant`.
        partition, H : optional
            Override ``g.partition``; bounding matrices of M.

        Raises
        ------
        SynthesisInputError
            No partition, D22 != 0, or a discrete plant.
        """
        part = partition if partition is not None else g.partition
        if part is None:
            raise SynthesisInputError(
                "partition: the GeneralizedPlant has no decentralized partition; give "
                "partition=((n_i, m_i, p_i), ...) over (x, u, y)", field="partition",
                expected="((n_i, m_i, p_i), ...)", got=None)
        if np.any(g.D22 != 0):
            raise SynthesisInputError(
                f"D22: expected 0 for Algorithms I and II-III (max |D22| = "
                f"{np.max(np.abs(g.D22)):.3g}): a direct u -> y feedthrough makes the "
                "decentralized loop algebraic (the coupling becomes K (I - D22 K)^-1, "
                "not bounded by ||K||); remove it by a loop transformation or use "
                "tune_decentralized", field="D22", expected=0, got="nonzero")
        if g.dt is not None:
            raise SynthesisInputError(
                f"dt: expected a continuous-time plant, got dt={g.dt}", field="dt",
                expected=None, got=g.dt)
        return cls(A=g.A, B=g.B2, C=g.C2, partition=part, gain_max=gain_max, H=H,
                   generalized=g.with_matrices(partition=part),
                   state_names=g.state_names, input_names=g.u_names,
                   output_names=g.y_names)

    @classmethod
    def from_interconnected(cls, p: InterconnectedPlant, gain_max=None
                            ) -> "CoupledPlant":
        """The same plant as a CoupledPlant (no off-block couplings)."""
        return cls(A=p.A, B=p.B, C=p.C, partition=p.partition, gain_max=gain_max,
                   H=p.H, state_names=p.state_names, input_names=p.input_names,
                   output_names=p.output_names, subsystem_names=p.subsystem_names)

    @property
    def B_D(self) -> np.ndarray:
        """Block-diagonal part of B."""
        return np.array(self._B_D)

    @property
    def C_D(self) -> np.ndarray:
        """Block-diagonal part of C."""
        return np.array(self._C_D)

    @property
    def B_off(self) -> np.ndarray:
        """Off-block part of B (B = B_D + B_off)."""
        return np.array(self._B_off)

    @property
    def C_off(self) -> np.ndarray:
        """Off-block part of C (C = C_D + C_off)."""
        return np.array(self._C_off)

    @property
    def base(self) -> InterconnectedPlant:
        """The block-diagonal plant (A, B_D, C_D) with the static coupling bound
        ``extended_H([0, ...])`` as its H_i (the plant's own H_i where no coupling
        depends on the gains): what Algorithm I solves on."""
        return self._base

    @property
    def has_gain_couplings(self) -> bool:
        """True if some off-block coupling depends on the gains (B_off or C_off != 0
        where the stations concerned have gains)."""
        return any(True for _ in self._coupling_terms())

    def first_coupling(self) -> str:
        """A description of the first gain-dependent coupling (for messages)."""
        for kind, i, j in self._coupling_terms():
            S = self.subsystem_names
            if kind == "B":
                blk = self._B_off[self.state_slices[i], self.input_slices[j]]
                return (f"B[{S[i]} states, {S[j]} inputs]: {S[j]}'s input drives "
                        f"{S[i]}'s states, max |.| = {np.max(np.abs(blk)):.3g}")
            blk = self._C_off[self.output_slices[i], :]
            return (f"C[{S[i]} outputs, other stations' states]: {S[i]}'s output sees "
                    f"other stations' states, max |.| = {np.max(np.abs(blk)):.3g}")
        return "none"

    def _coupling_terms(self):
        """(kind, i, j): "C" (C_off,i != 0, K_i nonempty) or "B" (B_ij != 0, j != i)."""
        part = self.partition
        for i, (sx, sy) in enumerate(zip(self.state_slices, self.output_slices)):
            if part[i][1] and part[i][2] and np.any(self._C_off[sy, :]):
                yield ("C", i, i)
            for j, su in enumerate(self.input_slices):
                if j != i and part[j][1] and np.any(self._B_off[sx, su]):
                    yield ("B", i, j)

    def H_list(self) -> tuple:
        """Bounding matrices of M alone (given H_i, default block rows of M)."""
        if self.H is not None:
            return tuple(np.array(h) for h in self.H)
        M = self.M
        return tuple(np.array(M[s, :]) for s in self.state_slices)

    # ------------------------------------------------------------------ extended state
    def extended_slices(self, nc: Sequence[int]):
        """Per station the slices of x_i and of x_ci in x~ = [x_1; x_c1; ...]."""
        out, k = [], 0
        for p, c in zip(self.partition, nc):
            out.append((slice(k, k + p[0]), slice(k + p[0], k + p[0] + c)))
            k += p[0] + c
        return out, k

    def extended_loop_parts(self, nc: Sequence[int]):
        """(A~, B~, C~) of the whole plant on x~ with u~_i = [v_i; u_i] (v_i = x_ci')
        and y~_i = [x_ci; y_i] (full B and C): the closed loop is A~ + B~ bd(K_i) C~."""
        esl, ne = self.extended_slices(nc)
        nu = sum(c + p[1] for c, p in zip(nc, self.partition))
        ny = sum(c + p[2] for c, p in zip(nc, self.partition))
        At, Bt, Ct = np.zeros((ne, ne)), np.zeros((ne, nu)), np.zeros((ny, ne))
        px = np.concatenate([np.arange(s.start, s.stop) for s, _ in esl])
        At[np.ix_(px, px)] = self.A
        cu = cy = 0
        for i, ((xs, cs), c) in enumerate(zip(esl, nc)):
            Bt[cs, cu:cu + c] = np.eye(c)
            Bt[px, cu + c:cu + c + self.partition[i][1]] = self.B[:, self.input_slices[i]]
            Ct[cy:cy + c, cs] = np.eye(c)
            Ct[cy + c:cy + c + self.partition[i][2], px] = self.C[self.output_slices[i], :]
            cu += c + self.partition[i][1]
            cy += c + self.partition[i][2]
        return At, Bt, Ct

    def closed_loop(self, K_blocks: Sequence[np.ndarray], nc: Sequence[int]
                    ) -> np.ndarray:
        """The full closed loop on x~ with local gains K_i = [[A_ci, B_ci], [C_ci,
        D_ci]] (shape (n_ci + m_i, n_ci + q_i); for n_ci = 0 the static F_i)."""
        from pssynth.synthesis.plant import block_diag
        At, Bt, Ct = self.extended_loop_parts(nc)
        return At + Bt @ block_diag([np.asarray(K, float) for K in K_blocks]) @ Ct

    def decentralized_part(self, K_blocks, nc) -> np.ndarray:
        """bd(A~_i + B~_i K_i C~_i) on x~ (eqs. 5.26-5.28): what the LMIs see."""
        from pssynth.synthesis.plant import block_diag
        out = []
        for i, (K, c) in enumerate(zip(K_blocks, nc)):
            a, b, cc = extended_subsystem(*self.block(i), c)
            out.append(a + b @ np.asarray(K, float) @ cc)
        return block_diag(out)

    def coupling_matrix(self, K_blocks, nc) -> np.ndarray:
        """The actual interconnection M~_eff(K) = closed loop - bd(A~_i + B~_i K_i C~_i):
        M, B_D K C_off and B_off K C on x~ (h_i = M~_eff,i x~)."""
        return self.closed_loop(K_blocks, nc) - self.decentralized_part(K_blocks, nc)

    def extended_H(self, nc: Sequence[int]) -> list:
        """Bounding matrices H~_i on x~ with ||h_i|| <= ||H~_i x~|| for EVERY
        decentralized K with ||K_j||_2 <= kappa_j (``docs/algorithms.md``, "Off-block
        input and output couplings")::

            h_i = M_i x + B~_i K_i E_y C_off,i x + sum_j [B_ij; 0] E_u K_j C~_j x~
            ||h_i||^2 <= (1 + b/a) ||H_M,i x||^2 + (1 + a/b) beta_i^2 ||Phi_i x~||^2

        with beta_i = ||[B~_i, [B_ij; 0], ...]||_2, Phi_i = [kappa_i C_off,i;
        kappa_j C~_j; ...], a = ||H_M,i||, b = beta_i ||Phi_i||. Rows compressed to the
        rank (only H~_i' H~_i matters)."""
        esl, ne = self.extended_slices(nc)
        px = np.concatenate([np.arange(s.start, s.stop) for s, _ in esl])
        _, _, Ct = self.extended_loop_parts(nc)
        ysl = _offsets([c + p[2] for c, p in zip(nc, self.partition)])
        kap = self.gain_max
        out = []
        for i, hm in enumerate(self.H_list()):
            HM = np.zeros((hm.shape[0], ne))
            HM[:, px] = hm
            Bp, Phi = self._coupling_factors(i, nc, esl, px, Ct, ysl, kap)
            if not Bp:
                out.append(_psd_sqrt_rows(HM.T @ HM))
                continue
            G = np.linalg.norm(np.hstack(Bp), 2) * np.vstack(Phi)
            a, b = np.linalg.norm(HM, 2) if HM.size else 0.0, np.linalg.norm(G, 2)
            Hi = G if a == 0.0 else np.vstack([np.sqrt(1 + b / a) * HM,
                                                np.sqrt(1 + a / b) * G])
            out.append(_psd_sqrt_rows(Hi.T @ Hi))
        return out

    def _coupling_factors(self, i, nc, esl, px, Ct, ysl, kap):
        """The B-parts [B~_i, [B_ij; 0], ...] (rows of x~_i) and the Phi rows of the
        gain-dependent couplings of station i (see :meth:`extended_H`)."""
        ne_i = self.partition[i][0] + nc[i]
        ne = Ct.shape[1]
        Bp, Phi = [], []
        for kind, row, j in self._coupling_terms():
            if row != i:
                continue
            if kind == "C":
                Bp.append(extended_subsystem(*self.block(i), nc[i])[1])
                rows = np.zeros((nc[i] + self.partition[i][2], ne))
                rows[nc[i]:, px] = self._C_off[self.output_slices[i], :]
                Phi.append(kap[i] * rows)
            else:
                Bij = np.zeros((ne_i, nc[j] + self.partition[j][1]))
                Bij[:self.partition[i][0], nc[j]:] = \
                    self._B_off[self.state_slices[i], self.input_slices[j]]
                Bp.append(Bij)
                Phi.append(kap[j] * Ct[ysl[j], :])
        return Bp, Phi

    def cover_ratios(self, K_blocks, nc, H_ext: Sequence[np.ndarray] | None = None
                     ) -> np.ndarray:
        """rho_i = max ||M~_eff,i(K) x~|| / ||H~_i x~|| for the actual gains: xi_i >=
        rho_i means the LMI's bound covers the actual closed loop's interconnection
        (<= 1 whenever ||K_j|| <= kappa_j, by construction of :meth:`extended_H`)."""
        H_ext = self.extended_H(nc) if H_ext is None else H_ext
        Me = self.coupling_matrix(K_blocks, nc)
        esl, _ = self.extended_slices(nc)
        out = []
        for (xs, cs), h in zip(esl, H_ext):
            rows = Me[xs.start:cs.stop, :]
            out.append(cover_ratio(rows, h))
        return np.array(out)

    def hinf_report(self, controller, K_blocks, nc, H_ext) -> dict:
        """H-infinity figures of a design: ``hinf_norm`` = ||T_wz||_inf of the closed
        loop (channels from :meth:`from_generalized`; None without them) and
        ``hinf_interconnection`` = ||H~ (sI - bd(A~_i + B~_i K_i C~_i))^-1||_inf, the
        gain from the interconnection inputs h to H~ x~ (the LMI proves
        ||diag(xi_i) H~ (sI - A~_cl,D)^-1||_inf < 1, so min_i xi_i <= 1 / this)."""
        from pssynth.synthesis.norms import hinf_norm_verified
        out: dict = {"hinf_norm": None}
        if self.generalized is not None:
            from pssynth.synthesis.certify import closed_loop
            out["hinf_norm"] = float(hinf_norm_verified(
                closed_loop(self.generalized, controller)))
        out["hinf_interconnection"] = interconnection_hinf(
            self.decentralized_part(K_blocks, nc), H_ext)
        return out


def extended_subsystem(A_i, B_i, C_i, nc: int):
    """The extended subsystem of eqs. (5.26)-(5.28) for a controller of order ``nc``.

    Returns
    -------
    (A~_i, B~_i, C~_i) : tuple of ndarray
        Shapes (n~, n~), (n~, nc + m), (nc + q, n~) with n~ = n + nc and state order
        [x_i; x_ci]; then A~ + B~ K C~ with K = [[A_c, B_c], [C_c, D_c]] is the closed
        loop [[A + B D_c C, B C_c], [B_c C, A_c]].

    Examples
    --------
    >>> At, Bt, Ct = extended_subsystem([[1.0]], [[2.0]], [[3.0]], 1)
    >>> K = np.array([[-1.0, 1.0], [1.0, 0.5]])      # [[A_c, B_c], [C_c, D_c]]
    >>> At + Bt @ K @ Ct
    array([[ 4.,  2.],
           [ 3., -1.]])
    """
    A_i, B_i, C_i = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (A_i, B_i, C_i))
    n, m, q = A_i.shape[0], B_i.shape[1], C_i.shape[0]
    ne = n + nc
    At = np.zeros((ne, ne))
    At[:n, :n] = A_i
    Bt = np.zeros((ne, nc + m))
    Bt[:n, nc:] = B_i
    Bt[n:, :nc] = np.eye(nc)
    Ct = np.zeros((nc + q, ne))
    Ct[:nc, n:] = np.eye(nc)
    Ct[nc:, :n] = C_i
    return At, Bt, Ct
