"""PSS/E power-flow raw files (v32 to v35) and their dyr files → a pssynth case.

Supported raw versions
----------------------
- **v32, v33**: full layout (the ANDES test cases are v32/v33 files).
- **v34, v35**: the system-wide data block (GENERAL, GAUSS, ... RATING lines up to
  ``0 / END OF SYSTEM-WIDE DATA``) is skipped; generator records with NREG after IREG and
  BASLOD after PB; branch records with a NAME and 12 ratings; the v34+ "system switching
  device" section (refused: not modelled); switched shunts with SWREG/NREG (v34) and the
  ID field (v35); load DGENP/DGENQ/DGENM (v35, subtracted from the constant-power part
  when DGENM = 1). Transformer winding lines are read by their first fields (WINDV, NOMV,
  ANG), which do not move with the longer rating lists. ``@!`` comment lines are skipped.
- Versions below 32 (different bus record) and change cases (IC = 1) are refused with a
  CaseDataError.

What is read
------------
========================  ===========================================================
raw data                  pssynth
========================  ===========================================================
bus (IDE 1, 2, 3)         Bus (number, name, BASKV, AREA, VM, VA); IDE 4 buses and
                          everything on them ignored (listed)
load                      Load: constant-power part PL, QL exactly; constant-current
                          part IP·V, IQ·V at the raw voltage V as the ZIP current
                          share (separate load when the signs differ); constant-
                          admittance part YP, YQ (MW/Mvar at 1 pu) as a Shunt, exactly
fixed shunt               Shunt (GL, BL)
generator                 Generator (PG, VS, QT/QB, MBASE, STAT); the generator(s) on the
                          IDE 3 bus are the slack (first in-service one); remote
                          regulation (IREG) replaced by local (substituted); ZR → Ra of
                          the machine; ZX → x'd of GENCLS; step-up data RT/XT/GTAP
                          ignored (PSS/E uses it only in fault/switching studies)
non-transformer branch    Line (R, X, B on the system base); line shunts GI/BI/GJ/BJ as
                          Shunts at the ends; ratings ignored
two-winding transformer   Transformer: CW 1/2/3 and CZ 1/2/3 converted exactly; the
                          winding-2 ratio folded into the tap and the impedance; ANG1 →
                          shift_deg; magnetizing admittance (CM 1/2) → a Shunt at the
                          winding-1 bus; control modes (COD) ignored: tap fixed
three-winding transformer refused: CaseDataError naming the line (convert it to a star
                          of two-winding transformers first)
switched shunt            Shunt fixed at BINIT (substituted: no switching)
area                      area names used as Bus.area; zone, owner, inter-area ignored
dc lines, FACTS, GNE,     refused (listed with their line; the power flow will differ)
induction machines, ...
========================  ===========================================================

Dynamic models of the dyr file: see :mod:`pssynth.interop.dynmap`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from pssynth.errors import CaseDataError
from pssynth.interop import dynmap
from pssynth.interop._records import Record, located, split_fields
from pssynth.interop.dyr import DyrRecord, parse_dyr
from pssynth.interop.report import ImportReport, ReportBuilder
from pssynth.powersys.case import (Bus, Case, Device, Generator, Line, Load, Shunt,
                                   Transformer)

SUPPORTED_VERSIONS: tuple[int, ...] = (32, 33, 34, 35)

_SECTIONS_32 = ("bus", "load", "fixed shunt", "generator", "branch", "transformer", "area",
                "two-terminal dc line", "vsc dc line", "impedance correction table",
                "multi-terminal dc line", "multi-section line", "zone",
                "inter-area transfer", "owner", "facts device", "switched shunt",
                "gne device", "induction machine")
_SECTIONS_34 = ("bus", "load", "fixed shunt", "generator", "branch",
                "system switching device", "transformer", "area", "two-terminal dc line",
                "vsc dc line", "impedance correction table", "multi-terminal dc line",
                "multi-section line", "zone", "inter-area transfer", "owner",
                "facts device", "switched shunt", "gne device", "induction machine",
                "substation")
_IGNORED = {"area": "area data: names used as bus areas; interchange targets ignored",
            "zone": "zone data ignored", "owner": "owner data ignored",
            "inter-area transfer": "inter-area transfer data ignored",
            "impedance correction table": "impedance correction tables ignored (transformer "
                                          "impedances taken as given)",
            "multi-section line": "multi-section line groupings ignored (their sections are "
                                  "read as branches)",
            "substation": "substation (node-breaker) data ignored"}

_BUS = ("I", "NAME", "BASKV", "IDE", "AREA", "ZONE", "OWNER", "VM", "VA", "NVHI", "NVLO",
        "EVHI", "EVLO")
_LOAD = ("I", "ID", "STATUS", "AREA", "ZONE", "PL", "QL", "IP", "IQ", "YP", "YQ", "OWNER",
         "SCALE", "INTRPT", "DGENP", "DGENQ", "DGENM", "LOADTYPE")
_FSHUNT = ("I", "ID", "STATUS", "GL", "BL")
_GEN_32 = ("I", "ID", "PG", "QG", "QT", "QB", "VS", "IREG", "MBASE", "ZR", "ZX", "RT", "XT",
           "GTAP", "STAT", "RMPCT", "PT", "PB")
_GEN_34 = ("I", "ID", "PG", "QG", "QT", "QB", "VS", "IREG", "NREG", "MBASE", "ZR", "ZX",
           "RT", "XT", "GTAP", "STAT", "RMPCT", "PT", "PB", "BASLOD")
_BR_32 = ("I", "J", "CKT", "R", "X", "B", "RATEA", "RATEB", "RATEC", "GI", "BI", "GJ", "BJ",
          "ST", "MET", "LEN")
_BR_34 = (("I", "J", "CKT", "R", "X", "B", "NAME") + tuple(f"RATE{k}" for k in range(1, 13))
          + ("GI", "BI", "GJ", "BJ", "ST", "MET", "LEN"))
_TR1 = ("I", "J", "K", "CKT", "CW", "CZ", "CM", "MAG1", "MAG2", "NMETR", "NAME", "STAT")
_TR2 = ("R1-2", "X1-2", "SBASE1-2")
_TR3_32 = ("WINDV1", "NOMV1", "ANG1", "RATA1", "RATB1", "RATC1", "COD1", "CONT1", "RMA1",
           "RMI1", "VMA1", "VMI1", "NTP1", "TAB1", "CR1", "CX1")
_TR3_34 = ("WINDV1", "NOMV1", "ANG1")
_TR4 = ("WINDV2", "NOMV2")
_SWSH_32 = ("I", "MODSW", "ADJM", "STAT", "VSWHI", "VSWLO", "SWREM", "RMPCT", "RMIDNT",
            "BINIT")
_SWSH_34 = ("I", "MODSW", "ADJM", "STAT", "VSWHI", "VSWLO", "SWREG", "NREG", "RMPCT",
            "RMIDNT", "BINIT")
_SWSH_35 = ("I", "ID", "MODSW", "ADJM", "STAT", "VSWHI", "VSWLO", "SWREG", "NREG", "RMPCT",
            "RMIDNT", "BINIT")


@dataclass
class _Sections:
    lines: dict[str, list[tuple[int, str]]] = field(default_factory=dict)
    trailing: list[tuple[int, str]] = field(default_factory=list)


def read_raw(path: str | os.PathLike, *, dyr: str | os.PathLike | None = None,
             find_dyr: bool = True) -> tuple[Case, ImportReport]:
    """Read a PSS/E raw file (and its dyr file) into a pssynth case.

    Parameters
    ----------
    path : path-like
        The ``.raw`` file.
    dyr : path-like, optional
        The dynamic data file. Default: the ``.dyr`` file of the same stem beside the raw
        file, when there is one (and ``find_dyr``).
    find_dyr : bool
        Whether to look for the same-stem dyr file when ``dyr`` is not given.

    Returns
    -------
    case : Case
    report : ImportReport

    Raises
    ------
    CaseDataError
        Unreadable or malformed file; the message names the file, the line and the field.
    """
    p = Path(path)
    text = _read_text(p, "PSS/E raw file")
    dyr_text = dyr_name = None
    if dyr is None and find_dyr:
        for cand in (p.with_suffix(".dyr"), p.with_suffix(".DYR")):
            if cand.is_file():
                dyr = cand
                break
    if dyr is not None:
        dp = Path(dyr)
        dyr_text, dyr_name = _read_text(dp, "PSS/E dyr file"), dp.name
    return parse_raw(text, file=p.name, name=p.stem, dyr_text=dyr_text, dyr_file=dyr_name)


def _read_text(p: Path, what: str = "PSS/E file") -> str:
    from pssynth.fileio import MAX_IMPORT_BYTES, read_bytes_limited

    data = read_bytes_limited(p, what, max_bytes=MAX_IMPORT_BYTES)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def parse_raw(text: str, *, file: str = "case.raw", name: str | None = None,
              dyr_text: str | None = None, dyr_file: str | None = None
              ) -> tuple[Case, ImportReport]:
    """Build a case from the text of a raw file (and optionally of a dyr file).

    Parameters
    ----------
    text : str
        Raw file contents.
    file : str
        File name used in messages and the report.
    name : str, optional
        Case name (default: ``file`` without suffix).
    dyr_text, dyr_file : str, optional
        Dyr contents and its file name.

    Returns
    -------
    case : Case
    report : ImportReport
    """
    reader = _RawReader(text, file)
    reader.read()
    if dyr_text is not None:
        dfile = dyr_file or "case.dyr"
        reader.dyr = parse_dyr(dyr_text, file=dfile)
        reader.dyr_file = dfile
    case = reader.build(name or Path(file).stem or "imported")
    src = file if dyr_text is None else f"{file} + {reader.dyr_file}"
    return case, reader.report.build(src)


def _wrap(rec: Record | None, file: str, build: Callable[[], Any]) -> Any:
    """Run a constructor; a CaseDataError it raises gets the record's location."""
    if rec is None:
        return located(file, build, already=(file + ":",))
    return located(f"{rec.file}:{rec.line}: {rec.kind}", build,
                   already=(file + ":", rec.file + ":"))


