"""Time-domain simulation, the driver: the implicit trapezoidal rule with Newton on the
whole DAE.

The method of PSS/E- and PSD-class tools (``docs/models.md``, "Time-domain integration").
This module runs a simulation (:func:`simulate` on a case, :func:`integrate` on any DAE
model; :class:`RunOptions`; the results and their quantities); the parts it drives live
beside it:

- :mod:`pssynth.powersys.integrator_step`, one step: each step solves
  x₁ − x₀ − h/2·(f(z₁) + f₀) = 0,  g(z₁) = 0  for z₁ = [x₁; y₁] by a simplified Newton
  iteration with the LU of [[I − h/2·fx, −h/2·fy], [gx, gy]] (LAPACK getrf for small
  systems, above it ``scipy.sparse.linalg.splu`` in the NumPy engine and a bordered block
  LU with a Schur complement on the network in the compiled one,
  :mod:`pssynth.powersys.compiled.lu`), reused from step to step while Newton contracts
  by 10 or better per update and refreshed when it does not; the Jacobian keeps one
  sparsity pattern per model, its constant part is assembled once and a refresh
  recomputes only the partials of the nonlinear terms
  (:class:`~pssynth.powersys.dae.DaeModel`'s plan). Newton starts from a quartic extrapolation of the last accepted
  points and stops when the update, or the error the contraction measured in recent
  steps implies, is below ``newton_tol``; fixed step by default (5 ms); optional step
  control from the difference between a quadratic predictor and the corrector (a local
  error estimate of the trapezoidal rule, with the error constant of the actual step
  sequence); the step grows at most 2× per step and not right after a rejection; steps
  in which a limit is hit or left are not judged by it (the kink is no truncation
  error); non-windup limits and output clamps: a limited variable that crosses its bound
  is held at the bound (its equation replaced by z = bound, the step repeated) and
  released when its unconstrained derivative points back inside; the status changes
  only between steps, so limits cannot chatter inside a Newton iteration;
- :mod:`pssynth.powersys.events`, events at exact times: the integrator steps to the
  event, applies it (:func:`~pssynth.powersys.events.apply_action`), re-solves the
  algebraic variables with the states fixed (Newton on g with gy; when that fails, a
  continuation from constant-impedance loads, here), and goes on;
- :mod:`pssynth.powersys.compiled`: the ordinary steps (no event, no limit hit or
  release, Newton converging) run in compiled code (``engine="auto"``) with the same
  predictor, Newton iteration, refresh policy and step control; everything else is done
  in Python, and ``engine="numpy"`` runs every step there;
- :mod:`pssynth.powersys.sim_diagnostics`: a Newton failure (after a Jacobian refresh
  and step halving) raises :class:`~pssynth.errors.ConvergenceError` naming the time,
  the equation and the device with the largest mismatch, and whether the network lost
  its solution; its ``partial`` is the trajectory up to the failure.
"""

from __future__ import annotations

import math
import time as _time
import warnings
import dataclasses
from dataclasses import dataclass
from typing import Callable, Iterable, Mapping

import numpy as np

from pssynth.errors import CaseDataError, ConvergenceError, OptionError, PssynthWarning
from pssynth.powersys import compiled as _compiled
from pssynth.powersys.case import Case
from pssynth.powersys.dae import DaeModel
from pssynth.powersys.events import STARTING_ACTIONS, NetworkState, apply_action, expand
from pssynth.powersys.initialize import initialize
from pssynth.powersys.integrator_step import (_CHUNK, _PREDICTOR_ORDER, _History,
                                              _Integrator, _NewtonFailure, _Stepping)
from pssynth.powersys.models import machine as mach_mod
from pssynth.powersys.models.pss import PssController
from pssynth.powersys.powerflow import PowerFlowResult
from pssynth.powersys.sim_diagnostics import _largest_mismatch, _loss_of_solution
from pssynth.powersys.trajectory import SYNC_LIMIT_DEG, Trajectory, synchronism


#: Longest simulated time accepted (s): one hour, far beyond an electromechanical study.
MAX_T_END_S = 3600.0
#: Smallest integration step accepted (s).
MIN_STEP_S = 1e-5
#: Most integration steps (stored samples) of one run, checked before it starts: about
#: 250 MB of trajectory for the two-area case.
MAX_STEPS = 200_000


