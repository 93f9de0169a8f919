"""Layering: synthesis never imports powersys or assess; the CLI only uses public APIs."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pssynth

PKG = Path(pssynth.__file__).parent


def _imports(path: Path, packages: tuple[str, ...] = ()) -> set[str]:
    """The modules ``path`` imports; ``from P import m`` counts as ``P.m`` for the
    packages P in ``packages`` (``from pssynth.synthesis import lmi``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            if node.module in packages:
                out.update(f"{node.module}.{a.name}" for a in node.names)
            else:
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


#: The package-wide basics an algorithm may use besides the building blocks of
#: ``pssynth.synthesis`` (its top-level modules) and the other algorithm modules.
_BLOCK_PREFIXES = ("pssynth.errors", "pssynth.options", "pssynth.fileio")


def test_algorithms_import_only_building_blocks_and_other_algorithms():
    """``synthesis/algorithms/`` holds the algorithms, the top level of ``synthesis/``
    the building blocks: an algorithm module imports building blocks, other algorithm
    modules and the package-wide basics (errors, options) only; a building block never
    imports an algorithm."""
    alg_dir = PKG / "synthesis" / "algorithms"
    algorithms = sorted(alg_dir.glob("*.py"))
    assert {f.stem for f in algorithms} >= {
        "algorithm1_static", "algorithm2_3_dynamic", "algorithm4_5_structured",
        "algorithm6_homotopy", "tuner"}
    blocks = {f"pssynth.synthesis.{f.stem}" for f in (PKG / "synthesis").glob("*.py")
              if f.stem != "__init__"}
    bad = {}
    for f in algorithms:
        for m in _imports(f, ("pssynth.synthesis", "pssynth.synthesis.algorithms")):
            if not m.startswith("pssynth") or m.startswith(_BLOCK_PREFIXES):
                continue
            if not (m.startswith("pssynth.synthesis.algorithms") or m in blocks):
                bad.setdefault(f.name, []).append(m)
    assert not bad, f"algorithm modules import beyond the building blocks: {bad}"
    for f in sorted((PKG / "synthesis").glob("*.py")):
        if f.stem == "__init__":
            continue
        hits = {m for m in _imports(f, ("pssynth.synthesis",))
                if m.startswith("pssynth.synthesis.algorithms")}
        assert not hits, f"building block {f.name} imports algorithms {hits}"
