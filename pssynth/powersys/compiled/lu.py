"""LU of the integrator's iteration matrix in compiled code: dense, or bordered block
diagonal (a Schur complement on the network) for systems of tens of machines.

The iteration matrix A = [[I − h/2·fx, −h/2·fy], [gx, gy]] of a power system couples
the devices (machines and their controls) only through the bus voltages: with the
unknowns split into the *border* (the bus voltages, ``DaeModel.bus_vr`` /
``bus_vi``) and the *interior* (everything else), the interior part is block diagonal,
one small block per connected group of device variables (a machine with its exciter,
governor and stabilizer)::

    A = [[D, B], [C, N]],   D = diag(D_1, …, D_k)

and A is factored as the LU of every D_b (LAPACK ``dgetrf``, partial pivoting inside
the block), X_b = D_b⁻¹·B_b, and the LU of the Schur complement S = N − Σ_b C_b·X_b.
S has the sparsity of the network (plus each device's own bus): it is factored as a
sparse matrix of 2 × 2 blocks, one block row and column per bus (its two voltage
components; a variable of an interior group larger than :data:`BLOCK_MAX` is a 1 × 1
block of its own), in a minimum-degree order of the bus graph computed once per
pattern with its fill (:func:`layout`), pivoting on the 2 × 2 diagonal blocks — the
complex LU of the admittance matrix that network solvers use, in real arithmetic. A
solve is the block solves, the sparse forward and back substitutions of S and the back
substitution X_b·z_border. A factorization costs about a sixteenth of the dense LU of
the whole matrix on the 16-machine system and a thirtieth on the 50-machine one
(measured: ``docs/benchmark_speed.md``; the method is ``docs/models.md``,
"Time-domain integration").

Elimination in this order pivots within blocks only. A block that is singular on its
own (a device whose variables are fixed by the network equations alone), or a diagonal
block of S that is numerically singular, makes the factorization fall back to the
dense LU of the whole matrix with partial pivoting (``mode`` 0), kept as a route up to
:data:`DENSE_FALLBACK_MAX` equations; the iteration matrix serves the simplified Newton iteration, whose
convergence test (not the LU) decides the accuracy of a step.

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
    """Where each Jacobian entry goes in the bordered factorization (all int64).

    The border is ordered by elimination: group g (a bus, or one variable) holds the
    border positions ``grp_o[g]:grp_o[g + 1]``. The Schur complement is stored as dense
    blocks (column-major) at ``sb_o[id]``; ``grp_diag[g]`` is the id of block (g, g);
    the blocks (j, g) and (g, j) of the later groups j coupled to g are listed at
    ``u_o[g]:u_o[g + 1]`` (``u_grp``, ``u_jg``, ``u_gj``), and the updates
    A_ij −= L_ig·A_gj of eliminating g at ``up_o[g]:up_o[g + 1]``.
    """

    n: int
    nx: int
    nb: int                 # border size
    border: np.ndarray      # (nb,) variable indices, in elimination order
    blk_var_o: np.ndarray   # (k + 1,) offsets into blk_vars
    blk_vars: np.ndarray    # interior variables, block by block
    blk_j_o: np.ndarray     # (k + 1,) offsets into blk_j
    blk_j: np.ndarray       # per block: the border positions it couples to
    blk_d_o: np.ndarray     # (k,) offsets of D_b (m × m, column-major)
    blk_x_o: np.ndarray     # (k,) offsets of B_b / X_b (m × j) and of C_b (j × m)
    blk_sj_o: np.ndarray    # (k + 1,) offsets into blk_sj
    blk_sj: np.ndarray      # per block: S-store positions of J_b × J_b (column-major)
    ent_kind: np.ndarray    # (nnz_z,) D, B, C or S
    ent_pos: np.ndarray     # (nnz_z,) position in that store
    diag_kind: np.ndarray   # (n,)
    diag_pos: np.ndarray    # (n,)
    grp_o: np.ndarray       # (ng + 1,)
    grp_diag: np.ndarray    # (ng,)
    sb_o: np.ndarray        # (n_blocks + 1,)
    u_o: np.ndarray
    u_grp: np.ndarray
    u_jg: np.ndarray
    u_gj: np.ndarray
    up_o: np.ndarray
    up_ij: np.ndarray
    up_ig: np.ndarray
    up_gj: np.ndarray
    n_d: int                # sizes of the stores
    n_x: int
    n_s: int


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
    s: np.ndarray           # blocks of the Schur complement, then its block LU
    pinv: np.ndarray        # (ng, 2, 2) inverses of the diagonal blocks of S
    piv_d: np.ndarray       # (n - nb,) int32, block pivots
    tmp: np.ndarray         # (n,) float


def _min_degree(adj: list[set]) -> tuple[list[int], list[list[int]]]:
    """Greedy minimum-degree elimination of a symmetric graph with explicit fill:
    the order, and per node the nodes eliminated after it that it is coupled to."""
    adj = [set(a) - {i} for i, a in enumerate(adj)]
    alive = set(range(len(adj)))
    order, later = [], [[] for _ in adj]
    while alive:
        k = min(alive, key=lambda i: (len(adj[i]), i))
        nbrs = adj[k]
        order.append(k)
        later[k] = list(nbrs)
        for i in nbrs:
            adj[i] |= nbrs
            adj[i].discard(i)
            adj[i].discard(k)
        alive.remove(k)
    return order, later


def _groups(model, border: np.ndarray, n: int) -> list[list[int]]:
    """The border in groups: a bus's two voltage components, any other variable alone."""
    taken = np.zeros(n, dtype=bool)
    groups = []
    for vr, vi in zip(getattr(model, "bus_vr", ()), getattr(model, "bus_vi", ())):
        g = [int(v) for v in (vr, vi) if v < n and border[v]]
        if g:
            groups.append(g)
            taken[g] = True
    groups.extend([int(v)] for v in np.flatnonzero(border & ~taken))
    return groups


