"""The case data model: buses, branches, generators with their controls, loads, shunts.

A :class:`Case` is frozen and validated when it is built; every reference (a bus
number, a generator name) is checked, every impedance and base must be positive, the
network must be connected and there must be exactly one slack generator. Values are
stored exactly as given (per unit on the stated base, or physical line data), so that a
case file loads and saves back to the same model; conversion to the system per-unit
base happens once, in :meth:`Case.branch_admittances` and the assembly code.

Conventions
-----------
- ``base_mva`` is the system base; buses have their own ``base_kv``.
- Line data are either per unit on the system base (``r_pu``, ``x_pu``, ``b_pu``:
  totals for the whole line) or physical (``length_km`` with ``r_ohm_per_km``,
  ``x_ohm_per_km``, ``c_uf_per_km`` or ``b_pu_per_km`` style per-kilometre per unit
  values ``r_pu_per_km``, ``x_pu_per_km``, ``b_pu_per_km``).
- Transformer impedances are per unit on the transformer's own ``mva_base``; the tap is
  on the ``from_bus`` side (``tap_ratio`` = off-nominal ratio, ``shift_deg`` phase shift).
- Generator machine data are per unit on the generator's ``mva_base``.
- Loads are specified by their power at the power-flow voltage; ZIP shares say how
  that power varies with voltage in the dynamics (constant power in the power flow).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, Mapping

from pssynth.errors import CaseDataError
from pssynth.powersys.schema import DEVICE_FAMILIES

FORMAT_NAME = "pssynth-case"
FORMAT_VERSION = 1


#: Largest system MVA base accepted: beyond it the per-unit values lose their precision.
MAX_BASE_MVA = 1e6
#: Nominal frequencies accepted (Hz).
F_HZ_RANGE = (1.0, 1000.0)


def _finite(value: Any, field_name: str, *, sign: str = "any") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CaseDataError(
            f"{field_name}: expected a number, got {value!r} ({type(value).__name__})",
            field=field_name, value=value)
    v = float(value)
    if not math.isfinite(v):
        raise CaseDataError(f"{field_name}: expected a finite number, got {value!r}",
                            field=field_name, value=value)
    if sign == "positive" and v <= 0.0:
        raise CaseDataError(f"{field_name}: expected a positive value, got {value!r}",
                            field=field_name, value=value)
    if sign == "nonnegative" and v < 0.0:
        raise CaseDataError(f"{field_name}: expected a value >= 0, got {value!r}",
                            field=field_name, value=value)
    return v


def _name(value: Any, field_name: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise CaseDataError(f"{field_name}: expected a non-empty name, got {value!r}",
                            field=field_name, value=value)
    return value


def _int(value: Any, field_name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise CaseDataError(f"{field_name}: expected an integer, got {value!r}",
                            field=field_name, value=value)
    return int(value)


def _bool(value: Any, field_name: str) -> bool:
    if not isinstance(value, bool):
        raise CaseDataError(f"{field_name}: expected true or false, got {value!r}",
                            field=field_name, value=value)
    return value


@dataclass(frozen=True)
class Device:
    """A dynamic device: a model name and its parameters (see :mod:`schema`).

    Parameters
    ----------
    family : {"machine", "exciter", "governor", "pss"}
        Device family.
    model : str
        Model name within the family, e.g. ``"fifth_order"``, ``"dc1a"``.
    params : Mapping[str, float]
        Parameters as given; defaults of the schema fill the rest in :attr:`values`.
    label : str
        Where the device sits, for error messages (e.g. ``"generator[G1].exciter"``).
    """

    family: str
    model: str
    params: Mapping[str, float]
    label: str = field(default="", compare=False, repr=False)

    def __post_init__(self) -> None:
        where = self.label or self.family
        models = DEVICE_FAMILIES.get(self.family)
        if models is None:
            raise CaseDataError(f"{where}: unknown device family {self.family!r}",
                                field=where, value=self.family)
        if self.model not in models:
            raise CaseDataError(
                f"{where}.model: unknown {self.family} model {self.model!r}; "
                f"expected one of {sorted(models)}", field=f"{where}.model", value=self.model)
        schema = {p.name: p for p in models[self.model]}
        if not isinstance(self.params, Mapping):
            raise CaseDataError(f"{where}: expected a table of parameters, got "
                                f"{type(self.params).__name__}", field=where, value=self.params)
        clean: dict[str, float] = {}
        for key, value in self.params.items():
            if key not in schema:
                raise CaseDataError(
                    f"{where}.{key}: unknown parameter (or unit) for {self.family} model "
                    f"{self.model!r}; expected one of {sorted(schema)}",
                    field=f"{where}.{key}", value=value)
            clean[key] = _finite(value, f"{where}.{key}", sign=schema[key].sign)
        for p in schema.values():
            if p.default is None and p.name not in clean:
                raise CaseDataError(
                    f"{where}.{p.name}: required parameter missing ({p.doc})",
                    field=f"{where}.{p.name}", value=None)
        object.__setattr__(self, "params", MappingProxyType(dict(clean)))
        if self.family == "machine" and self.model == "fifth_order":
            self._check_fifth_order(where)
        if self.family == "exciter" and self.model == "dc1a":
            if clean["vr_max_pu"] <= clean["vr_min_pu"]:
                raise CaseDataError(f"{where}.vr_max_pu: must exceed vr_min_pu, got "
                                    f"{clean['vr_max_pu']} <= {clean['vr_min_pu']}",
                                    field=f"{where}.vr_max_pu", value=clean["vr_max_pu"])

    def _check_fifth_order(self, where: str) -> None:
        v = self.values
        for oc, sc in (("td0_p_s", "td_p_s"), ("td0_pp_s", "td_pp_s"), ("tq0_pp_s", "tq_pp_s")):
            if v[oc] <= 0.0 and v[sc] <= 0.0:
                raise CaseDataError(
                    f"{where}.{oc}: give the open-circuit ({oc}) or short-circuit ({sc}) "
                    "time constant; both are missing or zero", field=f"{where}.{oc}", value=None)
        if not (v["xd"] > v["xd_p"] > v["xd_pp"] > 0):
            raise CaseDataError(f"{where}.xd_p: expected xd > xd_p > xd_pp > 0, got "
                                f"{v['xd']}, {v['xd_p']}, {v['xd_pp']}",
                                field=f"{where}.xd_p", value=v["xd_p"])
        if not v["xq"] > v["xq_pp"]:
            raise CaseDataError(f"{where}.xq_pp: expected xq > xq_pp, got {v['xq']}, "
                                f"{v['xq_pp']}", field=f"{where}.xq_pp", value=v["xq_pp"])

    def __reduce__(self):
        # MappingProxyType does not pickle; rebuild (and re-validate) from a plain dict,
        # so that cases travel to worker processes and Dask workers.
        return (Device, (self.family, self.model, dict(self.params), self.label))

    @property
    def values(self) -> dict[str, float]:
        """All parameters, the schema's defaults filled in."""
        out = {p.name: p.default for p in DEVICE_FAMILIES[self.family][self.model]
               if p.default is not None}
        out.update(self.params)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"model": self.model, **dict(self.params)}


