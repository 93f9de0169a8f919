"""The assessment report: one HTML page, ``summary.json`` and PNG figures from a sweep.

:func:`write_report` takes a :class:`~pssynth.assess.sweep.SweepResult` (or the folder it
was saved to) and writes ``index.html``, in this order:

1. **the verdict**: the modes of concern (the inter-area mode at the base point without
   PSS, the least damping over the studied conditions and where), then the designs ranked
   by their worst-case least damping (the 0.05–4 Hz modes of the full model linearized
   with the design in its slots, over the conditions with an operating point), the
   binding scenario, the base-point figure, the design's own claim (its certificate's
   figure: over its design scenarios for ``tune`` and multi-scenario ``h2hinf``), whether
   it is certified (only where the method certifies; else "not applicable") and the time
   to design; the designs that could not be produced, in words;
2. **the heat map** of the least damping, design × scenario, as an HTML table (colour
   steps at 5 % and 10 %; :func:`heatmap_html`): every cell of a run with a kept
   trajectory links to the responses at its condition (``heatmap.png`` holds the same
   as a figure);
3. **the responses** to the base-point fault: ΔPg of the observed generator on its own
   MVA base and its speed against the centre of inertia, the axis framed on the swing
   from 0.5 s after the clearing (the fault dip clipped and marked), one panel per design
   beside the no-PSS trace; slow excursions (slower than the electromechanical swings)
   measured from the trajectories and stated in words. ``responses.html``
   (:func:`write_responses`) holds the same per condition of the sweep, one section and
   one figure each, with the runs' figures in a table;
4. **the slow modes** at the base point (:mod:`pssynth.assess.slow_modes`): the modes
   below 0.2 Hz, real ones included (governors, the common-frequency mode, field fluxes),
   without PSS and as each design moves them, and the slow modes a design adds;
5. **the sweep details** (folded): the runs without a clean result in words, the least
   damping, IR (5.23) and IN (5.52) over the load sweep, s-plane maps, each design's
   controllers and certificate, the scenario tables, the settings and the case data.

``summary.json`` (:mod:`pssynth.assess.summary`) holds the verdict's figures.
"""

from __future__ import annotations

import html
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from pssynth.assess.design import Design
from pssynth.assess.indices import QUANTITIES
from pssynth.assess.sweep import NO_PSS, SIMULATED, SweepResult, _pss_map
from pssynth.errors import PssynthError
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
    status = res.table[res.table["scenario"] == base].set_index("design")["status"]
    for name in res.design_names:
        tr = res.trajectory(base, name)
        # a run that lost synchronism is shown on the responses page, not beside the
        # others here (its swing would flatten theirs)
        if not tr.empty and status.get(name) in SIMULATED:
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
        except (PssynthError, np.linalg.LinAlgError):
            continue    # the run's failure is in the sweep table already; no curve here
        cols = {"t_s": np.asarray(t.t_s)}
        for g in t.generators:
            for q in ("Pg", "Vt", "Efd", "omega"):
                cols[f"{g}.{q}"] = np.asarray(t[f"{g}.{q}"])
        out[name] = pd.DataFrame(cols)
    return out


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


