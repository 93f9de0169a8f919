"""The nonlinear-optimisation baseline of Appendix B (NBO).

PSS gains θ = (K_1 … K_N) of the fixed-structure PSS K_i·sTw/(1 + sTw)·(1 + sT1)/(1 + sT2)
(Section 5.2) minimise the weighted squared deviations after the base-case fault,

    J(θ) = Σ_i ∫_{t0}^{tf} ( w1 (Pg_i − Pg_i0)² + w2 (Vt_i − Vt_i0)² + w3 (Efd_i − Efd_i0)² ) dt,

subject to bounds on each gain and the gain-norm bound ‖θ‖² ≤ κ_L κ_Q² of Table 5.1,
by a gradient-based optimiser (SLSQP) whose gradient comes from forward differences of
independent fault simulations run in parallel processes.

Defaults (documented choices where Appendix B is silent): start θ0 = 1 for every
machine; weights w1 = 1 (Pg in system-base pu), w2 = 10, w3 = 0.1 (Efd in machine-base
pu, larger swings); window t0 = fault time to tf = 20 s (the last 10 s of the 30 s
plots add little once the swing has decayed and cost as much again); gain bounds
[−10, 10] (a negative gain is a PSS with its output reversed, which the phase
lag of a slow DC exciter can call for); finite-difference step 0.2.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import minimize

from pssynth.assess.design import Design
from pssynth.errors import ConvergenceError, PssynthError
from pssynth.powersys import Fault, simulate, solve_power_flow
from pssynth.powersys.case import Case
from pssynth.powersys.models.pss import PssController


@dataclass(frozen=True)
class NboSettings:
    """Settings of the NBO baseline (see the module notes for the defaults)."""

    tw_s: float = 1.4
    t1_s: float = 0.154
    t2_s: float = 0.033
    weights: tuple[float, float, float] = (1.0, 10.0, 0.1)
    start: float | tuple[float, ...] = 1.0
    gain_bounds: tuple[float, float] = (-10.0, 10.0)
    gain_norm_sq_max: float | None = 100.0
    t_end_s: float = 20.0
    step_s: float = 0.01
    fd_step: float = 0.2
    max_iter: int = 30
    ftol: float = 1e-4
    workers: int = 2


def _controllers(gains: Sequence[float], gens: Sequence[str], s: NboSettings):
    return {g: PssController.lead_lag(tw_s=s.tw_s, k=float(k), t1_s=s.t1_s, t2_s=s.t2_s)
            for g, k in zip(gens, gains)}


def nbo_cost(case: Case, gains: Sequence[float], settings: NboSettings,
             fault: Fault | None = None) -> float:
    """J(θ) of Appendix B for one gain vector (one fault simulation).

    Returns ``inf`` when the simulation fails (an unstable or diverging trajectory is
    the worst possible point, not an error of the optimiser).
    """
    pf = solve_power_flow(case)
    gens = [g.name for g in case.generators if g.in_service]
    f = fault or _standard_fault(case)
    try:
        tr = simulate(case, pf, events=[f], t_end_s=settings.t_end_s, step_s=settings.step_s,
                      pss=_controllers(gains, gens, settings))
    except ConvergenceError:
        return float("inf")
    t = tr.t_s
    mask = t >= f.t_on_s
    w1, w2, w3 = settings.weights
    total = 0.0
    for g in gens:
        for w, q in ((w1, "Pg"), (w2, "Vt"), (w3, "Efd")):
            d = tr.delta_of(f"{g}.{q}")[mask]
            total += w * float(np.trapezoid(d * d, t[mask]))
    return total if np.isfinite(total) else float("inf")


def _standard_fault(case: Case) -> Fault:
    st = case.study
    if st.fault_bus is None:
        raise PssynthError(f"case {case.name!r} has no standard fault (study.fault_bus); "
                           "give the NBO a fault")
    return Fault(bus=st.fault_bus, t_on_s=st.fault_t_s, duration_s=st.fault_duration_s)


def _eval(args):
    case, gains, settings, fault = args
    return nbo_cost(case, gains, settings, fault)


@dataclass(frozen=True)
class NboResult:
    """The NBO design: gains, cost history and the optimiser's verdict."""

    gains: tuple[float, ...]
    cost: float
    cost_start: float
    success: bool
    message: str
    iterations: int
    simulations: int
    log: tuple[dict, ...] = field(default=())
    wall_s: float = 0.0


