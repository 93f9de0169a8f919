"""The import report: what an importer mapped, substituted, refused or ignored.

Every importer of :mod:`pssynth.interop` returns ``(case, report)``. The report has one
entry per record of the source file that carries model data (a bus, a branch, a dynamic
model record ...) and one entry per section or field group that was ignored, so that
nothing is dropped silently.

Actions
-------
``mapped``
    Carried over exactly (possibly with a change of units or base, stated in the detail).
``substituted``
    Carried over onto a pssynth model with a stated approximation.
``refused``
    Not carried over; the detail says why and what the case uses instead.
``ignored``
    Data that has no bearing on the pssynth model (areas, zones, owners, ratings ...).
"""

from __future__ import annotations

from dataclasses import dataclass, field

ACTIONS: tuple[str, ...] = ("mapped", "substituted", "refused", "ignored")


@dataclass(frozen=True)
class ReportEntry:
    """One line of an import report.

    Parameters
    ----------
    file : str
        Source file name.
    line : int or None
        Line (1-based) where the record starts; ``None`` for whole-file notes.
    record : str
        What the record is, e.g. ``"generator 1 '1'"`` or ``"EXDC2 at bus 1 '1'"``.
    action : {"mapped", "substituted", "refused", "ignored"}
    detail : str
        What was done and, for substitutions and refusals, why.
    """

    file: str
    line: int | None
    record: str
    action: str
    detail: str

    def __post_init__(self) -> None:
        if self.action not in ACTIONS:
            raise ValueError(f"import report action must be one of {ACTIONS}, "
                             f"got {self.action!r}")

    def to_dict(self) -> dict[str, object]:
        """The entry as a plain dict (keys ``file``, ``line``, ``record``, ``action``,
        ``detail``)."""
        return {"file": self.file, "line": self.line, "record": self.record,
                "action": self.action, "detail": self.detail}

    @property
    def where(self) -> str:
        """``file:line`` (or just ``file``)."""
        return f"{self.file}:{self.line}" if self.line is not None else self.file


@dataclass(frozen=True)
class ImportReport:
    """The frozen report of one import.

    Parameters
    ----------
    entries : tuple of ReportEntry
        In the order the records were read.
    source : str
        The file(s) imported, for the table title.
    """

    entries: tuple[ReportEntry, ...] = ()
    source: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "entries", tuple(self.entries))

    def __len__(self) -> int:
        return len(self.entries)

    def __iter__(self):
        return iter(self.entries)

    def by_action(self, *actions: str) -> tuple[ReportEntry, ...]:
        """The entries whose action is one of ``actions``."""
        for a in actions:
            if a not in ACTIONS:
                raise ValueError(f"unknown action {a!r}; expected one of {ACTIONS}")
        return tuple(e for e in self.entries if e.action in actions)

    @property
    def substituted(self) -> tuple[ReportEntry, ...]:
        return self.by_action("substituted")

    @property
    def refused(self) -> tuple[ReportEntry, ...]:
        return self.by_action("refused")

    def counts(self) -> dict[str, int]:
        """Number of entries per action."""
        return {a: sum(1 for e in self.entries if e.action == a) for a in ACTIONS}

    def to_dicts(self) -> list[dict[str, object]]:
        """The entries as a list of plain dicts (JSON-ready)."""
        return [e.to_dict() for e in self.entries]

    def table(self, *, actions: tuple[str, ...] = ACTIONS, width: int = 100) -> str:
        """A plain-text table of the entries.

        Parameters
        ----------
        actions : tuple of str
            Which actions to list (default all).
        width : int
            Column width at which the detail text is wrapped.

        Returns
        -------
        str
            Columns ``where``, ``record``, ``action``, ``detail`` and a count line.
        """
        import textwrap

        rows = [e for e in self.entries if e.action in actions]
        head = ("where", "record", "action", "detail")
        w_where = max([len(head[0])] + [len(e.where) for e in rows])
        w_rec = max([len(head[1])] + [len(e.record) for e in rows])
        w_act = max(len(a) for a in ACTIONS)
        det_w = max(30, width - w_where - w_rec - w_act - 6)
        lines = []
        if self.source:
            lines.append(f"import report: {self.source}")
        lines.append(f"{head[0]:<{w_where}}  {head[1]:<{w_rec}}  {head[2]:<{w_act}}  {head[3]}")
        lines.append("-" * (w_where + w_rec + w_act + 6 + min(det_w, 40)))
        pad = " " * (w_where + w_rec + w_act + 6)
        for e in rows:
            wrapped = textwrap.wrap(e.detail, det_w) or [""]
            lines.append(f"{e.where:<{w_where}}  {e.record:<{w_rec}}  {e.action:<{w_act}}  "
                         f"{wrapped[0]}")
            lines.extend(pad + more for more in wrapped[1:])
        c = self.counts()
        lines.append(", ".join(f"{c[a]} {a}" for a in ACTIONS))
        return "\n".join(lines)


@dataclass
class ReportBuilder:
    """Collects entries while a file is read (internal to the importers)."""

    file: str
    entries: list[ReportEntry] = field(default_factory=list)

    def add(self, line: int | None, record: str, action: str, detail: str, *,
            file: str | None = None) -> None:
        self.entries.append(ReportEntry(file or self.file, line, record, action, detail))

    def extend(self, other: "ReportBuilder") -> None:
        self.entries.extend(other.entries)

    def build(self, source: str = "") -> ImportReport:
        return ImportReport(tuple(self.entries), source=source or self.file)
