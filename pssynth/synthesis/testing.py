"""Random interconnected plants with a known decentralized stabiliser (tests, benchmarks),
and the small plant of the algorithms' examples (:func:`two_unstable_stations`).

The plants are built *closed loop first*: pick the local controllers and the stable
local closed loops, then back-solve the open-loop A_i; finally add an interconnection M
small enough that the known controller still stabilises the full plant with a
block-diagonal Lyapunov certificate that covers M (xi_i >= 1). So a decentralized
stabiliser of the requested order provably exists, while the open-loop subsystems are
usually unstable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pssynth.synthesis.plant import GeneralizedPlant, InterconnectedPlant, block_diag
from pssynth.synthesis.results import DecentralizedController, StateSpaceController

__all__ = ["KnownStabilised", "random_stabilisable_plant", "two_unstable_stations",
           "random_coupled_plant"]


def two_unstable_stations(a: float = 1.0, coupling: float = 0.1) -> InterconnectedPlant:
    """Two first-order stations x_i' = a x_i + coupling x_j + u_i, y_i = x_i (unstable for
    a > 0): the plant of the examples in the algorithms' docstrings.

    Examples
    --------
    >>> two_unstable_stations().A.tolist()
    [[1.0, 0.1], [0.1, 1.0]]
    """
    return InterconnectedPlant(A=[[a, coupling], [coupling, a]], B=np.eye(2), C=np.eye(2),
                               partition=((1, 1, 1), (1, 1, 1)))


@dataclass(frozen=True)
class KnownStabilised:
    """A random plant and the decentralized controller it was built around.

    Attributes
    ----------
    plant : InterconnectedPlant
    controller : DecentralizedController
        A controller of the requested orders that stabilises ``plant`` (the witness).
    open_loop_unstable : bool
        True if A = A_D + M has an eigenvalue with Re >= 0.
    """

    plant: InterconnectedPlant
    controller: DecentralizedController
    open_loop_unstable: bool


def _rand_orth(rng, k):
    q, r = np.linalg.qr(rng.standard_normal((k, k)))
    return q * np.sign(np.diag(r))


def random_stabilisable_plant(rng: np.random.Generator, sizes, orders=None, *,
                              decay: float = 1.0, coupling: float = 0.3,
                              unstable: float = 1.0, time_scales: float = 1.0,
                              coupling_rank: int | None = None) -> KnownStabilised:
    """Build a random interconnected plant that a decentralized controller stabilises.

    Parameters
    ----------
    rng : numpy.random.Generator
    sizes : sequence of (n_i, m_i, q_i)
        Subsystem partition (m_i, q_i <= n_i).
    orders : sequence of int, optional
        Orders n_ci of the witness controllers (default all 0, static gains).
    decay : float
        The local closed loops satisfy sym(A_cl,i) <= -decay I (Q = I certifies them).
    coupling : float
        Size of the interconnection relative to the largest one that the witness still
        covers with xi_i >= 1 (so keep it < 1 for a certified witness).
    unstable : float
        How far the open-loop subsystems are pushed unstable: A_i = A_cl,i - B_i D_ci C_i
        with -B_i D_ci C_i having an eigenvalue (decay + 0.5 + unstable) * (1 .. 1.5), so
        open-loop eigenvalues reach about ``unstable`` (0 gives marginal cases).
    time_scales : float
        If > 1, each subsystem's states are rescaled by factors in
        [1/time_scales, time_scales] (a diagonal similarity), which makes the data badly
        scaled as in per-unit power system models while keeping stabilisability.
    coupling_rank : int, optional
        Rank of each block row M_i (default: full). Power-system interconnections act
        through a few network variables per machine, so their block rows have low rank.

    Returns
    -------
    KnownStabilised
    """
    sizes = [tuple(int(v) for v in s) for s in sizes]
    N = len(sizes)
    orders = [0] * N if orders is None else [int(o) for o in orders]
    A_blocks, B_blocks, C_blocks, ctrls, Acl_blocks = [], [], [], [], []
    for (n, m, q), nc in zip(sizes, orders):
        for _ in range(100):
            B = rng.standard_normal((n, m))
            C = rng.standard_normal((q, n))
            B /= np.linalg.norm(B, 2)
            C /= np.linalg.norm(C, 2)
            if np.linalg.norm(C @ B, 2) > 0.2:
                break
        ne = n + nc
        # extended closed loop [[A + B D C, B Cc], [Bc C, Ac]] with sym <= -decay I
        S = rng.standard_normal((ne, ne))
        S = S - S.T
        Acl = -(decay + 0.5) * np.eye(ne) + 0.5 * S
        # the coupling blocks B Cc and Bc C are fixed by the controller; choose Cc, Bc
        # small enough that the symmetric part stays <= -decay I
        Cc = 0.4 * rng.standard_normal((m, nc))
        Bc = 0.4 * rng.standard_normal((nc, q))
        Acl[:n, n:] = B @ Cc
        Acl[n:, :n] = Bc @ C
        Ac = Acl[n:, n:]
        offd = np.linalg.norm(Acl[:n, n:] + Acl[n:, :n].T, 2) / 2 if nc else 0.0
        shift = max(0.0, offd - 0.5)  # keep sym(Acl) <= -decay I
        Acl[:n, :n] -= shift * np.eye(n)
        Acl[n:, n:] -= shift * np.eye(nc)
        Ac = Acl[n:, n:]
        # D_c = -s (CB)' / ||CB||^2 makes -B D_c C destabilising: its nonzero
        # eigenvalues are those of s (CB)'(CB) / ||CB||^2, the largest being s
        CB = C @ B
        s_ = (decay + 0.5 + unstable) * (1.0 + 0.5 * rng.random())
        D = -s_ * CB.T / np.linalg.norm(CB, 2) ** 2
        # A + B D C = Acl11  =>  A = Acl11 - B D C  (destabilised by -B D C)
        A = Acl[:n, :n] - B @ D @ C
        A_blocks.append(A)
        B_blocks.append(B)
        C_blocks.append(C)
        Acl_blocks.append(Acl)
        ctrls.append((Ac, Bc, Cc, D))
    # interconnection: with Q = I for the local loops, the condition
    # -2 decay I + I + sum_i H_i' H_i / gamma_i < 0 holds for gamma_i = 1 if
    # sum_i ||M_i||^2 < 2 decay - 1 (M_i the block rows).
    n_tot = sum(s[0] for s in sizes)
    sl, k = [], 0
    for s in sizes:
        sl.append(slice(k, k + s[0]))
        k += s[0]
    M = np.zeros((n_tot, n_tot))
    if N > 1:
        for i in range(N):
            others = [j for j in range(N) if j != i]
            ncols = sum(sizes[j][0] for j in others)
            r = ncols if coupling_rank is None else min(int(coupling_rank), ncols,
                                                        sizes[i][0])
            row = rng.standard_normal((sizes[i][0], r)) @ rng.standard_normal((r, ncols))
            c = 0
            for j in others:
                M[sl[i], sl[j]] = row[:, c:c + sizes[j][0]]
                c += sizes[j][0]
        budget = np.sqrt(max(2 * decay - 1.0, 1e-6) / N)
        for i in range(N):
            nr = np.linalg.norm(M[sl[i], :], 2)
            if nr > 0:
                M[sl[i], :] *= coupling * budget / nr
    A = block_diag(A_blocks) + M
    B = block_diag(B_blocks)
    C = block_diag(C_blocks)
    if time_scales > 1:
        t = np.exp(rng.uniform(-np.log(time_scales), np.log(time_scales), n_tot))
        # x = T x_new: A_new = T^-1 A T, B_new = T^-1 B, C_new = C T
        A = (A * t[None, :]) / t[:, None]
        B = B / t[:, None]
        C = C * t[None, :]
    plant = InterconnectedPlant(A=A, B=B, C=C, partition=tuple(sizes))
    ctrl = DecentralizedController(tuple(
        StateSpaceController(A=Ac, B=Bc, C=Cc, D=D, name=f"S{i}")
        for i, (Ac, Bc, Cc, D) in enumerate(ctrls)))
    ol = bool(np.max(np.linalg.eigvals(plant.A).real) >= 0)
    return KnownStabilised(plant, ctrl, ol)


def random_coupled_plant(rng: np.random.Generator, sizes, orders=None, *,
                         off_b: float = 0.2, off_c: float = 0.2, coupling: float = 0.3,
                         unstable: float = 1.0) -> GeneralizedPlant:
    """A :func:`random_stabilisable_plant` with off-block input and output couplings
    and performance channels, as a decentralized :class:`GeneralizedPlant`.

    B2 = B_D + B_off and C2 = C_D + C_off with every off-block entry of B_off and C_off
    standard normal, scaled so that ||B_off|| = off_b ||B_D|| and ||C_off|| =
    off_c ||C_D|| (an :class:`InterconnectedPlant` refuses such B and C). Channels: w a
    state disturbance (B1 = I) and a measurement noise (D21 = 0.1 I), z = [x; u]
    (C1 = [I; 0], D12 = [0; I]); D11 = D22 = 0.

    Examples
    --------
    >>> g = random_coupled_plant(np.random.default_rng(0), [(2, 1, 1), (2, 1, 1)])
    >>> (g.n, g.nw, g.nu, g.nz, g.ny), g.partition
    ((4, 6, 2, 6, 2), ((2, 1, 1), (2, 1, 1)))
    """
    base = random_stabilisable_plant(rng, sizes, orders, coupling=coupling,
                                     unstable=unstable).plant
    offB = rng.standard_normal(base.B.shape)
    offC = rng.standard_normal(base.C.shape)
    for sx, su, sy in zip(base.state_slices, base.input_slices, base.output_slices):
        offB[sx, su] = 0.0
        offC[sy, sx] = 0.0
    def scaled(off, ref, f):
        nrm = np.linalg.norm(off, 2)
        return off if nrm == 0 else off * (f * np.linalg.norm(ref, 2) / nrm)
    B2 = base.B + scaled(offB, base.B, off_b)
    C2 = base.C + scaled(offC, base.C, off_c)
    n, m, q = base.n, base.m, base.q
    return GeneralizedPlant(
        A=base.A, B1=np.hstack([np.eye(n), np.zeros((n, q))]), B2=B2,
        C1=np.vstack([np.eye(n), np.zeros((m, n))]), C2=C2,
        D12=np.vstack([np.zeros((n, m)), np.eye(m)]),
        D21=np.hstack([np.zeros((q, n)), 0.1 * np.eye(q)]),
        partition=tuple(base.partition))
