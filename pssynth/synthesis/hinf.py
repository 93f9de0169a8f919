"""Chapter 4 building blocks: H-infinity and H2 synthesis by LMIs, and Riccati references.

- :func:`hinf_state_feedback` - Lemma 4.2 (eqs. 4.12-4.15).
- :func:`h2_state_feedback` - the H2 state-feedback LMI (Gramian form, eqs. 5.69-5.74).
- :func:`hinf_output_feedback` - full-order dynamic output feedback by the projected
  LMIs of Theorem 4.2 (eq. 4.16), then controller reconstruction from P_cl (eq. 4.31)
  and the LMI (4.26) in the controller matrices.
- :func:`hinfsyn_riccati` - Slycot SB10AD (Glover-Doyle Riccati formulas), either
  python-control's ``hinfsyn`` as shipped or SB10AD in suboptimal mode at a given or
  bisected gamma; the closed loop is always checked.
- :func:`hinf_sf_riccati` / :func:`hinf_optimum_riccati` - Riccati-based references
  (state feedback ARE; SB10AD existence test) used by the tests and the benchmark.

Every LMI routine scales the states first (diagonal, so structure-preserving,
:class:`~pssynth.synthesis.lmi.StateScaling`), checks stabilisability/detectability by
the PBH test before any solve, and does not drive gamma to its optimum with unbounded
Lyapunov variables: it minimises gamma with the Lyapunov variables bounded
(``lyap_bound``), then fixes gamma a little above (``gamma_backoff``) and solves a
centring problem (least trace) for well-conditioned variables. An inexact phase 1
(solver status other than "optimal") is tightened by a bisection on the fixed-gamma
feasibility problem before the back-off is applied. Both phases use one
compiled DPP problem (:class:`~pssynth.synthesis.lmi.CompiledProblem`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
import scipy.linalg as sla

from pssynth.errors import CertificateError, InfeasibleError, SynthesisInputError
from pssynth.synthesis.certify import certify, closed_loop, state_feedback_plant
from pssynth.synthesis.lmi import (DEFAULT_MARGIN, CompiledProblem, StateScaling,
                                   negdef, null_space_basis, posdef, sym_bmat)
from pssynth.synthesis.norms import hinf_norm, spectral_abscissa
from pssynth.synthesis.plant import GeneralizedPlant, require_continuous
from pssynth.options import with_overrides
from pssynth.synthesis.results import (StateSpaceController, SynthesisResult,
                                       package_versions)
from pssynth.synthesis.riccati import (_ROUTES, SLYCOT_FAILURE, _bisect, _routes_for,
                                       riccati_conditions, riccati_optimum,
                                       uncontrollable_modes)

__all__ = ["HinfResult", "hinf_state_feedback", "h2_state_feedback",
           "hinf_output_feedback", "hinfsyn_riccati", "hinf_sf_riccati",
           "hinf_optimum_riccati", "hinf_sf_optimum_riccati", "h2_sf_riccati",
           "check_stabilizable", "check_detectable", "uncontrollable_modes"]


_log = logging.getLogger(__name__)


class HinfResult(SynthesisResult):
    """Result of a Chapter 4 synthesis (same fields as :class:`SynthesisResult`)."""


# ------------------------------------------------------------------------ PBH checks

def check_stabilizable(A, B2, *, what: str = "(A, B2)", discrete: bool = False) -> None:
    """Raise SynthesisInputError if (A, B2) is not stabilisable (PBH test; ``discrete``:
    the modes on or outside the unit circle)."""
    bad = uncontrollable_modes(A, B2, discrete=discrete)
    edge = "on or outside the unit circle" if discrete else \
        "unstable or on the imaginary axis"
    if bad:
        raise SynthesisInputError(
            f"plant: {what} is not stabilisable: mode(s) "
            f"{', '.join(f'{z:.4g}' for z in bad)} are {edge} "
            f"and not controllable from u (PBH test); no controller can stabilise it - "
            f"add an actuator on those modes", field="B2", expected="stabilisable",
            got=bad)


def check_detectable(A, C2, *, what: str = "(C2, A)", discrete: bool = False) -> None:
    """Raise SynthesisInputError if (C2, A) is not detectable (PBH test; ``discrete``:
    the modes on or outside the unit circle)."""
    bad = uncontrollable_modes(np.asarray(A).T, np.asarray(C2).T, discrete=discrete)
    edge = "on or outside the unit circle" if discrete else \
        "unstable or on the imaginary axis"
    if bad:
        raise SynthesisInputError(
            f"plant: {what} is not detectable: mode(s) "
            f"{', '.join(f'{z:.4g}' for z in bad)} are {edge} "
            f"and not observable from y (PBH test); add a measurement of those modes",
            field="C2", expected="detectable", got=bad)


def _check_plant(plant):
    if not isinstance(plant, GeneralizedPlant):
        raise SynthesisInputError(
            f"plant: expected a GeneralizedPlant, got {type(plant).__name__}",
            field="plant", expected="GeneralizedPlant", got=type(plant).__name__)


def _check_gamma(gamma):
    if gamma is None:
        return None
    g = float(gamma)
    if not np.isfinite(g) or g <= 0:
        raise SynthesisInputError(f"gamma: expected a positive finite number, got {gamma}",
                                  field="gamma", expected="> 0", got=gamma)
    return g


def _versions():
    return package_versions()


def _fail(result_kw, exc, raise_on_failure):
    if raise_on_failure:
        raise exc
    return HinfResult(success=False, message=str(exc), **result_kw)


# ------------------------------------------------------------------------ state feedback

def _backoffs(first: float, max_backoff: float) -> list[float]:
    out, b = [], first
    while b <= max_backoff * (1 + 1e-12):
        out.append(b)
        b *= 2.5
    return out or [first]


def _bisect_feasible(prob: CompiledProblem, rtol: float, iters: list,
                     start: float = 1.0) -> float | None:
    """Smallest gamma (to ``rtol``, from above) at which the fixed-gamma feasibility
    problem ``prob`` (parameter ``"gamma"``) is solved; the fallback when the gamma
    minimisation itself fails in the solver."""
    def ok(gm):
        info = prob.solve({"gamma": gm})
        iters.append({"phase": "bisection on gamma", "status": info.status, "gamma": gm,
                      "solve_s": info.solve_s, "solver_iters": info.iterations})
        return info.ok
    hi = start
    for _ in range(40):
        if ok(hi):
            break
        hi *= 4.0
    else:
        return None
    lo = 0.0
    for _ in range(80):
        if hi - lo <= rtol * hi:
            break
        mid = 0.5 * (lo + hi) if lo > 0 else hi / 4.0
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi


def _sf_lmis(g: GeneralizedPlant, A, Q, L, gam, margin):
    """BRL (4.12) of Lemma 4.2 and Q > 0 as named LMIs."""
    nw, nz = g.nw, g.nz
    AQ = A @ Q + g.B2 @ L
    brl = sym_bmat([[AQ + AQ.T],
                    [g.B1.T, -gam * np.eye(nw)],
                    [g.C1 @ Q + g.D12 @ L, g.D11, -gam * np.eye(nz)]])
    return [negdef("BRL (4.12)", brl, margin, family="hinf_performance"),
            posdef("Q > 0", Q, margin, family="lyapunov_positivity")]



def _minimise_gamma(problem, g, phase: str, timings: dict, iters: list, solver,
                    solver_options) -> tuple[float | None, str]:
    """Solve a bounded gamma-minimisation once; log it; return (gamma, status).

    gamma is None if the solve failed; a status other than ``"optimal"`` (e.g.
    ``"optimal_inaccurate"``) means the gamma is not trusted as tight and the caller
    tightens it with :func:`_tighten_gamma`.
    """
    p = CompiledProblem(problem, solver=solver, solver_options=solver_options)
    info = p.solve()
    timings["compile_s"] += p.total_compile_s
    timings["solve_s"] += p.total_solve_s
    iters.append({"phase": phase, "status": info.status,
                  "gamma": None if g.value is None else float(g.value),
                  "solve_s": info.solve_s, "solver_iters": info.iterations})
    gam = float(g.value) if info.ok and g.value is not None else None
    return gam, info.status


def _feasible_at(prob: CompiledProblem, lmis, gm: float, iters: list, phase: str) -> bool:
    """Solve the fixed-gamma feasibility problem at ``gm``; log it; True if the solver
    returned a point AND every named LMI holds strictly there (evaluated in numpy), so
    that an inaccurate solve cannot pass a gamma below the optimum as feasible."""
    info = prob.solve({"gamma": gm})
    ok = info.ok
    worst = None
    if ok:
        try:
            worst = min(x.check() for x in lmis)
        except Exception:       # no point returned
            worst = float("-inf")
        ok = bool(np.isfinite(worst) and worst > 0)
    iters.append({"phase": phase, "status": info.status, "gamma": gm,
                  "solve_s": info.solve_s, "solver_iters": info.iterations,
                  "feasible": ok, "lmi_min_slack": worst})
    return ok


def _tighten_gamma(prob: CompiledProblem, lmis, g1: float, rtol: float, iters: list,
                   max_expand: int = 8) -> float | None:
    """Tighten an untrusted phase-1 gamma by bracketing and bisecting on feasibility.

    Phase 1 (minimise gamma with bounded Lyapunov variables) can end with an inexact
    status (Clarabel "AlmostSolved" -> ``"optimal_inaccurate"``) at a point whose gamma
    is above the optimum (not tight) or below it (not feasible). This routine brackets
    the optimum of the fixed-gamma feasibility problem ``prob`` (the unbounded phase-2
    problem, parameter ``"gamma"``) around g1: it tests g1 (1 + rtol) and g1 (1 - rtol)
    and widens the step by 4x per test in the failing direction, then bisects
    (geometrically) until hi / lo - 1 <= 2 rtol. Every solve is logged in ``iters``
    (phase ``"tighten gamma (bisection on feasibility)"``). When g1 is already tight,
    this costs two solves.

    Returns
    -------
    float or None
        The smallest gamma found feasible (hi of the bracket), or None if no feasible
        gamma was found within ``max_expand`` widenings above g1.
    """
    phase = "tighten gamma (bisection on feasibility)"
    feas = lambda gm: _feasible_at(prob, lmis, gm, iters, phase)  # noqa: E731
    step = rtol
    if feas(g1 * (1 + rtol)):
        hi = g1 * (1 + rtol)
        lo = None
        for _ in range(max_expand):
            cand = g1 * (1 - step) if step < 0.5 else hi / 2
            if not feas(cand):
                lo = cand
                break
            hi, step = cand, 4 * step
        if lo is None:
            return hi
    else:
        lo = g1 * (1 + rtol)
        hi = None
        for _ in range(max_expand):
            step *= 4
            cand = g1 * (1 + step)
            if feas(cand):
                hi = cand
                break
            lo = cand
        if hi is None:
            return None
    return _bisect(feas, lo, hi, 2 * rtol)


@dataclass(frozen=True)
class LMIOptions:
    """Options of the full-order LMI designs (:func:`hinf_state_feedback`,
    :func:`hinf_output_feedback`); every field can also be given to them by name.

    Parameters
    ----------
    alpha : float
        Degree of stability (closed-loop eigenvalues left of -alpha). The bound gamma
        then holds for T(s - alpha), hence (maximum modulus) also for T(s).
    margin : float
        Strictness margin of the LMIs.
    solver, solver_options : str, dict
        cvxpy solver name (default Clarabel) and options.
    gamma_backoff, max_backoff : float
        First and largest relative back-off above the phase-1 gamma.
    lyap_bound : float
        Bound on the Lyapunov variables in the gamma minimisation.
    scale : bool
        Balance the states first (diagonal similarity, undone on K).
    raise_on_failure : bool
        If False, return a failed result instead of raising InfeasibleError.
    rtol_certificate : float
        Relative tolerance of the independent norm check against gamma.
    nullspace : {"structured", "orthonormal"}
        Null-space basis type (output feedback).
    least_norm : bool
        After the central solution of (4.26), solve again for the least-norm K with the
        BRL kept a tenth of the central slack inside (output feedback; doubles the cost
        of step 2).
    """

    alpha: float = 0.0
    margin: float = DEFAULT_MARGIN
    solver: str | None = None
    solver_options: dict | None = None
    gamma_backoff: float = 2e-3
    max_backoff: float = 2e-2
    lyap_bound: float = 1e6
    scale: bool = True
    raise_on_failure: bool = True
    rtol_certificate: float = 1e-6
    nullspace: str = "structured"
    least_norm: bool = False


def _level_targets(gamma, minimise, p2, lmis, opts: LMIOptions, iters, who: str,
                   family: str):
    """The levels to try at phase 2: ``[gamma]`` when given; else phase 1's gamma_min
    (``minimise()`` -> (gamma_min, status)), tightened on the feasibility problem when
    phase 1 ended inexact, found by bisection when it failed, times (1 + b) for each
    back-off b. Returns ``(targets, gamma_min)``, or ``(exc, None)`` when no feasible
    level exists."""
    if gamma is not None:
        return [gamma], None
    gamma_min, status1 = minimise()
    if gamma_min is not None and status1 != cp.OPTIMAL:
        # inexact phase 1 (e.g. Clarabel "AlmostSolved"): its gamma may be above (not
        # tight) or below (not feasible) the optimum - tighten it on the feasibility LMIs
        gamma_min = _tighten_gamma(p2, lmis, gamma_min, 0.25 * opts.gamma_backoff, iters)
    if gamma_min is None:
        # the minimisation failed inside the solver: bisect on feasibility instead
        gamma_min = _bisect_feasible(p2, 0.25 * opts.gamma_backoff, iters)
        if gamma_min is None:
            return InfeasibleError(
                f"{who}: no feasible gamma found (minimisation and bisection failed); "
                f"binding constraint family: {family}", status=iters[-1]["status"],
                binding=family), None
    return [gamma_min * (1 + b) for b in _backoffs(opts.gamma_backoff, opts.max_backoff)], \
        gamma_min


def _sf_phase1(g, A, o: LMIOptions, timings, iters):
    """Phase 1 of the state feedback: least gamma of (4.12) with Q <= lyap_bound I.
    Returns (gamma_min or None, solver status)."""
    n, nu = g.n, g.nu
    Q1 = cp.Variable((n, n), symmetric=True, name="Q")
    L1 = cp.Variable((nu, n), name="L")
    g1 = cp.Variable(name="gamma")
    l1 = _sf_lmis(g, A, Q1, L1, g1, o.margin)
    return _minimise_gamma(
        cp.Problem(cp.Minimize(g1), [x.constraint for x in l1]
                   + [Q1 << o.lyap_bound * np.eye(n)]), g1,
        "minimise gamma (Q bounded)", timings, iters, o.solver, o.solver_options)


def hinf_state_feedback(plant: GeneralizedPlant, options: LMIOptions | None = None, *,
                        gamma: float | None = None, **overrides) -> HinfResult:
    """H-infinity state feedback u = K x by Lemma 4.2.

    Solves, in Q = Q' and L (eq. 4.12, with A shifted by alpha for an alpha-degree of
    stability)::

        [[AQ + QA' + B2 L + L'B2' + 2 alpha Q, B1, QC1' + L'D12'],
         [B1', -gamma I, D11'], [C1 Q + D12 L, D11, -gamma I]] << -margin I,
        Q >> margin I,

    and returns K = L Q^-1 (eq. 4.15 with L = KQ).

    With ``gamma=None`` phase 1 minimises gamma with Q <= lyap_bound I (scaled
    coordinates), then phase 2 solves the feasibility problem at (1 + b) times it, one
    compiled DPP problem with gamma as a parameter (the level search of
    ``docs/algorithms.md``, "Chapter 4 building blocks"). With a given ``gamma`` only
    phase 2 is solved; gamma below the optimum raises :class:`InfeasibleError`.

    Parameters
    ----------
    plant : GeneralizedPlant
        C2, D21, D22 are ignored (the state is measured).
    options : LMIOptions, optional
        alpha, margin, solver and its options, back-offs, lyap_bound, scaling,
        raise_on_failure; see :class:`LMIOptions`.
    gamma : float, optional
        Fixed H-inf level; default minimise.
    **overrides
        Any field of :class:`LMIOptions` by name.

    Returns
    -------
    HinfResult
        ``controller`` is a static StateSpaceController (inputs: the states),
        ``gamma`` the level the certificate was checked against, ``variables`` hold Q
        (original coordinates) and K.

    Notes
    -----
    Lemma 4.2, eqs. (4.12)-(4.15) of the dissertation; bounded real lemma (4.11).
    """
    o = with_overrides(LMIOptions, options, overrides, "hinf_state_feedback")
    _check_plant(plant)
    require_continuous(plant, "hinf_state_feedback")
    gamma = _check_gamma(gamma)
    check_stabilizable(plant.A, plant.B2)
    t_all = time.perf_counter()
    T = StateScaling.balance(plant.A, plant.B, plant.C) if o.scale else \
        StateScaling.identity(plant.n)
    g = T.plant(plant)
    n, nu = g.n, g.nu
    A = g.A + o.alpha * np.eye(n)
    settings = dict(gamma=gamma, alpha=o.alpha, margin=o.margin,
                    gamma_backoff=o.gamma_backoff, max_backoff=o.max_backoff,
                    lyap_bound=o.lyap_bound, scale=o.scale)
    base_kw = dict(algorithm="hinf_state_feedback (Lemma 4.2)", settings=settings,
                   versions=_versions())
    iters: list[dict] = []
    timings = {"compile_s": 0.0, "solve_s": 0.0}

    minimise_first = None
    if gamma is None:       # phase 1 before phase 2 is built
        minimise_first = _sf_phase1(g, A, o, timings, iters)
    Q = cp.Variable((n, n), symmetric=True, name="Q")
    L = cp.Variable((nu, n), name="L")
    gp = cp.Parameter(nonneg=True, name="gamma")
    lmis = _sf_lmis(g, A, Q, L, gp, o.margin)
    p2 = CompiledProblem(cp.Problem(cp.Minimize(0), [x.constraint for x in lmis]),
                         solver=o.solver, solver_options=o.solver_options)
    settings["solver"] = p2.solver
    targets, gamma_min = _level_targets(gamma, lambda: minimise_first, p2, lmis, o, iters,
                                        "hinf_state_feedback", "hinf_performance")
    if isinstance(targets, InfeasibleError):
        return _fail(dict(base_kw, iterations=tuple(iters), timings=timings), targets,
                     o.raise_on_failure)
    res = None
    for gt in targets:
        info = p2.solve({"gamma": gt})
        iters.append({"phase": "feasibility at fixed gamma", "status": info.status,
                      "gamma": gt, "solve_s": info.solve_s,
                      "solver_iters": info.iterations})
        if not info.ok or Q.value is None:
            continue
        Qv, Lv = np.array(Q.value), np.array(L.value)
        Kx = T.unscale_gain(Lv @ np.linalg.inv(Qv))
        ctrl = StateSpaceController.static(Kx, input_names=plant.state_names,
                                           output_names=plant.u_names, name="K")
        cert = certify(state_feedback_plant(plant), ctrl, gamma_hinf=gt, lmis=lmis,
                       margin=o.margin, alpha=o.alpha, rtol=o.rtol_certificate,
                       extra_details={"cond_Q": float(np.linalg.cond(Qv))})
        res = (gt, info, ctrl, cert, Qv, Kx)
        if cert.certified:
            break
    timings["compile_s"] += p2.total_compile_s
    timings["solve_s"] += p2.total_solve_s
    timings["total_s"] = time.perf_counter() - t_all
    if res is None:
        exc = InfeasibleError(
            f"hinf_state_feedback: LMI (4.12) infeasible at gamma = {targets[-1]:.6g} "
            f"(status {info.status!r}); binding constraint family: hinf_performance - "
            f"gamma is below the optimum or alpha too large: raise gamma or lower alpha",
            status=info.status, binding="hinf_performance")
        return _fail(dict(base_kw, iterations=tuple(iters), timings=timings), exc,
                     o.raise_on_failure)
    gt, info, ctrl, cert, Qv, Kx = res
    return HinfResult(
        controller=ctrl, gamma=gt,
        bounds={"gamma_min_lmi": gamma_min, "gamma": gt},
        solver=info.as_dict(), iterations=tuple(iters), timings=timings,
        certificate=cert, variables={"Q": T.unscale_Q(Qv), "K": Kx,
                                     "scaling": np.diag(T.T).copy()},
        success=cert.certified,
        message=("H-inf state feedback certified at gamma = %.6g" % gt)
        if cert.certified else cert.summary(), **base_kw)



def h2_state_feedback(plant: GeneralizedPlant, *, alpha: float = 0.0,
                      margin: float = DEFAULT_MARGIN, solver: str | None = None,
                      solver_options: dict | None = None, scale: bool = True,
                      raise_on_failure: bool = True, rtol_certificate: float = 1e-5
                      ) -> HinfResult:
    """H2-optimal state feedback u = K x by LMIs.

    In Q = Q', L, W = W' (controllability-Gramian form, the dual of eqs. 5.69-5.74)::

        [[AQ + QA' + B2 L + L'B2' + 2 alpha Q, B1], [B1', -I]] << -margin I,
        [[W, C1 Q + D12 L], [(C1 Q + D12 L)', Q]] >> margin I,

    minimise tr W; then ||T_zw||_2^2 < tr W and K = L Q^-1. Requires D11 = 0 (else the
    H2 norm is infinite).

    Returns
    -------
    HinfResult
        ``gamma`` is the certified bound sqrt(tr W) on ||T_zw||_2.
    """
    _check_plant(plant)
    require_continuous(plant, "h2_state_feedback")
    if np.any(plant.D11 != 0):
        raise SynthesisInputError(
            "D11: expected zero for a finite H2 norm, got a nonzero feedthrough w -> z",
            field="D11", expected=0, got="nonzero")
    check_stabilizable(plant.A, plant.B2)
    t_all = time.perf_counter()
    T = StateScaling.balance(plant.A, plant.B, plant.C) if scale else \
        StateScaling.identity(plant.n)
    g = T.plant(plant)
    n, nw, nz = g.n, g.nw, g.nz
    A = g.A + alpha * np.eye(n)
    Q = cp.Variable((n, n), symmetric=True, name="Q")
    L = cp.Variable((g.nu, n), name="L")
    W = cp.Variable((nz, nz), symmetric=True, name="W")
    AQ = A @ Q + g.B2 @ L
    lyap = sym_bmat([[AQ + AQ.T], [g.B1.T, -np.eye(nw)]])
    perf = sym_bmat([[W], [(g.C1 @ Q + g.D12 @ L).T, Q]])
    lmis = [negdef("H2 Lyapunov (5.71)", lyap, margin, family="h2_lyapunov"),
            posdef("H2 output (5.72)", perf, margin, family="h2_performance")]
    prob = cp.Problem(cp.Minimize(cp.trace(W)), [L_.constraint for L_ in lmis])
    cp_ = CompiledProblem(prob, solver=solver, solver_options=solver_options)
    info = cp_.solve()
    settings = dict(alpha=alpha, margin=margin, solver=cp_.solver, scale=scale)
    base_kw = dict(algorithm="h2_state_feedback (H2 LMI)", settings=settings,
                   versions=_versions())
    timings = {"compile_s": cp_.total_compile_s, "solve_s": cp_.total_solve_s}
    iters = ({"phase": "minimise tr W", "status": info.status, "solve_s": info.solve_s,
              "solver_iters": info.iterations},)
    if not info.ok or Q.value is None:
        exc = InfeasibleError(f"h2_state_feedback: status {info.status!r}",
                              status=info.status, binding="h2_lyapunov")
        return _fail(dict(base_kw, iterations=iters, timings=timings), exc,
                     raise_on_failure)
    Qv = np.array(Q.value)
    Kx = T.unscale_gain(np.array(L.value) @ np.linalg.inv(Qv))
    bound = float(np.sqrt(max(np.trace(W.value), 0.0)))
    ctrl = StateSpaceController.static(Kx, input_names=plant.state_names,
                                       output_names=plant.u_names, name="K")
    cert = certify(state_feedback_plant(plant), ctrl, gamma_h2=bound, lmis=lmis,
                   margin=margin, alpha=alpha, rtol=rtol_certificate,
                   extra_details={"cond_Q": float(np.linalg.cond(Qv))})
    timings["total_s"] = time.perf_counter() - t_all
    return HinfResult(controller=ctrl, gamma=bound, bounds={"h2_bound": bound},
                      solver=info.as_dict(), iterations=iters, timings=timings,
                      certificate=cert, variables={"Q": T.unscale_Q(Qv), "K": Kx},
                      success=cert.certified,
                      message=("H2 state feedback certified, ||T||_2 <= %.6g" % bound)
                      if cert.certified else cert.summary(), **base_kw)


# ------------------------------------------------------------------------ output feedback

def _projected_lmis(g: GeneralizedPlant, A, X, Y, gam, margin, nullspace: str):
    """The two projected LMIs of Theorem 4.2 (eq. 4.16) with structured bases."""
    n, nw, nz = g.n, g.nw, g.nz
    N12 = null_space_basis(np.hstack([g.B2.T, g.D12.T]), method=nullspace,
                           pivot_columns=list(range(n, n + nz)))
    N21 = null_space_basis(np.hstack([g.C2, g.D21]), method=nullspace,
                           pivot_columns=list(range(n, n + nw)))
    Nx, Nz = N12[:n], N12[n:]
    # N12' [[AX + XA', XC1'], [C1X, -gamma I]] N12 = G1' X Nx + Nx' X G1 - gamma Nz'Nz
    G1 = A.T @ Nx + g.C1.T @ Nz
    TX = G1.T @ X @ Nx
    lmi_x = sym_bmat([[TX + TX.T - gam * (Nz.T @ Nz)],
                      [(Nx.T @ g.B1 + Nz.T @ g.D11).T, -gam * np.eye(nw)]])
    Mx, Mw = N21[:n], N21[n:]
    G2 = A @ Mx + g.B1 @ Mw
    TY = G2.T @ Y @ Mx
    lmi_y = sym_bmat([[TY + TY.T - gam * (Mw.T @ Mw)],
                      [g.C1 @ Mx + g.D11 @ Mw, -gam * np.eye(nz)]])
    out = []
    if lmi_x.shape[0] > 0 and N12.shape[1] + nw > 0:
        out.append(negdef("projected X (4.16)", lmi_x, margin, family="hinf_control"))
    if lmi_y.shape[0] > 0:
        out.append(negdef("projected Y (4.16)", lmi_y, margin, family="hinf_filter"))
    return out, N12, N21


def _sym_np(M):
    M = np.asarray(M, dtype=float)
    return (M + M.T) / 2


def _reconstruct_Pcl(X, Y):
    """P_cl = [[Y, N], [N', W]] with P_cl^-1 = [[X, M], [M', *]] (eq. 4.31), by SVD of
    I - XY = M N' and W = -M^-1 X N."""
    n = X.shape[0]
    U, s, Vt = np.linalg.svd(np.eye(n) - X @ Y)
    sq = np.sqrt(s)
    M = U * sq
    N = Vt.T * sq
    W = -np.linalg.solve(M, X @ N)
    P = np.block([[Y, N], [N.T, W]])
    return (P + P.T) / 2


def _augmented(g: GeneralizedPlant, A, nc, alpha=0.0):
    """The plant augmented with nc controller states (eqs. 4.21-4.24), so that the closed
    loop with K = [[Ac, Bc], [Cc, Dc]] is affine in K: A_cl = A0 + B0 K C0, B_cl = B1 +
    B0 K D21, C_cl = C1 + D12 K C0, D_cl = D11 + D12 K D21 (``A`` in place of g.A, e.g.
    shifted; ``alpha`` on the controller states). Returns (A0, B0, C0, B1, C1, D12,
    D21)."""
    n, nw, nu, nz, ny = g.n, g.nw, g.nu, g.nz, g.ny
    A0 = np.block([[A, np.zeros((n, nc))], [np.zeros((nc, n)), alpha * np.eye(nc)]])
    B0 = np.block([[np.zeros((n, nc)), g.B2], [np.eye(nc), np.zeros((nc, nu))]])
    C0 = np.block([[np.zeros((nc, n)), np.eye(nc)], [g.C2, np.zeros((ny, nc))]])
    B1 = np.vstack([g.B1, np.zeros((nc, nw))])
    C1 = np.hstack([g.C1, np.zeros((nz, nc))])
    D12 = np.hstack([np.zeros((nz, nc)), g.D12])
    D21 = np.vstack([np.zeros((nc, nw)), g.D21])
    return A0, B0, C0, B1, C1, D12, D21


def _closed_loop_brl(g: GeneralizedPlant, A, P, Kvar, gam, nc, alpha=0.0):
    """BRL matrix (4.25)/(4.26) of the closed loop with K = [[Ac, Bc], [Cc, Dc]],
    affine in K for fixed P (eqs. 4.21-4.24)."""
    nw, nz = g.nw, g.nz
    A0, B0, C0, B1, C1, D12, D21 = _augmented(g, A, nc, alpha)
    Acl = A0 + B0 @ Kvar @ C0
    Bcl = B1 + B0 @ Kvar @ D21
    Ccl = C1 + D12 @ Kvar @ C0
    Dcl = g.D11 + D12 @ Kvar @ D21
    PA = P @ Acl
    return sym_bmat([[PA + PA.T], [(P @ Bcl).T, -gam * np.eye(nw)],
                     [Ccl, Dcl, -gam * np.eye(nz)]])


def _controller_lmi(g, A, P, gamma, margin, solver, solver_options, least_norm, stats,
                    alpha=0.0):
    """Solve the LMI (4.26) in K for fixed P_cl, in coordinates where P_cl = I.

    With P_cl = R R' and T = R^-T, the congruence diag(T, I, I) turns the BRL (4.25)
    with (A_cl, B_cl, C_cl) into the BRL with P = I for (T^-1 A_cl T, T^-1 B_cl,
    C_cl T): the same condition (an equally valid certificate of ||T_zw|| < gamma), but
    the data enter with cond(P_cl)^(1/2) instead of cond(P_cl), which is what makes
    the solve accurate for ill-conditioned P_cl. Returns (info, K, BRL value in these
    coordinates, BRL value with the original P_cl). With alpha > 0 the whole closed
    loop is shifted (controller states too: A0 = bd(A + alpha I, alpha I)), so the K
    found is the controller of the unshifted loop.
    """
    n, nw, nu, nz, ny = g.n, g.nw, g.nu, g.nz, g.ny
    nc = n
    R = np.linalg.cholesky(P)
    Ti = R.T                      # T^-1 with T = R^-T
    T_ = np.linalg.inv(R.T)
    A0, B0, C0, B1, C1, D12, D21 = _augmented(g, A, nc, alpha)
    K = cp.Variable((nc + nu, nc + ny), name="K")
    Acl = Ti @ A0 @ T_ + (Ti @ B0) @ K @ (C0 @ T_)
    Bcl = Ti @ B1 + (Ti @ B0) @ K @ D21
    Ccl = C1 @ T_ + D12 @ K @ (C0 @ T_)
    Dcl = g.D11 + D12 @ K @ D21
    brl = sym_bmat([[Acl + Acl.T], [Bcl.T, -gamma * np.eye(nw)],
                    [Ccl, Dcl, -gamma * np.eye(nz)]])
    k = brl.shape[0]
    prob = cp.Problem(cp.Minimize(0), [brl << -margin * np.eye(k)])
    cpp = CompiledProblem(prob, solver=solver, solver_options=solver_options)
    info = cpp.solve()
    Km = None if not info.ok or K.value is None else np.array(K.value)
    if Km is not None and least_norm:
        s0 = -float(np.linalg.eigvalsh(_sym_np(brl.value))[-1])
        tau = cp.Variable(name="tau")
        kn = sym_bmat([[tau * np.eye(nc + nu)], [K.T, tau * np.eye(nc + ny)]])
        p2 = CompiledProblem(cp.Problem(cp.Minimize(tau), [
            brl << -max(margin, 0.1 * s0) * np.eye(k), kn >> 0]), solver=solver,
            solver_options=solver_options)
        info2 = p2.solve()
        stats["compile_s"] += p2.total_compile_s
        stats["solve_s"] += p2.total_solve_s
        if info2.ok and K.value is not None:
            Km = np.array(K.value)
        else:
            K.value = Km
    stats["compile_s"] += cpp.total_compile_s
    stats["solve_s"] += cpp.total_solve_s
    if Km is None:
        return info, None, None, None
    val = _sym_np(brl.value)
    orig = _sym_np(_closed_loop_brl(g, A, P, Km, gamma, nc, alpha))
    return info, Km, val, orig


def _discrete(plant: GeneralizedPlant, o: LMIOptions, gamma):
    """A discrete plant: the discrete projected LMIs
    (:func:`pssynth.synthesis.hinf_discrete.hinf_output_feedback_discrete`)."""
    from pssynth.synthesis.hinf_discrete import hinf_output_feedback_discrete

    if o.alpha:
        raise SynthesisInputError(
            f"alpha: the alpha-degree of stability is a continuous-time shift; for a "
            f"discrete plant (dt={plant.dt}) scale A instead (spectral radius below "
            f"1/r for A/r), got alpha={o.alpha}", field="alpha", expected=0.0,
            got=o.alpha)
    res = hinf_output_feedback_discrete(plant, gamma=gamma, backoff=o.gamma_backoff,
                                        margin=o.margin, solver=o.solver,
                                        solver_options=o.solver_options,
                                        lyap_bound=o.lyap_bound)
    if o.raise_on_failure and not res.certificate.certified:
        raise CertificateError("hinf_output_feedback (discrete): "
                               + "; ".join(res.certificate.reasons))
    return res


def hinf_output_feedback(plant: GeneralizedPlant, options: LMIOptions | None = None, *,
                         gamma: float | None = None, **overrides) -> HinfResult:
    """Full-order H-infinity dynamic output feedback by Theorem 4.2.

    Step 1 (eq. 4.16): the projected LMIs in X = X', Y = Y' with the coupling
    [[X, I], [I, Y]] > 0 (scaled states, A shifted by alpha; null-space bases of
    [B2', D12'] and [C2, D21]); with ``gamma=None`` phase 1 minimises the level with
    X, Y <= lyap_bound I, then phase 2 solves the feasibility problem at (1 + b) times
    it (b from ``gamma_backoff``, x2.5 up to ``max_backoff``; an inexact phase 1 is
    tightened by bisection first, :func:`_tighten_gamma`). Step 2: P_cl from X, Y
    (eq. 4.31) and the LMI (4.26) in the controller matrices with P_cl fixed (a
    central K; the least-norm one with ``least_norm``). The explicit Gahinet formulas
    are not used. Every solve is logged in ``iterations``; the formulas are in
    ``docs/algorithms.md``, "Chapter 4 building blocks".

    Parameters
    ----------
    plant : GeneralizedPlant
        D22 must be 0 (remove a nonzero D22 by the loop shift K -> K (I + D22 K)^-1).
        A discrete plant (``dt`` set) goes to the discrete projected LMIs of
        :mod:`pssynth.synthesis.hinf_discrete` (``gamma``, ``gamma_backoff``,
        ``margin``, the solver and ``lyap_bound`` apply; ``alpha`` must be 0).
    options : LMIOptions, optional
        alpha, margin, solver and its options, back-offs, lyap_bound, null-space basis,
        least-norm K, scaling, raise_on_failure; see :class:`LMIOptions`.
    gamma : float, optional
        Fixed level (feasibility at gamma); default minimise.
    **overrides
        Any field of :class:`LMIOptions` by name.

    Returns
    -------
    HinfResult
        ``controller`` is a StateSpaceController of order n (inputs y, outputs u);
        ``variables`` hold X, Y (original coordinates) and P_cl (scaled coordinates).

    Notes
    -----
    Theorem 4.2, eqs. (4.16), (4.20)-(4.31); elimination lemma (4.17)-(4.18). The
    steps are :func:`_level_targets`, :func:`_of_attempt` (phase 2, P_cl, the
    controller LMI and the certificate at one level) and :func:`_of_search`.
    """
    o = with_overrides(LMIOptions, options, overrides, "hinf_output_feedback")
    _check_plant(plant)
    gamma = _check_gamma(gamma)
    if getattr(plant, "dt", None) is not None:
        return _discrete(plant, o, gamma)
    if np.any(plant.D22 != 0):
        raise SynthesisInputError(
            "D22: expected 0 for hinf_output_feedback; remove the feedthrough u -> y "
            "by a loop shift first", field="D22", expected=0, got="nonzero")
    check_stabilizable(plant.A, plant.B2)
    check_detectable(plant.A, plant.C2)
    t_all = time.perf_counter()
    T = StateScaling.balance(plant.A, plant.B, plant.C) if o.scale else \
        StateScaling.identity(plant.n)
    g = T.plant(plant)
    n = g.n
    A = g.A + o.alpha * np.eye(n)
    settings = dict(gamma=gamma, alpha=o.alpha, margin=o.margin,
                    gamma_backoff=o.gamma_backoff, max_backoff=o.max_backoff,
                    lyap_bound=o.lyap_bound, nullspace=o.nullspace,
                    least_norm=o.least_norm, scale=o.scale,
                    reconstruction="LMI (4.26) with P_cl from (4.31)")
    base_kw = dict(algorithm="hinf_output_feedback (Theorem 4.2)", settings=settings,
                   versions=_versions())
    iters: list[dict] = []
    timings = {"build_s": 0.0, "compile_s": 0.0, "solve_s": 0.0}

    phase1 = None
    if gamma is None:
        t0 = time.perf_counter()
        g1 = cp.Variable(name="gamma")
        prob1 = _xy_problem(g, A, o, g1, True)[0]
        timings["build_s"] += time.perf_counter() - t0
        phase1 = _minimise_gamma(prob1, g1, "minimise gamma (X, Y bounded)", timings,
                                 iters, o.solver, o.solver_options)
    t0 = time.perf_counter()
    gp = cp.Parameter(nonneg=True, name="gamma")
    prob2, X, Y, lmis, N12, N21 = _xy_problem(g, A, o, gp, False)
    timings["build_s"] += time.perf_counter() - t0
    p2 = CompiledProblem(prob2, solver=o.solver, solver_options=o.solver_options)
    settings["solver"] = p2.solver
    targets, gamma_min = _level_targets(gamma, lambda: phase1, p2, lmis, o, iters,
                                        "hinf_output_feedback",
                                        "hinf_control/hinf_filter")
    if isinstance(targets, InfeasibleError):
        return _fail(dict(base_kw, iterations=tuple(iters), timings=timings), targets,
                     o.raise_on_failure)
    ctx = _OFRun(plant=plant, g=g, A=A, opts=o, p2=p2, X=X, Y=Y, lmis=lmis,
                 nnz=int(np.count_nonzero(N12) + np.count_nonzero(N21)), iters=iters)
    res = _of_search(ctx, targets)
    timings["compile_s"] += p2.total_compile_s + ctx.kstats["compile_s"]
    timings["solve_s"] += p2.total_solve_s + ctx.kstats["solve_s"]
    timings["total_s"] = time.perf_counter() - t_all
    if res is None:
        return _fail(dict(base_kw, iterations=tuple(iters), timings=timings),
                     _of_failure(ctx, targets[-1]), o.raise_on_failure)
    gt, info, ctrl, cert, Xv, Yv, P = res
    return HinfResult(
        controller=ctrl, gamma=gt, bounds={"gamma_min_lmi": gamma_min, "gamma": gt},
        solver=info.as_dict(), iterations=tuple(iters), timings=timings,
        certificate=cert,
        variables={"X": T.unscale_Q(Xv), "Y": T.unscale_P(Yv), "P_cl_scaled": P,
                   "scaling": np.diag(T.T).copy()},
        success=cert.certified,
        message=("H-inf output feedback certified at gamma = %.6g" % gt)
        if cert.certified else cert.summary(), **base_kw)


def _xy_problem(g, A, o: LMIOptions, gam, bounded: bool):
    """The LMIs (4.16) in X, Y at the level ``gam`` (a variable: minimise it; a
    parameter: feasibility), with X, Y <= lyap_bound I when ``bounded``."""
    n = g.n
    X = cp.Variable((n, n), symmetric=True, name="X")
    Y = cp.Variable((n, n), symmetric=True, name="Y")
    lm, N12, N21 = _projected_lmis(g, A, X, Y, gam, o.margin, o.nullspace)
    lm.append(posdef("coupling [[X, I], [I, Y]]", sym_bmat([[X], [np.eye(n), Y]]),
                     o.margin, family="coupling"))
    cons = [x.constraint for x in lm]
    if bounded:
        cons += [X << o.lyap_bound * np.eye(n), Y << o.lyap_bound * np.eye(n)]
    obj = cp.Minimize(gam if isinstance(gam, cp.Variable) else 0)
    return cp.Problem(obj, cons), X, Y, lm, N12, N21


def _of_failure(ctx: "_OFRun", gamma_last: float) -> InfeasibleError:
    """The error of a failed output-feedback design, naming the binding family and
    whether the failure looks numerical or a level below the optimum."""
    fail_status = ctx.fail["status"]
    numerical = str(fail_status).startswith("solver_error") or "P_cl" in str(fail_status)
    hint = ("the solver failed numerically (ill-conditioned plant: nearly "
            "uncontrollable/unobservable modes?) - rescale the plant or try another "
            "solver" if numerical else "gamma is below the optimum or alpha too "
            "large: raise gamma or lower alpha")
    return InfeasibleError(
        f"hinf_output_feedback: failed at gamma = {gamma_last:.6g} (status "
        f"{fail_status!r}); binding constraint family: {ctx.fail['family']} - {hint}",
        status=fail_status, binding=ctx.fail["family"])


@dataclass
class _OFRun:
    """What the phase-2 attempts of :func:`hinf_output_feedback` share."""

    plant: GeneralizedPlant
    g: GeneralizedPlant
    A: np.ndarray
    opts: LMIOptions
    p2: CompiledProblem
    X: object
    Y: object
    lmis: list
    nnz: int
    iters: list
    kstats: dict = field(default_factory=lambda: {"compile_s": 0.0, "solve_s": 0.0})
    fail: dict = field(default_factory=lambda: {
        "family": "hinf_control/hinf_filter/coupling", "status": None})


def _of_search(ctx: _OFRun, targets):
    """Phase 2 at each level until one is certified; after a failed first level, the
    geometric mean of the failed and the certified level once more (the 2.5x back-off
    step can overshoot). Returns the best attempt or None."""
    res = None
    for k, gt in enumerate(targets):
        out = _of_attempt(ctx, gt)
        if out is not None:
            res = out
        if out is not None and out[3].certified:
            if k > 0:
                mid = float(np.sqrt(targets[k - 1] * gt))
                out2 = _of_attempt(ctx, mid,
                                   "feasibility at fixed gamma (4.16), refined back-off")
                if out2 is not None and out2[3].certified:
                    res = out2
            break
    return res


def _of_attempt(ctx: _OFRun, gt: float, phase: str = "feasibility at fixed gamma (4.16)"):
    """Phase 2 at gt, P_cl (4.31), controller LMI (4.26), certificate; all logged.
    Returns (gt, info, ctrl, cert, X, Y, P_cl) or None."""
    o, iters, fail = ctx.opts, ctx.iters, ctx.fail
    info = ctx.p2.solve({"gamma": gt})
    iters.append({"phase": phase, "status": info.status, "gamma": gt,
                  "solve_s": info.solve_s, "solver_iters": info.iterations})
    if not info.ok or ctx.X.value is None:
        fail["status"] = info.status
        return None
    Xv, Yv = np.array(ctx.X.value), np.array(ctx.Y.value)
    P = _reconstruct_Pcl(Xv, Yv)
    if not np.all(np.isfinite(P)) or np.linalg.eigvalsh(P)[0] <= 0:
        # the solver's X, Y violate the coupling (seen with SCS): P_cl is not > 0
        iters.append({"phase": "rebuild P_cl (4.31)", "status": "P_cl not > 0",
                      "gamma": gt})
        fail.update(family="coupling", status="P_cl not positive definite")
        return None
    kinfo, Km, k_val, k_orig = _controller_lmi(ctx.g, ctx.A, P, gt, o.margin, o.solver,
                                               o.solver_options, o.least_norm,
                                               ctx.kstats, o.alpha)
    iters.append({"phase": "controller LMI (4.26)", "status": kinfo.status,
                  "gamma": gt, "solve_s": kinfo.solve_s,
                  "solver_iters": kinfo.iterations,
                  "cond_Pcl": float(np.linalg.cond(P))})
    if Km is None:
        fail.update(family="controller_lmi", status=kinfo.status)
        return None
    # controller states are internal; only the plant states were scaled
    nc, plant = ctx.g.n, ctx.plant
    ctrl = StateSpaceController(Km[:nc, :nc], Km[:nc, nc:], Km[nc:, :nc], Km[nc:, nc:],
                                input_names=plant.y_names, output_names=plant.u_names,
                                name="K")
    checks = {x.name: (x.value(), x.sense, x.margin) for x in ctx.lmis}
    checks["closed-loop BRL (4.26), P_cl = I coordinates"] = (k_val, -1, o.margin)
    cert = certify(plant, ctrl, gamma_hinf=gt, lmis=checks, margin=o.margin,
                   alpha=o.alpha, rtol=o.rtol_certificate,
                   extra_details={"cond_X": float(np.linalg.cond(Xv)),
                                  "cond_Y": float(np.linalg.cond(Yv)),
                                  "cond_Pcl": float(np.linalg.cond(P)),
                                  "brl_4_26_original_coords_max_eig": float(
                                      np.linalg.eigvalsh(k_orig)[-1]),
                                  "controller_stable": ctrl.is_stable,
                                  "nullspace_nnz": ctx.nnz})
    if not cert.certified:
        iters.append({"phase": "certificate", "status": "not certified",
                      "gamma": gt, "reasons": list(cert.reasons)})
    return (gt, info, ctrl, cert, Xv, Yv, P)



# ------------------------------------------------------------------------ Riccati refs

def _verified_library_gamma(plant: GeneralizedPlant, K, reported: float, source: str,
                            bounds: dict, rtol: float = 1e-5) -> float:
    """The level a library controller really achieves: its closed-loop norm.

    A Riccati routine's reported gamma is not trusted (python-control 0.10.2 /
    Slycot 0.7.1 ``hinfsyn`` reported 0.156 on a plant whose optimum is 0.456; its
    controller's closed loop has norm 1.075). The closed loop of ``K = (Ak, Bk, Ck, Dk)``
    is formed and its H-inf norm computed independently; a reported gamma below the
    achieved norm is logged and replaced by the achieved norm. An unstable loop raises
    :class:`InfeasibleError`. ``bounds`` receives ``gamma_reported_<source>`` and
    ``gamma_achieved``.
    """
    cl = closed_loop(plant, StateSpaceController(*K))
    if spectral_abscissa(cl[0]) >= 0:
        raise InfeasibleError(
            f"{source} returned a controller whose closed loop is unstable (reported "
            f"gamma {reported:.6g}); use method='bisect'", status="library_unstable",
            binding="riccati")
    achieved = float(hinf_norm(cl))
    key = source.replace(".", "_")
    bounds[f"gamma_reported_{key}"] = reported
    bounds["gamma_achieved"] = achieved
    if achieved > reported * (1 + rtol):
        _log.warning("%s reported gamma = %.6g but its controller's closed loop has "
                     "||T_zw||_inf = %.6g; the achieved norm is used", source, reported,
                     achieved)
        return achieved * (1 + rtol / 10)
    return reported




def _upper_start(exists, start: float) -> float:
    hi = start
    for _ in range(60):
        if exists(hi):
            return hi
        hi *= 4.0
    raise InfeasibleError("no admissible gamma found below 4^60 times the start (the "
                          "Riccati equations have no stabilising solution at any level: "
                          "check stabilisability of (A, B2) and the rank of D12)",
                          status="no_gamma", binding="riccati")


def hinf_optimum_riccati(plant: GeneralizedPlant, *, rtol: float = 1e-5,
                         regularize: bool = False) -> float:
    """Optimal H-inf level of output feedback by bisection on SB10FD's existence test.

    Returns the smallest gamma (to relative ``rtol``, from above) at which Slycot's
    suboptimal routine SB10FD (the two AREs have stabilising solutions X, Y >= 0 and
    rho(XY) < gamma^2) returns a controller whose closed loop is verified stable with
    ||T_zw||_inf <= gamma (:func:`pssynth.synthesis.riccati.riccati_optimum`, the one
    gamma* routine of the package).

    Parameters
    ----------
    plant : GeneralizedPlant
        Continuous-time, or discrete-time (``dt`` set): then SB10DD's discrete Riccati
        formulas and the norm on the unit circle.
    rtol : float
        Relative bisection tolerance.
    regularize : bool
        If the assumptions (A2)-(A4) fail (rank-deficient D12 or D21, imaginary-axis
        zeros), apply the stated minimal regularisation of
        :func:`~pssynth.synthesis.riccati.regularised_plant` and return the original
        plant's norm under the regularised optimal controller (an upper estimate);
        ``False`` raises :class:`SynthesisInputError` naming the failed condition.

    Raises
    ------
    SynthesisInputError
        (A1) stabilisability/detectability, or (A2)-(A4) without ``regularize``.
    """
    _check_plant(plant)
    return riccati_optimum(plant, rtol=rtol, regularize=regularize,
                           routine="hinf_optimum_riccati").gamma_star


def _check_riccati_plant(plant: GeneralizedPlant, gamma, method: str) -> bool:
    """Stabilisability and detectability (on the unit circle for a discrete plant) and
    the method's time domain; returns whether the plant is discrete."""
    disc = plant.dt is not None
    check_stabilizable(plant.A, plant.B2, discrete=disc)
    check_detectable(plant.A, plant.C2, discrete=disc)
    if disc and gamma is None and method == "hinfsyn":
        raise SynthesisInputError(
            f"method: python-control's hinfsyn is continuous-time only; for a discrete "
            f"plant (dt={plant.dt}) use method='bisect' (SB10DD)", field="method",
            expected="bisect", got=method)
    return disc


def hinfsyn_riccati(plant: GeneralizedPlant, gamma: float | None = None, *,
                    method: str = "bisect", backoff: float = 1e-2, rtol: float = 1e-4,
                    regularize: bool = False,
                    raise_on_failure: bool = True) -> HinfResult:
    """Riccati-based H-inf output feedback (Slycot SB10AD), closed loop always checked.

    Parameters
    ----------
    plant : GeneralizedPlant
        Must satisfy SB10AD's assumptions (D12 full column rank, D21 full row rank, no
        imaginary-axis zeros of the (1,2) and (2,1) blocks).
    gamma : float, optional
        If given, the suboptimal controller at this gamma (SB10FD, the suboptimal
        routine behind SB10AD).
    method : {"bisect", "hinfsyn"}
        With ``gamma=None``: ``"bisect"`` finds the optimum by bisection on SB10AD's
        existence test (:func:`hinf_optimum_riccati`) and returns the suboptimal
        controller at (1 + backoff) times it; ``"hinfsyn"`` calls python-control's
        ``hinfsyn`` as shipped (SB10AD from gamma = 1e100, slow and sometimes
        leaving the loop unstable, or reporting a gamma below what its controller
        achieves - hence the check: the reported gamma is replaced by the achieved
        closed-loop norm when it is lower, and logged; see
        :func:`_verified_library_gamma`).
    backoff, rtol : float
        Back-off above the bisected optimum, and bisection tolerance.
    regularize : bool
        If the assumptions (A2)-(A4) fail (rank-deficient D12/D21, imaginary-axis
        zeros), design on the regularised plant of
        :func:`~pssynth.synthesis.riccati.regularised_plant` (reported in
        ``bounds["regularisation"]``; the certificate is on the original plant);
        ``False`` (default) raises :class:`SynthesisInputError` naming the condition.

    Returns
    -------
    HinfResult
        ``gamma`` is the level SB10AD was asked for; ``bounds["gamma_opt_riccati"]``
        the bisected optimum; the certificate checks stability and ||T_zw|| <= gamma.
    """
    _check_plant(plant)
    gamma = _check_gamma(gamma)
    disc = _check_riccati_plant(plant, gamma, method)
    t0 = time.perf_counter()
    bounds = {}
    settings = dict(gamma=gamma, method=method, backoff=backoff, rtol=rtol,
                    regularize=regularize)
    failed = [f for f in riccati_conditions(plant)["failed"] if not f.startswith("(A1)")]
    design, opt = plant, None
    if failed and not regularize:
        raise SynthesisInputError(
            "hinfsyn_riccati: the Riccati formulas' assumptions fail: " + "; ".join(failed)
            + " (pass regularize=True for a stated minimal regularisation, or use the LMI "
            "route hinf_output_feedback)", field="plant",
            expected="(A2)-(A4) of the Riccati formulas", got=failed)
    if failed:
        opt = riccati_optimum(plant, rtol=rtol, regularize=True, routine="hinfsyn_riccati")
        design = opt.plant
        bounds["regularisation"] = dict(opt.regularisation)
    route = "sb10dd" if disc else "sb10fd"
    base_kw = dict(algorithm=f"hinfsyn_riccati ({method if gamma is None else route})",
                   settings=settings, versions=_versions())
    try:
        if gamma is None and method == "hinfsyn":
            import control
            K, _, gam, _ = control.hinfsyn(design.to_statespace(), plant.ny, plant.nu)
            Ak, Bk, Ck, Dk = K.A, K.B, K.C, K.D
            gam = _verified_library_gamma(plant, (Ak, Bk, Ck, Dk), float(gam),
                                          "control.hinfsyn", bounds)
        else:
            if gamma is None:
                if method != "bisect":
                    raise SynthesisInputError(
                        f"method: expected 'bisect' or 'hinfsyn', got {method!r}",
                        field="method", expected=("bisect", "hinfsyn"), got=method)
                if opt is None:
                    gopt = hinf_optimum_riccati(plant, rtol=rtol)
                    bounds["gamma_opt_riccati"] = gopt
                else:           # the level is set on the regularised (design) plant
                    gopt = opt.regularisation["gamma_star_eps"]
                    bounds["gamma_opt_riccati"] = opt.gamma_star
                gam = gopt * (1 + backoff)
            else:
                gam = gamma
            Ak, Bk, Ck, Dk = _ROUTES[_routes_for(design)[0]](design, gam)
    except InfeasibleError as exc:
        return _fail(base_kw, exc, raise_on_failure)
    except SynthesisInputError:
        raise
    except SLYCOT_FAILURE as exc:
        err = InfeasibleError(
            f"hinfsyn_riccati: {route.upper()} found no admissible controller at gamma = "
            f"{gamma if gamma is not None else 'optimum'} ({exc}); gamma is below the "
            f"optimum of the {'regularised ' if opt is not None else ''}plant - raise "
            f"gamma", status="sb10fd_failed", binding="riccati")
        return _fail(base_kw, err, raise_on_failure)
    solve_s = time.perf_counter() - t0
    ctrl = StateSpaceController(Ak, Bk, Ck, Dk, input_names=plant.y_names,
                                output_names=plant.u_names, name="K_riccati")
    cert = certify(plant, ctrl, gamma_hinf=gam, rtol=1e-5)
    if gamma is not None and not cert.certified:
        err = InfeasibleError(
            f"hinfsyn_riccati: SB10FD returned a controller at gamma = {gamma:.6g} but "
            f"its closed loop fails ({cert.summary()}); gamma is below the optimum - "
            f"raise gamma", status="closed_loop_check_failed", binding="riccati")
        return _fail(base_kw, err, raise_on_failure)
    bounds["gamma"] = gam
    return HinfResult(controller=ctrl, gamma=gam, bounds=bounds,
                      solver={"name": f"slycot.{route}" if method == "bisect" or gamma is not None else "slycot.sb10ad (control.hinfsyn)", "version":
                              package_versions().get("slycot", "unknown"),
                              "status": "ok", "tolerances": {"rtol": rtol}},
                      timings={"compile_s": 0.0, "solve_s": solve_s,
                               "total_s": time.perf_counter() - t0},
                      certificate=cert, success=cert.certified,
                      message=("Riccati H-inf controller certified at gamma = %.6g" % gam)
                      if cert.certified else cert.summary(), **base_kw)


def _sf_normalise(plant: GeneralizedPlant):
    require_continuous(plant, "the Riccati state-feedback references (hinf_sf_riccati, "
                       "h2_sf_riccati)")
    R = plant.D12.T @ plant.D12
    if plant.nu == 0 or np.linalg.matrix_rank(R) < plant.nu:
        raise SynthesisInputError(
            "D12: expected full column rank for the Riccati state-feedback reference",
            field="D12", expected="full column rank", got="rank deficient")
    if np.any(plant.D11 != 0):
        raise SynthesisInputError("D11: expected 0 for the Riccati state-feedback "
                                  "reference", field="D11", expected=0, got="nonzero")
    return R


def hinf_sf_riccati(plant: GeneralizedPlant, gamma: float) -> np.ndarray | None:
    """H-inf state-feedback gain from the ARE at level gamma, or None if none exists.

    Solves A'X + XA - (XB2 + S) R^-1 (B2'X + S') + X B1 B1' X / gamma^2 + C1'C1 = 0
    (R = D12'D12, S = C1'D12, D11 = 0) for the stabilising X >= 0 by the indefinite
    generalised CARE; K = -R^-1 (B2'X + S'). gamma > optimum iff X exists.
    """
    R = _sf_normalise(plant)
    n, nw = plant.n, plant.nw
    Bb = np.hstack([plant.B1, plant.B2])
    Rb = sla.block_diag(-gamma ** 2 * np.eye(nw), R)
    Sb = np.hstack([np.zeros((n, nw)), plant.C1.T @ plant.D12])
    # gamma <= optimum when the Hamiltonian has imaginary-axis eigenvalues; scipy's
    # CARE solver does not detect that reliably, so test it (and the residual) here.
    Ri = np.linalg.inv(R)
    At = plant.A - plant.B2 @ Ri @ (plant.D12.T @ plant.C1)
    Qt = plant.C1.T @ (np.eye(plant.nz) - plant.D12 @ Ri @ plant.D12.T) @ plant.C1
    Gt = plant.B1 @ plant.B1.T / gamma ** 2 - plant.B2 @ Ri @ plant.B2.T
    Hm = np.block([[At, Gt], [-Qt, -At.T]])
    hscale = max(1.0, np.linalg.norm(Hm, 1))
    if np.min(np.abs(np.linalg.eigvals(Hm).real)) <= 1e-9 * hscale:
        return None
    try:
        X = sla.solve_continuous_are(plant.A, Bb, plant.C1.T @ plant.C1, Rb, s=Sb)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(X)):
        return None
    X = (X + X.T) / 2
    res = At.T @ X + X @ At + X @ Gt @ X + Qt
    if np.abs(res).max() > 1e-7 * max(1.0, np.abs(X).max() * hscale
                                        + np.abs(X @ Gt @ X).max()):
        return None
    ev = np.linalg.eigvalsh(X)
    if ev[0] < -1e-8 * max(1.0, abs(ev[-1])):
        return None
    # stabilising for the worst-case loop
    Acl_w = plant.A + Bb @ np.linalg.solve(Rb, -(Bb.T @ X + Sb.T))
    if spectral_abscissa(Acl_w) >= 0:
        return None
    K = -np.linalg.solve(R, plant.B2.T @ X + plant.D12.T @ plant.C1)
    if spectral_abscissa(plant.A + plant.B2 @ K) >= 0:
        return None
    return K


def hinf_sf_optimum_riccati(plant: GeneralizedPlant, *, rtol: float = 1e-6) -> float:
    """Optimal H-inf state-feedback level by bisection on ARE solvability."""
    ex = lambda gm: hinf_sf_riccati(plant, gm) is not None
    hi = _upper_start(ex, 1.0)
    return _bisect(ex, 0.0, hi, rtol)


def h2_sf_riccati(plant: GeneralizedPlant) -> tuple[np.ndarray, float]:
    """H2-optimal state feedback by the CARE; returns (K, optimal ||T_zw||_2)."""
    R = _sf_normalise(plant)
    S = plant.C1.T @ plant.D12
    X = sla.solve_continuous_are(plant.A, plant.B2, plant.C1.T @ plant.C1, R, s=S)
    K = -np.linalg.solve(R, plant.B2.T @ X + S.T)
    from pssynth.synthesis.norms import h2_norm
    cl = closed_loop(state_feedback_plant(plant), StateSpaceController.static(K))
    return K, h2_norm(cl)