def check_run_bounds(t_end_s, step_s, *, names: tuple[str, str] = ("t_end_s", "step_s"),
                     where: str = "simulate") -> int:
    """Check a run's length and step before it starts; return its number of steps.

    Parameters
    ----------
    t_end_s, step_s : float
        End time and integration step (s).
    names : tuple of str
        How the two are called in messages (e.g. ``("--t-end", "--step")`` in the CLI).
    where : str
        Prefix of the messages.

    Returns
    -------
    int
        ``ceil(t_end_s / step_s)``, at most :data:`MAX_STEPS`.

    Raises
    ------
    CaseDataError
        A value that is not a positive finite number, ``t_end_s`` above
        :data:`MAX_T_END_S`, ``step_s`` below :data:`MIN_STEP_S` or above ``t_end_s``, or
        more than :data:`MAX_STEPS` steps.
    """
    n_t, n_h = names
    for nm, val in ((n_t, t_end_s), (n_h, step_s)):
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val) \
                or val <= 0:
            raise OptionError(f"{where}: {nm}: expected a positive number of seconds, got "
                              f"{val!r}", field=nm, value=val)
    if t_end_s > MAX_T_END_S:
        raise OptionError(f"{where}: {n_t}: expected at most {MAX_T_END_S:g} s, got "
                          f"{t_end_s:g} s; an electromechanical study needs seconds to "
                          f"minutes (e.g. 30)", field=n_t, value=t_end_s)
    if step_s < MIN_STEP_S:
        raise OptionError(f"{where}: {n_h}: expected at least {MIN_STEP_S:g} s, got "
                          f"{step_s:g} s; the default 0.005 s resolves the "
                          "electromechanical dynamics", field=n_h, value=step_s)
    if step_s > t_end_s:
        raise OptionError(f"{where}: {n_h} = {step_s:g} s exceeds {n_t} = {t_end_s:g} s; "
                          f"give a step below the end time", field=n_h, value=step_s)
    steps = math.ceil(t_end_s / step_s - 1e-9)
    if steps > MAX_STEPS:
        raise OptionError(f"{where}: {n_t} = {t_end_s:g} s with {n_h} = {step_s:g} s is "
                          f"{steps} steps, more than the limit of {MAX_STEPS}; shorten "
                          f"{n_t} or take a larger {n_h} (at least "
                          f"{t_end_s / MAX_STEPS:.3g} s)", field=n_h, value=step_s)
    return steps


def _choose_engine(engine: str, model) -> bool:
    """Whether the compiled engine runs (see :func:`integrate`)."""
    if engine not in _compiled.ENGINES:
        raise OptionError(f"simulate: engine must be one of {list(_compiled.ENGINES)}, got "
                          f"{engine!r}", field="engine", value=engine)
    if engine == "numpy":
        return False
    why = None
    if not _compiled.available():
        why = f"numba does not import ({_compiled.NUMBA_ERROR}); reinstall pssynth"
    elif getattr(model, "plan", None) is None:
        why = "the model has no evaluation plan (not an assembled DaeModel)"
    else:
        from pssynth.powersys.compiled.plan import compiled_plan
        if compiled_plan(model) is None:
            kinds = sorted({b.kernel.model for b in model.blocks})
            why = (f"a kernel among {kinds} has a nonlinear remainder but no compiled twin "
                   "(pssynth.powersys.compiled.twins.TWINS)")
    if why is None:
        return True
    if engine == "compiled":
        raise OptionError(f"simulate: engine 'compiled' cannot run: {why}; use "
                          "engine='auto' or 'numpy'", field="engine", value=engine)
    return False