def _interior_blocks(model, cp):
    """Border mask and interior variables grouped by connected component (labels)."""
    n = cp.n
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
    big = np.bincount(lab, minlength=n_comp)[lab] > BLOCK_MAX
    border[inner[big]] = True
    inner, lab = inner[~big], lab[~big]
    order = np.argsort(lab, kind="stable")
    inner = inner[order]
    _, lab = np.unique(lab[order], return_inverse=True)
    return border, inner, lab


class _Schur:
    """Symbolic block factorization of the Schur complement (see :class:`Layout`)."""

    def __init__(self, groups: list[list[int]], pairs: set) -> None:
        ng = len(groups)
        adj = [set() for _ in range(ng)]
        for a, b in pairs:
            adj[a].add(b)
            adj[b].add(a)
        order, later = _min_degree(adj)
        rank = {g: r for r, g in enumerate(order)}
        self.groups = [groups[g] for g in order]
        self.grp_o = np.concatenate([[0], np.cumsum([len(g) for g in self.groups])])
        self.later = [sorted(rank[j] for j in later[g]) for g in order]
        self.ids: dict[tuple[int, int], int] = {}
        sizes = []
        for k in range(ng):
            for key in [(k, k)] + [(j, k) for j in self.later[k]] + \
                       [(k, j) for j in self.later[k]]:
                self.ids[key] = len(sizes)
                sizes.append(len(self.groups[key[0]]) * len(self.groups[key[1]]))
        self.sb_o = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        self.grp_of = np.empty(int(self.grp_o[-1]), dtype=np.int64)
        for g in range(ng):
            self.grp_of[self.grp_o[g]:self.grp_o[g + 1]] = g

    def position(self, p: int, q: int) -> int:
        """Store position of border entry (p, q) (elimination-ordered positions)."""
        gp, gq = self.grp_of[p], self.grp_of[q]
        bid = self.ids[(int(gp), int(gq))]
        return int(self.sb_o[bid] + (p - self.grp_o[gp])
                   + (q - self.grp_o[gq]) * (self.grp_o[gp + 1] - self.grp_o[gp]))

    def lists(self) -> dict:
        ng = len(self.groups)
        u_o, u_grp, u_jg, u_gj = [0], [], [], []
        up_o, up_ij, up_ig, up_gj = [0], [], [], []
        for k in range(ng):
            for j in self.later[k]:
                u_grp.append(j)
                u_jg.append(self.ids[(j, k)])
                u_gj.append(self.ids[(k, j)])
            for i in self.later[k]:
                for j in self.later[k]:
                    up_ij.append(self.ids[(i, j)])
                    up_ig.append(self.ids[(i, k)])
                    up_gj.append(self.ids[(k, j)])
            u_o.append(len(u_grp))
            up_o.append(len(up_ij))
        i64 = lambda a: np.asarray(a, dtype=np.int64)  # noqa: E731
        return dict(grp_o=i64(self.grp_o), sb_o=self.sb_o,
                    grp_diag=i64([self.ids[(k, k)] for k in range(ng)]),
                    u_o=i64(u_o), u_grp=i64(u_grp), u_jg=i64(u_jg), u_gj=i64(u_gj),
                    up_o=i64(up_o), up_ij=i64(up_ij), up_ig=i64(up_ig), up_gj=i64(up_gj))


