"""Assembly of the whole DAE  x' = f(x, y, u),  0 = g(x, y, u)  (dissertation eq. 3.1).

The global vector is ``w = [x; y; u]``: differential states, algebraic variables (device
algebraics such as stator currents, then the bus voltages in rectangular form), inputs.
The equation rows are ``F = [f; g]`` and row k defines variable k (so the rows of a
device's equations carry the names of its variables).

Names
-----
- machine: ``G2.delta``, ``G2.omega``, ``G2.eq_p``, ``G2.eq_pp``, ``G2.ed_pp`` (5th order),
  ``G2.ed_p``, ``G2.psi_kd``, ``G2.psi_kq`` (GENROU), stator currents ``G2.id``, ``G2.iq``;
- exciter ``G2.exc.<var>`` (DC1A: vm, xll, vr, efd, xf; ST1A: vm, xll, efd), governor
  ``G2.gov.<var>`` (thermal: xg, pm; TGOV1: valve, xr, tm), PSS slot ``G2.pss.xw``,
  ``G2.pss.x1`` …, ``G2.pss.vs``;
- bus voltages ``bus6.vr``, ``bus6.vi``;
- inputs per generator: ``G2.vref`` (voltage reference; the field voltage Efd when the
  exciter is ``none``), ``G2.vs`` (added to the PSS output at the exciter summing junction),
  ``G2.pref`` (governor reference; the mechanical torque when the governor is ``none``),
  ``G2.dtm`` (mechanical torque disturbance, added at the shaft).

A variable whose time constant is 0 for a device (e.g. the DC1A transducer with TR = 0)
is algebraic for that device. The Jacobian is analytic and sparse; :meth:`DaeModel.blocks`
gives ``fx, fy, fu, gx, gy, gu`` for the linearization (eqs. 3.2–3.5).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np
import scipy.sparse as sp

from pssynth.errors import CaseDataError
from pssynth.powersys.case import Case
from pssynth.powersys.models import exciter as exc_mod
from pssynth.powersys.models import exciter_static as exc_static
from pssynth.powersys.models import governor as gov_mod
from pssynth.powersys.models import load as load_mod
from pssynth.powersys.models import machine as mach_mod
from pssynth.powersys.models import pss_input as pss_in
from pssynth.powersys.models.base import Kernel
from pssynth.powersys.models.pss import PssController, slot_controllers

INPUT_KINDS = ("vref", "vs", "pref", "dtm")


def _plain_fields(obj) -> dict[str, Any]:
    return {f.name: dict(v) if isinstance(v := getattr(obj, f.name), MappingProxyType) else v
            for f in fields(obj)}


def _rebuild(cls, values: dict[str, Any]):
    out = cls(**values)
    for k, v in values.items():   # read-only mappings again, as assembled
        if isinstance(v, dict):
            object.__setattr__(out, k, MappingProxyType(v))
    return out


@dataclass(frozen=True)
class Block:
    """All devices of one model, with their parameters and global indices."""

    family: str                 # "machine", "exciter", "governor", "load"
    kernel: Kernel
    labels: tuple[str, ...]     # owning generator (or load) names
    prefixes: tuple[str, ...]   # variable-name prefix per device, e.g. "G1.exc."
    params: Mapping[str, np.ndarray]
    var_idx: np.ndarray         # (len(kernel.variables), n_dev) indices into w
    row_idx: np.ndarray         # (len(kernel.equations), n_dev) rows of F
    jac_keys: tuple[tuple[str, str], ...] = ()
    jac_rows: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    jac_cols: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def __reduce__(self):
        return _rebuild, (Block, _plain_fields(self))

    def values(self, w: np.ndarray) -> dict[str, np.ndarray]:
        """Local variables gathered from ``w`` (1-D, or 2-D time × variables)."""
        if w.ndim == 1:
            W = w[self.var_idx]
        else:
            W = np.moveaxis(w[:, self.var_idx], 0, 1)   # (nv, nt, nd)
        return dict(zip(self.kernel.variables, W))


@dataclass(frozen=True)
class JacobianBlocks:
    """The partitioned Jacobian at a point: fx, fy, fu, gx, gy, gu (scipy.sparse CSC)."""

    fx: sp.csc_matrix
    fy: sp.csc_matrix
    fu: sp.csc_matrix
    gx: sp.csc_matrix
    gy: sp.csc_matrix
    gu: sp.csc_matrix


@dataclass(frozen=True)
class DaeModel:
    """The assembled DAE of a case (frozen; events give new models with :meth:`replace`).

    Attributes
    ----------
    case : Case
    names : tuple of str
        Names of ``w = [x; y; u]``.
    nx, ny, nu : int
    index : Mapping[str, int]
    blocks : tuple of Block
    generators : tuple of str
        In-service generators, in case order.
    controllers : Mapping[str, PssController or None]
        The PSS slot of every generator.
    inv_t : ndarray
        1/T of each differential row, 1 for algebraic rows (F = R·inv_t).
    lin_pss, lin_net : scipy.sparse.csr_matrix
        Constant linear rows (PSS slots; network −Y·V) and ``lin_c`` their constants.
    y_net : scipy.sparse.csr_matrix
        The complex admittance matrix in use (base network, switching, fault shunts).
    limit_idx, limit_lo, limit_hi : ndarray
        Variables with non-windup limits (or clamps) and their bounds.
    frozen_idx, frozen_val : ndarray
        Frozen variables (:meth:`with_frozen`; the controls of a tripped generator) and
        the values algebraic ones keep.
    """

    case: Case
    names: tuple[str, ...]
    nx: int
    ny: int
    nu: int
    index: Mapping[str, int]
    blocks: tuple[Block, ...]
    generators: tuple[str, ...]
    controllers: Mapping[str, PssController | None]
    inv_t: np.ndarray
    lin_pss: sp.csr_matrix
    lin_c: np.ndarray
    y_net: sp.csr_matrix
    lin_net: sp.csr_matrix
    limit_idx: np.ndarray
    limit_lo: np.ndarray
    limit_hi: np.ndarray
    bus_vr: np.ndarray          # index of busK.vr in w, bus-ordered as case.buses
    bus_vi: np.ndarray
    _rows_all: np.ndarray = field(repr=False, default=None)
    _lin: sp.csr_matrix = field(repr=False, default=None)
    frozen_idx: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    frozen_val: np.ndarray = field(default_factory=lambda: np.zeros(0))

    # ------------------------------------------------------------------ sizes and names
    @property
    def n(self) -> int:
        """Number of equations (= nx + ny)."""
        return self.nx + self.ny

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.names[:self.nx]

    @property
    def algebraic_names(self) -> tuple[str, ...]:
        return self.names[self.nx:self.n]

    @property
    def input_names(self) -> tuple[str, ...]:
        return self.names[self.n:]

    def idx(self, *names: str) -> np.ndarray:
        """Indices in ``w`` of the named variables.

        Raises
        ------
        CaseDataError
            An unknown name.
        """
        try:
            return np.array([self.index[n] for n in names], dtype=np.int64)
        except KeyError as exc:
            raise CaseDataError(f"unknown variable {exc.args[0]!r}; e.g. "
                                f"{list(self.names[:4])} …", field="variable",
                                value=exc.args[0]) from None

    def owner(self, k: int) -> str:
        """The device that owns variable / equation ``k`` (e.g. ``"G2.exc"``, ``"bus6"``)."""
        name = self.names[k]
        parts = name.split(".")
        if len(parts) >= 3 and parts[1] in ("exc", "gov", "pss"):
            return ".".join(parts[:2])
        return parts[0] if len(parts) > 1 else name

    def state_partition(self) -> dict[str, tuple[int, ...]]:
        """State indices (into x) grouped by generator, in generator order."""
        out: dict[str, list[int]] = {g: [] for g in self.generators}
        for k, nm in enumerate(self.state_names):
            out[nm.split(".")[0]].append(k)
        return {g: tuple(v) for g, v in out.items()}

    # ------------------------------------------------------------------ evaluation
    @property
    def plan(self) -> "_Plan":
        """Index arrays and the fixed sparsity pattern of this model (built once, cached;
        models made by :meth:`replace` / events build their own)."""
        p = self.__dict__.get("_plan_cache")
        if p is None:
            p = _Plan(self)
            object.__setattr__(self, "_plan_cache", p)
        return p

    def __reduce__(self):
        # MappingProxyType does not pickle; the cached plan is rebuilt on demand
        return _rebuild, (DaeModel, _plain_fields(self))

    def raw_residual(self, w: np.ndarray) -> np.ndarray:
        """Right-hand sides R (time-constant form) of all equations at ``w``."""
        return self.plan.raw_residual(w)

    def residual(self, w: np.ndarray) -> np.ndarray:
        """F(w) = [f; g] (f in units per second)."""
        r = self.plan.raw_residual(w)
        r *= self.inv_t
        return r

    def jacobian(self, w: np.ndarray) -> sp.csc_matrix:
        """Analytic sparse Jacobian dF/dw, shape (nx + ny) × (nx + ny + nu).

        From the kernels' full Jacobians (the simulator refreshes its iteration matrix
        from the split one, :meth:`_Plan.jacobian_data`, equal to round-off): the linear
        models stay bit for bit what they were before the split, which matters to
        round-off-sensitive steps downstream (e.g. Hankel singular values of nearly
        uncontrollable parts)."""
        pl = self.plan
        J = sp.csc_matrix((pl.jacobian_data_full(w), pl.indices.copy(), pl.indptr.copy()),
                          shape=(self.n, len(self.names)))
        J.eliminate_zeros()
        return J

    def jacobian_blocks(self, w: np.ndarray) -> JacobianBlocks:
        """fx, fy, fu, gx, gy, gu at ``w`` (eqs. 3.2–3.5 of the dissertation)."""
        J = self.jacobian(w).tocsr()
        nx, n = self.nx, self.n
        f, g = J[:nx], J[nx:]
        return JacobianBlocks(fx=f[:, :nx].tocsc(), fy=f[:, nx:n].tocsc(),
                              fu=f[:, n:].tocsc(), gx=g[:, :nx].tocsc(),
                              gy=g[:, nx:n].tocsc(), gu=g[:, n:].tocsc())

    # ------------------------------------------------------------------ changes (events)
    def with_network(self, y_net: sp.spmatrix) -> "DaeModel":
        """The model with another complex admittance matrix (switching, faults)."""
        lin_net = _network_rows(sp.csr_matrix(y_net), self.bus_vr, self.bus_vi, self.n,
                                len(self.names))
        return replace(self, y_net=sp.csr_matrix(y_net), lin_net=lin_net,
                       _lin=(self.lin_pss + lin_net).tocsr())

    def with_params(self, family: str, model: str, label: str, **values: float) -> "DaeModel":
        """The model with some parameters of one device changed."""
        blocks = list(self.blocks)
        for k, b in enumerate(blocks):
            if b.family == family and b.kernel.model == model and label in b.labels:
                pos = b.labels.index(label)
                params = dict(b.params)
                for name, val in values.items():
                    arr = np.array(params[name], dtype=float)
                    arr[pos] = val
                    params[name] = arr
                blocks[k] = replace(b, params=MappingProxyType(params))
                return replace(self, blocks=tuple(blocks))
        raise CaseDataError(f"no {family} device {label!r} of model {model!r} in the model",
                            field=family, value=label)

    def with_frozen(self, idx: np.ndarray, w: np.ndarray) -> "DaeModel":
        """The model with the variables ``idx`` frozen at their values in ``w``: a state's
        derivative becomes 0, an algebraic variable keeps its value (the controls of a
        tripped unit)."""
        idx = np.asarray(idx, dtype=np.int64)
        if np.any(idx >= self.n):
            raise CaseDataError("only states and algebraic variables can be frozen",
                                field="variable", value=idx.tolist())
        keep = ~np.isin(self.frozen_idx, idx)
        fi = np.concatenate([self.frozen_idx[keep], idx])
        fv = np.concatenate([self.frozen_val[keep], np.asarray(w, dtype=float)[idx]])
        return replace(self, frozen_idx=fi, frozen_val=fv)

    def with_load_homotopy(self, w: np.ndarray, lam: float) -> "DaeModel":
        """The model with its loads blended between the constant impedance they present at
        the point ``w`` (``lam = 0``) and their own characteristic (``lam = 1``); see
        :func:`pssynth.powersys.models.load.impedance_blend`."""
        blocks = list(self.blocks)
        for k, b in enumerate(blocks):
            if b.family == "load":
                vm = np.hypot(w[b.var_idx[0]], w[b.var_idx[1]])
                params = load_mod.impedance_blend(b.params, vm, lam)
                blocks[k] = replace(b, params=MappingProxyType(params))
        return replace(self, blocks=tuple(blocks))

    def block_of(self, family: str, label: str) -> tuple[Block, int]:
        for b in self.blocks:
            if b.family == family and label in b.labels:
                return b, b.labels.index(label)
        raise CaseDataError(f"no {family} device {label!r}", field=family, value=label)


# ---------------------------------------------------------------------------- evaluation plan
try:  # the kernel behind ``csr_matrix @ vector``, without its per-call checks
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:  # pragma: no cover - private scipy module moved
    _csr_matvec = None


class _Plan:
    """What the evaluation of one :class:`DaeModel` needs, precomputed once.

    The residual is one sparse matrix–vector product for everything linear with
    constant coefficients (the network rows −Y·V, the PSS slots and the devices'
    :meth:`~pssynth.powersys.models.base.Kernel.linear` terms), a constant vector, and the
    devices' nonlinear remainders (gathered by one fancy index per block, scattered by a
    second sparse product). The split is checked against the kernels' full residuals
    when the plan is built. The Jacobian has a fixed CSC pattern (device entries, the
    linear rows and the whole diagonal of the z = [x; y] block, so that iteration matrices
    I − h/2·J share it) and the same split: the constant part (the linear matrix, scaled
    by 1/T) is assembled once, and an evaluation only computes the partials of the
    nonlinear remainders (:meth:`~pssynth.powersys.models.base.Kernel.jacobian_nonlinear`)
    and adds them with one ``bincount``. Both splits are checked against the kernels'
    full residuals and Jacobians when the plan is built.
    """

    def __init__(self, m: "DaeModel") -> None:
        n, nw = m.n, len(m.names)
        self.n, self.nw = n, nw
        self.blocks = [(b.kernel.residual, b.kernel.jacobian, b.kernel.variables, b.var_idx,
                        b.params, b.jac_keys) for b in m.blocks]
        self.rows_all = np.asarray(m._rows_all, dtype=np.intp)
        lin = sp.csr_matrix(m._lin)
        lin.sum_duplicates()
        self.lin = lin
        self.lin_c = np.asarray(m.lin_c, dtype=float)
        # --- Jacobian pattern
        dev_rows = [b.jac_rows for b in m.blocks]
        dev_cols = [b.jac_cols for b in m.blocks]
        self.n_dev = int(sum(r.size for r in dev_rows))
        lc = lin.tocoo()
        diag = np.arange(n, dtype=np.int64)
        # the split: the whole linear matrix and the remainders' partials (both within
        # the device entries and the linear rows, listed so that the pattern holds them
        # whatever a kernel declares)
        self._split(m)
        rc = self.res_lin.tocoo()
        rows = np.concatenate(dev_rows + [lc.row.astype(np.int64), diag,
                                          rc.row.astype(np.int64), self.nl_jac_rows])
        cols = np.concatenate(dev_cols + [lc.col.astype(np.int64), diag,
                                          rc.col.astype(np.int64), self.nl_jac_cols])
        key = cols * n + rows
        uniq, inv = np.unique(key, return_inverse=True)      # sorted by (column, row): CSC
        self.nnz = uniq.size
        self.indices = (uniq % n).astype(np.int32)
        ucol = uniq // n
        self.indptr = np.searchsorted(ucol, np.arange(nw + 1)).astype(np.int32)
        self.nnz_z = int(self.indptr[n])                   # entries of the z columns
        self.pos_dev = inv[:self.n_dev]
        n_lin = lc.data.size
        self.jac_const = np.bincount(inv[self.n_dev:self.n_dev + n_lin], weights=lc.data,
                                     minlength=self.nnz)
        self.diag_pos = inv[self.n_dev + n_lin:self.n_dev + n_lin + n]   # (k, k), k < n
        self.scale = np.asarray(m.inv_t, dtype=float)[self.indices]
        a = self.n_dev + n_lin + n
        self.jac_split_const = self.scale * np.bincount(inv[a:a + rc.data.size],
                                                        weights=rc.data, minlength=self.nnz)
        self.pos_nl = inv[a + rc.data.size:]
        self.scale_nl = np.asarray(m.inv_t, dtype=float)[self.nl_jac_rows]
        self.ucol = ucol.astype(np.intp)
        # --- frozen rows (controls of a tripped unit): states hold (F = 0), algebraic
        # variables keep their value (F = w − value)
        fi = np.asarray(m.frozen_idx, dtype=np.intp)
        fv = np.asarray(m.frozen_val, dtype=float)
        self.frozen = fi.size > 0
        st = fi < m.nx
        self.frozen_state = fi[st]
        self.frozen_alg, self.frozen_alg_val = fi[~st], fv[~st]
        mask = np.zeros(n, dtype=bool)
        mask[fi] = True
        self.frozen_entries = np.flatnonzero(mask[self.indices])
        self.frozen_alg_diag = self.diag_pos[self.frozen_alg]
        self._check_split(m)

    def _split(self, m: "DaeModel") -> None:
        """The linear matrix, constants and nonlinear remainders of the residual, and the
        kernels whose remainders have partials (with their keys)."""
        n, nw = self.n, self.nw
        rows, cols, vals = [], [], []
        const = self.lin_c.copy()
        nl_blocks = []
        nl_layout = []   # per block with a remainder: (kernel, var_idx, q, aux names, offset)
        t_rows, t_coef, t_a, t_b, n_aux = [], [], [], [], 0
        nl_jac, jr, jc = [], [], []
        for b in m.blocks:
            k = b.kernel
            nd = b.var_idx.shape[1]
            vpos = {v: i for i, v in enumerate(k.variables)}
            epos = {e: i for i, e in enumerate(k.equations)}
            probe = _probe(k.variables, nd)
            lin_coef = {key: np.broadcast_to(np.asarray(c, dtype=float), (nd,))
                        for key, c in k.linear(b.params, probe).items()}
            for (e, v), c in lin_coef.items():
                rows.append(b.row_idx[epos[e]])
                cols.append(b.var_idx[vpos[v]])
                vals.append(c)
            eqs = tuple(k.nonlinear_equations(b.params))
            q = k.prepare(b.params)
            # constants: the full residual minus the remainder at the origin (where the
            # linear terms vanish)
            zero = {v: np.zeros(nd) for v in k.variables}
            with np.errstate(all="ignore"):
                full0 = dict(zip(k.equations, k.residual(zero, b.params)))
                nl0 = dict(zip(eqs, k.residual_nonlinear(zero, q))) if eqs else {}
            for e in k.equations:
                c0 = np.asarray(full0[e], dtype=float) - (nl0[e] if e in nl0 else 0.0)
                np.add.at(const, b.row_idx[epos[e]], np.broadcast_to(c0, (nd,)))
            if eqs:
                bil = k.bilinear(q)
                if bil is None:   # the remainders themselves, each times 1
                    fn, aux = k.residual_nonlinear_stacked, tuple(eqs)
                    terms = [(e, 1.0, "@" + e, None) for e in eqs]
                else:
                    fn, (aux, terms) = k.auxiliaries, bil
                nl_blocks.append((fn, b.var_idx, q))
                nl_layout.append((k, b.var_idx, q, tuple(aux), n_aux))
                apos = {a: i for i, a in enumerate(aux)}
                for e, coef, *fac in terms:
                    pos = []
                    for f in fac:
                        if f is None:
                            pos.append(np.full(nd, -1, dtype=np.int64))       # the 1
                        elif f.startswith("@"):                                # auxiliary
                            pos.append(-2 - (n_aux + apos[f[1:]] * nd + np.arange(nd)))
                        else:
                            pos.append(b.var_idx[vpos[f]])
                    t_rows.append(b.row_idx[epos[e]])
                    t_coef.append(np.broadcast_to(np.asarray(coef, dtype=float), (nd,)))
                    t_a.append(pos[0])
                    t_b.append(pos[1])
                n_aux += len(aux) * nd
                jac = k.jacobian_nonlinear
                if type(k).jacobian_nonlinear is Kernel.jacobian_nonlinear and lin_coef:
                    jac = _minus_linear(k.jacobian_nonlinear, lin_coef)
                with np.errstate(all="ignore"):
                    keys = tuple(key for key in jac(probe, q) if key[0] in eqs)
                if keys:
                    nl_jac.append((jac, k.variables, b.var_idx, q, keys, nd))
                    jr.extend(b.row_idx[epos[e]] for e, _ in keys)
                    jc.extend(b.var_idx[vpos[v]] for _, v in keys)
        dev = sp.coo_matrix((np.concatenate(vals) if vals else np.zeros(0),
                             (np.concatenate(rows) if rows else np.zeros(0, int),
                              np.concatenate(cols) if cols else np.zeros(0, int))),
                            shape=(n, nw)).tocsr()
        L = (self.lin + dev).tocsr()
        L.sum_duplicates()
        self.res_lin = L
        self.res_const = const
        self.nl_blocks = nl_blocks
        self.nl_layout = nl_layout
        self.nl_gather = (np.concatenate([idx.ravel() for _, idx, _ in nl_blocks])
                          if nl_blocks else np.zeros(0, dtype=np.intp)).astype(np.intp)
        ends = np.cumsum([idx.size for _, idx, _ in nl_blocks]).tolist()
        self.nl_stacked = [(res, a, b, idx.shape, q) for (res, idx, q), a, b
                           in zip(nl_blocks, [0] + ends[:-1], ends)]
        # u = [w; auxiliaries of all blocks; 1]: every remainder term is coef·u[a]·u[b]
        def upos(p):
            p = np.concatenate(p).astype(np.int64) if p else np.zeros(0, np.int64)
            return np.where(p >= 0, p, np.where(p == -1, nw + n_aux, nw - 2 - p)).astype(np.intp)
        self.nl_a, self.nl_b = upos(t_a), upos(t_b)
        r = np.concatenate(t_rows) if t_rows else np.zeros(0, dtype=np.int64)
        self.nl_size = r.size
        self.nl_rows = r.astype(np.intp)
        self.nl_coef = np.concatenate(t_coef) if t_coef else np.zeros(0)
        self.n_aux = n_aux
        self.nl_scatter = sp.csr_matrix((np.concatenate(t_coef) if t_coef else np.zeros(0),
                                         (r, np.arange(r.size))), shape=(n, r.size))
        self.nl_one = np.ones(1)
        self.nl_jac = nl_jac
        self.nl_jac_rows = np.concatenate(jr).astype(np.int64) if jr else np.zeros(0, np.int64)
        self.nl_jac_cols = np.concatenate(jc).astype(np.int64) if jc else np.zeros(0, np.int64)

    def _check_split(self, m: "DaeModel") -> None:
        """The split residual equals the full one at a point off the probe (a kernel whose
        ``linear`` or ``residual_nonlinear`` disagrees with its ``residual`` is a bug)."""
        w = np.ones(self.nw) + 0.05 * np.sin(np.arange(self.nw) + 1.0)
        w[m.bus_vi] = 0.1 + 0.05 * np.cos(np.arange(m.bus_vi.size))
        full, split = self.raw_residual_full(w), self.raw_residual(w)
        k = first_mismatch(split, full)
        if k is not None:
            raise AssertionError(f"residual split of {m.names[k]!r} disagrees with the "
                                 f"kernel residual: {split[k]!r} vs {full[k]!r}")
        full, split = self.jacobian_data_full(w), self.jacobian_data(w)
        k = first_mismatch(split, full)
        if k is not None:
            r, c = m.names[self.indices[k]], m.names[self.ucol[k]]
            raise AssertionError(f"Jacobian split: d({r})/d({c}) = {split[k]!r} disagrees "
                                 f"with the kernel Jacobian, {full[k]!r}")

    def raw_residual(self, w: np.ndarray) -> np.ndarray:
        """Right-hand sides R (time-constant form) at ``w`` from the split residual."""
        n, L = self.n, self.res_lin
        if _csr_matvec is not None:
            r = self.res_const.copy()
            _csr_matvec(n, self.nw, L.indptr, L.indices, L.data, w, r)
            if self.nl_size:
                S = self.nl_scatter
                _csr_matvec(n, self.nl_size, S.indptr, S.indices, S.data,
                            self._products(w), r)
        else:  # pragma: no cover
            r = self.res_const.copy()
            r += L @ w
            if self.nl_size:
                r += self.nl_scatter @ self._products(w)
        if self.frozen:
            r[self.frozen_state] = 0.0
            r[self.frozen_alg] = w[self.frozen_alg] - self.frozen_alg_val
        return r

    def _products(self, w: np.ndarray) -> np.ndarray:
        """u[a]·u[b] of every remainder term, u = [w; auxiliaries; 1] (one gather of all
        blocks' variables, one call per block, one product for all terms)."""
        vals = [w]
        g = w[self.nl_gather]
        for fn, a, b, shape, q in self.nl_stacked:
            vals.extend(fn(g[a:b].reshape(shape), q))
        vals.append(self.nl_one)
        u = np.concatenate(vals, axis=None)
        p = u[self.nl_a]
        p *= u[self.nl_b]
        return p

    def raw_residual_full(self, w: np.ndarray) -> np.ndarray:
        """R at ``w`` from the kernels' full residuals (the reference of the split)."""
        vals = []
        for res, _, names, idx, params, _ in self.blocks:
            vals.extend(np.broadcast_to(a, (idx.shape[1],))
                        for a in res(dict(zip(names, w[idx])), params))
        r = np.bincount(self.rows_all, weights=np.concatenate(vals), minlength=self.n) \
            if vals else np.zeros(self.n)
        r += self.lin_c
        r += self.lin @ w
        if self.frozen:
            r[self.frozen_state] = 0.0
            r[self.frozen_alg] = w[self.frozen_alg] - self.frozen_alg_val
        return r

    def jacobian_data(self, w: np.ndarray) -> np.ndarray:
        """``data`` of dF/dw in the pattern (``indices``, ``indptr``): the constant part
        plus the partials of the nonlinear remainders."""
        vals = []
        for jac, names, idx, q, keys, nd in self.nl_jac:
            e = jac(dict(zip(names, w[idx])), q)
            vals.extend(e[k] for k in keys)
        if vals:
            try:   # the usual case: every partial is an array over the block's devices
                v = np.concatenate(vals)
                ok = v.size == self.scale_nl.size
            except ValueError:   # a scalar (or 0-d) partial
                ok = False
            if not ok:
                nds = [nd for *_, keys, nd in self.nl_jac for _ in keys]
                v = np.concatenate([np.broadcast_to(np.asarray(e, dtype=float), (nd,))
                                    for e, nd in zip(vals, nds)])
            v *= self.scale_nl
            d = np.bincount(self.pos_nl, weights=v, minlength=self.nnz)
            d += self.jac_split_const
        else:
            d = self.jac_split_const.copy()
        if self.frozen:
            d[self.frozen_entries] = 0.0
            d[self.frozen_alg_diag] = 1.0
        return d

    def jacobian_data_full(self, w: np.ndarray) -> np.ndarray:
        """``data`` of dF/dw from the kernels' full Jacobians (the reference of the split)."""
        parts = []
        for _, jac, names, idx, params, keys in self.blocks:
            if keys:
                entries = jac(dict(zip(names, w[idx])), params)
                parts.append((entries, keys, idx.shape[1]))
        try:   # the usual case: every partial is an array over the block's devices
            vals = np.concatenate([e[k] for e, keys, _ in parts for k in keys])
            ok = vals.size == self.n_dev
        except ValueError:   # a scalar (or 0-d) partial
            ok = False
        if not ok:
            vals = np.empty(self.n_dev)
            a = 0
            for entries, keys, nd in parts:
                for k in keys:
                    vals[a:a + nd] = entries[k]
                    a += nd
        d = np.bincount(self.pos_dev, weights=vals, minlength=self.nnz)
        d += self.jac_const
        d *= self.scale
        if self.frozen:
            d[self.frozen_entries] = 0.0
            d[self.frozen_alg_diag] = 1.0
        return d


def first_mismatch(got: np.ndarray, ref: np.ndarray, rtol: float = 1e-9) -> int | None:
    """Index of the first entry with |got − ref| > rtol·(1 + |ref|), or None."""
    bad = np.flatnonzero(np.abs(got - ref) > rtol * (1.0 + np.abs(ref)))
    return int(bad[0]) if bad.size else None


def _minus_linear(jac, lin_coef):
    """The partials of a kernel's nonlinear remainder from its full Jacobian (the default
    :meth:`~pssynth.powersys.models.base.Kernel.jacobian_nonlinear` of a kernel with a
    linear part)."""
    def nonlinear(v, q):
        out = dict(jac(v, q))
        for key, c in lin_coef.items():
            if key in out:
                out[key] = out[key] - c
        return out
    return nonlinear


def _probe(variables, nd: int) -> dict[str, np.ndarray]:
    """A point at which constant partials are read (voltages off the real axis)."""
    v = {name: np.ones(nd) for name in variables}
    if "v_im" in v:
        v["v_im"] = np.full(nd, 0.1)
    return v


# ---------------------------------------------------------------------------- assembly
def _network_rows(y: sp.csr_matrix, vr: np.ndarray, vi: np.ndarray, n_eq: int, n_w: int
                  ) -> sp.csr_matrix:
    """Rows −[G −B; B G]·[Vr; Vi] of the bus current balances."""
    coo = y.tocoo()
    G, B = coo.data.real, coo.data.imag
    ri, ci = coo.row, coo.col
    rows = np.concatenate([vr[ri], vr[ri], vi[ri], vi[ri]])
    cols = np.concatenate([vr[ci], vi[ci], vr[ci], vi[ci]])
    vals = np.concatenate([-G, B, -B, -G])
    return sp.coo_matrix((vals, (rows, cols)), shape=(n_eq, n_w)).tocsr()


def _check_devices(case: Case) -> None:
    for g in case.generators:
        if not g.in_service:
            continue
        if g.machine.model == "classical" and g.exciter.model != "none":
            raise CaseDataError(f"generator[{g.name!r}].exciter: a classical machine has a "
                                "constant EMF and takes no exciter; use exciter model 'none'",
                                field=f"generator[{g.name!r}].exciter.model",
                                value=g.exciter.model)


_PREFIX_OF = {"machine": "", "exciter": "exc.", "governor": "gov.", "pss_input": "pss."}


def _device_specs(case: Case, gens: list, controllers: Mapping, pss) -> tuple[list, set]:
    """Step 1, per device family: one spec (family, kernel, generators, parameters) per
    machine, exciter and governor model in use and per PSS input signal other than
    speed (IEEEST). Returns ``(specs, names of the generators with a signal block)``."""
    specs: list[dict[str, Any]] = []   # one per block

    def group(family: str, attr: str, kernels: Mapping[str, Kernel], params_fn) -> None:
        models: dict[str, list] = {}
        for g in gens:
            m = getattr(g, attr).model
            if m != "none":
                models.setdefault(m, []).append(g)
        for m, members in models.items():
            specs.append(dict(family=family, kernel=kernels[m], gens=members,
                              params=params_fn(m, members)))

    group("machine", "machine", mach_mod.KERNELS,
          lambda m, gs: mach_mod.machine_params(m, gs, case.base_mva, case.f_hz))
    group("exciter", "exciter", exc_mod.KERNELS, exc_mod.exciter_params)
    group("governor", "governor", gov_mod.KERNELS, gov_mod.governor_params)
    sig_groups = pss_in.signal_groups(gens, controllers, set(pss or {}))
    for m, members in sig_groups.items():        # IEEEST on a signal other than speed
        specs.append(dict(family="pss_input", kernel=pss_in.KERNELS[m], gens=members,
                          params=pss_in.signal_params(m, members, case.f_hz)))
    sig_gens = {g.name for members in sig_groups.values() for g in members}
    for sp_ in specs:
        if sp_["family"] == "exciter":
            sp_["params"]["has_pss"] = np.array(
                [1.0 if controllers[g.name] is not None else 0.0 for g in sp_["gens"]])
    return specs, sig_gens


def _variables(case: Case, gens: list, specs: list, controllers: Mapping
               ) -> tuple[list, list, list]:
    """Step 2, the variables generator by generator (states then algebraics kept per
    generator; a zero time constant makes a device variable algebraic), then the bus
    voltages. Returns ``(states as (name, 1/T), algebraic names, bus names)``."""
    states: list[tuple[str, float]] = []
    algebs: list[str] = []
    for g in gens:
        for sp_ in specs:
            if g not in sp_["gens"]:
                continue
            pos = sp_["gens"].index(g)
            tc = sp_["kernel"].time_constants(sp_["params"])
            pre = f"{g.name}.{_PREFIX_OF[sp_['family']]}"
            for var in sp_["kernel"].own:
                t = float(np.asarray(tc[var])[pos])
                if t < 0.0:
                    raise CaseDataError(f"{pre}{var}: negative time constant {t}",
                                        field=f"{pre}{var}", value=t)
                if t > 0.0:
                    states.append((pre + var, 1.0 / t))
                else:
                    algebs.append(pre + var)
        ctrl = controllers[g.name]
        if ctrl is not None:
            states.append((f"{g.name}.pss.xw", 1.0))
            states.extend((f"{g.name}.pss.x{k + 1}", 1.0) for k in range(ctrl.order))
            algebs.append(f"{g.name}.pss.vs")
    bus_names = [f"bus{b.number}" for b in case.buses]
    for bn in bus_names:
        algebs += [f"{bn}.vr", f"{bn}.vi"]
    return states, algebs, bus_names


def _index_maps(gens: list, states: list, algebs: list, bus_names: list) -> dict:
    """Step 3, the index maps: ``names`` ([x; y; u]), ``index`` (name -> position),
    ``nx``, ``ny``, ``nu``, ``inv_t`` (1/T per row, 1 on algebraic rows) and the
    positions of the bus voltages ``bus_vr``, ``bus_vi``."""
    inputs = [f"{g.name}.{k}" for g in gens for k in INPUT_KINDS]
    names = tuple([s for s, _ in states] + algebs + inputs)
    index = {nm: k for k, nm in enumerate(names)}
    if len(index) != len(names):
        raise CaseDataError("duplicate variable names (generator names must be unique)",
                            field="generator.name", value=None)
    nx = len(states)
    inv_t = np.ones(nx + len(algebs))
    inv_t[:nx] = [it for _, it in states]
    return dict(names=names, index=index, nx=nx, ny=len(algebs), nu=len(inputs),
                inv_t=inv_t,
                bus_vr=np.array([index[f"{bn}.vr"] for bn in bus_names], dtype=np.int64),
                bus_vi=np.array([index[f"{bn}.vi"] for bn in bus_names], dtype=np.int64))


def _port(g, family: str, name: str, controllers: Mapping) -> str:
    """The variable that feeds port ``name`` of generator ``g``'s ``family`` kernel."""
    b = f"bus{g.bus}"
    if name == "v_re":
        return f"{b}.vr"
    if name == "v_im":
        return f"{b}.vi"
    if family == "pss_input":
        if name != "tm":
            return f"{g.name}.{name}"
        family = "machine"                      # the machine's torque input
    if family == "machine":
        if name == "efd":
            return f"{g.name}.exc.efd" if g.exciter.model != "none" else f"{g.name}.vref"
        if name == "tm":
            if g.governor.model == "none":
                return f"{g.name}.pref"
            return f"{g.name}.gov.{gov_mod.KERNELS[g.governor.model].output}"
        if name == "dtm":
            return f"{g.name}.dtm"
    if family == "exciter":
        if name == "vref":
            return f"{g.name}.vref"
        if name == "vs_pss":
            return f"{g.name}.pss.vs" if controllers[g.name] is not None else f"{g.name}.vs"
        if name == "vs_in":
            return f"{g.name}.vs"
        if name in exc_static.MACHINE_PORTS:       # ESST3A reads its machine
            return f"{g.name}.{name}"
    if family == "governor":
        if name == "omega":
            return f"{g.name}.omega"
        if name == "pref":
            return f"{g.name}.pref"
    raise AssertionError(f"unresolved port {family}.{name}")  # pragma: no cover


def _device_blocks(specs: list, index: dict, controllers: Mapping, lim: tuple
                   ) -> list[Block]:
    """Step 4, the device blocks: each spec's variable and equation rows (own variables,
    then ports; own equations, then the bus current injections). The kernels' limits are
    appended to ``lim`` = (indices, lower, upper)."""
    lim_idx, lim_lo, lim_hi = lim
    blocks: list[Block] = []
    for sp_ in specs:
        k: Kernel = sp_["kernel"]
        fam = sp_["family"]
        pre = [f"{g.name}.{_PREFIX_OF[fam]}" for g in sp_["gens"]]
        var_idx = np.array([[index[p + v] for p in pre] for v in k.own]
                           + [[index[_port(g, fam, v, controllers)] for g in sp_["gens"]]
                              for v in k.ports],
                           dtype=np.int64).reshape(len(k.variables), len(pre))
        ext_rows = {"ir": [index[f"bus{g.bus}.vr"] for g in sp_["gens"]],
                    "ii": [index[f"bus{g.bus}.vi"] for g in sp_["gens"]]}
        row_idx = np.array([[index[p + v] for p in pre] for v in k.own]
                           + [ext_rows[e] for e in k.ext],
                           dtype=np.int64).reshape(len(k.equations), len(pre))
        blocks.append(Block(family=fam, kernel=k, labels=tuple(g.name for g in sp_["gens"]),
                            prefixes=tuple(pre), params=MappingProxyType(dict(sp_["params"])),
                            var_idx=var_idx, row_idx=row_idx))
        for var, (lo, hi) in k.limits(sp_["params"]).items():
            lim_idx.extend(index[p + var] for p in pre)
            lim_lo.extend(np.broadcast_to(lo, (len(pre),)))
            lim_hi.extend(np.broadcast_to(hi, (len(pre),)))
    return blocks


def _load_block(case: Case, index: dict, v0_load) -> Block | None:
    """Step 5, the loads' block (currents at their buses' voltages), or None."""
    loads = [ld for ld in case.loads if ld.in_service]
    if not loads:
        return None
    bidx = case.bus_index
    v0 = np.ones(len(case.buses)) if v0_load is None else np.asarray(v0_load, float)
    lvr = [index[f"bus{ld.bus}.vr"] for ld in loads]
    lvi = [index[f"bus{ld.bus}.vi"] for ld in loads]
    return Block(family="load", kernel=load_mod.KERNEL, labels=tuple(ld.name for ld in loads),
                 prefixes=tuple(f"{ld.name}." for ld in loads),
                 params=MappingProxyType(load_mod.load_params(
                     loads, case.base_mva, v0[[bidx[ld.bus] for ld in loads]])),
                 var_idx=np.array([lvr, lvi], dtype=np.int64),
                 row_idx=np.array([lvr, lvi], dtype=np.int64))


def _pss_rows(gens: list, controllers: Mapping, sig_gens: set, index: dict, n: int,
              n_w: int, lim: tuple):
    """Step 6, the PSS slots: washout and controller states and the output vs as
    constant linear rows. Returns ``(lin_pss (n, n_w) CSR, lin_c)``; the output limits
    are appended to ``lim``."""
    rows, cols, vals = [], [], []
    lin_c = np.zeros(n)

    def put(r: int, c: int, v: float) -> None:
        rows.append(r)
        cols.append(c)
        vals.append(v)

    for g in gens:
        ctrl = controllers[g.name]
        if ctrl is None:
            continue
        iw = index[f"{g.name}.pss.sig" if g.name in sig_gens else f"{g.name}.omega"]
        ixw, ivs = index[f"{g.name}.pss.xw"], index[f"{g.name}.pss.vs"]
        tw = ctrl.tw_s
        put(ixw, iw, 1.0 / tw)
        put(ixw, ixw, -1.0 / tw)
        lin_c[ixw] = -1.0 / tw
        xc = [index[f"{g.name}.pss.x{k + 1}"] for k in range(ctrl.order)]
        for i, ri in enumerate(xc):
            for j, cj in enumerate(xc):
                if ctrl.A[i, j] != 0.0:
                    put(ri, cj, ctrl.A[i, j])
            put(ri, iw, ctrl.B[i, 0])
            put(ri, ixw, -ctrl.B[i, 0])
            lin_c[ri] = -ctrl.B[i, 0]
        put(ivs, ivs, 1.0)
        for j, cj in enumerate(xc):
            put(ivs, cj, -ctrl.C[0, j])
        d = ctrl.D[0, 0]
        put(ivs, iw, -d)
        put(ivs, ixw, d)
        lin_c[ivs] = d
        if np.isfinite(ctrl.vs_min) or np.isfinite(ctrl.vs_max):
            lim[0].append(ivs)
            lim[1].append(ctrl.vs_min)
            lim[2].append(ctrl.vs_max)
    return sp.coo_matrix((vals, (rows, cols)), shape=(n, n_w)).tocsr(), lin_c


def _jacobian_patterns(blocks: list, n_w: int, bus_vi: np.ndarray) -> list[Block]:
    """Step 7, the fixed sparsity pattern of each block's device Jacobian (its keys read
    at a probe point with the voltages off the real axis)."""
    final = []
    probe = np.ones(n_w)
    probe[bus_vi] = 0.1
    for b in blocks:
        keys = tuple(b.kernel.jacobian(b.values(probe), b.params).keys())
        vpos = {v: i for i, v in enumerate(b.kernel.variables)}
        epos = {e: i for i, e in enumerate(b.kernel.equations)}
        jr = np.concatenate([b.row_idx[epos[e]] for e, _ in keys]) if keys else np.zeros(0, int)
        jc = np.concatenate([b.var_idx[vpos[v]] for _, v in keys]) if keys else np.zeros(0, int)
        final.append(replace(b, jac_keys=keys, jac_rows=jr, jac_cols=jc))
    return final


def assemble(case: Case, *, pss: Mapping[str, PssController | None] | None = None,
             v0_load: np.ndarray | None = None) -> DaeModel:
    """Assemble the DAE of ``case`` (parameters not yet initialised).

    Parameters
    ----------
    case : Case
    pss : mapping of generator name to PssController or None, optional
        Overrides the case's PSS slots.
    v0_load : ndarray, optional
        Bus-ordered power-flow voltage magnitudes (the loads' V0); default 1.0.

    Returns
    -------
    DaeModel
        Use :func:`pssynth.powersys.initialize.initialize` to obtain the equilibrium.

    Notes
    -----
    The steps: the device specs per family (:func:`_device_specs`), the variables
    (:func:`_variables`) and index maps (:func:`_index_maps`), the device and load
    blocks (:func:`_device_blocks`, :func:`_load_block`), the PSS slots' and the
    network's constant rows (:func:`_pss_rows`, :func:`_network_rows`) and the
    Jacobian sparsity patterns (:func:`_jacobian_patterns`).
    """
    _check_devices(case)
    controllers = slot_controllers(case, pss)
    gens = [g for g in case.generators if g.in_service]
    specs, sig_gens = _device_specs(case, gens, controllers, pss)
    states, algebs, bus_names = _variables(case, gens, specs, controllers)
    ix = _index_maps(gens, states, algebs, bus_names)
    names, index, bus_vr, bus_vi = ix["names"], ix["index"], ix["bus_vr"], ix["bus_vi"]
    n = ix["nx"] + ix["ny"]
    lim: tuple[list, list, list] = ([], [], [])
    blocks = _device_blocks(specs, index, controllers, lim)
    load = _load_block(case, index, v0_load)
    if load is not None:
        blocks.append(load)
    lin_pss, lin_c = _pss_rows(gens, controllers, sig_gens, index, n, len(names), lim)
    y_net = case.ybus()
    lin_net = _network_rows(y_net, bus_vr, bus_vi, n, len(names))
    final = _jacobian_patterns(blocks, len(names), bus_vi)
    rows_all = np.concatenate([b.row_idx.ravel() for b in final]) if final else np.zeros(0, int)
    order = np.argsort(np.array(lim[0], dtype=np.int64), kind="stable")
    return DaeModel(
        case=case, names=names, nx=ix["nx"], ny=ix["ny"], nu=ix["nu"],
        index=MappingProxyType(index), blocks=tuple(final),
        generators=tuple(g.name for g in gens),
        controllers=MappingProxyType(dict(controllers)), inv_t=ix["inv_t"],
        lin_pss=lin_pss, lin_c=lin_c, y_net=y_net, lin_net=lin_net,
        limit_idx=np.array(lim[0], dtype=np.int64)[order],
        limit_lo=np.array(lim[1], dtype=float)[order],
        limit_hi=np.array(lim[2], dtype=float)[order],
        bus_vr=bus_vr, bus_vi=bus_vi, _rows_all=rows_all.astype(np.int64),
        _lin=(lin_pss + lin_net).tocsr())
