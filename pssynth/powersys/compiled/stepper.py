"""The ordinary steps of the trapezoidal integrator in compiled code.

:func:`advance` runs steps of :func:`pssynth.powersys.simulation.integrate`, fixed or
with step control: the quartic predictor of ``_History``, the simplified Newton
iteration of ``_Integrator.newton`` (the same convergence test, quick exit,
contraction-driven and proactive Jacobian refreshes), the local error estimate with its
rejections and step changes, and the step's bookkeeping. It stops *before* any step
that is not ordinary and returns why, leaving that step to the Python integrator:

- ``STOP_COUNT``: the output buffer is full;
- ``STOP_BOUNDARY``: the next step would end at (or pass) an event or the end time;
- ``STOP_PYTHON``: the step needs the Python integrator (a limit is crossed or a clamped
  variable would be released, or Newton failed).

A step handed back is recomputed from its start by Python (the Jacobian and LU may have
been refreshed meanwhile, which only changes where Newton starts from). The dense LU of
the iteration matrix is LAPACK's ``dgetrf`` / ``dgetrs`` (SciPy's own LAPACK, called
through ``scipy.linalg.cython_lapack``), as in the Python integrator.
"""

from __future__ import annotations

import math

import llvmlite.binding as _llvm
import numpy as np
from numba import njit, types
from numba.extending import get_cython_function_address

from pssynth.powersys.compiled.plan import jacobian_z, raw_residual

# LAPACK by symbol name (registered with LLVM at import), so that the compiled functions
# hold no process-specific pointer and numba can cache them on disk
for _name in ("dgetrf", "dgetrs"):
    _llvm.add_symbol(f"pssynth_{_name}",
                     get_cython_function_address("scipy.linalg.cython_lapack", _name))
_vp = types.voidptr
_dgetrf = types.ExternalFunction("pssynth_dgetrf", types.void(*(_vp,) * 6))
_dgetrs = types.ExternalFunction("pssynth_dgetrs", types.void(*(_vp,) * 9))

STOP_COUNT, STOP_BOUNDARY, STOP_PYTHON = 0, 1, 2

# positions in the float state ``fs`` and the int state ``st``
F_LU_H, F_RHO_LAST, F_HIST_H, F_H = 0, 1, 2, 3
(I_QUICK, I_FRESH, I_REFRESHED, I_STEPS, I_NEWTON, I_FACT, I_JAC, I_HIST_K,
 I_HIST_EQ, I_REJ) = range(10)


@njit(cache=True)
def factor(cp, d, h, clamp_mask, a, piv, info):
    """LU (in place, column-major ``a``) of [[I − h/2·fx, −h/2·fy], [gx, gy]] from the
    Jacobian data ``d``, clamped rows replaced by z = bound. False when singular."""
    n, nx = cp.n, cp.nx
    a[:] = 0.0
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
    nn = np.array([n], dtype=np.int32)
    _dgetrf(nn.ctypes, nn.ctypes, a.ctypes, nn.ctypes, piv.ctypes, info.ctypes)
    if info[0] != 0:
        return False
    for i in range(n):
        if not math.isfinite(a[i + i * n]):
            return False
    return True


@njit(cache=True)
def solve(a, piv, x, n):
    """x ← A⁻¹x with the LU of :func:`factor`."""
    nn = np.array([n], dtype=np.int32)
    one = np.array([1], dtype=np.int32)
    tr = np.array([78], dtype=np.uint8)       # 'N'
    info = np.zeros(1, dtype=np.int32)
    _dgetrs(tr.ctypes, nn.ctypes, one.ctypes, a.ctypes, nn.ctypes, piv.ctypes, x.ctypes,
            nn.ctypes, info.ctypes)


@njit(cache=True)
def _refresh(cp, w, z, h, u, dp, d, clamp_mask, a, piv, info, fs, st):
    n = cp.n
    for i in range(n):
        w[i] = z[i]
    jacobian_z(cp, w, u, dp, d)
    st[I_JAC] += 1
    fs[F_RHO_LAST] = -1.0
    st[I_FRESH] = 1
    return _factor_at(cp, d, h, clamp_mask, a, piv, info, fs, st)


