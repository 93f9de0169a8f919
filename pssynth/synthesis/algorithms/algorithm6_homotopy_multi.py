"""Algorithm VI over several operating points: one reduced-order decentralized H∞
controller whose norm is the worst case over the scenario plants.

Stages (each logged, ``progress`` called per stage):

1. The homotopy of Section 5.5
   (:func:`pssynth.synthesis.algorithms.algorithm6_homotopy.homotopy_hinf`) on the nominal
   plant (the first scenario): from the centralized K_F to the decentralized K_D of the
   requested orders, every step certified by the bounded real lemma.
2. The scenario continuation: the free entries of K_D (all of A_ci, B_ci, C_ci, D_ci
   in the decentralized pattern of eq. 5.90) descend the worst-case norm
   ``max_s ||T_zw^s(K_D)||_inf`` — the same BFGS and nonsmooth (active-peak) steps as
   the homotopy's own corrector, the peaks now those of every scenario within 5 % of
   the worst (the steepest-descent direction of the max function is the least-norm
   element of the convex hull of their gradients).
3. The damping region over every scenario: the exact penalty of
   :func:`pssynth.synthesis.algorithms.algorithm6_homotopy._damping_polish` summed over the
   scenario loops (least damping ratio ``zeta_min`` measured from ``-zeta_shift``).

The certificate is per scenario: the closed loop formed independently, stable, its norm
below the certified level γ (1 % above the worst norm reached), and a bounded-real
certificate P~_s > 0 with the required margin (eq. 5.84) for each scenario on its own.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from pssynth.errors import InfeasibleError
from pssynth.synthesis.algorithms._descent import bfgs_best, last_point_cache
from pssynth.synthesis.algorithms.algorithm6_homotopy import (
    HomotopyOptions, HomotopyResult, _active_peaks, _augmented, _Log, _bfgs_corrector,
    _brl_cert, _damping_penalty, _damping_polish, _decentralized_pattern, _extract, _at,
    _nonsmooth_corrector, _norm_grad, _peak, _sector_damping, _sector_modes, homotopy_hinf,
    homotopy_options)
from pssynth.synthesis.certify import closed_loop
from pssynth.synthesis.norms import hinf_norm_verified
from pssynth.synthesis.plant import GeneralizedPlant, check_scenario_set, scenario_labels
from pssynth.synthesis.results import Certificate

__all__ = ["MultiHomotopyResult", "homotopy_hinf_multi"]

ALGORITHM = ("homotopy Hinf over scenarios (Algorithm VI, Sec. 5.5, on the nominal plant; "
             "then the worst-case norm and damping region over every scenario)")


@dataclass(frozen=True, eq=False)
class MultiHomotopyResult(HomotopyResult):
    """Result of :func:`homotopy_hinf_multi`: the fields of :class:`HomotopyResult` for
    the worst scenario, and ``per_scenario`` (label, hinf_norm, least damping from the
    shift, spectral abscissa, certified, reasons), ``binding_scenario`` (index of the
    worst norm), ``worst_damping``, ``nominal`` (the stage-1 result)."""

    per_scenario: tuple = ()
    binding_scenario: int = -1
    worst_damping: float = float("nan")
    nominal: HomotopyResult | None = None


# ----------------------------------------------------------------------------- max over loops

def _norm_grad_max(loops, K, entries):
    """max_s ||T^s||_inf and the gradient of the worst scenario's peak."""
    best = (-np.inf, None)
    for lp in loops:
        h, g = _norm_grad(lp, K, entries)
        if not np.isfinite(h):
            return float("inf"), None
        if h > best[0]:
            best = (h, g)
    return best


