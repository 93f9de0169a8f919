"""CLI start-up: listing the cases and the help read no numerical library.

A truth about imports, not a timing (``benchmarks/bench_cli_startup.py`` times it): in a
fresh interpreter, ``import pssynth.cli`` and the commands ``cases`` and ``--help``
leave NumPy, SciPy, CVXPY, Numba, Matplotlib, pandas, Pydantic and the heavy pssynth
layers out of ``sys.modules`` (beyond what ``import typer`` itself loads).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import pssynth

#: Top-level packages (and pssynth layers) that must not be loaded to list cases.
HEAVY = ("numpy", "scipy", "cvxpy", "numba", "matplotlib", "pandas", "pydantic",
         "control", "slycot", "pssynth.powersys", "pssynth.synthesis", "pssynth.assess",
         "pssynth.interop")

_PROBE = """
import json, sys
import typer
before = set(sys.modules)
import pssynth.cli
after_import = set(sys.modules)
try:
    pssynth.cli.app(ARGS, prog_name="pssynth", standalone_mode=False)
except SystemExit as exc:          # --help exits through click
    assert not exc.code, exc.code
heavy = HEAVY
def loaded(names):
    return sorted(m for m in names - before
                  if any(m == h or m.startswith(h + ".") for h in heavy))
print(json.dumps({"import": loaded(after_import), "run": loaded(set(sys.modules))}))
"""


def _probe(args: list[str]) -> dict[str, list[str]]:
    code = _PROBE.replace("ARGS", repr(args)).replace("HEAVY", repr(HEAVY))
    env = dict(os.environ)
    root = str(Path(pssynth.__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in
                                                  env.get("PYTHONPATH", "").split(os.pathsep)
                                                  if p])
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("args", [["cases"], ["--help"], ["design", "--help"]])
def test_listing_and_help_import_no_numerical_library(args):
    got = _probe(args)
    assert got["import"] == [], f"import pssynth.cli loads {got['import']}"
    assert got["run"] == [], f"pssynth {' '.join(args)} loads {got['run']}"


def test_the_lazy_public_api_of_powersys_is_unchanged():
    """``pssynth.powersys`` exports its names on first use; ``initialize`` and
    ``linearize`` stay the functions even after their submodules are imported."""
    import importlib
    import types

    import pssynth.powersys as ps

    importlib.import_module("pssynth.powersys.initialize")
    importlib.import_module("pssynth.powersys.linearize")
    for name in ps.__all__:
        obj = getattr(ps, name)
        assert not isinstance(obj, types.ModuleType), name
        assert name in dir(ps)
    from pssynth.powersys import initialize, linearize
    assert callable(initialize) and initialize.__module__ == "pssynth.powersys.initialize"
    assert callable(linearize) and linearize.__module__ == "pssynth.powersys.linearize"
    with pytest.raises(AttributeError):
        ps.no_such_name  # noqa: B018
