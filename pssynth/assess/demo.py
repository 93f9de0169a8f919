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
report. The output folder holds ``index.html`` (links and the design table),
``demo.json`` (the same, machine-readable) and per case ``designs/``, ``results/`` and
``report/``.

``quick=True`` (the smoke run) reduces exactly this: load shares 0.25 and 0.75 only
(4 sweep scenarios + the base point instead of 18 + 1), 8 s simulations instead of the
case's 30 s, the NBO to at most 2 optimiser iterations on 5 s simulations (instead of
10 iterations on 20 s), and ``tune`` to one start over those 5 points (instead of 2
starts over the full sweep). The other designs are the same.
"""

from __future__ import annotations

import html
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Callable

from pssynth.assess.design import _jsonable
from pssynth.powersys.casefile import atomic_write_text

PLAN: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("two-area", ("static", "tune", "nbo", "conventional")),
    ("two-area-weak", ("dynamic", "h2hinf", "homotopy", "tune", "nbo", "conventional")),
)
#: NBO settings of the demo: 10 SLSQP iterations (each 5 simulations) on 20 s runs keep
#: the demo within minutes; ``pssynth design --method nbo`` uses the full defaults.
NBO_FULL = {"max_iter": 10, "t_end_s": 20.0}
NBO_QUICK = {"max_iter": 2, "t_end_s": 5.0}
QUICK_SHARES = (0.25, 0.75)
QUICK_T_END_S = 8.0


def _design(case, method: str, quick: bool, workers: int):
    from pssynth.assess.designs import run_design

    if method == "nbo":
        return run_design(case, "nbo", **(NBO_QUICK if quick else NBO_FULL), workers=workers)
    if method == "tune":
        # one PSS set for the operating points the sweep assesses
        spec = ("base," + ",".join(f"share={x:g}{t}" for t in ("", "/tie-out")
                                   for x in QUICK_SHARES)) if quick else "sweep"
        return run_design(case, "tune", scenarios=spec, starts=1 if quick else 2)
    return run_design(case, method)


def run_demo(output, *, quick: bool = False, workers: int = 2, scheduler: str | None = None,
             log: Callable[[str], None] = print, progress_factory=None) -> dict:
    """Run the demo into ``output`` (see the module notes); returns the summary dict."""
    from pssynth import cases
    from pssynth.assess.report import write_report
    from pssynth.assess.scenarios import standard_sweep
    from pssynth.assess.sweep import _dask_client_class, evaluate

    if scheduler:
        _dask_client_class(scheduler)       # before the designs: the extra is installed
    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    rows: list[dict] = []
    reports: list[dict] = []
    for case_name, methods in PLAN:
        case = cases.load(case_name)
        cdir = out / case_name
        (cdir / "designs").mkdir(parents=True, exist_ok=True)
        designs, failed = [], {}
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
            note = f"certified {cert.get('certified')}"
            if zeta is not None:
                note += f"; least damping {zeta:.4f}"
            if "cost" in cert:
                note += (f"; NBO cost J {cert.get('cost_start', float('nan')):.4g} -> "
                         f"{cert['cost']:.4g}")
            rows.append({"case": case_name, "design": m,
                         "status": "ok" if cert.get("certified") is not False
                         else "uncertified", "time_s": time.perf_counter() - t0,
                         "note": note})
            log(f"  {m}: {rows[-1]['note']} ({rows[-1]['time_s']:.1f} s)")
        scs = standard_sweep(case, shares=QUICK_SHARES if quick else None)
        log(f"{case_name}: sweep of {len(scs)} scenarios (+ base point) × "
            f"{len(designs) + 1} designs ...")
        t0 = time.perf_counter()
        kw = dict(t_end_s=QUICK_T_END_S if quick else None,
                  executor=scheduler or "processes", workers=workers)
        if progress_factory is not None:
            prog, cb = progress_factory(f"{case_name} sweep")
            with prog:
                res = evaluate(case, designs, scs, progress=cb, **kw)
        else:
            res = evaluate(case, designs, scs, **kw)
        res.save(cdir / "results")
        sweep_s = time.perf_counter() - t0
        log(f"  sweep done in {sweep_s:.0f} s; writing the report ...")
        index = write_report(res, cdir / "report", failed_designs=failed,
                             title=f"pssynth demo: {case_name}"
                                   + (" (quick run)" if quick else ""))
        reports.append({"case": case_name, "report": str(index.relative_to(out)),
                        "results": str((cdir / "results").relative_to(out)),
                        "sweep_s": sweep_s, "status_counts": res.settings["status_counts"]})
    wall = time.perf_counter() - t_start
    summary = {"quick": quick, "wall_s": wall, "designs": rows, "reports": reports,
               "index": str(out / "index.html")}
    atomic_write_text(out / "demo.json", json.dumps(_jsonable(summary), indent=2) + "\n")
    atomic_write_text(out / "index.html", _index_html(summary))
    return summary


def _index_html(s: dict) -> str:
    rows = "".join(
        f"<tr><td>{html.escape(r['case'])}</td><td>{html.escape(r['design'])}</td>"
        f"<td>{html.escape(r['status'])}</td><td>{r['time_s']:.1f}</td>"
        f"<td style='text-align:left'>{html.escape(r['note'])}</td></tr>" for r in s["designs"])
    reps = "".join(
        f"<li><a href='{html.escape(r['report'])}'>{html.escape(r['case'])}</a> — sweep "
        f"{r['sweep_s']:.0f} s, runs: {html.escape(json.dumps(r['status_counts']))}; "
        f"results in <code>{html.escape(r['results'])}</code></li>" for r in s["reports"])
    return ("<!doctype html><html><head><meta charset='utf-8'><title>pssynth demo</title>"
            "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}td,th{border:1px "
            "solid #ccc;padding:2px 6px}table{border-collapse:collapse}</style></head><body>"
            f"<h1>pssynth demo{' (quick run)' if s['quick'] else ''}</h1>"
            f"<p>Total {s['wall_s']:.0f} s.</p><h2>Reports</h2><ul>{reps}</ul>"
            "<h2>Designs</h2><table><tr><th>case</th><th>design</th><th>status</th>"
            f"<th>time (s)</th><th>note</th></tr>{rows}</table></body></html>\n")
