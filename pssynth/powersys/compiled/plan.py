"""The arrays of one assembled model for the compiled residual and Jacobian.

:func:`compiled_plan` turns a :class:`~pssynth.powersys.dae._Plan` (the NumPy split of
the residual: a sparse linear part, constants and the products ``coef·u[a]·u[b]`` of the
kernels' remainders, ``u = [w; auxiliaries; 1]``) into a :class:`CompiledPlan` of flat
arrays, with the auxiliaries laid out as the kernels' twins write them
(:mod:`.twins`). The Jacobian of the remainders is the product rule applied to those
terms: for a term ``c·u[a]·u[b]`` of row r, ``∂/∂w_j = c·(u[b]·∂u[a]/∂w_j +
u[a]·∂u[b]/∂w_j)``, with ``∂u/∂w`` a unit for a variable and the twin's partials for an
auxiliary. It is listed once, when the plan is built, as entries (position in the CSC
data, coefficient, the other factor, the partial), so an evaluation is one loop.

Both evaluations are checked against the NumPy plan when a compiled plan is built (the
point of :meth:`_Plan._check_split`); a disagreement raises, it never degrades silently.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from pssynth.powersys.compiled.twins import TWINS, evaluate_block
from pssynth.powersys.dae import first_mismatch


class CompiledPlan(NamedTuple):
    """Flat arrays of one model (all indices int64, values float64)."""

    n: int
    nx: int
    nw: int
    nnz_z: int
    nu: int                     # size of u = [w; auxiliaries; 1]
    n_dp: int                   # number of partials of all auxiliaries
    inv_t: np.ndarray           # (n,)
    lin_indptr: np.ndarray      # linear part, CSR (n × nw)
    lin_indices: np.ndarray
    lin_data: np.ndarray
    res_const: np.ndarray       # (n,)
    blk_code: np.ndarray        # per block with a remainder
    blk_nd: np.ndarray
    blk_go: np.ndarray          # offset into gather (nv × nd, row-major)
    blk_qo: np.ndarray          # offset into q_flat
    blk_ao: np.ndarray          # offset into u
    blk_po: np.ndarray          # offset into dp
    gather: np.ndarray
    q_flat: np.ndarray
    t_row: np.ndarray           # remainder terms: r[t_row] += t_coef·u[t_a]·u[t_b]
    t_coef: np.ndarray
    t_a: np.ndarray
    t_b: np.ndarray
    jac_const: np.ndarray       # (nnz_z,) constant part of the z columns (scaled by 1/T)
    jc_pos: np.ndarray          # Jacobian entries of the remainders
    jc_coef: np.ndarray
    jc_other: np.ndarray
    jc_part: np.ndarray         # index into dp, or -1 (the factor is a variable)
    pat_rows: np.ndarray        # (nnz_z,) CSC pattern of the z columns
    pat_cols: np.ndarray
    frozen_state: np.ndarray
    frozen_alg: np.ndarray
    frozen_alg_val: np.ndarray
    frozen_entries: np.ndarray  # positions < nnz_z
    frozen_alg_diag: np.ndarray


def compiled_plan(model) -> CompiledPlan | None:
    """The compiled plan of ``model`` (cached on its plan), or None when a kernel with a
    nonlinear remainder has no twin (the model then runs on NumPy)."""
    plan = getattr(model, "plan", None)
    if plan is None or not hasattr(plan, "nl_layout"):
        return None
    cache = plan.__dict__
    if "_compiled" in cache:
        return cache["_compiled"]
    cp = _build(model, plan)
    if cp is not None:
        _check(model, plan, cp)
    cache["_compiled"] = cp
    return cp


def _i64(a) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=np.int64))


def _build(model, plan) -> CompiledPlan | None:
    n, nw, nx = plan.n, plan.nw, model.nx
    codes, nds, gos, qos, aos, pos_ = [], [], [], [], [], []
    gather, qvals = [], []
    go = qo = po = 0
    ao = nw
    remap = np.arange(nw + plan.n_aux + 1, dtype=np.int64)   # plan's u → compiled u
    part_of: list[dict] = []        # per block: (aux name) -> list of (var row, k)
    for kernel, var_idx, q, aux, off in plan.nl_layout:
        twin = TWINS.get(kernel.model)
        if twin is None or any(a not in twin.aux for a in aux):
            return None
        nd = var_idx.shape[1]
        vpos = {v: i for i, v in enumerate(kernel.variables)}
        rows = [var_idx[vpos[v]] for v in twin.variables]
        codes.append(twin.code)
        nds.append(nd)
        gos.append(go)
        qos.append(qo)
        aos.append(ao)
        pos_.append(po)
        gather.extend(rows)
        for name in twin.params:
            qvals.append(np.broadcast_to(np.asarray(q[name], dtype=float), (nd,)))
        for i, a in enumerate(aux):
            k = twin.aux.index(a)
            remap[nw + off + i * nd + np.arange(nd)] = ao + k * nd + np.arange(nd)
        part_of.append(dict(ao=ao, po=po, nd=nd, twin=twin,
                            cols={v: var_idx[vpos[v]] for v in twin.variables}))
        go += len(twin.variables) * nd
        qo += len(twin.params) * nd
        ao += len(twin.aux) * nd
        po += len(twin.partials) * nd
    nu = ao + 1
    remap[nw + plan.n_aux] = nu - 1                          # the 1
    t_a, t_b = remap[plan.nl_a], remap[plan.nl_b]
    t_row, t_coef = plan.nl_rows.astype(np.int64), plan.nl_coef
    # --- the Jacobian of the remainders by the product rule
    nnz_z = plan.nnz_z
    indptr, indices = plan.indptr, plan.indices
    inv_t = np.asarray(model.inv_t, dtype=float)

    def position(r: np.ndarray, c: np.ndarray) -> np.ndarray:
        lo, hi = indptr[c], indptr[c + 1]
        out = np.empty(r.size, dtype=np.int64)
        for i in range(r.size):
            seg = indices[lo[i]:hi[i]]
            k = int(np.searchsorted(seg, r[i]))
            if k >= seg.size or seg[k] != r[i]:
                raise AssertionError(
                    f"compiled Jacobian: d({model.names[r[i]]})/d({model.names[c[i]]}) of a "
                    "kernel remainder is not in the Jacobian pattern (the kernel's "
                    "jacobian_nonlinear misses it)")
            out[i] = lo[i] + k
        return out

    jp, jcoef, jother, jpart = [], [], [], []
    s = t_coef * inv_t[t_row]
    blk_lo = np.array([b["ao"] for b in part_of] + [nu - 1], dtype=np.int64)
    for self_, other in ((t_a, t_b), (t_b, t_a)):
        var = self_ < nw
        sel = np.flatnonzero(var & (self_ < n))     # variables among the z columns
        if sel.size:
            jp.append(position(t_row[sel], self_[sel]))
            jcoef.append(s[sel])
            jother.append(other[sel])
            jpart.append(np.full(sel.size, -1, dtype=np.int64))
        aux_sel = np.flatnonzero((self_ >= nw) & (self_ < nu - 1))
        for i in aux_sel:
            p = int(self_[i])
            bi = int(np.searchsorted(blk_lo, p, side="right") - 1)
            b = part_of[bi]
            nd, twin = b["nd"], b["twin"]
            k, dev = divmod(p - b["ao"], nd)
            name = twin.aux[k]
            for pk, (a, v) in enumerate(twin.partials):
                if a != name:
                    continue
                col = int(b["cols"][v][dev])
                if col >= n:
                    continue
                jp.append(position(np.array([t_row[i]]), np.array([col])))
                jcoef.append(np.array([s[i]]))
                jother.append(np.array([other[i]]))
                jpart.append(np.array([b["po"] + pk * nd + dev], dtype=np.int64))
    cat = (lambda parts, dt: np.concatenate(parts).astype(dt) if parts
           else np.zeros(0, dtype=dt))
    fe = np.asarray(plan.frozen_entries, dtype=np.int64)
    L = plan.res_lin
    return CompiledPlan(
        n=int(n), nx=int(nx), nw=int(nw), nnz_z=int(nnz_z), nu=int(nu), n_dp=int(po),
        inv_t=np.ascontiguousarray(inv_t),
        lin_indptr=_i64(L.indptr), lin_indices=_i64(L.indices),
        lin_data=np.ascontiguousarray(L.data, dtype=float),
        res_const=np.ascontiguousarray(plan.res_const, dtype=float),
        blk_code=_i64(codes), blk_nd=_i64(nds), blk_go=_i64(gos), blk_qo=_i64(qos),
        blk_ao=_i64(aos), blk_po=_i64(pos_),
        gather=_i64(np.concatenate(gather) if gather else []),
        q_flat=np.ascontiguousarray(np.concatenate(qvals) if qvals else np.zeros(0)),
        t_row=_i64(t_row), t_coef=np.ascontiguousarray(t_coef, dtype=float),
        t_a=_i64(t_a), t_b=_i64(t_b),
        jac_const=np.ascontiguousarray(plan.jac_split_const[:nnz_z], dtype=float),
        jc_pos=cat(jp, np.int64), jc_coef=cat(jcoef, float), jc_other=cat(jother, np.int64),
        jc_part=cat(jpart, np.int64),
        pat_rows=_i64(indices[:nnz_z]), pat_cols=_i64(plan.ucol[:nnz_z]),
        frozen_state=_i64(plan.frozen_state), frozen_alg=_i64(plan.frozen_alg),
        frozen_alg_val=np.ascontiguousarray(plan.frozen_alg_val, dtype=float),
        frozen_entries=_i64(fe[fe < nnz_z]), frozen_alg_diag=_i64(plan.frozen_alg_diag))


# ---------------------------------------------------------------------------- evaluation
@njit(cache=True)
def _auxiliaries(cp, w, u, dp, want_d):
    for i in range(cp.nw):
        u[i] = w[i]
    for b in range(cp.blk_code.size):
        evaluate_block(cp.blk_code[b], w, cp.gather, cp.blk_go[b], cp.q_flat, cp.blk_qo[b],
                       u, cp.blk_ao[b], dp, cp.blk_po[b], cp.blk_nd[b], want_d)
    u[cp.nu - 1] = 1.0


@njit(cache=True)
def raw_residual(cp, w, u, dp, r):
    """R(w) (time-constant form) into ``r``; ``u``, ``dp`` are work arrays."""
    _auxiliaries(cp, w, u, dp, False)
    ip, ix, dx = cp.lin_indptr, cp.lin_indices, cp.lin_data
    for i in range(cp.n):
        acc = cp.res_const[i]
        for k in range(ip[i], ip[i + 1]):
            acc += dx[k] * w[ix[k]]
        r[i] = acc
    for t in range(cp.t_row.size):
        r[cp.t_row[t]] += cp.t_coef[t] * u[cp.t_a[t]] * u[cp.t_b[t]]
    for k in range(cp.frozen_state.size):
        r[cp.frozen_state[k]] = 0.0
    for k in range(cp.frozen_alg.size):
        i = cp.frozen_alg[k]
        r[i] = w[i] - cp.frozen_alg_val[k]


@njit(cache=True)
def jacobian_z(cp, w, u, dp, d):
    """``data`` of dF/dz (the z columns of the plan's CSC pattern) into ``d``."""
    _auxiliaries(cp, w, u, dp, True)
    for k in range(cp.nnz_z):
        d[k] = cp.jac_const[k]
    for c in range(cp.jc_pos.size):
        v = cp.jc_coef[c] * u[cp.jc_other[c]]
        p = cp.jc_part[c]
        if p >= 0:
            v *= dp[p]
        d[cp.jc_pos[c]] += v
    for k in range(cp.frozen_entries.size):
        d[cp.frozen_entries[k]] = 0.0
    for k in range(cp.frozen_alg_diag.size):
        d[cp.frozen_alg_diag[k]] = 1.0


class Workspace:
    """Work arrays of one compiled plan (u, dp) and convenience wrappers."""

    def __init__(self, cp: CompiledPlan) -> None:
        self.cp = cp
        self.u = np.zeros(cp.nu)
        self.dp = np.zeros(max(cp.n_dp, 1))

    def raw_residual(self, w: np.ndarray) -> np.ndarray:
        r = np.empty(self.cp.n)
        raw_residual(self.cp, w, self.u, self.dp, r)
        return r

    def jacobian_z(self, w: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        d = np.empty(self.cp.nnz_z) if out is None else out
        jacobian_z(self.cp, w, self.u, self.dp, d)
        return d


def _check(model, plan, cp: CompiledPlan) -> None:
    """The compiled residual and Jacobian against the NumPy plan at two points."""
    ws = Workspace(cp)
    # nominal voltages, and voltages in and below the loads' threshold band
    for shift, vscale in ((0.0, 1.0), (0.3, 0.7), (0.7, 0.3)):
        w = np.ones(plan.nw) + 0.05 * np.sin(np.arange(plan.nw) + 1.0 + shift)
        w[model.bus_vi] = 0.1 + 0.05 * np.cos(np.arange(model.bus_vi.size) + shift)
        w[model.bus_vr] *= vscale
        w[model.bus_vi] *= vscale
        ref, got = plan.raw_residual(w), ws.raw_residual(w)
        k = first_mismatch(got, ref)
        if k is not None:
            raise AssertionError(f"compiled residual of {model.names[k]!r} disagrees with "
                                 f"the NumPy plan: {got[k]!r} vs {ref[k]!r}")
        ref, got = plan.jacobian_data(w)[:cp.nnz_z], ws.jacobian_z(w)
        k = first_mismatch(got, ref)
        if k is not None:
            r, c = model.names[cp.pat_rows[k]], model.names[cp.pat_cols[k]]
            raise AssertionError(f"compiled Jacobian d({r})/d({c}) = {got[k]!r} disagrees "
                                 f"with the NumPy plan, {ref[k]!r}")