def _peaks_max(loops, K, entries, rel=0.05):
    """The near-active peaks of every scenario within ``rel`` of the worst norm."""
    # the norms first (AB13DD, cheap); the peak search only where a scenario is near
    # the worst one (usually one or two of them)
    hs = [_peak(*lp.closed(K))[0] for lp in loops]
    if not all(np.isfinite(hs)):
        return float("inf"), None, None
    top = max(hs)
    per = []
    for lp, hs_ in zip(loops, hs):
        if hs_ < (1 - 2 * rel) * top:
            continue
        h_, v, G = _active_peaks(lp, K, entries, rel)
        if not np.isfinite(h_):
            return float("inf"), None, None
        per.append((h_, v, G))
    h = max(x[0] for x in per)
    vals, grads = [], []
    for hs, v, G in per:
        if hs < (1 - rel) * h or G is None or not len(G):
            continue
        keep = v >= (1 - rel) * h
        vals.append(v[keep])
        grads.append(G[keep])
    if not vals:
        return h, None, None
    return h, np.concatenate(vals), np.vstack(grads)


def _penalty_sum(loops, K, entries, zeta_min, shift, band=None):
    """The damping penalty (and gradient) summed over the scenario loops (oscillatory
    eigenvalues within ``band``, rad/s, if given)."""
    p, g = 0.0, np.zeros(len(entries))
    for lp in loops:
        ps, gs = _damping_penalty(lp, K, entries, zeta_min, shift, band)
        p += ps
        g = g + gs
    return p, g


def _abscissa_grad(loops, K, entries):
    """The largest real part over every scenario loop and its gradient in the free
    entries (first-order eigenvalue sensitivity, :meth:`StaticLoop.eig_sensitivities`)."""
    rows = [r for r, _ in entries]
    cols = [c for _, c in entries]
    best = (-np.inf, None)
    for lp in loops:
        lam, a, b = lp.eig_sensitivities(K)
        k = int(np.argmax(lam.real))
        if lam[k].real <= best[0]:
            continue
        best = (float(lam[k].real), np.real(a[k, rows] * b[cols, k]))
    return best


def _stabilise(loops, Kof, th, entries, iters, target=-1e-2):
    """Move every scenario's spectral abscissa below ``target`` (BFGS on the largest
    real part over the scenarios, the best point kept). Returns (theta, evaluations)."""
    x, _, n = bfgs_best(lambda x: _abscissa_grad(loops, Kof(1.0, x), entries), th,
                        max(iters, 100), stop_below=target)
    return x, n


def _theta_of(ctrl, g: GeneralizedPlant, orders, n: int, entries) -> np.ndarray:
    """The free entries of K_D (eq. 5.90) holding a decentralized controller."""
    KD = np.zeros((n + g.nu, n + g.ny))
    off = urow = ycol = 0
    for (_, m_i, p_i), nci, k in zip(g.partition, orders, ctrl.local):
        xs = slice(off, off + nci)
        ys = slice(n + ycol, n + ycol + p_i)
        us = slice(n + urow, n + urow + m_i)
        if nci:
            KD[xs, xs], KD[xs, ys], KD[us, xs] = k.A, k.B, k.C
        KD[us, ys] = k.D
        off += nci
        urow += m_i
        ycol += p_i
    return np.array([KD[r, c] for (r, c) in entries])


def _check(gplants, labels):
    gplants = check_scenario_set(
        gplants, GeneralizedPlant, name="gplants", what="partition and channels",
        signature=lambda g: (tuple(g.partition or ()), g.nu, g.ny, g.nw, g.nz))
    return scenario_labels(labels, len(gplants))


