"""LU of the integrator's iteration matrix in compiled code: dense, or bordered block
diagonal (a Schur complement on the network) for systems of tens of machines.

The iteration matrix A = [[I − h/2·fx, −h/2·fy], [gx, gy]] of a power system couples
the devices (machines and their controls) only through the bus voltages: with the
unknowns split into the *border* (the bus voltages, ``DaeModel.bus_vr`` /
``bus_vi``) and the *interior* (everything else), the interior part is block diagonal,
one small block per connected group of device variables (a machine with its exciter,
governor and stabilizer)::

    A = [[D, B], [C, N]],   D = diag(D_1, …, D_k)

and A is factored as the LU of every D_b, X_b = D_b⁻¹·B_b and the dense LU of the
Schur complement S = N − Σ_b C_b·X_b (the size of the network, 2·buses), with partial
pivoting (LAPACK ``dgetrf``) inside each block and inside S. A solve is one pass of
block solves, the Schur solve and the back substitution X_b·z_border. For the 16-machine
system this is a 136 × 136 dense LU instead of 312 × 312 (measured:
``benchmarks/bench_scale.py``); the cost grows with the network, not with n³.

Elimination in this order pivots within blocks only. A block that is singular on its
own (a device whose variables are fixed by the network equations alone) makes the
factorization fall back to the dense LU of the whole matrix (``mode`` 0), which is
always kept as a route; the iteration matrix serves the simplified Newton iteration,
whose convergence test (not the LU) decides the accuracy of a step.

LAPACK is called by symbol (``dgetrf`` / ``dgetrs`` of SciPy's ``cython_lapack``), so
the compiled functions hold no process-specific pointer and are cached by numba.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import llvmlite.binding as _llvm
import numpy as np
import scipy.sparse as sp
from numba import njit, types
from numba.extending import get_cython_function_address
from scipy.sparse.csgraph import connected_components

for _name in ("dgetrf", "dgetrs"):
    _llvm.add_symbol(f"pssynth_{_name}",
                     get_cython_function_address("scipy.linalg.cython_lapack", _name))
_vp = types.voidptr
_dgetrf = types.ExternalFunction("pssynth_dgetrf", types.void(*(_vp,) * 6))
_dgetrs = types.ExternalFunction("pssynth_dgetrs", types.void(*(_vp,) * 9))

#: Up to this many equations the iteration matrix is factored dense (one LAPACK getrf):
#: below it the bordered form saves little, and the small systems keep their figures.
DENSE_MAX = 150
#: Interior groups larger than this join the border (their variables are then pivoted
#: with the network's).
BLOCK_MAX = 48
#: The dense fallback is kept up to this many equations (its n² workspace: 72 MB at the
#: limit); above it a block that is singular on its own is reported as a singular matrix.
DENSE_FALLBACK_MAX = 3000

MODE_DENSE, MODE_BORDERED = 0, 1
_KIND_D, _KIND_B, _KIND_C, _KIND_S = 0, 1, 2, 3


class Layout(NamedTuple):
    """Where each Jacobian entry goes in the bordered factorization (all int64)."""

    n: int
    nx: int
    nb: int                 # border size
    border: np.ndarray      # (nb,) variable indices
    blk_var_o: np.ndarray   # (k + 1,) offsets into blk_vars
    blk_vars: np.ndarray    # interior variables, block by block
    blk_j_o: np.ndarray     # (k + 1,) offsets into blk_j
    blk_j: np.ndarray       # per block: the border positions it couples to
    blk_d_o: np.ndarray     # (k,) offsets of D_b (m × m, column-major)
    blk_x_o: np.ndarray     # (k,) offsets of B_b / X_b (m × j) and of C_b (j × m)
    ent_kind: np.ndarray    # (nnz_z,) D, B, C or S
    ent_pos: np.ndarray     # (nnz_z,) position in that store
    diag_kind: np.ndarray   # (n,)
    diag_pos: np.ndarray    # (n,)
    n_d: int                # sizes of the stores
    n_x: int


class LuWork(NamedTuple):
    """The factors and work arrays of one model's iteration matrix."""

    lay: Layout
    mode: np.ndarray        # (1,) int64: MODE_DENSE or MODE_BORDERED
    a: np.ndarray           # dense: n × n column-major (or empty above the fallback cap)
    piv: np.ndarray         # (n,) int32
    info: np.ndarray        # (1,) int32
    dst: np.ndarray         # D_b factors
    bx: np.ndarray          # B_b, then X_b = D_b⁻¹·B_b
    cst: np.ndarray         # C_b
    s: np.ndarray           # nb × nb column-major, the Schur complement and its LU
    piv_d: np.ndarray       # (n - nb,) int32, block pivots
    piv_s: np.ndarray       # (nb,) int32
    tmp: np.ndarray         # (n,) float


