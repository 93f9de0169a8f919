"""Benchmark of Algorithms IV+V (structured) and VI (homotopy) on power-size plants.

Plant like the four-machine PSS design plant: N = 4 subsystems of ~12 states, 1 input
and 1 measurement each, z of size 3 (two state outputs + control effort), w1 of size 2
(input disturbance + measurement noise), w0 of size 1 (state disturbance).

Run:  OMP_NUM_THREADS=1 python benchmarks/bench_structured_homotopy.py
      [--study 32] [--power] [--sizes 3,6,12 | --sizes ""]
Single-threaded BLAS is forced below (before numpy is imported). Times are CPU
(process) times, the fair measure on the shared 2-core machine.

``--study N``: Algorithm VI on the N random plants of the slow test (success rate,
gamma/gamma*, lambda reached, CPU time). ``--power``: Algorithm VI on the two-area-weak
PSS design plant (order 2 per machine, sigma = 0.2 shift, the plant of
``design_homotopy``), built through powersys once and cached as a plain
GeneralizedPlant in ``benchmarks/_two_area_weak_gplant.npz``.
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

from pssynth.synthesis.algorithms.algorithm4_5_structured import (  # noqa: E402
    structured_h2hinf)
from pssynth.synthesis.algorithms.algorithm6_homotopy import homotopy_hinf  # noqa: E402
from pssynth.synthesis.structure import FixedStructure, lead_lag  # noqa: E402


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


NPZ = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_two_area_weak_gplant.npz")
_FIELDS = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22")
_NAMES = ("state_names", "w_names", "u_names", "z_names", "y_names")


def power_plant(sigma=0.2):
    """The two-area-weak homotopy design plant as a plain GeneralizedPlant (cached)."""
    from pssynth.synthesis.plant import GeneralizedPlant
    if not os.path.exists(NPZ):
        import dataclasses

        from pssynth import cases
        from pssynth.powersys import solve_power_flow
        from pssynth.powersys.design_plants import PssWeights, pss_generalized_plant
        case = cases.load("two-area-weak")
        gp = pss_generalized_plant(case, solve_power_flow(case), tw_s=1.4,
                                   weights=PssWeights(effort=0.1))
        gens = gp.design.generators
        sub = gp.select(w=[f"{x}.w_vs" for x in gens] + [f"{x}.w_noise" for x in gens])
        sub = dataclasses.replace(sub, A=sub.A + sigma * np.eye(sub.n))
        np.savez(NPZ, partition=np.array(sub.partition),
                 **{k: getattr(sub, k) for k in _FIELDS},
                 **{k: np.array(getattr(sub, k)) for k in _NAMES})
    z = np.load(NPZ)
    kw = {k: z[k] for k in _FIELDS}
    kw.update({k: tuple(str(v) for v in z[k]) for k in _NAMES})
    kw["partition"] = tuple(tuple(int(v) for v in row) for row in z["partition"])
    return GeneralizedPlant(**kw)


def run_power(**kw):
    g = power_plant()
    c = time.process_time()
    r = homotopy_hinf(g, [2] * len(g.partition), gamma_factor=1.5, step=0.1,
                      raise_on_failure=False, **kw)
    cpu = time.process_time() - c
    print(f"two-area-weak (n = {g.n}, order 2 x {len(g.partition)}, {kw or 'defaults'}): "
          f"success {r.success}, lambda {r.lambda_reached:.3g}, gamma {r.gamma:.4g} "
          f"(gamma/gamma* {r.gamma / r.gamma_star:.3f}, path level up to "
          f"{r.gamma_path:.4g}), ||T||inf {r.hinf_norm:.4g} (/gamma* {r.ratio:.3f}), "
          f"local stable {[k.is_stable for k in r.controller.local]}, "
          f"steps {len(r.iterations) - 1}, CPU {cpu:.1f} s", flush=True)


def run_study(count):
    out = []
    for seed in range(count):
        N, n_i = 2 + seed % 2, 2 + seed % 2
        g, _ = random_interconnected(2000 + seed, N=N, n_i=n_i, stable=seed % 4 != 0)
        c = time.process_time()
        r = homotopy_hinf(g, [1] * N, raise_on_failure=False)
        out.append((r.success, r.lambda_reached, r.gamma / r.gamma_star, r.ratio,
                    time.process_time() - c))
    ok = [o for o in out if o[0]]
    print(f"random plants ({count}, as tests/synthesis/test_algorithm6_homotopy.py -m slow): "
          f"{len(ok)}/{len(out)} reached lambda = 1 and certified; gamma/gamma* median "
          f"{np.median([o[2] for o in ok]) if ok else float('nan'):.3f}, ||T||/gamma* "
          f"median {np.median([o[3] for o in ok]) if ok else float('nan'):.3f}; lambda "
          f"reached median {np.median([o[1] for o in out]):.3f} (min "
          f"{min(o[1] for o in out):.3f}); CPU total {sum(o[4] for o in out):.1f} s, "
          f"median {np.median([o[4] for o in out]):.2f} s", flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sizes", default="3,6,12")
    ap.add_argument("--order", type=int, default=2)
    ap.add_argument("--study", type=int, default=0)
    ap.add_argument("--power", action="store_true")
    args = ap.parse_args()
    try:
        from threadpoolctl import threadpool_info
        thr = [(d.get("internal_api"), d.get("num_threads")) for d in threadpool_info()]
    except ImportError:
        thr = "threadpoolctl not installed"
    print("threads:", {k: os.environ[k] for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")},
          thr)
    if args.power:
        run_power()
        run_power(k_step="lmi")
    if args.study:
        run_study(args.study)
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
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
