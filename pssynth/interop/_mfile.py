"""Numeric MATLAB assignments of a data file, read as text (no MATLAB needed).

Reads ``name = [ ... ];`` matrices (``[ ... ]'``, transposed, too) and ``name = value;``
scalars. ``%`` starts a comment,
``...`` continues a line; matrix rows end at ``;`` or a line break; elements are
separated by commas or blanks following MATLAB's rule (``1 -2`` is two elements,
``1 - 2`` and ``1-2`` one). An element may be a simple numeric expression of numbers,
``pi``, ``+ - * / ^`` and parentheses (e.g. ``1/0.05``); anything else is refused with a
CaseDataError naming the file, the line and the column.
"""

from __future__ import annotations

import ast
import math
import re
from dataclasses import dataclass

from pssynth.errors import CaseDataError

_CONT = "\x01"   # a continued line break: counts for line numbers, parses as a blank


@dataclass(frozen=True)
class MMatrix:
    """A matrix assignment: its name, line and rows of element texts."""

    name: str
    line: int
    rows: tuple[tuple[int, tuple[str, ...]], ...]


@dataclass(frozen=True)
class MScalar:
    name: str
    line: int
    text: str


def _clean(text: str) -> str:
    out = []
    for raw in text.splitlines():
        k = raw.find("%")
        line = raw if k < 0 else raw[:k]
        c = line.find("...")
        if c >= 0:
            out.append(line[:c] + " " + _CONT)
        else:
            out.append(line + "\n")
    return "".join(out)


def _line_at(text: str, pos: int) -> int:
    return 1 + text.count("\n", 0, pos) + text.count(_CONT, 0, pos)


_ASSIGN = re.compile(r"(?m)(?:^|(?<=[;,\n\x01]))[ \t]*([A-Za-z_]\w*)[ \t]*=(?!=)[ \t]*")


def parse_mfile(text: str, *, file: str) -> tuple[dict[str, MMatrix], dict[str, MScalar]]:
    """The matrices and scalars assigned in a MATLAB data file.

    Parameters
    ----------
    text : str
        File contents.
    file : str
        Name used in messages.

    Returns
    -------
    matrices, scalars : dict
        By variable name (a later assignment replaces an earlier one).

    Raises
    ------
    CaseDataError
        An unterminated matrix, nested brackets, or rows of different lengths.
    """
    t = _clean(text)
    mats: dict[str, MMatrix] = {}
    scal: dict[str, MScalar] = {}
    pos = 0
    while True:
        m = _ASSIGN.search(t, pos)
        if not m:
            break
        name, start = m.group(1), m.end()
        line = _line_at(t, m.start(1))
        if start < len(t) and t[start] == "[":
            end = t.find("]", start + 1)
            if end < 0:
                raise CaseDataError(f"{file}:{line}: {name} matrix: '[' is never closed by "
                                    "']'", field=name, value=None)
            body = t[start + 1:end]
            if "[" in body:
                raise CaseDataError(f"{file}:{line}: {name} matrix: nested '[' is not "
                                    "supported in a data matrix", field=name, value=None)
            mat = _matrix(name, body, start + 1, t, file)
            if t[end + 1:end + 2] == "'":      # transposed: ``[1 2 3]'`` is a column
                mat = _transpose(mat)
                end += 1
            mats[name] = mat
            pos = end + 1
        else:
            stop = len(t)
            for ch in (";", "\n", ","):
                k = t.find(ch, start)
                if 0 <= k < stop:
                    stop = k
            scal[name] = MScalar(name, line, t[start:stop].replace(_CONT, " ").strip())
            pos = max(stop, start + 1)
    return mats, scal