def layout(model, cp) -> Layout:
    """The bordered layout of the compiled plan ``cp`` of ``model`` (border: its bus
    voltages; blocks: the connected groups of the other variables in the pattern; the
    Schur complement's block pattern and fill in a minimum-degree order)."""
    n, nx = cp.n, cp.nx
    rows, cols = np.asarray(cp.pat_rows), np.asarray(cp.pat_cols)
    border, inner, lab = _interior_blocks(model, cp)
    k = int(lab.max()) + 1 if lab.size else 0
    blk = np.full(n, -1, dtype=np.int64)
    blk[inner] = lab
    var_o = np.searchsorted(lab, np.arange(k + 1)).astype(np.int64)
    loc = np.full(n, -1, dtype=np.int64)
    for b in range(k):
        loc[inner[var_o[b]:var_o[b + 1]]] = np.arange(var_o[b + 1] - var_o[b])
    # the Schur complement's groups, their couplings (N and each device's J_b × J_b)
    groups = _groups(model, border, n)
    gid = np.full(n, -1, dtype=np.int64)
    for g, vs in enumerate(groups):
        gid[vs] = g
    js_var: list[np.ndarray] = []
    for b in range(k):
        mb = (blk[rows] == b) & border[cols]
        mc = border[rows] & (blk[cols] == b)
        js_var.append(np.unique(np.concatenate([cols[mb], rows[mc]])))
    pairs = {(int(a), int(b)) for a, b in zip(gid[rows[border[rows] & border[cols]]],
                                              gid[cols[border[rows] & border[cols]]])}
    for jv in js_var:
        gs = np.unique(gid[jv])
        pairs.update((int(a), int(b)) for a in gs for b in gs)
    sch = _Schur(groups, pairs)
    bvars = np.array([v for g in sch.groups for v in g], dtype=np.int64)
    nb = bvars.size
    bpos = np.full(n, -1, dtype=np.int64)
    bpos[bvars] = np.arange(nb)
    js = [np.sort(bpos[jv]) for jv in js_var]
    j_o = np.concatenate([[0], np.cumsum([j.size for j in js])]).astype(np.int64)
    msz, jsz = np.diff(var_o), np.diff(j_o)
    d_o = np.concatenate([[0], np.cumsum(msz * msz)]).astype(np.int64)
    x_o = np.concatenate([[0], np.cumsum(msz * jsz)]).astype(np.int64)
    jloc = [dict(zip(j.tolist(), range(j.size))) for j in js]
    sj = [np.array([sch.position(int(p), int(q)) for q in j for p in j], dtype=np.int64)
          for j in js]

    def dest(r: int, c: int) -> tuple[int, int]:
        br, bc = blk[r], blk[c]
        if br >= 0 and bc >= 0:      # the same block (components are closed)
            return _KIND_D, int(d_o[br] + loc[r] + loc[c] * msz[br])
        if br >= 0:                  # B_b: interior row, border column
            return _KIND_B, int(x_o[br] + loc[r] + jloc[br][int(bpos[c])] * msz[br])
        if bc >= 0:                  # C_b: border row, interior column
            return _KIND_C, int(x_o[bc] + jloc[bc][int(bpos[r])] + loc[c] * jsz[bc])
        return _KIND_S, sch.position(int(bpos[r]), int(bpos[c]))

    ent = np.array([dest(int(r), int(c)) for r, c in zip(rows, cols)],
                   dtype=np.int64).reshape(-1, 2)
    dg = np.array([dest(i, i) for i in range(n)], dtype=np.int64).reshape(-1, 2)
    i64 = lambda a: np.ascontiguousarray(a, dtype=np.int64)  # noqa: E731
    cat = lambda parts: i64(np.concatenate(parts) if parts else np.zeros(0))  # noqa: E731
    return Layout(n=int(n), nx=int(nx), nb=int(nb), border=i64(bvars), blk_var_o=i64(var_o),
                  blk_vars=i64(inner), blk_j_o=i64(j_o), blk_j=cat(js),
                  blk_d_o=i64(d_o[:-1]), blk_x_o=i64(x_o[:-1]),
                  blk_sj_o=i64(np.concatenate([[0], np.cumsum([a.size for a in sj])])),
                  blk_sj=cat(sj), ent_kind=i64(ent[:, 0]), ent_pos=i64(ent[:, 1]),
                  diag_kind=i64(dg[:, 0]), diag_pos=i64(dg[:, 1]),
                  **{key: i64(v) for key, v in sch.lists().items()},
                  n_d=int(d_o[-1]), n_x=int(x_o[-1]), n_s=int(sch.sb_o[-1]))


