"""Export of designed PSSs: PSS/E dyr records, and plain transfer-function / state-space files.

Every PSS slot holds washout × controller (:class:`~pssynth.powersys.models.pss.PssController`)::

    VS(s) = sTw/(1 + sTw) · K(s) · Δω(s),   K(s) = C (sI − A)⁻¹ B + D,   VS within [vs_min, vs_max]

Formats
-------
``dyr``  (:func:`to_dyr`)
    One PSS/E ``IEEEST`` record per generator, input rotor speed deviation (IC = 1)::

        VS = KS · (1 + A5 s + A6 s²)/((1 + A1 s + A2 s²)(1 + A3 s + A4 s²))
                · (1 + sT1)/(1 + sT2) · (1 + sT3)/(1 + sT4) · sT5/(1 + sT6) · Δω

    The washout is T5 = T6 = Tw, KS = K(0), and the poles and zeros of K(s) are placed
    exactly (no fitting): real stable poles become the lags T2, T4 with the real zeros as
    the leads T1, T3; what remains (complex pole pairs, more than two real poles, complex
    or right-half-plane zeros) goes into the IEEEST filter A1..A6. The transfer function
    is then equal to the controller's up to the rounding of the pole/zero computation
    (the record's comment states the measured largest relative error on 0.01–100 rad/s,
    ~1e-15 for distinct poles). Refused, with the reason: a controller with a pole or a
    zero at s = 0 (the factors are normalised to 1 at s = 0), an unstable pole (a lag with
    a negative time constant), or more dynamics than IEEEST holds (more than two lag
    stages plus two quadratic filter factors, more than two leads plus one quadratic).
    Limits: LSMAX/LSMIN = vs_max/vs_min (an unlimited side is written as ±9999); the
    voltage cut-offs VCU = VCL = 0 (off). pssynth's own dyr reader maps IEEEST records
    with A1..A6 = 0 back exactly (two real lead-lags, the round trip of the tests) and the
    others to its ``ieeest`` model, unless a filter coefficient is negative (then it
    refuses the record); PSS/E reads both. The realisation differs (IEEEST puts the
    washout last), the input–output behaviour does not: the only nonlinearity of both,
    the output limit, acts on the output.

``json``  (:func:`to_json`, read back by :func:`read_json`)
    Per generator: Tw, the limits, A, B, C, D of K(s), and the transfer function of K(s)
    and of washout × K(s) as numerator/denominator coefficients (descending powers of s).

``text``  (:func:`to_text`, read back by :func:`read_text`)
    The same content in a readable ``key = value`` form, one ``[generator]`` section each,
    matrices written row by row (``;`` between rows, ``,`` between entries).

Numbers are written with the shortest representation that reads back to the same
double (``repr``), so the json and text files re-read to the identical controllers.
"""

from __future__ import annotations

import json
import math
import os
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from pssynth.errors import CaseDataError, PssynthError
from pssynth.powersys.models.pss import PssController

FORMAT = "pssynth-pss-export"
VERSION = 1
#: Value written for an unlimited output limit in a dyr record.
DYR_UNLIMITED = 9999.0
#: Largest relative transfer-function error accepted for a dyr record.
DYR_RTOL = 1e-8
_CHECK_W = np.logspace(-2, 2, 41)   # rad/s


class ExportError(PssynthError):
    """A controller cannot be written in the requested format (CLI exit 1)."""


def controllers_of(design: Any) -> dict[str, PssController]:
    """The controllers of a Design (anything with ``.controllers``) or a mapping of them."""
    ctrl = getattr(design, "controllers", design)
    if not isinstance(ctrl, Mapping) or not ctrl:
        raise CaseDataError("export: expected a Design or a non-empty mapping {generator: "
                            "PssController}", field="design", value=type(design).__name__)
    for g, k in ctrl.items():
        if not isinstance(k, PssController):
            raise CaseDataError(f"export: controller of {g!r} is a {type(k).__name__}, not a "
                                "PssController", field=f"controllers.{g}", value=k)
    return dict(ctrl)


def _num(x: float) -> str:
    return repr(float(x))


