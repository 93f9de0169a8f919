"""Random generalized plants for the synthesis tests (stabilisable and detectable)."""

from __future__ import annotations

import numpy as np

from pssynth.synthesis.plant import GeneralizedPlant


def random_plant(n: int, seed: int, *, nu: int = 1, ny: int = 1, nw1: int = 1,
                 nz1: int | None = None, shift: float | None = None) -> GeneralizedPlant:
    """A regular H-inf plant: process noise w1, measurement noise on y, z = [C1x x; u].

    D12 = [0; I] and D21 = [0, I] have full rank, D11 = 0 and D22 = 0, so the Riccati
    (SB10AD) solution exists and can serve as the reference. A has a random shift so
    that about half of the plants are open-loop unstable.
    """
    rng = np.random.default_rng(seed)
    if shift is None:
        shift = rng.uniform(-0.3, 1.0)
    A = rng.normal(size=(n, n)) / np.sqrt(n) - shift * np.eye(n)
    nz1 = nz1 if nz1 is not None else max(1, n // 3)
    B1 = np.hstack([rng.normal(size=(n, nw1)), np.zeros((n, ny))])
    B2 = rng.normal(size=(n, nu))
    C1 = np.vstack([rng.normal(size=(nz1, n)), np.zeros((nu, n))])
    C2 = rng.normal(size=(ny, n))
    D12 = np.vstack([np.zeros((nz1, nu)), np.eye(nu)])
    D21 = np.hstack([np.zeros((ny, nw1)), np.eye(ny)])
    return GeneralizedPlant(A, B1, B2, C1, C2, None, D12, D21, None)
