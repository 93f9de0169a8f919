"""Plant/result containers, LMI helpers, norms and certificates."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import control
import cvxpy as cp

from pssynth.errors import PssynthError, SynthesisInputError
from pssynth.synthesis.certify import achieved_xi, certify, closed_loop
from pssynth.synthesis.lmi import (CompiledProblem, StateScaling, block_diag_variable,
                                   null_space_basis, resolve_solver, schur_complement,
                                   sym_bmat)
from pssynth.synthesis.norms import (h2_norm, hinf_norm, least_damping,
                                     spectral_abscissa)
from pssynth.synthesis.plant import GeneralizedPlant, InterconnectedPlant
from pssynth.synthesis.results import (Certificate, DecentralizedController,
                                       StateSpaceController, SynthesisResult)


# ----------------------------------------------------------------- norms (analytic)

@pytest.mark.parametrize("method", ["slycot", "hamiltonian"])
@pytest.mark.parametrize("a", [0.1, 1.0, 7.0])
def test_first_order_norms(method, a):
    sys = ([[-a]], [[1.0]], [[1.0]], [[0.0]])
    assert hinf_norm(sys, method=method) == pytest.approx(1 / a, rel=1e-8)
    assert h2_norm(sys) == pytest.approx(1 / np.sqrt(2 * a), rel=1e-12)


@pytest.mark.parametrize("method", ["slycot", "hamiltonian"])
@pytest.mark.parametrize("zeta", [0.005, 0.05, 0.3])
def test_second_order_peak(method, zeta):
    wn = 3.0
    sys = control.ss(control.tf([wn ** 2], [1, 2 * zeta * wn, wn ** 2]))
    peak = 1 / (2 * zeta * np.sqrt(1 - zeta ** 2))
    assert hinf_norm(sys, method=method) == pytest.approx(peak, rel=1e-7)
    # H2 of wn^2/(s^2 + 2 zeta wn s + wn^2): sqrt(wn / (4 zeta))
    assert h2_norm(sys) == pytest.approx(np.sqrt(wn / (4 * zeta)), rel=1e-9)
    assert least_damping(sys, oscillatory_only=True) == pytest.approx(zeta, rel=1e-9)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(n=st.integers(1, 25), m=st.integers(1, 3), p=st.integers(1, 3),
       seed=st.integers(0, 10 ** 6))
def test_slycot_and_hamiltonian_agree(n, m, p, seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + rng.uniform(0.05, 1.0)) * np.eye(n)
    sys = (A, rng.normal(size=(n, m)), rng.normal(size=(p, n)),
           rng.normal(size=(p, m)) * rng.integers(0, 2))
    a = hinf_norm(sys, method="slycot")
    b = hinf_norm(sys, method="hamiltonian")
    assert b == pytest.approx(a, rel=1e-6)


def test_unstable_norms_are_infinite_and_abscissa():
    sys = ([[1.0]], [[1.0]], [[1.0]], [[0.0]])
    assert hinf_norm(sys) == np.inf and h2_norm(sys) == np.inf
    assert spectral_abscissa(np.diag([-1.0, 2.0])) == 2.0
    assert least_damping(np.array([-1 + 1j, -1 - 1j, -3.0])) == pytest.approx(
        1 / np.sqrt(2))


# ----------------------------------------------------------------- plants

def _ip():
    A = np.array([[-1.0, 0.5, 0.2], [0.1, -2.0, 0.3], [0.4, 0.0, -3.0]])
    B = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    C = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    return InterconnectedPlant(A, B, C, partition=((2, 1, 1), (1, 1, 1)),
                               subsystem_names=("G1", "G2"))


def test_interconnected_plant_structure():
    p = _ip()
    assert p.N == 2 and p.n == 3
    np.testing.assert_array_equal(p.A_D + p.M, p.A)
    assert np.all(p.M[:2, :2] == 0) and np.all(p.M[2:, 2:] == 0)
    A1, B1, C1 = p.block(0)
    assert A1.shape == (2, 2) and B1.shape == (2, 1) and C1.shape == (1, 2)
    np.testing.assert_array_equal(p.H_list()[0], p.M[:2, :])
    with pytest.raises(ValueError):
        p.A[0, 0] = 5.0
    env = p.with_envelope([p.A, 2 * p.A, 0.5 * p.A])
    for h, h0 in zip(env.H_list(), p.H_list()):
        np.testing.assert_allclose(h.T @ h, (1 + 4 + 0.25) * h0.T @ h0, atol=1e-12)


def test_plant_validation_errors():
    A = np.eye(3)
    with pytest.raises(SynthesisInputError) as ei:
        InterconnectedPlant(A, np.ones((3, 1)), np.eye(3), partition=((2, 1, 2), (1, 0, 1)))
    assert ei.value.field == "B"
    with pytest.raises(SynthesisInputError) as ei:
        InterconnectedPlant(A, np.zeros((3, 3)), np.eye(3), partition=((2, 1, 2), (1, 1, 1)))
    assert ei.value.field == "B" and ei.value.expected == (3, 2)
    bad = A.copy()
    bad[0, 0] = np.nan
    with pytest.raises(SynthesisInputError, match="finite"):
        GeneralizedPlant(bad, np.ones((3, 1)), np.ones((3, 1)), np.ones((1, 3)),
                         np.ones((1, 3)))
    with pytest.raises(SynthesisInputError, match="B2"):
        GeneralizedPlant(A, np.ones((3, 1)), np.ones((2, 1)), np.ones((1, 3)),
                         np.ones((1, 3)))
    with pytest.raises(SynthesisInputError, match="D12"):
        GeneralizedPlant(A, np.ones((3, 1)), np.ones((3, 1)), np.ones((1, 3)),
                         np.ones((1, 3)), D12=np.ones((2, 2)))
    with pytest.raises(SynthesisInputError):
        GeneralizedPlant(A, [[np.inf], [0], [0]], np.ones((3, 1)), np.ones((1, 3)),
                         np.ones((1, 3)))
    assert issubclass(SynthesisInputError, PssynthError)
    assert issubclass(SynthesisInputError, ValueError)


def test_generalized_plant_statespace_roundtrip():
    rng = np.random.default_rng(0)
    sys = control.rss(4, 3, 3)
    g = GeneralizedPlant.from_statespace(sys, nw=2, nu=1, nz=2, ny=1)
    back = g.to_statespace()
    np.testing.assert_allclose(back.A, sys.A)
    np.testing.assert_allclose(back.D, sys.D)
    assert g.nw == 2 and g.nu == 1 and g.nz == 2 and g.ny == 1
    with pytest.raises(SynthesisInputError):
        GeneralizedPlant.from_statespace(sys, nw=2, nu=2, nz=2, ny=1)


# ----------------------------------------------------------------- LMI helpers

def test_null_space_bases():
    rng = np.random.default_rng(1)
    n, nu, nz1 = 6, 2, 3
    B2 = rng.normal(size=(n, nu))
    D12 = np.vstack([np.zeros((nz1, nu)), np.eye(nu)])
    M = np.hstack([B2.T, D12.T])
    W = null_space_basis(M, pivot_columns=range(n, n + nz1 + nu))
    assert W.shape == (n + nz1 + nu, n + nz1)
    np.testing.assert_allclose(M @ W, 0, atol=1e-12)
    assert np.linalg.matrix_rank(W) == n + nz1
    # structured: identity on the free coordinates -> sparse
    Wo = null_space_basis(M, method="orthonormal")
    assert np.count_nonzero(W) < np.count_nonzero(np.abs(Wo) > 1e-14)
    # rank-deficient rows
    Md = np.vstack([M, M[0] + M[1]])
    Wd = null_space_basis(Md)
    np.testing.assert_allclose(Md @ Wd, 0, atol=1e-10)
    assert Wd.shape[1] == Md.shape[1] - 2


def test_sym_bmat_schur_and_block_variable():
    S = sym_bmat([[np.eye(2)], [np.ones((1, 2)), 3 * np.eye(1)]])
    np.testing.assert_array_equal(S, S.T)
    np.testing.assert_allclose(schur_complement(S, 2, which="upper"), [[1.0]])
    X, blocks = block_diag_variable([2, 1], name="Q")
    assert X.shape == (3, 3) and len(blocks) == 2
    L, _ = block_diag_variable([1, 1], [2, 1], name="L")
    assert L.shape == (2, 3)
    prob = cp.Problem(cp.Minimize(cp.trace(X)), [X >> np.eye(3)])
    prob.solve(solver=resolve_solver(None))
    np.testing.assert_allclose(X.value, np.eye(3), atol=1e-6)
    assert abs(X.value[0, 2]) == 0.0       # structure, not a solver accident


def test_solver_resolution_and_compiled_problem(monkeypatch):
    assert resolve_solver(None) == "CLARABEL" and resolve_solver("scs") == "SCS"
    # an SDP solver cvxpy knows but that is not installed (CVXOPT is an optional
    # extra: hide it, whether or not this environment has it)
    real = cp.installed_solvers
    monkeypatch.setattr(cp, "installed_solvers",
                        lambda: [s for s in real() if s != "CVXOPT"])
    with pytest.raises(SynthesisInputError, match="not installed"):
        resolve_solver("cvxopt")
    monkeypatch.undo()
    with pytest.raises(SynthesisInputError):
        resolve_solver("bogus")
    a = cp.Parameter(name="a")
    x = cp.Variable()
    cpb = CompiledProblem(cp.Problem(cp.Minimize(x), [x >= a]))
    for v in (1.0, 2.0, -3.0):
        info = cpb.solve({"a": v})
        assert info.ok and x.value == pytest.approx(v, abs=1e-7)
    assert cpb.compile_s is not None and len(cpb.log) == 3
    P = cp.Parameter((2, 2), name="P")
    X = cp.Variable((2, 2))
    with pytest.raises(SynthesisInputError, match="DPP"):
        CompiledProblem(cp.Problem(cp.Minimize(0), [P @ X @ P.T >> 0]))


def test_state_scaling_preserves_structure():
    A = np.array([[-1.0, 1e4, 0.0], [1e-4, -2.0, 0.0], [0.0, 0.0, -3.0]])
    T = StateScaling.balance(A, partition=[2, 1])
    assert np.count_nonzero(T.T - np.diag(np.diag(T.T))) == 0
    As = T.Tinv @ A @ T.T
    assert np.linalg.norm(As, 1) < np.linalg.norm(A, 1)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(As).real),
                               np.sort(np.linalg.eigvals(A).real))


# ----------------------------------------------------------------- certificates

def test_closed_loop_with_d22_and_certify():
    g = GeneralizedPlant(A=[[-1.0]], B1=[[1.0]], B2=[[1.0]], C1=[[1.0]], C2=[[1.0]],
                         D22=[[0.5]])
    K = StateSpaceController.static([[-1.0]])
    A, B, C, D = closed_loop(g, K)
    # u = -y, y = x + 0.5u -> u = -x/1.5 -> A_cl = -1 - 1/1.5
    assert A[0, 0] == pytest.approx(-1 - 1 / 1.5)
    with pytest.raises(SynthesisInputError, match="ill posed"):
        closed_loop(g, StateSpaceController.static([[2.0]]))
    true_norm = hinf_norm((A, B, C, D))
    ok = certify(g, K, gamma_hinf=true_norm * 1.01)
    assert ok.certified and ok.hinf_norm == pytest.approx(true_norm)
    bad = certify(g, K, gamma_hinf=true_norm * 0.99)
    assert not bad.certified and "exceeds" in bad.reasons[0]
    lmi_bad = certify(g, K, lmis={"fake": (np.eye(2), -1, 1e-7)})
    assert not lmi_bad.certified and "fake" in lmi_bad.reasons[0]


def test_achieved_xi_small_gain():
    p = _ip()
    K = DecentralizedController((StateSpaceController.static([[-1.0]]),
                                 StateSpaceController.static([[-1.0]])))
    xi = achieved_xi(p, K)
    A, E, H = __import__("pssynth.synthesis.certify", fromlist=["x"]
                         ).interconnected_closed_loop(p, K, include_M=False)
    expect = 1 / hinf_norm((A, E, H, np.zeros((H.shape[0], 3))))
    assert xi == pytest.approx((expect, expect))
    cert = certify(None, K, plant=p, xi_required=1.0)
    # xi >= 1 certifies the nominal loop: then the full loop must be stable
    if min(cert.xi) >= 1:
        assert cert.spectral_abscissa < 0 and cert.certified


def test_failed_certificate_is_never_success():
    cert = Certificate(certified=False, reasons=("x",))
    r = SynthesisResult(algorithm="t", certificate=cert, success=True)
    assert r.success is False


def test_results_json_roundtrip_complex(tmp_path):
    k = StateSpaceController(A=[[-1.0]], B=[[1.0]], C=[[2.0]], D=[[0.0]])
    d = DecentralizedController((k, StateSpaceController.static([[3.0]])))
    full = d.to_full()
    assert full.order == 1 and full.D.shape == (2, 2) and full.D[1, 1] == 3.0
    c = Certificate(True, (), -1.0, 0.2, 1.0, None, (1.2, 0.8), {"a": 1e-3}, 1e-7,
                    {"eig": np.array([1 + 2j, 3.0]), "inf": float("inf")})
    r = SynthesisResult("x", d, 1.5, certificate=c, timings={"compile_s": 1.0,
                                                               "solve_s": 2.0},
                        variables={"X": np.eye(2)}, success=True)
    path = tmp_path / "r.json"
    r.save(path)
    r2 = SynthesisResult.load(path)
    assert r2.controller.local[1].D[0, 0] == 3.0
    np.testing.assert_array_equal(r2.certificate.details["eig"], c.details["eig"])
    assert r2.certificate.details["inf"] == float("inf")
    assert r2.certificate.xi == (1.2, 0.8) and r2.success
    tf = k.transfer_function()
    assert complex(tf(0)).real == pytest.approx(2.0)