@dataclass(frozen=True)
class Bus:
    """A bus. ``v_pu``/``va_deg`` are the power-flow start (and the slack angle)."""

    number: int
    name: str
    base_kv: float
    area: str = ""
    v_pu: float = 1.0
    va_deg: float = 0.0

    def __post_init__(self) -> None:
        w = f"bus[{self.number!r}]"
        _int(self.number, f"{w}.number")
        if self.number <= 0:
            raise CaseDataError(f"{w}.number: expected a positive bus number",
                                field=f"{w}.number", value=self.number)
        _name(self.name, f"{w}.name")
        _finite(self.base_kv, f"{w}.base_kv", sign="positive")
        if not isinstance(self.area, str):
            raise CaseDataError(f"{w}.area: expected a name, got {self.area!r}",
                                field=f"{w}.area", value=self.area)
        _finite(self.v_pu, f"{w}.v_pu", sign="positive")
        _finite(self.va_deg, f"{w}.va_deg")


_LINE_PU = ("r_pu", "x_pu", "b_pu")
_LINE_OHM = ("r_ohm_per_km", "x_ohm_per_km", "c_uf_per_km")
_LINE_PU_KM = ("r_pu_per_km", "x_pu_per_km", "b_pu_per_km")


@dataclass(frozen=True)
class Line:
    """A π-model line; see the module notes for the three ways to give its data."""

    name: str
    from_bus: int
    to_bus: int
    r_pu: float | None = None
    x_pu: float | None = None
    b_pu: float | None = None
    length_km: float | None = None
    r_ohm_per_km: float | None = None
    x_ohm_per_km: float | None = None
    c_uf_per_km: float | None = None
    r_pu_per_km: float | None = None
    x_pu_per_km: float | None = None
    b_pu_per_km: float | None = None
    in_service: bool = True

    def __post_init__(self) -> None:
        w = f"line[{self.name!r}]"
        _name(self.name, f"{w}.name")
        _int(self.from_bus, f"{w}.from_bus")
        _int(self.to_bus, f"{w}.to_bus")
        _bool(self.in_service, f"{w}.in_service")
        if self.from_bus == self.to_bus:
            raise CaseDataError(f"{w}.to_bus: a line must join two different buses, got "
                                f"{self.from_bus} to {self.to_bus}", field=f"{w}.to_bus",
                                value=self.to_bus)
        given = {k for k in _LINE_PU + _LINE_OHM + _LINE_PU_KM if getattr(self, k) is not None}
        sets = [s for s in (_LINE_PU, _LINE_OHM, _LINE_PU_KM) if given & set(s)]
        if len(sets) != 1:
            raise CaseDataError(
                f"{w}: give exactly one of (r_pu, x_pu, b_pu), (length_km, r_ohm_per_km, "
                f"x_ohm_per_km, c_uf_per_km) or (length_km, r_pu_per_km, x_pu_per_km, "
                f"b_pu_per_km); got {sorted(given) or 'none'}", field=w, value=sorted(given))
        chosen = sets[0]
        for k in chosen:
            if getattr(self, k) is None:
                raise CaseDataError(f"{w}.{k}: required with {sorted(given)}",
                                    field=f"{w}.{k}", value=None)
        _finite(getattr(self, chosen[0]), f"{w}.{chosen[0]}", sign="nonnegative")
        _finite(getattr(self, chosen[1]), f"{w}.{chosen[1]}", sign="positive")
        _finite(getattr(self, chosen[2]), f"{w}.{chosen[2]}", sign="nonnegative")
        if chosen is _LINE_PU:
            if self.length_km is not None:
                _finite(self.length_km, f"{w}.length_km", sign="positive")
        else:
            if self.length_km is None:
                raise CaseDataError(f"{w}.length_km: required with per-km data",
                                    field=f"{w}.length_km", value=None)
            _finite(self.length_km, f"{w}.length_km", sign="positive")

    def series_shunt_pu(self, base_mva: float, base_kv: float, f_hz: float
                        ) -> tuple[complex, float]:
        """Series impedance and total shunt susceptance in pu on the system base."""
        if self.r_pu is not None:
            return complex(self.r_pu, self.x_pu), float(self.b_pu)
        L = self.length_km
        if self.r_pu_per_km is not None:
            return complex(self.r_pu_per_km * L, self.x_pu_per_km * L), self.b_pu_per_km * L
        z_base = base_kv ** 2 / base_mva
        z = complex(self.r_ohm_per_km, self.x_ohm_per_km) * L / z_base
        b = 2 * math.pi * f_hz * self.c_uf_per_km * 1e-6 * L * z_base
        return z, b


