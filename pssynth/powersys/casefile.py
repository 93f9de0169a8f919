"""The pssynth case file format (TOML, or the same tables as JSON), version 1.

Layout (one table or array of tables per component; units in the field names)::

    format = "pssynth-case"
    version = 1
    name = "two-area"
    base_mva = 100.0
    f_hz = 50.0
    description = "..."

    [study]                 # defaults of the standard study (optional)
    fault_bus = 6
    load_model = "impedance"   # optional: every load's ZIP shares in the dynamics
    ...

    [[bus]]                 # number, name, base_kv, area, v_pu, va_deg
    [[line]]                # name, from_bus, to_bus and one set of impedance fields
    [[transformer]]         # name, from_bus, to_bus, r_pu, x_pu, mva_base, tap_ratio ...
    [[generator]]           # name, bus, mva_base, p_mw, v_set_pu, slack, q limits
    [generator.machine]     # model = "fifth_order" | "genrou" | "classical", parameters
    [generator.exciter]     # model = "dc1a" | "st1a" | "none", parameters
    [generator.governor]    # model = "thermal" | "tgov1" | "none", parameters
    [generator.pss]         # model = "leadlag" | "ieeest" | "none", parameters
    [[load]]                # name, bus, p_mw, q_mvar, ZIP shares
    [[shunt]]               # name, bus, g_mw, b_mvar

:func:`load_case` and :func:`save_case` round-trip exactly: ``load_case(save_case(c))
== c``. Every error names the file, the field and the value.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tomllib
from pathlib import Path
from typing import Any

import tomli_w

from pssynth import fileio as _fileio
from pssynth.errors import CaseDataError
from pssynth.powersys.case import (FORMAT_NAME, FORMAT_VERSION, Bus, Case, Device,
                                   Generator, Line, Load, Shunt, Study, Transformer,
                                   parse_load_model)

_TOP = {"format", "version", "name", "description", "base_mva", "f_hz", "study", "bus",
        "line", "transformer", "generator", "load", "shunt"}
_TABLES = (("bus", Bus), ("line", Line), ("transformer", Transformer), ("load", Load),
           ("shunt", Shunt))
_DEVICES = ("machine", "exciter", "governor", "pss")

#: Largest case, design or settings file read (bytes): far above any real case.
MAX_FILE_BYTES = 32 * 1024 * 1024
#: Deepest nesting of tables/arrays accepted in a JSON or TOML file (a case file needs 3).
MAX_NESTING = 32


def read_text_limited(path: str | os.PathLike, what: str, *,
                      max_bytes: int = MAX_FILE_BYTES, error: type = CaseDataError) -> str:
    """Read a UTF-8 text file of at most ``max_bytes`` bytes.

    Parameters
    ----------
    path : path-like
        The file.
    what : str
        What the file is (``"case file"``, ``"design file"``), for the message.
    max_bytes : int
        The size limit.
    error : type
        The :class:`CaseDataError` subclass raised.

    Raises
    ------
    CaseDataError
        Unreadable, not UTF-8 text, or larger than ``max_bytes``; one line naming the file.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > max_bytes:
            raise error(f"{p}: {what} of {size} bytes is larger than the limit of "
                        f"{max_bytes} bytes; expected a {what} (a few kB to MB); check that "
                        "this is the right file", field="path", value=str(p))
        with p.open("rb") as fh:
            raw = fh.read(max_bytes + 1)
        if len(raw) > max_bytes:
            raise error(f"{p}: {what} larger than the limit of {max_bytes} bytes; check "
                        "that this is the right file", field="path", value=str(p))
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{p}: cannot read {what}: not UTF-8 text ({exc.reason} at byte "
                    f"{exc.start}); expected a text (JSON/TOML/CSV) file", field="path",
                    value=str(p)) from None
    except OSError as exc:
        raise error(f"{p}: cannot read {what} ({exc.strerror or exc}); give a readable "
                    f"{what}", field="path", value=str(p)) from None


