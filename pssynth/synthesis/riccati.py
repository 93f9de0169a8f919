"""The robust Riccati route to the centralized H-infinity optimum and controller.

Shared by :func:`pssynth.synthesis.hinf.hinf_optimum_riccati`,
:func:`pssynth.synthesis.hinf.hinfsyn_riccati` and Algorithm VI
(:mod:`pssynth.synthesis.algorithms.algorithm6_homotopy`), so that there is one gamma*
routine:

- :func:`riccati_conditions` - the assumptions (A1)-(A4) of the Glover-Doyle formulas
  (SLICOT SB10FD / SB10AD), each failure named: stabilisability of (A, B2),
  detectability of (C2, A), the ranks of D12 and D21, and imaginary-axis invariant
  zeros of (A, B2, C1, D12) and (A, B1, C2, D21).
- :func:`regularised_plant` - the stated minimal regularisation when a condition fails:
  ``k`` performance outputs ``eps N' u`` (N a basis of ker D12) or ``k`` disturbance
  inputs ``eps M w_eps`` on y (M a basis of ker D21'), and ``eps x`` / ``eps w`` channels
  against imaginary-axis zeros. The original z <- w channel is a sub-block of the
  regularised one, so every controller's regularised norm bounds its original norm.
- :func:`central_controller` - a full-order controller at a level from SB10FD and SB10AD
  (suboptimal mode), each verified by its own closed-loop norm, computed independently
  on the original plant; the verified one with the lower norm is kept, and a claimed
  level below the achieved norm is logged and replaced.
- :func:`riccati_optimum` - gamma* by bisection on the verified SB10FD existence test,
  with the regularisation on request (``regularize="auto"``) and its effect on gamma
  reported.

Discrete-time plants (``dt`` set) take SLICOT SB10DD (the discrete Riccati formulas)
in every step, with (A1)-(A4) on the unit circle and the closed-loop norm on the unit
circle; under the bilinear (Tustin) map gamma* equals that of the continuous plant.

A Riccati routine's own claim is never taken as the truth: SB10AD in optimal mode
(job 1) reported gamma = 0.568 on a random 6-state plant whose optimum is 0.770 (its
controller's closed loop has norm 0.801), and SB10AD in suboptimal mode (job 4)
rejected admissible levels and returned unstable loops on other plants.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from pssynth.errors import InfeasibleError, PssynthError, SynthesisInputError
from pssynth.synthesis.certify import closed_loop
from pssynth.synthesis.norms import hinf_norm, spectral_abscissa
from pssynth.synthesis.plant import GeneralizedPlant, require_continuous
from pssynth.synthesis.results import StateSpaceController

__all__ = ["RiccatiOptimum", "riccati_conditions", "regularised_plant",
           "central_controller", "riccati_optimum", "uncontrollable_modes",
           "require_continuous"]

_log = logging.getLogger(__name__)


# ----------------------------------------------------------------------- conditions

def uncontrollable_modes(A, B, *, tol: float = 1e-8, stab_tol: float = 1e-9,
                         imag_axis_only: bool = False, discrete: bool = False
                         ) -> list[complex]:
    """Eigenvalues with Re >= -stab_tol that fail the PBH rank test rank[A - lI, B] = n.

    The rank test uses the smallest singular value relative to ||[A B]|| (``tol``).
    With ``imag_axis_only`` only eigenvalues with |Re| <= stab_tol max(1, |l|) are tested.
    With ``discrete`` the boundary is the unit circle: eigenvalues with |l| >= 1 -
    stab_tol (``imag_axis_only``: ||l| - 1| <= stab_tol) are tested.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n = A.shape[0]
    scale = max(1.0, np.linalg.norm(np.hstack([A, B]), 2)) if n else 1.0
    bad = []
    for lam in np.linalg.eigvals(A) if n else []:
        if discrete:
            off = abs(lam) - 1.0
            if (abs(off) > stab_tol) if imag_axis_only else (off < -stab_tol):
                continue
        elif imag_axis_only:
            if abs(lam.real) > stab_tol * max(1.0, abs(lam)):
                continue
        elif lam.real < -stab_tol * max(1.0, abs(lam)):
            continue
        s = np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)
        smin = s[n - 1] if s.size >= n else 0.0
        if smin <= tol * scale:
            bad.append(complex(lam))
    return bad


