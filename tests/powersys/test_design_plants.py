"""The interconnected form and the PSS design plants."""

from __future__ import annotations

import numpy as np
import pytest

from pssynth import cases
from pssynth.errors import CaseDataError
from pssynth.powersys import linearize, solve_power_flow
from pssynth.powersys.design_plants import (interconnected, interconnection_norms,
                                            pss_design_plant, pss_generalized_plant)


@pytest.fixture(scope="module")
def base():
    c = cases.load("two-area")
    return c, solve_power_flow(c)


def _eig(A):
    return np.sort_complex(np.linalg.eigvals(A))


def test_interconnected_form_reproduces_A_exactly(base):
    c, pf = base
    lin = linearize(c, pf, inputs="pss", outputs="speed", angle_reference="G1")
    p = interconnected(lin)
    assert np.array_equal(p.A_D + p.M, p.A)
    perm = [k for g in lin.partition for k in lin.partition[g]]
    assert np.array_equal(p.A, np.asarray(lin.A)[np.ix_(perm, perm)])
    # M holds only off-diagonal blocks
    for s in p.state_slices:
        assert not p.M[s, s].any()
    norms = interconnection_norms(p)
    assert set(norms) == {"G1", "G2", "G3", "G4"} and all(v > 0 for v in norms.values())


def test_non_local_outputs_are_refused(base):
    c, pf = base
    lin = linearize(c, pf, inputs="pss", outputs="Pg")
    with pytest.raises(CaseDataError, match="not decentralized"):
        interconnected(lin)


@pytest.mark.parametrize("lead_lag", [None, (0.154, 0.033)])
def test_design_plant_closed_loop_matches_the_slot_linearization(base, lead_lag):
    """Closing u = K y on the design plant equals linearising with the PSS in the slots."""
    c, pf = base
    dp = pss_design_plant(c, pf, tw_s=1.4, lead_lag_s=lead_lag)
    p = dp.plant
    K = np.array([0.5, 2.0, 1.5, 0.8])
    Acl = p.A + p.B @ np.diag(K) @ p.C
    lin = linearize(c, pf, pss=dp.controllers_from_gains(K), angle_reference="G1")
    np.testing.assert_allclose(_eig(Acl), _eig(lin.A), atol=1e-8)


def test_dynamic_local_controllers_round_trip(base):
    c, pf = base
    for lead_lag in (None, (0.2, 0.05)):
        dp = pss_design_plant(c, pf, tw_s=2.0, lead_lag_s=lead_lag)
        p = dp.plant
        rng = np.random.default_rng(1)
        local = []
        for _ in dp.generators:
            Ac = np.array([[-5.0, 1.0], [0.0, -12.0]])
            local.append((Ac, rng.standard_normal((2, 1)), rng.standard_normal((1, 2)),
                          rng.standard_normal((1, 1))))
        # closed loop assembled by hand on the design plant
        n = p.n
        Ak = np.zeros((8, 8)); Bk = np.zeros((8, 4)); Ck = np.zeros((4, 8)); Dk = np.zeros((4, 4))
        for i, (a, b, cc, d) in enumerate(local):
            Ak[2*i:2*i+2, 2*i:2*i+2] = a; Bk[2*i:2*i+2, i] = b[:, 0]
            Ck[i, 2*i:2*i+2] = cc[0]; Dk[i, i] = d[0, 0]
        Acl = np.block([[p.A + p.B @ Dk @ p.C, p.B @ Ck], [Bk @ p.C, Ak]])
        lin = linearize(c, pf, pss=dp.controllers_from_local(local), angle_reference="G1")
        np.testing.assert_allclose(_eig(Acl), _eig(lin.A), atol=1e-7)
        assert Acl.shape[0] == lin.A.shape[0] == n + 8 - (0 if lead_lag is None else 0)


def test_generalized_plant_channels(base):
    c, pf = base
    g = pss_generalized_plant(c, pf)
    P = g.plant
    assert (P.nw, P.nu, P.nz, P.ny) == (12, 4, 12, 4)
    assert P.partition == tuple((len(r), 1, 1) for r in g.design.linear.partition.values())
    # the VS-disturbance channel enters exactly like the control input, scaled
    np.testing.assert_allclose(P.B1[:, 4:8], g.weights.vs_dist * P.B2)
    # the measurement noise enters y only
    assert not P.B1[:, 8:].any()
    np.testing.assert_allclose(P.D21[:, 8:], g.weights.noise * np.eye(4))
    # same states and A as the design plant (washout output as y)
    np.testing.assert_allclose(P.A, g.design.plant.A)
    np.testing.assert_allclose(P.C2, g.design.plant.C)
    sub = g.select(w=[f"G{i}.w_vs" for i in range(1, 5)], z=[f"G{i}.z_speed" for i in range(1, 5)])
    assert (sub.nw, sub.nz) == (4, 4)
