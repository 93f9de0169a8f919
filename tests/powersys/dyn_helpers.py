"""Shared fixtures of the dynamic-model tests (cached: the cases and power flows are frozen)."""

import functools

import numpy as np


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




def model_variants(eq):
    """The model of ``eq``, the same with its last machine tripped (on = 0), and with
    that unit's exciter frozen (the trip's controls): the Jacobian/residual oracles."""
    m = eq.model
    g = m.generators[-1]
    b, _ = m.block_of("machine", g)
    tripped = m.with_params("machine", b.kernel.model, g, on=0.0)
    frozen = m.with_frozen(np.array([k for k, nm in enumerate(m.names[:m.n])
                                     if nm.startswith(f"{g}.exc.")], dtype=np.int64), eq.w0)
    return m, tripped, frozen
