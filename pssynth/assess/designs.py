"""PSS designs on a case: the dissertation's algorithms wired to the power model.

Each function builds the design plant of its section from the case (``powersys``),
calls the synthesis algorithm on plain matrices (``synthesis``), turns the local
controllers back into PSS-slot controllers and returns a :class:`Design` whose
certificate is checked twice: by the synthesis result (on the design plant) and here,
independently, on a fresh linearization of the full model with the controllers in the
PSS slots (spectral abscissa, least damping of the 0.05–4 Hz modes, inter-area mode).

========== ============================================ ==========================
method     algorithm                                     dissertation
========== ============================================ ==========================
static     decentralized static output feedback, BBD    Sec. 5.2, Algorithm I
dynamic    sequential-LMI dynamic output feedback       Sec. 5.3, Algorithms II–III
h2hinf     structure-constrained H2/H∞ (lead-lag)       Sec. 5.4, Algorithms IV–V
homotopy   centralized → decentralized H∞ homotopy      Sec. 5.5, Algorithm VI
nbo        nonlinear-optimisation tuning                App. B (baseline)
conventional residue phase compensation                 industrial baseline
tune       multi-scenario PSS1A tuning, max–min damping  beyond (the yardstick)
========== ============================================ ==========================

Design scenarios: ``static``, ``dynamic``, ``h2hinf``, ``homotopy`` and ``tune`` take
``scenarios=`` (the ``--scenarios`` text or parsed scenarios,
:mod:`pssynth.assess.scenario_sets`) and design one PSS set for all of them
(:data:`MULTI_SCENARIO`; the multi-model forms of Algorithms I, II–III, IV–V and VI,
certified per scenario). The baselines ``nbo`` and ``conventional`` design at the base
point and refuse other scenarios with an error that says so.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, is_dataclass
from typing import Any, Callable

import numpy as np

from pssynth.assess.design import Design, package_versions
from pssynth.errors import (CertificateError, InfeasibleError, NotUsefulError,
                             OptionError, SynthesisInputError)
from pssynth.powersys import linearize, solve_power_flow
from pssynth.powersys.case import Case
from pssynth.powersys.design_plants import pss_design_plant
from pssynth.powersys.modal import modal_analysis
from pssynth.synthesis.damping_band import band_modes

METHODS = ("static", "dynamic", "h2hinf", "homotopy", "nbo", "conventional", "tune")

#: The methods with a multi-model (several design scenarios) form.
MULTI_SCENARIO = ("tune", "h2hinf", "static", "homotopy", "dynamic")


#: The band of every damping judgement on the power side (rad/s): the 0.05-4 Hz modes.
DAMPING_BAND_RAD_S = (2 * np.pi * 0.05, 2 * np.pi * 4.0)

def closed_loop_check(case: Case, controllers, *, pf=None) -> dict[str, Any]:
    """Independent check of PSS controllers on the full model (no LMI involved).

    Returns
    -------
    dict
        ``spectral_abscissa`` (largest real part, the rigid-angle zero mode excluded),
        ``min_damping`` (least damping ratio of the 0.05–4 Hz oscillatory modes) and
        ``min_damping_f_hz`` (that mode's frequency),
        ``interarea_f_hz`` / ``interarea_zeta``, ``stable``; ``below_band_edge_damping``
        (the least damping an oscillatory mode under 0.05 Hz would have at 0.05 Hz,
        zeta of Re(lambda) + j 2 pi 0.05: how fast the slow modes the band leaves out
        decay; None without one) and ``below_band_f_hz`` (that mode's frequency).
    """
    pf = pf or solve_power_flow(case)
    ref = case.slack_generator.name
    lin = linearize(case, pf, pss=dict(controllers) if controllers else None,
                    angle_reference=ref)
    m = modal_analysis(lin, areas={g.name: case.bus(g.bus).area for g in case.generators})
    lam = m.eigenvalues
    osc = [i for i in range(len(lam)) if lam[i].imag > 0 and 0.05 <= m.f_hz[i] <= 4.0]
    ia = m.interarea()
    sa = float(np.max(lam.real))
    kmin = min(osc, key=lambda i: m.zeta[i]) if osc else None
    w_lo = DAMPING_BAND_RAD_S[0]
    below = np.nonzero(band_modes(lam, (w_lo, DAMPING_BAND_RAD_S[1], True))[1])[0]
    edge = -lam.real[below] / np.hypot(lam.real[below], w_lo)
    kb = below[int(np.argmin(edge))] if below.size else None
    return {"below_band_edge_damping": float(edge.min()) if below.size else None,
            "below_band_f_hz": float(m.f_hz[kb]) if kb is not None else None,
            "spectral_abscissa": sa, "stable": bool(sa < 0),
            "min_damping": float(m.zeta[kmin]) if osc else float("nan"),
            "min_damping_f_hz": float(m.f_hz[kmin]) if osc else float("nan"),
            "interarea_f_hz": float(m.f_hz[ia]) if ia is not None else float("nan"),
            "interarea_zeta": float(m.zeta[ia]) if ia is not None else float("nan")}


def _cert_dict(result) -> dict[str, Any]:
    c = result.certificate
    if c is None:
        return {"certified": False, "reasons": [result.message]}
    d = asdict(c) if is_dataclass(c) else dict(c)
    d["certified"] = bool(c.certified)
    return d


#: Least rise of the least electromechanical damping ratio (absolute) for a design to
#: count as useful (0.01 percentage points: above the round-off of the eigenvalues, far
#: below any damping a PSS is meant to add).
USEFUL_MIN_RISE = 1e-4


def finish_design(method: str, case: Case, controllers, result, parameters, settings, t0,
            extra_cert: dict | None = None, require_certified: bool = True,
            require_useful: bool | None = None, zeta_min: float | None = None) -> Design:
    """The :class:`Design` of a finished synthesis: the full-model check at the base
    point, the usefulness test (a multi-scenario design by its worst case over its
    scenarios) and, with ``zeta_min``, the damping requirement checked on the full model
    (for the methods whose LMIs carry no damping region, Algorithms I-III: checked, not
    imposed). Raises :class:`CertificateError` / :class:`NotUsefulError` under
    ``require_certified``."""
    check = closed_loop_check(case, controllers)
    open_loop = closed_loop_check(case, None)
    cert = _cert_dict(result)
    cert.update(extra_cert or {})
    cert["full_model_check"] = check
    cert["open_loop_check"] = open_loop
    rise = check["min_damping"] - open_loop["min_damping"]
    stable = check["stable"]
    before, after, where = open_loop["min_damping"], check["min_damping"], ""
    if "worst_min_damping" in cert:      # a multi-scenario design: judged by its worst case
        before, after = cert["open_loop_worst_min_damping"], cert["worst_min_damping"]
        rise = after - before
        stable = not cert.get("envelope_unstable")
        where = f" (worst case over its {len(cert.get('scenarios') or [])} scenarios)"
    note = _below_band_note(cert, check, after)
    if note:
        cert["reasons"] = list(cert.get("reasons") or []) + [note]
    cert["damping_rise"] = float(rise)
    cert["useful"] = bool(stable and rise > USEFUL_MIN_RISE)
    certified = bool(cert.get("certified")) and check["stable"]
    if cert.get("certified") and not check["stable"]:
        cert.setdefault("reasons", [])
        cert["reasons"] = list(cert["reasons"]) + [
            "the full-model linearization with the controllers in the PSS slots is not "
            f"stable (spectral abscissa {check['spectral_abscissa']:.4g})"]
    if zeta_min is not None:
        cert["zeta_min"] = float(zeta_min)
        if not after >= zeta_min:
            certified = False
            cert["reasons"] = list(cert.get("reasons") or []) + [
                f"damping requirement: least damping {after:.4f}{where} < zeta_min "
                f"{zeta_min:.4f} (checked on the full model, not imposed: the {method} "
                "method's LMIs carry no damping region; homotopy, h2hinf and tune impose "
                "one)"]
    cert["certified"] = certified
    design = Design(method=method, case=case.name, controllers=controllers,
                    parameters=parameters, certificate=cert, settings=settings,
                    log=tuple(to_plain(e) for e in result.iterations),
                    timings={**{k: float(v) for k, v in result.timings.items()
                                if isinstance(v, (int, float))},
                             "total_s": time.perf_counter() - t0},
                    versions={**package_versions(), **(result.versions or {})})
    if require_certified and not certified:
        raise CertificateError(f"{method} design on {case.name!r} is not certified: "
                               + "; ".join(cert.get("reasons") or ["see the certificate"]))
    if (require_certified if require_useful is None else require_useful) and not cert["useful"]:
        raise NotUsefulError(
            f"{method} design on {case.name!r} is certified={certified} but not useful: the "
            f"least electromechanical damping ratio{where} goes {before:.5f} -> "
            f"{after:.5f} (rise {rise:.2e} <= {USEFUL_MIN_RISE:g}); inter-area "
            f"zeta {open_loop['interarea_zeta']:.5f} -> {check['interarea_zeta']:.5f}; "
            "largest controller gain "
            f"{max((abs(float(np.ravel(k.D)[0])) + float(np.abs(k.C).sum()) for k in controllers.values()), default=0):.3g}"
            + (f"; stop: {cert.get('stop_reason')}" if cert.get("stop_reason") else ""),
            design=design, open_loop=open_loop, closed_loop=check)
    return design


def _below_band_note(cert: dict, check: dict, band_worst: float) -> str | None:
    """A note when an oscillatory mode under the 0.05 Hz band edge decays more slowly
    than the band's least damped mode would at that edge (the band's figures leave it
    out), at the base point or at any design scenario; None otherwise."""
    per = cert.get("per_scenario")
    per = per if isinstance(per, dict) and per else {"base": check}
    worst = min(((c["below_band_edge_damping"], c["below_band_f_hz"], k)
                 for k, c in per.items()
                 if isinstance(c, dict) and c.get("below_band_edge_damping") is not None),
                default=None)
    if worst is None or not worst[0] < band_worst:
        return None
    return (f"note: a {worst[1]:.3f} Hz mode under the 0.05-4 Hz band ({worst[2]}) decays "
            f"only as a {100 * worst[0]:.2f} % mode at 0.05 Hz would, less than the band's "
            f"least damping {100 * band_worst:.2f} % (the band's figures leave it out)")


def check_zeta_min(zeta_min) -> None:
    """Refuse a damping requirement outside [0, 1) before any design work."""
    if zeta_min is not None and not (0.0 <= float(zeta_min) < 1.0):
        raise OptionError(f"zeta_min: expected a damping ratio in [0, 1) (0.05 is 5 %), "
                          f"got {zeta_min!r}", field="zeta_min", value=zeta_min)


def to_plain(entry):
    if isinstance(entry, dict):
        return {k: to_plain(v) for k, v in entry.items()}
    if isinstance(entry, (list, tuple)):
        return [to_plain(v) for v in entry]
    if isinstance(entry, np.ndarray):
        return entry.tolist()
    if isinstance(entry, (np.floating, np.integer)):
        return entry.item()
    return entry


def design_static(case: Case, *, tw_s: float = 1.4, t1_s: float = 0.154, t2_s: float = 0.033,
                  gain_bounds: tuple[float, float] | None = (4.0, 5.0),
                  xi_min: float | None = None, alpha: float = 0.0, solver=None,
                  scenarios=None, require_certified: bool = True,
                  zeta_min: float | None = None) -> Design:
    """Algorithm I (Sec. 5.2): static gains K_i of K_i·(1 + sT1)/(1 + sT2) after the washout.

    Defaults are the dissertation's: Tw = 1.40 s, T1 = 0.154 s, T2 = 0.033 s and the gain
    bounds κL = 4, κQ = 5 of Table 5.1 (‖K_i‖ < √κL·κQ = 10).

    ``scenarios`` (the ``--scenarios`` text or parsed scenarios): with more than the base
    point, the multi-model form
    (:func:`pssynth.synthesis.algorithms.algorithm1_static_multi.static_output_feedback_multi`):
    one set of gains K_i, every scenario's LMI (5.19) with its own Lyapunov matrix, the
    worst scenario's sum of γ_i minimised. The design is then checked on the full model at
    every scenario. ``zeta_min``: the least damping ratio (0.05–4 Hz, worst case over the
    scenarios) the design must reach on the full model to be certified; Algorithm I's
    LMIs carry no damping region, so the requirement is checked, not imposed.
    """
    from pssynth.assess.designs_tune import envelope_extra
    from pssynth.assess.scenario_sets import resolve_points
    from pssynth.synthesis.algorithms.algorithm1_static_multi import static_output_feedback_multi

    check_zeta_min(zeta_min)
    t0 = time.perf_counter()
    points, skipped = resolve_points(case, scenarios, base_alone=False)
    if points is None:
        pf = solve_power_flow(case)
        dp = pss_design_plant(case, pf, tw_s=tw_s, lead_lag_s=(t1_s, t2_s))
        res, coords, gain_bounds = _static_single(case.name, dp, gain_bounds=gain_bounds,
                                                  xi_min=xi_min, alpha=alpha,
                                                  solver=solver)
    else:
        from pssynth.powersys.design_plants import balance_plant, balancing_scale

        # one set of coordinates for every scenario: the nominal point's balancing
        dps = [pss_design_plant(p.case, p.pf, tw_s=tw_s, lead_lag_s=(t1_s, t2_s),
                                balance=False) for p in points]
        sc = balancing_scale(dps[0].plant.A)
        plants = [balance_plant(d.plant, scale=sc)[0] for d in dps]
        p0, coords = _static_coordinates(plants[0])
        if p0 is not plants[0]:
            from pssynth.synthesis.algorithms.algorithm1_static import (
                apply_coordinates, local_coordinates)
            Ts = local_coordinates(plants[0])[1]
            plants = [apply_coordinates(p, Ts) for p in plants]
            if gain_bounds is not None:
                coords += "; gain bounds (5.20) dropped (coordinate-dependent)"
                gain_bounds = None
        # unit H_i (an exact reparametrisation, see _unit_H): on two-area-weak's sweep
        # Clarabel ends in solver_error with the default H_i = M_i and solves with it
        scaled = [_unit_H(p) for p in plants]
        plants, hns = [x[0] for x in scaled], [x[1] for x in scaled]
        dp = dps[0]
        res = static_output_feedback_multi(plants, gain_bounds=gain_bounds,
                                           xi_min=xi_min, alpha=alpha, solver=solver,
                                           labels=[p.label for p in points],
                                           raise_on_failure=True)
    gains = [float(np.ravel(k)[0]) for k in res.local_gains]
    ctrls = dp.controllers_from_gains(gains)
    params = {g: {"K": k, "T1_s": t1_s, "T2_s": t2_s, "Tw_s": tw_s}
              for g, k in zip(dp.generators, gains)}
    settings = {"tw_s": tw_s, "t1_s": t1_s, "t2_s": t2_s, "gain_bounds": gain_bounds,
                "xi_min": xi_min, "alpha": alpha, "zeta_min": zeta_min,
                "coordinates": coords,
                "scenarios": [p.label for p in points] if points else ["base"]}
    extra = {"xi": list(res.xi), "xi_at_least_1": bool(res.xi and min(res.xi) >= 1.0),
             "nominal_certified_by": res.nominal_certified_by}
    if points is not None:
        # the per-scenario xi_i for the default H_i = M_i, and their least over scenarios
        per = res.per_scenario
        xi_m = [[x / c if c > 0 else float("inf") for x, c in zip(q["xi"], hn)]
                for q, hn in zip(per, hns)]
        extra["xi_unit_h"] = list(res.xi)
        extra["xi"] = [float(min(v[i] for v in xi_m)) for i in range(len(gains))]
        extra["xi_at_least_1"] = bool(min(extra["xi"]) >= 1.0)
        extra.update(envelope_extra(points, skipped, ctrls, res))
    return finish_design("static", case, ctrls, res, params, settings, t0, extra,
                         require_certified, zeta_min=zeta_min)


def _static_single(case_name: str, dp, *, gain_bounds, xi_min, alpha, solver):
    """Algorithm I on one design plant: returns (result, coordinates, gain bounds used).

    1. Every station's local LMI (5.19) (the station alone, H = 0) feasible with
       U = C_D': the dissertation's route, U = C_D' in the balanced coordinates.
    2. Otherwise (measured on ieee68: with U = C_D' the best decay rate the station LMI
       certifies is minus the abscissa of A_i on every station, so a station unstable
       alone - G3, G9, G12 - has none, see
       :func:`pssynth.synthesis.algorithms.algorithm1_static.local_decay_bound`): every station must be
       stabilisable by its own static gain
       (:func:`~pssynth.synthesis.algorithms.algorithm1_static.require_local_stabilisable`), then
       a. U = C_D' in per-station local Lyapunov coordinates
          (:func:`~pssynth.synthesis.algorithms.algorithm1_static.local_coordinates`; certifies ieee145);
       b. if that fails (ieee68: the solver stops short, gamma near 1e15), U_i =
          Q_i C_i' from the Lyapunov matrix of each station closed by its local gain
          (``U="local"``), in the balanced coordinates: the local point of every
          station is then in the clustering (5.15), so the LMI is feasible.
       The gain bounds (5.20) are dropped in both (coordinate dependent; with the
       local Lyapunov U they exclude the local stabilising gains themselves).
    A failure of 2 is one line naming the stations and the conditions that failed: a
    :class:`SynthesisInputError` (CLI exit 2) when some station has no stabilising
    local gain (outside the method), else an :class:`InfeasibleError` (exit 1).
    """
    from pssynth.synthesis.algorithms.algorithm1_static import (local_coordinates, local_decay_bound,
                                             local_feasible, require_local_stabilisable,
                                             static_output_feedback)

    plant = dp.plant
    feas = local_feasible(plant)
    if all(feas):
        return (static_output_feedback(plant, gain_bounds=gain_bounds, xi_min=xi_min,
                                       alpha=alpha, solver=solver, raise_on_failure=True),
                "balanced (diagonal), U = C_D'", gain_bounds)
    bad = [i for i, ok in enumerate(feas) if not ok]
    decay = local_decay_bound(plant, stations=bad)
    why = ", ".join(f"{dp.generators[i]} (best certified decay rate with U = C_D' "
                    f"{decay[i]:.4g} 1/s, abscissa of A_i "
                    f"{float(np.max(np.linalg.eigvals(plant.block(i)[0]).real)):.4g})"
                    for i in bad)
    try:
        require_local_stabilisable(plant)
    except SynthesisInputError as exc:
        raise SynthesisInputError(f"Algorithm I on {case_name}: the local LMI (5.19) of "
                                  f"{why} is infeasible, and {exc}", field="plant",
                                  expected=exc.expected, got=exc.got) from exc
    kw = dict(gain_bounds=None, xi_min=xi_min, alpha=alpha, solver=solver,
              raise_on_failure=True)
    note = f"; U = C_D' infeasible for {why}; gain bounds (5.20) dropped"
    try:
        return (static_output_feedback(local_coordinates(plant)[0], **kw),
                "balanced, then per-station local Lyapunov coordinates, U = C_D'" + note,
                None)
    except InfeasibleError as exc:
        first = " ".join(str(exc).split())
    try:
        return (static_output_feedback(plant, U="local", **kw),
                "balanced (diagonal), U_i = Q_i C_i' from the local stabilising gains "
                f"(per-station local coordinates failed: {first[:160]})" + note, None)
    except InfeasibleError as exc:
        raise InfeasibleError(
            f"Algorithm I on {case_name}: the local LMI (5.19) of {why} is infeasible with "
            f"U = C_D'; with U = C_D' in per-station local coordinates: {first}; with U_i = "
            f"Q_i C_i' from local stabilising gains: {' '.join(str(exc).split())}; use "
            "--method tune or --method dynamic", status=getattr(exc, "status", None),
            binding="structure") from exc


def _static_coordinates(plant):
    """The plant Algorithm I is given, and the name of its coordinates.

    The balanced design plant, unless some station's local LMI (5.19) (the station
    alone, H = 0) is infeasible with U = C_D' - measured on ieee68, whose G3, G9 and
    G12 are unstable on their own and so non-normal once closed locally that the
    Lyapunov matrices have condition numbers near 1e9: then the per-station local
    Lyapunov coordinates of
    :func:`pssynth.synthesis.algorithms.algorithm1_static.local_coordinates` (output gains
    are the same in both; xi_i and the gain bounds refer to them).
    """
    from pssynth.synthesis.algorithms.algorithm1_static import (
        local_coordinates, local_feasible)

    if all(local_feasible(plant)):
        return plant, "balanced (diagonal)"
    return (local_coordinates(plant)[0],
            "balanced, then per-station local Lyapunov coordinates (a station's local "
            "LMI was infeasible with U = C_D')")


def _unit_H(plant):
    """The plant with H_i = M_i / ||M_i|| (and the ||M_i||): an exact reparametrisation.

    With H_i scaled by 1/c_i the bound (5.2) holds with xi_i c_i in place of xi_i, so a
    design's xi_i for the default H_i = M_i is xi_i(unit) / ||M_i||. On two-area-weak the
    default gives gamma_i = 1/xi_i^2 of order 1e3 next to Lyapunov entries of order 1, and
    Clarabel stops with solver_error at step 0 of Algorithm II; with unit H_i it solves.
    """
    from pssynth.synthesis.plant import InterconnectedPlant

    Hs = plant.H_list()
    norms = np.array([float(np.linalg.norm(h, 2)) for h in Hs])
    Hn = [h / c if c > 0 else h for h, c in zip(Hs, norms)]
    return InterconnectedPlant(A=plant.A, B=plant.B, C=plant.C, partition=plant.partition,
                               H=Hn, state_names=plant.state_names,
                               input_names=plant.input_names,
                               output_names=plant.output_names,
                               subsystem_names=plant.subsystem_names), norms


@dataclass(frozen=True)
class DynamicDesignOptions:
    """Options of :func:`design_dynamic` (every field also accepted by keyword).

    Attributes
    ----------
    order : int
        Order of every local controller (PSS).
    tw_s : float
        Washout time constant (s).
    max_iter : int
        Limit on the iterations of Algorithm II.
    alpha : float
        alpha-degree of stability (Remark 5.1).
    solver : str or dict, optional
        cvxpy solver.
    progress : callable, optional
        Called with each Algorithm II log entry.
    unit_h : bool
        Scale H_i to unit norm (see :func:`_unit_H`).
    scaling : str or None
        State scaling inside the LMIs (``"balance"``).
    margin : float
        Strictness margin of the LMIs.
    time_limit_s : float, optional
        Wall-time limit of Algorithm II (per scenario).
    k_step : {"least_norm", "max_margin"}
        Algorithm III's second stage.
    k_bound : float
        Bound on ||K_i||_2 in the ``"max_margin"`` stage.
    scenarios : str or sequence of Scenario, optional
        The design scenarios (the ``--scenarios`` text or parsed scenarios).
    require_certified : bool
        Raise when the design is not certified or not useful.
    zeta_min : float, optional
        Damping requirement (0.05–4 Hz, worst case over the scenarios). The LMIs of
        Algorithms II–III carry no damping region, so Algorithm III's K_D is followed by
        the damping stage of
        :func:`~pssynth.synthesis.algorithms.algorithm2_3_dynamic_multi.dynamic_output_feedback_multi`
        (max-min damping of the free realizations over the design plants, then the
        P-step of (5.35) per scenario that the certificate needs); the requirement is
        checked on the design plants by eigenvalues and again on the full model.
    """

    order: int = 2
    tw_s: float = 1.4
    max_iter: int = 30
    alpha: float = 0.0
    solver: Any = None
    progress: Callable | None = None
    unit_h: bool = True
    scaling: str | None = "balance"
    margin: float = 1e-5
    time_limit_s: float | None = 120.0
    k_step: str = "least_norm"
    k_bound: float = 100.0
    scenarios: Any = None
    require_certified: bool = True
    zeta_min: float | None = None


def design_dynamic(case: Case, options: DynamicDesignOptions | None = None,
                   **overrides) -> Design:
    """Algorithms II–III (Sec. 5.3): a PSS of the given order on every machine, input the
    washout output. ``options`` (:class:`DynamicDesignOptions`, default its defaults)
    and any of its fields by name (``order=1``), the keywords replacing the values of
    ``options``. ``k_step``, ``k_bound``: Algorithm III's second stage (see
    :func:`~pssynth.synthesis.algorithms.algorithm2_3_dynamic.dynamic_output_feedback`).

    Numerical choices for the PSS plants (each an exact reformulation, measured on
    two-area-weak): ``unit_h`` scales H_i to unit norm (see :func:`_unit_H`; the
    reported ``xi`` are converted back to the default H_i = M_i, ``xi_unit_h`` are the
    LMI's own); ``scaling="balance"`` balances each extended subsystem inside the LMIs
    (without it Algorithm III's LMI in K_D ended in solver_error at the Y* found); the
    strictness margin 1e-5 (10x Clarabel's 1e-8 tolerances relative to the unit-scale
    data) keeps the returned point certifiably strict.

    Measured on two-area-weak (order 2): Algorithm II converges (tr(XY) -> n~ = 55 in 4
    iterations), Algorithm III certifies a decentralized controller with xi_i (default
    H) 0.006-0.027, but its gains are ~1e-4 (also with ``relax=0`` and alpha = 0.1;
    alpha >= 0.2 and gamma_weight = 10 end in solver_error): the optimum of the robust
    criterion (5.35) is reached at K_D ~ 0, because the xi_i are limited by the
    interconnection M that a local PSS cannot change, and the least-norm K_D is then
    ~0. The damping does not move, so the design raises
    :class:`~pssynth.errors.NotUsefulError` (with the numbers) by default.

    ``scenarios`` (the ``--scenarios`` text or parsed scenarios): with more than the
    base point, the multi-model form
    (:func:`pssynth.synthesis.algorithms.algorithm2_3_dynamic_multi.dynamic_output_feedback_multi`):
    Algorithms II + III per scenario, then one K_D for every scenario's BMI (5.35) by
    alternating P- and K-steps, certified per scenario;
    the design is then checked on the full model at every scenario.
    """
    from pssynth.assess.design_scenarios import DesignScenarios
    from pssynth.options import with_overrides

    o = with_overrides(DynamicDesignOptions, options, overrides, "design_dynamic")
    check_zeta_min(o.zeta_min)
    t0 = time.perf_counter()
    sc = DesignScenarios.resolve(case, o.scenarios, base_alone=False)
    dps = sc.plants(lambda c, pf: pss_design_plant(c, pf, tw_s=o.tw_s))
    dp = dps[0]
    scaled = [_unit_H(d.plant) if o.unit_h else (d.plant, None) for d in dps]
    res = _run_dynamic(sc, [x[0] for x in scaled], len(dp.generators), o)
    ctrls = dp.controllers_from_local([(k.A, k.B, k.C, k.D) for k in res.controller.local])
    params = _dynamic_parameters(dp, res, ctrls, o.tw_s)
    settings = {"order": o.order, "tw_s": o.tw_s, "max_iter": o.max_iter,
                "alpha": o.alpha, "unit_h": o.unit_h, "scaling": o.scaling,
                "margin": o.margin, "time_limit_s": o.time_limit_s, "k_step": o.k_step,
                "k_bound": o.k_bound, "zeta_min": o.zeta_min,
                "coordinates": "balanced (diagonal)"}
    return sc.finish("dynamic", ctrls, res, params, settings, t0,
                     _dynamic_extra(sc, dp, res, scaled, o.unit_h), o.require_certified,
                     zeta_min=o.zeta_min)


def _run_dynamic(sc, plants, n_gens: int, o: DynamicDesignOptions):
    """Algorithms II + III on the base plant, or their multi-model form over the
    scenario plants."""
    # Clarabel unless asked otherwise: the PSS plants are badly scaled, where the
    # structured barrier route is slower (measured: two-area 20 s against 13 s,
    # two-area-weak 71 s against 18 s, and the multi-model design over the sweep ran
    # past 40 minutes); the barrier is for the large random plants of the library
    solver = "CLARABEL" if o.solver is None else o.solver
    kw = dict(max_iter=o.max_iter, alpha=o.alpha, solver=solver, progress=o.progress,
              scaling=o.scaling, margin=o.margin, time_limit_s=o.time_limit_s,
              k_step=o.k_step, k_bound=o.k_bound, raise_on_failure=True,
              zeta_min=o.zeta_min, damping_band_rad_s=DAMPING_BAND_RAD_S)
    if not sc.multi:
        from pssynth.synthesis.algorithms.algorithm2_3_dynamic import (
            dynamic_output_feedback)

        return dynamic_output_feedback(plants[0], [o.order] * n_gens, **kw)
    from pssynth.synthesis.algorithms.algorithm2_3_dynamic_multi import (
        dynamic_output_feedback_multi)

    return dynamic_output_feedback_multi(plants, [o.order] * n_gens, labels=sc.labels,
                                         **kw)


def _dynamic_parameters(dp, res, ctrls, tw_s: float) -> dict:
    """The design-file record of each local controller (order, transfer function,
    poles, stability, DC gain)."""
    params = {}
    for g, k, tf in zip(dp.generators, res.controller.local, res.tf_coefficients):
        eig = np.linalg.eigvals(k.A) if k.A.size else np.array([])
        params[g] = {"order": int(k.A.shape[0]), "tf": to_plain(tf),
                     "poles": [[float(e.real), float(e.imag)] for e in eig],
                     "stable": bool(np.all(eig.real < 0)) if eig.size else True,
                     "dc_gain": float(ctrls[g].dc_gain) if np.all(np.abs(eig) > 1e-12)
                     else float("nan"), "Tw_s": tw_s}
    return params


def _dynamic_extra(sc, dp, res, scaled, unit_h: bool) -> dict:
    """The certificate entries of a dynamic design: xi_i for the default H_i = M_i
    (eq. 5.29; over several scenarios the least per subsystem), the LMI's own
    ``xi_unit_h``, the nominal certificate and Algorithm II's stop reason."""
    hn = scaled[0][1]
    xi_lmi = list(res.xi)
    xi = xi_lmi if hn is None else [x / c for x, c in zip(xi_lmi, hn)]
    extra = {"xi": xi, "xi_at_least_1": bool(xi and min(xi) >= 1.0),
             "xi_unit_h": xi_lmi if hn is not None else None,
             "h_norms": None if hn is None else hn.tolist(),
             "nominal_certified_by": res.nominal_certified_by,
             "stop_reason": res.stop_reason,
             "unstable_controllers": [dp.generators[i] for i in res.unstable_controllers]}
    if sc.multi:
        # the least xi_i over the scenarios for the default H_i = M_i of each
        xs = [[x / c if c > 0 else float("inf") for x, c in zip(q["xi"], sh[1])]
              for q, sh in zip(res.per_scenario, scaled)] if unit_h else \
            [q["xi"] for q in res.per_scenario]
        extra["xi"] = [float(min(v[i] for v in xs)) for i in range(len(xs[0]))]
        extra["xi_at_least_1"] = bool(min(extra["xi"]) >= 1.0)
    return extra


def design_nbo(case: Case, **settings) -> Design:
    """The Appendix B baseline (see :mod:`pssynth.assess.nbo`)."""
    from pssynth.assess.nbo import NboSettings, nbo_design

    d, _ = nbo_design(case, settings=NboSettings(**settings))
    return d


def design_conventional(case: Case, **settings) -> Design:
    """The residue-based phase-compensation baseline (see :mod:`pssynth.assess.conventional`)."""
    from pssynth.assess.conventional import ConventionalSettings, conventional_design

    return conventional_design(case, settings=ConventionalSettings(**settings))


def _base_only(scenarios, case: Case) -> bool:
    from pssynth.assess.scenario_sets import parse_scenarios

    sc = parse_scenarios(scenarios, case) if isinstance(scenarios, str) else list(scenarios)
    return all(s.is_base for s in sc)


def check_solver(solver, flag: str = "solver") -> None:
    """Refuse a name that is not an installed SDP solver of the LMI layer
    (:class:`OptionError`, naming the installed ones); None (the default solver), a
    dict with ``name`` and ``"barrier"`` (the structured barrier route of Algorithms
    I-III) are accepted.

    Examples
    --------
    >>> check_solver(None)
    >>> try:
    ...     check_solver("NO-SUCH-SOLVER", "--solver")
    ... except OptionError as exc:
    ...     print(str(exc).split(";")[0][:45])
    --solver: expected one of the installed cvxpy
    """
    if solver is None:
        return
    name = solver.get("name", "CLARABEL") if isinstance(solver, dict) else solver
    if not isinstance(name, str):
        return      # the synthesis layer refuses the type with its own message
    if name.strip().upper() == "BARRIER":
        return      # the structured log-det barrier of Algorithms I-III (no cvxpy)
    from pssynth.synthesis import lmi

    installed = lmi.installed_sdp_solvers()      # the LMI layer's own list
    if lmi.solver_key(name) not in installed:
        raise OptionError(f"{flag}: expected one of the installed cvxpy solvers "
                          f"{', '.join(installed)} (or barrier, for static and dynamic), "
                          f"got {name!r}; leave {flag} out for the default (CLARABEL)",
                          field="solver", value=name)


def run_design(case: Case, method: str, **options) -> Design:
    """Dispatch to the design function of ``method`` (one of :data:`METHODS`).

    The design records ``case`` as the case it was made on (``Design.case_identity``).
    An uninstalled ``solver`` name is refused first (:func:`check_solver`).
    """
    from pssynth.assess.designs_tune import design_tune

    check_solver(options.get("solver"))

    table = {"static": design_static, "dynamic": design_dynamic, "nbo": design_nbo,
             "conventional": design_conventional, "tune": design_tune}
    scen = options.pop("scenarios", None)
    if method in MULTI_SCENARIO:
        options["scenarios"] = scen
    elif scen is not None and not _base_only(scen, case):
        raise InfeasibleError(
            f"method {method!r} is a single-point baseline with no multi-model (several "
            f"scenarios) form: it designs at the base point only. Use one of "
            f"{list(MULTI_SCENARIO)} for a design over several scenarios, or judge this "
            "design over them with `pssynth assess`",
            status="not-applicable", binding="scenarios")
    try:
        from pssynth.assess import designs_hinf  # noqa: F401  (h2hinf, homotopy)
        table.update(designs_hinf.TABLE)
    except ImportError:
        pass
    if method not in table:
        if method in METHODS:
            raise InfeasibleError(f"method {method!r} is not available in this build")
        raise OptionError(f"method: expected one of {list(METHODS)}, got {method!r}",
                          field="method", value=method)
    design = table[method](case, **options)
    if design.case_identity is None:           # the case it was made on, for check_case
        design = design.with_case_identity(case)
    return design