@dataclass(frozen=True)
class Transformer:
    """A two-winding transformer; impedance on its own ``mva_base``, tap on ``from_bus``."""

    name: str
    from_bus: int
    to_bus: int
    r_pu: float
    x_pu: float
    mva_base: float
    tap_ratio: float = 1.0
    shift_deg: float = 0.0
    in_service: bool = True

    def __post_init__(self) -> None:
        w = f"transformer[{self.name!r}]"
        _name(self.name, f"{w}.name")
        _int(self.from_bus, f"{w}.from_bus")
        _int(self.to_bus, f"{w}.to_bus")
        _bool(self.in_service, f"{w}.in_service")
        if self.from_bus == self.to_bus:
            raise CaseDataError(f"{w}.to_bus: must differ from from_bus ({self.from_bus})",
                                field=f"{w}.to_bus", value=self.to_bus)
        _finite(self.r_pu, f"{w}.r_pu", sign="nonnegative")
        _finite(self.x_pu, f"{w}.x_pu", sign="positive")
        _finite(self.mva_base, f"{w}.mva_base", sign="positive")
        _finite(self.tap_ratio, f"{w}.tap_ratio", sign="positive")
        _finite(self.shift_deg, f"{w}.shift_deg")

    def series_pu(self, base_mva: float) -> complex:
        """Series impedance in pu on the system base."""
        return complex(self.r_pu, self.x_pu) * base_mva / self.mva_base


