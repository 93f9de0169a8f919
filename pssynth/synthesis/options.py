"""Options of the synthesis routines as frozen dataclasses, and the one rule by which a
routine merges keyword overrides into them.

Every algorithm takes ``options=`` (its options class) and any of the class's fields
by name (``gamma_factor=2.0``); the keywords replace the values of ``options``. An
unknown name is refused with the valid ones listed, so a typo never goes unnoticed
(python-control and cvxpy refuse unknown keywords the same way).
"""

from __future__ import annotations

from dataclasses import fields, replace

from pssynth.errors import SynthesisInputError

__all__ = ["with_overrides"]


def with_overrides(cls, options, overrides: dict, routine: str):
    """``options`` (default ``cls()``) with the named fields of ``overrides`` replaced.

    Parameters
    ----------
    cls : type
        The options dataclass.
    options : cls or None
        The caller's options object.
    overrides : dict
        Field name -> value.
    routine : str
        The routine's name, for the error message.

    Raises
    ------
    SynthesisInputError
        ``options`` of another type, or a name that is not a field of ``cls``.

    Examples
    --------
    >>> from pssynth.synthesis.homotopy import HomotopyOptions
    >>> with_overrides(HomotopyOptions, None, {"step": 0.1}, "homotopy_hinf").step
    0.1
    """
    base = options if options is not None else cls()
    if not isinstance(base, cls):
        raise SynthesisInputError(f"options: expected a {cls.__name__}, got "
                                  f"{type(base).__name__}", field="options",
                                  expected=cls.__name__, got=type(base).__name__)
    names = {f.name for f in fields(cls)}
    bad = sorted(set(overrides) - names)
    if bad:
        raise SynthesisInputError(f"{routine}: unknown option(s) {bad}; expected some of "
                                  f"{sorted(names)}", field=bad[0], expected=sorted(names),
                                  got=bad)
    return replace(base, **overrides) if overrides else base