@njit(cache=True)
def _factor_at(cp, d, h, clamp_mask, a, piv, info, fs, st):
    lu_h = fs[F_LU_H]
    if lu_h <= 0.0 or h <= 0.5 * lu_h or h >= 2.0 * lu_h:
        fs[F_RHO_LAST] = -1.0
    if not factor(cp, d, h, clamp_mask, a, piv, info):
        return False
    fs[F_LU_H] = h
    st[I_FACT] += 1
    return True


@njit(cache=True)
def _newton(cp, w, zc, x0, f0, h, tol, max_it, rho_refresh, quick_max, quick_kappa,
            clamp_rows, clamp_vals, u, dp, d, clamp_mask, a, piv, info, fs, st, R, F0):
    """Simplified Newton from ``zc`` (in place); F0 ← F(z₁) on success. False: failed."""
    n, nx = cp.n, cp.nx
    lu_h = fs[F_LU_H]
    if lu_h <= 0.0 or abs(lu_h - h) > 1e-9 * h:
        if not _factor_at(cp, d, h, clamp_mask, a, piv, info, fs, st):
            return False
    prev = math.inf
    for it in range(max_it):
        for i in range(n):
            w[i] = zc[i]
        raw_residual(cp, w, u, dp, F0)
        for i in range(n):
            R[i] = F0[i] * cp.inv_t[i]
        for i in range(nx):
            R[i] = zc[i] - x0[i] - 0.5 * h * (R[i] + f0[i])
        for k in range(clamp_rows.size):
            r = clamp_rows[k]
            R[r] = zc[r] - clamp_vals[k]
        solve(a, piv, R, n)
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
                F0[i] *= cp.inv_t[i]
            return True
        rl = fs[F_RHO_LAST]
        if rho == 0.0 and rl >= 0.0 and st[I_QUICK] < quick_max \
                and max(rl, 0.01) * nrm < quick_kappa * tol:
            st[I_QUICK] += 1
            for i in range(n):
                F0[i] *= cp.inv_t[i]
            return True
        prev = nrm
        if rho > rho_refresh or it >= 4:
            if st[I_FRESH] == 0:
                if not _refresh(cp, w, zc, h, u, dp, d, clamp_mask, a, piv, info, fs, st):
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


