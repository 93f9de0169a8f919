"""The ordinary steps of the trapezoidal integrator in compiled code.

:func:`advance` runs steps of :func:`pssynth.powersys.simulation.integrate`, fixed or
with step control (the Python step is :mod:`pssynth.powersys.integrator_step`): the
quartic predictor of ``_History``, the simplified Newton iteration of
``_Integrator.newton`` (the same convergence test, quick exit,
contraction-driven and proactive Jacobian refreshes), the local error estimate with its
rejections and step changes, and the step's bookkeeping. It stops *before* any step
that is not ordinary and returns why, leaving that step to the Python integrator:

- ``STOP_COUNT``: the output buffer is full;
- ``STOP_BOUNDARY``: the next step would end at (or pass) an event or the end time;
- ``STOP_PYTHON``: the step needs the Python integrator (a limit is crossed or a clamped
  variable would be released, or Newton failed).

A step handed back is recomputed from its start by Python (the Jacobian and LU may have
been refreshed meanwhile, which only changes where Newton starts from). The LU of the
iteration matrix is :mod:`.lu` (dense LAPACK ``dgetrf`` / ``dgetrs`` for small systems,
bordered block diagonal with a Schur complement on the network above
:data:`.lu.DENSE_MAX` equations), shared with the Python integrator.

The stepper's state is four structures, so that :func:`advance` and the integrator that
calls it change together only through them: the compiled plan ``cp``, the LU work
``lu`` (:class:`.lu.LuWork`), the limits :class:`Limits`, the options :class:`Options`
and the per-run arrays :class:`Arrays` (with the float state ``fs`` and the int state
``st`` whose positions are the ``F_*`` and ``I_*`` constants).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from pssynth.powersys.compiled.lu import MODE_DENSE, factor, solve, solve_dense
from pssynth.powersys.compiled.plan import jacobian_z, raw_residual

STOP_COUNT, STOP_BOUNDARY, STOP_PYTHON = 0, 1, 2

# positions in the float state ``fs`` and the int state ``st``
F_LU_H, F_RHO_LAST, F_HIST_H, F_H = 0, 1, 2, 3
(I_QUICK, I_FRESH, I_REFRESHED, I_STEPS, I_NEWTON, I_FACT, I_JAC, I_HIST_K,
 I_HIST_EQ, I_REJ) = range(10)
N_FS, N_ST = 4, 10


class Options(NamedTuple):
    """The integrator's constants (``integrator_step._RHO_REFRESH`` etc.) and tolerances."""

    tol: float
    max_it: int
    rho_refresh: float
    rho_proactive: float
    quick_max: int
    quick_kappa: float
    step_control: bool
    atol: float
    rtol: float
    h_min: float
    h_max: float
    fac_max: float
    sticky_its: int
    order: int


class Limits(NamedTuple):
    """Limited variables and the clamps in force (``_Integrator._flags_changed``)."""

    idx: np.ndarray             # limited variables
    hi_eff: np.ndarray          # bounds a free variable may not cross (±inf when clamped)
    lo_eff: np.ndarray
    sign: np.ndarray            # motion: derivative (+1) or −residual (−1)
    flags: np.ndarray           # int8: +1 at the upper bound, −1 at the lower, 0 free
    any_clamped: bool
    clamp_rows: np.ndarray
    clamp_vals: np.ndarray
    clamp_state_rows: np.ndarray
    clamp_mask: np.ndarray      # (n,) bool


class Arrays(NamedTuple):
    """Per-run arrays, updated in place by :func:`advance`."""

    w: np.ndarray               # [z; inputs] evaluation point
    z: np.ndarray               # accepted point
    f: np.ndarray               # its state derivative
    d_last: np.ndarray          # motion of the limited variables there
    u: np.ndarray               # plan work arrays (auxiliaries, partials)
    dp: np.ndarray
    jd: np.ndarray              # Jacobian data (nnz_z,)
    hist_t: np.ndarray          # history of accepted points (``_History``)
    hist_z: np.ndarray
    weights: np.ndarray         # uniform-step extrapolation weights
    fs: np.ndarray              # float state (F_*)
    st: np.ndarray              # int state (I_*)
    out_t: np.ndarray           # output buffer
    out_z: np.ndarray


@njit(cache=True)
def _refresh(cp, lu, lim, s, z, h):
    """Jacobian at ``z`` and LU at step ``h``; False when singular."""
    for i in range(cp.n):
        s.w[i] = z[i]
    jacobian_z(cp, s.w, s.u, s.dp, s.jd)
    s.st[I_JAC] += 1
    s.fs[F_RHO_LAST] = -1.0
    s.st[I_FRESH] = 1
    return _factor_at(cp, lu, lim, s, h)


@njit(cache=True)
def _factor_at(cp, lu, lim, s, h):
    fs = s.fs
    lu_h = fs[F_LU_H]
    if lu_h <= 0.0 or h <= 0.5 * lu_h or h >= 2.0 * lu_h:
        fs[F_RHO_LAST] = -1.0
    if not factor(cp, lu, s.jd, h, lim.clamp_mask):
        return False
    fs[F_LU_H] = h
    s.st[I_FACT] += 1
    return True