@dataclass(frozen=True)
class Generator:
    """A generator with its machine and its controls.

    ``p_mw`` is the dispatch (ignored for the slack, which takes the balance);
    ``v_set_pu`` the terminal voltage set point; ``q_min_mvar``/``q_max_mvar`` optional
    reactive limits for the power flow. The devices are on ``mva_base``.
    """

    name: str
    bus: int
    mva_base: float
    p_mw: float
    v_set_pu: float
    machine: Device
    exciter: Device
    governor: Device
    pss: Device
    slack: bool = False
    q_min_mvar: float | None = None
    q_max_mvar: float | None = None
    in_service: bool = True

    def __post_init__(self) -> None:
        w = f"generator[{self.name!r}]"
        _name(self.name, f"{w}.name")
        _int(self.bus, f"{w}.bus")
        _finite(self.mva_base, f"{w}.mva_base", sign="positive")
        _finite(self.p_mw, f"{w}.p_mw")
        _finite(self.v_set_pu, f"{w}.v_set_pu", sign="positive")
        _bool(self.slack, f"{w}.slack")
        _bool(self.in_service, f"{w}.in_service")
        for dev, fam in ((self.machine, "machine"), (self.exciter, "exciter"),
                         (self.governor, "governor"), (self.pss, "pss")):
            if not isinstance(dev, Device) or dev.family != fam:
                raise CaseDataError(f"{w}.{fam}: expected a {fam} device, got {dev!r}",
                                    field=f"{w}.{fam}", value=dev)
        for lim in ("q_min_mvar", "q_max_mvar"):
            if getattr(self, lim) is not None:
                _finite(getattr(self, lim), f"{w}.{lim}")
        if (self.q_min_mvar is not None and self.q_max_mvar is not None
                and self.q_min_mvar > self.q_max_mvar):
            raise CaseDataError(f"{w}.q_min_mvar: exceeds q_max_mvar ({self.q_min_mvar} > "
                                f"{self.q_max_mvar})", field=f"{w}.q_min_mvar",
                                value=self.q_min_mvar)


@dataclass(frozen=True)
class Load:
    """A load: power at the power-flow voltage, and its voltage dependence (ZIP shares).

    P(V) = P0·(p_z·(V/V0)² + p_i·(V/V0) + p_p), and likewise for Q; the constant-power
    share is converted to constant impedance below ``v_threshold_pu`` in the dynamics.
    Default: constant impedance.
    """

    name: str
    bus: int
    p_mw: float
    q_mvar: float
    p_z: float = 1.0
    p_i: float = 0.0
    p_p: float = 0.0
    q_z: float = 1.0
    q_i: float = 0.0
    q_p: float = 0.0
    v_threshold_pu: float = 0.7
    in_service: bool = True

    def __post_init__(self) -> None:
        w = f"load[{self.name!r}]"
        _name(self.name, f"{w}.name")
        _int(self.bus, f"{w}.bus")
        _finite(self.p_mw, f"{w}.p_mw")
        _finite(self.q_mvar, f"{w}.q_mvar")
        _bool(self.in_service, f"{w}.in_service")
        for k in ("p_z", "p_i", "p_p", "q_z", "q_i", "q_p"):
            _finite(getattr(self, k), f"{w}.{k}", sign="nonnegative")
        for axis in ("p", "q"):
            s = sum(getattr(self, f"{axis}_{c}") for c in "zip")
            if abs(s - 1.0) > 1e-9:
                raise CaseDataError(f"{w}.{axis}_z: the {axis.upper()} shares z+i+p must sum "
                                    f"to 1, got {s:g}", field=f"{w}.{axis}_z", value=s)
        _finite(self.v_threshold_pu, f"{w}.v_threshold_pu", sign="positive")


#: Named load models of the dynamics: (constant-power, constant-current,
#: constant-impedance) shares, the same for P and Q.
LOAD_MODELS: Mapping[str, tuple[float, float, float]] = MappingProxyType({
    "power": (1.0, 0.0, 0.0), "current": (0.0, 1.0, 0.0), "impedance": (0.0, 0.0, 1.0)})


