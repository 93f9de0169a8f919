"""Decentralized fixed modes (Wang-Davison): eigenvalues no decentralized controller
moves, found by random block-diagonal gains; Algorithms I-III refuse a plant with an
unstable or imaginary-axis fixed mode before any LMI (synthesis/fixed_modes.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pssynth.errors import SynthesisInputError
from pssynth.synthesis.algorithms.algorithm1_static import static_output_feedback
from pssynth.synthesis.algorithms.algorithm2_3_dynamic import dynamic_output_feedback
from pssynth.synthesis.fixed_modes import decentralized_fixed_modes
from pssynth.synthesis.plant import InterconnectedPlant
from pssynth.synthesis.testing import random_stabilisable_plant


def _triangular(lam1: float = 0.5):
    """Two stations of one state each; station 1's actuator does not reach its state
    (B_1 = 0), and x1 drives x2 but not back: A + B K_D C = [[lam1, 0], [1, -1 + k2]]
    keeps lam1 for every block-diagonal K_D."""
    A = np.array([[lam1, 0.0], [1.0, -1.0]])
    B = np.array([[0.0, 0.0], [0.0, 1.0]])
    C = np.array([[1.0, 0.0], [0.0, 1.0]])
    return InterconnectedPlant(A=A, B=B, C=C, partition=((1, 1, 1), (1, 1, 1)))


def test_a_mode_no_station_reaches_is_fixed_and_the_others_are_not():
    p = _triangular(0.5)
    fixed = decentralized_fixed_modes(p.A, p.B, p.C, p.partition)
    assert fixed.size == 1 and fixed[0] == pytest.approx(0.5, abs=1e-9)
    # truth check: for any block-diagonal K, 0.5 stays an eigenvalue, -1 moves
    rng = np.random.default_rng(3)
    for _ in range(5):
        K = np.diag(rng.standard_normal(2) * 3)
        mu = np.linalg.eigvals(p.A + p.B @ K @ p.C)
        assert np.min(np.abs(mu - 0.5)) < 1e-12
    assert np.min(np.abs(np.linalg.eigvals(p.A + p.B @ np.diag([0.0, 2.0]) @ p.C) + 1)) > 0.1


def test_a_mode_every_station_cannot_see_is_fixed_even_if_reached():
    # the power-system case: x1 is a common mode that every input drives but that no
    # output sees (a zero mode hidden by the washouts)
    A = np.array([[0.0, 0.0, 0.0], [0.0, -1.0, 0.3], [0.0, 0.2, -2.0]])
    B = np.array([[1.0, 1.0], [1.0, 0.0], [0.0, 1.0]])
    C = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    fixed = decentralized_fixed_modes(A, B, C, ((2, 1, 1), (1, 1, 1)))
    assert fixed.size == 1 and abs(fixed[0]) < 1e-12


def test_a_decentralized_but_not_centralized_fixed_mode():
    # centrally controllable and observable; with station 1 = (u1, y1), station 2 =
    # (u2, y2): A + B diag(k1, k2) C = [[1, 0, k1], [k2, 2, 0], [0, 0, 3]] is block
    # triangular in x3, whose eigenvalue 3 no decentralized gain moves; a full gain
    # (u1 from y2, ...) does
    A = np.diag([1.0, 2.0, 3.0])
    B = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    C = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    Bx = np.hstack([B, np.array([[0.0], [0.0], [1.0]])])     # + a third input on x3
    fixed = decentralized_fixed_modes(A, B, C, ((1, 1, 1), (2, 1, 1)))
    assert np.any(np.abs(fixed - 3.0) < 1e-9)
    assert not np.any(np.abs(decentralized_fixed_modes(
        A, Bx, np.vstack([C, [0.0, 1.0, 0.0]]), ((1, 1, 1), (1, 1, 1), (1, 1, 1))) - 3.0)
        < 1e-9)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), N=st.integers(2, 4), ni=st.integers(1, 4))
def test_random_stabilisable_plants_have_no_unstable_fixed_mode(seed, N, ni):
    p = random_stabilisable_plant(np.random.default_rng(seed), [(ni, 1, 1)] * N).plant
    fixed = decentralized_fixed_modes(p.A, p.B, p.C, p.partition)
    assert np.all(fixed.real < 0)      # a static decentralized stabiliser exists


def test_algorithms_I_to_III_refuse_an_unstable_fixed_mode_naming_it():
    p = _triangular(0.5)
    for run in (lambda: static_output_feedback(p),
                lambda: dynamic_output_feedback(p, orders=1)):
        with pytest.raises(SynthesisInputError, match="decentralized fixed mode.*0.5"):
            run()
    # a stable fixed mode is not an obstacle to stabilisation
    q = _triangular(-0.5)
    assert static_output_feedback(q).success
