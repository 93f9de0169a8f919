"""ANDES spreadsheet cases (``.xlsx``, one sheet per model) → a pssynth case.

Read with :func:`pandas.read_excel`. The system base is ANDES's default 100 MVA (the
spreadsheet does not store it) and the frequency the ``fn`` of the Line sheet (60 Hz
when absent); both are stated in the report.

Sheets read
-----------
========  ==================================================================
Bus       Bus (idx → number, name, Vn, v0, a0 in rad → va_deg, area); u = 0
          buses and everything on them ignored
PQ        Load p0, q0 (pu on the system base); constant power in the power
          flow, constant impedance in the dynamics (ANDES's default PQ
          conversion p2z = q2z = 1)
Shunt     Shunt g, b (pu on Sn at Vn, converted to the system base)
Line      Line or Transformer (trans = 1, tap ≠ 1, phi ≠ 0, or buses of
          different Vn): r, x, b converted from (Sn, Vn1) to the system base;
          tap on bus1, phi (rad) → shift_deg; shunts g, b1, g1 as in ANDES's
          line equations (gh = g1 + g/2, bh = b1 + b/2 at both ends, the
          bus1 end inside the tap)
PV/Slack  Generator (p0·100 MW, v0, qmax/qmin, Sn); Slack a0 → the slack
          bus angle
GENROU    genrou (M/2 → H, xd1, xq1, xd2, xq2, Td10 ..., S10, S12; ANDES's
          "no saturation" S10 = 0 read as none); xl > xd2 kept with a warning,
          as ANDES does
GENCLS    classical (M/2 → H, D, xd1, ra)
EXDC2, IEEEX1, ESDC1A, SEXS, ESST1A, EXST1, ESST3A, TGOV1, TGOV1N, IEEEG1, IEEEST, ST2CUT
          as the PSS/E models of the same name (:mod:`pssynth.interop.dynmap`);
          EXDC2 substituted for ANDES's form: its limits are fixed (as in
          dc1a), its field voltage ω·vp is taken as vp
others    refused (listed with their sheet and row count); Area ignored
========  ==================================================================
"""

from __future__ import annotations

import io
import math
import os
import zipfile
from pathlib import Path
from typing import Any, Callable

from pssynth.errors import CaseDataError
from pssynth.interop import dynmap
from pssynth.interop._records import located
from pssynth.interop.report import ImportReport, ReportBuilder
from pssynth.powersys.case import (Bus, Case, Device, Generator, Line, Load, Shunt,
                                   Transformer)

SYSTEM_BASE_MVA = 100.0

# ANDES column names → PSS/E names used by dynmap.
_RENAME = {
    "EXDC2": {"KF1": "KF"}, "IEEEX1": {"KF1": "KF"}, "ESDC1A": {"Switch": "SWITCH"},
    "ESST1A": {"UELc": "UEL", "VOSc": "VOS"}, "TGOV1": {"Dt": "DT"}, "TGOV1N": {"Dt": "DT"},
    "IEEEST": {"MODE": "IC"}, "SEXS": {}, "EXST1": {}, "ESST3A": {}, "IEEEG1": {},
}
_DEFAULTS = {
    "SWITCH": 0.0, "UEL": 1.0, "VOS": 1.0, "IB": 0.0, "JBUS": 0.0, "M": 0.0,
    "MODE2": 0.0, "BUSR": 0.0, "BUSR2": 0.0,
}
_EXCITERS = ("EXDC2", "IEEEX1", "ESDC1A", "SEXS", "ESST1A", "EXST1", "ESST3A")
_GOVERNORS = ("TGOV1", "TGOV1N", "IEEEG1")
_PSS = ("IEEEST", "ST2CUT")
_KNOWN = {"Bus", "PQ", "PV", "Slack", "Shunt", "Line", "GENROU", "GENCLS", *_EXCITERS,
          *_GOVERNORS, *_PSS}
_IGNORED = {"Area": "areas ignored (bus area codes kept)", "Toggler": "events ignored",
            "Toggle": "events ignored", "Fault": "events ignored", "Alter": "events ignored",
            "BusFreq": "frequency measurement devices ignored",
            "ACEc": "area control error measurement ignored (an output only: no AGC reads "
            "it here)", "ACE": "area control error measurement ignored (an output only)", "COI": "centre-of-inertia "
            "definitions ignored", "Summary": "summary sheet ignored",
            "TimeSeries": "time series ignored", "Output": "output selection ignored"}