def _nesting_depth(obj: Any, limit: int) -> int:
    """Depth of nested dicts/lists in ``obj`` (iterative; stops counting past ``limit``)."""
    deepest = 0
    stack = [(obj, 1)]
    while stack:
        o, d = stack.pop()
        if isinstance(o, dict):
            items = o.values()
        elif isinstance(o, list):
            items = o
        else:
            continue
        deepest = max(deepest, d)
        if deepest > limit:
            return deepest
        stack.extend((v, d + 1) for v in items if isinstance(v, (dict, list)))
    return deepest


def _bracket_depth(text: str, limit: int) -> int:
    """Deepest ``[``/``{`` nesting of JSON text outside strings (stops past ``limit``)."""
    depth = deepest = 0
    in_str = esc = False
    for ch in text:
        if in_str:
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str = True
        elif ch in "[{":
            depth += 1
            if depth > deepest:
                deepest = depth
                if deepest > limit:
                    return deepest
        elif ch in "]}":
            depth -= 1
    return deepest


def parse_structured(text: str, source: str, *, fmt: str, what: str = "file",
                     max_nesting: int = MAX_NESTING, error: type = CaseDataError) -> Any:
    """Parse JSON or TOML text with a nesting limit; every failure one line.

    Parameters
    ----------
    text : str
        The file's text.
    source : str
        The file name, for the message.
    fmt : {"json", "toml"}
        The syntax.
    what : str
        What the file is, for the message.
    max_nesting : int
        Deepest nesting of tables/arrays accepted.
    error : type
        The :class:`CaseDataError` subclass raised.

    Raises
    ------
    CaseDataError
        Syntax error (with its line), or nesting deeper than ``max_nesting``.
    """
    deep = error(f"{source}: {what} nested deeper than {max_nesting} levels of "
                 f"tables/arrays; expected a flat {what} as written by pssynth; check that "
                 "this is the right file", field="path", value=source)
    if fmt == "json" and _bracket_depth(text, max_nesting) > max_nesting:
        raise deep
    try:
        if fmt == "json":
            data = json.loads(text)
        else:
            data = tomllib.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{source}: invalid JSON at line {exc.lineno}: {exc.msg}", field="path",
                    value=source) from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{source}: invalid TOML: {exc}", field="path", value=source) from None
    except RecursionError:
        raise deep from None
    except (ValueError, OverflowError) as exc:   # e.g. a huge integer literal
        raise error(f"{source}: unreadable {fmt.upper()} value ({exc}); expected a "
                    f"{what} as written by pssynth", field="path", value=source) from None
    if _nesting_depth(data, max_nesting) > max_nesting:
        raise deep
    return data


def _build(cls: type, record: Any, where: str, **extra: Any):
    if not isinstance(record, dict):
        raise CaseDataError(f"{where}: expected a table, got {type(record).__name__}",
                            field=where, value=record)
    names = {f.name for f in dataclasses.fields(cls)}
    for key in record:
        if key not in names:
            raise CaseDataError(f"{where}.{key}: unknown field (or unit); expected one of "
                                f"{sorted(names - set(extra))}", field=f"{where}.{key}",
                                value=record[key])
    required = [f.name for f in dataclasses.fields(cls)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
                and f.name not in extra]
    for key in required:
        if key not in record:
            raise CaseDataError(f"{where}.{key}: required field missing", field=f"{where}.{key}",
                                value=None)
    return cls(**record, **extra)


def case_from_dict(data: Any, *, source: str = "case") -> Case:
    """Build a validated :class:`Case` from the tables of a case file.

    Parameters
    ----------
    data : dict
        The parsed file.
    source : str
        Name used in error messages (the file path).

    Raises
    ------
    CaseDataError
        For any missing, unknown or invalid field, naming it.
    """
    try:
        return _case_from_dict(data)
    except CaseDataError as exc:
        raise CaseDataError(f"{source}: {exc}", field=exc.field, value=exc.value) from None


