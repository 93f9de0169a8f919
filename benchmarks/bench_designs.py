"""Wall and CPU time of each LMI PSS design on its dissertation case (median of 3).

static on two-area (Sec. 5.2); dynamic (order 2), h2hinf (T2 = 0.29 s) and homotopy
(order 2) on two-area-weak (Secs. 5.3-5.5). A run that ends in a typed error (e.g. a
design that is certified but not useful) is timed to the error and reported with it.

Run:  python benchmarks/bench_designs.py [--repeat 3] [method ...]
Single-threaded BLAS is forced below (before numpy is imported) and printed.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from pssynth import cases  # noqa: E402
from pssynth.assess.designs import run_design  # noqa: E402

PLAN = {"static": ("two-area", {}), "dynamic": ("two-area-weak", {"order": 2}),
        "h2hinf": ("two-area-weak", {"t2_s": 0.29}),
        "homotopy": ("two-area-weak", {"order": 2})}
AIM_S = {"static": 10.0, "dynamic": 60.0, "h2hinf": 60.0, "homotopy": 60.0}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("methods", nargs="*", default=list(PLAN))
    a = ap.parse_args()
    print(f"threads: OMP={os.environ['OMP_NUM_THREADS']} "
          f"OPENBLAS={os.environ['OPENBLAS_NUM_THREADS']}; load average "
          f"{os.getloadavg()[0]:.1f}; median of {a.repeat}")
    print(f"{'method':9s} {'case':14s} {'wall_s':>8s} {'cpu_s':>8s} {'aim_s':>6s}  outcome")
    for m in a.methods:
        cname, opts = PLAN[m]
        walls, cpus, outcome = [], [], ""
        for _ in range(a.repeat):
            case = cases.load(cname)
            w0, c0 = time.perf_counter(), time.process_time()
            try:
                d = run_design(case, m, **opts)
                chk = d.certificate["full_model_check"]
                outcome = (f"certified, least zeta {d.certificate['open_loop_check']['min_damping']:.4f}"
                           f" -> {chk['min_damping']:.4f}")
            except Exception as exc:  # timed to the typed error
                outcome = f"{type(exc).__name__}: {str(exc)[:90]}"
            walls.append(time.perf_counter() - w0)
            cpus.append(time.process_time() - c0)
        print(f"{m:9s} {cname:14s} {statistics.median(walls):8.2f} "
              f"{statistics.median(cpus):8.2f} {AIM_S[m]:6.0f}  {outcome}", flush=True)


if __name__ == "__main__":
    main()
