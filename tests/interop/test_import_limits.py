"""Imported files (PSS/E raw/dyr, PST .m, ANDES .xlsx): a stated size limit, workbooks
checked before they are parsed, and fuzzing of the workbook reader."""

from __future__ import annotations

import io
import zipfile

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from pssynth import fileio
from pssynth.cli import app
from pssynth.errors import CaseDataError
from pssynth.interop import load_any

runner = CliRunner()


@pytest.fixture
def small_limit(monkeypatch):
    monkeypatch.setattr(fileio, "MAX_IMPORT_BYTES", 1000)


@pytest.mark.parametrize("name, what", [("big.raw", "PSS/E raw file"),
                                        ("big.m", "PST data file"),
                                        ("big.xlsx", "xlsx workbook")])
def test_files_above_the_size_limit_are_refused_before_parsing(tmp_path, small_limit, name,
                                                                what):
    p = tmp_path / name
    p.write_bytes(b"0" * 1001)
    with pytest.raises(CaseDataError, match=rf"^{p}: {what} of 1001 bytes is larger than "
                       r"the limit of 1000 bytes"):
        load_any(p)


def test_a_dyr_file_above_the_limit_is_refused(tmp_path, small_limit, kundur_raw):
    raw = tmp_path / "k.raw"
    raw.write_bytes(kundur_raw.read_bytes()[:900])
    dyr = tmp_path / "k.dyr"
    dyr.write_bytes(b"0" * 5000)
    with pytest.raises(CaseDataError, match=r"k\.dyr: PSS/E dyr file of 5000 bytes is "
                       r"larger than the limit"):
        load_any(raw, dyr=dyr)


def test_the_limit_in_the_cli_is_one_line_exit_2(tmp_path, small_limit):
    p = tmp_path / "big.raw"
    p.write_bytes(b"0" * 2000)
    r = runner.invoke(app, ["powerflow", str(p)])
    assert r.exit_code == 2
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and "larger than the limit of 1000 bytes" in lines[0]


def _zip(parts: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for n, b in parts.items():
            z.writestr(n, b)
    return buf.getvalue()


@pytest.mark.parametrize("content, needle", [
    (b"", "the workbook file is empty"),
    (b"name,bus\nG1,1\n", "an .xlsx file is a ZIP archive, this one starts with"),
    (b"PK\x03\x04 cut", "the ZIP archive is damaged or truncated"),
    (_zip({"notes.txt": b"x"}), "has no [Content_Types].xml and no xl/workbook.xml"),
    (_zip({"[Content_Types].xml": b"<x/>", "xl/workbook.xml": b"<not xml"}),
     "cannot read the workbook: "),
])
def test_broken_workbooks_say_what_is_wrong_in_words(tmp_path, content, needle):
    p = tmp_path / "w.xlsx"
    p.write_bytes(content)
    with pytest.raises(CaseDataError) as info:
        load_any(p)
    msg = str(info.value)
    assert msg.startswith("w.xlsx: ") and needle in msg and "\n" not in msg
    assert "KeyError" not in msg and "OptionError" not in msg


def test_a_zip_bomb_is_refused_by_its_expanded_size(tmp_path, monkeypatch):
    from pssynth.interop import andes_xlsx

    monkeypatch.setattr(andes_xlsx, "MAX_XLSX_EXPANDED_BYTES", 10_000)
    p = tmp_path / "bomb.xlsx"
    p.write_bytes(_zip({"[Content_Types].xml": b"<x/>", "xl/workbook.xml": b" " * 20_000}))
    with pytest.raises(CaseDataError, match="expands to 20004 bytes, more than the limit"):
        load_any(p)


def test_a_workbook_missing_a_sheet_part_names_it(andes_cases, tmp_path):
    src = zipfile.ZipFile(andes_cases / "kundur" / "kundur_full.xlsx")
    parts = {i.filename: src.read(i) for i in src.infolist()}
    sheet = "xl/sharedStrings.xml"          # the text of every cell: openpyxl needs it
    del parts[sheet]
    p = tmp_path / "cut.xlsx"
    p.write_bytes(_zip(parts))
    with pytest.raises(CaseDataError) as info:
        load_any(p)
    msg = str(info.value)
    assert "a part of the workbook is missing" in msg and sheet in msg, msg


@st.composite
def damaged_workbook(draw, parts: dict[str, bytes]) -> bytes:
    """A real workbook with parts dropped, truncated or overwritten, or its bytes cut."""
    parts = dict(parts)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["drop", "truncate", "junk", "flip"]))
        name = draw(st.sampled_from(sorted(parts)))
        if name not in parts:
            continue
        if op == "drop":
            del parts[name]
        elif op == "truncate":
            parts[name] = parts[name][:draw(st.integers(0, len(parts[name])))]
        elif op == "junk":
            parts[name] = draw(st.binary(max_size=64))
        else:
            b = bytearray(parts[name])
            if b:
                k = draw(st.integers(0, len(b) - 1))
                b[k] = draw(st.integers(0, 255))
            parts[name] = bytes(b)
    data = _zip(parts)
    if draw(st.booleans()):
        data = data[:draw(st.integers(0, len(data)))]
    return data


