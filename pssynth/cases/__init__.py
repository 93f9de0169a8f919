"""Built-in cases and helpers that derive variants of a case.

Built-in cases are data files (``pssynth/cases/data/*.toml``) plus small builders for
variants. :func:`load` takes a built-in name or a path to a case file.

>>> from pssynth import cases
>>> [n for n in cases.names() if n.startswith("kundur")]
['kundur', 'kundur-manual']
"""

from __future__ import annotations

import os
from dataclasses import replace
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from pssynth.errors import CaseDataError

if TYPE_CHECKING:   # imported where used: listing the cases reads no case module
    from pssynth.powersys.case import Case, LoadModel

__all__ = ["load", "load_with_report", "names", "describe", "with_load_share", "with_branch_out",
           "with_tie_circuit_out", "with_load_scaling", "with_load_model", "envelope", "LOAD_SHARES"]

#: The nine load distributions of the dissertation's sweep: share of the total load at
#: node 1 (bus 7 of the two-area system).
LOAD_SHARES: tuple[float, ...] = tuple(k / 8 for k in range(9))


def _data(name: str) -> Case:
    import tomllib

    from pssynth.powersys.casefile import case_from_dict

    text = resources.files("pssynth.cases").joinpath("data", name).read_text(encoding="utf-8")
    return case_from_dict(tomllib.loads(text), source=f"built-in {name}")


def _two_area() -> Case:
    return _data("two_area.toml")


def _kundur() -> Case:
    return _data("kundur.toml")


def _kundur_manual() -> Case:
    """Kundur's case with manual excitation (constant Efd) and constant Pm (Table E12.3)."""
    from pssynth.powersys.case import Device

    base = _kundur()
    gens = tuple(replace(g, exciter=Device("exciter", "none", {}, label=f"{g.name}.exciter"),
                         governor=Device("governor", "none", {}, label=f"{g.name}.governor"))
                 for g in base.generators)
    return replace(base, name="kundur-manual", generators=gens,
                   description=base.description + "; manual excitation (constant Efd), "
                   "constant mechanical power")


_BUILTIN: dict[str, tuple[Callable[[], Case], str]] = {
    "two-area": (_two_area, "the dissertation's 4-machine two-area system (380 kV, 50 Hz)"),
    "kundur": (_kundur, "Kundur Example 12.6 two-area system (230 kV, 60 Hz, ST1A exciters)"),
    "kundur-manual": (_kundur_manual, "Kundur Example 12.6 with manual excitation"),
    "ieee39": (lambda: _data("ieee39.toml"), "New England 10-machine 39-bus system "
               "(PSTess datane_hiskens.m, 60 Hz, ST3 exciters as st1a)"),
    "ieee68": (lambda: _data("ieee68.toml"), "NETS-NYPS 16-machine 68-bus system (PSTess "
               "data16m.m, 60 Hz, DC/static exciters, 5 areas)"),
    "ieee145": (lambda: _data("ieee145.toml"), "IEEE 50-machine 145-bus system (PSTess "
                "data50m.m, 60 Hz, 7 detailed units, 43 classical)"),
}


def register(name: str, builder: Callable[[], Case], summary: str) -> None:
    """Add a built-in case (used by the modules that define variants)."""
    _BUILTIN[name] = (builder, summary)


def names() -> list[str]:
    """Names of the built-in cases."""
    _register_late_variants()
    return list(_BUILTIN)


def describe() -> list[tuple[str, str]]:
    """(name, one-line summary) of every built-in case."""
    _register_late_variants()
    return [(k, v[1]) for k, v in _BUILTIN.items()]


def _register_late_variants() -> None:
    # Variants defined next to the dynamic models register themselves on import.
    try:
        import pssynth.cases.variants  # noqa: F401
    except ModuleNotFoundError as exc:  # pragma: no cover - only while not yet written
        if exc.name != "pssynth.cases.variants":
            raise


