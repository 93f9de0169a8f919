"""System norms and modal measures computed independently of any LMI.

- :func:`hinf_norm` - H-infinity norm: Slycot ``ab13dd`` where installed, else (or on
  request) a Hamiltonian-bisection algorithm in the style of Boyd-Balakrishnan and
  Bruinsma-Steinbuch that needs nothing but numpy/scipy.
- :func:`h2_norm` - H2 norm from the observability Gramian (eqs. 5.69-5.70).
- :func:`spectral_abscissa`, :func:`damping_ratios`, :func:`least_damping`.

Every function accepts a ``control.StateSpace``, a
:class:`~pssynth.synthesis.results.StateSpaceController`, or a tuple ``(A, B, C, D)``.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from pssynth.errors import SynthesisInputError

__all__ = ["hinf_norm", "hinf_norm_hamiltonian", "hinf_norm_slycot", "h2_norm",
           "spectral_abscissa", "damping_ratios", "least_damping", "freqresp_sigma_max",
           "have_slycot", "as_abcd"]


def have_slycot() -> bool:
    """True if Slycot can be imported."""
    try:
        import slycot  # noqa: F401
    except ImportError:
        return False
    return True


def as_abcd(sys) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return float arrays (A, B, C, D) of a state-space system.

    Parameters
    ----------
    sys : control.StateSpace, StateSpaceController, or tuple (A, B, C, D)
    """
    if isinstance(sys, (tuple, list)):
        if len(sys) != 4:
            raise SynthesisInputError(f"sys: expected (A, B, C, D), got {len(sys)} items",
                                      field="sys", expected=4, got=len(sys))
        A, B, C, D = sys
    else:
        A, B, C, D = sys.A, sys.B, sys.C, sys.D
    A = np.atleast_2d(np.asarray(A, dtype=float))
    D = np.atleast_2d(np.asarray(D, dtype=float))
    n = A.shape[0] if A.size else 0
    B = np.asarray(B, dtype=float).reshape(n, D.shape[1])
    C = np.asarray(C, dtype=float).reshape(D.shape[0], n)
    A = A.reshape(n, n)
    for name, M in (("A", A), ("B", B), ("C", C), ("D", D)):
        if not np.all(np.isfinite(M)):
            raise SynthesisInputError(f"{name}: expected finite entries, got NaN/inf",
                                      field=name, expected="finite", got="nan/inf")
    return A, B, C, D


# ------------------------------------------------------------------------ modal measures

def _eigs(sys_or_A) -> np.ndarray:
    if isinstance(sys_or_A, np.ndarray) and sys_or_A.ndim == 1:
        return sys_or_A.astype(complex)
    if isinstance(sys_or_A, np.ndarray) or (isinstance(sys_or_A, list)
                                             and np.ndim(sys_or_A) == 2):
        A = np.asarray(sys_or_A, dtype=float)
    else:
        A = as_abcd(sys_or_A)[0]
    return np.linalg.eigvals(A) if A.size else np.zeros(0, complex)


def spectral_abscissa(sys_or_A) -> float:
    """max Re(lambda) over the eigenvalues (of A, a system, or a 1-D eigenvalue array).

    Returns ``-inf`` for a system without states.
    """
    ev = _eigs(sys_or_A)
    return float(np.max(ev.real)) if ev.size else float("-inf")


def damping_ratios(eigs) -> np.ndarray:
    """Damping ratios zeta = -Re(lambda)/|lambda| (0 for lambda = 0)."""
    ev = np.asarray(eigs, dtype=complex)
    mag = np.abs(ev)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(mag > 0, -ev.real / np.where(mag > 0, mag, 1.0), 0.0)
    return z


def least_damping(sys_or_A, *, oscillatory_only: bool = False,
                  imag_tol: float = 1e-6) -> float | None:
    """Least damping ratio of the modes.

    Parameters
    ----------
    sys_or_A : system, matrix A, or 1-D eigenvalue array
    oscillatory_only : bool
        If True, consider only modes with |Im(lambda)| > ``imag_tol`` (rad/s).
    imag_tol : float
        Threshold on the imaginary part defining an oscillatory mode.

    Returns
    -------
    float or None
        The minimum damping ratio; ``None`` if no mode qualifies.
    """
    ev = _eigs(sys_or_A)
    if oscillatory_only:
        ev = ev[np.abs(ev.imag) > imag_tol]
    if ev.size == 0:
        return None
    return float(np.min(damping_ratios(ev)))


