"""Test-suite settings shared by every test package.

Hypothesis profiles: ``ci`` (the default) derandomizes every property test — each run
draws the same examples, seeded from the test itself, and no example database is read
or written — so that a run fails or passes for the code, not for the draw. ``explore``
draws new examples each run (and keeps a database of failures) for hunting new
counterexamples::

    HYPOTHESIS_PROFILE=explore pytest tests/interop/test_fuzz.py
"""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