def load(name_or_path: str | os.PathLike) -> Case:
    """A built-in case by name, or a case file by path.

    Raises
    ------
    CaseDataError
        Unknown name and no such file, or an invalid file.
    """
    _register_late_variants()
    key = str(name_or_path)
    if key in _BUILTIN:
        return _BUILTIN[key][0]()
    p = Path(key)
    if p.exists():
        if p.suffix.lower() in (".raw", ".m", ".xlsx"):
            return load_with_report(p)[0]
        from pssynth.powersys.casefile import load_case

        return load_case(p)
    raise CaseDataError(f"case {key!r}: not a built-in case and no such file; built-in "
                        f"cases are {sorted(_BUILTIN)} (see 'pssynth cases')", field="case",
                        value=key)


def load_with_report(name_or_path: str | os.PathLike, dyr: str | os.PathLike | None = None):
    """A case and its import report (PSS/E raw + dyr, PST ``.m``, ANDES ``.xlsx``, ...).

    Parameters
    ----------
    name_or_path : str or path-like
        A built-in case name or a case file (see :func:`pssynth.interop.load_any`).
    dyr : path-like, optional
        PSS/E dynamic data for a ``.raw`` file.

    Returns
    -------
    (Case, pssynth.interop.ImportReport)
        The report is empty for built-in cases and pssynth case files.
    """
    from pssynth.interop import ImportReport, load_any

    key = str(name_or_path)
    if key in _BUILTIN or key in names():
        if dyr is not None:
            raise CaseDataError(f"case {key!r} is a built-in case; a dyr file goes with a "
                                "PSS/E .raw case file", field="dyr", value=str(dyr))
        return load(key), ImportReport((), source=key)
    if not Path(key).exists():
        raise CaseDataError(f"case {key!r}: no such file" + ("" if dyr is None else
                            " (a dyr file goes with a PSS/E .raw case)"), field="case",
                            value=key)
    return load_any(key, dyr=dyr)


def with_load_share(case: Case, share: float, *, loads: tuple[str, str] | None = None) -> Case:
    """Move the load between two nodes, total kept (the dissertation's load sweep).

    Parameters
    ----------
    case : Case
    share : float
        Share of the total (P and Q alike) at the first node, in [0, 1].
    loads : (str, str), optional
        Names of the two loads; default ``case.study.sweep_loads``.

    Returns
    -------
    Case
        A new case named ``"<name>@share=<share>"``.

    Notes
    -----
    Both P and Q are split by the same share, so the total 4000 MW + j270 Mvar of the
    two-area case is kept; the base case (40 % / 60 % in P) has its own Q split, so the
    0.375 and 0.5 sweep points bracket it rather than contain it.
    """
    if not isinstance(share, (int, float)) or not 0.0 <= float(share) <= 1.0:
        raise CaseDataError(f"load share: expected a number in [0, 1], got {share!r}",
                            field="share", value=share)
    pair = tuple(loads or case.study.sweep_loads)
    if len(pair) != 2:
        raise CaseDataError(f"case {case.name!r}: the load sweep needs two loads "
                            f"(study.sweep_loads), got {list(pair)}", field="study.sweep_loads",
                            value=list(pair))
    by_name = {ld.name: ld for ld in case.loads}
    for nm in pair:
        if nm not in by_name:
            raise CaseDataError(f"load {nm!r}: not in case {case.name!r}", field="loads",
                                value=nm)
    p_tot = sum(by_name[nm].p_mw for nm in pair)
    q_tot = sum(by_name[nm].q_mvar for nm in pair)
    s = float(share)
    new = {pair[0]: (s * p_tot, s * q_tot), pair[1]: ((1 - s) * p_tot, (1 - s) * q_tot)}
    loads_new = tuple(replace(ld, p_mw=new[ld.name][0], q_mvar=new[ld.name][1])
                      if ld.name in new else ld for ld in case.loads)
    return replace(case, loads=loads_new, name=f"{case.name}@share={s:g}")


