"""The default suite derandomizes Hypothesis (``tests/conftest.py``): every property test
draws the same examples on every run."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest
from hypothesis import settings


@pytest.mark.skipif(os.environ.get("HYPOTHESIS_PROFILE", "ci") != "ci",
                    reason="another Hypothesis profile was asked for")
def test_the_ci_profile_is_loaded_by_default():
    assert settings.default.derandomize is True
    assert settings.default.database is None


def test_no_test_turns_the_derandomization_off():
    pattern = re.compile(r"derandomize\s*=\s*False|@seed\(|database\s*=\s*(?!None)")
    hits = [f"{p.name}:{n}" for p in sorted(Path(__file__).parent.rglob("*.py"))
            if p.name not in (Path(__file__).name, "conftest.py")
            for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
            if pattern.search(line)]
    assert not hits, hits
