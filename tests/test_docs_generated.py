"""The generated documents are current, and the docs and benchmarks name no machine.

``docs/make_all.py`` regenerates every generated document and records in
``docs/generated.json`` the hash of every repository file each one was made from (the
modules by their code, docstrings and comments left out) and of what it wrote. A
document is stale when an input changed, when it differs from what its script wrote,
or when its script never ran through ``make_all.py``; the check reads hashes only.
"""

from __future__ import annotations

import importlib.util
import json
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"


def _make_all():
    spec = importlib.util.spec_from_file_location("docs_make_all", DOCS / "make_all.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod          # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


MAKE_ALL = _make_all()
#: The default suite's check: scripts, test helpers, data files and outputs (a change of
#: the package's code alone is caught by the slow test below and ``make_all.py --check``)
REASONS = MAKE_ALL.stale_reasons(code=False)


def test_make_all_runs_every_make_script():
    on_disk = {p.name for p in DOCS.glob("make_*.py")} - {"make_all.py"}
    assert on_disk == {s.name for s in MAKE_ALL.SCRIPTS}


#: Generators whose input is a run outside the repository (``--demo DIR``).
RUN_RECORDS = {s.name for s in MAKE_ALL.SCRIPTS if s.needs_demo}


@pytest.mark.parametrize("script", sorted(REASONS))
def test_generated_document_is_current(script):
    why = REASONS[script]
    manifest = MAKE_ALL.MANIFEST
    if script in RUN_RECORDS and script not in (
            json.loads(manifest.read_text(encoding="utf-8"))
            if manifest.exists() else {}):
        pytest.skip(f"docs/{script} tabulates a `pssynth demo` run (not in the "
                    "repository); record it with: python docs/make_all.py --only "
                    f"{script[5:-3]} --demo DIR")
    assert not why, (f"docs/{script}: its documents are stale: " + "; ".join(why[:6])
                     + f"; regenerate with: python docs/make_all.py --only {script[5:-3]}")


@pytest.mark.slow
@pytest.mark.parametrize("script", sorted(REASONS))
def test_generated_document_is_current_with_the_package_code(script):
    why = MAKE_ALL.stale_reasons(code=True)[script]
    if script in RUN_RECORDS and not (MAKE_ALL.MANIFEST.exists() and script in json.loads(
            MAKE_ALL.MANIFEST.read_text(encoding="utf-8"))):
        pytest.skip(f"docs/{script} tabulates a `pssynth demo` run")
    assert not why, (f"docs/{script}: made by older package code: " + "; ".join(why[:6])
                     + f"; regenerate with: python docs/make_all.py --only {script[5:-3]}")


def test_input_hash_ignores_docstrings_and_comments_not_code(tmp_path):
    a, b, c = (tmp_path / n for n in ("a.py", "b.py", "c.py"))
    a.write_text('def f(x):\n    """Doc."""\n    return x + 1\n')
    b.write_text('def f(x):   # a comment\n    """Other doc."""\n\n    return x + 1\n')
    c.write_text('def f(x):\n    """Doc."""\n    return x + 2\n')
    assert MAKE_ALL.input_hash(a) == MAKE_ALL.input_hash(b) != MAKE_ALL.input_hash(c)


#: A path of one machine: a home or work folder, a virtual environment's interpreter.
_MACHINE_PATH = re.compile(r"(/home/\w|/Users/\w|/work/\w|/tmp/\w|[A-Z]:\\\\|\.venv/bin/)")


@pytest.mark.parametrize("folder", ["benchmarks", "docs"])
def test_no_machine_specific_paths(folder):
    hits = []
    for p in sorted((ROOT / folder).rglob("*")):
        if p.suffix not in (".py", ".md", ".json", ".html") or "__pycache__" in p.parts:
            continue
        for n, line in enumerate(p.read_text(encoding="utf-8", errors="replace")
                                 .splitlines(), 1):
            if _MACHINE_PATH.search(line):
                hits.append(f"{p.relative_to(ROOT)}:{n}: {line.strip()[:80]}")
    assert not hits, hits