def _rank_and_kernel(D: np.ndarray, scale: float, tol: float):
    """Numerical rank of D (singular values above tol * scale) and a basis of ker D."""
    rows, cols = D.shape
    if cols == 0:
        return 0, np.zeros((0, 0))
    if rows == 0:
        return 0, np.eye(cols)
    U, s, Vt = np.linalg.svd(D)
    r = int(np.sum(s > tol * scale))
    return r, Vt[r:].T


def _fmt(z):
    return ", ".join(f"{complex(v):.4g}" for v in z)


def riccati_conditions(plant: GeneralizedPlant, *, tol: float = 1e-9) -> dict:
    """Check the assumptions (A1)-(A4) of the Riccati (Glover-Doyle) formulas.

    (A1) (A, B2) stabilisable and (C2, A) detectable; (A2) D12 full column rank and
    D21 full row rank; (A3) [[A - jwI, B2], [C1, D12]] full column rank for all w;
    (A4) [[A - jwI, B1], [C2, D21]] full row rank for all w. (A3) is tested as the
    imaginary-axis unobservable modes of (A - B2 D12^+ C1, (I - D12 D12^+) C1), (A4)
    dually; both only when the rank condition holds. For a discrete plant (``dt`` set:
    SB10DD's assumptions) the stability boundary is the unit circle: (A1) tests the
    modes with |z| >= 1, (A3)-(A4) the zeros on |z| = 1.

    Parameters
    ----------
    plant : GeneralizedPlant
    tol : float
        Relative rank tolerance: a singular value of D12 below ``tol ||[C1 D12]||`` (of
        D21 below ``tol ||[B1; D21]||``) counts as zero.

    Returns
    -------
    dict
        ``failed``: list of messages naming each failed condition (empty if all hold);
        ``d12_kernel`` (nu x k) and ``d21_cokernel`` (ny x k) bases of the rank
        deficiency; ``a3``, ``a4``: whether imaginary-axis zeros were found.
    """
    g = plant
    failed = []
    disc = getattr(g, "dt", None) is not None
    axis = "unit circle" if disc else "imaginary axis"
    unst = uncontrollable_modes(g.A, g.B2, discrete=disc)
    if unst:
        failed.append(f"(A1) (A, B2) is not stabilisable: mode(s) {_fmt(unst)} are not "
                      "controllable from u (PBH test) - no controller can stabilise the "
                      "plant")
    undet = uncontrollable_modes(g.A.T, g.C2.T, discrete=disc)
    if undet:
        failed.append(f"(A1) (C2, A) is not detectable: mode(s) {_fmt(undet)} are not "
                      "observable from y (PBH test) - no controller can stabilise the "
                      "plant")
    s12 = max(1.0, float(np.linalg.norm(np.hstack([g.C1, g.D12]), 2))) if g.nz else 1.0
    s21 = max(1.0, float(np.linalg.norm(np.vstack([g.B1, g.D21]), 2))) if g.nw else 1.0
    r12, N12 = _rank_and_kernel(g.D12, s12, tol)
    r21, M21 = _rank_and_kernel(g.D21.T, s21, tol)
    if r12 < g.nu:
        failed.append(f"(A2) D12 ({g.nz} x {g.nu}) has rank {r12} < nu = {g.nu}: it must "
                      "have full column rank (every control input must be penalised in z)")
    if r21 < g.ny:
        failed.append(f"(A2) D21 ({g.ny} x {g.nw}) has rank {r21} < ny = {g.ny}: it must "
                      "have full row rank (every measurement must carry noise w)"
                      + (" - D21 = 0 here" if not np.any(g.D21) else ""))
    a3 = a4 = False
    if r12 == g.nu and g.nu:
        Dp = np.linalg.pinv(g.D12)
        At = g.A - g.B2 @ Dp @ g.C1
        Ct = (np.eye(g.nz) - g.D12 @ Dp) @ g.C1
        z = uncontrollable_modes(At.T, Ct.T, imag_axis_only=True, stab_tol=1e-8,
                                 discrete=disc)
        if z:
            a3 = True
            failed.append(f"(A3) (A, B2, C1, D12) has invariant zero(s) {_fmt(z)} on the "
                          f"{axis}")
    if r21 == g.ny and g.ny:
        Dp = np.linalg.pinv(g.D21)
        At = g.A - g.B1 @ Dp @ g.C2
        Bt = g.B1 @ (np.eye(g.nw) - Dp @ g.D21)
        z = uncontrollable_modes(At, Bt, imag_axis_only=True, stab_tol=1e-8,
                                 discrete=disc)
        if z:
            a4 = True
            failed.append(f"(A4) (A, B1, C2, D21) has invariant zero(s) {_fmt(z)} on the "
                          f"{axis}")
    return {"failed": failed, "d12_kernel": N12, "d21_cokernel": M21, "a3": a3,
            "a4": a4, "stabilisable": not unst, "detectable": not undet}


