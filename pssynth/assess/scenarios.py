"""Assessment scenarios: an operating point, a topology and a disturbance.

A :class:`Scenario` is frozen and picklable (it travels to sweep workers). It derives
the scenario's case from a base case (:meth:`Scenario.apply`) and the simulator events
(:meth:`Scenario.events`); it never mutates the case.

The standard sweep of the dissertation (Figures 5.3, 5.5, 5.7, 5.8, 5.10) is the nine
load distributions of :data:`pssynth.cases.LOAD_SHARES` (share of the swept load at node
1: 0, 12.5, …, 100 %) × {intact, one tie circuit out}, with the case's standard fault
(``case.study``: for the two-area case a three-phase fault at bus 6 applied at 1.0 s and
cleared after 150 ms). The *base point* against which the normalised indices (5.52) are
taken is :func:`base_scenario`: the case as loaded (its own load split, 40 % / 60 % for
the two-area case), intact, with the standard fault.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from pssynth.errors import CaseDataError
from pssynth.powersys.case import Case
from pssynth.powersys.events import Fault, LoadStep

INTACT = "intact"
TIE_OUT = "tie-out"


@dataclass(frozen=True)
class Disturbance:
    """A three-phase fault (``kind="fault"``), a load step (``"load-step"``) or none.

    Parameters
    ----------
    kind : {"fault", "load-step", "none"}
    bus : int, optional
        Faulted bus (fault).
    t_s : float
        Time of the fault or of the load step (s).
    duration_s : float
        Fault duration (s); the fault is cleared with no branch tripped.
    load : str, optional
        Name of the stepped load (load step).
    dp_mw, dq_mvar : float
        Size of the load step.
    """

    kind: str = "fault"
    bus: int | None = None
    t_s: float = 1.0
    duration_s: float = 0.15
    load: str | None = None
    dp_mw: float = 0.0
    dq_mvar: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("fault", "load-step", "none"):
            raise CaseDataError(f"disturbance kind: expected 'fault', 'load-step' or 'none', "
                                f"got {self.kind!r}", field="disturbance.kind", value=self.kind)
        if self.kind == "fault" and self.bus is None:
            raise CaseDataError("disturbance: a fault needs a bus", field="disturbance.bus",
                                value=None)
        if self.kind == "load-step" and not self.load:
            raise CaseDataError("disturbance: a load step needs a load name",
                                field="disturbance.load", value=None)

    @classmethod
    def standard(cls, case: Case) -> "Disturbance":
        """The case's standard fault (``case.study``)."""
        st = case.study
        if st.fault_bus is None:
            raise CaseDataError(f"case {case.name!r} has no standard fault (study.fault_bus); "
                                "give the scenarios a disturbance", field="study.fault_bus",
                                value=None)
        return cls(kind="fault", bus=st.fault_bus, t_s=st.fault_t_s,
                   duration_s=st.fault_duration_s)

    @property
    def t_clear_s(self) -> float:
        """End of the disturbance (fault clearing; the step time for a load step)."""
        return self.t_s + (self.duration_s if self.kind == "fault" else 0.0)

    @property
    def label(self) -> str:
        if self.kind == "fault":
            return f"fault bus {self.bus} at {self.t_s:g} s for {self.duration_s * 1e3:g} ms"
        if self.kind == "load-step":
            return (f"load step {self.load} {self.dp_mw:+g} MW {self.dq_mvar:+g} Mvar at "
                    f"{self.t_s:g} s")
        return "no disturbance"

    def events(self) -> list:
        if self.kind == "fault":
            return [Fault(bus=int(self.bus), t_on_s=self.t_s, duration_s=self.duration_s)]
        if self.kind == "load-step":
            return [LoadStep(load=str(self.load), t_s=self.t_s, dp_mw=self.dp_mw,
                             dq_mvar=self.dq_mvar)]
        return []


