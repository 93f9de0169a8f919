"""``tools/function_sizes.py``: the limits, and Typer commands listed apart as CLI flag
declarations (never hidden)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _tool():
    spec = importlib.util.spec_from_file_location("function_sizes",
                                                  ROOT / "tools" / "function_sizes.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod          # its dataclass looks its module up
    spec.loader.exec_module(mod)
    return mod


def _package(tmp_path: Path) -> Path:
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    many = ", ".join(f"a{i}=None" for i in range(14))
    long_body = "\n".join(f"    x{i} = {i}" for i in range(130))
    (pkg / "m.py").write_text(
        f"def long_fn():\n{long_body}\n\n\n"
        f"def many_params({many}):\n    pass\n\n\n"
        f"@app.command('go')\ndef go_cmd({many}):\n    pass\n\n\n"
        f"@app.command('big')\ndef big_cmd({many}):\n{long_body}\n\n\n"
        "def small(a, b):\n    return a + b\n", encoding="utf-8")
    return pkg


def test_cli_commands_are_listed_apart_and_not_counted(tmp_path, capsys):
    fs = _tool()
    assert fs.main([str(_package(tmp_path)), "--fail"]) == 1
    out = capsys.readouterr().out
    head, _, flags = out.partition("CLI flag declarations")
    assert "long_fn" in head and "many_params" in head and "big_cmd" in head
    assert "go_cmd" not in head, "a short command over the parameter limit is apart"
    assert "go_cmd" in flags and "14 flags" in flags
    assert "3 of 4 functions" in head, "the command listed apart is not counted"


def test_within_the_limits_passes(tmp_path):
    fs = _tool()
    pkg = tmp_path / "ok"
    pkg.mkdir()
    (pkg / "m.py").write_text("def f(a):\n    return a\n", encoding="utf-8")
    assert fs.main([str(pkg), "--fail"]) == 0
