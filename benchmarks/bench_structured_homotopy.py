"""Benchmark of Algorithms IV+V (structured) and VI (homotopy) on power-size plants.

Plant like the four-machine PSS design plant: N = 4 subsystems of ~12 states, 1 input
and 1 measurement each, z of size 3 (two state outputs + control effort), w1 of size 2
(input disturbance + measurement noise), w0 of size 1 (state disturbance).

Run:  OMP_NUM_THREADS=1 /work/venv/bin/python benchmarks/bench_structured_homotopy.py
Single-threaded BLAS is forced below (before numpy is imported).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "synthesis"))
from _randplants import random_interconnected  # noqa: E402

from pssynth.synthesis.homotopy import homotopy_hinf  # noqa: E402
from pssynth.synthesis.structure import FixedStructure, lead_lag  # noqa: E402
from pssynth.synthesis.structured import structured_h2hinf  # noqa: E402


def plant(n_i, seed=0):
    return random_interconnected(seed, N=4, n_i=n_i, coupling=0.15, n_w0=1, n_w1=2,
                                 n_z=3, stable=True, damping=0.2)


def run_structured(g, n0):
    t = time.perf_counter()
    r = structured_h2hinf(g, FixedStructure.uniform(lead_lag(0.29), 4), n_w0=n0,
                          raise_on_failure=False)
    return time.perf_counter() - t, r


def run_homotopy(g, order):
    t = time.perf_counter()
    r = homotopy_hinf(g, [order] * 4, raise_on_failure=False)
    return time.perf_counter() - t, r


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sizes", default="3,6,12")
    ap.add_argument("--order", type=int, default=2)
    args = ap.parse_args()
    try:
        from threadpoolctl import threadpool_info
        thr = [(d.get("internal_api"), d.get("num_threads")) for d in threadpool_info()]
    except ImportError:
        thr = "threadpoolctl not installed"
    print("threads:", {k: os.environ[k] for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")},
          thr)
    sizes = [int(s) for s in args.sizes.split(",")]
    rows = []
    for n_i in sizes:
        g, n0 = plant(n_i)
        ts, th = [], []
        for _ in range(args.repeat):
            t1, rs = run_structured(g, n0)
            t2, rh = run_homotopy(g, min(args.order, n_i))
            ts.append(t1)
            th.append(t2)
        rows.append((g.n, statistics.median(ts), statistics.median(th)))
        print(f"n = {g.n:3d}: structured {statistics.median(ts):7.2f} s (route {rs.route}, "
              f"success {rs.success}, ||Tzw1|| {rs.hinf_norm} < gamma {rs.gamma}, "
              f"||Tzw0||2 {rs.h2_norm if rs.h2_norm is None else round(rs.h2_norm, 4)}) | "
              f"homotopy {statistics.median(th):7.2f} s (lambda {rh.lambda_reached:.3g}, "
              f"success {rh.success}, gamma/gamma* {rh.ratio}, steps "
              f"{len(rh.iterations) - 1})", flush=True)
    if len(rows) >= 2:
        n = np.log([r[0] for r in rows])
        for k, name in ((1, "structured"), (2, "homotopy")):
            slope = np.polyfit(n, np.log([r[k] for r in rows]), 1)[0]
            print(f"{name}: time ~ n^{slope:.2f}")


if __name__ == "__main__":
    main()
