"""Time-domain simulation: implicit trapezoidal rule with Newton on the whole DAE.

The method of PSS/E- and PSD-class tools (``docs/models.md``, "Time-domain integration"):

- each step solves  x₁ − x₀ − h/2·(f(z₁) + f₀) = 0,  g(z₁) = 0  for z₁ = [x₁; y₁] by
  a simplified Newton iteration with the LU of [[I − h/2·fx, −h/2·fy], [gx, gy]]
  (LAPACK getrf for up to :data:`DENSE_MAX` equations, above it ``scipy.sparse.linalg.splu``
  in the NumPy engine and a bordered block LU with a Schur complement on the network in
  the compiled one, :mod:`pssynth.powersys.compiled.lu`), reused from step to step while Newton contracts by 10 or better per update
  and refreshed when it does not; the Jacobian keeps one sparsity pattern per model, its
  constant part is assembled once and a refresh recomputes only the partials of the
  nonlinear terms (:class:`~pssynth.powersys.dae.DaeModel`'s plan). Newton starts from a quartic extrapolation of the last
  accepted points and stops when the update, or the error the contraction measured in
  recent steps implies, is below ``newton_tol``;
- fixed step by default (5 ms); optional step control from the difference between a
  quadratic predictor and the corrector (a local error estimate of the trapezoidal rule,
  with the error constant of the actual step sequence); the step grows at most 2× per
  step and not right after a rejection; steps in which a limit is hit or left are not
  judged by it (the kink is no truncation error);
- events at exact times: the integrator steps to the event, applies it, re-solves the
  algebraic variables with the states fixed (Newton on g with gy), and goes on;
- non-windup limits and output clamps: a limited variable that crosses its bound is
  held at the bound (its equation replaced by z = bound, the step repeated) and released
  when its unconstrained derivative points back inside; the status changes only between
  steps, so limits cannot chatter inside a Newton iteration;
- the ordinary steps (no event, no limit hit or release, Newton converging) run in
  compiled code (:mod:`pssynth.powersys.compiled`, ``engine="auto"``) with the same
  predictor, Newton iteration, refresh policy and step control; everything else is done
  here, and ``engine="numpy"`` runs every step here;
- a Newton failure (after a Jacobian refresh and step halving) raises
  :class:`~pssynth.errors.ConvergenceError` naming the time, the equation and the device
  with the largest mismatch; its ``partial`` is the trajectory up to the failure.
"""

from __future__ import annotations

import math
import time as _time
import warnings
import dataclasses
from dataclasses import dataclass
from typing import Callable, Iterable, Mapping

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from pssynth.errors import CaseDataError, ConvergenceError, OptionError, PssynthWarning
from pssynth.powersys import compiled as _compiled
from pssynth.powersys.case import Case
from pssynth.powersys.dae import DaeModel
from pssynth.powersys.events import STARTING_ACTIONS, Action, NetworkState, expand
from pssynth.powersys.initialize import initialize
from pssynth.powersys.models import machine as mach_mod
from pssynth.powersys.models.pss import PssController
from pssynth.powersys.powerflow import PowerFlowResult
from pssynth.powersys.trajectory import SYNC_LIMIT_DEG, Trajectory, synchronism


_EMPTY = np.zeros(0, dtype=np.int64)

#: Longest simulated time accepted (s): one hour, far beyond an electromechanical study.
MAX_T_END_S = 3600.0
#: Smallest integration step accepted (s).
MIN_STEP_S = 1e-5
#: Most integration steps (stored samples) of one run, checked before it starts: about
#: 250 MB of trajectory for the two-area case.
MAX_STEPS = 200_000