def regularised_plant(plant: GeneralizedPlant, eps: float, conditions: dict | None = None
                      ) -> tuple[GeneralizedPlant, dict]:
    """The plant with the least channels added that make (A2)-(A4) hold.

    With N a basis of ker D12 (k = nu - rank D12 columns) the outputs ``z_eps = eps_12
    N' u`` are appended to z (so D12'D12 + eps_12^2 N N' > 0); with M a basis of
    ker D21' the inputs ``w_eps`` enter y as ``eps_21 M w_eps`` (D21 D21' + eps_21^2 M M'
    > 0). An imaginary-axis zero of (A, B2, C1, D12) is removed by the outputs
    ``eps_12 x``, one of (A, B1, C2, D21) by the inputs ``eps_21 w`` on x. The scales are
    ``eps_12 = eps ||[C1 D12]||`` and ``eps_21 = eps ||[B1; D21]||`` (at least ``eps``).

    Since z <- w of the plant is a sub-block of the regularised z <- w, a controller's
    regularised closed-loop norm is an upper bound of its original one, and the
    regularised optimum an upper bound of the original optimum.

    Returns
    -------
    (GeneralizedPlant, dict)
        The regularised plant (``partition`` and ``dt`` kept) and what was added.
    """
    g = plant
    c = conditions or riccati_conditions(g)
    N12, M21 = c["d12_kernel"], c["d21_cokernel"]
    e12 = eps * max(1.0, float(np.linalg.norm(np.hstack([g.C1, g.D12]), 2))
                    if g.nz else 1.0)
    e21 = eps * max(1.0, float(np.linalg.norm(np.vstack([g.B1, g.D21]), 2))
                    if g.nw else 1.0)
    n = g.n
    A, B1, C1, C2 = g.A, g.B1, g.C1, g.C2
    D11, D12, D21 = g.D11, g.D12, g.D21
    added = {"eps": float(eps), "eps_D12": 0.0, "eps_D21": 0.0, "z_added": 0,
             "w_added": 0}
    zr_C, zr_D = [], []
    if N12.shape[1]:
        zr_C.append(np.zeros((N12.shape[1], n)))
        zr_D.append(e12 * N12.T)
        added["eps_D12"] = e12
    if c["a3"]:
        zr_C.append(e12 * np.eye(n))
        zr_D.append(np.zeros((n, g.nu)))
        added["eps_x_out"] = e12
    if zr_C:
        k = sum(m.shape[0] for m in zr_C)
        C1 = np.vstack([C1] + zr_C)
        D12 = np.vstack([D12] + zr_D)
        D11 = np.vstack([D11, np.zeros((k, g.nw))])
        added["z_added"] = k
    wc_B, wc_D = [], []
    if M21.shape[1]:
        wc_B.append(np.zeros((n, M21.shape[1])))
        wc_D.append(e21 * M21)
        added["eps_D21"] = e21
    if c["a4"]:
        wc_B.append(e21 * np.eye(n))
        wc_D.append(np.zeros((g.ny, n)))
        added["eps_x_in"] = e21
    if wc_B:
        k = sum(m.shape[1] for m in wc_B)
        B1 = np.hstack([B1] + wc_B)
        D21 = np.hstack([D21] + wc_D)
        D11 = np.hstack([D11, np.zeros((D11.shape[0], k))])
        added["w_added"] = k
    kw = dict(A=A, B1=B1, B2=g.B2, C1=C1, C2=C2, D11=D11, D12=D12, D21=D21, D22=g.D22,
              partition=g.partition, u_names=g.u_names, y_names=g.y_names,
              state_names=g.state_names)
    if getattr(g, "dt", None) is not None:
        kw["dt"] = g.dt
    return GeneralizedPlant(**kw), added