class _Row:
    """One spreadsheet row with located, typed access."""

    def __init__(self, file: str, sheet: str, k: int, data: dict[str, Any]):
        self.file, self.sheet, self.k, self.data = file, sheet, k, data

    @property
    def line(self) -> int:
        return self.k + 2   # Excel row: header is row 1

    def error(self, message: str, *, col: str | None = None, value: Any = None
              ) -> CaseDataError:
        where = f"{self.file}: sheet {self.sheet} row {self.line}"
        if col is None:
            return CaseDataError(f"{where}: {message}", field=self.sheet, value=value)
        return CaseDataError(f"{where}: field {col}: {message}", field=f"{self.sheet}.{col}",
                             value=value)

    def _blank(self, v: Any) -> bool:
        return v is None or (isinstance(v, float) and math.isnan(v)) or (
            isinstance(v, str) and not v.strip())

    def num(self, col: str, default: float | None = None) -> float:
        v = self.data.get(col)
        if self._blank(v):
            if default is None:
                raise self.error("required number missing", col=col)
            return float(default)
        if isinstance(v, bool):
            return float(v)
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise self.error(f"expected a number, got {v!r}", col=col, value=v) from None
        if not math.isfinite(f):
            raise self.error(f"expected a finite number, got {v!r}", col=col, value=v)
        return f

    def key(self, col: str) -> str | None:
        v = self.data.get(col)
        if self._blank(v):
            return None
        if isinstance(v, float) and v.is_integer():
            v = int(v)
        return str(v).strip()

    def on(self) -> bool:
        return self.num("u", 1.0) != 0.0


def read_andes_xlsx(path: str | os.PathLike) -> tuple[Case, ImportReport]:
    """Read an ANDES ``.xlsx`` case.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    case : Case
    report : ImportReport

    Raises
    ------
    CaseDataError
        Unreadable workbook or malformed data (the message names the file, the sheet, the
        row and the field).
    """
    import pandas as pd

    p = Path(path)
    if not p.is_file():
        raise CaseDataError(f"{p}: no such file", field="path", value=str(p))
    raw = _workbook_bytes(p)
    try:
        book = pd.read_excel(io.BytesIO(raw), sheet_name=None, engine="openpyxl")
    except Exception as exc:  # openpyxl/zipfile raise many types for a corrupt workbook
        raise CaseDataError(f"{p.name}: cannot read the workbook: {_workbook_fault(exc)}; "
                            "expected an .xlsx workbook as written by ANDES or Excel",
                            field="path", value=str(p)) from None
    sheets = {name: [_Row(p.name, name, k, rec) for k, rec in
                     enumerate(df.to_dict(orient="records"))] for name, df in book.items()}
    return build_from_sheets(sheets, file=p.name, name=p.stem)


#: Largest total size of the parts of a workbook once decompressed (bytes): a guard
#: against ZIP bombs; the largest ANDES case workbooks expand to a few MB.
MAX_XLSX_EXPANDED_BYTES = 256 * 1024 * 1024