def check_run_bounds(t_end_s, step_s, *, names: tuple[str, str] = ("t_end_s", "step_s"),
                     where: str = "simulate") -> int:
    """Check a run's length and step before it starts; return its number of steps.

    Parameters
    ----------
    t_end_s, step_s : float
        End time and integration step (s).
    names : tuple of str
        How the two are called in messages (e.g. ``("--t-end", "--step")`` in the CLI).
    where : str
        Prefix of the messages.

    Returns
    -------
    int
        ``ceil(t_end_s / step_s)``, at most :data:`MAX_STEPS`.

    Raises
    ------
    CaseDataError
        A value that is not a positive finite number, ``t_end_s`` above
        :data:`MAX_T_END_S`, ``step_s`` below :data:`MIN_STEP_S` or above ``t_end_s``, or
        more than :data:`MAX_STEPS` steps.
    """
    n_t, n_h = names
    for nm, val in ((n_t, t_end_s), (n_h, step_s)):
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val) \
                or val <= 0:
            raise OptionError(f"{where}: {nm}: expected a positive number of seconds, got "
                              f"{val!r}", field=nm, value=val)
    if t_end_s > MAX_T_END_S:
        raise OptionError(f"{where}: {n_t}: expected at most {MAX_T_END_S:g} s, got "
                          f"{t_end_s:g} s; an electromechanical study needs seconds to "
                          f"minutes (e.g. 30)", field=n_t, value=t_end_s)
    if step_s < MIN_STEP_S:
        raise OptionError(f"{where}: {n_h}: expected at least {MIN_STEP_S:g} s, got "
                          f"{step_s:g} s; the default 0.005 s resolves the "
                          "electromechanical dynamics", field=n_h, value=step_s)
    if step_s > t_end_s:
        raise OptionError(f"{where}: {n_h} = {step_s:g} s exceeds {n_t} = {t_end_s:g} s; "
                          f"give a step below the end time", field=n_h, value=step_s)
    steps = math.ceil(t_end_s / step_s - 1e-9)
    if steps > MAX_STEPS:
        raise OptionError(f"{where}: {n_t} = {t_end_s:g} s with {n_h} = {step_s:g} s is "
                          f"{steps} steps, more than the limit of {MAX_STEPS}; shorten "
                          f"{n_t} or take a larger {n_h} (at least "
                          f"{t_end_s / MAX_STEPS:.3g} s)", field=n_h, value=step_s)
    return steps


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


def _choose_engine(engine: str, model) -> bool:
    """Whether the compiled engine runs (see :func:`integrate`)."""
    if engine not in _compiled.ENGINES:
        raise OptionError(f"simulate: engine must be one of {list(_compiled.ENGINES)}, got "
                          f"{engine!r}", field="engine", value=engine)
    if engine == "numpy":
        return False
    why = None
    if not _compiled.available():
        why = f"numba does not import ({_compiled.NUMBA_ERROR}); reinstall pssynth"
    elif getattr(model, "plan", None) is None:
        why = "the model has no evaluation plan (not an assembled DaeModel)"
    else:
        from pssynth.powersys.compiled.plan import compiled_plan
        if compiled_plan(model) is None:
            kinds = sorted({b.kernel.model for b in model.blocks})
            why = (f"a kernel among {kinds} has a nonlinear remainder but no compiled twin "
                   "(pssynth.powersys.compiled.twins.TWINS)")
    if why is None:
        return True
    if engine == "compiled":
        raise OptionError(f"simulate: engine 'compiled' cannot run: {why}; use "
                          "engine='auto' or 'numpy'", field="engine", value=engine)
    return False


def _continuation_from_impedance_loads(integ: _Integrator, model, z: np.ndarray,
                                       max_it: int
                                       ) -> tuple[np.ndarray | None, float, str | None]:
    """The algebraic variables after an event, by continuation in the load characteristic.

    Used when Newton from the point before the event fails: with the states fixed, the
    network equations with constant-impedance loads (their admittance at that point) are
    nearly linear and solve from anywhere; the loads are then blended into their own
    characteristic in steps of ``lam`` (halved on failure), each solved from the last.
    This follows the solution connected to the impedance loads, e.g. the low-voltage
    solution of a bolted fault that constant-power loads (above their threshold) hide
    behind a fold of the characteristic.

    Returns
    -------
    z, lam, fold : ndarray or None, float, str or None
        The solution (None when the continuation does not reach ``lam = 1``, or the model
        has no loads to blend), the last ``lam`` solved (−1: not even the impedance
        loads) and, when it stopped short, the description of a nearly singular network
        Jacobian at the last solution (a fold), if it is one.
    """
    blend = getattr(model, "with_load_homotopy", None)
    if blend is None:
        return None, -1.0, None
    nx, n = integ.nx, integ.n
    w = integ.w.copy()
    w[:n] = z
    zz, x0, f0 = z.copy(), z[:nx].copy(), np.zeros(nx)
    done, lam, dlam = None, 0.0, 0.25
    try:
        while True:
            integ.model = blend(w, lam) if lam < 1.0 else model
            try:
                integ.refresh(zz, 0.0)
                zz, _ = integ.newton(zz, x0, f0, 0.0, max_it=max_it)
            except _NewtonFailure:
                if done is None:
                    return None, -1.0, None
                if dlam < 1.0 / 64.0:
                    w_done = w.copy()
                    w_done[:n] = z_done
                    m_done = blend(w, done)
                    return None, done, _loss_of_solution(m_done, w_done, m_done, w)
                dlam *= 0.5
                lam = done + dlam
                continue
            if lam >= 1.0:
                return zz, 1.0, None
            z_done = zz
            done, lam = lam, min(1.0, lam + dlam)
    finally:
        integ.model = model