def _case_from_dict(data: Any) -> Case:
    if not isinstance(data, dict):
        raise CaseDataError(f"expected a table at top level, got {type(data).__name__}")
    for key in data:
        if key not in _TOP:
            raise CaseDataError(f"{key}: unknown top-level field; expected one of "
                                f"{sorted(_TOP)}", field=key, value=data[key])
    if data.get("format") != FORMAT_NAME:
        raise CaseDataError(f"format: expected {FORMAT_NAME!r}, got {data.get('format')!r}",
                            field="format", value=data.get("format"))
    if data.get("version") != FORMAT_VERSION:
        raise CaseDataError(f"version: this pssynth reads case format version "
                            f"{FORMAT_VERSION}, got {data.get('version')!r}", field="version",
                            value=data.get("version"))
    for key in ("name", "base_mva", "f_hz"):
        if key not in data:
            raise CaseDataError(f"{key}: required field missing", field=key, value=None)
    lists: dict[str, list] = {}
    for key, cls in _TABLES:
        raw = data.get(key, [])
        if not isinstance(raw, list):
            raise CaseDataError(f"{key}: expected an array of tables ([[{key}]]), got "
                                f"{type(raw).__name__}", field=key, value=raw)
        lists[key] = [_build(cls, rec, f"{key}[{k}]") for k, rec in enumerate(raw)]
    gens_raw = data.get("generator", [])
    if not isinstance(gens_raw, list):
        raise CaseDataError("generator: expected an array of tables ([[generator]])",
                            field="generator", value=gens_raw)
    gens = []
    for k, rec in enumerate(gens_raw):
        where = f"generator[{k}]"
        if not isinstance(rec, dict):
            raise CaseDataError(f"{where}: expected a table", field=where, value=rec)
        label = f"generator[{rec.get('name', k)!r}]"
        devs = {}
        body = dict(rec)
        for fam in _DEVICES:
            dev = body.pop(fam, {"model": "none"} if fam != "machine" else None)
            if dev is None:
                raise CaseDataError(f"{label}.machine: required table missing",
                                    field=f"{label}.machine", value=None)
            if not isinstance(dev, dict):
                raise CaseDataError(f"{label}.{fam}: expected a table", field=f"{label}.{fam}",
                                    value=dev)
            dev = dict(dev)
            model = dev.pop("model", None)
            if not isinstance(model, str):
                raise CaseDataError(f"{label}.{fam}.model: expected a model name, got "
                                    f"{model!r}", field=f"{label}.{fam}.model", value=model)
            devs[fam] = Device(fam, model, dev, label=f"{label}.{fam}")
        gens.append(_build(Generator, body, where, **devs))
    study_raw = data.get("study", {})
    if not isinstance(study_raw, dict):
        raise CaseDataError("study: expected a table", field="study", value=study_raw)
    study_raw = dict(study_raw)
    if "load_scaling" in study_raw:
        if not isinstance(study_raw["load_scaling"], list):
            raise CaseDataError("study.load_scaling: expected a list of factors",
                                field="study.load_scaling", value=study_raw["load_scaling"])
        study_raw["load_scaling"] = tuple(study_raw["load_scaling"])
    for key in ("sweep_loads", "tie_circuits", "tie_outages", "pss_units"):
        if key in study_raw:
            if not isinstance(study_raw[key], list) or not all(
                    isinstance(s, str) for s in study_raw[key]):
                raise CaseDataError(f"study.{key}: expected a list of names",
                                    field=f"study.{key}", value=study_raw[key])
            study_raw[key] = tuple(study_raw[key])
    study = _build(Study, study_raw, "study")
    loads = tuple(lists["load"])
    if study.load_model is not None:   # study.load_model sets every load's ZIP shares
        lm = parse_load_model(study.load_model)
        loads = tuple(lm.apply(ld) for ld in loads)
    return Case(name=data["name"], base_mva=data["base_mva"], f_hz=data["f_hz"],
                description=data.get("description", ""), buses=tuple(lists["bus"]),
                lines=tuple(lists["line"]), transformers=tuple(lists["transformer"]),
                generators=tuple(gens), loads=loads,
                shunts=tuple(lists["shunt"]), study=study)


def _record(obj: Any) -> dict[str, Any]:
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if v is None:
            continue
        if isinstance(v, Device):
            v = v.to_dict()
        elif isinstance(v, tuple):
            v = list(v)
        out[f.name] = v
    return out


