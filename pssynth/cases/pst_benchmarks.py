"""Build the benchmark cases ``ieee39``, ``ieee68`` and ``ieee145`` from the PSTess files.

The built-in case files (``pssynth/cases/data/ieee*.toml``) are written by this module
from the PSTess distribution's data files (MIT licence)::

    python -m pssynth.cases.pst_benchmarks DIR_WITH_PSTESS_FILES

What is added to the imported data (and said in each file's header):

- every PSS slot is empty (``pss.model = "none"``): the open loop, ready for designs;
  ``study.pss_units`` lists the units with an exciter (the slots a design fills);
- areas: generator areas as named in :data:`SOURCES` (``ieee68``, ``ieee39``) or, for
  ``ieee145``, the two coherent groups of the slowest electromechanical mode; every
  other bus joins the area of its electrically nearest generator bus (shortest path in
  branch |x|);
- the inter-area ties are the branches joining buses of different areas; the envelope
  is ``study.load_scaling`` × (intact + each tie outage that leaves the network
  connected, ``study.tie_outages``); ``study.tie_circuits`` (the sweep's "tie-out")
  is the tie of smallest reactance;
- the standard fault is the file's ``sw_con`` fault (bus, time, near-end clearing).
"""

from __future__ import annotations

import heapq
import textwrap
import sys
from dataclasses import replace
from pathlib import Path

from pssynth.interop._mfile import eval_number, parse_mfile
from pssynth.interop.pst import read_pst
from pssynth.powersys.case import Case, Device, Study

#: name → (PSTess file, generator areas (None: from the slowest mode), description)
SOURCES: dict[str, tuple[str, dict[str, str] | None, str]] = {
    "ieee39": ("datane_hiskens.m",
               {"G1": "NY"} | {f"G{k}": "NE" for k in range(2, 11)},
               "New England 10-machine 39-bus system (IEEE PES task force data, Hiskens), "
               "from PSTess datane_hiskens.m; G1 is the New York equivalent"),
    "ieee68": ("data16m.m",
               {f"G{k}": "NETS" for k in range(1, 10)}
               | {f"G{k}": "NYPS" for k in range(10, 14)}
               | {"G14": "A3", "G15": "A4", "G16": "A5"},
               "NETS-NYPS 16-machine 68-bus system (GE 1981 report data), from PSTess "
               "data16m.m"),
    "ieee145": ("data50m.m", None,
                "IEEE 50-machine 145-bus system with full control data, from PSTess "
                "data50m.m"),
}

#: The envelope's load factors (assumed: ±10 % around the file's loading).
LOAD_SCALING = (0.9, 1.0, 1.1)


def _nearest_areas(case: Case, gen_area: dict[str, str]) -> dict[int, str]:
    adj: dict[int, list[tuple[int, float]]] = {b.number: [] for b in case.buses}
    for br in (*case.lines, *case.transformers):
        if br.in_service:
            w = abs(br.x_pu) if getattr(br, "x_pu", None) else 1e-3
            adj[br.from_bus].append((br.to_bus, w))
            adj[br.to_bus].append((br.from_bus, w))
    dist: dict[int, float] = {}
    area: dict[int, str] = {}
    heap = [(0.0, g.bus, gen_area[g.name]) for g in case.generators if g.name in gen_area]
    heapq.heapify(heap)
    while heap:
        d, n, a = heapq.heappop(heap)
        if n in dist:
            continue
        dist[n], area[n] = d, a
        for m, w in adj[n]:
            if m not in dist:
                heapq.heappush(heap, (d + w, m, a))
    return area


def _slowest_mode_groups(case: Case) -> dict[str, str]:
    from pssynth.powersys.linearize import linearize
    from pssynth.powersys.modal import modal_analysis
    from pssynth.powersys.powerflow import solve_power_flow

    pf = solve_power_flow(case)
    m = modal_analysis(linearize(case, pf))
    best = None
    for i, (g1, g2) in enumerate(m.groups):
        if g1 and g2 and m.eigenvalues[i].imag > 0 and m.kind[i] in ("local", "inter-area") and (best is None or m.f_hz[i] < m.f_hz[best]):
            best = i
    if best is None:
        return {g.name: "A" for g in case.generators}
    g1, g2 = m.groups[best]
    out = {g: "A" for g in g1} | {g: "B" for g in g2}
    return {g.name: out.get(g.name, "") for g in case.generators if g.name in out}


def _connected_without(case: Case, name: str) -> bool:
    adj: dict[int, set[int]] = {b.number: set() for b in case.buses}
    for br in (*case.lines, *case.transformers):
        if br.in_service and br.name != name:
            adj[br.from_bus].add(br.to_bus)
            adj[br.to_bus].add(br.from_bus)
    start = case.buses[0].number
    seen, todo = {start}, [start]
    while todo:
        for m in adj[todo.pop()]:
            if m not in seen:
                seen.add(m)
                todo.append(m)
    return len(seen) == len(case.buses)


def _sw_fault(path: Path) -> tuple[int, float, float]:
    mats, _ = parse_mfile(path.read_text(encoding="utf-8", errors="replace"), file=path.name)
    rows = [r for _, r in mats["sw_con"].rows]
    t_on, bus, t_off = eval_number(rows[1][0]), int(eval_number(rows[1][1])), \
        eval_number(rows[2][0])
    return bus, t_on, round(t_off - t_on, 9)