@dataclass(frozen=True)
class Scenario:
    """One assessment condition.

    Parameters
    ----------
    disturbance : Disturbance
    load_share : float or None
        Share of the swept load at node 1 (:func:`pssynth.cases.with_load_share`);
        ``None`` keeps the case's own loads (the base point).
    topology : str or tuple of str
        ``"intact"``, ``"tie-out"`` (one tie circuit out, ``case.study.tie_circuits``) or
        a tuple of branch names taken out of service.
    load_scale : float or None
        Every load and the non-slack dispatch times this factor
        (:func:`pssynth.cases.with_load_scaling`; the envelope of cases that name
        ``study.load_scaling``); ``None`` keeps them.
    """

    disturbance: Disturbance
    load_share: float | None = None
    topology: str | tuple[str, ...] = INTACT
    load_scale: float | None = None

    def __post_init__(self) -> None:
        if self.load_scale is not None and not (
                isinstance(self.load_scale, (int, float)) and 0.0 < float(self.load_scale) < 10.0):
            raise CaseDataError(f"scenario load scaling: expected a factor in (0, 10), got "
                                f"{self.load_scale!r}", field="load_scale",
                                value=self.load_scale)
        if self.load_share is not None and not 0.0 <= float(self.load_share) <= 1.0:
            raise CaseDataError(f"scenario load share: expected a number in [0, 1], got "
                                f"{self.load_share!r}", field="load_share",
                                value=self.load_share)
        if isinstance(self.topology, str):
            if self.topology not in (INTACT, TIE_OUT):
                raise CaseDataError(f"scenario topology: expected 'intact', 'tie-out' or a "
                                    f"tuple of branch names, got {self.topology!r}",
                                    field="topology", value=self.topology)
        else:
            object.__setattr__(self, "topology", tuple(str(b) for b in self.topology))

    @property
    def topology_label(self) -> str:
        if isinstance(self.topology, str):
            return self.topology
        return "out(" + ",".join(self.topology) + ")" if self.topology else INTACT

    @property
    def is_base(self) -> bool:
        return (self.load_share is None and self.load_scale is None
                and self.topology_label == INTACT)

    @property
    def name(self) -> str:
        """A unique, readable key: ``share=0.375/tie-out`` or ``base/intact``."""
        op = "base" if self.load_share is None else f"share={self.load_share:g}"
        if self.load_scale is not None:
            op = (f"load={self.load_scale:g}" if self.load_share is None
                  else f"{op}/load={self.load_scale:g}")
        d = self.disturbance
        dist = "" if (d.kind == "fault") else f"/{d.kind}"
        return f"{op}/{self.topology_label}{dist}"

    def apply(self, case: Case) -> Case:
        """The scenario's case derived from ``case`` (operating point, then topology)."""
        from pssynth import cases

        c = case if self.load_share is None else cases.with_load_share(case, self.load_share)
        if self.load_scale is not None:
            c = cases.with_load_scaling(c, float(self.load_scale))
        if self.topology == TIE_OUT:
            c = cases.with_tie_circuit_out(c)
        elif isinstance(self.topology, tuple) and self.topology:
            c = cases.with_branch_out(c, *self.topology)
        return c

    def events(self) -> list:
        return self.disturbance.events()


def base_scenario(case: Case, disturbance: Disturbance | None = None) -> Scenario:
    """The base point of the normalised indices (5.52): the case as loaded, intact."""
    return Scenario(disturbance=disturbance or Disturbance.standard(case))


def standard_sweep(case: Case, *, shares: Sequence[float] | None = None,
                   topologies: Sequence[str | tuple[str, ...]] = (INTACT, TIE_OUT),
                   disturbance: Disturbance | None = None) -> list[Scenario]:
    """The dissertation's sweep: load shares × topologies, with the standard fault.

    Parameters
    ----------
    case : Case
    shares : sequence of float, optional
        Default :data:`pssynth.cases.LOAD_SHARES` (nine points, 0 to 1).
    topologies : sequence
        Default intact and one tie circuit out.
    disturbance : Disturbance, optional
        Default the case's standard fault.

    Returns
    -------
    list of Scenario
        Topology-major order (all intact points, then all tie-out points).

    Examples
    --------
    >>> from pssynth import cases
    >>> sc = standard_sweep(cases.load("two-area"))
    >>> len(sc), sc[0].name, sc[-1].name
    (18, 'share=0/intact', 'share=1/tie-out')
    """
    from pssynth.cases import LOAD_SHARES

    d = disturbance or Disturbance.standard(case)
    pts = LOAD_SHARES if shares is None else tuple(float(s) for s in shares)
    return [Scenario(disturbance=d, load_share=s, topology=t) for t in topologies for s in pts]
