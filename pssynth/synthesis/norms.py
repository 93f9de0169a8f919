"""System norms and modal measures computed independently of any LMI.

- :func:`hinf_norm` - H-infinity norm: Slycot ``ab13dd`` where installed, else (or on
  request) a Hamiltonian-bisection algorithm in the style of Boyd-Balakrishnan and
  Bruinsma-Steinbuch that needs nothing but numpy/scipy.
- :func:`hinf_peak` - the norm with its peak frequency (AB13DD, falling back to the
  Hamiltonian iteration when Slycot is missing or fails); :func:`hinf_norm_verified` -
  the larger of the two, the figure every certificate reports.
- :func:`h2_norm` - H2 norm from the observability Gramian (eqs. 5.69-5.70).
- :func:`spectral_abscissa`, :func:`damping_ratios`, :func:`least_damping`.

Every function accepts a ``control.StateSpace``, a
:class:`~pssynth.synthesis.results.StateSpaceController`, or a tuple ``(A, B, C, D)``.

Discrete time: :func:`hinf_norm` and :func:`h2_norm` take ``dt`` (a sampling time > 0;
a discrete ``control.StateSpace`` carries its own). The H-infinity norm is then
sup over the unit circle, by AB13DD with ``dico='D'`` or, without Slycot, by the
Hamiltonian iteration on the bilinear (Cayley) transform z = (1 + s) / (1 - s), which
maps the unit circle onto the imaginary axis and keeps the norm; the H2 norm is
sqrt(tr(B'WB + D'D)) with W = A'WA + C'C (the discrete Lyapunov equation). Stability
means spectral radius < 1.
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.linalg as sla

from pssynth.errors import SynthesisInputError

_LOG = logging.getLogger(__name__)

__all__ = ["hinf_norm", "hinf_peak", "hinf_norm_verified", "hinf_norm_hamiltonian",
           "hinf_norm_slycot", "h2_norm",
           "spectral_abscissa", "spectral_radius", "eig_left_right", "damping_ratios",
           "damping_sensitivities", "least_damping", "freqresp_sigma_max",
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

def _dt_of(sys, dt):
    """The sampling time: ``dt`` if given, else a discrete StateSpace's own (None: CT)."""
    if dt is not None:
        from pssynth.synthesis.plant import check_dt
        return check_dt(dt)
    sdt = getattr(sys, "dt", None)
    if sdt is True:
        raise SynthesisInputError("sys: expected dt = 0 or a sampling time > 0, got "
                                  "dt=True (unspecified)", field="dt",
                                  expected="0 or > 0", got=sdt)
    if sdt in (None, 0) or isinstance(sys, (tuple, list)):
        return None
    return float(sdt)


def spectral_radius(sys_or_A) -> float:
    """max |eig(A)| (0 for an empty A)."""
    ev = _eigs(sys_or_A)
    return float(np.max(np.abs(ev))) if ev.size else 0.0


def _bilinear(A, B, C, D):
    """Continuous (A_c, B_c, C_c, D_c) with G_c(s) = G_d((1 + s) / (1 - s)).

    A_c = (A - I)(A + I)^-1, B_c = sqrt(2) (A + I)^-1 B, C_c = sqrt(2) C (A + I)^-1,
    D_c = D - C (A + I)^-1 B; |z| < 1 maps onto Re s < 0, the unit circle onto the
    imaginary axis, so stability and the H-infinity norm are kept (A must not have the
    eigenvalue -1, which a stable A has not)."""
    n = A.shape[0]
    Ai = np.linalg.inv(A + np.eye(n))
    return ((A - np.eye(n)) @ Ai, np.sqrt(2.0) * Ai @ B, np.sqrt(2.0) * C @ Ai,
            D - C @ Ai @ B)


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


def damping_sensitivities(lam, dlam) -> tuple[np.ndarray, np.ndarray]:
    """Damping ratios of eigenvalues and their first-order changes.

    Parameters
    ----------
    lam : (k,) complex array
        Eigenvalues lambda = x + jy (none at 0).
    dlam : (k, p) complex array
        Their derivatives in p parameters (e.g. from the left and right eigenvectors,
        d lambda = w^H dA v / w^H v).

    Returns
    -------
    zeta, dzeta : (k,) and (k, p) arrays
        zeta = -x / |lambda| and d zeta = (-y^2 dx + x y dy) / |lambda|^3.
    """
    lam, dlam = np.asarray(lam), np.asarray(dlam)
    x, y, r = lam.real, lam.imag, np.abs(lam)
    return -x / r, ((-y ** 2 / r ** 3)[:, None] * dlam.real
                    + (x * y / r ** 3)[:, None] * dlam.imag)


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


