"""Frozen result objects shared by every synthesis algorithm.

- :class:`StateSpaceController` - one LTI controller (A, B, C, D) with names; static
  gains are controllers of order 0.
- :class:`DecentralizedController` - a tuple of local controllers; ``to_full()``
  assembles the block-diagonal controller.
- :class:`Certificate` - the a-posteriori check computed without the LMI
  (see :mod:`pssynth.synthesis.certify`).
- :class:`SynthesisResult` - the report of one design: algorithm, controller, gamma and
  bounds, solver, iteration log, timings (compile and solve separately), certificate,
  settings and versions. JSON round trip with ``to_json``/``from_json``; atomic
  ``save``/``load``.

Subclasses of :class:`SynthesisResult` (one per algorithm) are registered by name
automatically so that ``SynthesisResult.from_json`` rebuilds the right type.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pssynth.errors import SynthesisInputError
from pssynth.synthesis.plant import as_matrix, block_diag

__all__ = ["StateSpaceController", "DecentralizedController", "Certificate",
           "SynthesisResult", "encode", "decode", "package_versions"]

_REGISTRY: dict[str, type] = {}


def _register(cls):
    _REGISTRY[cls.__name__] = cls
    return cls


def _frozen_tuple(seq) -> tuple:
    return tuple(seq) if seq is not None else ()


# ----------------------------------------------------------------------------- controllers

@_register
@dataclass(frozen=True, eq=False)
class StateSpaceController:
    """An LTI controller x_c' = A x_c + B y, u = C x_c + D y.

    Parameters
    ----------
    A, B, C, D : array_like
        Controller matrices; order ``A.shape[0]`` may be 0 (a static gain D). Shapes
        (nc, nc), (nc, ny), (nu, nc), (nu, ny).
    state_names, input_names, output_names : sequence of str, optional
        Names; inputs are the measurements y it reads, outputs the controls u it sets.
    name : str, optional
        A label, e.g. the subsystem it belongs to.

    Examples
    --------
    >>> k = StateSpaceController(A=[[-2.0]], B=[[1.0]], C=[[3.0]], D=[[0.5]])
    >>> k.order, k.n_inputs, k.n_outputs
    (1, 1, 1)
    >>> round(float(k.dc_gain()[0, 0]), 6)
    2.0
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()
    output_names: tuple[str, ...] = ()
    name: str = ""

    def __post_init__(self):
        D = as_matrix("D", self.D)
        nu, ny = D.shape
        A = np.asarray(self.A, dtype=float)
        nc = A.shape[0] if A.ndim == 2 else 0
        A = as_matrix("A", A.reshape(nc, nc) if A.size == 0 else A, (nc, nc))
        B = as_matrix("B", np.asarray(self.B, float).reshape(nc, ny)
                      if np.size(self.B) == 0 else self.B, (nc, ny))
        C = as_matrix("C", np.asarray(self.C, float).reshape(nu, nc)
                      if np.size(self.C) == 0 else self.C, (nu, nc))
        for k, v in (("A", A), ("B", B), ("C", C), ("D", D)):
            object.__setattr__(self, k, v)
        for fname, cnt, pre in (("state_names", nc, "xc"), ("input_names", ny, "y"),
                                ("output_names", nu, "u")):
            val = tuple(str(s) for s in getattr(self, fname))
            if len(val) == 0:
                val = tuple(f"{pre}{k}" for k in range(cnt))
            if len(val) != cnt:
                raise SynthesisInputError(f"{fname}: expected {cnt} names, got {len(val)}",
                                          field=fname, expected=cnt, got=len(val))
            object.__setattr__(self, fname, val)

    @classmethod
    def static(cls, K, **kw) -> "StateSpaceController":
        """A static gain u = K y as a controller of order 0."""
        K = np.asarray(K, dtype=float)
        return cls(A=np.zeros((0, 0)), B=np.zeros((0, K.shape[1])),
                   C=np.zeros((K.shape[0], 0)), D=K, **kw)

    @property
    def order(self) -> int:
        """Number of controller states n_c."""
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        """Number of measurements read (ny)."""
        return self.D.shape[1]

    @property
    def n_outputs(self) -> int:
        """Number of controls set (nu)."""
        return self.D.shape[0]

    @property
    def poles(self) -> np.ndarray:
        """Controller eigenvalues."""
        return np.linalg.eigvals(self.A) if self.order else np.zeros(0, complex)

    @property
    def is_stable(self) -> bool:
        """True if every controller pole has negative real part (static: True)."""
        return bool(self.order == 0 or np.max(self.poles.real) < 0)

    def dc_gain(self) -> np.ndarray:
        """D - C A^-1 B (steady-state gain); raises if A is singular."""
        if self.order == 0:
            return np.array(self.D)
        return self.D - self.C @ np.linalg.solve(self.A, self.B)

    def to_statespace(self):
        """Return the controller as a ``control.StateSpace`` (a static gain: order 0)."""
        import control

        # python-control rejects '.' in signal names (e.g. "G1.washout"): map it to '_'
        def clean(names):
            return [str(nm).replace(".", "_") for nm in names]

        return control.ss(self.A, self.B, self.C, self.D,
                          states=clean(self.state_names) or None,
                          inputs=clean(self.input_names), outputs=clean(self.output_names))

    def transfer_function(self):
        """Return the controller as a ``control.TransferFunction``."""
        import control
        return control.tf(self.to_statespace())


