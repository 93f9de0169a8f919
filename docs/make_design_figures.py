"""ΔPg of G2 after the standard fault with and without each design (Figs. 5.2-style).

Run ``python docs/make_design_figures.py`` (one command regenerates all); for
each LMI method on its case (Sec. 5.2: static on two-area; Secs. 5.3-5.5: dynamic,
h2hinf, homotopy on two-area-weak) it writes

- ``docs/dpg_g2_<method>.png`` (no PSS vs the design, standard fault at bus 6);
- for h2hinf also ``docs/dpg_g2_h2hinf_tie_out.png`` (one tie circuit out, design kept);
- ``docs/dpg_g2_<method>_small.png``: the same comparison after a small disturbance
  (a 20 MW step of load L7 at 1 s), where the exciters stay inside their limits and the
  linear design's damping shows; the markdown gives, for the fault run, the share of
  1.2-8 s each regulator spends on a limit (VR for DC1A) with and without the design;
- for static also the NBO baseline (Appendix B): its gains, modes,
  ``docs/dpg_g2_static_nbo.png`` and IR = I_LMI / I_NBO at the base point;
- ``docs/designs_power.md``: the controller tables (Tables 5.1-5.5 formats), the
  certificates (ξ_i / γ), run time and the closed-loop modes against no PSS.

A design that fails is reported with its typed error in the markdown, never hidden.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from pssynth import cases
from pssynth.assess.designs import closed_loop_check, design_dynamic, run_design
from pssynth.errors import NotUsefulError
from pssynth.powersys import Fault, LoadStep, simulate, solve_power_flow

OUT = Path(__file__).parent

#: method -> (case, options): the dissertation's section for each algorithm
PLAN = {
    "static": ("two-area", {}),
    "dynamic": ("two-area-weak", {"order": 2}),
    "h2hinf": ("two-area-weak", {"t2_s": 0.29}),
    "homotopy": ("two-area-weak", {"order": 2}),
}


def _fault(case):
    st = case.study
    return Fault(bus=st.fault_bus, t_on_s=st.fault_t_s, duration_s=st.fault_duration_s)


#: the small disturbance: a 20 MW step of this load at 1 s
SMALL_STEP = ("L7", 20.0)


def _limit_share(tr, t0=1.2, t1=8.0) -> dict[str, float]:
    """Share of [t0, t1] each generator's exciter regulator spends on a limit."""
    t = np.asarray(tr.t_s)
    sel = (t > t0) & (t < t1)
    out = {}
    for g in tr.generators:
        nm = f"{g}.exc.vr"
        if nm not in tr.state_names:
            continue
        v = np.asarray(tr.x[:, list(tr.state_names).index(nm)])[sel]
        lo, hi = float(v.min()), float(v.max())
        at = (np.abs(v - hi) < 1e-7) | (np.abs(v - lo) < 1e-7)
        out[g] = float(np.mean(at)) if hi - lo > 1e-6 else 0.0
    return out


def _limit_rows(case, trajs):
    """Regulator-limit shares of the fault runs ``trajs`` (label -> trajectory)."""
    ex = case.generators[0].exciter.values
    ka, vmax = ex["ka"], ex["vr_max_pu"]
    rows = [f"Share of 1.2-8 s of the fault run that each DC1A regulator output VR spends on "
            f"its limit (±{vmax:g} pu): with K_A = {ka:g} a voltage error of "
            f"{1000 * vmax / ka:.1f} mV already saturates it, so after the bolted fault the "
            "regulators spend part of the swing on their limits, where the loop is not the "
            "linear one the design was made for.", "",
            "| | " + " | ".join(g.name for g in case.generators) + " |",
            "|---" * (1 + len(case.generators)) + "|"]
    for label, tr in trajs.items():
        sh = _limit_share(tr)
        rows.append(f"| {label} | " + " | ".join(f"{100 * sh.get(g.name, 0.0):.0f} %"
                                                   for g in case.generators) + " |")
    return rows


def _plot_small(case, designs, fname):
    pf = solve_power_flow(case)
    load, dp = SMALL_STEP
    ev = [LoadStep(load=load, t_s=1.0, dp_mw=dp)]
    fig, ax = plt.subplots(figsize=(9, 3.6))
    shares = []
    for label, ctrls in [("no PSS", None)] + list(designs.items()):
        tr = simulate(case, pf, events=ev, t_end_s=15.0, pss=ctrls)
        kw = {"color": "k"} if ctrls is None else {}
        ax.plot(tr.t_s, tr.delta_of("G2.Pg"), lw=1.0, label=label, **kw)
        shares.append(max(_limit_share(tr, 1.0, 15.0).values(), default=0.0))
    ax.set_title(f"{case.name}: {dp:g} MW step of load {load} at 1 s (regulators on a limit "
                 f"{100 * max(shares):.0f} % of the time at most)", fontsize=10)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$\Delta P_g$ of G2 (pu, 100 MVA base)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(OUT / fname, dpi=130)
    plt.close(fig)


