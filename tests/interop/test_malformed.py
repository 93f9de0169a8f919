"""Malformed raw, dyr and PST files: a CaseDataError naming the file, the line, the field."""

from __future__ import annotations

import re

import pytest

from pssynth.errors import CaseDataError
from pssynth.interop.psse import parse_raw
from pssynth.interop.pst import parse_pst


def _edit(text: str, line: int, old: str, new: str) -> str:
    lines = text.splitlines()
    assert old in lines[line - 1], (line, lines[line - 1])
    lines[line - 1] = lines[line - 1].replace(old, new, 1)
    return "\n".join(lines) + "\n"


def _field(text: str, line: int, k: int, new: str) -> str:
    lines = text.splitlines()
    f = lines[line - 1].split(",")
    f[k] = new
    lines[line - 1] = ",".join(f)
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def raw(kundur_raw) -> str:
    return kundur_raw.read_text()


@pytest.fixture(scope="module")
def dyr(kundur_dyr) -> str:
    return kundur_dyr.read_text()


RAW_CASES = [
    # (description, edit(text) -> text, regex of the message)
    ("VM not a number", lambda t: _field(t, 4, 7, "x"),
     r"^kundur\.raw:4: bus record: field VM: expected a number, got 'x'"),
    ("negative base kV", lambda t: _field(t, 5, 2, "-20.0"),
     r"^kundur\.raw:5: bus record: field BASKV: expected a positive base voltage"),
    ("bad bus type", lambda t: _field(t, 6, 3, "7"),
     r"^kundur\.raw:6: bus record: field IDE: bus type must be 1, 2, 3 or 4, got 7"),
    ("duplicate bus", lambda t: _field(t, 7, 0, "     3"),
     r"^kundur\.raw:7: bus record: field I: duplicate bus number 3 \(first at line 6\)"),
    ("load on unknown bus", lambda t: _field(t, 15, 0, "    99"),
     r"^kundur\.raw:15: load record: field I: unknown bus 99"),
    ("load PL not a number", lambda t: _field(t, 16, 5, "1.5.75"),
     r"^kundur\.raw:16: load record: field PL: expected a number, got '1\.5\.75'"),
    ("QT below QB", lambda t: _field(t, 20, 4, "-700.0"),
     r"^kundur\.raw:20: generator record: field QT: QT = -700 is below QB = -600"),
    ("MBASE zero", lambda t: _field(t, 21, 8, "0.0"),
     r"^kundur\.raw:21: generator record: field MBASE: expected a positive machine base"),
    ("branch X zero", lambda t: _field(t, 24, 4, " 0.0"),
     r"^kundur\.raw:24: branch record: line\['L5-6-1'\]\.x_pu: expected a positive value"),
    ("branch R text", lambda t: _field(t, 25, 3, " abc"),
     r"^kundur\.raw:25: branch record: field R: expected a number, got 'abc'"),
    ("transformer CW", lambda t: _field(t, 36, 4, "5"),
     r"^kundur\.raw:36: transformer record line 1: field CW: CW must be 1, 2 or 3, got 5"),
    ("transformer zero winding ratio", lambda t: _field(t, 38, 0, "0.0"),
     r"^kundur\.raw:38: transformer record line 3: field WINDV1: expected a positive"),
    ("transformer record cut short",
     lambda t: "\n".join(t.splitlines()[:50] + t.splitlines()[51:]) + "\n",
     r"^kundur\.raw:48: transformer record line 1: transformer record needs 4 lines"),
    ("unsupported version", lambda t: _field(t, 1, 2, "  29"),
     r"^kundur\.raw:1: case identification record: field REV: raw version 29 is not "
     r"supported"),
    ("change case", lambda t: _field(t, 1, 0, "1"),
     r"^kundur\.raw:1: case identification record: field IC: change case data"),
    ("unterminated quote", lambda t: _edit(t, 8, "'101         '", "'101"),
     r"^kundur\.raw:8: bus record: unterminated quoted text"),
    ("two swing buses", lambda t: _field(t, 5, 3, "3"),
     r"^kundur\.raw: bus data: several swing buses \(IDE = 3\) with in-service generators: "
     r"\[1, 2\]"),
    ("no swing bus", lambda t: _field(t, 4, 3, "2"),
     r"^kundur\.raw: bus data: no swing bus"),
    ("empty file", lambda t: "", r"^kundur\.raw:1: case identification record: the file is "
                                 r"empty"),
    ("three-winding", lambda t: _field(t, 36, 2, "     9"),
     r"^kundur\.raw:36: transformer record line 1: field K: three-winding transformer"),
]


