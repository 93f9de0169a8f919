"""LMI PSS designs on the built-in two-area cases, checked independently of the LMIs.

Fast by default: Algorithm I (static, two-area) and Algorithms IV-V (h2hinf,
two-area-weak). The dynamic (II-III) and homotopy (VI) runs are ``slow``; on
two-area-weak they do not give a useful design today and must say so with a typed
error (never a disguised success).
"""

from __future__ import annotations

import numpy as np
import pytest

from pssynth import cases
from pssynth.assess.designs import USEFUL_MIN_RISE, closed_loop_check, run_design
from pssynth.errors import NotUsefulError
from pssynth.powersys import linearize, solve_power_flow
from pssynth.powersys.modal import modal_analysis
from pssynth.synthesis.norms import h2_norm, hinf_norm

GENS = {"G1", "G2", "G3", "G4"}


def _least_em_damping(case, controllers):
    """Least damping of the 0.05-4 Hz modes from a fresh linearization (own code path)."""
    pf = solve_power_flow(case)
    lin = linearize(case, pf, pss=dict(controllers) if controllers else None,
                    angle_reference=case.slack_generator.name)
    lam = np.linalg.eigvals(lin.A)
    lam = lam[np.abs(lam) > 1e-6]
    osc = lam[(lam.imag > 0) & (lam.imag / (2 * np.pi) >= 0.05) & (lam.imag / (2 * np.pi) <= 4)]
    return float(np.max(lam.real)), float(np.min(-osc.real / np.abs(osc)))


def _check_useful(case, d):
    sa_ol, z_ol = _least_em_damping(case, None)
    sa, z = _least_em_damping(case, d.controllers)
    assert sa < 0                                   # full-model closed loop stable
    assert z > z_ol + USEFUL_MIN_RISE               # least EM damping rises
    chk = d.certificate["full_model_check"]
    assert chk["min_damping"] == pytest.approx(z, abs=1e-9)
    assert chk == closed_loop_check(case, d.controllers)


@pytest.fixture(scope="module")
def static_design():
    return run_design(cases.load("two-area"), "static")


@pytest.fixture(scope="module")
def h2hinf_design():
    return run_design(cases.load("two-area-weak"), "h2hinf", t2_s=0.29)


def test_static_two_area_decentralized_useful_and_xi_recomputed(static_design):
    d = static_design
    case = cases.load("two-area")
    assert set(d.controllers) == GENS
    for g, k in d.controllers.items():
        assert k.order == 1                        # the fixed lead-lag, nothing else
        assert k.dc_gain == pytest.approx(d.parameters[g]["K"])
        assert d.parameters[g]["T1_s"] == 0.154 and d.parameters[g]["T2_s"] == 0.033
    K = np.array([d.parameters[g]["K"] for g in sorted(GENS)])
    assert np.all(np.abs(K) < np.sqrt(4.0) * 5.0)   # ||K_i|| < sqrt(kL) kQ
    _check_useful(case, d)
    xi = d.certificate["xi"]
    assert len(xi) == 4 and all(x > 0 for x in xi)
    assert d.certificate["xi_at_least_1"] == (min(xi) >= 1)


def test_h2hinf_weak_structure_norms_and_damping(h2hinf_design):
    d = h2hinf_design
    case = cases.load("two-area-weak")
    assert set(d.controllers) == GENS
    for g, k in d.controllers.items():
        p = d.parameters[g]
        assert k.order == 1 and p["T2_s"] == 0.29
        # K (1 + s T1) / (1 + s T2): dc gain K, high-frequency gain K T1 / T2
        assert k.dc_gain == pytest.approx(p["K"], rel=1e-9, abs=1e-12)
        assert float(np.ravel(k.D)[0]) == pytest.approx(p["K"] * p["T1_s"] / 0.29,
                                                        rel=1e-9, abs=1e-12)
    _check_useful(case, d)
    # the certificate's norms against an independent recomputation on the design plant
    from pssynth.powersys.design_plants import pss_generalized_plant
    from pssynth.synthesis.structure import lead_lag
    from pssynth.synthesis.algorithms.algorithm4_5_structured import (
        _validate, augment_with_structure)

    g = pss_generalized_plant(case, solve_power_flow(case), tw_s=1.4)
    loop = augment_with_structure(g.plant, _validate(g.plant, [lead_lag(0.29)] * 4))
    Kt = np.zeros((4, 8))
    for i, name in enumerate(("G1", "G2", "G3", "G4")):
        p = d.parameters[name]
        k1 = p["K"] * p["T1_s"] / 0.29
        Kt[i, 2 * i:2 * i + 2] = [k1, p["K"] - k1]
    A, B, C, D = loop.closed(Kt, list(range(4, 12)))
    assert hinf_norm((A, B, C, D)) == pytest.approx(d.certificate["hinf_norm"], rel=1e-6)
    assert hinf_norm((A, B, C, D)) < d.certificate["gamma"]
    A0, B0, C0, D0 = loop.closed(Kt, list(range(4)))
    assert h2_norm((A0, B0, C0, D0)) == pytest.approx(d.certificate["h2_norm"], rel=1e-6)


@pytest.mark.slow
def test_h2hinf_weak_tie_circuit_out_moves_the_modes_left(h2hinf_design):
    """With one tie circuit out two-area-weak is unstable without PSS (inter-area
    damping about -8 %); the intact-case design moves the modes left and raises the
    least damping, but does not stabilise it (measured abscissa about +0.22)."""
    tie = cases.with_tie_circuit_out(cases.load("two-area-weak"))
    sa, z = _least_em_damping(tie, h2hinf_design.controllers)
    sa0, z0 = _least_em_damping(tie, None)
    assert sa0 > 0
    assert sa < sa0 and z > z0


@pytest.mark.slow
def test_dynamic_weak_reports_not_useful_with_reason():
    """Algorithms II-III certify a 2nd-order decentralized PSS but with gains ~1e-4:
    the least-norm K_D of Algorithm III leaves the damping where it was. The failure must
    be typed and carry the numbers."""
    case = cases.load("two-area-weak")
    with pytest.raises(NotUsefulError) as ei:
        run_design(case, "dynamic", order=2)
    err = ei.value
    d = err.design
    assert d.certificate["certified"] is True
    for g, k in d.controllers.items():
        assert d.parameters[g]["order"] == 2
    assert err.closed_loop["min_damping"] - err.open_loop["min_damping"] <= USEFUL_MIN_RISE


@pytest.mark.slow
def test_homotopy_weak_order_2_is_certified_and_useful():
    """Algorithm VI with 2nd-order decentralized controllers on two-area-weak (this test
    expected a typed failure before the homotopy was improved; measured since: certified,
    least damping 0.0334 → 0.0503): checked independently on the full model."""
    case = cases.load("two-area-weak")
    d = run_design(case, "homotopy", order=2)
    assert d.certificate["certified"] is True
    chk = closed_loop_check(case, d.controllers)
    assert chk["stable"]
    assert chk["min_damping"] > closed_loop_check(case, None)["min_damping"] + USEFUL_MIN_RISE
