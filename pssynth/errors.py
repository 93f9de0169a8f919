"""The error hierarchy of pssynth.

Every failure that pssynth reports to a user is one of these types. Each message says
what was expected, what was found and what to try.
"""

from __future__ import annotations

from typing import Any


class PssynthError(Exception):
    """Base class of every error raised on purpose by pssynth."""


class CaseDataError(PssynthError, ValueError):
    """Invalid case data: a missing or malformed field, a bad reference, a bad value.

    Parameters
    ----------
    message : str
        One line: what was expected, what was found, what to try.
    field : str, optional
        Dotted path of the offending field, e.g. ``"line[3].x_pu"``.
    value : Any, optional
        The offending value.
    """

    def __init__(self, message: str, *, field: str | None = None, value: Any = None):
        super().__init__(message)
        self.field = field
        self.value = value


class OptionError(PssynthError, ValueError):
    """A bad value of an option or flag: an unknown ``--method``, ``engine`` or
    ``executor``, a step or tolerance out of range, a malformed ``--fault`` spec.

    Apart from :class:`CaseDataError` (the case itself is wrong) and
    :class:`SynthesisInputError` (the plant handed to a synthesis routine is wrong): the
    case and the plant are fine, the way the computation was asked for is not. The CLI
    exits 2 with one line.

    Parameters
    ----------
    message : str
        One line: what was expected, what was found, what to try.
    field : str, optional
        The option's name, e.g. ``"method"`` or ``"--engine"``.
    value : Any, optional
        The offending value.

    Examples
    --------
    >>> from pssynth.errors import OptionError
    >>> err = OptionError("--engine: expected one of compiled, numpy, got 'fast'",
    ...                   field="engine", value="fast")
    >>> isinstance(err, ValueError), err.field
    (True, 'engine')
    """

    def __init__(self, message: str, *, field: str | None = None, value: Any = None):
        super().__init__(message)
        self.field = field
        self.value = value


class SynthesisInputError(PssynthError, ValueError):
    """Invalid input to a synthesis routine: a wrong shape, a NaN/inf, an inconsistent
    partition, a non-stabilisable or non-detectable plant, an unknown solver name.

    Parameters
    ----------
    message : str
        One line: what was expected, what was found, what to try.
    field : str, optional
        The offending field, e.g. ``"B2"`` or ``"partition[1]"``.
    expected : Any, optional
        What was expected (e.g. a shape tuple).
    got : Any, optional
        What was found.
    """

    def __init__(self, message: str, *, field: str | None = None, expected: Any = None,
                 got: Any = None):
        super().__init__(message)
        self.field = field
        self.expected = expected
        self.got = got


class ConvergenceError(PssynthError, RuntimeError):
    """An iterative computation (power flow, Newton step, design iteration) failed.

    Parameters
    ----------
    message : str
        What failed and where.
    partial : Any, optional
        The partial result reached before the failure (e.g. a mismatch history).
    """

    def __init__(self, message: str, *, partial: Any = None, **details: Any):
        super().__init__(message)
        self.partial = partial
        self.details = details


class InfeasibleError(PssynthError, RuntimeError):
    """A matrix-inequality problem was infeasible or the solver failed.

    Parameters
    ----------
    message : str
        What was infeasible and what to relax.
    status : str, optional
        The solver status string.
    binding : str, optional
        The constraint family judged to bind (e.g. ``"gain_bounds"``).
    """

    def __init__(self, message: str, *, status: str | None = None,
                 binding: str | None = None, partial: Any = None):
        super().__init__(message)
        self.status = status
        self.binding = binding
        self.partial = partial


class LostSynchronismError(PssynthError, RuntimeError):
    """A simulation in which the machines lost synchronism, where that is a failure (the
    CLI's ``simulate``: exit 1)."""


class CertificateError(PssynthError, RuntimeError):
    """An a-posteriori certificate failed (a design is not what the solver claimed)."""


class NotUsefulError(CertificateError):
    """A certified design that does not do its job: on the full model the least damping
    ratio of the electromechanical modes does not rise above the open loop's.

    Attributes
    ----------
    design : object or None
        The (certified) design, for inspection.
    open_loop, closed_loop : dict
        The independent full-model checks without and with the controllers.
    """

    def __init__(self, message: str, *, design=None, open_loop=None, closed_loop=None):
        super().__init__(message)
        self.design = design
        self.open_loop = open_loop or {}
        self.closed_loop = closed_loop or {}


class PssynthWarning(UserWarning):
    """A result that holds but deserves the user's attention (e.g. a fault still on at the
    end of a simulation). The CLI prints each as one ``warning:`` line on stderr."""