@pytest.mark.parametrize("what, edit, pattern", RAW_CASES, ids=[c[0] for c in RAW_CASES])
def test_malformed_raw(raw, what, edit, pattern):
    with pytest.raises(CaseDataError) as err:
        parse_raw(edit(raw), file="kundur.raw")
    assert re.search(pattern, str(err.value)), str(err.value)


DYR_CASES = [
    ("too few parameters", lambda t: _edit(t, 3, "0.0000       0.0000    /", "0.0000    /"),
     r"^kundur_full\.dyr:1: GENROU record: expected 14 parameters \(.*\), got 13"),
    ("parameter not a number", lambda t: _edit(t, 2, "6.5000", "abc"),
     r"^kundur_full\.dyr:1: GENROU record: field H: expected a number, got 'abc'"),
    ("bus not a number", lambda t: _edit(t, 4, "1 'EXDC2 '", "x 'EXDC2 '"),
     r"^kundur_full\.dyr:4: EXDC2 record: field IBUS: expected an integer, got 'x'"),
    ("negative inertia", lambda t: _edit(t, 2, "6.5000", "-6.5"),
     r"^kundur_full\.dyr:1: GENROU record: generator\['G1-1'\]\.machine\.h_s: expected a "
     r"positive value"),
    ("limits inverted", lambda t: _edit(t, 5, "5.2000      -4.1600", "-5.2000      4.1600"),
     r"^kundur_full\.dyr:4: EXDC2 record: generator\['G1-1'\]\.exciter\.vr_max_pu: must "
     r"exceed vr_min_pu"),
    ("unterminated record", lambda t: t.rstrip().rstrip("/") + "\n 1 'GENCLS' 1 5.0 0.0\n",
     r"^kundur_full\.dyr:\d+: dyr record: not terminated by '/'"),
    ("duplicate exciter", lambda t: t + " 1 'SEXS' 1 0.1 10 100 0.1 0 5 /\n",
     r"^kundur_full\.dyr:\d+: SEXS record: generator at bus 1 '1' already has a exciter "
     r"model \(EXDC2 at line 4\)"),
]


@pytest.mark.parametrize("what, edit, pattern", DYR_CASES, ids=[c[0] for c in DYR_CASES])
def test_malformed_dyr(raw, dyr, what, edit, pattern):
    with pytest.raises(CaseDataError) as err:
        parse_raw(raw, file="kundur.raw", dyr_text=edit(dyr), dyr_file="kundur_full.dyr")
    assert re.search(pattern, str(err.value)), str(err.value)


def test_unknown_dyr_generator_is_refused_not_an_error(raw, dyr):
    _, rep = parse_raw(raw, file="kundur.raw", dyr_text=dyr + " 7 'GENCLS' 1 5.0 0.0 /\n",
                       dyr_file="kundur_full.dyr")
    e = rep.refused[-1]
    assert e.line == 38 and "no generator at bus 7" in e.detail


PST = """basmva = 100;
bus = [1 1.0 0 0 0 0 0 0 0 1 0 0 20;
       2 1.0 0 0 0 0.5 0.1 0 0 3 0 0 20];
line = [1 2 0.01 0.1 0 0 0];
"""