def _continuation_from_impedance_loads(integ: _Integrator, model, z: np.ndarray,
                                       max_it: int
                                       ) -> tuple[np.ndarray | None, float, str | None]:
    """The algebraic variables after an event, by continuation in the load characteristic.

    Used when Newton from the point before the event fails: with the states fixed, the
    network equations with constant-impedance loads (their admittance at that point) are
    nearly linear and solve from anywhere; the loads are then blended into their own
    characteristic in steps of ``lam`` (halved on failure), each solved from the last.
    This follows the solution connected to the impedance loads, e.g. the low-voltage
    solution of a bolted fault that constant-power loads (above their threshold) hide
    behind a fold of the characteristic.

    Returns
    -------
    z, lam, fold : ndarray or None, float, str or None
        The solution (None when the continuation does not reach ``lam = 1``, or the model
        has no loads to blend), the last ``lam`` solved (−1: not even the impedance
        loads) and, when it stopped short, the description of a nearly singular network
        Jacobian at the last solution (a fold), if it is one.
    """
    blend = getattr(model, "with_load_homotopy", None)
    if blend is None:
        return None, -1.0, None
    nx, n = integ.nx, integ.n
    w = integ.w.copy()
    w[:n] = z
    zz, x0, f0 = z.copy(), z[:nx].copy(), np.zeros(nx)
    done, lam, dlam = None, 0.0, 0.25
    try:
        while True:
            integ.model = blend(w, lam) if lam < 1.0 else model
            try:
                integ.refresh(zz, 0.0)
                zz, _ = integ.newton(zz, x0, f0, 0.0, max_it=max_it)
            except _NewtonFailure:
                if done is None:
                    return None, -1.0, None
                if dlam < 1.0 / 64.0:
                    w_done = w.copy()
                    w_done[:n] = z_done
                    m_done = blend(w, done)
                    return None, done, _loss_of_solution(m_done, w_done, m_done, w)
                dlam *= 0.5
                lam = done + dlam
                continue
            if lam >= 1.0:
                return zz, 1.0, None
            z_done = zz
            done, lam = lam, min(1.0, lam + dlam)
    finally:
        integ.model = model


@dataclass(frozen=True)
class RunOptions:
    """How a run is integrated: the keywords of :func:`simulate` and :func:`integrate`
    that reach the integrator (each can be given as a keyword or in one of these)."""

    t_end_s: float = 30.0
    step_s: float = 0.005
    step_control: bool = False
    max_step_s: float | None = None
    rtol: float = 1e-4
    atol: float = 1e-6
    newton_tol: float = 1e-8
    max_newton: int = 12
    engine: str = "auto"


_RUN_FIELDS = frozenset(f.name for f in dataclasses.fields(RunOptions))


def _run_options(options: RunOptions | None, run: Mapping, where: str) -> RunOptions:
    """``options`` (default :class:`RunOptions`) with the keywords ``run`` replaced."""
    unknown = sorted(set(run) - _RUN_FIELDS)
    if unknown:
        raise TypeError(f"{where}() got an unexpected keyword argument {unknown[0]!r}")
    if options is not None and not isinstance(options, RunOptions):
        raise OptionError(f"{where}: options: expected a RunOptions, got "
                          f"{type(options).__name__}", field="options", value=options)
    return dataclasses.replace(options or RunOptions(), **run)


