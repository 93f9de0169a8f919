"""Baselines: conventional phase compensation and the NBO of Appendix B."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pssynth import cases
from pssynth.assess.conventional import _h, _stages, conventional_design
from pssynth.assess.nbo import NboSettings, nbo_cost, nbo_design
from pssynth.powersys import linearize, solve_power_flow
from pssynth.powersys.modal import modal_analysis


@pytest.mark.parametrize("phi_deg", [-100.0, -40.0, 0.0, 35.0, 110.0])
def test_lead_lag_stages_give_the_asked_phase(phi_deg):
    w = 7.0
    t1, t2 = _stages(math.radians(phi_deg), w, math.radians(60.0))
    assert math.degrees(np.angle(_h(1j * w, t1, t2))) == pytest.approx(phi_deg, abs=1e-9)


def _least_damping(case, design=None):
    pf = solve_power_flow(case)
    lin = linearize(case, pf, pss=dict(design.controllers) if design else None)
    m = modal_analysis(lin)
    lam = m.eigenvalues
    return min(m.zeta[i] for i in range(len(lam)) if lam[i].imag > 0 and 0.05 <= m.f_hz[i] <= 4)


def test_conventional_pss_damps_kundur():
    case = cases.load("kundur")
    d = conventional_design(case)
    assert set(d.controllers) == {"G1", "G2", "G3", "G4"}
    # checked independently of the tuning code: re-linearise with the controllers
    z0, z1 = _least_damping(case), _least_damping(case, d)
    assert z0 < 0.0 < 0.1 < z1          # the open loop is unstable (inter-area), the PSS fixes it
    assert z1 == pytest.approx(d.certificate["min_damping"], abs=1e-9)


def test_nbo_lowers_the_cost_within_the_bounds():
    case = cases.load("two-area-weak")
    s = NboSettings(t_end_s=4.0, step_s=0.02, max_iter=2, workers=1, start=0.5,
                    gain_norm_sq_max=4.0, gain_bounds=(-2.0, 2.0))
    d, r = nbo_design(case, settings=s)
    assert r.cost <= r.cost_start
    assert float(np.sum(np.square(r.gains))) <= 4.0 + 1e-6
    assert all(-2.0 <= k <= 2.0 for k in r.gains)
    # the reported cost is the cost of the returned controllers
    assert nbo_cost(case, r.gains, s) == pytest.approx(r.cost, rel=1e-9)
    assert d.method == "nbo" and len(d.controllers) == 4