def fig_s_plane(res: SweepResult, design: Design, name: str, path: Path,
                modes: Mapping[str, Any] | None = None) -> str | None:
    """Base-point eigenvalues without PSS and with the design (s-plane, ζ lines);
    ``modes`` (:func:`base_modes`) saves the linearizations where it has them."""
    if res.case is None:
        return None
    from pssynth.powersys import linearize, solve_power_flow
    from pssynth.powersys.modal import modal_analysis, plot_s_plane

    case = res.case
    modes = dict(modes or {})
    if NO_PSS in modes and name in modes:
        m0, m1 = modes[NO_PSS], modes[name]
    else:
        pf = solve_power_flow(case)
        areas = {g.name: case.bus(g.bus).area for g in case.generators}
        ref = case.slack_generator.name
        m0 = modal_analysis(linearize(case, pf, pss=_pss_map(case, None),
                                      angle_reference=ref), areas=areas)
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
    out = {"certified": certified_words(design),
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


# ---------------------------------------------------------------------- verdict

def _pct(z: float | None, digits: int = 1) -> str:
    return "—" if z is None or not np.isfinite(z) else f"{100 * z:.{digits}f} %"


def certified_words(design: Design | None) -> str:
    """``yes`` / ``no: reasons`` where the method certifies, else ``not applicable``."""
    from pssynth.assess.summary import certified_flag

    flag = certified_flag(design)
    if flag is None:
        return "not applicable"
    if flag:
        return "yes"
    why = "; ".join(str(r) for r in (design.certificate or {}).get("reasons") or [])
    return "no" + (f": {why}" if why else "")


def _sweep_name(label: str) -> str:
    """A design certificate's scenario label (``base``, ``share=0.25``,
    ``share=0.25/tie-out``) as the sweep's scenario name (``base/intact``, ...)."""
    return label if "/" in label else f"{label}/intact"


def design_claim(design: Design | None) -> str:
    """The design's own figure of its least damping: the worst case over its design
    scenarios where it carries one, else its check at its design point."""
    if design is None:
        return "—"
    c = dict(design.certificate or {})
    if c.get("worst_min_damping") is not None and c.get("scenarios"):
        n = len(c["scenarios"])
        return (f"{_pct(c['worst_min_damping'])} over its {n} design scenario"
                f"{'s' if n != 1 else ''}, binding at "
                f"{_sweep_name(str(c.get('binding_scenario')))}")
    z = (c.get("full_model_check") or {}).get("min_damping", c.get("min_damping"))
    if z is not None and np.isfinite(z):
        return f"{_pct(z)} at its design point (the case as loaded)"
    return "—"


def failure_words(why: str) -> str:
    """A design failure (``ExceptionType: message``) in words."""
    kind, _, msg = why.partition(": ")
    lead = {"CertificateError": "no certificate", "NotUsefulError": "no useful damping",
            "ConvergenceError": "the solver did not converge",
            "InfeasibleError": "infeasible"}.get(kind)
    if lead is None:
        return why if msg == "" else f"failed ({kind}): {msg}"
    return f"{lead} — {msg}"


_STATUS_WORDS = {"pf-diverged": "no power-flow solution",
                 "no-equilibrium": "no equilibrium within the control limits",
                 "error": "not applicable", "unstable": "linearized closed loop unstable",
                 "unstable-transient": "lost synchronism after the fault",
                 "sim-failed": "simulation failed"}


def status_words(table: pd.DataFrame) -> list[str]:
    """The runs without a clean result, in sentences (a scenario that fails for every
    design is named once)."""
    n_all = len(table)
    n_ok = int((table["status"] == "ok").sum())
    out = [f"{n_ok} of {n_all} runs clean."]
    designs = list(dict.fromkeys(table["design"]))
    for st, words in _STATUS_WORDS.items():
        bad = table[table["status"] == st]
        if bad.empty:
            continue
        parts = []
        by_sc = bad.groupby("scenario", sort=False)["design"].apply(list)
        every = [s for s, ds in by_sc.items() if len(ds) == len(designs)]
        if every:
            parts.append(", ".join(every) + " (every design)")
        by_d = bad[~bad["scenario"].isin(every)].groupby("design", sort=False)["scenario"] \
            .apply(list)
        for d, scs in by_d.items():
            parts.append(f"{d} at {', '.join(scs)}")
        out.append(f"{words.capitalize()}: {'; '.join(parts)}.")
    return out


def verdict_rows(res: SweepResult, summary: Mapping[str, Any],
                 times: Mapping[str, float] | None = None) -> list[dict[str, Any]]:
    """Ranked rows of the verdict table (plain values)."""
    from pssynth.assess.summary import ranked

    by_name = dict(zip(res.design_names[1:], res.designs))
    times = dict(times or {})
    rows = []
    for k, e in enumerate(ranked(list(summary["designs"]))):
        d = by_name.get(e["name"])
        t = times.get(e["name"], (d.timings or {}).get("total_s") if d is not None else None)
        rows.append({"rank": k + 1, **e, "claim": design_claim(d),
                     "certified_words": "—" if e["name"] == NO_PSS else certified_words(d),
                     "time_s": t})
    return rows


def verdict_html(res: SweepResult, summary: Mapping[str, Any], *,
                 failed: Mapping[str, str] | None = None,
                 times: Mapping[str, float] | None = None,
                 link: Mapping[str, str] | None = None) -> str:
    """The lead of a report: the modes of concern, the ranked designs, the failures.

    ``link`` maps a scenario name to a URL (its response), where there is one."""
    link = dict(link or {})
    t = res.table
    n_sc = t["scenario"].nunique()
    rows = verdict_rows(res, summary, times)
    esc = html.escape

    def sc(name):
        if name is None:
            return "—"
        u = link.get(name)
        return f"<a href='{esc(u)}'>{esc(name)}</a>" if u else esc(name)

    parts = []
    base = t[(t["design"] == NO_PSS) & t["is_base"].astype(bool)]
    np_row = next((r for r in rows if r["name"] == NO_PSS), None)
    if len(base) and np_row is not None:
        b = base.iloc[0]
        f, zi = b["interarea_f_hz"], b["interarea_zeta"]
        ia = (f"the inter-area mode at the base point is {f:.2f} Hz at ζ = {_pct(zi)}; "
              if np.isfinite(f) else "")
        parts.append(f"<p><b>Modes of concern.</b> Without PSS {ia}the least damping of "
                     "the 0.05–4 Hz modes over the "
                     f"{np_row['feasible_scenarios']} feasible of {n_sc} studied conditions "
                     f"is {_pct(np_row['worst_least_damping'])}, at "
                     f"{sc(np_row['binding_scenario'])}.</p>")
    best = next((r for r in rows if r["name"] != NO_PSS and r["worst_least_damping"]
                 is not None), None)
    if best is not None:
        ok10 = [r["name"] for r in rows if r["name"] != NO_PSS and
                (r["worst_least_damping"] or -1) >= 0.10]
        ok5 = [r["name"] for r in rows if r["name"] != NO_PSS and
               0.05 <= (r["worst_least_damping"] or -1) < 0.10]
        low = [r["name"] for r in rows if r["name"] != NO_PSS and
               (r["worst_least_damping"] is None or r["worst_least_damping"] < 0.05)]
        txt = (f"<p><b>Remedy.</b> Best: <b>{esc(best['name'])}</b> ({esc(best['method'])}), "
               f"least damping at least {_pct(best['worst_least_damping'])} over its "
               f"{best['feasible_scenarios']} feasible conditions, binding at "
               f"{sc(best['binding_scenario'])} ({_pct(best['base_least_damping'])} at the "
               "base point).")
        for names, words in ((ok10, "at least 10 % everywhere"), (ok5, "5–10 % at worst"),
                             (low, "below 5 % somewhere")):
            if names:
                txt += f" {words.capitalize()}: {esc(', '.join(names))}."
        unst = [f"{r['name']} ({', '.join(r['unstable_scenarios'])})" for r in rows
                if r["unstable_scenarios"] and r["name"] != NO_PSS]
        if unst:
            txt += f" Unstable (linearized) at some condition: {esc('; '.join(unst))}."
        parts.append(txt + "</p>")
    head = ("<tr><th>rank</th><th>design</th><th>method</th><th>worst-case least "
            "damping</th><th>binding scenario</th><th>base point</th><th>feasible "
            "conditions</th><th>unstable at</th><th>the design's own claim</th>"
            "<th>certified</th><th>time to design</th></tr>")
    body = []
    for r in rows:
        z = r["worst_least_damping"]
        cls = " class='np'" if r["name"] == NO_PSS else ""
        tm = "—" if r["time_s"] is None else f"{r['time_s']:.1f} s"
        body.append(
            f"<tr{cls}><td>{r['rank']}</td><td><b>{esc(r['name'])}</b></td>"
            f"<td>{esc(r['method'])}</td>"
            f"<td style='background:{_zeta_css(z)};color:{_zeta_text(z)}'>"
            f"{_pct(z, 2)}</td>"
            f"<td>{sc(r['binding_scenario'])}</td><td>{_pct(r['base_least_damping'], 2)}</td>"
            f"<td>{r['feasible_scenarios']} of {n_sc}</td>"
            f"<td>{esc(', '.join(r['unstable_scenarios'])) or 'none'}</td>"
            f"<td class='l'>{esc(r['claim'])}</td><td class='l'>"
            f"{esc(r['certified_words'])}</td>"
            f"<td>{tm}</td></tr>")
    parts.append(f"<table class='t verdict'>{head}{''.join(body)}</table>")
    parts.append("<p class='note'>Least damping ratio of the 0.05–4 Hz oscillatory modes of "
                 "the full nonlinear model linearized at each condition's operating point "
                 "with the design's controllers in the PSS slots; worst case over the "
                 "conditions with an operating point. The design's own claim is its "
                 "certificate's figure, from its own design model.</p>")
    if failed:
        parts.append("<p class='fail'><b>Designs that could not be produced:</b></p><ul>")
        for n, why in failed.items():
            parts.append(f"<li class='fail'><b>{esc(n)}</b>: {esc(failure_words(why))}</li>")
        parts.append("</ul>")
    return "\n".join(parts)


def _zeta_text(z: float | None) -> str:
    return "white" if z is not None and (z < 0.025 or z >= 0.15) else "black"


def _zeta_css(z: float | None) -> str:
    from pssynth.assess.report_figures import zeta_color

    return zeta_color(z)


def slow_words(info: Mapping[str, Any], designs: Sequence[str], gen: str,
               t_clear: float) -> tuple[list[str], pd.DataFrame | None]:
    """Sentences on the slow (< 0.1 Hz) excursions of ΔPg after the base fault, and a
    table of the figures per design; measured from the trajectories."""
    from pssynth.assess.report_figures import SLOW_AFTER_S, slow_excursion

    meas = {}
    for n in [NO_PSS, *designs]:
        c = info["curves"].get(n)
        if c is not None:
            meas[n] = slow_excursion(c[0], c[1], t_clear + SLOW_AFTER_S)
    if not meas or all(m is None for m in meas.values()):
        t_end = max((float(c[0][-1]) for c in info["curves"].values()), default=0.0)
        return ([f"The runs end at {t_end:g} s: too short after the clearing to tell a "
                 "swing slower than 0.1 Hz from the electromechanical ones (that needs "
                 f"{SLOW_AFTER_S + 18:g} s after the clearing)."], None)
    ref = meas.get(NO_PSS)
    a0 = ref["amplitude"] if ref else 0.0
    out, rows = [], []
    for n, m in meas.items():
        if m is None:
            continue
        f = f"{m['f_hz']:.2f}" if m["f_hz"] else "< 0.1 (slower than the record shows)"
        rows.append({"design": n, "slow part, largest (pu)": f"{m['amplitude']:.3f}",
                     "at (s)": f"{m['t_peak_s']:.1f}",
                     "above half of it (s)": f"{m['t_from_s']:.1f}–{m['t_to_s']:.1f}",
                     "its frequency (Hz)": f, "faster swing ± (pu)": f"{m['swing']:.3f}"})
        if n == NO_PSS:
            continue
        # a design's slow excursion worth a sentence: twice that without PSS, 0.01 pu at
        # least and a fifth of the faster swing (its own or without PSS)
        big = m["amplitude"] >= max(2.0 * a0, 0.01) and m["amplitude"] >= 0.2 * max(
            m["swing"], ref["swing"] if ref else 0.0)
        if big:
            fq = (f"of about {m['f_hz']:.2f} Hz" if m["f_hz"] else
                  "slower than the record resolves")
            out.append(f"With {n}, ΔPg of {gen} carries a slow excursion {fq}, up to "
                       f"{m['amplitude']:.3f} pu ({info['base']}) at t ≈ "
                       f"{m['t_peak_s']:.0f} s and above half that from {m['t_from_s']:.0f} "
                       f"to {m['t_to_s']:.0f} s; without PSS "
                       + (f"{a0:.3f} pu." if a0 >= 0.001 else "below 0.001 pu."))
    if out:
        out.append("A least-damping figure does not show the size of such an excursion.")
    if not out:
        out.append("No design adds a slow (< 0.1 Hz) excursion to ΔPg of "
                   f"{gen}: each stays below twice that without PSS ({a0:.3f} pu), "
                   "below 0.01 pu or below a fifth of the faster swing.")
    return out, pd.DataFrame(rows)


# ---------------------------------------------------------------------- heat map, responses

def scenario_anchor(scenario: str) -> str:
    """The id of a scenario's section on ``responses.html``."""
    from pssynth.assess.sweep import _slug

    return "sc-" + _slug(scenario)


def response_links(res: SweepResult) -> dict[tuple[str, str], str]:
    """``{(design, scenario): "responses.html#sc-..."}`` for every run with a kept
    trajectory (those :func:`write_responses` draws)."""
    out = {}
    tr = res.trajectories
    pairs = list(tr[["design", "scenario"]].drop_duplicates().itertuples(index=False,
                                                                            name=None)) \
        if not tr.empty else []
    for d, sc in pairs:
        out[(str(d), str(sc))] = f"responses.html#{scenario_anchor(str(sc))}"
    return out


def scenario_links(links: Mapping[tuple[str, str], str]) -> dict[str, str]:
    """The per-scenario view of :func:`response_links` (a scenario's section)."""
    return {sc: u for (_, sc), u in links.items()}


def heatmap_html(table: pd.DataFrame, designs: Sequence[str],
                 links: Mapping[tuple[str, str], str] | None = None) -> str:
    """The design × scenario heat map of the least damping as an HTML table.

    Rows: ``designs`` (in that order); columns: the base point, then per topology by
    load share (:func:`~pssynth.assess.report_figures.scenario_order`). A cell is
    coloured as the PNG heat map (steps at 0, 2.5, 5, 7.5, 10, 15, 20 %), reads the least
    damping in %, ``pf`` / ``eq`` / ``err`` where there is no operating point, ``!`` and
    hatched where the linearized loop is unstable, and links to its response where
    ``links`` has the (design, scenario) pair.
    """
    from pssynth.assess.report_figures import _short_label, scenario_order

    esc = html.escape
    links = dict(links or {})
    scen = scenario_order(table)
    info = table.drop_duplicates("scenario").set_index("scenario").loc[scen]
    t = table.set_index(["design", "scenario"])
    groups: list[tuple[str, int]] = []
    for s in scen:
        r = info.loc[s]
        g = "base point" if bool(r["is_base"]) else str(r["topology"])
        if groups and groups[-1][0] == g:
            groups[-1] = (g, groups[-1][1] + 1)
        else:
            groups.append((g, 1))
    h1 = "".join(f"<th colspan='{n}'>{esc(g)}" + (": share of the swept load at node 1 "
                                                   "(%)" if g != "base point" and n > 3
                                                   else "") + "</th>" for g, n in groups)
    h2 = "".join(f"<th title='{esc(s)}'>{esc(_short_label(info.loc[s]))}</th>" for s in scen)
    body = []
    for d in designs:
        cells = []
        for s in scen:
            r = t.loc[(d, s)]
            z = float(r["min_damping"]) if np.isfinite(r["min_damping"]) else None
            if r["status"] in ("pf-diverged", "no-equilibrium", "error"):
                txt = {"pf-diverged": "pf", "no-equilibrium": "eq"}.get(r["status"], "err")
                z = None
            else:
                txt = "—" if z is None else f"{100 * z:.1f}"
            unst = (r["status"] not in ("pf-diverged", "no-equilibrium", "error")
                    and np.isfinite(r["spectral_abscissa"]) and r["spectral_abscissa"] >= 0)
            if unst:
                txt += "!"
            what = _STATUS_WORDS.get(r["status"], "")
            tip = f"{d} at {s}: " + (f"least damping {_pct(z, 2)}" if z is not None
                                     else what or "no figure")
            if z is not None and what:
                tip += f"; {what}"
            u = links.get((d, s))
            inner = f"<a href='{esc(u)}'>{esc(txt)}</a>" if u else esc(txt)
            cls = "unst" if unst else ""
            cells.append(f"<td class='{cls}' style='background-color:{_zeta_css(z)};"
                         f"color:{_zeta_text(z)}' title='{esc(tip)}'>{inner}</td>")
        body.append(f"<tr><th class='l'>{esc(d)}</th>{''.join(cells)}</tr>")
    return (f"<table class='t hm'><tr><th rowspan='2'>design</th>{h1}</tr><tr>{h2}</tr>"
            f"{''.join(body)}</table>")


HEATMAP_CAPTION = (
    "Least damping ratio (%) of the 0.05–4 Hz modes, full model linearized at each "
    "condition with the design in its slots. Rows: designs, best worst case first; "
    "columns: the base point, then each topology by the share of the swept load at node "
    "1. Colour steps at 0, 2.5, 5, 7.5, 10, 15 and 20 %: red below 5 %, yellow 5–10 %, "
    "blue above 10 %. pf: no power-flow solution; eq: no equilibrium within the control "
    "limits; ! and hatched: the linearized loop is unstable. A cell links to the "
    "responses at its condition.")


def write_responses(res: SweepResult, out: Path, *, gen: str, colors: Mapping[str, str],
                    base_trajectories: Mapping[str, pd.DataFrame] | None = None,
                    title: str = "") -> dict[tuple[str, str], str]:
    """Write ``responses.html`` and one ``resp_<scenario>.png`` per condition with kept
    trajectories: per condition its runs in a table (status, least damping, inter-area
    mode, IN_Pg) and ΔPg and Δω of ``gen`` per design beside the no-PSS trace.

    Parameters
    ----------
    res : SweepResult
    out : Path
        The report folder.
    gen : str
        The generator drawn.
    colors : mapping design → colour
    base_trajectories : mapping design → DataFrame, optional
        The base point's runs where the sweep kept none (re-simulated by the report).
    title : str

    Returns
    -------
    dict
        ``{(design, scenario): "responses.html#sc-..."}`` for every run drawn.
    """
    from pssynth.assess import report_figures as rf
    from pssynth.assess.sweep import _slug

    esc = html.escape
    t = res.table
    names = res.design_names
    base_sc = res.settings["base_point"]["scenario"]
    links: dict[tuple[str, str], str] = {}
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{esc(title)}: "
             f"responses</title><style>{_CSS}</style></head><body>"
             f"<h1>{esc(title)}: responses per condition</h1>"
             "<p><a href='index.html'>back to the report</a> · "
             "<a href='index.html#heatmap'>heat map</a></p>"
             f"<p>ΔPg of {esc(gen)} on its machine base and its speed against the centre of "
             "inertia after each condition's fault, one row per design beside the no-PSS "
             "trace (dashed); each column on one axis framed on the swing from "
             f"{rf.POST_FAULT_S:g} s after the clearing (runs that lost synchronism left "
             "out of the framing), the fault shaded and its dip clipped.</p>"]
    for sc in rf.scenario_order(t):
        rows = t[t["scenario"] == sc].set_index("design")
        trajs = {n: res.trajectory(sc, n) for n in names}
        trajs = {n: x for n, x in trajs.items() if not x.empty}
        if sc == base_sc and not trajs and base_trajectories:
            trajs = dict(base_trajectories)
        anchor = scenario_anchor(sc)
        r0 = rows.iloc[0]
        parts.append(f"<h2 id='{anchor}'>{esc(sc)}</h2><p class='note'>"
                     f"{esc(str(r0['topology']))} topology, "
                     + ("the case's own load split" if bool(r0["is_base"]) or
                        pd.isna(r0["load_share"]) else
                        f"{100 * float(r0['load_share']):g} % of the swept load at node 1")
                     + f"; {esc(str(r0['disturbance']))}.</p>")
        tab = pd.DataFrame([{
            "design": n, "status": _STATUS_WORDS.get(rows.loc[n, "status"], "ok"),
            "least damping": _pct(rows.loc[n, "min_damping"], 2),
            "inter-area f (Hz) / ζ": (f"{rows.loc[n, 'interarea_f_hz']:.3f} / "
                                      f"{_pct(rows.loc[n, 'interarea_zeta'])}"
                                      if np.isfinite(rows.loc[n, "interarea_f_hz"])
                                      else "—"),
            "IN_Pg": _fmt(rows.loc[n, "IN_Pg"], 3),
            "response": "below" if n in trajs else "none"} for n in names])
        parts.append(_table_html(tab))
        if not trajs:
            parts.append("<p>No response kept for this condition"
                         + (" (no run reached its end)." if not rows["status"].isin(
                             SIMULATED + ("unstable-transient",)).any() else
                            " (the sweep kept the base point's trajectories only).")
                         + "</p>")
            continue
        info = rf.traces(trajs, gen, res.case)
        t0 = next(iter(trajs.values()))["t_s"].to_numpy()
        ev = rf.event_times(t0)
        if ev:
            t_on, t_clear = ev[0], (ev[1] if len(ev) > 1 else ev[0])
        else:
            t_on = t_clear = float(t0[0])
        notes = {n: _STATUS_WORDS[rows.loc[n, "status"]] for n in trajs
                 if rows.loc[n, "status"] in _STATUS_WORDS}
        frame = [n for n in trajs if rows.loc[n, "status"] in SIMULATED]
        f = rf.fig_scenario_responses(
            info, names, colors, out / f"resp_{_slug(sc)}.png", gen=gen,
            title=f"{res.settings['case']}, {sc}: {gen} after the fault", t_on=t_on,
            t_clear=t_clear, notes=notes, frame_by=frame)
        parts.append(f"<figure><img src='{f}' alt='responses at {esc(sc)}'></figure>")
        for n in trajs:
            links[(n, sc)] = f"responses.html#{anchor}"
    parts.append("</body></html>")
    atomic_write_text(out / "responses.html", "\n".join(parts) + "\n")
    return links