# ----------------------------------------------------------------------- controllers

def _require_slycot(what: str):
    try:
        import slycot  # noqa: F401
    except ImportError:
        raise PssynthError(f"{what} needs Slycot's SB10FD/SB10AD: install it with "
                           "`pip install slycot` (a dependency of pssynth)") from None


def _slycot_failure():
    from slycot.exceptions import SlycotError
    return (SlycotError, np.linalg.LinAlgError)


#: What a Slycot H-infinity routine raises when it finds no controller at a level
#: (its own arithmetic or parameter errors, a LAPACK failure).
SLYCOT_FAILURE = _slycot_failure()


def _sb10fd(g: GeneralizedPlant, gamma: float):
    """Suboptimal H-inf controller at gamma by Slycot SB10FD (Glover-Doyle formulas);
    returns (Ak, Bk, Ck, Dk). SB10AD with JOB = 4 rejects admissible gamma on some
    plants (a random 2-state plant with optimum 0.40 was refused below 67), so SB10FD
    is the first route."""
    from slycot import sb10fd
    out = sb10fd(g.n, g.nw + g.nu, g.nz + g.ny, g.nu, g.ny, float(gamma), np.array(g.A),
                 np.array(g.B), np.array(g.C), np.array(g.D))
    return tuple(out[:4])


def _sb10ad(g: GeneralizedPlant, gamma: float):
    from slycot import sb10ad
    out = sb10ad(g.n, g.nw + g.nu, g.nz + g.ny, g.nu, g.ny, float(gamma), np.array(g.A),
                 np.array(g.B), np.array(g.C), np.array(g.D), job=4)
    return tuple(out[1:5])


def _sb10dd(g: GeneralizedPlant, gamma: float):
    """Suboptimal discrete-time H-inf controller at gamma by Slycot SB10DD (the
    discrete Riccati formulas; the plant's ``dt`` is the controller's)."""
    from slycot import sb10dd
    out = sb10dd(g.n, g.nw + g.nu, g.nz + g.ny, g.nu, g.ny, float(gamma), np.array(g.A),
                 np.hstack([g.B1, g.B2]), np.vstack([g.C1, g.C2]),
                 np.block([[g.D11, g.D12], [g.D21, g.D22]]))
    return tuple(np.asarray(M, float) for M in out[1:5])


_ROUTES = {"sb10fd": _sb10fd, "sb10ad": _sb10ad, "sb10dd": _sb10dd}


def _routes_for(plant) -> tuple[str, ...]:
    """The Riccati routines of the plant's time domain."""
    return ("sb10dd",) if getattr(plant, "dt", None) is not None else ("sb10fd", "sb10ad")


def closed_loop_norm(plant: GeneralizedPlant, K) -> float:
    """||T_zw||_inf of the plant closed by K = (Ak, Bk, Ck, Dk) (inf if unstable; for a
    discrete plant the norm on the unit circle, inf for a spectral radius >= 1)."""
    if not all(np.all(np.isfinite(M)) for M in K):
        return float("inf")
    cl = closed_loop(plant, StateSpaceController(*K))
    dt = getattr(plant, "dt", None)
    if dt is not None:
        if cl[0].size and np.max(np.abs(np.linalg.eigvals(cl[0]))) >= 1.0:
            return float("inf")
        return float(hinf_norm(cl, dt=dt))
    if spectral_abscissa(cl[0]) >= 0:
        return float("inf")
    return float(hinf_norm(cl))    # AB13DD; the Hamiltonian iteration if it fails