def layout(model, cp) -> Layout:
    """The bordered layout of the compiled plan ``cp`` of ``model`` (border: its bus
    voltages; blocks: the connected groups of the other variables in the pattern)."""
    n, nx = cp.n, cp.nx
    rows, cols = np.asarray(cp.pat_rows), np.asarray(cp.pat_cols)
    border = np.zeros(n, dtype=bool)
    for idx in (getattr(model, "bus_vr", ()), getattr(model, "bus_vi", ())):
        idx = np.asarray(idx, dtype=np.int64)
        border[idx[idx < n]] = True
    inner = np.flatnonzero(~border)
    pos = np.full(n, -1, dtype=np.int64)
    pos[inner] = np.arange(inner.size)
    sel = (~border[rows]) & (~border[cols])
    g = sp.coo_matrix((np.ones(int(sel.sum())), (pos[rows[sel]], pos[cols[sel]])),
                      shape=(inner.size, inner.size))
    n_comp, lab = connected_components(g, directed=False)
    sizes = np.bincount(lab, minlength=n_comp)
    big = sizes[lab] > BLOCK_MAX
    border[inner[big]] = True
    inner, lab = inner[~big], lab[~big]
    order = np.argsort(lab, kind="stable")
    inner, lab = inner[order], lab[order]
    _, lab = np.unique(lab, return_inverse=True)
    k = int(lab.max()) + 1 if lab.size else 0
    bvars = np.flatnonzero(border)
    nb = bvars.size
    bpos = np.full(n, -1, dtype=np.int64)
    bpos[bvars] = np.arange(nb)
    blk = np.full(n, -1, dtype=np.int64)
    blk[inner] = lab
    var_o = np.searchsorted(lab, np.arange(k + 1)).astype(np.int64)
    loc = np.full(n, -1, dtype=np.int64)
    for b in range(k):
        loc[inner[var_o[b]:var_o[b + 1]]] = np.arange(var_o[b + 1] - var_o[b])
    # per block, the border positions in its B (columns) and C (rows) parts
    js: list[np.ndarray] = []
    for b in range(k):
        mb = (blk[rows] == b) & border[cols]
        mc = border[rows] & (blk[cols] == b)
        js.append(np.unique(np.concatenate([bpos[cols[mb]], bpos[rows[mc]]])))
    j_o = np.concatenate([[0], np.cumsum([j.size for j in js])]).astype(np.int64)
    msz = np.diff(var_o)
    jsz = np.diff(j_o)
    d_o = np.concatenate([[0], np.cumsum(msz * msz)]).astype(np.int64)
    x_o = np.concatenate([[0], np.cumsum(msz * jsz)]).astype(np.int64)
    jloc = [dict(zip(j.tolist(), range(j.size))) for j in js]

    def dest(r: int, c: int) -> tuple[int, int]:
        br, bc = blk[r], blk[c]
        if br >= 0 and bc >= 0:      # the same block (components are closed)
            m = msz[br]
            return _KIND_D, int(d_o[br] + loc[r] + loc[c] * m)
        if br >= 0:                  # B_b: interior row, border column
            m = msz[br]
            return _KIND_B, int(x_o[br] + loc[r] + jloc[br][int(bpos[c])] * m)
        if bc >= 0:                  # C_b: border row, interior column
            j = jsz[bc]
            return _KIND_C, int(x_o[bc] + jloc[bc][int(bpos[r])] + loc[c] * j)
        return _KIND_S, int(bpos[r] + bpos[c] * nb)

    kinds = np.empty(rows.size, dtype=np.int64)
    where = np.empty(rows.size, dtype=np.int64)
    for e in range(rows.size):
        kinds[e], where[e] = dest(int(rows[e]), int(cols[e]))
    dk = np.empty(n, dtype=np.int64)
    dpos = np.empty(n, dtype=np.int64)
    for i in range(n):
        dk[i], dpos[i] = dest(i, i)
    i64 = lambda a: np.ascontiguousarray(a, dtype=np.int64)  # noqa: E731
    return Layout(n=int(n), nx=int(nx), nb=int(nb), border=i64(bvars), blk_var_o=i64(var_o),
                  blk_vars=i64(inner), blk_j_o=i64(j_o),
                  blk_j=i64(np.concatenate(js) if js else np.zeros(0)),
                  blk_d_o=i64(d_o[:-1]), blk_x_o=i64(x_o[:-1]), ent_kind=i64(kinds),
                  ent_pos=i64(where), diag_kind=i64(dk), diag_pos=i64(dpos),
                  n_d=int(d_o[-1]), n_x=int(x_o[-1]))


