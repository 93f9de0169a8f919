"""Multi-model Algorithms II-III: one dynamic K_D for several scenario plants."""

import numpy as np
import pytest

from pssynth.errors import InfeasibleError, SynthesisInputError
from pssynth.synthesis.algorithms.algorithm2_3_dynamic import (
    dynamic_output_feedback, full_closed_loop)
from pssynth.synthesis.algorithms.algorithm2_3_dynamic_multi import (
    dynamic_output_feedback_multi)
from pssynth.synthesis.plant import InterconnectedPlant

from .test_algorithm1_static_multi import _sub2


def test_identical_scenarios_equal_one_scenario_and_improve_on_algorithm_iii():
    p = _sub2(0.2, 0.2)
    one = dynamic_output_feedback_multi([p], [1, 1])
    three = dynamic_output_feedback_multi([p, p, p], [1, 1])
    assert three.gamma == pytest.approx(one.gamma, rel=1e-3)
    assert three.xi == pytest.approx(one.xi, rel=1e-3)
    # the P-K rounds start at Algorithm III's own K_D: never a worse tr(Gamma)
    single = dynamic_output_feedback(p, [1, 1])
    assert one.gamma <= single.gamma * (1 + 1e-6)


def test_one_controller_stabilises_every_scenario_by_eigenvalues():
    plants = [_sub2(0.2, 0.2), _sub2(-0.5, 0.3), _sub2(0.0, 0.15, b=0.5)]
    r = dynamic_output_feedback_multi(plants, [1, 1], labels=["a", "b", "c"])
    assert r.success and [x["label"] for x in r.per_scenario] == ["a", "b", "c"]
    for p, x in zip(plants, r.per_scenario):
        A = full_closed_loop(p, r.controller)            # numpy, no LMI
        assert np.linalg.eigvals(A).real.max() < 0
        assert x["spectral_abscissa"] == pytest.approx(
            np.linalg.eigvals(A).real.max(), abs=1e-9)
    assert r.xi == pytest.approx([min(x["xi"][i] for x in r.per_scenario)
                                  for i in range(2)])


def test_a_set_no_shared_controller_serves_is_refused():
    p1, p2 = _sub2(0.2, 0.2, b=1.0), _sub2(0.2, 0.2, b=-1.0)
    with pytest.raises(InfeasibleError, match="2 scenarios"):
        dynamic_output_feedback_multi([p1, p2], [1, 1])
    r = dynamic_output_feedback_multi([p1, p2], [1, 1], raise_on_failure=False)
    assert not r.success and r.controller is None


def test_structure_must_match():
    p = _sub2(0.2, 0.2)
    q = InterconnectedPlant(A=[[0.2, 0.1], [0.1, 0.2]], B=np.eye(2), C=np.eye(2),
                            partition=((1, 1, 1), (1, 1, 1)))
    with pytest.raises(SynthesisInputError, match="partition"):
        dynamic_output_feedback_multi([p, q], [1, 1])
    with pytest.raises(SynthesisInputError, match="labels"):
        dynamic_output_feedback_multi([p, p], [1, 1], labels=["x"])


def test_extended_data_is_prepared_once_per_scenario(monkeypatch):
    """Algorithm II's extended data (eqs. 5.26-5.28) is shared with Algorithm III over
    the scenarios, not prepared again."""
    import pssynth.synthesis.algorithms.algorithm2_3_dynamic as dof

    calls = []
    prepare = dof._prepare
    monkeypatch.setattr(dof, "_prepare", lambda *a, **k: calls.append(1) or prepare(*a, **k))
    p = _sub2(0.2, 0.2)
    r = dynamic_output_feedback_multi([p, p], [1, 1])
    assert r.success and len(calls) == 2


def test_certificate_lists_the_named_lmis_of_every_scenario():
    """The certificate lists the named LMIs of the solves that gave the returned K_D and
    Q_s (issue 22): each scenario's BMI (5.35), strict by the certificate's margin."""
    plants = [_sub2(0.2, 0.2), _sub2(-0.5, 0.3), _sub2(0.0, 0.15, b=0.5)]
    r = dynamic_output_feedback_multi(plants, [1, 1])
    eigs, margin = r.certificate.lmi_min_eigs, r.certificate.margin
    for s in range(3):
        bmi = [k for k in eigs if k.startswith("BMI (5.35)") and k.endswith(
            f"[scenario {s}]") or f"[scenario {s}] (max-margin" in k]
        assert bmi, sorted(eigs)
        assert all(eigs[k] >= margin for k in bmi), {k: eigs[k] for k in bmi}
    if any("P-step" in k for k in eigs):
        for s in range(3):
            for i in range(2):
                k = f"station {i} Lyapunov Q_{i} > 0 (5.35) [scenario {s}]"
                assert eigs[k] >= margin, (k, eigs.get(k))
            # the solver's matrix is the one the numpy certificate re-evaluates
            assert eigs[f"BMI (5.35) in Q at K_D fixed (P-step) [scenario {s}]"] == \
                pytest.approx(eigs[f"scenario {s}: bmi_5_35 (-max eig)"], abs=1e-9)
