"""Benchmark of the multi-scenario tune design over the two-area envelopes.

Prints, per case, the time of `design_tune(case, scenarios="sweep")` (median of
``--repeats`` runs, one process, pin it to one core with ``taskset -c 0``), the
worst-case least damping over the envelope judged on the full model, the open loop's,
and the time of one objective-and-gradient evaluation over all scenario plants against
one `numpy.linalg.eig` of the same closed-loop matrices (the reference run in the same
process).

    taskset -c 0 python benchmarks/bench_robust.py [--cases two-area two-area-weak]

Measured on 2026-12-17 (``taskset -c 0``, the other core idle, 3 starts):

- two-area: 16 scenarios, n = 55; evaluation + gradient 49.6 ms (median of 20) against
  26.6 ms for one eig of each closed-loop matrix (ratio 1.86); design 93 s; worst case
  10.79 % (open loop 7.04 %) at share=0.25.
- two-area-weak: evaluation + gradient 41.5 ms against 21.8 ms (ratio 1.90); design
  80 s; worst case 13.32 % (open loop -12.07 %) at share=0.875/tie-out.

Every design of the envelope study is in docs/robust_envelope.md.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from pssynth import cases
from pssynth.assess.designs_tune import design_tune
from pssynth.assess.scenario_sets import design_points, parse_scenarios
from pssynth.powersys.design_plants import pss_design_plant
from pssynth.synthesis.algorithms.tuner import (LeadLagStructure, closed_loop_matrix,
                                                worst_damping_grad)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", nargs="+", default=["two-area", "two-area-weak"])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--starts", type=int, default=3)
    a = ap.parse_args()
    for name in a.cases:
        case = cases.load(name)
        pts, _ = design_points(case, parse_scenarios("sweep", case))
        plants = []
        for p in pts:
            lin = pss_design_plant(p.case, p.pf, tw_s=10.0, balance=False).linear
            plants.append((lin.A, lin.B, lin.C))
        s = LeadLagStructure()
        P = np.array([[-10.0, 0.3, 0.05, 0.3, 0.05]] * plants[0][1].shape[1])
        te = []
        for _ in range(20):
            t0 = time.perf_counter()
            worst_damping_grad(plants, s, P, beta=50.0)
            te.append(time.perf_counter() - t0)
        tr = []
        mats = [closed_loop_matrix(pl, [s.realize(p) for p in P]) for pl in plants]
        for _ in range(20):
            t0 = time.perf_counter()
            for M in mats:
                np.linalg.eig(M)
            tr.append(time.perf_counter() - t0)
        th, tn = _hinf_timing(case, s, P)
        times, worst = [], None
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            d = design_tune(case, scenarios="sweep", starts=a.starts, require_certified=False)
            times.append(time.perf_counter() - t0)
            worst = d.certificate["worst_min_damping"]
        print(f"{name}: {len(plants)} scenarios, n = {mats[0].shape[0]}; evaluation + "
              f"gradient {1e3 * statistics.median(te):.1f} ms (median of 20), reference "
              f"eig of the same matrices {1e3 * statistics.median(tr):.1f} ms, ratio "
              f"{statistics.median(te) / statistics.median(tr):.2f}; design "
              f"{statistics.median(times):.0f} s (median of {a.repeats}, {a.starts} starts); "
              f"worst-case least damping {100 * worst:.2f} % (open loop "
              f"{100 * d.certificate['open_loop_worst_min_damping']:.2f} %) at "
              f"{d.certificate['binding_scenario']}; H∞ term: norm + gradient "
              f"{1e3 * th:.1f} ms against {1e3 * tn:.1f} ms for AB13DD alone on the same "
              f"closed loops (ratio {th / tn:.2f})")


def _hinf_timing(case, s, P):
    """Median time of the H∞ term's norm + exact gradient over every scenario's channel
    (tuner_hinf.hinf_value_grad) and of AB13DD alone on the same closed loops."""
    from pssynth.assess.design_scenarios import DesignScenarios
    from pssynth.assess.designs_tune import TuneDesignOptions, _hinf_channels, pss_units
    from pssynth.synthesis.norms import hinf_norm_slycot
    from pssynth.synthesis.algorithms.tuner import _assemble, _realization_derivs
    from pssynth.synthesis.algorithms.tuner_hinf import (Performance, closed_loop_performance,
                                               hinf_value_grad)

    sc = DesignScenarios.resolve(case, "sweep", base_alone=True)
    ch = _hinf_channels(sc, pss_units(case), TuneDesignOptions())
    K = _assemble([s.realize(p) for p in P])
    derivs = _realization_derivs(s, P)
    loops = [(pl, Performance(*pf)) for pl, pf in ch]
    th, tn = [], []
    for _ in range(10):
        t0 = time.perf_counter()
        for pl, pf in loops:
            hinf_value_grad(pl, pf, s, K, derivs)
        th.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        for pl, pf in loops:
            hinf_norm_slycot(closed_loop_performance(pl, pf, K))
        tn.append(time.perf_counter() - t0)
    return statistics.median(th), statistics.median(tn)


if __name__ == "__main__":
    main()
