"""The H-infinity part of ``bench_synthesis_general.py``: Algorithms VI (order 0) and
IV-V (static decentralized gain) at scale, against the full-order optimum gamma* and a
multi-start nonsmooth optimum of the same static decentralized gain.

Plants: ``pssynth.synthesis.testing.random_stabilisable_plant`` (unstable open loops, a
static decentralized stabiliser known by construction), N stations x n_i states, one
input and one output per station, dense coupling, with the channels of a PSS-like
problem: w = (input disturbances d, measurement noises v), z = (y, 0.5 u),
x' = A x + B (u + d), y = C x + 0.1 v.

Reference optimum (HIFOO-style): BFGS on ||T_zw(K)||_inf over diagonal K with the exact
gradient of the peak singular value, from the witness stabiliser and from each
algorithm's result (each perturbed by 10 %), the best point's norm recomputed by the
Hamiltonian iteration (an algorithm independent of AB13DD). Every reported norm is of a
closed loop formed here, not taken from the algorithms' results.

Run through ``python benchmarks/bench_synthesis_general.py --hinf`` (each size in a
fresh subprocess pinned to one core, peak RSS its own).
"""

from __future__ import annotations

import time

import numpy as np


def generalized(known):
    """The random plant with the PSS-like channels (module docstring)."""
    from pssynth.synthesis.plant import GeneralizedPlant

    p = known.plant
    n, m, q = p.n, p.B.shape[1], p.C.shape[0]
    return GeneralizedPlant(
        A=p.A, B1=np.hstack([p.B, np.zeros((n, q))]), B2=p.B,
        C1=np.vstack([p.C, np.zeros((m, n))]), C2=p.C,
        D11=np.zeros((q + m, m + q)), D12=np.vstack([np.zeros((q, m)), 0.5 * np.eye(m)]),
        D21=np.hstack([np.zeros((q, m)), 0.1 * np.eye(q)]), partition=p.partition)


def _loop(g):
    from pssynth.synthesis._closedloop import StaticLoop

    return StaticLoop(A=g.A, Bw=g.B1, Bu=g.B2, Cz=g.C1, Dzw=g.D11, Dzu=g.D12, Cy=g.C2,
                      Dyw=g.D21)


def static_norm(g, k) -> float:
    """||T_zw||_inf of g closed by u = diag(k) y (Hamiltonian iteration; inf if the loop
    is unstable)."""
    from pssynth.synthesis.norms import hinf_norm_hamiltonian

    A, B, C, D = _loop(g).closed(np.diag(np.asarray(k, float)))
    if np.max(np.linalg.eigvals(A).real) >= 0:
        return float("inf")
    return float(hinf_norm_hamiltonian((A, B, C, D), rtol=1e-7)[0])


def nonsmooth_optimum(g, starts, iters: int = 300, seed: int = 0):
    """Least ||T_zw||_inf over diagonal static gains: BFGS with the exact peak gradient
    from each start and a 10 % perturbation of it. Returns (norm, gain, evaluations)."""
    from scipy.optimize import minimize

    lp = _loop(g)
    rng = np.random.default_rng(seed)
    n_ev = [0]

    def f(x):
        n_ev[0] += 1
        h, _, G = lp.hinf_grad(np.diag(x))
        if G is None or not np.isfinite(h):
            return 1e6, np.zeros_like(x)
        return float(h), np.real(np.diag(G))

    best = (np.inf, None)
    for x0 in starts:
        for x in (np.asarray(x0, float),
                  np.asarray(x0, float) * (1 + 0.1 * rng.standard_normal(len(x0)))):
            if f(x)[0] >= 1e6:
                continue
            r = minimize(f, x, jac=True, method="BFGS",
                         options={"maxiter": iters, "gtol": 1e-9})
            h = static_norm(g, r.x)
            if h < best[0]:
                best = (h, r.x)
    return best[0], best[1], n_ev[0]


