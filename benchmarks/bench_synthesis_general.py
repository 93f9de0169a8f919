"""Benchmark: Algorithms I and II-III at scale on random decentralized plants.

Plants from ``pssynth.synthesis.testing.random_stabilisable_plant`` (a decentralized
static stabiliser exists by construction), N stations x n_i states, one input and one
output per station, dense interconnection (H_i = M_i of full rank, the largest LMI:
size 2n for Algorithm I, about 3n for Algorithm II's LMI-C (5.40)). Sizes: 2 x 12
(n = 24), 4 x 12 (48), 8 x 12 (96), 16 x 10 (160). Algorithms II-III design one
controller state per station.

Each run is a fresh subprocess (so that its peak RSS is its own), pinned to one core
(``--core``, default 1) with BLAS single-threaded. Printed per run: wall time, CPU
time, peak memory, route (Clarabel on the whole cone or the structured barrier of
``pssynth.synthesis._blocklmi``), whether the independent numpy certificate holds
(eigenvalues of the full closed loop, the LMI (5.19) or the BMI (5.35) re-evaluated at
the returned controller), the least xi_i, the closed loop's spectral abscissa
(recomputed here in numpy), and - where both routes run - the ratio of the barrier's
optimum to Clarabel's on the same convex problem (Algorithm I: sum gamma_i of (5.19);
Algorithms II-III: Algorithm II's step 0 (5.48), after which each route follows its
own iterates). Clarabel is run only up to n = 48.

Measured (``python benchmarks/bench_synthesis_general.py``, one run each, core 1
shared with other jobs, time_scales=1):

=========  ============  =====================  ======================  ==========
n          algorithm     barrier                Clarabel                least xi_i
=========  ============  =====================  ======================  ==========
24         I             1.0 s / 110 MB         2.0 s / 123 MB          3.51
48         I             4.6 s / 127 MB         40.5 s / 541 MB         3.81
96         I             6.1 s / 191 MB         -                       4.37
160        I             27.0 s / 272 MB        -                       5.29
24         II-III        4.2 s / 163 MB         6.5 s / 225 MB          2.69
48         II-III        13.9 s / 179 MB        115.9 s / 1758 MB       3.16
96         II-III        17.5 s / 364 MB        - (> 600 s, 17.9 GB)    3.59
160        II-III        44.7 s / 622 MB        -                       4.23
=========  ============  =====================  ======================  ==========

All certified; the optimum ratios were 0.99999 (I) and 1.0000000 (II step 0). The
Clarabel figure at n = 96 for II-III is from an earlier measurement (not re-run).
With ``--time-scales 10`` (badly scaled states) II-III at n = 96 certifies by
eigenvalues only (least xi_i 0.0023) in 536 s wall, 358 s CPU, 364 MB.

``--hinf``: Algorithms VI (order 0) and IV-V (static gain) on the same plants with
PSS-like w -> z channels, their closed-loop norms against gamma* and against a
multi-start nonsmooth optimum of the same static decentralized gain
(``benchmarks/synthesis_hinf_scale.py``). Measured at n = 96 (core shared): VI 113 s,
IV-V 56 s, both 1.730 gamma* and within 1.0002 of the nonsmooth optimum (which is
itself 1.730 gamma*: the static decentralized structure's limit on these plants).
Sum gamma_i of Algorithms I-III is not an H-infinity norm; their results report the
closed loop's norm where the plant has channels (``bounds["hinf_norm"]``).

Usage::

    python benchmarks/bench_synthesis_general.py [--quick] [--core 1] [--repeats 1]
        [--algorithms I,II-III] [--hinf] [--json out.json]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
           "RAYON_NUM_THREADS", "VECLIB_MAXIMUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
SIZES = [(2, 12), (4, 12), (8, 12), (16, 10)]
CLARABEL_MAX_N = 48


def one(N: int, ni: int, route: str, seed: int, time_scales: float,
        alg: str = "I") -> dict:
    """One design (``alg`` "I": Algorithm I; "II-III": Algorithms II + III with one
    controller state per station) in this process; returns the figures."""
    import resource
    import time

    import numpy as np

    sys.path.insert(0, ROOT)
    from pssynth.synthesis.algorithms.algorithm1_static import static_output_feedback
    from pssynth.synthesis.algorithms.algorithm2_3_dynamic import (
        dynamic_output_feedback, full_closed_loop)
    from pssynth.synthesis.testing import random_stabilisable_plant

    rng = np.random.default_rng(seed)
    known = random_stabilisable_plant(rng, [(ni, 1, 1)] * N, coupling=0.8,
                                      time_scales=time_scales)
    p = known.plant
    t0 = time.perf_counter()
    ab = float("nan")
    if alg == "I":
        r = static_output_feedback(p, solver=route, raise_on_failure=False)
        wall = time.perf_counter() - t0
        if r.F is not None:
            ab = float(np.max(np.linalg.eigvals(p.A + p.B @ r.F @ p.C).real))
    else:
        r = dynamic_output_feedback(p, 1, solver=route, raise_on_failure=False)
        wall = time.perf_counter() - t0
        if r.controller is not None:     # eigenvalues of the full loop, here in numpy
            ab = float(np.max(np.linalg.eigvals(full_closed_loop(p, r.controller)).real))
    return {"algorithm": alg, "N": N, "n_i": ni, "n": p.n, "route": r.solver.get("name"),
            "seed": seed,
            "time_scales": time_scales, "wall_s": wall,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "cpu_s": resource.getrusage(resource.RUSAGE_SELF).ru_utime
            + resource.getrusage(resource.RUSAGE_SELF).ru_stime,
            "certified": bool(r.success and r.certified), "sum_gamma": r.gamma,
            "xi_min": min(r.xi) if r.xi else None, "abscissa": ab,
            "step0_objective": r.iterations[0].get("objective")
            if alg != "I" and r.iterations else None,
            "newton_or_iterations": r.iterations[-1].get("inner_iterations")
            if r.iterations else None, "message": r.message[:160]}


def run_sub(args: list[str], core: int) -> dict:
    cmd = [sys.executable, os.path.abspath(__file__), "--one", *args]
    env = dict(os.environ, PYTHONPATH=ROOT)
    out = subprocess.run(["taskset", "-c", str(core), *cmd], capture_output=True,
                         text=True, env=env, timeout=3600)
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1:] or ["?"], "args": args}
    return json.loads(out.stdout.strip().splitlines()[-1])


def _hinf(a):
    """The H-infinity rows (``--hinf``), or one of them in this process (``--hinf-one``)."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    sys.path.insert(0, ROOT)
    import synthesis_hinf_scale as hs

    if a.hinf_one:
        print(json.dumps(hs.hinf_one(int(a.hinf_one[0]), int(a.hinf_one[1]), 0),
                         default=float))
        return
    rows = hs.run(SIZES[:3] if a.quick else SIZES, a.core, os.path.abspath(__file__), ROOT)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1, default=float)