def eig_left_right(A: np.ndarray):
    """Eigenvalues with right (columns of V) and left (columns of W) eigenvectors.

    W = V^-H (so w_k* v_k = 1) when V is well conditioned; otherwise (a defective or
    nearly defective eigenvalue, e.g. two equal controller lags) LAPACK's left
    eigenvectors, normalised per eigenvalue. A defective eigenvalue has no finite
    sensitivity; its vectors are returned as LAPACK gives them.
    """
    import warnings

    lam, V = sla.eig(A, check_finite=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", sla.LinAlgWarning)
        try:
            Wh = sla.inv(V, check_finite=False)
            # an inverse that does not reproduce I marks an ill-conditioned V
            if np.abs(Wh @ V - np.eye(V.shape[0])).max() < 1e-6:
                return lam, Wh.conj().T, V
        except (sla.LinAlgError, sla.LinAlgWarning, ValueError):
            pass
    lam, W, V = sla.eig(A, left=True, right=True)
    s = np.sum(W.conj() * V, axis=0)
    s = np.where(np.abs(s) > 1e-300, s, 1.0)
    return lam, W / s.conj(), V


# ------------------------------------------------------------------------ H2 norm

def h2_norm(sys, *, dt: float | None = None) -> float:
    """H2 norm ||C (sI - A)^-1 B + D||_2 from the observability Gramian.

    Solves A' W + W A + C' C = 0 and returns sqrt(tr(B' W B)) (eqs. 5.69-5.70).
    Discrete time (``dt`` or a discrete StateSpace): W = A' W A + C' C and
    sqrt(tr(B' W B + D' D)) (the sum of the squared impulse-response matrices; ``dt``
    is not a factor, as in MATLAB's ``norm(sys, 2)`` for discrete systems).

    Returns ``inf`` if A is not stable (Hurwitz, or spectral radius >= 1) or, in
    continuous time, D is nonzero (the norm is unbounded; entries up to 1e-12 count as
    rounding and are ignored).

    Examples
    --------
    >>> round(h2_norm(([[-2.0]], [[1.0]], [[1.0]], [[0.0]])), 12)  # 1/sqrt(2a)
    0.5
    """
    dtv = _dt_of(sys, dt)
    A, B, C, D = as_abcd(sys)
    if dtv is not None:
        d2 = float(np.sum(D * D))
        if A.size == 0:
            return float(np.sqrt(d2))
        if spectral_radius(A) >= 1.0:
            return float("inf")
        W = sla.solve_discrete_lyapunov(A.T, C.T @ C)
        val = float(np.trace(B.T @ W @ B)) + d2
        return float(np.sqrt(max(val, 0.0)))
    if D.size and np.max(np.abs(D)) > 1e-12:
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


def hinf_norm_slycot(sys, *, tol: float = 1e-10, dt: float | None = None
                     ) -> tuple[float, float]:
    """H-infinity norm and peak frequency (rad/s) by Slycot ``ab13dd``.

    With ``dt`` (discrete time) AB13DD runs with ``dico='D'`` (sup over the unit
    circle); the peak frequency is then in rad/sample divided by ``dt`` (rad/s).
    Returns ``(inf, nan)`` for an unstable A.
    """
    from slycot import ab13dd
    dtv = _dt_of(sys, dt)
    A, B, C, D = as_abcd(sys)
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    if m == 0 or p == 0:
        return 0.0, 0.0
    if n == 0:
        return float(np.linalg.norm(D, 2)), 0.0
    if dtv is not None:
        if spectral_radius(A) >= 1.0:
            return float("inf"), float("nan")
        gpeak, fpeak = ab13dd("D", "I", "S", "D", n, m, p, A, np.eye(n), B, C, D, tol)
        return float(gpeak), float(fpeak) / dtv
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
                          dt: float | None = None) -> tuple[float, float]:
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

    Discrete time (``dt``): the iteration runs on the bilinear transform of the system
    (:func:`_bilinear`), which has the same norm; the peak frequency is mapped back
    (theta = 2 arctan(omega), in rad/s as theta / dt).

    Returns
    -------
    (norm, peak_frequency) : tuple of float
        ``(inf, nan)`` if A is not Hurwitz (spectral radius >= 1 in discrete time).
    """
    dtv = _dt_of(sys, dt)
    if dtv is not None:
        A, B, C, D = as_abcd(sys)
        if A.shape[0] and spectral_radius(A) >= 1.0:
            return float("inf"), float("nan")
        if A.shape[0] == 0:
            return (float(np.linalg.norm(D, 2)) if D.size else 0.0), 0.0
        h, w = hinf_norm_hamiltonian(_bilinear(A, B, C, D), rtol=rtol, max_iter=max_iter)
        return h, float(2.0 * np.arctan(w) / dtv) if np.isfinite(w) else float(np.pi / dtv)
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


def hinf_norm(sys, *, method: str = "auto", rtol: float = 1e-9,
              dt: float | None = None) -> float:
    """H-infinity norm of ``sys``; ``inf`` if A is not Hurwitz.

    With ``dt`` (or a discrete ``control.StateSpace``) the discrete-time norm
    sup_theta sigma_max(G(e^{j theta})) (``inf`` if the spectral radius is >= 1).

    Parameters
    ----------
    sys : control.StateSpace, StateSpaceController or (A, B, C, D)
    method : {"auto", "slycot", "hamiltonian"}
        ``"auto"`` uses Slycot ``ab13dd`` where installed, else the Hamiltonian
        iteration of :func:`hinf_norm_hamiltonian`.
    rtol : float
        Relative accuracy.
    dt : float, optional
        Sampling time of a discrete-time system (None: continuous, unless ``sys`` is a
        discrete StateSpace).

    Examples
    --------
    >>> sys = ([[-4.0]], [[1.0]], [[1.0]], [[0.0]])     # 1/(s + 4): norm 1/4
    >>> round(hinf_norm(sys, method="hamiltonian"), 9)
    0.25
    """
    if method == "auto":
        return hinf_peak(sys, tol=max(rtol, 1e-12), dt=dt)[0]
    if method == "slycot":
        return hinf_norm_slycot(sys, tol=max(rtol, 1e-12), dt=dt)[0]
    if method == "hamiltonian":
        return hinf_norm_hamiltonian(sys, rtol=rtol, dt=dt)[0]
    raise SynthesisInputError(
        f"method: expected 'auto', 'slycot' or 'hamiltonian', got {method!r}",
        field="method", expected=("auto", "slycot", "hamiltonian"), got=method)


def hinf_peak(sys, *, tol: float = 1e-10, dt: float | None = None) -> tuple[float, float]:
    """H-infinity norm and peak frequency (rad/s): AB13DD, else the Hamiltonian iteration.

    AB13DD (:func:`hinf_norm_slycot`) where Slycot is installed; the Hamiltonian
    iteration (:func:`hinf_norm_hamiltonian`) when it is not, or when AB13DD reports a
    failure (a ``SlycotError``, logged). The peak frequency is ``inf`` when the
    supremum is the feedthrough's, ``nan`` for an unstable system (norm ``inf``).

    Examples
    --------
    >>> h, w = hinf_peak(([[-1.0, 10.0], [-10.0, -1.0]], [[0.0], [1.0]], [[1.0, 0.0]],
    ...                   [[0.0]]))
    >>> round(h, 6), round(w, 3)     # resonant peak near the 10 rad/s mode
    (0.5, 9.95)
    """
    if have_slycot():
        from slycot.exceptions import SlycotError
        try:
            return hinf_norm_slycot(sys, tol=tol, dt=dt)
        except SlycotError as exc:
            _LOG.info("AB13DD failed (%s); using the Hamiltonian iteration", exc)
    return hinf_norm_hamiltonian(sys, rtol=max(tol, 1e-12), dt=dt)


def hinf_norm_verified(sys, *, dt: float | None = None) -> float:
    """The H-infinity norm as the larger of AB13DD's and the Hamiltonian iteration's.

    Each routine returns sigma_max(G(j w)) at a frequency it found, so each is a lower
    bound of the norm when it errs; the Hamiltonian iteration stops only when no
    imaginary-axis eigenvalue remains at (1 + 2 rtol) times its value, which bounds the
    norm from above too. Their maximum is what certificates report. Why both: on a loop
    whose two peaks a descent had made equal (one at infinity, ||D||, one at
    29 rad/s), AB13DD returned the value at infinity, 1.6e-4 below the supremum that
    the Hamiltonian iteration (and a frequency grid) found.

    Examples
    --------
    >>> round(hinf_norm_verified(([[-4.0]], [[1.0]], [[1.0]], [[0.0]])), 9)
    0.25
    """
    hh = hinf_norm_hamiltonian(sys, rtol=1e-9, dt=dt)[0]
    return max(float(hinf_peak(sys, dt=dt)[0]), float(hh))