@dataclass(frozen=True)
class LoadModel:
    """The voltage dependence given to every load in the dynamics.

    Parameters
    ----------
    p, q : (float, float, float)
        Constant-power, constant-current and constant-impedance shares of P and of Q
        (nonnegative, each triple summing to 1), as PSS/E's CONL activity and ANDES's
        ``PQ.config`` (``p2p, p2i, p2z``; ``q2q, q2i, q2z``) give them.

    Notes
    -----
    The power flow is not changed: every share refers to the load's power at its
    power-flow voltage (:class:`Load`).
    """

    p: tuple[float, float, float]
    q: tuple[float, float, float]

    def __post_init__(self) -> None:
        for axis in ("p", "q"):
            sh = getattr(self, axis)
            if (not isinstance(sh, tuple) or len(sh) != 3
                    or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                               and math.isfinite(x) and x >= 0.0 for x in sh)
                    or abs(sum(sh) - 1.0) > 1e-9):
                raise CaseDataError(
                    f"load model: {axis}= expected three nonnegative shares "
                    f"(constant power, current, impedance) summing to 1, got {sh!r}",
                    field="load_model", value=sh)

    @property
    def spec(self) -> str:
        """The canonical text: a name of :data:`LOAD_MODELS` where P and Q have one,
        else ``"p=P,I,Z;q=P,I,Z"``."""
        for name, sh in LOAD_MODELS.items():
            if self.p == sh and self.q == sh:
                return name
        return ";".join(f"{a}={','.join(f'{x:g}' for x in getattr(self, a))}"
                        for a in ("p", "q"))

    def apply(self, load: "Load") -> "Load":
        """``load`` with these shares (its power and threshold kept)."""
        (pp, pi, pz), (qp, qi, qz) = self.p, self.q
        return replace(load, p_p=float(pp), p_i=float(pi), p_z=float(pz),
                       q_p=float(qp), q_i=float(qi), q_z=float(qz))


def parse_load_model(text: Any) -> LoadModel:
    """Read a load model: ``power``, ``current``, ``impedance`` or ``p=P,I,Z;q=P,I,Z``.

    Parameters
    ----------
    text : str
        A name of :data:`LOAD_MODELS`, or the PSS/E CONL-style split form with the
        constant-power, constant-current and constant-impedance shares of P and of Q
        (both given; ``;`` or whitespace between them), e.g. ``p=0,0,1;q=0,0,1``.

    Returns
    -------
    LoadModel

    Raises
    ------
    CaseDataError
        Anything else, in one line saying what is expected.
    """
    expect = ("expected power, current, impedance or p=P,I,Z;q=P,I,Z (constant-power, "
              "-current, -impedance shares, e.g. p=0,0,1;q=0,0,1)")
    if not isinstance(text, str):
        raise CaseDataError(f"load model: {expect}, got {text!r}", field="load_model",
                            value=text)
    key = text.strip().lower()
    if key in LOAD_MODELS:
        return LoadModel(LOAD_MODELS[key], LOAD_MODELS[key])
    parts = [s for s in key.replace(";", " ").split() if s]
    shares: dict[str, tuple[float, ...]] = {}
    try:
        for part in parts:
            axis, sep, vals = part.partition("=")
            if not sep or axis not in ("p", "q") or axis in shares:
                raise ValueError
            shares[axis] = tuple(float(v) for v in vals.split(","))
        if set(shares) != {"p", "q"}:
            raise ValueError
    except ValueError:
        raise CaseDataError(f"load model: {expect}, got {text!r}", field="load_model",
                            value=text) from None
    return LoadModel(shares["p"], shares["q"])  # type: ignore[arg-type]


@dataclass(frozen=True)
class Shunt:
    """A constant-admittance shunt; ``b_mvar`` > 0 is a capacitor (values at 1 pu)."""

    name: str
    bus: int
    g_mw: float = 0.0
    b_mvar: float = 0.0
    in_service: bool = True

    def __post_init__(self) -> None:
        w = f"shunt[{self.name!r}]"
        _name(self.name, f"{w}.name")
        _int(self.bus, f"{w}.bus")
        _finite(self.g_mw, f"{w}.g_mw")
        _finite(self.b_mvar, f"{w}.b_mvar")
        _bool(self.in_service, f"{w}.in_service")


