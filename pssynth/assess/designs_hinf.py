"""H2/H∞ PSS designs on a case: Algorithms IV–V (Sec. 5.4) and VI (Sec. 5.5).

Both use the generalized PSS plant of :func:`pssynth.powersys.design_plants.
pss_generalized_plant` (y_i the washout output, u_i the PSS output VS_i).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from pssynth.assess.design_scenarios import DesignScenarios
from pssynth.assess.designs import DAMPING_BAND_RAD_S, to_plain
from pssynth.powersys.case import Case
from pssynth.powersys.design_plants import PssWeights, pss_generalized_plant
from pssynth.powersys.models.pss import PssController


def design_h2hinf(case: Case, *, t2_s: float = 0.29, tw_s: float = 1.4,
                  gamma: float | None = None, weights: PssWeights | None = None,
                  alpha: float = 0.0, progress: Callable | None = None,
                  scenarios=None, zeta_min: float | None = None,
                  t4_s: float | None = None, require_certified: bool = True):
    """Structure-constrained H2/H∞ PSS K_i(1 + sT1_i)/(1 + sT2) with T2 fixed (Sec. 5.4).

    With ``t4_s`` the two-stage form K_i(1 + sT1_i)(1 + sT3_i)/((1 + sT2)(1 + sT4)) with
    both lags fixed (:func:`pssynth.synthesis.structure.lead_lag2`: the numerator is
    free, so the zeros may come out complex).

    Regulated outputs: speed, voltage error and the PSS output; H2 channel w0 the
    mechanical torque disturbances, H∞ channel w1 the VS disturbances and measurement
    noises. Returns K_i and T1_i in the Table 5.4 format.

    The weights are the :class:`PssWeights` defaults (no re-weighting was needed): the
    earlier "zero gain is optimal" outcome (gamma 17.18 at K = 0) was a stall of the
    P-K alternation, not an optimum — the true norm falls to 14.2 at K_i = -1 (T1 = T2)
    and to about 6.7 after the norm descent of
    :func:`pssynth.synthesis.algorithms.algorithm4_5_structured.structured_h2hinf`.
    ``alpha`` > 0 demands an alpha-degree of stability (norms of the shifted loop A + alpha
    I, Remark 5.8).

    ``scenarios`` (the ``--scenarios`` text or parsed scenarios): with more than the
    base point, or with ``zeta_min``, the multi-model form
    (:func:`pssynth.synthesis.algorithms.algorithm4_5_structured_multi.structured_h2hinf_multi`):
    one K_i, T1_i for every scenario plant, per-scenario Lyapunov matrices, the worst-case
    norm; ``zeta_min`` adds the damping region (least damping of the 0.05–4 Hz closed-loop
    modes of every scenario, an exact penalty in the nonsmooth step). The design is then
    checked on the full model at every scenario (``certificate["per_scenario"]``).
    """
    from pssynth.synthesis.structure import lead_lag, lead_lag2

    t0 = time.perf_counter()
    sc = DesignScenarios.resolve(case, scenarios, base_alone=zeta_min is not None)
    gs = sc.plants(lambda c, pf: pss_generalized_plant(c, pf, tw_s=tw_s, weights=weights))
    g = gs[0]
    form = lead_lag(t2_s) if t4_s is None else lead_lag2(t2_s, t4_s)
    forms = [form] * len(g.design.generators)
    if not sc.multi:
        from pssynth.synthesis.algorithms.algorithm4_5_structured import structured_h2hinf

        res = structured_h2hinf(g.plant, forms, n_w0=g.n_w0, gamma=gamma, alpha=alpha,
                                progress=progress, raise_on_failure=True)
    else:
        from pssynth.synthesis.algorithms.algorithm4_5_structured_multi import (
            structured_h2hinf_multi)

        res = structured_h2hinf_multi([x.plant for x in gs], forms, n_w0=g.n_w0,
                                      gamma=gamma, alpha=alpha, zeta_min=zeta_min,
                                      damping_band_rad_s=DAMPING_BAND_RAD_S, progress=progress,
                                      raise_on_failure=require_certified)
    params, ctrls = _lead_lag_controllers(g.design.generators, res, tw_s, t2_s, t4_s)
    extra = {"route": res.route, "hinf_norm": res.hinf_norm, "h2_norm": res.h2_norm,
             "h2_bound": res.h2_bound, "gamma": res.gamma, "stop_reason": res.stop_reason}
    settings = {"t2_s": t2_s, "t4_s": t4_s, "tw_s": tw_s, "gamma": gamma, "alpha": alpha,
                "zeta_min": zeta_min, "scenarios": sc.labels,
                "weights": vars(g.weights) if weights is None else vars(weights)}
    return sc.finish("h2hinf", ctrls, res, params, settings, t0, extra, require_certified)


def _lead_lag_controllers(gens, res, tw_s: float, t2_s: float, t4_s: float | None):
    """(parameters, PSS-slot controllers) of a structured H2/H∞ result: K_i, T1_i in the
    Table 5.4 format, or the realization of the two-stage structure."""
    params, ctrls = {}, {}
    for name, p, loc in zip(gens, res.parameters, res.controller.local):
        if t4_s is not None:          # two stages: the realization of the structure
            params[name] = {**to_plain(p), "Tw_s": tw_s}
            ctrls[name] = PssController(tw_s=tw_s, A=loc.A, B=loc.B, C=loc.C, D=loc.D)
            continue
        k, t1 = float(p["K"]), float(p["T1_s"])
        params[name] = {"K": k, "T1_s": t1, "T2_s": t2_s, "Tw_s": tw_s}
        ctrls[name] = PssController.lead_lag(tw_s=tw_s, k=k, t1_s=max(t1, 0.0), t2_s=t2_s) \
            if t1 >= 0 else _leadlag_negative_t1(tw_s, k, t1, t2_s)
    return params, ctrls


def _leadlag_negative_t1(tw_s: float, k: float, t1: float, t2: float) -> PssController:
    # K(1 + sT1)/(1 + sT2) with T1 < 0 (a right-half-plane zero) as a state-space model
    a = 1.0 / t2
    return PssController(tw_s=tw_s, A=[[-a]], B=[[a]], C=[[k * (1 - t1 / t2)]],
                         D=[[k * t1 / t2]])


@dataclass(frozen=True)
class HomotopyDesignOptions:
    """Options of :func:`design_homotopy` (every field also accepted by keyword).

    Attributes
    ----------
    order : int
        Order of every local controller.
    tw_s : float
        Washout time constant (s).
    gamma_factor : float
        The homotopy's level: this multiple of the centralized optimum γ*.
    gamma_max : float, optional
        The level γ may float up to when the path stalls (default 3 γ*).
    step : float
        First step of λ.
    sigma : float
        Damping shift of the plant (1/s), see :func:`design_homotopy`.
    zeta_min : float
        Damping region of the final controller (0: off), see :func:`design_homotopy`.
    weights : PssWeights, optional
        Default ``PssWeights(effort=0.1)``.
    progress : callable, optional
    scenarios : str or sequence of Scenario, optional
        The design scenarios (the ``--scenarios`` text or parsed scenarios).
    require_certified : bool
        Raise when the design is not certified or not useful.
    polish_iters : int
        Iterations per corrector of the polish of the norm at λ = 1 (0 skips it).
    """

    order: int = 2
    tw_s: float = 1.4
    gamma_factor: float = 1.5
    gamma_max: float | None = None
    step: float = 0.1
    sigma: float = 0.2
    zeta_min: float = 0.05
    weights: PssWeights | None = None
    progress: Callable | None = None
    scenarios: Any = None
    require_certified: bool = True
    polish_iters: int = 200


def design_homotopy(case: Case, options: HomotopyDesignOptions | None = None,
                    **overrides):
    """Reduced-order decentralized H∞ PSS by homotopy from the centralized one (Sec. 5.5).

    ``options`` (:class:`HomotopyDesignOptions`, default its defaults) and any of its
    fields by name (``order=2``, ``polish_iters=0``), the keywords replacing the values
    of ``options``.

    Regulated outputs speed and voltage error with a small control-effort weight; the
    H-infinity channel is w1 (per machine the disturbance at the exciter summing junction
    and the measurement noise on the washout output).

    ``sigma`` — damping-shifted plant (an alpha-degree of stability): Algorithm VI runs
    on A + sigma I and every designed A_ci is shifted back by -sigma, so the real closed
    loop is the designed one shifted by -sigma (all eigenvalues left of -sigma when the
    homotopy succeeds) and the norm is that of the loop on Re s = sigma. Why: with the
    unshifted plant the centralized H-infinity controller of two-area-weak (gamma* 3.46)
    leaves the inter-area mode where it was (closed-loop abscissa -0.213 vs -0.229 open
    loop), so even a perfect homotopy could not damp it; on the shifted plant (sigma =
    0.2) the lightly damped inter-area mode is a resonance the norm sees, and the
    centralized loop has abscissa -0.558 and least damping 14 %.

    ``zeta_min`` — damping region of the final controller: every oscillatory eigenvalue
    of the real closed loop (apex of the sector at -sigma in the shifted coordinates)
    with damping ratio >= zeta_min, enforced by the penalty polish of
    :func:`~pssynth.synthesis.algorithms.algorithm6_homotopy.homotopy_hinf`. Why: without it
    the norm-optimal controller of G1 on two-area-weak had its own poles at 2.8 Hz with zeta
    2.5 %, and the closed loop a 2.7 Hz controller mode with zeta 3.2 %, below the open
    loop's 3.3 % (while the inter-area mode went 3.3 % -> 9.5 %). 0 turns the region off.
    The region covers the 0.05-4 Hz eigenvalues (``damping_band_rad_s``), the band every
    full-model damping check of the package uses: the design plant's modes outside it
    are not judged, so the region does not spend the controller on them.

    ``scenarios`` (the ``--scenarios`` text or parsed scenarios): with more than the base
    point, the multi-model form
    (:func:`pssynth.synthesis.algorithms.algorithm6_homotopy_multi.homotopy_hinf_multi`):
    the homotopy on the base point's plant, then the worst-case norm over every scenario
    plant and the damping region at every scenario, one controller for all, certified per
    scenario; the design is then checked on the full model at every scenario.

    ``polish_iters`` — iterations per corrector of the polish of the norm at lambda = 1
    (see :func:`~pssynth.synthesis.algorithms.algorithm6_homotopy.homotopy_hinf`; it lowers
    the norm, the certificate never depends on it); 0 skips it (the damping-region step
    still runs), as the demo's quick run does.
    """
    from pssynth.options import with_overrides

    o = with_overrides(HomotopyDesignOptions, options, overrides, "design_homotopy")
    t0 = time.perf_counter()
    sc = DesignScenarios.resolve(case, o.scenarios, base_alone=False)
    w = o.weights or PssWeights(effort=0.1)
    both = sc.plants(lambda c, pf: _hinf_channel(c, pf, o.tw_s, w, o.sigma))
    g = both[0][0]
    res = _run_homotopy(sc, [b[1] for b in both], len(g.design.generators), o)
    local = [(k.A - float(o.sigma) * np.eye(k.A.shape[0]), k.B, k.C, k.D)
             for k in res.controller.local]
    ctrls = g.design.controllers_from_local(local)
    params = {name: _homotopy_parameters(loc, o.tw_s)
              for name, loc in zip(g.design.generators, local)}
    extra = {"gamma": res.gamma, "gamma_star": res.gamma_star, "hinf_norm": res.hinf_norm,
             "ratio_to_centralized": res.ratio, "lambda_reached": res.lambda_reached,
             "stop_reason": res.stop_reason, "sigma": o.sigma,
             "gamma_over_gamma_star": res.gamma / res.gamma_star,
             "gamma_max": res.settings.get("gamma_max"),
             "damping_region": res.settings.get("damping_region")}
    settings = {"order": o.order, "tw_s": o.tw_s, "gamma_factor": o.gamma_factor,
                "gamma_max": o.gamma_max, "step": o.step,
                "sigma": o.sigma, "zeta_min": o.zeta_min, "weights": vars(w),
                "polish_iters": int(o.polish_iters), "scenarios": sc.labels}
    return sc.finish("homotopy", ctrls, res, params, settings, t0, extra,
                     o.require_certified)


def _hinf_channel(case: Case, pf, tw_s: float, weights: PssWeights, sigma: float):
    """(generalized plant, its H∞ channel shifted by ``sigma``) at one design point."""
    import dataclasses

    g = pss_generalized_plant(case, pf, tw_s=tw_s, weights=weights)
    gens = g.design.generators
    # the H-infinity channel w1 of ``docs/algorithms.md``: the VS disturbances AND
    # the measurement noises. Without the noise D21 = 0 (the washout output has no
    # direct feedthrough from VS), the regular H-infinity problem is singular and
    # SB10AD finds no centralized controller (measured on two-area-weak).
    sub = g.select(w=[f"{x}.w_vs" for x in gens] + [f"{x}.w_noise" for x in gens])
    if sigma:
        sub = dataclasses.replace(sub, A=sub.A + float(sigma) * np.eye(sub.n))
    return g, sub


def _run_homotopy(sc: DesignScenarios, subs, n_gens: int, o: HomotopyDesignOptions):
    """Algorithm VI on the base plant, or its multi-model form over the scenarios."""
    if not sc.multi:
        from pssynth.synthesis.algorithms.algorithm6_homotopy import homotopy_hinf

        # gamma floats from gamma_factor x gamma* up to gamma_max (default 3 gamma*)
        # when the path stalls; the certified level is res.gamma
        return homotopy_hinf(subs[0], [o.order] * n_gens, gamma_factor=o.gamma_factor,
                             gamma_max=o.gamma_max, step=o.step, progress=o.progress,
                             zeta_min=o.zeta_min, zeta_shift=float(o.sigma),
                             damping_band_rad_s=DAMPING_BAND_RAD_S,
                             polish_iters=int(o.polish_iters), raise_on_failure=True)
    from pssynth.synthesis.algorithms.algorithm6_homotopy_multi import homotopy_hinf_multi

    return homotopy_hinf_multi(subs, [o.order] * n_gens, zeta_min=o.zeta_min,
                               zeta_shift=float(o.sigma), labels=sc.labels,
                               damping_band_rad_s=DAMPING_BAND_RAD_S,
                               progress=o.progress,
                               raise_on_failure=o.require_certified,
                               gamma_factor=o.gamma_factor, gamma_max=o.gamma_max,
                               step=o.step, polish_iters=int(o.polish_iters))


def _homotopy_parameters(local, tw_s: float) -> dict:
    """The design-file record of one local controller (A_c, B_c, C_c, D_c)."""
    Ac, Bc, Cc, Dc = local
    eig = np.linalg.eigvals(Ac) if Ac.size else np.array([])
    num, den = _tf(Ac, Bc, Cc, Dc)
    return {"order": int(Ac.shape[0]), "num": to_plain(np.atleast_1d(num)),
            "den": to_plain(np.atleast_1d(den)),
            "poles": [[float(e.real), float(e.imag)] for e in eig],
            "stable": bool(np.all(eig.real < 0)) if eig.size else True,
            "Tw_s": tw_s}


def _tf(A, B, C, D):
    """Numerator and denominator (highest power first) of a SISO state-space model."""
    from scipy.signal import ss2tf

    if np.size(A) == 0:
        return np.atleast_1d(np.asarray(D, dtype=float).ravel()), np.array([1.0])
    num, den = ss2tf(np.atleast_2d(A), np.asarray(B).reshape(-1, 1),
                     np.asarray(C).reshape(1, -1), np.asarray(D).reshape(1, 1))
    return num[0], den


TABLE = {"h2hinf": design_h2hinf, "homotopy": design_homotopy}