# ------------------------------------------------------------------ transfer functions
def transfer_function(k: PssController, *, washout: bool = False
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of K(s) (or washout × K(s)), descending powers of s."""
    from scipy.signal import BadCoefficients, ss2tf

    if k.order == 0:
        num, den = np.array([float(k.D[0, 0])]), np.array([1.0])
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BadCoefficients)
            n, d = ss2tf(k.A, k.B, k.C, k.D)
        num, den = np.asarray(n[0], dtype=float), np.asarray(d, dtype=float)
        # ss2tf pads the numerator to the denominator's length; drop exact leading zeros
        while len(num) > 1 and num[0] == 0.0:
            num = num[1:]
    if washout:
        num = np.polymul(num, [k.tw_s, 0.0])
        den = np.polymul(den, [k.tw_s, 1.0])
    return num, den


# ------------------------------------------------------------------------ dyr (IEEEST)
@dataclass(frozen=True)
class IeeestRecord:
    """IEEEST parameters of one controller, with how exactly they represent it."""

    params: dict[str, float]
    max_rel_error: float
    notes: tuple[str, ...]

    @property
    def uses_filter(self) -> bool:
        return any(self.params[f"A{i}"] != 0.0 for i in range(1, 7))


def _pairs(roots: np.ndarray, tol: float = 1e-9) -> tuple[list[float], list[complex]]:
    """Real roots and one root of each complex-conjugate pair."""
    real, cplx = [], []
    for r in roots:
        if abs(r.imag) <= tol * max(1.0, abs(r)):
            real.append(float(r.real))
        elif r.imag > 0:
            cplx.append(complex(r))
    return sorted(real, key=lambda x: -x), cplx   # slowest (closest to 0) first


def _quad(r1: complex | float, r2: complex | float | None) -> tuple[float, float]:
    """(1 − s/r1)(1 − s/r2) = 1 + a s + b s²  (one real root: b = 0)."""
    if r2 is None:
        return -1.0 / float(np.real(r1)), 0.0
    a = -(1.0 / r1 + 1.0 / r2)
    b = 1.0 / (r1 * r2)
    return float(np.real(a)), float(np.real(b))


def ieeest_transfer(p: Mapping[str, float], s: np.ndarray) -> np.ndarray:
    """The IEEEST transfer function (speed input) at the complex points ``s``."""
    s = np.asarray(s, dtype=complex)
    filt = (1 + p["A5"] * s + p["A6"] * s ** 2) / (
        (1 + p["A1"] * s + p["A2"] * s ** 2) * (1 + p["A3"] * s + p["A4"] * s ** 2))
    ll = (1 + p["T1"] * s) / (1 + p["T2"] * s) * (1 + p["T3"] * s) / (1 + p["T4"] * s)
    return p["KS"] * filt * ll * s * p["T5"] / (1 + s * p["T6"])


def ieeest_of(k: PssController, *, rtol: float = DYR_RTOL) -> IeeestRecord:
    """The IEEEST parameters that represent ``k`` (see the module notes).

    Raises
    ------
    ExportError
        The controller has a pole or zero at s = 0, an unstable pole, more dynamics than
        IEEEST holds, or the placed record misses the controller by more than ``rtol``.
    """
    from scipy.signal import BadCoefficients, ss2zpk

    notes: list[str] = []
    p = {"IC": 1.0, "IB": 0.0, **{f"A{i}": 0.0 for i in range(1, 7)},
         **{f"T{i}": 0.0 for i in range(1, 5)}, "T5": k.tw_s, "T6": k.tw_s}
    if k.order == 0:
        zeros, poles, gain = np.array([]), np.array([]), float(k.D[0, 0])
    else:
        with warnings.catch_warnings():   # a strictly proper K(s) has leading zeros
            warnings.simplefilter("ignore", BadCoefficients)
            zeros, poles, gain = ss2zpk(k.A, k.B, k.C, k.D)
    if gain == 0.0:
        raise ExportError("controller is identically zero (an open slot): nothing for an "
                          "IEEEST record to do; leave the PSS out instead")
    scale = max([1.0] + [abs(r) for r in np.concatenate([zeros, poles])])
    if any(abs(r) <= 1e-12 * scale for r in np.concatenate([zeros, poles])):
        raise ExportError("controller has a pole or a zero at s = 0, which the IEEEST "
                          "factors (normalised to 1 at s = 0) cannot hold; export it as "
                          "json or text")
    if any(r.real >= 0.0 for r in poles):
        raise ExportError(f"controller has an unstable pole ({max(poles.real):.6g} 1/s): "
                          "an IEEEST lag would need a negative time constant; export it as "
                          "json or text")
    dc = k.dc_gain
    if dc == 0.0:
        raise ExportError("controller has zero DC gain; KS would be 0")
    p["KS"] = dc
    rp, cp = _pairs(poles)
    rz, cz = _pairs(zeros)
    # lags T2, T4 take up to two real poles; real zeros in the left half plane are leads
    lags = rp[:2]
    rest_p: list[Any] = rp[2:]
    lhp = [z for z in rz if z < 0.0]
    leads = lhp[:len(lags)]
    rest_z: list[Any] = lhp[len(lags):] + [z for z in rz if z > 0.0]
    for (lead, lag), pole, zero in zip((("T1", "T2"), ("T3", "T4")), lags,
                                       leads + [None] * (2 - len(leads))):
        p[lag] = -1.0 / pole
        if zero is not None:
            p[lead] = -1.0 / zero
    # the filter: denominator quadratics take complex pole pairs and leftover real poles
    den_quads: list[tuple[Any, Any]] = [(c, np.conj(c)) for c in cp]
    while rest_p:
        den_quads.append((rest_p.pop(0), rest_p.pop(0) if rest_p else None))
    num_roots: list[Any] = [(c, np.conj(c)) for c in cz]
    while rest_z:
        num_roots.append((rest_z.pop(0), rest_z.pop(0) if rest_z else None))
    if len(den_quads) > 2 or len(num_roots) > 1:
        raise ExportError(f"controller of order {k.order} with {len(rp)} real and "
                          f"{len(cp)} complex pole pair(s), {len(rz)} real and {len(cz)} "
                          "complex zero pair(s) needs more than IEEEST's two lead-lags and "
                          "its filter (two quadratic lags, one quadratic lead); export it as "
                          "json or text")
    for (a, b), q in zip((("A1", "A2"), ("A3", "A4")), den_quads):
        p[a], p[b] = _quad(*q)
    if num_roots:
        p["A5"], p["A6"] = _quad(*num_roots[0])
    p["LSMAX"] = k.vs_max if math.isfinite(k.vs_max) else DYR_UNLIMITED
    p["LSMIN"] = k.vs_min if math.isfinite(k.vs_min) else -DYR_UNLIMITED
    p["VCU"] = p["VCL"] = 0.0
    s = 1j * _CHECK_W
    ref = k.transfer_function(s)
    got = ieeest_transfer(p, s)
    err = float(np.max(np.abs(got - ref) / np.abs(ref)))
    if not err <= rtol:
        raise ExportError(f"IEEEST record misses the controller by {err:.3g} (relative, "
                          f"0.01–100 rad/s) > {rtol:g}: the pole/zero placement is ill "
                          "conditioned (nearly repeated roots?); export it as json or text")
    if any(p[f"A{i}"] for i in range(1, 7)):
        notes.append("uses the IEEEST filter A1..A6 (pssynth's dyr reader maps it to its "
                     "ieeest model unless a coefficient is negative; PSS/E reads it)")
    if not math.isfinite(k.vs_max) or not math.isfinite(k.vs_min):
        notes.append(f"unlimited output written as +-{DYR_UNLIMITED:g}")
    return IeeestRecord(p, err, tuple(notes))


_IEEEST_ORDER = ("IC", "IB", "A1", "A2", "A3", "A4", "A5", "A6", "T1", "T2", "T3", "T4",
                 "T5", "T6", "KS", "LSMAX", "LSMIN", "VCU", "VCL")


def generator_keys(case) -> dict[str, tuple[int, str]]:
    """(bus, PSS/E machine id) of every generator of ``case``.

    Generators imported from PSS/E are named ``G<bus>-<id>``; for the others the id is
    ``1``, ``2``, ... in case order on each bus.
    """
    out: dict[str, tuple[int, str]] = {}
    count: dict[int, int] = {}
    for g in case.generators:
        m = re.fullmatch(rf"G{g.bus}-(.+)", g.name)
        if m:
            out[g.name] = (g.bus, m.group(1))
        else:
            count[g.bus] = count.get(g.bus, 0) + 1
            out[g.name] = (g.bus, str(count[g.bus]))
    return out


def to_dyr(design: Any, case, *, rtol: float = DYR_RTOL) -> str:
    """PSS/E dyr text: one IEEEST record per controller (see the module notes).

    Parameters
    ----------
    design : Design or mapping of generator name to PssController
    case : Case
        Gives each generator's bus number and machine id (:func:`generator_keys`).

    Raises
    ------
    CaseDataError
        A controller names a generator the case does not have.
    ExportError
        Some controller cannot be represented (all refusals in one message; nothing is
        returned in part).
    """
    ctrl = controllers_of(design)
    keys = generator_keys(case)
    unknown = sorted(set(ctrl) - set(keys))
    if unknown:
        raise CaseDataError(f"export: generators {unknown} are not in case {case.name!r} "
                            f"(it has {sorted(keys)})", field="controllers", value=unknown)
    recs, refused = [], []
    for g, k in ctrl.items():
        try:
            r = ieeest_of(k, rtol=rtol)
        except ExportError as exc:
            refused.append(f"{g}: {exc}")
            continue
        bus, mid = keys[g]
        vals = [str(int(r.params[n])) if n in ("IC", "IB") else _num(r.params[n])
                for n in _IEEEST_ORDER]
        note = "; ".join((f"{g}: speed input, washout T5 = T6 = Tw, KS = K(0)",
                          f"max rel. TF error {r.max_rel_error:.1e}") + r.notes)
        head = f"{bus} 'IEEEST' '{mid}'"
        lines = [head + " " + " ".join(vals[:6])]
        lines += ["    " + " ".join(vals[i:i + 6]) for i in range(6, len(vals), 6)]
        lines[-1] += f" /  {note}"
        recs.append("\n".join(lines))
    if refused:
        raise ExportError("dyr export refused for " + "; ".join(refused))
    return "\n".join(recs) + "\n"


# ------------------------------------------------------------------------ json / text
def _record(g: str, k: PssController) -> dict[str, Any]:
    num, den = transfer_function(k)
    numw, denw = transfer_function(k, washout=True)
    return {"tw_s": k.tw_s,
            "vs_min": None if math.isinf(k.vs_min) else k.vs_min,
            "vs_max": None if math.isinf(k.vs_max) else k.vs_max,
            "order": k.order, "A": k.A.tolist(), "B": k.B.tolist(), "C": k.C.tolist(),
            "D": k.D.tolist(),
            "controller_tf": {"num": num.tolist(), "den": den.tolist()},
            "slot_tf": {"num": numw.tolist(), "den": denw.tolist()}}


def _header(design: Any) -> dict[str, Any]:
    return {k: str(getattr(design, k)) for k in ("method", "case", "label")
            if isinstance(getattr(design, k, None), str) and getattr(design, k)}


def to_json(design: Any) -> str:
    """JSON text of the controllers (state space and transfer functions)."""
    ctrl = controllers_of(design)
    data = {"format": FORMAT, "version": VERSION, **_header(design),
            "convention": "VS(s) = sTw/(1+sTw) * K(s) * domega(s), K(s) = C(sI-A)^-1 B + D; "
                          "controller_tf is K(s), slot_tf washout*K(s); coefficients in "
                          "descending powers of s",
            "controllers": {g: _record(g, k) for g, k in ctrl.items()}}
    return json.dumps(data, indent=2) + "\n"


def _controller(d: Mapping[str, Any], where: str) -> PssController:
    try:
        n = int(d.get("order", len(d["A"])))
        return PssController(
            tw_s=float(d["tw_s"]),
            A=np.array(d["A"], dtype=float).reshape(n, n),
            B=np.array(d["B"], dtype=float).reshape(n, 1),
            C=np.array(d["C"], dtype=float).reshape(1, n),
            D=np.array(d["D"], dtype=float).reshape(1, 1),
            vs_min=-np.inf if d.get("vs_min") is None else float(d["vs_min"]),
            vs_max=np.inf if d.get("vs_max") is None else float(d["vs_max"]))
    except CaseDataError as exc:
        raise CaseDataError(f"{where}: {exc}", field=where, value=None) from None
    except (KeyError, TypeError, ValueError) as exc:
        raise CaseDataError(f"{where}: expected tw_s, A (n×n), B (n×1), C (1×n), D (1×1); "
                            f"{type(exc).__name__}: {exc}", field=where, value=None) from None


def read_json(path: str | os.PathLike) -> dict[str, PssController]:
    """The controllers of a file written by :func:`to_json`."""
    from pssynth.powersys.casefile import parse_structured, read_text_limited

    p = Path(path)
    data = parse_structured(read_text_limited(p, "controller export"), str(p), fmt="json",
                            what="controller export")
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise CaseDataError(f"{p}: format: expected {FORMAT!r}", field="format",
                            value=None if not isinstance(data, dict) else data.get("format"))
    ctrl = data.get("controllers")
    if not isinstance(ctrl, dict):
        raise CaseDataError(f"{p}: controllers: expected an object", field="controllers")
    return {g: _controller(d, f"{p}: controllers.{g}") for g, d in ctrl.items()}


def _vec(v) -> str:
    return ", ".join(_num(x) for x in np.ravel(v))


def _mat(m: np.ndarray) -> str:
    m = np.atleast_2d(m)
    if m.size == 0:
        return "[]"
    return "; ".join(_vec(row) for row in m)


def to_text(design: Any) -> str:
    """Readable text of the controllers (state space and transfer functions)."""
    ctrl = controllers_of(design)
    head = _header(design)
    lines = [f"# {FORMAT} {VERSION}: PSS controllers in state space and transfer-function form",
             "# VS(s) = sTw/(1+sTw) * K(s) * domega(s),  K(s) = C (sI - A)^-1 B + D",
             "# num/den: coefficients of K(s), descending powers of s; slot_num/slot_den:",
             "# washout * K(s). Matrices row by row: ';' between rows, ',' between entries.",
             "# vs_min/vs_max: output limits (pu), 'none' = unlimited."]
    lines += [f"# {k}: {v}" for k, v in head.items()]
    for g, k in ctrl.items():
        r = _record(g, k)
        lines += ["", f"[{g}]", f"tw_s = {_num(k.tw_s)}",
                  f"vs_min = {'none' if r['vs_min'] is None else _num(r['vs_min'])}",
                  f"vs_max = {'none' if r['vs_max'] is None else _num(r['vs_max'])}",
                  f"order = {k.order}",
                  f"num = {_vec(r['controller_tf']['num'])}",
                  f"den = {_vec(r['controller_tf']['den'])}",
                  f"slot_num = {_vec(r['slot_tf']['num'])}",
                  f"slot_den = {_vec(r['slot_tf']['den'])}",
                  f"A = {_mat(k.A)}", f"B = {_mat(k.B)}", f"C = {_mat(k.C)}",
                  f"D = {_mat(k.D)}"]
    return "\n".join(lines) + "\n"


def _parse_mat(text: str, where: str) -> list[list[float]]:
    text = text.strip()
    if text == "[]":
        return []
    try:
        return [[float(x) for x in row.split(",")] for row in text.split(";")]
    except ValueError:
        raise CaseDataError(f"{where}: expected numbers separated by ',' and ';', got "
                            f"{text!r}", field=where, value=text) from None


def _parse_number(text: str, where: str, kind=float):
    try:
        return kind(text)
    except (TypeError, ValueError):
        raise CaseDataError(f"{where}: expected {'an integer' if kind is int else 'a number'}"
                            f" (or 'none' for a limit), got {text!r}", field=where,
                            value=text) from None


def read_text(path: str | os.PathLike) -> dict[str, PssController]:
    """The controllers of a file written by :func:`to_text`."""
    from pssynth.powersys.casefile import read_text_limited

    p = Path(path)
    text = read_text_limited(p, "controller export")
    sections: dict[str, dict[str, str]] = {}
    cur: dict[str, str] | None = None
    for no, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        if s.startswith("[") and s.endswith("]"):
            cur = sections.setdefault(s[1:-1].strip(), {})
            continue
        key, sep, val = s.partition("=")
        if cur is None or not sep:
            raise CaseDataError(f"{p}:{no}: expected '[generator]' or 'key = value', got "
                                f"{s!r}", field="text", value=s)
        cur[key.strip()] = val.strip()
    out = {}
    for g, kv in sections.items():
        where = f"{p}: [{g}]"
        n = _parse_number(kv.get("order", "0"), f"{where}.order", int)
        lim = {k: None if kv.get(k, "none") == "none" else
               _parse_number(kv[k], f"{where}.{k}", float) for k in ("vs_min", "vs_max")}
        d = {"tw_s": kv.get("tw_s"), "order": n, **lim,
             **{m: _parse_mat(kv.get(m, "[]"), f"{where}.{m}") for m in "ABCD"}}
        if d["tw_s"] is None:
            raise CaseDataError(f"{where}: tw_s missing", field=where)
        d["B"] = d["B"] if n else np.zeros((0, 1))
        d["C"] = d["C"] if n else np.zeros((1, 0))
        d["A"] = d["A"] if n else np.zeros((0, 0))
        out[g] = _controller(d, where)
    if not out:
        raise CaseDataError(f"{p}: no [generator] section", field="text")
    return out


def export(design: Any, fmt: str, *, case=None) -> str:
    """The text of ``design`` in format ``fmt`` (``dyr``, ``json`` or ``text``)."""
    if fmt == "dyr":
        if case is None:
            raise CaseDataError("export: the dyr format needs the case (bus numbers and "
                                "machine ids of the generators); give --case CASE",
                                field="case", value=None)
        return to_dyr(design, case)
    if fmt == "json":
        return to_json(design)
    if fmt == "text":
        return to_text(design)
    raise CaseDataError(f"export: unknown format {fmt!r}; expected dyr, json or text",
                        field="format", value=fmt)
