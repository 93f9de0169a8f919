"""Dynamic models of PSS/E (and ANDES, which uses the same names) onto pssynth models.

Each function takes the parameters of one source model by their PSS/E names (as listed
in the PSS/E Program Application Guide, ``CON`` and ``ICON`` order) and returns a
:class:`Mapping`: the pssynth :class:`~pssynth.powersys.case.Device` (or ``None`` when
refused), the action (``mapped``, ``substituted``, ``refused``) and the reason.

Mapping table
-------------
========  ============  ===========  ====================================================
source    pssynth       action       notes
========  ============  ===========  ====================================================
GENCLS    classical     mapped       x'd from the generator's ZSORCE X (ZX), Ra from ZR
GENROU    genrou        mapped       S(1.0), S(1.2) → s10, s12; Ra from ZR
GENSAL    fifth_order   substituted  salient-pole GENSAL has no q-axis transient winding
                                     either; its quadratic d-axis saturation is dropped
IEEEX1    dc1a          mapped       SE points fitted exactly by aex·exp(bex·E); KE = 0
ESDC1A    dc1a          mapped         means "computed at initialisation"
EXDC2     dc1a          substituted  VRMAX·Vt, VRMIN·Vt limits taken at Vt = 1 pu
SEXS      st1a          mapped       TA/TB·TB → tc_s, TB → tb_s, K → ka, TE → ta_s
ESST1A    st1a          substituted  Vt-scaled / KC·Ifd limits at Vt = 1, Ifd = 0; second
                                     lead-lag, rate feedback, current limit dropped
EXST1     exst1         mapped       rate feedback and input limits kept; the KC·Ifd term
                                     of the field limits dropped (substituted when KC ≠ 0)
ESST3A    esst3a        mapped       compound source VE, FEX(IN), VB, inner loop VM;
                                     GENROU machines only (field current XadIfd)
TGOV1     tgov1         mapped
TGOV1N    tgov1         mapped       ANDES's TGOV1 with the reference added after the
                                     gain 1/R: the same dynamics (tgov1's own form)
IEEEG1    ieeeg1        mapped       the same blocks (high-pressure shaft); the servo rate
                                     limits UO/UC dropped (substituted then)
ST2CUT    st2cut        mapped       one input (MODE, every code as IEEEST's); a second
                                     input (MODE2 ≠ 0) refused
IEEEST    leadlag /     mapped       speed with filters A1..A6 zero: leadlag; else ieeest
          ieeest                     (the whole transfer function) with its input code:
                                     speed, bus frequency (ANDES BusFreq), electrical
                                     power, Tm − Tm0, bus voltage, dV/dt (filtered)
========  ============  ===========  ====================================================
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Mapping as TMapping

from pssynth.errors import PssynthWarning
from pssynth.powersys.case import Device

#: PSS/E parameter names of the supported models, in the order of the dyr records.
DYR_PARAMS: dict[str, tuple[str, ...]] = {
    "GENCLS": ("H", "D"),
    "GENROU": ("TD0P", "TD0PP", "TQ0P", "TQ0PP", "H", "D", "XD", "XQ", "XDP", "XQP",
               "XDPP", "XL", "S10", "S12"),
    "GENSAL": ("TD0P", "TD0PP", "TQ0PP", "H", "D", "XD", "XQ", "XDP", "XDPP", "XL", "S10",
               "S12"),
    "IEEEX1": ("TR", "KA", "TA", "TB", "TC", "VRMAX", "VRMIN", "KE", "TE", "KF", "TF1",
               "SWITCH", "E1", "SE1", "E2", "SE2"),
    "ESDC1A": ("TR", "KA", "TA", "TB", "TC", "VRMAX", "VRMIN", "KE", "TE", "KF", "TF1",
               "SWITCH", "E1", "SE1", "E2", "SE2"),
    "EXDC2": ("TR", "KA", "TA", "TB", "TC", "VRMAX", "VRMIN", "KE", "TE", "KF", "TF1",
              "SWITCH", "E1", "SE1", "E2", "SE2"),
    "SEXS": ("TATB", "TB", "K", "TE", "EMIN", "EMAX"),
    "ESST1A": ("UEL", "VOS", "TR", "VIMAX", "VIMIN", "TC", "TB", "TC1", "TB1", "KA", "TA",
               "VAMAX", "VAMIN", "VRMAX", "VRMIN", "KC", "KF", "TF", "KLR", "ILR"),
    "EXST1": ("TR", "VIMAX", "VIMIN", "TC", "TB", "KA", "TA", "VRMAX", "VRMIN", "KC", "KF",
              "TF"),
    "ESST3A": ("TR", "VIMAX", "VIMIN", "KM", "TC", "TB", "KA", "TA", "VRMAX", "VRMIN", "KG",
               "KP", "KI", "VBMAX", "KC", "XL", "VGMAX", "THETAP", "TM", "VMMAX", "VMMIN"),
    "TGOV1": ("R", "T1", "VMAX", "VMIN", "T2", "T3", "DT"),
    "TGOV1N": ("R", "T1", "VMAX", "VMIN", "T2", "T3", "DT"),
    "IEEEG1": ("JBUS", "M", "K", "T1", "T2", "T3", "UO", "UC", "PMAX", "PMIN", "T4", "K1",
               "K2", "T5", "K3", "K4", "T6", "K5", "K6", "T7", "K7", "K8"),
    "ST2CUT": ("MODE", "BUSR", "MODE2", "BUSR2", "K1", "K2", "T1", "T2", "T3", "T4", "T5",
               "T6", "T7", "T8", "T9", "T10", "LSMAX", "LSMIN", "VCU", "VCL"),
    "IEEEST": ("IC", "IB", "A1", "A2", "A3", "A4", "A5", "A6", "T1", "T2", "T3", "T4", "T5",
               "T6", "KS", "LSMAX", "LSMIN", "VCU", "VCL"),
}

#: Integer parameters (PSS/E ICONs) of the models above.
DYR_ICONS: frozenset[str] = frozenset({"UEL", "VOS", "JBUS", "M", "IC", "IB", "MODE",
                                       "BUSR", "MODE2", "BUSR2"})

#: Device family of each supported model.
FAMILY: dict[str, str] = {
    "GENCLS": "machine", "GENROU": "machine", "GENSAL": "machine",
    "IEEEX1": "exciter", "ESDC1A": "exciter", "EXDC2": "exciter", "SEXS": "exciter",
    "ESST1A": "exciter", "EXST1": "exciter", "ESST3A": "exciter",
    "TGOV1": "governor", "TGOV1N": "governor", "IEEEG1": "governor",
    "IEEEST": "pss", "ST2CUT": "pss",
}


@dataclass(frozen=True)
class Mapping:
    """The result of mapping one source model.

    Attributes
    ----------
    device : Device or None
        The pssynth device (None when refused).
    action : {"mapped", "substituted", "refused"}
    detail : str
        What was done; for substitutions and refusals, why.
    """

    device: Device | None
    action: str
    detail: str


def _result(device: Device, exact_note: str, reasons: list[str]) -> Mapping:
    if reasons:
        return Mapping(device, "substituted", "; ".join(reasons))
    return Mapping(device, "mapped", exact_note)


# --------------------------------------------------------------------- machines
def machine_gencls(p: TMapping[str, float], *, xd_p: float, ra: float = 0.0,
                   label: str = "") -> Mapping:
    """GENCLS (H, D) with x'd and Ra from the generator's source impedance → classical."""
    dev = Device("machine", "classical",
                 {"h_s": p["H"], "d_pu": p["D"], "xd_p": xd_p, "ra_pu": ra}, label=label)
    return Mapping(dev, "mapped", f"GENCLS → classical (x'd = {xd_p:g} from ZSORCE X)")


def machine_genrou(p: TMapping[str, float], *, ra: float = 0.0, xq_pp: float | None = None,
                   label: str = "") -> Mapping:
    """GENROU → genrou, exact (quadratic saturation through S(1.0), S(1.2)).

    Parameters
    ----------
    p : mapping
        PSS/E names (see :data:`DYR_PARAMS`).
    ra : float
        Armature resistance (the generator's ZSORCE R in PSS/E).
    xq_pp : float, optional
        q-axis subtransient reactance when the source gives its own (ANDES ``xq2``).
    """
    params = {"h_s": p["H"], "d_pu": p["D"], "ra_pu": ra, "xd": p["XD"], "xq": p["XQ"],
              "xd_p": p["XDP"], "xq_p": p["XQP"], "xd_pp": p["XDPP"], "xl": p["XL"],
              "td0_p_s": p["TD0P"], "tq0_p_s": p["TQ0P"], "td0_pp_s": p["TD0PP"],
              "tq0_pp_s": p["TQ0PP"], "s10": p["S10"], "s12": p["S12"]}
    reasons = []
    if xq_pp is not None and abs(xq_pp - p["XDPP"]) > 1e-12:
        params["xq_pp"] = xq_pp
    dev = Device("machine", "genrou", params, label=label)
    note = "GENROU → genrou (same parameters; S(1.0), S(1.2) → s10, s12)"
    xpp = min(p["XDPP"], params.get("xq_pp", p["XDPP"]))
    if p["XL"] > xpp:
        # as ANDES (its GENROU checks xl <= xd2 and only warns): kept as given
        msg = (f"{label or 'GENROU'}: unusual xl = {p['XL']:g} > x''d = {p['XDPP']:g} "
               f"(x''q = {params.get('xq_pp', p['XDPP']):g}); kept as given, as ANDES does "
               "(an equivalent machine)")
        warnings.warn(msg, PssynthWarning, stacklevel=2)
        note += f"; warning: xl = {p['XL']:g} > x''d = {p['XDPP']:g} kept as given"
    return _result(dev, note, reasons)


def machine_gensal(p: TMapping[str, float], *, ra: float = 0.0, label: str = "") -> Mapping:
    """GENSAL → fifth_order (substituted: its d-axis saturation is not represented)."""
    params = {"h_s": p["H"], "d_pu": p["D"], "ra_pu": ra, "xd": p["XD"], "xq": p["XQ"],
              "xd_p": p["XDP"], "xd_pp": p["XDPP"], "xq_pp": p["XDPP"], "xl": p["XL"],
              "td0_p_s": p["TD0P"], "td0_pp_s": p["TD0PP"], "tq0_pp_s": p["TQ0PP"]}
    dev = Device("machine", "fifth_order", params, label=label)
    reasons = ["GENSAL → fifth_order: same states and parameters (x''q = x''d as in "
               "GENSAL), but pssynth's fifth_order is the standard (Park) subtransient "
               "model, not GENSAL's flux-linkage formulation"]
    if p["S10"] > 0 or p["S12"] > 0:
        reasons.append(f"saturation S(1.0) = {p['S10']:g}, S(1.2) = {p['S12']:g} dropped "
                       "(fifth_order has none)")
    return Mapping(dev, "substituted", "; ".join(reasons))


# --------------------------------------------------------------------- exciters
def fit_saturation(e1: float, se1: float, e2: float, se2: float
                   ) -> tuple[float, float, str | None]:
    """Exponential saturation SE(E) = aex·exp(bex·E) through two points.

    Returns
    -------
    aex, bex : float
        Zero when there is no saturation (or when it cannot be represented).
    problem : str or None
        Why the points could not be fitted (then aex = bex = 0), else None.

    Notes
    -----
    E1 = 0 or E2 = 0, or SE1 = SE2 = 0, means "no saturation" (the PSS/E and ANDES
    convention). Two positive points with E2 ≠ E1 and SE rising with E are fitted exactly:
    bex = ln(SE2/SE1)/(E2 − E1), aex = SE1·exp(−bex·E1).
    """
    if e1 == 0.0 or e2 == 0.0 or (se1 == 0.0 and se2 == 0.0):
        return 0.0, 0.0, None
    if se1 <= 0.0 or se2 <= 0.0 or e1 == e2:
        return 0.0, 0.0, (f"saturation points (E1 = {e1:g}, SE1 = {se1:g}), (E2 = {e2:g}, "
                          f"SE2 = {se2:g}) cannot be fitted by aex·exp(bex·E); saturation "
                          "dropped")
    bex = math.log(se2 / se1) / (e2 - e1)
    if bex < 0.0:
        return 0.0, 0.0, (f"saturation falls with E (SE1 = {se1:g} at {e1:g}, SE2 = {se2:g} "
                          f"at {e2:g}); saturation dropped")
    aex = se1 * math.exp(-bex * e1)
    return aex, bex, None


def exciter_dc(model: str, p: TMapping[str, float], *, label: str = "") -> Mapping:
    """IEEEX1 / ESDC1A (mapped) and EXDC2 (substituted) → dc1a.

    Notes
    -----
    KE = 0 in the source means "computed so that VR = 0 at initialisation"; it maps to
    ``ke_computed = 1``. EXDC2 multiplies its regulator limits by the terminal voltage;
    dc1a has fixed limits, taken at Vt = 1 pu.
    """
    aex, bex, problem = fit_saturation(p["E1"], p["SE1"], p["E2"], p["SE2"])
    params = {"tr_s": p["TR"], "ka": p["KA"], "ta_s": p["TA"], "vr_max_pu": p["VRMAX"],
              "vr_min_pu": p["VRMIN"], "te_s": p["TE"], "kf": p["KF"], "tf_s": p["TF1"],
              "aex": aex, "bex": bex}
    reasons = []
    if p["KE"] == 0.0:
        params["ke_computed"] = 1.0
    else:
        params["ke_computed"] = 0.0
        params["ke"] = p["KE"]
    if p["TB"] > 0.0:
        params["tb_s"], params["tc_s"] = p["TB"], p["TC"]
    elif p["TC"] > 0.0:
        reasons.append(f"lead TC = {p['TC']:g} s without lag (TB = 0) dropped")
    if p["KF"] == 0.0 and p["TF1"] <= 0.0:
        params["tf_s"] = 1.0
    if problem:
        reasons.append(problem)
    if model == "EXDC2":
        reasons.insert(0, f"EXDC2 → dc1a: regulator limits VRMAX·Vt, VRMIN·Vt "
                          f"({p['VRMAX']:g}, {p['VRMIN']:g}) taken as fixed limits at "
                          "Vt = 1 pu")
    dev = Device("exciter", "dc1a", params, label=label)
    sat = ("no saturation" if aex == 0.0 else
           f"saturation aex = {aex:.6g}, bex = {bex:.6g} through (E1, SE1), (E2, SE2)")
    ke = "KE computed (KE = 0)" if p["KE"] == 0.0 else f"KE = {p['KE']:g}"
    return _result(dev, f"{model} → dc1a ({ke}; {sat})", reasons)


def exciter_sexs(p: TMapping[str, float], *, label: str = "") -> Mapping:
    """SEXS → st1a, exact: (1+s·TA)/(1+s·TB) · K/(1+s·TE), output limits EMIN/EMAX."""
    tb = p["TB"]
    params = {"ka": p["K"], "ta_s": p["TE"], "tb_s": tb, "tc_s": p["TATB"] * tb,
              "efd_max_pu": p["EMAX"], "efd_min_pu": p["EMIN"], "tr_s": 0.0}
    dev = Device("exciter", "st1a", params, label=label)
    return Mapping(dev, "mapped", f"SEXS → st1a (tc_s = TA/TB·TB = {p['TATB'] * tb:g} s, "
                   f"tb_s = TB, ka = K, ta_s = TE, no transducer lag)")


def _big(v: float) -> bool:
    return abs(v) >= 50.0


def exciter_static(model: str, p: TMapping[str, float], *, label: str = "") -> Mapping:
    """ESST1A / EXST1 → st1a (substituted; the features st1a lacks are listed)."""
    params = {"tr_s": p["TR"], "ka": p["KA"], "ta_s": p["TA"], "efd_max_pu": p["VRMAX"],
              "efd_min_pu": p["VRMIN"]}
    reasons = [f"{model} → st1a: field-voltage limits VRMAX·Vt − KC·Ifd, VRMIN·Vt taken as "
               f"fixed limits ({p['VRMAX']:g}, {p['VRMIN']:g}) at Vt = 1 pu, Ifd = 0"]
    if p["TB"] > 0.0:
        params["tb_s"], params["tc_s"] = p["TB"], p["TC"]
    elif p["TC"] > 0.0:
        reasons.append(f"lead TC = {p['TC']:g} s without lag dropped")
    if p.get("TB1", 0.0) > 0.0 and abs(p.get("TB1", 0.0) - p.get("TC1", 0.0)) > 1e-12:
        reasons.append(f"second lead-lag TC1/TB1 = {p['TC1']:g}/{p['TB1']:g} s dropped")
    if p["KF"] != 0.0:
        reasons.append(f"rate feedback KF = {p['KF']:g} dropped")
    if p["KC"] != 0.0:
        reasons.append(f"rectifier loading KC = {p['KC']:g} dropped")
    if p.get("KLR", 0.0) != 0.0:
        reasons.append(f"field current limiter KLR = {p['KLR']:g} dropped")
    if not (_big(p["VIMAX"]) and _big(p["VIMIN"])):
        reasons.append(f"input limits VIMAX/VIMIN = {p['VIMAX']:g}/{p['VIMIN']:g} dropped")
    if "VAMAX" in p and not (_big(p["VAMAX"]) and _big(p["VAMIN"])):
        reasons.append(f"VA limits {p['VAMAX']:g}/{p['VAMIN']:g} dropped")
    if p.get("VOS", 1) == 2:
        reasons.append("stabilizer input after the lead-lag (VOS = 2) moved to the summing "
                       "point")
    dev = Device("exciter", "st1a", params, label=label)
    return Mapping(dev, "substituted", "; ".join(reasons))


def exciter_exst1(p: TMapping[str, float], *, label: str = "") -> Mapping:
    """EXST1 → exst1 (rate feedback sKF/(1 + sTF) included).

    Notes
    -----
    The field-voltage limits VRMAX − KC·Ifd, VRMIN − KC·Ifd are taken at Ifd = 0 (named
    when KC ≠ 0); the input limits VIMAX/VIMIN are kept.
    """
    params = {"tr_s": p["TR"], "ka": p["KA"], "ta_s": p["TA"], "vr_max_pu": p["VRMAX"],
              "vr_min_pu": p["VRMIN"], "kf": p["KF"], "tf_s": p["TF"] if p["TF"] > 0 else 1.0,
              "vi_max_pu": p["VIMAX"], "vi_min_pu": p["VIMIN"]}
    reasons = []
    if p["KF"] > 0.0 and p["TF"] <= 0.0:
        return Mapping(None, "refused", f"EXST1 rate feedback KF = {p['KF']:g} with TF = "
                       f"{p['TF']:g}: a pure derivative (generator runs without exciter)")
    if p["TB"] > 0.0:
        params["tb_s"], params["tc_s"] = p["TB"], p["TC"]
    elif p["TC"] > 0.0:
        reasons.append(f"lead TC = {p['TC']:g} s without lag dropped")
    if p["KC"] != 0.0:
        reasons.append(f"rectifier loading KC = {p['KC']:g}: field-voltage limits VRMAX, "
                       "VRMIN taken at Ifd = 0")
    dev = Device("exciter", "exst1", params, label=label)
    return _result(dev, f"EXST1 → exst1 (rate feedback KF = {p['KF']:g}, TF = "
                   f"{p['TF']:g} s kept)", reasons)


def exciter_esst3a(p: TMapping[str, float], *, label: str = "") -> Mapping:
    """ESST3A → esst3a, exact (compound source, rectifier regulation, inner loop)."""
    params = {"tr_s": p["TR"], "vi_max_pu": p["VIMAX"], "vi_min_pu": p["VIMIN"],
              "km": p["KM"], "ka": p["KA"], "ta_s": p["TA"], "vr_max_pu": p["VRMAX"],
              "vr_min_pu": p["VRMIN"], "kg": p["KG"], "kp": p["KP"], "ki": p["KI"],
              "vb_max_pu": p["VBMAX"], "kc": p["KC"], "xl_pu": p["XL"],
              "vg_max_pu": p["VGMAX"], "theta_p_deg": p["THETAP"], "tm_s": p["TM"],
              "vm_max_pu": p["VMMAX"], "vm_min_pu": p["VMMIN"]}
    reasons = []
    if p["TB"] > 0.0:
        params["tb_s"], params["tc_s"] = p["TB"], p["TC"]
    elif p["TC"] > 0.0:
        reasons.append(f"lead TC = {p['TC']:g} s without lag dropped")
    if p["KM"] <= 0.0 or p["KA"] <= 0.0 or p["KP"] <= 0.0:
        return Mapping(None, "refused", f"ESST3A gains KM, KA, KP = {p['KM']:g}, "
                       f"{p['KA']:g}, {p['KP']:g} must be positive (generator runs without "
                       "exciter)")
    dev = Device("exciter", "esst3a", params, label=label)
    return _result(dev, "ESST3A → esst3a (same parameters; VE from the machine's dq "
                   "voltage and current, IN from its field current)", reasons)


# -------------------------------------------------------------------- governors
def governor_tgov1(p: TMapping[str, float], *, label: str = "", model: str = "TGOV1"
                   ) -> Mapping:
    """TGOV1 and ANDES's TGOV1N → tgov1, exact.

    Notes
    -----
    TGOV1N differs from TGOV1 only in where the reference enters (after the gain 1/R,
    TGOV1 before it): the valve input is Pref + (1 − ω)/R with a rescaled reference,
    which is tgov1's form; the linear and nonlinear dynamics are the same.
    """
    dev = Device("governor", "tgov1",
                 {"r_pu": p["R"], "t1_s": p["T1"], "v_max_pu": p["VMAX"],
                  "v_min_pu": p["VMIN"], "t2_s": p["T2"], "t3_s": p["T3"], "dt_pu": p["DT"]},
                 label=label)
    return Mapping(dev, "mapped", f"{model} → tgov1 (same parameters)")


def governor_ieeeg1(p: TMapping[str, float], *, label: str = "") -> Mapping:
    """IEEEG1 → ieeeg1 (the same blocks; both shafts' power on the one machine).

    Notes
    -----
    K, T1..T7, PMAX/PMIN as given; the high-pressure shaft's fractions K1, K3, K5, K7
    become f1..f4, divided by K1 + … + K8 when that sum is not 1 (as ANDES normalises;
    stated). The low-pressure shaft (K2, K4, K6, K8) drives a second machine, not
    modelled (stated when non-zero), as in ANDES without ``syn2``. The servo's rate
    limits UO/UC are not represented (stated unless wider than ±50 pu/s).
    """
    if p["K"] <= 0.0:
        return Mapping(None, "refused", f"IEEEG1 gain K = {p['K']:g} must be positive")
    if p["T3"] <= 0.0:
        return Mapping(None, "refused", f"IEEEG1 servo T3 = {p['T3']:g} must be positive")
    total = sum(p[f"K{k}"] for k in range(1, 9))
    frac = [p["K1"], p["K3"], p["K5"], p["K7"]]
    if total <= 0.0 or sum(frac) <= 0.0:
        return Mapping(None, "refused", "IEEEG1 high-pressure power fractions K1, K3, K5, "
                                        "K7 sum to zero")
    reasons = []
    lp = p["K2"] + p["K4"] + p["K6"] + p["K8"]
    if lp > 0.0:
        reasons.append(f"IEEEG1: low-pressure shaft fractions K2+K4+K6+K8 = {lp:g} (a "
                       "second machine) not applied")
    if p["UO"] < 50 or p["UC"] > -50:
        reasons.append(f"IEEEG1: valve rate limits UO/UC = {p['UO']:g}/{p['UC']:g} pu/s "
                       "dropped")
    if abs(total - 1.0) > 1e-6:
        reasons.append(f"IEEEG1: power fractions summed to {total:g}; normalised to 1")
    vals = {"k_pu": p["K"], "t1_s": p["T1"], "t2_s": p["T2"], "t3_s": p["T3"],
            "p_max_pu": p["PMAX"], "p_min_pu": p["PMIN"], "t4_s": p["T4"], "t5_s": p["T5"],
            "t6_s": p["T6"], "t7_s": p["T7"]}
    vals.update({f"f{k + 1}": f / total for k, f in enumerate(frac)})
    dev = Device("governor", "ieeeg1", vals, label=label)
    if reasons:
        return Mapping(dev, "substituted", "; ".join(reasons))
    return Mapping(dev, "mapped", "IEEEG1 → ieeeg1 (same blocks)")


# -------------------------------------------------------------------------- PSS
def pss_ieeest(p: TMapping[str, float], *, label: str = "",
               freq: tuple[float, float] = (0.02, 0.1),
               accel: tuple[float, float] = (1.0, 1.0)) -> Mapping:
    """IEEEST with any input code → leadlag or ieeest (see the module table).

    Parameters
    ----------
    p : mapping
        PSS/E names (:data:`DYR_PARAMS`); ``IC`` is the input code (ANDES ``MODE``).
    freq : (float, float)
        Tf, Tw (s) of the bus frequency measurement for input code 2 (ANDES BusFreq's
        defaults unless the source gives its own).
    accel : (float, float)
        k, c of the input code 4 signal k·(Tm − c·Te): PSS/E's accelerating power
        (1, 1, the default) or ANDES's Tm − Tm0 on the system base (S_machine/S_system, 0).

    Notes
    -----
    IEEEST is KS·sT5/(1+sT6) after two lead-lags and a filter; the leadlag model is
    K·sTw/(1+sTw), so tw = T6 and K = KS·T5/T6 (the same transfer function). Inputs other
    than speed are the signals of :mod:`pssynth.powersys.models.pss_input` (ANDES's
    definitions; code 6, dV/dt, through a derivative filter s/(1 + 0.02 s)).
    """
    from pssynth.powersys.models.pss_input import CODE_NAMES

    ic = int(p["IC"])
    filt = [p[f"A{k}"] for k in range(1, 7)]
    if ic not in CODE_NAMES:
        return Mapping(None, "refused", f"IEEEST input code {ic}: expected 1..6 (generator "
                       "runs without PSS)")
    if p["T5"] <= 0.0 or p["T6"] <= 0.0:
        return Mapping(None, "refused", f"IEEEST washout T5/T6 = {p['T5']:g}/{p['T6']:g} "
                       "is not a washout (generator runs without PSS)")
    for lead, lag in (("T1", "T2"), ("T3", "T4")):
        if p[lag] <= 0.0 and p[lead] > 0.0:
            return Mapping(None, "refused", f"IEEEST pure lead {lead} = {p[lead]:g} s "
                           f"without lag {lag} (generator runs without PSS)")
    if any(a < 0.0 for a in filt):
        return Mapping(None, "refused", "IEEEST filter A1..A6 has a negative "
                       "coefficient (generator runs without PSS)")
    reasons = []
    if any(a != 0.0 for a in filt) or ic != 1:
        # the whole IEEEST transfer function, filter and input signal included (exact)
        from pssynth.errors import CaseDataError
        from pssynth.powersys.models.pss import ieeest_controller

        params = {f"a{k}": filt[k - 1] for k in range(1, 7)}
        params.update({"t1_s": p["T1"], "t2_s": p["T2"], "t3_s": p["T3"], "t4_s": p["T4"],
                       "t5_s": p["T5"], "t6_s": p["T6"], "ks": p["KS"],
                       "vs_max_pu": p["LSMAX"], "vs_min_pu": p["LSMIN"],
                       "input_code": float(ic)})
        if ic == 2:
            params["freq_tf_s"], params["freq_tw_s"] = freq
        if ic == 4:
            params["input_scale"], params["pacc_te"] = accel
        try:
            ieeest_controller(params)
        except CaseDataError as exc:
            return Mapping(None, "refused", f"IEEEST: {exc} (generator runs without PSS)")
        dev = Device("pss", "ieeest", params, label=label)
        exact = (f"IEEEST → ieeest on {CODE_NAMES[ic]} (input code {ic}; filter A1..A6, "
                 "lead-lags, KS·sT5/(1 + sT6): the same transfer function)")
        if ic == 2:
            exact += (f"; bus frequency measured as ANDES's BusFreq (Tf = {freq[0]:g} s, "
                      f"Tw = {freq[1]:g} s)")
        if ic == 4:
            exact += ("; accelerating power Tm − Te (machine base), as PSS/E" if accel[1]
                      else f"; as ANDES: Tm − Tm0 on the system base ({accel[0]:g} × the "
                      "machine-base value)")
        if ic == 6:
            reasons.append("IEEEST input dV/dt (input code 6) through a derivative filter "
                           "s/(1 + 0.02 s) (ANDES differences one time step and has no "
                           "such term in its EIG)")
    else:
        params = {"tw_s": p["T6"], "k_pu": p["KS"] * p["T5"] / p["T6"], "t1_s": p["T1"],
                  "t2_s": p["T2"], "t3_s": p["T3"], "t4_s": p["T4"], "vs_max_pu": p["LSMAX"],
                  "vs_min_pu": p["LSMIN"]}
        dev = Device("pss", "leadlag", params, label=label)
        exact = "IEEEST → leadlag (tw = T6, K = KS·T5/T6)"
    if int(p.get("IB", 0)) != 0 and ic in (2, 5, 6):
        reasons.append(f"remote bus IB = {int(p['IB'])} for the bus signal: the "
                       "generator's own bus used")
    if p["VCU"] != 0.0 and abs(p["VCU"]) < 50 or p["VCL"] != 0.0 and abs(p["VCL"]) < 50:
        reasons.append(f"output cut-off on terminal voltage VCU/VCL = {p['VCU']:g}/"
                       f"{p['VCL']:g} dropped")
    return _result(dev, exact, [exact] + reasons if reasons else [])


def pss_st2cut(p: TMapping[str, float], *, label: str = "",
               freq: tuple[float, float] = (0.02, 0.1),
               accel: tuple[float, float] = (1.0, 1.0)) -> Mapping:
    """ST2CUT with its first input → st2cut (see :mod:`pssynth.powersys.models.pss_st2cut`).

    Notes
    -----
    ``freq`` and ``accel`` as in :func:`pss_ieeest`. A second input (MODE2 ≠ 0) is
    refused: the PSS slot reads one signal.
    """
    from pssynth.errors import CaseDataError
    from pssynth.powersys.models.pss_input import CODE_NAMES
    from pssynth.powersys.models.pss_st2cut import st2cut_controller

    ic, ic2 = int(p["MODE"]), int(p["MODE2"])
    if ic2 != 0:
        return Mapping(None, "refused", f"ST2CUT second input MODE2 = {ic2} "
                       f"({CODE_NAMES.get(ic2, 'unknown')}): pssynth's PSS slot reads one "
                       "signal; the generator runs without PSS")
    if ic not in CODE_NAMES:
        return Mapping(None, "refused", f"ST2CUT input MODE = {ic}: expected 1..6 (0: no "
                       "input, no stabilizing signal); the generator runs without PSS")
    if p["T4"] <= 0.0:
        return Mapping(None, "refused", f"ST2CUT washout T4 = {p['T4']:g} s is not a "
                       "washout (generator runs without PSS)")
    params = {"k1": p["K1"], "t1_s": p["T1"], "t3_s": p["T3"], "t4_s": p["T4"],
              **{f"t{k}_s": p[f"T{k}"] for k in range(5, 11)},
              "vs_max_pu": p["LSMAX"], "vs_min_pu": p["LSMIN"], "input_code": float(ic)}
    if ic == 2:
        params["freq_tf_s"], params["freq_tw_s"] = freq
    if ic == 4:
        params["input_scale"], params["pacc_te"] = accel
    try:
        st2cut_controller(params)
    except CaseDataError as exc:
        return Mapping(None, "refused", f"ST2CUT: {exc} (generator runs without PSS)")
    reasons = []
    if p["K1"] == 0.0:
        reasons.append("K1 = 0: the stabilizer's output is zero, as in the source")
    if p["VCU"] != 0.0 and abs(p["VCU"]) < 50 or p["VCL"] != 0.0 and abs(p["VCL"]) < 50:
        reasons.append(f"output cut-off on terminal voltage VCU/VCL = {p['VCU']:g}/"
                       f"{p['VCL']:g} dropped")
    if ic == 6:
        reasons.append("input dV/dt (MODE 6) through a derivative filter s/(1 + 0.02 s)")
    dev = Device("pss", "st2cut", params, label=label)
    exact = (f"ST2CUT → st2cut on {CODE_NAMES[ic]} (K1/(1 + sT1), T3·s/(1 + sT4), three "
             "lead-lags: the same transfer function)")
    if reasons:
        return Mapping(dev, "substituted" if any("dropped" in r or "filter" in r
                                                 for r in reasons) else "mapped",
                       "; ".join([exact] + reasons))
    return Mapping(dev, "mapped", exact)


def map_model(model: str, p: TMapping[str, float], *, label: str = "", xd_p: float = 0.0,
              ra: float = 0.0) -> Mapping:
    """Dispatch on the PSS/E model name (see :data:`DYR_PARAMS`)."""
    if model == "GENCLS":
        return machine_gencls(p, xd_p=xd_p, ra=ra, label=label)
    if model == "GENROU":
        return machine_genrou(p, ra=ra, label=label)
    if model == "GENSAL":
        return machine_gensal(p, ra=ra, label=label)
    if model in ("IEEEX1", "ESDC1A", "EXDC2"):
        return exciter_dc(model, p, label=label)
    if model == "SEXS":
        return exciter_sexs(p, label=label)
    if model == "ESST1A":
        return exciter_static(model, p, label=label)
    if model == "EXST1":
        return exciter_exst1(p, label=label)
    if model == "ESST3A":
        return exciter_esst3a(p, label=label)
    if model in ("TGOV1", "TGOV1N"):
        return governor_tgov1(p, label=label, model=model)
    if model == "IEEEG1":
        return governor_ieeeg1(p, label=label)
    if model == "IEEEST":
        return pss_ieeest(p, label=label)
    if model == "ST2CUT":
        return pss_st2cut(p, label=label)
    raise KeyError(model)


def classical_default(*, xd_p: float, ra: float = 0.0, label: str = "") -> Mapping:
    """The stated substitution for a generator without dynamic data.

    A classical machine with H = 5 s (assumed), D = 0, x'd = the source impedance X when
    given (else 0.3 pu assumed), no exciter, governor or PSS.
    """
    x = xd_p if xd_p > 0.0 else 0.3
    dev = Device("machine", "classical", {"h_s": 5.0, "xd_p": x, "ra_pu": max(ra, 0.0)},
                 label=label)
    src = "source impedance X" if xd_p > 0.0 else "assumed"
    return Mapping(dev, "substituted", f"no dynamic data: classical machine, H = 5 s "
                   f"(assumed), D = 0, x'd = {x:g} ({src}); no exciter, governor or PSS")
