"""Regenerate docs/robust_envelope.md: every design judged by its worst case over the
operating envelope (`--scenarios sweep`: 9 load shares x {intact, one tie circuit out}
plus the base point, infeasible points skipped), from a fresh linearization of the full
model with the PSSs in their slots, beside the open loop and the multi-scenario tune.

    python docs/make_robust_envelope.py [--cases two-area two-area-weak] [--starts 3]

Takes about 40 minutes on one core (each tune over the sweep ~2 min, the 12-start
limit of the PSS1A structure ~5 min, the LMI designs over the sweep 1-4 min each).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from pssynth import cases
from pssynth.assess.designs import run_design
from pssynth.assess.designs_tune import envelope_check
from pssynth.assess.scenario_sets import design_points, parse_scenarios
from pssynth.errors import PssynthError

H2_ZETA = {"two-area": [0.07], "two-area-weak": [0.04]}
#: h2hinf with two lead-lag stages (lags fixed at 0.02 s) and a 10 s washout
H2_TWO_STAGE = {"t2_s": 0.02, "t4_s": 0.02, "tw_s": 10.0, "zeta_min": 0.08}
STRUCTURE_LIMITS = (
    ("limit of Algorithm I's structure (gain, lead-lag 0.154/0.033 s, Tw 1.4 s)",
     {"structure": "gain", "tw_s": 1.4}),
    ("limit of Algorithms IV-V's structure (K, T1; T2 = 0.29 s, Tw 1.4 s)",
     {"structure": "lead-lag", "t2_s": 0.29, "tw_s": 1.4}),
    ("limit of tune's own PSS1A structure (12 starts, lead/lag ratio <= 50, lags <= 3 s)",
     {"starts": 12, "ratio_bounds": (0.02, 50.0), "lag_bounds_s": (0.01, 3.0)}))
BASE_DESIGNS = {"two-area": [("static", {}), ("conventional", {})],
                "two-area-weak": [("h2hinf", {"t2_s": 0.29}), ("homotopy", {"order": 2}),
                                  ("conventional", {})]}


def _row(name, env, t_s, note=""):
    sc = env["scenarios"]
    unstable = [k for k, c in sc.items() if not c["stable"]]
    base = sc.get("base", {}).get("min_damping", float("nan"))
    return (f"| {name} | {100 * env['worst_min_damping']:.2f} | {env['binding_scenario']} | "
            f"{100 * base:.2f} | {len(unstable)} | {t_s:.0f} | {note} |")


def _slow_modes(pts) -> str:
    """The open loop's least-damped 0.05-4 Hz mode that is not electromechanical (the
    exciter-field modes), over the points: a mode a speed-input PSS sees weakly."""
    from pssynth.powersys import linearize
    from pssynth.powersys.modal import modal_analysis

    worst = (np.inf, "", np.nan)
    for p in pts:
        lin = linearize(p.case, p.pf, angle_reference=p.case.slack_generator.name)
        m = modal_analysis(lin, areas={g.name: p.case.bus(g.bus).area
                                       for g in p.case.generators})
        for i, lam in enumerate(m.eigenvalues):
            if lam.imag > 0 and 0.05 <= m.f_hz[i] <= 4.0 and m.kind[i] == "other" \
                    and m.zeta[i] < worst[0]:
                worst = (float(m.zeta[i]), p.label, float(m.f_hz[i]))
    return (f"Open loop, least-damped mode that is not electromechanical (exciter-field, "
            f"participation in e'_q and the exciter states): {100 * worst[0]:.2f} % at "
            f"{worst[2]:.3f} Hz ({worst[1]}). Every design must damp these modes too: the "
            "figures above are the least damping of all 0.05-4 Hz modes.")


def _nonlinear_proof(case, designs: dict) -> list[str]:
    """The assessment's fault runs over the envelope with each robust design."""
    from pssynth.assess.scenarios import standard_sweep
    from pssynth.assess.sweep import evaluate

    t0 = time.perf_counter()
    import dataclasses

    named = [dataclasses.replace(d, label=k) for k, d in designs.items()]
    res = evaluate(case, named, standard_sweep(case), workers=1, keep_trajectories="none")
    tab = res.table
    out = ["", f"Nonlinear proof (the assessment: standard fault, 30 s simulations over the "
           f"18 sweep points and the base point; {time.perf_counter() - t0:.0f} s):", "",
           "| design | simulated ok | unstable-transient | other statuses | worst IN_Pg "
           "| median IN_Pg |", "|---|---|---|---|---|---|"]
    for dn in res.design_names:
        r = tab[tab["design"] == dn]
        st = r["status"].value_counts().to_dict()
        inpg = r["IN_Pg"].dropna() if "IN_Pg" in r else []
        other = {k: v for k, v in st.items() if k not in ("ok", "unstable-transient")}
        out.append(f"| {dn} | {st.get('ok', 0)} | {st.get('unstable-transient', 0)} | "
                   f"{', '.join(f'{k} {v}' for k, v in other.items()) or '–'} | "
                   f"{(inpg.max() if len(inpg) else float('nan')):.2f} | "
                   f"{(inpg.median() if len(inpg) else float('nan')):.2f} |")
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", nargs="+", default=["two-area", "two-area-weak"])
    ap.add_argument("--starts", type=int, default=3)
    ap.add_argument("--h2-zeta", type=float, nargs="*", default=None,
                    help="zeta_min of the multi-model h2hinf designs over the sweep "
                         "(default: 0.08 on two-area; 0.04 on two-area-weak, below the "
                         "4.8 %% its structure reaches there at best)")
    ap.add_argument("--no-nonlinear", dest="nonlinear", action="store_false",
                    help="skip the fault runs of the robust designs")
    ap.add_argument("-o", default=str(Path(__file__).with_name("robust_envelope.md")))
    a = ap.parse_args()
    out = ["# Designs judged over the operating envelope", "",
           "Generated by `docs/make_robust_envelope.py`. Envelope: `--scenarios sweep` (the "
           "base point, 9 load shares × {intact, one tie circuit out}); points without a "
           "power flow or an equilibrium are skipped. Every figure is the least damping "
           "ratio of the 0.05–4 Hz modes (controller modes included) of a fresh "
           "linearization of the full model with the PSSs in their slots "
           "(`pssynth modes CASE --design D --load-share S [--outage tie]` gives the same "
           "numbers).", ""]
    for name in a.cases:
        case = cases.load(name)
        pts, skipped = design_points(case, parse_scenarios("sweep", case))
        out += [f"## {name}", "",
                f"{len(pts)} feasible points; skipped: "
                + ", ".join(f"{s} ({r.split(':')[0]})" for s, r in skipped), "",
                "| design | worst-case least damping (%) | binding scenario | base point (%) "
                "| unstable points | design time (s) | note |",
                "|---|---|---|---|---|---|---|"]
        out.append(_row("no PSS", envelope_check(pts, None), 0.0))
        robust = {}
        for label, spec, starts in (("tune, --scenarios sweep", "sweep", a.starts),
                                    ("tune, base point only", "base", a.starts)):
            t0 = time.perf_counter()
            d = run_design(case, "tune", scenarios=spec, starts=starts,
                           require_certified=False)
            t = time.perf_counter() - t0
            env = envelope_check(pts, d.controllers)
            gains = ", ".join(f"{p['K']:.2f}" for p in d.parameters.values())
            out.append(_row(label, env, t, f"gains K = {gains}"))
            print(name, label, env["worst_min_damping"], t, flush=True)
            if spec == "sweep":
                sweep_design = d
                robust["tune"] = d
        h2_runs = [(f"h2hinf, --scenarios sweep --zeta-min {z:g}", {"zeta_min": z})
                   for z in (a.h2_zeta if a.h2_zeta is not None else H2_ZETA.get(name, [0.05]))]
        h2_runs.append(("h2hinf, two stages (--t2 0.02 --t4 0.02 --tw 10), --scenarios "
                        "sweep --zeta-min 0.08", H2_TWO_STAGE))
        for label, opts in h2_runs:
            t0 = time.perf_counter()
            zmin = opts["zeta_min"]
            try:
                d = run_design(case, "h2hinf", scenarios="sweep", require_certified=False,
                               **opts)
            except PssynthError as exc:
                out.append(f"| {label} | – | – | – | – | {time.perf_counter() - t0:.0f} | "
                           f"failed: {str(exc)[:160]} |")
                print(name, label, "failed", exc, flush=True)
                continue
            env = envelope_check(pts, d.controllers)
            c = d.certificate
            out.append(_row(label, env, time.perf_counter() - t0,
                            f"worst-case ‖T‖∞ {c.get('hinf_norm', float('nan')):.3g}; "
                            f"certified {c.get('certified')}"))
            print(name, label, env["worst_min_damping"], flush=True)
            robust[("h2hinf two-stage" if "t4_s" in opts else "h2hinf")
                   + f" zeta {zmin:g}"] = d
        for label, kw in STRUCTURE_LIMITS:
            t0 = time.perf_counter()
            d = run_design(case, "tune", scenarios="sweep", require_certified=False, **kw)
            env = envelope_check(pts, d.controllers)
            out.append(_row(label, env, time.perf_counter() - t0,
                            "the best this structure reaches over the sweep (tune)"))
            print(name, label, env["worst_min_damping"], flush=True)
        for method, opts in BASE_DESIGNS.get(name, []):
            t0 = time.perf_counter()
            try:
                d = run_design(case, method, **opts)
            except PssynthError as exc:
                out.append(f"| {method} (base point) | – | – | – | – | "
                           f"{time.perf_counter() - t0:.0f} | failed: {str(exc)[:120]} |")
                continue
            env = envelope_check(pts, d.controllers)
            out.append(_row(f"{method} (base point)", env, time.perf_counter() - t0))
            print(name, method, env["worst_min_damping"], flush=True)
        out += ["", _slow_modes(pts)]
        if a.nonlinear and robust:
            out += _nonlinear_proof(case, robust)
        out += ["", f"Tuned PSS1A parameters over the sweep ({name}; washout "
                f"{sweep_design.settings['tw_s']:g} s):", "",
                "| unit | K | T1 (s) | T2 (s) | T3 (s) | T4 (s) |", "|---|---|---|---|---|---|"]
        for g, p in sweep_design.parameters.items():
            out.append(f"| {g} | {p['K']:.3f} | {p['T1_s']:.3f} | {p['T2_s']:.3f} | "
                       f"{p['T3_s']:.3f} | {p['T4_s']:.3f} |")
        cert = sweep_design.certificate
        out += ["", "Per scenario with the sweep design (full model):", "",
                "| scenario | least damping (%) | its mode (Hz) | inter-area (Hz, %) |",
                "|---|---|---|---|"]
        for k, c in cert["per_scenario"].items():
            out.append(f"| {k} | {100 * c['min_damping']:.2f} | "
                       f"{c.get('min_damping_f_hz', float('nan')):.3f} | "
                       f"{c['interarea_f_hz']:.3f}, {100 * c['interarea_zeta']:.2f} |")
        out.append("")
    Path(a.o).write_text("\n".join(out) + "\n", encoding="utf-8")
    print("wrote", a.o)


if __name__ == "__main__":
    main()