@njit(cache=True, inline="always")
def _newton(cp, lu, lim, o, s, zc, x0, h, R, F0):
    """Simplified Newton from ``zc`` (in place) on the step of length ``h`` from the
    states ``x0`` with derivative ``s.f``; F0 ← F(z₁) on success. False: failed."""
    n, nx = cp.n, cp.nx
    fs, st, w, f0 = s.fs, s.st, s.w, s.f
    lu_h = fs[F_LU_H]
    if lu_h <= 0.0 or abs(lu_h - h) > 1e-9 * h:
        if not _factor_at(cp, lu, lim, s, h):
            return False
    tol = o.tol
    inv_t, crows, cvals = cp.inv_t, lim.clamp_rows, lim.clamp_vals
    u, dp, a, piv = s.u, s.dp, lu.a, lu.piv
    prev = math.inf
    for it in range(o.max_it):
        for i in range(n):
            w[i] = zc[i]
        raw_residual(cp, w, u, dp, F0)
        for i in range(n):
            R[i] = F0[i] * inv_t[i]
        for i in range(nx):
            R[i] = zc[i] - x0[i] - 0.5 * h * (R[i] + f0[i])
        for k in range(crows.size):
            r = crows[k]
            R[r] = zc[r] - cvals[k]
        if lu.mode[0] == MODE_DENSE:
            solve_dense(a, piv, R)
        else:
            solve(lu, R)
        st[I_NEWTON] += 1
        nrm = 0.0
        for i in range(n):
            v = abs(R[i])
            if not v < math.inf:      # inf or nan
                return False
            if v > nrm:
                nrm = v
        for i in range(n):
            zc[i] -= R[i]
        rho = nrm / prev
        if rho > 0.0:
            fs[F_RHO_LAST] = rho
            st[I_QUICK] = 0
        if nrm < tol or (nrm < 10.0 * tol and 0.0 < rho < 0.1):
            for i in range(n):
                F0[i] *= inv_t[i]
            return True
        rl = fs[F_RHO_LAST]
        if rho == 0.0 and rl >= 0.0 and st[I_QUICK] < o.quick_max \
                and max(rl, 0.01) * nrm < o.quick_kappa * tol:
            st[I_QUICK] += 1
            for i in range(n):
                F0[i] *= inv_t[i]
            return True
        prev = nrm
        if rho > o.rho_refresh or it >= 4:
            if st[I_FRESH] == 0:
                if not _refresh(cp, lu, lim, s, zc, h):
                    return False
                st[I_REFRESHED] = 1
                prev = math.inf
            elif rho > 2.0:
                return False
    return False


@njit(cache=True)
def _predict(hist_t, hist_z, k, n_equal, hh, t1, order, weights, out):
    """Lagrange extrapolation through the last (up to ``order + 1``) points, as
    ``_History.predict`` (the tabulated weights when the spacing is uniform)."""
    m = min(order + 1, k)
    uniform = m >= 2 and n_equal >= m - 1 and abs(t1 - hist_t[k - 1] - hh) <= 1e-9 * hh
    wts = np.empty(m)
    if uniform or m == 1:
        for j in range(m):
            wts[j] = weights[m, j]
    else:
        for i in range(m):
            li = 1.0
            ti = hist_t[k - m + i]
            for j in range(m):
                if j != i:
                    tj = hist_t[k - m + j]
                    li *= (t1 - tj) / (ti - tj)
            wts[i] = li
    for i in range(out.size):
        acc = 0.0
        for j in range(m):
            acc += wts[j] * hist_z[k - m + j, i]
        out[i] = acc


@njit(cache=True, inline="always")
def _limits_ok(lim, zc, F1):
    """False when a free limited variable crossed its bound or a clamped one would be
    released (both the Python integrator's)."""
    idx, hi, lo = lim.idx, lim.hi_eff, lim.lo_eff
    for q in range(idx.size):
        v1 = zc[idx[q]]
        if v1 > hi[q] or v1 < lo[q]:
            return False
    if lim.any_clamped:
        sign, flags = lim.sign, lim.flags
        for q in range(idx.size):
            dq = F1[idx[q]] * sign[q]
            if (flags[q] > 0 and dq < 0.0) or (flags[q] < 0 and dq > 0.0):
                return False
    return True


@njit(cache=True)
def _error_estimate(o, s, k, t1, zc, zq, nx):
    """Local error of the step to ``t1`` (``integrator_step._error_estimate``): corrector
    minus the quadratic predictor, times the error constant of the step sequence."""
    ht = s.hist_t
    ta, tb, tc = ht[k - 3], ht[k - 2], ht[k - 1]
    he = t1 - tc
    prod = (t1 - ta) * (t1 - tb) * he
    c = he ** 3 / (he ** 3 + 2.0 * prod)
    _predict(ht, s.hist_z, k, s.st[I_HIST_EQ], s.fs[F_HIST_H], t1, 2, s.weights, zq)
    est = 0.0
    for i in range(nx):
        e = abs(zc[i] - zq[i]) / (o.atol + o.rtol * abs(zc[i]))
        if e > est:
            est = e
    return est * c


