"""The ``tune`` method: one set of PSS1A-form PSSs tuned over an operating envelope.

Per machine the PSS slot holds the washout sTw/(1 + sTw) on the speed deviation, then
K (1 + sT1)/(1 + sT2) (1 + sT3)/(1 + sT4) (the IEEE PSS1A form without its torsional
filter). The parameters of every machine are tuned together to maximise the worst-case
least damping ratio of the 0.05–4 Hz modes (controller modes included) over the design
scenarios, by :func:`pssynth.synthesis.algorithms.tuner.tune_decentralized` on the
scenarios' design plants (inputs VS, outputs the washout outputs). The design is then
checked independently on a fresh linearization of the full model with the PSSs in their
slots, at every scenario.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from pssynth.assess.design import Design, package_versions
from pssynth.assess.design_scenarios import DesignScenarios
from pssynth.assess.designs import closed_loop_check, to_plain
from pssynth.assess.scenarios import Scenario
from pssynth.errors import CertificateError, OptionError
from pssynth.powersys.case import Case
from pssynth.powersys.design_plants import (PssWeights, pss_design_plant,
                                            pss_generalized_plant)
from pssynth.powersys.models.pss import PssController

__all__ = ["TuneDesignOptions", "design_tune", "envelope_check", "envelope_extra",
           "pss_units"]


def pss_units(case: Case) -> list[str]:
    """The units that get a PSS: ``case.study.pss_units`` when the case names them, else
    every in-service unit with an exciter."""
    if case.study.pss_units:
        return list(case.study.pss_units)
    return [g.name for g in case.generators if g.in_service and g.exciter is not None]


def envelope_check(points, controllers) -> dict[str, Any]:
    """Independent check of PSS controllers at every design point (full model).

    Returns
    -------
    dict
        ``scenarios`` {label: closed_loop_check dict}, ``worst_min_damping``,
        ``binding_scenario``, ``all_stable``.
    """
    per = {p.label: closed_loop_check(p.case, controllers, pf=p.pf) for p in points}
    worst_label = min(per, key=lambda k: (per[k]["min_damping"]
                                          if np.isfinite(per[k]["min_damping"]) else -np.inf))
    return {"scenarios": per, "worst_min_damping": float(per[worst_label]["min_damping"]),
            "binding_scenario": worst_label,
            "all_stable": bool(all(c["stable"] for c in per.values()))}


def envelope_extra(points, skipped, ctrls, res=None) -> dict:
    """Certificate entries of a multi-scenario design: the full-model check at every
    design point, the open loop's, and the synthesis' own per-scenario figures
    (``res.per_scenario`` where the result has them)."""
    env = envelope_check(points, ctrls)
    open_env = envelope_check(points, None)
    out = {"scenarios": [p.label for p in points],
           "skipped_scenarios": [list(s) for s in skipped],
           "worst_min_damping": env["worst_min_damping"],
           "binding_scenario": env["binding_scenario"],
           "open_loop_worst_min_damping": open_env["worst_min_damping"],
           "open_loop_binding_scenario": open_env["binding_scenario"],
           "per_scenario": {k: dict(c) for k, c in env["scenarios"].items()},
           "envelope_unstable": [k for k, c in env["scenarios"].items() if not c["stable"]]}
    base = env["scenarios"].get("base")
    if base is not None:
        out["full_model_check"] = base
        out["open_loop_check"] = open_env["scenarios"]["base"]
    per = getattr(res, "per_scenario", None)
    if per:
        out["synthesis_per_scenario"] = {p.label: dict(x) for p, x in zip(points, per)}
    return out


@dataclass(frozen=True)
class TuneDesignOptions:
    """Options of :func:`design_tune` (every field also accepted by keyword).

    Attributes
    ----------
    scenarios : str or sequence of Scenario, optional
        The design scenarios: the ``--scenarios`` text (``"sweep"``,
        ``"base,share=0.25/tie-out"``, ...) or parsed scenarios; default the base point.
        Infeasible points are skipped and listed in the certificate.
    tw_s : float
        Washout time constant (s); 10 s, a usual value for PSSs meant to damp inter-area
        modes (a short washout takes phase lead away at their low frequencies).
    gain_bounds, lag_bounds_s, ratio_bounds : (float, float)
        Box bounds of K (pu VS per pu speed), of the lag time constants (s) and of each
        stage's lead/lag ratio (20: at most 65 degrees of lead per stage, a
        high-frequency gain of at most 400 K; measured on two-area-weak, a ratio of 10
        cost 2 points of worst-case damping).
    fixed_lags_s : (T2, T4), optional
        Fix the lag time constants and tune K, T1, T3 only.
    structure : {"pss1a", "lead-lag", "gain"}
        The local structure: the PSS1A form (default); one lead-lag stage with the lag
        ``t2_s`` fixed (default 0.29 s: the structure of the h2hinf method), K and T1
        tuned; or a gain in front of the fixed lead-lag (1 + s t1_s)/(1 + s t2_s)
        (defaults 0.154 s, 0.033 s: the structure of the static method). With the
        other methods' structures (and their washout, ``tw_s=1.4``) the tuning measures
        what that structure can reach at best over the scenarios.
    t1_s, t2_s : float
        The fixed lead and lag of the ``gain`` structure, the lag of ``lead-lag``.
    lag_seed_s : float or None
        PSS1A only: first tune with both lags fixed at this value (one start), then use
        the result as the first of the ``starts`` of the free-lag tuning; None skips it.
    sigma : float
        Decay shift (1/s): every closed-loop eigenvalue left of -sigma at every scenario
        (checked on the full model too).
    starts, seed : int
        Seeded starts (reproducible); the best is kept, the spread reported.
    zeta_min : float, optional
        Required worst-case damping ratio: below it the design is not certified.
    band_hz : (float, float)
        The oscillation band of the objective and of the checks.
    max_iter : int
        Iterations per start of the tuner.
    time_limit_s : float, optional
        Wall-time limit of the tuner.
    progress : callable, optional
        Called with each iteration's record.
    require_certified : bool
        Raise :class:`CertificateError` if the full-model check fails at any scenario.
    hinf_max : float, optional
        The H∞ term: every scenario's ‖T_zw‖∞ at most this, on the H∞ channel of the
        other H∞ methods (w = VS disturbances and measurement noises, z = weighted speed,
        voltage error and effort of every machine; :class:`PssWeights`), imposed in the
        tuning (:mod:`pssynth.synthesis.algorithms.tuner_hinf`) and checked again per scenario.
        Without it the worst-case norm is reported, not bounded.
    weights : PssWeights, optional
        Weights of that channel (default :class:`PssWeights`).
    """

    scenarios: str | Sequence[Scenario] | None = None
    tw_s: float = 10.0
    gain_bounds: tuple[float, float] = (-100.0, 100.0)
    lag_bounds_s: tuple[float, float] = (0.01, 1.0)
    ratio_bounds: tuple[float, float] = (0.05, 20.0)
    fixed_lags_s: tuple[float, float] | None = None
    structure: str = "pss1a"
    t1_s: float = 0.154
    t2_s: float | None = None
    lag_seed_s: float | None = 0.02
    sigma: float = 0.0
    starts: int = 2
    seed: int = 0
    zeta_min: float | None = None
    band_hz: tuple[float, float] = (0.05, 4.0)
    max_iter: int = 100
    time_limit_s: float | None = None
    progress: Callable | None = None
    require_certified: bool = True
    hinf_max: float | None = None
    weights: PssWeights | None = None


def design_tune(case: Case, options: TuneDesignOptions | None = None,
                **overrides) -> Design:
    """Multi-scenario PSS1A tuning (module docstring).

    Parameters
    ----------
    case : Case
    options : TuneDesignOptions, optional
        The options (default ``TuneDesignOptions()``).
    **overrides
        Any field of :class:`TuneDesignOptions` by name (``starts=1``,
        ``scenarios="sweep"``), replacing the value of ``options``.

    Returns
    -------
    Design
        Method ``tune``; its certificate is the full-model check at every scenario.

    Raises
    ------
    OptionError
        An unknown ``structure``.
    CertificateError
        ``require_certified`` and the check fails at a scenario (or the scenarios'
        design plants have different units).
    """
    from pssynth.options import with_overrides

    o = with_overrides(TuneDesignOptions, options, overrides, "design_tune")
    t0 = time.perf_counter()
    sc = DesignScenarios.resolve(case, o.scenarios, base_alone=True)
    form = _structure(o)
    gens, plants = _plants(case, sc, o)
    channels = _hinf_channels(sc, gens, o)
    perf = None
    if o.hinf_max is not None:       # tune on the generalized plants' own coordinates
        plants, perf = [c[0] for c in channels], [c[1] for c in channels]
    t_plants = time.perf_counter() - t0
    res, seeded = _tune(plants, gens, form, o, perf)
    params, ctrls = _controllers(gens, res, o)
    cert, reasons = _certificate(sc, ctrls, res, o)
    _hinf_check(cert, reasons, sc.labels, channels, res, o)
    design = Design(method="tune", case=case.name, controllers=ctrls, parameters=params,
                    certificate=cert, settings=_settings(sc.labels, seeded, o),
                    log=tuple(to_plain(e) for e in res.iterations),
                    timings={"plants_s": t_plants,
                             "tune_s": float(res.timings.get("total_s", 0.0)),
                             "total_s": time.perf_counter() - t0},
                    versions={**package_versions(), **(res.versions or {})})
    if o.require_certified and reasons:
        raise CertificateError(f"tune design on {case.name!r} is not certified: "
                               + "; ".join(reasons))
    return design


def _structure(o: TuneDesignOptions):
    """The tuner's local structure of ``o.structure``."""
    from pssynth.synthesis.algorithms.tuner import (GainStructure, LeadLag1Structure,
                                                    LeadLagStructure)

    if o.structure == "pss1a":
        return LeadLagStructure(gain_bounds=tuple(o.gain_bounds),
                                lag_bounds_s=tuple(o.lag_bounds_s),
                                ratio_bounds=tuple(o.ratio_bounds),
                                fixed_lags_s=tuple(o.fixed_lags_s) if o.fixed_lags_s
                                else None)
    if o.structure == "lead-lag":
        return LeadLag1Structure(t2_s=0.29 if o.t2_s is None else float(o.t2_s),
                                 gain_bounds=tuple(o.gain_bounds))
    if o.structure == "gain":
        return GainStructure.lead_lag(float(o.t1_s), 0.033 if o.t2_s is None
                                      else float(o.t2_s), gain_bounds=tuple(o.gain_bounds))
    raise OptionError(f"structure: expected 'pss1a', 'lead-lag' or 'gain', got "
                      f"{o.structure!r}", field="structure", value=o.structure)


