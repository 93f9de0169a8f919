"""Random interconnected generalized plants for the Algorithm IV-VI tests."""

from __future__ import annotations

import numpy as np

from pssynth.synthesis.plant import GeneralizedPlant, block_diag


def random_interconnected(seed: int, N: int = 2, n_i=3, *, coupling: float = 0.3,
                          n_w0: int = 1, n_w1: int = 2, n_z: int = 2,
                          stable: bool = True, damping: float = 0.3):
    """N subsystems of n_i states, 1 input, 1 measurement each.

    Per subsystem: w0_i (1 column, H2 channel: a state disturbance), w1_i (n_w1 columns:
    an input disturbance and a measurement noise), z_i (n_z - 1 state outputs and the
    control effort). The plant is returned with w ordered [w0 (all); w1 (all)].
    Subsystem matrices are random with eigenvalues shifted to real part <= -damping
    (``stable``) or with one mode possibly mildly unstable.
    """
    rng = np.random.default_rng(seed)
    ns = [n_i] * N if np.isscalar(n_i) else list(n_i)
    Ab, B2b, C2b, B0b, B1b, C1b, D12b, D21b = ([] for _ in range(8))
    for k, n in enumerate(ns):
        A = rng.standard_normal((n, n))
        ev = np.linalg.eigvals(A).real.max()
        shift = ev + damping if stable else ev - 0.1 * rng.random()
        A = A - shift * np.eye(n)
        B = rng.standard_normal((n, 1))
        C = rng.standard_normal((1, n))
        Ab.append(A)
        B2b.append(B)
        C2b.append(C)
        B0b.append(rng.standard_normal((n, n_w0)) * 0.5)
        W1 = np.zeros((n, n_w1))
        W1[:, 0:1] = B  # disturbance at the input summing junction
        B1b.append(W1)
        Cz = np.vstack([rng.standard_normal((n_z - 1, n)), np.zeros((1, n))])
        C1b.append(Cz)
        D12 = np.zeros((n_z, 1))
        D12[-1, 0] = 0.5
        D12b.append(D12)
        D21 = np.zeros((1, n_w1))
        D21[0, -1] = 0.1  # measurement noise
        D21b.append(D21)
    A = block_diag(Ab)
    n = A.shape[0]
    M = coupling * rng.standard_normal((n, n))
    off = 0
    for nn in ns:
        M[off:off + nn, off:off + nn] = 0.0
        off += nn
    A = A + M
    B1 = np.hstack([block_diag(B0b), block_diag(B1b)])
    C1 = block_diag(C1b)
    D11 = np.zeros((C1.shape[0], B1.shape[1]))
    D21 = np.hstack([np.zeros((N, N * n_w0)), block_diag(D21b)])
    g = GeneralizedPlant(A=A, B1=B1, B2=block_diag(B2b), C1=C1, C2=block_diag(C2b),
                         D11=D11, D12=block_diag(D12b), D21=D21,
                         partition=tuple((nn, 1, 1) for nn in ns))
    return g, N * n_w0