@_register
@dataclass(frozen=True, eq=False)
class DecentralizedController:
    """Local controllers, one per subsystem; u_i = K_i(s) y_i.

    Parameters
    ----------
    local : sequence of StateSpaceController
        The local controllers in subsystem order (any orders, including static).
    """

    local: tuple[StateSpaceController, ...]

    def __post_init__(self):
        loc = tuple(self.local)
        if not loc or not all(isinstance(k, StateSpaceController) for k in loc):
            raise SynthesisInputError(
                "local: expected a non-empty sequence of StateSpaceController",
                field="local", expected="StateSpaceController", got=loc)
        object.__setattr__(self, "local", loc)

    @property
    def N(self) -> int:
        """Number of local controllers."""
        return len(self.local)

    @property
    def order(self) -> int:
        """Total order sum n_ci."""
        return sum(k.order for k in self.local)

    @property
    def is_stable(self) -> bool:
        """True if every local controller is stable."""
        return all(k.is_stable for k in self.local)

    def to_full(self) -> StateSpaceController:
        """Block-diagonal assembly of the local controllers into one controller."""
        blocks = {k: block_diag([getattr(c, k) for c in self.local])
                  for k in ("A", "B", "C", "D")}
        cat = lambda attr: tuple(s for c in self.local for s in getattr(c, attr))
        return StateSpaceController(**blocks, state_names=cat("state_names"),
                                    input_names=cat("input_names"),
                                    output_names=cat("output_names"), name="decentralized")

    def to_statespace(self):
        """The assembled block-diagonal controller as ``control.StateSpace``."""
        return self.to_full().to_statespace()


# ----------------------------------------------------------------------------- certificate

@_register
@dataclass(frozen=True, eq=False)
class Certificate:
    """An a-posteriori check of a design computed without the LMI solver.

    Parameters
    ----------
    certified : bool
        True only if every check passed.
    reasons : tuple of str
        One line per failed check (empty when certified), plus informative notes
        prefixed ``"note: "``.
    spectral_abscissa : float
        max Re(lambda) of the closed loop.
    min_damping : float
        Least damping ratio over all closed-loop modes.
    hinf_norm, h2_norm : float or None
        Closed-loop ||T_zw|| computed by :mod:`pssynth.synthesis.norms`.
    xi : tuple of float or None
        Achieved interconnection bounds xi_i (eq. 5.2) for an interconnected plant.
    lmi_min_eigs : dict
        For each LMI (by name), the extreme eigenvalue of the matrix evaluated in numpy
        at the returned point, signed so that ``>= margin`` means satisfied.
    margin : float
        The strictness margin used.
    details : dict
        Anything else (e.g. condition numbers of Lyapunov variables, damping of
        oscillatory modes only).
    """

    certified: bool
    reasons: tuple[str, ...] = ()
    spectral_abscissa: float = float("nan")
    min_damping: float = float("nan")
    hinf_norm: float | None = None
    h2_norm: float | None = None
    xi: tuple[float, ...] | None = None
    lmi_min_eigs: dict = field(default_factory=dict)
    margin: float = 0.0
    details: dict = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "certified", bool(self.certified))
        object.__setattr__(self, "reasons", tuple(str(r) for r in self.reasons))
        if self.xi is not None:
            object.__setattr__(self, "xi", tuple(float(v) for v in self.xi))
        object.__setattr__(self, "lmi_min_eigs",
                           {str(k): float(v) for k, v in dict(self.lmi_min_eigs).items()})
        object.__setattr__(self, "details", dict(self.details))

    def summary(self) -> str:
        """One line: certified or not, and why."""
        head = "CERTIFIED" if self.certified else "NOT CERTIFIED"
        fails = [r for r in self.reasons if not r.startswith("note:")]
        return head + ("" if not fails else ": " + "; ".join(fails))


