"""Algorithms I and II-III on decentralized plants with off-block B and C (issue #24.3).

Every check here is independent of the LMIs: closed loops are formed by hand from the
returned gains, stability is read from eigenvalues, the coupling bound is tested on
random gains within kappa, and the H-infinity norm against a frequency grid.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pssynth.errors import InfeasibleError, SynthesisInputError
from pssynth.synthesis.algorithms.algorithm1_static import static_output_feedback
from pssynth.synthesis.algorithms.algorithm2_3_dynamic import (dynamic_output_feedback,
                                                               full_closed_loop)
from pssynth.synthesis.coupled import CoupledPlant
from pssynth.synthesis.plant import GeneralizedPlant, InterconnectedPlant, block_diag
from pssynth.synthesis.testing import (random_coupled_plant, random_stabilisable_plant,
                                       two_unstable_stations)

SIZES = [(3, 1, 1), (3, 1, 1), (2, 1, 1)]


def _plant(seed=3):
    return random_coupled_plant(np.random.default_rng(seed), SIZES, [1, 1, 0])


def _static_loop(g: GeneralizedPlant, F):
    """(A, B, C, D) of the w -> z closed loop with u = F y (D22 = 0), by hand."""
    return (g.A + g.B2 @ F @ g.C2, g.B1 + g.B2 @ F @ g.D21,
            g.C1 + g.D12 @ F @ g.C2, g.D11 + g.D12 @ F @ g.D21)


def _grid_hinf(A, B, C, D):
    """sup_w sigma_max(C (jw - A)^-1 B + D): a log grid, then a bounded refinement."""
    from scipy.optimize import minimize_scalar
    n = A.shape[0]

    def sig(w):
        return np.linalg.svd(C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D,
                             compute_uv=False)[0]
    ws = np.concatenate([[0.0], np.logspace(-3, 3, 3000)])
    vals = np.array([sig(w) for w in ws])
    k = int(np.argmax(vals))
    lo, hi = ws[max(k - 1, 0)], ws[min(k + 1, len(ws) - 1)]
    r = minimize_scalar(lambda w: -sig(w), bounds=(lo, hi), method="bounded",
                        options={"xatol": 1e-10})
    return max(float(vals.max()), -float(r.fun), float(np.linalg.norm(D, 2)))


# ----------------------------------------------------------------------------- refusals

def test_interconnected_plant_refuses_off_block_entries_coupled_plant_takes_them():
    g = _plant()
    with pytest.raises(SynthesisInputError, match="block-diagonal"):
        InterconnectedPlant(A=g.A, B=g.B2, C=g.C2, partition=g.partition)
    p = CoupledPlant.from_generalized(g, gain_max=5.0)
    assert p.has_gain_couplings
    np.testing.assert_array_equal(p.B_D + p.B_off, g.B2)
    np.testing.assert_array_equal(p.C_D + p.C_off, g.C2)


def test_couplings_without_gain_max_name_the_block():
    g = _plant()
    with pytest.raises(SynthesisInputError, match=r"gain_max.*C\[S0 outputs"):
        CoupledPlant.from_generalized(g)
    with pytest.raises(SynthesisInputError, match="gain_max"):
        static_output_feedback(g)


def test_refusals_name_the_reason():
    g = _plant()
    with pytest.raises(SynthesisInputError, match="D22"):
        CoupledPlant.from_generalized(g.with_matrices(D22=np.ones((3, 3))), 5.0)
    with pytest.raises(SynthesisInputError, match="no decentralized partition"):
        CoupledPlant.from_generalized(g.with_matrices(partition=None), 5.0)
    with pytest.raises(SynthesisInputError, match="overlapping pattern"):
        static_output_feedback(g, gain_max=5.0, pattern=np.ones((3, 3), bool))
    with pytest.raises(SynthesisInputError, match="cvxpy route"):
        static_output_feedback(two_unstable_stations(), gain_max=5.0, solver="barrier")
    with pytest.raises(SynthesisInputError, match="gain_max"):
        static_output_feedback(two_unstable_stations(), gain_max=-1.0)
    p0 = two_unstable_stations()
    disc = CoupledPlant(A=p0.A, B=p0.B, C=p0.C, partition=p0.partition, dt=0.1)
    with pytest.raises(SynthesisInputError, match="continuous"):
        static_output_feedback(disc)
    with pytest.raises(SynthesisInputError, match="continuous"):
        dynamic_output_feedback(disc, orders=[1, 0])


def _oscillators():
    """Two coupled oscillators, position measured; B2 and C2 with off-block entries."""
    A = np.array([[0.0, 1.0, 0.0, 0.0], [-2.0, -0.4, 0.5, 0.0],
                  [0.0, 0.0, 0.0, 1.0], [0.3, 0.0, -3.0, -0.3]])
    B2 = np.array([[0.0, 0.0], [1.0, 0.2], [0.0, 0.0], [0.0, 1.0]])
    C2 = np.array([[1.0, 0.0, 0.1, 0.0], [0.0, 0.0, 1.0, 0.0]])
    return GeneralizedPlant(
        A=A, B1=np.hstack([B2, np.zeros((4, 2))]), B2=B2,
        C1=np.vstack([np.eye(4)[[0, 2]], np.zeros((2, 4))]), C2=C2,
        D12=np.vstack([np.zeros((2, 2)), 0.3 * np.eye(2)]),
        D21=np.hstack([np.zeros((2, 2)), 0.1 * np.eye(2)]),
        partition=((2, 1, 1), (2, 1, 1)))


def test_default_U_failure_suggests_local_U_which_designs():
    g = _oscillators()      # open-loop stable, yet U = C_D' excludes it
    with pytest.raises(InfeasibleError, match="U='local'") as e:
        static_output_feedback(g, gain_max=2.0)
    assert e.value.binding == "structure"
    r = static_output_feedback(g, gain_max=2.0, U="local")
    F = block_diag(list(r.local_gains))
    assert np.max(np.linalg.eigvals(g.A + g.B2 @ F @ g.C2).real) < 0
    assert r.bounds["hinf_norm"] == pytest.approx(_grid_hinf(*_static_loop(g, F)),
                                                  rel=1e-6)


# ----------------------------------------------------------------------------- designs

def test_static_design_on_off_block_plant_is_stable_by_eigenvalues():
    g = _plant()
    r = static_output_feedback(g, gain_max=5.0, U="local")
    assert r.success
    F = block_diag(list(r.local_gains))
    assert np.max(np.linalg.eigvals(g.A + g.B2 @ F @ g.C2).real) < 0
    assert all(np.linalg.norm(Fi, 2) <= 5.0 * (1 + 1e-6) for Fi in r.local_gains)
    assert r.nominal_certified_by in ("lyapunov", "eigenvalues")
    rho = np.array(r.certificate.details["nominal_cover_ratio"])
    assert np.all(rho <= 1 + 1e-9)      # the actual coupling within the bound used


@pytest.fixture(scope="module")
def dynamic_design():
    """One Algorithms II-III design on the coupled 8-state plant (shared by two tests)."""
    return dynamic_output_feedback(_plant(), orders=[1, 1, 0], gain_max=20.0)


def test_dynamic_design_on_off_block_plant_is_stable_by_eigenvalues(dynamic_design):
    g, r = _plant(), dynamic_design
    assert r.success
    cp = CoupledPlant.from_generalized(g, gain_max=20.0)
    Acl = full_closed_loop(cp, r.controller)     # [x; x_c] with the full B2, C2
    assert np.max(np.linalg.eigvals(Acl).real) < 0
    for K in r.variables["K_i"]:
        assert np.linalg.norm(K, 2) <= 20.0 * (1 + 1e-6)


def test_input_only_and_output_only_couplings():
    p0 = two_unstable_stations()
    for B, C in (([[1.0, 0.4], [0.0, 1.0]], np.eye(2)), (np.eye(2), [[1.0, 0.4],
                                                                     [0.0, 1.0]])):
        p = CoupledPlant(A=p0.A, B=B, C=C, partition=p0.partition, gain_max=4.0)
        r = static_output_feedback(p)
        F = block_diag(list(r.local_gains))
        assert np.max(np.linalg.eigvals(p.A + np.asarray(B) @ F @ np.asarray(C)).real) < 0
        assert r.nominal_certified_by == "lyapunov"


# ----------------------------------------------------------------------------- coupling bound

def _hand_coupling_static(A, B, C, part, Fb):
    """A + B F C minus bd(A_ii + B_ii F_i C_ii), by hand."""
    F = block_diag(Fb)
    sx, su, sy = (np.cumsum([0] + [p[k] for p in part]) for k in range(3))
    loc = [A[sx[i]:sx[i + 1], sx[i]:sx[i + 1]] + B[sx[i]:sx[i + 1], su[i]:su[i + 1]]
           @ Fb[i] @ C[sy[i]:sy[i + 1], sx[i]:sx[i + 1]] for i in range(len(part))]
    return A + B @ F @ C - block_diag(loc), sx


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10 ** 6), kap=st.floats(0.1, 30.0),
       nc=st.lists(st.integers(0, 2), min_size=3, max_size=3))
def test_coupling_bound_covers_every_gain_within_kappa(seed, kap, nc):
    rng = np.random.default_rng(seed)
    part = ((2, 1, 2), (2, 2, 1), (1, 1, 1))
    n, m, q = 5, 4, 4
    A, B, C = (rng.standard_normal(s) for s in ((n, n), (n, m), (q, n)))
    p = CoupledPlant(A=A, B=B, C=C, partition=part, gain_max=kap)
    H = p.extended_H(nc)
    if not any(nc):
        Hs = p.base.H_list()
    for _ in range(10):
        Kb = []
        for (ni, mi, qi), c in zip(part, nc):
            K = rng.standard_normal((c + mi, c + qi))
            Kb.append(K * kap * rng.uniform(0.0, 1.0) / np.linalg.norm(K, 2))
        x = rng.standard_normal(sum(pp[0] for pp in part) + sum(nc))
        if any(nc):
            # dynamic: the full closed loop [x; x_c] of algorithm2_3_dynamic, permuted
            from pssynth.synthesis.results import (DecentralizedController,
                                                   StateSpaceController)
            ctrl = DecentralizedController(tuple(
                StateSpaceController(A=K[:c, :c], B=K[:c, c:], C=K[c:, :c], D=K[c:, c:])
                for K, c in zip(Kb, nc)))
            Afull = full_closed_loop(p, ctrl)
            perm, k, kc = [], 0, n
            for (ni, _, _), c in zip(part, nc):
                perm += list(range(k, k + ni)) + list(range(kc, kc + c))
                k += ni
                kc += c
            Me = Afull[np.ix_(perm, perm)] - p.decentralized_part(Kb, nc)
            esl, _ = p.extended_slices(nc)
            rows = [slice(xs.start, cs.stop) for xs, cs in esl]
        else:
            Me, sx = _hand_coupling_static(A, B, C, part, Kb)
            rows = [slice(sx[i], sx[i + 1]) for i in range(3)]
            for h1, h2 in zip(H, Hs):
                np.testing.assert_allclose(h1.T @ h1, h2.T @ h2, atol=1e-9)
        for i, r in enumerate(rows):
            assert np.linalg.norm(Me[r, :] @ x) <= np.linalg.norm(H[i] @ x) * (1 + 1e-9) \
                + 1e-12


# ----------------------------------------------------------------------------- gain bound

def test_gain_max_holds_on_interconnected_plant_both_algorithms():
    p = two_unstable_stations()
    free = static_output_feedback(p)
    assert np.linalg.norm(free.F, 2) > 100        # the unbounded design's huge gain
    r = static_output_feedback(p, gain_max=3.0)
    assert r.success and all(np.linalg.norm(F, 2) <= 3.0 * (1 + 1e-6)
                             for F in r.local_gains)
    assert r.settings["gain_max"] == (3.0, 3.0)
    d = dynamic_output_feedback(p, orders=[1, 0], gain_max=5.0)
    assert d.success and all(np.linalg.norm(K, 2) <= 5.0 * (1 + 1e-6)
                             for K in d.variables["K_i"])


def test_gain_max_alpha_shift_included():
    d = dynamic_output_feedback(two_unstable_stations(), orders=[1, 1], gain_max=6.0,
                                alpha=0.3)
    assert all(np.linalg.norm(K, 2) <= 6.0 * (1 + 1e-6) for K in d.variables["K_i"])


def test_unattainable_gain_max_fails_with_reason():
    p = two_unstable_stations()      # x' = x + u: |F| >= 1 is needed
    with pytest.raises(InfeasibleError, match="gain_max") as e:
        static_output_feedback(p, gain_max=0.5)
    assert e.value.binding == "gain_max"
    with pytest.raises(InfeasibleError, match="raise gain_max") as e:
        dynamic_output_feedback(p, orders=[1, 0], gain_max=0.5)
    assert e.value.binding == "gain_max"
    r = static_output_feedback(p, gain_max=0.5, raise_on_failure=False)
    assert not r.success and "gain_max" in r.message


# ----------------------------------------------------------------------------- H-infinity

def test_reported_hinf_norm_matches_frequency_grid_static():
    g = _plant()
    r = static_output_feedback(g, gain_max=5.0, U="local")
    ref = _grid_hinf(*_static_loop(g, block_diag(list(r.local_gains))))
    assert r.bounds["hinf_norm"] == pytest.approx(ref, rel=1e-6)


def test_reported_hinf_norm_matches_frequency_grid_dynamic(dynamic_design):
    import control
    g, r = _plant(), dynamic_design
    full = r.controller.to_full()
    K = control.ss(full.A, full.B, full.C, full.D)
    P = control.ss(g.A, np.hstack([g.B1, g.B2]), np.vstack([g.C1, g.C2]), g.D)
    cl = P.lft(K, nu=g.nu, ny=g.ny)      # python-control's own lower LFT
    ref = _grid_hinf(cl.A, cl.B, cl.C, cl.D)
    assert r.bounds["hinf_norm"] == pytest.approx(ref, rel=1e-6)


def test_interconnected_plant_reports_interconnection_gain_consistent_with_xi():
    p = two_unstable_stations()
    for r in (static_output_feedback(CoupledPlant.from_interconnected(p), gain_max=3.0),
              static_output_feedback(p, gain_max=3.0),
              dynamic_output_feedback(p, orders=[1, 0])):
        assert r.bounds["hinf_norm"] is None
        # the LMI proves ||diag(xi) H (sI - A_cl,D)^-1|| < 1: min xi <= 1 / this gain
        assert min(r.xi) <= 1.0 / r.bounds["hinf_interconnection"] * (1 + 1e-6)
    r = static_output_feedback(p, gain_max=3.0)
    F = block_diag(list(r.local_gains))
    Ad = p.A_D + p.B @ F @ p.C
    ref = _grid_hinf(Ad, np.eye(2), np.vstack(p.H_list()), np.zeros((2, 2)))
    assert r.bounds["hinf_interconnection"] == pytest.approx(ref, rel=1e-6)


# ----------------------------------------------------------------------------- regression

@pytest.mark.parametrize("seed", [0, 1])
def test_block_diagonal_plant_same_design_as_interconnected(seed):
    kp = random_stabilisable_plant(np.random.default_rng(seed), [(2, 1, 1), (3, 1, 1)])
    a = static_output_feedback(kp.plant)
    b = static_output_feedback(CoupledPlant.from_interconnected(kp.plant))
    np.testing.assert_allclose(a.xi, b.xi, rtol=1e-6)
    assert a.gamma == pytest.approx(b.gamma, rel=1e-6)
    c = dynamic_output_feedback(kp.plant, orders=[1, 0])
    d = dynamic_output_feedback(CoupledPlant.from_interconnected(kp.plant), orders=[1, 0])
    np.testing.assert_allclose(c.xi, d.xi, rtol=1e-6)
    assert c.gamma == pytest.approx(d.gamma, rel=1e-6)
    # a block-diagonal GeneralizedPlant takes the same route, with its norm reported
    p = kp.plant
    g = GeneralizedPlant(A=p.A, B1=np.eye(p.n), B2=p.B, C1=np.eye(p.n), C2=p.C,
                         partition=p.partition)
    e = static_output_feedback(g)
    np.testing.assert_allclose(a.xi, e.xi, rtol=1e-6)
    assert e.bounds["hinf_norm"] > 0 and a.bounds["hinf_norm"] is None


@settings(max_examples=4, deadline=None)
@given(seed=st.integers(0, 10 ** 6), kap=st.floats(0.5, 20.0))
def test_gain_max_holds_or_fails_with_reason_on_random_plants(seed, kap):
    g = random_coupled_plant(np.random.default_rng(seed), [(2, 1, 1), (2, 1, 1)],
                             off_b=0.1, off_c=0.1)
    try:
        r = static_output_feedback(g, gain_max=kap, U="local")
    except InfeasibleError as e:
        assert e.binding in ("gain_max", "structure", "certificate", "numerical")
        return
    F = block_diag(list(r.local_gains))
    assert all(np.linalg.norm(Fi, 2) <= kap * (1 + 1e-6) for Fi in r.local_gains)
    assert np.max(np.linalg.eigvals(g.A + g.B2 @ F @ g.C2).real) < 0
    assert "||T_wz||_inf" in r.message


@pytest.mark.slow
def test_twenty_state_coupled_plant_static():
    """n = 20, four stations (about 30 s on one core: five Clarabel solves)."""
    g = random_coupled_plant(np.random.default_rng(11), [(5, 1, 1)] * 4, [1] * 4,
                             off_b=0.1, off_c=0.1, coupling=0.3)
    r = static_output_feedback(g, gain_max=10.0, U="local")
    F = block_diag(list(r.local_gains))
    assert np.max(np.linalg.eigvals(g.A + g.B2 @ F @ g.C2).real) < 0
    assert all(np.linalg.norm(Fi, 2) <= 10.0 * (1 + 1e-6) for Fi in r.local_gains)
    assert r.bounds["hinf_norm"] == pytest.approx(_grid_hinf(*_static_loop(g, F)),
                                                  rel=1e-6)