@dataclass(frozen=True)
class Study:
    """Study defaults stored with a case: the standard disturbance and sweep.

    Parameters
    ----------
    fault_bus : int or None
        Bus of the standard three-phase fault.
    fault_t_s, fault_duration_s : float
        Fault application time and duration.
    t_end_s : float
        Simulation length of the standard study.
    sweep_loads : tuple of str
        The two loads whose shares the load sweep moves (node 1, node 2).
    tie_circuits : tuple of str
        The branches taken out by "one tie circuit out".
    observed_generator : str
        The generator whose ΔPg the standard plots show.
    notes : str
        Free text: the assumptions behind the case.
    load_scaling : tuple of float
        Envelope: factors of the whole load (and of the non-slack dispatch), see
        :func:`pssynth.cases.with_load_scaling`; empty when the case names none.
    tie_outages : tuple of str
        Envelope: the inter-area ties whose single outages (N−1) belong to the envelope,
        see :func:`pssynth.cases.envelope`.
    pss_units : tuple of str
        Generators with a PSS slot (those with an exciter); empty means all.
    load_model : str or None
        The load model of the dynamics for every load (see :func:`parse_load_model`);
        a case file that gives it has its loads' ZIP shares set from it when it is read
        (:func:`pssynth.cases.with_load_model`). None: each load keeps its own shares.
    """

    fault_bus: int | None = None
    fault_t_s: float = 1.0
    fault_duration_s: float = 0.15
    t_end_s: float = 30.0
    sweep_loads: tuple[str, ...] = ()
    tie_circuits: tuple[str, ...] = ()
    observed_generator: str = ""
    notes: str = ""
    load_scaling: tuple[float, ...] = ()
    tie_outages: tuple[str, ...] = ()
    pss_units: tuple[str, ...] = ()
    load_model: str | None = None

    def __post_init__(self) -> None:
        if self.load_model is not None:
            try:
                parse_load_model(self.load_model)
            except CaseDataError as exc:
                raise CaseDataError(f"study.load_model: {exc}", field="study.load_model",
                                    value=self.load_model) from None
        if self.fault_bus is not None:
            _int(self.fault_bus, "study.fault_bus")
        _finite(self.fault_t_s, "study.fault_t_s", sign="nonnegative")
        _finite(self.fault_duration_s, "study.fault_duration_s", sign="positive")
        _finite(self.t_end_s, "study.t_end_s", sign="positive")
        for key in ("observed_generator", "notes"):
            if not isinstance(getattr(self, key), str):
                raise CaseDataError(f"study.{key}: expected text, got {getattr(self, key)!r}",
                                    field=f"study.{key}", value=getattr(self, key))
        if not isinstance(self.load_scaling, tuple) or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and x > 0
                for x in self.load_scaling):
            raise CaseDataError(f"study.load_scaling: expected a list of positive factors, "
                                f"got {self.load_scaling!r}", field="study.load_scaling",
                                value=self.load_scaling)
        for key in ("sweep_loads", "tie_circuits", "tie_outages", "pss_units"):
            val = getattr(self, key)
            if not isinstance(val, tuple) or not all(isinstance(x, str) for x in val):
                raise CaseDataError(f"study.{key}: expected a list of names, got {val!r}",
                                    field=f"study.{key}", value=val)


#: Smallest series impedance of a branch (pu on the system base): 100 times below the
#: 1e-4 pu below which PSS/E treats a branch as a zero-impedance jumper. A smaller one
#: makes the network equations numerically singular.
MIN_BRANCH_Z_PU = 1e-6


def _check_impedance(where: str, z: complex) -> None:
    """Refuse a near-zero (or non-finite) series impedance before it is inverted."""
    mag = abs(z)
    if not (math.isfinite(mag) and mag >= MIN_BRANCH_Z_PU):
        raise CaseDataError(f"{where}: expected a series impedance of at least "
                            f"{MIN_BRANCH_Z_PU:g} pu on the system base, got |z| = {mag:.3g} "
                            "pu (a near-zero impedance makes the network equations "
                            "singular); give the branch its impedance, or merge its two "
                            "buses", field=f"{where}.impedance", value=mag)


