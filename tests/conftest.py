"""Test-suite settings shared by every test package.

Hypothesis profiles: ``ci`` (the default) derandomizes every property test — each run
draws the same examples, seeded from the test itself, and no example database is read
or written — so that a run fails or passes for the code, not for the draw. ``explore``
draws new examples each run (and keeps a database of failures) for hunting new
counterexamples::

    HYPOTHESIS_PROFILE=explore pytest tests/interop/test_fuzz.py

Shared fixtures: one quick demo per test session (for the slow checks of its output).
"""

from __future__ import annotations

import os
import time

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def quick_demo(tmp_path_factory):
    """``pssynth demo --quick`` run once per session: ``{"out": folder, "output": the
    printed text, "wall_s": its time}``. Every test that reads it is marked slow."""
    from typer.testing import CliRunner

    from pssynth.cli import app

    out = tmp_path_factory.mktemp("quick-demo") / "demo"
    t0 = time.perf_counter()
    r = CliRunner().invoke(app, ["demo", "--quick", "-o", str(out)])
    assert r.exit_code == 0, r.output
    return {"out": out, "output": r.output, "wall_s": time.perf_counter() - t0}
