"""Algorithms II + III's LMIs by the structured barrier of ``_blocklmi`` (private).

The cone-complementarity subproblem of Algorithm II (LMI-B (5.45) in Y, LMI-C (5.40)
in X, the couplings (5.47), objective (5.48)) and Algorithm III's LMI in K_D (the BMI
(5.35) at Q = Y*, the gain-norm LMIs) have few unknowns - the block-diagonal X_i, Y_i
(sum_i n~_i (n~_i + 1) of them), the entries of K_D, one gamma_k per station - but
matrices of size up to sum_i (rank N_C,i + n~_i) + sum_k h_k (about 3n for a dense
interconnection). Through cvxpy and Clarabel the cone of that size is factored whole:
at n = 48, 70 s and 1.8 GB, at n = 96 out of 10 minutes and 18 GB. Here each block
unknown enters its LMI as the rank-two terms ``P S R' + R S' P'`` of
:class:`pssynth.synthesis._blocklmi.BlockModel`, and
:func:`pssynth.synthesis._blocklmi.solve_model` runs its two barrier phases on them.

The classes expose the attributes that
:mod:`pssynth.synthesis.algorithms.algorithm2_3_dynamic` reads and writes on the cvxpy
route (``X``, ``Y``, ``gam``, ``Xk``, ``Yk``, ``c``, ``K``, ``Q``, ``cap``, ``wg``, ...,
each a holder with ``.value``), and problems with ``.solve(opts)`` returning the info
dict of :func:`pssynth.synthesis.algorithms._decentral.solve`; their named LMIs are
the same matrices as the cvxpy route's, so the certificate lists them identically.
Nothing here is a certificate: the caller re-checks every design in numpy.
"""

from __future__ import annotations

import time

import numpy as np

from pssynth.errors import SynthesisInputError
from pssynth.synthesis import _blocklmi as bl
from pssynth.synthesis.algorithms import _decentral as dc

__all__: list[str] = []

#: option names of ``solver_options`` that the barrier route passes to ``solve_model``
BARRIER_OPTIONS = ("box", "gap_rtol", "max_newton")


def check_options(opts: dict) -> dict:
    """The barrier route's ``solver_options``: only :data:`BARRIER_OPTIONS`.

    Raises
    ------
    SynthesisInputError
        For any other name (a cvxpy solver's option means nothing here).
    """
    bad = sorted(set(opts or {}) - set(BARRIER_OPTIONS))
    if bad:
        raise SynthesisInputError(
            f"solver_options: the barrier route takes {', '.join(BARRIER_OPTIONS)}; got "
            f"{', '.join(map(repr, bad))}", field="solver_options",
            expected=" | ".join(BARRIER_OPTIONS), got=bad)
    return dict(opts or {})


class Holder:
    """A value slot in the shape of a cvxpy Variable or Parameter (``.value``)."""

    def __init__(self, value=None):
        self.value = value


class NamedBlock:
    """A named LMI of the barrier route, in the interface of
    :class:`pssynth.synthesis.lmi.NamedLMI` that
    :func:`~pssynth.synthesis.algorithms._decentral.with_named_lmis` and
    :func:`~pssynth.synthesis.algorithms._decentral.binding_lmi` use: ``name``,
    ``margin``, ``expr.value`` (the LMI's matrix at the solver's last point) and
    :meth:`check`."""

    def __init__(self, name: str, sense: int, margin: float):
        self.name, self.sense, self.margin = name, int(sense), float(margin)
        self.expr = Holder()

    def check(self) -> float:
        """sense * extreme eigenvalue at the solver's point (>= margin: satisfied)."""
        if self.expr.value is None:
            return float("-inf")
        ev = np.linalg.eigvalsh(dc.sym(np.asarray(self.expr.value, float)))
        return float(ev[0]) if self.sense > 0 else float(-ev[-1])