def hinf_one(N: int, ni: int, seed: int) -> dict:
    """Algorithms VI and IV-V on one random plant; the figures of one row."""
    import resource

    from pssynth.synthesis.algorithms.algorithm4_5_structured import structured_h2hinf
    from pssynth.synthesis.algorithms.algorithm6_homotopy import homotopy_hinf
    from pssynth.synthesis.riccati import riccati_optimum
    from pssynth.synthesis.structure import static_gain
    from pssynth.synthesis.testing import random_stabilisable_plant

    known = random_stabilisable_plant(np.random.default_rng(seed), [(ni, 1, 1)] * N,
                                      coupling=0.8)
    g = generalized(known)
    row = {"N": N, "n_i": ni, "n": g.n, "seed": seed}
    t0 = time.perf_counter()
    row["gamma_star"] = float(riccati_optimum(g).gamma_star)
    row["full_order_s"] = time.perf_counter() - t0
    gains = {}
    t0 = time.perf_counter()
    r6 = homotopy_hinf(g, 0, raise_on_failure=False)
    row["VI_s"] = time.perf_counter() - t0
    if r6.success:
        gains["VI"] = np.diag(r6.controller.to_full().D)
    t0 = time.perf_counter()
    r45 = structured_h2hinf(g, static_gain(), raise_on_failure=False)
    row["IV-V_s"] = time.perf_counter() - t0
    if r45.success:
        gains["IV-V"] = np.array([float(np.atleast_2d(k)[0, 0]) for k in r45.gains])
    for name, k in gains.items():
        row[f"{name}_norm"] = static_norm(g, k)
    witness = np.diag(known.controller.to_full().D)
    t0 = time.perf_counter()
    ref, _, evals = nonsmooth_optimum(g, [witness, *gains.values()])
    row.update({"nonsmooth_norm": ref, "nonsmooth_s": time.perf_counter() - t0,
                "nonsmooth_evaluations": evals,
                "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024})
    for name in ("VI", "IV-V"):
        h = row.get(f"{name}_norm")
        row[f"{name}_over_gamma_star"] = h / row["gamma_star"] if h else None
        row[f"{name}_over_nonsmooth"] = h / ref if h else None
    return row


def print_row(r: dict) -> None:
    def fx(v, f=".3f"):
        return "failed" if v is None else format(v, f)

    print(f"  {r['N']:2d} x {r['n_i']:2d} (n = {r['n']:3d}): gamma* {r['gamma_star']:.4g} "
          f"({r['full_order_s']:.1f} s); nonsmooth optimum {r['nonsmooth_norm']:.4g} "
          f"({r['nonsmooth_s']:.0f} s)", flush=True)
    for name in ("VI", "IV-V"):
        print(f"      {name:5s} {r[f'{name}_s']:6.1f} s  norm {fx(r.get(f'{name}_norm'), '.4g')}"
              f"  / gamma* {fx(r.get(f'{name}_over_gamma_star'))}  / nonsmooth "
              f"{fx(r.get(f'{name}_over_nonsmooth'), '.4f')}", flush=True)
    print(f"      peak memory {r['peak_rss_mb']:.0f} MB", flush=True)


def run(sizes, core: int, script: str, root: str) -> list[dict]:
    """Each size in a fresh subprocess (``script --hinf-one N n_i``) pinned to ``core``;
    prints each row and returns them."""
    import json
    import os
    import subprocess
    import sys

    rows = []
    print(f"Algorithms VI (order 0) and IV-V (static gain) against gamma* (Riccati) and a "
          f"multi-start nonsmooth optimum; pinned to core {core}, BLAS 1 thread")
    for N, ni in sizes:
        out = subprocess.run(["taskset", "-c", str(core), sys.executable, script,
                              "--hinf-one", str(N), str(ni)], capture_output=True,
                             text=True, env=dict(os.environ, PYTHONPATH=root), timeout=7200)
        if out.returncode != 0:
            print(f"  {N:2d} x {ni:2d}: failed "
                  f"{(out.stderr.strip().splitlines() or ['?'])[-1]}", flush=True)
            continue
        r = json.loads(out.stdout.strip().splitlines()[-1])
        print_row(r)
        rows.append(r)
    print("aims (issue #24): VI and IV-V within 1.1 x gamma* at n = 96; 16 x 10 within "
          "10 min")
    return rows