# ----------------------------------------------------------------------------- JSON

def _enc_float(x: float):
    if math.isfinite(x):
        return x
    return {"__float__": repr(float(x))}


def encode(obj: Any) -> Any:
    """Turn results, arrays and complex numbers into JSON-compatible data.

    numpy arrays become ``{"__ndarray__": nested lists, "dtype": ..., "shape": ...}``
    (complex arrays carry ``"imag"``), non-finite floats ``{"__float__": "inf"}``,
    registered dataclasses ``{"__type__": name, field: ...}``, tuples
    ``{"__tuple__": [...]}``.
    """
    if isinstance(obj, np.ndarray):
        out = {"__ndarray__": encode(np.real(obj).astype(float).tolist())
               if obj.dtype.kind in "fc" else obj.tolist(),
               "dtype": str(obj.dtype), "shape": list(obj.shape)}
        if obj.dtype.kind == "c":
            out["imag"] = encode(np.imag(obj).tolist())
        return out
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _enc_float(float(obj))
    if isinstance(obj, (complex, np.complexfloating)):
        return {"__complex__": [_enc_float(obj.real), _enc_float(obj.imag)]}
    if obj is None or isinstance(obj, str):
        return obj
    if dataclasses.is_dataclass(obj) and type(obj).__name__ in _REGISTRY:
        out = {"__type__": type(obj).__name__}
        for f in dataclasses.fields(obj):
            out[f.name] = encode(getattr(obj, f.name))
        return out
    if isinstance(obj, dict):
        return {str(k): encode(v) for k, v in obj.items()}
    if isinstance(obj, tuple):
        return {"__tuple__": [encode(v) for v in obj]}
    if isinstance(obj, list):
        return [encode(v) for v in obj]
    if isinstance(obj, slice):
        return {"__slice__": [obj.start, obj.stop, obj.step]}
    raise TypeError(f"cannot encode {type(obj).__name__} to JSON")


def decode(data: Any) -> Any:
    """Inverse of :func:`encode`."""
    if isinstance(data, list):
        return [decode(v) for v in data]
    if not isinstance(data, dict):
        return data
    if "__float__" in data:
        return float(data["__float__"])
    if "__complex__" in data:
        re, im = (decode(v) for v in data["__complex__"])
        return complex(re, im)
    if "__tuple__" in data:
        return tuple(decode(v) for v in data["__tuple__"])
    if "__slice__" in data:
        return slice(*data["__slice__"])
    if "__ndarray__" in data:
        shape = tuple(data["shape"])
        real = np.array(_floats(decode(data["__ndarray__"])), dtype=float
                        if data["dtype"].startswith(("float", "complex")) else data["dtype"])
        if "imag" in data:
            real = real + 1j * np.array(_floats(decode(data["imag"])), dtype=float)
        return real.reshape(shape).astype(data["dtype"])
    if "__type__" in data:
        cls = _REGISTRY.get(data["__type__"])
        if cls is None:
            raise SynthesisInputError(
                f"__type__: expected one of {sorted(_REGISTRY)}, got {data['__type__']!r}",
                field="__type__", expected=sorted(_REGISTRY), got=data["__type__"])
        kw = {k: decode(v) for k, v in data.items() if k != "__type__"}
        return cls(**kw)
    return {k: decode(v) for k, v in data.items()}


