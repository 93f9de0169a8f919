"""Compiled twins of the kernels' nonlinear auxiliaries (:meth:`Kernel.auxiliaries`, or
the remainders themselves for kernels without :meth:`Kernel.bilinear`) and their partial
derivatives with respect to the kernel's variables.

A twin is declared by a :class:`Twin` (which variables it reads, which prepared
parameters, which auxiliaries it writes and which partials) and implemented by one
compiled function with the common signature::

    f(w, g, go, Q, qo, u, ao, dp, po, nd, want_d)

reading variable ``i`` of device ``j`` as ``w[g[go + i*nd + j]]`` and parameter ``k``
as ``Q[qo + k*nd + j]``, writing auxiliary ``k`` to ``u[ao + k*nd + j]`` and partial
``k`` to ``dp[po + k*nd + j]`` (only when ``want_d``). The formulas are those of the
NumPy kernels in :mod:`pssynth.powersys.models` (cited there); the plan checks every
twin against its kernel when a model is assembled, so a twin that drifts from its
kernel is an error, never a silently different simulation.

The Jacobian of the remainders follows from the products of :meth:`Kernel.bilinear`
and these partials by the product rule (:mod:`.plan`), so a twin never restates a
kernel's Jacobian.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit


@dataclass(frozen=True)
class Twin:
    """What the compiled twin of one kernel model reads and writes."""

    code: int
    variables: tuple[str, ...]
    params: tuple[str, ...]
    aux: tuple[str, ...]
    partials: tuple[tuple[str, str], ...]


SINCOS, GENROU, ZIP, DC1A, ST1A = range(5)

_SINCOS = Twin(SINCOS, ("delta",), (), ("sin", "cos"), (("sin", "delta"), ("cos", "delta")))

#: Twins by kernel model (``Kernel.model``).
TWINS: dict[str, Twin] = {
    "machine.fifth_order": _SINCOS,
    "machine.classical": _SINCOS,
    "machine.genrou": Twin(
        GENROU, ("delta", "eq_p", "ed_p", "psi_kd", "psi_kq"),
        ("a1", "a2", "b1", "b2", "psi_t1", "sat_a", "sat_b", "sat_qa", "sat_qb"),
        ("sin", "cos", "sat"),
        (("sin", "delta"), ("cos", "delta"), ("sat", "eq_p"), ("sat", "ed_p"),
         ("sat", "psi_kd"), ("sat", "psi_kq"))),
    "load.zip": Twin(ZIP, ("v_re", "v_im"), ("vth", "vband"), ("inv", "inv2"),
                     (("inv", "v_re"), ("inv", "v_im"), ("inv2", "v_re"), ("inv2", "v_im"))),
    # kernels without bilinear(): the auxiliaries are the remainders of their equations
    "exciter.dc1a": Twin(DC1A, ("v_re", "v_im", "efd"), ("aex", "bex"), ("vm", "efd"),
                         (("vm", "v_re"), ("vm", "v_im"), ("efd", "efd"))),
    "exciter.st1a": Twin(ST1A, ("v_re", "v_im"), (), ("vm",),
                         (("vm", "v_re"), ("vm", "v_im"))),
}


@njit(cache=True)
def _sincos(w, g, go, Q, qo, u, ao, dp, po, nd, want_d):
    for j in range(nd):
        d = w[g[go + j]]
        s, c = math.sin(d), math.cos(d)
        u[ao + j] = s
        u[ao + nd + j] = c
        if want_d:
            dp[po + j] = c
            dp[po + nd + j] = -s


@njit(cache=True)
def _genrou(w, g, go, Q, qo, u, ao, dp, po, nd, want_d):
    # Genrou.auxiliaries / Genrou.jacobian_nonlinear (saturation of |psi''|, both forms)
    for j in range(nd):
        d = w[g[go + j]]
        eq_p, ed_p = w[g[go + nd + j]], w[g[go + 2 * nd + j]]
        psi_kd, psi_kq = w[g[go + 3 * nd + j]], w[g[go + 4 * nd + j]]
        a1, a2 = Q[qo + j], Q[qo + nd + j]
        b1, b2 = Q[qo + 2 * nd + j], Q[qo + 3 * nd + j]
        psi_t1, sat_a, sat_b = Q[qo + 4 * nd + j], Q[qo + 5 * nd + j], Q[qo + 6 * nd + j]
        sat_qa, sat_qb = Q[qo + 7 * nd + j], Q[qo + 8 * nd + j]
        s, c = math.sin(d), math.cos(d)
        psd = a1 * eq_p + a2 * psi_kd
        psq = -b1 * ed_p + b2 * psi_kq
        psi = math.hypot(psd, psq)
        e = 0.0
        if sat_a > 0.0 and psi > psi_t1:
            e = sat_a * math.exp(sat_b * (psi - psi_t1))
        dq = psi - sat_qa
        if dq < 0.0:
            dq = 0.0
        psi_i = e + sat_qb * dq * dq
        psi_safe = psi if psi > 1e-6 else 1e-6
        sat = psi_i / psi_safe
        u[ao + j] = s
        u[ao + nd + j] = c
        u[ao + 2 * nd + j] = sat
        if want_d:
            dpsi_i = sat_b * e + 2.0 * sat_qb * dq
            gq = (dpsi_i * psi_safe - psi_i) / (psi_safe * psi_safe) / psi_safe
            dp[po + j] = c
            dp[po + nd + j] = -s
            dp[po + 2 * nd + j] = gq * psd * a1
            dp[po + 3 * nd + j] = -gq * psq * b1
            dp[po + 4 * nd + j] = gq * psd * a2
            dp[po + 5 * nd + j] = gq * psq * b2


@njit(cache=True)
def _zip(w, g, go, Q, qo, u, ao, dp, po, nd, want_d):
    # ZipLoad.auxiliaries: 1/u and 1/u^2 with u = smooth max(|V|, Vth) (load._smooth_vm)
    for j in range(nd):
        vr, vi = w[g[go + j]], w[g[go + nd + j]]
        vth, band = Q[qo + j], Q[qo + nd + j]
        vm = math.sqrt(vr * vr + vi * vi)
        x = vm - (vth - band)
        if x < 0.0:
            x = 0.0
        if x > 2.0 * band:
            x = 2.0 * band
        above = vm - vth - band
        if above < 0.0:
            above = 0.0
        uu = vth + x * x / (4.0 * band) + above
        inv = 1.0 / uu
        u[ao + j] = inv
        u[ao + nd + j] = inv * inv
        if want_d:
            du = x / (2.0 * band)
            vm_s = vm if vm > 1e-12 else 1e-12
            dinv = -inv * inv * (du / (2.0 * vm_s)) if du > 0.0 else 0.0   # d(1/u)/d|V|^2
            dp[po + j] = 2.0 * vr * dinv
            dp[po + nd + j] = 2.0 * vi * dinv
            dp[po + 2 * nd + j] = 4.0 * inv * vr * dinv
            dp[po + 3 * nd + j] = 4.0 * inv * vi * dinv


@njit(cache=True)
def _dc1a(w, g, go, Q, qo, u, ao, dp, po, nd, want_d):
    # DC1A.residual_nonlinear_stacked: Vt and -SE(Efd)·Efd
    for j in range(nd):
        vr, vi, efd = w[g[go + j]], w[g[go + nd + j]], w[g[go + 2 * nd + j]]
        aex, bex = Q[qo + j], Q[qo + nd + j]
        vt = math.sqrt(vr * vr + vi * vi)
        se = aex * math.exp(bex * efd)
        u[ao + j] = vt
        u[ao + nd + j] = -se * efd
        if want_d:
            dp[po + j] = vr / vt
            dp[po + nd + j] = vi / vt
            dp[po + 2 * nd + j] = -(se + bex * se * efd)


@njit(cache=True)
def _st1a(w, g, go, Q, qo, u, ao, dp, po, nd, want_d):
    # ST1A.residual_nonlinear_stacked: Vt
    for j in range(nd):
        vr, vi = w[g[go + j]], w[g[go + nd + j]]
        vt = math.sqrt(vr * vr + vi * vi)
        u[ao + j] = vt
        if want_d:
            dp[po + j] = vr / vt
            dp[po + nd + j] = vi / vt


@njit(cache=True)
def evaluate_block(code, w, g, go, Q, qo, u, ao, dp, po, nd, want_d):
    """Dispatch to the twin ``code`` (see :data:`TWINS`)."""
    if code == SINCOS:
        _sincos(w, g, go, Q, qo, u, ao, dp, po, nd, want_d)
    elif code == GENROU:
        _genrou(w, g, go, Q, qo, u, ao, dp, po, nd, want_d)
    elif code == ZIP:
        _zip(w, g, go, Q, qo, u, ao, dp, po, nd, want_d)
    elif code == DC1A:
        _dc1a(w, g, go, Q, qo, u, ao, dp, po, nd, want_d)
    elif code == ST1A:
        _st1a(w, g, go, Q, qo, u, ao, dp, po, nd, want_d)