def _largest_mismatch(model: DaeModel, R: np.ndarray) -> tuple[str, str, float]:
    if R is None or not np.any(np.isfinite(R)):
        return "(not finite)", "(unknown)", float("nan")
    a = np.abs(np.where(np.isfinite(R), R, np.inf))
    k = int(np.argmax(a))
    return model.names[k], model.owner(k), float(a[k])


#: A Newton failure is reported as a loss of the network solution when the smallest
#: singular value of the algebraic Jacobian g_y at the last accepted point is below this
#: fraction of its value at the initial equilibrium.
_FOLD_RATIO = 0.1


def _smallest_singular(gy: sp.spmatrix) -> tuple[float, np.ndarray]:
    """Smallest singular value of ``gy`` and its right singular vector (inverse iteration
    on gyᵀ·gy with one sparse LU; 0 and a unit vector when gy is exactly singular)."""
    m = gy.shape[0]
    try:
        lu = splu(sp.csc_matrix(gy))
    except RuntimeError:
        return 0.0, np.full(m, 1.0 / math.sqrt(m))
    x = np.ones(m) / math.sqrt(m)
    s = math.inf
    for _ in range(30):
        y = lu.solve(lu.solve(x, trans="T"))
        ny = float(np.linalg.norm(y))
        if not ny < math.inf:
            return 0.0, x
        s_new = 1.0 / math.sqrt(ny)
        x = y / ny
        if abs(s_new - s) <= 1e-6 * s_new:
            return s_new, x
        s = s_new
    return s, x


def _loss_of_solution(model, w: np.ndarray, model0, w0: np.ndarray) -> str | None:
    """A description of a nearly singular network Jacobian at ``w`` (a fold: the algebraic
    solution the trajectory follows ends), or None when g_y is as regular as at t = 0."""
    nx, n = model.nx, model.n
    if n == nx or not hasattr(model, "jacobian"):
        return None
    try:
        s1, v = _smallest_singular(model.jacobian(w)[nx:n, nx:n])
        s0, _ = _smallest_singular(model0.jacobian(w0)[nx:n, nx:n])
    except Exception:  # pragma: no cover - a diagnosis must not mask the failure
        return None
    if not s1 < _FOLD_RATIO * s0:
        return None
    bus_vr = getattr(model, "bus_vr", None)
    if bus_vr is not None and bus_vr.size:
        # the bus whose voltage moves most along the singular direction
        j = int(np.argmax(np.hypot(v[bus_vr - nx], v[model.bus_vi - nx])))
        where = (f"bus {model.case.buses[j].number} (|V| = "
                 f"{math.hypot(w[bus_vr[j]], w[model.bus_vi[j]]):.3g} pu)")
    else:
        where = model.owner(nx + int(np.argmax(np.abs(v))))
    return (f"the network equations lose their solution here (loss of equilibrium, not a "
            f"step-size problem): their Jacobian g_y is nearly singular, smallest singular "
            f"value {s1:.2g} against {s0:.2g} at t = 0, most at {where}; a voltage "
            "collapse (e.g. constant-power load beyond what the network can deliver): "
            "reduce the constant-power share or the disturbance")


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