def lu_work(model, cp) -> LuWork:
    """Work arrays for the iteration matrix of ``model``: dense up to :data:`DENSE_MAX`
    equations, bordered above (the layout cached with the compiled plan's model plan)."""
    n = cp.n
    if n <= DENSE_MAX:
        lay = _empty_layout(n, cp.nx)
        mode = MODE_DENSE
    else:
        cache = model.plan.__dict__
        lay = cache.get("_bordered")
        if lay is None:
            lay = cache["_bordered"] = layout(model, cp)
        mode = MODE_BORDERED
    nd = n if mode == MODE_DENSE or n <= DENSE_FALLBACK_MAX else 0
    return LuWork(lay=lay, mode=np.array([mode], dtype=np.int64), a=np.zeros(nd * nd),
                  piv=np.zeros(n, dtype=np.int32), info=np.zeros(1, dtype=np.int32),
                  dst=np.zeros(lay.n_d), bx=np.zeros(lay.n_x), cst=np.zeros(lay.n_x),
                  s=np.zeros(lay.nb * lay.nb), piv_d=np.zeros(n - lay.nb, dtype=np.int32),
                  piv_s=np.zeros(lay.nb, dtype=np.int32), tmp=np.zeros(n))


def _empty_layout(n: int, nx: int) -> Layout:
    z = np.zeros(0, dtype=np.int64)
    return Layout(n=n, nx=nx, nb=0, border=z, blk_var_o=np.zeros(1, dtype=np.int64),
                  blk_vars=z, blk_j_o=np.zeros(1, dtype=np.int64), blk_j=z, blk_d_o=z,
                  blk_x_o=z, ent_kind=z, ent_pos=z, diag_kind=z, diag_pos=z, n_d=0, n_x=0)


# ---------------------------------------------------------------------------- compiled
@njit(cache=True)
def _getrf(a, n, piv, info):
    """LU of the n × n column-major matrix at the start of ``a`` (in place)."""
    nn = np.array([n], dtype=np.int32)
    _dgetrf(nn.ctypes, nn.ctypes, a.ctypes, nn.ctypes, piv.ctypes, info.ctypes)
    if info[0] != 0:
        return False
    for i in range(n):
        if not math.isfinite(a[i + i * n]):
            return False
    return True


@njit(cache=True)
def _getrs(a, n, piv, x, nrhs):
    """x ← A⁻¹x (x: n × nrhs column-major) with the LU of :func:`_getrf`."""
    nn = np.array([n], dtype=np.int32)
    nr = np.array([nrhs], dtype=np.int32)
    tr = np.array([78], dtype=np.uint8)       # 'N'
    info = np.zeros(1, dtype=np.int32)
    _dgetrs(tr.ctypes, nn.ctypes, nr.ctypes, a.ctypes, nn.ctypes, piv.ctypes, x.ctypes,
            nn.ctypes, info.ctypes)


@njit(cache=True)
def _factor_dense(cp, lu, d, h, clamp_mask):
    n, nx = cp.n, cp.nx
    a = lu.a
    if a.size < n * n:
        return False
    a[:n * n] = 0.0
    rows, cols = cp.pat_rows, cp.pat_cols
    for k in range(cp.nnz_z):
        r = rows[k]
        if clamp_mask[r]:
            continue
        v = d[k]
        if r < nx:
            v *= -0.5 * h
        a[r + cols[k] * n] = v
    for i in range(nx):
        if not clamp_mask[i]:
            a[i + i * n] += 1.0
    for i in range(n):
        if clamp_mask[i]:
            a[i + i * n] = 1.0
    lu.mode[0] = MODE_DENSE
    return _getrf(a, n, lu.piv, lu.info)


