"""Figures of the verdict: the design × scenario heat map and the post-fault responses.

- :func:`fig_heatmap`: least damping ratio (%) per design (rows, ranked) and scenario
  (columns: the base point, the intact load shares, the tie-out load shares), on a
  diverging scale stepped at 0, 2.5, 5, 7.5, 10, 15 and 20 % so that the 5 % and 10 %
  levels show as colour edges (the report shows the same as an HTML table whose cells
  link to their responses); returns the pixel box of every cell.
- :func:`fig_response`, :func:`fig_response_grid`: ΔPg (machine base) and Δω of the
  observed generator, the y-axis framed on the post-fault oscillation (from the
  clearing + 0.5 s on), the fault dip clipped and marked;
  :func:`fig_scenario_responses` the same at one condition, a row per design.
- :func:`slow_excursion`: the part of a post-fault trace slower than 0.1 Hz, measured
  from the trajectory (a triangular moving average over 8 s, two 4 s boxcars: the
  electromechanical swings of 0.25 Hz and faster are removed, a 0.05 Hz swing is kept
  at ~90 %).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from pssynth.assess.summary import INFEASIBLE
from pssynth.errors import CaseDataError

#: Edges of the heat map's colour steps (damping ratio).
ZETA_EDGES = (0.0, 0.025, 0.05, 0.075, 0.10, 0.15, 0.20)
#: Colours below 0, between the edges and above the last (red: poor; yellow: 5–10 %;
#: blue: well damped).
ZETA_COLORS = ("#67001f", "#d73027", "#f46d43", "#fee090", "#ffffbf", "#abd9e9",
               "#4575b4", "#313695")
#: Time after the fault clearing from which the post-fault oscillation frames the axis.
POST_FAULT_S = 0.5
SLOW_HZ = 0.1
#: Time after the fault clearing from which the slow part is measured (the first swings
#: have passed).
SLOW_AFTER_S = 3.0
_BOX_S = 4.0


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def zeta_color(z: float | None) -> str:
    """The heat map's colour of a damping ratio (grey when there is none)."""
    if z is None or not np.isfinite(z):
        return "#d9d9d9"
    return ZETA_COLORS[int(np.searchsorted(ZETA_EDGES, z, side="right"))]


def scenario_order(table: pd.DataFrame) -> list[str]:
    """Base point(s) first, then per topology by load share."""
    sc = table.drop_duplicates("scenario")[["scenario", "is_base", "topology", "load_share"]]
    base = sc[sc["is_base"].astype(bool)]
    rest = sc[~sc["is_base"].astype(bool)].copy()
    topo = {t: i for i, t in enumerate(dict.fromkeys(rest["topology"]))}
    rest["_t"] = rest["topology"].map(topo)
    rest["_s"] = rest["load_share"].fillna(-1.0)
    rest = rest.sort_values(["_t", "_s"], kind="stable")
    return list(base["scenario"]) + list(rest["scenario"])


def _short_label(row) -> str:
    if bool(row["is_base"]):
        return "base"
    if pd.isna(row["load_share"]):
        return "case"
    return f"{100 * float(row['load_share']):g}"


