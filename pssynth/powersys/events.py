"""Disturbance events of a simulation, applied at exact times.

Each event expands into one or two *actions* (a time and a change of the model); the
integrator steps exactly to every action time, applies the change and re-solves the
algebraic variables before going on (``docs/models.md``, "Time-domain integration").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp

from pssynth.errors import CaseDataError

if TYPE_CHECKING:
    from pssynth.powersys.case import Case
    from pssynth.powersys.dae import DaeModel

#: Kinds of the action that starts an event (the others end one: a clearing, a reclosure).
STARTING_ACTIONS = ("fault_on", "branch_open", "load_step", "gen_trip", "input_step")

#: Impedance used for a bolted fault (z_pu = 0): j·1e-6 pu on the system base. A purely
#: reactive value, so that the fault consumes no active power and the power balance of
#: the network stays exact.
BOLTED_Z_PU = 1e-6j


def _time(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value < 0.0:
        raise CaseDataError(f"{what}: expected a time >= 0 in seconds, got {value!r}",
                            field=what, value=value)
    return float(value)


@dataclass(frozen=True)
class Fault:
    """A three-phase fault (shunt impedance) at a bus.

    Parameters
    ----------
    bus : int
        Bus number.
    t_on_s : float
        Time the fault is applied.
    duration_s : float, optional
        Time until it is cleared, > 0 (give this or ``t_clear_s``; neither: a permanent
        fault, on to the end of the run).
    z_pu : complex
        Fault impedance on the system base; 0 (default) is a bolted fault, modelled as
        :data:`BOLTED_Z_PU`.
    t_clear_s : float, optional
        Absolute clearing time, instead of ``duration_s``.
    """

    bus: int
    t_on_s: float
    duration_s: float | None = None
    z_pu: complex = 0.0
    t_clear_s: float | None = None

    def __post_init__(self) -> None:
        _time(self.t_on_s, "Fault.t_on_s")
        if self.duration_s is not None and self.t_clear_s is not None:
            raise CaseDataError("Fault: give duration_s or t_clear_s, not both",
                                field="Fault.duration_s", value=self.duration_s)
        if self.duration_s is not None and _time(self.duration_s, "Fault.duration_s") <= 0.0:
            raise CaseDataError(f"Fault.duration_s: expected a duration > 0 s (a fault of no "
                                f"duration is no disturbance), got {self.duration_s!r}; give "
                                "e.g. 0.15, or no duration for a permanent fault",
                                field="Fault.duration_s", value=self.duration_s)
        if self.t_clear_s is not None and _time(self.t_clear_s, "Fault.t_clear_s") <= self.t_on_s:
            raise CaseDataError(f"Fault.t_clear_s: must be after t_on_s = {self.t_on_s}",
                                field="Fault.t_clear_s", value=self.t_clear_s)
        z = complex(self.z_pu)
        if not (math.isfinite(z.real) and math.isfinite(z.imag)):
            raise CaseDataError(f"Fault.z_pu: expected a finite impedance, got {self.z_pu!r}",
                                field="Fault.z_pu", value=self.z_pu)

    @property
    def clear_time_s(self) -> float | None:
        if self.t_clear_s is not None:
            return float(self.t_clear_s)
        if self.duration_s is not None:
            return self.t_on_s + self.duration_s
        return None

    @property
    def admittance_pu(self) -> complex:
        z = complex(self.z_pu)
        return 1.0 / (z if z != 0 else BOLTED_Z_PU)


@dataclass(frozen=True)
class BranchTrip:
    """A line or transformer opened at ``t_s`` (and closed again at ``reclose_t_s``)."""

    name: str
    t_s: float
    reclose_t_s: float | None = None

    def __post_init__(self) -> None:
        _time(self.t_s, "BranchTrip.t_s")
        if self.reclose_t_s is not None and _time(self.reclose_t_s, "BranchTrip.reclose_t_s") \
                <= self.t_s:
            raise CaseDataError("BranchTrip.reclose_t_s: must be after t_s",
                                field="BranchTrip.reclose_t_s", value=self.reclose_t_s)


@dataclass(frozen=True)
class LoadStep:
    """A step of a load's demand (MW, Mvar at its power-flow voltage), same ZIP shares."""

    load: str
    t_s: float
    dp_mw: float = 0.0
    dq_mvar: float = 0.0

    def __post_init__(self) -> None:
        _time(self.t_s, "LoadStep.t_s")
        for k in ("dp_mw", "dq_mvar"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise CaseDataError(f"LoadStep.{k}: expected a finite number, got {v!r}",
                                    field=f"LoadStep.{k}", value=v)


@dataclass(frozen=True)
class GeneratorTrip:
    """A generator's breaker opened at ``t_s``: its stator currents become zero and its
    exciter, governor and PSS go inert (their states and outputs hold the values they had
    at the trip)."""

    name: str
    t_s: float

    def __post_init__(self) -> None:
        _time(self.t_s, "GeneratorTrip.t_s")


@dataclass(frozen=True)
class InputStep:
    """A step of an external input at ``t_s``: ``name`` is ``G.vs`` (stabilizing signal at
    the exciter summing junction), ``G.vref``, ``G.pref`` or ``G.dtm`` (mechanical torque
    disturbance); ``value`` is added to it (pu)."""

    name: str
    t_s: float
    value: float

    def __post_init__(self) -> None:
        _time(self.t_s, "InputStep.t_s")
        v = self.value
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise CaseDataError(f"InputStep.value: expected a finite number, got {v!r}",
                                field="InputStep.value", value=v)


Event = Fault | BranchTrip | LoadStep | GeneratorTrip | InputStep


@dataclass(frozen=True)
class Action:
    """One change of the model at time ``t_s`` (from an event)."""

    t_s: float
    kind: str           # fault_on, fault_off, branch_open, branch_close, load_step,
    #                     gen_trip, input_step
    target: Any
    value: Any = None
    label: str = ""


def expand(events, case) -> list[Action]:
    """Validated, time-ordered actions of ``events`` for ``case``.

    Raises
    ------
    CaseDataError
        An unknown bus, branch, load or generator, or an object that is not an event.
    """
    buses = {b.number for b in case.buses}
    branches = {br.name: br for br in case.branches}
    loads = {ld.name: ld for ld in case.loads}
    gens = {g.name: g for g in case.generators}
    out: list[Action] = []
    for ev in events:
        if isinstance(ev, Fault):
            if ev.bus not in buses:
                raise CaseDataError(f"Fault.bus: unknown bus {ev.bus!r}; buses are "
                                    f"{sorted(buses)}", field="Fault.bus", value=ev.bus)
            y = ev.admittance_pu
            out.append(Action(ev.t_on_s, "fault_on", ev.bus, y, f"fault at bus {ev.bus} on"))
            if ev.clear_time_s is not None:
                out.append(Action(ev.clear_time_s, "fault_off", ev.bus, y,
                                  f"fault at bus {ev.bus} cleared"))
        elif isinstance(ev, BranchTrip):
            br = branches.get(ev.name)
            if br is None:
                raise CaseDataError(f"BranchTrip.name: unknown branch {ev.name!r}; known: "
                                    f"{sorted(branches)}", field="BranchTrip.name", value=ev.name)
            if not br.in_service:
                raise CaseDataError(f"BranchTrip.name: branch {ev.name!r} is out of service "
                                    "in this case", field="BranchTrip.name", value=ev.name)
            out.append(Action(ev.t_s, "branch_open", ev.name, None, f"{ev.name} opened"))
            if ev.reclose_t_s is not None:
                out.append(Action(ev.reclose_t_s, "branch_close", ev.name, None,
                                  f"{ev.name} reclosed"))
        elif isinstance(ev, LoadStep):
            ld = loads.get(ev.load)
            if ld is None or not ld.in_service:
                raise CaseDataError(f"LoadStep.load: unknown or out-of-service load "
                                    f"{ev.load!r}; known: {sorted(loads)}",
                                    field="LoadStep.load", value=ev.load)
            out.append(Action(ev.t_s, "load_step", ev.load, (ev.dp_mw, ev.dq_mvar),
                              f"load {ev.load} step {ev.dp_mw:+g} MW {ev.dq_mvar:+g} Mvar"))
        elif isinstance(ev, GeneratorTrip):
            g = gens.get(ev.name)
            if g is None or not g.in_service:
                raise CaseDataError(f"GeneratorTrip.name: unknown or out-of-service generator "
                                    f"{ev.name!r}", field="GeneratorTrip.name", value=ev.name)
            out.append(Action(ev.t_s, "gen_trip", ev.name, None, f"{ev.name} tripped"))
        elif isinstance(ev, InputStep):
            g, _, kind = ev.name.rpartition(".")
            if g not in gens or kind not in ("vs", "vref", "pref", "dtm"):
                raise CaseDataError(f"InputStep.name: expected <generator>.vs|vref|pref|dtm "
                                    f"with a generator of {sorted(gens)}, got {ev.name!r}",
                                    field="InputStep.name", value=ev.name)
            out.append(Action(ev.t_s, "input_step", ev.name, float(ev.value),
                              f"input {ev.name} step {ev.value:+g}"))
        else:
            raise CaseDataError(f"events: expected Fault, BranchTrip, LoadStep, "
                                f"GeneratorTrip or InputStep, got {type(ev).__name__}",
                                field="events", value=ev)
    return sorted(out, key=lambda a: a.t_s)


@dataclass
class NetworkState:
    """Switching state of the network during a simulation (private to the integrator)."""

    case: Any
    base: sp.csr_matrix
    faults: dict
    open_branches: set

    @classmethod
    def of(cls, case) -> "NetworkState":
        return cls(case=case, base=case.ybus().tocsr(), faults={}, open_branches=set())

    def matrix(self) -> sp.csr_matrix:
        y = self.base.tolil(copy=True)
        for br in self.case.branch_admittances():
            if br["name"] in self.open_branches:
                f, t = br["f"], br["t"]
                y[f, f] -= br["yff"]
                y[f, t] -= br["yft"]
                y[t, f] -= br["ytf"]
                y[t, t] -= br["ytt"]
        idx = self.case.bus_index
        for bus, yf in self.faults.items():
            k = idx[bus]
            y[k, k] += yf
        return sp.csr_matrix(y)

    def apply(self, action: Action) -> None:
        if action.kind == "fault_on":
            self.faults[action.target] = self.faults.get(action.target, 0.0) + action.value
        elif action.kind == "fault_off":
            self.faults[action.target] = self.faults.get(action.target, 0.0) - action.value
            if abs(self.faults[action.target]) < 1e-12 * max(1.0, abs(action.value)):
                del self.faults[action.target]
        elif action.kind == "branch_open":
            self.open_branches.add(action.target)
        elif action.kind == "branch_close":
            self.open_branches.discard(action.target)

    def islanded(self) -> list[int]:
        """Buses cut off from the slack bus by the open branches."""
        from scipy.sparse.csgraph import connected_components

        case = self.case
        idx = case.bus_index
        rows, cols = [], []
        for br in case.branches:
            if br.in_service and br.name not in self.open_branches:
                rows.append(idx[br.from_bus])
                cols.append(idx[br.to_bus])
        n = len(case.buses)
        g = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
        _, labels = connected_components(g, directed=False)
        main = labels[idx[case.slack_generator.bus]]
        return [b.number for b in case.buses if labels[idx[b.number]] != main]


def apply_action(model: DaeModel, network: NetworkState, a: Action, case: Case,
                 w: np.ndarray) -> DaeModel:
    """The model after the action ``a`` at the point ``w``: a new network matrix (fault,
    branch opened or closed; an islanding trip is refused), new load set points, or a
    tripped unit (no stator current, its controls frozen)."""
    if a.kind in ("fault_on", "fault_off", "branch_open", "branch_close"):
        network.apply(a)
        if a.kind == "branch_open":
            isl = network.islanded()
            if isl:
                raise CaseDataError(f"BranchTrip {a.target!r} at {a.t_s} s islands buses {isl}; "
                                    "islanding is not supported", field="BranchTrip.name",
                                    value=a.target)
        return model.with_network(network.matrix())
    if a.kind == "load_step":
        b, pos = model.block_of("load", a.target)
        dp, dq = a.value
        return model.with_params("load", b.kernel.model, a.target,
                                 p0=b.params["p0"][pos] + dp / case.base_mva,
                                 q0=b.params["q0"][pos] + dq / case.base_mva)
    if a.kind == "gen_trip":
        # the breaker opens (no stator current) and the unit's controls go inert: its
        # exciter, governor and PSS states hold their values from the trip on
        b, _ = model.block_of("machine", a.target)
        model = model.with_params("machine", b.kernel.model, a.target, on=0.0)
        own = tuple(f"{a.target}.{dev}." for dev in ("exc", "gov", "pss"))
        ctrl = [k for k, nm in enumerate(model.names[:model.n]) if nm.startswith(own)]
        return model.with_frozen(np.array(ctrl, dtype=np.int64), w) if ctrl else model
    raise AssertionError(a.kind)  # pragma: no cover