@njit(cache=True)
def advance(cp, w, z, f, d_last, t, h, t_stop, tol, max_it, rho_refresh, rho_proactive,
            quick_max, quick_kappa,
            limit_idx, hi_eff, lo_eff, lim_sign, flags, any_clamped, clamp_rows, clamp_vals,
            clamp_state_rows, clamp_mask, d, a, piv, u, dp,
            hist_t, hist_z, weights, fs, st, out_t, out_z,
            step_control, atol, rtol, h_min, h_max, fac_max, sticky_its, order):
    """Ordinary steps from (t, z, f) until a stop (see the module); returns (steps
    taken, reason). ``z``, ``f``, ``d_last``, the history and the states ``fs``, ``st``
    (with the next step in ``fs[F_H]``) are updated in place for the steps taken.

    With ``step_control`` the step follows the local error estimate of
    ``simulation._error_estimate`` (rejection, growth at most ``fac_max``, none right
    after a rejection) and a step whose Jacobian went stale makes the next one start
    from a fresh linearization (``sticky_its``), as in ``integrate``."""
    n, nx = cp.n, cp.nx
    size = hist_t.size
    info = np.zeros(1, dtype=np.int32)
    zc = np.empty(n)
    zp = np.empty(n)
    zq = np.empty(n)
    x0 = np.empty(nx)
    R = np.empty(n)
    F1 = np.empty(n)
    nlim = limit_idx.size
    count = 0
    cap = out_t.size
    while True:
        if count == cap:
            fs[F_H] = h
            return count, STOP_COUNT
        t1 = t + h
        if t1 > t_stop - 1e-9:
            fs[F_H] = h
            return count, STOP_BOUNDARY
        hk = t1 - t
        k = st[I_HIST_K]
        st[I_FRESH] = 0
        rl = fs[F_RHO_LAST]
        proactive = (step_control and st[I_REFRESHED] != 0) or (rl >= 0.0 and rl > rho_proactive)
        _predict(hist_t, hist_z, k, st[I_HIST_EQ], fs[F_HIST_H], t1, order, weights, zp)
        if proactive:
            if not _refresh(cp, w, zp, hk, u, dp, d, clamp_mask, a, piv, info, fs, st):
                fs[F_H] = h
                return count, STOP_PYTHON
        st[I_REFRESHED] = 0
        its0 = st[I_NEWTON]
        rejected = False
        t_pred = t1
        for i in range(nx):
            x0[i] = z[i]
        while True:
            if t1 != t_pred:
                _predict(hist_t, hist_z, k, st[I_HIST_EQ], fs[F_HIST_H], t1, order, weights,
                         zp)
                t_pred = t1
            for i in range(n):
                zc[i] = zp[i]
            if not _newton(cp, w, zc, x0, f, hk, tol, max_it, rho_refresh, quick_max,
                           quick_kappa, clamp_rows, clamp_vals, u, dp, d, clamp_mask, a, piv,
                           info, fs, st, R, F1):
                fs[F_H] = h
                return count, STOP_PYTHON
            # ---- limits: a crossing or a release is the Python integrator's
            for q in range(nlim):
                v1 = zc[limit_idx[q]]
                if v1 > hi_eff[q] or v1 < lo_eff[q]:
                    fs[F_H] = h
                    return count, STOP_PYTHON
            if any_clamped:
                for q in range(nlim):
                    dq = F1[limit_idx[q]] * lim_sign[q]
                    if (flags[q] > 0 and dq < 0.0) or (flags[q] < 0 and dq > 0.0):
                        fs[F_H] = h
                        return count, STOP_PYTHON
            if step_control and k >= 3:
                # local error: corrector minus the quadratic predictor (_error_estimate)
                ta, tb, tc = hist_t[k - 3], hist_t[k - 2], hist_t[k - 1]
                he = t1 - tc
                prod = (t1 - ta) * (t1 - tb) * he
                c = he ** 3 / (he ** 3 + 2.0 * prod)
                _predict(hist_t, hist_z, k, st[I_HIST_EQ], fs[F_HIST_H], t1, 2, weights, zq)
                est = 0.0
                for i in range(nx):
                    e = abs(zc[i] - zq[i]) / (atol + rtol * abs(zc[i]))
                    if e > est:
                        est = e
                est *= c
                if est > 1.0 and hk > h_min:
                    st[I_REJ] += 1
                    rejected = True
                    hk = max(h_min, hk * max(0.2, 0.9 * est ** (-1.0 / 3.0)))
                    t1 = t + hk
                    continue
                fm = 1.0 if rejected else fac_max
                fac = fm if est == 0.0 else min(fm, max(0.5, 0.9 * est ** (-1.0 / 3.0)))
                h = min(h_max, max(h_min, hk * fac))
            break
        # ---- accept
        for i in range(nx):
            f[i] = 2.0 / hk * (zc[i] - z[i]) - f[i]
        if any_clamped:
            for q in range(clamp_state_rows.size):
                f[clamp_state_rows[q]] = 0.0
        for i in range(n):
            z[i] = zc[i]
        t = t1
        for q in range(nlim):
            d_last[q] = F1[limit_idx[q]] * lim_sign[q]
        if proactive and st[I_NEWTON] - its0 >= sticky_its:
            st[I_REFRESHED] = 1
        st[I_STEPS] += 1
        out_t[count] = t
        for i in range(n):
            out_z[count, i] = z[i]
        count += 1
        # ---- history push (as _History.push)
        dt = t - hist_t[k - 1]
        if abs(dt - fs[F_HIST_H]) <= 1e-9 * dt:
            st[I_HIST_EQ] += 1
        else:
            fs[F_HIST_H] = dt
            st[I_HIST_EQ] = 1
        if k == size:
            for j in range(size - 1):
                hist_t[j] = hist_t[j + 1]
                for i in range(n):
                    hist_z[j, i] = hist_z[j + 1, i]
            k -= 1
        hist_t[k] = t
        for i in range(n):
            hist_z[k, i] = z[i]
        st[I_HIST_K] = k + 1