def fig_heatmap(table: pd.DataFrame, designs: Sequence[str], path: Path, *,
                title: str, dpi: int = 110) -> tuple[str, dict[tuple[str, str], tuple]]:
    """The heat map PNG; returns its file name and ``{(design, scenario): (x0, y0, x1,
    y1)}`` pixel boxes of the cells in the saved image."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Rectangle

    from pssynth.assess.report import _save

    plt = _plt()
    scen = scenario_order(table)
    info = table.drop_duplicates("scenario").set_index("scenario").loc[scen]
    t = table.set_index(["design", "scenario"])
    nr, nc = len(designs), len(scen)
    w = min(10.2, max(6.0, 1.6 + 0.47 * nc))
    fig = plt.figure(figsize=(w, 1.5 + 0.42 * nr), dpi=dpi)
    ax = fig.add_axes((1.45 / w, 0.95 / (1.5 + 0.42 * nr), (w - 2.5) / w,
                       0.42 * nr / (1.5 + 0.42 * nr)))
    edges = (-1.0,) + ZETA_EDGES + (1.0,)
    cmap = ListedColormap(ZETA_COLORS)
    norm = BoundaryNorm(edges, cmap.N)
    Z = np.full((nr, nc), np.nan)
    for i, d in enumerate(designs):
        for j, s in enumerate(scen):
            r = t.loc[(d, s)]
            if r["status"] not in INFEASIBLE and np.isfinite(r["min_damping"]):
                Z[i, j] = r["min_damping"]
    ax.imshow(np.ma.masked_invalid(Z), cmap=cmap, norm=norm, aspect="auto",
              interpolation="nearest")
    ax.set_facecolor("#d9d9d9")
    for i, d in enumerate(designs):
        for j, s in enumerate(scen):
            r = t.loc[(d, s)]
            z = Z[i, j]
            if r["status"] in INFEASIBLE:
                txt, col = {"pf-diverged": "pf", "no-equilibrium": "eq"}.get(r["status"],
                                                                             "err"), "#444"
            elif not np.isfinite(z):
                txt, col = "—", "#444"
            else:
                txt = f"{100 * z:.1f}"
                col = "white" if z < 0.025 or z >= 0.15 else "black"
            if np.isfinite(r["spectral_abscissa"]) and r["spectral_abscissa"] >= 0 \
                    and r["status"] not in INFEASIBLE:
                txt += "!"
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="black",
                                       lw=1.6, hatch="//"))
            ax.text(j, i, txt, ha="center", va="center", fontsize=7.5, color=col)
    ax.set_yticks(range(nr), labels=list(designs), fontsize=9)
    ax.set_xticks(range(nc), labels=[_short_label(info.loc[s]) for s in scen], fontsize=8)
    ax.set_xticks(np.arange(-0.5, nc), minor=True)
    ax.set_yticks(np.arange(-0.5, nr), minor=True)
    ax.grid(which="minor", color="white", lw=1.0)
    ax.tick_params(which="minor", length=0)
    # topology groups under the share labels, separated by a line
    topos = list(info["topology"])
    start = 0
    for j in range(1, nc + 1):
        if j == nc or topos[j] != topos[start] or bool(info.iloc[j]["is_base"]) != \
                bool(info.iloc[start]["is_base"]):
            if not bool(info.iloc[start]["is_base"]):
                ax.text((start + j - 1) / 2, nr - 0.5 + 0.9, f"{topos[start]}: share of the "
                        "swept load at node 1 (%)" if j - start > 3 else topos[start],
                        ha="center", va="top", fontsize=8,
                        transform=ax.transData, clip_on=False)
            if j < nc:
                ax.axvline(j - 0.5, color="black", lw=1.2)
            start = j
    cb = fig.colorbar(plt.cm.ScalarMappable(norm=BoundaryNorm(
        (-0.025,) + ZETA_EDGES + (0.25,), cmap.N), cmap=cmap), ax=ax, pad=0.015,
        fraction=0.05, ticks=ZETA_EDGES)
    cb.ax.set_yticklabels([f"{100 * e:g} %" for e in ZETA_EDGES], fontsize=7)
    for lvl in (0.05, 0.10):
        cb.ax.axhline(lvl, color="black", lw=1.4)
    cb.set_label("least damping ratio", fontsize=8)
    ax.set_title(title, fontsize=9.5)
    fig.canvas.draw()
    H = fig.bbox.height
    boxes = {}
    for i, d in enumerate(designs):
        for j, s in enumerate(scen):
            (x0, y0), (x1, y1) = ax.transData.transform([(j - 0.5, i + 0.5), (j + 0.5, i - 0.5)])
            boxes[(d, s)] = (int(round(x0)), int(round(H - y0)), int(round(x1)),
                             int(round(H - y1)))
    atomic_png = _save(fig, path)
    return atomic_png, boxes


# ---------------------------------------------------------------------- responses

def event_times(t: np.ndarray) -> list[float]:
    """The times a trajectory repeats (an event: just before and just after)."""
    t = np.asarray(t, dtype=float)
    return [float(t[k]) for k in np.flatnonzero(np.diff(t) <= 0)]


def _uniform(t: np.ndarray, y: np.ndarray, t_from: float, dt: float = 0.02):
    """``y`` from ``t_from`` on a uniform grid (the last sample of a repeated time)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    keep = np.r_[np.diff(t) > 0, True]
    t, y = t[keep], y[keep]
    if t[-1] - t_from <= dt:
        return np.array([]), np.array([])
    tu = np.arange(t_from, t[-1] + 1e-9, dt)
    return tu, np.interp(tu, t, y)


