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


def _oscillators(c, w=2.0, zeta=0.02, fixed=None):
    """Two stations, each a lightly damped oscillator (w rad/s) driven and measured on
    its velocity, coupled by c I; ``fixed`` = (w_f, zeta_f) adds to station 0 an
    oscillator no input reaches and no output sees (a fixed mode)."""
    Ai = np.array([[0.0, w], [-w, -2 * zeta * w]])
    blocks = [Ai, Ai + np.diag([0.0, -0.1])]
    if fixed is not None:
        wf, zf = fixed
        blocks[0] = np.block([[blocks[0], np.zeros((2, 2))],
                              [np.zeros((2, 2)),
                               np.array([[0.0, wf], [-wf, -2 * zf * wf]])]])
    n0 = blocks[0].shape[0]
    A = np.zeros((n0 + 2, n0 + 2))
    A[:n0, :n0], A[n0:, n0:] = blocks
    A[:2, n0:n0 + 2] = A[n0:n0 + 2, :2] = c * np.eye(2)
    B = np.zeros((n0 + 2, 2))
    B[1, 0], B[n0 + 1, 1] = 1.0, 1.0
    C = np.zeros((2, n0 + 2))
    C[0, 1], C[1, n0 + 1] = 1.0, 1.0
    return InterconnectedPlant(A=A, B=B, C=C, partition=((n0, 1, 1), (2, 1, 1)))


def _least_zeta(p, ctrl):
    lam = np.linalg.eigvals(full_closed_loop(p, ctrl))      # numpy, no LMI
    osc = lam[lam.imag > 1e-9]
    return float(np.min(-osc.real / np.abs(osc))) if osc.size else 1.0


def test_damping_stage_meets_zeta_min_by_eigenvalues_and_keeps_the_bmi_proof():
    plants = [_oscillators(0.1), _oscillators(0.2, w=2.5)]
    plain = dynamic_output_feedback_multi(plants, [1, 1])
    worst_plain = min(_least_zeta(p, plain.controller) for p in plants)
    assert worst_plain < 0.2                 # Algorithm III alone does not damp enough
    r = dynamic_output_feedback_multi(plants, [1, 1], zeta_min=0.2)
    assert r.success and r.certificate.certified
    for p, x in zip(plants, r.per_scenario):
        z = _least_zeta(p, r.controller)
        assert z >= 0.2 - 1e-9
        assert x["band_damping"] == pytest.approx(z, abs=1e-9)
        assert x["certified"] and np.all(np.isfinite(x["xi"]))
    # the BMI (5.35) proof at the damped K_D (the P-steps' Q_s), checked in numpy
    assert all(v > 0 for k, v in r.certificate.lmi_min_eigs.items() if "bmi" in k)
    assert any("damping stage" in str(e.get("stage", "")) for e in r.iterations)


def test_unreachable_zeta_min_fails_naming_the_scenario():
    # a fixed 1 rad/s mode at 3 % damping: no controller can bring it to 10 %
    plants = [_oscillators(0.1, fixed=(1.0, 0.03)), _oscillators(0.2, fixed=(1.0, 0.03))]
    r = dynamic_output_feedback_multi(plants, [1, 1], zeta_min=0.1, labels=["a", "b"],
                                      raise_on_failure=False)
    assert not r.success
    assert any("zeta_min" in s and s.startswith(("a:", "b:"))
               for s in r.certificate.reasons)
    assert r.certificate.min_damping == pytest.approx(0.03, abs=1e-3)
    with pytest.raises(InfeasibleError, match="zeta_min"):
        dynamic_output_feedback_multi(plants, [1, 1], zeta_min=0.1)


def test_single_model_with_zeta_min_is_the_multi_model_form_of_one_scenario():
    p = _oscillators(0.1)
    one = dynamic_output_feedback(p, [1, 1], zeta_min=0.2)
    multi = dynamic_output_feedback_multi([p], [1, 1], zeta_min=0.2)
    assert one.success and multi.success
    assert _least_zeta(p, one.controller) == pytest.approx(
        _least_zeta(p, multi.controller), abs=1e-9)


def test_lyapunov_p_step_is_a_point_of_the_bmi_checked_without_a_solver():
    """The damping stage's fallback P-step: Q_i from Lyapunov equations and gamma_k
    from the Schur complement. Checked here in numpy, in the original coordinates:
    the BMI (5.35) by its Schur complement, and the certificate accepts it."""
    from pssynth.synthesis.algorithms.algorithm1_static import schur_lmi_value
    from pssynth.synthesis.algorithms.algorithm2_3_dynamic import (
        _certify, _prepare, extended_subsystem)
    from pssynth.synthesis.algorithms.algorithm2_3_dynamic_multi import _lyapunov_pstep
    from pssynth.synthesis.plant import block_diag

    p = _oscillators(0.2)
    r = dynamic_output_feedback_multi([p], [1, 1], zeta_min=0.2)
    K = list(r.variables["K_i"])
    e = _prepare(p, [1, 1], "balance", 0.0)
    ok, Q, g = _lyapunov_pstep(e, K)
    assert ok and all(np.linalg.eigvalsh(q).min() > 0 for q in Q)
    Qo = block_diag([(q * t[:, None]) * t[None, :] for q, t in zip(Q, e.t)])
    Acl = block_diag([a + b @ k @ c for (a, b, c), k in
                      zip((extended_subsystem(*p.block(i), 1) for i in range(2)), K)])
    tall = np.concatenate(e.t)
    H = [h / tall[None, :] for h in e.Hc]
    assert schur_lmi_value(Acl, Qo, H, g) > 0
    cert = _certify(p, e, Q, K, g, None, None, margin=1e-5, xi_min=None)[0]
    assert cert.certified, cert.reasons
    # a K_D whose station loop is unstable has no such point
    bad = [k.copy() for k in K]
    bad[0][:1, :] = 0.0
    bad[0][0, 0] = 5.0                        # a controller pole at +5, not fed back
    assert np.linalg.eigvals(e.A[0] + e.B[0] @ bad[0] @ e.C[0]).real.max() > 0
    assert not _lyapunov_pstep(e, bad)[0]


def test_barrier_solver_serves_the_multi_model_form():
    """solver='barrier' runs each scenario's Algorithm II on the structured barrier; the
    shared K- and P-steps take the default SDP solver. Same certificate, checked by
    eigenvalues."""
    plants = [_sub2(0.2, 0.2), _sub2(-0.5, 0.3)]
    r = dynamic_output_feedback_multi(plants, [1, 1], solver="barrier")
    ref = dynamic_output_feedback_multi(plants, [1, 1])
    assert r.success and ref.success
    for p in plants:
        assert np.linalg.eigvals(full_closed_loop(p, r.controller)).real.max() < 0
    assert r.gamma == pytest.approx(ref.gamma, rel=1e-2)
