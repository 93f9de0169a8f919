"""Wall time of the same fault simulation in pssynth and in ANDES, median of 3, one run.

Case: ANDES's bundled ``kundur/kundur_full.xlsx`` (4 GENROU, EXDC2, TGOV1), read by
both tools from the same file. Event: bolted 3-phase fault at bus 8 (x_f = 1e-4 pu on
the system base in both), 1.0 s, cleared after 0.1 s; 10 s simulated; fixed step
10 ms, implicit trapezoidal rule in both (ANDES's default method). ANDES is timed with
its default Newton tolerance (1e-4) and with the 1e-8 that the validation tests use
(then with its power flow solved to 1e-12, else its initialisation check fails)
(pssynth's default Newton tolerance is 1e-8 on the update).

Timed separately:

- "import": reading the case (pssynth ``load_any``; ANDES ``andes.load`` + ``setup``
  with its generated code already cached);
- "run": power flow + initialisation + time-domain simulation (pssynth
  ``solve_power_flow`` + ``simulate``; ANDES ``PFlow.run`` + ``TDS.run``).

Run: ``PYTHONPATH=. python benchmarks/bench_vs_andes.py``  (needs andes installed)
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np

REPEAT = 3
T_END_S = 10.0
STEP_S = 0.01
FAULT_BUS, T_ON_S, DURATION_S, XF = 8, 1.0, 0.1, 1e-4


def case_path() -> Path:
    import andes

    return Path(andes.__file__).parent / "cases" / "kundur" / "kundur_full.xlsx"


def run_pssynth(path: Path):
    from pssynth.interop import load_any
    from pssynth.powersys import Fault, simulate, solve_power_flow

    t0 = time.perf_counter()
    case, _ = load_any(path)
    t1 = time.perf_counter()
    pf = solve_power_flow(case)
    tr = simulate(case, pf, events=[Fault(bus=FAULT_BUS, t_on_s=T_ON_S,
                                          duration_s=DURATION_S, z_pu=complex(0.0, XF))],
                  t_end_s=T_END_S, step_s=STEP_S)
    t2 = time.perf_counter()
    pg = {g.bus: np.asarray(tr[f"{g.name}.Pg"]) for g in case.generators}
    return t1 - t0, t2 - t1, np.asarray(tr.t_s), pg, dict(tr.stats)


def run_andes(path: Path, tol: float | None):
    import andes

    andes.config_logger(stream_level=40)
    t0 = time.perf_counter()
    ss = andes.load(str(path), setup=False, no_output=True, default_config=True)
    ss.add("Fault", dict(bus=FAULT_BUS, tf=T_ON_S, tc=T_ON_S + DURATION_S, xf=XF, rf=0.0))
    ss.setup()
    ss.Toggler.u.v[:] = 0.0            # the case's own line trip at 2 s is switched off
    t1 = time.perf_counter()
    if tol is not None:   # ANDES checks the initial residuals against TDS.config.tol
        ss.PFlow.config.tol = min(tol, 1e-6) * 1e-4
    ss.PFlow.run()
    ss.TDS.config.tf = T_END_S
    ss.TDS.config.tstep = STEP_S
    ss.TDS.config.no_tqdm = 1
    if tol is not None:
        ss.TDS.config.tol = tol
    ss.TDS.run()
    t2 = time.perf_counter()
    if ss.exit_code != 0:
        raise RuntimeError(f"ANDES TDS failed (exit code {ss.exit_code})")
    t = np.asarray(ss.dae.ts.t)
    y = np.asarray(ss.dae.ts.y)
    pg = {int(b): y[:, a] for b, a in zip(ss.GENROU.bus.v, ss.GENROU.Pe.a)}
    return t1 - t0, t2 - t1, t, pg, {"steps": len(t)}


def agreement(ta, pa, tp, pp) -> float:
    """Largest |ΔPg| / swing over the machines, event instants left out."""
    keep = (np.abs(ta - T_ON_S) > 1e-9) & (np.abs(ta - T_ON_S - DURATION_S) > 1e-9)
    worst = 0.0
    for bus, a in pa.items():
        b = np.interp(ta[keep], tp, pp[bus])
        worst = max(worst, float(np.max(np.abs(a[keep] - b)) / np.ptp(a)))
    return worst


def main() -> None:
    import andes

    path = case_path()
    results = {}
    runs = {"pssynth": lambda: run_pssynth(path),
            "andes tol 1e-4 (default)": lambda: run_andes(path, None),
            "andes tol 1e-8": lambda: run_andes(path, 1e-8)}
    last = {}
    for label, fn in runs.items():
        imp, run = [], []
        for _ in range(REPEAT):
            i, r, t, pg, st = fn()
            imp.append(i)
            run.append(r)
        results[label] = (statistics.median(imp), statistics.median(run), st)
        last[label] = (t, pg)
    print(f"Kundur (ANDES kundur_full.xlsx), bolted fault at bus {FAULT_BUS}, {T_ON_S} s + "
          f"{DURATION_S} s, {T_END_S} s simulated, fixed step {STEP_S * 1e3:g} ms; "
          f"median of {REPEAT}; andes {andes.__version__}")
    for label, (imp, run, st) in results.items():
        print(f"  {label:26s} import {imp:6.2f} s   PF + simulation {run:6.2f} s   "
              f"({T_END_S / run:5.2f}x real time)")
    ps = results["pssynth"][1]
    for label in runs:
        if label == "pssynth":
            continue
        ratio = results[label][1] / ps
        dev = agreement(*last[label], *last["pssynth"])
        print(f"  speed ratio {label} / pssynth: {ratio:5.2f} (pssynth is {ratio:.2f}x "
              f"{'faster' if ratio > 1 else 'slower'}); Pg agreement: max |ΔPg| = "
              f"{100 * dev:.2f} % of the swing")


if __name__ == "__main__":
    main()
