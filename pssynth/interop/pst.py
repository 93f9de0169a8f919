"""Power System Toolbox (PST, Chow & Rogers) ``.m`` data files → a pssynth case.

The file is read as text (see :mod:`pssynth.interop._mfile`); no MATLAB is needed.
Scalars ``basmva`` (system base, default 100 MVA) and ``sys_freq`` (default 60 Hz) are
read when present.

PST column conventions used (1-based, as in PST's data file comments)
---------------------------------------------------------------------
``bus``
    1 number, 2 voltage (pu), 3 angle (deg), 4 p_gen, 5 q_gen, 6 p_load, 7 q_load,
    8 G shunt, 9 B shunt (pu on ``basmva``; B > 0 capacitive), 10 type (1 swing,
    2 generator, 3 load), 11 q_gen_max, 12 q_gen_min (pu), 13 rated voltage (kV),
    14-15 v_max, v_min (ignored).
``line``
    1 from bus, 2 to bus, 3 r, 4 x, 5 total charging b (pu on ``basmva``), 6 tap ratio
    (0 = no transformer), 7 phase shift (deg), 8-10 tap limits and step (ignored). A row
    with a non-zero tap or shift, or joining buses of different rated voltage, is a
    Transformer (tap on the from bus, mva_base = ``basmva``; its charging, if any, as
    half shunts at both ends, as PST places it); other rows are Lines.
``mac_con``
    1 machine number, 2 bus, 3 MVA base, 4 x_l, 5 r_a, 6 x_d, 7 x'_d, 8 x"_d, 9 T'_do,
    10 T"_do, 11 x_q, 12 x'_q, 13 x"_q, 14 T'_qo, 15 T"_qo, 16 H, 17 d_o, 18 d_1,
    19 bus (repeated), 20 S(1.0), 21 S(1.2), 22-23 P and Q shares of the bus generation.
    x_d = 0: classical (mac_em) → classical; x"_d = 0: transient (mac_tra) →
    substituted by classical (pssynth has no two-axis model); otherwise subtransient
    (mac_sub, GENROU-type) → genrou (d_1 dropped, stated). S(1.0), S(1.2) are not
    applied, as PSTess's mac_sub computes no saturation (stated when non-zero);
    ``read_pst(..., saturation=True)`` makes them GENROU's s10, s12 instead. pssynth's GENROU is PST's mac_sub without its two speed
    terms (PSTess 1.1 multiplies the subtransient voltage by ω and takes the mechanical
    torque as P_m/ω; PST 3.0 and pssynth do neither): see docs/validation.md.
``exc_con``
    1 type, 2 machine, 3 T_R, 4 K_A, 5 T_A, 6 T_B, 7 T_C, 8 V_Rmax (E_fd max for
    type 0), 9 V_Rmin, 10 K_E, 11 T_E, 12 E_1, 13 S(E_1), 14 E_2, 15 S(E_2), 16 K_F,
    17 T_F. Type 0 (smpexc: lag T_R, lead-lag T_C/T_B, K_A/(1+sT_A), E_fd limits) →
    st1a exactly; type 1 (exc_dc12, IEEE DC1A) → dc1a (saturation fitted exactly
    through the two points); type 3 (exc_st3) → st1a linearised (below); type 2 refused.
``pss_con``
    1 type (1 speed input, 2 power input), 2 machine, 3 K·T_w (PST's convention: the
    gain times the washout time constant), 4 washout T_w, 5 T_1, 6 T_2, 7 T_3, 8 T_4
    (lead, lag, lead, lag), 9 max, 10 min output. PST's washout state is driven by
    (K·T_w)/T_w · ω, so the output is K·sT_w/(1+sT_w)·(1+sT_1)/(1+sT_2)·(1+sT_3)/(1+sT_4)
    with K = column 3 / column 4. Type 1 → leadlag exactly with k_pu = column 3 /
    column 4 (T_w > 0 required); type 2 refused.
``tg_con``
    1 type (1), 2 machine, 3 speed set point, 4 1/R, 5 T_max, 6 T_s (servo), 7 T_c
    (governor lag), 8 T_3 (governor lead), 9 T_4 (turbine lead), 10 T_5 (reheater lag)
    → pst_tg exactly (1/R · 1/(1+sT_s) · (1+sT_3)/(1+sT_c) · (1+sT_4)/(1+sT_5), demand
    clamped to [0, T_max]; a negative T_4, PST's hydro approximation, is kept).
``load_con``
    1 bus, 2 constant-power P share, 3 constant-power Q share, 4 constant-current P
    share, 5 constant-current Q share; the rest is constant impedance (PST's rule, also
    for buses not listed).

PST conventions (as PST's own initialisation applies them)
-------------------------------------------------------
- ``mac_con``: x"_q ≠ x"_d → x"_q = x"_d (mac_sub requires it); T"_qo = 0 (no q-axis
  subtransient winding) → T"_qo = 999 s and x'_q = x"_q, which decouples the winding;
  T'_qo = 0 → 999 s (the winding's flux held), and where the file's x'_q is not a valid
  GENROU reactance the winding is removed instead (x'_q = x_q); x_l ≥ x"_d →
  x_l = 0.999 x"_d (GENROU needs x_l < x"_d).
- ``tg_con`` with 1/R = 0 (PST's baseloaded unit) and ``exc_con`` with K_A = 0 are inactive:
  dropped with a note (constant mechanical power / field voltage). ``gov_flag = false``
  (``datane_hiskens.m``) baseloads every governor.
- ``exc_con`` type 3 (exc_st3, potential-source ST3 with K_G = K_I = X_L = K_C = 0) → st1a
  linearised at the stored terminal voltage (see :func:`_map_st3`); type 1 with T_A = 0
  gets a 1 ms regulator lag.
- A PV bus (type 2) without a machine holds its voltage as in PST's loadflow: the power
  flow is solved with that bus at its stored |V| and p_gen, and the solved (P, Q) becomes a
  constant-admittance injection at that voltage (PST's red_ybus folds it into the bus
  load for the simulation), see :func:`_hold_voltages`. Generation on a load bus (type 3)
  without a machine → a constant-admittance injection at the stored voltage; a swing bus
  without a machine gets a classical default machine.
- ``ind_con``/``mld_con`` (induction motors taking a share of the bus load) → that share
  kept as static load (same power flow, no slip dynamics), stated as substituted.
- ``lmon_con`` (line monitor list for svm_mgen) is ignored; transposed matrices ``[...]'``
  are read (:mod:`pssynth.interop._mfile`).

``lmod_con`` / ``rlmod_con`` (load modulation: inputs of PST's simulation driven by a
user's signal) are accepted as inactive inputs and named in the report. Other PST
matrices (``svc_con``, ``tcsc_con``, ``dcsp_con``, ``dcl_con``, ``ibus_con``, ...) are
refused (listed); ``sw_con`` (the switching sequence of a simulation) is ignored.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Callable

from pssynth.errors import CaseDataError
from pssynth.interop import dynmap
from pssynth.interop._records import located
from pssynth.interop._mfile import eval_number, parse_mfile
from pssynth.interop.report import ImportReport, ReportBuilder
from pssynth.powersys.case import (Bus, Case, Device, Generator, Line, Load, Shunt,
                                   Transformer)

_COLS = {
    "bus": ("bus number", "V", "angle", "p_gen", "q_gen", "p_load", "q_load", "G shunt",
            "B shunt", "bus type", "q_max", "q_min", "V_rated", "v_max", "v_min"),
    "line": ("from bus", "to bus", "r", "x", "b", "tap", "phase", "tapmax", "tapmin",
             "tapsize"),
    "mac_con": ("machine", "bus", "MVA base", "x_l", "r_a", "x_d", "x'_d", "x\"_d", "T'_do",
                "T\"_do", "x_q", "x'_q", "x\"_q", "T'_qo", "T\"_qo", "H", "d_o", "d_1",
                "bus (col 19)", "S(1.0)", "S(1.2)", "P share", "Q share"),
    "exc_con": ("type", "machine", "T_R", "K_A", "T_A", "T_B", "T_C", "V_Rmax", "V_Rmin",
                "K_E", "T_E", "E_1", "S(E_1)", "E_2", "S(E_2)", "K_F", "T_F"),
    "pss_con": ("type", "machine", "K*T_w", "T_w", "T_1", "T_2", "T_3", "T_4", "max", "min"),
    "tg_con": ("type", "machine", "wf", "1/R", "T_max", "T_s", "T_c", "T_3", "T_4", "T_5"),
    "load_con": ("bus", "P const power", "Q const power", "P const current",
                 "Q const current"),
}
_MIN_COLS = {"bus": 10, "line": 5, "mac_con": 16, "exc_con": 9, "pss_con": 10, "tg_con": 10,
             "load_con": 5}
_REFUSED = ("igen_con", "svc_con", "tcsc_con", "dcsp_con", "dcl_con", "dcr_con", "dci_con", "ibus_con",
            "pwrmod_con", "ess_con", "dpw_con", "netg_con")
_IGNORED = ("sw_con", "dcd_con", "dcc_con", "lmon_con")
#: Load-modulation matrices: inputs of PST's simulation (its ml_sig / rml_sig drive them),
#: with no signal in the case data; accepted as inactive (no device, no dynamics).
_MODULATION = ("lmod_con", "rlmod_con")
#: Induction-motor matrices: PST's motors take a share of the bus load (ind_con column 15);
#: pssynth keeps that share as static load (same power flow, no slip dynamics).
_MOTORS = ("ind_con", "mld_con")
#: PST's mac_sub replaces a zero q-axis time constant by this value (s).
_PST_ABSENT_T = 999.0


class _Row:
    """One matrix row with located, typed access."""

    def __init__(self, file: str, mat: str, line: int, elems: tuple[str, ...]):
        self.file, self.mat, self.line, self.elems = file, mat, line, elems

    def error(self, message: str, *, col: int | None = None, value: Any = None
              ) -> CaseDataError:
        where = f"{self.file}:{self.line}: {self.mat} row"
        if col is None:
            return CaseDataError(f"{where}: {message}", field=self.mat, value=value)
        names = _COLS.get(self.mat, ())
        nm = names[col - 1] if col - 1 < len(names) else f"column {col}"
        return CaseDataError(f"{where}: field {nm} (column {col}): {message}",
                             field=f"{self.mat}[{col}]", value=value)

    def num(self, col: int, default: float | None = None) -> float:
        if col > len(self.elems):
            if default is None:
                raise self.error(f"missing (the row has {len(self.elems)} columns)", col=col)
            return default
        try:
            return eval_number(self.elems[col - 1])
        except ValueError as exc:
            raise self.error(f"expected a number, got {self.elems[col - 1]!r} ({exc})",
                             col=col, value=self.elems[col - 1]) from None

    def int(self, col: int, default: int | None = None) -> int:
        v = self.num(col, None if default is None else float(default))
        if not float(v).is_integer():
            raise self.error(f"expected an integer, got {v:g}", col=col, value=v)
        return int(v)


def read_pst(path: str | os.PathLike, *, saturation: bool = False
             ) -> tuple[Case, ImportReport]:
    """Read a PST data file.

    Parameters
    ----------
    path : path-like
        The ``.m`` file.
    saturation : bool
        False (default, as PSTess's mac_sub): S(1.0), S(1.2) of ``mac_con`` are not
        applied. True: they become GENROU's s10, s12 (the built-in benchmark cases).

    Returns
    -------
    case : Case
    report : ImportReport

    Raises
    ------
    CaseDataError
        Unreadable file or malformed data (the message names the file, line and column).
    """
    from pssynth.fileio import MAX_IMPORT_BYTES, read_bytes_limited

    p = Path(path)
    data = read_bytes_limited(p, "PST data file", max_bytes=MAX_IMPORT_BYTES)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    return parse_pst(text, file=p.name, name=p.stem, saturation=saturation)


def _wrap(row: _Row | None, file: str, build: Callable[[], Any]) -> Any:
    where = f"{row.file}:{row.line}: {row.mat} row" if row is not None else file
    return located(where, build, already=(file,))


def parse_pst(text: str, *, file: str = "case.m", name: str | None = None,
              saturation: bool = False) -> tuple[Case, ImportReport]:
    """Build a case from the text of a PST data file (see the module notes).

    Parameters
    ----------
    text : str
        File contents.
    file : str
        File name used in messages and the report.
    name : str, optional
        Case name (default: ``file`` without suffix).
    saturation : bool
        See :func:`read_pst`.

    Returns
    -------
    case : Case
    report : ImportReport

    Raises
    ------
    CaseDataError
        Missing ``bus``/``line`` matrices, malformed elements (named by file, line and
        column), unknown buses or machines, not exactly one swing bus, invalid values.
    """
    return _PstReader(text, file, saturation=saturation).read(name)


#: One control device read from exc_con / pss_con / tg_con: (device or None, its row,
#: report action, report detail).
_Control = tuple[Device | None, _Row, str, str]


class _PstReader:
    """A PST data file being read, one method per matrix (as ``psse._RawReader`` reads
    a raw file section by section); the methods run in file-independent order:
    scalars, buses, branches, loads, machines, their controls, generators."""

    def __init__(self, text: str, file: str, *, saturation: bool = False):
        self.file = file
        self.saturation = saturation
        self.mats, self.scal = parse_mfile(text, file=file)
        self.rep = ReportBuilder(file)
        self.base = 100.0
        self.f_hz = 60.0
        self.buses: dict[int, dict[str, Any]] = {}
        self.lines: list[Line] = []
        self.trs: list[Transformer] = []
        self.shunts: list[Shunt] = []
        self.loads: list[Load] = []
        self.gens: list[Generator] = []
        self.held: list[int] = []    # PV buses without a machine: their voltage is held

    def read(self, name: str | None) -> tuple[Case, ImportReport]:
        self.base = self._scalar("basmva", 100.0)
        self.f_hz = self._scalar("sys_freq", 60.0)
        for nm, what in (("bus", "bus"), ("line", "line")):
            if nm not in self.mats or not self.mats[nm].rows:
                raise CaseDataError(f"{self.file}: no '{nm} = [ ... ];' matrix (PST {what} "
                                    "data) found", field=nm, value=None)
        self._report_other_matrices()
        self._read_buses()
        self._read_branches()
        self._read_loads()
        machines, on_bus = self._read_machines()
        devices = self._read_controls(machines, self._gov_flag())
        self._read_generators(on_bus, devices)
        return self._case(name), self.rep.build(self.file)

    # ------------------------------------------------------------------ helpers
    def _scalar(self, nm: str, default: float) -> float:
        if nm not in self.scal:
            self.rep.add(None, nm, "substituted", f"{nm} not given: {default:g} assumed")
            return default
        s = self.scal[nm]
        try:
            v = eval_number(s.text)
        except ValueError as exc:
            raise CaseDataError(f"{self.file}:{s.line}: {nm}: expected a number, got "
                                f"{s.text!r} ({exc})", field=nm, value=s.text) from None
        if v <= 0:
            raise CaseDataError(f"{self.file}:{s.line}: {nm}: expected a positive value, "
                                f"got {v:g}", field=nm, value=v)
        return v

    def _rows(self, nm: str) -> list[_Row]:
        m = self.mats.get(nm)
        if m is None:
            return []
        out = [_Row(self.file, nm, ln, el) for ln, el in m.rows]
        for r in out:
            if len(r.elems) < _MIN_COLS[nm]:
                raise r.error(f"expected at least {_MIN_COLS[nm]} columns, got "
                              f"{len(r.elems)}", value=len(r.elems))
        return out

    def _bus_ref(self, r: _Row, col: int) -> int:
        n = r.int(col)
        if n not in self.buses:
            raise r.error(f"unknown bus {n} (not in the bus matrix)", col=col, value=n)
        return n

    def _wrap(self, row: _Row | None, build: Callable[[], Any]) -> Any:
        return _wrap(row, self.file, build)

    def _report_other_matrices(self) -> None:
        for nm, m in self.mats.items():
            if nm in _REFUSED and m.rows:
                self.rep.add(m.line, f"{nm} matrix", "refused",
                             f"{len(m.rows)} row(s) of {nm} not modelled by pssynth "
                             "(devices left out)")
            elif nm in _IGNORED and m.rows:
                self.rep.add(m.line, f"{nm} matrix", "ignored",
                             f"{nm} is simulation control, not case data")
            elif nm in _MODULATION and m.rows:
                self.rep.add(m.line, f"{nm} matrix", "ignored",
                             f"{len(m.rows)} load-modulation row(s) of {nm}: inputs of PST's "
                             "simulation, driven only by a user's modulation signal (none in "
                             "the case data); accepted as inactive (the loads keep their "
                             "load_con characteristic)")
            elif nm in _MOTORS and m.rows:
                self.rep.add(m.line, f"{nm} matrix", "substituted",
                             f"{len(m.rows)} induction-motor row(s) of {nm}: the motors' "
                             "share of the bus load is kept as static load with the bus's "
                             "load_con shares (the power flow is PST's; the motor slip "
                             "dynamics are not modelled)")
            elif nm not in (*_COLS, *_REFUSED, *_IGNORED, *_MOTORS, *_MODULATION):
                self.rep.add(m.line, f"{nm} matrix", "ignored", f"matrix {nm} is not PST "
                             "case data read by pssynth")

    # ------------------------------------------------------------------ buses
    def _read_buses(self) -> None:
        base = self.base
        for r in self._rows("bus"):
            num = r.int(1)
            if num <= 0:
                raise r.error(f"expected a positive bus number, got {num}", col=1, value=num)
            if num in self.buses:
                raise r.error(f"duplicate bus number {num} (first at line "
                              f"{self.buses[num]['row'].line})", col=1, value=num)
            typ = r.int(10)
            if typ not in (1, 2, 3):
                raise r.error(f"bus type must be 1 (swing), 2 (generator) or 3 (load), got "
                              f"{typ}", col=10, value=typ)
            v = r.num(2)
            if v <= 0:
                raise r.error(f"expected a positive voltage, got {v:g}", col=2, value=v)
            kv = r.num(13, 0.0)
            notes = []
            action = "mapped"
            if kv <= 0:
                kv = 1.0
                action = "substituted"
                notes.append("rated voltage (column 13) not given: 1 kV assumed (per-unit "
                             "data are unaffected)")
            b = dict(row=r, num=num, v=v, ang=r.num(3), pg=r.num(4) * base,
                     qg=r.num(5) * base, pl=r.num(6) * base, ql=r.num(7) * base,
                     gs=r.num(8) * base, bs=r.num(9) * base, type=typ,
                     qmax=r.num(11, 0.0) * base, qmin=r.num(12, 0.0) * base, kv=kv)
            self.buses[num] = b
            self.rep.add(r.line, f"bus {num}", action,
                         f"→ B{num}: type {typ}, V = {v:g} pu ∠ {b['ang']:g} deg, {kv:g} kV"
                         + ("; " + "; ".join(notes) if notes else ""))

    # -------------------------------------------------------------- branches
    def _read_branches(self) -> None:
        base, buses = self.base, self.buses
        count: dict[tuple[int, int], int] = {}
        for r in self._rows("line"):
            i, j = self._bus_ref(r, 1), self._bus_ref(r, 2)
            rr, x, bch = r.num(3), r.num(4), r.num(5)
            tap, ph = r.num(6, 0.0), r.num(7, 0.0)
            key = (i, j)
            count[key] = count.get(key, 0) + 1
            suffix = f"{i}-{j}-{count[key]}"
            if not (tap != 0.0 or ph != 0.0 or buses[i]["kv"] != buses[j]["kv"]):
                ln = self._wrap(r, lambda: Line(name=f"L{suffix}", from_bus=i, to_bus=j,
                                                r_pu=rr, x_pu=x, b_pu=bch))
                self.lines.append(ln)
                self.rep.add(r.line, f"line row {i}-{j}", "mapped", f"→ {ln.name}: r, x, b "
                             f"on {base:g} MVA")
                continue
            t = tap if tap != 0.0 else 1.0
            if t < 0:
                raise r.error(f"expected a positive tap ratio, got {t:g}", col=6, value=t)
            tr = self._wrap(r, lambda: Transformer(
                name=f"T{suffix}", from_bus=i, to_bus=j, r_pu=rr, x_pu=x, mva_base=base,
                tap_ratio=t, shift_deg=ph))
            self.trs.append(tr)
            detail = (f"→ {tr.name}: transformer, tap {t:g} on bus {i}, shift {ph:g} deg, "
                      f"impedance on {base:g} MVA")
            if bch:
                for bus in (i, j):
                    self.shunts.append(self._wrap(r, lambda bus=bus: Shunt(
                        name=f"{tr.name}@{bus}", bus=bus, b_mvar=bch / 2 * base)))
                detail += f"; charging {bch:g} pu as half shunts at both ends"
            if ph:
                detail += ("; phase shift sign taken as MATPOWER's (shift applied at the "
                           "from bus), not verified against PST")
            self.rep.add(r.line, f"line row {i}-{j}", "mapped", detail)

    # --------------------------------------------------------------- loads
    def _read_loads(self) -> None:
        """The bus loads with their ``load_con`` shares, and the bus shunts."""
        shares: dict[int, tuple[float, float, float, float]] = {}
        for r in self._rows("load_con"):
            n = self._bus_ref(r, 1)
            pp, qp, pi, qi = r.num(2), r.num(3), r.num(4), r.num(5)
            for col, v in ((2, pp), (3, qp), (4, pi), (5, qi)):
                if not 0.0 <= v <= 1.0:
                    raise r.error(f"expected a share in [0, 1], got {v:g}", col=col, value=v)
            if pp + pi > 1.0 + 1e-12 or qp + qi > 1.0 + 1e-12:
                raise r.error("constant-power plus constant-current shares exceed 1", col=2,
                              value=(pp, pi))
            shares[n] = (pp, qp, pi, qi)
        for n, b in self.buses.items():
            if b["pl"] or b["ql"]:
                pp, qp, pi, qi = shares.get(n, (0.0, 0.0, 0.0, 0.0))
                ld = self._wrap(b["row"], lambda b=b, n=n, pp=pp, qp=qp, pi=pi, qi=qi: Load(
                    name=f"D{n}", bus=n, p_mw=b["pl"], q_mvar=b["ql"], p_p=pp, p_i=pi,
                    p_z=max(1.0 - pp - pi, 0.0), q_p=qp, q_i=qi,
                    q_z=max(1.0 - qp - qi, 0.0)))
                self.loads.append(ld)
                src = "load_con" if n in shares else "not in load_con: constant impedance"
                self.rep.add(b["row"].line, f"load at bus {n}", "mapped",
                             f"→ {ld.name}: {b['pl']:g} MW, {b['ql']:g} Mvar; ZIP shares P "
                             f"{ld.p_z:g}/{ld.p_i:g}/{ld.p_p:g}, Q {ld.q_z:g}/{ld.q_i:g}/"
                             f"{ld.q_p:g} (Z/I/P, {src})")
            if b["gs"] or b["bs"]:
                sh = self._wrap(b["row"], lambda b=b, n=n: Shunt(
                    name=f"SH{n}", bus=n, g_mw=b["gs"], b_mvar=b["bs"]))
                self.shunts.append(sh)
                self.rep.add(b["row"].line, f"shunt at bus {n}", "mapped",
                             f"→ {sh.name}: G = {b['gs']:g} MW, B = {b['bs']:g} Mvar at 1 pu")

    # ----------------------------------------------------------- generators
    def _read_machines(self) -> tuple[dict[int, _Row], dict[int, list[_Row]]]:
        """The ``mac_con`` rows by machine number and by bus; checks the swing bus."""
        machines: dict[int, _Row] = {}
        on_bus: dict[int, list[_Row]] = {}
        for r in self._rows("mac_con"):
            m = r.int(1)
            if m in machines:
                raise r.error(f"duplicate machine number {m}", col=1, value=m)
            n = self._bus_ref(r, 2)
            machines[m] = r
            on_bus.setdefault(n, []).append(r)
        swing = [n for n, b in self.buses.items() if b["type"] == 1]
        if len(swing) != 1:
            raise CaseDataError(f"{self.file}: bus matrix: expected exactly one swing bus "
                                f"(type 1), found {swing or 'none'}", field="bus type",
                                value=swing)
        return machines, on_bus

    def _gov_flag(self) -> bool:
        """Whether the file's ``gov_flag`` baseloads every governor."""
        if "gov_flag" not in self.scal:  # datane_hiskens.m: 'if ~gov_flag, tg_con(:,4) = 0'
            return False
        flag = self.scal["gov_flag"].text.strip().lower()
        gov_off = flag in ("false", "0")
        self.rep.add(self.scal["gov_flag"].line, "gov_flag", "mapped",
                     f"gov_flag = {flag}: " + ("all governors baseloaded (1/R = 0), as the "
                                               "file's 'if ~gov_flag' block does" if gov_off
                                               else "governors as given (the 'if ~gov_flag' "
                                               "block does not apply)"))
        return gov_off

    def _read_controls(self, machines: dict[int, _Row], gov_off: bool
                       ) -> dict[int, dict[str, _Control]]:
        """The exciter, PSS and governor rows, by machine number and family."""
        devices: dict[int, dict[str, _Control]] = {}
        for mat, fam in (("exc_con", "exciter"), ("pss_con", "pss"), ("tg_con", "governor")):
            for r in self._rows(mat):
                m = r.int(2)
                if m not in machines:
                    raise r.error(f"unknown machine {m} (not in mac_con)", col=2, value=m)
                slot = devices.setdefault(m, {})
                if fam in slot:
                    raise r.error(f"machine {m} already has a {fam} row (line "
                                  f"{slot[fam][1].line})", col=2, value=m)
                label = f"generator['G{m}'].{fam}"
                vt = self.buses[machines[m].int(2)]["v"]
                dev, action, detail = self._wrap(
                    r, lambda r=r, fam=fam, label=label, vt=vt:
                    _map_control(r, fam, label, vt=vt, gov_off=gov_off))
                slot[fam] = (dev, r, action, detail)
        return devices

    def _read_generators(self, on_bus: dict[int, list[_Row]],
                         devices: dict[int, dict[str, _Control]]) -> None:
        for n, b in self.buses.items():
            rs = on_bus.get(n, [])
            if rs:
                self._machines_at_bus(n, b, rs, devices)
            elif b["type"] == 1:
                self._swing_without_machine(n, b)
            elif b["type"] == 2:
                self.held.append(n)
            elif b["pg"] or b["qg"]:
                self._generation_without_machine(n, b)

    def _generation_without_machine(self, n: int, b: dict[str, Any]) -> None:
        v2 = b["v"] ** 2
        sh = self._wrap(b["row"], lambda: Shunt(name=f"GI{n}", bus=n, g_mw=-b["pg"] / v2,
                                                b_mvar=b["qg"] / v2))
        self.shunts.append(sh)
        self.rep.add(b["row"].line, f"generation at bus {n}", "substituted",
                     f"p_gen/q_gen = {b['pg']:g} MW/{b['qg']:g} Mvar on a load bus without a "
                     f"machine: a constant-admittance injection {sh.name} of that size at the "
                     f"stored V = {b['v']:g} pu (PST's simulation folds it into the bus's "
                     "constant-impedance load); the bus is a PQ bus")

    def _swing_without_machine(self, n: int, b: dict[str, Any]) -> None:
        label = f"generator['G{n}']"
        mp = dynmap.classical_default(xd_p=0.0, label=f"{label}.machine")
        self.gens.append(self._wrap(b["row"], lambda: Generator(
            name=f"G{n}", bus=n, mva_base=self.base, p_mw=b["pg"], v_set_pu=b["v"],
            machine=mp.device, exciter=Device("exciter", "none", {}),
            governor=Device("governor", "none", {}), pss=Device("pss", "none", {}),
            slack=True, **_qlim(b))))
        self.rep.add(b["row"].line, f"generator at bus {n}", "substituted",
                     f"→ G{n} (swing bus without a mac_con row): {mp.detail}")

    def _machines_at_bus(self, n: int, b: dict[str, Any], rs: list[_Row],
                         devices: dict[int, dict[str, _Control]]) -> None:
        """One generator per ``mac_con`` row at bus ``n``, sharing its generation."""
        total_mva = sum(r.num(3) for r in rs)
        for k, r in enumerate(rs):
            m = r.int(1)
            label = f"generator['G{m}']"
            share_p = r.num(22, 0.0) if len(rs) > 1 else 1.0
            if len(rs) > 1 and share_p == 0.0:
                share_p = r.num(3) / total_mva if total_mva > 0 else 1.0 / len(rs)
            mach, maction, mdetail = self._wrap(r, lambda r=r, label=label:
                                                _map_machine(r, label, self.saturation))
            self.rep.add(r.line, f"mac_con machine {m}", maction, mdetail)
            devs = {"machine": mach}
            classical = mach.model == "classical"
            for fam in ("exciter", "governor", "pss"):
                got = devices.get(m, {}).get(fam)
                if got is not None:
                    dev, drow, action, detail = got
                    if dev is not None and classical and fam in ("exciter", "pss"):
                        # a constant EMF behind x'_d has no field voltage to act on
                        dev, action, detail = None, "refused", (
                            f"{fam} of machine {m} left out: the machine is imported as "
                            f"classical ({mdetail.split(';')[0]}), whose EMF is constant, "
                            f"so it takes no {fam}")
                    self.rep.add(drow.line, f"{drow.mat} machine {m}", action, detail)
                    if dev is not None:
                        devs[fam] = dev
                devs.setdefault(fam, Device(fam, "none", {}, label=f"{label}.{fam}"))
            notes = []
            if b["type"] == 3:
                notes.append("machine on a load bus (type 3): taken as a PV generator")
            mva = r.num(3)
            slack = b["type"] == 1 and k == 0
            self.gens.append(self._wrap(r, lambda m=m, devs=devs, mva=mva, share_p=share_p,
                                        slack=slack: Generator(
                name=f"G{m}", bus=n, mva_base=mva, p_mw=b["pg"] * share_p, v_set_pu=b["v"],
                slack=slack, **_qlim(b, share_p), **devs)))
            self.rep.add(b["row"].line, f"generator G{m} at bus {n}",
                         "substituted" if notes else "mapped",
                         f"→ G{m}: {b['pg'] * share_p:g} MW, V = {b['v']:g} pu"
                         + (", slack" if slack else "")
                         + (f", {share_p:g} of the bus generation" if len(rs) > 1 else "")
                         + ("; " + "; ".join(notes) if notes else ""))

    # ------------------------------------------------------------------ case
    def _case(self, name: str | None) -> Case:
        bus_objs = [self._wrap(b["row"], lambda b=b, n=n: Bus(
            number=n, name=f"B{n}", base_kv=b["kv"], v_pu=b["v"], va_deg=b["ang"]))
            for n, b in self.buses.items()]
        case = self._wrap(None, lambda: Case(
            name=name or Path(self.file).stem or "pst", base_mva=self.base, f_hz=self.f_hz,
            buses=tuple(bus_objs), lines=tuple(self.lines), transformers=tuple(self.trs),
            generators=tuple(self.gens), loads=tuple(self.loads), shunts=tuple(self.shunts),
            description=f"imported from PST data file {self.file}"))
        if self.held:
            case = _hold_voltages(case, self.held, self.buses, self.rep, self.file)
        return case


def _hold_voltages(case: Case, held: list[int], buses: dict[int, dict[str, Any]],
                   rep: ReportBuilder, file: str) -> Case:
    """PV buses (type 2) without a machine, as PST treats them.

    PST's loadflow holds such a bus at its stored |V| with the given p_gen and solves its
    q_gen; red_ybus then folds that solved injection into the bus's constant-impedance
    load (``netgen``), so the simulation has a constant admittance there. The same here:
    the power flow is solved with a voltage-holding placeholder unit on each such bus, and
    the solved (P, Q) at the solved V becomes the constant-admittance injection
    ``GI<bus>``; the case's power flow is then that solution (the bus holds its voltage
    at the base point; in other operating points the admittance is fixed, as in PST's
    simulation).
    """
    from pssynth.errors import ConvergenceError
    from pssynth.powersys.powerflow import solve_power_flow

    temp = [Generator(name=f"PV{n}", bus=n, mva_base=case.base_mva, p_mw=buses[n]["pg"],
                      v_set_pu=buses[n]["v"],
                      machine=dynmap.classical_default(xd_p=0.0, label=f"PV{n}").device,
                      exciter=Device("exciter", "none", {}),
                      governor=Device("governor", "none", {}), pss=Device("pss", "none", {}))
            for n in held]
    try:
        pf = solve_power_flow(case.replace(generators=case.generators + tuple(temp)))
    except ConvergenceError as exc:
        pf, why = None, str(exc)
    new = []
    for k, n in enumerate(held):
        b = buses[n]
        if pf is not None:
            v = b["v"]
            q = float(pf.gen_q_mvar[len(case.generators) + k])
            how = (f"PST's loadflow holds V = {v:g} pu there: solved q_gen = {q:g} Mvar "
                   f"(file: {b['qg']:g})")
        else:
            v, q = b["v"], b["qg"]
            how = (f"the power flow holding V = {v:g} pu did not converge ({why}); the "
                   f"file's q_gen = {q:g} Mvar used, so the voltage is not held")
        if not (b["pg"] or q):
            continue
        new.append(_wrap(b["row"], file, lambda b=b, n=n, v=v, q=q: Shunt(
            name=f"GI{n}", bus=n, g_mw=-b["pg"] / v ** 2, b_mvar=q / v ** 2)))
        rep.add(b["row"].line, f"generation at bus {n}", "substituted",
                f"PV bus (type 2) with p_gen = {b['pg']:g} MW and no machine: {how}; that "
                f"injection as the constant admittance {new[-1].name} at V = {v:g} pu "
                "(PST's red_ybus folds it into the bus's constant-impedance load); the bus "
                "is a PQ bus in pssynth, its admittance fixed away from the base point")
    return case.replace(shunts=case.shunts + tuple(new))


_ZERO_LAG_S = 1e-3


def _map_st3(r: _Row, label: str, vt: float) -> tuple[Device | None, str, str]:
    """PST type 3 (exc_st3, IEEE ST3) → st1a, linearised at the stored terminal voltage.

    PST's ST3: V_I = V_ref − V_TR (limits V_Imax/min) → K_J·(1+sT_C)/(1+sT_B) → V_A;
    V_R = K_A/(1+sT_A)·(V_A − min(V_Gmax, K_G·E_fd)) (limits V_Rmax/min); E_fd = V_B·V_R
    with V_B = |K_P e^{jθ_P} V_t + j(K_I + K_P e^{jθ_P} X_L) I_t|·F_EX(K_C I_fd/V_E).
    With K_G = K_I = X_L = K_C = 0 (as in the PSTess files) V_B = K_P·V_t, and the
    st1a gain is K_A·K_J·K_P·V_t0 (V_t0 the bus voltage of the file); the V_R0·ΔV_B
    term (supply voltage feedback) and the V_I limits are dropped.
    """
    c = {k: r.num(k, 0.0) for k in range(3, 21)}
    ka, ta, tb, tc = c[4], c[5], c[6], c[7]
    vrmax, vrmin, kj, kp, qp, ki, xl, kc = c[8], c[9], c[12], c[13], c[14], c[15], c[16], c[17]
    efdmax, kg = c[18], c[19]
    if kg != 0.0 or ki != 0.0 or xl != 0.0 or kc != 0.0:
        return None, "refused", (f"ST3 exciter with K_G = {kg:g}, K_I = {ki:g}, X_L = {xl:g}, "
                                 f"K_C = {kc:g}: only the potential-source form (all zero) is "
                                 "mapped; generator runs with constant field voltage")
    kj = kj if kj != 0.0 else 1.0
    vb = kp * vt
    emax = min(vrmax * vb, efdmax) if efdmax > 0.0 else vrmax * vb
    dev = Device("exciter", "st1a", {"tr_s": c[3], "ka": ka * kj * vb, "ta_s": ta,
                                     "tb_s": tb, "tc_s": tc, "efd_max_pu": emax,
                                     "efd_min_pu": vrmin * vb}, label=label)
    return dev, "substituted", (
        f"type 3 (exc_st3, IEEE ST3, potential source K_P = {kp:g}, θ_P = {qp:g} deg) → "
        f"st1a linearised at V_t0 = {vt:g} pu: K_A·K_J·K_P·V_t0 = {ka * kj * vb:g}, "
        f"T_A, T_B, T_C as given, E_fd limits V_R limits × V_B0 (max capped at E_fdmax); "
        "the supply-voltage feedback V_R0·ΔV_B and the V_I input limits are not modelled")


def _qlim(b: dict[str, Any], share: float = 1.0) -> dict[str, float]:
    if b["qmax"] > b["qmin"]:
        return {"q_max_mvar": b["qmax"] * share, "q_min_mvar": b["qmin"] * share}
    return {}


def _map_machine(r: _Row, label: str, saturation: bool = False
                 ) -> tuple[Device, str, str]:
    xd, xdp, xdpp = r.num(6), r.num(7), r.num(8)
    h, d0, d1, ra = r.num(16), r.num(17, 0.0), r.num(18, 0.0), r.num(5)
    notes = []
    if d1:
        notes.append(f"d_1 = {d1:g} (damping on the speed deviation's second form) dropped")
    if xd == 0.0:
        dev = Device("machine", "classical", {"h_s": h, "d_pu": d0, "xd_p": xdp, "ra_pu": ra},
                     label=label)
        action = "substituted" if notes else "mapped"
        return dev, action, "; ".join(["classical (x_d = 0: PST mac_em) → classical"] + notes)
    if xdpp == 0.0:
        dev = Device("machine", "classical", {"h_s": h, "d_pu": d0, "xd_p": xdp, "ra_pu": ra},
                     label=label)
        return dev, "substituted", "; ".join(
            ["transient two-axis machine (x\"_d = 0: PST mac_tra) → classical behind x'_d "
             "(pssynth has no two-axis model)"] + notes)
    xl, xq, xqp, xqpp = r.num(4), r.num(11), r.num(12), r.num(13)
    tqp, tqpp = r.num(14), r.num(15)
    if xl >= xdpp:
        notes.append(f"x_l = {xl:g} ≥ x\"_d = {xdpp:g} (PST uses it as given; GENROU needs "
                     f"x_l < x\"_d): x_l = 0.999·x\"_d = {0.999 * xdpp:g}")
        xl = 0.999 * xdpp
    # PST's mac_sub conventions (its initialisation rewrites mac_con the same way)
    if xqpp != xdpp:
        notes.append(f"x\"_q = {xqpp:g} set to x\"_d = {xdpp:g} (PST's mac_sub requires "
                     "x\"_q = x\"_d and makes them equal)")
        xqpp = xdpp
    if tqpp == 0.0:
        notes.append(f"T\"_qo = 0: no q-axis subtransient winding; as PST, x'_q = x\"_q = "
                     f"{xqpp:g} (winding decoupled) and T\"_qo = {_PST_ABSENT_T:g} s")
        tqpp, xqp = _PST_ABSENT_T, xqpp
    if tqp == 0.0:
        tqp = _PST_ABSENT_T
        if xq >= xqp > xqpp > xl:
            notes.append(f"T'_qo = 0: the q-axis transient winding is bypassed as PST does "
                         f"(T'_qo = {_PST_ABSENT_T:g} s, its flux held)")
        else:
            notes.append(f"T'_qo = 0 with x'_q = {xqp:g} outside x_q ≥ x'_q > x\"_q > x_l: "
                         f"the q-axis transient winding removed (x'_q = x_q = {xq:g}, "
                         f"T'_qo = {_PST_ABSENT_T:g} s; PST keeps x'_q)")
            xqp = xq
    s10, s12 = r.num(20, 0.0), r.num(21, 0.0)
    if (s10 or s12) and not saturation:
        notes.append(f"S(1.0) = {s10:g}, S(1.2) = {s12:g} not applied: PSTess's mac_sub "
                     "computes no saturation (\"No saturation for now\"; PST 3.0 used "
                     "a quadratic in e'q, GENROU saturates |ψ\"|, a different curve)")
    params = {"h_s": h, "d_pu": d0, "ra_pu": ra, "xl": xl, "xd": xd, "xd_p": xdp,
              "xd_pp": xdpp, "td0_p_s": r.num(9), "td0_pp_s": r.num(10), "xq": xq,
              "xq_p": xqp, "tq0_p_s": tqp, "tq0_pp_s": tqpp,
              "s10": s10 if saturation else 0.0, "s12": s12 if saturation else 0.0}
    dev = Device("machine", "genrou", params, label=label)
    return dev, "substituted" if notes else "mapped", "; ".join(
        ["subtransient machine (PST mac_sub, GENROU-type) → genrou"
         + ("; S(1.0), S(1.2) → s10, s12" if saturation else "")] + notes)


def _map_control(r: _Row, fam: str, label: str, *, vt: float = 1.0, gov_off: bool = False
                 ) -> tuple[Device | None, str, str]:
    typ = r.int(1)
    if fam == "exciter":
        if r.num(4) == 0.0:
            return None, "ignored", ("inactive exciter (K_A = 0): generator runs with "
                                     "constant field voltage")
        if typ == 0:
            dev = Device("exciter", "st1a", {
                "tr_s": r.num(3), "ka": r.num(4), "ta_s": r.num(5), "tb_s": r.num(6),
                "tc_s": r.num(7), "efd_max_pu": r.num(8), "efd_min_pu": r.num(9)}, label=label)
            return dev, "mapped", "type 0 simple exciter (smpexc) → st1a (T_R, K_A, T_A, " \
                                  "T_B, T_C, E_fd limits)"
        if typ == 1:
            p = {"TR": r.num(3), "KA": r.num(4), "TA": r.num(5), "TB": r.num(6),
                 "TC": r.num(7), "VRMAX": r.num(8), "VRMIN": r.num(9), "KE": r.num(10),
                 "TE": r.num(11), "E1": r.num(12), "SE1": r.num(13), "E2": r.num(14),
                 "SE2": r.num(15), "KF": r.num(16), "TF1": r.num(17)}
            extra = ""
            if p["TA"] == 0.0:
                p["TA"] = _ZERO_LAG_S
                extra = (f"; T_A = 0 (no regulator lag in PST) replaced by "
                         f"{_ZERO_LAG_S * 1e3:g} ms (dc1a needs a lag)")
            if p["KF"] == 0.0 and p["TF1"] <= 0.0:
                p["TF1"] = 1.0
            m = dynmap.exciter_dc("IEEEX1", p, label=label)
            action = "substituted" if extra else m.action
            return m.device, action, m.detail.replace("IEEEX1", "PST type 1 (exc_dc12)") + extra
        if typ == 3:
            return _map_st3(r, label, vt)
        return None, "refused", (f"exciter type {typ} ({ {2: 'DC2A', 4: 'smppi'}.get(typ, '?') }) "
                                 "not supported: generator runs with constant field voltage")
    if fam == "pss":
        if typ != 1:
            return None, "refused", (f"PSS type {typ} (input other than speed) not supported: "
                                     "generator runs without PSS")
        tw = r.num(4)
        if tw <= 0.0:
            raise r.error(f"expected a positive washout time constant T_w, got {tw:g} (PST "
                          "divides column 3, K·T_w, by it)", col=4, value=tw)
        dev = Device("pss", "leadlag", {
            "k_pu": r.num(3) / tw, "tw_s": tw, "t1_s": r.num(5), "t2_s": r.num(6),
            "t3_s": r.num(7), "t4_s": r.num(8), "vs_max_pu": r.num(9), "vs_min_pu": r.num(10)},
            label=label)
        return dev, "mapped", (f"speed-input PSS (type 1) → leadlag (K = column 3 / T_w = "
                               f"{r.num(3):g}/{tw:g} = {r.num(3) / tw:g}, T_w, T_1..T_4, "
                               "limits)")
    # governor
    if typ != 1:
        return None, "refused", f"governor type {typ} not supported: constant mechanical power"
    inv_r, tmax, ts, tc, t3, t4, t5 = (r.num(4), r.num(5), r.num(6), r.num(7), r.num(8),
                                       r.num(9), r.num(10))
    if inv_r < 0:
        raise r.error(f"expected a non-negative 1/R, got {inv_r:g}", col=4, value=inv_r)
    if inv_r == 0.0 or gov_off:
        why = "gov_flag = false" if gov_off else "1/R = 0"
        return None, "ignored", (f"inactive governor ({why}: PST's baseloaded unit): "
                                 "constant mechanical power")
    for lead, lag, ln, gn in ((t3, tc, "T_3", "T_c"), (t4, t5, "T_4", "T_5")):
        if lag <= 0.0 and lead != 0.0:
            return None, "refused", (f"governor lead {ln} = {lead:g} s without its lag {gn} "
                                     "(PST divides by it): constant mechanical power")
    dev = Device("governor", "pst_tg", {"r_pu": 1.0 / inv_r, "t_max_pu": tmax, "ts_s": ts,
                                        "tc_s": tc, "t3_s": t3, "t4_s": t4, "t5_s": t5},
                 label=label)
    detail = ("PST tg → pst_tg (servo T_s, governor lead-lag T_3/T_c, reheat T_4/T_5, "
              "R = 1/(1/R), demand clamped to [0, T_max])")
    if r.num(3) != 1.0:
        return dev, "substituted", detail + f"; speed set point {r.num(3):g} pu taken as 1"
    return dev, "mapped", detail
