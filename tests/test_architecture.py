"""Layering: synthesis never imports powersys or assess; the CLI only uses public APIs."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pssynth

PKG = Path(pssynth.__file__).parent


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


def test_synthesis_does_not_import_powersys_or_assess():
    files = sorted((PKG / "synthesis").rglob("*.py"))
    assert files, "the synthesis package has no modules"
    bad = {}
    for f in files:
        hits = {m for m in _imports(f)
                if m.startswith(("pssynth.powersys", "pssynth.assess", "pssynth.cli",
                                 "pssynth.cases"))}
        if hits:
            bad[str(f.relative_to(PKG))] = sorted(hits)
    assert not bad, f"synthesis modules import higher layers: {bad}"


def test_importing_synthesis_loads_no_power_system_module():
    code = ("import sys, pssynth.synthesis; "
            "import pkgutil, importlib\n"
            "for m in pkgutil.walk_packages(pssynth.synthesis.__path__, 'pssynth.synthesis.'):\n"
            "    importlib.import_module(m.name)\n"
            "bad = [m for m in sys.modules if m.startswith(('pssynth.powersys', 'pssynth.assess'))]\n"
            "print(bad); sys.exit(1 if bad else 0)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr


def test_powersys_uses_only_the_plain_plant_types_of_synthesis():
    """powersys hands plain matrices to synthesis (InterconnectedPlant, GeneralizedPlant)
    but knows nothing of LMIs, and never imports assess or the CLI."""
    for f in sorted((PKG / "powersys").rglob("*.py")):
        hits = {m for m in _imports(f)
                if m.startswith(("pssynth.synthesis", "pssynth.assess", "pssynth.cli"))
                and m != "pssynth.synthesis.plant"}
        assert not hits, f"{f.name} imports {hits}"
