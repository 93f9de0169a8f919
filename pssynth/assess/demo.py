"""``pssynth demo``: the dissertation's whole workflow on the built-in cases.

========================  ==========================================================
case                      designs
========================  ==========================================================
``two-area``              static LMI gains (Sec. 5.2, Algorithm I)
``two-area-weak``         dynamic (Sec. 5.3, Algorithms II–III), structured H2/H∞
                          (Sec. 5.4, IV–V), homotopy (Sec. 5.5, VI)
both                      the multi-scenario ``tune`` over the sweep's operating points
                          (the yardstick of the same decentralized structure); baselines:
                          no PSS, NBO (Appendix B), conventional residue PSS
========================  ==========================================================

Every design is tried on its own; one that fails (infeasible, not certified, solver
error) is listed with its reason and the demo goes on. Then, per case, the standard
sweep (nine load shares × intact / one tie circuit out, plus the base point) and the
report. The output folder holds ``index.html`` (per case the verdict: the designs ranked
by worst-case least damping, where it binds, the heat map whose cells link to the
responses at their condition; then the design runs),
``summary.json`` (the verdict, machine-readable: :mod:`pssynth.assess.summary`),
``demo.json`` (the run: the design rows, timings, run counts) and per case
``designs/``, ``results/`` and ``report/``.

``quick=True`` (the smoke run) reduces exactly this: load shares 0.25 and 0.75 only
(4 sweep scenarios + the base point instead of 18 + 1), 8 s simulations instead of the
case's 30 s, the NBO to at most 2 optimiser iterations on 5 s simulations (instead of
10 iterations on 20 s), ``tune`` to one start over those 5 points (instead of 2
starts over the full sweep) and the homotopy to steps of 0.2 in lambda without the
final polish of the norm (its certificate and damping region as in the full run). The
other designs are the same.

The sweep keeps every run's trajectory (those off the base point sampled every
:data:`TRAJECTORY_STEP_S`), so that every cell of the heat map links to the responses
at its condition (``report/responses.html``).
"""

from __future__ import annotations

import html
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Callable

from pssynth.assess.design import _jsonable
from pssynth.assess.report import certified_words
from pssynth.powersys.casefile import atomic_write_text

PLAN: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("two-area", ("static", "tune", "nbo", "conventional")),
    ("two-area-weak", ("dynamic", "h2hinf", "homotopy", "tune", "nbo", "conventional")),
)
#: NBO settings of the demo: 10 SLSQP iterations (each 5 simulations) on 20 s runs keep
#: the demo within minutes; ``pssynth design --method nbo`` uses the full defaults.
NBO_FULL = {"max_iter": 10, "t_end_s": 20.0}
NBO_QUICK = {"max_iter": 2, "t_end_s": 5.0}
#: The quick run's homotopy: steps of 0.2 in lambda (instead of 0.1) and no polish of the
#: norm at lambda = 1 (the certificate never depends on it; the damping-region step still
#: runs): two-area-weak certified at 5.0 % least damping either way, in a quarter of the
#: time.
HOMOTOPY_QUICK = {"polish_iters": 0, "step": 0.2}
QUICK_SHARES = (0.25, 0.75)
QUICK_T_END_S = 8.0
#: Sampling step of the kept trajectories of the conditions other than the base point
#: (every condition's responses are drawn; the base point's are kept whole).
TRAJECTORY_STEP_S = 0.05
#: The index names the slow modes a design moves or adds below this damping ratio (the
#: report's table has them all).
SLOW_CONCERN = 0.2


def _design(case, method: str, quick: bool, workers: int):
    from pssynth.assess.designs import run_design

    if method == "nbo":
        return run_design(case, "nbo", **(NBO_QUICK if quick else NBO_FULL), workers=workers)
    if method == "homotopy" and quick:
        return run_design(case, "homotopy", **HOMOTOPY_QUICK)
    if method == "tune":
        # one PSS set for the operating points the sweep assesses
        spec = ("base," + ",".join(f"share={x:g}{t}" for t in ("", "/tie-out")
                                   for x in QUICK_SHARES)) if quick else "sweep"
        return run_design(case, "tune", scenarios=spec, starts=1 if quick else 2)
    return run_design(case, method)


