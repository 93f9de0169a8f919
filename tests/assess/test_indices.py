"""Transient indices against analytic integrals."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pssynth.assess.indices import (IndexInputError, deviation_integral, first_swing_peak,
                                    settled, transient_indices)

T = np.linspace(0.0, 30.0, 30001)


@given(a=st.floats(0.2, 5.0), amp=st.floats(-2.0, 2.0))
@settings(max_examples=30, deadline=None)
def test_exponential_decay_integrals(a, amp):
    x = 1.0 + amp * np.exp(-a * np.clip(T - 1.0, 0, None)) * (T >= 1.0)
    # absolute deviation from the equilibrium 1.0 after t0 = 1: |amp| (1 - e^{-29a}) / a
    exact = abs(amp) * (1 - np.exp(-29 * a)) / a
    assert deviation_integral(T, x, t0_s=1.0) == pytest.approx(exact, rel=1e-4, abs=1e-9)
    exact_sq = amp ** 2 * (1 - np.exp(-58 * a)) / (2 * a)
    assert deviation_integral(T, x, t0_s=1.0, kind="squared") == pytest.approx(
        exact_sq, rel=1e-4, abs=1e-9)


def test_damped_sine_absolute_integral():
    # ∫_0^∞ |e^{-σt} sin(ωt)| dt = (ω/(σ²+ω²)) · coth(πσ/(2ω))
    s, w = 0.3, 2 * np.pi * 0.7
    t = np.linspace(0.0, 60.0, 600001)
    x = np.exp(-s * t) * np.sin(w * t)
    exact = w / (s * s + w * w) / np.tanh(np.pi * s / (2 * w))
    assert deviation_integral(t, x, t0_s=0.0, x_ref=0.0) == pytest.approx(exact, rel=1e-4)


def test_indices_sum_over_generators_and_ratios():
    x = 1.0 + 0.1 * np.exp(-T) * (T >= 1.0)
    sig = {g: {"Pg": x, "Vt": x, "Efd": 2 * x - 1} for g in ("G1", "G2")}
    idx = transient_indices(T, sig, t0_s=1.0)
    one = deviation_integral(T, x, t0_s=1.0)
    assert idx.Pg == pytest.approx(2 * one)
    assert idx.Efd == pytest.approx(4 * one)
    half = transient_indices(T, {g: {k: 1 + (v - 1) / 2 for k, v in s.items()}
                                 for g, s in sig.items()}, t0_s=1.0)
    assert half.ratio(idx)["IR_Pg"] == pytest.approx(0.5)
    assert idx.normalised(idx)["IN_Vt"] == pytest.approx(1.0)


def test_first_swing_and_settling():
    x = 0.2 * np.exp(-0.5 * (T - 1.15)) * np.sin(2 * np.pi * (T - 1.15)) * (T >= 1.15)
    tau = np.arctan(2 * np.pi / 0.5) / (2 * np.pi)  # first extremum of the damped sine
    exact = 0.2 * np.exp(-0.5 * tau) * np.sin(2 * np.pi * tau)
    assert first_swing_peak(T, x, t_clear_s=1.15) == pytest.approx(exact, rel=1e-4)
    assert settled(T, x)
    growing = 1e-3 * np.exp(0.1 * T) * np.sin(3 * T)
    assert not settled(T, growing)


def test_bad_input_is_rejected():
    with pytest.raises(IndexInputError):
        deviation_integral(T, T[:-1], t0_s=0.0)
    with pytest.raises(IndexInputError):
        deviation_integral(T, np.full_like(T, np.nan), t0_s=0.0)
    with pytest.raises(IndexInputError):
        deviation_integral(T, T, t0_s=40.0)
    with pytest.raises(IndexInputError, match="Efd"):
        transient_indices(T, {"G1": {"Pg": T, "Vt": T}}, t0_s=1.0)