def case_to_dict(case: Case) -> dict[str, Any]:
    """The tables of the case file for ``case`` (inverse of :func:`case_from_dict`)."""
    data: dict[str, Any] = {"format": FORMAT_NAME, "version": FORMAT_VERSION,
                            "name": case.name, "description": case.description,
                            "base_mva": case.base_mva, "f_hz": case.f_hz,
                            "study": _record(case.study)}
    for key, attr in (("bus", "buses"), ("line", "lines"), ("transformer", "transformers"),
                      ("generator", "generators"), ("load", "loads"), ("shunt", "shunts")):
        data[key] = [_record(x) for x in getattr(case, attr)]
    return data


#: Study settings that shape the plant a design is made on: the units with a PSS slot.
#: (``load_model`` is left out: its effect, the loads' ZIP shares, is in the load data;
#: the others set the standard disturbance, the sweep and the plots.)
PLANT_STUDY_KEYS = ("pss_units",)


def _canonical(obj: Any) -> Any:
    """Numbers as floats, tuples as lists: the same data gives the same text."""
    if isinstance(obj, dict):
        return {str(k): _canonical(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, (int, float)):
        return float(obj)
    return obj


def case_data_sha256(case: Case) -> str:
    """The content hash of a case's data: SHA-256 of a canonical JSON serialisation.

    The hash covers everything that shapes the power flow and the dynamics: the system
    base and frequency, every bus, branch, generator (with its machine, exciter,
    governor and PSS), load (with its ZIP shares, so the load model of the dynamics) and
    shunt, and the study settings :data:`PLANT_STUDY_KEYS`. The name, the description
    and the other study settings (standard fault, sweep, plots) are left out, so a case
    saved to a file and loaded back, or renamed, has the same hash; any change of a
    number of the data changes it.

    Parameters
    ----------
    case : Case

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    import hashlib

    data = case_to_dict(case)
    for key in ("format", "version", "name", "description"):
        data.pop(key, None)
    data["study"] = {k: v for k, v in data["study"].items() if k in PLANT_STUDY_KEYS}
    text = json.dumps(_canonical(data), sort_keys=True, separators=(",", ":"),
                      ensure_ascii=True, allow_nan=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def case_identity(case: Case) -> dict[str, str]:
    """A case's identity as a design file records it.

    Parameters
    ----------
    case : Case

    Returns
    -------
    dict
        ``{"name": case.name, "sha256": case_data_sha256(case)}``.
    """
    return {"name": case.name, "sha256": case_data_sha256(case)}


def load_case(path: str | os.PathLike) -> Case:
    """Read a case file (``.toml`` or ``.json``).

    Raises
    ------
    CaseDataError
        Unreadable file, larger than :data:`MAX_FILE_BYTES`, syntax error (with its line),
        nesting deeper than :data:`MAX_NESTING`, or invalid content.
    """
    p = Path(path)
    text = read_text_limited(p, "case file")
    data = parse_structured(text, str(p), fmt="json" if p.suffix.lower() == ".json"
                            else "toml", what="case file")
    return case_from_dict(data, source=str(p))


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename (never half-written).

    See :func:`pssynth.fileio.atomic_write_text`: the temporary file is removed on failure
    or interrupt, the mode follows the umask, and a failure names ``path``.
    """
    _fileio.atomic_write_text(path, text)


def dumps_case(case: Case, *, fmt: str = "toml") -> str:
    """The text of the case file of ``case`` (``fmt`` "toml" or "json")."""
    data = case_to_dict(case)
    if fmt == "json":
        return json.dumps(data, indent=2)
    return tomli_w.dumps(data)


def save_case(case: Case, path: str | os.PathLike) -> Path:
    """Write ``case`` to ``path`` (TOML, or JSON for a ``.json`` suffix), atomically."""
    p = Path(path)
    atomic_write_text(p, dumps_case(case, fmt="json" if p.suffix.lower() == ".json" else "toml"))
    return p


def atomic_write_bytes_via(path: str | os.PathLike, writer) -> Path:
    """Call ``writer(fh)`` on a temporary binary file, then rename it to ``path``.

    Used for figures and tables so that a failed write never leaves a half file (see
    :func:`pssynth.fileio.atomic_write_bytes_via`).
    """
    return _fileio.atomic_write_bytes_via(path, writer)
