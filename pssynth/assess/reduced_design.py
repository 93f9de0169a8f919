"""A design on a reduced model, checked on the full model (Sec. 3.5, Remark 5.11).

The PSSs of the kept area are designed by Algorithm I (static gains with the fixed
lead-lag of Sec. 5.2) twice: on the full linear model and on the model whose external
area is reduced (:func:`pssynth.powersys.reduction.reduce_external`). Both are then
checked on the full model (a fresh linearization with the PSSs in their slots), and the
loss of the reduced-model design is the difference in the least damping ratio and the
inter-area damping.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from pssynth.assess.designs import closed_loop_check
from pssynth.powersys import solve_power_flow
from pssynth.powersys.case import Case
from pssynth.powersys.design_plants import (PssDesignPlant, append_leadlag, append_washout,
                                            balance_plant,
                                            interconnected, pss_design_plant)
from pssynth.powersys.linearize import LinearModel
from pssynth.powersys.reduction import reduce_external


def shift_rigid_angle_mode(lin: LinearModel, *, to: float = -0.5) -> tuple[LinearModel, complex]:
    """Move the eigenvalue nearest 0 (the rigid-angle mode) to ``to`` by a rank-one modal
    shift A + (to − λ0) φ ψ, ψφ = 1.

    With absolute angles the full model has an exact zero eigenvalue (all angles turned
    together); the reduction keeps it only approximately (a few 1e-3 1/s either side).
    The mode has only angle components, no speed feedback sees or moves it, and the
    full design plant removes it by an angle reference; here it is moved instead so that
    the strict Lyapunov inequalities can hold. Returns the model and the λ0 moved.
    """
    A = np.asarray(lin.A)
    lam, V = np.linalg.eig(A)
    k = int(np.argmin(np.abs(lam)))
    W = np.linalg.inv(V)
    phi, psi = V[:, k], W[k]
    A2 = np.real(A + (to - lam[k]) * np.outer(phi, psi))
    return LinearModel(A=A2, B=lin.B, C=lin.C, D=lin.D, state_names=lin.state_names,
                       input_names=lin.input_names, output_names=lin.output_names,
                       partition=lin.partition, case_name=lin.case_name), complex(lam[k])


@dataclass(frozen=True)
class ReducedDesignComparison:
    """Algorithm I on the full and on the reduced model, both checked on the full one."""

    generators: tuple[str, ...]
    order_reduced: int
    method: str
    gains_full: tuple[float, ...]
    gains_reduced: tuple[float, ...]
    check_full_design: dict
    check_reduced_design: dict
    check_open_loop: dict
    time_full_s: float
    time_reduced_s: float
    states_full: int
    states_reduced: int

    @property
    def damping_loss(self) -> float:
        """Least damping (full-model check) of the full design minus the reduced one's."""
        return (self.check_full_design["min_damping"]
                - self.check_reduced_design["min_damping"])


def compare_reduced_design(case: Case, *, keep: Sequence[str] = ("A",), order: int = 8,
                           method: str = "truncate", tw_s: float = 1.4, t1_s: float = 0.154,
                           t2_s: float = 0.033,
                           gain_bounds: tuple[float, float] | None = (4.0, 5.0)
                           ) -> ReducedDesignComparison:
    """Design the kept area's PSSs on the full and on the reduced model; check both."""
    from pssynth.synthesis.algorithms.algorithm1_static import static_output_feedback

    pf = solve_power_flow(case)
    red = reduce_external(case, pf, keep=list(keep), order=order, method=method)
    gens = red.split.internal_generators
    # full model
    t0 = time.perf_counter()
    dp = pss_design_plant(case, pf, tw_s=tw_s, lead_lag_s=(t1_s, t2_s), generators=gens)
    r_full = static_output_feedback(dp.plant, gain_bounds=gain_bounds)
    t_full = time.perf_counter() - t0
    g_full = [float(np.ravel(k)[0]) for k in r_full.local_gains if np.size(k)]
    # reduced model: washout and lead-lag appended to the kept machines' speeds
    t0 = time.perf_counter()
    shifted, _ = shift_rigid_angle_mode(red.reduced)
    lin_r = append_leadlag(append_washout(shifted, tw_s), t1_s, t2_s)
    plant_r, _ = balance_plant(interconnected(lin_r))
    r_red = static_output_feedback(plant_r, gain_bounds=gain_bounds)
    t_red = time.perf_counter() - t0
    g_red = [float(np.ravel(k)[0]) for k in r_red.local_gains if np.size(k)]
    helper = PssDesignPlant(plant=dp.plant, linear=dp.linear, generators=gens, tw_s=tw_s,
                            lead_lag_s=(t1_s, t2_s))
    return ReducedDesignComparison(
        generators=tuple(gens), order_reduced=order, method=method,
        gains_full=tuple(g_full), gains_reduced=tuple(g_red),
        check_full_design=closed_loop_check(case, helper.controllers_from_gains(g_full), pf=pf),
        check_reduced_design=closed_loop_check(case, helper.controllers_from_gains(g_red),
                                               pf=pf),
        check_open_loop=closed_loop_check(case, None, pf=pf), time_full_s=t_full,
        time_reduced_s=t_red, states_full=int(dp.plant.n), states_reduced=int(plant_r.n))
