"""Multi-scenario tuning of fixed-structure decentralized controllers (the ``tune`` method).

One set of local controllers u_i = K_i(s; p_i) y_i for S plants P_s = (A_s, B_s, C_s)
that share the station structure (input i and output i of every plant belong to station
i). The decision vector p stacks the parameters of every station; the objective, to be
maximised, is the worst-case least damping over the scenarios,

    f(p) = min_s min_k v_k(p, s),

where v_k = ζ_k = -Re λ_k / |λ_k| for the closed-loop eigenvalues λ_k of A_cl,s(p) in the
oscillation band (Im λ > 0, frequency in ``band_hz``; controller modes included), and
v_k = -Re λ_k (1/s) for an eigenvalue outside the band with Re λ_k > 0 (an unstable
point first moves its spectral abscissa below zero).

Gradients are exact: for a simple eigenvalue with right and left eigenvectors v, w
(w* v = 1), dλ/dp_j = w* (dA_cl/dp_j) v, and

    dζ/dp_j = (-y²/r³) Re(dλ/dp_j) + (x y / r³) Im(dλ/dp_j),   λ = x + iy, r = |λ|,

with dA_cl/dp_j from the derivatives of the local realization (A_ci, B_ci, C_ci, D_ci)
taken by complex-step differentiation (exact to round-off for the analytic
realizations used here).

The max–min f is nonsmooth where the binding mode changes. The optimiser follows the
practice of HIFOO and systune: per start, a smooth soft-min continuation
f_β = -(1/β) log mean exp(-β v) for β = 50, 300 (L-BFGS-B), L-BFGS-B on f itself
(Lewis & Overton: BFGS-type methods converge to nonsmooth local optima with a weak
line search), then an SQP (SLSQP) on the epigraph form max t s.t. v_k(p, s) >= t for
the least values of every scenario, which settles the active modes; parameters live in
the unit box (time constants and lead/lag ratios on a log scale); several seeded
starts, screened from random candidates, the best kept and the spread reported.

This module works on plain matrices and never imports the power-system side.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize

from pssynth.errors import SynthesisInputError
from pssynth.options import with_overrides
from pssynth.synthesis.algorithms.tuner_hinf import (HinfTerm, Performance,
                                                     worst_hinf_verified)
from pssynth.synthesis.damping_band import band_modes
from pssynth.synthesis.norms import damping_sensitivities, eig_left_right
from pssynth.synthesis.results import (Certificate, DecentralizedController,
                                       StateSpaceController, SynthesisResult,
                                       package_versions)

__all__ = ["eig_left_right", "LeadLagStructure", "LeadLag1Structure", "GainStructure", "FreeLocalStructure", "TuneResult", "Plant",
           "closed_loop_matrix", "damping_values", "worst_damping", "worst_damping_grad",
           "tune_decentralized"]

_log = logging.getLogger(__name__)

#: (A, B, C): one scenario's plant from the station inputs to the station outputs.
Plant = tuple


# ----------------------------------------------------------------------------- structures

@dataclass(frozen=True)
class LeadLagStructure:
    """The IEEE PSS1A form after the washout: K (1 + sT1)/(1 + sT2) (1 + sT3)/(1 + sT4).

    Parameters
    ----------
    gain_bounds : (float, float)
        Bounds of the gain K (pu VS per pu of the input signal).
    lag_bounds_s : (float, float)
        Bounds of the lag time constants T2, T4 (s), > 0.
    ratio_bounds : (float, float)
        Bounds of each stage's ratio T_lead / T_lag (T1/T2, T3/T4): 20 allows a phase
        lead of up to arcsin(19/21) = 65 degrees per stage and a high-frequency gain of
        at most 400 K; below 1 a stage lags.
    fixed_lags_s : (float, float) or None
        If given, T2 and T4 are fixed (the lag constants of a given PSS) and only K and
        the two ratios are tuned.

    Notes
    -----
    Internal parameters (what :meth:`realize` takes): (K, T1/T2, T2, T3/T4, T4), or
    (K, T1/T2, T3/T4) with fixed lags; the box is on these, ratios and lags on a log
    scale. Realization (series stages, each x' = (u - x)/T_lag, y = (1 - r) x + r u,
    then the gain) is analytic in the parameters, as the complex-step derivative needs.
    """

    gain_bounds: tuple[float, float] = (-100.0, 100.0)
    lag_bounds_s: tuple[float, float] = (0.01, 1.0)
    ratio_bounds: tuple[float, float] = (0.05, 20.0)
    fixed_lags_s: tuple[float, float] | None = None

    def __post_init__(self):
        for nm in ("gain_bounds", "lag_bounds_s", "ratio_bounds"):
            lo, hi = (float(v) for v in getattr(self, nm))
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise SynthesisInputError(f"{nm}: expected finite (lo, hi) with lo < hi, "
                                          f"got {getattr(self, nm)!r}", field=nm,
                                          expected="lo < hi", got=getattr(self, nm))
            if nm != "gain_bounds" and lo <= 0:
                raise SynthesisInputError(f"{nm}: expected positive bounds, got "
                                          f"{getattr(self, nm)!r}", field=nm,
                                          expected="lo > 0", got=lo)
        if self.fixed_lags_s is not None and not all(float(t) > 0 for t in self.fixed_lags_s):
            raise SynthesisInputError("fixed_lags_s: expected two positive time constants, "
                                      f"got {self.fixed_lags_s!r}", field="fixed_lags_s",
                                      expected="(T2 > 0, T4 > 0)", got=self.fixed_lags_s)

    order = 2
    n_in = 1
    n_out = 1

    @property
    def names(self) -> tuple[str, ...]:
        """Internal parameter names."""
        return ("K", "T1/T2", "T3/T4") if self.fixed_lags_s else (
            "K", "T1/T2", "T2_s", "T3/T4", "T4_s")

    @property
    def n_params(self) -> int:
        return len(self.names)

    def _box(self):
        """Per internal parameter: (lo, hi, log-scale?)."""
        out = []
        for nm in self.names:
            if nm == "K":
                out.append((*self.gain_bounds, False))
            elif "/" in nm:
                out.append((*self.ratio_bounds, True))
            else:
                out.append((*self.lag_bounds_s, True))
        return out

    def internal(self, natural) -> np.ndarray:
        """(K, T1, T2, T3, T4) -> internal parameters (with fixed lags: (K, T1, T3))."""
        if self.fixed_lags_s:
            k, t1, t3 = natural
            t2, t4 = self.fixed_lags_s
            return np.array([k, t1 / t2, t3 / t4], float)
        k, t1, t2, t3, t4 = natural
        return np.array([k, t1 / t2, t2, t3 / t4, t4], float)

    def from_unit(self, z):
        """Internal parameters from unit-box coordinates z in [0, 1]."""
        out = []
        for zi, (lo, hi, lg) in zip(z, self._box()):
            out.append(lo * (hi / lo) ** zi if lg else lo + (hi - lo) * zi)
        return np.array(out, dtype=z.dtype if np.iscomplexobj(z) else float)

    def to_unit(self, natural) -> np.ndarray:
        """Unit-box coordinates of natural parameters (K, T1, T2, T3, T4), clipped."""
        out = []
        for pi, (lo, hi, lg) in zip(self.internal(natural), self._box()):
            pi = min(max(float(pi), lo), hi)
            out.append(np.log(pi / lo) / np.log(hi / lo) if lg else (pi - lo) / (hi - lo))
        return np.array(out)

    def unit_jacobian(self, z) -> np.ndarray:
        """d(internal)/dz (diagonal) at z."""
        d = []
        for zi, (lo, hi, lg) in zip(z, self._box()):
            d.append(lo * (hi / lo) ** zi * np.log(hi / lo) if lg else hi - lo)
        return np.array(d)

    def full(self, p):
        """(K, T1, T2, T3, T4) from the internal parameters (complex allowed)."""
        if self.fixed_lags_s:
            k, r1, r3 = p
            t2, t4 = self.fixed_lags_s
        else:
            k, r1, t2, r3, t4 = p
        return k, r1 * t2, t2, r3 * t4, t4

    def realize(self, p):
        """(A, B, C, D) of the local controller from internal parameters."""
        k, t1, t2, t3, t4 = self.full(p)
        r1, r2 = t1 / t2, t3 / t4
        dt = np.result_type(*(np.asarray(v) for v in (k, t1, t2, t3, t4)), float)
        A = np.array([[-1.0 / t2, 0.0], [(1.0 - r1) / t4, -1.0 / t4]], dtype=dt)
        B = np.array([[1.0 / t2], [r1 / t4]], dtype=dt)
        C = np.array([[k * r2 * (1.0 - r1), k * (1.0 - r2)]], dtype=dt)
        D = np.array([[k * r2 * r1]], dtype=dt)
        return A, B, C, D

    def start(self, rng: np.random.Generator, sign: float = 1.0) -> np.ndarray:
        """A random start in unit coordinates: phase-lead stages (ratio > 1), lags in
        the lower part of their range, a gain of the given sign and moderate size."""
        z = rng.uniform(0.0, 1.0, self.n_params)
        lo_r, hi_r = self.ratio_bounds
        z1 = np.log(1.0 / lo_r) / np.log(hi_r / lo_r) if lo_r < 1.0 < hi_r else 0.0
        for j, nm in enumerate(self.names):
            if "/" in nm:
                z[j] = z1 + (1.0 - z1) * z[j]
            elif nm != "K":
                z[j] *= 0.6
        lo, hi = self.gain_bounds
        kmag = rng.uniform(0.05, 0.35) * max(abs(lo), abs(hi))
        k = np.clip(sign * kmag, lo, hi)
        z[0] = (k - lo) / (hi - lo)
        return z

    def describe(self, p) -> dict:
        k, t1, t2, t3, t4 = (float(np.real(v)) for v in self.full(p))
        return {"K": k, "T1_s": t1, "T2_s": t2, "T3_s": t3, "T4_s": t4}


@dataclass(frozen=True)
class LeadLag1Structure:
    """One lead-lag stage with a fixed lag: K (1 + sT1)/(1 + sT2), T2 given (the local
    structure of the structured H2/H-infinity design, Algorithms IV-V).

    Internal parameters (K, T1/T2); the ratio on a log scale within ``ratio_bounds``.
    """

    t2_s: float = 0.29
    gain_bounds: tuple[float, float] = (-100.0, 100.0)
    ratio_bounds: tuple[float, float] = (0.05, 20.0)

    def __post_init__(self):
        if not float(self.t2_s) > 0:
            raise SynthesisInputError(f"t2_s: expected a positive lag (s), got "
                                      f"{self.t2_s!r}", field="t2_s", expected="> 0",
                                      got=self.t2_s)
        for nm in ("gain_bounds", "ratio_bounds"):
            lo, hi = (float(v) for v in getattr(self, nm))
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi) or (
                    nm == "ratio_bounds" and lo <= 0):
                raise SynthesisInputError(f"{nm}: expected finite (lo, hi), lo < hi, got "
                                          f"{getattr(self, nm)!r}", field=nm,
                                          expected="lo < hi", got=getattr(self, nm))

    order = 1
    n_in = 1
    n_out = 1
    names = ("K", "T1/T2")
    n_params = 2

    def _box(self):
        return [(*self.gain_bounds, False), (*self.ratio_bounds, True)]

    from_unit = LeadLagStructure.from_unit
    unit_jacobian = LeadLagStructure.unit_jacobian

    def internal(self, natural) -> np.ndarray:
        k, t1 = natural[0], natural[1]
        return np.array([k, t1 / self.t2_s], float)

    def to_unit(self, natural) -> np.ndarray:
        return LeadLagStructure.to_unit(self, natural)

    def realize(self, p):
        k, r = p
        t2 = self.t2_s
        dt = np.result_type(np.asarray(k), np.asarray(r), float)
        return (np.array([[-1.0 / t2]], dtype=dt), np.array([[1.0 / t2]], dtype=dt),
                np.array([[k * (1.0 - r)]], dtype=dt), np.array([[k * r]], dtype=dt))

    def start(self, rng: np.random.Generator, sign: float = 1.0) -> np.ndarray:
        z = rng.uniform(0.0, 1.0, 2)
        lo, hi = self.gain_bounds
        k = np.clip(sign * rng.uniform(0.05, 0.35) * max(abs(lo), abs(hi)), lo, hi)
        z[0] = (k - lo) / (hi - lo)
        return z

    def describe(self, p) -> dict:
        k, r = (float(np.real(v)) for v in p)
        return {"K": k, "T1_s": r * self.t2_s, "T2_s": float(self.t2_s)}


@dataclass(frozen=True)
class GainStructure:
    """A gain in front of a fixed SISO shape (A_f, B_f, C_f, D_f): K times the shape
    (the structure of the static-gain design, Algorithm I: K (1 + sT1)/(1 + sT2) with
    T1, T2 given)."""

    shape: tuple = ((), (), (), ((1.0,),))
    gain_bounds: tuple[float, float] = (-100.0, 100.0)

    @classmethod
    def lead_lag(cls, t1_s: float, t2_s: float, **kw) -> "GainStructure":
        """K (1 + sT1)/(1 + sT2)."""
        r = t1_s / t2_s
        return cls(shape=(((-1.0 / t2_s,),), ((1.0 / t2_s,),), ((1.0 - r,),), ((r,),)), **kw)

    @property
    def _m(self):
        A, B, C, D = (np.array(M, float) for M in self.shape)
        n = int(np.sqrt(A.size)) if A.size else 0
        return (A.reshape(n, n), B.reshape(n, 1), C.reshape(1, n), D.reshape(1, 1))

    @property
    def order(self) -> int:
        return self._m[0].shape[0]

    n_in = 1
    n_out = 1
    names = ("K",)
    n_params = 1

    def _box(self):
        return [(*self.gain_bounds, False)]

    from_unit = LeadLagStructure.from_unit
    unit_jacobian = LeadLagStructure.unit_jacobian

    def internal(self, natural) -> np.ndarray:
        return np.array([natural[0]], float)

    def to_unit(self, natural) -> np.ndarray:
        return LeadLagStructure.to_unit(self, natural)

    def realize(self, p):
        A, B, C, D = self._m
        k = p[0]
        dt = np.result_type(np.asarray(k), float)
        return A.astype(dt), B.astype(dt), (k * C).astype(dt), (k * D).astype(dt)

    def start(self, rng: np.random.Generator, sign: float = 1.0) -> np.ndarray:
        lo, hi = self.gain_bounds
        k = np.clip(sign * rng.uniform(0.02, 0.3) * max(abs(lo), abs(hi)), lo, hi)
        return np.array([(k - lo) / (hi - lo)])

    def describe(self, p) -> dict:
        return {"K": float(np.real(p[0]))}


@dataclass(frozen=True)
class FreeLocalStructure:
    """A free local controller of the given order: every entry of (A, B, C, D) tuned.

    Parameters
    ----------
    order : int
        Controller order n_c (0: a static gain).
    bound : float
        Box bound on every entry (|entry| <= bound).
    """

    order: int = 2
    bound: float = 100.0
    n_in: int = 1
    n_out: int = 1

    @property
    def names(self) -> tuple[str, ...]:
        m, i, o = self.order, self.n_in, self.n_out
        return tuple([f"A{r}{c}" for r in range(m) for c in range(m)]
                     + [f"B{r}{c}" for r in range(m) for c in range(i)]
                     + [f"C{r}{c}" for r in range(o) for c in range(m)]
                     + [f"D{r}{c}" for r in range(o) for c in range(i)])

    @property
    def n_params(self) -> int:
        return len(self.names)

    def from_unit(self, z):
        return -self.bound + 2 * self.bound * z

    def to_unit(self, p) -> np.ndarray:
        return (np.clip(np.asarray(p, float), -self.bound, self.bound) + self.bound) / (
            2 * self.bound)

    def unit_jacobian(self, z) -> np.ndarray:
        return np.full(len(z), 2 * self.bound)

    def realize(self, p):
        m, i, o = self.order, self.n_in, self.n_out
        a, b, c = m * m, m * i, o * m
        A = p[:a].reshape(m, m)
        B = p[a:a + b].reshape(m, i)
        C = p[a + b:a + b + c].reshape(o, m)
        D = p[a + b + c:].reshape(o, i)
        return A, B, C, D

    def start(self, rng: np.random.Generator, sign: float = 1.0) -> np.ndarray:
        m = self.order
        A = -np.diag(rng.uniform(1.0, 20.0, m)) if m else np.zeros((0, 0))
        p = np.concatenate([A.ravel(), rng.normal(0, 1, m * self.n_in),
                            rng.normal(0, 1, m * self.n_out) * sign,
                            sign * np.abs(rng.normal(0, 1, self.n_in * self.n_out))])
        return self.to_unit(p)

    def describe(self, p) -> dict:
        A, B, C, D = self.realize(np.real(np.asarray(p)))
        return {"A": A.tolist(), "B": B.tolist(), "C": C.tolist(), "D": D.tolist()}


# ----------------------------------------------------------------------------- kernels

def _check_plants(plants: Sequence[Plant], n_st: int, structure) -> list[tuple]:
    if not plants:
        raise SynthesisInputError("plants: expected at least one scenario plant (A, B, C)",
                                  field="plants", expected=">= 1 plant", got=0)
    out = []
    for s, P in enumerate(plants):
        if len(P) == 4:
            A, B, C, D = (np.asarray(M, float) for M in P)
            if D.size and np.abs(D).max() > 0:
                raise SynthesisInputError(
                    f"plants[{s}]: expected D = 0 (no direct feedthrough from the station "
                    "inputs to their outputs)", field=f"plants[{s}].D", expected="0",
                    got=float(np.abs(D).max()))
        elif len(P) == 3:
            A, B, C = (np.asarray(M, float) for M in P)
        else:
            raise SynthesisInputError(f"plants[{s}]: expected (A, B, C) or (A, B, C, D)",
                                      field=f"plants[{s}]", expected="(A, B, C)",
                                      got=len(P))
        n = A.shape[0]
        if A.shape != (n, n) or B.shape != (n, n_st * structure.n_out) or \
                C.shape != (n_st * structure.n_in, n):
            raise SynthesisInputError(
                f"plants[{s}]: expected A (n x n), B (n x {n_st * structure.n_out}), C "
                f"({n_st * structure.n_in} x n) for {n_st} stations, got {A.shape}, "
                f"{B.shape}, {C.shape}", field=f"plants[{s}]", expected="consistent shapes",
                got=(A.shape, B.shape, C.shape))
        if not all(np.all(np.isfinite(M)) for M in (A, B, C)):
            raise SynthesisInputError(f"plants[{s}]: non-finite entries",
                                      field=f"plants[{s}]", expected="finite", got="nan/inf")
        out.append((A, B, C))
    return out


def _local_blocks(structure, P: np.ndarray, n_st: int):
    return [structure.realize(P[i]) for i in range(n_st)]


def _assemble(local: Sequence[tuple]):
    """The block-diagonal (A_K, B_K, C_K, D_K) of the local controllers."""
    dims = [(np.shape(l[0])[0] if np.size(l[0]) else 0, np.shape(l[3])[1],
             np.shape(l[3])[0]) for l in local]
    m, ni, no = (sum(d[k] for d in dims) for k in range(3))
    Ak, Bk = np.zeros((m, m)), np.zeros((m, ni))
    Ck, Dk = np.zeros((no, m)), np.zeros((no, ni))
    r = i = o = 0
    for (mi, nii, noi), l in zip(dims, local):
        if mi:
            Ak[r:r + mi, r:r + mi] = l[0]
            Bk[r:r + mi, i:i + nii] = l[1]
            Ck[o:o + noi, r:r + mi] = l[2]
        Dk[o:o + noi, i:i + nii] = l[3]
        r, i, o = r + mi, i + nii, o + noi
    return Ak, Bk, Ck, Dk


def closed_loop_matrix(plant: Plant, local: Sequence[tuple] | None = None, *,
                       assembled=None) -> np.ndarray:
    """A_cl = [[A + B D_K C, B C_K], [B_K C, A_K]] of u = K(s) y, K block diagonal
    (``assembled``: the block-diagonal controller already built by :func:`_assemble`)."""
    A, B, C = plant[:3]
    Ak, Bk, Ck, Dk = assembled if assembled is not None else _assemble(local)
    n, m = A.shape[0], Ak.shape[0]
    if m == 0:
        return A + B @ Dk @ C
    out = np.empty((n + m, n + m))
    out[:n, :n] = A + (B @ Dk) @ C
    out[:n, n:] = B @ Ck
    out[n:, :n] = Bk @ C
    out[n:, n:] = Ak
    return out


@dataclass(frozen=True)
class _Spectrum:
    """One scenario's closed-loop spectrum and the objective's candidate values."""

    lam: np.ndarray
    W: np.ndarray | None
    V: np.ndarray | None
    values: np.ndarray          # zeta of band modes, edge zeta of guarded modes, then
    idx: np.ndarray             # -Re of unstable out-of-band ones; eigenvalue index of each
    kind: np.ndarray            # value kind: 0 band zeta, 1 decay, 2 edge zeta
    band_mask: np.ndarray       # per eigenvalue
    w_lo: float = 0.0           # the band's lower edge (rad/s)


def _realization_derivs(structure, P: np.ndarray) -> list[list[tuple]]:
    """d(A, B, C, D)/dp_j of every station's realization by complex step (exact)."""
    h = 1e-30
    out = []
    for i in range(P.shape[0]):
        row = []
        for j in range(structure.n_params):
            pz = P[i].astype(complex)
            pz[j] += 1j * h
            row.append(tuple(np.imag(M) / h for M in structure.realize(pz)))
        # stacked over j: dA (npar, m, m), dB (npar, m, ni), dC (npar, no, m), dD
        out.append(tuple(np.array([r[k] for r in row]) for k in range(4)))
    return out


