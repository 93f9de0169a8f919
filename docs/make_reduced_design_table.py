"""Algorithm I on the full model and on reduced models, checked on the full model.

Run ``python docs/make_reduced_design_table.py``; writes ``docs/reduced_design_two_area.md``.
"""

from __future__ import annotations

from pathlib import Path

from pssynth import cases
from pssynth.assess.reduced_design import compare_reduced_design


def main() -> None:
    c = cases.load("two-area")
    lines = ["# two-area: PSSs on G1, G2 by Algorithm I, designed on the full model and on",
             "# models with area B reduced, all checked on the full model", "",
             "| method | order | K (full design) | K (reduced design) | states full / reduced | "
             "least ζ full design | least ζ reduced design | spectral abscissa full / reduced "
             "| design time full / reduced (s) |", "|---|---|---|---|---|---|---|---|---|"]
    for method in ("truncate", "spa", "hankel"):
        for order in (4, 6, 8, 10):
            try:
                r = compare_reduced_design(c, order=order, method=method)
            except Exception as exc:
                lines.append(f"| {method} | {order} | failed: {' '.join(str(exc).split())[:120]} "
                             "| | | | | | |")
                continue
            f, q = r.check_full_design, r.check_reduced_design
            lines.append(
                f"| {method} | {order} | {', '.join(f'{k:.3f}' for k in r.gains_full)} | "
                f"{', '.join(f'{k:.3f}' for k in r.gains_reduced)} | {r.states_full} / "
                f"{r.states_reduced} | {f['min_damping']:.4f} | {q['min_damping']:.4f} | "
                f"{f['spectral_abscissa']:.4f} / {q['spectral_abscissa']:.4f} | "
                f"{r.time_full_s:.2f} / {r.time_reduced_s:.2f} |")
    o = compare_reduced_design(c, order=6).check_open_loop
    lines += ["", f"Open loop: least ζ {o['min_damping']:.4f}, spectral abscissa "
              f"{o['spectral_abscissa']:.4f}."]
    (Path(__file__).parent / "reduced_design_two_area.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