def central_controller(plant: GeneralizedPlant, gamma: float, *,
                       design: GeneralizedPlant | None = None,
                       routes=None, rtol: float = 1e-6):
    """A verified full-order controller with ||T_zw||_inf < gamma on ``plant``.

    Each route (SB10FD, SB10AD in suboptimal mode; SB10DD for a discrete plant, the
    default ``routes`` by the plant's ``dt``) is asked for a controller at level
    ``gamma`` on ``design`` (default ``plant``; a regularised plant from
    :func:`regularised_plant`), and its closed loop with ``plant`` is formed and its
    norm computed independently. A controller whose loop is unstable or whose norm is
    not below ``gamma (1 + rtol)`` is rejected (logged: the routine's level was wrong);
    of the verified ones, the one with the lower norm is returned.

    Returns
    -------
    (StateSpaceController or None, float, str)
        Controller, its verified closed-loop norm (``inf`` if none), and the route.
    """
    design = plant if design is None else design
    best = (None, float("inf"), "")
    for r in (routes or _routes_for(plant)):
        try:
            K = _ROUTES[r](design, gamma)
        except SLYCOT_FAILURE:       # the routine's own failure: no controller at gamma
            continue
        nrm = closed_loop_norm(plant, K)
        if not nrm <= gamma * (1 + rtol):
            _log.info("%s at gamma = %.6g returned a controller with closed-loop "
                      "||T_zw||_inf = %.6g (inf = unstable); rejected", r.upper(), gamma,
                      nrm)
            continue
        if nrm < best[1]:
            best = (StateSpaceController(*K, name="central"), nrm, r)
    return best


def _exists(design, gamma, rtol=1e-6) -> bool:
    """SB10FD (SB10DD for a discrete plant) returns a controller at gamma whose loop with
    ``design`` is verified."""
    try:
        K = _ROUTES[_routes_for(design)[0]](design, gamma)
    except SLYCOT_FAILURE:
        return False
    return closed_loop_norm(design, K) <= gamma * (1 + rtol)


# ----------------------------------------------------------------------- optimum

@dataclass(frozen=True, eq=False)
class RiccatiOptimum:
    """Centralized H-infinity optimum from the verified Riccati route.

    Parameters
    ----------
    gamma_star : float
        Estimate of the optimum of the plant: the least level (to ``rtol``, from above)
        at which SB10FD gives a verified controller; with a regularisation, the
        original-plant norm of the central controller at the regularised optimum (an
        upper estimate of the true optimum).
    controller : StateSpaceController
        A verified central controller near the optimum (level ``(1 + 10 rtol)``
        gamma_star of the design plant).
    hinf_norm : float
        Its closed-loop norm on the original plant, computed independently.
    route : str
        Routine that produced ``controller`` ("sb10fd" or "sb10ad").
    plant : GeneralizedPlant
        The plant the Riccati formulas were applied to (the original, or regularised).
    regularisation : dict
        Empty if none; else eps, the scales and channels added (see
        :func:`regularised_plant`), ``gamma_star_eps`` (regularised optimum),
        ``gamma_star_10eps`` (at 10 eps) and ``gamma_effect`` (their difference / 9, a
        linear estimate of what eps adds to the optimum), and the conditions that failed.
    """

    gamma_star: float
    controller: StateSpaceController | None
    hinf_norm: float
    route: str
    plant: GeneralizedPlant
    regularisation: dict = field(default_factory=dict)

    def report(self) -> dict:
        """JSON-friendly summary."""
        out = {"gamma_star": self.gamma_star, "central_hinf": self.hinf_norm,
               "route": self.route}
        if self.regularisation:
            out["regularisation"] = {k: v for k, v in self.regularisation.items()}
        return out


def _upper(exists, start: float, tries: int = 40) -> float | None:
    hi = start
    for _ in range(tries):
        if exists(hi):
            return hi
        hi *= 4.0
    return None


def _bisect(exists, lo: float, hi: float, rtol: float) -> float:
    floor = 1e-12 * hi
    while hi - lo > rtol * hi and hi > floor:
        mid = 0.5 * (lo + hi) if lo > 0 else hi / 2
        if lo > 0 and hi / lo > 4:
            mid = np.sqrt(lo * hi)
        if exists(mid):
            hi = mid
        else:
            lo = mid
    return hi


def _optimum_of(design: GeneralizedPlant, rtol: float):
    ex = lambda gm: _exists(design, gm)
    start = max(1.0, float(np.linalg.norm(design.D11, 2)) if design.D11.size else 1.0)
    hi = _upper(ex, start)
    if hi is None:
        return None
    lo = float(np.linalg.norm(design.D11, 2)) if design.D11.size else 0.0
    return _bisect(ex, lo * (1 - 1e-12), hi, rtol)


