"""Discrete-time plants: the sampling time on the plant containers, discrete norms
(checked against the unit-circle frequency response and the impulse response), and a
clear refusal by every routine written for continuous time."""

from __future__ import annotations

import numpy as np
import pytest

from pssynth.errors import SynthesisInputError
from pssynth.synthesis import (InterconnectedPlant, certify, h2_norm, h2_state_feedback,
                               hinf_norm, hinf_output_feedback, hinf_state_feedback,
                               hinfsyn_riccati)
from pssynth.synthesis.algorithms.algorithm1_static import static_output_feedback
from pssynth.synthesis.algorithms.algorithm2_3_dynamic import dynamic_output_feedback
from pssynth.synthesis.algorithms.algorithm4_5_structured import structured_h2hinf
from pssynth.synthesis.algorithms.algorithm6_homotopy import homotopy_hinf
from pssynth.synthesis.hinf import hinf_optimum_riccati
from pssynth.synthesis.norms import hinf_norm_hamiltonian, hinf_norm_slycot
from pssynth.synthesis.plant import GeneralizedPlant
from pssynth.synthesis.results import StateSpaceController
from pssynth.synthesis.structure import static_gain


def _stable_discrete(seed=1, n=4, m=2, p=3, rho=0.9):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A = rho * A / np.max(np.abs(np.linalg.eigvals(A)))
    return (A, rng.standard_normal((n, m)), rng.standard_normal((p, n)),
            0.3 * rng.standard_normal((p, m)))


def _sigma_max_circle(sys, n_grid=20001):
    A, B, C, D = sys
    n = A.shape[0]
    th = np.linspace(0.0, np.pi, n_grid)
    return max(np.linalg.norm(C @ np.linalg.solve(np.exp(1j * t) * np.eye(n) - A, B) + D,
                              2) for t in th)


def test_discrete_hinf_norm_matches_the_unit_circle():
    sys = _stable_discrete()
    grid = _sigma_max_circle(sys)
    h_ab = hinf_norm(sys, dt=0.1)
    h_ham = hinf_norm(sys, dt=0.1, method="hamiltonian")
    assert grid <= h_ab * (1 + 1e-9) and h_ab == pytest.approx(grid, rel=1e-4)
    assert h_ham == pytest.approx(h_ab, rel=1e-7)
    # the continuous norm of the same matrices is a different number (A is not Hurwitz)
    assert hinf_norm(sys) != pytest.approx(h_ab, rel=1e-3)
    # the peak frequency is inside the Nyquist band
    _, w = hinf_norm_slycot(sys, dt=0.1)
    assert 0.0 <= w <= np.pi / 0.1 + 1e-9
    # unstable (spectral radius 1.1): infinite
    assert hinf_norm(_stable_discrete(rho=1.1), dt=0.1) == float("inf")


def test_discrete_h2_norm_is_the_impulse_response_energy():
    A, B, C, D = _stable_discrete()
    energy = np.sum(D ** 2) + sum(np.sum((C @ np.linalg.matrix_power(A, k) @ B) ** 2)
                                  for k in range(2000))
    assert h2_norm((A, B, C, D), dt=0.05) == pytest.approx(np.sqrt(energy), rel=1e-9)
    assert h2_norm(_stable_discrete(rho=1.05), dt=0.05) == float("inf")


def test_statespace_dt_is_used():
    import control
    A, B, C, D = _stable_discrete()
    s = control.ss(A, B, C, D, 0.2)
    assert hinf_norm(s) == pytest.approx(hinf_norm((A, B, C, D), dt=0.2), rel=1e-12)
    assert h2_norm(s) == pytest.approx(h2_norm((A, B, C, D), dt=0.2), rel=1e-12)


def _gplant(dt=0.1):
    A, B, C, D = _stable_discrete(n=2, m=2, p=2)
    return GeneralizedPlant(A=A, B1=B[:, :1], B2=B[:, 1:], C1=np.vstack([C[:1], [[0, 0]]]),
                            C2=C[1:], D12=[[0.0], [1.0]], D21=[[0.1]],
                            partition=((2, 1, 1),), dt=dt)