def _plot(case, designs, fname, title_extra=""):
    """ΔPg of G2 after the standard fault, no PSS and each design; returns the
    trajectories by label."""
    pf = solve_power_flow(case)
    st = case.study
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), height_ratios=(1.0, 1.0))
    t_clear = st.fault_t_s + st.fault_duration_s
    lo = hi = 0.0
    runs = [("no PSS", None)] + list(designs.items())
    trajs = {}
    for label, ctrls in runs:
        tr = simulate(case, pf, events=[_fault(case)], t_end_s=st.t_end_s, pss=ctrls)
        trajs[label] = tr
        y = tr.delta_of("G2.Pg")
        kw = {"color": "k"} if ctrls is None else {}
        for a in (ax, ax2):
            a.plot(tr.t_s, y, lw=1.0, label=label, **kw)
        post = y[np.asarray(tr.t_s) > t_clear + 0.5]
        lo, hi = min(lo, float(post.min())), max(hi, float(post.max()))
    pad = 0.1 * (hi - lo)
    ax2.set_ylim(lo - pad, hi + pad)
    ax2.set_title("zoom: 0.5 s after clearing onwards", fontsize=9)
    ax2.set_xlim(0, st.t_end_s)
    ax2.grid(True, alpha=0.3)
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel(r"$\Delta P_g$ of G2 (pu)")
    ax.set_ylabel(r"$\Delta P_g$ of G2 (pu, 100 MVA base)")
    ax.set_title(f"{case.name}{title_extra}: fault at bus {st.fault_bus}, {st.fault_t_s:g} s, "
                 f"cleared after {st.fault_duration_s * 1000:.0f} ms")
    ax.set_xlim(0, st.t_end_s)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(OUT / fname, dpi=130)
    plt.close(fig)
    return trajs


def _nbo_rows(case, d_static):
    """The Appendix B baseline beside Algorithm I: gains, modes, ΔPg and IR (5.23)."""
    from pssynth.assess.sweep import trajectory_indices

    t = time.perf_counter()
    d = run_design(case, "nbo")
    wall = time.perf_counter() - t
    gens = list(d.parameters)
    c = d.certificate
    s = d.settings
    rows = ["### NBO baseline (Appendix B) on two-area", "",
            f"Gradient-based minimisation (scipy, bounds ±{s['gain_bounds'][1]:g}, "
            f"Σ K_i² ≤ {s['gain_norm_sq_max']:g}) of the weighted deviations of Pg, Vt, Efd "
            f"(weights {s['weights']}) after the base-case fault, from K_i = {s['start']:g}, "
            f"{s['t_end_s']:g} s simulations; same washout and lead-lag as the LMI design. "
            f"Cost {c['cost_start']:.2f} → {c['cost']:.2f}; run time {wall:.1f} s.", "",
            "| | " + " | ".join(gens) + " |", "|---|" + "---|" * len(gens),
            "| K_i NBO | " + " | ".join(f"{d.parameters[g]['K']:.4f}" for g in gens) + " |",
            "| K_i LMI (static) | " + " | ".join(f"{d_static.parameters[g]['K']:.4f}"
                                                 for g in gens) + " |", ""]
    rows += _modes_rows(case, d) + [""]
    trajs = _plot(case, {"static (LMI)": d_static.controllers, "NBO": d.controllers},
                  "dpg_g2_static_nbo.png")
    rows += ["![ΔPg of G2, static and NBO](dpg_g2_static_nbo.png)", ""]
    st = case.study
    idx = {label: trajectory_indices(trajs[key], t0_s=st.fault_t_s)
           for label, key in (("static", "static (LMI)"), ("nbo", "NBO"))}
    rows += ["Index ratio at the base point, IR = I_LMI / I_NBO (5.23), indices (5.22) "
             f"over {st.fault_t_s:g}–{st.t_end_s:g} s:", "",
             "| | I_Pg | I_Vt | I_Efd |", "|---|---|---|---|"]
    for label in ("static", "nbo"):
        rows.append(f"| {label} | " + " | ".join(f"{idx[label][q]:.3f}"
                                                 for q in ("Pg", "Vt", "Efd")) + " |")
    rows.append("| IR | " + " | ".join(f"{idx['static'][q] / idx['nbo'][q]:.3f}"
                                       for q in ("Pg", "Vt", "Efd")) + " |")
    rows.append("")
    return rows


