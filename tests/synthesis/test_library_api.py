"""pssynth.synthesis exports every algorithm by name, documents them in a table, and the
examples of docs/synthesis_library.md run."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

import pssynth.synthesis as syn

ALGORITHMS = {"static_output_feedback": "algorithm1_static",
              "dynamic_output_feedback": "algorithm2_3_dynamic",
              "structured_h2hinf": "algorithm4_5_structured",
              "homotopy_hinf": "algorithm6_homotopy",
              "tune_decentralized": "tuner"}
DOC = Path(__file__).resolve().parents[2] / "docs" / "synthesis_library.md"


def test_every_algorithm_is_exported_and_tabulated():
    for name, mod in ALGORITHMS.items():
        f = getattr(syn, name)
        assert name in syn.__all__ and f.__module__ == f"pssynth.synthesis.algorithms.{mod}"
        row = [ln for ln in syn.__doc__.splitlines() if f" {name} " in ln]
        assert row and f" {mod} " in row[0], name
    assert all(hasattr(syn, n) for n in syn.__all__)


def test_the_layer_does_not_import_the_power_side():
    code = ("import sys, pssynth.synthesis; "
            "bad = [m for m in sys.modules if m.startswith(('pssynth.powersys', "
            "'pssynth.assess'))]; print(bad); sys.exit(1 if bad else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def _blocks():
    text = DOC.read_text()
    return re.findall(r"```python\n(.*?)```", text, re.S)


def test_docs_have_an_example_per_algorithm():
    code = "\n".join(_blocks())
    for name in ALGORITHMS:
        assert f"{name}(" in code, name


@pytest.mark.slow
@pytest.mark.parametrize("k", range(1, 14))
def test_docs_examples_run(k):
    blocks = _blocks()
    if k >= len(blocks):
        pytest.skip("no such block")
    code = blocks[k]
    if "# (the shared plant g from above)" in code:
        code = blocks[0] + "\n" + code
    r = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