def slow_modes_html(modes: Mapping[str, Any], names: Sequence[str]) -> str:
    """The slow-mode table (:mod:`pssynth.assess.slow_modes`) of the base point: a row per
    slow mode without PSS, a column per design (moved modes in bold), the modes a design
    adds last; then the sentences."""
    from pssynth.assess import slow_modes as sm

    esc = html.escape
    tab = sm.slow_mode_table(modes, NO_PSS)
    cols = [n for n in names if n != NO_PSS and n in modes]
    head = "<tr><th>mode (main states)</th><th>no PSS</th>" + "".join(
        f"<th>{esc(n)}</th>" for n in cols) + "</tr>"
    body = []
    for r in tab["rows"]:
        cells = []
        for n in cols:
            e = r["designs"].get(n)
            if e is None:
                cells.append("<td>—</td>")
                continue
            txt = esc(sm.describe(e["eigenvalue"]))
            if not e["slow"]:
                txt += " (no longer slow)"
            cells.append(f"<td><b>{txt}</b></td>" if e["moved"] else f"<td>{txt}</td>")
        body.append(f"<tr><td class='l'>{esc(r['family'])}</td>"
                    f"<td>{esc(sm.describe(r['reference']))}</td>{''.join(cells)}</tr>")
    add = "".join(
        "<td class='l'>" + (esc("; ".join(f"{sm.describe(lam)} ({f})" for lam, f in zip(
            tab["added"][n], tab["added_families"][n]))) or "none") + "</td>"
        for n in cols)
    body.append(f"<tr><td class='l'><i>added by the design</i></td><td>—</td>{add}</tr>")
    words = " ".join(esc(x) for x in sm.slow_mode_words(tab))
    return (f"<p>{words}</p><table class='t slow'>{head}{''.join(body)}</table>"
            f"<p class='note'>Modes below {sm.SLOW_HZ:g} Hz (the real ones included) "
            f"decaying no faster than a {sm.MIN_TIME_CONSTANT_S:g} s time constant, at the "
            "base point, without PSS and followed into each design's closed loop by their "
            "participation factors; bold: moved by more than max(0.02 1/s, 5 % of |λ|). "
            "The least-damping figure of the verdict reads only the 0.05–4 Hz oscillatory "
            "modes; these show in a response as a slow excursion.</p>")