def _max_margin_rows(case, opts):
    """Algorithm III with the well-centred (max-margin) K_D instead of the least-norm one:
    does the robust criterion (5.35) admit feedback at the Algorithm II optimum?"""
    try:
        d = design_dynamic(case, k_step="max_margin", **opts)
    except NotUsefulError as exc:
        d = exc.design
    chk = d.certificate["full_model_check"]
    gains = [abs(float(np.ravel(k.D)[0])) + float(np.abs(k.C).sum())
             for k in d.controllers.values()]
    return ["Algorithm III with `k_step=\"max_margin\"` (the K_D of largest margin of "
            "(5.35) at the same Q* = Y*, ||K_i|| <= 100: the well-centred point a "
            "feasibility solver returns) gives local controllers with largest gain "
            f"{max(gains):.2g} and least ζ {chk['min_damping']:.5f}: the largest margin of the "
            "robust criterion is reached with (almost) no feedback, the controller states "
            "only get decoupled poles. With each machine a subsystem, the inter-area mode "
            "exists only through the interconnection M, which (5.35) bounds instead of "
            "damping; the criterion gives the PSS nothing to gain.", ""]


def _modes_rows(case, d):
    ol = closed_loop_check(case, None)
    cl = None if d is None else (d.certificate.get("full_model_check")
                                 or closed_loop_check(case, d.controllers))
    rows = ["| | spectral abscissa | least ζ (0.05–4 Hz) | inter-area f (Hz) | inter-area ζ |",
            "|---|---|---|---|---|",
            f"| no PSS | {ol['spectral_abscissa']:.4f} | {ol['min_damping']:.4f} | "
            f"{ol['interarea_f_hz']:.3f} | {ol['interarea_zeta']:.4f} |"]
    if cl is not None:
        rows.append(f"| design | {cl['spectral_abscissa']:.4f} | {cl['min_damping']:.4f} | "
                    f"{cl['interarea_f_hz']:.3f} | {cl['interarea_zeta']:.4f} |")
    return rows


def _fmt_poly(c):
    return "[" + ", ".join(f"{x:.4g}" for x in np.atleast_1d(c)) + "]"


def _controller_rows(method, d):
    gens = list(d.parameters)
    if method == "static":
        return ["| | " + " | ".join(gens) + " |", "|---|" + "---|" * len(gens),
                "| K_i | " + " | ".join(f"{d.parameters[g]['K']:.4f}" for g in gens) + " |",
                "| ξ_i | " + " | ".join(f"{x:.4f}" for x in d.certificate["xi"]) + " |"]
    if method == "h2hinf":
        return ["| | " + " | ".join(gens) + " |", "|---|" + "---|" * len(gens),
                "| K_i | " + " | ".join(f"{d.parameters[g]['K']:.4f}" for g in gens) + " |",
                "| T1_i (s) | " + " | ".join(f"{d.parameters[g]['T1_s']:.4f}" for g in gens)
                + " |", "| T2 (s) | " + " | ".join(f"{d.parameters[g]['T2_s']:.2f}"
                                                    for g in gens) + " |"]
    rows = ["| generator | K_i(s) (from the washout output) | poles | stable |", "|---|---|---|---|"]
    for g in gens:
        p = d.parameters[g]
        k = d.controllers[g]
        from scipy.signal import ss2tf
        if k.A.shape[0]:
            num, den = ss2tf(k.A, k.B, k.C, k.D)
            tf = f"{_fmt_poly(num[0])} / {_fmt_poly(den)}"
        else:
            tf = f"{float(np.ravel(k.D)[0]):.4g}"
        poles = ", ".join(f"{complex(a, b):.3g}" for a, b in p["poles"])
        rows.append(f"| {g} | {tf} | {poles} | {p['stable']} |")
    return rows


