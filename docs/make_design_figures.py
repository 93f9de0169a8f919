"""ΔPg of G2 after the standard fault with and without each design (Figs. 5.2-style).

Run ``python docs/make_design_figures.py [--nbo]`` (one command regenerates all); for
each LMI method on its case (Sec. 5.2: static on two-area; Secs. 5.3-5.5: dynamic,
h2hinf, homotopy on two-area-weak) it writes

- ``docs/dpg_g2_<method>.png`` (no PSS vs the design, standard fault at bus 6);
- for h2hinf also ``docs/dpg_g2_h2hinf_tie_out.png`` (one tie circuit out, design kept);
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
from pssynth.assess.designs import closed_loop_check, run_design
from pssynth.powersys import Fault, simulate, solve_power_flow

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


def _plot(case, designs, fname, title_extra=""):
    pf = solve_power_flow(case)
    st = case.study
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), height_ratios=(1.0, 1.0))
    t_clear = st.fault_t_s + st.fault_duration_s
    lo = hi = 0.0
    runs = [("no PSS", None)] + list(designs.items())
    for label, ctrls in runs:
        tr = simulate(case, pf, events=[_fault(case)], t_end_s=st.t_end_s, pss=ctrls)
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


def _modes_rows(case, d):
    ol = closed_loop_check(case, None)
    cl = d.certificate["full_model_check"] if d is not None else None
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
        if c.get("xi") is not None:
            facts.append(f"- ξ_i (default H_i = M_i) = "
                         + ", ".join(f"{x:.4g}" for x in c["xi"])
                         + f"; ξ_i ≥ 1: {c.get('xi_at_least_1')} (nominal stability "
                         f"certified by {c.get('nominal_certified_by')})")
        for key in ("gamma", "hinf_norm", "h2_norm", "gamma_star", "ratio_to_centralized",
                    "route", "stop_reason"):
            if c.get(key) is not None:
                v = c[key]
                facts.append(f"- {key}: {v:.4g}" if isinstance(v, float) else f"- {key}: {v}")
        if m == "dynamic":
            facts.append("- convergence log (Table 5.3): outer iteration, inner "
                         "iterations, tr(XY), objective, time (s)")
            for e in d.log:
                if "trace_XY" in e and e.get("trace_XY") is not None:
                    facts.append(f"  - {e['iteration']}, {e['inner_iterations']}, "
                                 f"{e['trace_XY']:.6f}, {e['objective']:.4f}, "
                                 f"{e['time_s']:.2f}")
        md += facts + [""] + _modes_rows(case, d) + [""]
        _plot(case, {m: d.controllers}, f"dpg_g2_{m}.png")
        md.append(f"![ΔPg of G2, {m}](dpg_g2_{m}.png)")
        md.append("")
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