@dataclass(frozen=True)
class RunOptions:
    """How a run is integrated: the keywords of :func:`simulate` and :func:`integrate`
    that reach the integrator (each can be given as a keyword or in one of these)."""

    t_end_s: float = 30.0
    step_s: float = 0.005
    step_control: bool = False
    max_step_s: float | None = None
    rtol: float = 1e-4
    atol: float = 1e-6
    newton_tol: float = 1e-8
    max_newton: int = 12
    engine: str = "auto"


_RUN_FIELDS = frozenset(f.name for f in dataclasses.fields(RunOptions))


def _run_options(options: RunOptions | None, run: Mapping, where: str) -> RunOptions:
    """``options`` (default :class:`RunOptions`) with the keywords ``run`` replaced."""
    unknown = sorted(set(run) - _RUN_FIELDS)
    if unknown:
        raise TypeError(f"{where}() got an unexpected keyword argument {unknown[0]!r}")
    if options is not None and not isinstance(options, RunOptions):
        raise OptionError(f"{where}: options: expected a RunOptions, got "
                          f"{type(options).__name__}", field="options", value=options)
    return dataclasses.replace(options or RunOptions(), **run)


def simulate(case: Case, pf: PowerFlowResult, *, events: Iterable = (),
             pss: Mapping[str, PssController | None] | None = None,
             init_tol: float = 1e-8, progress: Callable[[float], None] | None = None,
             sync_limit_deg: float = SYNC_LIMIT_DEG, options: RunOptions | None = None,
             **run) -> Trajectory:
    """Simulate ``case`` from the equilibrium at ``pf`` through ``events``.

    The integrator's keywords (``t_end_s`` … ``engine`` below) are the fields of
    :class:`RunOptions`; give them as keywords, or as ``options=RunOptions(...)``
    (keywords then override its fields).

    Parameters
    ----------
    case : Case
    pf : PowerFlowResult
        Converged power flow of ``case`` (the initial operating point).
    events : iterable of Fault, BranchTrip, LoadStep, GeneratorTrip
    t_end_s : float
        End time (s).
    step_s : float
        Integration step (s); with ``step_control`` the first step.
    pss : mapping of generator name to PssController or None, optional
        Controllers in the PSS slots, overriding the case's (``None`` empties a slot);
        e.g. ``pss={"G1": PssController.lead_lag(tw_s=1.4, k=5, t1_s=0.154, t2_s=0.033)}``.
    step_control : bool
        Vary the step from a local error estimate (``rtol``, ``atol`` on the states), up to
        ``max_step_s`` (default 10·``step_s``).
    newton_tol : float
        Newton stops when the largest update is below this (pu).
    max_newton : int
        Newton iterations per step before the step is halved.
    init_tol : float
        Largest admissible residual of the initial equilibrium.
    progress : callable, optional
        Called with the simulated time as the run advances (after every step taken in
        Python, after every block of up to 400 steps taken in compiled code).
    engine : {"auto", "compiled", "numpy"}
        ``"auto"`` (default) runs the ordinary fixed steps in compiled code
        (:mod:`pssynth.powersys.compiled`, numba) where it can, ``"compiled"`` requires
        it, ``"numpy"`` is the pure NumPy reference. Both give the same trajectory to
        the Newton tolerance; ``stats["engine"]`` says which ran.
    sync_limit_deg : float
        Loss of synchronism: a rotor angle more than this (degrees, default 180) from the
        centre of inertia, or a pole slip (:func:`pssynth.powersys.trajectory.synchronism`).
        The run goes on to ``t_end_s``; the verdict is ``stats["synchronism"]`` and
        :attr:`Trajectory.lost_synchronism`.

    options : RunOptions, optional
        The integrator's keywords above as one value (keywords given beside it win).

    Returns
    -------
    Trajectory

    Raises
    ------
    CaseDataError
        An event that starts after ``t_end_s``; bad events or options (``t_end_s`` above
        :data:`MAX_T_END_S`, ``step_s`` below :data:`MIN_STEP_S`, more than
        :data:`MAX_STEPS` steps: see :func:`check_run_bounds`), or an operating point that
        violates a control limit.
    ConvergenceError
        Newton failed; the message names time, equation and device; ``partial`` holds
        the trajectory up to the failure.

    Warns
    -----
    PssynthWarning
        A fault cleared after ``t_end_s`` (the run ends with the fault on); the messages
        are also in ``stats["warnings"]``.

    Examples
    --------
    >>> from pssynth import cases
    >>> from pssynth.powersys import solve_power_flow, Fault
    >>> c = cases.load("two-area")
    >>> tr = simulate(c, solve_power_flow(c), events=[Fault(6, 1.0, 0.15)], t_end_s=2.0)
    >>> float(tr.t_s[-1])
    2.0
    """
    opts = _run_options(options, run, "simulate")
    t_end_s = opts.t_end_s
    check_run_bounds(t_end_s, opts.step_s)
    synchronism([], {}, {}, limit_deg=sync_limit_deg)       # a valid limit, before the run
    all_actions = expand(events, case)
    late = [a for a in all_actions if a.kind in STARTING_ACTIONS and a.t_s > t_end_s]
    if late:
        raise CaseDataError(f"simulate: event '{late[0].label}' at {late[0].t_s:g} s is after "
                            f"the end t_end_s = {t_end_s:g} s and would never happen; expected "
                            f"event times in [0, {t_end_s:g}] s; move the event or lengthen "
                            "the run", field="events", value=late[0].t_s)
    actions = [a for a in all_actions if a.t_s <= t_end_s]
    uncleared = [a for a in all_actions if a.kind == "fault_off" and a.t_s > t_end_s]
    notes = [f"{a.label.replace(' cleared', '')} is cleared at {a.t_s:g} s, after the end "
             f"t_end_s = {t_end_s:g} s: the run ends with the fault on; lengthen the run or "
             "shorten the fault" for a in uncleared]
    for note in notes:
        warnings.warn(note, PssynthWarning, stacklevel=2)
    eq = initialize(case, pf, pss=pss, tol=init_tol)
    network = NetworkState.of(case)
    n = eq.model.n
    try:
        raw = integrate(eq.model, eq.w0, actions=actions,
                        apply=lambda m, a, w: _apply(m, network, a, case, w),
                        progress=progress, label=case.name, options=opts)
    except ConvergenceError as exc:
        raw = exc.partial
        tr = _trajectory(case, raw.t_s, raw.z, eq.w0[n:], raw.segments, raw.log,
                         dict(raw.stats, init_f_max=eq.f_max, init_g_max=eq.g_max),
                         status="failed", sync_limit_deg=sync_limit_deg)
        raise ConvergenceError(str(exc), partial=tr, **exc.details) from None
    stats = dict(raw.stats, init_f_max=eq.f_max, init_g_max=eq.g_max, warnings=notes)
    return _trajectory(case, raw.t_s, raw.z, eq.w0[n:], raw.segments, raw.log, stats,
                       sync_limit_deg=sync_limit_deg)


