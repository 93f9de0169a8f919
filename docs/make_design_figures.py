"""ΔPg of G2 after the standard fault with and without each design (Figs. 5.2-style).

Run ``python docs/make_design_figures.py [--nbo]``; writes ``docs/<case>_dpg_g2_designs.png``
and ``docs/designs_<case>.md`` (the Table 5.1-style gains and the closed-loop modes).
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from pssynth import cases
from pssynth.assess.designs import closed_loop_check, run_design
from pssynth.powersys import Fault, simulate, solve_power_flow

OUT = Path(__file__).parent


def main(name: str = "two-area", methods=("static", "conventional")) -> None:
    case = cases.load(name)
    pf = solve_power_flow(case)
    st = case.study
    fault = Fault(bus=st.fault_bus, t_on_s=st.fault_t_s, duration_s=st.fault_duration_s)
    designs = {}
    for m in methods:
        try:
            designs[m] = run_design(case, m)
        except Exception as exc:  # a failed design is reported, not hidden
            print(f"{m}: FAILED: {exc}")
    fig, ax = plt.subplots(figsize=(9, 4.5))
    lines = [f"# Designs on {name}", "", "| design | G1 | G2 | G3 | G4 | certified | ξ_i | "
             "spectral abscissa | least ζ (0.05-4 Hz) | inter-area f (Hz) | ζ |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    base = closed_loop_check(case, None, pf=pf)
    lines.append(f"| no PSS | | | | | | | {base['spectral_abscissa']:.4f} | "
                 f"{base['min_damping']:.4f} | {base['interarea_f_hz']:.3f} | "
                 f"{base['interarea_zeta']:.4f} |")
    tr = simulate(case, pf, events=[fault], t_end_s=st.t_end_s)
    ax.plot(tr.t_s, tr.delta_of("G2.Pg"), "k", lw=1.0, label="no PSS")
    for m, d in designs.items():
        chk = d.certificate["full_model_check"]
        ks = [f"{d.parameters[g].get('K', float('nan')):.4f}" for g in ("G1", "G2", "G3", "G4")]
        xi = d.certificate.get("xi")
        lines.append(f"| {m} | " + " | ".join(ks) + f" | {d.certificate.get('certified')} | "
                     + (", ".join(f"{x:.3f}" for x in xi) if xi else "-") +
                     f" | {chk['spectral_abscissa']:.4f} | {chk['min_damping']:.4f} | "
                     f"{chk['interarea_f_hz']:.3f} | {chk['interarea_zeta']:.4f} |")
        tr = simulate(case, pf, events=[fault], t_end_s=st.t_end_s, pss=d.controllers)
        ax.plot(tr.t_s, tr.delta_of("G2.Pg"), lw=1.0, label=m)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$\Delta P_g$ of G2 (pu, 100 MVA base)")
    ax.set_title(f"{name}: fault at bus {st.fault_bus}, {st.fault_t_s:g} s, cleared after "
                 f"{st.fault_duration_s * 1000:.0f} ms")
    ax.set_xlim(0, st.t_end_s)
    ax.set_ylim(-3.5, 2.5)
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(OUT / f"{name.replace('-', '_')}_dpg_g2_designs.png", dpi=150)
    (OUT / f"designs_{name.replace('-', '_')}.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    extra = ("nbo",) if "--nbo" in sys.argv else ()
    main("two-area", ("static", "conventional") + extra)