def main(methods=tuple(PLAN)) -> None:
    md = ["# LMI PSS designs on the two-area cases",
          "",
          "Generated by `python docs/make_design_figures.py`. Every closed-loop number is",
          "from a fresh linearization of the full model with the controllers in the PSS",
          "slots (`pssynth.assess.designs.closed_loop_check`), independent of the LMIs.",
          ""]
    for m in methods:
        cname, opts = PLAN[m]
        case = cases.load(cname)
        md += [f"## {m} on {cname}", ""]
        t = time.perf_counter()
        try:
            d = run_design(case, m, **opts)
        except NotUsefulError as exc:   # certified, but the damping does not move: shown
            d = exc.design
            md += [f"**Certified but NOT USEFUL** (`NotUsefulError`, the design the demo "
                   f"lists as failed): {exc}", ""]
            print(f"{m}: not useful: {exc}")
        except Exception as exc:  # a failed design is reported, not hidden
            md += [f"**FAILED** after {time.perf_counter() - t:.1f} s: "
                   f"`{type(exc).__name__}`: {exc}", ""] + _modes_rows(case, None) + [""]
            print(f"{m}: FAILED: {exc}")
            continue
        wall = time.perf_counter() - t
        c = d.certificate
        md += _controller_rows(m, d) + [""]
        facts = [f"- certified: {c.get('certified')}; run time {wall:.1f} s wall "
                 f"(design {d.timings.get('total_s', float('nan')):.1f} s)"]
        if m == "static":
            kl, kq = d.settings["gain_bounds"]
            facts.append(f"- gain bounds of Theorem 5.1: κ_L = {kl:g}, κ_Q = {kq:g}; fixed "
                         f"washout T_w = {d.settings['tw_s']:g} s and lead-lag T1 = "
                         f"{d.settings['t1_s']:g} s, T2 = {d.settings['t2_s']:g} s")
        if c.get("xi") is not None:
            facts.append("- ξ_i (default H_i = M_i) = "
                         + ", ".join(f"{x:.4g}" for x in c["xi"])
                         + f"; ξ_i ≥ 1: {c.get('xi_at_least_1')} (nominal stability "
                         f"certified by {c.get('nominal_certified_by')})")
        for key in ("gamma", "hinf_norm", "h2_norm", "gamma_star", "gamma_over_gamma_star",
                    "ratio_to_centralized", "lambda_reached", "route", "stop_reason"):
            if c.get(key) is not None:
                v = c[key]
                facts.append(f"- {key}: {v:.4g}" if isinstance(v, float) else f"- {key}: {v}")
        reg = c.get("damping_region")
        if reg:
            facts.append(f"- damping region: every oscillatory closed-loop eigenvalue with "
                         f"ζ ≥ {reg['zeta_min']:g} (real loop); least ζ {reg['least_zeta_before']:.4f}"
                         f" after the norm polish → {reg['least_zeta']:.4f} "
                         f"({'met' if reg['met'] else 'not met'})")
        if m == "dynamic":
            facts.append("- convergence log (Table 5.3): outer iteration, inner "
                         "iterations, tr(XY), objective, time (s)")
            for e in d.log:
                if "trace_XY" in e and e.get("trace_XY") is not None:
                    facts.append(f"  - {e['iteration']}, {e['inner_iterations']}, "
                                 f"{e['trace_XY']:.6f}, {e['objective']:.4f}, "
                                 f"{e['time_s']:.2f}")
        md += facts + [""] + _modes_rows(case, d) + [""]
        trajs = _plot(case, {m: d.controllers}, f"dpg_g2_{m}.png")
        md.append(f"![ΔPg of G2, {m}](dpg_g2_{m}.png)")
        md.append("")
        if any(g.exciter.model == "dc1a" for g in case.generators):
            md += _limit_rows(case, trajs) + [""]
        _plot_small(case, {m: d.controllers}, f"dpg_g2_{m}_small.png")
        md += [f"After a small disturbance ({SMALL_STEP[1]:g} MW step of {SMALL_STEP[0]}):",
               "", f"![ΔPg of G2, {m}, small disturbance](dpg_g2_{m}_small.png)", ""]
        if m == "static":
            md += _nbo_rows(case, d)
        if m == "dynamic":
            md += _max_margin_rows(case, opts)
        if m == "h2hinf":
            tie = cases.with_tie_circuit_out(case)
            _plot(tie, {m: d.controllers}, "dpg_g2_h2hinf_tie_out.png", " (tie circuit out)")
            md += ["With one tie circuit out (design unchanged):", ""]
            chk = closed_loop_check(tie, d.controllers)
            ol = closed_loop_check(tie, None)
            md += ["| | least ζ | inter-area f (Hz) | inter-area ζ |", "|---|---|---|---|",
                   f"| no PSS | {ol['min_damping']:.4f} | {ol['interarea_f_hz']:.3f} | "
                   f"{ol['interarea_zeta']:.4f} |",
                   f"| h2hinf | {chk['min_damping']:.4f} | {chk['interarea_f_hz']:.3f} | "
                   f"{chk['interarea_zeta']:.4f} |", "",
                   "![ΔPg of G2, h2hinf, tie out](dpg_g2_h2hinf_tie_out.png)", ""]
        print(f"{m}: done in {wall:.1f} s")
    (OUT / "designs_power.md").write_text("\n".join(md) + "\n")


if __name__ == "__main__":
    sel = [a for a in sys.argv[1:] if not a.startswith("-")]
    main(tuple(sel) if sel else tuple(PLAN))