def run_demo(output, *, quick: bool = False, workers: int = 2, scheduler: str | None = None,
             log: Callable[[str], None] = print, progress_factory=None) -> dict:
    """Run the demo into ``output`` (see the module notes); returns the summary dict.

    ``output`` is claimed first and sealed by its ``manifest.json`` last
    (:mod:`pssynth.assess.folders`): a rerun clears the files of the earlier run, and a
    non-empty folder no pssynth run wrote is refused before any work.
    """
    from pssynth import cases
    from pssynth.assess.report import (heatmap_html, response_links, scenario_links,
                                       status_words, verdict_html, write_report)
    from pssynth.assess.summary import case_summary, ranked, write_summary
    from pssynth.assess.sweep import _unique_names
    from pssynth.assess.scenarios import standard_sweep
    from pssynth.assess.sweep import _dask_client_class, evaluate

    if scheduler:
        _dask_client_class(scheduler)       # before the designs: the extra is installed
    from pssynth.assess.folders import claim_folder, seal_folder

    out = claim_folder(output, what="demo")   # before any work: refuse a foreign folder
    t_start = time.perf_counter()
    rows: list[dict] = []
    reports: list[dict] = []
    cases_summary: dict[str, dict] = {}
    pages: dict[str, dict] = {}
    verdict: list[str] = []
    for case_name, methods in PLAN:
        case = cases.load(case_name)
        cdir = out / case_name
        (cdir / "designs").mkdir(parents=True, exist_ok=True)
        designs, failed, made = [], {}, []
        for m in methods:
            log(f"{case_name}: designing {m} ...")
            t0 = time.perf_counter()
            try:
                d = _design(case, m, quick, workers)
            except Exception as exc:  # noqa: BLE001 - a failed design is a result
                why = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
                failed[m] = why
                rows.append({"case": case_name, "design": m, "status": "failed",
                             "time_s": time.perf_counter() - t0, "note": why})
                log(f"  {m} failed: {why}")
                continue
            if not (d.timings or {}).get("total_s"):
                d = replace(d, timings={**dict(d.timings or {}),
                                        "total_s": time.perf_counter() - t0})
            d.save(cdir / "designs" / f"{m}.json")
            designs.append(d)
            cert = d.certificate or {}
            chk = cert.get("full_model_check") or {}
            zeta = chk.get("min_damping", cert.get("min_damping"))
            note = f"certified: {certified_words(d)}"
            if zeta is not None:
                note += f"; least damping {100 * zeta:.2f} % at the case as loaded"
            if cert.get("worst_min_damping") is not None:
                note += (f", {100 * cert['worst_min_damping']:.2f} % at worst over its "
                         f"{len(cert.get('scenarios') or [])} design scenarios")
            if "cost" in cert:
                note += (f"; NBO cost J {cert.get('cost_start', float('nan')):.4g} -> "
                         f"{cert['cost']:.4g}")
            rows.append({"case": case_name, "design": m,
                         "status": "ok" if cert.get("certified") is not False
                         else "uncertified", "time_s": time.perf_counter() - t0,
                         "note": note})
            made.append(m)
            log(f"  {m}: {rows[-1]['note']} ({rows[-1]['time_s']:.1f} s)")
        scs = standard_sweep(case, shares=QUICK_SHARES if quick else None)
        log(f"{case_name}: sweep of {len(scs)} scenarios (+ base point) × "
            f"{len(designs) + 1} designs ...")
        t0 = time.perf_counter()
        kw = dict(t_end_s=QUICK_T_END_S if quick else None,
                  executor=scheduler or "processes", workers=workers,
                  keep_trajectories="all", trajectory_step_s=TRAJECTORY_STEP_S)
        if progress_factory is not None:
            prog, cb = progress_factory(f"{case_name} sweep")
            with prog:
                res = evaluate(case, designs, scs, progress=cb, **kw)
        else:
            res = evaluate(case, designs, scs, **kw)
        res.save(cdir / "results")
        sweep_s = time.perf_counter() - t0
        log(f"  sweep done in {sweep_s:.0f} s; writing the report ...")
        names = _unique_names(designs)
        times = {n: r["time_s"] for n, r in zip(names, [r for r in rows if r["case"] ==
                                                         case_name and r["status"] != "failed"])}
        index = write_report(res, cdir / "report", failed_designs=failed,
                             title=f"pssynth demo: {case_name}"
                                   + (" (quick run)" if quick else ""),
                             design_files={n: f"../designs/{m}.json"
                                           for n, m in zip(names, made)},
                             design_times=times)
        cs = case_summary(res, {n: f"{case_name}/designs/{m}.json"
                                for n, m in zip(names, made)})
        cases_summary[case_name] = cs
        rep_dir = (cdir / "report").relative_to(out).as_posix()
        cells = {k: f"{rep_dir}/{u}" for k, u in response_links(res).items()}
        pages[case_name] = {
            "verdict": verdict_html(res, cs, failed=failed, times=times,
                                    link=scenario_links(cells)),
            "status": status_words(res.table),
            "heatmap": heatmap_html(res.table, [e["name"] for e in ranked(cs["designs"])],
                                    cells),
            "heatmap_png": f"{rep_dir}/heatmap.png",
            "slow": _slow_words(res), "slow_link": f"{rep_dir}/index.html#slow"}
        verdict.append(verdict_line(case_name, cs))
        reports.append({"case": case_name, "report": str(index.relative_to(out)),
                        "results": str((cdir / "results").relative_to(out)),
                        "sweep_s": sweep_s, "status_counts": res.settings["status_counts"]})
    wall = time.perf_counter() - t_start
    summary = {"quick": quick, "wall_s": wall, "designs": rows, "reports": reports,
               "verdict": verdict, "index": str(out / "index.html"),
               "summary": str(out / "summary.json")}
    write_summary(out / "summary.json", cases_summary)
    atomic_write_text(out / "demo.json", json.dumps(_jsonable(summary), indent=2) + "\n")
    atomic_write_text(out / "index.html", _index_html(summary, pages))
    seal_folder(out, what="demo")
    return summary


