"""Benchmark: full-order H-inf output feedback by LMIs (Theorem 4.2) vs Slycot Riccati.

Usage: python benchmarks/bench_hinf.py [--sizes 10 20 40 80] [--repeats 3]
       [--solvers CLARABEL SCS CVXOPT] [--budget-s 900]
       [--opt CLARABEL.direct_solve_method=qdldl ...]

Threads are pinned to 1 (OMP/OPENBLAS/MKL env vars set before numpy is imported): on a
2-core shared machine multi-threaded BLAS slows these computations down. Clarabel's
faer back end ignores those variables and starts one thread per core unless told
otherwise, so the benchmark passes ``max_threads=1`` to Clarabel (override with
``--opt CLARABEL.max_threads=0``). ``--opt SOLVER.key=value`` passes any other solver
setting (values parsed as int, float, bool or string); CVXOPT is the ``cvxopt`` extra
(``pip install pssynth[cvxopt]``). The load average is printed with the table.
For each size: LMI compile time (cvxpy canonicalisation, all phases) and solve time
(solver calls) per solver, the LMI gamma, and Slycot's time (bisection on SB10FD
existence + the suboptimal controller at 1.01 x optimum) and optimum; medians over
repeats (different random plants, A shifted by -1.0 I so that gamma* stays
moderate: ~2-55 for n = 10-40; with a -0.2 I shift gamma* reaches 1e5-1e6 at n = 40 and
Clarabel fails numerically on the LMIs, see the report). A size is skipped, with a message, once the
previous size's LMI time extrapolated by n^p exceeds the budget (p measured from the last
two sizes, at least 4.5).

Measured 2026-12-16 (2 cores shared with other jobs, load average 1-2, one thread),
solve time per design in s (median of 3 plants; one plant at n = 40), compile time
below 13 s throughout: n = 10: Clarabel 1.25, CVXOPT 2.83; n = 20: 16.0 / 38.1;
n = 40: 988 / 890 (gamma ratio to Slycot 1.0020 for both, certified). Time grows as
n^5.9 (Clarabel) and n^4.5 (CVXOPT) from 20 to 40, so n = 80 extrapolates to about
16 h and 6 h: not run. Clarabel's qdldl back end was 2x slower than faer at n = 20,
chordal decomposition off no faster.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
warnings.filterwarnings("ignore", message="Solution may be inaccurate")

from pssynth.synthesis.hinf import hinf_optimum_riccati, hinf_output_feedback, \
    hinfsyn_riccati  # noqa: E402
from tests.synthesis._plants import random_plant  # noqa: E402


def _parse_opts(items):
    """``["CLARABEL.max_threads=1", ...]`` -> ``{"CLARABEL": {"max_threads": 1}}``."""
    out = {}
    for it in items:
        try:
            key, val = it.split("=", 1)
            solver, name = key.split(".", 1)
        except ValueError:
            raise SystemExit(f"--opt: expected SOLVER.key=value, got {it!r}")
        low = val.lower()
        if low in ("true", "false"):
            v = low == "true"
        else:
            try:
                v = int(val)
            except ValueError:
                try:
                    v = float(val)
                except ValueError:
                    v = val
        out.setdefault(solver.upper(), {})[name] = v
    return out


def _exponent(hist, default=4.5):
    """Scaling exponent of the LMI time from the last two sizes (``default`` with one;
    measured here: ~4.5 for CVXOPT, ~5.9 for Clarabel, n = 20 -> 40)."""
    if len(hist) < 2:
        return default
    (n1, t1), (n2, t2) = hist[-2:]
    if n2 == n1 or t1 <= 0 or t2 <= 0:
        return default
    return max(float(np.log(t2 / t1) / np.log(n2 / n1)), default)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 20, 40, 80])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--solvers", nargs="+", default=["CLARABEL", "SCS"])
    ap.add_argument("--budget-s", type=float, default=900.0)
    ap.add_argument("--scs-max-iters", type=int, default=20000)
    ap.add_argument("--opt", nargs="*", default=[],
                    help="solver settings as SOLVER.key=value")
    a = ap.parse_args()
    opts = {"CLARABEL": {"max_threads": 1},
            "SCS": {"eps_abs": 1e-6, "eps_rel": 1e-6, "max_iters": a.scs_max_iters}}
    for k, v in _parse_opts(a.opt).items():
        opts.setdefault(k, {}).update(v)
    print("threads: OMP_NUM_THREADS=OPENBLAS_NUM_THREADS=MKL_NUM_THREADS=1; solver "
          f"options {opts}; load average {os.getloadavg()}")
    print(f"{'n':>4} {'solver':>9} {'compile_s':>10} {'solve_s':>9} {'gamma_lmi':>11} "
          f"{'gamma_ric':>11} {'ric_s':>7} {'time_ratio':>10} {'gamma_ratio':>11} "
          f"{'cert':>5}")
    last = {}
    for n in a.sizes:
        reps = a.repeats if n <= 20 else 1
        plants = [random_plant(n, 1000 * n + k, nu=2, ny=2, shift=1.0)
                  for k in range(reps)]
        ric = []
        for g in plants:
            t0 = time.perf_counter()
            gopt = hinf_optimum_riccati(g, rtol=1e-5)
            r = hinfsyn_riccati(g, gamma=1.01 * gopt)
            ric.append((time.perf_counter() - t0, gopt, r.certified))
        ric_s = statistics.median(x[0] for x in ric)
        for solver in a.solvers:
            if solver in last:
                n0, t0_ = last[solver][-1]
                est = t0_ * (n / n0) ** _exponent(last[solver])
                if est > a.budget_s:
                    print(f"{n:>4} {solver:>9}  skipped: extrapolated LMI time "
                          f"{est:.0f} s (n^{_exponent(last[solver]):.1f}) > budget "
                          f"{a.budget_s:.0f} s")
                    continue
            rows = []
            for g, (_, gopt, _) in zip(plants, ric):
                so = opts.get(solver.upper()) or None
                r = hinf_output_feedback(g, solver=solver, solver_options=so,
                                         raise_on_failure=False)
                rows.append((r.timings.get("compile_s", float("nan")),
                             r.timings.get("solve_s", float("nan")),
                             r.gamma if r.gamma else float("nan"), gopt,
                             r.certified))
            c = statistics.median(x[0] for x in rows)
            s = statistics.median(x[1] for x in rows)
            gl = statistics.median(x[2] for x in rows)
            gr = statistics.median(x[3] for x in rows)
            ratio_g = statistics.median(x[2] / x[3] for x in rows)
            ncert = sum(x[4] for x in rows)
            last.setdefault(solver, []).append((n, c + s))
            print(f"{n:>4} {solver:>9} {c:>10.2f} {s:>9.2f} {gl:>11.5g} {gr:>11.5g} "
                  f"{ric_s:>7.2f} {(c + s) / ric_s:>10.1f} {ratio_g:>11.5f} "
                  f"{ncert:>2}/{len(rows)}  load {os.getloadavg()[0]:.2f}", flush=True)


if __name__ == "__main__":
    main()