def base_modes(res: SweepResult) -> dict[str, Any]:
    """Modal analyses at the base point (the case as loaded): no PSS and each design."""
    if res.case is None:
        return {}
    from pssynth.powersys import linearize, solve_power_flow
    from pssynth.powersys.modal import modal_analysis

    case = res.case
    pf = solve_power_flow(case)
    areas = {g.name: case.bus(g.bus).area for g in case.generators}
    ref = case.slack_generator.name
    out = {}
    for name, k in [(NO_PSS, None), *((n, d.controllers) for n, d in
                                       zip(res.design_names[1:], res.designs))]:
        try:
            out[name] = modal_analysis(linearize(case, pf, pss=_pss_map(case, k),
                                                 angle_reference=ref), areas=areas)
        except (PssynthError, np.linalg.LinAlgError):
            continue    # no equilibrium or no eigenvalues: the sweep table says why
    return out


_CSS = """body{font-family:sans-serif;max-width:1200px;margin:auto;padding:1em;color:#222}
table.t{border-collapse:collapse;font-size:12px;margin:.5em 0}
table.t td,table.t th{border:1px solid #ccc;padding:2px 6px;text-align:right}
table.verdict{font-size:13px} table.verdict td.l{text-align:left;max-width:22em}
table.verdict tr.np td{color:#555;font-style:italic}
figure{margin:1em 0} figcaption{font-size:13px;color:#444} img{max-width:100%}
.fail{color:#a00} code{background:#f3f3f3} .note{font-size:12px;color:#555}
details{margin:.4em 0} summary{cursor:pointer;font-weight:bold}
nav a{margin-right:1em}
table.hm{font-size:14px} table.hm td{text-align:center;min-width:3.2em;padding:0}
table.hm td a{color:inherit;display:block;padding:4px 6px;text-decoration:none}
table.hm td a:hover{outline:2px solid #000}
table.hm td.unst{background-image:repeating-linear-gradient(45deg,rgba(0,0,0,.4) 0 2px,
rgba(255,255,255,.45) 2px 4px,transparent 4px 8px);font-weight:bold} table.hm th.l,table.t td.l{text-align:left}"""