@njit(cache=True, inline="always")
def _accept(cp, lim, s, zc, F1, hk, t, count):
    """Take the step to ``t`` (z₁ = ``zc``): derivative, limit motions, output row and
    the history push (as ``_History.push``)."""
    n, nx = cp.n, cp.nx
    z, f, st, fs = s.z, s.f, s.st, s.fs
    idx, sign, d_last, out_z = lim.idx, lim.sign, s.d_last, s.out_z
    for i in range(nx):
        f[i] = 2.0 / hk * (zc[i] - z[i]) - f[i]
    if lim.any_clamped:
        csr = lim.clamp_state_rows
        for q in range(csr.size):
            f[csr[q]] = 0.0
    for i in range(n):
        z[i] = zc[i]
    for q in range(idx.size):
        d_last[q] = F1[idx[q]] * sign[q]
    st[I_STEPS] += 1
    s.out_t[count] = t
    for i in range(n):
        out_z[count, i] = z[i]
    k = st[I_HIST_K]
    ht, hz = s.hist_t, s.hist_z
    dt = t - ht[k - 1]
    if abs(dt - fs[F_HIST_H]) <= 1e-9 * dt:
        st[I_HIST_EQ] += 1
    else:
        fs[F_HIST_H] = dt
        st[I_HIST_EQ] = 1
    if k == ht.size:
        for j in range(ht.size - 1):
            ht[j] = ht[j + 1]
            for i in range(n):
                hz[j, i] = hz[j + 1, i]
        k -= 1
    ht[k] = t
    for i in range(n):
        hz[k, i] = z[i]
    st[I_HIST_K] = k + 1


@njit(cache=True)
def advance(cp, lu, lim, o, s, t, h, t_stop):
    """Ordinary steps from (t, ``s.z``, ``s.f``) with the step ``h`` until a stop (see
    the module); returns (steps taken, reason). ``s.z``, ``s.f``, ``s.d_last``, the
    history and the states ``s.fs``, ``s.st`` (with the next step in ``fs[F_H]``) are
    updated in place for the steps taken.

    With ``o.step_control`` the step follows the local error estimate of
    ``integrator_step._error_estimate`` (rejection, growth at most ``o.fac_max``, none
    right after a rejection) and a step whose Jacobian went stale makes the next one start
    from a fresh linearization (``o.sticky_its``), as in ``integrate``."""
    n, nx = cp.n, cp.nx
    fs, st = s.fs, s.st
    zc = np.empty(n)
    zp = np.empty(n)
    zq = np.empty(n)
    x0 = np.empty(nx)
    R = np.empty(n)
    F1 = np.empty(n)
    count = 0
    while True:
        fs[F_H] = h
        if count == s.out_t.size:
            return count, STOP_COUNT
        t1 = t + h
        if t1 > t_stop - 1e-9:
            return count, STOP_BOUNDARY
        hk = t1 - t
        k = st[I_HIST_K]
        st[I_FRESH] = 0
        rl = fs[F_RHO_LAST]
        proactive = (o.step_control and st[I_REFRESHED] != 0) or (
            rl >= 0.0 and rl > o.rho_proactive)
        _predict(s.hist_t, s.hist_z, k, st[I_HIST_EQ], fs[F_HIST_H], t1, o.order,
                 s.weights, zp)
        if proactive and not _refresh(cp, lu, lim, s, zp, hk):
            return count, STOP_PYTHON
        st[I_REFRESHED] = 0
        its0 = st[I_NEWTON]
        rejected = False
        t_pred = t1
        for i in range(nx):
            x0[i] = s.z[i]
        while True:
            if t1 != t_pred:
                _predict(s.hist_t, s.hist_z, k, st[I_HIST_EQ], fs[F_HIST_H], t1, o.order,
                         s.weights, zp)
                t_pred = t1
            for i in range(n):
                zc[i] = zp[i]
            if not _newton(cp, lu, lim, o, s, zc, x0, hk, R, F1) \
                    or not _limits_ok(lim, zc, F1):
                fs[F_H] = h
                return count, STOP_PYTHON
            if o.step_control and k >= 3:
                est = _error_estimate(o, s, k, t1, zc, zq, nx)
                if est > 1.0 and hk > o.h_min:
                    st[I_REJ] += 1
                    rejected = True
                    hk = max(o.h_min, hk * max(0.2, 0.9 * est ** (-1.0 / 3.0)))
                    t1 = t + hk
                    continue
                fm = 1.0 if rejected else o.fac_max
                fac = fm if est == 0.0 else min(fm, max(0.5, 0.9 * est ** (-1.0 / 3.0)))
                h = min(o.h_max, max(o.h_min, hk * fac))
            break
        _accept(cp, lim, s, zc, F1, hk, t1, count)
        t = t1
        if proactive and st[I_NEWTON] - its0 >= o.sticky_its:
            st[I_REFRESHED] = 1
        count += 1