@dataclass(frozen=True)
class RawSolution:
    """Integrator output before post-processing: times, z = [x; y] rows, model segments."""

    t_s: np.ndarray
    z: np.ndarray
    segments: tuple
    log: tuple
    stats: Mapping


def integrate(model, w0: np.ndarray, *, actions=(), apply: Callable | None = None,
              progress: Callable[[float], None] | None = None, label: str = "model",
              options: RunOptions | None = None, **run) -> RawSolution:
    """Integrate a DAE model from the consistent point ``w0`` (the engine of :func:`simulate`).

    The integrator's settings are the fields of :class:`RunOptions` (``t_end_s``,
    ``step_s``, ``step_control``, ``max_step_s``, ``rtol``, ``atol``, ``newton_tol``,
    ``max_newton``, ``engine``), as keywords or ``options`` (keywords override it).

    ``model`` needs ``n``, ``nx``, ``names``, ``owner(k)``, ``residual(w)``,
    ``jacobian(w)`` and ``limit_idx``, ``limit_lo``, ``limit_hi`` (a
    :class:`~pssynth.powersys.dae.DaeModel` has them); ``apply(model, action, w)`` returns the
    model after an action taken at the point ``w``. Inputs (``w0[n:]``) are held constant.

    ``engine``: ``"auto"`` runs the ordinary fixed steps in compiled code
    (:mod:`pssynth.powersys.compiled`) when numba imports and the model has
    compiled twins for its kernels, ``"compiled"`` requires that, ``"numpy"`` never uses it.

    Raises
    ------
    ConvergenceError
        With ``partial`` a :class:`RawSolution` up to the failure.
    OptionError
        An unknown ``engine``, or ``"compiled"`` where it cannot run.
    """
    opts = _run_options(options, run, "integrate")
    return _Run(model, w0, opts, actions=actions, apply=apply, progress=progress,
                label=label).solve()