def write_report(results: SweepResult | str | os.PathLike, out_dir: str | os.PathLike, *,
                 designs: Sequence[Design] | None = None,
                 failed_designs: Mapping[str, str] | None = None,
                 title: str | None = None,
                 design_files: Mapping[str, str] | None = None,
                 design_times: Mapping[str, float] | None = None) -> Path:
    """Write ``index.html``, ``summary.json`` and the PNG figures of a sweep to ``out_dir``.

    The page leads with the verdict (the modes of concern, the designs ranked by their
    worst-case least damping, where it binds, the base-point figure, the design's own
    claim, the certificate where the method has one, the time to design), then the
    design × scenario heat map (each cell with a trajectory links to the responses at
    its condition on ``responses.html``), the post-fault responses (ΔPg on the machine
    base, Δω; slow excursions in words), the slow modes, then the sweep details.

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
    design_files : mapping name → path, optional
        The design files for ``summary.json`` (relative to ``out_dir``); default, when
        ``results`` is a folder, its ``designs/*.json``.
    design_times : mapping name → seconds, optional
        Time to design; default each design's ``timings["total_s"]``.

    Returns
    -------
    Path
        The ``index.html`` written (``responses.html`` beside it).
    """
    from pssynth.assess.summary import case_summary, write_summary
    from pssynth.assess.summary import design_files as _files

    res = results if isinstance(results, SweepResult) else SweepResult.load(results)
    if designs is not None:
        res = SweepResult(table=res.table, settings=res.settings,
                          trajectories=res.trajectories, case=res.case,
                          designs=tuple(designs))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if design_files is None:
        design_files = _files(res, out, None if isinstance(results, SweepResult) else results)
    summ = case_summary(res, design_files)
    write_summary(out / "summary.json", {res.settings["case"]: summ})
    pg = _Page(res, out, title or f"pssynth assessment: {res.settings['case']}")
    parts = _head_html(pg)
    # responses first (their files are the links of the verdict and heat map)
    resp = _response_figures(pg)
    links = scenario_links(resp.cell_links)
    parts.append("<h2 id='verdict'>Verdict</h2>")
    parts.append(verdict_html(res, summ, failed=failed_designs, times=design_times,
                              link=links))
    parts += _heatmap_section(pg, summ, resp.cell_links)
    parts += _response_section(pg, resp)
    modes = base_modes(res)
    parts += _slow_section(pg, modes)
    parts += _details_section(pg)
    parts += _eigenvalue_section(pg, modes)
    parts += _designs_section(pg)
    parts += _scenario_tables(pg, links)
    parts += _settings_section(pg)
    parts.append("<details><summary>Case data</summary>" + _case_summary(res.case)
                 + "</details>")
    parts.append("</body></html>")
    path = out / "index.html"
    atomic_write_text(path, "\n".join(parts) + "\n")
    return path