def _spectrum(plant: Plant, structure, P: np.ndarray, band_hz, vectors: bool,
              assembled=None, sigma: float = 0.0) -> _Spectrum:
    if assembled is None:
        assembled = _assemble(_local_blocks(structure, P, P.shape[0]))
    Acl = closed_loop_matrix(plant, assembled=assembled)
    if vectors:
        lam, W, V = eig_left_right(Acl)
    else:
        lam, W, V = sla.eigvals(Acl), None, None
    f = lam.imag / (2 * np.pi)
    band = (lam.imag > 0) & (f >= band_hz[0]) & (f <= band_hz[1])
    r = np.abs(lam)
    zeta = -lam.real / np.where(r > 0, r, 1.0)
    # the guard below the band (band_hz[2] true): an oscillatory mode under the lower
    # edge counts with the damping it would have at the edge, zeta of Re(lambda) +
    # j w_lo, so that no mode can leave the objective by sliding under the band
    w_lo = 2 * np.pi * float(band_hz[0])
    guarded = len(band_hz) > 2 and bool(band_hz[2]) and w_lo > 0
    below = band_modes(lam, (w_lo, 2 * np.pi * float(band_hz[1]), guarded))[1]
    zeta_edge = -lam.real / np.hypot(lam.real, w_lo) if guarded else zeta
    # decay: every eigenvalue right of -sigma counts with -Re - sigma (at sigma = 0 only
    # those outside the band and the guard, whose damping ratio does not already say it)
    slow = (lam.real > -sigma) & (lam.imag >= 0)
    unstable_out = slow & ((~(band | below)) | (sigma > 0))
    ib, ie, iu = (np.nonzero(m)[0] for m in (band, below, unstable_out))
    return _Spectrum(lam=lam, W=W, V=V,
                     values=np.concatenate([zeta[ib], zeta_edge[ie], -lam.real[iu] - sigma]),
                     idx=np.concatenate([ib, ie, iu]).astype(int),
                     kind=np.concatenate([np.zeros(ib.size, int), np.full(ie.size, 2),
                                          np.ones(iu.size, int)]),
                     band_mask=band, w_lo=w_lo)


