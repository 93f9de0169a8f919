"""Benchmark: linearization + all modes of two-area (and kundur), median of 7.

Prints wall and CPU time per step and the ratio to a reference computation run in
the same process (a dense eigen-decomposition of the same A with numpy, the floor that
any modal analysis pays). Run: ``python benchmarks/bench_linearize.py``.
"""

from __future__ import annotations

import os
import statistics
import time

import numpy as np

from pssynth import cases
from pssynth.powersys import linearize, solve_power_flow
from pssynth.powersys.modal import modal_analysis


def _time(fn, reps=7):
    walls, cpus = [], []
    for _ in range(reps):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus), out


def main() -> None:
    try:
        from threadpoolctl import threadpool_info
        threads = {i["internal_api"]: i["num_threads"] for i in threadpool_info()}
    except ImportError:  # pragma: no cover
        threads = "unknown"
    print(f"BLAS threads: {threads}; OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}; "
          f"load average {os.getloadavg()[0]:.2f}")
    for name in ("two-area", "two-area-weak", "kundur"):
        case = cases.load(name)
        pf = solve_power_flow(case)
        w_lin, c_lin, lin = _time(lambda: linearize(case, pf))
        w_mod, c_mod, m = _time(lambda: modal_analysis(lin))
        A = np.asarray(lin.A)
        w_ref, c_ref, _ = _time(lambda: np.linalg.eig(A))
        print(f"{name:14s} n={A.shape[0]:3d}  linearize {w_lin * 1e3:7.1f} ms (cpu "
              f"{c_lin * 1e3:6.1f})  modes {w_mod * 1e3:6.1f} ms (cpu {c_mod * 1e3:6.1f})  "
              f"total {1e3 * (w_lin + w_mod):7.1f} ms  = {(w_lin + w_mod) / w_ref:6.1f} x "
              f"numpy eig ({w_ref * 1e3:.2f} ms)")


if __name__ == "__main__":
    main()
