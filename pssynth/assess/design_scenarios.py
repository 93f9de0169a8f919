"""The design scenarios of one design: resolved once, a plant per scenario, one certificate.

Every method with a multi-model form (:data:`pssynth.assess.designs.MULTI_SCENARIO`)
runs the same four steps around its own synthesis call:

1. resolve the ``scenarios=`` argument (the ``--scenarios`` text or parsed scenarios)
   into design points, the infeasible ones skipped
   (:func:`~pssynth.assess.scenario_sets.resolve_points`);
2. build the method's design plant at every point (at the case itself when the set is
   the base point alone and the method keeps its single-point form);
3. check the controllers on the full model at every point
   (:func:`~pssynth.assess.designs_tune.envelope_extra`);
4. finish the design: the independent base-point check, the useful/certified verdict
   (:func:`~pssynth.assess.designs.finish_design`).

:class:`DesignScenarios` holds steps 1, 3 and 4, and runs 2 with the method's plant
builder; the method keeps only what is its own (the plant, the synthesis call, the
controllers and their parameters).

Examples
--------
The single-point form on the base point alone (no ``scenarios``):

>>> from pssynth import cases
>>> sc = DesignScenarios.resolve(cases.load("two-area"), None)
>>> sc.multi, sc.labels
(False, ['base'])
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

from pssynth.assess.design import Design
from pssynth.powersys.case import Case
from pssynth.powersys.powerflow import PowerFlowResult

__all__ = ["DesignScenarios"]


@dataclass(frozen=True)
class DesignScenarios:
    """The resolved design scenarios of one design (module docstring).

    Attributes
    ----------
    case : Case
        The case designed on.
    points : list of DesignPoint or None
        The feasible design points; None for the base point alone in a method's
        single-point form (``base_alone=False``).
    skipped : list of (label, reason)
        The infeasible points, listed in the certificate.
    base_pf : PowerFlowResult or None
        The case's own power flow when ``points`` is None.
    """

    case: Case
    points: list | None
    skipped: list = field(default_factory=list)
    base_pf: PowerFlowResult | None = None

    @classmethod
    def resolve(cls, case: Case, scenarios: str | Sequence | None, *,
                base_alone: bool = False) -> "DesignScenarios":
        """Resolve ``scenarios`` on ``case``.

        Parameters
        ----------
        case : Case
        scenarios : str, sequence of Scenario or None
            The ``--scenarios`` text, parsed scenarios, or None (the base point).
        base_alone : bool
            False (the methods with a separate single-point form): a set holding the
            base point only gives ``points=None`` and the case's own power flow; True
            (``tune``): always design points.
        """
        from pssynth.assess.scenario_sets import resolve_points
        from pssynth.powersys.powerflow import solve_power_flow

        points, skipped = resolve_points(case, scenarios, base_alone=base_alone)
        if points is None:
            return cls(case=case, points=None, skipped=[],
                       base_pf=solve_power_flow(case))
        return cls(case=case, points=list(points), skipped=list(skipped))

    @property
    def multi(self) -> bool:
        """True for the multi-model form (design points), False for the base point alone."""
        return self.points is not None

    @property
    def labels(self) -> list[str]:
        """The scenario labels (``["base"]`` for the single-point form)."""
        return [p.label for p in self.points] if self.points is not None else ["base"]

    def sites(self) -> list[tuple[Case, PowerFlowResult]]:
        """(case, power flow) of every design point, or of the case itself."""
        if self.points is None:
            return [(self.case, self.base_pf)]
        return [(p.case, p.pf) for p in self.points]

    def plants(self, build: Callable[[Case, PowerFlowResult], Any]) -> list:
        """``build(case, pf)`` at every site, in the order of :attr:`labels`."""
        return [build(c, pf) for c, pf in self.sites()]

    def envelope(self, controllers, result=None) -> dict[str, Any]:
        """The certificate entries of the full-model check at every design point
        (:func:`~pssynth.assess.designs_tune.envelope_extra`); empty for the
        single-point form (its check is :func:`~pssynth.assess.designs.finish_design`'s)."""
        if self.points is None:
            return {}
        from pssynth.assess.designs_tune import envelope_extra

        return envelope_extra(self.points, self.skipped, controllers, result)

    def finish(self, method: str, controllers, result, parameters: dict, settings: dict,
               t0: float, extra: dict, require_certified: bool = True,
               zeta_min: float | None = None) -> Design:
        """The :class:`Design`: ``settings["scenarios"]`` set to :attr:`labels`, the
        envelope entries added to ``extra``, then
        :func:`~pssynth.assess.designs.finish_design`."""
        from pssynth.assess.designs import finish_design

        settings = {**settings, "scenarios": self.labels}
        extra = {**extra, **self.envelope(controllers, result)}
        return finish_design(method, self.case, controllers, result, parameters, settings,
                             t0, extra, require_certified, zeta_min=zeta_min)