def test_plant_sampling_time():
    g = _gplant()
    assert g.dt == 0.1 and g.with_matrices(D21=[[0.2]]).dt == 0.1
    assert _gplant(None).dt is None
    back = GeneralizedPlant.from_statespace(g.to_statespace(), 1, 1, 2, 1)
    assert back.dt == pytest.approx(0.1)
    for bad in (0.0, -1.0, float("nan"), True, "x"):
        with pytest.raises(SynthesisInputError, match="dt"):
            _gplant(bad)
    p = InterconnectedPlant(A=[[0.5, 0.1], [0.0, 0.4]], B=np.eye(2), C=np.eye(2),
                            partition=((1, 1, 1), (1, 1, 1)), dt=0.5)
    assert p.dt == 0.5 and p.with_envelope([p.A]).dt == 0.5


def test_continuous_routines_refuse_a_discrete_plant_by_name():
    g = _gplant()
    p = InterconnectedPlant(A=[[0.5, 0.1], [0.0, 0.4]], B=np.eye(2), C=np.eye(2),
                            partition=((1, 1, 1), (1, 1, 1)), dt=0.5)
    K = StateSpaceController.static(np.zeros((1, 1)))
    calls = {"hinf_state_feedback": lambda: hinf_state_feedback(g),
             "h2_state_feedback": lambda: h2_state_feedback(g),
             "homotopy_hinf": lambda: homotopy_hinf(g, 0),
             "structured_h2hinf": lambda: structured_h2hinf(g, static_gain()),
             "static_output_feedback": lambda: static_output_feedback(p),
             "dynamic_output_feedback": lambda: dynamic_output_feedback(p, [0, 0]),
             "certify": lambda: certify(None, K, plant=p)}
    for name, call in calls.items():
        with pytest.raises(SynthesisInputError, match=name) as ei:
            call()
        assert "dt=0.1" in str(ei.value) or "dt=0.5" in str(ei.value), name


def _tustin_pair(h: float):
    """A continuous generalized plant and its Tustin (bilinear) discretisation."""
    import control

    A = np.array([[0.0, 1.0, 0.0, 0.0], [-2.0, -0.4, 0.5, 0.0],
                  [0.0, 0.0, 0.0, 1.0], [0.3, 0.0, -3.0, -0.3]])
    B2 = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    C2 = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    B1 = np.hstack([B2, np.zeros((4, 2))])
    C1 = np.vstack([np.eye(4)[[0, 2]], np.zeros((2, 4))])
    D12 = np.vstack([np.zeros((2, 2)), 0.3 * np.eye(2)])
    D21 = np.hstack([np.zeros((2, 2)), 0.1 * np.eye(2)])
    gc = GeneralizedPlant(A=A, B1=B1, B2=B2, C1=C1, C2=C2, D12=D12, D21=D21)
    P = control.ss(A, np.hstack([B1, B2]), np.vstack([C1, C2]),
                   np.block([[np.zeros((4, 4)), D12], [D21, np.zeros((2, 2))]]))
    Pd = control.c2d(P, h, method="tustin")
    gd = GeneralizedPlant(A=Pd.A, B1=Pd.B[:, :4], B2=Pd.B[:, 4:], C1=Pd.C[:4],
                          C2=Pd.C[4:], D11=Pd.D[:4, :4], D12=Pd.D[:4, 4:],
                          D21=Pd.D[4:, :4], D22=Pd.D[4:, 4:], dt=h)
    return gc, gd


@pytest.mark.parametrize("h", [0.05, 0.5])
def test_discrete_riccati_optimum_equals_the_continuous_one_under_tustin(h):
    # the bilinear map s = (2/h)(z - 1)/(z + 1) takes the imaginary axis onto the unit
    # circle and controllers onto controllers: gamma* is the same (here D22 != 0 too)
    from pssynth.synthesis import riccati_optimum

    gc, gd = _tustin_pair(h)
    oc, od = riccati_optimum(gc, rtol=1e-6), riccati_optimum(gd, rtol=1e-6)
    assert od.route == "sb10dd"
    assert od.gamma_star == pytest.approx(oc.gamma_star, rel=1e-4)
    # the central controller's loop, checked here on the unit circle by a frequency grid
    Kc = od.controller
    from pssynth.synthesis import closed_loop

    cl = closed_loop(gd, Kc)
    assert np.max(np.abs(np.linalg.eigvals(cl[0]))) < 1.0
    peak = _sigma_max_circle(cl)
    assert peak <= od.hinf_norm * (1 + 1e-6)
    assert od.hinf_norm <= od.gamma_star * (1 + 1e-3)
    assert hinf_optimum_riccati(gd) == pytest.approx(oc.gamma_star, rel=1e-4)


