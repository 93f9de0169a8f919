"""List the functions of a package that are too long or take too many parameters.

Run: ``python tools/function_sizes.py [pssynth] [--max-lines 120] [--max-params 12]
[--fail]``. For every function and method (nested ones included) it measures, from the
source's syntax tree:

- *lines*: from the ``def`` line to the last line of the body, docstring included;
- *params*: every parameter (positional, keyword-only, ``*args``, ``**kwargs``) but
  ``self`` and ``cls``;
- *complexity*: McCabe's cyclomatic number counted as radon counts it: 1, plus one per
  ``if`` / ``elif``, ``for``, ``while``, ``except``, conditional expression, ``for`` and
  ``if`` of a comprehension, ``case`` of a ``match``, and one per extra operand of
  ``and`` / ``or``; nested functions count on their own.

It prints the functions over either limit, longest first, and a summary line; with
``--fail`` it exits 1 when there is any (for a CI step).

A Typer command (a function decorated ``@app.command(...)``) declares every flag of its
command as a parameter, so a command with many flags is over the parameter limit by
construction. Such a command that is within the line limit is listed apart, under
"CLI flag declarations", with its flag count, and is not counted in the summary line
(its body must still be short: over the line limit it is listed with the others).
"""

from __future__ import annotations

import argparse
import ast
import sys
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class FunctionSize:
    """One function's measures."""

    path: str
    qualname: str
    line: int
    lines: int
    params: int
    complexity: int
    cli_command: bool = False


class _Complexity(ast.NodeVisitor):
    """McCabe's number of one function body (nested functions not entered)."""

    def __init__(self) -> None:
        self.n = 1

    def generic_visit(self, node):
        if isinstance(node, (ast.If, ast.For, ast.AsyncFor, ast.While, ast.IfExp,
                             ast.ExceptHandler, ast.match_case)):
            self.n += 1
        elif isinstance(node, ast.comprehension):
            self.n += 1 + len(node.ifs)
        elif isinstance(node, ast.BoolOp):
            self.n += len(node.values) - 1
        super().generic_visit(node)

    def visit_FunctionDef(self, node):        # a nested function is its own unit
        pass

    visit_AsyncFunctionDef = visit_FunctionDef
    visit_Lambda = generic_visit


def _is_cli_command(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    """True for a function decorated ``@<app>.command(...)`` (a Typer command)."""
    for dec in fn.decorator_list:
        target = dec.func if isinstance(dec, ast.Call) else dec
        if isinstance(target, ast.Attribute) and target.attr == "command":
            return True
    return False


def _params(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    a = fn.args
    names = [p.arg for p in a.posonlyargs + a.args + a.kwonlyargs]
    names += [p.arg for p in (a.vararg, a.kwarg) if p is not None]
    return len([n for n in names if n not in ("self", "cls")])


def measure_source(text: str, path: str = "<string>") -> list[FunctionSize]:
    """The measures of every function in one module's source.

    Examples
    --------
    >>> src = "def f(a, b, *c, d=1, **e):\\n    if a and b or d:\\n        return 1\\n"
    >>> m = measure_source(src)[0]
    >>> (m.qualname, m.lines, m.params, m.complexity, m.cli_command)
    ('f', 3, 5, 4, False)
    >>> src = "@app.command('x')\\ndef x_cmd(a, b):\\n    pass\\n"
    >>> measure_source(src)[0].cli_command
    True
    """
    out: list[FunctionSize] = []

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                q = f"{prefix}{child.name}"
                cx = _Complexity()
                for stmt in child.body:
                    cx.visit(stmt)
                out.append(FunctionSize(path, q, child.lineno,
                                        child.end_lineno - child.lineno + 1,
                                        _params(child), cx.n, _is_cli_command(child)))
                walk(child, q + ".")
            elif isinstance(child, ast.ClassDef):
                walk(child, f"{prefix}{child.name}.")
            else:
                walk(child, prefix)

    walk(ast.parse(text, filename=path), "")
    return out


def measure(root: Path) -> list[FunctionSize]:
    """The measures of every function in every ``*.py`` file below ``root``."""
    out = []
    for p in sorted(root.rglob("*.py")):
        if "__pycache__" in p.parts:
            continue
        rel = p.relative_to(root.parent).as_posix()
        out += measure_source(p.read_text(encoding="utf-8"), rel)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("package", nargs="?", default=str(Path(__file__).resolve().parents[1]
                                                      / "pssynth"))
    ap.add_argument("--max-lines", type=int, default=120)
    ap.add_argument("--max-params", type=int, default=12)
    ap.add_argument("--fail", action="store_true", help="exit 1 when a function is over")
    a = ap.parse_args(argv)
    sizes = measure(Path(a.package).resolve())
    over, flags = split_over(sizes, a.max_lines, a.max_params)
    for s in over:
        print(f"{s.lines:4d} lines {s.params:3d} params  complexity {s.complexity:3d}  "
              f"{s.path}:{s.line} {s.qualname}")
    counted = [s for s in sizes if s not in flags]
    longest = max(sizes, key=lambda s: s.lines)
    print(f"{len(over)} of {len(counted)} functions over {a.max_lines} lines or "
          f"{a.max_params} parameters ({sum(s.lines > a.max_lines for s in counted)} by "
          f"length, {sum(s.params > a.max_params for s in counted)} by parameters); "
          f"longest {longest.qualname} ({longest.lines} lines); most complex "
          f"{max(sizes, key=lambda s: s.complexity).qualname} "
          f"({max(s.complexity for s in sizes)})")
    if flags:
        print(f"\nCLI flag declarations: {len(flags)} Typer command(s) over "
              f"{a.max_params} parameters, one per declared flag (bodies within "
              f"{a.max_lines} lines; not counted above)")
        for s in flags:
            print(f"{s.lines:4d} lines {s.params:3d} flags   complexity {s.complexity:3d}  "
                  f"{s.path}:{s.line} {s.qualname}")
    return 1 if a.fail and over else 0


def split_over(sizes: list[FunctionSize], max_lines: int, max_params: int
               ) -> tuple[list[FunctionSize], list[FunctionSize]]:
    """(functions over a limit, Typer commands over the parameter limit only), each
    longest first.

    Examples
    --------
    >>> a = FunctionSize("m.py", "f", 1, 200, 2, 1)
    >>> b = FunctionSize("m.py", "cmd", 9, 40, 20, 3, cli_command=True)
    >>> c = FunctionSize("m.py", "big_cmd", 60, 130, 20, 3, cli_command=True)
    >>> over, flags = split_over([a, b, c], 120, 12)
    >>> [s.qualname for s in over], [s.qualname for s in flags]
    (['f', 'big_cmd'], ['cmd'])
    """
    key = (lambda s: (-s.lines, -s.params))
    flags = sorted((s for s in sizes if s.cli_command and s.params > max_params
                    and s.lines <= max_lines), key=key)
    over = sorted((s for s in sizes if (s.lines > max_lines or s.params > max_params)
                   and s not in flags), key=key)
    return over, flags


if __name__ == "__main__":
    sys.exit(main())
