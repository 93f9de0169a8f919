"""The import report: frozen, complete, rendered as a table and as dicts."""

from __future__ import annotations

import dataclasses

import pytest

from pssynth.interop.report import ImportReport, ReportEntry


def test_report_is_frozen_and_renders():
    rep = ImportReport((ReportEntry("a.raw", 4, "bus 1", "mapped", "ok"),
                        ReportEntry("a.dyr", None, "EXDC2 at bus 1 '1'", "substituted",
                                    "limits at Vt = 1 pu " * 8)), source="a.raw + a.dyr")
    with pytest.raises(dataclasses.FrozenInstanceError):
        rep.entries = ()
    t = rep.table()
    assert t.splitlines()[0] == "import report: a.raw + a.dyr"
    assert "a.raw:4" in t and "a.dyr " in t and t.splitlines()[-1] == (
        "1 mapped, 1 substituted, 0 refused, 0 ignored")
    assert "a.raw:4" not in rep.table(actions=("substituted",))
    assert rep.counts()["substituted"] == 1 and len(rep) == 2
    assert rep.to_dicts()[1] == {"file": "a.dyr", "line": None,
                                 "record": "EXDC2 at bus 1 '1'", "action": "substituted",
                                 "detail": "limits at Vt = 1 pu " * 8}
    with pytest.raises(ValueError):
        ReportEntry("a", 1, "x", "dropped", "no such action")
    with pytest.raises(ValueError):
        rep.by_action("dropped")


def test_interop_depends_only_on_powersys_and_errors():
    import ast
    from pathlib import Path

    import pssynth.interop

    for f in Path(pssynth.interop.__file__).parent.glob("*.py"):
        tree = ast.parse(f.read_text(encoding="utf-8"))
        mods = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
        mods |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        bad = {m for m in mods if m.startswith("pssynth.") and not m.startswith(
            ("pssynth.interop", "pssynth.powersys", "pssynth.errors",
             "pssynth.fileio"))}                  # fileio: a leaf, like errors
        assert not bad, (f.name, bad)
