"""Independent closed-loop checks for the tests (python-control / numpy only)."""

from __future__ import annotations

import control
import numpy as np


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


def linf(A, B, C, D):
    """||.||_inf by python-control (AB13DD); inf if unstable."""
    if np.max(np.linalg.eigvals(A).real) >= 0:
        return np.inf
    return float(control.linfnorm(control.ss(A, B, C, D))[0])


def h2(A, B, C):
    return float(control.h2norm(control.ss(A, B, C, 0))) if hasattr(control, "h2norm") \
        else float(np.sqrt(np.trace(B.T @ control.lyap(A.T, C.T @ C) @ B)))