def nbo_design(case: Case, *, settings: NboSettings | None = None, fault: Fault | None = None,
               progress: Callable[[dict], None] | None = None) -> tuple[Design, NboResult]:
    """Tune the PSS gains by nonlinear optimisation of the fault response (Appendix B).

    Parameters
    ----------
    case : Case
        The base operating point; its standard fault is used unless ``fault`` is given.
    settings : NboSettings, optional
    fault : Fault, optional
    progress : callable, optional
        Called with one log entry per optimiser iteration (iteration, cost, gains, time).

    Returns
    -------
    (Design, NboResult)
        The design (method ``nbo``) and the optimisation record.
    """
    s = settings or NboSettings()
    gens = [g.name for g in case.generators if g.in_service]
    N = len(gens)
    x0 = np.full(N, float(s.start)) if np.isscalar(s.start) else np.asarray(s.start, float)
    if x0.size != N:
        raise PssynthError(f"NBO start: expected {N} gains, got {x0.size}")
    lo, hi = s.gain_bounds
    f = fault or _standard_fault(case)
    t0 = time.perf_counter()
    cache: dict[tuple, float] = {}
    log: list[dict] = []
    nsim = [0]
    pool = ProcessPoolExecutor(max_workers=max(1, s.workers)) if s.workers > 1 else None

    def evaluate(points: list[np.ndarray]) -> list[float]:
        keys = [tuple(np.round(p, 12)) for p in points]
        todo = [k for k in dict.fromkeys(keys) if k not in cache]
        if todo:
            args = [(case, list(k), s, f) for k in todo]
            vals = list(pool.map(_eval, args)) if pool else [_eval(a) for a in args]
            nsim[0] += len(todo)
            cache.update(zip(todo, vals))
        return [cache[k] for k in keys]

    def fun_and_grad(x):
        h = s.fd_step
        pts = [x] + [np.clip(x + h * e, lo, hi) if x[i] + h <= hi else x - h * e
                     for i, e in enumerate(np.eye(N))]
        vals = evaluate(pts)
        J0 = vals[0]
        grad = np.zeros(N)
        for i in range(N):
            dx = pts[i + 1][i] - x[i]
            grad[i] = (vals[i + 1] - J0) / dx if dx != 0 else 0.0
        if not np.isfinite(J0):
            return 1e12, np.zeros(N)
        grad[~np.isfinite(grad)] = 0.0
        return J0, grad

    def callback(xk):
        J = evaluate([xk])[0]
        entry = {"iteration": len(log) + 1, "cost": J, "gains": [float(v) for v in xk],
                 "time_s": time.perf_counter() - t0}
        log.append(entry)
        if progress:
            progress(entry)

    cons = []
    if s.gain_norm_sq_max is not None:
        cons.append({"type": "ineq", "fun": lambda x: s.gain_norm_sq_max - x @ x,
                     "jac": lambda x: -2 * x})
    try:
        J_start = evaluate([x0])[0]
        res = minimize(fun_and_grad, x0, jac=True, method="SLSQP", bounds=[(lo, hi)] * N,
                       constraints=cons, callback=callback,
                       options={"maxiter": s.max_iter, "ftol": s.ftol})
    finally:
        if pool:
            pool.shutdown()
    gains = np.clip(res.x, lo, hi)
    J_end = evaluate([gains])[0]
    result = NboResult(gains=tuple(float(v) for v in gains), cost=J_end, cost_start=J_start,
                       success=bool(res.success) and J_end <= J_start, message=str(res.message),
                       iterations=int(res.nit), simulations=nsim[0], log=tuple(log),
                       wall_s=time.perf_counter() - t0)
    design = Design(method="nbo", case=case.name, controllers=_controllers(gains, gens, s),
                    parameters={g: {"K": float(k), "T1_s": s.t1_s, "T2_s": s.t2_s,
                                    "Tw_s": s.tw_s} for g, k in zip(gens, gains)},
                    certificate={"certified": None, "method": "none (nonlinear optimisation "
                                 "gives no certificate)", "cost": J_end,
                                 "cost_start": J_start},
                    settings={k: getattr(s, k) for k in s.__dataclass_fields__},
                    log=tuple(log), timings={"total_s": result.wall_s})
    return design, result