def _offsets(sizes) -> list[slice]:
    off = np.cumsum([0] + [int(s) for s in sizes])
    return [slice(int(a), int(b)) for a, b in zip(off[:-1], off[1:])]


def _gamma_scales(e) -> list[float]:
    """g2_k = ||H~_k||^2: gamma_k = g2_k u_k with unknowns u_k of order one (the
    barrier's boxes are per unknown)."""
    return [max(float(np.linalg.norm(h, 2)) ** 2, 1e-300) if h.shape[0] else 1.0
            for h in e.Hc]


def _gamma_unknowns(M: bl.BlockModel, e, g2, xi_min, caps=None) -> list:
    """One u_k >= 0 per station with h_k > 0 (None otherwise); upper bound
    gamma_k <= cap_k, from xi_min (eq. 5.29: gamma_k <= 1 / xi_min_k^2) or ``caps``."""
    out = []
    for k in range(e.N):
        if not e.hk[k]:
            out.append(None)
            continue
        cap = np.inf
        if caps is not None:
            cap = caps[k]
        elif xi_min is not None:
            cap = (1.0 - 1e-7) / xi_min[k] ** 2
        up = cap / g2[k]
        out.append(M.scalar(min(1.0, 0.5 * up), lower=0.0, upper=up))
    return out


def _clip_start(M: bl.BlockModel) -> None:
    """Move the start strictly inside the unknowns' bounds (the barrier needs it)."""
    x = np.array(M.start, float)
    lo, hi = np.array(M.lower, float), np.array(M.upper, float)
    w = np.where(np.isfinite(hi - lo), 1e-6 * (hi - lo), 1e-6 * np.maximum(1.0, abs(x)))
    x = np.minimum(np.maximum(x, lo + w), hi - w)
    M.start = [float(v) for v in x]


def _set(M: bl.BlockModel, idx: np.ndarray, val: np.ndarray) -> None:
    ok = idx >= 0
    for k, v in zip(idx[ok].ravel(), np.asarray(val, float)[ok].ravel()):
        M.start[int(k)] = float(v)


def _info(sol: bl.BlockSolution, compile_s: float, t0: float) -> dict:
    """The info dict of ``dc.solve`` for a barrier solution."""
    return {"status": sol.status, "compile_s": compile_s, "solve_s": sol.solve_s,
            "wall_s": time.perf_counter() - t0, "iterations": sol.newton_steps,
            "error": "" if sol.status in dc.OK_STATUSES else sol.message,
            "retried": None, "barrier": sol.message}


def _solve(M: bl.BlockModel, c: np.ndarray, opts: dict) -> bl.BlockSolution:
    return bl.solve_model(M, c, **{k: v for k, v in (opts or {}).items()
                                   if k in BARRIER_OPTIONS})


# ----------------------------------------------------------------------------- Algorithm II

