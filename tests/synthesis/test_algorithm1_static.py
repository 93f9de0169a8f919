"""Algorithm I (algorithms/algorithm1_static.py): certificates are re-checked here without
the LMI solver."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pssynth.errors import InfeasibleError, SynthesisInputError
from pssynth.synthesis.algorithms._decentral import compress_rows
from pssynth.synthesis.algorithms.algorithm1_static import (
    StaticOFResult, closed_loop_lmi, nominal_cover_ratio, static_output_feedback)
from pssynth.synthesis.plant import InterconnectedPlant
from pssynth.synthesis.results import SynthesisResult
from pssynth.synthesis.testing import random_stabilisable_plant


# --------------------------------------------------------------------------- helpers

def off_block_mask(plant):
    mask = np.ones((plant.m, plant.q), dtype=bool)
    for su, sy in zip(plant.input_slices, plant.output_slices):
        mask[su, sy] = False
    return mask


def spectral_abscissa(A):
    return float(np.max(np.linalg.eigvals(A).real))


def sample_interconnections(plant, xi, rng, count=40):
    """Random constant h(x) = Delta x with ||Delta_i x|| <= xi_i ||H_i x|| for all x.

    Two families: the nominal M with each block row scaled by c_i in [0, xi_i], and
    Delta_i = R_i H_i with R_i random of spectral norm <= xi_i (any matrix within the
    bound of eq. 5.2, including ones that also act on the subsystem's own states).
    """
    n = plant.n
    Hc = [compress_rows(np.asarray(h)) for h in plant.H_list()]
    out = []
    for s in range(count):
        D = np.zeros((n, n))
        for i, sl in enumerate(plant.state_slices):
            f = (1.0 - 1e-6) * (1.0 if s % 4 == 0 else rng.random())
            if s % 2 == 0:
                D[sl, :] = plant.M[sl, :] * min(xi[i], 1e6) * f
            elif Hc[i].shape[0]:
                R = rng.standard_normal((sl.stop - sl.start, Hc[i].shape[0]))
                R *= min(xi[i], 1e6) * f / np.linalg.norm(R, 2)
                D[sl, :] = R @ Hc[i]
        out.append(D)
    return out


def check_design(plant, r, rng):
    """Independent checks of a certified static design."""
    assert isinstance(r, StaticOFResult) and r.success and r.certified
    F = r.F
    # decentralized: F block diagonal, exactly
    assert np.all(F[off_block_mask(plant)] == 0.0)
    # closed loop of the FULL plant, by numpy eigenvalues (no LMI)
    K = F @ plant.C
    sa = spectral_abscissa(plant.A + plant.B @ K)
    assert sa < 0
    assert r.certificate.spectral_abscissa == pytest.approx(sa, abs=1e-9)
    xi = np.array(r.xi)
    assert np.all(xi > 0)
    # the LMI at the returned point, evaluated here with K = F C (not the solver's L)
    Q = np.zeros((plant.n, plant.n))
    for Qi, sl in zip(r.variables["Q_i"], plant.state_slices):
        Q[sl, sl] = Qi
    assert np.min(np.linalg.eigvalsh(Q)) > 0
    Hc = [compress_rows(np.asarray(h)) for h in plant.H_list()]
    gam = [1.0 / x ** 2 if np.isfinite(x) else 1.0 for x in xi]
    L = closed_loop_lmi(plant.A_D + plant.B @ K, Q, Hc, gam)
    assert np.max(np.linalg.eigvalsh(0.5 * (L + L.T))) < 0
    if np.all(xi >= 1.0):
        assert r.nominal_certified_by == "lyapunov"
        # xi_i >= 1 claims robust stability for every interconnection within the
        # bound: sample such interconnections and check the eigenvalues
        for D in sample_interconnections(plant, xi, rng):
            assert spectral_abscissa(plant.A_D + plant.B @ K + D) < 0
    else:
        assert r.nominal_certified_by == "eigenvalues"
        assert any("eigenvalue check only" in s for s in r.certificate.reasons)


sizes_strategy = st.lists(
    st.integers(1, 6).flatmap(lambda n: st.tuples(
        st.just(n), st.integers(1, min(n, 2)), st.integers(1, min(n, 2)))),
    min_size=2, max_size=5)


# --------------------------------------------------------------------------- properties

@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(sizes=sizes_strategy, seed=st.integers(0, 2 ** 31 - 1),
       coupling=st.floats(0.05, 0.95))
def test_random_feasible_plants_certified_and_stable(sizes, seed, coupling):
    rng = np.random.default_rng(seed)
    known = random_stabilisable_plant(rng, sizes, coupling=coupling)
    # feasible by construction: the witness gain with Q = I satisfies (5.19), xi_i >= 1
    r = static_output_feedback(known.plant, xi_min=1.0)
    check_design(known.plant, r, rng)
    assert np.all(np.array(r.xi) >= 1.0 - 1e-9)


@settings(max_examples=10, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(sizes=sizes_strategy, seed=st.integers(0, 2 ** 31 - 1))
def test_random_plants_without_xi_floor(sizes, seed):
    """min sum gamma_i alone: each xi_i is reported honestly, >= 1 or not."""
    rng = np.random.default_rng(seed)
    known = random_stabilisable_plant(rng, sizes, coupling=0.9)
    r = static_output_feedback(known.plant)
    check_design(known.plant, r, rng)


def test_witness_satisfies_lmi_and_cover_ratio_is_one():
    """The random-plant construction itself: its witness passes the numpy LMI."""
    rng = np.random.default_rng(3)
    known = random_stabilisable_plant(rng, [(3, 1, 1), (2, 1, 1), (4, 2, 2)],
                                      coupling=0.9)
    p = known.plant
    F = known.controller.to_full().D
    Hc = [compress_rows(np.asarray(h)) for h in p.H_list()]
    L = closed_loop_lmi(p.A_D + p.B @ F @ p.C, np.eye(p.n), Hc, [1.0] * p.N)
    assert np.max(np.linalg.eigvalsh(L)) < 0
    assert np.allclose(nominal_cover_ratio(p), 1.0)


# --------------------------------------------------------------------------- options

def test_alpha_degree_of_stability():
    rng = np.random.default_rng(11)
    known = random_stabilisable_plant(rng, [(3, 1, 1), (4, 1, 1), (2, 1, 1)],
                                      coupling=0.3, decay=2.0)
    r = static_output_feedback(known.plant, alpha=0.3, xi_min=1.0)
    check_design(known.plant, r, rng)
    assert r.certificate.spectral_abscissa <= -0.3 + 1e-7


def test_gain_bounds_respected():
    rng = np.random.default_rng(5)
    known = random_stabilisable_plant(rng, [(3, 1, 1), (3, 1, 1)], coupling=0.3)
    kL, kQ = 50.0, 20.0
    r = static_output_feedback(known.plant, gain_bounds=(kL, kQ))
    check_design(known.plant, r, rng)
    K = r.F @ known.plant.C
    for su in known.plant.input_slices:
        assert np.linalg.norm(K[su, :], 2) < np.sqrt(kL) * kQ
    for Qi in r.variables["Q_i"]:
        assert np.min(np.linalg.eigvalsh(Qi)) > 1.0 / kQ


def test_overlapping_pattern_kept():
    rng = np.random.default_rng(8)
    known = random_stabilisable_plant(rng, [(3, 1, 1), (3, 1, 2), (2, 1, 1)],
                                      coupling=0.8)
    p = known.plant
    P = ~off_block_mask(p)
    P[0, 1] = True          # subsystem 0 also reads the first output of subsystem 1
    P[2, 0] = True
    r = static_output_feedback(p, pattern=P)
    assert r.success
    assert np.all(r.F[~P] == 0.0)
    assert spectral_abscissa(p.A + p.B @ r.F @ p.C) < 0
    assert r.controller.n_inputs == p.q      # one overlapping controller


def test_state_scaling_is_exact_on_badly_scaled_plant():
    rng = np.random.default_rng(21)
    known = random_stabilisable_plant(rng, [(4, 1, 1), (3, 1, 1)], coupling=0.5,
                                      time_scales=30.0)
    res = {}
    for sc in (None, "balance"):
        r = static_output_feedback(known.plant, scaling=sc)
        check_design(known.plant, r, rng)
        res[sc] = r
    # same optimisation problem, so the optimal value agrees to solver accuracy
    assert res[None].gamma == pytest.approx(res["balance"].gamma, rel=1e-3)


def test_state_feedback_choice_of_U():
    rng = np.random.default_rng(2)
    known = random_stabilisable_plant(rng, [(3, 1, 1), (2, 1, 1)], coupling=0.5)
    r = static_output_feedback(known.plant, U="state_feedback", scaling="balance")
    check_design(known.plant, r, rng)


# --------------------------------------------------------------------------- failures

def test_infeasible_xi_min_is_diagnosed():
    rng = np.random.default_rng(4)
    known = random_stabilisable_plant(rng, [(2, 1, 1), (2, 1, 1)], coupling=0.9)
    with pytest.raises(InfeasibleError) as ei:
        static_output_feedback(known.plant, xi_min=1e4)
    assert ei.value.binding == "xi_min"
    assert "xi_min" in str(ei.value)


def test_infeasible_gain_bounds_are_diagnosed():
    # open-loop unstable scalar subsystems need |k_i| > 1; the bounds allow < 0.01
    p = InterconnectedPlant(A=[[1.0, 0.1], [0.1, 1.0]], B=np.eye(2), C=np.eye(2),
                            partition=((1, 1, 1), (1, 1, 1)))
    with pytest.raises(InfeasibleError) as ei:
        static_output_feedback(p, gain_bounds=(1e-4, 1.0))
    assert ei.value.binding == "gain_bounds"
    assert "kappa" in str(ei.value)
    r = static_output_feedback(p, gain_bounds=(1e4, 1e2))
    assert r.success


def test_structurally_infeasible_plant():
    # double integrator with position output: no static output gain stabilises it
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    A[1, 2] = A[3, 0] = 0.01
    B = np.zeros((4, 2))
    B[1, 0] = B[3, 1] = 1.0
    C = np.zeros((2, 4))
    C[0, 0] = C[1, 2] = 1.0
    p = InterconnectedPlant(A=A, B=B, C=C, partition=((2, 1, 1), (2, 1, 1)))
    with pytest.raises(InfeasibleError) as ei:
        static_output_feedback(p, alpha=0.1, xi_min=1.0)
    assert ei.value.binding == "structure"
    r = static_output_feedback(p, raise_on_failure=False)
    assert not r.success and r.controller is None and "structure" in r.message


def test_bad_U_rejected():
    rng = np.random.default_rng(0)
    p = random_stabilisable_plant(rng, [(2, 1, 1), (2, 1, 1)]).plant
    U = np.zeros((4, 2))
    U[0, 0] = 1.0
    U[2, 1] = 1.0
    U[3, 0] = 1.0    # off-block
    with pytest.raises(SynthesisInputError):
        static_output_feedback(p, U=U)
    with pytest.raises(SynthesisInputError):
        static_output_feedback(p, U=-p.C.T)       # C_i U_i < 0


def test_result_frozen_and_json_round_trip(tmp_path):
    rng = np.random.default_rng(9)
    p = random_stabilisable_plant(rng, [(2, 1, 1), (3, 1, 1)], coupling=0.4).plant
    r = static_output_feedback(p)
    with pytest.raises(Exception):
        r.F[0, 0] = 1.0
    with pytest.raises(Exception):
        r.success = False
    path = tmp_path / "design.json"
    r.save(path)
    r2 = SynthesisResult.load(path)
    assert isinstance(r2, StaticOFResult)
    assert np.array_equal(r2.F, r.F) and r2.xi == r.xi and r2.success
    assert r2.timings["compile_s"] >= 0 and r2.timings["solve_s"] >= 0


def test_certificate_lists_the_named_lmis():
    """Every LMI handed to the solver is a named LMI, re-evaluated at the solver's point
    in the certificate (issue 22): (5.15) per station, (5.19), (5.20) per station."""
    rng = np.random.default_rng(5)
    known = random_stabilisable_plant(rng, [(3, 1, 1), (3, 1, 1)], coupling=0.3)
    r = static_output_feedback(known.plant, gain_bounds=(50.0, 20.0))
    eigs = r.certificate.lmi_min_eigs
    names = ["robust Lyapunov LMI (5.19)"]
    for i in range(2):
        names += [f"station {i} Q_O,{i} > 0 (5.15)",
                  f"station {i} gain bound [[kappa_L I, L_{i}], [L_{i}', I]] > 0 (5.20)",
                  f"station {i} Lyapunov bound [[Q_{i}, I], [I, kappa_Q I]] > 0 (5.20)"]
    for name in names:
        assert name in eigs, (name, sorted(eigs))
        assert eigs[name] >= r.certificate.margin, (name, eigs[name])
    # the solver's point of (5.19) is within the solver's tolerance of the margin
    assert eigs["robust Lyapunov LMI (5.19)"] >= 0.9e-6