def verdict_line(case_name: str, cs: dict) -> str:
    """One line: the best design of a case, its worst case and where it binds."""
    from pssynth.assess.summary import ranked
    from pssynth.assess.sweep import NO_PSS

    r = ranked(cs["designs"])
    best = next((e for e in r if e["name"] != NO_PSS and
                 e["worst_least_damping"] is not None), None)
    ref = next((e for e in r if e["name"] == NO_PSS), None)
    ref_txt = (f"; no PSS {100 * ref['worst_least_damping']:.2f} %"
               if ref and ref["worst_least_damping"] is not None else "")
    if best is None:
        return f"{case_name}: no design with a least-damping figure{ref_txt}"
    return (f"{case_name}: best {best['name']}, worst-case least damping "
            f"{100 * best['worst_least_damping']:.2f} % at {best['binding_scenario']} "
            f"({best['feasible_scenarios']} feasible conditions; base point "
            f"{100 * best['base_least_damping']:.2f} %){ref_txt}")


def _slow_words(res) -> list[str]:
    """The sentences on the slow modes a case's designs move or add (base point), those
    below :data:`SLOW_CONCERN` damping only."""
    from pssynth.assess.report import base_modes
    from pssynth.assess.slow_modes import slow_mode_table, slow_mode_words
    from pssynth.assess.sweep import NO_PSS

    modes = base_modes(res)
    return slow_mode_words(slow_mode_table(modes, NO_PSS), concern=SLOW_CONCERN) \
        if NO_PSS in modes else []


def _index_html(s: dict, pages: dict[str, dict]) -> str:
    from pssynth.assess.report import _CSS, HEATMAP_CAPTION

    esc = html.escape
    rows = "".join(
        f"<tr><td>{esc(r['case'])}</td><td>{esc(r['design'])}</td>"
        f"<td>{esc(r['status'])}</td><td>{r['time_s']:.1f}</td>"
        f"<td style='text-align:left'>{esc(r['note'])}</td></tr>" for r in s["designs"])
    body = []
    for r in s["reports"]:
        p = pages.get(r["case"], {})
        rep = esc(r["report"])
        body.append(
            f"<h2>{esc(r['case'])} — <a href='{rep}'>full report</a></h2>"
            + p.get("verdict", "")
            + (f"<div id='hm-{esc(r['case'])}'>{p['heatmap']}</div><p class='note'>"
               f"{HEATMAP_CAPTION} As a figure: <a href='{esc(p['heatmap_png'])}'>"
               "heatmap.png</a>.</p>" if p.get("heatmap") else "")
            + (f"<p><b>Slow modes</b> (below 0.2 Hz, at the base point, damped below "
               f"{100 * SLOW_CONCERN:g} %; <a href='"
               f"{esc(p['slow_link'])}'>table</a>): {' '.join(esc(x) for x in p['slow'])}"
               "</p>" if p.get("slow") else "")
            + f"<p class='note'>Sweep: {' '.join(esc(x) for x in p.get('status', []))} "
            f"{r['sweep_s']:.0f} s; results in <code>{esc(r['results'])}</code>.</p>")
    lines = "".join(f"<li>{esc(v)}</li>" for v in s.get("verdict", []))
    return ("<!doctype html><html><head><meta charset='utf-8'><title>pssynth demo</title>"
            f"<style>{_CSS}</style></head><body>"
            f"<h1>pssynth demo{' (quick run)' if s['quick'] else ''}</h1>"
            f"<ul>{lines}</ul><p class='note'>Total {s['wall_s']:.0f} s. Machine-readable: "
            "<a href='summary.json'>summary.json</a> (the verdict), <a href='demo.json'>"
            "demo.json</a> (the run).</p>" + "".join(body)
            + "<h2>Design runs</h2><table class='t'><tr><th>case</th><th>design</th>"
            f"<th>status</th><th>time (s)</th><th>note</th></tr>{rows}</table>"
            "</body></html>\n")