class BarrierCCL:
    """Algorithm II's subproblem (5.48) - LMI-B (5.45), LMI-C (5.40), the couplings
    (5.47), Y_i > 0 - as one ``BlockModel`` built once (only the objective changes
    between iterations). Attributes as on the cvxpy route (``_CCL``)."""

    def __init__(self, e, *, gamma_weight: float, xi_min, margin: float):
        from pssynth.synthesis.algorithms.algorithm2_3_dynamic import _lmi_B, _lmi_C
        self.e, self.margin = e, float(margin)
        N = e.N
        M = bl.BlockModel()
        self.Xi = [M.symmetric(ne, 2.0 * np.eye(ne)) for ne in e.ne]
        self.Yi = [M.symmetric(ne, 2.0 * np.eye(ne)) for ne in e.ne]
        self.g2 = _gamma_scales(e)
        self.ui = _gamma_unknowns(M, e, self.g2, xi_min)
        self.M = M
        self.X = [Holder() for _ in range(N)]
        self.Y = [Holder() for _ in range(N)]
        self.gam = [None if u is None else Holder() for u in self.ui]
        self.Xk = [Holder(np.eye(ne)) for ne in e.ne]
        self.Yk = [Holder(np.eye(ne)) for ne in e.ne]
        self.c = Holder(float(gamma_weight))
        self.prob = Holder()
        self.prob.solve = self.solve
        self._lmi_B, self._lmi_C = _lmi_B, _lmi_C
        self.named, self._evals = [], []
        for i in range(N):
            self._coupling(i)
        self._lmi_b_block()
        self._lmi_c_block()
        self._u_start = [None if u is None else M.start[u] for u in self.ui]

    def _name(self, name: str, sense: int, margin: float, evaluate) -> None:
        """A named LMI and its matrix as a function of (X, Y, gamma) (the cvxpy
        route's matrix, so that both routes report the same figures)."""
        self.named.append(NamedBlock(name, sense, margin))
        self._evals.append(evaluate)

    def _coupling(self, i: int) -> None:
        """[[Y_i, I], [I, X_i]] > 0 (5.47) and Y_i > margin I (5.45)."""
        M, ne = self.M, self.e.ne[i]
        I, Z = np.eye(ne), np.zeros((ne, ne))
        b = M.lmi(np.block([[Z, I], [I, Z]]), f"station {i} coupling")
        M.add_congruence(b, self.Yi[i], np.vstack([I, Z]))
        M.add_congruence(b, self.Xi[i], np.vstack([Z, I]))
        self._name(f"station {i} coupling [[Y_{i}, I], [I, X_{i}]] >= 0 (5.47)", 1, 0.0,
                   lambda X, Y, g, i=i: np.block([[Y[i], np.eye(len(Y[i]))],
                                                  [np.eye(len(Y[i])), X[i]]]))
        b = M.lmi(-self.margin * I, f"station {i} Y > 0")
        M.add_congruence(b, self.Yi[i], I)
        self._name(f"station {i} Lyapunov Y_{i} > 0 (5.45)", 1, self.margin,
                   lambda X, Y, g, i=i: Y[i])

    def _h_rows(self, blk, sl_h, act, sign_rows) -> None:
        for k, sl in zip(act, sl_h):
            self.M.add_scaled_identity(blk, self.ui[k], range(sl.start, sl.stop),
                                       sign=sign_rows * self.g2[k])

    def _lmi_b_block(self) -> None:
        """G = -LMI-B(Y, Gamma) - margin I > 0 (eq. 5.45): rows [N_B,i' | H_k]."""
        e, M = self.e, self.M
        act = [k for k in range(e.N) if e.hk[k]]
        rB = [nb.shape[1] for nb in e.NB]
        if not sum(rB) + sum(e.hk[k] for k in act):
            return
        sl = _offsets(rB + [e.hk[k] for k in act])
        s = sl[-1].stop
        zeros = [np.zeros((ne, ne)) for ne in e.ne]
        G0 = -self._lmi_B(e, zeros, [0.0] * e.N) - self.margin * np.eye(s)
        blk = M.lmi(G0, "LMI-B")
        for i in range(e.N):
            P = np.zeros((s, e.ne[i]))
            P[sl[i]] = e.NB[i].T
            R = np.zeros((s, e.ne[i]))
            R[sl[i]] = e.NB[i].T @ e.A[i]
            for k, slh in zip(act, sl[e.N:]):
                R[slh] += e.Hblock(k, i)
            M.add_sym(blk, self.Yi[i], P, R, sign=-1.0)
        self._h_rows(blk, sl[e.N:], act, 1.0)
        self._name("LMI-B in Y (5.45)", -1, self.margin, lambda X, Y, g: self._lmi_B(e, Y, g))

    def _lmi_c_block(self) -> None:
        """G = -LMI-C(X, Gamma) - margin I > 0 (eq. 5.40): rows [N_C,i' | H_k | W~^1/2]."""
        e, M = self.e, self.M
        act = [k for k in range(e.N) if e.hk[k]]
        rC = [nc.shape[1] for nc in e.NC]
        sl = _offsets(rC + [e.hk[k] for k in act] + list(e.ne))
        s = sl[-1].stop
        zeros = [np.zeros((ne, ne)) for ne in e.ne]
        G0 = -self._lmi_C(e, zeros, [0.0] * e.N) - self.margin * np.eye(s)
        blk = M.lmi(G0, "LMI-C")
        nh = len(act)
        for i in range(e.N):
            P = np.zeros((s, e.ne[i]))
            P[sl[i]] = e.NC[i].T
            R = np.zeros((s, e.ne[i]))
            R[sl[i]] = e.NC[i].T @ e.A[i].T
            R[sl[e.N + nh + i]] = np.diag(np.sqrt(e.w[i]))
            M.add_sym(blk, self.Xi[i], P, R, sign=-1.0)
        self._h_rows(blk, sl[e.N:e.N + nh], act, 1.0)
        self._name("LMI-C in X (5.40)", -1, self.margin, lambda X, Y, g: self._lmi_C(e, X, g))

    def objective(self) -> np.ndarray:
        """c of tr(Y_k X + X_k Y) + c tr(Gamma) (eq. 5.48) in the unknowns."""
        e = self.e
        c = np.zeros(self.M.n)
        for i in range(e.N):
            for idx, W in ((self.Xi[i], self.Yk[i].value), (self.Yi[i], self.Xk[i].value)):
                ok = idx >= 0
                np.add.at(c, idx[ok], np.asarray(W, float)[ok])
        for k, u in enumerate(self.ui):
            if u is not None:
                c[u] += float(self.c.value) * e.hk[k] * self.g2[k]
        return c

    def solve(self, opts: dict) -> dict:
        """Solve (5.48) from the current (X_k, Y_k) (a convex combination of feasible
        points, hence feasible, with gamma_k the larger of its two ends': the LMIs only
        loosen as gamma_k grows).

        Parameters
        ----------
        opts : dict
            ``box``, ``gap_rtol``, ``max_newton`` of
            :func:`pssynth.synthesis._blocklmi.solve_model`.

        Returns
        -------
        dict
            The info dict of :func:`pssynth.synthesis.algorithms._decentral.solve`;
            on success ``X``, ``Y``, ``gam`` and ``prob.value`` hold the optimum.
        """
        t0 = time.perf_counter()
        M = self.M
        if self.X[0].value is not None:
            for i in range(self.e.N):
                _set(M, self.Xi[i], self.Xk[i].value)
                _set(M, self.Yi[i], self.Yk[i].value)
            for k, u in enumerate(self.ui):
                if u is not None:
                    M.start[u] = self._u_start[k]
        _clip_start(M)
        c = self.objective()
        sol = _solve(M, c, opts)
        x = sol.x
        X = [M.values(x, idx) for idx in self.Xi]
        Y = [M.values(x, idx) for idx in self.Yi]
        g = [None if u is None else float(x[u]) * self.g2[k] for k, u in enumerate(self.ui)]
        if sol.status in dc.OK_STATUSES:
            for h, v in zip(self.X, X):
                h.value = v
            for h, v in zip(self.Y, Y):
                h.value = v
            for h, v in zip(self.gam, g):
                if h is not None:
                    h.value = v
            self._u_start = [None if u is None else max(M.start[u], float(x[u]))
                             for u in self.ui]
            self.prob.value = float(c @ x)
        gg = [1.0 if v is None else v for v in g]
        for nb, f in zip(self.named, self._evals):
            nb.expr.value = f(X, Y, gg)
        return _info(sol, 0.0, t0)