def _value_grads(spec: _Spectrum, plant: Plant, structure, derivs, sel) -> np.ndarray:
    """Exact gradients (rows) of the values ``sel`` of one scenario in p coordinates:
    d lambda = w*(dA_cl)v with w* v = 1, then d zeta (module docstring)."""
    A, B, C = plant
    n, n_st, m_i = A.shape[0], len(derivs), structure.order
    npar = structure.n_params
    G = np.zeros((len(sel), n_st * npar))
    if len(sel) == 0:
        return G
    kk = spec.idx[sel]
    Vk, Wk = spec.V[:, kk], spec.W[:, kk]
    Wk = Wk / np.sum(Wk.conj() * Vk, axis=0).conj()
    vx, wx = Vk[:n], Wk[:n]
    lam = spec.lam[kk]
    kind = spec.kind[sel]
    lam_edge = lam.real + 1j * (spec.w_lo or 1.0)    # used for kind 2 only
    ni, no = structure.n_in, structure.n_out
    for i in range(n_st):
        a = wx.conj().T @ B[:, i * no:(i + 1) * no]       # (k, no)  w_x* B_i
        c = (C[i * ni:(i + 1) * ni, :] @ vx).T             # (k, ni)  C_i v_x
        vc = Vk[n + i * m_i:n + (i + 1) * m_i].T           # (k, m)
        wc = Wk[n + i * m_i:n + (i + 1) * m_i].conj().T    # (k, m)
        dA, dB, dC, dD = derivs[i]            # stacked over the parameters j
        dl = np.einsum("ko,joi,ki->kj", a, dD, c)
        if m_i:
            dl = dl + np.einsum("ko,jom,km->kj", a, dC, vc) \
                + np.einsum("km,jmi,ki->kj", wc, dB, c) \
                + np.einsum("km,jml,kl->kj", wc, dA, vc)
        G[:, i * npar:(i + 1) * npar] = np.select(
            [kind[:, None] == 0, kind[:, None] == 2],
            [damping_sensitivities(lam, dl)[1],
             damping_sensitivities(lam_edge, dl.real + 0j)[1]], -dl.real)
    return G