def homotopy_hinf_multi(gplants: Sequence[GeneralizedPlant], orders,
                        options: HomotopyOptions | None = None, *, iters: int = 60,
                        rounds: int = 3, labels: Sequence[str] | None = None,
                        **overrides) -> MultiHomotopyResult:
    """Reduced-order decentralized H∞ controller for several scenario plants.

    Parameters
    ----------
    gplants : sequence of GeneralizedPlant
        Scenario plants with the same partition and channels; gplants[0] is the nominal
        one (the homotopy path runs on it).
    orders : int or sequence of int
        Local controller orders n_ci.
    options : HomotopyOptions, optional
        The options of stage 1
        (:func:`~pssynth.synthesis.algorithms.algorithm6_homotopy.homotopy_hinf`). Of them,
        stage 2 also uses ``zeta_min``/``zeta_shift`` (the damping region over every
        scenario: oscillatory closed-loop eigenvalues with damping ratio >= ``zeta_min``
        measured from ``-zeta_shift``; 0 turns it off), ``brl_margin`` (every scenario's
        bounded-real certificate), ``progress`` (each stage's log entry) and
        ``raise_on_failure`` (raise :class:`~pssynth.errors.InfeasibleError` when a
        scenario's certificate fails; stage 1 always raises its own errors).
    iters, rounds : int
        Iterations per descent and rounds of (BFGS, nonsmooth, BFGS) in stage 2; a round
        that gains less than 0.1 % ends it.
    labels : sequence of str, optional
        Scenario names for the certificate.
    **overrides
        Any field of
        :class:`~pssynth.synthesis.algorithms.algorithm6_homotopy.HomotopyOptions` by name.

    Returns
    -------
    MultiHomotopyResult
        ``controller`` (one DecentralizedController for every scenario), ``hinf_norm``
        (worst case), ``gamma`` (the certified worst-case level), ``per_scenario``,
        ``nominal`` (stage 1).

    Notes
    -----
    With one plant this is stage 1 with the damping region (as ``homotopy_hinf``).
    The worst-case norm over scenarios is the H∞ norm of the block-diagonal system of
    the scenario loops, so stage 2 is the descent of one norm whose controller is
    repeated in every block.
    """
    t0 = time.perf_counter()
    opts = homotopy_options(options, **overrides)
    gplants = list(gplants)
    labels = _check(gplants, labels)
    opts.check()
    log = _Log(t0, (lambda e: opts.progress(dict(e))) if opts.progress else None)
    nominal = homotopy_hinf(gplants[0], orders, replace(opts, raise_on_failure=True))
    orders = tuple(nominal.orders)
    g0 = gplants[0]
    n = sum(orders)
    entries, K_fix = _decentralized_pattern(g0, orders, n, 1.0)
    loops = [_augmented(g, n) for g in gplants]

    def Kof(lam, th):
        K = K_fix.copy()
        for j, (r, c) in enumerate(entries):
            K[r, c] += th[j]
        return K

    th = _theta_of(nominal.controller, g0, orders, n, entries)
    h_start = _norm_grad_max(loops, Kof(1.0, th), entries)[0]
    z_start = _least_sector(loops, Kof(1.0, th), opts.zeta_shift, opts.damping_band_rad_s)
    log({"stage": "nominal homotopy", "lambda": nominal.lambda_reached,
         "hinf_nominal": nominal.hinf_norm, "hinf_worst": float(h_start),
         "least_zeta_worst": float(z_start)})
    th, h, evals = _worst_case_descent(loops, Kof, th, entries, h_start, iters, rounds,
                                       log)
    if opts.zeta_min > 0.0 and np.isfinite(h):
        gamma_max = max(float(nominal.settings.get("gamma_max") or 0.0), 2.0 * float(h))
        th, h, ev = _damping_over_scenarios(loops, Kof, th, entries, iters, opts,
                                            gamma_max, log)
        evals += ev
    ctrl = _extract(g0, orders, n, Kof(1.0, th))
    return _certify_all(gplants, labels, ctrl, nominal, opts, log.entries, t0, evals)


def _least_sector(loops, K, shift: float, band=None) -> float:
    """The least sector damping (from ``-shift``; eigenvalues within ``band``, rad/s, if
    given) over the scenario loops closed by K."""
    return min(_sector_damping(lp.closed(K)[0], shift, band) for lp in loops)