class _Run:
    """One integration (:func:`integrate`): its state and its phases, the events due at
    a time, a chunk of ordinary steps in compiled code, one step in Python."""

    def __init__(self, model, w0, opts: RunOptions, *, actions, apply, progress, label):
        self.wall0 = _time.perf_counter()
        self.actions = list(actions)
        self.apply = apply
        self.t_end_s, self.step_s = opts.t_end_s, opts.step_s
        step_s = opts.step_s
        self.step_control = opts.step_control
        self.rtol, self.atol = opts.rtol, opts.atol
        self.max_newton = opts.max_newton
        self.progress = progress
        self.label = label
        use_compiled = _choose_engine(opts.engine, model)
        self.integ = integ = _Integrator(model, w0, tol=opts.newton_tol,
                                         max_newton=opts.max_newton, compiled=use_compiled)
        self.fast = use_compiled
        self.python_next = False
        self.h_max = float(opts.max_step_s) if opts.max_step_s is not None else 10.0 * step_s
        self.h_min = step_s / 64.0
        self.model = model
        n = model.n
        self.n, self.nx = n, model.nx
        self.z = np.array(w0[:n], dtype=float)
        F = integ.F(self.z)
        self.f = integ.derivative(F)
        integ.d_last = integ.release_candidates(F)[1]
        self.t = 0.0
        self.ts: list[float] = [0.0]
        self.zs: list[np.ndarray] = [self.z.copy()]
        self.segments: list[tuple[int, DaeModel]] = [(0, model)]
        self.log: list[str] = []
        self.hist = _History(0.0, self.z, _PREDICTOR_ORDER + 1)
        integ.refresh(self.z, step_s)
        self.h = step_s
        self.ai = 0
        self.t_resume: float | None = None
        self.engine_used = "compiled" if use_compiled else "numpy"
        self.model0, self.w_start = model, np.array(w0, dtype=float)

    def solution(self) -> RawSolution:
        """The samples so far (the result, or a failure's ``partial``)."""
        return RawSolution(np.array(self.ts), np.array(self.zs), tuple(self.segments),
                           tuple(self.log),
                           dict(self.integ.stats, wall_time_s=_time.perf_counter()
                                - self.wall0, step_s=self.step_s, engine=self.engine_used))

    def fail(self, t_fail: float, R: np.ndarray, what: str, diagnose: bool = True
             ) -> ConvergenceError:
        integ = self.integ
        eqn, dev, mag = _largest_mismatch(integ.model, R)
        w_last = integ.w.copy()
        w_last[:self.n] = self.z
        fold = (_loss_of_solution(integ.model, w_last, self.model0, self.w_start)
                if diagnose else None)
        if not diagnose:     # the caller established the loss of equilibrium
            fold = "raise the loads' threshold voltage v_threshold_pu"
        hint = fold if fold is not None else (
            "try a smaller step_s, check the disturbance (a fault too long, a system that "
            "loses synchronism) or the data")
        return ConvergenceError(
            f"simulation of {self.label!r}: {what} at t = {t_fail:.6g} s; largest mismatch "
            f"{mag:.3g} in equation {eqn!r} (device {dev!r}); {hint}",
            partial=self.solution(), t_s=t_fail, equation=eqn, device=dev,
            loss_of_equilibrium=fold is not None)

    def solve(self) -> RawSolution:
        actions, integ = self.actions, self.integ
        max_samples = MAX_STEPS + 2 * len(actions) + _CHUNK + 2
        while self.t < self.t_end_s - 1e-12:
            if len(self.ts) > max_samples:
                raise ConvergenceError(
                    f"simulation of {self.label!r}: more than {MAX_STEPS} steps before t = "
                    f"{self.t_end_s:g} s (reached t = {self.t:.6g} s, the step shrank to "
                    f"{self.h:.3g} s); take a larger step_s or a looser rtol, or check the "
                    "disturbance", partial=self.solution(), t_s=self.t)
            while self.ai < len(actions) and actions[self.ai].t_s <= self.t + 1e-9:
                self._events()
            t_next_event = actions[self.ai].t_s if self.ai < len(actions) else math.inf
            if (self.fast and integ.cp is not None and self.t_resume is None
                    and not self.python_next):
                self._compiled_steps(t_next_event)
                continue
            self.python_next = False
            self._python_step(t_next_event)
        return self.solution()

    # ------------------------------------------------------------------ events
    def _events(self) -> None:
        """Take every action due at the next action time, then re-solve the network."""
        actions, integ, n, nx = self.actions, self.integ, self.n, self.nx
        batch_t = actions[self.ai].t_s
        while self.ai < len(actions) and actions[self.ai].t_s <= batch_t + 1e-9:
            a = actions[self.ai]
            integ.w[:n] = self.z
            if a.kind == "input_step":
                # inputs live in w beyond the unknowns; the step changes them from now on
                integ.w[self.model.index[a.target]] += a.value
            else:
                self.model = self.apply(self.model, a, integ.w.copy())
            self.log.append(f"{a.t_s:.6g} s: {a.label}")
            self.ai += 1
        model, z, t = self.model, self.z, self.t
        integ.model = model
        integ.refresh(z, 0.0)
        try:
            z, F = integ.newton(z, z[:nx].copy(), np.zeros(nx), 0.0,
                                max_it=4 * self.max_newton)
        except _NewtonFailure as exc:
            z_c, lam, fold = _continuation_from_impedance_loads(integ, model, z,
                                                                4 * self.max_newton)
            if z_c is None:
                if fold is not None:
                    raise self.fail(t, exc.residual, "no network solution after the event: "
                                    "the continuation from constant-impedance loads ends at "
                                    f"{lam:.3g} of the loads' own characteristic, where "
                                    f"{fold}", diagnose=False) from None
                raise self.fail(t, exc.residual, "re-solving the network after an event "
                                "failed") from None
            z = z_c
            integ.stats["event_continuations"] += 1
        self.z = z
        F = integ.F(z)
        # a clamped variable whose motion turns inward at the event leaves its limit now
        integ.limit_releases(F)
        self.f = integ.derivative(F)
        integ.d_last = integ.release_candidates(F)[1]
        self.ts.append(t)
        self.zs.append(z.copy())
        self.segments.append((len(self.ts) - 1, model))
        self.hist.reset(t, z)
        integ.refresh(z, self.step_s)
        self.h = self.step_s if not self.step_control else min(self.h, self.step_s)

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