class _Page:
    """What every section of the report page reads: the sweep, the output folder, the
    design names and colours, the observed generator."""

    def __init__(self, res: SweepResult, out: Path, title: str):
        self.res, self.out, self.title = res, out, title
        self.s = res.settings
        self.names = res.design_names
        self.design_by_name = dict(zip(self.names[1:], res.designs))
        self.colors = {n: _color(self.names, n) for n in self.names}
        self.gen = self.s.get("observed_generator") or "G2"


@dataclass(frozen=True)
class _Responses:
    """The base-point response figures: the traces (``info``, None without any), the
    figure file per design (and ``NO_PSS``: the grid of all), the clearing time, the
    links of the per-condition responses."""

    info: Mapping[str, Any] | None
    files: Mapping[str, str]
    t_clear: float | None
    cell_links: Mapping[tuple[str, str], str]


def _head_html(pg: _Page) -> list[str]:
    """The page's head, title, navigation and one-line description."""
    esc, s = html.escape, pg.s
    n_sc = len(s["scenarios"])
    return [f"<!doctype html><html><head><meta charset='utf-8'><title>{esc(pg.title)}"
            f"</title><style>{_CSS}</style></head><body><h1>{esc(pg.title)}</h1>",
            "<nav><a href='#verdict'>Verdict</a><a href='#heatmap'>Heat map</a>"
            "<a href='#response'>Responses</a><a href='responses.html'>Per condition</a>"
            "<a href='#slow'>Slow modes</a><a href='#details'>Sweep details</a>"
            "<a href='summary.json'>summary.json</a></nav>",
            f"<p>{esc(s['case'])}: {n_sc} conditions (load shares × topologies, and the "
            f"base point: {esc(s['base_point']['description'])}) × {len(pg.names)} "
            f"designs, {s['t_end_s']:g} s simulations.</p>"]