def simulate(case: Case, pf: PowerFlowResult, *, events: Iterable = (),
             pss: Mapping[str, PssController | None] | None = None,
             init_tol: float = 1e-8, progress: Callable[[float], None] | None = None,
             sync_limit_deg: float = SYNC_LIMIT_DEG, options: RunOptions | None = None,
             **run) -> Trajectory:
    """Simulate ``case`` from the equilibrium at ``pf`` through ``events``.

    The integrator's keywords (``t_end_s`` … ``engine`` below) are the fields of
    :class:`RunOptions`; give them as keywords, or as ``options=RunOptions(...)``
    (keywords then override its fields).

    Parameters
    ----------
    case : Case
    pf : PowerFlowResult
        Converged power flow of ``case`` (the initial operating point).
    events : iterable of Fault, BranchTrip, LoadStep, GeneratorTrip
    t_end_s : float
        End time (s).
    step_s : float
        Integration step (s); with ``step_control`` the first step.
    pss : mapping of generator name to PssController or None, optional
        Controllers in the PSS slots, overriding the case's (``None`` empties a slot);
        e.g. ``pss={"G1": PssController.lead_lag(tw_s=1.4, k=5, t1_s=0.154, t2_s=0.033)}``.
    step_control : bool
        Vary the step from a local error estimate (``rtol``, ``atol`` on the states), up to
        ``max_step_s`` (default 10·``step_s``).
    newton_tol : float
        Newton stops when the largest update is below this (pu).
    max_newton : int
        Newton iterations per step before the step is halved.
    init_tol : float
        Largest admissible residual of the initial equilibrium.
    progress : callable, optional
        Called with the simulated time as the run advances (after every step taken in
        Python, after every block of up to 400 steps taken in compiled code).
    engine : {"auto", "compiled", "numpy"}
        ``"auto"`` (default) runs the ordinary fixed steps in compiled code
        (:mod:`pssynth.powersys.compiled`, numba) where it can, ``"compiled"`` requires
        it, ``"numpy"`` is the pure NumPy reference. Both give the same trajectory to
        the Newton tolerance; ``stats["engine"]`` says which ran.
    sync_limit_deg : float
        Loss of synchronism: a rotor angle more than this (degrees, default 180) from the
        centre of inertia, or a pole slip (:func:`pssynth.powersys.trajectory.synchronism`).
        The run goes on to ``t_end_s``; the verdict is ``stats["synchronism"]`` and
        :attr:`Trajectory.lost_synchronism`.

    options : RunOptions, optional
        The integrator's keywords above as one value (keywords given beside it win).

    Returns
    -------
    Trajectory

    Raises
    ------
    CaseDataError
        An event that starts after ``t_end_s``; bad events or options (``t_end_s`` above
        :data:`MAX_T_END_S`, ``step_s`` below :data:`MIN_STEP_S`, more than
        :data:`MAX_STEPS` steps: see :func:`check_run_bounds`), or an operating point that
        violates a control limit.
    ConvergenceError
        Newton failed; the message names time, equation and device; ``partial`` holds
        the trajectory up to the failure.

    Warns
    -----
    PssynthWarning
        A fault cleared after ``t_end_s`` (the run ends with the fault on); the messages
        are also in ``stats["warnings"]``.

    Examples
    --------
    >>> from pssynth import cases
    >>> from pssynth.powersys import solve_power_flow, Fault
    >>> c = cases.load("two-area")
    >>> tr = simulate(c, solve_power_flow(c), events=[Fault(6, 1.0, 0.15)], t_end_s=2.0)
    >>> float(tr.t_s[-1])
    2.0
    """
    opts = _run_options(options, run, "simulate")
    t_end_s = opts.t_end_s
    check_run_bounds(t_end_s, opts.step_s)
    synchronism([], {}, {}, limit_deg=sync_limit_deg)       # a valid limit, before the run
    all_actions = expand(events, case)
    late = [a for a in all_actions if a.kind in STARTING_ACTIONS and a.t_s > t_end_s]
    if late:
        raise CaseDataError(f"simulate: event '{late[0].label}' at {late[0].t_s:g} s is after "
                            f"the end t_end_s = {t_end_s:g} s and would never happen; expected "
                            f"event times in [0, {t_end_s:g}] s; move the event or lengthen "
                            "the run", field="events", value=late[0].t_s)
    actions = [a for a in all_actions if a.t_s <= t_end_s]
    uncleared = [a for a in all_actions if a.kind == "fault_off" and a.t_s > t_end_s]
    notes = [f"{a.label.replace(' cleared', '')} is cleared at {a.t_s:g} s, after the end "
             f"t_end_s = {t_end_s:g} s: the run ends with the fault on; lengthen the run or "
             "shorten the fault" for a in uncleared]
    for note in notes:
        warnings.warn(note, PssynthWarning, stacklevel=2)
    eq = initialize(case, pf, pss=pss, tol=init_tol)
    network = NetworkState.of(case)
    n = eq.model.n
    try:
        raw = integrate(eq.model, eq.w0, actions=actions,
                        apply=lambda m, a, w: apply_action(m, network, a, case, w),
                        progress=progress, label=case.name, options=opts)
    except ConvergenceError as exc:
        raw = exc.partial
        tr = _trajectory(case, raw.t_s, raw.z, eq.w0[n:], raw.segments, raw.log,
                         dict(raw.stats, init_f_max=eq.f_max, init_g_max=eq.g_max),
                         status="failed", sync_limit_deg=sync_limit_deg)
        raise ConvergenceError(str(exc), partial=tr, **exc.details) from None
    stats = dict(raw.stats, init_f_max=eq.f_max, init_g_max=eq.g_max, warnings=notes)
    return _trajectory(case, raw.t_s, raw.z, eq.w0[n:], raw.segments, raw.log, stats,
                       sync_limit_deg=sync_limit_deg)


