"""Scenario sets as design input: ``--scenarios base,share=0.25,share=0.75/tie-out,...``.

A design scenario is a named operating point of the case: a load share, branch outages,
or both. :func:`parse_scenarios` reads the text form; :func:`design_points` turns the
scenarios into the operating points a design works on (case, power flow), skipping and
listing the points without a power-flow solution or an equilibrium within the devices'
limits.

Text form (comma-separated items, case-insensitive keywords):

================================  ===================================================
item                              scenarios
================================  ===================================================
``base``                          the case as loaded, intact
``sweep``                         the case's envelope, with the base point: for a
                                  case that names ``study.load_scaling`` /
                                  ``study.tie_outages`` (the IEEE benchmark cases)
                                  every load factor × (intact + each tie out); else,
                                  with a load sweep (``study.sweep_loads``, the
                                  two-area cases), every load share of
                                  :data:`pssynth.cases.LOAD_SHARES` × {intact,
                                  tie-out}
``load=F``                        every load and the non-slack dispatch times F
``share=X``                       load share X in [0, 1] at the swept load, intact
``share=X/tie-out``               the same with one tie circuit out
``tie-out``                       the base load split with one tie circuit out
``outage=BR`` / ``outage=A+B``    the named branches out of service
``share=X/outage=BR``             both
================================  ===================================================

Duplicates are removed (the first occurrence kept).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from pssynth.assess.scenarios import INTACT, TIE_OUT, Disturbance, Scenario
from pssynth.errors import CaseDataError, ConvergenceError, OptionError
from pssynth.powersys.case import Case

__all__ = ["ScenarioSpecError", "parse_scenarios", "DesignPoint", "design_points",
           "resolve_points", "scenario_label"]


class ScenarioSpecError(OptionError, CaseDataError):
    """A ``--scenarios`` text that cannot be read: an :class:`~pssynth.errors.OptionError`
    (the flag's value is wrong, not the case; CLI exit 2, one line). Also a
    :class:`~pssynth.errors.CaseDataError`, as it was before ``OptionError`` existed,
    so that code catching that keeps working."""


def _no_disturbance() -> Disturbance:
    return Disturbance(kind="none")


def scenario_label(sc: Scenario) -> str:
    """The text form of one scenario (``base``, ``share=0.25/tie-out``, ``outage=L1``)."""
    op = None if sc.load_share is None else f"share={sc.load_share:g}"
    if sc.load_scale is not None:
        op = f"load={sc.load_scale:g}" if op is None else f"{op}/load={sc.load_scale:g}"
    if isinstance(sc.topology, str):
        top = None if sc.topology == INTACT else TIE_OUT
    else:
        top = ("outage=" + "+".join(sc.topology)) if sc.topology else None
    parts = [p for p in (op, top) if p]
    return "/".join(parts) if parts else "base"


#: key -> (lowest, highest, open interval?, what it is, an example)
_NUMBERS = {"share": (0.0, 1.0, False, "a load share (of the swept load at its first "
                      "node)", "share=0.25"),
            "load": (0.0, 10.0, True, "a load factor", "load=1.1")}


def _number(item: str, key: str, val: str) -> float:
    lo, hi, open_, what, example = _NUMBERS[key]
    try:
        v = float(val)
    except ValueError:
        raise ScenarioSpecError(f"--scenarios: in {item!r}, {key}={val!r} is not a number; "
                                f"expected {what}, e.g. {example}", field="scenarios",
                                value=item) from None
    inside = (lo < v < hi) if open_ else (lo <= v <= hi)
    if not inside:
        iv = f"({lo:g}, {hi:g})" if open_ else f"[{lo:g}, {hi:g}]"
        raise ScenarioSpecError(f"--scenarios: in {item!r}, {key}={val} is outside {iv} "
                                f"({what})", field="scenarios", value=item)
    return v


def _parse_item(item: str, case: Case) -> list[Scenario]:
    from pssynth.cases import LOAD_SHARES

    low = item.strip().lower()
    if low == "":
        raise ScenarioSpecError("--scenarios: an empty item (two commas, or a comma at "
                                "the end); expected e.g. 'base,share=0.25/tie-out'",
                                field="scenarios", value=item)
    if low == "base":
        return [Scenario(_no_disturbance())]
    if low == "sweep":
        out = [Scenario(_no_disturbance())]
        st = case.study
        if st.load_scaling or st.tie_outages:        # the envelope the case file names
            for f in (st.load_scaling or (1.0,)):
                scale = None if float(f) == 1.0 else float(f)
                out += [Scenario(_no_disturbance(), load_scale=scale, topology=top)
                        for top in [INTACT] + [(br,) for br in st.tie_outages]]
        elif st.sweep_loads:
            for top in (INTACT, TIE_OUT):
                out += [Scenario(_no_disturbance(), load_share=float(s), topology=top)
                        for s in LOAD_SHARES]
        else:
            raise ScenarioSpecError(
                f"--scenarios: case {case.name!r} names no envelope (study.sweep_loads for "
                "a load sweep, or study.load_scaling / study.tie_outages); list the "
                "scenarios instead, e.g. base,load=1.1,outage=BRANCH", field="scenarios",
                value=item)
        return out
    share, topology, scale = None, INTACT, None
    for part in item.strip().split("/"):
        p = part.strip()
        key, eq, val = p.partition("=")
        key = key.strip().lower()
        if key in ("share", "load") and eq:
            if (share if key == "share" else scale) is not None:
                raise ScenarioSpecError(f"--scenarios: {item!r} gives {key}= twice",
                                        field="scenarios", value=item)
            v = _number(item, key, val)
            if key == "share":
                share = v
            else:
                scale = v
        elif key == "tie-out" and not eq:
            if topology != INTACT:
                raise ScenarioSpecError(f"--scenarios: {item!r} gives the topology twice",
                                        field="scenarios", value=item)
            topology = TIE_OUT
        elif key == "outage" and eq:
            if topology != INTACT:
                raise ScenarioSpecError(f"--scenarios: {item!r} gives the topology twice",
                                        field="scenarios", value=item)
            names = tuple(b.strip() for b in val.split("+"))
            known = {b.name for b in case.branches}
            bad = [b for b in names if b not in known]
            if not names or bad:
                raise ScenarioSpecError(
                    f"--scenarios: in {item!r}, branch {bad or [val]} is not a branch of "
                    f"case {case.name!r}; expected one of {sorted(known)[:12]}"
                    + (" ..." if len(known) > 12 else ""), field="scenarios", value=item)
            topology = names
        else:
            raise ScenarioSpecError(
                f"--scenarios: cannot read {p!r} in {item!r}; expected base, sweep, "
                "share=X, load=F, tie-out, outage=BRANCH[+BRANCH] or combinations joined "
                "by '/' "
                "(e.g. share=0.75/tie-out)", field="scenarios", value=item)
    if topology == TIE_OUT and not case.study.tie_circuits:
        raise ScenarioSpecError(f"--scenarios: case {case.name!r} names no tie circuits "
                                "(study.tie_circuits); use outage=BRANCH instead of "
                                "tie-out", field="scenarios", value=item)
    if share is not None and not case.study.sweep_loads:
        raise ScenarioSpecError(f"--scenarios: case {case.name!r} has no load sweep "
                                "(study.sweep_loads), so share=X does not apply; use "
                                "load=F (a load factor)", field="scenarios", value=item)
    return [Scenario(_no_disturbance(), load_share=share, topology=topology,
                     load_scale=None if scale == 1.0 else scale)]


def parse_scenarios(text: str | Sequence[str] | None, case: Case) -> list[Scenario]:
    """Scenarios from the ``--scenarios`` text form (module docstring).

    Parameters
    ----------
    text : str or sequence of str or None
        ``None`` or ``"base"``: the base point only.
    case : Case
        Checks branch names and the tie circuits.

    Returns
    -------
    list of Scenario
        With no disturbance (design scenarios are operating points).

    Raises
    ------
    ScenarioSpecError
        Naming the item that cannot be read.

    Examples
    --------
    >>> from pssynth import cases
    >>> sc = parse_scenarios("base,share=0.25/tie-out", cases.load("two-area"))
    >>> [scenario_label(s) for s in sc]
    ['base', 'share=0.25/tie-out']
    """
    if text is None:
        items = ["base"]
    elif isinstance(text, str):
        items = text.split(",")
    else:
        items = [str(t) for t in text]
    out, seen = [], set()
    for it in items:
        for sc in _parse_item(it, case):
            key = scenario_label(sc)
            if key not in seen:
                seen.add(key)
                out.append(sc)
    return out


@dataclass(frozen=True)
class DesignPoint:
    """One feasible design scenario: its label, case and power flow."""

    label: str
    scenario: Scenario
    case: Case
    pf: object


def design_points(case: Case, scenarios: Sequence[Scenario]
                  ) -> tuple[list[DesignPoint], list[tuple[str, str]]]:
    """The feasible operating points of ``scenarios`` and the skipped ones with reasons.

    A point is skipped when its power flow does not converge or the linearization finds
    no equilibrium within the devices' limits (the same tests as the assessment).

    Raises
    ------
    CaseDataError
        When no scenario is feasible.
    """
    from pssynth.powersys import linearize, solve_power_flow

    ok, skipped = [], []
    for sc in scenarios:
        label = scenario_label(sc)
        try:
            c = sc.apply(case)
        except CaseDataError as exc:
            skipped.append((label, f"not applicable: {exc}"))
            continue
        try:
            pf = solve_power_flow(c)
        except ConvergenceError as exc:
            skipped.append((label, f"power flow diverged: {exc}"))
            continue
        try:
            linearize(c, pf)
        except CaseDataError as exc:
            skipped.append((label, f"no equilibrium: {exc}"))
            continue
        ok.append(DesignPoint(label=label, scenario=sc, case=c, pf=pf))
    if not ok:
        raise CaseDataError("scenarios: no feasible operating point among "
                            f"{[s for s, _ in skipped]} ({skipped[0][1] if skipped else ''})",
                            field="scenarios", value=len(scenarios))
    return ok, skipped


def resolve_points(case: Case, scenarios, *, base_alone: bool = True):
    """(design points, skipped) of ``scenarios`` (the ``--scenarios`` text, parsed
    scenarios, or None for the base point). With ``base_alone=False`` a set holding the
    base point only gives ``(None, [])`` (the single-point designs run as before)."""
    sc = parse_scenarios(scenarios, case) if (scenarios is None or isinstance(scenarios, str)) \
        else list(scenarios)
    if not base_alone and all(s.is_base for s in sc):
        return None, []
    return design_points(case, sc)