def _fault_times(res: SweepResult, trajs) -> tuple[float, float]:
    """(fault on, fault cleared) of the base-point trajectories (s)."""
    from pssynth.assess import report_figures as rf

    ev = rf.event_times(next(iter(trajs.values()))["t_s"].to_numpy())
    if ev:
        return ev[0], (ev[1] if len(ev) > 1 else ev[0])
    if res.case is not None:
        st = res.case.study
        return st.fault_t_s, st.fault_t_s + st.fault_duration_s
    return 0.0, 0.0


def _response_figures(pg: _Page) -> _Responses:
    """Draw the base-point responses (one figure per design, the grid of all) and write
    ``responses.html``."""
    from pssynth.assess import report_figures as rf

    res, s, out, gen, colors, names = pg.res, pg.s, pg.out, pg.gen, pg.colors, pg.names
    trajs = _base_trajectories(res)
    base_sc = s["base_point"]["scenario"]
    files: dict[str, str] = {}
    info = rf.traces(trajs, gen, res.case) if trajs else None
    t_clear = None
    if info is not None:
        t_on, t_clear = _fault_times(res, trajs)
        for k, n in enumerate(names[1:]):
            if n in info["curves"]:
                pair = [x for x in (NO_PSS, n) if x in info["curves"]]
                files[n] = rf.fig_response(
                    info, pair, colors, out / f"response_{k:02d}.png", gen=gen,
                    title=f"{s['case']}, base point: {gen} with {n} and without PSS "
                          f"(ΔPg on the {info['base']})", t_on=t_on, t_clear=t_clear)
        shown = [n for n in names[1:] if n in info["curves"]]
        if shown:
            files[NO_PSS] = rf.fig_response_grid(
                info, shown, colors, out / "response_all.png", gen=gen,
                title=f"{s['case']}: ΔPg of {gen} after the base-point fault", t_on=t_on,
                t_clear=t_clear)
        elif NO_PSS in info["curves"]:
            files[NO_PSS] = rf.fig_response(
                info, [NO_PSS], colors, out / "response_all.png", gen=gen,
                title=f"{s['case']}, base point without PSS", t_on=t_on, t_clear=t_clear)
    cell_links = write_responses(
        res, out, gen=gen, colors=colors, title=pg.title,
        base_trajectories=trajs if res.trajectory(base_sc, NO_PSS).empty else None)
    return _Responses(info, files, t_clear, cell_links)


def _heatmap_section(pg: _Page, summ, cell_links) -> list[str]:
    """The design × condition heat map (figure file and HTML table)."""
    from pssynth.assess import report_figures as rf
    from pssynth.assess.summary import ranked

    order = [e["name"] for e in ranked(list(summ["designs"]))]
    fhm, _ = rf.fig_heatmap(pg.res.table, order, pg.out / "heatmap.png",
                            title=f"{pg.s['case']}: least damping ratio (%)\nof the "
                                  "0.05–4 Hz modes, full model linearized")
    return ["<h2 id='heatmap'>Least damping per design and condition</h2>",
            heatmap_html(pg.res.table, order, cell_links),
            f"<p class='note'>{HEATMAP_CAPTION} All responses: <a href='responses.html'>"
            f"responses.html</a>; the heat map as a figure: <a href='{fhm}'>{fhm}</a>.</p>"]


def _response_section(pg: _Page, resp: _Responses) -> list[str]:
    """The base-point responses: the grid, the slow excursions in words, per design."""
    from pssynth.assess import report_figures as rf

    esc, gen, info, names, files = html.escape, pg.gen, resp.info, pg.names, resp.files
    h = ["<h2 id='response'>Response to the base-point fault</h2>"]
    if info is None:
        return h + ["<p>No trajectory kept and none could be simulated.</p>"]
    if NO_PSS in files:
        h.append(f"<figure><img src='{files[NO_PSS]}' alt='responses'><figcaption>ΔPg of "
                 f"{esc(gen)} ({esc(info['base'])}) after the base-point fault, one panel "
                 "per design beside the no-PSS trace (dashed); the y-axis frames the swing "
                 "from 0.5 s after the clearing on, the fault (shaded) is clipped."
                 "</figcaption></figure>")
    sw, tab = slow_words(info, [n for n in names[1:] if n in info["curves"]], gen,
                         resp.t_clear)
    h.append("<p><b>Slow excursions (slower than the electromechanical swings).</b> "
             + " ".join(esc(x) for x in sw) + "</p>")
    if tab is not None:
        h.append("<details><summary>The slow part of ΔPg per design (measured)</summary>"
                 f"<p class='note'>The slow part is ΔPg from {rf.SLOW_AFTER_S:g} s after "
                 "the clearing on (the first swings passed) through "
                 "two 4 s moving averages (swings of 0.25 Hz and faster removed; 0.1 Hz "
                 "kept at about half, 0.05 Hz at 90 %); the faster swing is the rest (± "
                 "half its peak-to-peak).</p>" + _table_html(tab)
                 + "</details>")
    for k, n in enumerate(names[1:]):
        if n in files:
            h.append(f"<figure id='resp-{k:02d}'><img src='{files[n]}' alt='{esc(n)}'>"
                     f"<figcaption>ΔPg and Δω of {esc(gen)} with {esc(n)} and without PSS "
                     "(dashed), base point.</figcaption></figure>")
    return h


def _slow_section(pg: _Page, modes) -> list[str]:
    """The slow modes at the base point."""
    h = ["<h2 id='slow'>Slow modes at the base point</h2>"]
    if NO_PSS in modes:
        return h + [slow_modes_html(modes, pg.names)]
    return h + ["<p>No linearization at the base point (the case is not stored with the "
                "results).</p>"]


