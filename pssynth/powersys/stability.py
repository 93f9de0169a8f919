"""Transient stability: the critical clearing time of a fault, by bisection on simulations.

A fault of duration τ at a bus is *withstood* when the simulation to ``post_clear_s``
after its clearing keeps the machines in synchronism (no rotor angle farther than
``sync_limit_deg`` from the centre of inertia, no pole slip; see
:func:`pssynth.powersys.trajectory.synchronism`). The critical clearing time (CCT) is the
longest duration withstood: :func:`critical_clearing_time` brackets it between a duration
withstood and one that is not, then halves the bracket until it is narrower than
``tol_s``. A simulation that fails (no Newton convergence, usually a voltage collapse
during a long fault) counts as not withstood and is listed as such.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from pssynth.errors import CaseDataError, ConvergenceError, OptionError, PssynthWarning
from pssynth.powersys.case import Case
from pssynth.powersys.events import Fault
from pssynth.powersys.powerflow import PowerFlowResult, solve_power_flow
from pssynth.powersys.simulation import simulate
from pssynth.powersys.trajectory import SYNC_LIMIT_DEG


@dataclass(frozen=True)
class CctResult:
    """The critical clearing time of a fault, as a bracket.

    Attributes
    ----------
    bus : int
        The faulted bus.
    stable_s : float
        The longest fault duration simulated that is withstood (s); the CCT is at least
        this.
    unstable_s : float or None
        The shortest duration simulated that is not (s); the CCT is below it. ``None``
        when even ``max_s`` is withstood.
    runs : tuple of dict
        Every simulation: ``duration_s``, ``stable``, ``reason``,
        ``max_coi_deviation_deg``, in the order run.
    settings : dict
        ``t_on_s``, ``post_clear_s``, ``step_s``, ``tol_s``, ``sync_limit_deg``,
        ``z_pu``, ``max_s``.
    """

    bus: int
    stable_s: float
    unstable_s: float | None
    runs: tuple[Mapping[str, Any], ...] = ()
    settings: Mapping[str, Any] = field(default_factory=dict)

    @property
    def cct_s(self) -> float:
        """The CCT estimate (s): the middle of the bracket (``stable_s`` if unbounded)."""
        if self.unstable_s is None:
            return self.stable_s
        return 0.5 * (self.stable_s + self.unstable_s)

    def to_dict(self) -> dict[str, Any]:
        return {"bus": self.bus, "stable_s": self.stable_s, "unstable_s": self.unstable_s,
                "cct_s": self.cct_s, "runs": [dict(r) for r in self.runs],
                "settings": dict(self.settings)}


def _positive(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or value <= 0:
        raise OptionError(f"critical_clearing_time: {name}: expected a positive number "
                          f"of seconds, got {value!r}", field=name, value=value)
    return float(value)


def fault_withstood(case: Case, pf: PowerFlowResult, bus: int, duration_s: float, *,
                    t_on_s: float = 1.0, post_clear_s: float = 4.0, step_s: float = 0.005,
                    z_pu: complex = 0.0, pss=None,
                    sync_limit_deg: float = SYNC_LIMIT_DEG) -> dict[str, Any]:
    """Simulate one fault and say whether the machines stay in synchronism.

    Parameters
    ----------
    case, pf : Case, PowerFlowResult
    bus : int
        Faulted bus.
    duration_s : float
        Fault duration (s), > 0.
    t_on_s, post_clear_s, step_s : float
        Fault time, simulated time after the clearing, integration step (s).
    z_pu : complex
        Fault impedance (0: bolted).
    pss : mapping, optional
        PSS slot contents, as in :func:`~pssynth.powersys.simulate`.
    sync_limit_deg : float
        The limit of the angle from the centre of inertia (degrees).

    Returns
    -------
    dict
        ``duration_s``, ``stable`` (bool), ``reason`` (why not, else empty),
        ``max_coi_deviation_deg`` (NaN for a failed run).
    """
    t_end = t_on_s + duration_s + post_clear_s
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PssynthWarning)
            tr = simulate(case, pf, events=[Fault(bus=bus, t_on_s=t_on_s,
                                                  duration_s=duration_s, z_pu=z_pu)],
                          t_end_s=t_end, step_s=step_s, pss=pss,
                          sync_limit_deg=sync_limit_deg)
    except ConvergenceError as exc:
        return {"duration_s": duration_s, "stable": False,
                "reason": f"simulation failed: {' '.join(str(exc).split())[:160]}",
                "max_coi_deviation_deg": math.nan}
    s = tr.stats["synchronism"]
    return {"duration_s": duration_s, "stable": not s["lost"], "reason": s["reason"],
            "max_coi_deviation_deg": s["max_coi_deviation_deg"]}


@dataclass(frozen=True)
class CctOptions:
    """The bisection settings of :func:`critical_clearing_time` (every field also
    accepted by keyword).

    Attributes
    ----------
    t_on_s : float
        Fault time (s).
    post_clear_s : float
        Simulated time after the clearing (s); 4 s shows the first swings, where a
        two-area system that loses synchronism does so.
    step_s : float
        Integration step (s).
    tol_s : float
        Width of the final bracket (s), e.g. 0.005.
    min_s, max_s : float
        The shortest and longest fault durations tried (s). ``min_s`` must be withstood
        (else :class:`CaseDataError`: the operating point cannot take even that fault).
    z_pu : complex
        Fault impedance (0: bolted).
    sync_limit_deg : float
        The limit of the angle from the centre of inertia (degrees).
    """

    t_on_s: float = 1.0
    post_clear_s: float = 4.0
    step_s: float = 0.005
    tol_s: float = 0.005
    min_s: float = 0.01
    max_s: float = 2.0
    z_pu: complex = 0.0
    sync_limit_deg: float = SYNC_LIMIT_DEG

    def replaced(self, overrides: Mapping[str, Any]) -> "CctOptions":
        """These options with the named fields replaced; an unknown name is refused."""
        from pssynth.options import with_overrides
        return with_overrides(CctOptions, self, dict(overrides), "critical_clearing_time")

    def check(self) -> None:
        """Refuse a non-positive time or ``min_s >= max_s`` (:class:`OptionError`)."""
        for name in ("t_on_s", "post_clear_s", "step_s", "tol_s", "min_s", "max_s"):
            _positive(getattr(self, name), name)
        if self.min_s >= self.max_s:
            raise OptionError(f"critical_clearing_time: expected min_s < max_s, got "
                              f"{self.min_s} >= {self.max_s}", field="min_s",
                              value=self.min_s)

    def settings(self) -> dict[str, Any]:
        """The ``CctResult.settings`` record."""
        return dict(t_on_s=self.t_on_s, post_clear_s=self.post_clear_s,
                    step_s=self.step_s, tol_s=self.tol_s,
                    sync_limit_deg=self.sync_limit_deg, z_pu=str(complex(self.z_pu)),
                    max_s=self.max_s)


def critical_clearing_time(case: Case, bus: int, options: CctOptions | None = None, *,
                           pf: PowerFlowResult | None = None, pss=None,
                           progress: Callable[[dict], None] | None = None,
                           **overrides) -> CctResult:
    """The critical clearing time of a three-phase fault at ``bus``, by bisection.

    Parameters
    ----------
    case : Case
    bus : int
        Faulted bus.
    options : CctOptions, optional
        The bisection settings (default ``CctOptions()``).
    pf : PowerFlowResult, optional
        Power flow of ``case`` (solved if not given).
    pss : mapping, optional
        PSS slot contents, as in :func:`~pssynth.powersys.simulate`.
    progress : callable, optional
        Called with each run's dict (see :func:`fault_withstood`).
    **overrides
        Any field of :class:`CctOptions` by name (``tol_s=0.01``, ``max_s=1.0``),
        replacing the value of ``options``.

    Returns
    -------
    CctResult
        ``stable_s <= CCT < unstable_s`` with ``unstable_s - stable_s <= tol_s`` (or
        ``unstable_s`` None when ``max_s`` is withstood).

    Raises
    ------
    OptionError
        A non-positive time, ``min_s >= max_s``, an unknown option.
    CaseDataError
        An unknown bus, or a system that does not withstand even ``min_s``.
    """
    o = (options if options is not None else CctOptions()).replaced(overrides)
    o.check()
    if bus not in {b.number for b in case.buses}:
        raise CaseDataError(f"critical_clearing_time: bus: unknown bus {bus!r}; buses are "
                            f"{sorted(b.number for b in case.buses)}", field="bus",
                            value=bus)
    pf = pf if pf is not None else solve_power_flow(case)
    runs: list[dict] = []

    def run(tau: float) -> bool:
        r = fault_withstood(case, pf, bus, tau, t_on_s=o.t_on_s,
                            post_clear_s=o.post_clear_s, step_s=o.step_s, z_pu=o.z_pu,
                            pss=pss, sync_limit_deg=o.sync_limit_deg)
        runs.append(r)
        if progress is not None:
            progress(r)
        return r["stable"]

    if not run(o.min_s):
        raise CaseDataError(f"critical_clearing_time: a fault of only {o.min_s:g} s at bus "
                            f"{bus} is not withstood ({runs[-1]['reason']}); expected a "
                            "stable operating point; check the case or lower min_s",
                            field="min_s", value=o.min_s)
    lo, hi = _bisect(run, o.min_s, o.max_s, o.tol_s)
    return CctResult(bus=bus, stable_s=lo, unstable_s=hi, runs=tuple(runs),
                     settings=o.settings())


def _bisect(withstood: Callable[[float], bool], lo: float, hi: float,
            tol: float) -> tuple[float, float | None]:
    """The bracket (withstood, not withstood) of the CCT, ``lo`` withstood: (hi, None)
    when ``hi`` is withstood too, else halved until narrower than ``tol``."""
    if withstood(hi):
        return hi, None
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if withstood(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi
