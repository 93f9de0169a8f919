"""File input and output shared by every layer: atomic writes and size-limited reads.

- :func:`atomic_write_bytes_via` / :func:`atomic_write_text` write through a temporary
  file in the target's folder and a rename, so a reader never sees a half-written file.
  The temporary file is removed when the write fails or is interrupted
  (``KeyboardInterrupt`` included); the file gets the mode a plain ``open(path, "w")``
  would give it (``0o666`` less the process umask), not the ``0o600`` of
  :func:`tempfile.mkstemp`. An operating-system failure is raised as
  :class:`OutputPathError`, naming the path the caller gave (never the temporary file).
- :func:`read_bytes_limited` reads a file of at most a stated size, with one-line
  errors naming the file.

This module imports nothing of pssynth but :mod:`pssynth.errors`, so the synthesis layer
may use it.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable, IO

from pssynth.errors import CaseDataError

__all__ = ["OutputPathError", "atomic_write_bytes_via", "atomic_write_text", "file_mode",
           "read_bytes_limited", "MAX_IMPORT_BYTES"]

#: Largest imported case file read (PSS/E raw/dyr, PST ``.m``, ANDES ``.xlsx``; bytes).
#: The largest public benchmark files are a few MB; this is far above them.
MAX_IMPORT_BYTES = 64 * 1024 * 1024


class OutputPathError(CaseDataError, OSError):
    """An output file that cannot be written (a missing folder, no permission, a full
    disk); the message names the path the user gave. Bad input: CLI exit 2."""


def _current_umask() -> int:
    """The process umask (read without changing it where the system allows)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)        # no /proc: read it by setting and restoring
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The permission bits a newly created file gets: ``0o666 & ~umask``."""
    return 0o666 & ~_current_umask()


def atomic_write_bytes_via(path: str | os.PathLike, writer: Callable[[IO[bytes]], object],
                           *, what: str = "file") -> Path:
    """Call ``writer(fh)`` on a temporary binary file beside ``path``, then rename it.

    Parameters
    ----------
    path : path-like
        The file to write (replaced if it exists).
    writer : callable
        Writes the content to the open binary file it is given.
    what : str
        What the file is, for the message of a failure.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    OutputPathError
        The folder does not exist or is not writable, or the write failed (the message
        names ``path``). Any exception of ``writer`` (and ``KeyboardInterrupt``) is
        re-raised after the temporary file is removed.
    """
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    tmp: str | None = None
    try:
        if p.is_dir():
            raise IsADirectoryError(21, "is a folder")
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{p.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            writer(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, file_mode())
        os.replace(tmp, p)
        tmp = None
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        if not folder.is_dir():
            reason = f"no folder {folder}"
        raise OutputPathError(f"{p}: cannot write the {what} ({reason}); give a path in an "
                              "existing, writable folder", field="path",
                              value=str(p)) from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
    return p


def atomic_write_text(path: str | os.PathLike, text: str, *, what: str = "file") -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; see :func:`atomic_write_bytes_via`.

    Parameters
    ----------
    path : path-like
        The file to write.
    text : str
        Its content.
    what : str
        What the file is, for the message of a failure.

    Returns
    -------
    Path
        ``path``.
    """
    data = text.encode("utf-8")
    return atomic_write_bytes_via(path, lambda fh: fh.write(data), what=what)


def read_bytes_limited(path: str | os.PathLike, what: str, *, max_bytes: int,
                       error: type = CaseDataError) -> bytes:
    """Read a file of at most ``max_bytes`` bytes.

    Parameters
    ----------
    path : path-like
        The file.
    what : str
        What the file is (``"PSS/E raw file"``), for the message.
    max_bytes : int
        The size limit.
    error : type
        The :class:`~pssynth.errors.CaseDataError` subclass raised.

    Returns
    -------
    bytes

    Raises
    ------
    CaseDataError
        Missing, unreadable, not a file, or larger than ``max_bytes``; one line naming
        the file, the limit and the size found.
    """
    p = Path(path)
    too_big = (f"{p}: {what} of {{size}} bytes is larger than the limit of {max_bytes} "
               f"bytes ({max_bytes // (1024 * 1024)} MB); expected a {what} of at most "
               "that size; check that this is the right file")
    try:
        if p.is_dir():
            raise error(f"{p}: expected a {what}, found a folder", field="path",
                        value=str(p))
        size = p.stat().st_size
        if size > max_bytes:
            raise error(too_big.format(size=size), field="path", value=str(p))
        with p.open("rb") as fh:
            raw = fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"{p}: cannot read the {what} ({exc.strerror or exc}); give a readable "
                    f"{what}", field="path", value=str(p)) from None
    if len(raw) > max_bytes:                  # grew while read, or a special file
        raise error(too_big.format(size=f"more than {max_bytes}"), field="path",
                    value=str(p))
    return raw