def test_discrete_riccati_conditions_use_the_unit_circle():
    from pssynth.synthesis.riccati import riccati_conditions

    _, gd = _tustin_pair(0.1)
    assert riccati_conditions(gd)["failed"] == []
    # a mode at z = 1 that u cannot move: not stabilisable in discrete time (in
    # continuous time z = 1 would be an unstable mode as well; z = 0.5 is stable here
    # but right of the imaginary axis)
    A = np.diag([1.0, 0.5])
    g = GeneralizedPlant(A=A, B1=np.eye(2), B2=np.array([[0.0], [1.0]]), C1=np.eye(2)[:1],
                         C2=np.eye(2)[:1], D12=np.ones((1, 1)), D21=np.ones((1, 2)), dt=1.0)
    msg = " ".join(riccati_conditions(g)["failed"])
    assert "(A1)" in msg and "not stabilisable" in msg and "0.5" not in msg


def _zoh_plant(h: float):
    """The Tustin test plant sampled with a zero-order hold instead (D22 = 0)."""
    import control

    gc, _ = _tustin_pair(h)
    P = control.ss(gc.A, np.hstack([gc.B1, gc.B2]), np.vstack([gc.C1, gc.C2]),
                   np.block([[gc.D11, gc.D12], [gc.D21, gc.D22]]))
    Pd = control.c2d(P, h, method="zoh")
    return GeneralizedPlant(A=Pd.A, B1=Pd.B[:, :4], B2=Pd.B[:, 4:], C1=Pd.C[:4],
                            C2=Pd.C[4:], D11=Pd.D[:4, :4], D12=Pd.D[:4, 4:],
                            D21=Pd.D[4:, :4], dt=h)


@pytest.mark.parametrize("h", [0.1, 0.5])
def test_discrete_lmi_optimum_equals_the_discrete_riccati_one(h):
    # two independent routes to gamma* of the same discrete plant: the discrete
    # projected LMIs (cvxpy) and the bisection on SB10DD's verified controllers
    from pssynth.synthesis import closed_loop, riccati_optimum

    gd = _zoh_plant(h)
    r = hinf_output_feedback(gd)
    od = riccati_optimum(gd, rtol=1e-6)
    assert r.bounds["gamma_opt_lmi"] == pytest.approx(od.gamma_star, rel=1e-4)
    assert r.certificate.certified
    cl = closed_loop(gd, r.controller)
    assert np.max(np.abs(np.linalg.eigvals(cl[0]))) < 1.0
    assert _sigma_max_circle(cl) <= r.gamma * (1 + 1e-6)


def test_discrete_lmi_refuses_alpha_and_an_infeasible_level():
    gd = _zoh_plant(0.1)
    with pytest.raises(SynthesisInputError, match="alpha"):
        hinf_output_feedback(gd, alpha=0.1)
    # below the optimum no controller exists: not certified, with the reason
    r = hinf_output_feedback(gd, gamma=0.2, raise_on_failure=False)
    assert not r.certificate.certified and r.certificate.reasons


def test_hinfsyn_riccati_and_certify_on_a_discrete_plant():
    # SB10DD at 1 % above the optimum; certify checks the loop on the unit circle and
    # refuses a claim below the achieved norm
    from pssynth.synthesis import riccati_optimum

    gd = _zoh_plant(0.2)
    r = hinfsyn_riccati(gd)
    gs = riccati_optimum(gd, rtol=1e-6).gamma_star
    assert r.certificate.certified and r.solver["name"] == "slycot.sb10dd"
    assert r.gamma == pytest.approx(gs * 1.01, rel=1e-3)
    from pssynth.synthesis import closed_loop

    cl = closed_loop(gd, r.controller)
    assert r.certificate.hinf_norm == pytest.approx(_sigma_max_circle(cl), rel=1e-4)
    assert r.certificate.details["spectral_radius"] < 1.0
    low = certify(gd, r.controller, gamma_hinf=0.9 * r.certificate.hinf_norm)
    assert not low.certified and "exceeds the claimed gamma" in low.reasons[0]
    with pytest.raises(SynthesisInputError, match="continuous-time only"):
        hinfsyn_riccati(gd, method="hinfsyn")