def slow_excursion(t: np.ndarray, y: np.ndarray, t_from: float) -> dict[str, Any] | None:
    """The slow (< 0.1 Hz) part of ``y`` after ``t_from`` (module notes).

    Returns ``None`` when the record after ``t_from`` is shorter than 1 / 0.1 Hz + 8 s
    (nothing that slow can be told apart); else ``amplitude`` (the largest deviation of
    the slow part from the pre-fault value, ``y`` being a deviation), ``t_peak_s`` (when),
    ``t_from_s``/``t_to_s`` (first and last time the slow part is at least half that),
    ``swing`` (half the peak-to-peak of the rest: the faster oscillation), ``f_hz`` (from
    the time between its extremes, or ``None`` when fewer than two lie inside the record)
    and ``window_s`` (the times the slow part is known for).
    """
    tu, yu = _uniform(t, y, t_from)
    dt = 0.02
    n = int(round(_BOX_S / dt))
    if tu.size < 2 * n + int(round(1.0 / SLOW_HZ / dt)):
        return None
    box = np.ones(n) / n
    slow = np.convolve(np.convolve(yu, box, mode="valid"), box, mode="valid")
    ts = tu[n - 1: n - 1 + len(slow)]             # the centre of the two windows
    rest = yu[n - 1: n - 1 + len(slow)] - slow
    k = int(np.argmax(np.abs(slow)))
    amp = float(abs(slow[k]))
    big = np.flatnonzero(np.abs(slow) >= 0.5 * amp)
    # extremes inside the record (not at its ends), of a fair size, give the period
    d = np.diff(slow)
    ext = np.flatnonzero(np.sign(d[1:]) != np.sign(d[:-1])) + 1
    ext = [i for i in ext if abs(slow[i]) > 0.25 * amp]
    f = None
    if len(ext) >= 2:
        f = 1.0 / (2.0 * float(np.mean(np.diff(ts[ext]))))
    return {"amplitude": amp, "swing": 0.5 * float(rest.max() - rest.min()),
            "t_peak_s": float(ts[k]), "t_from_s": float(ts[big[0]]),
            "t_to_s": float(ts[big[-1]]), "f_hz": f,
            "window_s": (float(ts[0]), float(ts[-1]))}


def _bases(case, gen: str) -> tuple[float, str]:
    if case is None:
        return 1.0, "system base"
    g = next((x for x in case.generators if x.name == gen), None)
    if g is None or not g.mva_base:
        return 1.0, "system base"
    return case.base_mva / g.mva_base, f"machine base, {g.mva_base:g} MVA"


def _coi_weights(case, gens: Sequence[str]) -> dict[str, float]:
    """H·S of each generator (MW·s); equal weights without the case."""
    if case is None:
        return {g: 1.0 for g in gens}
    out = {}
    for g in gens:
        try:
            gg = case.generator(g)
            out[g] = float(gg.machine.params.get("h_s", 0.0)) * float(gg.mva_base)
        except CaseDataError:       # a generator the case does not know: left out
            continue
    return {g: w for g, w in out.items() if w > 0} or {g: 1.0 for g in gens}


def traces(trajs: Mapping[str, pd.DataFrame], gen: str, case) -> dict[str, Any]:
    """ΔPg of ``gen`` (machine base where the case is known) and its speed against the
    centre of inertia, Δω − Δω_COI (mHz, or 10⁻³ pu without the case), per design: the
    swing of the machine against the others, without the common frequency excursion."""
    k, base = _bases(case, gen)
    f0 = getattr(case, "f_hz", None)
    out = {"base": base, "omega_unit": "mHz" if f0 else "10⁻³ pu", "curves": {}}
    for n, tr in trajs.items():
        t = tr["t_s"].to_numpy()
        pg = tr[f"{gen}.Pg"].to_numpy() * k
        gens = [c[:-6] for c in tr.columns if c.endswith(".omega")]
        wts = _coi_weights(case, gens)
        coi = sum(wts[g] * tr[f"{g}.omega"].to_numpy() for g in wts) / sum(wts.values())
        w = tr[f"{gen}.omega"].to_numpy() - coi
        out["curves"][n] = (t, pg - pg[0], (w - w[0]) * (f0 if f0 else 1.0) * 1e3)
    return out


