"""Independent closed-loop checks for the tests (python-control / numpy only)."""

from __future__ import annotations

import control
import numpy as np
import pytest


def close_loop(g, K):
    """Plant g (D22 = 0) closed with u = K(s) y; K = (A, B, C, D) of the full controller."""
    Ak, Bk, Ck, Dk = (np.asarray(v, float) for v in K)
    nc = Ak.shape[0]
    A = np.block([[g.A + g.B2 @ Dk @ g.C2, g.B2 @ Ck], [Bk @ g.C2, Ak]])
    B = np.vstack([g.B1 + g.B2 @ Dk @ g.D21, Bk @ g.D21])
    C = np.hstack([g.C1 + g.D12 @ Dk @ g.C2, g.D12 @ Ck])
    D = g.D11 + g.D12 @ Dk @ g.D21
    if nc == 0:
        A, B, C = A[:g.n, :g.n], B[:g.n], C[:, :g.n]
    return A, B, C, D


def _sigma_max(A, B, C, D, w):
    n = A.shape[0]
    return np.linalg.norm(C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D, 2)


def linf(A, B, C, D):
    """||.||_inf by python-control (AB13DD), verified; inf if unstable.

    The library's figure is not taken on trust: it must be attained (sigma_max of the
    frequency response at the returned peak frequency equals it) and no point of a
    log-spaced frequency grid may exceed it.
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, D))
    if np.max(np.linalg.eigvals(A).real) >= 0:
        return np.inf
    nrm, wpk = control.linfnorm(control.ss(A, B, C, D))
    nrm, wpk = float(nrm), float(wpk)
    if np.isfinite(wpk):
        attained = _sigma_max(A, B, C, D, wpk)
        assert attained == pytest.approx(nrm, rel=1e-5, abs=1e-12), \
            f"AB13DD norm {nrm:.8g} not attained at its peak frequency ({attained:.8g})"
    grid = max(_sigma_max(A, B, C, D, w) for w in np.concatenate(
        [[0.0], np.logspace(-3, 4, 120)]))
    assert grid <= nrm * (1 + 1e-6) + 1e-12, \
        f"AB13DD norm {nrm:.8g} below a frequency-grid value {grid:.8g}"
    return nrm


def h2(A, B, C):
    return float(control.h2norm(control.ss(A, B, C, 0))) if hasattr(control, "h2norm") \
        else float(np.sqrt(np.trace(B.T @ control.lyap(A.T, C.T @ C) @ B)))