def _worst_case_descent(loops, Kof, th, entries, h, iters, rounds, log):
    """Stage 2: stabilise every scenario if the nominal design does not, then rounds of
    (BFGS, nonsmooth) descent of the worst-case norm. Returns (theta, norm, evaluations)."""
    evals = 0
    if not np.isfinite(h):
        # a scenario the nominal design does not stabilise: descend the worst spectral
        # abscissa over the scenarios until every loop is stable
        th, ev = _stabilise(loops, Kof, th, entries, iters)
        evals += ev
        h = _norm_grad_max(loops, Kof(1.0, th), entries)[0]
        log({"stage": "stabilise the scenarios", "hinf_worst": float(h)})
    for rnd in range(1, max(1, int(rounds)) + 1):
        if not np.isfinite(h):
            break
        h_round = h
        th, h, ev = _bfgs_corrector(loops, Kof, 1.0, th, entries, iters,
                                    norm_grad=_norm_grad_max)
        evals += ev
        th, h, ev = _nonsmooth_corrector(loops, Kof, 1.0, th, entries, iters,
                                         peaks=_peaks_max)
        evals += ev
        log({"stage": f"worst-case norm, round {rnd}", "hinf_worst": float(h),
             "evaluations": evals})
        if not h < h_round * (1 - 1e-3):
            break
    return th, h, evals


def _damping_over_scenarios(loops, Kof, th, entries, iters, opts, gamma_max, log):
    """The damping region at every scenario (the damping polish on the summed
    penalties, the worst-case norm kept below ``gamma_max``)."""
    band = opts.damping_band_rad_s
    pen = functools.partial(_penalty_sum, band=band)
    z0 = _least_sector(loops, Kof(1.0, th), opts.zeta_shift, band)
    # aimed 2 % above zeta_min: the polish stops at the penalty's tolerance, just below
    # the aim
    th, h, ev, rho = _damping_polish(loops, Kof, th, entries, max(iters, 100),
                                     min(1.02 * opts.zeta_min, 0.99), opts.zeta_shift,
                                     gamma_max, norm_grad=_norm_grad_max,
                                     penalty=pen)
    z1 = _least_sector(loops, Kof(1.0, th), opts.zeta_shift, band)
    log({"stage": "damping region over the scenarios", "hinf_worst": float(h),
         "least_zeta_before": float(z0), "least_zeta": float(z1), "rho": float(rho)})
    aim = min(1.02 * opts.zeta_min, 0.99)
    if z1 < opts.zeta_min:
        # the polish stopped short of the region: max-min damping on the
        # epigraph form with every scenario's norm below gamma_max
        th, h, ev2 = _damping_epigraph(loops, Kof, th, entries, aim, opts.zeta_shift,
                                       gamma_max, max(iters, 100), band=band)
        ev += ev2
        z2 = _least_sector(loops, Kof(1.0, th), opts.zeta_shift, band)
        log({"stage": "damping region, epigraph SQP", "hinf_worst": float(h),
             "least_zeta_before": float(z1), "least_zeta": float(z2)})
        if z2 >= opts.zeta_min and h < gamma_max:
            # back inside the region: lower the norm again, keeping the region
            th3, h3, ev3, _ = _damping_polish(loops, Kof, th, entries, max(iters, 100),
                                              aim, opts.zeta_shift, gamma_max,
                                              norm_grad=_norm_grad_max,
                                              penalty=pen)
            ev += ev3
            if _least_sector(loops, Kof(1.0, th3), opts.zeta_shift, band) >= opts.zeta_min:
                th, h = th3, h3
    return th, h, ev


def _scenario_certificate(x: dict, closed, gamma: float, opts) -> None:
    """One scenario's certificate, in place: a bounded-real P at ``gamma`` with the
    margin, and the damping region checked by eigenvalues."""
    A, B, C, D = closed
    reasons = []
    if not x["spectral_abscissa"] < 0:
        reasons.append(f"closed loop unstable (spectral abscissa "
                       f"{x['spectral_abscissa']:.4g})")
    else:
        P, e = _brl_cert(A, B, C, D, gamma, x["hinf_norm"], need=opts.brl_margin)
        if P is None or -e < opts.brl_margin:
            reasons.append("no bounded-real certificate with the required margin")
        else:
            x["brl_margin"] = float(-e)
    zm = opts.zeta_min
    if zm > 0 and not (x["least_damping_from_shift"] >= zm * (1 - 1e-3)):
        reasons.append(f"damping region: least damping {x['least_damping_from_shift']:.4f}"
                       f" < zeta_min {zm:.4f}")
    x["certified"] = not reasons
    x["reasons"] = reasons