def _frame(curves, idx: int, t_from: float) -> tuple[float, float]:
    lo, hi = np.inf, -np.inf
    for c in curves:
        t, y = c[0], c[idx]
        m = t >= t_from
        if m.any():
            lo, hi = min(lo, float(y[m].min())), max(hi, float(y[m].max()))
    if not np.isfinite(lo):
        return -1.0, 1.0
    pad = 0.12 * max(hi - lo, 1e-6)
    return lo - pad, hi + pad


def _mark_fault(ax, t_on: float, t_clear: float, curves, idx: int, ylim, unit: str):
    ax.axvspan(t_on, t_clear, color="#f4a582", alpha=0.5, lw=0)
    dip = min(float(c[idx][(c[0] >= t_on) & (c[0] <= t_clear + POST_FAULT_S)].min(initial=0))
              for c in curves)
    peak = max(float(c[idx][(c[0] >= t_on) & (c[0] <= t_clear + POST_FAULT_S)].max(initial=0))
               for c in curves)
    notes = []
    if dip < ylim[0]:
        notes.append(f"down to {dip:.3g}")
    if peak > ylim[1]:
        notes.append(f"up to {peak:.3g}")
    if notes:
        ax.annotate(f"fault (clipped: {', '.join(notes)} {unit})", xy=(t_clear, ylim[0]),
                    xytext=(4, 4), textcoords="offset points", fontsize=7.5, color="#a50026")


