"""ZIP load kernel (current injection into the bus, rectangular coordinates).

P(V) = P0·(pz·(V/V0)² + pi·(V/V0) + pp), likewise Q, with V0 the power-flow voltage.
Below ``v_threshold_pu`` the constant-power and constant-current shares are converted to
constant impedance (continuous at the threshold) so that a fault does not break the
solution (``models.md``: "a constant-power share is converted to constant impedance below
0.7 pu"; the constant-current share is treated alike because its current would
otherwise keep its magnitude at a bolted fault).

Writing the load current as I = (P(V) − jQ(V))·V/|V|² = (ga − j·gb)·V with
ga = P/|V|², gb = Q/|V|² (functions of s = |V|²) gives
Ir = ga·Vr + gb·Vi, Ii = ga·Vi − gb·Vr. The kernel contributes −I to its bus.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from pssynth.powersys.models.base import Kernel


def _g(s: np.ndarray, p) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """ga = P(V)/s, gb = Q(V)/s and their derivatives with respect to s = |V|²."""
    vm = np.sqrt(s)
    vth = p["vth"]
    if np.all(vm >= vth):
        inv_vm = 1.0 / vm
        inv_s = inv_vm * inv_vm
        d_i = -0.5 * inv_vm * inv_s
        d_p = -inv_s * inv_s
        ga = p["p0"] * (p["kz_p"] + p["ki_p"] * inv_vm + p["kp_p"] * inv_s)
        gb = p["q0"] * (p["kz_q"] + p["ki_q"] * inv_vm + p["kp_q"] * inv_s)
        dga = p["p0"] * (p["ki_p"] * d_i + p["kp_p"] * d_p)
        dgb = p["q0"] * (p["ki_q"] * d_i + p["kp_q"] * d_p)
        return ga, gb, dga, dgb
    above = vm >= vth
    vm_a = np.where(above, vm, vth)
    inv_vm = 1.0 / vm_a
    inv_s = inv_vm * inv_vm
    d_i = np.where(above, -0.5 * inv_vm * inv_s, 0.0)
    d_p = np.where(above, -inv_s * inv_s, 0.0)
    ga = p["p0"] * (p["kz_p"] + p["ki_p"] * inv_vm + p["kp_p"] * inv_s)
    gb = p["q0"] * (p["kz_q"] + p["ki_q"] * inv_vm + p["kp_q"] * inv_s)
    dga = p["p0"] * (p["ki_p"] * d_i + p["kp_p"] * d_p)
    dgb = p["q0"] * (p["ki_q"] * d_i + p["kp_q"] * d_p)
    return ga, gb, dga, dgb


def _g_only(s: np.ndarray, p) -> tuple[np.ndarray, np.ndarray]:
    """ga and gb of :func:`_g` without the derivatives (the residual's path)."""
    vm = np.sqrt(s)
    vth = p["vth"]
    if (vm >= vth).all():
        inv_vm = 1.0 / vm
    else:
        inv_vm = 1.0 / np.where(vm >= vth, vm, vth)
    inv_s = inv_vm * inv_vm
    ga = p["p0"] * (p["kz_p"] + p["ki_p"] * inv_vm + p["kp_p"] * inv_s)
    gb = p["q0"] * (p["kz_q"] + p["ki_q"] * inv_vm + p["kp_q"] * inv_s)
    return ga, gb


class ZipLoad(Kernel):
    """ZIP load; parameters ``p0``, ``q0`` (system base), shares, ``v0``, ``vth``.

    ``kz_p = p_z/V0²``, ``ki_p = p_i/V0``, ``kp_p = p_p`` (and for Q) are precomputed, so
    that below the threshold ga = P0·(kz + ki/Vth + kp/Vth²) is constant and continuous.
    """

    model = "load.zip"
    own = ()
    ports = ("v_re", "v_im")
    ext = ("ir", "ii")

    def time_constants(self, p):
        return {}

    def current(self, v, p) -> tuple[np.ndarray, np.ndarray]:
        vr, vi = v["v_re"], v["v_im"]
        ga, gb = _g_only(vr * vr + vi * vi, p)
        return ga * vr + gb * vi, ga * vi - gb * vr

    def residual(self, v, p):
        vr, vi = v["v_re"], v["v_im"]
        ga, gb = _g_only(vr * vr + vi * vi, p)
        return [-(ga * vr + gb * vi), -(ga * vi - gb * vr)]

    def jacobian(self, v, p):
        vr, vi = v["v_re"], v["v_im"]
        ga, gb, dga, dgb = _g(vr * vr + vi * vi, p)
        a = 2.0 * (dga * vr + dgb * vi)   # d(Ir)/ds · 2 = common factor
        b = 2.0 * (dga * vi - dgb * vr)
        return {("ir", "v_re"): -(ga + a * vr), ("ir", "v_im"): -(gb + a * vi),
                ("ii", "v_re"): -(-gb + b * vr), ("ii", "v_im"): -(ga + b * vi)}


    def linear(self, p, probe):
        # the constant-impedance share (the P and I shares below the threshold are not
        # included: they depend on |V| through max(|V|, Vth))
        gz, bz = p["p0"] * p["kz_p"], p["q0"] * p["kz_q"]
        return {("ir", "v_re"): -gz, ("ir", "v_im"): -bz,
                ("ii", "v_re"): bz, ("ii", "v_im"): -gz}

    def nonlinear_equations(self, p):
        shares = (p["ki_p"], p["kp_p"], p["ki_q"], p["kp_q"])
        return ("ir", "ii") if any(np.any(a != 0.0) for a in shares) else ()

    def prepare(self, p):
        q = dict(p)
        q["ai"], q["ap"] = p["p0"] * p["ki_p"], p["p0"] * p["kp_p"]
        q["bi"], q["bp"] = p["q0"] * p["ki_q"], p["q0"] * p["kp_q"]
        q["quad"] = bool(np.any(q["ap"] != 0.0) or np.any(q["bp"] != 0.0))
        return q

    def residual_nonlinear(self, v, q):
        vr, vi = v["v_re"], v["v_im"]
        inv = 1.0 / np.maximum(np.sqrt(vr * vr + vi * vi), q["vth"])
        ga, gb = q["ai"] * inv, q["bi"] * inv
        if q["quad"]:
            inv2 = inv * inv
            ga = ga + q["ap"] * inv2
            gb = gb + q["bp"] * inv2
        return [-(ga * vr + gb * vi), gb * vr - ga * vi]


KERNEL = ZipLoad()


def load_params(loads: Sequence, base_mva: float, v0: np.ndarray) -> dict[str, np.ndarray]:
    """Parameter arrays of ``loads`` with their power-flow voltages ``v0`` (pu)."""
    out = {
        "p0": np.array([ld.p_mw / base_mva for ld in loads], dtype=float),
        "q0": np.array([ld.q_mvar / base_mva for ld in loads], dtype=float),
        "v0": np.asarray(v0, dtype=float),
        "vth": np.array([ld.v_threshold_pu for ld in loads], dtype=float),
    }
    for k in ("p_z", "p_i", "p_p", "q_z", "q_i", "q_p"):
        out[k] = np.array([getattr(ld, k) for ld in loads], dtype=float)
    v0 = out["v0"]
    for ax in ("p", "q"):
        out[f"kz_{ax}"] = out[f"{ax}_z"] / (v0 * v0)
        out[f"ki_{ax}"] = out[f"{ax}_i"] / v0
        out[f"kp_{ax}"] = out[f"{ax}_p"]
    return out