def riccati_optimum(plant: GeneralizedPlant, *, rtol: float = 1e-5,
                    regularize: bool | str = False, eps: float | None = None,
                    routine: str = "riccati_optimum") -> RiccatiOptimum:
    """Centralized H-infinity optimum and a verified central controller (Riccati route).

    Parameters
    ----------
    plant : GeneralizedPlant
        Continuous-time (SB10FD), or discrete-time with ``dt`` set (SB10DD, norms on
        the unit circle); D22 = 0 not required (the loop is formed in general).
    rtol : float
        Relative bisection tolerance.
    regularize : bool or "auto"
        What to do when (A2)-(A4) fail: ``False`` raises :class:`SynthesisInputError`
        naming the condition; ``True``/``"auto"`` applies :func:`regularised_plant` with
        the least eps of (1e-4, 1e-3, 1e-2, 1e-1) (or ``eps``) for which the bisection
        succeeds, and reports it. (A1) failures always raise.
    eps : float, optional
        Fixed relative regularisation (only with ``regularize``).
    routine : str
        Name used in error messages.

    Returns
    -------
    RiccatiOptimum

    Raises
    ------
    SynthesisInputError
        A failed condition (named), with ``regularize=False`` or for (A1).
    InfeasibleError
        No admissible level found although the conditions hold.
    """
    _require_slycot(routine)
    cond = riccati_conditions(plant)
    failed = cond["failed"]
    a1 = [f for f in failed if f.startswith("(A1)")]
    if a1:
        raise SynthesisInputError(f"{routine}: " + "; ".join(a1), field="plant",
                                  expected="stabilisable and detectable", got=a1)
    if failed and not regularize:
        raise SynthesisInputError(
            f"{routine}: the Riccati formulas' assumptions fail: " + "; ".join(failed)
            + " (pass regularize=True for a stated minimal regularisation, or use the "
            "LMI route hinf_output_feedback)", field="plant",
            expected="(A2)-(A4) of the Riccati formulas", got=failed)
    if not failed:
        gs = _optimum_of(plant, rtol)
        if gs is None:
            raise InfeasibleError(
                f"{routine}: SB10FD gave no verified controller at any level up to "
                f"{4.0 ** 39:.3g} although (A1)-(A4) hold to the rank tolerance; the "
                "plant is probably close to violating one of them (a nearly singular "
                "D12/D21 or a zero near the imaginary axis) - try regularize=True or "
                "hinf_output_feedback", status="no_gamma", binding="riccati")
        K, nrm, route = central_controller(plant, gs * (1 + 10 * rtol))
        if K is None:
            K, nrm, route = central_controller(plant, gs * (1 + 1e-3))
        return RiccatiOptimum(gamma_star=float(gs), controller=K, hinf_norm=nrm,
                              route=route, plant=plant)
    tried = []
    for e in ((eps,) if eps is not None else (1e-4, 1e-3, 1e-2, 1e-1)):
        reg, added = regularised_plant(plant, e, cond)
        gs = _optimum_of(reg, rtol)
        tried.append(e)
        if gs is None:
            continue
        K, nrm, route = central_controller(plant, gs * (1 + 10 * rtol), design=reg)
        if K is None:
            K, nrm, route = central_controller(plant, gs * (1 + 1e-3), design=reg)
        if K is None:
            continue
        reg10, _ = regularised_plant(plant, 10 * e, cond)
        g10 = _optimum_of(reg10, max(rtol, 1e-4))
        info = dict(added, conditions_failed=list(failed), gamma_star_eps=float(gs),
                    gamma_star_10eps=None if g10 is None else float(g10),
                    gamma_effect=None if g10 is None else float((g10 - gs) / 9.0),
                    central_hinf_original=float(nrm))
        _log.info("%s: regularised with eps = %.3g (%s); regularised optimum %.6g, its "
                  "central controller achieves %.6g on the original plant", routine, e,
                  "; ".join(failed), gs, nrm)
        return RiccatiOptimum(gamma_star=float(min(nrm, gs)), controller=K,
                              hinf_norm=nrm, route=route, plant=reg,
                              regularisation=info)
    raise InfeasibleError(
        f"{routine}: the assumptions fail ({'; '.join(failed)}) and the regularised "
        f"plants (eps = {', '.join(f'{e:g}' for e in tried)}) gave no verified "
        "controller either; use the LMI route hinf_output_feedback",
        status="no_gamma", binding="riccati")