def _floats(x):
    if isinstance(x, list):
        return [_floats(v) for v in x]
    return float(x)


def package_versions() -> dict[str, str]:
    """Versions of the numerical stack, for reports."""
    import importlib.metadata as md
    out = {}
    for pkg in ("pssynth", "numpy", "scipy", "cvxpy", "clarabel", "scs", "control",
                "slycot"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            continue
    return out


# ----------------------------------------------------------------------------- result

@_register
@dataclass(frozen=True, eq=False)
class SynthesisResult:
    """The report of one synthesis run.

    Parameters
    ----------
    algorithm : str
        e.g. ``"hinf_state_feedback (Lemma 4.2)"``.
    controller : StateSpaceController or DecentralizedController or None
        The designed controller (None only for a failed run).
    gamma : float or None
        The performance level claimed by the synthesis (H-inf or H2 bound).
    bounds : dict
        Other bounds (e.g. ``{"gamma_lower": ..., "xi": [...]}``).
    solver : dict
        ``name``, ``version``, ``status``, ``tolerances`` (and possibly ``iterations``).
    iterations : tuple of dict
        One entry per outer iteration (sequential algorithms) or per solve.
    timings : dict
        Seconds; at least ``compile_s`` and ``solve_s`` (separately), ``total_s``.
    certificate : Certificate or None
        The independent a-posteriori check.
    settings : dict
        The options the run was called with.
    versions : dict
        Package versions (:func:`package_versions`).
    variables : dict
        Named numeric by-products (e.g. Lyapunov matrices X, Y, P) for warm starts.
    success : bool
        True only if the solver succeeded AND the certificate passed.
    message : str
        One line: what happened.
    """

    algorithm: str
    controller: Any = None
    gamma: float | None = None
    bounds: dict = field(default_factory=dict)
    solver: dict = field(default_factory=dict)
    iterations: tuple = ()
    timings: dict = field(default_factory=dict)
    certificate: Certificate | None = None
    settings: dict = field(default_factory=dict)
    versions: dict = field(default_factory=dict)
    variables: dict = field(default_factory=dict)
    success: bool = False
    message: str = ""

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        _REGISTRY[cls.__name__] = cls

    def __post_init__(self):
        object.__setattr__(self, "iterations", tuple(dict(d) for d in self.iterations))
        for k in ("bounds", "solver", "timings", "settings", "versions", "variables"):
            object.__setattr__(self, k, dict(getattr(self, k)))
        if self.gamma is not None:
            object.__setattr__(self, "gamma", float(self.gamma))
        # a design whose certificate failed is never a success
        if self.certificate is not None and not self.certificate.certified:
            object.__setattr__(self, "success", False)
        else:
            object.__setattr__(self, "success", bool(self.success))

    @property
    def certified(self) -> bool:
        """True if a certificate exists and passed."""
        return self.certificate is not None and self.certificate.certified

    def to_json(self, *, indent: int | None = 1) -> str:
        """Serialise to a JSON string (arrays as nested lists, complex handled)."""
        return json.dumps(encode(self), indent=indent, allow_nan=False)

    @classmethod
    def from_json(cls, text: str) -> "SynthesisResult":
        """Rebuild a result (of the registered subclass it was saved as)."""
        obj = decode(json.loads(text))
        if not isinstance(obj, SynthesisResult):
            raise SynthesisInputError("text: expected a serialised SynthesisResult",
                                      field="text", expected="SynthesisResult",
                                      got=type(obj).__name__)
        return obj

    def save(self, path) -> None:
        """Write JSON atomically (temporary file in the same folder, then rename; see
        :func:`pssynth.fileio.atomic_write_text`)."""
        from pssynth.fileio import atomic_write_text

        atomic_write_text(os.fspath(path), self.to_json(), what="synthesis result")

    @classmethod
    def load(cls, path) -> "SynthesisResult":
        """Read a result written by :meth:`save`."""
        with open(path, encoding="utf-8") as fh:
            return cls.from_json(fh.read())