def build(name: str, data_dir: str | Path) -> Case:
    """The benchmark case ``name`` (see :data:`SOURCES`) from the PSTess file in ``data_dir``.

    Parameters
    ----------
    name : {"ieee39", "ieee68", "ieee145"}
    data_dir : path-like
        Directory holding the PSTess data files.

    Returns
    -------
    Case
    """
    file, gen_area, desc = SOURCES[name]
    path = Path(data_dir) / file
    case, _ = read_pst(path, saturation=True)   # the cases keep GENROU saturation
    if gen_area is None:
        gen_area = _slowest_mode_groups(case)
    bus_area = _nearest_areas(case, gen_area)
    buses = tuple(replace(b, area=bus_area.get(b.number, "")) for b in case.buses)
    gens = tuple(replace(g, pss=Device("pss", "none", {}, label=f"{g.name}.pss"))
                 for g in case.generators)
    case = replace(case, buses=buses, generators=gens)
    ties = [br for br in (*case.lines, *case.transformers)
            if bus_area[br.from_bus] != bus_area[br.to_bus]]
    outages = tuple(br.name for br in ties if _connected_without(case, br.name))
    strongest = min((br for br in ties if br.name in outages), key=lambda br: abs(br.x_pu))
    by_area: dict[str, list] = {}
    for ld in case.loads:
        by_area.setdefault(bus_area[ld.bus], []).append(ld)
    big = sorted(by_area, key=lambda a: -sum(ld.p_mw for ld in by_area[a]))[:2]
    sweep = tuple(max(by_area[a], key=lambda ld: ld.p_mw).name for a in big) \
        if len(big) == 2 else ()
    fbus, t_on, dur = _sw_fault(path)
    study = Study(fault_bus=fbus, fault_t_s=t_on, fault_duration_s=dur, t_end_s=20.0,
                  sweep_loads=sweep, tie_circuits=(strongest.name,),
                  observed_generator=case.generators[0].name,
                  notes="Data from the PSTess distribution (MIT licence); the assumed values "
                        "are listed in the header comment of this file.",
                  load_scaling=LOAD_SCALING, tie_outages=outages,
                  pss_units=tuple(g.name for g in case.generators
                                  if g.exciter.model != "none"))
    return replace(case, name=name, study=study, description=desc)


def header(name: str, data_dir: str | Path) -> str:
    """The header comment of the case file: source, licence and every assumed value."""
    file = SOURCES[name][0]
    _, rep = read_pst(Path(data_dir) / file, saturation=True)
    lines = [f"# {SOURCES[name][2]}.",
             "# Source: PSTess (Power System Toolbox, Sandia National Laboratories,",
             "# github.com/sandialabs/snl-pstess, data/, commit a207f9346497), file "
             f"{file};", "# MIT licence (copyright notice in the PSTess LICENSE file).",
             "# Written by: python -m pssynth.cases.pst_benchmarks <dir> (do not edit by "
             "hand).", "#",
             "# ASSUMED / CHANGED with respect to the PST data (import report of "
             "pssynth.interop.pst):"]
    seen = set()
    for e in rep.entries:
        if e.action in ("substituted", "ignored", "refused") and not e.record.startswith(
                "bus "):
            txt = f"{e.record}: {e.action}: {e.detail}"
            if txt not in seen:
                seen.add(txt)
                lines += ["#   " + w for w in textwrap.wrap(txt, 84, subsequent_indent="  ")]
    no_kv = sum(1 for e in rep.entries if e.record.startswith("bus ")
                and "1 kV assumed" in e.detail)
    n_bus = sum(1 for e in rep.entries if e.record.startswith("bus "))
    lines += [("#   buses: rated voltage (column 13) as in the file" if not no_kv else
               f"#   buses: rated voltage not in the file for {no_kv} of {n_bus} buses → 1 kV "
               "(per-unit data unaffected)"),
              "#   PSS slots: all empty (pss none; the file's PSS data are not in the case; "
              "import the .m file for them)",
              "#   areas: " + ("generator areas as in pssynth.cases.pst_benchmarks.SOURCES"
                             if SOURCES[name][1] else "the two coherent groups of the "
                             "slowest electromechanical mode") + "; other buses join the "
              "area of the nearest generator bus (shortest path in |x|)",
              f"#   envelope: load scaling {list(LOAD_SCALING)} (loads and non-slack "
              "dispatch) x (intact + each study.tie_outages branch out)",
              "#   study.tie_circuits: the inter-area tie of smallest reactance; "
              "t_end_s = 20 s; fault from the file's sw_con (no branch tripped)"]
    return "\n".join(lines) + "\n"


def write(data_dir: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    """Write the three case files; returns their paths."""
    from pssynth.powersys.casefile import dumps_case

    out = Path(out_dir) if out_dir else Path(__file__).parent / "data"
    paths = []
    for name in SOURCES:
        p = out / f"{name}.toml"
        p.write_text(header(name, data_dir) + dumps_case(build(name, data_dir)),
                     encoding="utf-8")
        paths.append(p)
    return paths


if __name__ == "__main__":  # pragma: no cover - maintenance tool
    for p in write(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else None):
        print(p)
