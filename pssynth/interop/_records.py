"""Free-format record tokens of PSS/E files and typed access with located errors.

PSS/E raw and dyr records are fields separated by commas or blanks; text fields are in
single (or double) quotes and may contain blanks and commas; two consecutive commas mean
a field left at its default; a ``/`` outside quotes ends the data of the line (the rest
is a comment). :func:`split_fields` does that splitting; :class:`Record` gives typed,
located access so that every error names the file, the line, the record and the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pssynth.errors import CaseDataError


def split_fields(text: str) -> tuple[list[str | None], bool]:
    """Split one line of free-format data into fields.

    Parameters
    ----------
    text : str
        The line.

    Returns
    -------
    fields : list of (str or None)
        Field texts (quotes removed, not stripped); ``None`` for a defaulted field
        (empty between commas).
    slash : bool
        Whether a ``/`` outside quotes ended the data.

    Raises
    ------
    ValueError
        An unterminated quote (the caller turns it into a located CaseDataError).
    """
    out: list[str | None] = []
    cur: list[str] | None = None
    token_since_comma = False
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if ch in "'\"":
            j = text.find(ch, i + 1)
            if j < 0:
                raise ValueError("unterminated quoted text")
            if cur is not None:
                out.append("".join(cur))
            out.append(text[i + 1:j])
            cur = None
            token_since_comma = True
            i = j + 1
            continue
        if ch == "/":
            if cur is not None:
                out.append("".join(cur))
            return out, True
        if ch == ",":
            if cur is not None:
                out.append("".join(cur))
                cur = None
            elif not token_since_comma:
                out.append(None)
            token_since_comma = False
        elif ch.isspace():
            if cur is not None:
                out.append("".join(cur))
                cur = None
                token_since_comma = True
        else:
            if cur is None:
                cur = []
            cur.append(ch)
        i += 1
    if cur is not None:
        out.append("".join(cur))
    return out, False


def parse_float(tok: str) -> float:
    """A Fortran-style real (``1.0``, ``0.3E-01``, ``1.0D-3``); ValueError otherwise."""
    t = tok.strip()
    if not t:
        raise ValueError("empty")
    v = float(t.replace("D", "E").replace("d", "e"))
    if not math.isfinite(v):
        raise ValueError("not finite")
    return v


def parse_int(tok: str) -> int:
    """An integer (``3``, or a real with no fractional part such as ``3.0``)."""
    t = tok.strip()
    try:
        return int(t)
    except ValueError:
        v = parse_float(t)
        if not v.is_integer():
            raise ValueError("not an integer") from None
        return int(v)


@dataclass(frozen=True)
class Record:
    """The fields of one record, with the file and line it came from.

    Parameters
    ----------
    file : str
        File name for messages.
    line : int
        1-based line number where the record starts.
    kind : str
        What the record is, e.g. ``"bus record"``.
    fields : tuple of (str or None)
        The field texts.
    names : tuple of str
        Field names in order (PSS/E names), for messages.
    """

    file: str
    line: int
    kind: str
    fields: tuple[str | None, ...]
    names: tuple[str, ...] = ()

    def _name(self, k: int) -> str:
        return self.names[k] if k < len(self.names) else f"#{k + 1}"

    def error(self, message: str, *, k: int | None = None, value: object = None
              ) -> CaseDataError:
        """A CaseDataError ``file:line: kind: field NAME: message``."""
        where = f"{self.file}:{self.line}: {self.kind}"
        if k is not None:
            nm = self._name(k)
            return CaseDataError(f"{where}: field {nm}: {message}", field=nm, value=value)
        return CaseDataError(f"{where}: {message}", field=self.kind, value=value)

    def raw(self, k: int) -> str | None:
        """The text of field ``k`` (None when absent or defaulted)."""
        if k < len(self.fields):
            v = self.fields[k]
            return None if v == "" else v
        return None

    def num(self, k: int, default: float | None = None) -> float:
        """Field ``k`` as a real; ``default`` when absent (error if no default)."""
        tok = self.raw(k)
        if tok is None or tok.strip() == "":
            if default is None:
                raise self.error("required number missing", k=k)
            return float(default)
        try:
            return parse_float(tok)
        except (ValueError, OverflowError):
            raise self.error(f"expected a number, got {tok.strip()!r}", k=k,
                             value=tok) from None

    def int(self, k: int, default: int | None = None) -> int:
        """Field ``k`` as an integer; ``default`` when absent (error if no default)."""
        tok = self.raw(k)
        if tok is None or tok.strip() == "":
            if default is None:
                raise self.error("required integer missing", k=k)
            return int(default)
        try:
            return parse_int(tok)
        except (ValueError, OverflowError):
            raise self.error(f"expected an integer, got {tok.strip()!r}", k=k,
                             value=tok) from None

    def text(self, k: int, default: str = "") -> str:
        """Field ``k`` as stripped text."""
        tok = self.raw(k)
        return default if tok is None else tok.strip()

    def has(self, k: int) -> bool:
        return self.raw(k) is not None


def located(where: str, build, *, already: tuple[str, ...] = ()):
    """Run a constructor; a CaseDataError it raises is prefixed with ``where`` (file,
    line, record), unless its message already starts with one of ``already``."""
    from pssynth.errors import CaseDataError

    try:
        return build()
    except CaseDataError as exc:
        if any(str(exc).startswith(a) for a in already):
            raise
        raise CaseDataError(f"{where}: {exc}", field=exc.field, value=exc.value) from None
