"""The assessment report: one HTML page and PNG figures from a sweep.

:func:`write_report` takes a :class:`~pssynth.assess.sweep.SweepResult` (or the folder it
was saved to) and writes ``index.html`` with

- ΔPg of the observed generator after the base-point fault, with and without each
  design (the dissertation's Figures 5.2, 5.4, 5.6, 5.9), from the trajectories kept by
  the sweep (re-simulated at the base point when the sweep kept none);
- the index ratios IR (5.23) and normalised indices IN (5.52) over the load sweep,
  intact and with a tie circuit out (Figures 5.3, 5.5, 5.7, 5.8, 5.10), and the least
  damping ratio over the sweep; scenarios without a valid simulation are marked at the
  bottom of each panel and listed with their reasons;
- s-plane maps at the base point, no PSS against each design;
- each design's controllers (Tables 5.1–5.5 style: parameters and the transfer
  function after the washout), certificate (ξ_i, γ, least damping, spectral abscissa)
  and run time;
- the settings, solver versions and a summary of the case data.
"""

from __future__ import annotations

import html
import math
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from pssynth.assess.design import Design
from pssynth.assess.indices import QUANTITIES
from pssynth.assess.sweep import NO_PSS, SIMULATED, SweepResult, _pss_map
from pssynth.powersys.casefile import atomic_write_bytes_via, atomic_write_text

TOPOLOGIES = ("intact", "tie-out")
_COLORS = ["k", "tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown",
           "tab:pink"]


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> str:
    atomic_write_bytes_via(path, lambda fh: fig.savefig(fh, format="png", dpi=110))
    _plt().close(fig)
    return path.name


def _color(names: Sequence[str], name: str) -> str:
    return _COLORS[list(names).index(name) % len(_COLORS)]


# ---------------------------------------------------------------------- figures

def _base_trajectories(res: SweepResult) -> dict[str, pd.DataFrame]:
    """Base-point trajectories per design: kept by the sweep, else re-simulated."""
    base = res.settings["base_point"]["scenario"]
    out = {}
    for name in res.design_names:
        tr = res.trajectory(base, name)
        if not tr.empty:
            out[name] = tr
    if out or res.case is None:
        return out
    from pssynth.assess.scenarios import base_scenario
    from pssynth.powersys import simulate, solve_power_flow

    case = res.case
    sc = base_scenario(case)
    pf = solve_power_flow(case)
    ctrl = {NO_PSS: None, **{n: dict(d.controllers)
                             for n, d in zip(res.design_names[1:], res.designs)}}
    for name, k in ctrl.items():
        try:
            t = simulate(case, pf, events=sc.events(), t_end_s=res.settings["t_end_s"],
                         step_s=res.settings["step_s"], pss=_pss_map(case, k))
        except Exception:  # noqa: BLE001 - the table says why; no curve
            continue
        cols = {"t_s": np.asarray(t.t_s)}
        for g in t.generators:
            for q in ("Pg", "Vt", "Efd", "omega"):
                cols[f"{g}.{q}"] = np.asarray(t[f"{g}.{q}"])
        out[name] = pd.DataFrame(cols)
    return out