def damping_values(plant: Plant, structure, P, *, band_hz=(0.05, 4.0)
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The candidate values of one scenario (band ζ, then -Re λ of unstable out-of-band
    eigenvalues), their exact gradients (rows, p flattened station by station), and the
    closed-loop eigenvalues."""
    P = np.atleast_2d(np.asarray(P, float))
    spec = _spectrum(plant, structure, P, band_hz, True)
    G = _value_grads(spec, plant, structure, _realization_derivs(structure, P),
                     np.arange(spec.values.size))
    return spec.values, G, spec.lam


def _evaluate(plants, structure, P, band_hz, beta=None, gradient=True, sigma=0.0,
              K=None, derivs=None):
    """f (the true min, or the soft-min at beta) and its gradient in p (flattened);
    ``K`` (the assembled controller) and ``derivs`` (its realization derivatives) when
    the caller has them already."""
    K = _assemble(_local_blocks(structure, P, P.shape[0])) if K is None else K
    specs = [_spectrum(pl, structure, P, band_hz, gradient, assembled=K, sigma=sigma)
             for pl in plants]
    v = np.concatenate([sp.values for sp in specs])
    if v.size == 0:
        return 1.0, (np.zeros(P.size) if gradient else None), specs
    vmin = float(v.min())
    if beta is None:
        f = vmin
    else:
        # log of the mean (not the sum): a scenario set and the same set repeated give
        # the same smoothed objective
        e = np.exp(-beta * (v - vmin))
        f = vmin - float(np.log(e.mean())) / beta
    if not gradient:
        return float(f), None, specs
    derivs = _realization_derivs(structure, P) if derivs is None else derivs
    g = np.zeros(P.size)
    cut = vmin + (16.0 / beta if beta else 1e-12)      # soft-min weights below 1e-7 dropped
    tot = 0.0
    for sp, pl in zip(specs, plants):
        sel = np.nonzero(sp.values <= cut)[0]
        if not sel.size:
            continue
        Gs = _value_grads(sp, pl, structure, derivs, sel)
        if beta is None:
            w = np.zeros(sel.size)
            w[np.argmin(sp.values[sel])] = 1.0 if sp.values[sel].min() <= vmin else 0.0
        else:
            w = np.exp(-beta * (sp.values[sel] - vmin))
        g += w @ Gs
        tot += w.sum()
    return float(f), g / tot if tot > 0 else g, specs


def worst_damping(plants: Sequence[Plant], structure, params, *,
                  band_hz=(0.05, 4.0), sigma: float = 0.0) -> float:
    """f(p) = min over scenarios and band modes of ζ (module docstring); ``params`` is
    (n_stations, n_params) in natural units."""
    P = np.atleast_2d(np.asarray(params, float))
    return _evaluate(plants, structure, P, band_hz, gradient=False, sigma=sigma)[0]


def worst_damping_grad(plants: Sequence[Plant], structure, params, *, band_hz=(0.05, 4.0),
                       beta: float | None = None, sigma: float = 0.0
                       ) -> tuple[float, np.ndarray]:
    """The objective and its exact gradient with respect to the parameters (natural
    units, flattened station by station). ``beta``: soft-min smoothing (None = the true
    minimum, whose gradient is that of the binding mode)."""
    P = np.atleast_2d(np.asarray(params, float))
    f, g, _ = _evaluate(plants, structure, P, band_hz, beta=beta, sigma=sigma)
    return f, g


def _epigraph_values(plants, structure, P, band_hz, n_low: int, sigma: float = 0.0):
    """Per scenario the ``n_low`` smallest values (padded by repetition) and their
    gradients in p: the constraints of the epigraph form max t s.t. v_k(p) >= t."""
    derivs = _realization_derivs(structure, P)
    vs, gs = [], []
    for pl in plants:
        sp = _spectrum(pl, structure, P, band_hz, True, sigma=sigma)
        if sp.values.size == 0:
            continue
        order = np.argsort(sp.values)[:n_low]
        order = np.concatenate([order, np.repeat(order[-1:], n_low - order.size)])
        vs.append(sp.values[order])
        gs.append(_value_grads(sp, pl, structure, derivs, order))
    if not vs:
        return np.ones(1), np.zeros((1, P.size))
    return np.concatenate(vs), np.vstack(gs)


def _polish_epigraph(plants, structure, z0, n_st, band_hz, *, n_low: int, max_iter: int,
                     to_P, jac_z, sigma: float = 0.0, hinf=None):
    """SQP (SLSQP) on the epigraph form: max t s.t. v_k(p(z), s) >= t for the n_low
    least values of every scenario (and, with an H-infinity bound, 1 - h_s/gamma >= 0
    for every scenario), z in the unit box. Returns (z, f, scipy result)."""
    cache: dict = {}

    def ev(x):
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            P = to_P(x[:-1])
            v, G = _epigraph_values(plants, structure, P, band_hz, n_low, sigma)
            G = np.hstack([G, -np.ones((G.shape[0], 1))])
            v = v - x[-1]
            if hinf is not None:
                K = _assemble(_local_blocks(structure, P, P.shape[0]))
                hv = hinf.values(plants, structure, P, K, _realization_derivs(structure, P))
                v = np.concatenate([v, [1.0 - h / hinf.gamma if np.isfinite(h) else -1.0
                                        for h, _ in hv]])
                G = np.vstack([G] + [np.r_[-(g if g is not None else np.zeros(P.size))
                                           / hinf.gamma, 0.0][None, :] for _, g in hv])
            jz = np.r_[jac_z(x[:-1]), 1.0]
            cache[key] = (v, G * jz[None, :])
        return cache[key]

    def merit(z):
        """(worst damping, the bound's penalty: 0 where it is met)."""
        P = to_P(z)
        f = worst_damping(plants, structure, P, band_hz=band_hz, sigma=sigma)
        if hinf is None:
            return f, 0.0
        K = _assemble(_local_blocks(structure, P, P.shape[0]))
        return f, hinf.penalty(plants, structure, P, K)[0]

    f0, pen0 = merit(z0)
    x0 = np.concatenate([z0, [f0]])
    cons = {"type": "ineq", "fun": lambda x: ev(x)[0], "jac": lambda x: ev(x)[1]}
    res = minimize(lambda x: -x[-1], x0, jac=lambda x: np.r_[np.zeros(x.size - 1), -1.0],
                   method="SLSQP", constraints=[cons],
                   bounds=[(0.0, 1.0)] * z0.size + [(-10.0, 1.0)],
                   options={"maxiter": int(max_iter), "ftol": 1e-10})
    z = np.clip(res.x[:-1], 0.0, 1.0)
    f, pen = merit(z)
    # SLSQP can end outside its feasible set: keep z0 unless the end point is better
    # (within the bound: a higher worst damping; outside it: a smaller excess)
    tol = 1e-9
    better = (f >= f0) if (pen <= tol and pen0 <= tol) else (pen < pen0)
    if not better:
        return z0, f0, res
    return z, f, res


@dataclass(frozen=True, eq=False)
class TuneResult(SynthesisResult):
    """Result of :func:`tune_decentralized` (fields beyond :class:`SynthesisResult`).

    Parameters
    ----------
    parameters : tuple of dict
        Per station, the tuned parameters in natural units.
    worst_damping : float
        min over scenarios of the least band damping ratio.
    per_scenario : tuple of dict
        Per scenario: ``least_damping``, ``spectral_abscissa``, ``binding_hz``.
    binding_scenario : int
        Index of the scenario that binds the worst case.
    starts : tuple of dict
        Per start: the seed's start value, the end value, the evaluations.
    """

    parameters: tuple = ()
    worst_damping: float = float("nan")
    per_scenario: tuple = ()
    binding_scenario: int = -1
    starts: tuple = ()


def _per_scenario(plants, structure, P, band_hz):
    out = []
    for pl in plants:
        sp = _spectrum(pl, structure, P, band_hz, False)
        lam, band = sp.lam, sp.band_mask
        z = -lam.real / np.abs(lam)
        kb = np.nonzero(band)[0]
        k = kb[np.argmin(z[kb])] if kb.size else None
        # no oscillatory mode in the band: nothing left to damp, counted as zeta = 1
        out.append({"least_damping": float(z[k]) if k is not None else 1.0,
                    "band_modes": int(kb.size),
                    "binding_hz": float(lam[k].imag / (2 * np.pi)) if k is not None
                    else float("nan"),
                    "spectral_abscissa": float(lam.real.max())})
    return out


@dataclass(frozen=True)
class TuneOptions:
    """Options of :func:`tune_decentralized`; every field can also be given to it by
    name.

    Parameters
    ----------
    n_stations : int, optional
        Default: the number of plant inputs / ``structure.n_out``.
    band_hz : (float, float)
        The oscillation band of the objective.
    guard_below_band : bool
        Also count every oscillatory mode under the band's lower edge, with the damping
        ratio it would have at the edge (zeta of Re(lambda) + j 2 pi band_hz[0]): a mode
        cannot then leave the objective by sliding under the band, where a lightly
        damped mode is still a slow oscillation (and a large H-infinity norm). Off by
        default: an uncontrollable slow mode (a governor mode) would cap the objective.
    starts, seed : int
        Number of starts; the random generator's seed (reproducible results). The first
        start is ``initial`` when given.
    betas : sequence of float
        Soft-min continuation (then the true minimum).
    max_iter : int
        L-BFGS-B (and SLSQP) iterations per stage.
    initial : sequence of arrays, optional
        Initial parameters per station (natural units).
    polish, polish_iter : bool, int
        End each start with the SQP on the epigraph form (``n_low`` least values of
        every scenario as constraints), at most ``polish_iter`` iterations.
    n_low : int
        Least values per scenario in the epigraph polish.
    screen : int
        Random candidates drawn per random start; the best by f become the starts.
    sigma : float
        Decay shift (1/s): every closed-loop eigenvalue right of -sigma enters the
        objective with -Re(lambda) - sigma, and the certificate asks for a spectral
        abscissa of at most -sigma.
    zeta_min : float, optional
        Required worst-case damping: the certificate fails below it.
    time_limit_s : float, optional
        Wall-time budget; starts not begun by then are skipped (logged).
    progress : callable, optional
        Called with each iteration-log entry.
    names : sequence of str, optional
        Station names, for the log and the controllers.
    hinf_max : float, optional
        The H-infinity term: a bound on every scenario's ||T_zw||_inf over the
        ``performance`` channels (an exact penalty in the smooth stages, constraints
        in the epigraph SQP; :mod:`pssynth.synthesis.algorithms.tuner_hinf`). The certificate
        fails above it. None: the norms are reported (with ``performance``), not
        bounded.
    hinf_weight : float
        Weight of the penalty: damping ratio given up per unit of relative excess of
        the norm over ``hinf_max`` (exact above the constraint's multiplier).
    """

    n_stations: int | None = None
    band_hz: tuple[float, float] = (0.05, 4.0)
    guard_below_band: bool = False
    starts: int = 4
    seed: int = 0
    betas: Sequence[float] = (50.0, 300.0)
    max_iter: int = 100
    initial: Sequence[np.ndarray] | None = None
    polish: bool = True
    n_low: int = 4
    screen: int = 25
    polish_iter: int = 60
    sigma: float = 0.0
    zeta_min: float | None = None
    time_limit_s: float | None = None
    progress: Callable[[dict], None] | None = None
    names: Sequence[str] | None = None
    hinf_max: float | None = None
    hinf_weight: float = 1.0

    def check(self) -> None:
        """Raise :class:`SynthesisInputError` for a value out of range."""
        lo, hi = (float(b) for b in self.band_hz)
        if not (0 <= lo < hi):
            raise SynthesisInputError(f"band_hz: expected 0 <= lo < hi, got "
                                      f"{self.band_hz!r}", field="band_hz",
                                      expected="0 <= lo < hi", got=self.band_hz)
        zm = self.zeta_min
        if zm is not None and not (0.0 <= float(zm) < 1.0):
            raise SynthesisInputError(f"zeta_min: expected a damping ratio in [0, 1), got "
                                      f"{zm!r}", field="zeta_min", expected="[0, 1)",
                                      got=zm)
        if not (np.isfinite(float(self.sigma)) and float(self.sigma) >= 0):
            raise SynthesisInputError(f"sigma: expected a decay shift >= 0 (1/s), got "
                                      f"{self.sigma!r}", field="sigma", expected=">= 0",
                                      got=self.sigma)
        if int(self.starts) < 1:
            raise SynthesisInputError(f"starts: expected >= 1, got {self.starts!r}",
                                      field="starts", expected=">= 1", got=self.starts)
        for k in ("hinf_max", "hinf_weight"):
            v = getattr(self, k)
            if v is not None and not (np.isfinite(float(v)) and float(v) > 0):
                raise SynthesisInputError(f"{k}: expected a finite value > 0, got {v!r}",
                                          field=k, expected="> 0", got=v)


def tune_options(options: TuneOptions | None = None, **overrides) -> TuneOptions:
    """``options`` (default :class:`TuneOptions`) with the named fields replaced;
    an unknown name raises :class:`~pssynth.errors.OptionError` listing the valid ones."""
    return with_overrides(TuneOptions, options, overrides, "tune_decentralized")


class _Objective:
    """The max-min damping objective in the unit box of every station's parameters
    (minimised as its negative), with its evaluation count."""

    def __init__(self, plants, structure, n_st: int, band, sigma: float, hinf=None):
        self.plants, self.structure, self.n_st = plants, structure, n_st
        self.band, self.sigma, self.npar, self.evals = band, sigma, structure.n_params, 0
        self.hinf = hinf if hinf is not None and hinf.gamma is not None else None

    def _penalty(self, P, gradient: bool, K=None, derivs=None):
        if self.hinf is None:
            return 0.0, (np.zeros(P.size) if gradient else None)
        K = _assemble(_local_blocks(self.structure, P, P.shape[0])) if K is None else K
        if gradient and derivs is None:
            derivs = _realization_derivs(self.structure, P)
        return self.hinf.penalty(self.plants, self.structure, P, K,
                                 derivs if gradient else None)

    def to_P(self, z):
        k = self.npar
        return np.array([self.structure.from_unit(z[i * k:(i + 1) * k])
                         for i in range(self.n_st)])

    def jac_z(self, z):
        k = self.npar
        return np.concatenate([self.structure.unit_jacobian(z[i * k:(i + 1) * k])
                               for i in range(self.n_st)])

    def value(self, z):
        """-f(z) without gradient (eigenvalues only)."""
        self.evals += 1
        P = self.to_P(z)
        K = _assemble(_local_blocks(self.structure, P, P.shape[0]))
        return -_evaluate(self.plants, self.structure, P, self.band, gradient=False,
                          sigma=self.sigma, K=K)[0] + self._penalty(P, False, K)[0]

    def __call__(self, z, beta):
        """-f(z) (soft-min with ``beta``, the true minimum with None) and its gradient."""
        self.evals += 1
        P = self.to_P(z)
        K = _assemble(_local_blocks(self.structure, P, P.shape[0]))
        derivs = _realization_derivs(self.structure, P)
        f, g, _ = _evaluate(self.plants, self.structure, P, self.band, beta=beta,
                            sigma=self.sigma, K=K, derivs=derivs)
        pen, gp = self._penalty(P, True, K, derivs)
        return -f + pen, -((g - gp) * self.jac_z(z))


def tune_decentralized(plants: Sequence[Plant], structure=None,
                       options: TuneOptions | None = None, *, performance=None,
                       **overrides) -> TuneResult:
    """Tune one decentralized controller for every scenario plant (max–min damping).

    Parameters
    ----------
    plants : sequence of (A, B, C)
        Scenario plants; input i and output i belong to station i (SISO stations for
        :class:`LeadLagStructure`), D = 0.
    structure : LeadLagStructure or FreeLocalStructure, optional
        The local controller form, the same at every station (default PSS1A lead-lag).
    options : TuneOptions, optional
        Band, starts, continuation, polish, damping requirement, decay shift, budget,
        H-infinity bound; see :class:`TuneOptions`.
    performance : sequence of (B1, C1, D11, D12, D21), optional
        Per scenario plant, its performance channel w -> z
        (:class:`~pssynth.synthesis.algorithms.tuner_hinf.Performance`): the worst-case
        ||T_zw||_inf is reported, and bounded by ``hinf_max``.
    **overrides
        Any field of :class:`TuneOptions` by name (``starts=2``, ``zeta_min=0.1``, ...).

    Returns
    -------
    TuneResult
        ``certificate``: every scenario's closed loop stable (eigenvalues, computed
        again) and, with ``zeta_min``, its band damping at least ``zeta_min``.

    Notes
    -----
    Phases: the distinct scenario plants (:func:`_distinct`), the gain signs at a small
    gain and the screened starts (:func:`_start_points`), per start the soft-min
    continuation, the true minimum and the epigraph SQP (:func:`_run_start`), then the
    certificate recomputed per scenario (:func:`_tune_result`).
    """
    t0 = time.perf_counter()
    opts = tune_options(options, **overrides)
    structure = structure or LeadLagStructure()
    if not plants:
        raise SynthesisInputError("plants: expected at least one scenario plant (A, B, C)",
                                  field="plants", expected=">= 1 plant", got=0)
    n_st = opts.n_stations or (np.asarray(plants[0][1]).shape[1] // structure.n_out)
    all_plants = _check_plants(plants, n_st, structure)
    opts.check()
    all_perfs = _check_performance(performance, all_plants, opts)
    keep = _distinct(all_plants, all_perfs)
    plants = [all_plants[k] for k in keep]
    hinf = (HinfTerm(tuple(all_perfs[k] for k in keep), opts.hinf_max, opts.hinf_weight)
            if all_perfs is not None else None)
    band = tuple(float(b) for b in opts.band_hz) + (bool(opts.guard_below_band),)
    obj = _Objective(plants, structure, n_st, band, float(opts.sigma), hinf)
    log: list[dict] = []
    z_starts = _start_points(obj, opts, log, t0)
    best_z, best_f, start_log = None, -np.inf, []
    for k, z in enumerate(z_starts):
        if opts.time_limit_s is not None and k > 0 and \
                time.perf_counter() - t0 > opts.time_limit_s:
            log.append({"start": k, "skipped": "time limit"})
            _log.info("tune: start %d skipped (time limit %.0f s)", k, opts.time_limit_s)
            continue
        f_start, e0 = -obj(z, None)[0], obj.evals
        z, f_now = _run_start(obj, z, k, opts, log, t0)
        start_log.append({"start": k, "from": f_start, "to": f_now,
                          "evaluations": obj.evals - e0})
        if f_now > best_f:
            best_z, best_f = z.copy(), f_now
    return _tune_result(all_plants, plants, structure, obj.to_P(best_z), opts, log,
                        start_log, obj.evals, t0, all_perfs)


def _check_performance(performance, all_plants, opts: TuneOptions):
    """The checked performance channels (one per plant) or None."""
    if performance is None:
        if opts.hinf_max is not None:
            raise SynthesisInputError(
                "hinf_max: the H-infinity bound needs the performance channels; pass "
                "performance=[(B1, C1, D11, D12, D21), ...], one per plant",
                field="performance", expected="one channel per plant", got=None)
        return None
    perfs = list(performance)
    if len(perfs) != len(all_plants):
        raise SynthesisInputError(f"performance: expected one channel per plant "
                                  f"({len(all_plants)}), got {len(perfs)}",
                                  field="performance", expected=len(all_plants),
                                  got=len(perfs))
    return [Performance.checked(pf, pl[0].shape[0], pl[1].shape[1], pl[2].shape[0],
                                f"performance[{s}]")
            for s, (pf, pl) in enumerate(zip(perfs, all_plants))]


def _distinct(all_plants, all_perfs=None):
    """Indices of the distinct scenario plants (with their performance channels):
    identical ones add nothing to the max-min (a repeated set gives the same design);
    every scenario is still reported."""
    def key(k):
        pl = tuple(all_plants[k])
        if all_perfs is None:
            return pl
        pf = all_perfs[k]
        return pl + (pf.B1, pf.C1, pf.D11, pf.D12, pf.D21)

    keep: list[int] = []
    for k in range(len(all_plants)):
        if not any(all(np.array_equal(a, b) for a, b in zip(key(k), key(q)))
                   for q in keep):
            keep.append(k)
    return keep


def _start_points(obj: _Objective, opts: TuneOptions, log: list, t0: float):
    """``initial`` (if given) and the best of ``screen`` random candidates per random
    start, each station's gain drawn with the sign that raises f at a small gain."""
    structure, n_st, npar, seed = obj.structure, obj.n_st, obj.npar, opts.seed
    rng = np.random.default_rng(seed)
    zero_start = [structure.start(np.random.default_rng(seed + 7919 * (i + 1)), sign=0.0)
                  for i in range(n_st)]
    _, g_ref = obj(np.concatenate(zero_start), opts.betas[0] if opts.betas else None)
    signs = []
    for i in range(n_st):
        gk = -g_ref[i * npar] if structure.names[0] == "K" else 1.0
        signs.append(1.0 if gk >= 0 else -1.0)
    z_starts = []
    if opts.initial is not None:
        z_starts.append(np.concatenate([structure.to_unit(np.asarray(p, float))
                                        for p in opts.initial]))
    # screening: cheap (eigenvalues only)
    n_rand = int(opts.starts) - len(z_starts)
    if n_rand > 0:
        cands = [np.concatenate([structure.start(rng, sign=signs[i]) for i in range(n_st)])
                 for _ in range(max(1, int(opts.screen)) * n_rand)]
        fc = np.array([-obj.value(c) for c in cands])
        keep = np.argsort(-fc)[:n_rand]
        log.append({"screened": len(cands), "best": float(fc[keep[0]]),
                    "median": float(np.median(fc)), "elapsed_s": time.perf_counter() - t0})
        z_starts += [cands[i] for i in keep]
    return z_starts


def _run_start(obj: _Objective, z, k: int, opts: TuneOptions, log: list, t0: float):
    """One start: L-BFGS-B on the soft-min for each beta, then on the true minimum, then
    (``polish``) the epigraph SQP. With an H-infinity bound the smooth stages maximise
    the damping alone and a continuation of epigraph SQPs then lowers the bound from the
    norm reached to ``hinf_max`` (:func:`_hinf_levels`), each from the last point.
    Returns (z, merit): the worst damping less the bound's penalty."""
    bounds = [(0.0, 1.0)] * (obj.n_st * obj.npar)
    hinf, obj.hinf = obj.hinf, None
    try:
        for beta in list(opts.betas) + [None]:
            res = minimize(obj, z, args=(beta,), jac=True, method="L-BFGS-B",
                           bounds=bounds, options={"maxiter": int(opts.max_iter),
                                                   "ftol": 1e-10, "gtol": 1e-8})
            z = np.clip(res.x, 0.0, 1.0)
            _log_stage(log, opts, t0, k, beta if beta is not None else "min",
                       -obj(z, None)[0], res)
    finally:
        obj.hinf = hinf
    f_now = -obj.value(z)
    if not opts.polish and hinf is None:
        return z, f_now
    levels, retries = _hinf_levels(obj, z), 0
    while levels:
        level = levels.pop(0)
        term = None if hinf is None else dataclasses.replace(hinf, gamma=level)
        z, _, res = _polish_epigraph(obj.plants, obj.structure, z, obj.n_st, obj.band,
                                     n_low=opts.n_low, max_iter=opts.polish_iter,
                                     to_P=obj.to_P, jac_z=obj.jac_z, sigma=obj.sigma,
                                     hinf=term)
        f_now = -obj.value(z)            # the merit of every start: the final bound's
        _log_stage(log, opts, t0, k, "epigraph", f_now, res,
                   **({} if hinf is None else {"hinf_level": level}))
        if hinf is not None and retries < _HINF_RETRIES:
            h = _worst_norm(obj, z)
            if np.isfinite(h) and h > level * (1 + 1e-3):
                # the level was not reached from here: go half-way (geometrically)
                # first, then try it again
                levels = [float(np.sqrt(h * level)), level] + levels
                retries += 1
    if hinf is not None and not _worst_norm(obj, z) <= float(hinf.gamma):
        z, f_now = _gain_scaled_start(obj, z, opts, log, t0, k)
    return z, f_now


def _gain_scaled_start(obj: _Objective, z, opts: TuneOptions, log: list, t0: float,
                       k: int):
    """Where the continuation ends above the bound (an SQP stuck at a nonsmooth peak):
    scale every station's gain K by the largest t in [0, 1] (bisection) whose loop meets
    the bound - t = 0 is the open loop, which must meet it - then the epigraph SQP at
    the bound from there. Structures without a gain K on a linear scale through 0 keep
    ``z``. Returns (z, merit)."""
    box = getattr(obj.structure, "_box", None)
    lo, hi, lg = box()[0] if box is not None else (0.0, 0.0, True)
    target = float(obj.hinf.gamma) * (1.0 - _HINF_INSIDE)
    if obj.structure.names[0] != "K" or lg or not lo < 0.0 < hi:
        return z, -obj.value(z)
    idx = np.arange(obj.n_st) * obj.npar
    gains = lo + (hi - lo) * z[idx]

    def scaled(t):
        zz = z.copy()
        zz[idx] = (t * gains - lo) / (hi - lo)
        return zz

    def ok(t):
        zz = scaled(t)
        return _worst_norm(obj, zz) <= target and -obj.value(zz) > -1.0

    if not ok(0.0):
        return z, -obj.value(z)
    a, b = 0.0, 1.0
    for _ in range(30):
        m = 0.5 * (a + b)
        a, b = (m, b) if ok(m) else (a, m)
    zs = scaled(a)
    term = dataclasses.replace(obj.hinf, gamma=target)
    zs, _, res = _polish_epigraph(obj.plants, obj.structure, zs, obj.n_st, obj.band,
                                  n_low=opts.n_low, max_iter=opts.polish_iter,
                                  to_P=obj.to_P, jac_z=obj.jac_z, sigma=obj.sigma,
                                  hinf=term)
    f_now = -obj.value(zs)
    _log_stage(log, opts, t0, k, "epigraph", f_now, res, hinf_level=target,
               gain_scale=a)
    return zs, f_now


def _log_stage(log: list, opts: TuneOptions, t0: float, k: int, stage, value, res,
               **extra) -> None:
    """One iteration-log entry (and the progress callback)."""
    entry = {"start": k, "beta": stage, "worst_damping": value,
             "iterations": int(res.nit), "evaluations": int(res.nfev),
             "status": str(res.message), "elapsed_s": time.perf_counter() - t0, **extra}
    log.append(entry)
    _log.info("tune start %d beta %s: worst damping %.4f (%d it)", k, stage, value,
              res.nit)
    if opts.progress is not None:
        opts.progress(entry)


def _hinf_levels(obj: _Objective, z) -> list:
    """The bounds of the H-infinity continuation: from the worst-case norm at ``z``
    down to ``hinf_max`` (less 1e-4 of it) by factors of at most 2 (at most 8 levels),
    or that one level when it is met already (``[None]`` without a bound)."""
    if obj.hinf is None:
        return [None]
    gamma = float(obj.hinf.gamma)
    h = _worst_norm(obj, z)
    # the last level a little inside the bound: SLSQP meets its constraints to about
    # 1e-6 (relative), the certificate checks the bound itself to 1e-6
    target = gamma * (1.0 - _HINF_INSIDE)
    if not np.isfinite(h) or h <= target:
        return [target]
    n = int(min(8, np.ceil(np.log2(h / target))))
    return [target * (h / target) ** ((n - i) / n) for i in range(1, n + 1)]


#: Relative margin of the last H-infinity level inside ``hinf_max``.
_HINF_INSIDE = 1e-4
#: Extra levels a start may insert where an SQP ends above its level.
_HINF_RETRIES = 8


def _worst_norm(obj: _Objective, z) -> float:
    """The worst-case ||T_zw||_inf over the distinct plants at ``z``."""
    P = obj.to_P(z)
    K = _assemble(_local_blocks(obj.structure, P, P.shape[0]))
    return max(v for v, _ in obj.hinf.values(obj.plants, obj.structure, P, K))


def _hinf_report(all_plants, all_perfs, structure, P, opts: TuneOptions, per, reasons):
    """The independent H-infinity check: per-scenario norms into ``per``, a reason
    when ``hinf_max`` is exceeded; returns the worst-case norm (nan without channels)."""
    if all_perfs is None:
        return float("nan")
    K = _assemble(_local_blocks(structure, P, P.shape[0]))
    worst, norms = worst_hinf_verified(all_plants, all_perfs, K)
    for p, h in zip(per, norms):
        p["hinf_norm"] = h
    if opts.hinf_max is not None and not worst <= float(opts.hinf_max) * (1 + 1e-6):
        bad = [i for i, h in enumerate(norms) if not h <= float(opts.hinf_max) * (1 + 1e-6)]
        reasons.append(f"worst-case H-infinity norm {worst:.4g} above hinf_max "
                       f"{float(opts.hinf_max):.4g} in scenarios {bad}")
    return worst


def _tune_result(all_plants, plants, structure, P, opts: TuneOptions, log, start_log,
                 evals: int, t0: float, all_perfs=None) -> TuneResult:
    """The certificate recomputed per scenario (eigenvalues, and the H-infinity norms
    of the performance channels) and the result."""
    lo, hi = (float(b) for b in opts.band_hz)
    sigma, zeta_min = float(opts.sigma), opts.zeta_min
    n_st = len(P)
    names = (tuple(opts.names) if opts.names is not None
             else tuple(f"station{i}" for i in range(n_st)))
    per = _per_scenario(all_plants, structure, P, (lo, hi))
    worst = min(p["least_damping"] for p in per)
    bind = int(np.argmin([p["least_damping"] for p in per]))
    stable = all(p["spectral_abscissa"] < 0 for p in per)
    reasons = []
    if not stable:
        bad = [i for i, p in enumerate(per) if p["spectral_abscissa"] >= 0]
        reasons.append(f"closed loop unstable in scenarios {bad}")
    elif sigma > 0 and not all(p["spectral_abscissa"] <= -sigma for p in per):
        bad = [i for i, p in enumerate(per) if p["spectral_abscissa"] > -sigma]
        reasons.append(f"decay shift: spectral abscissa above -sigma = {-sigma:g} in "
                       f"scenarios {bad}")
    if zeta_min is not None and not worst >= zeta_min:
        reasons.append(f"worst-case damping {worst:.4f} below zeta_min {zeta_min:.4f} "
                       f"(scenario {bind})")
    hinf = _hinf_report(all_plants, all_perfs, structure, P, opts, per, reasons)
    cert = Certificate(certified=not reasons, reasons=tuple(reasons),
                       spectral_abscissa=max(p["spectral_abscissa"] for p in per),
                       min_damping=worst, hinf_norm=hinf if np.isfinite(hinf) else None,
                       details={"per_scenario": per, "band_hz": [lo, hi],
                                "hinf_max": opts.hinf_max})
    local = []
    for i in range(n_st):
        A, B, C, D = (np.real(M) for M in structure.realize(P[i]))
        local.append(StateSpaceController(A, B, C, D, name=names[i]))
    spread = [s["to"] for s in start_log]
    return TuneResult(
        algorithm="tune_decentralized (max-min damping: soft-min continuation, L-BFGS-B, "
                  "epigraph SQP)",
        controller=DecentralizedController(tuple(local)),
        bounds={"worst_damping": worst, "starts_spread": [min(spread), max(spread)],
                "worst_hinf_norm": hinf},
        solver={"name": "scipy.optimize L-BFGS-B", "status": "ok", "evaluations": evals},
        iterations=tuple(log), timings={"compile_s": 0.0,
                                        "solve_s": time.perf_counter() - t0,
                                        "total_s": time.perf_counter() - t0},
        certificate=cert,
        settings={"structure": type(structure).__name__, "band_hz": [lo, hi],
                  "starts": int(opts.starts), "seed": int(opts.seed),
                  "betas": list(opts.betas), "max_iter": int(opts.max_iter),
                  "zeta_min": zeta_min, "sigma": sigma, "n_scenarios": len(all_plants),
                  "n_distinct": len(plants)},
        versions=package_versions(), success=cert.certified,
        message=(f"worst-case least damping {worst:.4f} over {len(all_plants)} scenarios "
                 f"(binding scenario {bind})"),
        parameters=tuple(structure.describe(P[i]) for i in range(n_st)),
        worst_damping=worst, per_scenario=tuple(per), binding_scenario=bind,
        starts=tuple(start_log))