def _certify_all(gplants, labels, ctrl, nominal, opts, log, t0,
                 evals) -> MultiHomotopyResult:
    """Per-scenario certificate, computed from the controller alone."""
    full = ctrl.to_full()
    zeta_min, zeta_shift, margin = opts.zeta_min, opts.zeta_shift, opts.brl_margin
    orders = nominal.orders
    per, norms, closed = [], [], []
    for lab, g in zip(labels, gplants):
        A, B, C, D = closed_loop(g, full)
        sa = float(np.max(np.linalg.eigvals(A).real))
        hn = hinf_norm_verified((A, B, C, D)) if sa < 0 else float("inf")
        norms.append(hn)
        closed.append((A, B, C, D))
        per.append({"label": lab, "spectral_abscissa": sa, "hinf_norm": float(hn),
                    "least_damping_from_shift": _sector_damping(
                        A, zeta_shift, opts.damping_band_rad_s)
                    if sa < 0 else float("nan")})
    worst = float(max(norms))
    finite = [v for v in norms if np.isfinite(v)]
    # the certified level: 1 % above the worst norm (of the stable scenarios, the
    # others fail anyway)
    gamma = 1.01 * max(finite) if finite else float("inf")
    for x, cl in zip(per, closed):
        _scenario_certificate(x, cl, gamma, opts)
    bind = int(np.argmax(norms))
    wz = float(np.nanmin([x["least_damping_from_shift"] for x in per])) if any(
        np.isfinite(x["least_damping_from_shift"]) for x in per) else float("nan")
    fails = [f"{x['label']}: {'; '.join(x['reasons'])}" for x in per if not x["certified"]]
    ok = not fails
    A, B, C, D = closed_loop(gplants[bind], full)
    eigs = np.linalg.eigvals(A)
    cert = Certificate(certified=ok, reasons=tuple(fails),
                       spectral_abscissa=max(x["spectral_abscissa"] for x in per),
                       min_damping=wz, hinf_norm=worst,
                       lmi_min_eigs={f"{x['label']}: brl (5.84)": x.get("brl_margin", -1.0)
                                     for x in per}, margin=margin,
                       details={"gamma": gamma, "gamma_star_nominal": nominal.gamma_star,
                                "per_scenario": per, "binding_scenario": per[bind]["label"],
                                "orders": list(orders)})
    timings = {**{k: v for k, v in nominal.timings.items()},
               "total_s": time.perf_counter() - t0, "scenario_evaluations": evals}
    msg = (f"worst-case ||T_zw||_inf = {worst:.4g} < gamma = {gamma:.4g} over "
           f"{len(gplants)} scenarios (binding {per[bind]['label']}; nominal path "
           f"{nominal.hinf_norm:.4g}, gamma* {nominal.gamma_star:.4g})" if ok else
           "failed: " + "; ".join(fails)[:400])
    res = MultiHomotopyResult(
        algorithm=ALGORITHM, controller=ctrl, gamma=gamma,
        bounds={"gamma_star_nominal": nominal.gamma_star}, solver=nominal.solver,
        iterations=tuple(nominal.iterations) + tuple(log), timings=timings,
        certificate=cert, settings={**nominal.settings, "scenarios": list(labels),
                                    "zeta_min": zeta_min, "zeta_shift": zeta_shift,
                                    "damping_band_rad_s": opts.damping_band_rad_s},
        versions=nominal.versions, success=ok, message=msg,
        lambda_reached=nominal.lambda_reached, gamma_star=nominal.gamma_star,
        gamma_central=nominal.gamma_central, hinf_norm=worst,
        ratio=worst / nominal.gamma_star, orders=tuple(orders), closed_loop_eigs=eigs,
        stop_reason=nominal.stop_reason, gamma_path=nominal.gamma_path,
        per_scenario=tuple(per), binding_scenario=bind, worst_damping=wz, nominal=nominal)
    if not ok and opts.raise_on_failure:
        raise InfeasibleError(f"homotopy_hinf_multi: {msg}", status="certificate",
                              binding="scenarios", partial=res)
    return res


