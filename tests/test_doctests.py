"""The ``>>>`` examples of the package's docstrings run, module by module.

Every module of ``pssynth/`` whose source holds an example is a case here (found by
reading the files, so collecting this test imports nothing); an example that cannot
run here says ``# doctest: +SKIP`` and why in the text around it. The examples are
small by design: the whole set takes a few seconds.
"""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

import pssynth

PKG = Path(pssynth.__file__).resolve().parent


def _modules_with_examples() -> list[str]:
    out = []
    for path in sorted(PKG.rglob("*.py")):
        if ">>>" not in path.read_text(encoding="utf-8"):
            continue
        parts = path.relative_to(PKG.parent).with_suffix("").parts
        out.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return out


MODULES = _modules_with_examples()


def test_the_package_has_examples():
    assert len(MODULES) >= 15, MODULES


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    tests = [t for t in finder.find(module, name) if t.examples]
    assert tests, f"{name}: the source has '>>>' but no docstring example was found"
    report: list[str] = []
    for t in tests:
        runner.run(t, out=report.append)
    res = runner.summarize(verbose=False)
    assert res.failed == 0, "".join(report)
