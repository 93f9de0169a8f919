"""Benchmark: Algorithm I and Algorithms II-III on plants the size of the PSS example.

Random interconnected plants (``pssynth.synthesis.testing.random_stabilisable_plant``)
with N = 4 subsystems, n_i = 12 states, m_i = q_i = 1 (one PSS input, one output per
machine, n = 48), open-loop unstable, badly scaled (time_scales=10), with a known
decentralized stabiliser. Two interconnection types:

- ``lowrank``: each block row M_i of rank 3 (power-system-like: a machine is coupled
  to the network through a few variables), so H_i compresses to 3 rows;
- ``dense``: full-rank random M_i (H_i has 12 rows), the worst case for the LMI size.

Each configuration is run on 3 plants; the median wall time is reported. BLAS and the
solver run single-threaded (set below, before numpy is imported).

Aims: Algorithm I < 10 s, Algorithms II-III < 60 s (lowrank).

Usage::

    python benchmarks/bench_decentralized.py [--quick] [--dense] [--json out.json]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
           "RAYON_NUM_THREADS", "VECLIB_MAXIMUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from pssynth.synthesis.algorithms.algorithm1_static import (  # noqa: E402
    static_output_feedback)
from pssynth.synthesis.algorithms.algorithm2_3_dynamic import (  # noqa: E402
    dynamic_output_feedback)
from pssynth.synthesis.testing import random_stabilisable_plant  # noqa: E402


def run(kind: str, alg: str, seeds, orders=2, max_iter=50):
    rows = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        rank = 3 if kind == "lowrank" else None
        known = random_stabilisable_plant(
            rng, [(12, 1, 1)] * 4, orders=[orders] * 4 if alg == "II-III" else None,
            coupling=0.8, time_scales=10.0, coupling_rank=rank)
        t0 = time.perf_counter()
        if alg == "I":
            r = static_output_feedback(known.plant, raise_on_failure=False)
        else:
            r = dynamic_output_feedback(known.plant, [orders] * 4, max_iter=max_iter,
                                        raise_on_failure=False)
        wall = time.perf_counter() - t0
        rows.append({"kind": kind, "algorithm": alg, "seed": seed, "wall_s": wall,
                     "compile_s": r.timings.get("compile_s"),
                     "solve_s": r.timings.get("solve_s"), "success": r.success,
                     "iterations": len(r.iterations) - (1 if alg == "II-III" else 0),
                     "xi": list(r.xi), "open_loop_unstable": known.open_loop_unstable,
                     "message": r.message[:200]})
        print(f"  {kind:7s} {alg:6s} seed {seed}: {wall:7.2f} s (compile "
              f"{r.timings.get('compile_s', 0):.2f}, solve {r.timings.get('solve_s', 0):.2f})"
              f" success={r.success} iterations={rows[-1]['iterations']} "
              f"xi_min={min(r.xi) if r.xi else float('nan'):.3g}", flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="one plant per configuration")
    ap.add_argument("--dense", action="store_true", help="also run dense coupling")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    seeds = [0] if a.quick else [0, 1, 2]
    print(f"threads=1 (OMP/OPENBLAS/MKL/RAYON), N=4, n_i=12, m_i=q_i=1, n=48; "
          f"plants per configuration: {len(seeds)}")
    kinds = ["lowrank"] + (["dense"] if a.dense else [])
    rows = []
    for kind in kinds:
        rows += run(kind, "I", seeds)
        rows += run(kind, "II-III", seeds)
    print("\nsummary (median wall time over plants):")
    aims = {"I": 10.0, "II-III": 60.0}
    for kind in kinds:
        for alg in ("I", "II-III"):
            sel = [r for r in rows if r["kind"] == kind and r["algorithm"] == alg]
            med = float(np.median([r["wall_s"] for r in sel]))
            ok = sum(r["success"] for r in sel)
            print(f"  {kind:7s} Algorithm {alg:6s}: median {med:7.2f} s  (aim < "
                  f"{aims[alg]:.0f} s: {'met' if med < aims[alg] else 'NOT met'}); "
                  f"success {ok}/{len(sel)}; iterations "
                  f"{[r['iterations'] for r in sel]}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
