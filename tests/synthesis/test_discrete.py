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
             "hinf_output_feedback": lambda: hinf_output_feedback(g),
             "hinfsyn_riccati": lambda: hinfsyn_riccati(g),
             "hinf_optimum_riccati": lambda: hinf_optimum_riccati(g),
             "homotopy_hinf": lambda: homotopy_hinf(g, 0),
             "structured_h2hinf": lambda: structured_h2hinf(g, static_gain()),
             "static_output_feedback": lambda: static_output_feedback(p),
             "dynamic_output_feedback": lambda: dynamic_output_feedback(p, [0, 0]),
             "certify": lambda: certify(g, K)}
    for name, call in calls.items():
        with pytest.raises(SynthesisInputError, match=name) as ei:
            call()
        assert "dt=0.1" in str(ei.value) or "dt=0.5" in str(ei.value), name
