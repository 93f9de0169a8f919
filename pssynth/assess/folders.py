"""Output folders that a run owns: claimed at the start, sealed by a manifest at the end.

A run that writes a folder (``pssynth assess -o DIR``, ``pssynth demo -o DIR``,
``pssynth report ... -o DIR``, :meth:`pssynth.assess.sweep.SweepResult.save`):

1. :func:`check_claimable` before the work (nothing is changed), then
   :func:`claim_folder` before it writes anything: a new or empty folder is taken; a
   folder a finished run sealed is cleared of the files its ``manifest.json`` lists; a
   folder an interrupted run left (its manifest says ``"complete": false``) is cleared
   of everything (it was empty when that run claimed it); any other non-empty folder is
   refused, so nothing of the user's is ever deleted. The claim writes
   ``manifest.json`` with ``"complete": false``.
2. writes its files (each atomically);
3. :func:`seal_folder` last: ``manifest.json`` with ``"complete": true`` and every file
   of the folder with its size in bytes and its SHA-256.

:func:`verify_folder` checks a folder against its manifest before it is read (the
report does): a missing or incomplete manifest, a listed file missing or changed, or a
file read that the manifest does not list (left by another run) is refused, naming the
file.

The manifest's layout::

    {"format": "pssynth-manifest", "version": 1, "complete": true, "what": "results",
     "files": [{"path": "results.csv", "bytes": 5120, "sha256": "9a0c..."}, ...]}
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path, PurePosixPath
from typing import Iterable

from pssynth.errors import CaseDataError
from pssynth.fileio import atomic_write_text

__all__ = ["MANIFEST", "FolderError", "check_claimable", "claim_folder", "seal_folder",
           "verify_folder", "read_manifest"]

MANIFEST = "manifest.json"
FORMAT = "pssynth-manifest"
VERSION = 1
#: Largest manifest read (bytes).
MAX_MANIFEST_BYTES = 16 * 1024 * 1024


class FolderError(CaseDataError):
    """An output folder that cannot be used, or a results folder that does not match
    its manifest (bad input: CLI exit 2)."""


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _files(folder: Path) -> list[str]:
    """Every file (and symbolic link) under ``folder``, as sorted POSIX relative paths;
    links are not followed."""
    out = []
    for root, dirs, names in os.walk(folder, followlinks=False):
        r = Path(root)
        for n in names + [d for d in dirs if (r / d).is_symlink()]:
            out.append((r / n).relative_to(folder).as_posix())
    return sorted(out)


def _safe_rel(rel: object, manifest: Path) -> str:
    """A listed path, checked to stay inside the folder (a crafted manifest must not
    make a run delete anything outside it)."""
    if not isinstance(rel, str) or not rel:
        raise FolderError(f"{manifest}: files: expected relative paths, got {rel!r:.60}; "
                          "the manifest is damaged: give another folder", field="manifest",
                          value=rel)
    pp = PurePosixPath(rel)
    if pp.is_absolute() or ".." in pp.parts or "\\" in rel or rel.startswith("~"):
        raise FolderError(f"{manifest}: files: {rel!r} is not a path inside the folder; "
                          "the manifest is damaged or edited: give another folder",
                          field="manifest", value=rel)
    return pp.as_posix()


def read_manifest(folder: str | os.PathLike) -> dict | None:
    """The manifest of ``folder``, validated; None when there is none.

    Parameters
    ----------
    folder : path-like

    Returns
    -------
    dict or None
        The manifest's keys, plus ``listed``: ``{relative path: (bytes, sha256)}`` of
        its files (each checked to be a path inside the folder).

    Raises
    ------
    FolderError
        An unreadable or malformed ``manifest.json`` (one line naming it).
    """
    from pssynth.powersys.casefile import parse_structured, read_text_limited

    m = Path(folder) / MANIFEST
    if not m.is_file():
        return None
    data = parse_structured(read_text_limited(m, "manifest", max_bytes=MAX_MANIFEST_BYTES,
                                              error=FolderError),
                            str(m), fmt="json", what="manifest", error=FolderError)
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise FolderError(f"{m}: format: expected {FORMAT!r}; this is not a pssynth "
                          "manifest: give another folder", field="manifest.format",
                          value=None)
    if data.get("version") != VERSION or not isinstance(data.get("complete"), bool):
        raise FolderError(f"{m}: expected version {VERSION} with 'complete' true or false, "
                          f"got version {data.get('version')!r}, complete "
                          f"{data.get('complete')!r}", field="manifest.version", value=None)
    files = data.get("files", [])
    if not isinstance(files, list):
        raise FolderError(f"{m}: files: expected a list", field="manifest.files", value=None)
    listed = {}
    for e in files:
        if not (isinstance(e, dict) and isinstance(e.get("bytes"), int)
                and not isinstance(e.get("bytes"), bool) and isinstance(e.get("sha256"), str)):
            raise FolderError(f"{m}: files: expected entries {{path, bytes, sha256}}, got "
                              f"{e!r:.80}", field="manifest.files", value=None)
        listed[_safe_rel(e.get("path"), m)] = (e["bytes"], e["sha256"])
    data["listed"] = listed
    return data


def _remove_empty_dirs(folder: Path) -> None:
    for root, dirs, _ in os.walk(folder, topdown=False, followlinks=False):
        for d in dirs:
            p = Path(root) / d
            if not p.is_symlink():
                try:
                    p.rmdir()
                except OSError:
                    pass            # not empty: something of the user's is left in it


def check_claimable(folder: str | os.PathLike, *, what: str = "results") -> list[str]:
    """Check, without changing anything, that :func:`claim_folder` would take ``folder``.

    Call it before a long run, so that a folder that would be refused is refused before
    the work (and nothing is written when the run fails early).

    Parameters
    ----------
    folder : path-like
    what : str
        What the run writes, for the messages.

    Returns
    -------
    list of str
        The files (relative POSIX paths) that claiming it would remove.

    Raises
    ------
    FolderError
        As :func:`claim_folder`.
    """
    d = Path(folder)
    if d.exists() and not d.is_dir():
        raise FolderError(f"{d}: expected a folder for the {what}, found a file; give a "
                          "folder path", field="output", value=str(d))
    if not d.exists():
        parent = next((q for q in d.absolute().parents if q.exists()), None)
        if parent is not None and not (parent.is_dir() and os.access(parent,
                                                                      os.W_OK | os.X_OK)):
            raise FolderError(f"{d}: cannot create the {what} folder: {parent} is not a "
                              "writable folder; give a writable path", field="output",
                              value=str(d))
        return []
    present = _files(d)
    if not present:
        return []
    man = read_manifest(d)
    if man is None:
        shown = ", ".join(present[:3]) + (f" and {len(present) - 3} more"
                                          if len(present) > 3 else "")
        raise FolderError(f"{d}: the folder is not empty and no pssynth run wrote it "
                          f"(no {MANIFEST}; it holds {shown}); give a new or empty "
                          "folder", field="output", value=str(d))
    if not man["complete"]:       # an interrupted run: the folder was empty when it began
        return [f for f in present if f != MANIFEST]
    foreign = [f for f in present if f != MANIFEST and f not in man["listed"]]
    if foreign:
        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more"
                                          if len(foreign) > 3 else "")
        raise FolderError(f"{d}: holds files that the run which wrote it did not "
                          f"list in {MANIFEST} ({shown}); move them away or give "
                          "another folder", field="output", value=str(d))
    return [f for f in present if f in man["listed"]]


def claim_folder(folder: str | os.PathLike, *, what: str = "results") -> Path:
    """Take ``folder`` for a run: create it, or clear what an earlier run of pssynth left.

    Parameters
    ----------
    folder : path-like
        The output folder.
    what : str
        What the run writes (``"results"``, ``"demo"``, ``"report"``), recorded.

    Returns
    -------
    Path
        The folder, holding only an incomplete ``manifest.json``.

    Raises
    ------
    FolderError
        A file of that name exists, the folder cannot be created, it is not empty and
        no pssynth run wrote it, or it holds files besides those its manifest lists; one
        line naming the folder and what to do. Nothing is deleted then.
    """
    d = Path(folder)
    doomed = check_claimable(d, what=what)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FolderError(f"{d}: cannot create the {what} folder ({exc.strerror or exc}); "
                          "give a writable path", field="output", value=str(d)) from None
    try:
        for f in doomed:
            (d / f).unlink()
        _remove_empty_dirs(d)
    except OSError as exc:
        raise FolderError(f"{d}: cannot clear the files of the earlier run "
                          f"({exc.strerror or exc}); give another folder",
                          field="output", value=str(d)) from None
    atomic_write_text(d / MANIFEST, json.dumps(
        {"format": FORMAT, "version": VERSION, "complete": False, "what": what,
         "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "files": []}, indent=1) + "\n",
        what="manifest")
    return d


def seal_folder(folder: str | os.PathLike, *, what: str = "results") -> Path:
    """Write the complete ``manifest.json`` of ``folder``: every file, its size and its
    SHA-256 (call it last, after every file of the run is written).

    Returns
    -------
    Path
        The manifest's path.
    """
    d = Path(folder)
    entries = []
    for rel in _files(d):
        if rel == MANIFEST:
            continue
        p = d / rel
        if p.is_symlink() or not p.is_file():
            continue
        entries.append({"path": rel, "bytes": p.stat().st_size, "sha256": _sha256(p)})
    man = {"format": FORMAT, "version": VERSION, "complete": True, "what": what,
           "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "files": entries}
    return atomic_write_text(d / MANIFEST, json.dumps(man, indent=1) + "\n", what="manifest")


def check_complete(folder: str | os.PathLike, *, rerun: str) -> dict:
    """The manifest of ``folder``, refused when missing or incomplete.

    Parameters
    ----------
    folder : path-like
    rerun : str
        The command that writes such a folder, for the message.

    Raises
    ------
    FolderError
        No manifest (an interrupted run, or one of an older pssynth), or an incomplete
        one (the run was interrupted or failed).
    """
    d = Path(folder)
    man = read_manifest(d)
    if man is None:
        raise FolderError(f"{d}: no {MANIFEST}: the run that wrote this folder did not "
                          f"finish, or an older pssynth wrote it; rerun '{rerun}'",
                          field="manifest", value=str(d))
    if not man["complete"]:
        raise FolderError(f"{d / MANIFEST}: the run that wrote this folder did not finish "
                          f"(interrupted or failed; its files may mix two runs); rerun "
                          f"'{rerun}'", field="manifest", value=str(d))
    return man


def verify_folder(folder: str | os.PathLike, used: Iterable[str], *, rerun: str,
                  may_be_removed: Iterable[str] = ()) -> None:
    """Check ``folder`` against its manifest.

    Parameters
    ----------
    folder : path-like
    used : iterable of str
        The files (POSIX paths relative to ``folder``) a reader takes from it; each must
        be listed.
    rerun : str
        The command that writes such a folder, for the messages.
    may_be_removed : iterable of str
        Listed files the user may delete (a copy of another file in another format,
        e.g. ``results.parquet`` beside ``results.csv``): their absence is no fault.

    Raises
    ------
    FolderError
        No or an incomplete manifest, a listed file missing, of another size or content,
        or a used file that the manifest does not list; one line naming the file.
    """
    d = Path(folder)
    man = check_complete(d, rerun=rerun)
    listed = man["listed"]
    for rel in used:
        if rel not in listed:
            raise FolderError(f"{d / rel}: not listed in {MANIFEST}: left by another run; "
                              f"rerun '{rerun}' (which clears it)", field="manifest",
                              value=rel)
    for rel, (size, sha) in listed.items():
        p = d / rel
        if not p.exists() and rel in set(may_be_removed):
            continue
        if not p.is_file():
            raise FolderError(f"{p}: listed in {MANIFEST} but missing; the folder is "
                              f"incomplete: rerun '{rerun}'", field="manifest", value=rel)
        got = p.stat().st_size
        if got != size:
            raise FolderError(f"{p}: does not match {MANIFEST} ({got} bytes, the run wrote "
                              f"{size}): changed after the run or written by another one; "
                              f"rerun '{rerun}'", field="manifest", value=rel)
        if _sha256(p) != sha:
            raise FolderError(f"{p}: does not match {MANIFEST} (its SHA-256 differs from "
                              f"the one the run recorded): changed after the run or written "
                              f"by another one; rerun '{rerun}'", field="manifest",
                              value=rel)
