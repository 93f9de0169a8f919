"""Decentralized fixed modes: the eigenvalues no decentralized controller moves.

Wang and Davison (1973): for a plant x' = A x + sum_i B_i u_i, y_i = C_i x with station
inputs u_i and outputs y_i, an eigenvalue lambda of A is a *decentralized fixed mode* if
it is an eigenvalue of A + B K_D C for every block-diagonal K_D = diag(K_1, ..., K_N).
A decentralized controller - static or dynamic, of any order - stabilises the plant if
and only if every fixed mode lies in the open left half-plane, so an unstable or
imaginary-axis fixed mode rules out every decentralized design before any LMI is
formed. (Algorithms I-III of Chapter 5 need a strictly stable closed loop: their
Lyapunov inequalities are infeasible when such a mode exists.)

Numerically, the fixed modes are the eigenvalues of A that remain eigenvalues of
A + B K_r C for a few random block-diagonal gains K_r: for a non-fixed eigenvalue the
set of gains that keep it is of measure zero. On a power system the typical case is the
common frequency mode (every machine's speed offset by the same amount) of a system
with neither governors nor machine damping: lambda = 0, and the washout of every PSS
hides a constant speed from it.
"""

from __future__ import annotations

import numpy as np

from pssynth.errors import SynthesisInputError

__all__ = ["decentralized_fixed_modes", "require_no_unstable_fixed_modes"]


def _station_gain(rng: np.random.Generator, partition, scale: float) -> np.ndarray:
    """A random block-diagonal gain (m_i x p_i blocks) of entries N(0, scale^2)."""
    m = sum(int(p[1]) for p in partition)
    q = sum(int(p[2]) for p in partition)
    K = np.zeros((m, q))
    r = c = 0
    for _, mi, pi in partition:
        K[r:r + mi, c:c + pi] = rng.standard_normal((mi, pi)) * scale
        r += mi
        c += pi
    return K


def decentralized_fixed_modes(A, B, C, partition, *, trials: int = 3,
                              seed: int = 0) -> np.ndarray:
    """The decentralized fixed modes of (A, B, C) for the station ``partition``.

    Parameters
    ----------
    A, B, C : array_like
        The plant (n x n, n x m, q x n); the columns of B and the rows of C are ordered
        by station.
    partition : sequence of (n_i, m_i, p_i)
        Per station its state count (not used here), inputs and outputs.
    trials, seed : int
        Random block-diagonal gains tried (reproducible), each scaled so that
        ||B K C|| is of the size of ||A||: every eigenvalue that is not fixed moves by
        a finite amount, a fixed one only by round-off.

    Returns
    -------
    ndarray of complex
        The fixed modes (eigenvalues of A), sorted by real part, largest first.

    Notes
    -----
    An eigenvalue lambda_k of A counts as kept by a trial when the closed loop has an
    eigenvalue within 1e4 eps kappa_k max(||A||, ||A + B K C||) of it, kappa_k the
    eigenvalue's condition number ||w_k|| ||v_k|| / |w_k* v_k| (the round-off bound of
    its computed position, with a safety factor), at most 1e-8 max(1, ||A||): a nearly
    defective fixed mode may then be missed (the LMIs fail later instead), a movable
    one is never reported.
    """
    import scipy.linalg as sla

    A = np.asarray(A, float)
    B = np.asarray(B, float)
    C = np.asarray(C, float)
    lam, W, V = sla.eig(A, left=True, right=True)
    if B.size == 0 or C.size == 0:
        return lam[np.argsort(-lam.real)]
    nA = max(np.linalg.norm(A, 2), 1.0)
    kappa = (np.linalg.norm(W, axis=0) * np.linalg.norm(V, axis=0)
             / np.maximum(np.abs(np.sum(W.conj() * V, axis=0)), 1e-300))
    rng = np.random.default_rng(seed)
    scale = nA / max(np.linalg.norm(B, 2) * np.linalg.norm(C, 2), 1e-300)
    eps = np.finfo(float).eps
    keep = np.ones(lam.size, bool)
    for _ in range(int(trials)):
        Acl = A + B @ _station_gain(rng, partition, scale) @ C
        tol = np.minimum(1e4 * eps * kappa * max(nA, np.linalg.norm(Acl, 2)), 1e-8 * nA)
        mu = np.linalg.eigvals(Acl)
        keep &= np.array([np.min(np.abs(mu - x)) <= t for x, t in zip(lam, tol)])
        if not keep.any():
            break
    out = lam[keep]
    return out[np.argsort(-out.real)]


def require_no_unstable_fixed_modes(plant, who: str, alpha: float = 0.0) -> None:
    """Raise :class:`SynthesisInputError` if ``plant`` (an InterconnectedPlant: its A, B,
    C and partition) has a decentralized fixed mode with real part >= -alpha (minus a
    round-off tolerance): no decentralized controller stabilises it (at decay rate
    ``alpha``), so the LMIs of Algorithms I-III cannot be feasible."""
    A = np.asarray(plant.A, float)
    tol = 1e-9 * max(1.0, np.linalg.norm(A, 2))
    fixed = decentralized_fixed_modes(A, plant.B, plant.C, plant.partition)
    bad = fixed[fixed.real >= -float(alpha) - tol]
    if not bad.size:
        return
    shown = ", ".join(f"{x.real:.3g}{x.imag:+.3g}j" for x in bad[:4])
    raise SynthesisInputError(
        f"{who}: the plant has {bad.size} decentralized fixed mode(s) with real part >= "
        f"{0.0 - float(alpha):g} ({shown}): an eigenvalue that no decentralized controller, "
        "static or dynamic, moves (it stays an eigenvalue of A + B K_D C for every "
        "block-diagonal K_D), so no decentralized design can make the loop stable. "
        "Remove the mode from the plant (e.g. a zero mode of a power system without "
        "governors or machine damping, which every PSS washout hides) or change the "
        "station inputs/outputs so that some station sees and moves it",
        field="plant", expected="no decentralized fixed mode in Re >= -alpha",
        got=shown)