def fig_base_response(res: SweepResult, trajs: Mapping[str, pd.DataFrame], path: Path,
                      design: str | None = None) -> str | None:
    """ΔPg of the observed generator after the base fault: no PSS and the design(s)."""
    gen = res.settings.get("observed_generator") or "G2"
    names = [NO_PSS] + ([design] if design else [n for n in res.design_names if n != NO_PSS])
    names = [n for n in names if n in trajs]
    if len(names) < 1:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4))
    for n in names:
        tr = trajs[n]
        y = tr[f"{gen}.Pg"].to_numpy()
        ax.plot(tr["t_s"], y - y[0], color=_color(res.design_names, n),
                lw=1.0 if n != NO_PSS else 0.9, ls="--" if n == NO_PSS else "-",
                label="without PSS" if n == NO_PSS else f"with {n}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"ΔPg of {gen} (pu, system base)")
    ax.set_title(f"{res.settings['case']}: ΔPg of {gen} after the base-point fault"
                 + (f", {design}" if design else ""))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right")
    fig.tight_layout()
    return _save(fig, path)


def _fail_marks(ax, rows: pd.DataFrame, color: str, k: int) -> None:
    bad = rows[~rows["status"].isin(SIMULATED) | rows["status"].eq("unstable")]
    for _, r in bad.iterrows():
        m = "x" if r["status"] not in SIMULATED else "^"
        ax.plot(r["load_share"] * 100, 0.02 + 0.035 * k, m, color=color, ms=6,
                transform=ax.get_xaxis_transform(), clip_on=False)


def fig_sweep(res: SweepResult, prefix: str, path: Path, *, title: str,
              designs: Sequence[str] | None = None, ref_line: float | None = 1.0) -> str:
    """IR_/IN_ columns (``prefix``) or one column over the load share, per topology."""
    plt = _plt()
    cols = [f"{prefix}_{q}" for q in QUANTITIES] if prefix in ("IR", "IN") else [prefix]
    sw = res.table[~res.table["is_base"].astype(bool) & res.table["load_share"].notna()]
    topos = [t for t in TOPOLOGIES if (sw["topology"] == t).any()] or [TOPOLOGIES[0]]
    fig, axes = plt.subplots(len(topos), len(cols), figsize=(max(4.2 * len(cols) + 0.5, 8.0),
                                                           3.2 * len(topos) + 0.6),
                             squeeze=False, sharex=True)
    names = list(designs or res.design_names)
    for i, topo in enumerate(topos):
        for j, col in enumerate(cols):
            ax = axes[i][j]
            for k, n in enumerate(names):
                rows = res.rows(n, topology=topo)
                if rows.empty:
                    continue
                c = _color(res.design_names, n)
                ok = rows["status"].isin(SIMULATED)
                # no PSS dashed and on top, so that a design that coincides with it
                # (a near-zero gain) stays visible as such
                ax.plot(rows["load_share"][ok] * 100, rows[col][ok],
                        "s--" if n == NO_PSS else "o-", color=c, ms=4 if n != NO_PSS else 3,
                        lw=1.2, label=n, zorder=3 if n == NO_PSS else 2)
                _fail_marks(ax, rows, c, k)
            if ref_line is not None:
                ax.axhline(ref_line, color="grey", lw=0.8, ls=":")
            ax.set_title(f"{col} — {topo}", fontsize=10)
            ax.grid(True, alpha=0.3)
            if i == len(topos) - 1:
                ax.set_xlabel("share of the swept load at node 1 (%)")
    if axes[0][0].get_legend_handles_labels()[0]:
        axes[0][0].legend(fontsize=8, loc="best")
    fig.suptitle(title + "\nmarks at the bottom — x: no valid simulation, "
                 "^: linearized closed loop unstable (simulated anyway)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def fig_s_plane(res: SweepResult, design: Design, name: str, path: Path) -> str | None:
    """Base-point eigenvalues without PSS and with the design (s-plane, ζ lines)."""
    if res.case is None:
        return None
    from pssynth.powersys import linearize, solve_power_flow
    from pssynth.powersys.modal import modal_analysis, plot_s_plane

    case = res.case
    pf = solve_power_flow(case)
    areas = {g.name: case.bus(g.bus).area for g in case.generators}
    ref = case.slack_generator.name
    m0 = modal_analysis(linearize(case, pf, pss=_pss_map(case, None), angle_reference=ref),
                        areas=areas)
    m1 = modal_analysis(linearize(case, pf, pss=_pss_map(case, design.controllers),
                                  angle_reference=ref), areas=areas)
    fig = plot_s_plane({"no PSS": m0, name: m1}, f_max_hz=2.5, sigma_min=-3.0,
                       title=f"{case.name}, base point: modes without PSS and with {name} (zoom)")
    return _save(fig, path)


# ---------------------------------------------------------------------- tables

def _fmt(v: Any, digits: int = 4) -> str:
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        x = float(v)
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "∞" if x > 0 else "−∞"
        return f"{x:.{digits}g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x, digits) for x in v) + "]"
    return str(v)


def _poly(c: np.ndarray) -> str:
    c = np.atleast_1d(np.asarray(c, dtype=float))
    n = len(c) - 1
    terms = []
    for k, a in enumerate(c):
        p = n - k
        if abs(a) < 1e-12 * max(1.0, np.max(np.abs(c))):
            continue
        s = "" if p == 0 else ("s" if p == 1 else f"s^{p}")
        terms.append(f"{a:.4g}" + (f"·{s}" if s else ""))
    return " + ".join(terms).replace("+ -", "− ") or "0"


def controller_rows(design: Design) -> pd.DataFrame:
    """One row per generator: the design's parameters and C(s) after the washout."""
    from scipy.signal import ss2tf

    rows = []
    for g, k in design.controllers.items():
        p = dict(design.parameters.get(g, {}))
        row: dict[str, Any] = {"generator": g}
        for key in ("K", "T1_s", "T2_s", "T3_s", "T4_s", "Tw_s", "order", "mode_hz",
                    "mode_kind", "dc_gain"):
            if key in p:
                row[key] = _fmt(p[key])
        if "Tw_s" not in row:
            row["Tw_s"] = _fmt(k.tw_s)
        if k.order == 0:
            num, den = np.atleast_1d(np.asarray(k.D, float).ravel()), np.array([1.0])
        else:
            num, den = ss2tf(k.A, k.B, k.C, k.D)
            num = num[0]
        # strip leading zeros of the numerator (a strictly proper part)
        nz = np.flatnonzero(np.abs(num) > 1e-12 * max(1.0, np.max(np.abs(num))))
        num = num[nz[0]:] if nz.size else np.array([0.0])
        row["C(s) after washout"] = f"({_poly(num)}) / ({_poly(den)})"
        poles = np.linalg.eigvals(k.A) if k.order else np.array([])
        row["poles (1/s)"] = ", ".join(f"{z.real:.3g}{z.imag:+.3g}j" if abs(z.imag) > 1e-9
                                       else f"{z.real:.3g}" for z in poles) or "—"
        row["vs limits (pu)"] = f"[{_fmt(k.vs_min)}, {_fmt(k.vs_max)}]"
        rows.append(row)
    return pd.DataFrame(rows)


def certificate_row(design: Design, base_row: Mapping[str, Any] | None = None
                    ) -> dict[str, str]:
    """ξ_i, γ, least damping, spectral abscissa, verdict and run time of a design.

    ``base_row`` (the sweep's row of the design at the base point) adds the sweep's own
    full-model least damping and spectral abscissa, computed the same way for every
    design (certified or not).
    """
    c = dict(design.certificate or {})
    chk = dict(c.get("full_model_check") or {})
    out = {"certified": _fmt(c.get("certified")),
           "ξ_i": _fmt(c.get("xi")) if "xi" in c else "—",
           "γ": _fmt(c.get("gamma")) if c.get("gamma") is not None else "—",
           "H∞ norm": _fmt(c.get("hinf_norm")) if c.get("hinf_norm") is not None else "—",
           "least damping": _fmt(chk.get("min_damping", c.get("min_damping"))),
           "spectral abscissa (1/s)": _fmt(chk.get("spectral_abscissa",
                                                   c.get("spectral_abscissa"))),
           "run time (s)": _fmt((design.timings or {}).get("total_s"), 3)}
    if base_row is not None:
        out["least damping, sweep base point"] = _fmt(base_row.get("min_damping"))
        out["spectral abscissa, sweep base point"] = _fmt(base_row.get("spectral_abscissa"))
        out["inter-area f (Hz) / ζ"] = (f"{_fmt(base_row.get('interarea_f_hz'))} / "
                                        f"{_fmt(base_row.get('interarea_zeta'))}")
    if c.get("reasons"):
        out["notes"] = "; ".join(str(r) for r in c["reasons"])
    elif c.get("method"):
        out["notes"] = str(c["method"])
    return out


def _table_html(df: pd.DataFrame) -> str:
    return df.to_html(index=False, escape=True, border=0, classes="t", na_rep="—")


def _case_summary(case) -> str:
    if case is None:
        return "<p>(case not stored with the results)</p>"
    gens = pd.DataFrame([{"generator": g.name, "bus": g.bus, "MVA": g.mva_base,
                          "P set (MW)": getattr(g, "p_mw", None),
                          "V set (pu)": getattr(g, "v_set_pu", None),
                          "exciter": g.exciter.model, "governor": g.governor.model}
                         for g in case.generators])
    loads = pd.DataFrame([{"load": ld.name, "bus": ld.bus, "P (MW)": ld.p_mw,
                           "Q (Mvar)": ld.q_mvar} for ld in case.loads])
    st = case.study
    n_br = len(case.lines) + len(case.transformers)
    return (f"<p>{html.escape(case.name)}: {len(case.buses)} buses, {n_br} branches "
            f"({len(case.lines)} lines, {len(case.transformers)} transformers), "
            f"{len(case.generators)} generators, {len(case.loads)} loads. "
            f"{html.escape(case.description)}</p>"
            f"<p>Study: fault at bus {st.fault_bus}, t = {st.fault_t_s} s, "
            f"{st.fault_duration_s * 1e3:g} ms; swept loads {list(st.sweep_loads)}; "
            f"tie circuits {list(st.tie_circuits)}; observed generator "
            f"{st.observed_generator}.</p>" + _table_html(gens) + _table_html(loads))


_CSS = """body{font-family:sans-serif;max-width:1200px;margin:auto;padding:1em;color:#222}
table.t{border-collapse:collapse;font-size:12px;margin:.5em 0}
table.t td,table.t th{border:1px solid #ccc;padding:2px 6px;text-align:right}
figure{margin:1em 0} figcaption{font-size:13px;color:#444} img{max-width:100%}
.fail{color:#a00} code{background:#f3f3f3}"""


def write_report(results: SweepResult | str | os.PathLike, out_dir: str | os.PathLike, *,
                 designs: Sequence[Design] | None = None,
                 failed_designs: Mapping[str, str] | None = None,
                 title: str | None = None) -> Path:
    """Write ``index.html`` and the PNG figures of a sweep to ``out_dir``.

    Parameters
    ----------
    results : SweepResult or path
        A sweep or the folder it was saved to (reloaded, never re-simulated; only the
        base-point response is re-simulated if the sweep kept no trajectories).
    out_dir : path
    designs : sequence of Design, optional
        Default the designs stored with the results.
    failed_designs : mapping name → reason, optional
        Designs that could not be produced; listed with their reasons.
    title : str, optional

    Returns
    -------
    Path
        The ``index.html`` written.
    """
    res = results if isinstance(results, SweepResult) else SweepResult.load(results)
    if designs is not None:
        res = SweepResult(table=res.table, settings=res.settings,
                          trajectories=res.trajectories, case=res.case,
                          designs=tuple(designs))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    s = res.settings
    names = res.design_names
    design_by_name = dict(zip(names[1:], res.designs))
    parts: list[str] = []
    h = parts.append
    title = title or f"pssynth assessment: {s['case']}"
    h(f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
      f"<style>{_CSS}</style></head><body><h1>{html.escape(title)}</h1>")
    counts = res.table.groupby("design")["status"].value_counts().unstack(fill_value=0)
    h(f"<p>{len(s['scenarios'])} scenarios × {len(names)} designs ({s['n_tasks']} runs) in "
      f"{s['wall_s']:.1f} s wall time on {html.escape(s['executor'])}; baseline of IR: "
      f"<b>{html.escape(s['baseline'])}</b>; base point of IN: "
      f"<b>{html.escape(s['base_point']['scenario'])}</b> — "
      f"{html.escape(s['base_point']['description'])}.</p>")
    h("<h2>Run status</h2>" + _table_html(counts.reset_index()))
    if failed_designs:
        h("<h2 class='fail'>Designs that could not be produced</h2><ul>")
        for n, why in failed_designs.items():
            h(f"<li class='fail'><b>{html.escape(n)}</b>: {html.escape(why)}</li>")
        h("</ul>")

    trajs = _base_trajectories(res)
    h("<h2>Response to the base-point fault</h2>")
    f = fig_base_response(res, trajs, out / "response_all.png")
    if f:
        h(f"<figure><img src='{f}'><figcaption>ΔPg of {s.get('observed_generator')} after "
          f"the base-point fault ({html.escape(s['base_point']['description'])}), without PSS "
          "(dashed) and with every design.</figcaption></figure>")
    for k, n in enumerate(names[1:]):
        f = fig_base_response(res, trajs, out / f"response_{k:02d}.png", design=n)
        if f:
            h(f"<figure><img src='{f}'><figcaption>ΔPg of {s.get('observed_generator')} "
              f"with and without {html.escape(n)} (Figures 5.2/5.4/5.6/5.9 style)."
              "</figcaption></figure>")

    h("<h2>Indices over the load sweep</h2>")
    if not res.table["load_share"].notna().any():
        h("<p>These results hold no load sweep (only the case's own operating point); the "
          "indices per scenario are in the tables below.</p>")
    else:
        others = [n for n in names if n != s["baseline"]]
        f = fig_sweep(res, "IR", out / "ir_sweep.png", designs=others,
                      title=f"IR = I_design / I_{s['baseline']} (5.23); "
                            "below 1 beats the baseline")
        h(f"<figure><img src='{f}'><figcaption>Index ratios IR (5.23) against "
          f"{html.escape(s['baseline'])} over the load sweep, intact (top) and with one tie "
          "circuit out (bottom).</figcaption></figure>")
        f = fig_sweep(res, "IN", out / "in_sweep.png",
                      title="IN = I(point) / I(base point) (5.52); near or below 1 is robust")
        h(f"<figure><img src='{f}'><figcaption>Normalised indices IN (5.52) per design over the "
          "load sweep, intact (top) and tie circuit out (bottom).</figcaption></figure>")
        f = fig_sweep(res, "min_damping", out / "damping_sweep.png", ref_line=0.05,
                      title="least damping ratio of the 0.05–4 Hz modes "
                            "(linearized closed loop)")
        h(f"<figure><img src='{f}'><figcaption>Least damping ratio of the oscillatory modes "
          "(0.05–4 Hz) of the linearized closed loop over the sweep; dotted line ζ = 0.05."
          "</figcaption></figure>")

    h("<h2>Eigenvalues at the base point</h2>")
    for k, n in enumerate(names[1:]):
        d = design_by_name.get(n)
        if d is None:
            continue
        try:
            f = fig_s_plane(res, d, n, out / f"splane_{k:02d}.png")
        except Exception as exc:  # noqa: BLE001 - reported on the page
            h(f"<p class='fail'>s-plane of {html.escape(n)}: {html.escape(str(exc))}</p>")
            continue
        if f:
            h(f"<figure><img src='{f}'><figcaption>s-plane (upper half, frequency in Hz) at "
              f"the base point: no PSS (x) and {html.escape(n)} (o), with ζ = 0.05, 0.1, 0.2 "
              "lines.</figcaption></figure>")

    h("<h2>Designs</h2>")
    for n in names[1:]:
        d = design_by_name.get(n)
        if d is None:
            continue
        h(f"<h3>{html.escape(n)} (method {html.escape(d.method)}, designed on "
          f"{html.escape(d.case)})</h3>")
        h(_table_html(controller_rows(d)))
        b = res.table[(res.table["design"] == n) & res.table["is_base"].astype(bool)]
        h(_table_html(pd.DataFrame([certificate_row(d, b.iloc[0].to_dict() if len(b)
                                                    else None)])))

    h("<h2>Scenario table</h2><p>Least damping ratio, IN_Pg and status per scenario "
      "(the full table is <code>results.csv</code> of the results folder).</p>")
    t = res.table
    order = list(dict.fromkeys(t["scenario"]))
    for col, digits in (("min_damping", 4), ("IN_Pg", 3), ("IR_Pg", 3)):
        p = t.pivot(index="scenario", columns="design", values=col).loc[order, names]
        h(f"<h4>{col}</h4>" + _table_html(p.map(lambda v: _fmt(v, digits)).reset_index()))
    bad = t[t["status"] != "ok"][["scenario", "design", "status", "reason"]]
    if not bad.empty:
        h("<h4>Scenarios without a clean result (never dropped)</h4>" + _table_html(bad))

    h("<h2>Settings and versions</h2>")
    keys = ["case", "t_end_s", "step_s", "kind", "first_swing_window_s", "settle_tail_s",
            "settle_rel", "executor", "workers", "wall_s", "cpu_s_tasks",
            "load_average_start", "cpu_count", "platform", "python", "created"]
    h(_table_html(pd.DataFrame([{"setting": k, "value": _fmt(s.get(k))} for k in keys])))
    vers = dict(s.get("versions", {}))
    for d in res.designs:
        vers.update({k: v for k, v in (d.versions or {}).items() if k not in vers})
    h(_table_html(pd.DataFrame([{"package": k, "version": v} for k, v in vers.items()])))
    h("<h2>Case data</h2>" + _case_summary(res.case))
    h("</body></html>")
    path = out / "index.html"
    atomic_write_text(path, "\n".join(parts) + "\n")
    return path
