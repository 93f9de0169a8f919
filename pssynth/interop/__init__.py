"""Case importers: PSS/E raw/dyr, Power System Toolbox ``.m`` data, ANDES spreadsheets.

Every importer returns ``(case, report)``: a validated :class:`~pssynth.powersys.case.Case`
and an :class:`~pssynth.interop.report.ImportReport` listing what was mapped exactly,
substituted (with the approximation stated), refused or ignored, record by record.

>>> from pssynth.interop import load_any            # doctest: +SKIP
>>> case, report = load_any("kundur.raw", dyr="kundur_full.dyr")   # doctest: +SKIP
>>> print(report.table(actions=("substituted", "refused")))       # doctest: +SKIP
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

from pssynth.errors import CaseDataError
from pssynth.interop.report import ImportReport, ReportEntry

if TYPE_CHECKING:
    from pssynth.powersys.case import Case

__all__ = ["load_any", "ImportReport", "ReportEntry", "IMPORT_SUFFIXES", "is_importable"]

#: File suffixes :func:`load_any` reads (lower case).
IMPORT_SUFFIXES: tuple[str, ...] = (".raw", ".m", ".xlsx", ".toml", ".json")


def is_importable(path: str | os.PathLike) -> bool:
    """Whether ``path`` has a suffix that needs an importer (raw, PST ``.m``, xlsx)."""
    return Path(str(path)).suffix.lower() in (".raw", ".m", ".xlsx")


def load_any(path: str | os.PathLike, *, dyr: str | os.PathLike | None = None
             ) -> tuple["Case", ImportReport]:
    """Read a case file of any supported format.

    Parameters
    ----------
    path : path-like
        ``.raw`` (PSS/E; the same-stem ``.dyr`` beside it is read when present),
        ``.m`` (Power System Toolbox data), ``.xlsx`` (ANDES), ``.toml`` / ``.json``
        (pssynth; the report is empty).
    dyr : path-like, optional
        PSS/E dynamic data for a ``.raw`` file (overrides the same-stem file).

    Returns
    -------
    case : Case
    report : ImportReport

    Raises
    ------
    CaseDataError
        Unknown suffix, ``dyr`` given for a non-raw file, unreadable or malformed file.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if dyr is not None and suffix != ".raw":
        raise CaseDataError(f"{p.name}: a dyr file ({Path(dyr).name}) goes with a PSS/E .raw "
                            f"case, not a {suffix or 'suffix-less'} file", field="dyr",
                            value=str(dyr))
    if suffix == ".raw":
        from pssynth.interop.psse import read_raw
        return read_raw(p, dyr=dyr)
    if suffix == ".m":
        from pssynth.interop.pst import read_pst
        return read_pst(p)
    if suffix == ".xlsx":
        from pssynth.interop.andes_xlsx import read_andes_xlsx
        return read_andes_xlsx(p)
    if suffix in (".toml", ".json"):
        from pssynth.powersys.casefile import load_case
        return load_case(p), ImportReport((), source=p.name)
    raise CaseDataError(f"{p.name}: unknown case file type {suffix!r}; expected one of "
                        f"{list(IMPORT_SUFFIXES)}", field="path", value=str(p))