def _workbook_bytes(p: Path) -> bytes:
    """The bytes of an ``.xlsx`` file, checked to be an Excel workbook of bounded size.

    Raises
    ------
    CaseDataError
        Larger than :data:`pssynth.fileio.MAX_IMPORT_BYTES`, empty, not a ZIP archive,
        a ZIP archive without the parts of a workbook, or one that expands beyond
        :data:`MAX_XLSX_EXPANDED_BYTES`; one line naming the file and the fault.
    """
    from pssynth.fileio import MAX_IMPORT_BYTES, read_bytes_limited

    raw = read_bytes_limited(p, "xlsx workbook", max_bytes=MAX_IMPORT_BYTES)
    head = "expected an .xlsx workbook as written by ANDES or Excel"
    if not raw:
        raise CaseDataError(f"{p.name}: the workbook file is empty; {head}", field="path",
                            value=str(p))
    if not raw.startswith(b"PK"):
        raise CaseDataError(f"{p.name}: not an Excel workbook: an .xlsx file is a ZIP "
                            f"archive, this one starts with {raw[:8]!r}; {head}",
                            field="path", value=str(p))
    try:
        with zipfile.ZipFile(io.BytesIO(raw)) as z:
            infos = z.infolist()
    except (zipfile.BadZipFile, zipfile.LargeZipFile, ValueError, EOFError) as exc:
        raise CaseDataError(f"{p.name}: not an Excel workbook: the ZIP archive is damaged "
                            f"or truncated ({exc}); {head}", field="path",
                            value=str(p)) from None
    names = {i.filename for i in infos}
    missing = [n for n in ("[Content_Types].xml", "xl/workbook.xml") if n not in names]
    if missing:
        raise CaseDataError(f"{p.name}: not an Excel workbook: the ZIP archive has no "
                            f"{' and no '.join(missing)} (it holds "
                            f"{', '.join(sorted(names)[:4]) or 'nothing'}); {head}",
                            field="path", value=str(p))
    expanded = sum(i.file_size for i in infos)
    if expanded > MAX_XLSX_EXPANDED_BYTES:
        raise CaseDataError(f"{p.name}: the workbook expands to {expanded} bytes, more than "
                            f"the limit of {MAX_XLSX_EXPANDED_BYTES} bytes; {head}",
                            field="path", value=str(p))
    return raw


def _workbook_fault(exc: BaseException) -> str:
    """What was wrong with a workbook the reader failed on, in words."""
    if isinstance(exc, KeyError):
        return f"a part of the workbook is missing ({exc.args[0] if exc.args else exc})"
    if isinstance(exc, zipfile.BadZipFile):
        return f"the ZIP archive is damaged ({exc})"
    if isinstance(exc, (UnicodeDecodeError, SyntaxError)) or "xml" in type(exc).__module__:
        return "a sheet's XML is damaged"
    text = " ".join(str(exc).split())[:160]
    return f"the workbook is damaged or not a spreadsheet ({text or type(exc).__name__})"


def _wrap(row: _Row | None, file: str, build: Callable[[], Any]) -> Any:
    where = f"{row.file}: sheet {row.sheet} row {row.line}" if row is not None else file
    return located(where, build, already=(file,))


def build_from_sheets(sheets: dict[str, list[_Row]], *, file: str, name: str
                      ) -> tuple[Case, ImportReport]:
    """Build the case from the rows of each sheet (see the module notes)."""
    return _SheetReader(sheets, file).read(name)


