"""Synchronous machine kernels: classical, 5th order (eq. 3.1 machine part), GENROU type.

Conventions (all models)
------------------------
- Per unit on the machine base; speed ω in pu, angle δ in rad, ωb = 2π·f_hz.
- Generator convention; the d–q frame is tied to the rotor with the q axis at angle δ:
  V = (vd + j·vq)·e^{j(δ − π/2)}, so vd = Vr·sin δ − Vi·cos δ, vq = Vr·cos δ + Vi·sin δ,
  and likewise for the currents.
- Stator transients are neglected; the stator equations are algebraic and the stator
  currents ``id``, ``iq`` are device algebraic variables.
- The current injected into the bus is m·(id + j·iq)·e^{j(δ − π/2)} on the system base,
  with m = S_machine / S_system (same voltage base).
- ``on`` (1 or 0) is the breaker: a tripped machine has id = iq = 0 and injects nothing.

Ports: ``v_re``, ``v_im`` (bus voltage), ``efd`` (field voltage from the exciter or
the constant input), ``tm`` (mechanical torque from the governor or the constant input),
``dtm`` (an additive torque disturbance input).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from pssynth.errors import CaseDataError
from pssynth.powersys.models.base import Arrays, JacobianBuilder, Kernel, stack_rows
from pssynth.powersys.schema import machine_open_circuit_constants

_PORTS = ("v_re", "v_im", "efd", "tm", "dtm")
_EXT = ("ir", "ii")


def _dq(v: Arrays) -> tuple[np.ndarray, ...]:
    s, c = np.sin(v["delta"]), np.cos(v["delta"])
    vd = v["v_re"] * s - v["v_im"] * c
    vq = v["v_re"] * c + v["v_im"] * s
    return s, c, vd, vq


def _injection(jb: JacobianBuilder, v: Arrays, k: np.ndarray, s, c) -> None:
    """Derivatives of the bus injection m·on·(id + j iq)·e^{j(δ−π/2)}."""
    i_d, i_q = v["id"], v["iq"]
    jb.add("ir", "id", k * s)
    jb.add("ir", "iq", k * c)
    jb.add("ir", "delta", k * (i_d * c - i_q * s))
    jb.add("ii", "iq", k * s)
    jb.add("ii", "id", -k * c)
    jb.add("ii", "delta", k * (i_q * c + i_d * s))


def _stator_jac(jb: JacobianBuilder, p: Arrays, vd, vq, s, c, ed_terms, eq_terms) -> None:
    """Derivatives of the stator rows on·(e''d − ra id + x''q iq − vd) + (1−on)·id, etc."""
    on = p["on"]
    off = 1.0 - on
    for var, val in ed_terms.items():
        jb.add("id", var, on * val)
    jb.add("id", "id", -on * p["ra_pu"] + off)
    jb.add("id", "iq", on * p["xq_pp"])
    jb.add("id", "delta", -on * vq)
    jb.add("id", "v_re", -on * s)
    jb.add("id", "v_im", on * c)
    for var, val in eq_terms.items():
        jb.add("iq", var, on * val)
    jb.add("iq", "iq", -on * p["ra_pu"] + off)
    jb.add("iq", "id", -on * p["xd_pp"])
    jb.add("iq", "delta", on * vd)
    jb.add("iq", "v_re", -on * c)
    jb.add("iq", "v_im", -on * s)


def _swing_jac(jb: JacobianBuilder, p: Arrays) -> None:
    jb.add("delta", "omega", np.ones_like(p["h_s"]))
    jb.add("omega", "omega", -p["d_pu"])
    jb.add("omega", "tm", np.ones_like(p["h_s"]))
    jb.add("omega", "dtm", np.ones_like(p["h_s"]))


#: Constant partials of the swing and stator rows shared by all machine models.
_SWING_LINEAR = (("delta", "omega"), ("omega", "omega"), ("omega", "tm"), ("omega", "dtm"))
_STATOR_LINEAR = (("id", "id"), ("id", "iq"), ("iq", "iq"), ("iq", "id"))


def _prepare_machine(p: Arrays, variables: tuple[str, ...] | None = None
                     ) -> dict[str, np.ndarray]:
    q = dict(p)
    q["k_inj"] = p["m"] * p["on"]
    q["neg_on"] = -p["on"]
    q["dx_pp"] = p["xq_pp"] - p["xd_pp"]
    q["neg_dx_pp"] = -q["dx_pp"]
    if variables is not None:   # the row of δ among the stacked variables
        q["i_delta"] = variables.index("delta")
    return q


def _rows(variables: tuple[str, ...], names: tuple[str, ...]):
    """Rows of ``names`` in a stacked array: a slice (a view) when they are consecutive,
    else an index array."""
    k = [variables.index(n) for n in names]
    d = k[1] - k[0] if len(k) > 1 else 1
    if d in (1, -1) and all(b - a == d for a, b in zip(k, k[1:])):
        stop = k[-1] + d
        return slice(k[0], stop if stop >= 0 else None, d)
    return np.array(k)


def _stator_terms(q: Arrays) -> list[tuple]:
    """:func:`_stator_injection_nonlinear` as products (for :meth:`Kernel.bilinear`)."""
    non, k = q["neg_on"], q["k_inj"]
    return [("id", non, "v_re", "@sin"), ("id", -non, "v_im", "@cos"),
            ("iq", non, "v_re", "@cos"), ("iq", non, "v_im", "@sin"),
            ("ir", k, "id", "@sin"), ("ir", k, "iq", "@cos"),
            ("ii", k, "iq", "@sin"), ("ii", -k, "id", "@cos")]


def _stator_injection_jac(v: Arrays, q: Arrays) -> dict[tuple[str, str], np.ndarray]:
    """Partials of :func:`_stator_injection_nonlinear`."""
    s, c = np.sin(v["delta"]), np.cos(v["delta"])
    vr, vi, i_d, i_q = v["v_re"], v["v_im"], v["id"], v["iq"]
    non, k = q["neg_on"], q["k_inj"]
    ns, nc, ks, kc = non * s, non * c, k * s, k * c
    return {("id", "delta"): nc * vr + ns * vi, ("id", "v_re"): ns, ("id", "v_im"): -nc,
            ("iq", "delta"): nc * vi - ns * vr, ("iq", "v_re"): nc, ("iq", "v_im"): ns,
            ("ir", "id"): ks, ("ir", "iq"): kc, ("ir", "delta"): kc * i_d - ks * i_q,
            ("ii", "iq"): ks, ("ii", "id"): -kc, ("ii", "delta"): kc * i_q + ks * i_d}


def _stator_injection_nonlinear(v: Arrays, q: Arrays) -> tuple[np.ndarray, ...]:
    """−on·vd, −on·vq (stator rows) and the bus injection (ir, ii)."""
    s, c = np.sin(v["delta"]), np.cos(v["delta"])
    vr, vi, i_d, i_q = v["v_re"], v["v_im"], v["id"], v["iq"]
    non, k = q["neg_on"], q["k_inj"]
    return (non * (vr * s - vi * c), non * (vr * c + vi * s),
            k * (i_d * s + i_q * c), k * (i_q * s - i_d * c))


class FifthOrder(Kernel):
    """5th-order machine of ``docs/models.md`` (states δ, ω, e'q, e''q, e''d).

    Notes
    -----
    Dissertation eq. (3.1), machine part; see ``docs/models.md``, "Synchronous machines"::

        δ' = ωb (ω − 1),   2H ω' = Tm − Te − D (ω − 1)
        T'd0 e'q' = Efd − e'q − (xd − x'd) id
        T''d0 e''q' = e'q − e''q − (x'd − x''d) id
        T''q0 e''d' = −e''d + (xq − x''q) iq
        Te = e''q iq + e''d id + (x''q − x''d) id iq
        vd = e''d − rs id + x''q iq,   vq = e''q − rs iq − x''d id
    """

    model = "machine.fifth_order"
    own = ("delta", "omega", "eq_p", "eq_pp", "ed_pp", "id", "iq")
    ports = _PORTS
    ext = _EXT

    def time_constants(self, p):
        z = np.zeros_like(p["h_s"])
        return {"delta": 1.0 / p["wb"], "omega": 2.0 * p["h_s"], "eq_p": p["td0_p_s"],
                "eq_pp": p["td0_pp_s"], "ed_pp": p["tq0_pp_s"], "id": z, "iq": z}

    def residual(self, v, p):
        s, c, vd, vq = _dq(v)
        i_d, i_q = v["id"], v["iq"]
        on = p["on"]
        te = v["eq_pp"] * i_q + v["ed_pp"] * i_d + (p["xq_pp"] - p["xd_pp"]) * i_d * i_q
        dw = v["omega"] - 1.0
        k = p["m"] * on
        return [
            dw,
            v["tm"] + v["dtm"] - te - p["d_pu"] * dw,
            v["efd"] - v["eq_p"] - (p["xd"] - p["xd_p"]) * i_d,
            v["eq_p"] - v["eq_pp"] - (p["xd_p"] - p["xd_pp"]) * i_d,
            -v["ed_pp"] + (p["xq"] - p["xq_pp"]) * i_q,
            on * (v["ed_pp"] - p["ra_pu"] * i_d + p["xq_pp"] * i_q - vd) + (1.0 - on) * i_d,
            on * (v["eq_pp"] - p["ra_pu"] * i_q - p["xd_pp"] * i_d - vq) + (1.0 - on) * i_q,
            k * (i_d * s + i_q * c),
            k * (i_q * s - i_d * c),
        ]

    def jacobian(self, v, p):
        s, c, vd, vq = _dq(v)
        i_d, i_q = v["id"], v["iq"]
        one = np.ones_like(p["h_s"])
        dx = p["xq_pp"] - p["xd_pp"]
        jb = JacobianBuilder()
        _swing_jac(jb, p)
        jb.add("omega", "eq_pp", -i_q)
        jb.add("omega", "ed_pp", -i_d)
        jb.add("omega", "id", -(v["ed_pp"] + dx * i_q))
        jb.add("omega", "iq", -(v["eq_pp"] + dx * i_d))
        jb.add("eq_p", "efd", one)
        jb.add("eq_p", "eq_p", -one)
        jb.add("eq_p", "id", -(p["xd"] - p["xd_p"]))
        jb.add("eq_pp", "eq_p", one)
        jb.add("eq_pp", "eq_pp", -one)
        jb.add("eq_pp", "id", -(p["xd_p"] - p["xd_pp"]))
        jb.add("ed_pp", "ed_pp", -one)
        jb.add("ed_pp", "iq", p["xq"] - p["xq_pp"])
        _stator_jac(jb, p, vd, vq, s, c, {"ed_pp": one}, {"eq_pp": one})
        _injection(jb, v, p["m"] * p["on"], s, c)
        return jb.entries

    _LINEAR = _SWING_LINEAR + _STATOR_LINEAR + (
        ("eq_p", "efd"), ("eq_p", "eq_p"), ("eq_p", "id"), ("eq_pp", "eq_p"),
        ("eq_pp", "eq_pp"), ("eq_pp", "id"), ("ed_pp", "ed_pp"), ("ed_pp", "iq"),
        ("id", "ed_pp"), ("iq", "eq_pp"))

    def linear(self, p, probe):
        return self.constant_partials(p, probe, self._LINEAR)

    def nonlinear_equations(self, p):
        return ("omega", "id", "iq", "ir", "ii")

    def prepare(self, p):
        return _prepare_machine(p, self.variables)

    def residual_nonlinear(self, v, q):
        i_d, i_q = v["id"], v["iq"]
        te = v["eq_pp"] * i_q + v["ed_pp"] * i_d + q["dx_pp"] * i_d * i_q
        return [-te, *_stator_injection_nonlinear(v, q)]

    def bilinear(self, q):
        return ("sin", "cos"), [("omega", -1.0, "eq_pp", "iq"), ("omega", -1.0, "ed_pp", "id"),
                                ("omega", q["neg_dx_pp"], "id", "iq"), *_stator_terms(q)]

    def auxiliaries(self, W, q):
        d = W[q["i_delta"]]
        return [np.sin(d), np.cos(d)]

    def jacobian_nonlinear(self, v, q):
        i_d, i_q, dx = v["id"], v["iq"], q["dx_pp"]
        out = {("omega", "eq_pp"): -i_q, ("omega", "ed_pp"): -i_d,
               ("omega", "id"): -(v["ed_pp"] + dx * i_q),
               ("omega", "iq"): -(v["eq_pp"] + dx * i_d)}
        out.update(_stator_injection_jac(v, q))
        return out


class Classical(Kernel):
    """Classical machine: constant EMF E' behind x'd (states δ, ω).

    Notes
    -----
    vd = −rs id + x'd iq, vq = E' − rs iq − x'd id, Te = E' iq; E' (``e_p``) is set at
    initialisation from the power flow.
    """

    model = "machine.classical"
    own = ("delta", "omega", "id", "iq")
    ports = _PORTS
    ext = _EXT

    def time_constants(self, p):
        z = np.zeros_like(p["h_s"])
        return {"delta": 1.0 / p["wb"], "omega": 2.0 * p["h_s"], "id": z, "iq": z}

    def residual(self, v, p):
        s, c, vd, vq = _dq(v)
        i_d, i_q = v["id"], v["iq"]
        on = p["on"]
        dw = v["omega"] - 1.0
        k = p["m"] * on
        return [
            dw,
            v["tm"] + v["dtm"] - p["e_p"] * i_q - p["d_pu"] * dw,
            on * (-p["ra_pu"] * i_d + p["xq_pp"] * i_q - vd) + (1.0 - on) * i_d,
            on * (p["e_p"] - p["ra_pu"] * i_q - p["xd_pp"] * i_d - vq) + (1.0 - on) * i_q,
            k * (i_d * s + i_q * c),
            k * (i_q * s - i_d * c),
        ]

    def jacobian(self, v, p):
        s, c, vd, vq = _dq(v)
        jb = JacobianBuilder()
        _swing_jac(jb, p)
        jb.add("omega", "iq", -p["e_p"])
        _stator_jac(jb, p, vd, vq, s, c, {}, {})
        _injection(jb, v, p["m"] * p["on"], s, c)
        return jb.entries

    _LINEAR = _SWING_LINEAR + _STATOR_LINEAR + (("omega", "iq"),)

    def linear(self, p, probe):
        return self.constant_partials(p, probe, self._LINEAR)

    def nonlinear_equations(self, p):
        return ("id", "iq", "ir", "ii")

    def prepare(self, p):
        return _prepare_machine(p, self.variables)

    def residual_nonlinear(self, v, q):
        return list(_stator_injection_nonlinear(v, q))

    def bilinear(self, q):
        return ("sin", "cos"), _stator_terms(q)

    def auxiliaries(self, W, q):
        d = W[q["i_delta"]]
        return [np.sin(d), np.cos(d)]

    def jacobian_nonlinear(self, v, q):
        return _stator_injection_jac(v, q)


def saturation_increment(psi: np.ndarray, p: Arrays) -> tuple[np.ndarray, np.ndarray]:
    """Saturation increment ψI(ψ) and its derivative (GENROU, per unit MMF).

    Two forms, selected per machine by its parameters (the other one contributes 0):

    - Kundur's exponential form: ψI = Asat·exp(Bsat·(ψ − ψT1)) for ψ > ψT1, else 0
      (``sat_a``, ``sat_b``, ``psi_t1``; Kundur eq. 3.189).
    - PSS/E's quadratic form through S(1.0) = s10, S(1.2) = s12:
      ψI = B·(ψ − A)² for ψ > A, else 0 (A, B fitted at preparation).

    Returns
    -------
    psi_i, dpsi_i : ndarray
    """
    e = np.where(psi > p["psi_t1"],
                 p["sat_a"] * np.exp(p["sat_b"] * (psi - p["psi_t1"])), 0.0)
    dq = np.maximum(psi - p["sat_qa"], 0.0)
    psi_i = e + p["sat_qb"] * dq * dq
    dpsi_i = p["sat_b"] * e + 2.0 * p["sat_qb"] * dq
    return psi_i, dpsi_i


class Genrou(Kernel):
    """Round-rotor machine, 6th order (GENROU type, Sauer–Pai subtransient form).

    States δ, ω, e'q, e'd, ψkd (d damper), ψkq (second q-axis winding); saturation on
    the magnitude of the subtransient flux ψ'' (both axes; the q axis scaled by
    (xq − xl)/(xd − xl) as in PSS/E's GENROU).

    Notes
    -----
    With a1 = (x''d − xl)/(x'd − xl), a2 = 1 − a1, b1 = (x''q − xl)/(x'q − xl), b2 = 1 − b1::

        ψ''d = a1 e'q + a2 ψkd,      ψ''q = −b1 e'd + b2 ψkq
        T'd0 e'q' = Efd − e'q − (xd − x'd)[id − (x'd − x''d)/(x'd − xl)² (ψkd + (x'd − xl) id − e'q)] − ψ''d·Sat
        T''d0 ψkd' = −ψkd + e'q − (x'd − xl) id
        T'q0 e'd' = −e'd + (xq − x'q)[iq − (x'q − x''q)/(x'q − xl)² (ψkq + (x'q − xl) iq + e'd)] + ψ''q·Sat·(xq − xl)/(xd − xl)
        T''q0 ψkq' = −ψkq − e'd − (x'q − xl) iq
        vd = −ψ''q − rs id + x''q iq,   vq = ψ''d − rs iq − x''d id
        Te = ψ''d iq − ψ''q id + (x''q − x''d) id iq,    Sat = ψI(|ψ''|)/|ψ''|
    """

    model = "machine.genrou"
    own = ("delta", "omega", "eq_p", "ed_p", "psi_kd", "psi_kq", "id", "iq")
    ports = _PORTS
    ext = _EXT

    def time_constants(self, p):
        z = np.zeros_like(p["h_s"])
        return {"delta": 1.0 / p["wb"], "omega": 2.0 * p["h_s"], "eq_p": p["td0_p_s"],
                "ed_p": p["tq0_p_s"], "psi_kd": p["td0_pp_s"], "psi_kq": p["tq0_pp_s"],
                "id": z, "iq": z}

    @staticmethod
    def _fluxes(v, p, derivative: bool = True):
        psd = p["a1"] * v["eq_p"] + p["a2"] * v["psi_kd"]
        psq = -p["b1"] * v["ed_p"] + p["b2"] * v["psi_kq"]
        psi = np.sqrt(psd * psd + psq * psq)
        psi_safe = np.maximum(psi, 1e-6)
        if not derivative:      # the residual's path: the same ψI, without dψI
            e = np.where(psi > p["psi_t1"],
                         p["sat_a"] * np.exp(p["sat_b"] * (psi - p["psi_t1"])), 0.0)
            dq = np.maximum(psi - p["sat_qa"], 0.0)
            return psd, psq, psi_safe, (e + p["sat_qb"] * dq * dq) / psi_safe, None
        psi_i, dpsi_i = saturation_increment(psi, p)
        sat = psi_i / psi_safe
        dsat = (dpsi_i * psi_safe - psi_i) / (psi_safe * psi_safe)
        return psd, psq, psi_safe, sat, dsat

    def residual(self, v, p):
        s, c, vd, vq = _dq(v)
        i_d, i_q = v["id"], v["iq"]
        on = p["on"]
        psd, psq, _, sat, _ = self._fluxes(v, p, derivative=False)
        te = psd * i_q - psq * i_d + (p["xq_pp"] - p["xd_pp"]) * i_d * i_q
        dw = v["omega"] - 1.0
        k = p["m"] * on
        xl = p["xl"]
        return [
            dw,
            v["tm"] + v["dtm"] - te - p["d_pu"] * dw,
            (v["efd"] - v["eq_p"] - (p["xd"] - p["xd_p"]) * i_d
             + p["kd1"] * (v["psi_kd"] + (p["xd_p"] - xl) * i_d - v["eq_p"]) - psd * sat),
            (-v["ed_p"] + (p["xq"] - p["xq_p"]) * i_q
             - p["kq1"] * (v["psi_kq"] + (p["xq_p"] - xl) * i_q + v["ed_p"])
             + psq * sat * p["kq"]),
            -v["psi_kd"] + v["eq_p"] - (p["xd_p"] - xl) * i_d,
            -v["psi_kq"] - v["ed_p"] - (p["xq_p"] - xl) * i_q,
            on * (-psq - p["ra_pu"] * i_d + p["xq_pp"] * i_q - vd) + (1.0 - on) * i_d,
            on * (psd - p["ra_pu"] * i_q - p["xd_pp"] * i_d - vq) + (1.0 - on) * i_q,
            k * (i_d * s + i_q * c),
            k * (i_q * s - i_d * c),
        ]

    def jacobian(self, v, p):
        s, c, vd, vq = _dq(v)
        i_d, i_q = v["id"], v["iq"]
        one = np.ones_like(p["h_s"])
        xl = p["xl"]
        psd, psq, psi, sat, dsat = self._fluxes(v, p)
        # d(psd)/d(states) and d(psq)/d(states)
        dpsd = {"eq_p": p["a1"], "psi_kd": p["a2"]}
        dpsq = {"ed_p": -p["b1"], "psi_kq": p["b2"]}
        # Sd = psd·sat(psi), Sq = kq·psq·sat(psi)
        sd_d = sat + psd * dsat * psd / psi
        sd_q = psd * dsat * psq / psi
        sq_q = p["kq"] * (sat + psq * dsat * psq / psi)
        sq_d = p["kq"] * psq * dsat * psd / psi
        jb = JacobianBuilder()
        _swing_jac(jb, p)
        dx = p["xq_pp"] - p["xd_pp"]
        jb.add_row("omega", dpsd, -i_q)
        jb.add_row("omega", dpsq, i_d)
        jb.add("omega", "id", -(-psq + dx * i_q))
        jb.add("omega", "iq", -(psd + dx * i_d))
        # e'q row
        jb.add("eq_p", "efd", one)
        jb.add("eq_p", "eq_p", -one - p["kd1"])
        jb.add("eq_p", "psi_kd", p["kd1"])
        jb.add("eq_p", "id", -(p["xd"] - p["xd_p"]) + p["kd1"] * (p["xd_p"] - xl))
        jb.add_row("eq_p", dpsd, -sd_d)
        jb.add_row("eq_p", dpsq, -sd_q)
        # e'd row
        jb.add("ed_p", "ed_p", -one - p["kq1"])
        jb.add("ed_p", "psi_kq", -p["kq1"])
        jb.add("ed_p", "iq", (p["xq"] - p["xq_p"]) - p["kq1"] * (p["xq_p"] - xl))
        jb.add_row("ed_p", dpsq, sq_q)
        jb.add_row("ed_p", dpsd, sq_d)
        # dampers
        jb.add("psi_kd", "psi_kd", -one)
        jb.add("psi_kd", "eq_p", one)
        jb.add("psi_kd", "id", -(p["xd_p"] - xl))
        jb.add("psi_kq", "psi_kq", -one)
        jb.add("psi_kq", "ed_p", -one)
        jb.add("psi_kq", "iq", -(p["xq_p"] - xl))
        _stator_jac(jb, p, vd, vq, s, c, {k: -val for k, val in dpsq.items()}, dpsd)
        _injection(jb, v, p["m"] * p["on"], s, c)
        return jb.entries

    # the flux terms of the e'q and e'd rows and of the stator rows are linear; the
    # saturation, the air-gap torque, vd, vq and the injection are not
    _LINEAR = _SWING_LINEAR + _STATOR_LINEAR + (
        ("eq_p", "efd"), ("ed_p", "iq"), ("psi_kd", "psi_kd"), ("psi_kd", "eq_p"),
        ("psi_kd", "id"), ("psi_kq", "psi_kq"), ("psi_kq", "ed_p"), ("psi_kq", "iq"),
        ("id", "ed_p"), ("id", "psi_kq"), ("iq", "eq_p"), ("iq", "psi_kd"))

    def linear(self, p, probe):
        out = self.constant_partials(p, probe, self._LINEAR)
        xl = p["xl"]
        one = np.ones_like(p["h_s"])
        # e'q and e'd rows without their saturation terms
        out[("eq_p", "eq_p")] = -one - p["kd1"]
        out[("eq_p", "psi_kd")] = p["kd1"]
        out[("eq_p", "id")] = -(p["xd"] - p["xd_p"]) + p["kd1"] * (p["xd_p"] - xl)
        out[("ed_p", "ed_p")] = -one - p["kq1"]
        out[("ed_p", "psi_kq")] = -p["kq1"]
        return out

    def nonlinear_equations(self, p):
        return ("omega", "eq_p", "ed_p", "id", "iq", "ir", "ii")

    def prepare(self, p):
        q = _prepare_machine(p, self.variables)
        q["sat_exp"] = bool(np.any(p["sat_a"] > 0.0))
        q["sat_quad"] = bool(np.any(p["sat_qb"] > 0.0))
        with np.errstate(divide="ignore"):      # ln 0 = −inf: no exponential saturation
            q["sat_lnc"] = np.log(p["sat_a"]) - p["sat_b"] * p["psi_t1"]
        # [a1·e'q, −b1·e'd, a2·ψkd, b2·ψkq]: the first two rows plus the last two are
        # ψ''d, ψ''q
        q["i_flux"] = _rows(self.variables, ("eq_p", "ed_p", "psi_kd", "psi_kq"))
        q["flux_coef"] = np.array([p["a1"], -p["b1"], p["a2"], p["b2"]], dtype=float)
        q["sat_coef"] = np.array([-np.ones_like(p["kq"]), p["kq"]], dtype=float)
        q["psi_min"] = np.full(p["kq"].size, 1e-6)     # (an array: faster than a scalar)
        return q

    def residual_nonlinear(self, v, q):
        i_d, i_q = v["id"], v["iq"]
        psd = q["a1"] * v["eq_p"] + q["a2"] * v["psi_kd"]
        psq = q["b2"] * v["psi_kq"] - q["b1"] * v["ed_p"]
        te = psd * i_q - psq * i_d + q["dx_pp"] * i_d * i_q
        if q["sat_exp"] or q["sat_quad"]:
            psi = np.sqrt(psd * psd + psq * psq)
            psi_i = 0.0
            if q["sat_exp"]:
                psi_i = np.where(psi > q["psi_t1"],
                                 q["sat_a"] * np.exp(q["sat_b"] * (psi - q["psi_t1"])), 0.0)
            if q["sat_quad"]:
                dq = np.maximum(psi - q["sat_qa"], 0.0)
                psi_i = psi_i + q["sat_qb"] * dq * dq
            sat = psi_i / np.maximum(psi, 1e-6)
            sat_d, sat_q = -psd * sat, psq * sat * q["kq"]
        else:
            sat_d = sat_q = np.zeros_like(psd)
        return [-te, sat_d, sat_q, *_stator_injection_nonlinear(v, q)]

    def bilinear(self, q):
        a1, a2, b1, b2, kq = q["a1"], q["a2"], q["b1"], q["b2"], q["kq"]
        terms = [("omega", -b1, "ed_p", "id"), ("omega", b2, "psi_kq", "id"),
                 ("omega", -a1, "eq_p", "iq"), ("omega", -a2, "psi_kd", "iq"),
                 ("omega", q["neg_dx_pp"], "id", "iq")]
        aux = ("sin", "cos")
        if q["sat_exp"] or q["sat_quad"]:     # −ψ''d·Sat and kq·ψ''q·Sat
            aux += ("sat",)
            terms += [("eq_p", -a1, "eq_p", "@sat"), ("eq_p", -a2, "psi_kd", "@sat"),
                      ("ed_p", -kq * b1, "ed_p", "@sat"), ("ed_p", kq * b2, "psi_kq", "@sat")]
        return aux, terms + _stator_terms(q)

    def auxiliaries(self, W, q):
        d = W[q["i_delta"]]
        out = [np.sin(d), np.cos(d)]
        if q["sat_exp"] or q["sat_quad"]:
            F = W[q["i_flux"]] * q["flux_coef"]
            psi = np.hypot(F[0] + F[2], F[1] + F[3])
            psi_i = 0.0
            if q["sat_exp"]:
                e = q["sat_b"] * psi
                e += q["sat_lnc"]
                psi_i = np.exp(e, out=e)
                psi_i *= psi > q["psi_t1"]
            if q["sat_quad"]:
                dq = np.maximum(psi - q["sat_qa"], 0.0)
                psi_i = psi_i + q["sat_qb"] * dq * dq
            psi_i /= np.maximum(psi, q["psi_min"])
            out.append(psi_i)
        return out

    def jacobian_nonlinear(self, v, q):
        i_d, i_q, dx = v["id"], v["iq"], q["dx_pp"]
        a1, a2, b1, b2 = q["a1"], q["a2"], q["b1"], q["b2"]
        psd, psq, psi, sat, dsat = self._fluxes(v, q)
        g = dsat / psi
        kq = q["kq"]
        sd_d = sat + psd * psd * g          # ∂(ψ''d·Sat)/∂ψ''d, ∂/∂ψ''q
        sd_q = psd * psq * g
        sq_q = kq * (sat + psq * psq * g)   # ∂(kq·ψ''q·Sat)/∂ψ''q, ∂/∂ψ''d
        sq_d = kq * psq * psd * g
        out = {("omega", "eq_p"): -a1 * i_q, ("omega", "psi_kd"): -a2 * i_q,
               ("omega", "ed_p"): -b1 * i_d, ("omega", "psi_kq"): b2 * i_d,
               ("omega", "id"): psq - dx * i_q, ("omega", "iq"): -(psd + dx * i_d),
               ("eq_p", "eq_p"): -a1 * sd_d, ("eq_p", "psi_kd"): -a2 * sd_d,
               ("eq_p", "ed_p"): b1 * sd_q, ("eq_p", "psi_kq"): -b2 * sd_q,
               ("ed_p", "ed_p"): -b1 * sq_q, ("ed_p", "psi_kq"): b2 * sq_q,
               ("ed_p", "eq_p"): a1 * sq_d, ("ed_p", "psi_kd"): a2 * sq_d}
        out.update(_stator_injection_jac(v, q))
        return out


KERNELS: dict[str, Kernel] = {"classical": Classical(), "fifth_order": FifthOrder(),
                              "genrou": Genrou()}


# --------------------------------------------------------------------------- parameters
def _quadratic_saturation(s10: float, s12: float, where: str) -> tuple[float, float]:
    """Fit ψI = B(ψ − A)² through ψ·S(ψ) at ψ = 1.0 (s10) and 1.2 (s12)."""
    if s10 <= 0.0 and s12 <= 0.0:
        return 0.0, 0.0
    if s10 <= 0.0 or s12 <= 0.0:
        raise CaseDataError(f"{where}.s12: give both s10 and s12 (> 0) or neither; got "
                            f"s10 = {s10}, s12 = {s12}", field=f"{where}.s12", value=s12)
    r = math.sqrt(1.2 * s12 / s10)
    if r <= 1.0:
        raise CaseDataError(f"{where}.s12: expected 1.2·s12 > s10 (saturation grows with "
                            f"flux), got s10 = {s10}, s12 = {s12}", field=f"{where}.s12",
                            value=s12)
    a = (r - 1.2) / (r - 1.0)
    b = s10 / (1.0 - a) ** 2
    return a, b


def machine_params(model: str, gens: Sequence, base_mva: float, f_hz: float
                   ) -> dict[str, np.ndarray]:
    """Parameter arrays of the machines ``gens`` (all of one ``model``), machine base.

    Adds ``wb`` (rad/s), ``m`` (machine/system MVA ratio), ``on`` (breaker, 1.0) and
    the derived constants the kernels use.

    Raises
    ------
    CaseDataError
        Inconsistent reactances (e.g. xl ≥ x''d for GENROU).
    """
    rows = []
    for g in gens:
        v = dict(g.machine.values)
        where = f"generator[{g.name!r}].machine"
        if model == "fifth_order":
            v.update(machine_open_circuit_constants(v))
            for k in ("td0_p_s", "td0_pp_s", "tq0_pp_s"):
                if v[k] <= 0.0:
                    raise CaseDataError(f"{where}.{k}: the 5th-order model needs a positive "
                                        f"{k} (or its short-circuit value)", field=f"{where}.{k}",
                                        value=v[k])
        elif model == "classical":
            v["xd_pp"] = v["xd_p"]
            v["xq_pp"] = v["xd_p"]
        elif model == "genrou":
            if v["xq_pp"] <= 0.0:
                v["xq_pp"] = v["xd_pp"]
            xl = v["xl"]
            # x''d, x''q below xl (a2, b2 > 1) are accepted, as ANDES and PSS/E do (an
            # equivalent machine); the importers warn. x'd, x'q must exceed xl (divisors).
            if not (v["xd"] >= v["xd_p"] > v["xd_pp"] > 0.0 and v["xd_p"] > xl
                    and v["xq"] >= v["xq_p"] >= v["xq_pp"] > 0.0 and v["xq_p"] > xl):
                raise CaseDataError(
                    f"{where}.xd_p: GENROU needs xd ≥ x'd > x''d > 0, xq ≥ x'q ≥ x''q > 0 and "
                    "x'd, x'q > xl (x'q = x''q: no q-axis subtransient winding); "
                    f"got xd={v['xd']}, x'd={v['xd_p']}, x''d={v['xd_pp']}, xq={v['xq']}, "
                    f"x'q={v['xq_p']}, x''q={v['xq_pp']}, xl={xl}", field=f"{where}.xd_p",
                    value=v["xd_p"])
            v["a1"] = (v["xd_pp"] - xl) / (v["xd_p"] - xl)
            v["a2"] = (v["xd_p"] - v["xd_pp"]) / (v["xd_p"] - xl)
            v["b1"] = (v["xq_pp"] - xl) / (v["xq_p"] - xl)
            v["b2"] = (v["xq_p"] - v["xq_pp"]) / (v["xq_p"] - xl)
            v["kd1"] = (v["xd"] - v["xd_p"]) * (v["xd_p"] - v["xd_pp"]) / (v["xd_p"] - xl) ** 2
            v["kq1"] = (v["xq"] - v["xq_p"]) * (v["xq_p"] - v["xq_pp"]) / (v["xq_p"] - xl) ** 2
            v["kq"] = (v["xq"] - xl) / (v["xd"] - xl)
            if v["sat_a"] > 0.0 and (v["s10"] > 0.0 or v["s12"] > 0.0):
                raise CaseDataError(f"{where}.sat_a: give either the exponential (sat_a, "
                                    "sat_b, psi_t1) or the quadratic (s10, s12) saturation, "
                                    "not both", field=f"{where}.sat_a", value=v["sat_a"])
            v["sat_qa"], v["sat_qb"] = _quadratic_saturation(v["s10"], v["s12"], where)
        v["wb"] = 2.0 * math.pi * f_hz
        v["m"] = g.mva_base / base_mva
        v["on"] = 1.0
        v["e_p"] = 0.0
        rows.append(v)
    return stack_rows(rows)


# --------------------------------------------------------------------------- initialisation
def _dq_of(z: np.ndarray, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r = z * np.exp(-1j * (delta - np.pi / 2))
    return r.real, r.imag


def initial_state(model: str, p: Arrays, v_term: np.ndarray, s_term: np.ndarray
                  ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """Steady state of machines from their terminal voltage and power.

    Parameters
    ----------
    model : str
    p : mapping of arrays
        From :func:`machine_params`.
    v_term : complex ndarray
        Terminal voltage (pu).
    s_term : complex ndarray
        Electrical output P + jQ (pu on the machine base).

    Returns
    -------
    values : dict
        Own variables of the kernel (ω = 1).
    param_updates : dict
        Parameters set by initialisation (classical ``e_p``).
    efd0, tm0 : ndarray
        Field voltage and mechanical torque that hold the machines in equilibrium.
    """
    i = np.conj(s_term / v_term)
    ra = p["ra_pu"]
    updates: dict[str, np.ndarray] = {}
    if model == "classical":
        e = v_term + (ra + 1j * p["xd_p"]) * i
        delta = np.angle(e)
        i_d, i_q = _dq_of(i, delta)
        updates["e_p"] = np.abs(e)
        vals = {"delta": delta, "omega": np.ones_like(delta), "id": i_d, "iq": i_q}
        tm0 = updates["e_p"] * i_q
        return vals, updates, np.zeros_like(delta), tm0
    if model == "fifth_order":
        delta = np.angle(v_term + (ra + 1j * p["xq"]) * i)
        vd, vq = _dq_of(v_term, delta)
        i_d, i_q = _dq_of(i, delta)
        eq_pp = vq + ra * i_q + p["xd_pp"] * i_d
        ed_pp = vd + ra * i_d - p["xq_pp"] * i_q
        eq_p = eq_pp + (p["xd_p"] - p["xd_pp"]) * i_d
        efd = eq_p + (p["xd"] - p["xd_p"]) * i_d
        te = eq_pp * i_q + ed_pp * i_d + (p["xq_pp"] - p["xd_pp"]) * i_d * i_q
        vals = {"delta": delta, "omega": np.ones_like(delta), "eq_p": eq_p, "eq_pp": eq_pp,
                "ed_pp": ed_pp, "id": i_d, "iq": i_q}
        return vals, updates, efd, te
    if model == "genrou":
        # Saturation scales the q-axis reactance; |ψ''| depends on δ only when x''q ≠ x''d,
        # so a short fixed-point iteration on δ covers both cases.
        xq_sat = p["xq"].copy()
        for _ in range(100):
            delta = np.angle(v_term + (ra + 1j * xq_sat) * i)
            vd, vq = _dq_of(v_term, delta)
            i_d, i_q = _dq_of(i, delta)
            psd = vq + ra * i_q + p["xd_pp"] * i_d
            psq = -(vd + ra * i_d - p["xq_pp"] * i_q)
            psi = np.maximum(np.hypot(psd, psq), 1e-6)
            psi_i, _ = saturation_increment(psi, p)
            sat = psi_i / psi
            new = p["xq_pp"] + (p["xq"] - p["xq_pp"]) / (1.0 + p["kq"] * sat)
            if np.max(np.abs(new - xq_sat)) < 1e-14:
                xq_sat = new
                break
            xq_sat = new
        delta = np.angle(v_term + (ra + 1j * xq_sat) * i)
        vd, vq = _dq_of(v_term, delta)
        i_d, i_q = _dq_of(i, delta)
        psd = vq + ra * i_q + p["xd_pp"] * i_d
        psq = -(vd + ra * i_d - p["xq_pp"] * i_q)
        psi = np.maximum(np.hypot(psd, psq), 1e-6)
        psi_i, _ = saturation_increment(psi, p)
        sat = psi_i / psi
        xl = p["xl"]
        eq_p = psd + (p["xd_p"] - p["xd_pp"]) * i_d
        psi_kd = eq_p - (p["xd_p"] - xl) * i_d
        efd = eq_p + (p["xd"] - p["xd_p"]) * i_d + psd * sat
        ed_p = (p["xq"] - p["xq_p"]) * i_q + psq * sat * p["kq"]
        psi_kq = -ed_p - (p["xq_p"] - xl) * i_q
        te = psd * i_q - psq * i_d + (p["xq_pp"] - p["xd_pp"]) * i_d * i_q
        vals = {"delta": delta, "omega": np.ones_like(delta), "eq_p": eq_p, "ed_p": ed_p,
                "psi_kd": psi_kd, "psi_kq": psi_kq, "id": i_d, "iq": i_q}
        return vals, updates, efd, te
    raise CaseDataError(f"machine model {model!r}: no dynamic model", field="machine.model",
                        value=model)


def terminal_quantities(model: str, p: Arrays, v: Arrays) -> dict[str, np.ndarray]:
    """Electrical output of machines (pu on the **system** base) and terminal voltage.

    Works on arrays of any shape (e.g. time × machines).

    Returns
    -------
    dict
        ``pg``, ``qg`` (system base), ``vt`` (pu), ``te`` (machine base).
    """
    s, c = np.sin(v["delta"]), np.cos(v["delta"])
    vd = v["v_re"] * s - v["v_im"] * c
    vq = v["v_re"] * c + v["v_im"] * s
    i_d, i_q = v["id"], v["iq"]
    pg = (vd * i_d + vq * i_q) * p["m"]
    qg = (vq * i_d - vd * i_q) * p["m"]
    return {"pg": pg, "qg": qg, "vt": np.hypot(v["v_re"], v["v_im"])}
