"""Shared fixtures of the dynamic-model tests (cached: the cases and power flows are frozen)."""

import functools



from pssynth import cases
from pssynth.powersys import Fault, simulate, solve_power_flow


@functools.lru_cache(maxsize=None)
def case_pf(name: str):
    c = cases.load(name)
    return c, solve_power_flow(c)


@functools.lru_cache(maxsize=None)
def fault_run(name: str, step_s: float = 0.005, t_end_s: float = 30.0):
    c, pf = case_pf(name)
    return simulate(c, pf, events=[Fault(bus=6, t_on_s=1.0, duration_s=0.15)],
                    t_end_s=t_end_s, step_s=step_s)


