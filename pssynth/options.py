"""Options as frozen dataclasses, and the one rule by which a routine merges keyword
overrides into them.

Every algorithm and design function takes ``options=`` (its options class) and any of
the class's fields by name (``gamma_factor=2.0``); the keywords replace the values of
``options``. An unknown name is refused with the valid ones listed
(:class:`~pssynth.errors.OptionError`), so a typo never goes unnoticed (python-control
and cvxpy refuse unknown keywords the same way). This module depends on
:mod:`pssynth.errors` only, so every layer (synthesis, power system, assessment) uses
the same rule.
"""

from __future__ import annotations

from dataclasses import fields, replace

from pssynth.errors import OptionError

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
    OptionError
        ``options`` of another type, or a name that is not a field of ``cls``.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Opts:
    ...     step: float = 0.25
    >>> with_overrides(Opts, None, {"step": 0.1}, "demo").step
    0.1
    >>> with_overrides(Opts, None, {"stpe": 0.1}, "demo")
    Traceback (most recent call last):
    ...
    pssynth.errors.OptionError: demo: unknown option(s) ['stpe']; expected some of ['step']
    """
    base = options if options is not None else cls()
    if not isinstance(base, cls):
        raise OptionError(f"options: expected a {cls.__name__}, got "
                          f"{type(base).__name__}", field="options",
                          value=type(base).__name__)
    names = {f.name for f in fields(cls)}
    bad = sorted(set(overrides) - names)
    if bad:
        raise OptionError(f"{routine}: unknown option(s) {bad}; expected some of "
                          f"{sorted(names)}", field=bad[0], value=bad)
    return replace(base, **overrides) if overrides else base
