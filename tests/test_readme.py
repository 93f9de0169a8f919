"""The README names every command, every built-in case, every benchmark script and every
documentation generator the repository has."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _commands() -> list[str]:
    from pssynth.cli import app

    return [c.name or c.callback.__name__ for c in app.registered_commands]


def _cases() -> list[str]:
    from pssynth import cases

    return cases.names()


@pytest.mark.parametrize("command", _commands())
def test_readme_shows_every_command(command):
    assert re.search(rf"^pssynth {re.escape(command)}\b", README, re.MULTILINE), (
        f"the README has no 'pssynth {command} ...' line")


@pytest.mark.parametrize("name", _cases())
def test_readme_names_every_built_in_case(name):
    assert f"`{name}`" in README, f"the README does not name the built-in case {name!r}"


@pytest.mark.parametrize("script", sorted(p.name for p in (ROOT / "benchmarks").glob("*.py"))
                         + sorted(p.name for p in (ROOT / "docs").glob("make_*.py"))
                         + sorted(p.name for p in (ROOT / "tools").glob("*.py")))
def test_readme_names_every_script(script):
    assert script in README, f"the README does not name {script}"