class _SheetReader:
    """An ANDES workbook's rows being read, one method per sheet family (as
    ``psse._RawReader`` reads a raw file section by section): buses, loads and shunts,
    lines, static generators, machines, their controls, then the generators."""

    def __init__(self, sheets: dict[str, list[_Row]], file: str):
        self.sheets = sheets
        self.file = file
        self.rep = ReportBuilder(file)
        self.sb = SYSTEM_BASE_MVA
        self.buses: dict[str, dict[str, Any]] = {}
        self.loads: list[Load] = []
        self.shunts: list[Shunt] = []
        self.lines: list[Line] = []
        self.trs: list[Transformer] = []
        self.gens: list[Generator] = []
        self.statics: dict[str, dict[str, Any]] = {}
        self.syn_of: dict[str, tuple[str, _Row, str]] = {}  # syn idx → (static, row, model)
        self.syn_for_static: dict[str, str] = {}
        self.ctrl: dict[str, dict[str, tuple[str, _Row]]] = {}

    def read(self, name: str) -> tuple[Case, ImportReport]:
        self.rep.add(None, "system base", "substituted", "the workbook does not store the "
                     f"system base: ANDES's default {self.sb:g} MVA used")
        self._report_other_sheets()
        if not self.sheets.get("Bus"):
            raise CaseDataError(f"{self.file}: no Bus sheet (or it is empty)", field="Bus")
        f_hz = self._frequency()
        self._read_buses()
        self._read_loads_and_shunts()
        self._read_lines()
        self._read_statics()
        self._read_machines()
        self._read_controls()
        for sid, g in self.statics.items():
            self._generator(sid, g)
        return self._case(name, f_hz), self.rep.build(self.file)

    # ------------------------------------------------------------------ helpers
    def _wrap(self, row: _Row | None, build: Callable[[], Any]) -> Any:
        return _wrap(row, self.file, build)

    def _bus_of(self, r: _Row, col: str = "bus") -> str | None:
        b = r.key(col)
        if b is None or b not in self.buses:
            raise r.error(f"unknown bus {b!r} (not in the Bus sheet)", col=col, value=b)
        return b if self.buses[b]["on"] else None

    def _report_other_sheets(self) -> None:
        for sh, rows in self.sheets.items():
            if sh in _KNOWN or not rows:
                continue
            if sh in _IGNORED:
                self.rep.add(None, f"sheet {sh}", "ignored",
                             f"{_IGNORED[sh]} ({len(rows)} row(s))")
            else:
                self.rep.add(None, f"sheet {sh}", "refused", f"model {sh} not supported "
                             f"({len(rows)} row(s) left out)")

    def _frequency(self) -> float:
        """The most common line ``fn`` (ANDES keeps the frequency on the lines)."""
        lines_rows = self.sheets.get("Line", [])
        fns = [r.num("fn", 60.0) for r in lines_rows]
        f_hz = max(set(fns), key=fns.count) if fns else 60.0
        if f_hz <= 0:
            raise lines_rows[0].error(f"expected a positive frequency, got {f_hz:g}",
                                      col="fn")
        return f_hz

    # ---------------------------------------------------------------- buses
    def _read_buses(self) -> None:
        rows = self.sheets["Bus"]
        raw_ids = [r.key("idx") for r in rows]
        numeric = all(i is not None and i.isdigit() and int(i) > 0 for i in raw_ids)
        if not numeric:
            self.rep.add(None, "bus numbers", "substituted",
                         "Bus idx values are not all positive integers: buses numbered 1..n "
                         "in sheet order")
        for k, r in enumerate(rows):
            bid = r.key("idx")
            if bid is None:
                raise r.error("required idx missing", col="idx")
            if bid in self.buses:
                raise r.error(f"duplicate bus idx {bid}", col="idx", value=bid)
            num = int(bid) if numeric else k + 1
            vn = r.num("Vn", 110.0)
            if vn <= 0:
                raise r.error(f"expected a positive Vn, got {vn:g}", col="Vn", value=vn)
            v0 = r.num("v0", 1.0)
            if v0 <= 0:
                raise r.error(f"expected a positive v0, got {v0:g}", col="v0", value=v0)
            self.buses[bid] = dict(row=r, num=num, vn=vn, v0=v0,
                                   a0=math.degrees(r.num("a0", 0.0)),
                                   name=r.key("name") or str(num), area=r.key("area") or "",
                                   on=r.on())
            self.rep.add(r.line, f"Bus {bid}", "mapped" if r.on() else "ignored",
                         f"→ bus {num}: Vn = {vn:g} kV" if r.on() else "u = 0: left out "
                         "with everything on it")

    # ------------------------------------------------------------ loads, shunts
    def _read_loads_and_shunts(self) -> None:
        sb, buses = self.sb, self.buses
        for r in self.sheets.get("PQ", []):
            b = self._bus_of(r)
            if b is None:
                continue
            idx = r.key("idx") or str(r.line)
            ld = self._wrap(r, lambda r=r, b=b, idx=idx: Load(
                name=f"PQ_{idx}" if not idx.startswith("PQ") else idx, bus=buses[b]["num"],
                p_mw=r.num("p0", 0.0) * sb, q_mvar=r.num("q0", 0.0) * sb,
                in_service=r.on()))
            self.loads.append(ld)
            self.rep.add(r.line, f"PQ {idx}", "mapped", f"→ {ld.name}: {ld.p_mw:g} MW, "
                         f"{ld.q_mvar:g} Mvar; constant impedance in the dynamics (ANDES "
                         "default p2z = q2z = 1)")
        for r in self.sheets.get("Shunt", []):
            b = self._bus_of(r)
            if b is None:
                continue
            idx = r.key("idx") or str(r.line)
            sn, vn = r.num("Sn", 100.0), r.num("Vn", buses[b]["vn"])
            if sn <= 0 or vn <= 0:
                raise r.error("Sn and Vn must be positive", col="Sn", value=(sn, vn))
            cy = (sn / vn ** 2) / (sb / buses[b]["vn"] ** 2)
            sh = self._wrap(r, lambda r=r, b=b, idx=idx, cy=cy: Shunt(
                name=str(idx), bus=buses[b]["num"], g_mw=r.num("g", 0.0) * cy * sb,
                b_mvar=r.num("b", 0.0) * cy * sb, in_service=r.on()))
            self.shunts.append(sh)
            self.rep.add(r.line, f"Shunt {idx}", "mapped", f"→ {sh.name}: {sh.g_mw:g} MW, "
                         f"{sh.b_mvar:g} Mvar at 1 pu")

    # ---------------------------------------------------------------- lines
    def _read_lines(self) -> None:
        for r in self.sheets.get("Line", []):
            b1, b2 = self._bus_of(r, "bus1"), self._bus_of(r, "bus2")
            idx = r.key("idx") or f"Line_{r.line}"
            if b1 is None or b2 is None:
                self.rep.add(r.line, f"Line {idx}", "ignored", "on a bus with u = 0")
                continue
            self._line(r, idx, self.buses[b1], self.buses[b2])

    def _line(self, r: _Row, idx: str, B1: dict[str, Any], B2: dict[str, Any]) -> None:
        """One Line row: a line or (a tap, a shift, different voltages) a transformer,
        its shunt admittances as bus shunts."""
        sb = self.sb
        sn, vn1 = r.num("Sn", 100.0), r.num("Vn1", B1["vn"])
        if sn <= 0 or vn1 <= 0:
            raise r.error("Sn and Vn1 must be positive", col="Sn", value=(sn, vn1))
        cz = (vn1 ** 2 / sn) / (B1["vn"] ** 2 / sb)
        rr, x = r.num("r", 1e-8) * cz, r.num("x", 1e-8) * cz
        bb, gg = r.num("b", 0.0) / cz, r.num("g", 0.0) / cz
        b1s, g1s = r.num("b1", 0.0) / cz, r.num("g1", 0.0) / cz
        b2s, g2s = r.num("b2", 0.0), r.num("g2", 0.0)
        tap, phi = r.num("tap", 1.0), r.num("phi", 0.0)
        if tap <= 0:
            raise r.error(f"expected a positive tap, got {tap:g}", col="tap", value=tap)
        is_tr = (r.num("trans", 0.0) != 0.0 or tap != 1.0 or phi != 0.0
                 or B1["vn"] != B2["vn"])
        on = r.on()
        gh, bh = g1s + gg / 2, b1s + bb / 2
        notes = [] if cz == 1.0 else [f"r, x, b converted from Sn = {sn:g} MVA, Vn1 = "
                                      f"{vn1:g} kV to the system base"]
        if b2s or g2s:
            notes.append(f"b2, g2 = {b2s:g}, {g2s:g} ignored, as in ANDES's line equations")
        if is_tr:
            tr = self._wrap(r, lambda: Transformer(
                name=idx, from_bus=B1["num"], to_bus=B2["num"], r_pu=rr + 0.0, x_pu=x,
                mva_base=sb, tap_ratio=tap, shift_deg=math.degrees(phi) + 0.0, in_service=on))
            self.trs.append(tr)
            if gh or bh:
                for bus, f in ((B1["num"], 1.0 / tap ** 2), (B2["num"], 1.0)):
                    self.shunts.append(self._wrap(r, lambda bus=bus, f=f: Shunt(
                        name=f"{idx}@{bus}", bus=bus, g_mw=gh * f * sb, b_mvar=bh * f * sb,
                        in_service=on)))
                notes.append("shunt admittance as bus shunts (bus1 end inside the tap)")
            self.rep.add(r.line, f"Line {idx}", "mapped",
                         f"→ transformer {idx}: tap {tap:g} on bus {B1['num']}, shift "
                         f"{math.degrees(phi):g} deg"
                         + ("; " + "; ".join(notes) if notes else ""))
            return
        ln = self._wrap(r, lambda: Line(name=idx, from_bus=B1["num"], to_bus=B2["num"],
                                        r_pu=rr + 0.0, x_pu=x, b_pu=bb + 0.0, in_service=on))
        self.lines.append(ln)
        if g1s or b1s or gg:
            for bus in (B1["num"], B2["num"]):
                self.shunts.append(self._wrap(r, lambda bus=bus: Shunt(
                    name=f"{idx}@{bus}", bus=bus, g_mw=(g1s + gg / 2) * sb,
                    b_mvar=b1s * sb, in_service=on)))
            notes.append("g, g1, b1 as bus shunts at both ends (ANDES's gh, bh)")
        self.rep.add(r.line, f"Line {idx}", "mapped", f"→ line {idx}: r, x, b on the system "
                     "base" + ("; " + "; ".join(notes) if notes else ""))

    # ----------------------------------------------------------- generators
    def _read_statics(self) -> None:
        """The Slack and PV rows (the power-flow generators); exactly one slack."""
        for sheet in ("Slack", "PV"):
            for r in self.sheets.get(sheet, []):
                b = self._bus_of(r)
                sid = r.key("idx") or f"{sheet}_{r.line}"
                if b is None:
                    self.rep.add(r.line, f"{sheet} {sid}", "ignored", "on a bus with u = 0")
                    continue
                if sid in self.statics:
                    raise r.error(f"duplicate generator idx {sid}", col="idx", value=sid)
                self.statics[sid] = dict(row=r, bus=b, slack=sheet == "Slack", sheet=sheet)
        slacks = [s for s, g in self.statics.items() if g["slack"] and g["row"].on()]
        if len(slacks) != 1:
            raise CaseDataError(f"{self.file}: sheet Slack: expected exactly one in-service "
                                f"slack generator, found {slacks or 'none'}", field="Slack",
                                value=slacks)

    def _read_machines(self) -> None:
        """The GENROU / GENCLS rows, one per static generator at most."""
        syn_by_static: dict[str, tuple[str, _Row]] = {}
        for model in ("GENROU", "GENCLS"):
            for r in self.sheets.get(model, []):
                idx = r.key("idx") or f"{model}_{r.line}"
                gen = r.key("gen")
                if gen not in self.statics:
                    raise r.error(f"unknown static generator {gen!r} (not in PV/Slack)",
                                  col="gen", value=gen)
                if gen in syn_by_static:
                    raise r.error(f"static generator {gen} already has a machine model",
                                  col="gen", value=gen)
                if idx in self.syn_of:
                    raise r.error(f"duplicate machine idx {idx}", col="idx", value=idx)
                self.syn_of[idx] = (gen, r, model)
                syn_by_static[gen] = (model, r)
        self.syn_for_static = {v[0]: k for k, v in self.syn_of.items()}

    def _read_controls(self) -> None:
        """The exciter and governor rows by machine, then the PSS rows by exciter."""
        exc_syn: dict[str, str] = {}
        for fam, models in (("exciter", _EXCITERS), ("governor", _GOVERNORS)):
            for model in models:
                for r in self.sheets.get(model, []):
                    syn = r.key("syn")
                    if syn not in self.syn_of:
                        raise r.error(f"unknown machine {syn!r}", col="syn", value=syn)
                    slot = self.ctrl.setdefault(syn, {})
                    if fam in slot:
                        raise r.error(f"machine {syn} already has a {fam} ({slot[fam][0]})",
                                      col="syn", value=syn)
                    slot[fam] = (model, r)
                    if fam == "exciter":
                        exc_syn[r.key("idx") or ""] = syn
        for model in _PSS:
            for r in self.sheets.get(model, []):
                avr = r.key("avr")
                if avr not in exc_syn:
                    other = [sh for sh, rows in self.sheets.items() if sh not in _EXCITERS
                             and any(x.key("idx") == avr for x in rows)]
                    if not other:
                        raise r.error(f"unknown exciter {avr!r}", col="avr", value=avr)
                    self.rep.add(r.line, f"{model} {r.key('idx')}", "refused",
                                 f"its exciter {avr} ({other[0]}) is not imported, so neither "
                                 "is this PSS")
                    continue
                slot = self.ctrl.setdefault(exc_syn[avr], {})
                if "pss" in slot:
                    raise r.error(f"exciter {avr} already has a PSS", col="avr", value=avr)
                slot["pss"] = (model, r)

    def _devices(self, sid: str, g: dict[str, Any], label: str) -> tuple[dict[str, Device],
                                                                          float]:
        """The machine and control devices of static generator ``sid``, and its MVA."""
        r = g["row"]
        devs: dict[str, Device] = {}
        syn = self.syn_for_static.get(sid)
        mva = r.num("Sn", 100.0)
        if syn is not None:
            _, mr, model = self.syn_of[syn]
            mva = mr.num("Sn", mva)
            m = self._wrap(mr, lambda: _machine(mr, model, f"{label}.machine"))
            self.rep.add(mr.line, f"{model} {syn}", m.action, m.detail)
            devs["machine"] = m.device
            for fam, (cmodel, cr) in self.ctrl.get(syn, {}).items():
                kw = self._ieeest_kw(cr, mva) if cmodel in ("IEEEST", "ST2CUT") else {}
                cm = self._wrap(cr, lambda cr=cr, cmodel=cmodel, fam=fam, kw=kw: _control(
                    cr, cmodel, f"{label}.{fam}", **kw))
                self.rep.add(cr.line, f"{cmodel} {cr.key('idx')}", cm.action, cm.detail)
                if cm.device is not None:
                    devs[fam] = cm.device
        else:
            m = dynmap.classical_default(xd_p=r.num("xs", 0.0), ra=r.num("ra", 0.0),
                                         label=f"{label}.machine")
            devs["machine"] = m.device
            self.rep.add(r.line, f"{g['sheet']} {sid}", "substituted", m.detail)
        for fam in ("exciter", "governor", "pss"):
            devs.setdefault(fam, Device(fam, "none", {}, label=f"{label}.{fam}"))
        return devs, mva

    def _ieeest_kw(self, r: _Row, mva: float) -> dict[str, Any]:
        """ANDES's IEEEST signal conventions: code 4 is Tm − Tm0 on the system base; code
        2 reads the BusFreq row named by ``busf`` (its Tf, Tw; ANDES's defaults when
        absent, as ANDES adds one)."""
        freq = (0.02, 0.1)
        busf = r.key("busf")
        for fr in self.sheets.get("BusFreq", []):
            if busf is not None and fr.key("idx") == busf:
                freq = (fr.num("Tf", 0.02), fr.num("Tw", 0.1))
        return {"accel": (mva / self.sb, 0.0), "freq": freq}

    def _generator(self, sid: str, g: dict[str, Any]) -> None:
        sb, r = self.sb, g["row"]
        nm = f"G{sid}"
        devs, mva = self._devices(sid, g, f"generator[{nm!r}]")
        if mva <= 0:
            raise r.error(f"expected a positive Sn, got {mva:g}", col="Sn", value=mva)
        qmax, qmin = r.num("qmax", 999.0) * sb, r.num("qmin", -999.0) * sb
        lim = {} if qmax < qmin else {"q_max_mvar": qmax, "q_min_mvar": qmin}
        v0 = r.num("v0", 1.0)
        if v0 <= 0:
            raise r.error(f"expected a positive v0, got {v0:g}", col="v0", value=v0)
        if g["slack"]:
            self.buses[g["bus"]]["a0"] = math.degrees(r.num("a0", 0.0))
        self.gens.append(self._wrap(r, lambda: Generator(
            name=nm, bus=self.buses[g["bus"]]["num"], mva_base=mva, p_mw=r.num("p0", 0.0) * sb,
            v_set_pu=v0, slack=g["slack"] and r.on(), in_service=r.on(), **lim, **devs)))
        note = ""
        if qmax < qmin:
            note = f"; qmax < qmin ({qmax:g} < {qmin:g} Mvar): reactive limits dropped"
        self.rep.add(r.line, f"{g['sheet']} {sid}", "mapped" if not note else "substituted",
                     f"→ {nm}: {r.num('p0', 0.0) * sb:g} MW, v0 = {v0:g} pu, Sn = {mva:g} MVA"
                     + (", slack" if g["slack"] else "") + note)

    # ------------------------------------------------------------------ case
    def _case(self, name: str, f_hz: float) -> Case:
        bus_objs = [self._wrap(b["row"], lambda b=b: Bus(
            number=b["num"], name=b["name"], base_kv=b["vn"], area=b["area"], v_pu=b["v0"],
            va_deg=b["a0"])) for b in self.buses.values() if b["on"]]
        names = [b.name for b in bus_objs]
        if len(set(names)) != len(names):
            bus_objs = [Bus(number=b.number, name=f"{b.name} ({b.number})",
                            base_kv=b.base_kv, area=b.area, v_pu=b.v_pu, va_deg=b.va_deg)
                        for b in bus_objs]
            self.rep.add(None, "bus names", "substituted", "duplicate bus names: the bus "
                         "number appended to every name")
        return self._wrap(None, lambda: Case(
            name=name or "andes", base_mva=self.sb, f_hz=f_hz, buses=tuple(bus_objs),
            lines=tuple(self.lines), transformers=tuple(self.trs), generators=tuple(self.gens),
            loads=tuple(self.loads), shunts=tuple(self.shunts),
            description=f"imported from ANDES workbook {self.file}"))