def lu_work(model, cp) -> LuWork:
    """Work arrays for the iteration matrix of ``model``: dense up to :data:`DENSE_MAX`
    equations, bordered above (the layout cached with the model's plan)."""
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
                  s=np.zeros(lay.n_s), pinv=np.zeros((lay.grp_diag.size, 2, 2)),
                  piv_d=np.zeros(n - lay.nb, dtype=np.int32), tmp=np.zeros(n))


def _empty_layout(n: int, nx: int) -> Layout:
    z = np.zeros(0, dtype=np.int64)
    one = np.zeros(1, dtype=np.int64)
    return Layout(n=n, nx=nx, nb=0, border=z, blk_var_o=one, blk_vars=z, blk_j_o=one,
                  blk_j=z, blk_d_o=z, blk_x_o=z, blk_sj_o=one, blk_sj=z, ent_kind=z,
                  ent_pos=z, diag_kind=z, diag_pos=z, grp_o=one, grp_diag=z, sb_o=one,
                  u_o=one, u_grp=z, u_jg=z, u_gj=z, up_o=one, up_ij=z, up_ig=z, up_gj=z,
                  n_d=0, n_x=0, n_s=0)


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
def factor_dense(cp, a, piv, info, d, h, clamp_mask):
    """:func:`factor` into a dense n × n column-major ``a`` (the small systems' route,
    and the fallback of the bordered one); the arrays are passed singly, so that a call
    from Python unboxes little."""
    n, nx = cp.n, cp.nx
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
    return _getrf(a, n, piv, info)


@njit(cache=True)
def _factor_dense(cp, lu, d, h, clamp_mask):
    lu.mode[0] = MODE_DENSE
    return factor_dense(cp, lu.a, lu.piv, lu.info, d, h, clamp_mask)


@njit(cache=True)
def solve_dense(a, piv, x):
    """x ← A⁻¹x with the LU of :func:`factor_dense`."""
    _getrs(a, x.size, piv, x, 1)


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
def _invert(a, g, out):
    """Inverse of the g × g (g ≤ 2) column-major block ``a`` into ``out``; False when
    it is numerically singular."""
    if g == 1:
        if not abs(a[0]) > 1e-300:
            return False
        out[0, 0] = 1.0 / a[0]
        return True
    a11, a21, a12, a22 = a[0], a[1], a[2], a[3]
    det = a11 * a22 - a12 * a21
    scale = max(abs(a11), abs(a21), abs(a12), abs(a22))
    if not abs(det) > 1e-14 * scale * scale or not math.isfinite(det):
        return False
    out[0, 0], out[1, 0] = a22 / det, -a21 / det
    out[0, 1], out[1, 1] = -a12 / det, a11 / det
    return True


@njit(cache=True)
def _factor_schur(L, S, pinv):
    """Block LU of the Schur complement in its elimination order (see :class:`Layout`):
    L_ig = A_ig·A_gg⁻¹ in place of A_ig, A_ij −= L_ig·A_gj. False: a singular pivot."""
    go, ob = L.grp_o, L.sb_o
    tmp = np.empty(2)
    for k in range(go.size - 1):
        gk = go[k + 1] - go[k]
        if not _invert(S[ob[L.grp_diag[k]]:], gk, pinv[k]):
            return False
        u0, u1 = L.u_o[k], L.u_o[k + 1]
        for e in range(u0, u1):
            j = L.u_grp[e]
            gj = go[j + 1] - go[j]
            o = ob[L.u_jg[e]]
            for r in range(gj):
                for c in range(gk):
                    tmp[c] = S[o + r + c * gj]
                for c in range(gk):
                    acc = 0.0
                    for q in range(gk):
                        acc += tmp[q] * pinv[k, q, c]
                    S[o + r + c * gj] = acc
        nl = u1 - u0
        for ia in range(nl):
            i = L.u_grp[u0 + ia]
            gi = go[i + 1] - go[i]
            oig = ob[L.u_jg[u0 + ia]]
            for jb in range(nl):
                e = L.up_o[k] + ia * nl + jb
                j = L.u_grp[u0 + jb]
                gj = go[j + 1] - go[j]
                oij, ogj = ob[L.up_ij[e]], ob[L.up_gj[e]]
                for c in range(gj):
                    for r in range(gi):
                        acc = 0.0
                        for q in range(gk):
                            acc += S[oig + r + q * gi] * S[ogj + q + c * gk]
                        S[oij + r + c * gi] -= acc
    return True