def _sector_values(loops, K, entries, shift: float, n_low: int, band=None):
    """The ``n_low`` least sector dampings (from ``shift``) of every scenario loop's
    oscillatory eigenvalues and their gradients in the free entries
    (:func:`pssynth.synthesis.algorithms.algorithm6_homotopy._sector_modes`)."""
    vals, grads = [], []
    for lp in loops:
        modes = _sector_modes(lp, K, entries, shift, band)
        for z, dz in sorted(modes, key=lambda t: t[0])[:n_low]:
            vals.append(float(z))
            grads.append(dz)
    return np.array(vals), np.array(grads).reshape(len(vals), len(entries))


def _damping_epigraph(loops, Kof, th, entries, aim: float, shift: float,
                      gamma_max: float, iters: int, n_low: int = 4, band=None):
    """Max-min sector damping over the scenarios with every scenario's norm kept below
    ``gamma_max``: SLSQP on the epigraph form (max t s.t. zeta_k^s(theta) >= t for the
    ``n_low`` least-damped modes of every scenario, ||T^s||_inf <= gamma_max, t <= aim),
    with the exact gradients of eigenvalue sensitivities and of the peak singular
    values (:meth:`StaticLoop.hinf_grad`). Used where the exact penalty of
    :func:`_damping_polish` stops short of the region (measured on the two-area-weak
    sweep: 7.6 % for an aim of 8 %, while free order-2 local controllers of the same
    structure reach 12 %). Returns ``(theta, worst norm, evaluations)``; the start when
    no better point is found."""
    import warnings

    import scipy.optimize as so
    m = len(entries)
    n_eval = [0]

    def values(x):
        n_eval[0] += 1
        K = Kof(1.0, x[:m])
        z, dz = _sector_values(loops, K, entries, shift, n_low, band)
        hs, dh = [], []
        for lp in loops:
            h, _, G = lp.hinf_grad(K)
            if G is None:            # unstable: an infeasible point, pushed back
                hs.append(1e3 * gamma_max)
                dh.append(np.zeros(m))
            else:
                hs.append(h)
                dh.append(_at(G, entries))
        return z, dz, np.array(hs), np.array(dh)

    ev = last_point_cache(values)

    z0, _, h0, _ = ev(np.r_[th, 0.0])
    if not z0.size or np.max(h0) > gamma_max:
        return th, float(np.max(h0)), n_eval[0]
    cons = [{"type": "ineq", "fun": lambda x: ev(x)[0] - x[m],
             "jac": lambda x: np.hstack([ev(x)[1], -np.ones((len(ev(x)[0]), 1))])},
            {"type": "ineq", "fun": lambda x: gamma_max - ev(x)[2],
             "jac": lambda x: np.hstack([-ev(x)[3], np.zeros((len(loops), 1))])}]
    x0 = np.r_[th, float(np.min(z0))]
    bounds = [(None, None)] * m + [(None, aim)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            res = so.minimize(lambda x: -x[m], x0, jac=lambda x: np.r_[np.zeros(m), -1.0],
                              method="SLSQP", constraints=cons, bounds=bounds,
                              options={"maxiter": int(iters), "ftol": 1e-9})
            x1 = res.x
        except (ValueError, np.linalg.LinAlgError, FloatingPointError):
            x1 = x0
    z1, _, h1, _ = values(np.r_[x1[:m], 0.0])
    if z1.size and np.max(h1) <= gamma_max and np.min(z1) > np.min(z0):
        return x1[:m], float(np.max(h1)), n_eval[0]
    return th, float(np.max(h0)), n_eval[0]
