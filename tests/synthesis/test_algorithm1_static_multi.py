"""Multi-model Algorithm I: one F_D for several scenario plants
(algorithms/algorithm1_static_multi.py)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pssynth.errors import InfeasibleError, SynthesisInputError
from pssynth.synthesis.algorithms.algorithm1_static import static_output_feedback
from pssynth.synthesis.algorithms.algorithm1_static_multi import (
    static_output_feedback_multi)
from pssynth.synthesis.plant import InterconnectedPlant


def _sub2(a, c, b=1.0):
    """Two second-order subsystems [[a, 1], [0, -2]], input on state 2 (gain b on
    subsystem 0), output x1 + x2, coupled by c I."""
    Ai = np.array([[a, 1.0], [0.0, -2.0]])
    A = np.block([[Ai, c * np.eye(2)], [c * np.eye(2), Ai]])
    B = np.zeros((4, 2))
    B[1, 0], B[3, 1] = b, 1.0
    C = np.kron(np.eye(2), np.array([[1.0, 1.0]]))
    return InterconnectedPlant(A=A, B=B, C=C, partition=((2, 1, 1), (2, 1, 1)))


def test_identical_scenarios_equal_the_single_model():
    p = _sub2(0.2, 0.2)
    single = static_output_feedback(p, gain_bounds=(4.0, 5.0))
    multi = static_output_feedback_multi([p, p, p], gain_bounds=(4.0, 5.0))
    # the optimum sum of gamma_i (criterion 5.19-5.20) is the same problem thrice
    assert multi.gamma == pytest.approx(single.gamma, rel=2e-3)
    assert len(multi.per_scenario) == 3 and all(x["certified"] for x in multi.per_scenario)


def test_every_scenario_closed_loop_is_stable_by_eigenvalues():
    plants = [_sub2(a, c) for a, c in ((0.2, 0.2), (-0.5, 0.3), (0.0, 0.15))]
    r = static_output_feedback_multi(plants, gain_bounds=(4.0, 5.0),
                                     labels=["a", "b", "c"])
    assert r.success and r.certified
    F = np.asarray(r.F)
    assert F[0, 1] == 0 and F[1, 0] == 0            # decentralized
    for p, x in zip(plants, r.per_scenario):
        lam = np.linalg.eigvals(p.A + p.B @ F @ p.C)
        assert lam.real.max() < 0                    # independent of the LMI
        assert x["spectral_abscissa"] == pytest.approx(lam.real.max(), abs=1e-9)
    assert [x["label"] for x in r.per_scenario] == ["a", "b", "c"]
    assert r.xi == tuple(min(x["xi"][i] for x in r.per_scenario) for i in range(2))


def test_a_set_no_shared_gain_stabilises_is_infeasible():
    # the input sign of subsystem 0 flipped: a gain that stabilises one scenario
    # destabilises the other, so no F_D serves both
    p1 = _sub2(0.2, 0.2, b=1.0)
    p2 = _sub2(0.2, 0.2, b=-1.0)
    static_output_feedback(p1, gain_bounds=(4.0, 5.0))        # each alone is feasible
    static_output_feedback(p2, gain_bounds=(4.0, 5.0))
    with pytest.raises(InfeasibleError) as ei:
        static_output_feedback_multi([p1, p2], gain_bounds=(4.0, 5.0))
    assert "2 scenarios" in str(ei.value)
    r = static_output_feedback_multi([p1, p2], gain_bounds=(4.0, 5.0),
                                     raise_on_failure=False)
    assert not r.success and r.controller is None


def test_scenarios_must_share_the_structure():
    p = _sub2(0.2, 0.2)
    q = InterconnectedPlant(A=p.A, B=p.B, C=2 * p.C, partition=p.partition)
    with pytest.raises(SynthesisInputError, match="output matrix"):
        static_output_feedback_multi([p, q])
    r1 = InterconnectedPlant(A=[[0.2, 0.1], [0.1, 0.2]], B=np.eye(2), C=np.eye(2),
                             partition=((1, 1, 1), (1, 1, 1)))
    with pytest.raises(SynthesisInputError, match="partition"):
        static_output_feedback_multi([r1, p])
    with pytest.raises(SynthesisInputError, match="at least one"):
        static_output_feedback_multi([])


@settings(max_examples=8, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.floats(-0.6, 0.4), st.floats(0.0, 0.35), st.floats(0.3, 2.0)),
                min_size=2, max_size=3))
def test_random_scenario_sets_success_means_stable_everywhere(params):
    plants = [_sub2(*x) for x in params]
    r = static_output_feedback_multi(plants, gain_bounds=(4.0, 5.0), raise_on_failure=False)
    if r.success:
        F = np.asarray(r.F)
        for p in plants:
            assert np.linalg.eigvals(p.A + p.B @ F @ p.C).real.max() < 0
    else:
        assert r.controller is None


def test_certificate_lists_the_named_lmis_of_every_scenario():
    plants = [_sub2(0.2, 0.2), _sub2(-0.5, 0.3)]
    r = static_output_feedback_multi(plants, gain_bounds=(4.0, 5.0))
    eigs = r.certificate.lmi_min_eigs
    for s in range(2):
        name = f"robust Lyapunov LMI (5.19) [scenario {s}]"
        assert name in eigs and eigs[name] >= r.certificate.margin, (name, sorted(eigs))
        for i in range(2):
            name = f"station {i} Lyapunov bound [[Q_{i}, I], [I, kappa_Q I]] > 0 " \
                   f"(5.20) [scenario {s}]"
            assert name in eigs and eigs[name] >= r.certificate.margin, name
    assert eigs["station 0 gain bound [[kappa_L I, L_0], [L_0', I]] > 0 (5.20)"] \
        >= r.certificate.margin
