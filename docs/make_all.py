"""Regenerate every generated document of ``docs/`` and record what each was made from.

Run from anywhere::

    python docs/make_all.py                    # every script (the slow ones take minutes)
    python docs/make_all.py --only gain_sign reduction_table
    python docs/make_all.py --demo DEMO_DIR    # also docs/demo_results.md from a demo run
    python docs/make_all.py --check            # which documents are stale (exit 1 if any)
    python docs/make_all.py --list             # the scripts, their outputs and costs

Each ``docs/make_*.py`` runs in its own interpreter under an audit hook that records the
files it reads and writes inside the repository. ``docs/generated.json`` then holds, per
script: its outputs with the SHA-256 of their bytes, and its inputs — every module of
the repository it imported (``pssynth/``, ``tests/`` helpers, the script itself) and
every data file of the repository it opened (case files, ``tests/interop/data``) — with
a hash of each. A Python input is hashed by its code (the AST without docstrings), so a
changed comment or docstring does not make a document stale, a changed statement does.

A document is *stale* (``--check``) when one of its recorded inputs has changed or is
gone, when the document differs from what the script wrote (edited by hand), or when the
script has never been run through this file. The default test suite
(``tests/test_docs_generated.py``) checks the same except the package's own modules:
the script, the test helpers and the data files it read, and the outputs; the full
check, modules included, is ``--check`` and the ``slow`` test of that file. The
check reads hashes only, so it costs milliseconds, and it is honest in one direction: a
document it passes was made by the current code from the current data. What it does not
see is recorded beside it and not checked: third-party library versions (listed under
``versions``) and inputs outside the repository (ANDES's bundled cases, a demo folder:
listed under ``external``).
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
MANIFEST = DOCS / "generated.json"


@dataclass(frozen=True)
class Script:
    """One generator: ``docs/<name>``, its arguments, and where its stdout goes."""

    name: str
    cost: str
    stdout: str | None = None
    args: tuple[str, ...] = ()
    needs: tuple[str, ...] = field(default=())   # importable modules it requires
    needs_demo: bool = False                      # takes a demo folder (--demo)


SCRIPTS: tuple[Script, ...] = (
    Script("make_gain_sign.py", "seconds"),
    Script("make_dissertation_tables.py", "about five minutes"),
    Script("make_pst_modes.py", "seconds", stdout="pst_two_area_modes.md"),
    Script("make_reduction_table.py", "seconds"),
    Script("make_benchmark_systems.py", "seconds"),
    Script("make_mode_tables.py", "seconds"),
    Script("make_two_area_fault_figure.py", "seconds"),
    Script("make_reduced_design_table.py", "about a minute"),
    Script("make_design_figures.py", "minutes"),
    Script("make_validation.py", "minutes", stdout="validation.md", needs=("andes",)),
    Script("make_robust_envelope.py", "about forty minutes"),
    Script("make_multi_model_designs.py", "about forty minutes"),
    Script("make_tune_hinf.py", "about ten minutes"),
    Script("make_demo_tables.py", "seconds (after a demo run)", stdout="demo_results.md",
           needs_demo=True),
)

#: Libraries whose versions are recorded (not checked) with every document.
VERSIONED = ("numpy", "scipy", "cvxpy", "clarabel", "control", "slycot", "numba",
             "matplotlib", "pandas", "andes")


# ------------------------------------------------------------------------- hashing

def _strip_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef,
                             ast.AsyncFunctionDef)):
            body = node.body
            if (body and isinstance(body[0], ast.Expr)
                    and isinstance(body[0].value, ast.Constant)
                    and isinstance(body[0].value.value, str)):
                node.body = body[1:] or [ast.Pass()]
    return tree


def input_hash(path: Path) -> str:
    """The hash of an input: a Python file by its code (AST, docstrings dropped, so that
    comments, docstrings and layout do not count), any other file by its bytes."""
    data = path.read_bytes()
    if path.suffix == ".py":
        try:
            tree = _strip_docstrings(ast.parse(data, filename=str(path)))
            data = ast.dump(tree, annotate_fields=False).encode("utf-8")
        except SyntaxError:
            pass
    return "sha256:" + hashlib.sha256(data).hexdigest()


def output_hash(path: Path) -> str:
    return "sha256:" + hashlib.sha256(path.read_bytes()).hexdigest()


def _rel(path: str | os.PathLike) -> str | None:
    """``path`` relative to the repository, or None outside it (or in a cache)."""
    try:
        p = Path(os.fsdecode(path)).resolve()
        rel = p.relative_to(ROOT)
    except (ValueError, OSError, TypeError):
        return None
    # caches, hidden folders (.git, a .venv inside the checkout, tool caches) and build
    # artefacts (an install's *.egg-info, build/, dist/) hold no input of a document:
    # the versions are recorded apart
    if "__pycache__" in rel.parts or any(x.endswith(".egg-info") for x in rel.parts) \
            or rel.parts[:1] and (rel.parts[0].startswith(".")
                                  or rel.parts[0] in ("build", "dist")):
        return None
    return rel.as_posix()


# ------------------------------------------------------------------------- checking

def _is_package_code(rel: str) -> bool:
    return rel.startswith("pssynth/") and rel.endswith(".py")


def stale_reasons(manifest: dict | None = None, *, code: bool = True
                  ) -> dict[str, list[str]]:
    """Per script, why its documents are stale (an empty list: current).

    Parameters
    ----------
    manifest : dict, optional
        The parsed ``docs/generated.json`` (read when not given).
    code : bool
        Also compare the package's modules (``pssynth/**/*.py``) the script imported.
        With ``False`` only the script itself, the test helpers and the data files it
        read are compared, and the outputs with what it wrote: the default test
        suite's check, since nearly every document imports most of the package and a
        full regeneration takes more than an hour (``--check`` compares everything).

    Returns
    -------
    dict
        Script name → list of one-line reasons.
    """
    if manifest is None:
        manifest = _read_manifest()
    out: dict[str, list[str]] = {}
    for s in SCRIPTS:
        entry = manifest.get(s.name)
        if entry is None:
            out[s.name] = [f"never generated through docs/make_all.py (run: python "
                           f"docs/make_all.py --only {s.name[5:-3]})"]
            continue
        why = []
        for rel, h in sorted(entry["inputs"].items()):
            if not code and _is_package_code(rel):
                continue
            p = ROOT / rel
            if not p.is_file():
                why.append(f"input {rel} is gone")
            elif input_hash(p) != h:
                why.append(f"input {rel} changed")
        for rel, h in sorted(entry["outputs"].items()):
            p = ROOT / rel
            if not p.is_file():
                why.append(f"output {rel} is missing")
            elif output_hash(p) != h:
                why.append(f"output {rel} differs from what {s.name} wrote")
        if f"docs/{s.name}" not in entry["inputs"]:
            why.append(f"docs/{s.name} itself is not among the recorded inputs")
        out[s.name] = why
    return out


# ------------------------------------------------------------------------- running

def _trace(script: Path, record: Path, argv: list[str]) -> None:
    """Run ``script`` as ``__main__`` and write the repository files it read and wrote."""
    import runpy

    reads: set[str] = set()
    writes: set[str] = set()

    def hook(event, args):
        if event != "open" or not args or isinstance(args[0], int):
            return
        rel = _rel(args[0])
        if rel is None:
            return
        mode, flags = (args[1] if len(args) > 1 else None), (args[2] if len(args) > 2 else 0)
        writing = (isinstance(mode, str) and any(c in mode for c in "wax+")) or (
            mode is None and isinstance(flags, int)
            and flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT))
        (writes if writing else reads).add(rel)

    sys.addaudithook(hook)
    sys.argv = [str(script), *argv]
    sys.path.insert(0, str(script.parent))
    try:
        runpy.run_path(str(script), run_name="__main__")
    finally:
        modules = set()
        for m in list(sys.modules.values()):
            f = getattr(m, "__file__", None)
            rel = _rel(f) if f else None
            if rel and rel.endswith(".py"):
                modules.add(rel)
        record.write_text(json.dumps({"modules": sorted(modules), "reads": sorted(reads),
                                      "writes": sorted(writes)}))


def _versions() -> dict[str, str]:
    from importlib import metadata

    out = {"python": sys.version.split()[0]}
    for name in VERSIONED:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return out


def _available(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(module) is not None


def run(script: Script, demo: str | None = None) -> dict:
    """Run one generator in a fresh interpreter; return its manifest entry."""
    path = DOCS / script.name
    argv = list(script.args) + ([demo] if script.needs_demo else [])
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + [p for p in env.get(
        "PYTHONPATH", "").split(os.pathsep) if p])
    with tempfile.TemporaryDirectory() as tmp:
        record = Path(tmp) / "record.json"
        target = DOCS / script.stdout if script.stdout else None
        out_file = tempfile.NamedTemporaryFile("wb", delete=False, dir=DOCS,
                                               suffix=".tmp") if target else None
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(
                [sys.executable, str(Path(__file__).resolve()), "--trace", str(path),
                 "--record", str(record), "--", *argv],
                cwd=str(ROOT), env=env,
                stdout=out_file if out_file else subprocess.DEVNULL)
        finally:
            if out_file:
                out_file.close()
        seconds = time.perf_counter() - t0
        if proc.returncode != 0:
            if out_file:
                os.unlink(out_file.name)
            raise RuntimeError(f"{script.name} failed with exit code {proc.returncode}")
        if target is not None:
            os.replace(out_file.name, target)
        rec = json.loads(record.read_text())
    outputs = set(w for w in rec["writes"] if w.startswith("docs/") and not w.endswith(".tmp"))
    if target is not None:
        outputs.add(target.relative_to(ROOT).as_posix())
    inputs = (set(rec["modules"]) | set(rec["reads"]) | {f"docs/{script.name}"}) - outputs
    # this runner's own code makes no document's content
    inputs = {i for i in inputs if (ROOT / i).is_file() and not i.endswith(".tmp")
              and i not in ("docs/generated.json", "docs/make_all.py")}
    return {"outputs": {o: output_hash(ROOT / o) for o in sorted(outputs)},
            "inputs": {i: input_hash(ROOT / i) for i in sorted(inputs)},
            "args": argv if not script.needs_demo else [*script.args, "DEMO_DIR"],
            "external": (["a pssynth demo folder"] if script.needs_demo else [])
            + (["ANDES's bundled cases"] if "andes" in script.needs else []),
            "versions": _versions(), "seconds": round(seconds, 1),
            "generated": time.strftime("%Y-%m-%dT%H:%MZ", time.gmtime())}


def _read_manifest() -> dict:
    return json.loads(MANIFEST.read_text(encoding="utf-8")) if MANIFEST.exists() else {}


def _record(name: str, entry: dict) -> None:
    """Store one script's entry, re-reading the manifest first (another run of this
    file may have recorded other scripts meanwhile)."""
    manifest = _read_manifest()
    manifest[name] = entry
    text = json.dumps(dict(sorted(manifest.items())), indent=1, ensure_ascii=False) + "\n"
    tmp = MANIFEST.with_suffix(".json.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, MANIFEST)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", metavar="NAME",
                    help="scripts to run, e.g. gain_sign (docs/make_gain_sign.py)")
    ap.add_argument("--demo", metavar="DIR", help="a `pssynth demo` folder (demo tables)")
    ap.add_argument("--check", action="store_true", help="list stale documents, exit 1 "
                    "if any")
    ap.add_argument("--list", action="store_true", help="list the scripts")
    ap.add_argument("--trace", help=argparse.SUPPRESS)
    ap.add_argument("--record", help=argparse.SUPPRESS)
    ap.add_argument("rest", nargs="*", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.trace:
        _trace(Path(a.trace), Path(a.record), a.rest)
        return 0
    if a.list:
        manifest = _read_manifest()
        for s in SCRIPTS:
            extra = (" (needs " + ", ".join(s.needs) + ")" if s.needs else "") + (
                " (needs --demo DIR)" if s.needs_demo else "")
            last = manifest.get(s.name)
            took = f"; last run {last['seconds']:.0f} s on {last['generated']}" if last else ""
            print(f"{s.name:32s} {s.cost}{extra}{took}")
        return 0
    if a.check:
        reasons = stale_reasons()
        stale = {k: v for k, v in reasons.items() if v}
        for name, why in stale.items():
            print(f"{name}: stale: {'; '.join(why[:4])}"
                  f"{' ...' if len(why) > 4 else ''}")
        print(f"{len(reasons) - len(stale)} of {len(reasons)} generators current")
        return 1 if stale else 0
    wanted = set(a.only or [])
    names = {s.name[5:-3] for s in SCRIPTS}
    if wanted - names:
        ap.error(f"--only: unknown {sorted(wanted - names)}; known: {sorted(names)}")
    failed = []
    for s in SCRIPTS:
        if wanted and s.name[5:-3] not in wanted:
            continue
        if s.needs_demo and not a.demo:
            print(f"{s.name}: skipped (give --demo DIR, a `pssynth demo` folder)")
            continue
        missing = [m for m in s.needs if not _available(m)]
        if missing:
            print(f"{s.name}: skipped ({', '.join(missing)} not installed)")
            continue
        print(f"{s.name}: running ({s.cost}) ...", flush=True)
        try:
            e = run(s, a.demo)
        except RuntimeError as exc:
            failed.append(s.name)
            print(f"{s.name}: {exc}")
            continue
        _record(s.name, e)
        print(f"{s.name}: {e['seconds']:.0f} s, wrote {', '.join(e['outputs'])}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