@dataclass(frozen=True)
class RawSolution:
    """Integrator output before post-processing: times, z = [x; y] rows, model segments."""

    t_s: np.ndarray
    z: np.ndarray
    segments: tuple
    log: tuple
    stats: Mapping


def integrate(model, w0: np.ndarray, *, actions=(), apply: Callable | None = None,
              progress: Callable[[float], None] | None = None, label: str = "model",
              options: RunOptions | None = None, **run) -> RawSolution:
    """Integrate a DAE model from the consistent point ``w0`` (the engine of :func:`simulate`).

    The integrator's settings are the fields of :class:`RunOptions` (``t_end_s``,
    ``step_s``, ``step_control``, ``max_step_s``, ``rtol``, ``atol``, ``newton_tol``,
    ``max_newton``, ``engine``), as keywords or ``options`` (keywords override it).

    ``model`` needs ``n``, ``nx``, ``names``, ``owner(k)``, ``residual(w)``,
    ``jacobian(w)`` and ``limit_idx``, ``limit_lo``, ``limit_hi`` (a
    :class:`~pssynth.powersys.dae.DaeModel` has them); ``apply(model, action, w)`` returns the
    model after an action taken at the point ``w``. Inputs (``w0[n:]``) are held constant.

    ``engine``: ``"auto"`` runs the ordinary fixed steps in compiled code
    (:mod:`pssynth.powersys.compiled`) when numba imports and the model has
    compiled twins for its kernels, ``"compiled"`` requires that, ``"numpy"`` never uses it.

    Raises
    ------
    ConvergenceError
        With ``partial`` a :class:`RawSolution` up to the failure.
    OptionError
        An unknown ``engine``, or ``"compiled"`` where it cannot run.
    """
    opts = _run_options(options, run, "integrate")
    return _Run(model, w0, opts, actions=actions, apply=apply, progress=progress,
                label=label).solve()