PST_CASES = [
    ("element not a number", lambda t: t.replace("2 1.0 0 0 0 0.5", "2 abc 0 0 0 0.5"),
     r"^case\.m:3: bus row: field V \(column 2\): expected a number, got 'abc'"),
    ("name in an expression", lambda t: t.replace("0.01 0.1", "0.01 basmva*0.1"),
     r"^case\.m:4: line row: field x \(column 4\): expected a number, got 'basmva\*0\.1' "
     r"\(only numbers, pi"),
    ("unclosed matrix", lambda t: t.replace("0 0 0];", "0 0 0;"),
     r"^case\.m:4: line matrix: '\[' is never closed"),
    ("ragged rows", lambda t: t.replace("0 0 20;", "0 20;"),
     r"^case\.m:3: bus matrix: row has 13 columns, the first row has 12"),
    ("unknown bus in line", lambda t: t.replace("line = [1 2", "line = [1 42"),
     r"^case\.m:4: line row: field to bus \(column 2\): unknown bus 42"),
    ("too few columns", lambda t: t.replace("line = [1 2 0.01 0.1 0 0 0]", "line = [1 2 0.1]"),
     r"^case\.m:4: line row: expected at least 5 columns, got 3"),
    ("no bus matrix", lambda t: t.replace("bus = [", "buses = ["),
     r"^case\.m: no 'bus = \[ \.\.\. \];' matrix"),
    ("two swing buses", lambda t: t.replace("0.1 0 0 3", "0.1 0 0 1"),
     r"^case\.m: bus matrix: expected exactly one swing bus \(type 1\), found \[1, 2\]"),
    ("bad bus type", lambda t: t.replace("0.1 0 0 3", "0.1 0 0 5"),
     r"^case\.m:3: bus row: field bus type \(column 10\): bus type must be"),
    ("division by zero", lambda t: t.replace("0.01 0.1", "0.01 1/0"),
     r"^case\.m:4: line row: field x \(column 4\): expected a number, got '1/0' "
     r"\(division by zero\)"),
    ("bad basmva", lambda t: t.replace("basmva = 100", "basmva = -1"),
     r"^case\.m:1: basmva: expected a positive value"),
    ("exciter for unknown machine", lambda t: t + "exc_con = [0 7 0.01 200 0 0 0 5 -5];\n",
     r"^case\.m:5: exc_con row: field machine \(column 2\): unknown machine 7"),
]


@pytest.mark.parametrize("what, edit, pattern", PST_CASES, ids=[c[0] for c in PST_CASES])
def test_malformed_pst(what, edit, pattern):
    parse_pst(PST, file="case.m")      # the unedited text is fine
    with pytest.raises(CaseDataError) as err:
        parse_pst(edit(PST), file="case.m")
    assert re.search(pattern, str(err.value)), str(err.value)


def test_malformed_xlsx_names_sheet_row_and_field(andes_cases, tmp_path):
    import pandas as pd

    from pssynth.interop import load_any

    book = pd.read_excel(andes_cases / "kundur" / "kundur_full.xlsx", sheet_name=None)
    book["GENROU"] = book["GENROU"].astype(object)
    book["GENROU"].loc[2, "M"] = "heavy"
    out = tmp_path / "bad.xlsx"
    with pd.ExcelWriter(out) as w:
        for name, df in book.items():
            df.to_excel(w, sheet_name=name, index=False)
    with pytest.raises(CaseDataError, match=r"^bad\.xlsx: sheet GENROU row 4: field M: "
                                            r"expected a number, got 'heavy'"):
        load_any(out)
    garbage = tmp_path / "garbage.xlsx"
    garbage.write_bytes(b"PK\x03\x04 not really a workbook")
    with pytest.raises(CaseDataError,
                       match=r"^garbage\.xlsx: not an Excel workbook: the ZIP archive is damaged"):
        load_any(garbage)