@pytest.fixture(scope="module")
def workbook_parts(andes_cases):
    src = zipfile.ZipFile(andes_cases / "kundur" / "kundur_full.xlsx")
    return {i.filename: src.read(i) for i in src.infolist()}


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                 HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzz_damaged_workbooks_raise_only_case_data_errors(tmp_path_factory, workbook_parts,
                                                            data):
    p = tmp_path_factory.mktemp("xlsx") / "f.xlsx"
    p.write_bytes(data.draw(damaged_workbook(workbook_parts)))
    try:
        load_any(p)
    except CaseDataError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("f.xlsx")


# ------------------------------------------------------------------ controller exports

@pytest.fixture(scope="module")
def exports():
    import numpy as np

    from pssynth.interop.export import to_json, to_text
    from pssynth.powersys.models.pss import PssController

    ks = {"G1": PssController.lead_lag(tw_s=1.4, k=2.0, t1_s=0.154, t2_s=0.033),
          "G2": PssController(tw_s=1.0, A=np.array([[-2.0, 1.0], [0.0, -3.0]]),
                              B=[[1.0], [0.2]], C=[[0.1, -2.0]], D=[[0.7]])}
    return {"json": to_json(ks), "text": to_text(ks)}


def test_a_deeply_nested_export_is_refused(tmp_path):
    from pssynth.interop.export import read_json

    p = tmp_path / "deep.json"
    p.write_text("[" * 10000 + "]" * 10000)
    with pytest.raises(CaseDataError, match="nested deeper than 32 levels"):
        read_json(p)


@settings(max_examples=80, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=st.data(), fmt=st.sampled_from(["json", "text"]))
def test_fuzz_controller_export_readers(tmp_path_factory, exports, data, fmt):
    from pssynth.interop.export import read_json, read_text

    text = exports[fmt]
    for _ in range(data.draw(st.integers(1, 4))):
        pos = data.draw(st.integers(0, len(text)))
        op = data.draw(st.sampled_from(["cut", "insert", "delete"]))
        junk = data.draw(st.text("0123456789.,;-e[]{}\":= xnaif\n", min_size=1, max_size=6))
        if op == "cut":
            text = text[:pos]
        elif op == "insert":
            text = text[:pos] + junk + text[pos:]
        else:
            text = text[:pos] + text[pos + len(junk):]
    p = tmp_path_factory.mktemp("exp") / f"e.{fmt}"
    p.write_text(text)
    try:
        (read_json if fmt == "json" else read_text)(p)
    except CaseDataError as exc:
        assert "\n" not in str(exc)