def _params(r: _Row, model: str) -> dict[str, float]:
    ren = _RENAME.get(model, {})
    inv = {v: k for k, v in ren.items()}
    out = {}
    for name in dynmap.DYR_PARAMS[model]:
        col = inv.get(name, name)
        if name in ("JBUS", "M", "IB", "BUSR", "BUSR2") and col not in r.data:
            out[name] = 0.0
            continue
        out[name] = r.num(col, _DEFAULTS.get(name))
    return out


def _machine(r: _Row, model: str, label: str) -> dynmap.Mapping:
    h = r.num("M") / 2.0
    if model == "GENCLS":
        dev = Device("machine", "classical", {"h_s": h, "d_pu": r.num("D", 0.0),
                                              "xd_p": r.num("xd1"), "ra_pu": r.num("ra", 0.0)},
                     label=label)
        return dynmap.Mapping(dev, "mapped", "GENCLS → classical (H = M/2)")
    s10, s12 = r.num("S10", 0.0), r.num("S12", 1.0)
    note = ""
    if s10 == 0.0:
        if s12 not in (0.0, 1.0):
            note = f"; S10 = 0 with S12 = {s12:g}: ANDES treats S10 = 0 as no saturation"
        s10 = s12 = 0.0
    p = {"TD0P": r.num("Td10"), "TD0PP": r.num("Td20"), "TQ0P": r.num("Tq10"),
         "TQ0PP": r.num("Tq20"), "H": h, "D": r.num("D", 0.0), "XD": r.num("xd"),
         "XQ": r.num("xq"), "XDP": r.num("xd1"), "XQP": r.num("xq1"), "XDPP": r.num("xd2"),
         "XL": r.num("xl"), "S10": s10, "S12": s12}
    m = dynmap.machine_genrou(p, ra=r.num("ra", 0.0), xq_pp=r.num("xq2", p["XDPP"]),
                              label=label)
    return dynmap.Mapping(m.device, m.action, m.detail + " (H = M/2; S10 = 0 means no "
                          "saturation)" + note)