# ------------------------------------------------------------------------ H2 norm

def h2_norm(sys) -> float:
    """H2 norm ||C (sI - A)^-1 B + D||_2 from the observability Gramian.

    Solves A' W + W A + C' C = 0 and returns sqrt(tr(B' W B)) (eqs. 5.69-5.70).

    Returns ``inf`` if A is not Hurwitz or D is nonzero (the norm is unbounded).

    Examples
    --------
    >>> round(h2_norm(([[-2.0]], [[1.0]], [[1.0]], [[0.0]])), 12)  # 1/sqrt(2a)
    0.5
    """
    A, B, C, D = as_abcd(sys)
    if np.any(D != 0.0):
        return float("inf")
    if A.size == 0:
        return 0.0
    if spectral_abscissa(A) >= 0:
        return float("inf")
    W = sla.solve_continuous_lyapunov(A.T, -C.T @ C)
    val = float(np.trace(B.T @ W @ B))
    return float(np.sqrt(max(val, 0.0)))


# ------------------------------------------------------------------------ H-infinity norm

def freqresp_sigma_max(sys, omega) -> np.ndarray:
    """Largest singular value of G(j omega) at each frequency (rad/s)."""
    A, B, C, D = as_abcd(sys)
    n = A.shape[0]
    out = []
    if n:
        # Hessenberg form makes every frequency point O(n^2) instead of O(n^3)
        H, Q = sla.hessenberg(A, calc_q=True)
        Bh, Ch = Q.T @ B, C @ Q
    for w in np.atleast_1d(omega):
        if n:
            G = Ch @ np.linalg.solve(1j * w * np.eye(n) - H, Bh) + D
        else:
            G = D.astype(complex)
        out.append(np.linalg.norm(G, 2) if G.size else 0.0)
    return np.array(out, dtype=float)


def hinf_norm_slycot(sys, *, tol: float = 1e-10) -> tuple[float, float]:
    """H-infinity norm and peak frequency (rad/s) by Slycot ``ab13dd``.

    Returns ``(inf, nan)`` for an unstable A.
    """
    from slycot import ab13dd
    A, B, C, D = as_abcd(sys)
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    if m == 0 or p == 0:
        return 0.0, 0.0
    if n == 0:
        return float(np.linalg.norm(D, 2)), 0.0
    if spectral_abscissa(A) >= 0:
        return float("inf"), float("nan")
    gpeak, fpeak = ab13dd("C", "I", "S", "D", n, m, p, A, np.eye(n), B, C, D, tol)
    return float(gpeak), float(fpeak)


def _hamiltonian(A, B, C, D, gamma):
    m = B.shape[1]
    R = gamma ** 2 * np.eye(m) - D.T @ D
    Rinv_DtC = np.linalg.solve(R, D.T @ C)
    Rinv_Bt = np.linalg.solve(R, B.T)
    A_h = A + B @ Rinv_DtC
    G = B @ Rinv_Bt
    # I + D R^-1 D' = gamma^2 (gamma^2 I - D D')^-1
    p = C.shape[0]
    S = gamma ** 2 * np.linalg.solve(gamma ** 2 * np.eye(p) - D @ D.T, C)
    Q = -C.T @ S
    return np.block([[A_h, G], [Q, -A_h.T]])


def _imag_axis_freqs(Hm, rtol=1e-7):
    """Distinct |omega| >= 0 of the eigenvalues of Hm on the imaginary axis."""
    ev = np.linalg.eigvals(Hm)
    on = ev[np.abs(ev.real) <= rtol * np.maximum(1.0, np.abs(ev))]
    w = np.sort(np.abs(on.imag))
    if w.size > 1:
        keep = np.concatenate([[True], np.diff(w) > 1e-10 * max(1.0, w[-1])])
        w = w[keep]
    return w


