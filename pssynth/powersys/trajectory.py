"""The frozen result of a time-domain simulation, with tables and a plot helper.

Quantities are per unit: generator ``Pg``, ``Qg`` on the **system** base (``case.base_mva``),
``omega`` (pu speed), ``delta`` (rad), ``Vt`` (pu), ``Efd`` (pu on the machine base);
bus voltage magnitude ``busK.v`` (pu) and angle ``busK.va`` (rad); load ``<load>.P``,
``<load>.Q`` (system base); ``losses``, ``p_gen_total``, ``p_load_total`` (system base).

``Pg`` and ``Qg`` are also available on each generator's own MVA base (``base="machine"``
in :meth:`Trajectory.quantity`, :meth:`~Trajectory.delta_of`, the tables and the plot):
the dissertation's figures (e.g. Figure 5.2, ΔPg of G2 in [pu] within −0.6…1.0 after a
150 ms fault) are on the machine base, where a 100 MVA system-base swing of ~10 pu on a
1235 MVA unit reads ~0.8 pu.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import numpy as np

from pssynth.errors import CaseDataError, OptionError

GENERATOR_QUANTITIES = ("Pg", "Qg", "omega", "delta", "Vt", "Efd")
BASES = ("system", "machine")
_POWER = ("Pg", "Qg")          # the quantities whose per-unit value depends on the base


#: Default limit of the rotor-angle deviation from the centre of inertia (degrees) beyond
#: which a run has lost synchronism.
SYNC_LIMIT_DEG = 180.0


def synchronism(t_s: np.ndarray, delta: Mapping[str, np.ndarray],
                inertia: Mapping[str, float], *, limit_deg: float = SYNC_LIMIT_DEG
                ) -> dict[str, Any]:
    """Judge whether the machines of a run stayed in synchronism.

    A run has lost synchronism when a rotor angle moves more than ``limit_deg`` away from
    the centre of inertia (COI) angle, ``δ_COI = Σ M_i δ_i / Σ M_i`` with ``M_i = H_i ·
    S_i``, or when the angle between two machines changes by more than 360° from its
    starting value (a pole slip).

    Parameters
    ----------
    t_s : ndarray
        Times (s).
    delta : mapping of generator name to ndarray
        Rotor angles (rad, electrical) over time.
    inertia : mapping of generator name to float
        Weights ``H · S`` (MW·s); generators missing here are left out.
    limit_deg : float
        The limit of the deviation from the COI (degrees), > 0.

    Returns
    -------
    dict
        ``lost`` (bool), ``t_loss_s`` (first time beyond a limit, or None), ``reason``
        (text, empty when in synchronism), ``generator`` (the machine farthest from the
        COI), ``max_coi_deviation_deg``, ``max_pair_change_deg``, ``pole_slips`` (the
        largest number of whole 360° turns of one machine against another) and
        ``limit_deg``.
    """
    if isinstance(limit_deg, bool) or not isinstance(limit_deg, (int, float)) \
            or not np.isfinite(limit_deg) or limit_deg <= 0:
        raise OptionError(f"sync limit: expected a positive angle in degrees (default "
                          f"{SYNC_LIMIT_DEG:g}), got {limit_deg!r}", field="limit_deg",
                          value=limit_deg)
    names = [g for g in delta if g in inertia and inertia[g] > 0]
    out: dict[str, Any] = {"lost": False, "t_loss_s": None, "reason": "", "generator": None,
                           "max_coi_deviation_deg": 0.0, "max_pair_change_deg": 0.0,
                           "pole_slips": 0, "limit_deg": float(limit_deg)}
    t = np.asarray(t_s, dtype=float)
    if len(names) < 2 or t.size == 0:
        return out
    D = np.column_stack([np.asarray(delta[g], dtype=float) for g in names])
    m = np.array([float(inertia[g]) for g in names])
    dev = np.degrees(np.abs(D - (D @ m / m.sum())[:, None]))
    rel = np.degrees(D - D[:, :1])                 # against the first machine ...
    rel -= rel[0]                                  # ... as a change from the start
    span = rel.max(axis=1) - rel.min(axis=1)       # the largest change of a pair angle
    worst = dev.max(axis=1)
    i_max = int(np.argmax(worst))
    out["max_coi_deviation_deg"] = float(worst[i_max])
    out["generator"] = names[int(np.argmax(dev[i_max]))]
    out["max_pair_change_deg"] = float(span.max())
    out["pole_slips"] = int(out["max_pair_change_deg"] // 360.0)
    beyond = (worst > limit_deg) | (span > 360.0)
    if beyond.any():
        k = int(np.argmax(beyond))
        g = names[int(np.argmax(dev[k]))]
        out.update(lost=True, t_loss_s=float(t[k]), generator=g,
                   reason=f"{g} {dev[k].max():.1f}° from the centre of inertia at t = "
                   f"{t[k]:.3f} s (limit {limit_deg:g}°)" if worst[k] > limit_deg else
                   f"pole slip at t = {t[k]:.3f} s (a machine pair turned by more than "
                   "360°)")
    return out


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Trajectory:
    """A simulated trajectory.

    Attributes
    ----------
    case_name : str
    t_s : ndarray
        Times (s). At an event the time appears twice: the state just before and just
        after the change (the algebraic variables jump).
    w : ndarray
        ``[x; y; u]`` at every time (rows), named by :attr:`names`.
    names : tuple of str
        Variable names (see :mod:`pssynth.powersys.dae`).
    nx, ny : int
        Numbers of states and algebraic variables.
    generators : tuple of str
    quantities : Mapping[str, ndarray]
        Named quantities (module docstring), each over time.
    events : tuple of str
        What happened, with times: ``"1.000 s: fault at bus 6 on"``.
    stats : Mapping[str, Any]
        ``steps``, ``rejected_steps``, ``newton_iterations``, ``factorizations``,
        ``jacobian_evaluations``, ``wall_time_s``, ``step_s``, ``init_f_max``,
        ``init_g_max``, ``warnings`` and ``synchronism`` (see :func:`synchronism`).
    status : str
        ``"completed"``.
    base_mva : float
        System base (MVA) of ``Pg``, ``Qg`` and the network quantities.
    generator_mva : Mapping[str, float]
        Each generator's own MVA base (for ``base="machine"``).
    """

    case_name: str
    t_s: np.ndarray
    w: np.ndarray
    names: tuple[str, ...]
    nx: int
    ny: int
    generators: tuple[str, ...]
    quantities: Mapping[str, np.ndarray]
    events: tuple[str, ...] = ()
    stats: Mapping[str, Any] = field(default_factory=dict)
    status: str = "completed"
    base_mva: float = 100.0
    generator_mva: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "t_s", _frozen(self.t_s))
        object.__setattr__(self, "w", _frozen(self.w))
        object.__setattr__(self, "quantities",
                           MappingProxyType({k: _frozen(v) for k, v in self.quantities.items()}))
        object.__setattr__(self, "stats", MappingProxyType(dict(self.stats)))
        object.__setattr__(self, "generator_mva",
                           MappingProxyType({k: float(v) for k, v in self.generator_mva.items()}))

    def __reduce__(self):
        # MappingProxyType does not pickle: rebuild from plain dicts (sweeps send
        # trajectories between processes)
        return (Trajectory, (self.case_name, self.t_s, self.w, self.names, self.nx, self.ny,
                             self.generators, dict(self.quantities), self.events,
                             dict(self.stats), self.status, self.base_mva,
                             dict(self.generator_mva)))

    @property
    def lost_synchronism(self) -> bool:
        """Whether the machines lost synchronism (``stats["synchronism"]["lost"]``)."""
        return bool(self.stats.get("synchronism", {}).get("lost", False))

    @property
    def x(self) -> np.ndarray:
        """States over time (rows)."""
        return self.w[:, :self.nx]

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.names[:self.nx]

    def __getitem__(self, name: str) -> np.ndarray:
        """A named quantity (``"G2.Pg"``) or variable (``"G2.exc.vr"``) over time."""
        if name in self.quantities:
            return self.quantities[name]
        try:
            k = self.names.index(name)
        except ValueError:
            raise CaseDataError(f"trajectory: no quantity or variable {name!r}; quantities "
                                f"are e.g. {list(self.quantities)[:6]}", field="name",
                                value=name) from None
        return self.w[:, k]

    def quantity(self, name: str, *, base: str = "system") -> np.ndarray:
        """A named quantity over time, with ``Pg``/``Qg`` on the ``"system"`` base or on
        the generator's own (``"machine"``) MVA base; other quantities do not depend on
        ``base``."""
        v = self[name]
        if _check_base(base) == "system":
            return v
        gen, _, q = name.rpartition(".")
        if q not in _POWER or gen not in self.generators:
            return v
        if gen not in self.generator_mva:
            raise CaseDataError(f"trajectory: no MVA base recorded for generator {gen!r}, "
                                "so its Pg/Qg cannot be given on the machine base; use "
                                "base='system'", field="base", value=base)
        return v * (self.base_mva / self.generator_mva[gen])

    def delta_of(self, name: str, *, base: str = "system") -> np.ndarray:
        """Deviation of a quantity from its initial value (e.g. ΔPg), on ``base``."""
        v = self.quantity(name, base=base)
        return v - v[0]

    def to_dataframe(self, *, variables: bool = False, base: str = "system"):
        """A pandas DataFrame: ``t``, the generator quantities (``G1.Pg`` …, ``Pg`` and
        ``Qg`` on ``base``), the bus voltages and the system totals (system base); with
        ``variables=True`` also every variable."""
        import pandas as pd

        cols: dict[str, np.ndarray] = {"t": self.t_s}
        for g in self.generators:
            for q in GENERATOR_QUANTITIES:
                cols[f"{g}.{q}"] = self.quantity(f"{g}.{q}", base=base)
        for k, v in self.quantities.items():
            if k not in cols:
                cols[k] = v
        if variables:
            for k, nm in enumerate(self.names):
                if nm not in cols:
                    cols[nm] = self.w[:, k]
        return pd.DataFrame(cols)

    def synchronism_column(self) -> np.ndarray:
        """1 at the times the machines are in synchronism, 0 from the time loss of
        synchronism is detected on (``stats["synchronism"]["t_loss_s"]``)."""
        sync = self.stats.get("synchronism", {}) or {}
        t_loss = sync.get("t_loss_s")
        out = np.ones(len(self.t_s), dtype=int)
        if sync.get("lost") and t_loss is not None:
            out[self.t_s >= float(t_loss)] = 0
        return out

    def to_csv(self, path: str | os.PathLike, *, base: str = "system") -> Path:
        """Write ``t`` then ``G1.Pg, G1.Qg, G1.omega, G1.delta, G1.Vt, G1.Efd`` … for
        every generator (pu; ``Pg``, ``Qg`` on ``base``; see the module docstring) and
        last ``in_synchronism`` (1, or 0 from the time loss of synchronism is detected
        on) to a CSV file, atomically."""
        from pssynth.fileio import atomic_write_text

        cols = ["t"] + [f"{g}.{q}" for g in self.generators for q in GENERATOR_QUANTITIES]
        df = self.to_dataframe(base=base)[cols]
        df["in_synchronism"] = self.synchronism_column()
        p = Path(path)
        atomic_write_text(p, df.to_csv(index=False, float_format="%.10g"),
                          what="trajectory CSV")
        return p

    def plot(self, quantity: str = "Pg", *, generators: Sequence[str] | None = None,
             deviation: bool = True, ax=None, title: str | None = None,
             base: str = "system"):
        """Plot a generator quantity (default ΔPg) over time; returns the Figure.

        Uses the Agg backend when no figure is given (no display needed).
        """
        return plot_trajectory(self, quantity, generators=generators, deviation=deviation,
                               ax=ax, title=title, base=base)


def _check_base(base: str) -> str:
    if base not in BASES:
        raise OptionError(f"base must be one of {BASES} (Pg, Qg per unit on the system "
                          f"MVA base or on each generator's own), got {base!r}",
                          field="base", value=base)
    return base


def plot_trajectory(traj: Trajectory, quantity: str = "Pg", *,
                    generators: Sequence[str] | None = None, deviation: bool = True,
                    ax=None, title: str | None = None, path: str | os.PathLike | None = None,
                    base: str = "system"):
    """Plot ``quantity`` (``Pg``, ``Qg``, ``omega``, ``delta``, ``Vt``, ``Efd``) of generators.

    Parameters
    ----------
    deviation : bool
        Plot the deviation from t = 0 (ΔPg …).
    base : {"system", "machine"}
        Per-unit base of ``Pg`` and ``Qg``.
    path : path, optional
        Save the figure there (PNG at 150 dpi).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    if ax is None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    _check_base(base)
    if quantity not in GENERATOR_QUANTITIES:
        raise OptionError(f"plot: quantity must be one of {GENERATOR_QUANTITIES}, got "
                          f"{quantity!r}", field="quantity", value=quantity)
    gens = list(generators) if generators is not None else list(traj.generators)
    if ax is None:
        fig, ax = plt.subplots(figsize=(8, 4.2))
    else:
        fig = ax.figure
    units = {"Pg": f"pu ({base} base)", "Qg": f"pu ({base} base)", "omega": "pu",
             "delta": "rad", "Vt": "pu", "Efd": "pu (machine base)"}
    sym = {"Pg": "P_g", "Qg": "Q_g", "omega": r"\omega", "delta": r"\delta", "Vt": "V_t",
           "Efd": "E_{fd}"}[quantity]
    for g in gens:
        name = f"{g}.{quantity}"
        y = traj.delta_of(name, base=base) if deviation else traj.quantity(name, base=base)
        ax.plot(traj.t_s, y, lw=1.2, label=g)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(("$\\Delta " if deviation else "$") + sym + "$ (" + units[quantity] + ")")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    ax.set_xlim(traj.t_s[0], traj.t_s[-1])
    ax.set_title(title or f"{traj.case_name}: " + ("Δ" if deviation else "") + quantity)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=150)
    return fig