def _plants(case: Case, sc: DesignScenarios, o: TuneDesignOptions):
    """(generators, [(A, B, C, D)] per scenario): the PSS design plants, one unit set."""
    units = pss_units(case)
    dps = sc.plants(lambda c, pf: pss_design_plant(c, pf, tw_s=o.tw_s, balance=False,
                                                   generators=units))
    gens = dps[0].generators
    for label, dp in zip(sc.labels, dps):
        if dp.generators != gens:
            raise CertificateError(f"scenario {label!r} has generators {dp.generators}, "
                                   f"the base {gens}: one PSS set needs the same units")
    return gens, [(dp.linear.A, dp.linear.B, dp.linear.C, dp.linear.D) for dp in dps]


def _hinf_channels(sc: DesignScenarios, gens, o: TuneDesignOptions):
    """Per scenario ((A, B, C, D) from the PSS units' VS to their washout outputs,
    (B1, C1, D11, D12, D21) of the H∞ channel), from the generalized plant."""
    out = []
    w = o.weights or PssWeights()
    for g in sc.plants(lambda c, pf: pss_generalized_plant(c, pf, tw_s=o.tw_s, weights=w,
                                                           balance=False)):
        allg = g.design.generators
        sub = g.select(w=[f"{x}.w_vs" for x in allg] + [f"{x}.w_noise" for x in allg])
        k = [sub.u_names.index(f"{x}.vs") for x in gens]
        j = [sub.y_names.index(f"{x}.washout") for x in gens]
        out.append(((sub.A, sub.B2[:, k], sub.C2[j], sub.D22[np.ix_(j, k)]),
                    (sub.B1, sub.C1, sub.D11, sub.D12[:, k], sub.D21[j])))
    return out