def _details_section(pg: _Page) -> list[str]:
    """The sweep's run summary and, over a load sweep, the damping and index figures."""
    esc, s, res, out = html.escape, pg.s, pg.res, pg.out
    base_sc = s["base_point"]["scenario"]
    h = ["<h2 id='details'>Sweep details</h2>",
         "<p>" + " ".join(esc(x) for x in status_words(res.table)) + f" {s['n_tasks']} "
         f"runs in {s['wall_s']:.1f} s wall time on {esc(s['executor'])}; baseline of IR: "
         f"<b>{esc(s['baseline'])}</b>; base point of IN: <b>{esc(base_sc)}</b>.</p>"]
    if not res.table["load_share"].notna().any():
        return h + ["<p>These results hold no load sweep (only the case's own operating "
                    "point); the indices per scenario are in the tables below.</p>"]
    f = fig_sweep(res, "min_damping", out / "damping_sweep.png", ref_line=0.05,
                  title="least damping ratio of the 0.05–4 Hz modes "
                        "(linearized closed loop)")
    h.append(f"<figure><img src='{f}'><figcaption>Least damping ratio over the sweep; "
             "dotted line ζ = 0.05.</figcaption></figure>")
    others = [n for n in pg.names if n != s["baseline"]]
    f_ir = fig_sweep(res, "IR", out / "ir_sweep.png", designs=others,
                     title=f"IR = I_design / I_{s['baseline']} (5.23); "
                           "below 1 beats the baseline")
    f_in = fig_sweep(res, "IN", out / "in_sweep.png",
                     title="IN = I(point) / I(base point) (5.52); near or below 1 is "
                           "robust")
    h.append("<details><summary>Transient indices over the sweep (IR, IN)</summary>"
             f"<figure><img src='{f_ir}'><figcaption>Index ratios IR (5.23) against "
             f"{esc(s['baseline'])}, intact (top) and tie circuit out (bottom)."
             f"</figcaption></figure><figure><img src='{f_in}'><figcaption>Normalised "
             "indices IN (5.52) per design.</figcaption></figure></details>")
    return h


def _eigenvalue_section(pg: _Page, modes) -> list[str]:
    """The s-plane figure of every design at the base point."""
    esc = html.escape
    h = ["<details><summary>Eigenvalues at the base point</summary>"]
    for k, n in enumerate(pg.names[1:]):
        d = pg.design_by_name.get(n)
        if d is None:
            continue
        try:
            f = fig_s_plane(pg.res, d, n, pg.out / f"splane_{k:02d}.png", modes)
        except Exception as exc:  # noqa: BLE001 - any failure of one figure is reported
            h.append(f"<p class='fail'>s-plane of {esc(n)}: {esc(str(exc))}</p>")
            continue   # on the page in its place; the rest of the report is still written
        if f:
            h.append(f"<figure><img src='{f}'><figcaption>s-plane (upper half, frequency in "
                     f"Hz) at the base point: no PSS (x) and {esc(n)} (o), with ζ = 0.05, "
                     "0.1, 0.2 lines.</figcaption></figure>")
    return h + ["</details>"]


def _designs_section(pg: _Page) -> list[str]:
    """Every design's controllers and certificate."""
    esc, t = html.escape, pg.res.table
    h = ["<details><summary>Designs: controllers and certificates</summary>"]
    for n in pg.names[1:]:
        d = pg.design_by_name.get(n)
        if d is None:
            continue
        h.append(f"<h3>{esc(n)} (method {esc(d.method)}, designed on {esc(d.case)})</h3>")
        h.append(_table_html(controller_rows(d)))
        b = t[(t["design"] == n) & t["is_base"].astype(bool)]
        h.append(_table_html(pd.DataFrame([certificate_row(d, b.iloc[0].to_dict() if len(b)
                                                           else None)])))
    return h + ["</details>"]


def _scenario_tables(pg: _Page, links: Mapping[str, str]) -> list[str]:
    """The scenario × design tables of the least damping, IN_Pg and IR_Pg, and the runs
    without a clean result."""
    from pssynth.assess import report_figures as rf

    esc, t, names = html.escape, pg.res.table, pg.names
    scen = rf.scenario_order(t)
    h = ["<details><summary>Scenario table (least damping, IN_Pg, IR_Pg, status)</summary>"
         "<p>The full table is <code>results.csv</code> of the results folder.</p>"]
    for col, digits in (("min_damping", 4), ("IN_Pg", 3), ("IR_Pg", 3)):
        p = t.pivot(index="scenario", columns="design", values=col).loc[scen, names]
        p = p.map(lambda v: _fmt(v, digits)).reset_index()
        p["scenario"] = [f"<a href='{links[x]}'>{esc(x)}</a>" if x in links else esc(x)
                         for x in p["scenario"]]
        h.append(f"<h4>{col}</h4>" + p.to_html(index=False, escape=False, border=0,
                                                classes="t", na_rep="—"))
    bad = t[t["status"] != "ok"][["scenario", "design", "status", "reason"]]
    if not bad.empty:
        h.append("<h4>Scenarios without a clean result (never dropped)</h4>"
                 + _table_html(bad))
    return h + ["</details>"]


def _settings_section(pg: _Page) -> list[str]:
    """The sweep's settings and the package versions."""
    s = pg.s
    keys = ["case", "t_end_s", "step_s", "kind", "first_swing_window_s", "settle_tail_s",
            "settle_rel", "executor", "workers", "wall_s", "cpu_s_tasks",
            "load_average_start", "cpu_count", "platform", "python", "created"]
    vers = dict(s.get("versions", {}))
    for d in pg.res.designs:
        vers.update({k: v for k, v in (d.versions or {}).items() if k not in vers})
    return ["<details><summary>Settings and versions</summary>",
            _table_html(pd.DataFrame([{"setting": k, "value": _fmt(s.get(k))}
                                      for k in keys])),
            _table_html(pd.DataFrame([{"package": k, "version": v}
                                      for k, v in vers.items()])),
            "</details>"]
