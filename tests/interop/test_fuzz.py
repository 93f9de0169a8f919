"""Fuzzing: corrupted and random inputs never raise anything but CaseDataError."""

from __future__ import annotations

import functools
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pssynth.errors import CaseDataError
from pssynth.interop._mfile import eval_number
from pssynth.interop.psse import parse_raw
from pssynth.interop.pst import parse_pst

PST = (Path(__file__).parent / "data" / "kundur_two_area_pst.m").read_text()
_DYR_FILES = {"kundur": "kundur_full.dyr", "ieee14": "ieee14.dyr"}


@functools.cache
def _andes_case_text(name: str, suffix: str) -> str:
    """The text of an ANDES-bundled PSS/E file (the tests that use one skip without
    ANDES; the PST and expression tests do not need it)."""
    andes = pytest.importorskip("andes")
    folder = Path(andes.__file__).parent / "cases" / name
    return (folder / (f"{name}.raw" if suffix == "raw" else _DYR_FILES[name])).read_text()

JUNK = "0123456789.,-+eEdD /'\"\n\tQqxX@!%;[]()*^=_" + "é"
FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@st.composite
def corrupted(draw, text: str) -> str:
    """``text`` with a few random edits: characters replaced, inserted or deleted, lines
    dropped, duplicated or swapped, a token replaced by junk."""
    lines = text.splitlines()
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["replace", "insert", "delete", "drop", "dup", "swap",
                                   "token"]))
        if not lines:
            lines = [""]
        k = draw(st.integers(0, len(lines) - 1))
        line = lines[k]
        if op in ("replace", "insert", "delete"):
            pos = draw(st.integers(0, len(line)))
            ch = draw(st.text(JUNK, min_size=1, max_size=3))
            if op == "replace":
                line = line[:pos] + ch + line[pos + 1:]
            elif op == "insert":
                line = line[:pos] + ch + line[pos:]
            else:
                line = line[:pos] + line[pos + len(ch):]
            lines[k] = line
        elif op == "drop":
            del lines[k]
        elif op == "dup":
            lines.insert(k, line)
        elif op == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[k], lines[j] = lines[j], lines[k]
        else:
            parts = line.split(",")
            j = draw(st.integers(0, len(parts) - 1))
            parts[j] = draw(st.sampled_from(["", "0", "-1", "1e308", "1e400", "nan", "inf",
                                             "'", "x", "999999", "-0.0", "1.5", "4", "3"]))
            lines[k] = ",".join(parts)
    return "\n".join(lines) + "\n"


def _only_case_data_errors(fn, *args, **kw):
    try:
        fn(*args, **kw)
    except CaseDataError:
        pass


@FUZZ
@given(data=st.data(), name=st.sampled_from(["kundur", "ieee14"]))
def test_corrupted_raw_files(data, name):
    raw = _andes_case_text(name, "raw")
    _only_case_data_errors(parse_raw, data.draw(corrupted(raw)), file=f"{name}.raw")


@FUZZ
@given(data=st.data(), name=st.sampled_from(["kundur", "ieee14"]))
def test_corrupted_dyr_files(data, name):
    raw, dyr = _andes_case_text(name, "raw"), _andes_case_text(name, "dyr")
    _only_case_data_errors(parse_raw, raw, file=f"{name}.raw",
                           dyr_text=data.draw(corrupted(dyr)), dyr_file=f"{name}.dyr")


@FUZZ
@given(data=st.data())
def test_corrupted_pst_files(data):
    _only_case_data_errors(parse_pst, data.draw(corrupted(PST)), file="k.m")


@FUZZ
@given(text=st.text(max_size=400))
def test_random_text(text):
    _only_case_data_errors(parse_raw, text, file="r.raw")
    _only_case_data_errors(parse_raw, _andes_case_text("kundur", "raw"), file="r.raw",
                           dyr_text=text,
                           dyr_file="r.dyr")
    _only_case_data_errors(parse_pst, text, file="r.m")
    _only_case_data_errors(parse_pst, "bus = [" + text + "];\nline = [" + text + "];",
                           file="r.m")


@FUZZ
@given(text=st.text(alphabet="0123456789.eE+-*/^() pi", max_size=40))
def test_numeric_expressions(text):
    try:
        eval_number(text)
    except ValueError:
        pass