class _RawReader:
    def __init__(self, text: str, file: str):
        self.text = text
        self.file = file
        self.report = ReportBuilder(file)
        self.dyr: list[DyrRecord] = []
        self.dyr_file = ""
        self.version = 33
        self.sbase = 100.0
        self.f_hz = 60.0
        self.title = ""
        self.sections = _Sections()

    # ------------------------------------------------------------- splitting
    def read(self) -> None:
        lines = self.text.splitlines()
        if not lines or not lines[0].strip():
            raise CaseDataError(f"{self.file}:1: case identification record: the file is "
                                "empty or starts with a blank line; expected 'IC, SBASE, "
                                "REV, XFRRAT, NXFRAT, BASFRQ'", field="IC", value="")
        rec = self._rec(1, lines[0], "case identification record",
                        ("IC", "SBASE", "REV", "XFRRAT", "NXFRAT", "BASFRQ"))
        ic = rec.int(0, 0)
        if ic != 0:
            raise rec.error(f"change case data (IC = {ic}) is not supported; give a base "
                            "case (IC = 0)", k=0, value=ic)
        self.sbase = rec.num(1, 100.0)
        if self.sbase <= 0:
            raise rec.error(f"expected a positive system base, got {self.sbase:g}", k=1,
                            value=self.sbase)
        if not rec.has(2):
            self.report.add(1, "case identification", "substituted",
                            "REV missing: read as a version 33 file")
        self.version = rec.int(2, 33)
        if self.version not in SUPPORTED_VERSIONS:
            raise rec.error(f"raw version {self.version} is not supported; supported "
                            f"versions are {list(SUPPORTED_VERSIONS)}", k=2,
                            value=self.version)
        self.f_hz = rec.num(5, 60.0)
        if self.f_hz <= 0:
            raise rec.error(f"expected a positive frequency, got {self.f_hz:g}", k=5,
                            value=self.f_hz)
        if not rec.has(5):
            self.report.add(1, "case identification", "substituted",
                            "BASFRQ missing: 60 Hz assumed")
        self.title = " / ".join(s.strip() for s in lines[1:3] if s.strip())
        order = _SECTIONS_32 if self.version < 34 else _SECTIONS_34
        k = 3
        k = self._skip_system_wide(lines, k)
        sec = 0
        buckets: dict[str, list[tuple[int, str]]] = {s: [] for s in order}
        while k < len(lines):
            no, line = k + 1, lines[k]
            k += 1
            s = line.strip()
            if not s or s.startswith("@!"):
                continue
            first = self._first_token(no, line, order[sec] if sec < len(order) else "data")
            if first is not None and first.upper() == "Q":
                break
            if first == "0":
                sec += 1
                continue
            if sec >= len(order):
                self.sections.trailing.append((no, line))
                continue
            buckets[order[sec]].append((no, line))
        self.sections.lines = buckets
        if self.sections.trailing:
            no = self.sections.trailing[0][0]
            self.report.add(no, "data after the last section", "ignored",
                            f"{len(self.sections.trailing)} line(s) after the last known "
                            f"section of a v{self.version} file")

    def _first_token(self, no: int, line: str, section: str) -> str | None:
        try:
            fields, _ = split_fields(line)
        except ValueError as exc:
            raise CaseDataError(f"{self.file}:{no}: {section} record: {exc} (a quote "
                                "without its closing quote)", field=section,
                                value=line) from None
        for f in fields:
            if f is not None:
                return f.strip()
        return None

    def _skip_system_wide(self, lines: list[str], k: int) -> int:
        # A system-wide data block (v34+, and some v33 writers) starts with keyword lines
        # (GENERAL, GAUSS, ...) or directly with its terminator.
        j = k
        while j < len(lines) and (not lines[j].strip() or lines[j].strip().startswith("@!")):
            j += 1
        if j >= len(lines):
            return k
        s = lines[j].strip()
        first = s.split(",")[0].split()[0] if s.split(",")[0].split() else ""
        is_block = (first[:1].isalpha() and first.upper() != "Q") or (
            first == "0" and "SYSTEM" in s.upper())
        if not is_block:
            return k
        while j < len(lines):
            s = lines[j].strip()
            j += 1
            if s.split("/")[0].strip().rstrip(",").strip() == "0":
                self.report.add(k + 1, "system-wide data", "ignored",
                                "system-wide data block (solution parameters, rating set "
                                "names) ignored")
                return j
        raise CaseDataError(f"{self.file}:{k + 1}: system-wide data: not terminated by a "
                            "'0 / END OF SYSTEM-WIDE DATA' line", field="system-wide data")

    def _rec(self, no: int, line: str, kind: str, names: tuple[str, ...]) -> Record:
        try:
            fields, _ = split_fields(line)
        except ValueError as exc:
            raise CaseDataError(f"{self.file}:{no}: {kind}: {exc}", field=kind,
                                value=line) from None
        return Record(self.file, no, kind, tuple(fields), names)

    # ------------------------------------------------------------- building
    def build(self, name: str) -> Case:
        L = self.sections.lines
        buses = self._buses(L.get("bus", []))
        self.area_names = self._areas(L.get("area", []))
        loads, shunts = self._loads(L.get("load", []), buses)
        shunts += self._fixed_shunts(L.get("fixed shunt", []), buses)
        gens = self._generators(L.get("generator", []), buses)
        lines, br_shunts = self._branches(L.get("branch", []), buses)
        trs, tr_shunts = self._transformers(L.get("transformer", []), buses)
        shunts += br_shunts + tr_shunts
        shunts += self._switched_shunts(L.get("switched shunt", []), buses)
        for sec, items in L.items():
            if sec in ("bus", "load", "fixed shunt", "generator", "branch", "transformer",
                       "switched shunt") or not items:
                continue
            n, first = len(items), items[0][0]
            if sec in _IGNORED:
                self.report.add(first, f"{sec} data", "ignored",
                                f"{_IGNORED[sec]} ({n} line(s))")
            else:
                self.report.add(first, f"{sec} data", "refused",
                                f"{n} line(s) of {sec} data not modelled by pssynth; the "
                                "power flow will differ from PSS/E's")
        generators = self._devices(gens)
        bus_objs = []
        for num, b in buses.items():
            if b["ide"] == 4:
                continue
            area = self.area_names.get(b["area"], str(b["area"]))
            bus_objs.append(_wrap(b["rec"], self.file, lambda b=b, num=num, area=area: Bus(
                number=num, name=b["name"], base_kv=b["baskv"], area=area, v_pu=b["vm"],
                va_deg=b["va"])))
        return _wrap(None, self.file, lambda: Case(
            name=name, base_mva=self.sbase, f_hz=self.f_hz, buses=tuple(bus_objs),
            lines=tuple(lines), transformers=tuple(trs), generators=tuple(generators),
            loads=tuple(loads), shunts=tuple(shunts),
            description=f"imported from PSS/E v{self.version} raw file {self.file}"
                        + (f": {self.title}" if self.title else "")))

    def _buses(self, items: list[tuple[int, str]]) -> dict[int, dict[str, Any]]:
        buses: dict[int, dict[str, Any]] = {}
        names: dict[str, int] = {}
        for no, line in items:
            rec = self._rec(no, line, "bus record", _BUS)
            num = rec.int(0)
            if num <= 0:
                raise rec.error(f"expected a positive bus number, got {num}", k=0, value=num)
            if num in buses:
                raise rec.error(f"duplicate bus number {num} (first at line "
                                f"{buses[num]['rec'].line})", k=0, value=num)
            baskv = rec.num(2, 0.0)
            if baskv <= 0.0:
                raise rec.error(f"expected a positive base voltage in kV, got {baskv:g}", k=2,
                                value=baskv)
            ide = rec.int(3, 1)
            if ide not in (1, 2, 3, 4):
                raise rec.error(f"bus type must be 1, 2, 3 or 4, got {ide}", k=3, value=ide)
            vm = rec.num(7, 1.0)
            if vm <= 0.0:
                raise rec.error(f"expected a positive voltage magnitude, got {vm:g}", k=7,
                                value=vm)
            va = rec.num(8, 0.0)
            nm = rec.text(1)
            detail = f"BASKV = {baskv:g} kV, IDE = {ide}, VM = {vm:g} pu, VA = {va:g} deg"
            if not nm or nm in names:
                why = "empty" if not nm else f"also used by bus {names[nm]}"
                new = f"{nm} ({num})" if nm else str(num)
                detail += f"; name {nm!r} {why}: named {new!r}"
                nm = new
            names[nm] = num
            buses[num] = dict(rec=rec, name=nm, baskv=baskv, ide=ide, area=rec.int(4, 1),
                              vm=vm, va=va)
            if ide == 4:
                self.report.add(no, f"bus {num}", "ignored",
                                "isolated bus (IDE = 4) left out with everything on it")
            else:
                self.report.add(no, f"bus {num}", "mapped", detail)
        if not buses:
            raise CaseDataError(f"{self.file}: bus data: no bus records", field="bus")
        return buses

    def _areas(self, items: list[tuple[int, str]]) -> dict[int, str]:
        out: dict[int, str] = {}
        for no, line in items:
            try:
                fields, _ = split_fields(line)
                out[int(str(fields[0]).strip())] = str(fields[4]).strip() or str(fields[0])
            except (ValueError, IndexError):
                continue
        return out

    def _bus_ref(self, rec: Record, k: int, buses: dict[int, dict[str, Any]],
                 what: str) -> int | None:
        num = abs(rec.int(k))
        if num not in buses:
            raise rec.error(f"unknown bus {num} (not in the bus data)", k=k, value=num)
        if buses[num]["ide"] == 4:
            self.report.add(rec.line, what, "ignored", f"on isolated bus {num} (IDE = 4)")
            return None
        return num

    def _loads(self, items, buses):
        loads, shunts = [], []
        seen: set[str] = set()
        for no, line in items:
            rec = self._rec(no, line, "load record", _LOAD)
            bus = self._bus_ref(rec, 0, buses, f"load at line {no}")
            lid = rec.text(1, "1") or "1"
            if bus is None:
                continue
            nm = f"D{bus}-{lid}"
            if nm in seen:
                raise rec.error(f"duplicate load identifier {lid!r} at bus {bus}", k=1,
                                value=lid)
            seen.add(nm)
            on = rec.int(2, 1) == 1
            pl, ql = rec.num(5, 0.0), rec.num(6, 0.0)
            ip, iq = rec.num(7, 0.0), rec.num(8, 0.0)
            yp, yq = rec.num(9, 0.0), rec.num(10, 0.0)
            notes = []
            if self.version >= 35 and rec.int(16, 0) == 1:
                dp, dq = rec.num(14, 0.0), rec.num(15, 0.0)
                if dp or dq:
                    pl, ql = pl - dp, ql - dq
                    notes.append(f"distributed generation DGENP/DGENQ = {dp:g}/{dq:g} "
                                 "subtracted from the constant-power part")
            v0 = buses[bus]["vm"]
            action = "mapped"
            made = []
            p_i, q_i = ip * v0, iq * v0
            if pl or ql or p_i or q_i:
                parts = self._zip_loads(rec, nm, bus, pl, ql, p_i, q_i, on)
                loads.extend(parts)
                made.append(" + ".join(ld.name for ld in parts))
                if ip or iq:
                    action = "substituted"
                    notes.append(f"constant-current part IP, IQ = {ip:g}, {iq:g} (at 1 pu) "
                                 f"taken as {p_i:.6g} MW, {q_i:.6g} Mvar at the raw voltage "
                                 f"{v0:g} pu, as the ZIP current share (exact at that "
                                 "voltage)")
            if yp or yq:
                sh = _wrap(rec, self.file, lambda: Shunt(name=f"Y{bus}-{lid}", bus=bus,
                                                         g_mw=yp, b_mvar=yq, in_service=on))
                shunts.append(sh)
                made.append(sh.name)
                notes.append(f"constant-admittance part YP, YQ = {yp:g}, {yq:g} as shunt "
                             f"{sh.name} (exact)")
            if not made:
                self.report.add(no, f"load {bus} '{lid}'", "ignored", "zero load")
                continue
            detail = (f"→ {', '.join(made)}: constant power PL, QL = {pl:g}, {ql:g} "
                      "exactly" + ("; " + "; ".join(notes) if notes else ""))
            self.report.add(no, f"load {bus} '{lid}'", action, detail)
        return loads, shunts

    def _zip_loads(self, rec, nm, bus, pl, ql, p_i, q_i, on) -> list[Load]:
        def shares(const, cur):
            tot = const + cur
            if tot == 0.0:
                return 0.0, (0.0, 0.0, 1.0)
            if (const >= 0) == (cur >= 0) or const == 0.0 or cur == 0.0:
                return tot, (0.0, cur / tot, const / tot)
            return None

        sp, sq = shares(pl, p_i), shares(ql, q_i)
        if sp is not None and sq is not None:
            (p0, (pz, pi, pp)), (q0, (qz, qi, qp)) = sp, sq
            return [_wrap(rec, self.file, lambda: Load(
                name=nm, bus=bus, p_mw=p0, q_mvar=q0, p_z=pz, p_i=pi, p_p=pp, q_z=qz,
                q_i=qi, q_p=qp, in_service=on))]
        return [_wrap(rec, self.file, lambda: Load(
                    name=nm, bus=bus, p_mw=pl, q_mvar=ql, p_z=0.0, p_p=1.0, q_z=0.0, q_p=1.0,
                    in_service=on)),
                _wrap(rec, self.file, lambda: Load(
                    name=f"{nm}-I", bus=bus, p_mw=p_i, q_mvar=q_i, p_z=0.0, p_i=1.0,
                    q_z=0.0, q_i=1.0, in_service=on))]

    def _fixed_shunts(self, items, buses):
        out = []
        for no, line in items:
            rec = self._rec(no, line, "fixed shunt record", _FSHUNT)
            bus = self._bus_ref(rec, 0, buses, f"fixed shunt at line {no}")
            if bus is None:
                continue
            sid = rec.text(1, "1") or "1"
            gl, bl = rec.num(3, 0.0), rec.num(4, 0.0)
            sh = _wrap(rec, self.file, lambda: Shunt(name=f"SH{bus}-{sid}", bus=bus, g_mw=gl,
                                                     b_mvar=bl, in_service=rec.int(2, 1) == 1))
            out.append(sh)
            self.report.add(no, f"fixed shunt {bus} '{sid}'", "mapped",
                            f"→ {sh.name}: GL = {gl:g} MW, BL = {bl:g} Mvar at 1 pu")
        return out

    def _switched_shunts(self, items, buses):
        out = []
        names = _SWSH_32 if self.version < 34 else _SWSH_34 if self.version == 34 else _SWSH_35
        k_stat, k_binit = names.index("STAT"), names.index("BINIT")
        for no, line in items:
            rec = self._rec(no, line, "switched shunt record", names)
            bus = self._bus_ref(rec, 0, buses, f"switched shunt at line {no}")
            if bus is None:
                continue
            sid = rec.text(1, "1") if self.version >= 35 else ""
            binit = rec.num(k_binit, 0.0)
            nm = f"SW{bus}" + (f"-{sid}" if sid else "")
            sh = _wrap(rec, self.file, lambda: Shunt(
                name=nm, bus=bus, b_mvar=binit, in_service=rec.int(k_stat, 1) == 1))
            out.append(sh)
            self.report.add(no, f"switched shunt {bus}", "substituted",
                            f"→ {sh.name}: fixed at its initial value BINIT = {binit:g} Mvar "
                            "(switching not modelled)")
        return out

    def _generators(self, items, buses):
        names = _GEN_32 if self.version < 34 else _GEN_34
        ix = {n: k for k, n in enumerate(names)}
        gens = []
        seen: dict[tuple[int, str], int] = {}
        for no, line in items:
            rec = self._rec(no, line, "generator record", names)
            bus = self._bus_ref(rec, 0, buses, f"generator at line {no}")
            gid = rec.text(1, "1") or "1"
            if bus is None:
                continue
            if (bus, gid) in seen:
                raise rec.error(f"duplicate machine identifier {gid!r} at bus {bus} (first "
                                f"at line {seen[(bus, gid)]})", k=1, value=gid)
            seen[(bus, gid)] = no
            mbase = rec.num(ix["MBASE"], self.sbase)
            if mbase <= 0:
                raise rec.error(f"expected a positive machine base, got {mbase:g}",
                                k=ix["MBASE"], value=mbase)
            g = dict(rec=rec, bus=bus, id=gid, pg=rec.num(ix["PG"], 0.0),
                     qt=rec.num(ix["QT"], 9999.0), qb=rec.num(ix["QB"], -9999.0),
                     vs=rec.num(ix["VS"], 1.0), ireg=rec.int(ix["IREG"], 0), mbase=mbase,
                     zr=rec.num(ix["ZR"], 0.0), zx=rec.num(ix["ZX"], 1.0),
                     rt=rec.num(ix["RT"], 0.0), xt=rec.num(ix["XT"], 0.0),
                     gtap=rec.num(ix["GTAP"], 1.0), on=rec.int(ix["STAT"], 1) == 1)
            if g["vs"] <= 0:
                raise rec.error(f"expected a positive voltage set point, got {g['vs']:g}",
                                k=ix["VS"], value=g["vs"])
            if g["qt"] < g["qb"]:
                raise rec.error(f"QT = {g['qt']:g} is below QB = {g['qb']:g}", k=ix["QT"],
                                value=g["qt"])
            notes, action = [], "mapped"
            ide = buses[bus]["ide"]
            if g["ireg"] not in (0, bus):
                action = "substituted"
                notes.append(f"remote regulation of bus {g['ireg']} (IREG) replaced by "
                             f"regulation of its own bus at VS = {g['vs']:g} pu")
            if ide == 1 and g["on"]:
                action = "substituted"
                notes.append("on a load bus (IDE = 1), where PSS/E holds PG, QG: taken as a "
                             f"PV generator at VS = {g['vs']:g}")
            k_wmod = len(names) + 8
            wmod = rec.int(k_wmod, 0)
            if wmod != 0:
                action = "substituted"
                notes.append(f"wind machine control mode WMOD = {wmod} (WPF = "
                             f"{rec.num(k_wmod + 1, 1.0):g}) not modelled: taken as a "
                             "conventional generator")
            if g["rt"] or g["xt"] or g["gtap"] != 1.0:
                notes.append("step-up transformer data RT/XT/GTAP ignored (PSS/E uses it only "
                             "in fault and switching studies)")
            g["action"], g["notes"] = action, notes
            gens.append(g)
        slack_buses = sorted({g["bus"] for g in gens if g["on"] and buses[g["bus"]]["ide"] == 3})
        if len(slack_buses) > 1:
            raise CaseDataError(f"{self.file}: bus data: several swing buses (IDE = 3) with "
                                f"in-service generators: {slack_buses}; pssynth needs exactly "
                                "one slack", field="IDE", value=slack_buses)
        if not slack_buses:
            swing = [n for n, b in buses.items() if b["ide"] == 3]
            raise CaseDataError(f"{self.file}: bus data: no swing bus (IDE = 3) with an "
                                f"in-service generator (swing buses: {swing or 'none'}); "
                                "pssynth needs exactly one slack", field="IDE", value=swing)
        done = False
        for g in gens:
            g["slack"] = False
            if not done and g["on"] and g["bus"] == slack_buses[0]:
                g["slack"] = done = True
        return gens

    def _branches(self, items, buses):
        names = _BR_32 if self.version < 34 else _BR_34
        ix = {n: k for k, n in enumerate(names)}
        lines, shunts = [], []
        for no, line in items:
            rec = self._rec(no, line, "branch record", names)
            i = self._bus_ref(rec, 0, buses, f"branch at line {no}")
            j = self._bus_ref(rec, 1, buses, f"branch at line {no}")
            ckt = rec.text(2, "1") or "1"
            if i is None or j is None:
                continue
            nm = f"L{i}-{j}-{ckt}"
            r, x, b = rec.num(3), rec.num(4), rec.num(5, 0.0)
            on = rec.int(ix["ST"], 1) == 1
            ln = _wrap(rec, self.file, lambda: Line(name=nm, from_bus=i, to_bus=j,
                                                    r_pu=r + 0.0, x_pu=x, b_pu=b + 0.0,
                                                    in_service=on))
            lines.append(ln)
            notes = []
            for gk, bk, bus in (("GI", "BI", i), ("GJ", "BJ", j)):
                gv, bv = rec.num(ix[gk], 0.0), rec.num(ix[bk], 0.0)
                if gv or bv:
                    sh = _wrap(rec, self.file, lambda gv=gv, bv=bv, bus=bus: Shunt(
                        name=f"{nm}@{bus}", bus=bus, g_mw=gv * self.sbase,
                        b_mvar=bv * self.sbase, in_service=on))
                    shunts.append(sh)
                    notes.append(f"line shunt {gk}, {bk} as {sh.name}")
            self.report.add(no, f"branch {i}-{j} '{ckt}'", "mapped",
                            f"→ {nm}: R, X, B on the system base" +
                            (("; " + "; ".join(notes)) if notes else "") + "; ratings ignored")
        return lines, shunts

    def _transformers(self, items, buses):
        trs, shunts = [], []
        k = 0
        tr3 = _TR3_32 if self.version < 34 else _TR3_34
        while k < len(items):
            no, line = items[k]
            r1 = self._rec(no, line, "transformer record line 1", _TR1)
            kk = r1.int(2, 0)
            nlines = 4 if kk == 0 else 5
            if kk != 0:
                raise r1.error(f"three-winding transformer (K = {kk}) is not supported; "
                               "replace it by a star bus and three two-winding transformers",
                               k=2, value=kk)
            if k + nlines > len(items):
                raise r1.error(f"transformer record needs {nlines} lines, found "
                               f"{len(items) - k} before the end of the section")
            r2 = self._rec(items[k + 1][0], items[k + 1][1], "transformer record line 2", _TR2)
            r3 = self._rec(items[k + 2][0], items[k + 2][1], "transformer record line 3", tr3)
            r4 = self._rec(items[k + 3][0], items[k + 3][1], "transformer record line 4", _TR4)
            k += nlines
            i = self._bus_ref(r1, 0, buses, f"transformer at line {no}")
            j = self._bus_ref(r1, 1, buses, f"transformer at line {no}")
            ckt = r1.text(3, "1") or "1"
            if i is None or j is None:
                continue
            tr, sh, detail = self._one_transformer(r1, r2, r3, r4, i, j, ckt, buses)
            trs.append(tr)
            if sh is not None:
                shunts.append(sh)
            self.report.add(no, f"transformer {i}-{j} '{ckt}'", "mapped", detail)
        return trs, shunts

    def _one_transformer(self, r1, r2, r3, r4, i, j, ckt, buses):
        nm = f"T{i}-{j}-{ckt}"
        cw, cz, cm = r1.int(4, 1), r1.int(5, 1), r1.int(6, 1)
        for val, kcol, nmx in ((cw, 4, "CW"), (cz, 5, "CZ"), (cm, 6, "CM")):
            if val not in ((1, 2, 3) if nmx != "CM" else (1, 2)):
                raise r1.error(f"{nmx} must be {'1, 2 or 3' if nmx != 'CM' else '1 or 2'}, "
                               f"got {val}", k=kcol, value=val)
        kv_i, kv_j = buses[i]["baskv"], buses[j]["baskv"]
        windv1, nomv1, ang1 = r3.num(0, 1.0), r3.num(1, 0.0), r3.num(2, 0.0)
        windv2, nomv2 = r4.num(0, 1.0), r4.num(1, 0.0)
        nomv1 = nomv1 if nomv1 > 0 else kv_i
        nomv2 = nomv2 if nomv2 > 0 else kv_j
        if windv1 <= 0:
            raise r3.error(f"expected a positive winding ratio or voltage, got {windv1:g}", k=0,
                           value=windv1)
        if windv2 <= 0:
            raise r4.error(f"expected a positive winding ratio or voltage, got {windv2:g}", k=0,
                           value=windv2)
        if cw == 1:
            t1, t2 = windv1, windv2
        elif cw == 2:
            t1, t2 = windv1 / kv_i, windv2 / kv_j
        else:
            t1, t2 = windv1 * nomv1 / kv_i, windv2 * nomv2 / kv_j
        r, x = r2.num(0, 0.0), r2.num(1)
        sb12 = r2.num(2, self.sbase)
        if sb12 <= 0:
            raise r2.error(f"expected a positive winding base, got {sb12:g}", k=2, value=sb12)
        if cz == 1:
            mva = self.sbase
            fz = 1.0
            zdesc = "impedance on the system base"
        else:
            mva = sb12
            fz = (nomv1 / kv_i) ** 2
            if cz == 3:
                rr = r / (1e6 * sb12)
                if x < rr:
                    raise r2.error(f"|Z| = {x:g} pu is below the resistance {rr:g} pu from the "
                                   f"load loss R = {r:g} W (CZ = 3)", k=1, value=x)
                r, x = rr, math.sqrt(x * x - rr * rr)
            zdesc = (f"impedance on SBASE1-2 = {sb12:g} MVA" +
                     (f" and winding voltage {nomv1:g} kV (rescaled to the bus base)"
                      if fz != 1.0 else "") + (" (CZ = 3: R from load loss)" if cz == 3 else ""))
        f = fz * t2 * t2
        tr = _wrap(r1, self.file, lambda: Transformer(
            name=nm, from_bus=i, to_bus=j, r_pu=r * f + 0.0, x_pu=x * f, mva_base=mva,
            tap_ratio=t1 / t2, shift_deg=ang1 + 0.0, in_service=r1.int(11, 1) == 1))
        notes = [f"→ {nm}: CW = {cw}, CZ = {cz}: {zdesc}; tap {t1 / t2:.6g} on bus {i}"]
        if abs(t2 - 1.0) > 1e-12:
            notes.append(f"winding-2 ratio {t2:.6g} folded into the tap and the impedance")
        if ang1:
            notes.append(f"phase shift ANG1 = {ang1:g} deg")
        if self.version < 34 and r3.int(6, 0) != 0:
            notes.append(f"control mode COD1 = {r3.int(6, 0)} ignored: tap fixed at its "
                         "given value")
        if self.version < 34 and r3.int(13, 0) != 0:
            notes.append(f"impedance correction table TAB1 = {r3.int(13, 0)} ignored")
        mag1, mag2 = r1.num(7, 0.0), r1.num(8, 0.0)
        sh = None
        if mag1 or mag2:
            if cm == 1:
                g_pu, b_pu = mag1, mag2
            else:
                g_pu = mag1 / 1e6 / self.sbase
                y = mag2 * sb12 / self.sbase * (kv_i / nomv1) ** 2
                b_pu = -math.sqrt(max(y * y - g_pu * g_pu, 0.0))
            sh = _wrap(r1, self.file, lambda: Shunt(
                name=f"{nm}@{i}", bus=i, g_mw=g_pu * self.sbase, b_mvar=b_pu * self.sbase,
                in_service=r1.int(11, 1) == 1))
            notes.append(f"magnetizing admittance (CM = {cm}) as shunt {sh.name} at the "
                         f"winding-1 bus: {sh.g_mw:g} MW, {sh.b_mvar:g} Mvar at 1 pu")
        notes.append("ratings ignored")
        return tr, sh, "; ".join(notes)

    # -------------------------------------------------------------- dynamics
    def _devices(self, gens: list[dict[str, Any]]) -> list[Generator]:
        by_key: dict[tuple[int, str], dict[str, DyrRecord]] = {}
        keys = {(g["bus"], g["id"]) for g in gens}
        for rec in self.dyr:
            if rec.params is None:
                self.report.add(rec.line, f"{rec.model} record", "refused",
                                f"model {rec.model} is not supported by the importer "
                                f"(supported: {', '.join(sorted(dynmap.DYR_PARAMS))}); "
                                "record skipped", file=self.dyr_file)
                continue
            key = (rec.bus, rec.gen_id)
            if key not in keys:
                self.report.add(rec.line, rec.label, "refused",
                                f"no generator at bus {rec.bus} with "
                                f"identifier '{rec.gen_id}' in the raw data; record skipped",
                                file=self.dyr_file)
                continue
            fam = dynmap.FAMILY[rec.model]
            slot = by_key.setdefault(key, {})
            if fam in slot:
                raise CaseDataError(f"{self.dyr_file}:{rec.line}: {rec.model} record: "
                                    f"generator at bus {rec.bus} '{rec.gen_id}' already has a "
                                    f"{fam} model ({slot[fam].model} at line "
                                    f"{slot[fam].line})", field=fam, value=rec.model)
            slot[fam] = rec
        out = []
        for g in gens:
            name = f"G{g['bus']}-{g['id']}"
            label = f"generator[{name!r}]"
            recs = by_key.get((g["bus"], g["id"]), {})
            devs: dict[str, Device] = {}
            for fam in ("machine", "exciter", "governor", "pss"):
                rec = recs.get(fam)
                if rec is None:
                    continue
                m = self._map(rec, g, f"{label}.{fam}")
                self.report.add(rec.line, rec.label, m.action, m.detail, file=self.dyr_file)
                if m.device is not None:
                    devs[fam] = m.device
            if "machine" not in devs:
                m = dynmap.classical_default(xd_p=g["zx"], ra=g["zr"], label=f"{label}.machine")
                devs["machine"] = m.device
                why = "" if not recs else " (its dyr records give no usable machine model)"
                self.report.add(g["rec"].line, f"generator {g['bus']} '{g['id']}'",
                                "substituted", m.detail + why)
            for fam in ("exciter", "governor", "pss"):
                devs.setdefault(fam, Device(fam, "none", {}, label=f"{label}.{fam}"))
            detail = (f"→ {name}: PG = {g['pg']:g} MW, VS = {g['vs']:g} pu, MBASE = "
                      f"{g['mbase']:g} MVA" + (", slack (swing bus)" if g["slack"] else ""))
            if g["notes"]:
                detail += "; " + "; ".join(g["notes"])
            self.report.add(g["rec"].line, f"generator {g['bus']} '{g['id']}'", g["action"],
                            detail)
            q_max = g["qt"] if g["qt"] < 9999.0 else None
            q_min = g["qb"] if g["qb"] > -9999.0 else None
            out.append(_wrap(g["rec"], self.file, lambda g=g, name=name, devs=devs, q_max=q_max,
                             q_min=q_min: Generator(
                name=name, bus=g["bus"], mva_base=g["mbase"], p_mw=g["pg"], v_set_pu=g["vs"],
                machine=devs["machine"], exciter=devs["exciter"], governor=devs["governor"],
                pss=devs["pss"], slack=g["slack"], q_min_mvar=q_min, q_max_mvar=q_max,
                in_service=g["on"])))
        return out

    def _map(self, rec: DyrRecord, g: dict[str, Any], label: str) -> dynmap.Mapping:
        try:
            m = dynmap.map_model(rec.model, rec.params, label=label, xd_p=g["zx"],
                                 ra=max(g["zr"], 0.0))
            if rec.model in ("GENROU", "GENSAL") and abs(g["zx"] - rec.params["XDPP"]) > 1e-6:
                m = dynmap.Mapping(m.device, m.action, m.detail + f"; the generator's ZSORCE "
                                   f"X = {g['zx']:g} differs from X''d = "
                                   f"{rec.params['XDPP']:g}: X''d used")
            return m
        except CaseDataError as exc:
            raise CaseDataError(f"{self.dyr_file}:{rec.line}: {rec.model} record: {exc}",
                                field=exc.field, value=exc.value) from None
