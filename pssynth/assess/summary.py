"""The verdict of a sweep: per design, its worst-case least damping and where it binds.

:func:`case_summary` reads a :class:`~pssynth.assess.sweep.SweepResult`'s table (one row
per scenario × design; ``min_damping`` and ``spectral_abscissa`` come from the full
nonlinear model's linearization at the scenario's operating point with the design's
controllers in the PSS slots) and gives, per design (``no PSS`` first)::

    {"name": ..., "method": ..., "file": <design file, relative to the folder, or null>,
     "worst_least_damping": <float or null>, "binding_scenario": <scenario or null>,
     "base_least_damping": <float or null>, "feasible_scenarios": <int>,
     "unstable_scenarios": [...], "certified": <bool or null>}

- the *feasible* scenarios are those with an operating point (power flow converged, an
  equilibrium within the control limits, the linearization done): every status but
  ``pf-diverged``, ``no-equilibrium`` and ``error``; the base point is one of them;
- ``worst_least_damping`` is the smallest ``min_damping`` (least damping ratio of the
  0.05–4 Hz oscillatory modes) over the feasible scenarios and ``binding_scenario`` the
  scenario where it is attained (null when no feasible scenario has a figure);
- ``unstable_scenarios``: feasible scenarios whose linearized closed loop has an
  eigenvalue with a non-negative real part (spectral abscissa ≥ 0);
- ``certified``: the design's own certificate (``true``/``false``) where its method
  certifies; ``null`` for no PSS and for methods without a certificate (NBO, the
  conventional PSS).

:func:`write_summary` writes ``summary.json`` (``{"cases": {CASE: {"designs": [...]}}}``):
``pssynth report`` beside its ``index.html``, ``pssynth demo`` at the root of its folder.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Mapping

import pandas as pd

from pssynth.assess.design import Design
from pssynth.assess.sweep import NO_PSS, SweepResult
from pssynth.powersys.casefile import atomic_write_text

#: Statuses of a scenario without an operating point (no linearization).
INFEASIBLE = ("pf-diverged", "no-equilibrium", "error")


def _num(v: Any) -> float | None:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def certified_flag(design: Design | None) -> bool | None:
    """``True``/``False`` where the design's method certifies, else ``None``."""
    if design is None:
        return None
    c = (design.certificate or {}).get("certified")
    return bool(c) if isinstance(c, bool) else None


def design_figures(table: pd.DataFrame, name: str) -> dict[str, Any]:
    """Worst case, binding scenario, base point, feasible and unstable scenarios of one
    design, from the rows of ``table`` (see the module notes)."""
    rows = table[table["design"] == name]
    feas = rows[~rows["status"].isin(INFEASIBLE)]
    zeta = pd.to_numeric(feas["min_damping"], errors="coerce")
    ok = zeta.notna()
    worst = binding = None
    if ok.any():
        i = zeta[ok].idxmin()
        worst, binding = float(zeta[i]), str(feas.loc[i, "scenario"])
    sa = pd.to_numeric(feas["spectral_abscissa"], errors="coerce")
    base = rows[rows["is_base"].astype(bool)]
    return {"worst_least_damping": worst, "binding_scenario": binding,
            "base_least_damping": _num(base["min_damping"].iloc[0]) if len(base) else None,
            "feasible_scenarios": int(len(feas)),
            "unstable_scenarios": [str(s) for s in feas.loc[sa >= 0, "scenario"]]}


def case_summary(res: SweepResult, files: Mapping[str, str | None] | None = None
                 ) -> dict[str, Any]:
    """``{"designs": [...]}`` of one sweep (module notes); ``files`` maps a design name
    to its file path (relative to the folder of the summary)."""
    files = dict(files or {})
    by_name = dict(zip(res.design_names[1:], res.designs))
    methods = dict(res.settings.get("design_methods") or {})
    out = []
    for name in res.design_names:
        d = by_name.get(name)
        method = "none" if name == NO_PSS else (d.method if d is not None
                                                else methods.get(name, name))
        out.append({"name": name, "method": method, "file": files.get(name),
                    **design_figures(res.table, name), "certified": certified_flag(d)})
    # keep the key order of the format
    keys = ("name", "method", "file", "worst_least_damping", "binding_scenario",
            "base_least_damping", "feasible_scenarios", "unstable_scenarios", "certified")
    return {"designs": [{k: e[k] for k in keys} for e in out]}


def ranked(designs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Designs by worst-case least damping, best first (no figure last)."""
    return sorted(designs, key=lambda e: (e["worst_least_damping"] is None,
                                          -(e["worst_least_damping"] or 0.0)))


def write_summary(path: str | os.PathLike, cases: Mapping[str, Mapping[str, Any]]) -> Path:
    """Write ``{"cases": cases}`` as JSON to ``path``, atomically."""
    p = Path(path)
    atomic_write_text(p, json.dumps({"cases": dict(cases)}, indent=2, allow_nan=False) + "\n")
    return p


def design_files(res: SweepResult, folder: str | os.PathLike,
                 results_dir: str | os.PathLike | None) -> dict[str, str]:
    """The design files of a saved sweep (``results_dir/designs/NN-name.json``), relative
    to ``folder``."""
    if results_dir is None:
        return {}
    from pssynth.assess.sweep import _slug

    out = {}
    for k, (n, d) in enumerate(zip(res.design_names[1:], res.designs)):
        p = Path(results_dir) / "designs" / f"{k:02d}-{_slug(d.name)}.json"
        if p.exists():
            out[n] = Path(os.path.relpath(p.resolve(), Path(folder).resolve())).as_posix()
    return out