@njit(cache=True)
def _scatter(cp, lu, d, h, clamp_mask):
    """The iteration matrix into the stores D, B, C, S (clamped rows: z = bound)."""
    L = lu.lay
    nx = cp.nx
    lu.dst[:] = 0.0
    lu.bx[:] = 0.0
    lu.cst[:] = 0.0
    lu.s[:] = 0.0
    rows = cp.pat_rows
    for k in range(cp.nnz_z):
        r = rows[k]
        if clamp_mask[r]:
            continue
        v = d[k]
        if r < nx:
            v *= -0.5 * h
        kind, p = L.ent_kind[k], L.ent_pos[k]
        if kind == _KIND_D:
            lu.dst[p] += v
        elif kind == _KIND_B:
            lu.bx[p] += v
        elif kind == _KIND_C:
            lu.cst[p] += v
        else:
            lu.s[p] += v
    for i in range(cp.n):
        one = clamp_mask[i] or i < nx
        if not one:
            continue
        kind, p = L.diag_kind[i], L.diag_pos[i]
        if kind == _KIND_D:
            lu.dst[p] = 1.0 if clamp_mask[i] else lu.dst[p] + 1.0
        else:
            lu.s[p] = 1.0 if clamp_mask[i] else lu.s[p] + 1.0


@njit(cache=True)
def factor(cp, lu, d, h, clamp_mask):
    """LU (in ``lu``) of [[I − h/2·fx, −h/2·fy], [gx, gy]] from the Jacobian data ``d``,
    clamped rows replaced by z = bound; bordered when ``lu`` has a layout, dense
    otherwise or when a block is singular on its own. False when singular."""
    L = lu.lay
    if L.nb == 0:
        return _factor_dense(cp, lu, d, h, clamp_mask)
    _scatter(cp, lu, d, h, clamp_mask)
    nb = L.nb
    S = lu.s
    for b in range(L.blk_d_o.size):
        v0, v1 = L.blk_var_o[b], L.blk_var_o[b + 1]
        m = v1 - v0
        j0, j1 = L.blk_j_o[b], L.blk_j_o[b + 1]
        jb = j1 - j0
        Db = lu.dst[L.blk_d_o[b]:L.blk_d_o[b] + m * m]
        if not _getrf(Db, m, lu.piv_d[v0:v1], lu.info):
            return _factor_dense(cp, lu, d, h, clamp_mask)
        if jb == 0:
            continue
        xo = L.blk_x_o[b]
        Xb = lu.bx[xo:xo + m * jb]
        _getrs(Db, m, lu.piv_d[v0:v1], Xb, jb)
        Cb = lu.cst[xo:xo + m * jb]
        # S[J, J] −= C_b·X_b  (C_b: jb × m, X_b: m × jb, both column-major)
        for q in range(jb):
            cq = L.blk_j[j0 + q]
            for p in range(jb):
                acc = 0.0
                for i in range(m):
                    acc += Cb[p + i * jb] * Xb[i + q * m]
                S[L.blk_j[j0 + p] + cq * nb] -= acc
    lu.mode[0] = MODE_BORDERED
    return _getrf(S, nb, lu.piv_s, lu.info)


@njit(cache=True)
def solve(lu, x):
    """x ← A⁻¹x with the LU of :func:`factor`."""
    L = lu.lay
    n = x.size
    if lu.mode[0] == MODE_DENSE:
        _getrs(lu.a, n, lu.piv, x, 1)
        return
    nb = L.nb
    t = lu.tmp
    # forward: y_b = D_b⁻¹ r_b, r_border −= C_b y_b
    for b in range(L.blk_d_o.size):
        v0, v1 = L.blk_var_o[b], L.blk_var_o[b + 1]
        m = v1 - v0
        yb = t[v0:v1]
        for i in range(m):
            yb[i] = x[L.blk_vars[v0 + i]]
        _getrs(lu.dst[L.blk_d_o[b]:L.blk_d_o[b] + m * m], m, lu.piv_d[v0:v1], yb, 1)
        j0, j1 = L.blk_j_o[b], L.blk_j_o[b + 1]
        jb = j1 - j0
        xo = L.blk_x_o[b]
        for p in range(jb):
            acc = 0.0
            for i in range(m):
                acc += lu.cst[xo + p + i * jb] * yb[i]
            x[L.border[L.blk_j[j0 + p]]] -= acc
    ni = n - nb
    zb = t[ni:n]
    for p in range(nb):
        zb[p] = x[L.border[p]]
    _getrs(lu.s, nb, lu.piv_s, zb, 1)
    for p in range(nb):
        x[L.border[p]] = zb[p]
    # back: z_b = y_b − X_b z_border[J_b]
    for b in range(L.blk_d_o.size):
        v0, v1 = L.blk_var_o[b], L.blk_var_o[b + 1]
        m = v1 - v0
        j0, j1 = L.blk_j_o[b], L.blk_j_o[b + 1]
        xo = L.blk_x_o[b]
        for i in range(m):
            acc = t[v0 + i]
            for q in range(j1 - j0):
                acc -= lu.bx[xo + i + q * m] * zb[L.blk_j[j0 + q]]
            x[L.blk_vars[v0 + i]] = acc