def _hinf_check(cert: dict, reasons: list, labels, channels, res, o: TuneDesignOptions):
    """The worst-case ‖T_zw‖∞ of the tuned controllers, per scenario, on a closed loop
    formed by python-control (``lft``) from the generalized plant: independent of the
    tuner's own closed-loop formulas. Adds ``worst_hinf_norm``, per-scenario
    ``hinf_norm`` and, above ``hinf_max``, a reason."""
    import control

    from pssynth.synthesis.norms import hinf_norm_verified

    loc = res.controller.local
    Kss = control.append(*[control.ss(c.A, c.B, c.C, c.D) for c in loc]) if loc else None
    norms = {}
    for label, ((A, B, C, D), (B1, C1, D11, D12, D21)) in zip(labels, channels):
        G = control.ss(A, np.hstack([B1, B]), np.vstack([C1, C]),
                       np.block([[D11, D12], [D21, D]]))
        T = G.lft(Kss, nu=B.shape[1], ny=C.shape[0])
        norms[label] = float(hinf_norm_verified((T.A, T.B, T.C, T.D)))
        if label in cert["per_scenario"]:
            cert["per_scenario"][label]["hinf_norm"] = norms[label]
    worst = max(norms.values())
    cert["worst_hinf_norm"] = worst
    cert["hinf_binding_scenario"] = max(norms, key=norms.get)
    cert["hinf_max"] = o.hinf_max
    if o.hinf_max is not None and not worst <= o.hinf_max * (1 + 1e-6):
        reasons.append(f"worst-case ‖T_zw‖∞ {worst:.4g} above the bound {o.hinf_max:g} at "
                       f"{cert['hinf_binding_scenario']}")
        cert["certified"], cert["reasons"] = False, reasons


