"""One step of the time-domain integrator (:func:`pssynth.powersys.simulation.integrate`).

The implicit trapezoidal rule with Newton on the whole DAE (``docs/models.md``,
"Time-domain integration"), step by step:

- the simplified Newton corrector of  x₁ − x₀ − h/2·(f(z₁) + f₀) = 0,  g(z₁) = 0  with the
  LU of [[I − h/2·fx, −h/2·fy], [gx, gy]] (dense LAPACK getrf up to :data:`DENSE_MAX`
  equations, above it ``scipy.sparse.linalg.splu``), the Jacobian in one sparsity pattern
  per model (:class:`_Pattern`), refreshed when Newton contracts by less than
  :data:`_RHO_REFRESH` (:class:`_Integrator`);
- the predictor: a quartic Lagrange extrapolation of the last accepted points
  (:class:`_History`);
- the step-size control: the local error estimate from the corrector minus the quadratic
  predictor (:func:`_error_estimate`), growth at most :data:`_FAC_MAX` per step;
- the non-windup limits and clamps: crossings, violations and releases between steps;
- the ordinary steps in compiled code (:meth:`_Integrator.advance`,
  :mod:`pssynth.powersys.compiled.stepper`) with the same constants.

:class:`_Stepping` is the step procedure of a run (predictor, Newton, limit splits, step
halving, step control); :class:`pssynth.powersys.simulation._Run`, the driver, holds the
run's state and handles the events.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from pssynth.powersys.dae import DaeModel

_EMPTY = np.zeros(0, dtype=np.int64)


class _NewtonFailure(Exception):
    def __init__(self, residual: np.ndarray):
        super().__init__("newton failed")
        self.residual = residual


#: Newton refreshes the Jacobian (and LU) when the contraction ratio of its updates is
#: worse than this: a refresh costs about two residual evaluations, and a ratio of 0.1
#: already costs an extra iteration at the tolerances in use.
_RHO_REFRESH = 0.1

#: Newton may stop after its first update when that update times the contraction ratio
#: measured in recent steps is below this fraction of the tolerance (at most
#: ``_QUICK_MAX`` steps in a row, so that the ratio is measured again).
_QUICK_KAPPA = 0.3
_QUICK_MAX = 4

#: Order of the Lagrange extrapolation that starts Newton (quartic: one or two iterations
#: per step in smooth phases; measured against orders 2, 3 and 5 on two-area and kundur).
#: The error estimate of the step control keeps the quadratic predictor, whose error
#: constant it is derived from.
_PREDICTOR_ORDER = 4

#: Step control: the largest growth of the step from one step to the next. (Holding the
#: step, and its LU, until the estimate allows 20 % more was measured: with LUs at
#: ~35 µs it saved little and doubled the rejected steps on two-area.)
_FAC_MAX = 2.0

#: Step control: after a step whose Jacobian went stale the next one is linearized at its
#: predictor, and so on while a step needs this many Newton updates even from there.
#: (With steps of tens of ms the Jacobian of an unstable swing changes step by step.)
_STICKY_ITS = 3

#: A step starts from a fresh Jacobian, linearized at its predictor, when the last
#: contraction ratio measured exceeds this (half the in-step refresh threshold): the LU is
#: then renewed before it costs an extra update, and a small measured ratio lets Newton
#: stop after one update more often. (Measured: −22 % Newton iterations on two-area,
#: −12 % on kundur, fixed 5 ms.)
_RHO_PROACTIVE = 0.05


#: NumPy engine: up to this many equations the iteration matrix is factored dense (LAPACK
#: getrf/getrs): for the small systems of stabilizer studies the per-call overhead of
#: SuperLU dominates. (The compiled engine has its own rule, bordered above the same
#: size: :mod:`pssynth.powersys.compiled.lu`.)
DENSE_MAX = 150

try:
    from scipy.linalg.lapack import dgetrf as _getrf, dgetrs as _getrs
except ImportError:  # pragma: no cover
    _getrf = _getrs = None


_max, _abs = np.maximum.reduce, np.abs


class _Pattern:
    """The z = [x; y] block of the Jacobian in a fixed CSC pattern that holds the diagonal."""

    def __init__(self, model, w: np.ndarray) -> None:
        n = model.n
        self.x_scale = None      # (h, the row scale of the iteration matrix at h)
        self.flat = None         # positions in the dense iteration matrix
        plan = getattr(model, "plan", None)
        if plan is not None:
            nz = plan.nnz_z
            self.rows = plan.indices[:nz].astype(np.intp)
            self.cols = plan.ucol[:nz]
            self.indptr = plan.indptr[:n + 1]
            self.diag = plan.diag_pos
            self._data = lambda w_: plan.jacobian_data(w_)[:nz]
            self.data = self._data(w)
            return
        # any model with jacobian(w): a pattern of its own (and of the diagonal)
        J = sp.coo_matrix(sp.csc_matrix(model.jacobian(w))[:, :n])
        d = np.arange(n)
        key = np.concatenate([J.col.astype(np.int64) * n + J.row, d * n + d])
        uniq, inv = np.unique(key, return_inverse=True)
        self.rows = (uniq % n).astype(np.intp)
        self.cols = (uniq // n).astype(np.intp)
        self.indptr = np.searchsorted(self.cols, np.arange(n + 1)).astype(np.int32)
        self.diag = inv[J.nnz:]
        self.data = np.bincount(inv[:J.nnz], weights=J.data, minlength=uniq.size)
        self._data = None

    def update(self, model, w: np.ndarray) -> "_Pattern":
        if self._data is None:
            return _Pattern(model, w)
        self.data = self._data(w)
        return self


class _Integrator:
    """Mutable working state of one simulation (never leaves :func:`simulate`)."""

    def __init__(self, model: DaeModel, w0: np.ndarray, *, tol: float, max_newton: int,
                 compiled: bool = False):
        self.n, self.nx = model.n, model.nx
        self.dense = self.n <= DENSE_MAX and _getrf is not None
        self.use_compiled = compiled
        self.model = model
        self.w = np.array(w0, dtype=float)
        self.tol = tol
        self.max_newton = max_newton
        self.flags = np.zeros(len(model.limit_idx), dtype=np.int8)
        self.lim_state = model.limit_idx < model.nx
        # motion of a limited variable: its derivative (state) or −its residual (algebraic)
        self.lim_sign = np.where(self.lim_state, 1.0, -1.0)
        self.jac: _Pattern | None = None
        self.jac_model = None
        self.lu = None
        self.lu_h: float | None = None
        self.fresh = False
        self.refreshed_in_step = False
        self.rho_last: float | None = None   # last contraction ratio measured with an LU
        self.quick = 0                        # steps accepted after one update since
        self.stats = dict(steps=0, rejected_steps=0, newton_iterations=0, factorizations=0,
                          jacobian_evaluations=0, limit_switches=0, event_continuations=0)
        self._row_key = None
        self._flags_changed()

    @property
    def model(self):
        return self._model

    @model.setter
    def model(self, m) -> None:
        """The model in use; with the compiled engine, its compiled plan (None when a
        kernel has no compiled twin: that model runs on NumPy)."""
        self._model = m
        self.cp = None
        if self.use_compiled:
            from pssynth.powersys.compiled import lu, stepper
            from pssynth.powersys.compiled.plan import Workspace, compiled_plan
            cp = compiled_plan(m)
            if cp is not None:
                self.cp, self.ws, self.stepper, self.clu = cp, Workspace(cp), stepper, lu

    def _rows_of(self, h: float):
        """(raw residual function, row scale, 1/T) for the Newton residual at step ``h``:
        with R = raw(w), the step residual is R·[−h/2·(1/T)_x; (1/T)_y] + [z_x − c; 0],
        and F = R·(1/T) (cached per model and step)."""
        m = self.model
        if self._row_key is None or self._row_key[0] is not m or self._row_key[1] != h:
            plan = getattr(m, "plan", None)
            inv_t = getattr(m, "inv_t", None)
            if self.cp is not None:
                raw, inv_t = self.ws.raw_residual, np.asarray(inv_t, dtype=float)
            elif plan is not None and inv_t is not None:
                raw, inv_t = plan.raw_residual, np.asarray(inv_t, dtype=float)
            else:   # any model with residual(w)
                raw, inv_t = m.residual, np.ones(self.n)
            sc = inv_t.copy()
            sc[:self.nx] *= -0.5 * h
            self._rows = (raw, sc, inv_t)
            self._row_key = (m, h)          # (the model itself: an id could be reused)
        return self._rows

    def _flags_changed(self) -> None:
        """Cache what depends on the limit flags (they change rarely)."""
        m = self.model
        on = self.flags != 0
        self.any_clamped = bool(np.any(on))
        self.clamp_rows = m.limit_idx[on]
        self.clamp_vals = np.where(self.flags[on] > 0, m.limit_hi[on], m.limit_lo[on])
        self.clamp_state_rows = self.clamp_rows[self.clamp_rows < self.nx]
        self.hi_eff = np.where(on, np.inf, m.limit_hi + 1e-8)
        self.lo_eff = np.where(on, -np.inf, m.limit_lo - 1e-8)
        self.clamp_mask = np.zeros(self.n, dtype=np.bool_)
        self.clamp_mask[self.clamp_rows] = True
        self.lu_h = None
        self.rho_last = None

    # ------------------------------------------------------------------ linear algebra
    def F(self, z: np.ndarray) -> np.ndarray:
        self.w[:self.n] = z
        return self.model.residual(self.w)

    def refresh(self, z: np.ndarray, h: float) -> None:
        self.w[:self.n] = z
        if self.cp is not None:
            if self.jac_model is not self.model:
                self.jd = np.zeros(self.cp.nnz_z)
                self.lu = self.clu.lu_work(self.model, self.cp)
                self.jac, self.jac_model = None, self.model
            self.ws.jacobian_z(self.w, self.jd)
        elif self.jac is None or self.jac_model is not self.model:
            self.jac = _Pattern(self.model, self.w)
            self.jac_model = self.model
            self.rho_last = None
        else:
            self.jac = self.jac.update(self.model, self.w)
        self.stats["jacobian_evaluations"] += 1
        self.rho_last = None                  # to be measured with the new LU
        self.fresh = True
        self.factor(h)

    def factor(self, h: float) -> None:
        """LU of [[I − h/2·fx, −h/2·fy], [gx, gy]] (clamped rows: z = bound)."""
        n, nx = self.n, self.nx
        if self.lu_h is None or h <= 0.5 * self.lu_h or h >= 2.0 * self.lu_h:
            self.rho_last = None          # a contraction measured for another matrix
        if self.cp is not None:
            lu = self.lu
            if lu.lay.nb == 0:      # dense: the arrays singly (a cheaper call from here)
                lu.mode[0] = self.clu.MODE_DENSE
                ok = self.clu.factor_dense(self.cp, lu.a, lu.piv, lu.info, self.jd, float(h),
                                           self.clamp_mask)
            else:
                ok = self.clu.factor(self.cp, lu, self.jd, float(h), self.clamp_mask)
            if not ok:
                raise _NewtonFailure(np.full(n, np.nan))      # exactly singular
            self.lu_h = h
            self.stats["factorizations"] += 1
            return
        J = self.jac
        rows = J.rows
        if J.x_scale is None or J.x_scale[0] != h:
            J.x_scale = (h, np.where(rows < nx, -0.5 * h, 1.0))
        data = J.data * J.x_scale[1]
        data[J.diag[:nx]] += 1.0
        if self.clamp_rows.size:
            data[np.isin(rows, self.clamp_rows)] = 0.0
            data[J.diag[self.clamp_rows]] = 1.0
        if self.dense:
            if J.flat is None:   # positions in the column-major dense matrix
                J.flat = rows + J.cols * n
            A = np.zeros(n * n)
            A[J.flat] = data
            lu, piv, info = _getrf(A.reshape((n, n), order="F"), overwrite_a=True)
            if info > 0 or not np.isfinite(lu.diagonal()).all():   # exactly singular
                raise _NewtonFailure(np.full(n, np.nan))
            self.lu = (lu, piv)
        else:
            M = sp.csc_matrix((data, rows, J.indptr), shape=(n, n))
            try:
                self.lu = splu(M)
            except RuntimeError as exc:  # exactly singular
                raise _NewtonFailure(np.full(n, np.nan)) from exc
        self.lu_h = h
        self.stats["factorizations"] += 1

    def solve(self, r: np.ndarray) -> np.ndarray:
        if self.cp is not None:
            x = np.array(r, dtype=float)
            lu = self.lu
            if lu.mode[0] == self.clu.MODE_DENSE:
                self.clu.solve_dense(lu.a, lu.piv, x)
            else:
                self.clu.solve(lu, x)
            return x
        if self.dense:
            return _getrs(self.lu[0], self.lu[1], r)[0]
        return self.lu.solve(r)

    def clamp_values(self) -> tuple[np.ndarray, np.ndarray]:
        return self.clamp_rows, self.clamp_vals

    # ------------------------------------------------------------------ one step
    def newton(self, z: np.ndarray, x0: np.ndarray, f0: np.ndarray, h: float,
               max_it: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        if self.lu is None or self.lu_h is None or abs(self.lu_h - h) > 1e-9 * h:
            self.factor(h)
        rows, vals = self.clamp_rows, self.clamp_vals
        clamped = rows.size > 0
        nx, n = self.nx, self.n
        c = x0 + (0.5 * h) * f0
        prev = math.inf
        z = z.copy()
        zx = z[:nx]
        R = None
        tol = self.tol
        w = self.w
        raw, sc, inv_t = self._rows_of(h)
        stats = self.stats
        dense = self.dense
        solve = self.solve if self.cp is not None else None
        for it in range(max_it or self.max_newton):
            w[:n] = z
            F0 = raw(w)
            R = F0 * sc                      # R_x = z_x − x0 − h/2·(F_x + f0)
            Rx = R[:nx]
            Rx += zx
            Rx -= c
            if clamped:
                R[rows] = z[rows] - vals
            if solve is not None:
                dz = solve(R)
            else:
                dz = _getrs(self.lu[0], self.lu[1], R)[0] if dense else self.lu.solve(R)
            stats["newton_iterations"] += 1
            nrm = float(_max(_abs(dz)))
            if not nrm < math.inf:          # inf or nan
                raise _NewtonFailure(R)
            z -= dz
            # converged: the update, or the remaining error it implies under linear
            # convergence with ratio rho (rho/(1 − rho)·|dz|), is below the tolerance;
            # rho compares updates made with the same LU (none yet: prev is inf)
            rho = nrm / prev
            if rho > 0.0:
                self.rho_last, self.quick = rho, 0
            if nrm < tol or (nrm < 10.0 * tol and 0.0 < rho < 0.1):
                F0 *= inv_t
                return z, F0
            if (rho == 0.0 and self.rho_last is not None and self.quick < _QUICK_MAX
                    and max(self.rho_last, 0.01) * nrm < _QUICK_KAPPA * tol):
                # first update: the error left after it, at the contraction measured in
                # recent steps (as DASSL and RADAU5 do), is well below the tolerance
                self.quick += 1
                F0 *= inv_t
                return z, F0
            prev = nrm
            if rho > _RHO_REFRESH or it >= 4:
                if not self.fresh:
                    self.refresh(z, h)
                    self.refreshed_in_step = True
                    prev = math.inf
                elif rho > 2.0:
                    raise _NewtonFailure(R)
        raise _NewtonFailure(R if R is not None else np.full(self.n, np.nan))

    def advance(self, hist: "_History", z: np.ndarray, f: np.ndarray, t: float, h: float,
                t_stop: float, cap: int, control: tuple | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, bool]:
        """Ordinary steps in compiled code (:func:`.compiled.stepper.advance`) from the
        accepted point (t, z, f) with the step ``h`` until a step that is not ordinary,
        the time ``t_stop`` or ``cap`` steps; ``control`` = (atol, rtol, h_min, h_max)
        for step control, None for a fixed step. Returns (times, z rows, z, f, next step,
        whether the next step is Python's); the history, the limit motions and the Newton
        state are updated."""
        S = self.stepper
        fs = np.array([-1.0 if self.lu_h is None else self.lu_h,
                       -1.0 if self.rho_last is None else self.rho_last, hist.h, h])
        st = np.zeros(S.N_ST, dtype=np.int64)
        st[S.I_QUICK], st[S.I_FRESH] = self.quick, int(self.fresh)
        st[S.I_REFRESHED] = int(self.refreshed_in_step)
        st[S.I_HIST_K], st[S.I_HIST_EQ] = hist.k, hist.n_equal
        arrays = S.Arrays(w=self.w, z=np.array(z, dtype=float), f=np.array(f, dtype=float),
                          d_last=self.d_last, u=self.ws.u, dp=self.ws.dp, jd=self.jd,
                          hist_t=hist.T, hist_z=hist.Z, weights=hist.uniform_w, fs=fs, st=st,
                          out_t=np.empty(cap), out_z=np.empty((cap, self.n)))
        count, reason = S.advance(self.cp, self.lu, self._limits(S), self._options(S, control),
                                  arrays, float(t), float(h), float(t_stop))
        z, f, out_t, out_z = arrays.z, arrays.f, arrays.out_t, arrays.out_z
        self.lu_h = None if fs[S.F_LU_H] < 0 else float(fs[S.F_LU_H])
        self.rho_last = None if fs[S.F_RHO_LAST] < 0 else float(fs[S.F_RHO_LAST])
        hist.h = float(fs[S.F_HIST_H])
        self.quick, self.fresh = int(st[S.I_QUICK]), bool(st[S.I_FRESH])
        self.refreshed_in_step = bool(st[S.I_REFRESHED])
        hist.k, hist.n_equal = int(st[S.I_HIST_K]), int(st[S.I_HIST_EQ])
        for key, i in (("steps", S.I_STEPS), ("newton_iterations", S.I_NEWTON),
                       ("factorizations", S.I_FACT), ("jacobian_evaluations", S.I_JAC),
                       ("rejected_steps", S.I_REJ)):
            self.stats[key] += int(st[i])
        self.stats["compiled_steps"] = self.stats.get("compiled_steps", 0) + int(count)
        return out_t[:count], out_z[:count], z, f, float(fs[S.F_H]), reason != S.STOP_COUNT

    def _limits(self, S):
        """The limits in force, for the compiled stepper."""
        return S.Limits(idx=self.model.limit_idx, hi_eff=self.hi_eff, lo_eff=self.lo_eff,
                        sign=self.lim_sign, flags=self.flags,
                        any_clamped=bool(self.any_clamped), clamp_rows=self.clamp_rows,
                        clamp_vals=self.clamp_vals, clamp_state_rows=self.clamp_state_rows,
                        clamp_mask=self.clamp_mask)

    def _options(self, S, control: tuple | None):
        """The integrator's constants and tolerances, for the compiled stepper."""
        atol, rtol, h_min, h_max = (float(v) for v in (control or (0.0, 0.0, 0.0, 0.0)))
        return S.Options(tol=float(self.tol), max_it=int(self.max_newton),
                         rho_refresh=_RHO_REFRESH, rho_proactive=_RHO_PROACTIVE,
                         quick_max=_QUICK_MAX, quick_kappa=_QUICK_KAPPA,
                         step_control=control is not None, atol=atol, rtol=rtol, h_min=h_min,
                         h_max=h_max, fac_max=float(_FAC_MAX), sticky_its=int(_STICKY_ITS),
                         order=int(_PREDICTOR_ORDER))

    def crossing(self, z0: np.ndarray, z1: np.ndarray) -> float | None:
        """Fraction of the step at which the first free limited variable leaves its range
        (linear interpolation), or None when none does."""
        if not self.flags.size:
            return None
        idx = self.model.limit_idx
        v1 = z1[idx]
        over = v1 > self.hi_eff
        under = v1 < self.lo_eff
        if not (over | under).any():
            return None
        v0 = z0[idx]
        lim = np.where(over, self.model.limit_hi, self.model.limit_lo)
        m = over | under
        dv = v1[m] - v0[m]
        with np.errstate(divide="ignore", invalid="ignore"):
            th = np.where(dv != 0.0, (lim[m] - v0[m]) / dv, 0.0)
        return float(np.clip(np.min(th), 0.0, 1.0))

    def limit_violations(self, z: np.ndarray) -> bool:
        """Clamp limited variables that left their range; True if any was clamped."""
        if not self.flags.size:
            return False
        v = z[self.model.limit_idx]
        over = v > self.hi_eff
        under = v < self.lo_eff
        if over.any() or under.any():
            self.flags[over] = 1
            self.flags[under] = -1
            self.stats["limit_switches"] += int(np.sum(over) + np.sum(under))
            self._flags_changed()
            return True
        return False

    def release_candidates(self, F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mask of clamped variables whose unconstrained motion points inside, motion)."""
        d = self.motion(F)
        return ((self.flags > 0) & (d < 0)) | ((self.flags < 0) & (d > 0)), d

    def motion(self, F: np.ndarray) -> np.ndarray:
        """Unconstrained motion of the limited variables (derivative, or −residual)."""
        return F[self.model.limit_idx] * self.lim_sign

    def limit_releases(self, F: np.ndarray, force: np.ndarray | None = None) -> np.ndarray:
        """Release clamped variables whose unconstrained motion points inside (and the
        limit entries ``force``)."""
        if not self.any_clamped:
            return _EMPTY
        m = self.model
        rel, _ = self.release_candidates(F)
        if force is not None:
            rel[force] = self.flags[force] != 0
        if np.any(rel):
            self.flags[rel] = 0
            self.stats["limit_switches"] += int(np.sum(rel))
            self._flags_changed()
        return m.limit_idx[rel]

    def derivative(self, F: np.ndarray) -> np.ndarray:
        f = F[:self.nx].copy()
        f[self.clamp_state_rows] = 0.0
        return f


#: Steps per call of the compiled stepper (one progress report each).
_CHUNK = 400


class _History:
    """The last few accepted points (times and z rows), for extrapolation.

    With equal steps (the usual case with a fixed step) the Lagrange weights of an
    extrapolation one step ahead are the same at every step (1, −5, 10, −10, 5 for the
    quartic): they are computed once per number of points and reused.
    """

    def __init__(self, t: float, z: np.ndarray, size: int) -> None:
        self.Z = np.empty((size, z.size))
        self.T = np.empty(size)   # times of the rows of Z (the first k of them)
        self.size = size
        # row m: the weights of an extrapolation one step ahead through m equally spaced
        # points (row 1: [1]); also the compiled stepper's table
        self.uniform_w = np.zeros((size + 1, size))
        for m in range(1, size + 1):
            self.uniform_w[m, :m] = self._weights(range(m), float(m))
        self.reset(t, z)

    def reset(self, t: float, z: np.ndarray) -> None:
        self.T[0] = t
        self.Z[0] = z
        self.k = 1
        self.h = 0.0          # the last spacing
        self.n_equal = 0      # how many of the last spacings equal it

    @property
    def t(self) -> list[float]:
        return self.T[:self.k].tolist()

    def __len__(self) -> int:
        return self.k

    def push(self, t: float, z: np.ndarray) -> None:
        k = self.k
        d = t - self.T[k - 1]
        if abs(d - self.h) <= 1e-9 * d:
            self.n_equal += 1
        else:
            self.h, self.n_equal = d, 1
        if k == self.size:
            self.Z[:-1] = self.Z[1:]
            self.T[:-1] = self.T[1:]
            k -= 1
        self.Z[k] = z
        self.T[k] = t
        self.k = k + 1

    @staticmethod
    def _weights(ts, t1: float) -> np.ndarray:
        wts = np.empty(len(ts))
        for i, ti in enumerate(ts):
            li = 1.0
            for j, tj in enumerate(ts):
                if j != i:
                    li *= (t1 - tj) / (ti - tj)
            wts[i] = li
        return wts

    def predict(self, t1: float, order: int) -> np.ndarray:
        """Lagrange extrapolation through the last (up to ``order + 1``) points."""
        k = self.k
        m = min(order + 1, k)
        h = self.h
        if m >= 2 and self.n_equal >= m - 1 and abs(t1 - self.T[k - 1] - h) <= 1e-9 * h:
            wts = self.uniform_w[m, :m]
        else:
            wts = self._weights(self.T[k - m:k].tolist(), t1)
        return wts @ self.Z[k - m:k]


def _error_estimate(hist: _History, t1: float, z1: np.ndarray, nx: int, atol: float,
                    rtol: float) -> float:
    """Local error of the trapezoidal step to ``t1`` relative to atol + rtol·|x| (max norm).

    The corrector minus the quadratic predictor through the last three points is
    x⁽³⁾·(h³/12 + Π/6) with Π = ∏(t1 − tᵢ); the trapezoidal local error is x⁽³⁾·h³/12,
    so it is (corrector − predictor)·h³/(h³ + 2Π) (1/13 for equal steps).
    """
    ta, tb, tc = hist.t[-3:]
    h = t1 - tc
    prod = (t1 - ta) * (t1 - tb) * h
    c = h ** 3 / (h ** 3 + 2.0 * prod)
    z_q = hist.predict(t1, 2)
    scale = atol + rtol * np.abs(z1[:nx])
    return float((np.abs(z1[:nx] - z_q[:nx]) / scale).max()) * c


class _Stepping:
    """The step procedure of a run, mixed into :class:`pssynth.powersys.simulation._Run`,
    which holds the state it works on (``integ``, ``hist``, ``t``, ``z``, ``f``, ``h``,
    ``h_min``, ``h_max``, ``atol``, ``rtol``, ``step_control``, ``t_resume``, ``ts``,
    ``zs``, ``progress``) and reports a failure (``fail``)."""

    # ------------------------------------------------------------------ steps
    def _compiled_steps(self, t_next_event: float) -> None:
        """Ordinary steps in compiled code up to the next event (the Python step takes
        the others)."""
        t_b, z_b, z_new, f_new, self.h, self.python_next = self.integ.advance(
            self.hist, self.z, self.f, self.t, self.h, min(t_next_event, self.t_end_s),
            _CHUNK, (self.atol, self.rtol, self.h_min, self.h_max)
            if self.step_control else None)
        if t_b.size:
            self.ts.extend(t_b.tolist())
            self.zs.extend(z_b)
            self.z, self.f, self.t = z_new, f_new, float(t_b[-1])
            if self.progress is not None:
                self.progress(self.t)

    def _python_step(self, t_next_event: float) -> None:
        """One step: predictor, Newton, limit crossings and releases, step control."""
        integ, t, nx = self.integ, self.t, self.nx
        t1 = t + self.h
        if self.t_resume is not None:
            t1, self.t_resume = self.t_resume, None
        if t1 > t_next_event - 1e-9:
            t1 = t_next_event
        if t1 > self.t_end_s - 1e-9:
            t1 = self.t_end_s
        hk = t1 - t
        integ.fresh = False
        proactive = (self.step_control and integ.refreshed_in_step) or (
            integ.rho_last is not None and integ.rho_last > _RHO_PROACTIVE)
        z_pred = self.hist.predict(t1, _PREDICTOR_ORDER)
        if proactive:
            # the Jacobian is going stale (or, with step control, went stale within the
            # last step): linearize at the predictor now rather than after slow updates
            integ.refresh(z_pred, hk)
        integ.refreshed_in_step = False
        its0 = integ.stats["newton_iterations"]
        switches = integ.stats["limit_switches"]
        z1, F1, hk, t1, force = self._solve_step(t1, hk, z_pred, switches)
        z = self.z
        f1 = 2.0 / hk * (z1[:nx] - z[:nx]) - self.f
        if integ.any_clamped:
            released = integ.limit_releases(F1, force)
            f1[integ.clamp_state_rows] = 0.0
            rel = released[released < nx]
            f1[rel] = F1[rel]
        self.z, self.f, self.t = z1, f1, t1
        if integ.flags.size:
            integ.d_last = integ.motion(F1)
        if proactive and integ.stats["newton_iterations"] - its0 >= _STICKY_ITS:
            # even from a fresh linearization Newton needed several updates: go on
            # linearizing at the predictor
            integ.refreshed_in_step = True
        integ.stats["steps"] += 1
        self.ts.append(t1)
        self.zs.append(z1)     # z1 is Newton's own array, never written to afterwards
        if integ.stats["limit_switches"] != switches:
            # a limit was hit or left: the trajectory has a kink here, so extrapolation
            # (predictor and error estimate) starts afresh, as after an event
            self.hist.reset(t1, z1)
        else:
            self.hist.push(t1, z1)
        if self.progress is not None:
            self.progress(t1)

    def _solve_step(self, t1: float, hk: float, z_pred: np.ndarray, switches: int):
        """Newton on the step to ``t1``, shortened to a limit crossing or release, halved
        on a Newton failure, judged by the error estimate with step control.

        Returns
        -------
        (z1, F1, hk, t1, force)
            The new point, its residual, the step taken, its end, and the clamped
            variables forced to leave their limits (or None).
        """
        integ, hist, t, z, f = self.integ, self.hist, self.t, self.z, self.f
        rejected = False
        halvings = 0
        split = False
        force = None
        t_pred = t1
        while True:
            if t1 != t_pred:
                z_pred, t_pred = hist.predict(t1, _PREDICTOR_ORDER), t1
            try:
                for _pass in range(4):
                    z1, F1 = integ.newton(z_pred, z[:self.nx], f, hk)
                    theta = integ.crossing(z, z1)
                    if theta is None:
                        break
                    if not split and 0.01 < theta < 0.99:
                        # end the step where the first limit is crossed (linear
                        # interpolation), clamp from there: O(h²) instead of O(h) timing
                        split = True
                        self.t_resume = t1
                        hk *= theta
                        t1 = t + hk
                        z_pred, t_pred = hist.predict(t1, _PREDICTOR_ORDER), t1
                        continue
                    integ.limit_violations(z1)
                    continue
                if integ.any_clamped and not split:
                    rel, d1 = integ.release_candidates(F1)
                    if rel.any():
                        d0 = integ.d_last[rel]
                        with np.errstate(divide="ignore", invalid="ignore"):
                            th = np.where(d0 != d1[rel], d0 / (d0 - d1[rel]), 1.0)
                        theta = float(np.clip(np.min(th), 0.0, 1.0))
                        if 0.01 < theta < 0.99:
                            # end the step where the clamped motion turns inward
                            split = True
                            self.t_resume = t1
                            hk *= theta
                            t1 = t + hk
                            force = np.flatnonzero(rel)[th <= theta + 0.05]
                            continue
            except _NewtonFailure as exc:
                if not integ.fresh:
                    integ.refresh(z_pred, hk)
                    continue
                halvings += 1
                integ.stats["rejected_steps"] += 1
                if halvings > 6 or hk / 2 < self.h_min / 4:
                    raise self.fail(t1, exc.residual, "Newton did not converge") from None
                hk *= 0.5
                t1 = t + hk
                integ.refresh(z, hk)
                continue
            # (a step in which a limit was hit or left has a kink that no step size
            # smooths: it is not judged by the error estimate, and history restarts)
            if self.step_control and len(hist) >= 3 \
                    and integ.stats["limit_switches"] == switches:
                est = _error_estimate(hist, t1, z1, self.nx, self.atol, self.rtol)
                if est > 1.0 and hk > self.h_min:
                    integ.stats["rejected_steps"] += 1
                    rejected = True
                    hk = max(self.h_min, hk * max(0.2, 0.9 * est ** (-1.0 / 3.0)))
                    t1 = t + hk
                    continue
                # no growth right after a rejection (it would be rejected again)
                fac_max = 1.0 if rejected else _FAC_MAX
                fac = fac_max if est == 0 else min(fac_max,
                                                   max(0.5, 0.9 * est ** (-1.0 / 3.0)))
                self.h = min(self.h_max, max(self.h_min, hk * fac))
            return z1, F1, hk, t1, force