class _Run(_Stepping):
    """One integration (:func:`integrate`): its state and its phases, the events due at
    a time, a chunk of ordinary steps in compiled code, one step in Python."""

    def __init__(self, model, w0, opts: RunOptions, *, actions, apply, progress, label):
        self.wall0 = _time.perf_counter()
        self.actions = list(actions)
        self.apply = apply
        self.t_end_s, self.step_s = opts.t_end_s, opts.step_s
        step_s = opts.step_s
        self.step_control = opts.step_control
        self.rtol, self.atol = opts.rtol, opts.atol
        self.max_newton = opts.max_newton
        self.progress = progress
        self.label = label
        use_compiled = _choose_engine(opts.engine, model)
        self.integ = integ = _Integrator(model, w0, tol=opts.newton_tol,
                                         max_newton=opts.max_newton, compiled=use_compiled)
        self.fast = use_compiled
        self.python_next = False
        self.h_max = float(opts.max_step_s) if opts.max_step_s is not None else 10.0 * step_s
        self.h_min = step_s / 64.0
        self.model = model
        n = model.n
        self.n, self.nx = n, model.nx
        self.z = np.array(w0[:n], dtype=float)
        F = integ.F(self.z)
        self.f = integ.derivative(F)
        integ.d_last = integ.release_candidates(F)[1]
        self.t = 0.0
        self.ts: list[float] = [0.0]
        self.zs: list[np.ndarray] = [self.z.copy()]
        self.segments: list[tuple[int, DaeModel]] = [(0, model)]
        self.log: list[str] = []
        self.hist = _History(0.0, self.z, _PREDICTOR_ORDER + 1)
        integ.refresh(self.z, step_s)
        self.h = step_s
        self.ai = 0
        self.t_resume: float | None = None
        self.engine_used = "compiled" if use_compiled else "numpy"
        self.model0, self.w_start = model, np.array(w0, dtype=float)

    def solution(self) -> RawSolution:
        """The samples so far (the result, or a failure's ``partial``)."""
        return RawSolution(np.array(self.ts), np.array(self.zs), tuple(self.segments),
                           tuple(self.log),
                           dict(self.integ.stats, wall_time_s=_time.perf_counter()
                                - self.wall0, step_s=self.step_s, engine=self.engine_used))

    def fail(self, t_fail: float, R: np.ndarray, what: str, diagnose: bool = True
             ) -> ConvergenceError:
        integ = self.integ
        eqn, dev, mag = _largest_mismatch(integ.model, R)
        w_last = integ.w.copy()
        w_last[:self.n] = self.z
        fold = (_loss_of_solution(integ.model, w_last, self.model0, self.w_start)
                if diagnose else None)
        if not diagnose:     # the caller established the loss of equilibrium
            fold = "raise the loads' threshold voltage v_threshold_pu"
        hint = fold if fold is not None else (
            "try a smaller step_s, check the disturbance (a fault too long, a system that "
            "loses synchronism) or the data")
        return ConvergenceError(
            f"simulation of {self.label!r}: {what} at t = {t_fail:.6g} s; largest mismatch "
            f"{mag:.3g} in equation {eqn!r} (device {dev!r}); {hint}",
            partial=self.solution(), t_s=t_fail, equation=eqn, device=dev,
            loss_of_equilibrium=fold is not None)

    def solve(self) -> RawSolution:
        actions, integ = self.actions, self.integ
        max_samples = MAX_STEPS + 2 * len(actions) + _CHUNK + 2
        while self.t < self.t_end_s - 1e-12:
            if len(self.ts) > max_samples:
                raise ConvergenceError(
                    f"simulation of {self.label!r}: more than {MAX_STEPS} steps before t = "
                    f"{self.t_end_s:g} s (reached t = {self.t:.6g} s, the step shrank to "
                    f"{self.h:.3g} s); take a larger step_s or a looser rtol, or check the "
                    "disturbance", partial=self.solution(), t_s=self.t)
            while self.ai < len(actions) and actions[self.ai].t_s <= self.t + 1e-9:
                self._events()
            t_next_event = actions[self.ai].t_s if self.ai < len(actions) else math.inf
            if (self.fast and integ.cp is not None and self.t_resume is None
                    and not self.python_next):
                self._compiled_steps(t_next_event)
                continue
            self.python_next = False
            self._python_step(t_next_event)
        return self.solution()

    # ------------------------------------------------------------------ events
    def _events(self) -> None:
        """Take every action due at the next action time, then re-solve the network."""
        actions, integ, n, nx = self.actions, self.integ, self.n, self.nx
        batch_t = actions[self.ai].t_s
        while self.ai < len(actions) and actions[self.ai].t_s <= batch_t + 1e-9:
            a = actions[self.ai]
            integ.w[:n] = self.z
            if a.kind == "input_step":
                # inputs live in w beyond the unknowns; the step changes them from now on
                integ.w[self.model.index[a.target]] += a.value
            else:
                self.model = self.apply(self.model, a, integ.w.copy())
            self.log.append(f"{a.t_s:.6g} s: {a.label}")
            self.ai += 1
        model, z, t = self.model, self.z, self.t
        integ.model = model
        integ.refresh(z, 0.0)
        try:
            z, F = integ.newton(z, z[:nx].copy(), np.zeros(nx), 0.0,
                                max_it=4 * self.max_newton)
        except _NewtonFailure as exc:
            z_c, lam, fold = _continuation_from_impedance_loads(integ, model, z,
                                                                4 * self.max_newton)
            if z_c is None:
                if fold is not None:
                    raise self.fail(t, exc.residual, "no network solution after the event: "
                                    "the continuation from constant-impedance loads ends at "
                                    f"{lam:.3g} of the loads' own characteristic, where "
                                    f"{fold}", diagnose=False) from None
                raise self.fail(t, exc.residual, "re-solving the network after an event "
                                "failed") from None
            z = z_c
            integ.stats["event_continuations"] += 1
        self.z = z
        F = integ.F(z)
        # a clamped variable whose motion turns inward at the event leaves its limit now
        integ.limit_releases(F)
        self.f = integ.derivative(F)
        integ.d_last = integ.release_candidates(F)[1]
        self.ts.append(t)
        self.zs.append(z.copy())
        self.segments.append((len(self.ts) - 1, model))
        self.hist.reset(t, z)
        integ.refresh(z, self.step_s)
        self.h = self.step_s if not self.step_control else min(self.h, self.step_s)

