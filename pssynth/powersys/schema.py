"""Parameter schemas of the device models a case can name.

Each device of a case (machine, exciter, governor, PSS) is a model name plus a flat
table of parameters. The schema below says, for every model, which parameters exist,
which are required, their defaults and the sign they must have. Units are in the names
(``_s`` seconds, ``_pu`` per unit on the device's own base); a parameter without suffix is
per unit on the machine base.

The schema is the single place where the case format and the dynamic models agree on
names: the dynamic models read parameters by these names, and the case validation
rejects any other name (so a misspelt or unknown unit is an error, not silently
ignored).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Sign = Literal["positive", "nonnegative", "any"]


@dataclass(frozen=True)
class Param:
    """One parameter of a device model.

    Parameters
    ----------
    name : str
        Field name, with its unit suffix.
    default : float or None
        Default value; ``None`` means the parameter is required.
    sign : {"positive", "nonnegative", "any"}
        Admissible sign.
    doc : str
        One-line description.
    """

    name: str
    default: float | None
    sign: Sign
    doc: str


def _p(name: str, default: float | None, sign: Sign, doc: str) -> Param:
    return Param(name, default, sign, doc)


_MACHINE_COMMON = (
    _p("h_s", None, "positive", "inertia constant H on machine base (Tm = 2H)"),
    _p("d_pu", 0.0, "nonnegative", "damping torque coefficient D (pu torque / pu speed)"),
    _p("ra_pu", 0.0, "nonnegative", "stator resistance"),
)

#: Parameters of each machine model. Time constants of the transient and
#: subtransient windings may be given as open-circuit values (``td0_p_s`` ...) or
#: short-circuit values (``td_p_s`` ...); see :func:`machine_open_circuit_constants`.
MACHINE_MODELS: dict[str, tuple[Param, ...]] = {
    "classical": _MACHINE_COMMON + (
        _p("xd_p", None, "positive", "d-axis transient reactance x'd"),
    ),
    "fifth_order": _MACHINE_COMMON + (
        _p("xd", None, "positive", "d-axis synchronous reactance"),
        _p("xq", None, "positive", "q-axis synchronous reactance"),
        _p("xd_p", None, "positive", "d-axis transient reactance x'd"),
        _p("xd_pp", None, "positive", "d-axis subtransient reactance x''d"),
        _p("xq_pp", None, "positive", "q-axis subtransient reactance x''q"),
        _p("xl", 0.0, "nonnegative", "stator leakage reactance"),
        _p("td0_p_s", 0.0, "nonnegative", "d-axis transient open-circuit time constant T'd0"),
        _p("td0_pp_s", 0.0, "nonnegative", "d-axis subtransient open-circuit T''d0"),
        _p("tq0_pp_s", 0.0, "nonnegative", "q-axis subtransient open-circuit T''q0"),
        _p("td_p_s", 0.0, "nonnegative", "d-axis transient short-circuit time constant T'd"),
        _p("td_pp_s", 0.0, "nonnegative", "d-axis subtransient short-circuit T''d"),
        _p("tq_pp_s", 0.0, "nonnegative", "q-axis subtransient short-circuit T''q"),
    ),
    "genrou": _MACHINE_COMMON + (
        _p("xd", None, "positive", "d-axis synchronous reactance"),
        _p("xq", None, "positive", "q-axis synchronous reactance"),
        _p("xd_p", None, "positive", "d-axis transient reactance x'd"),
        _p("xq_p", None, "positive", "q-axis transient reactance x'q"),
        _p("xd_pp", None, "positive", "subtransient reactance x''d (= x''q)"),
        _p("xq_pp", 0.0, "nonnegative", "q-axis subtransient reactance (0: equal to x''d)"),
        _p("xl", None, "positive", "stator leakage reactance"),
        _p("td0_p_s", None, "positive", "d-axis transient open-circuit T'd0"),
        _p("tq0_p_s", None, "positive", "q-axis transient open-circuit T'q0"),
        _p("td0_pp_s", None, "positive", "d-axis subtransient open-circuit T''d0"),
        _p("tq0_pp_s", None, "positive", "q-axis subtransient open-circuit T''q0"),
        _p("s10", 0.0, "nonnegative", "saturation factor at 1.0 pu flux (quadratic GENROU form)"),
        _p("s12", 0.0, "nonnegative", "saturation factor at 1.2 pu flux"),
        _p("sat_a", 0.0, "nonnegative", "exponential saturation Asat (Kundur form)"),
        _p("sat_b", 0.0, "nonnegative", "exponential saturation Bsat (Kundur form)"),
        _p("psi_t1", 0.8, "positive", "flux at which exponential saturation starts (Kundur psiT1)"),
    ),
}

EXCITER_MODELS: dict[str, tuple[Param, ...]] = {
    "none": (),
    "dc1a": (
        _p("tr_s", 0.0, "nonnegative", "voltage transducer time constant (0: no state)"),
        _p("ka", None, "positive", "regulator gain KA"),
        _p("ta_s", None, "positive", "regulator time constant TA"),
        _p("tb_s", 0.0, "nonnegative", "lead-lag lag time constant TB (0: no lead-lag)"),
        _p("tc_s", 0.0, "nonnegative", "lead-lag lead time constant TC"),
        _p("vr_max_pu", None, "any", "regulator output upper limit"),
        _p("vr_min_pu", None, "any", "regulator output lower limit"),
        _p("ke", 0.0, "any", "exciter constant KE (used only when ke_computed = 0)"),
        _p("ke_computed", 1.0, "nonnegative",
           "1: KE set at initialisation so that VR = 0 in steady state; 0: use ke"),
        _p("te_s", None, "positive", "exciter time constant TE"),
        _p("kf", None, "nonnegative", "rate feedback gain KF"),
        _p("tf_s", None, "positive", "rate feedback time constant TF"),
        _p("aex", 0.0, "nonnegative", "saturation SE(Efd) = aex * exp(bex * Efd)"),
        _p("bex", 0.0, "nonnegative", "saturation exponent"),
    ),
    "st1a": (
        _p("tr_s", 0.0, "nonnegative", "voltage transducer time constant (0: no state)"),
        _p("ka", None, "positive", "regulator gain KA"),
        _p("ta_s", 0.0, "nonnegative", "regulator time constant TA (0: no state)"),
        _p("tb_s", 0.0, "nonnegative", "transient gain reduction lag TB (0: none)"),
        _p("tc_s", 0.0, "nonnegative", "transient gain reduction lead TC"),
        _p("efd_max_pu", 99.0, "any", "field voltage upper limit"),
        _p("efd_min_pu", -99.0, "any", "field voltage lower limit"),
    ),
    # IEEE EXST1 (ANDES / PSS/E): ST1A-type with its rate feedback sKF/(1 + sTF)
    "exst1": (
        _p("tr_s", 0.0, "nonnegative", "voltage transducer time constant (0: no state)"),
        _p("ka", None, "positive", "regulator gain KA"),
        _p("ta_s", 0.0, "nonnegative", "regulator time constant TA (0: no state)"),
        _p("tb_s", 0.0, "nonnegative", "lead-lag lag TB (0: none)"),
        _p("tc_s", 0.0, "nonnegative", "lead-lag lead TC"),
        _p("vr_max_pu", 99.0, "any", "field voltage upper limit VRMAX"),
        _p("vr_min_pu", -99.0, "any", "field voltage lower limit VRMIN"),
        _p("kf", 0.0, "nonnegative", "rate feedback gain KF"),
        _p("tf_s", 1.0, "nonnegative", "rate feedback time constant TF (> 0 when KF > 0)"),
        _p("vi_max_pu", 99.0, "any", "input limit VIMAX"),
        _p("vi_min_pu", -99.0, "any", "input limit VIMIN"),
    ),
    # IEEE ESST3A (ANDES / PSS/E): compound-source static exciter, GENROU machines only
    "esst3a": (
        _p("tr_s", 0.0, "nonnegative", "voltage transducer time constant (0: no state)"),
        _p("vi_max_pu", 99.0, "any", "input limit VIMAX"),
        _p("vi_min_pu", -99.0, "any", "input limit VIMIN"),
        _p("km", None, "positive", "inner loop gain KM"),
        _p("tc_s", 0.0, "nonnegative", "lead-lag lead TC"),
        _p("tb_s", 0.0, "nonnegative", "lead-lag lag TB (0: none)"),
        _p("ka", None, "positive", "regulator gain KA"),
        _p("ta_s", 0.0, "nonnegative", "regulator time constant TA (0: no state)"),
        _p("vr_max_pu", 99.0, "any", "regulator output upper limit VRMAX"),
        _p("vr_min_pu", -99.0, "any", "regulator output lower limit VRMIN"),
        _p("kg", 0.0, "nonnegative", "feedback gain KG of the inner loop"),
        _p("kp", None, "positive", "potential circuit gain KP"),
        _p("ki", 0.0, "nonnegative", "current circuit gain KI"),
        _p("vb_max_pu", 99.0, "positive", "power source upper limit VBMAX"),
        _p("kc", 0.0, "nonnegative", "rectifier loading factor KC"),
        _p("xl_pu", 0.0, "nonnegative", "reactance XL of the compound source"),
        _p("vg_max_pu", 99.0, "any", "inner loop feedback upper limit VGMAX"),
        _p("theta_p_deg", 0.0, "any", "potential circuit phase angle THETAP (degrees)"),
        _p("tm_s", 0.0, "nonnegative", "inner loop time constant TM (0: no state)"),
        _p("vm_max_pu", 99.0, "any", "inner loop output upper limit VMMAX"),
        _p("vm_min_pu", 0.0, "any", "inner loop output lower limit VMMIN"),
    ),
}

GOVERNOR_MODELS: dict[str, tuple[Param, ...]] = {
    "none": (),
    "thermal": (
        _p("r_pu", None, "positive", "droop R (pu speed / pu power on machine base)"),
        _p("t1_s", None, "positive", "lead-lag lag time constant T1"),
        _p("t2_s", 0.0, "nonnegative", "lead-lag lead time constant T2"),
        _p("tg_s", None, "positive", "valve/turbine time constant TG"),
        _p("p_max_pu", 1.0, "positive", "output upper limit (pu of machine rating)"),
        _p("p_min_pu", 0.0, "any", "output lower limit"),
    ),
    "tgov1": (
        _p("r_pu", None, "positive", "droop R"),
        _p("t1_s", None, "positive", "valve time constant T1"),
        _p("t2_s", 0.0, "nonnegative", "reheater lead T2"),
        _p("t3_s", None, "positive", "reheater lag T3"),
        _p("v_max_pu", 1.0, "any", "valve upper limit"),
        _p("v_min_pu", 0.0, "any", "valve lower limit"),
        _p("dt_pu", 0.0, "nonnegative", "turbine damping Dt"),
    ),
    # IEEEG1: K (1 + sT2)/(1 + sT1) → servo 1/(1 + sT3) → stages T4..T7 (fractions f1..f4)
    "ieeeg1": (
        _p("k_pu", None, "positive", "gain K = 1/R"),
        _p("t1_s", 0.0, "nonnegative", "governor lag T1"),
        _p("t2_s", 0.0, "nonnegative", "governor lead T2"),
        _p("t3_s", None, "positive", "servo time constant T3"),
        _p("p_max_pu", 1.0, "any", "gate upper limit PMAX"),
        _p("p_min_pu", 0.0, "any", "gate lower limit PMIN"),
        _p("t4_s", 0.0, "nonnegative", "steam chest time constant T4"),
        _p("t5_s", 0.0, "nonnegative", "second stage (reheater) time constant T5"),
        _p("t6_s", 0.0, "nonnegative", "third stage time constant T6"),
        _p("t7_s", 0.0, "nonnegative", "fourth stage time constant T7"),
        _p("f1", 1.0, "nonnegative", "power fraction after T4 (K1)"),
        _p("f2", 0.0, "nonnegative", "power fraction after T5 (K3)"),
        _p("f3", 0.0, "nonnegative", "power fraction after T6 (K5)"),
        _p("f4", 0.0, "nonnegative", "power fraction after T7 (K7)"),
    ),
    # PST's tg: 1/R · 1/(1 + sTs) · (1 + sT3)/(1 + sTc) · (1 + sT4)/(1 + sT5)
    "pst_tg": (
        _p("r_pu", None, "positive", "droop R (PST gives 1/R)"),
        _p("t_max_pu", 1.0, "positive", "maximum power order Tmax (machine base)"),
        _p("ts_s", 0.0, "nonnegative", "servo time constant Ts"),
        _p("tc_s", 0.0, "nonnegative", "governor lag Tc"),
        _p("t3_s", 0.0, "nonnegative", "governor lead T3 (transient gain)"),
        _p("t4_s", 0.0, "any", "turbine (HP section) lead T4 (< 0: hydro water hammer)"),
        _p("t5_s", 0.0, "nonnegative", "reheater lag T5"),
    ),
}

PSS_MODELS: dict[str, tuple[Param, ...]] = {
    "none": (),
    "leadlag": (
        _p("tw_s", None, "positive", "washout time constant Tw"),
        _p("k_pu", None, "any", "gain K (pu VS / pu speed)"),
        _p("t1_s", 0.0, "nonnegative", "first lead time constant"),
        _p("t2_s", 0.0, "nonnegative", "first lag time constant (0: no first stage)"),
        _p("t3_s", 0.0, "nonnegative", "second lead time constant"),
        _p("t4_s", 0.0, "nonnegative", "second lag time constant (0: no second stage)"),
        _p("vs_max_pu", 99.0, "any", "output upper limit"),
        _p("vs_min_pu", -99.0, "any", "output lower limit"),
    ),
    # IEEE ST (PSS/E IEEEST) on rotor speed: filter, two lead-lags, KS, washout sT5/(1+sT6)
    "ieeest": (
        _p("a1", 0.0, "nonnegative", "filter denominator 1 + A1 s + A2 s²: A1 (s)"),
        _p("a2", 0.0, "nonnegative", "filter A2 (s²)"),
        _p("a3", 0.0, "nonnegative", "filter denominator 1 + A3 s + A4 s²: A3 (s)"),
        _p("a4", 0.0, "nonnegative", "filter A4 (s²)"),
        _p("a5", 0.0, "nonnegative", "filter numerator 1 + A5 s + A6 s²: A5 (s)"),
        _p("a6", 0.0, "nonnegative", "filter A6 (s²)"),
        _p("t1_s", 0.0, "nonnegative", "first lead T1"),
        _p("t2_s", 0.0, "nonnegative", "first lag T2"),
        _p("t3_s", 0.0, "nonnegative", "second lead T3"),
        _p("t4_s", 0.0, "nonnegative", "second lag T4"),
        _p("t5_s", None, "positive", "washout numerator T5 (KS·sT5/(1 + sT6))"),
        _p("t6_s", None, "positive", "washout time constant T6"),
        _p("ks", None, "any", "gain KS (pu VS / pu speed)"),
        _p("vs_max_pu", 99.0, "any", "output upper limit LSMAX"),
        _p("vs_min_pu", -99.0, "any", "output lower limit LSMIN"),
        _p("input_code", 1.0, "positive", "input signal (IEEEST MODE): 1 speed, 2 bus "
           "frequency, 3 electrical power, 4 accelerating power (Tm − Tm0), 5 bus voltage, "
           "6 dV/dt"),
        _p("input_scale", 1.0, "positive", "input 4: factor k of k·(Tm − c·Te) (ANDES: "
           "machine/system MVA ratio, its system-base Tm)"),
        _p("pacc_te", 0.0, "nonnegative", "input 4: c of k·(Tm − c·Te) (0: ANDES Tm − Tm0; "
           "1: PSS/E accelerating power)"),
        _p("td_s", 0.02, "positive", "input 6: derivative filter s/(1 + s·Td) time constant"),
        _p("freq_tf_s", 0.02, "nonnegative", "input 2: bus frequency measurement filter Tf"),
        _p("freq_tw_s", 0.1, "positive", "input 2: bus frequency measurement washout Tw"),
    ),
    # ST2CUT (ANDES / PSS/E) with one input: K1/(1 + sT1), washout T3·s/(1 + sT4), 3 lead-lags
    "st2cut": (
        _p("k1", None, "any", "transducer gain K1"),
        _p("t1_s", 0.0, "nonnegative", "transducer lag T1"),
        _p("t3_s", None, "nonnegative", "washout numerator T3 (T3·s/(1 + sT4))"),
        _p("t4_s", None, "positive", "washout time constant T4"),
        _p("t5_s", 0.0, "nonnegative", "first lead T5"),
        _p("t6_s", 0.0, "nonnegative", "first lag T6"),
        _p("t7_s", 0.0, "nonnegative", "second lead T7"),
        _p("t8_s", 0.0, "nonnegative", "second lag T8"),
        _p("t9_s", 0.0, "nonnegative", "third lead T9"),
        _p("t10_s", 0.0, "nonnegative", "third lag T10"),
        _p("vs_max_pu", 99.0, "any", "output upper limit LSMAX"),
        _p("vs_min_pu", -99.0, "any", "output lower limit LSMIN"),
        _p("input_code", 1.0, "positive", "input signal MODE (as ieeest's input_code)"),
        _p("input_scale", 1.0, "positive", "input 4: k of k·(Tm − c·Te)"),
        _p("pacc_te", 0.0, "nonnegative", "input 4: c of k·(Tm − c·Te)"),
        _p("td_s", 0.02, "positive", "input 6: derivative filter time constant"),
        _p("freq_tf_s", 0.02, "nonnegative", "input 2: bus frequency measurement filter Tf"),
        _p("freq_tw_s", 0.1, "positive", "input 2: bus frequency measurement washout Tw"),
    ),
}

DEVICE_FAMILIES: dict[str, dict[str, tuple[Param, ...]]] = {
    "machine": MACHINE_MODELS,
    "exciter": EXCITER_MODELS,
    "governor": GOVERNOR_MODELS,
    "pss": PSS_MODELS,
}


def machine_open_circuit_constants(params: dict[str, float]) -> dict[str, float]:
    """Open-circuit time constants of a fifth-order machine.

    Parameters
    ----------
    params : dict
        Machine parameters of the ``fifth_order`` model.

    Returns
    -------
    dict
        ``td0_p_s``, ``td0_pp_s``, ``tq0_pp_s`` in seconds.

    Notes
    -----
    When short-circuit values are given (the usual convention of the Erlich group's
    data, assumed for the dissertation's Appendix C), they are converted with
    T'd0 = T'd·xd/x'd, T''d0 = T''d·x'd/x''d, T''q0 = T''q·xq/x''q.
    """
    out = {}
    pairs = (("td0_p_s", "td_p_s", params["xd"] / params["xd_p"]),
             ("td0_pp_s", "td_pp_s", params["xd_p"] / params["xd_pp"]),
             ("tq0_pp_s", "tq_pp_s", params["xq"] / params["xq_pp"]))
    for oc, sc, ratio in pairs:
        if params.get(oc, 0.0) > 0.0:
            out[oc] = params[oc]
        else:
            out[oc] = params.get(sc, 0.0) * ratio
    return out