def _matrix(name: str, body: str, offset: int, full: str, file: str) -> MMatrix:
    rows: list[tuple[int, tuple[str, ...]]] = []
    k = 0
    for piece in re.split(r"(;|\n)", body):
        if piece in (";", "\n"):
            k += len(piece)
            continue
        line = _line_at(full, offset + k + (len(piece) - len(piece.lstrip(" \t\r" + _CONT))))
        k += len(piece)
        elems = split_elements(piece.replace(_CONT, " "))
        if elems:
            rows.append((line, tuple(elems)))
    if rows:
        n = len(rows[0][1])
        for line, r in rows[1:]:
            if len(r) != n:
                raise CaseDataError(f"{file}:{line}: {name} matrix: row has {len(r)} "
                                    f"columns, the first row has {n} (MATLAB needs equal "
                                    "rows)", field=name, value=len(r))
    return MMatrix(name, _line_at(full, offset), tuple(rows))


def _transpose(m: MMatrix) -> MMatrix:
    """The transpose of a matrix (rows become columns; each new row at the matrix line)."""
    if not m.rows:
        return m
    cols = len(m.rows[0][1])
    return MMatrix(m.name, m.line, tuple((m.line, tuple(r[j] for _, r in m.rows))
                                         for j in range(cols)))


_TOK = re.compile(r"\s+|,|\d+\.?\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?|[A-Za-z_]\w*|"
                  r"\.\*|\./|\.\^|[-+*/^()]|.")


def split_elements(row: str) -> list[str]:
    """Split a matrix row into element texts by MATLAB's blank/comma rules."""
    toks = _TOK.findall(row)
    out: list[str] = []
    cur: list[str] = []
    depth = 0

    def nxt(i: int) -> str:
        return toks[i] if i < len(toks) else ""

    for i, tok in enumerate(toks):
        if tok == "," and depth == 0:
            if cur:
                out.append("".join(cur))
            cur = []
            continue
        if tok.isspace():
            if depth > 0 or not cur:
                continue
            prev = cur[-1]
            following = nxt(i + 1)
            if prev in ("+", "-", "*", "/", "^", "(", ".*", "./", ".^"):
                continue
            if following in ("*", "/", "^", ")", ".*", "./", ".^", ",", ""):
                continue
            if following in ("+", "-") and nxt(i + 2).isspace():
                continue
            out.append("".join(cur))
            cur = []
            continue
        if tok == "(":
            depth += 1
        elif tok == ")":
            depth -= 1
        cur.append(tok)
    if cur:
        out.append("".join(cur))
    return out


_OPS = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
        ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
        ast.Pow: lambda a, b: a ** b}


def eval_number(text: str) -> float:
    """A simple numeric expression (numbers, ``pi``, ``+ - * / ^``, parentheses).

    Raises
    ------
    ValueError
        Anything else, a division by zero, or a non-finite result; the message says why.
    """
    src = text.strip().replace(".*", "*").replace("./", "/").replace(".^", "^")
    if not src:
        raise ValueError("empty element")
    if len(src) > 200:
        raise ValueError("expression too long")
    if not re.fullmatch(r"[0-9eE.+\-*/^() \tpi]*", src):
        raise ValueError("only numbers, pi and + - * / ^ ( ) are read")
    try:
        tree = ast.parse(src.replace("^", "**"), mode="eval")
    except (SyntaxError, ValueError):
        raise ValueError("not a numeric expression") from None

    def ev(node: ast.AST) -> float:
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
                and not isinstance(node.value, bool):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id == "pi":
            return math.pi
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
            v = ev(node.operand)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            a, b = ev(node.left), ev(node.right)
            try:
                v = _OPS[type(node.op)](a, b)
            except ZeroDivisionError:
                raise ValueError("division by zero") from None
            except OverflowError:
                raise ValueError("result too large") from None
            if isinstance(v, complex):
                raise ValueError("complex result")
            return float(v)
        raise ValueError("not a numeric expression")

    try:
        v = ev(tree)
    except RecursionError:
        raise ValueError("expression too deeply nested") from None
    if not math.isfinite(v):
        raise ValueError("not a finite number")
    return v