def hinf_norm_hamiltonian(sys, *, rtol: float = 1e-9, max_iter: int = 100,
                          ) -> tuple[float, float]:
    """H-infinity norm by Hamiltonian iteration (no Slycot needed).

    The two-step algorithm of Boyd-Balakrishnan (1990) and Bruinsma-Steinbuch (1990):
    for gamma above sigma_max(D) the Hamiltonian

        H(gamma) = [[A + B R^-1 D'C, B R^-1 B'], [-C'(I + D R^-1 D')C, -(A + B R^-1 D'C)']],
        R = gamma^2 I - D'D,

    has an eigenvalue j*omega iff gamma is a singular value of G(j*omega). Starting
    from a lower bound (sigma_max at 0, infinity and near the poles), gamma = (1+2 rtol)
    * lower bound is tested; the imaginary-axis eigenvalues bracket intervals where
    sigma_max(G) > gamma and the new lower bound is the largest sigma_max at their
    midpoints. Convergence is quadratic.

    Returns
    -------
    (norm, peak_frequency) : tuple of float
        ``(inf, nan)`` if A is not Hurwitz.
    """
    A, B, C, D = as_abcd(sys)
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    if m == 0 or p == 0:
        return 0.0, 0.0
    sig_d = float(np.linalg.norm(D, 2)) if D.size else 0.0
    if n == 0:
        return sig_d, 0.0
    poles = np.linalg.eigvals(A)
    if np.max(poles.real) >= 0:
        return float("inf"), float("nan")
    # initial lower bound: omega = 0, infinity and the "resonant" frequencies of poles
    cand = [0.0]
    for lam in poles:
        if abs(lam.imag) > 0:
            r = abs(lam.real / lam)
            cand.append(abs(lam) * np.sqrt(max(1 - 2 * r * r, 0.0)) or abs(lam.imag))
            cand.append(abs(lam.imag))
        else:
            cand.append(abs(lam))
    cand = np.array(cand)
    sig = freqresp_sigma_max((A, B, C, D), cand)
    k = int(np.argmax(sig))
    lb, w_peak = float(sig[k]), float(cand[k])
    if sig_d >= lb:
        lb, w_peak = sig_d, float("inf")
    if lb == 0.0:
        return 0.0, 0.0
    for _ in range(max_iter):
        gamma = (1.0 + 2.0 * rtol) * lb
        w = _imag_axis_freqs(_hamiltonian(A, B, C, D, gamma))
        if w.size == 0:
            return float(lb), float(w_peak)
        mids = (w[:-1] + w[1:]) / 2.0 if w.size > 1 else w
        mids = np.concatenate([mids, w])
        s = freqresp_sigma_max((A, B, C, D), mids)
        k = int(np.argmax(s))
        if s[k] <= lb * (1.0 + rtol):
            return float(lb), float(w_peak)
        lb, w_peak = float(s[k]), float(mids[k])
    return float(lb), float(w_peak)


def hinf_norm(sys, *, method: str = "auto", rtol: float = 1e-9) -> float:
    """H-infinity norm of ``sys``; ``inf`` if A is not Hurwitz.

    Parameters
    ----------
    sys : control.StateSpace, StateSpaceController or (A, B, C, D)
    method : {"auto", "slycot", "hamiltonian"}
        ``"auto"`` uses Slycot ``ab13dd`` where installed, else the Hamiltonian
        iteration of :func:`hinf_norm_hamiltonian`.
    rtol : float
        Relative accuracy.

    Examples
    --------
    >>> sys = ([[-4.0]], [[1.0]], [[1.0]], [[0.0]])     # 1/(s + 4): norm 1/4
    >>> round(hinf_norm(sys, method="hamiltonian"), 9)
    0.25
    """
    if method == "auto":
        method = "slycot" if have_slycot() else "hamiltonian"
    if method == "slycot":
        return hinf_norm_slycot(sys, tol=max(rtol, 1e-12))[0]
    if method == "hamiltonian":
        return hinf_norm_hamiltonian(sys, rtol=rtol)[0]
    raise SynthesisInputError(
        f"method: expected 'auto', 'slycot' or 'hamiltonian', got {method!r}",
        field="method", expected=("auto", "slycot", "hamiltonian"), got=method)
