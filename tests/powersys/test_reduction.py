"""Model reduction of an external subsystem (Sec. 3.5)."""

from __future__ import annotations

import json

import control
import numpy as np
import pytest
from typer.testing import CliRunner

from pssynth import cases
from pssynth.cli import app
from pssynth.powersys import linearize, solve_power_flow
from pssynth.powersys.reduction import (external_model, hankel_approximation,
                                        hankel_singular_values, reduce_external, split_case)


@pytest.fixture(scope="module")
def two_area():
    c = cases.load("two-area")
    return c, solve_power_flow(c)


def test_split_of_two_area(two_area):
    c, _ = two_area
    s = split_case(c, ["A"])
    assert s.boundary_buses == (7,)
    assert s.internal_generators == ("G1", "G2") and s.external_generators == ("G3", "G4")
    assert split_case(c, ["G2"]) == s


def test_rebuild_without_reduction_is_the_full_model(two_area):
    c, pf = two_area
    blk = external_model(c, pf, split_case(c, ["A"]))
    r = reduce_external(c, pf, keep=["A"], order=blk["Ae"].shape[0])
    e_full = np.sort_complex(np.linalg.eigvals(linearize(c, pf).A))
    e_rebuilt = np.sort_complex(np.linalg.eigvals(r.full.A))
    np.testing.assert_allclose(e_rebuilt, e_full, atol=1e-9)
    assert r.max_rel_fr_error < 1e-9


@pytest.mark.parametrize("method", ["truncate", "spa", "hankel"])
def test_interarea_mode_kept_and_error_falls_with_order(two_area, method):
    c, pf = two_area
    r10 = reduce_external(c, pf, keep=["A"], order=10, method=method)
    r4 = reduce_external(c, pf, keep=["A"], order=4, method=method)
    assert r10.interarea_f_hz_reduced == pytest.approx(r10.interarea_f_hz_full, rel=0.02)
    assert r10.max_rel_fr_error < 0.05 and r10.max_rel_fr_error < r4.max_rel_fr_error
    assert r10.reduced.A.shape[0] == r10.full.A.shape[0] - (r10.order_full - 10)
    # apart from the rigid-angle mode (absolute angles: a zero eigenvalue in the full
    # model, which the reduction may move by a few 1e-3), the reduced model is stable
    lam = np.linalg.eigvals(r10.reduced.A)
    lam = np.delete(lam, np.argmin(np.abs(lam)))
    assert np.max(lam.real) < 0


def test_balanced_truncation_respects_its_a_priori_bound(two_area):
    """‖G_e − Ĝ_e‖∞ ≤ 2 Σ_{j>r} σ_j for the external model itself (independent norm)."""
    c, pf = two_area
    blk = external_model(c, pf, split_case(c, ["A"]))
    G = control.ss(blk["Ae"], blk["Be"], blk["Ce"], blk["De"])
    hsv = np.real(control.hsvd(G))
    for r in (4, 8):
        Gr = control.balred(G, r, method="truncate")
        err = control.linfnorm(G - Gr)[0]
        assert err <= 2 * hsv[r:].sum() * (1 + 1e-6)


def test_hankel_singular_values_match_python_control_and_never_nan():
    rng = np.random.default_rng(4)
    for _ in range(5):                      # minimal random systems: same as control.hsvd
        A = rng.normal(size=(6, 6))
        A -= (np.max(np.linalg.eigvals(A).real) + 0.3) * np.eye(6)
        B, C = rng.normal(size=(6, 2)), rng.normal(size=(2, 6))
        ref = np.sort(np.real(control.hsvd(control.ss(A, B, C, np.zeros((2, 2))))))[::-1]
        np.testing.assert_allclose(hankel_singular_values(A, B, C), ref, rtol=1e-7)
    # a non-minimal system (one state neither driven nor seen): a 0, not NaN
    A = np.diag([-1.0, -2.0, -3.0])
    B = np.array([[1.0], [1.0], [0.0]])
    C = np.array([[1.0, 1.0, 0.0]])
    h = hankel_singular_values(A, B, C)
    assert np.all(np.isfinite(h)) and h[-1] == pytest.approx(0.0, abs=1e-12)


def test_hankel_approximation_is_optimal_in_the_hankel_norm():
    """Glover: the Hankel-norm error of the optimal order-k approximation is σ_{k+1}."""
    # control.rss draws from numpy's global generator; about 1 in 60 draws is
    # non-minimal (a Hankel singular value ~ 0), where python-control's hsvd gave NaN;
    # hankel_singular_values clips those round-off negatives, so any draw works
    np.random.seed(58)   # seed 58: one of those non-minimal draws comes first
    for _ in range(3):
        G = control.rss(8, 2, 2)
        A, B, C, D = (np.asarray(G.A), np.asarray(G.B), np.asarray(G.C), np.asarray(G.D))
        A = A - (max(np.linalg.eigvals(A).real) + 0.5) * np.eye(8)  # strictly stable
        hsv = hankel_singular_values(A, B, C)
        k = 3
        Ar, Br, Cr, Dr = hankel_approximation(A, B, C, D, k)
        assert Ar.shape == (k, k) and np.max(np.linalg.eigvals(Ar).real) < 0
        E = control.ss(A, B, C, D) - control.ss(Ar, Br, Cr, Dr)
        hankel_norm = hankel_singular_values(E.A, E.B, E.C)[0]
        assert hankel_norm == pytest.approx(hsv[k], rel=1e-6)


def test_reduce_cli(tmp_path):
    out = tmp_path / "red.json"
    res = CliRunner().invoke(app, ["reduce", "two-area", "--keep", "A", "--order", "8",
                                   "--method", "spa", "--json", "-o", str(out)])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    for k in ("order_full", "order_reduced", "interarea_f_hz_full", "interarea_f_hz_reduced",
              "max_rel_fr_error"):
        assert k in d
    saved = json.loads(out.read_text())
    assert np.array(saved["A"]).shape[0] == d["states_reduced"]
    bad = CliRunner().invoke(app, ["reduce", "two-area", "--keep", "nowhere", "--order", "3"])
    assert bad.exit_code == 2


def test_design_on_reduced_model_checked_on_full_model():
    """Algorithm I on the model with area B reduced (order 6) vs on the full model; both
    checked on the full nonlinear model's linearization with the PSSs in the slots."""
    from pssynth.assess.reduced_design import compare_reduced_design

    r = compare_reduced_design(cases.load("two-area"), order=6)
    assert r.generators == ("G1", "G2")
    assert r.states_reduced < r.states_full
    for chk in (r.check_full_design, r.check_reduced_design):
        assert chk["stable"]
        assert chk["spectral_abscissa"] < r.check_open_loop["spectral_abscissa"]
    assert abs(r.damping_loss) < 0.01