@dataclass(frozen=True)
class Case:
    """A validated, frozen power-system case.

    Parameters
    ----------
    name : str
        Case name.
    base_mva : float
        System power base (MVA), in (0, :data:`MAX_BASE_MVA`].
    f_hz : float
        Nominal frequency (Hz), in :data:`F_HZ_RANGE`.
    buses, lines, transformers, generators, loads, shunts : tuple
        The components.
    study : Study
        Defaults of the standard study.
    description : str
        What the case is.
    """

    name: str
    base_mva: float
    f_hz: float
    buses: tuple[Bus, ...]
    lines: tuple[Line, ...] = ()
    transformers: tuple[Transformer, ...] = ()
    generators: tuple[Generator, ...] = ()
    loads: tuple[Load, ...] = ()
    shunts: tuple[Shunt, ...] = ()
    study: Study = field(default_factory=Study)
    description: str = ""

    def __post_init__(self) -> None:
        _name(self.name, "case.name")
        if _finite(self.base_mva, "case.base_mva", sign="positive") > MAX_BASE_MVA:
            raise CaseDataError(f"case.base_mva: expected a system base up to {MAX_BASE_MVA:g} "
                                f"MVA (usually 100), got {self.base_mva!r}; check the units",
                                field="case.base_mva", value=self.base_mva)
        if not F_HZ_RANGE[0] <= _finite(self.f_hz, "case.f_hz", sign="positive") \
                <= F_HZ_RANGE[1]:
            raise CaseDataError(f"case.f_hz: expected a nominal frequency in "
                                f"[{F_HZ_RANGE[0]:g}, {F_HZ_RANGE[1]:g}] Hz (50 or 60), got "
                                f"{self.f_hz!r}", field="case.f_hz", value=self.f_hz)
        for attr, typ in (("buses", Bus), ("lines", Line), ("transformers", Transformer),
                          ("generators", Generator), ("loads", Load), ("shunts", Shunt)):
            items = tuple(getattr(self, attr))
            object.__setattr__(self, attr, items)
            for k, it in enumerate(items):
                if not isinstance(it, typ):
                    raise CaseDataError(f"case.{attr}[{k}]: expected {typ.__name__}, got "
                                        f"{type(it).__name__}", field=f"{attr}[{k}]", value=it)
        if not self.buses:
            raise CaseDataError("case.bus: a case needs at least one bus", field="bus")
        numbers = [b.number for b in self.buses]
        self._unique(numbers, "bus", "number")
        self._unique([b.name for b in self.buses], "bus", "name")
        self._unique([br.name for br in self.lines + self.transformers], "branch", "name")
        self._unique([g.name for g in self.generators], "generator", "name")
        self._unique([ld.name for ld in self.loads], "load", "name")
        self._unique([s.name for s in self.shunts], "shunt", "name")
        known = set(numbers)
        for kind, items, keys in (("line", self.lines, ("from_bus", "to_bus")),
                                  ("transformer", self.transformers, ("from_bus", "to_bus")),
                                  ("generator", self.generators, ("bus",)),
                                  ("load", self.loads, ("bus",)),
                                  ("shunt", self.shunts, ("bus",))):
            for it in items:
                for k in keys:
                    if getattr(it, k) not in known:
                        raise CaseDataError(
                            f"{kind}[{it.name!r}].{k}: unknown bus {getattr(it, k)!r}; "
                            f"known buses are {sorted(known)}",
                            field=f"{kind}[{it.name!r}].{k}", value=getattr(it, k))
        gens = [g for g in self.generators if g.in_service]
        slacks = [g for g in gens if g.slack]
        if len(slacks) != 1:
            raise CaseDataError(
                f"generator.slack: expected exactly one in-service slack generator, found "
                f"{len(slacks)} ({[g.name for g in slacks]}); mark one generator slack = true",
                field="generator.slack", value=[g.name for g in slacks])
        vset: dict[int, float] = {}
        for g in gens:
            if g.bus in vset and abs(vset[g.bus] - g.v_set_pu) > 1e-12:
                raise CaseDataError(f"generator[{g.name!r}].v_set_pu: generators on bus "
                                    f"{g.bus} disagree on the voltage set point",
                                    field=f"generator[{g.name!r}].v_set_pu", value=g.v_set_pu)
            vset[g.bus] = g.v_set_pu
        self.branch_admittances()        # refuses a near-zero impedance before any solve
        self._check_connected()
        st = self.study
        if st.fault_bus is not None and st.fault_bus not in known:
            raise CaseDataError(f"study.fault_bus: unknown bus {st.fault_bus!r}",
                                field="study.fault_bus", value=st.fault_bus)
        for ld in st.sweep_loads:
            if ld not in {x.name for x in self.loads}:
                raise CaseDataError(f"study.sweep_loads: unknown load {ld!r}",
                                    field="study.sweep_loads", value=ld)
        for br in st.tie_circuits:
            if br not in {x.name for x in self.lines + self.transformers}:
                raise CaseDataError(f"study.tie_circuits: unknown branch {br!r}",
                                    field="study.tie_circuits", value=br)
        if st.observed_generator and st.observed_generator not in {g.name for g in
                                                                     self.generators}:
            raise CaseDataError(f"study.observed_generator: unknown generator "
                                f"{st.observed_generator!r}", field="study.observed_generator",
                                value=st.observed_generator)

    @staticmethod
    def _unique(values: list, kind: str, key: str) -> None:
        seen = set()
        for v in values:
            if v in seen:
                raise CaseDataError(f"{kind}.{key}: duplicate {key} {v!r}; every {kind} "
                                    f"needs its own {key}", field=f"{kind}.{key}", value=v)
            seen.add(v)

    def _check_connected(self) -> None:
        import numpy as np
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        idx = self.bus_index
        rows, cols = [], []
        for br in self.lines + self.transformers:
            if br.in_service:
                rows.append(idx[br.from_bus])
                cols.append(idx[br.to_bus])
        n = len(self.buses)
        graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
        ncomp, labels = connected_components(graph, directed=False)
        if ncomp > 1:
            slack_bus = self.slack_generator.bus
            main = labels[idx[slack_bus]]
            isolated = [b.number for b in self.buses if labels[idx[b.number]] != main]
            raise CaseDataError(
                f"network: buses {isolated} are not connected to the slack bus {slack_bus} "
                "through in-service branches; connect them or remove them",
                field="network", value=isolated)

    # ----------------------------------------------------------------- accessors
    @property
    def bus_index(self) -> dict[int, int]:
        """Map bus number → row index in bus-ordered arrays."""
        return {b.number: k for k, b in enumerate(self.buses)}

    @property
    def slack_generator(self) -> Generator:
        return next(g for g in self.generators if g.in_service and g.slack)

    def generator(self, name: str) -> Generator:
        for g in self.generators:
            if g.name == name:
                return g
        raise CaseDataError(f"unknown generator {name!r}; known: "
                            f"{[g.name for g in self.generators]}", field="generator",
                            value=name)

    def bus(self, number: int) -> Bus:
        for b in self.buses:
            if b.number == number:
                return b
        raise CaseDataError(f"unknown bus {number!r}", field="bus", value=number)

    @property
    def branches(self) -> tuple[Line | Transformer, ...]:
        return self.lines + self.transformers

    def branch_admittances(self) -> list[dict[str, Any]]:
        """Two-port admittances of every in-service branch, on the system base.

        Returns
        -------
        list of dict
            ``name``, ``f`` and ``t`` (bus indices), ``yff``, ``yft``, ``ytf``, ``ytt``
            (complex pu), so that [I_f; I_t] = [[yff, yft], [ytf, ytt]] [V_f; V_t].
        """
        import numpy as np

        idx = self.bus_index
        out = []
        for ln in self.lines:
            if not ln.in_service:
                continue
            z, b = ln.series_shunt_pu(self.base_mva, self.bus(ln.from_bus).base_kv, self.f_hz)
            _check_impedance(f"line[{ln.name!r}]", z)
            ys = 1.0 / z
            out.append(dict(name=ln.name, f=idx[ln.from_bus], t=idx[ln.to_bus],
                            yff=ys + 0.5j * b, yft=-ys, ytf=-ys, ytt=ys + 0.5j * b))
        for tr in self.transformers:
            if not tr.in_service:
                continue
            z = tr.series_pu(self.base_mva)
            _check_impedance(f"transformer[{tr.name!r}]", z)
            ys = 1.0 / z
            a = tr.tap_ratio * np.exp(1j * math.radians(tr.shift_deg))
            out.append(dict(name=tr.name, f=idx[tr.from_bus], t=idx[tr.to_bus],
                            yff=ys / (a * np.conj(a)), yft=-ys / np.conj(a),
                            ytf=-ys / a, ytt=ys))
        return out

    def ybus(self):
        """Sparse bus admittance matrix (system base), branches and shunts only.

        Returns
        -------
        scipy.sparse.csr_matrix
            Complex (nbus × nbus).
        """
        import numpy as np
        from scipy.sparse import coo_matrix

        n = len(self.buses)
        rows, cols, vals = [], [], []
        for br in self.branch_admittances():
            f, t = br["f"], br["t"]
            rows += [f, f, t, t]
            cols += [f, t, f, t]
            vals += [br["yff"], br["yft"], br["ytf"], br["ytt"]]
        idx = self.bus_index
        for sh in self.shunts:
            if sh.in_service:
                k = idx[sh.bus]
                rows.append(k)
                cols.append(k)
                vals.append(complex(sh.g_mw, sh.b_mvar) / self.base_mva)
        return coo_matrix((np.array(vals, dtype=complex), (rows, cols)), shape=(n, n)).tocsr()

    def replace(self, **changes: Any) -> "Case":
        """A new, validated case with some fields changed (``dataclasses.replace``)."""
        return replace(self, **changes)
