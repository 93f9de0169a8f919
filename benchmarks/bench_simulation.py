"""Wall time of the 30 s fault run (bolted fault at bus 6, 1.0 s, cleared after the case's
study duration) of ``two-area`` and ``kundur``: median of 5, fixed 5 ms step and with step
control; ratio to the 0.5 s aim and to real time.

Run: ``python benchmarks/bench_simulation.py``
"""

import statistics
import time

from pssynth import cases
from pssynth.powersys import Fault, simulate, solve_power_flow

AIM_S = 0.5


def bench(name: str, repeat: int = 5, **opts) -> tuple[float, dict]:
    c = cases.load(name)
    pf = solve_power_flow(c)
    ev = [Fault(bus=c.study.fault_bus, t_on_s=c.study.fault_t_s,
                duration_s=c.study.fault_duration_s)]
    times = []
    tr = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        tr = simulate(c, pf, events=ev, t_end_s=30.0, **opts)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), dict(tr.stats)


def main() -> None:
    for name in ("two-area", "kundur"):
        for label, opts in (("fixed 5 ms", {}),
                            ("step control", dict(step_control=True, max_step_s=0.05,
                                                  rtol=1e-4, atol=1e-5))):
            med, st = bench(name, **opts)
            print(f"{name:9s} {label:13s} median {med:6.3f} s  (aim {AIM_S} s: ratio "
                  f"{med / AIM_S:4.2f}; {30.0 / med:5.1f}x real time)  steps {st['steps']}, "
                  f"Newton {st['newton_iterations']}, LU {st['factorizations']}, "
                  f"Jacobians {st['jacobian_evaluations']}")


if __name__ == "__main__":
    main()