def with_load_model(case: Case, model: str | LoadModel) -> Case:
    """The case with every load's voltage dependence in the dynamics set to ``model``.

    Parameters
    ----------
    case : Case
    model : str or LoadModel
        ``"power"``, ``"current"``, ``"impedance"`` or the split form
        ``"p=P,I,Z;q=P,I,Z"`` (constant-power, -current and -impedance shares of P and
        of Q, PSS/E CONL style), see :func:`pssynth.powersys.case.parse_load_model`.

    Returns
    -------
    Case
        The same case (same name) with the ZIP shares of every load replaced and
        ``study.load_model`` recorded; the power flow is unchanged (the shares refer to
        the power-flow voltage).

    Notes
    -----
    Without a load model each load keeps the shares its source gives: constant
    impedance for the built-in cases and ANDES files (ANDES's ``PQ`` in TDS and EIG,
    ``PQ.config.p2z = q2z = 1``), the raw file's own constant-power and -current
    parts for PSS/E (as PSS/E's dynamics before CONL converts them; its
    constant-admittance parts are shunts, which a load model leaves alone). ``"impedance"`` is ANDES's default; ``p=a,b,c;q=d,e,f`` is ANDES's
    ``PQ.config.p2p, p2i, p2z = a, b, c`` and ``q2q, q2i, q2z = d, e, f``.

    Raises
    ------
    CaseDataError
        An invalid model, in one line.
    """
    from pssynth.powersys.case import LoadModel, parse_load_model

    lm = model if isinstance(model, LoadModel) else parse_load_model(model)
    return replace(case, loads=tuple(lm.apply(ld) for ld in case.loads),
                   study=replace(case.study, load_model=lm.spec))


def with_branch_out(case: Case, *names: str) -> Case:
    """The case with the named branches (lines or transformers) out of service.

    Raises
    ------
    CaseDataError
        Unknown branch, or the outage islands a bus.
    """
    known = {br.name for br in case.branches}
    for nm in names:
        if nm not in known:
            raise CaseDataError(f"branch {nm!r}: not in case {case.name!r}; known branches "
                                f"are {sorted(known)}", field="outage", value=nm)
    lines = tuple(replace(ln, in_service=False) if ln.name in names else ln for ln in case.lines)
    trs = tuple(replace(tr, in_service=False) if tr.name in names else tr
                for tr in case.transformers)
    return replace(case, lines=lines, transformers=trs,
                   name=f"{case.name}-out({','.join(names)})")


def with_tie_circuit_out(case: Case) -> Case:
    """One tie circuit out: the branches of ``case.study.tie_circuits`` taken out."""
    if not case.study.tie_circuits:
        raise CaseDataError(f"case {case.name!r} names no tie circuits (study.tie_circuits)",
                            field="study.tie_circuits", value=())
    out = with_branch_out(case, *case.study.tie_circuits)
    return replace(out, name=f"{case.name}-tie-out")


def with_load_scaling(case: Case, factor: float) -> Case:
    """Every load (P and Q) and the dispatch of every non-slack generator times ``factor``.

    Parameters
    ----------
    case : Case
    factor : float
        Positive scale factor; the slack generator takes the losses' change.

    Returns
    -------
    Case
        A new case named ``"<name>@load=<factor>"``.
    """
    if not isinstance(factor, (int, float)) or isinstance(factor, bool) or not factor > 0:
        raise CaseDataError(f"load scaling: expected a positive factor, got {factor!r}",
                            field="load_scaling", value=factor)
    f = float(factor)
    loads = tuple(replace(ld, p_mw=ld.p_mw * f, q_mvar=ld.q_mvar * f) for ld in case.loads)
    gens = tuple(g if g.slack else replace(g, p_mw=g.p_mw * f) for g in case.generators)
    return replace(case, loads=loads, generators=gens, name=f"{case.name}@load={f:g}")


def envelope(case: Case) -> list[tuple[str, Case]]:
    """The scenario envelope the case file names: load scaling × (intact + N−1 ties).

    ``case.study.load_scaling`` (default the case as given, factor 1) times the intact
    network and each single outage of ``case.study.tie_outages``.

    Returns
    -------
    list of (label, Case)
        Labels ``"load=<f>/intact"`` and ``"load=<f>/out(<branch>)"``.

    Examples
    --------
    >>> from pssynth import cases
    >>> len(envelope(cases.load("ieee39")))
    9
    """
    out = []
    for f in case.study.load_scaling or (1.0,):
        base = case if f == 1.0 else with_load_scaling(case, f)
        out.append((f"load={f:g}/intact", base))
        for br in case.study.tie_outages:
            out.append((f"load={f:g}/out({br})", with_branch_out(base, br)))
    return out
