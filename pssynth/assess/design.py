"""Design files: the PSS controllers of a design, its certificate, settings and versions.

A design file is JSON (format ``pssynth-design``, version 1)::

    {
      "format": "pssynth-design", "version": 1,
      "method": "static", "case": "two-area",
      "case_identity": {"name": "two-area", "sha256": "49f2ec8e..."},
      "controllers": {"G1": {"tw_s": 1.4, "A": [[...]], "B": [[...]], "C": [[...]],
                             "D": [[...]], "vs_min": -0.1, "vs_max": 0.1}, ...},
      "parameters": {"G1": {"K": 0.65, "T1_s": 0.154, "T2_s": 0.033}, ...},
      "certificate": {"certified": true, "spectral_abscissa": ..., "min_damping": ...,
                      "xi": [...], "lmi_min_eigs": {...}, ...},
      "settings": {...}, "log": [...], "timings": {...}, "versions": {...}
    }

Each controller is the PSS slot's content (washout Tw, then (A, B, C, D) from the
washout output to VS); it simulates and linearises unchanged. Files are written
atomically and validated on load: a malformed file raises :class:`DesignFileError`.

``case_identity`` is the case the design was made on: its name and the SHA-256 of its
data (:func:`pssynth.powersys.casefile.case_data_sha256`; the operating point's variants
that the CLI's ``--load-share``/``--outage`` make are not part of it).
:meth:`Design.check_case` refuses the design on a case whose data differ, unless forced;
a file without ``case_identity`` (written before it was recorded) is accepted with a
warning.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from pssynth.errors import CaseDataError
from pssynth.powersys.casefile import atomic_write_text, parse_structured, read_text_limited
from pssynth.powersys.models.pss import PssController

FORMAT = "pssynth-design"
VERSION = 1


class DesignFileError(CaseDataError):
    """A design file that cannot be read or is not valid (bad input: CLI exit 2)."""


class DesignCaseMismatchError(DesignFileError):
    """A design file used on a case other than the one it was designed on (another case,
    or the same case with changed data); bad input: CLI exit 2."""


def package_versions() -> dict[str, str]:
    """Versions of pssynth and of the numerical libraries behind a result."""
    out = {}
    for pkg in ("pssynth", "numpy", "scipy", "cvxpy", "clarabel", "control", "slycot"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            continue
    return out


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, complex):
        return {"re": obj.real, "im": obj.imag}
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    return obj


def _float(v: Any) -> float:
    if isinstance(v, str) and v in ("inf", "-inf", "nan"):
        return float(v)
    return float(v)


def controller_to_dict(k: PssController) -> dict[str, Any]:
    return {"tw_s": k.tw_s, "A": np.asarray(k.A).tolist(), "B": np.asarray(k.B).tolist(),
            "C": np.asarray(k.C).tolist(), "D": np.atleast_2d(k.D).tolist(),
            "vs_min": _jsonable(k.vs_min), "vs_max": _jsonable(k.vs_max)}


#: Washout time constants accepted in a design file (s).
TW_RANGE_S = (1e-3, 1e4)
#: Largest magnitude of an entry of a controller's A, B, C.
MAX_MATRIX_ENTRY = 1e8
#: Largest magnitude of a controller's feedthrough D (pu VS per pu speed).
MAX_GAIN = 1e4


def _check_plausible(k: PssController, where: str) -> None:
    """Refuse numbers no PSS has: they would give meaningless modes and simulations."""
    lo, hi = TW_RANGE_S
    if not lo <= k.tw_s <= hi:
        raise DesignFileError(f"{where}.tw_s: expected a washout time constant in "
                              f"[{lo:g}, {hi:g}] s, got {k.tw_s!r}; check the design file",
                              field=f"{where}.tw_s", value=k.tw_s)
    for name, limit in (("A", MAX_MATRIX_ENTRY), ("B", MAX_MATRIX_ENTRY),
                        ("C", MAX_MATRIX_ENTRY), ("D", MAX_GAIN)):
        m = np.asarray(getattr(k, name), dtype=float)
        if m.size and float(np.max(np.abs(m))) > limit:
            raise DesignFileError(f"{where}.{name}: expected entries of magnitude at most "
                                  f"{limit:g}, got {float(np.max(np.abs(m))):g}; check the "
                                  "design file", field=f"{where}.{name}",
                                  value=float(np.max(np.abs(m))))


def controller_from_dict(d: Any, where: str) -> PssController:
    if not isinstance(d, Mapping):
        raise DesignFileError(f"{where}: expected an object with tw_s, A, B, C, D",
                              field=where, value=d)
    missing = [k for k in ("tw_s", "A", "B", "C", "D") if k not in d]
    if missing:
        raise DesignFileError(f"{where}: missing {missing}", field=where, value=None)
    try:
        n = len(d["A"])
        A = np.array(d["A"], dtype=float).reshape(n, n) if n else np.zeros((0, 0))
        B = np.array(d["B"], dtype=float).reshape(n, 1) if n else np.zeros((0, 1))
        C = np.array(d["C"], dtype=float).reshape(1, n) if n else np.zeros((1, 0))
        D = np.array(d["D"], dtype=float).reshape(1, 1)
        k = PssController(tw_s=float(d["tw_s"]), A=A, B=B, C=C, D=D,
                          vs_min=_float(d.get("vs_min", "-inf")),
                          vs_max=_float(d.get("vs_max", "inf")))
        _check_plausible(k, where)
        return k
    except DesignFileError:
        raise
    except CaseDataError as exc:
        raise DesignFileError(f"{where}: {exc}", field=where, value=None) from None
    except (TypeError, ValueError) as exc:
        raise DesignFileError(f"{where}: invalid controller matrices ({exc}); expected "
                              "A (n×n), B (n×1), C (1×n), D (1×1)", field=where,
                              value=None) from None


@dataclass(frozen=True)
class Design:
    """A PSS design for a case: controllers per generator and the record behind them.

    Parameters
    ----------
    method : str
        ``static``, ``dynamic``, ``h2hinf``, ``homotopy``, ``nbo``, ``conventional``,
        ``none``.
    case : str
        Name of the case it was designed on.
    controllers : Mapping[str, PssController]
        The PSS slot content per generator.
    parameters : Mapping[str, dict]
        Human-readable parameters per generator (gains, time constants), as in the
        dissertation's tables.
    certificate : dict
        The independent check (see the synthesis results).
    settings, log, timings, versions : dict / list
        What produced it.
    label : str
        A display name (default: the method).
    case_identity : Mapping[str, str] or None
        ``{"name", "sha256"}`` of the case the design was made on
        (:func:`pssynth.powersys.casefile.case_identity`); None for a design file
        written before it was recorded.
    """

    method: str
    case: str
    controllers: Mapping[str, PssController]
    parameters: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    certificate: Mapping[str, Any] = field(default_factory=dict)
    settings: Mapping[str, Any] = field(default_factory=dict)
    log: tuple[Mapping[str, Any], ...] = ()
    timings: Mapping[str, float] = field(default_factory=dict)
    versions: Mapping[str, str] = field(default_factory=package_versions)
    label: str = ""
    case_identity: Mapping[str, str] | None = None

    @property
    def name(self) -> str:
        return self.label or self.method

    @property
    def certified(self) -> bool | None:
        c = self.certificate.get("certified") if self.certificate else None
        return None if c is None else bool(c)

    def to_dict(self) -> dict[str, Any]:
        return {"format": FORMAT, "version": VERSION, "method": self.method,
                "label": self.label, "case": self.case,
                "controllers": {g: controller_to_dict(k) for g, k in self.controllers.items()},
                "parameters": _jsonable(dict(self.parameters)),
                "certificate": _jsonable(dict(self.certificate)),
                "settings": _jsonable(dict(self.settings)), "log": _jsonable(list(self.log)),
                "timings": _jsonable(dict(self.timings)),
                "versions": dict(self.versions),
                **({"case_identity": dict(self.case_identity)}
                   if self.case_identity is not None else {})}

    def save(self, path: str | os.PathLike) -> Path:
        """Write the design as JSON, atomically (temporary file, then rename)."""
        p = Path(path)
        atomic_write_text(p, json.dumps(self.to_dict(), indent=2) + "\n")
        return p

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "design") -> "Design":
        if not isinstance(data, Mapping):
            raise DesignFileError(f"{source}: expected a JSON object", field="design",
                                  value=None)
        if data.get("format") != FORMAT:
            raise DesignFileError(f"{source}: format: expected {FORMAT!r}, got "
                                  f"{data.get('format')!r}", field="format",
                                  value=data.get("format"))
        if data.get("version") != VERSION:
            raise DesignFileError(f"{source}: version: this pssynth reads design version "
                                  f"{VERSION}, got {data.get('version')!r}", field="version",
                                  value=data.get("version"))
        ctrl = data.get("controllers")
        if not isinstance(ctrl, Mapping):
            raise DesignFileError(f"{source}: controllers: expected an object "
                                  "{generator: controller}", field="controllers", value=ctrl)
        for key in ("method", "case"):
            if not isinstance(data.get(key), str):
                raise DesignFileError(f"{source}: {key}: expected text, got "
                                      f"{data.get(key)!r}", field=key, value=data.get(key))
        controllers = {str(g): controller_from_dict(k, f"{source}: controllers.{g}")
                       for g, k in ctrl.items()}
        for key in ("parameters", "certificate", "settings", "timings", "versions"):
            if key in data and not isinstance(data[key], Mapping):
                raise DesignFileError(f"{source}: {key}: expected an object", field=key,
                                      value=data[key])
        if "log" in data and not isinstance(data["log"], list):
            raise DesignFileError(f"{source}: log: expected a list", field="log",
                                  value=data["log"])
        ident = data.get("case_identity")
        if ident is not None:
            sha = ident.get("sha256") if isinstance(ident, Mapping) else None
            if not (isinstance(ident, Mapping) and isinstance(ident.get("name"), str)
                    and isinstance(sha, str) and len(sha) == 64
                    and all(ch in "0123456789abcdef" for ch in sha)):
                raise DesignFileError(f"{source}: case_identity: expected an object with "
                                      "the case's name and the sha256 of its data (64 hex "
                                      f"digits), got {ident!r:.80}", field="case_identity",
                                      value=ident)
            ident = {"name": ident["name"], "sha256": sha}
        return cls(method=data["method"], case=data["case"], controllers=controllers,
                   parameters=dict(data.get("parameters", {})),
                   certificate=dict(data.get("certificate", {})),
                   settings=dict(data.get("settings", {})), log=tuple(data.get("log", [])),
                   timings=dict(data.get("timings", {})),
                   versions=dict(data.get("versions", {})), label=str(data.get("label", "")),
                   case_identity=ident)

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Design":
        """Read and validate a design file.

        Raises
        ------
        DesignFileError
            Unreadable, larger than the size limit, not JSON, nested deeper than the
            nesting limit, or invalid content; one line naming the file.
        """
        p = Path(path)
        text = read_text_limited(p, "design file", error=DesignFileError)
        data = parse_structured(text, str(p), fmt="json", what="design file",
                                error=DesignFileError)
        return cls.from_dict(data, source=str(p))

    def check_generators(self, generator_names) -> None:
        """Raise if the design names a generator the case does not have."""
        unknown = sorted(set(self.controllers) - set(generator_names))
        if unknown:
            raise DesignFileError(f"design {self.name!r} has controllers for {unknown}, which "
                                  f"the case does not have (generators: "
                                  f"{sorted(generator_names)})", field="controllers",
                                  value=unknown)

    def with_case_identity(self, case) -> "Design":
        """This design recording ``case`` as the case it was made on.

        Parameters
        ----------
        case : Case
            The case as read (before operating-point variants).

        Returns
        -------
        Design
            A copy with ``case_identity`` set (see
            :func:`pssynth.powersys.casefile.case_identity`).
        """
        from dataclasses import replace

        from pssynth.powersys.casefile import case_identity

        return replace(self, case_identity=case_identity(case))

    def check_case(self, case, *, force: bool = False, source: str = "design",
                   hint: str = "pass force=True to use it anyway") -> str | None:
        """Check that ``case`` is the case this design was made on.

        Parameters
        ----------
        case : Case
            The case the design is about to be used on (as read, before operating-point
            variants such as a load share or an outage).
        force : bool
            Use the design on another case all the same (a warning is returned).
        source : str
            The design file's name, for the messages.
        hint : str
            How to force it, for the message of the refusal.

        Returns
        -------
        str or None
            A warning to show (the design records no identity, or it was forced onto
            another case), else None.

        Raises
        ------
        DesignCaseMismatchError
            The case's data hash differs from the one the design records, and not
            ``force``; one line naming both cases and their hashes.
        """
        from pssynth.powersys.casefile import case_data_sha256

        given = case_data_sha256(case)
        ident = self.case_identity
        if ident is None:
            return (f"{source}: the design file records no case identity (written by an "
                    f"older pssynth; it names case {self.case!r}), so it cannot be checked "
                    f"against case {case.name!r}; redesign to record it")
        if ident["sha256"] == given:
            return None
        what = (f"design made for case {ident['name']!r} (data sha256 "
                f"{ident['sha256'][:12]}), given case {case.name!r} (data sha256 "
                f"{given[:12]})" + (": the same name with other data (the case file "
                                    "changed, or another load model)"
                                    if ident["name"] == case.name else ""))
        if force:
            return f"{source}: {what}; used all the same (forced)"
        raise DesignCaseMismatchError(f"{source}: {what}; use a design made on this case "
                                      f"(pssynth design), or {hint}",
                                      field="case_identity", value=ident["sha256"])
