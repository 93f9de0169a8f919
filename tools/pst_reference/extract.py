"""Collect PST's electromechanical modes from the run.sh output into the test data file.

Usage: ``python tools/pst_reference/extract.py OUT_DIR`` (the directory run.sh wrote);
writes ``tests/powersys/data/pst_svm_mgen_modes.csv``.

An eigenvalue of PST's state matrix is electromechanical when it is a complex pair
above 0.1 Hz whose participation (|right x left eigenvector| summed over the states) lies
for more than half in the rotor angles and speeds; each run gives one per machine less
one (15 for ieee68, 9 for ieee39), the next pair at most 10 % rotor participation.
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TARGET = ROOT / "tests" / "powersys" / "data" / "pst_svm_mgen_modes.csv"

#: run name → (case, variant, what PST's data copy has beyond the common changes)
RUNS = {
    "ieee68_nosat": ("ieee68", "matched", "the reference: pssynth's model"),
    "ieee68_sat": ("ieee68", "pst_saturation", "PST 3.0's saturation on (S(1.0), S(1.2) "
                   "of mac_con)"),
    "ieee39_nosat_smpexc": ("ieee39", "matched", "the reference: pssynth's model (ST3 as "
                            "pssynth's st1a equivalent)"),
    "ieee39_nosat": ("ieee39", "st3", "PST's own ST3 (exc_st3) instead of the st1a "
                     "equivalent"),
    "ieee39_nosat_filexl": ("ieee39", "file_xl", "the file's x_l >= x\"_d on G1 G2 G3 G4 "
                            "G7 G9"),
    "ieee39_nosat_filexq": ("ieee39", "file_xq", "the file's x'_q = 0.096 on G10"),
    "ieee39_sat": ("ieee39", "pst_saturation", "PST 3.0's saturation on"),
}
N_EM = {"ieee68": 15, "ieee39": 9}


def _read(path: Path) -> tuple[str, list[dict[str, float]]]:
    lines = path.read_text(encoding="utf-8").splitlines()
    rows = list(csv.DictReader(lines[1:]))
    return lines[0], [{k: float(v) for k, v in r.items()} for r in rows]


def main(out_dir: str) -> None:
    octave = subprocess.run(["octave", "--version"], capture_output=True,
                            text=True).stdout.splitlines()[0]
    body, first = [], None
    for run, (case, variant, what) in RUNS.items():
        head, rows = _read(Path(out_dir) / f"{run}.csv")
        first = first or head
        em = sorted((r for r in rows if r["imag"] > 0 and r["freq_hz"] > 0.1
                     and r["rotor_participation"] > 0.5), key=lambda r: r["freq_hz"])
        assert len(em) == N_EM[case], (run, len(em))
        for k, r in enumerate(em, 1):
            body.append([case, variant, "em", k, f"{r['freq_hz']:.7f}", f"{r['zeta']:.7f}",
                         f"{r['real']:.8f}", f"{r['imag']:.8f}",
                         f"{r['rotor_participation']:.3f}", int(r["machine"])])
        top = max((r for r in rows if abs(complex(r["real"], r["imag"])) > 1e-3),
                  key=lambda r: r["real"])
        body.append([case, variant, "max_real", 0, f"{top['freq_hz']:.7f}",
                     f"{top['zeta']:.7f}", f"{top['real']:.8f}", f"{top['imag']:.8f}",
                     f"{top['rotor_participation']:.3f}", int(top["machine"])])
    notes = [
        "# PST's electromechanical modes of the PSTess files data16m.m (ieee68) and",
        "# datane_hiskens.m (ieee39): svm_mgen (state matrix by perturbation of the nonlinear",
        "# model) of PST 3.0 (RPI, Aug 2020; PSTess commit a207f9346497,",
        "# pstess/archive_pstV3p0, exc_st3's '*' -> '.*' fix), under " + octave + ",",
        "# batch mode, dialogs answered with their defaults (100 MVA, 60 Hz, load flow",
        "# solved, tol 1e-5). Written by tools/pst_reference/extract.py from run.sh output.",
        "# Data changes on the PST side (tools/pst_reference/d_*_pssynth.m), all runs:",
        "#   both: pss_con = [] (open loop); mac_con S(1.0) = S(1.2) = 0 unless pst_saturation",
        "#   ieee68: ind_con = mld_con = [] (motors as the bus's static load, load_con kept)",
        "#   ieee39: x_l = 0.999 x\"_d where x_l >= x\"_d (G1 G2 G3 G4 G7 G9); G10 x'_q = x_q;",
        "#           ST3 -> smpexc of gain K_A K_J K_P V_t0 (pssynth's st1a)",
        "#   unless the variant says otherwise:",
    ] + [f"#   {c} {v}: {w}" for c, v, w in RUNS.values()] + [
        "# kind em: mode k by frequency; max_real: the eigenvalue of largest real part",
        "# (|lambda| > 1e-3: the rigid-angle zero eigenvalue left out).",
        "# rotor_participation: share of the participation in rotor angles and speeds;",
        "# machine: PST machine number of the largest speed participation.",
    ]
    with TARGET.open("w", encoding="utf-8", newline="") as f:
        f.write("\n".join(notes) + "\n")
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["case", "variant", "kind", "mode", "freq_hz", "zeta", "real", "imag",
                    "rotor_participation", "machine"])
        w.writerows(body)
    print(TARGET)


if __name__ == "__main__":
    main(sys.argv[1])
