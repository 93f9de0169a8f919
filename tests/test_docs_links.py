"""The package's documentation stands alone: every ``*.md`` document that a file under
``pssynth/``, ``docs/``, ``benchmarks/`` or the README refers to exists in the
repository, every section it cites by name (``docs/models.md``, "Initialisation") is a
heading of that document, and nothing refers to a ``spec`` folder."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCANNED = ("pssynth", "docs", "benchmarks")
TEXT_SUFFIXES = {".py", ".md", ".toml", ".txt", ".json", ".m", ".cfg", ".ini", ".yml",
                 ".yaml", ".rst", ".raw", ".dyr", ".html"}

# a document name such as ``models.md``, ``docs/models.md`` or ``../docs/a-b.md``
_MD_REF = re.compile(r"(?<![\w/.-])(/?(?:\.{1,2}/|[\w-]+/)*[\w.-]*[\w-]\.md)\b")
# ``docs/models.md``, "Section name" (the section may wrap over lines)
_SECTION_REF = re.compile(r"``((?:[\w-]+/)*[\w.-]+\.md)``,\s*\"([^\"]+)\"")
# a folder called spec: "spec/", "/spec", "\spec"
_SPEC_FOLDER = re.compile(r"(?<![\w.-])spec[/\\]|[/\\]spec(?![\w.-])", re.IGNORECASE)


def _text_files(roots, *, exclude=()) -> list[Path]:
    out = []
    for r in roots:
        p = ROOT / r
        if p.is_file():
            out.append(p)
            continue
        for f in sorted(p.rglob("*")):
            if (f.is_file() and f.suffix.lower() in TEXT_SUFFIXES
                    and "__pycache__" not in f.parts and f not in exclude):
                out.append(f)
    return out


def _read(f: Path) -> str:
    return f.read_text(encoding="utf-8", errors="replace")


def _resolve(name: str, where: Path) -> Path | None:
    """The document ``name`` refers to, seen from the file ``where``: relative to that
    file, to the repository root, or (a bare name) in ``docs/``; a leading ``/`` is the
    repository root."""
    if name.startswith("/"):
        candidates = [ROOT / name.lstrip("/")]
    else:
        candidates = [where.parent / name, ROOT / name]
    if "/" not in name:
        candidates.append(ROOT / "docs" / name)
    for c in candidates:
        if c.is_file():
            return c.resolve()
    return None


def _headings(doc: Path) -> set[str]:
    out = set()
    fence = False
    for line in _read(doc).splitlines():
        if line.startswith("```"):
            fence = not fence
        elif not fence and line.startswith("#"):
            out.add(line.lstrip("#").strip())
    return out


def _documented_files() -> list[Path]:
    return _text_files(SCANNED + ("README.md",))


def test_the_scan_sees_the_package_and_the_docs():
    files = {f.relative_to(ROOT).as_posix() for f in _documented_files()}
    assert "README.md" in files
    assert "pssynth/powersys/simulation.py" in files
    assert "docs/models.md" in files and "docs/algorithms.md" in files


def test_every_referenced_markdown_document_exists():
    missing = []
    for f in _documented_files():
        text = _read(f)
        for m in _MD_REF.finditer(text):
            name = m.group(1)
            start = text.rfind("\n", 0, m.start()) + 1
            if re.search(r"https?://\S*$", text[start:m.start()]):
                continue                    # part of a URL: not a repository document
            if _resolve(name, f) is None:
                line = text.count("\n", 0, m.start()) + 1
                missing.append(f"{f.relative_to(ROOT)}:{line}: {name}")
    assert not missing, ("documents referred to but not in the repository (write them "
                         "in docs/ or change the reference):\n" + "\n".join(missing))


def test_every_cited_section_is_a_heading_of_its_document():
    bad = []
    for f in _documented_files():
        text = _read(f)
        for m in _SECTION_REF.finditer(text):
            name, section = m.group(1), " ".join(m.group(2).split())
            doc = _resolve(name, f)
            if doc is None:
                continue                    # reported by the test above
            heads = _headings(doc)
            # a heading cited by its name before a colon: "Algorithm VI" for
            # "Algorithm VI: homotopy from centralized to decentralized H∞"
            if section not in heads and not any(h.startswith(section + ":") for h in heads):
                line = text.count("\n", 0, m.start()) + 1
                bad.append(f"{f.relative_to(ROOT)}:{line}: {name}, \"{section}\"")
    assert not bad, "sections cited that are no heading of the document:\n" + "\n".join(bad)


def test_nothing_refers_to_a_spec_folder():
    here = Path(__file__).resolve()
    files = _text_files(SCANNED + ("README.md", "tests"), exclude={here})
    hits = []
    for f in files:
        text = _read(f)
        for m in _SPEC_FOLDER.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            hits.append(f"{f.relative_to(ROOT)}:{line}: {text.splitlines()[line - 1].strip()}")
    assert not hits, "references to a spec folder:\n" + "\n".join(hits)


@pytest.mark.parametrize("text, found", [
    ("see ``models.md``", ["models.md"]),
    ("see ``/spec/models.md`` and docs/a-b.md", ["/spec/models.md", "docs/a-b.md"]),
    ("`docs/*.md` and x.mdx", []),
])
def test_the_document_pattern(text, found):
    assert [m.group(1) for m in _MD_REF.finditer(text)] == found


@pytest.mark.parametrize("text, hit", [
    ("see ``/spec/models.md``", True), ("in spec/README.md", True),
    ("shared\\spec\\x", True), ("def spec(self)", False), ("a spec's value", False),
    ("q_spec = 1", False), ("inspect/x", False),
])
def test_the_spec_folder_pattern(text, hit):
    assert bool(_SPEC_FOLDER.search(text)) is hit