def _size(a, alg: str, N: int, ni: int) -> list:
    """The runs of one algorithm at one size (the barrier route, and Clarabel up to
    n = CLARABEL_MAX_N); prints them and, for Algorithm I, the ratio of the optima."""
    import numpy as np

    routes = ["barrier"] + (["CLARABEL"] if N * ni <= CLARABEL_MAX_N else [])
    res, rows = {}, []
    for route in routes:
        reps = [run_sub([str(N), str(ni), route, "0", str(a.time_scales), alg], a.core)
                for _ in range(a.repeats)]
        ok = [x for x in reps if "error" not in x]
        if not ok:
            print(f"  {N:2d} x {ni:2d} {route:8s}: failed {reps[0]}")
            continue
        med = dict(ok[0], wall_s=float(np.median([x["wall_s"] for x in ok])),
                   cpu_s=float(np.median([x["cpu_s"] for x in ok])),
                   peak_rss_mb=float(np.median([x["peak_rss_mb"] for x in ok])))
        res[route] = med
        rows.append(med)
        xi = "-" if med["xi_min"] is None else f"{med['xi_min']:.3g}"
        print(f"  {N:2d} x {ni:2d} (n = {med['n']:3d}) {med['route']:8s}: "
              f"{med['wall_s']:7.1f} s (cpu {med['cpu_s']:.1f} s)  "
              f"{med['peak_rss_mb']:6.0f} MB  certified="
              f"{med['certified']}  least xi_i={xi}  abscissa="
              f"{med['abscissa']:.3g}  sum_gamma={med['sum_gamma']}", flush=True)
    if alg != "I" and "barrier" in res and "CLARABEL" in res and \
            res["CLARABEL"]["step0_objective"]:
        # Algorithm II's step 0 (eq. 5.48 at X_k = Y_k = I) is one convex problem on
        # both routes; the later iterates (and so the designs) follow their own paths
        ratio = res["barrier"]["step0_objective"] / res["CLARABEL"]["step0_objective"]
        print(f"      barrier / Clarabel: step-0 optimum ratio {ratio:.7f}, speed-up "
              f"{res['CLARABEL']['wall_s'] / res['barrier']['wall_s']:.2f}x, memory "
              f"ratio {res['barrier']['peak_rss_mb'] / res['CLARABEL']['peak_rss_mb']:.2f}")
    if alg == "I" and "barrier" in res and "CLARABEL" in res and \
            res["CLARABEL"]["sum_gamma"]:
        ratio = res["barrier"]["sum_gamma"] / res["CLARABEL"]["sum_gamma"]
        speed = res["CLARABEL"]["wall_s"] / res["barrier"]["wall_s"]
        print(f"      barrier / Clarabel: sum gamma ratio {ratio:.6f}, "
              f"speed-up {speed:.2f}x, memory ratio "
              f"{res['barrier']['peak_rss_mb'] / res['CLARABEL']['peak_rss_mb']:.2f}")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--one", nargs=6, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="only n = 24, 48, 96")
    ap.add_argument("--core", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--time-scales", type=float, default=1.0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--algorithms", default="I,II-III",
                    help="comma-separated: I (static), II-III (dynamic, order 1)")
    ap.add_argument("--hinf", action="store_true",
                    help="Algorithms VI and IV-V against gamma* and a nonsmooth optimum "
                         "(benchmarks/synthesis_hinf_scale.py) instead of I and II-III")
    ap.add_argument("--hinf-one", nargs=2, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.hinf_one or a.hinf:
        return _hinf(a)
    if a.one:
        N, ni, route, seed, ts, alg = a.one
        print(json.dumps(one(int(N), int(ni), route, int(seed), float(ts), alg)))
        return
    sizes = SIZES[:3] if a.quick else SIZES
    rows = []
    print(f"dense coupling, pinned to core {a.core}, BLAS 1 thread, "
          f"time_scales={a.time_scales}, repeats={a.repeats} (median)")
    for alg in a.algorithms.split(","):
        print(f"Algorithm {alg}" + (" (one controller state per station)"
                                    if alg != "I" else ""))
        for N, ni in sizes:
            rows += _size(a, alg, N, ni)
    print("aims (issue #24): n = 96 <= 120 s and <= 2048 MB, certified; 16 x 10 <= 600 s")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