def _apply(model: DaeModel, network: NetworkState, a: Action, case: Case,
           w: np.ndarray) -> DaeModel:
    if a.kind in ("fault_on", "fault_off", "branch_open", "branch_close"):
        network.apply(a)
        if a.kind == "branch_open":
            isl = network.islanded()
            if isl:
                raise CaseDataError(f"BranchTrip {a.target!r} at {a.t_s} s islands buses {isl}; "
                                    "islanding is not supported", field="BranchTrip.name",
                                    value=a.target)
        return model.with_network(network.matrix())
    if a.kind == "load_step":
        b, pos = model.block_of("load", a.target)
        dp, dq = a.value
        return model.with_params("load", b.kernel.model, a.target,
                                 p0=b.params["p0"][pos] + dp / case.base_mva,
                                 q0=b.params["q0"][pos] + dq / case.base_mva)
    if a.kind == "gen_trip":
        # the breaker opens (no stator current) and the unit's controls go inert: its
        # exciter, governor and PSS states hold their values from the trip on
        b, _ = model.block_of("machine", a.target)
        model = model.with_params("machine", b.kernel.model, a.target, on=0.0)
        own = tuple(f"{a.target}.{dev}." for dev in ("exc", "gov", "pss"))
        ctrl = [k for k, nm in enumerate(model.names[:model.n]) if nm.startswith(own)]
        return model.with_frozen(np.array(ctrl, dtype=np.int64), w) if ctrl else model
    raise AssertionError(a.kind)  # pragma: no cover


