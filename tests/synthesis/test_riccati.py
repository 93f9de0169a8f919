"""The robust Riccati route (pssynth.synthesis.riccati): named assumptions, the stated
regularisation, verified central controllers; judged by independent closed-loop norms
and the LMI optimum."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from pssynth.errors import SynthesisInputError
from pssynth.synthesis import riccati as ric
from pssynth.synthesis.algorithms.algorithm6_homotopy import homotopy_hinf
from pssynth.synthesis.hinf import (hinf_optimum_riccati, hinf_output_feedback,
                                    hinfsyn_riccati)
from pssynth.synthesis.plant import GeneralizedPlant

from ._checks import close_loop, linf
from ._randplants import random_interconnected


def _norm(g, K):
    return linf(*close_loop(g, (K.A, K.B, K.C, K.D)))


def _d21_zero(seed=0):
    g, _ = random_interconnected(seed, N=2, n_i=3, stable=True)
    return g.with_matrices(D21=np.zeros_like(g.D21))


def test_conditions_named():
    g = _d21_zero()
    failed = ric.riccati_conditions(g)["failed"]
    assert len(failed) == 1 and "D21" in failed[0] and "rank 0" in failed[0]
    g12 = g.with_matrices(D21=random_interconnected(0, N=2, n_i=3)[0].D21,
                          D12=np.zeros_like(g.D12))
    failed = ric.riccati_conditions(g12)["failed"]
    assert len(failed) == 1 and "D12" in failed[0] and "column rank" in failed[0]
    # imaginary-axis zero of (A, B2, C1, D12): z = x_1 of an integrator-free channel
    gi = GeneralizedPlant(A=[[0.0, 1.0], [0.0, -1.0]], B1=[[1.0, 0.0], [0.0, 0.0]],
                          B2=[[0.0], [1.0]], C1=[[0.0, 1.0], [0.0, 0.0]],
                          C2=[[1.0, 0.0]], D12=[[0.0], [1.0]], D21=[[0.0, 1.0]])
    failed = ric.riccati_conditions(gi)["failed"]
    assert any(f.startswith("(A3)") for f in failed), failed


def test_errors_name_the_failed_condition():
    g = _d21_zero()
    for call in (lambda: hinf_optimum_riccati(g), lambda: hinfsyn_riccati(g),
                 lambda: hinfsyn_riccati(g, gamma=10.0)):
        with pytest.raises(SynthesisInputError, match=r"D21 .* rank 0 < ny"):
            call()
    # stabilisability is named too (a mode not reachable from u)
    gu = GeneralizedPlant(A=[[1.0, 0.0], [0.0, -1.0]], B1=np.eye(2),
                          B2=[[0.0], [1.0]], C1=np.vstack([np.eye(2), [[0, 0]]]),
                          C2=np.eye(2), D12=[[0.0], [0.0], [1.0]],
                          D21=np.eye(2))
    with pytest.raises(SynthesisInputError, match="not stabilisable"):
        hinf_optimum_riccati(gu)


@pytest.mark.parametrize("which", ["D21", "D12"])
def test_regularisation_is_reported_and_close_to_the_lmi_optimum(which):
    g0, _ = random_interconnected(2, N=2, n_i=3, stable=True)
    g = g0.with_matrices(**{which: np.zeros_like(getattr(g0, which))})
    opt = ric.riccati_optimum(g, rtol=1e-4, regularize=True)
    reg = opt.regularisation
    assert reg["eps"] > 0 and reg["conditions_failed"]
    assert (reg["w_added"] if which == "D21" else reg["z_added"]) == 2
    # the controller is verified on the ORIGINAL plant, independently
    nrm = _norm(g, opt.controller)
    assert nrm == pytest.approx(opt.hinf_norm, rel=1e-5)
    # the LMI route (no rank assumption) gives the optimum: the regularised estimate
    # lies above it (a controller achieves it) and within 1 %
    lmi = hinf_output_feedback(g).bounds["gamma_min_lmi"]
    assert nrm >= lmi * (1 - 1e-3)
    assert opt.gamma_star <= 1.01 * lmi
    # the effect of eps on gamma* is reported (a finite estimate)
    assert reg["gamma_effect"] is not None and abs(reg["gamma_effect"]) < 0.01 * lmi
    # hinfsyn_riccati on the same plant with regularize=True: certified on the original
    r = hinfsyn_riccati(g, regularize=True)
    assert r.certified and _norm(g, r.controller) <= r.gamma
    assert r.bounds["regularisation"]["eps"] == reg["eps"]


def test_wrong_routine_level_is_logged_and_the_verified_controller_kept(monkeypatch,
                                                                         caplog):
    """A routine claiming a level its controller does not reach is rejected (logged);
    the other route's verified controller is returned with its true norm."""
    g, _ = random_interconnected(0, N=2, n_i=3, stable=True)
    gs = hinf_optimum_riccati(g, rtol=1e-4)

    def bad(design, gamma):         # a destabilising "controller at gamma"
        n = design.n
        return (np.eye(n), np.ones((n, design.ny)), np.ones((design.nu, n)),
                np.zeros((design.nu, design.ny)))

    monkeypatch.setitem(ric._ROUTES, "sb10ad", bad)
    with caplog.at_level(logging.INFO, logger="pssynth.synthesis.riccati"):
        K, nrm, route = ric.central_controller(g, 1.3 * gs)
    assert route == "sb10fd"
    assert nrm == pytest.approx(_norm(g, K), rel=1e-6) and gs * (1 - 1e-4) <= nrm < 1.3 * gs
    assert any("SB10AD" in m and "rejected" in m for m in caplog.messages)


def test_homotopy_starts_on_a_plant_with_d21_zero():
    g = _d21_zero(0)
    r = homotopy_hinf(g, 0, raise_on_failure=False)
    cen = r.settings["centralized"]
    assert cen["regularisation"]["eps"] > 0
    assert r.lambda_reached == 1.0 and r.success
    full = r.controller.to_full()
    A, B, C, D = close_loop(g, (full.A, full.B, full.C, full.D))
    assert np.max(np.linalg.eigvals(A).real) < 0
    nrm = linf(A, B, C, D)
    assert nrm == pytest.approx(r.hinf_norm, rel=1e-5) and nrm < r.gamma
    # no controller beats the full-order optimum (LMI route, no rank assumption)
    assert nrm >= hinf_output_feedback(g).bounds["gamma_min_lmi"] * (1 - 1e-3)