def generator_quantities(model: DaeModel, W: np.ndarray) -> dict[str, np.ndarray]:
    """Per generator ``Pg``, ``Qg``, ``Vt``, ``Efd``, ``omega``, ``delta`` over rows of W."""
    out: dict[str, np.ndarray] = {}
    for b in model.blocks:
        if b.family != "machine":
            continue
        v = b.values(W)
        tq = mach_mod.terminal_quantities(b.kernel.model, b.params, v)
        for j, g in enumerate(b.labels):
            out[f"{g}.Pg"] = tq["pg"][..., j]
            out[f"{g}.Qg"] = tq["qg"][..., j]
            out[f"{g}.omega"] = v["omega"][..., j]
            out[f"{g}.delta"] = v["delta"][..., j]
            out[f"{g}.Vt"] = tq["vt"][..., j]
            out[f"{g}.Efd"] = v["efd"][..., j]
    return out


def network_quantities(model: DaeModel, W: np.ndarray) -> dict[str, np.ndarray]:
    """Bus voltages, load powers, losses and totals (system base) over rows of W."""
    case = model.case
    V = W[:, model.bus_vr] + 1j * W[:, model.bus_vi]
    out: dict[str, np.ndarray] = {}
    for k, b in enumerate(case.buses):
        out[f"bus{b.number}.v"] = np.abs(V[:, k])
        out[f"bus{b.number}.va"] = np.angle(V[:, k])
    p_load = np.zeros(W.shape[0])
    for b in model.blocks:
        if b.family != "load":
            continue
        v = b.values(W)
        ir, ii = b.kernel.current(v, b.params)
        s = (v["v_re"] + 1j * v["v_im"]) * np.conj(ir + 1j * ii)
        for j, nm in enumerate(b.labels):
            out[f"{nm}.P"] = s[:, j].real
            out[f"{nm}.Q"] = s[:, j].imag
        p_load = p_load + s.real.sum(axis=1)
    i_net = (model.y_net @ V.T).T
    out["losses"] = np.sum(V * np.conj(i_net), axis=1).real
    out["p_load_total"] = p_load
    return out


def _trajectory(case: Case, t: np.ndarray, Z: np.ndarray, u: np.ndarray, segments, log,
                stats, status: str = "completed",
                sync_limit_deg: float = SYNC_LIMIT_DEG) -> Trajectory:
    model0 = segments[0][1]
    W = np.hstack([Z, np.broadcast_to(u, (Z.shape[0], u.size))]) if Z.size else \
        np.zeros((0, len(model0.names)))
    quantities: dict[str, list[np.ndarray]] = {}
    bounds = [s[0] for s in segments] + [len(t)]
    for (i0, m), i1 in zip(segments, bounds[1:]):
        if i1 <= i0:
            continue
        part = generator_quantities(m, W[i0:i1])
        part.update(network_quantities(m, W[i0:i1]))
        for k, v in part.items():
            quantities.setdefault(k, []).append(np.asarray(v))
    q = {k: np.concatenate(v) for k, v in quantities.items()}
    if q:
        q["p_gen_total"] = sum(q[f"{g}.Pg"] for g in model0.generators)
        tripped = {a.split(": ", 1)[1].removesuffix(" tripped") for a in log
                   if a.endswith(" tripped")}
        weights = {g: float(case.generator(g).machine.params.get("h_s", 0.0))
                   * float(case.generator(g).mva_base)
                   for g in model0.generators if g not in tripped}
        stats = dict(stats, synchronism=synchronism(
            t, {g: q[f"{g}.delta"] for g in model0.generators if f"{g}.delta" in q},
            weights, limit_deg=sync_limit_deg))
    return Trajectory(case_name=case.name, t_s=t, w=W, names=model0.names, nx=model0.nx,
                      ny=model0.ny, generators=model0.generators, quantities=q,
                      events=tuple(log), stats=stats, status=status,
                      base_mva=float(case.base_mva),
                      generator_mva={g: float(case.generator(g).mva_base)
                                     for g in model0.generators})