def _tune(plants, gens, form, o: TuneDesignOptions, perf=None):
    """The tuning (result, lag-seed result or None); ``perf``: the H∞ channels of the
    plants, with ``o.hinf_max``."""
    from pssynth.synthesis.algorithms.tuner import LeadLagStructure, tune_decentralized

    initial, seeded = None, None
    if o.structure == "pss1a" and o.fixed_lags_s is None and o.lag_seed_s:
        # continuation in the structure: tune with short equal lags first (fewer
        # parameters, a better-conditioned problem), then free the lags from there.
        # Measured on two-area-weak over the sweep: lags fixed at 0.02 s reached 12.1 %
        # where free-lag random starts stopped at 10.1 %.
        fixed = LeadLagStructure(gain_bounds=tuple(o.gain_bounds),
                                 lag_bounds_s=tuple(o.lag_bounds_s),
                                 ratio_bounds=tuple(o.ratio_bounds),
                                 fixed_lags_s=(float(o.lag_seed_s), float(o.lag_seed_s)))
        seeded = tune_decentralized(plants, fixed, band_hz=o.band_hz, starts=1,
                                    seed=o.seed, max_iter=o.max_iter,
                                    time_limit_s=o.time_limit_s, progress=o.progress,
                                    names=gens, sigma=o.sigma, performance=perf,
                                    hinf_max=o.hinf_max)
        initial = [[p["K"], p["T1_s"], p["T2_s"], p["T3_s"], p["T4_s"]]
                   for p in seeded.parameters]
    res = tune_decentralized(plants, form, band_hz=o.band_hz, starts=o.starts, seed=o.seed,
                             max_iter=o.max_iter, zeta_min=o.zeta_min, initial=initial,
                             sigma=o.sigma, time_limit_s=o.time_limit_s,
                             progress=o.progress, names=gens, performance=perf,
                             hinf_max=o.hinf_max)
    return res, seeded