@njit(cache=True)
def _solve_schur(L, S, pinv, b):
    """b ← S⁻¹b with the block LU of :func:`_factor_schur` (elimination-ordered b)."""
    go, ob = L.grp_o, L.sb_o
    ng = go.size - 1
    for k in range(ng):
        gk, pk = go[k + 1] - go[k], go[k]
        for e in range(L.u_o[k], L.u_o[k + 1]):
            j = L.u_grp[e]
            gj, pj = go[j + 1] - go[j], go[j]
            o = ob[L.u_jg[e]]
            for r in range(gj):
                acc = 0.0
                for c in range(gk):
                    acc += S[o + r + c * gj] * b[pk + c]
                b[pj + r] -= acc
    r2 = np.empty(2)
    for k in range(ng - 1, -1, -1):
        gk, pk = go[k + 1] - go[k], go[k]
        for r in range(gk):
            r2[r] = b[pk + r]
        for e in range(L.u_o[k], L.u_o[k + 1]):
            j = L.u_grp[e]
            gj, pj = go[j + 1] - go[j], go[j]
            o = ob[L.u_gj[e]]
            for r in range(gk):
                acc = 0.0
                for c in range(gj):
                    acc += S[o + r + c * gk] * b[pj + c]
                r2[r] -= acc
        for r in range(gk):
            acc = 0.0
            for c in range(gk):
                acc += pinv[k, r, c] * r2[c]
            b[pk + r] = acc


@njit(cache=True)
def factor(cp, lu, d, h, clamp_mask):
    """LU (in ``lu``) of [[I − h/2·fx, −h/2·fy], [gx, gy]] from the Jacobian data ``d``,
    clamped rows replaced by z = bound; bordered when ``lu`` has a layout, dense
    otherwise or when a pivot block is singular on its own. False when singular."""
    L = lu.lay
    if L.nb == 0:
        return _factor_dense(cp, lu, d, h, clamp_mask)
    _scatter(cp, lu, d, h, clamp_mask)
    S = lu.s
    for b in range(L.blk_d_o.size):
        v0, v1 = L.blk_var_o[b], L.blk_var_o[b + 1]
        m = v1 - v0
        jb = L.blk_j_o[b + 1] - L.blk_j_o[b]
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
        so = L.blk_sj_o[b]
        for q in range(jb):
            for p in range(jb):
                acc = 0.0
                for i in range(m):
                    acc += Cb[p + i * jb] * Xb[i + q * m]
                S[L.blk_sj[so + p + q * jb]] -= acc
    if not _factor_schur(L, S, lu.pinv):
        return _factor_dense(cp, lu, d, h, clamp_mask)
    for k in range(S.size):
        if not math.isfinite(S[k]):
            return _factor_dense(cp, lu, d, h, clamp_mask)
    lu.mode[0] = MODE_BORDERED
    return True


@njit(cache=True)
def _lu_solve_small(a, ao, m, piv, po, y):
    """y ← A⁻¹y with LAPACK's LU of the m × m column-major block at ``a[ao:]`` and its
    pivots ``piv[po:po + m]`` (row interchanges, unit lower L, upper U): the small
    triangular solves inline, without a LAPACK call per block."""
    for i in range(m):
        p = piv[po + i] - 1
        if p != i:
            y[i], y[p] = y[p], y[i]
    for c in range(m):
        yc = y[c]
        if yc != 0.0:
            for r in range(c + 1, m):
                y[r] -= a[ao + r + c * m] * yc
    for c in range(m - 1, -1, -1):
        y[c] /= a[ao + c + c * m]
        yc = y[c]
        if yc != 0.0:
            for r in range(c):
                y[r] -= a[ao + r + c * m] * yc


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
        _lu_solve_small(lu.dst, L.blk_d_o[b], m, lu.piv_d, v0, yb)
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
    _solve_schur(L, lu.s, lu.pinv, zb)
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