def _control(r: _Row, model: str, label: str, **kw: Any) -> dynmap.Mapping:
    ren = {v: k for k, v in _RENAME.get(model, {}).items()}
    blank = [ren.get(n, n) for n in dynmap.DYR_PARAMS[model]
             if n not in _DEFAULTS and r._blank(r.data.get(ren.get(n, n)))]
    if blank:
        return dynmap.Mapping(None, "refused", f"{model}: parameters {', '.join(blank)} are "
                              "blank (ANDES would fill in its own defaults; pssynth does not "
                              "assume them); the generator runs without this device")
    if model == "IEEEST":
        return dynmap.pss_ieeest(_params(r, model), label=label, **kw)
    if model == "ST2CUT":
        return dynmap.pss_st2cut(_params(r, model), label=label, **kw)
    m = dynmap.map_model(model, _params(r, model), label=label)
    if model == "EXDC2" and m.device is not None:
        # ANDES's EXDC2 (2.0) keeps VRMAX/VRMIN fixed, unlike PSS/E's, but drives the
        # field with speed × exciter output; say what differs from *this* source.
        rest = [x for x in m.detail.split("; ") if not x.startswith("EXDC2 → dc1a")]
        if m.device.values.get("aex", 0.0) > 0.0:
            rest.append("ANDES's saturation is quadratic through (E1, SE1), (E2, SE2); "
                        "dc1a's exponential goes through the same two points")
        m = dynmap.Mapping(m.device, "substituted", "; ".join(
            ["EXDC2 → dc1a: ANDES's field voltage ω·vp taken as vp (speed factor dropped; "
             "its VRMAX/VRMIN are fixed limits in ANDES too)"] + rest))
    return m