# ----------------------------------------------------------------------------- Algorithm III

class BarrierKStep:
    """Algorithm III's problems at Q = Y* (Theorem 5.3): the BMI (5.35) as an LMI in
    the block-diagonal K_D and the gamma_k, with the gain-norm LMIs
    [[tau I, K_i], [K_i', I]] >= 0. The model is rebuilt at each solve (Q, the caps
    and the stage change; the unknowns are few). Attributes as on the cvxpy route
    (``_KStep``): ``prob`` minimises wg sum h_k gamma_k + wt tau, ``prob_mm``
    maximises the margin s of (5.35) <= -(margin + s) I with tau <= tau_cap."""

    def __init__(self, e, *, margin: float):
        from pssynth.synthesis.algorithms.algorithm2_3_dynamic import _kstep_bmi
        self.e, self.margin, self._bmi = e, float(margin), _kstep_bmi
        N = e.N
        self.Q = [Holder(np.eye(ne)) for ne in e.ne]
        self.K = [Holder() for _ in range(N)]
        self.gam = [Holder() if e.hk[k] else None for k in range(N)]
        self.cap = [Holder(1e6) if e.hk[k] else None for k in range(N)]
        self.tau, self.s_m = Holder(), Holder()
        self.wg, self.wt, self.tau_cap = Holder(1.0), Holder(1e-6), Holder(1e4)
        self.prob, self.prob_mm = Holder(), Holder()
        self.prob.solve = lambda opts: self.solve(opts, max_margin=False)
        self.prob_mm.solve = lambda opts: self.solve(opts, max_margin=True)
        self.named = [NamedBlock("BMI (5.35) in K_D at Q = Y*", -1, self.margin)]
        self.named += [NamedBlock(f"station {i} gain norm [[tau I, K_{i}], [K_{i}', I]] "
                                  f">= 0 (Alg. III)", 1, 0.0)
                       for i in range(N) if (e.nc[i] + e.m[i]) and (e.nc[i] + e.q[i])]
        self.named_mm = NamedBlock("BMI (5.35) + s I in K_D at Q = Y* (max-margin stage)",
                                   -1, self.margin)
        self._last = None           # (x, indices) of the last solve, for warm starts

    def _model(self, max_margin: bool):
        """The BlockModel of one stage: (model, K indices, u indices, tau, s, BMI
        block's row count)."""
        e = self.e
        N = e.N
        Q = [dc.sym(np.asarray(q.value, float)) for q in self.Q]
        M = bl.BlockModel()
        Ki = [M.matrix(e.nc[i] + e.m[i], e.nc[i] + e.q[i]) for i in range(N)]
        g2 = [max(float(np.linalg.norm(e.Hc[k] @ dc.block_diag(Q), 2)) ** 2, 1e-300)
              if e.hk[k] else 1.0 for k in range(N)]
        caps = [None if h is None else float(h.value) for h in self.cap]
        ui = _gamma_unknowns(M, e, g2, None, caps)
        tau = M.scalar(1.0, lower=0.0,
                       upper=float(self.tau_cap.value) if max_margin else np.inf)
        s = M.scalar(0.0, lower=0.0, upper=1.0) if max_margin else None
        G0, dim = self._bmi(e, Q, [np.zeros((e.nc[i] + e.m[i], e.nc[i] + e.q[i]))
                                   for i in range(N)], [0.0] * N)
        blk = M.lmi(-G0 - self.margin * np.eye(dim), "BMI (5.35)")
        sl = _offsets(list(e.ne) + [e.hk[k] for k in range(N) if e.hk[k]])
        for i in range(N):
            P = np.zeros((dim, e.nc[i] + e.m[i]))
            P[sl[i]] = e.B[i]
            R = np.zeros((dim, e.nc[i] + e.q[i]))
            R[sl[i]] = Q[i] @ e.C[i].T
            M.add_matrix(blk, Ki[i], P, R, sign=-1.0)
        for k, slh in zip([k for k in range(N) if e.hk[k]], sl[N:]):
            M.add_scaled_identity(blk, ui[k], range(slh.start, slh.stop), sign=g2[k])
        if s is not None:
            M.add_scaled_identity(blk, s, range(dim), sign=-1.0)
        for i in range(N):
            r, c = Ki[i].shape
            if r and c:
                b = M.lmi(np.diag(np.r_[np.zeros(r), np.ones(c)]), f"gain norm {i}")
                M.add_scaled_identity(b, tau, range(r))
                E = np.eye(r + c)
                M.add_matrix(b, Ki[i], E[:, :r], E[:, r:])
        return M, Ki, ui, tau, s, g2, Q

    def _start(self, M, Ki, ui, tau, s, g2) -> None:
        """Warm start from the last stage's point at the same Q (K_D, gamma_k, tau),
        s half the BMI's least eigenvalue there; else K_D = 0 (phase 1 from there)."""
        if self._last is not None:
            K, g, t = self._last
            for i in range(len(Ki)):
                _set(M, Ki[i], K[i])
            for k, u in enumerate(ui):
                if u is not None:      # half way to the (relaxed) cap: strictly inside
                    M.start[u] = 0.5 * (g[k] / g2[k] + min(M.upper[u], 2.0 * g[k] / g2[k]))
            M.start[tau] = t
        _clip_start(M)
        if s is not None:
            x = np.array(M.start)
            x[s] = 0.0
            lam = float(np.linalg.eigvalsh(M.blocks[0].freeze().value(x))[0])
            M.start[s] = min(0.5, max(0.5 * lam, 1e-9))

    def solve(self, opts: dict, *, max_margin: bool) -> dict:
        """One stage of Algorithm III (see
        :func:`pssynth.synthesis.algorithms.algorithm2_3_dynamic._kstep_solve`); the
        first stage (``wg`` > 0) at a new Q starts from K_D = 0.

        Parameters
        ----------
        opts : dict
            ``box``, ``gap_rtol``, ``max_newton`` of
            :func:`pssynth.synthesis._blocklmi.solve_model`.
        max_margin : bool
            The max-margin stage (``prob_mm``) instead of ``prob``.

        Returns
        -------
        dict
            The info dict of :func:`pssynth.synthesis.algorithms._decentral.solve`;
            on success ``K``, ``gam``, ``tau`` (and ``s_m``) hold the solution.
        """
        t0 = time.perf_counter()
        if not max_margin and float(self.wg.value) > 0:
            self._last = None
        M, Ki, ui, tau, s, g2, Q = self._model(max_margin)
        self._start(M, Ki, ui, tau, s, g2)
        c = np.zeros(M.n)
        if max_margin:
            c[s] = -1.0
        else:
            for k, u in enumerate(ui):
                if u is not None:
                    c[u] = float(self.wg.value) * self.e.hk[k] * g2[k]
            c[tau] = float(self.wt.value)
        compile_s = time.perf_counter() - t0
        sol = _solve(M, c, opts)
        x = sol.x
        K = [M.values(x, idx) for idx in Ki]
        g = [None if u is None else float(x[u]) * g2[k] for k, u in enumerate(ui)]
        if sol.status in dc.OK_STATUSES:
            for h, v in zip(self.K, K):
                h.value = v
            for h, v in zip(self.gam, g):
                if h is not None:
                    h.value = v
            self.tau.value = float(x[tau])
            if s is not None:
                self.s_m.value = float(x[s])
            self._last = (K, g, float(x[tau]))
        self._named(Q, K, g, None if s is None else float(x[s]))
        return _info(sol, compile_s, t0)

    def _named(self, Q, K, g, s) -> None:
        gg = [1.0 if v is None else v for v in g]
        bmi, dim = self._bmi(self.e, Q, K, gg)
        self.named[0].expr.value = bmi
        if s is not None:
            self.named_mm.expr.value = bmi + s * np.eye(dim)
        j = 1
        for Kq in K:
            r, c = Kq.shape
            if r and c:
                tau = float(self.tau.value) if self.tau.value is not None else 0.0
                self.named[j].expr.value = np.block([[tau * np.eye(r), Kq],
                                                     [Kq.T, np.eye(c)]])
                j += 1
