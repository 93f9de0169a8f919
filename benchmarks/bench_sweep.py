"""Serial against 2-process wall time of the standard 18-scenario sweep.

    PYTHONPATH=. python benchmarks/bench_sweep.py [--design D.json] [--t-end 30] [--workers 2]

Runs the standard sweep of the two-area case (9 load shares × intact / tie-out, plus the
base point) for "no PSS" and one design (default a fixed lead-lag PSS, K = −2 on every
machine) twice: in this process and with a process pool. Prints the wall time, the CPU
time (this process + children, from ``os.times``), the summed per-task CPU time, the
speed-up and the machine's load average before and after, and checks that both runs
give the same table. The machine's load matters: on a shared 2-core machine another
job's load takes CPU away from the pool, so read the speed-up next to the load and to
the CPU-time ratio (CPU time per wall second = the cores actually obtained).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import pandas as pd

from pssynth import cases
from pssynth.assess.design import Design
from pssynth.assess.scenarios import standard_sweep
from pssynth.assess.sweep import evaluate
from pssynth.powersys.models.pss import PssController

TIMING = ["wall_s", "cpu_s", "worker_pid"]


def _cpu() -> float:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def run(executor: str, case, designs, scenarios, t_end: float, workers: int):
    load0 = os.getloadavg()
    w0, c0 = time.perf_counter(), _cpu()
    res = evaluate(case, designs, scenarios, t_end_s=t_end, executor=executor,
                   workers=workers, keep_trajectories="none")
    wall, cpu = time.perf_counter() - w0, _cpu() - c0
    return res, {"executor": executor, "wall_s": wall, "cpu_s": cpu,
                 "task_cpu_s": float(res.table["cpu_s"].sum()),
                 "cores_obtained": cpu / wall, "load_before": load0,
                 "load_after": os.getloadavg()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", help="design JSON (default: K = -2 lead-lag on every machine)")
    ap.add_argument("--t-end", type=float, default=30.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", help="write the figures here")
    a = ap.parse_args()
    case = cases.load("two-area")
    if a.design:
        d = Design.load(a.design)
    else:
        d = Design(method="manual", case=case.name, label="K=-2",
                   controllers={g.name: PssController.lead_lag(tw_s=1.4, k=-2.0, t1_s=0.154,
                                                              t2_s=0.033)
                                for g in case.generators})
    scs = standard_sweep(case)
    print(f"{len(scs)} scenarios + base point × (no PSS + {d.name}), t_end {a.t_end} s, "
          f"{os.cpu_count()} CPUs, load {os.getloadavg()}")
    r1, s1 = run("serial", case, [d], scs, a.t_end, 1)
    print(json.dumps(s1))
    r2, s2 = run("processes", case, [d], scs, a.t_end, a.workers)
    print(json.dumps(s2))
    pd.testing.assert_frame_equal(r1.table.drop(columns=TIMING), r2.table.drop(columns=TIMING))
    out = {"serial": s1, "processes": s2, "speedup_wall": s1["wall_s"] / s2["wall_s"],
           "tasks": len(r1.table), "status_counts": r1.settings["status_counts"]}
    print(f"speed-up (wall) {out['speedup_wall']:.2f}x; cores obtained: serial "
          f"{s1['cores_obtained']:.2f}, {a.workers} processes {s2['cores_obtained']:.2f}; "
          "tables identical")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=2)


if __name__ == "__main__":
    main()
