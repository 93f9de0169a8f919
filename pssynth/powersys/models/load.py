"""ZIP load kernel (current injection into the bus, rectangular coordinates).

P(V) = P0·(pz·(V/V0)² + pi·(V/V0) + pp), likewise Q, with V0 the power-flow voltage.
Below ``v_threshold_pu`` the constant-power and constant-current shares are converted to
constant impedance so that a fault does not break the solution
(``docs/models.md``, "Loads and network": the threshold is 0.7 pu by default; the
constant-current share is treated alike because its current would otherwise keep its
magnitude at a bolted fault).

The conversion is continuous *and* has a continuous derivative: the shares see
u = smooth max(|V|, Vth) instead of |V| (P share P0·(|V|/u)², I share P0·|V|/u), with
u = |V| above Vth + δ, u = Vth below Vth − δ and the quadratic
u = Vth + (|V| − Vth + δ)²/(4δ) between (δ = :data:`THRESHOLD_BAND_PU`). A kink
instead (u = max(|V|, Vth)) flips the sign of a constant-power load's incremental
conductance, −P/V² above to +P/Vth² below, at one voltage: Newton cannot converge on
a voltage that sits at the kink, which is where a recovering bus voltage stops
(seen on the PSS/E Kundur case, 1575 MW at the faulted bus, after clearing).

Writing the load current as I = (P(V) − jQ(V))·V/|V|² = (ga − j·gb)·V with
ga = P/|V|², gb = Q/|V|² (functions of s = |V|²) gives
Ir = ga·Vr + gb·Vi, Ii = ga·Vi − gb·Vr. The kernel contributes −I to its bus.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from pssynth.powersys.models.base import Kernel


#: Half-width (pu) of the voltage band around the threshold in which the conversion to
#: constant impedance is blended in (at most half the threshold).
THRESHOLD_BAND_PU = 0.05


def _smooth_vm(vm: np.ndarray, p) -> tuple[np.ndarray, np.ndarray]:
    """u = smooth max(|V|, Vth) and du/d|V|: |V| above Vth + δ, Vth below Vth − δ, the
    quadratic u = Vth + (|V| − Vth + δ)²/(4δ) in between (value and slope continuous)."""
    vth, band = p["vth"], p["vband"]
    x = np.minimum(np.maximum(vm - (vth - band), 0.0), 2.0 * band)   # (np.clip is slower)
    u = vth + x * x / (4.0 * band) + np.maximum(vm - vth - band, 0.0)
    return u, x / (2.0 * band)


def _g(s: np.ndarray, p) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """ga = P(V)/s, gb = Q(V)/s and their derivatives with respect to s = |V|²."""
    vm = np.sqrt(s)
    u, du = _smooth_vm(vm, p)
    inv = 1.0 / u
    inv2 = inv * inv
    # d(1/u)/ds = −du/d|V| / (2|V| u²); du = 0 wherever |V| < Vth − δ (|V| may be 0 there)
    dinv = -inv2 * np.where(du > 0.0, du / (2.0 * np.maximum(vm, 1e-12)), 0.0)
    ga = p["p0"] * (p["kz_p"] + p["ki_p"] * inv + p["kp_p"] * inv2)
    gb = p["q0"] * (p["kz_q"] + p["ki_q"] * inv + p["kp_q"] * inv2)
    dga = p["p0"] * (p["ki_p"] + 2.0 * p["kp_p"] * inv) * dinv
    dgb = p["q0"] * (p["ki_q"] + 2.0 * p["kp_q"] * inv) * dinv
    return ga, gb, dga, dgb


def _inv_u(vm: np.ndarray, p) -> np.ndarray:
    """1/u of :func:`_smooth_vm` (1/|V| when every voltage is above the band)."""
    if (vm >= p["vth"] + p["vband"]).all():
        return 1.0 / vm
    return 1.0 / _smooth_vm(vm, p)[0]


def _g_only(s: np.ndarray, p) -> tuple[np.ndarray, np.ndarray]:
    """ga and gb of :func:`_g` without the derivatives (the residual's path)."""
    inv = _inv_u(np.sqrt(s), p)
    inv2 = inv * inv
    ga = p["p0"] * (p["kz_p"] + p["ki_p"] * inv + p["kp_p"] * inv2)
    gb = p["q0"] * (p["kz_q"] + p["ki_q"] * inv + p["kp_q"] * inv2)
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
        q["v_free"] = p["vth"] + p["vband"]     # above: u = |V|
        return q

    def bilinear(self, q):
        ai, bi, ap, bp = q["ai"], q["bi"], q["ap"], q["bp"]
        terms = [("ir", -ai, "v_re", "@inv"), ("ir", -bi, "v_im", "@inv"),
                 ("ii", bi, "v_re", "@inv"), ("ii", -ai, "v_im", "@inv")]
        if not q["quad"]:
            return ("inv",), terms
        return ("inv", "inv2"), terms + [
            ("ir", -ap, "v_re", "@inv2"), ("ir", -bp, "v_im", "@inv2"),
            ("ii", bp, "v_re", "@inv2"), ("ii", -ap, "v_im", "@inv2")]

    def auxiliaries(self, W, q):
        vm = np.hypot(W[0], W[1])
        inv = 1.0 / vm if (vm >= q["v_free"]).all() else 1.0 / _smooth_vm(vm, q)[0]
        return [inv, inv * inv] if q["quad"] else [inv]

    def jacobian_nonlinear(self, v, q):
        # :meth:`jacobian` without the constant-impedance share (the linear part)
        vr, vi = v["v_re"], v["v_im"]
        vm = np.hypot(vr, vi)
        if (vm >= q["v_free"]).all():
            inv = 1.0 / vm
            dinv = -0.5 * inv * inv * inv        # d(1/|V|)/ds, s = |V|²
        else:
            u, du = _smooth_vm(vm, q)
            inv = 1.0 / u
            dinv = -inv * inv * np.where(du > 0.0, du / (2.0 * np.maximum(vm, 1e-12)), 0.0)
        ga = (q["ai"] + q["ap"] * inv) * inv
        gb = (q["bi"] + q["bp"] * inv) * inv
        dga = (q["ai"] + 2.0 * q["ap"] * inv) * dinv
        dgb = (q["bi"] + 2.0 * q["bp"] * inv) * dinv
        a = 2.0 * (dga * vr + dgb * vi)
        b = 2.0 * (dga * vi - dgb * vr)
        return {("ir", "v_re"): -(ga + a * vr), ("ir", "v_im"): -(gb + a * vi),
                ("ii", "v_re"): gb - b * vr, ("ii", "v_im"): -(ga + b * vi)}


KERNEL = ZipLoad()


def impedance_blend(p, vm: np.ndarray, lam: float) -> dict[str, np.ndarray]:
    """Parameters of loads blended between the constant impedance they present at the
    voltages ``vm`` (``lam = 0``) and their own characteristic (``lam = 1``).

    The constant-current and constant-power shares are scaled by ``lam`` and the
    admittance they have at ``vm`` is added, times ``1 − lam``, to the impedance share. At
    ``lam = 0`` the loads are linear, so with the machine states fixed the network
    equations are (nearly) linear: the start of a continuation when Newton cannot reach
    a solution after an event from the voltages before it.
    """
    inv = 1.0 / _smooth_vm(np.asarray(vm, dtype=float), p)[0]
    out = dict(p)
    for ax in ("p", "q"):
        ki, kp = p[f"ki_{ax}"], p[f"kp_{ax}"]
        out[f"kz_{ax}"] = p[f"kz_{ax}"] + (1.0 - lam) * (ki * inv + kp * inv * inv)
        out[f"ki_{ax}"] = lam * ki
        out[f"kp_{ax}"] = lam * kp
    return out


def load_params(loads: Sequence, base_mva: float, v0: np.ndarray) -> dict[str, np.ndarray]:
    """Parameter arrays of ``loads`` with their power-flow voltages ``v0`` (pu)."""
    out = {
        "p0": np.array([ld.p_mw / base_mva for ld in loads], dtype=float),
        "q0": np.array([ld.q_mvar / base_mva for ld in loads], dtype=float),
        "v0": np.asarray(v0, dtype=float),
        "vth": np.array([ld.v_threshold_pu for ld in loads], dtype=float),
    }
    out["vband"] = np.minimum(THRESHOLD_BAND_PU, 0.5 * out["vth"])
    for k in ("p_z", "p_i", "p_p", "q_z", "q_i", "q_p"):
        out[k] = np.array([getattr(ld, k) for ld in loads], dtype=float)
    v0 = out["v0"]
    for ax in ("p", "q"):
        out[f"kz_{ax}"] = out[f"{ax}_z"] / (v0 * v0)
        out[f"ki_{ax}"] = out[f"{ax}_i"] / v0
        out[f"kp_{ax}"] = out[f"{ax}_p"]
    return out