def _controllers(gens, res, o: TuneDesignOptions):
    """(parameters, PSS-slot controllers) per generator of the tuning result."""
    params, ctrls = {}, {}
    for g, p, loc in zip(gens, res.parameters, res.controller.local):
        params[g] = {**{k: float(v) for k, v in p.items()}, "Tw_s": o.tw_s}
        if o.structure == "pss1a":
            ctrls[g] = PssController.lead_lag(tw_s=o.tw_s, k=p["K"], t1_s=p["T1_s"],
                                              t2_s=p["T2_s"], t3_s=p["T3_s"],
                                              t4_s=p["T4_s"])
        else:
            ctrls[g] = PssController(tw_s=o.tw_s, A=loc.A, B=loc.B, C=loc.C, D=loc.D)
    return params, ctrls


def _certificate(sc: DesignScenarios, ctrls, res, o: TuneDesignOptions):
    """(certificate, reasons it is not certified): the full-model check at every
    scenario, the decay shift and the required damping."""
    cert = sc.envelope(ctrls)
    labels = cert["scenarios"]
    per = cert["per_scenario"]
    reasons = []
    if cert["envelope_unstable"]:
        reasons.append("full-model linearization unstable at "
                       + ", ".join(cert["envelope_unstable"]))
    if o.sigma > 0:
        slow = [k for k, c in per.items() if not c["spectral_abscissa"] <= -o.sigma]
        if slow:
            reasons.append(f"decay shift: spectral abscissa above -{o.sigma:g} 1/s at "
                           + ", ".join(slow))
    if o.zeta_min is not None and not cert["worst_min_damping"] >= o.zeta_min:
        reasons.append(f"worst-case least damping {cert['worst_min_damping']:.4f} below "
                       f"zeta_min {o.zeta_min:.4f} at {cert['binding_scenario']}")
    cert.update({"certified": not reasons, "reasons": reasons,
                 "design_plant_worst_damping": res.worst_damping,
                 "design_plant_binding_scenario": labels[res.binding_scenario],
                 "starts_spread": res.bounds.get("starts_spread"), "zeta_min": o.zeta_min})
    cert["damping_rise"] = cert["worst_min_damping"] - cert["open_loop_worst_min_damping"]
    cert["useful"] = bool(not cert["envelope_unstable"] and cert["damping_rise"] > 1e-4)
    return cert, reasons


def _settings(labels, seeded, o: TuneDesignOptions) -> dict:
    """The design's ``settings`` record."""
    return {"scenarios": labels, "structure": o.structure, "tw_s": o.tw_s,
            "t1_s": o.t1_s if o.structure == "gain" else None,
            "t2_s": o.t2_s, "gain_bounds": list(o.gain_bounds),
            "lag_bounds_s": list(o.lag_bounds_s), "ratio_bounds": list(o.ratio_bounds),
            "fixed_lags_s": list(o.fixed_lags_s) if o.fixed_lags_s else None,
            "starts": o.starts, "seed": o.seed, "zeta_min": o.zeta_min, "sigma": o.sigma,
            "lag_seed_s": o.lag_seed_s if o.structure == "pss1a" else None,
            "lag_seed_worst_damping": seeded.worst_damping if seeded else None,
            "band_hz": list(o.band_hz), "max_iter": o.max_iter,
            "hinf_max": o.hinf_max,
            "weights": vars(o.weights or PssWeights())}