def fig_response(tr_info: dict[str, Any], names: Sequence[str], colors: Mapping[str, str],
                 path: Path, *, gen: str, title: str, t_on: float, t_clear: float) -> str:
    """ΔPg and Δω of ``gen`` (two panels), each design against no PSS."""
    from pssynth.assess.report import _save
    from pssynth.assess.sweep import NO_PSS

    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
    curves = [tr_info["curves"][n] for n in names]
    for ax, idx, lab in ((axes[0], 1, f"ΔPg of {gen} (pu, {tr_info['base']})"),
                         (axes[1], 2, f"ω of {gen} − ω of the centre of inertia "
                                     f"({tr_info['omega_unit']})")):
        for n in names:
            c = tr_info["curves"][n]
            ax.plot(c[0], c[idx], color="0.45" if n == NO_PSS else colors[n],
                    ls="--" if n == NO_PSS else "-", lw=0.9 if n == NO_PSS else 1.2,
                    label="no PSS" if n == NO_PSS else n, zorder=2 if n == NO_PSS else 3)
        yl = _frame(curves, idx, t_clear + POST_FAULT_S)
        ax.set_ylim(*yl)
        ax.set_xlim(max(0.0, t_on - 0.5), max(float(c[0][-1]) for c in curves))
        _mark_fault(ax, t_on, t_clear, curves, idx, yl,
                    "pu" if idx == 1 else tr_info["omega_unit"])
        ax.set_xlabel("time (s)")
        ax.set_ylabel(lab, fontsize=9)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def fig_response_grid(tr_info: dict[str, Any], designs: Sequence[str],
                      colors: Mapping[str, str], path: Path, *, gen: str, title: str,
                      t_on: float, t_clear: float) -> str:
    """One ΔPg panel per design beside the no-PSS trace, a common y-axis."""
    from pssynth.assess.report import _save
    from pssynth.assess.sweep import NO_PSS

    plt = _plt()
    n = len(designs)
    nc = 2 if n > 1 else 1
    nr = (n + nc - 1) // nc
    fig, axes = plt.subplots(nr, nc, figsize=(5.2 * nc, 2.5 * nr + 0.6), squeeze=False,
                             sharex=True, sharey=True)
    allc = [tr_info["curves"][d] for d in [NO_PSS, *designs] if d in tr_info["curves"]]
    yl = _frame(allc, 1, t_clear + POST_FAULT_S)
    ref = tr_info["curves"].get(NO_PSS)
    for k, d in enumerate(designs):
        ax = axes[k // nc][k % nc]
        if ref is not None:
            ax.plot(ref[0], ref[1], color="0.45", ls="--", lw=0.9, label="no PSS")
        c = tr_info["curves"][d]
        ax.plot(c[0], c[1], color=colors[d], lw=1.2, label=d)
        ax.set_ylim(*yl)
        ax.set_xlim(max(0.0, t_on - 0.5), float(c[0][-1]))
        _mark_fault(ax, t_on, t_clear, [c] + ([ref] if ref is not None else []), 1, yl, "pu")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7.5, loc="upper right")
        if k % nc == 0:
            ax.set_ylabel(f"ΔPg of {gen} (pu)", fontsize=9)
        if k // nc == nr - 1:
            ax.set_xlabel("time (s)")
    for k in range(n, nr * nc):
        axes[k // nc][k % nc].set_visible(False)
    fig.suptitle(f"{title}\nΔPg on the {tr_info['base']}; axis framed on the swing from "
                 f"{POST_FAULT_S:g} s after the clearing on (fault shaded)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def fig_scenario_responses(tr_info: dict[str, Any], designs: Sequence[str],
                           colors: Mapping[str, str], path: Path, *, gen: str, title: str,
                           t_on: float, t_clear: float,
                           notes: Mapping[str, str] | None = None,
                           frame_by: Sequence[str] | None = None) -> str:
    """ΔPg and Δω of ``gen`` at one scenario: one row per design (its trace beside the
    no-PSS trace, dashed), ΔPg left and Δω right; each column on one y-axis framed on the
    post-fault swing of the runs in ``frame_by`` (default all: a run that lost
    synchronism would otherwise flatten the others), the fault dip clipped and marked.

    Parameters
    ----------
    tr_info : dict
        :func:`traces` of the scenario's trajectories.
    designs : sequence of str
        The rows (those without a curve in ``tr_info`` are skipped); ``no PSS`` alone
        when it is the only curve.
    notes : mapping design → str, optional
        A line written in the design's panels (e.g. its status).
    frame_by : sequence of str, optional

    Returns
    -------
    str
        The file name written.
    """
    from pssynth.assess.report import _save
    from pssynth.assess.sweep import NO_PSS

    plt = _plt()
    notes = dict(notes or {})
    cur = tr_info["curves"]
    rows = [d for d in designs if d in cur and d != NO_PSS] or \
        ([NO_PSS] if NO_PSS in cur else [])
    ref = cur.get(NO_PSS)
    nr = max(len(rows), 1)
    fig, axes = plt.subplots(nr, 2, figsize=(10, 1.85 * nr + 0.9), squeeze=False,
                             sharex=True)
    frame = [cur[d] for d in (frame_by if frame_by is not None else cur) if d in cur] \
        or list(cur.values())
    units = ("pu", tr_info["omega_unit"])
    for col, idx in enumerate((1, 2)):
        yl = _frame(frame, idx, t_clear + POST_FAULT_S)
        for r, d in enumerate(rows):
            ax = axes[r][col]
            shown = [cur[d]]
            if ref is not None and d != NO_PSS:
                ax.plot(ref[0], ref[idx], color="0.45", ls="--", lw=0.9, label="no PSS")
                shown.append(ref)
            c = cur[d]
            ax.plot(c[0], c[idx], color="0.45" if d == NO_PSS else colors.get(d, "k"),
                    ls="--" if d == NO_PSS else "-", lw=1.1, label=d)
            ax.set_ylim(*yl)
            ax.set_xlim(max(0.0, t_on - 0.5), max(float(x[0][-1]) for x in shown))
            _mark_fault(ax, t_on, t_clear, shown, idx, yl, units[col])
            ax.grid(True, alpha=0.3)
            if d in notes:
                ax.text(0.99, 0.04, notes[d], transform=ax.transAxes, ha="right",
                        va="bottom", fontsize=7.5, color="#a50026")
            if col == 0:
                ax.legend(fontsize=7.5, loc="upper right")
            if r == nr - 1:
                ax.set_xlabel("time (s)")
    axes[0][0].set_title(f"ΔPg of {gen} (pu, {tr_info['base']})", fontsize=9)
    axes[0][1].set_title(f"ω of {gen} − ω of the centre of inertia "
                         f"({tr_info['omega_unit']})", fontsize=9)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, path)
