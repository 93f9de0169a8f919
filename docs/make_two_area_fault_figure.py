"""Draw docs/two_area_fault_no_pss.png: the dissertation's disturbance without PSS.

Three-phase fault at bus 6 at 1.0 s, cleared after 150 ms, no line tripped; ΔPg of every
generator (G2 is the dissertation's observed machine), 30 s, in pu on each generator's own
MVA base (the base of the dissertation's Figure 5.2; ``base="system"`` gives the 100 MVA
values, 12.35 times larger).

Run: ``python docs/make_two_area_fault_figure.py``
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from pssynth import cases  # noqa: E402
from pssynth.powersys import Fault, simulate, solve_power_flow  # noqa: E402


def main() -> Path:
    out = Path(__file__).with_name("two_area_fault_no_pss.png")
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for ax, name in zip(axes, ("two-area", "two-area-weak")):
        case = cases.load(name)
        tr = simulate(case, solve_power_flow(case), events=[Fault(bus=6, t_on_s=1.0,
                                                                    duration_s=0.15)],
                      t_end_s=30.0)
        tr.plot("Pg", ax=ax, base="machine", title=f"{name}: fault at bus 6, 1.0 s, cleared after 150 ms, "
                "no PSS")
        ax.set_xlabel("")
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    return out


if __name__ == "__main__":
    print(main())