def generator_quantities(model: DaeModel, W: np.ndarray) -> dict[str, np.ndarray]:
    """Per generator ``Pg``, ``Qg``, ``Vt``, ``Efd``, ``omega``, ``delta`` over rows of W."""
    out: dict[str, np.ndarray] = {}
    for b in model.blocks:
        if b.family != "machine":
            continue
        v = b.values(W)
        tq = mach_mod.terminal_quantities(b.kernel.model, b.params, v)
        for j, g in enumerate(b.labels):
            out[f"{g}.Pg"] = tq["pg"][..., j]
            out[f"{g}.Qg"] = tq["qg"][..., j]
            out[f"{g}.omega"] = v["omega"][..., j]
            out[f"{g}.delta"] = v["delta"][..., j]
            out[f"{g}.Vt"] = tq["vt"][..., j]
            out[f"{g}.Efd"] = v["efd"][..., j]
    return out


def network_quantities(model: DaeModel, W: np.ndarray) -> dict[str, np.ndarray]:
    """Bus voltages, load powers, losses and totals (system base) over rows of W."""
    case = model.case
    V = W[:, model.bus_vr] + 1j * W[:, model.bus_vi]
    out: dict[str, np.ndarray] = {}
    for k, b in enumerate(case.buses):
        out[f"bus{b.number}.v"] = np.abs(V[:, k])
        out[f"bus{b.number}.va"] = np.angle(V[:, k])
    p_load = np.zeros(W.shape[0])
    for b in model.blocks:
        if b.family != "load":
            continue
        v = b.values(W)
        ir, ii = b.kernel.current(v, b.params)
        s = (v["v_re"] + 1j * v["v_im"]) * np.conj(ir + 1j * ii)
        for j, nm in enumerate(b.labels):
            out[f"{nm}.P"] = s[:, j].real
            out[f"{nm}.Q"] = s[:, j].imag
        p_load = p_load + s.real.sum(axis=1)
    i_net = (model.y_net @ V.T).T
    out["losses"] = np.sum(V * np.conj(i_net), axis=1).real
    out["p_load_total"] = p_load
    return out


def _trajectory(case: Case, t: np.ndarray, Z: np.ndarray, u: np.ndarray, segments, log,
                stats, status: str = "completed",
                sync_limit_deg: float = SYNC_LIMIT_DEG) -> Trajectory:
    model0 = segments[0][1]
    W = np.hstack([Z, np.broadcast_to(u, (Z.shape[0], u.size))]) if Z.size else \
        np.zeros((0, len(model0.names)))
    quantities: dict[str, list[np.ndarray]] = {}
    bounds = [s[0] for s in segments] + [len(t)]
    for (i0, m), i1 in zip(segments, bounds[1:]):
        if i1 <= i0:
            continue
        part = generator_quantities(m, W[i0:i1])
        part.update(network_quantities(m, W[i0:i1]))
        for k, v in part.items():
            quantities.setdefault(k, []).append(np.asarray(v))
    q = {k: np.concatenate(v) for k, v in quantities.items()}
    if q:
        q["p_gen_total"] = sum(q[f"{g}.Pg"] for g in model0.generators)
        tripped = {a.split(": ", 1)[1].removesuffix(" tripped") for a in log
                   if a.endswith(" tripped")}
        weights = {g: float(case.generator(g).machine.params.get("h_s", 0.0))
                   * float(case.generator(g).mva_base)
                   for g in model0.generators if g not in tripped}
        stats = dict(stats, synchronism=synchronism(
            t, {g: q[f"{g}.delta"] for g in model0.generators if f"{g}.delta" in q},
            weights, limit_deg=sync_limit_deg))
    return Trajectory(case_name=case.name, t_s=t, w=W, names=model0.names, nx=model0.nx,
                      ny=model0.ny, generators=model0.generators, quantities=q,
                      events=tuple(log), stats=stats, status=status,
                      base_mva=float(case.base_mva),
                      generator_mva={g: float(case.generator(g).mva_base)
                                     for g in model0.generators})
