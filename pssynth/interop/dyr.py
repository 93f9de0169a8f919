"""PSS/E dynamic data (``.dyr``) records.

A dyr file is a sequence of free-format records ``IBUS 'MODEL' ID  ICONs CONs /`` that
may span lines; a ``/`` ends the record and the rest of its line is a comment. This
module splits the records (:func:`parse_dyr`) and checks the parameters of the models
that :mod:`pssynth.interop.dynmap` maps; records of other models are kept as they are so
that the importer can list them as refused, with their line.
"""

from __future__ import annotations

from dataclasses import dataclass

from pssynth.errors import CaseDataError
from pssynth.interop._records import Record, split_fields
from pssynth.interop.dynmap import DYR_ICONS, DYR_PARAMS


@dataclass(frozen=True)
class DyrRecord:
    """One dyr record.

    Attributes
    ----------
    line : int
        Line where it starts.
    model : str
        Model name, upper case.
    bus : int or None
        IBUS (None when the record is not a bus-located model, e.g. ANDES events).
    gen_id : str
        Machine identifier (stripped).
    params : dict or None
        PSS/E-named parameters for supported models, else None.
    fields : tuple of str
        The raw fields after the model name, for refused records.
    """

    line: int
    model: str
    bus: int | None
    gen_id: str
    params: dict[str, float] | None
    fields: tuple[str | None, ...]

    @property
    def label(self) -> str:
        return f"{self.model} at bus {self.bus} '{self.gen_id}'"


def parse_dyr(text: str, *, file: str) -> list[DyrRecord]:
    """Split a dyr text into records and check the parameters of supported models.

    Parameters
    ----------
    text : str
        The file contents.
    file : str
        Name used in messages.

    Raises
    ------
    CaseDataError
        An unterminated record or quote, or a supported model whose bus, identifier or
        parameters are missing or not numbers (message ``file:line: MODEL record: field
        NAME: ...``).
    """
    records: list[DyrRecord] = []
    pending: list[str | None] = []
    start = 0
    for no, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not pending and (not stripped or stripped.startswith(("//", "@!", "#"))):
            continue
        try:
            fields, slash = split_fields(line)
        except ValueError as exc:
            raise CaseDataError(f"{file}:{no}: dyr record: {exc}", field="dyr",
                                value=line) from None
        if not pending:
            start = no
        pending.extend(f for f in fields if f is not None)
        if slash:
            if pending:
                records.append(_record(pending, start, file))
            pending = []
    if pending:
        raise CaseDataError(f"{file}:{start}: dyr record: not terminated by '/' (a record "
                            "ends with a slash)", field="dyr", value=" ".join(
                                str(p) for p in pending[:4]))
    return records


def _record(fields: list[str | None], line: int, file: str) -> DyrRecord:
    if len(fields) < 2:
        raise CaseDataError(f"{file}:{line}: dyr record: expected IBUS 'MODEL' ID and "
                            f"parameters, got {' '.join(str(f) for f in fields)!r}",
                            field="dyr", value=fields)
    model = (fields[1] or "").strip().upper()
    known = DYR_PARAMS.get(model)
    if known is None:
        try:
            bus: int | None = int(str(fields[0]).strip())
        except ValueError:
            bus = None
        gid = (fields[2] or "").strip() if len(fields) > 2 else ""
        return DyrRecord(line, model or "?", bus, gid, None, tuple(fields[2:]))
    names = ("IBUS", "MODEL", "ID") + known
    rec = Record(file, line, f"{model} record", tuple(fields), names)
    bus = rec.int(0)
    if bus <= 0:
        raise rec.error(f"expected a positive bus number, got {bus}", k=0, value=bus)
    if len(fields) < 3:
        raise rec.error("machine identifier missing", k=2)
    gid = rec.text(2)
    n_given = len(fields) - 3
    if n_given != len(known):
        raise rec.error(f"expected {len(known)} parameters ({', '.join(known)}), got "
                        f"{n_given}", value=n_given)
    params: dict[str, float] = {}
    for k, name in enumerate(known, start=3):
        params[name] = float(rec.int(k)) if name in DYR_ICONS else rec.num(k)
    return DyrRecord(line, model, bus, gid, params, tuple(fields[2:]))
