"""Multi-model form of Algorithms IV–V: one structured decentralized controller for
several plants (operating points) with per-scenario Lyapunov matrices.

Scenario plants P_s, s = 1..S, share the station structure and the fixed controller
parts (:mod:`pssynth.synthesis.structure`); the masked gain K~ is common. The
criterion is the worst case γ_wc = max_s ||T_zw1,s||_inf (the norm of the block-diagonal
stack of the scenario loops), optionally with a damping region: every oscillatory
closed-loop eigenvalue of every scenario (within ``damping_band_rad_s``) with damping
ratio at least ``zeta_min`` (the Chilali–Gahinet conic sector, enforced here as an exact
penalty on the true eigenvalues in the nonsmooth step, and checked by eigenvalues).

Method (the structure-keeping refinement of
:mod:`pssynth.synthesis.algorithms.algorithm4_5_structured`, extended as the alternations of
Chapter 5 extend to several plants):

1. start: the single-model design on the first scenario (Algorithms IV + V or its
   refinement), or a given K~;
2. stabilise every scenario: with P_s from the shifted Lyapunov equation of each
   unstable scenario loop, one LMI in K~ and a common shift per step;
3. P–K alternation: P-step per scenario (the stabilising solution of scenario s's
   bounded-real Riccati equation at f·γ_wc), then one K~-step minimising γ² subject to
   the S bounded-real LMIs in the shared K~ (cost linear in S);
4. descent on the true worst case (max_s of the independently computed norms, plus the
   damping penalty), from where the alternation stalls.

The H2 channel is not optimised over the set; its norm is reported per scenario. The
certificate is per scenario: each closed loop stable with ||T_zw1,s|| < γ (a
bounded-real certificate P_s from the Riccati equation), and the damping region checked
by eigenvalues.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Callable, Sequence

import numpy as np

from pssynth.errors import InfeasibleError, SynthesisInputError
from pssynth.synthesis.damping_band import band_modes, least_band_damping
from pssynth.options import with_overrides
from pssynth.synthesis._smalllmi import solve_barrier
from pssynth.synthesis.algorithms._descent import last_point_cache
from pssynth.synthesis.algorithms.algorithm4_5_structured import (
    StructuredResult, _channels, _descend_norm_gradient, _Gains, _Problem, _result,
    _riccati_p_step, _Run, _stabilise, _validate, augment_with_structure, structured_h2hinf)
from pssynth.synthesis.lmi import DEFAULT_MARGIN
from pssynth.synthesis.norms import damping_sensitivities, spectral_abscissa
from pssynth.synthesis.plant import GeneralizedPlant
from pssynth.synthesis.results import Certificate

__all__ = ["MultiStructuredResult", "MultiStructuredOptions", "structured_h2hinf_multi",
           "worst_damping_of"]


@dataclass(frozen=True, eq=False)
class MultiStructuredResult(StructuredResult):
    """Result of :func:`structured_h2hinf_multi`: the fields of the binding scenario's
    :class:`StructuredResult`, and per scenario ``per_scenario`` (hinf_norm, h2_norm,
    least damping, spectral abscissa, certified) with the index of the binding one."""

    per_scenario: tuple = ()
    binding_scenario: int = -1
    worst_damping: float = float("nan")


def worst_damping_of(probs, theta, band=None) -> float:
    """min over scenarios of the least damping ratio of the oscillatory closed-loop
    eigenvalues (within ``band`` in rad/s); the negated spectral abscissa when a loop is
    unstable."""
    return min(least_band_damping(p.closed(theta, p.hi)[0], band) for p in probs)


class _Worst:
    """The scenario problems as one: the objective of the nonsmooth step is the worst
    case norm, plus an exact penalty on the damping region."""

    def __init__(self, probs, zeta_min, band, rho, g_scale, hard=False):
        self.probs, self.gains = probs, probs[0].gains
        self.zeta_min, self.band, self.rho, self.g_scale = zeta_min, band, rho, g_scale
        self.hard = hard

    def hinf(self, theta):
        g = max(p.hinf(theta) for p in self.probs)
        if not np.isfinite(g) or self.zeta_min is None:
            return g
        short = max(0.0, self.zeta_min - worst_damping_of(self.probs, theta, self.band))
        if self.hard and short > 0:      # a feasible start stays inside the region
            return float("inf")
        return g + self.rho * self.g_scale * short

    def feasible_theta(self, theta):
        return self.probs[0].feasible_theta(theta)


class _Abscissa(_Worst):
    """max over scenarios of the spectral abscissa (the stabilisation objective)."""

    def __init__(self, probs):
        super().__init__(probs, None, None, 0.0, 1.0)

    def hinf(self, theta):
        return max(spectral_abscissa(p.acl(theta)) for p in self.probs)


def _stabilise_all(probs, theta, *, max_iter, log, progress, t0, band=None):
    """Stabilise every scenario loop: the Lyapunov-shift LMI steps, then (if they stall)
    a descent on the worst spectral abscissa."""
    theta, ok = _stabilise(list(probs), theta, max_iter=min(max_iter, 15), log=log,
                           progress=progress, t0=t0)
    if ok:
        return theta, True
    theta = _max_min_damping(probs, theta, band=band, max_iter=4 * max_iter, log=log,
                             progress=progress, t0=t0)
    if all(spectral_abscissa(p.acl(theta)) < -1e-6 for p in probs):
        return theta, True
    theta, a, stop = _descend_norm_gradient(_Abscissa(probs), theta, -1e-3,
                                            max_iter=max_iter, log=log, progress=progress,
                                            t0=t0, rtol=1e-6)
    log.append({"phase": "stabilise (abscissa descent)", "abscissa": a, "stop": stop,
                "time_s": time.perf_counter() - t0})
    return theta, all(spectral_abscissa(p.acl(theta)) < -1e-6 for p in probs)


def _descend_gamma_all(probs, theta, *, max_iter, log, progress, t0,
                       p_ladder=((1.001, 1e-7), (1.02, 1e-4), (1.1, 1e-2), (1.3, 1e-1))):
    """P-K alternation on the worst case: per-scenario Riccati P-steps, one K~-step
    with the S bounded-real LMIs and a common gamma^2 (module docstring, step 3)."""
    G, m = probs[0].gains, probs[0].gains.m
    worst = _Worst(probs, None, None, 0.0, 1.0)
    gcl = worst.hinf(theta)
    cc = np.zeros(m + 1)
    cc[m] = 1.0
    stall = 0
    for k in range(max_iter):
        best = (theta, gcl, None)
        for f, eps in p_ladder:
            blocks, ok = [], True
            for i, p in enumerate(probs):
                A, B, C, D = p.closed(theta, p.hi)
                P, _ = _riccati_p_step(A, B, C, D, gcl * f, p.alpha, eps)
                if P is None:
                    ok = False
                    break
                blocks.append(p.loop.brl_block(P, G.K_const, G.entries(), p.hi, None, 1.0,
                                               p.alpha, gw_index=m, name=f"brl[{i}]"))
            if not ok:
                continue
            res = solve_barrier(cc, blocks, np.r_[theta, (gcl * f * 1.07) ** 2],
                                lower=np.r_[G.lower, 0.0], upper=np.r_[G.upper, np.inf],
                                reg=np.r_[np.full(m, 1e-9), 0],
                                gap_tol=1e-7 * gcl ** 2)
            new = worst.feasible_theta(res.x[:m])
            gnew = worst.hinf(new)
            d = new - theta
            s_ = 2.0
            while np.any(d) and np.isfinite(gnew) and s_ <= 2.0 ** 30:
                cand = worst.feasible_theta(theta + s_ * d)
                gc = worst.hinf(cand)
                if not (np.isfinite(gc) and gc < gnew):
                    break
                new, gnew = cand, gc
                s_ *= 2.0
            if np.isfinite(gnew) and gnew < best[1]:
                best = (new, gnew, (f, eps))
            if best[1] < gcl * (1 - 1e-3):
                break
        new, gnew, rung = best
        entry = {"phase": "gamma descent (all scenarios)", "iter": k, "gamma_wc": gcl,
                 "gamma_new": gnew, "p_level": rung, "time_s": time.perf_counter() - t0}
        log.append(entry)
        if progress:
            progress(entry)
        if rung is None:
            return theta, gcl, "gamma descent stalled" if k else "no descent from the start"
        stall = stall + 1 if gnew > gcl * (1 - 1e-3) else 0
        theta, gcl = new, gnew
        if stall >= 3:
            return theta, gcl, "gamma descent stalled"
    return theta, gcl, "gamma descent: max_iter"


def _norm_and_grad(p, theta):
    """||T_zw1|| of one scenario (shifted by alpha) and its exact gradient in theta
    (:meth:`StaticLoop.hinf_grad`: d sigma_max = Re(u* dG(j w*) v) at the peak
    frequency w*, a simple singular value; the feedthrough's at w* = inf)."""
    G = p.gains
    h, _, grad = p.loop.hinf_grad(G.K(theta), p.hi, p.alpha)
    if grad is None:
        return h, np.zeros(G.m)
    return h, grad[G.rows, G.cols]


def _damping_and_grad(p, theta, band, n_low):
    """The n_low least damping ratios of one scenario's oscillatory closed-loop modes
    (within ``band``, rad/s) and their exact gradients in theta (eigenvalue
    sensitivities; A_cl is affine in theta: dA = Bu[:, r] Cy[c, :])."""
    G, L = p.gains, p.loop
    lam, a, b = L.eig_sensitivities(G.K(theta))
    osc, below, w_lo = band_modes(lam, band)
    # unstable eigenvalues outside the band count with -Re (an unstable loop is first
    # stabilised); guarded ones under the band with their damping at the lower edge
    out = (~osc) & (~below) & (lam.real > 0) & (lam.imag >= 0)
    idx = np.concatenate([np.nonzero(m)[0] for m in (osc, below, out)])
    if idx.size == 0:
        return np.ones(1), np.zeros((1, G.m))
    at = np.where(below, lam.real + 1j * (w_lo or 1.0), lam)   # the edge point if guarded
    z_all = np.where(osc | below, -at.real / np.abs(at), -lam.real)
    keep = idx[np.argsort(z_all[idx])[:n_low]]
    vals, grads = [], []
    for k in keep:
        dl = a[k, G.rows] * b[G.cols, k]
        if osc[k] or below[k]:
            dlk = dl if osc[k] else dl.real + 0j         # the edge point moves with Re
            z, dz = damping_sensitivities(at[k:k + 1], dlk[None, :])
            grads.append(dz[0])
            vals.append(z[0])
        else:
            grads.append(-dl.real)
            vals.append(-lam[k].real)
    while len(vals) < n_low:
        vals.append(vals[-1])
        grads.append(grads[-1])
    return np.array(vals), np.array(grads)


def _last_point_cache(fn):
    """fn(x) memoised for the last x
    (:func:`pssynth.synthesis.algorithms._descent.last_point_cache`;
    SLSQP asks for a constraint's value and its Jacobian at the same point)."""
    return last_point_cache(fn)

def _sqp_common(probs, m):
    """SLSQP pieces both SQPs share: the H2-channel equality on theta (if any) and the
    gain bounds, for x = [theta; t]."""
    p0, G = probs[0], probs[0].gains
    cons = []
    if p0.A_eq is not None:
        Aq, bq = p0.A_eq, p0.A_eq @ p0.theta_p
        cons.append({"type": "eq", "fun": lambda x: Aq @ x[:m] - bq,
                     "jac": lambda x: np.hstack([Aq, np.zeros((Aq.shape[0], 1))])})
    bounds = [(lo if np.isfinite(lo) else None, hi if np.isfinite(hi) else None)
              for lo, hi in zip(G.lower, G.upper)]
    return cons, bounds


def _max_min_damping(probs, theta, *, band, max_iter, log, progress, t0):
    """Raise the worst-case damping: the multi-scenario tuner's optimiser
    (:func:`pssynth.synthesis.algorithms.tuner.tune_decentralized`: soft-min continuation,
    BFGS, SQP on the epigraph form) on the free gains of the augmented plants, started from
    theta; where the structure does not fit it (masked entries, stations of different
    sizes) the SQP of :func:`_sqp_damping`. Keeps the better point."""
    from pssynth.synthesis.algorithms.tuner import FreeLocalStructure, tune_decentralized

    G = probs[0].gains
    locs = G.structure.local
    fits = (len({(s.n_out, s.n_ext) for s in locs}) == 1
            and all(bool(np.all(s.mask)) for s in locs)
            and not np.any(G.K_const) and np.all(~np.isfinite(G.lower))
            and np.all(~np.isfinite(G.upper)))
    z0 = worst_damping_of(probs, theta, band)
    if not fits:
        return _sqp_damping(probs, theta, band=band, max_iter=max_iter, log=log,
                            progress=progress, t0=t0)
    s0 = locs[0]
    bound = max(100.0, 5.0 * float(np.max(np.abs(theta), initial=0.0)))
    form = FreeLocalStructure(order=0, bound=bound, n_in=s0.n_ext, n_out=s0.n_out)
    per = s0.n_out * s0.n_ext
    initial = [theta[i * per:(i + 1) * per] for i in range(len(locs))]
    band_hz = (0.0, np.inf) if band is None else (band[0] / (2 * np.pi),
                                                 band[1] / (2 * np.pi))
    guard = band is not None and len(band) > 2 and bool(band[2])
    r = tune_decentralized([(p.loop.A, p.loop.Bu, p.loop.Cy) for p in probs], form,
                           band_hz=band_hz, guard_below_band=guard, starts=1,
                           initial=initial,
                           max_iter=max_iter, polish_iter=max_iter)
    cand = probs[0].feasible_theta(np.concatenate(
        [np.asarray(par["D"], float).ravel() for par in r.parameters]))
    z1 = worst_damping_of(probs, cand, band)
    entry = {"phase": "max-min damping (tuner)", "worst_damping": z1, "from": z0,
             "accepted": bool(z1 > z0), "time_s": time.perf_counter() - t0}
    log.append(entry)
    if progress:
        progress(entry)
    return cand if z1 > z0 else theta


def _sqp_damping(probs, theta, *, band, max_iter, n_low=4, log, progress, t0):
    """Stabilise by max-min damping: SLSQP on max t s.t. v_k,s(theta) >= t for the n_low
    least damped (or unstable) modes of every scenario, exact gradients."""
    from scipy.optimize import minimize

    G = probs[0].gains
    m = G.m

    def values(x):
        dz = [_damping_and_grad(p, x[:m], band, n_low) for p in probs]
        return np.concatenate([a for a, _ in dz]), np.vstack([b for _, b in dz])

    ev = _last_point_cache(values)

    z0 = float(ev(np.r_[theta, 0.0])[0].min())
    extra, bounds = _sqp_common(probs, m)
    cons = [{"type": "ineq", "fun": lambda x: ev(x)[0] - x[m],
             "jac": lambda x: np.hstack([ev(x)[1], -np.ones((ev(x)[1].shape[0], 1))])}]
    cons += extra
    bounds = bounds + [(-10.0, 1.0)]
    p0 = probs[0]
    res = minimize(lambda x: -x[m], np.r_[theta, z0], jac=lambda x: np.r_[np.zeros(m), -1.0],
                   method="SLSQP", constraints=cons, bounds=bounds,
                   options={"maxiter": int(max_iter), "ftol": 1e-10})
    cand = p0.feasible_theta(res.x[:m])
    z1 = worst_damping_of(probs, cand, band)
    better = z1 > worst_damping_of(probs, theta, band)
    entry = {"phase": "stabilise (max-min damping SQP)", "worst_damping": z1,
             "iterations": int(res.nit), "status": str(res.message),
             "accepted": bool(better), "time_s": time.perf_counter() - t0}
    log.append(entry)
    if progress:
        progress(entry)
    return cand if better else theta


def _sqp_worst_case(probs, theta, *, zeta_min, band, max_iter, n_low=4, log, progress,
                    t0):
    """SQP (SLSQP) on the epigraph form min t s.t. ||T_zw1,s||(theta) <= t for every
    scenario and, with ``zeta_min``, zeta_k,s(theta) >= zeta_min for the n_low least
    damped modes of every scenario; exact gradients; gain bounds and the H2-channel
    equality kept. Returns the better of the start and the SQP point (by the true
    worst case, damping region first)."""
    from scipy.optimize import minimize

    G = probs[0].gains
    m = G.m

    def values(x):
        th = x[:m]
        ng = [_norm_and_grad(p, th) for p in probs]
        gs, Jg = np.array([a for a, _ in ng]), np.array([b for _, b in ng])
        if zeta_min is None:
            return gs, Jg, np.zeros(0), np.zeros((0, m))
        dz = [_damping_and_grad(p, th, band, n_low) for p in probs]
        return gs, Jg, np.concatenate([a for a, _ in dz]), np.vstack([b for _, b in dz])

    ev = _last_point_cache(values)

    def score(th):
        g = max(p.hinf(th) for p in probs)
        zw = worst_damping_of(probs, th, band) if zeta_min is not None else 1.0
        short = 0.0 if zeta_min is None else max(0.0, zeta_min - zw)
        return (short, g)

    g0 = max(p.hinf(theta) for p in probs)
    if not np.isfinite(g0):
        return theta, "sqp: start not stable"
    x0 = np.r_[theta, 1.05 * g0]
    cons = [{"type": "ineq",
             "fun": lambda x: x[m] - ev(x)[0],
             "jac": lambda x: np.hstack([-ev(x)[1], np.ones((len(probs), 1))])}]
    if zeta_min is not None:
        z_req = zeta_min + 2e-4          # a little inside: the SQP ends on the boundary
        cons.append({"type": "ineq", "fun": lambda x: ev(x)[2] - z_req,
                     "jac": lambda x: np.hstack([ev(x)[3], np.zeros((ev(x)[3].shape[0], 1))])})
    p0 = probs[0]
    extra, bounds = _sqp_common(probs, m)
    cons += extra
    bounds = bounds + [(0.0, None)]
    res = minimize(lambda x: x[m], x0, jac=lambda x: np.r_[np.zeros(m), 1.0],
                   method="SLSQP", constraints=cons, bounds=bounds,
                   options={"maxiter": int(max_iter), "ftol": 1e-9})
    cand = p0.feasible_theta(res.x[:m])
    s0, s1 = score(theta), score(cand)
    better = (s1[0] < s0[0] - 1e-9) or (s1[0] <= s0[0] + 1e-9 and s1[1] < s0[1])
    entry = {"phase": "sqp (epigraph, all scenarios)", "gamma_wc": s1[1],
             "worst_damping": (zeta_min - s1[0]) if zeta_min is not None and s1[0] > 0
             else worst_damping_of(probs, cand, band), "iterations": int(res.nit),
             "status": str(res.message), "accepted": bool(better),
             "time_s": time.perf_counter() - t0}
    log.append(entry)
    if progress:
        progress(entry)
    return (cand if better else theta), f"sqp: {res.message}"


@dataclass(frozen=True)
class MultiStructuredOptions:
    """Options of :func:`structured_h2hinf_multi`; every field can also be given to it
    by name.

    Parameters
    ----------
    n_w0 : int
        Leading disturbance columns of the H2 channel (reported, not optimised).
    gamma : float, optional
        Required worst-case bound; default 1.05 x the worst case reached.
    alpha : float
        Degree of stability (closed-loop eigenvalues left of -alpha, Remark 5.8).
    zeta_min : float, optional
        Damping region: least damping ratio of the oscillatory closed-loop eigenvalues of
        every scenario (with imaginary part within ``damping_band_rad_s``).
    damping_band_rad_s : (float, float), optional
        The band of the damping region (rad/s); None: every oscillatory eigenvalue.
    guard_below_band : bool
        With a band: an oscillatory eigenvalue under its lower edge w_lo must have the
        damping the region asks for at the edge, zeta(Re(lambda) + j w_lo) >= zeta_min
        (a decay of at least zeta_min w_lo / sqrt(1 - zeta_min^2)). Without it a mode can
        leave the region by sliding under the band, lightly damped, with a large norm.
    penalty : float
        Weight of the exact damping penalty: a shortfall dz costs penalty * dz times the
        starting worst-case norm.
    refine_iter : int
        Iterations per phase.
    start_gain : array, optional
        Starting K~ (the block-diagonal masked gain); default the single-model design on
        the first scenario.
    margin : float
        Strictness margin of every scenario's certificate.
    progress : callable, optional
        Called with each log entry.
    raise_on_failure : bool
        Raise :class:`InfeasibleError` when a scenario's certificate fails.
    """

    n_w0: int = 0
    gamma: float | None = None
    alpha: float = 0.0
    zeta_min: float | None = None
    damping_band_rad_s: tuple[float, float] | None = None
    guard_below_band: bool = True
    penalty: float = 20.0
    refine_iter: int = 60
    start_gain: np.ndarray | None = None
    margin: float = DEFAULT_MARGIN
    progress: Callable[[dict], None] | None = None
    raise_on_failure: bool = True

    @property
    def band(self):
        """The damping band as (lo, hi, guard), or None."""
        if not self.damping_band_rad_s:
            return None
        lo, hi = (float(b) for b in self.damping_band_rad_s)
        return (lo, hi, bool(self.guard_below_band))


def structured_h2hinf_multi(gplants: Sequence[GeneralizedPlant], structure,
                            options: MultiStructuredOptions | None = None,
                            **overrides) -> MultiStructuredResult:
    """One structured decentralized H-infinity controller for several plants.

    Parameters
    ----------
    gplants : sequence of GeneralizedPlant
        Scenario plants with the same partition and channels (the first is the start
        scenario, usually the base point).
    structure : FixedStructure or LocalStructure or sequence of LocalStructure
        As for
        :func:`~pssynth.synthesis.algorithms.algorithm4_5_structured.structured_h2hinf`.
    options : MultiStructuredOptions, optional
        Target, degree of stability, damping region, penalty, budget, start; see
        :class:`MultiStructuredOptions`.
    **overrides
        Any field of :class:`MultiStructuredOptions` by name.

    Returns
    -------
    MultiStructuredResult
        ``certificate.certified`` only if every scenario's closed loop is certified and
        the damping region (if asked) holds at every scenario.

    Notes
    -----
    Phases: the start (:func:`_multi_start`), every scenario stabilised, the P-K
    alternation on the worst case, the SQP on the epigraph form and the penalised
    descent (:func:`_multi_refine`), the certificate per scenario (:func:`_multi_result`).
    """
    t0 = time.perf_counter()
    o = with_overrides(MultiStructuredOptions, options, overrides,
                       "structured_h2hinf_multi")
    if not gplants:
        raise SynthesisInputError("gplants: expected at least one scenario plant",
                                  field="gplants", expected=">= 1", got=0)
    if o.zeta_min is not None and not (0.0 <= float(o.zeta_min) < 1.0):
        raise SynthesisInputError(f"zeta_min: expected a damping ratio in [0, 1), got "
                                  f"{o.zeta_min!r}", field="zeta_min", expected="[0, 1)",
                                  got=o.zeta_min)
    structure = _validate(gplants[0], structure)
    _check_scenarios(gplants, structure)
    h2c, hic = _channels(gplants[0].nw, int(o.n_w0), None, None)
    gains = _Gains(structure)
    probs = [_Problem(augment_with_structure(g, structure), gains, h2c, hic,
                      float(o.alpha)) for g in gplants]
    settings = {"n_scenarios": len(gplants), "n_w0": int(o.n_w0), "gamma": o.gamma,
                "alpha": o.alpha, "zeta_min": o.zeta_min,
                "damping_band_rad_s": list(o.band[:2]) if o.band else None,
                "guard_below_band": bool(o.guard_below_band),
                "penalty": o.penalty, "refine_iter": o.refine_iter,
                "structure": structure.describe()}
    run = _Run(structure=structure, settings=settings, log=[], timings={}, t_start=t0,
               notes=[], margin=o.margin)
    theta = _multi_start(gplants, structure, probs, o, run)
    theta, stab, route, stop = _multi_refine(probs, theta, o, run)
    return _multi_result(probs, theta, stab, route, stop, o, run)


def _check_scenarios(gplants, structure) -> None:
    """Every scenario has the first one's stations (inputs, measurements) and channels;
    state counts may differ."""
    io0 = tuple((m, p) for _, m, p in gplants[0].partition)
    for s, g in enumerate(gplants):
        io = tuple((m, p) for _, m, p in g.partition)
        if io != io0 or g.nw != gplants[0].nw or g.nz != gplants[0].nz:
            raise SynthesisInputError(
                f"gplants[{s}]: expected the stations' (inputs, measurements) {io0} and "
                f"the channels (nw {gplants[0].nw}, nz {gplants[0].nz}) of the first "
                f"scenario, got {io}, nw {g.nw}, nz {g.nz} (state counts may differ)",
                field=f"gplants[{s}]", expected=io0, got=io)
        _validate(g, structure)


def _multi_start(gplants, structure, probs, o: MultiStructuredOptions, run: _Run):
    """The start: the given K~, else the single-model design on the first scenario,
    else K~ = 0."""
    gains, notes = probs[0].gains, run.notes
    if o.start_gain is not None:
        K0 = np.asarray(o.start_gain, float)
        notes.append("note: start from the given K~")
        return probs[0].feasible_theta(K0[gains.rows, gains.cols])
    r0 = structured_h2hinf(gplants[0], structure, n_w0=o.n_w0, alpha=o.alpha,
                           refine_iter=o.refine_iter, raise_on_failure=False)
    if r0.variables.get("K_tilde") is not None:
        theta = probs[0].feasible_theta(
            np.asarray(r0.variables["K_tilde"])[gains.rows, gains.cols])
        notes.append(f"note: start from the single-model design on scenario 0 "
                     f"({r0.route}, ||T|| = {r0.hinf_norm})")
    else:
        theta = probs[0].feasible_theta(gains.start())
        notes.append("note: single-model start failed; start from K~ = 0")
    run.log.append({"phase": "start (scenario 0)", "route": r0.route,
                    "hinf_norm": r0.hinf_norm, "time_s": time.perf_counter() - run.t_start})
    return theta


def _multi_refine(probs, theta, o: MultiStructuredOptions, run: _Run):
    """Stabilise every scenario, then the P-K alternation on the worst case, then the
    nonsmooth step on the true worst case: into the damping region first (max-min
    damping), the SQP on the epigraph form with exact gradients, and a descent on the
    penalised worst case. Returns (theta, stabilised, route, stop)."""
    kw = dict(log=run.log, progress=o.progress, t0=run.t_start)
    band, zeta_min, it = o.band, o.zeta_min, o.refine_iter
    theta, stab = _stabilise_all(probs, theta, max_iter=it, band=band, **kw)
    if not stab:
        run.notes.append("note: not every scenario could be stabilised")
        return theta, False, "multi-model refinement", ""
    theta, gwc, stop = _descend_gamma_all(probs, theta, max_iter=it, **kw)
    if zeta_min is not None and worst_damping_of(probs, theta, band) < zeta_min:
        theta = _max_min_damping(probs, theta, band=band, max_iter=4 * it, **kw)
    theta, stop_q = _sqp_worst_case(probs, theta, zeta_min=zeta_min, band=band,
                                    max_iter=4 * it, **kw)
    inside = zeta_min is None or worst_damping_of(probs, theta, band) >= zeta_min
    worst = _Worst(probs, zeta_min, band, float(o.penalty), max(gwc, 1e-9), hard=inside)
    theta, _, stop_n = _descend_norm_gradient(worst, theta, 0.0, max_iter=it, **kw)
    return theta, True, "multi-model refinement + SQP", f"{stop}; {stop_q}; {stop_n}"


def _multi_result(probs, theta, stab, route, stop, o: MultiStructuredOptions,
                  run: _Run) -> MultiStructuredResult:
    """Every scenario's independent certificate, the damping region checked by
    eigenvalues, and the result (binding scenario: the largest norm)."""
    t0, zeta_min = run.t_start, o.zeta_min
    gwc = max(p.hinf(theta) for p in probs)
    target = o.gamma if o.gamma is not None else (1.05 * gwc if np.isfinite(gwc) else None)
    per, results = [], []
    for p in probs:
        r = _result(p, replace(run, notes=[]), theta, target, route, stop,
                    success=bool(stab))
        zeta = least_band_damping(p.closed(theta, p.hi)[0], o.band)
        per.append({"hinf_norm": r.hinf_norm, "h2_norm": r.h2_norm, "least_damping": zeta,
                    "spectral_abscissa": r.certificate.spectral_abscissa,
                    "certified": r.certified,
                    "reasons": list(r.certificate.reasons)})
        results.append(r)
    hn = [x["hinf_norm"] if x["hinf_norm"] is not None else np.inf for x in per]
    bind = int(np.argmax(hn))
    wz = min(x["least_damping"] for x in per)
    reasons = [f"scenario {i}: {'; '.join(x['reasons'])}" for i, x in enumerate(per)
               if not x["certified"]]
    if zeta_min is not None and not wz >= zeta_min:
        reasons.append(f"damping region: worst-case least damping {wz:.4f} < zeta_min "
                       f"{zeta_min:.4f}")
    ok = not reasons
    rb = results[bind]
    cert = Certificate(certified=ok, reasons=tuple(run.notes + reasons),
                       spectral_abscissa=max(x["spectral_abscissa"] for x in per),
                       min_damping=wz, hinf_norm=max(hn), h2_norm=rb.h2_norm,
                       lmi_min_eigs=dict(rb.certificate.lmi_min_eigs), margin=o.margin,
                       details={"gamma": target, "route": route, "per_scenario": per,
                                "binding_scenario": bind})
    timings = {"compile_s": 0.0, "solve_s": time.perf_counter() - t0,
               "total_s": time.perf_counter() - t0}
    msg = (f"{route}: worst-case ||T_zw1||_inf = {max(hn):.4g} < gamma = {target:.4g} over "
           f"{len(probs)} scenarios (binding {bind}); least damping {wz:.4f}"
           if ok else "failed: " + "; ".join(reasons)[:400])
    res = MultiStructuredResult(
        algorithm="structured H2/Hinf, multi-model (Algorithms IV+V over scenarios)",
        controller=rb.controller, gamma=target, bounds={"h2_bound": rb.h2_bound},
        solver=rb.solver, iterations=tuple(run.log), timings=timings, certificate=cert,
        settings=run.settings, versions=rb.versions, variables=rb.variables, success=ok,
        message=msg, route=route if ok else "none", gains=rb.gains,
        parameters=rb.parameters, hinf_norm=max(hn), h2_norm=rb.h2_norm,
        h2_bound=rb.h2_bound, closed_loop_eigs=rb.closed_loop_eigs, stop_reason=stop,
        per_scenario=tuple(per), binding_scenario=bind, worst_damping=wz)
    if not ok and o.raise_on_failure:
        raise InfeasibleError(f"structured_h2hinf_multi: {msg}", status="certificate",
                              binding="gamma" if not zeta_min else "gamma / damping region",
                              partial=res)
    return res
