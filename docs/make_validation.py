"""Electromechanical modes of pssynth against ANDES's EIG on ANDES's bundled cases.

    PYTHONPATH=. python docs/make_validation.py > docs/validation.md

Both tools read the same files (installed with ANDES, ``andes/cases/``); ANDES runs in
the same process through its public API (``andes.load``, ``System.EIG``), see
``tests/interop/andes_runs.py``. A case whose import still refuses a record ANDES
models is listed with the refusals and not compared.
"""

from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pssynth import cases  # noqa: E402
from pssynth.errors import PssynthWarning  # noqa: E402
from pssynth.interop import load_any  # noqa: E402
from pssynth.powersys import initialize, solve_power_flow  # noqa: E402
from pssynth.powersys.linearize import linearize_equilibrium  # noqa: E402
from tests.interop import andes_runs as ar  # noqa: E402

F_TOL, Z_TOL = 0.005, 0.005

#: (label, file, dyr, pssynth load model, ANDES PQ.config shares (p, q) or None)
RUNS = [
    ("kundur.raw + kundur_full.dyr, --load-model impedance", "kundur/kundur.raw",
     "kundur/kundur_full.dyr", "impedance", None),
    ("kundur.raw + kundur_full.dyr, no --load-model (raw: constant power)",
     "kundur/kundur.raw", "kundur/kundur_full.dyr", None, None),
    ("kundur.raw + kundur_full.dyr, --load-model 'p=0.3,0.3,0.4;q=0.2,0.2,0.6' "
     "(ANDES p2p, p2i, p2z = 0.3, 0.3, 0.4; q2q, q2i, q2z = 0.2, 0.2, 0.6)",
     "kundur/kundur.raw", "kundur/kundur_full.dyr", "p=0.3,0.3,0.4;q=0.2,0.2,0.6",
     ((0.3, 0.3, 0.4), (0.2, 0.2, 0.6))),
    ("kundur_full.xlsx", "kundur/kundur_full.xlsx", None, None, None),
    ("kundur_ieeest.xlsx (IEEEST with filter A1..A6)", "kundur/kundur_ieeest.xlsx", None,
     None, None),
    ("ieee39_full.xlsx (GENROU with xl > x''d, TGOV1N, IEEEX1, IEEEST on electrical "
     "power, code 3), ANDES's EIG as it is", "ieee39/ieee39_full.xlsx", None, None, None),
    ("ieee39_full.xlsx, ANDES's IEEEST filter blocks regularised (A1 = A3 = 1e-4 s in "
     "ANDES only; see below)", "ieee39/ieee39_full.xlsx", None, None, "ieeest-reg"),
    ("ieee14_full.xlsx (GENROU, ESST3A, EXST1 with rate feedback, TGOV1)",
     "ieee14/ieee14_full.xlsx", None, None, None),
    ("kundur_exst1.xlsx (EXST1 with rate feedback KF = 0.1, input limits)",
     "kundur/kundur_exst1.xlsx", None, None, None),
    ("kundur_st2cut.xlsx (ST2CUT on speed)", "kundur/kundur_st2cut.xlsx", None, None, None),
    ("ieee14.raw + ieee14.dyr (ESST3A, EXST1, ST2CUT with K1 = 0, IEEEST on electrical "
     "power, IEEEG1), --load-model impedance, ANDES's IEEEST filter regularised",
     "ieee14/ieee14.raw", "ieee14/ieee14.dyr", "impedance", "ieeest-reg"),
]


def andes_em(path, dyr, shares):
    """ANDES's electromechanical modes (its EIG) of ``path`` (+ ``dyr``); ``shares``: the
    PQ conversion shares, or ``"ieeest-reg"`` for its IEEEST filter regularised."""
    prepare = ar.ieeest_filter_regularised(1e-4) if shares == "ieeest-reg" else None
    ss = ar.load_andes(path, dyr=dyr, prepare=prepare)
    if shares not in (None, "ieeest-reg"):
        for names, vals in ((("p2p", "p2i", "p2z"), shares[0]),
                            (("q2q", "q2i", "q2z"), shares[1])):
            for k, v in zip(names, vals):
                setattr(ss.PQ.config, k, v)
        ss.PFlow.run()
    m = ar.andes_modes(ss)
    return [m.eigenvalues[i] for i in ar.electromechanical(m, ar.andes_is_mech)]


def pssynth_em(case):
    lin = linearize_equilibrium(initialize(case, solve_power_flow(case, tol=1e-12)))
    m = ar.matrix_modes(lin.A, lin.state_names)
    return [m.eigenvalues[i] for i in ar.electromechanical(m, ar.pssynth_is_mech)]


#: What the ANDES side of a run changes, said under its table.
NOTES = {
    ("ieee14/ieee14.raw", "ieeest-reg"): (
        "ANDES's IEEEST regularised as for ieee39_full (below). IEEEG1 (G2, G3) is the "
        "`ieeeg1` model; the TGOV1 equivalent it replaced (servo, governor lag and steam "
        "chest lumped into one 0.4 s lag) put mode 3 at Δf −0.28 %, Δζ +0.023."),
    ("ieee39/ieee39_full.xlsx", "ieeest-reg"): (
        "ANDES builds IEEEST's filter (1 + A5 s + A6 s²)/((1 + A1 s + A2 s²)(1 + A3 s + "
        "A4 s²)) from two second-order blocks, each a state with time constant A2 (A4) "
        "feeding an integrator. With A1..A6 = 0, as in this file, each pair is the "
        "constraint y = u on a state (an index-2 DAE whose limit is F = 1); ANDES's EIG "
        "eliminates that state constraint in a way that changes the modes when the input "
        "is algebraic (electrical power), by up to 0.4 % and 0.005 in ζ in the table "
        "above. With A1 = A3 = 1e-4 s in ANDES only, each block is the index-1 lag "
        "1/(1 + 1e-4·s), within 1e-3 rad of F = 1 at these frequencies; pssynth keeps "
        "the file's F = 1. The same regularisation with A1 = A3 = 0.01 s in both tools "
        "agrees to 0.05 % and 2e-4; on `kundur_ieeest.xlsx` (A1..A6 = 1) every eigenvalue "
        "agrees to 1e-6 for input codes 2–5 (`tests/interop/test_andes_models.py`)."),
}

#: The ieee39_full fault of the trajectory comparison (ANDES ``Fault``: a shunt jxf).
FAULT = dict(bus=16, t_on_s=1.0, duration_s=0.1, xf=1e-4, t_end_s=20.0, step_s=0.01)
TRAJ_TOL = 0.02
FIGURE = Path(__file__).resolve().parent / "validation_ieee39_fault.png"


def mode_table(base: Path, label: str, f: str, dyr, lm, shares) -> None:
    """One section: the import's refusals, or the table of electromechanical modes."""
    path = base / f
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PssynthWarning)
        case, rep = load_any(path, dyr=None if dyr is None else base / dyr)
    print(f"## {label}\n")
    refused = [e for e in rep.refused if not e.record.upper().startswith(
        ("TOGGLE", "FAULT", "ALTER"))]                       # events: not dynamics
    if refused:
        print("Not compared: the import refuses "
              + "; ".join(f"{e.record} ({e.detail})" for e in refused[:4])
              + (f" and {len(refused) - 4} more" if len(refused) > 4 else "") + ".\n")
        return
    if lm is not None:
        case = cases.with_load_model(case, lm)
    la = andes_em(path, None if dyr is None else base / dyr, shares)
    lp = pssynth_em(case)
    print("| # | ANDES f (Hz) | pssynth f (Hz) | Δf (%) | ANDES ζ | pssynth ζ | Δζ | within |")
    print("|---|---|---|---|---|---|---|---|")
    for k, (a, p) in enumerate(zip(la, lp)):
        fa, fp = a.imag / (2 * np.pi), p.imag / (2 * np.pi)
        za, zp = -a.real / abs(a), -p.real / abs(p)
        df, dz = 100 * (fp - fa) / fa, zp - za
        ok = abs(df) < 100 * F_TOL and abs(dz) < Z_TOL
        print(f"| {k + 1} | {fa:.4f} | {fp:.4f} | {df:+.3f} | {za:.4f} | {zp:.4f} | "
              f"{dz:+.5f} | {'yes' if ok else 'no'} |")
    if len(la) != len(lp):
        print(f"\nMode counts differ: ANDES {len(la)}, pssynth {len(lp)}.")
    subst = [e for e in rep.substituted if not e.record.startswith("system base")]
    if subst:
        print("\nSubstitutions named by the import: "
              + "; ".join(f"{e.record}: {e.detail}" for e in subst[:3])
              + (f" and {len(subst) - 3} more" if len(subst) > 3 else "") + ".")
    if NOTES.get((f, shares)):
        print("\n" + NOTES[(f, shares)])
    print()


def fault_errors(a, p, ref_bus: int) -> dict[int, dict[str, float]]:
    """Largest gap of each machine's Pg, ω, δ − δ_ref and Vt, as a share of its swing."""
    ev = [FAULT["t_on_s"], FAULT["t_on_s"] + FAULT["duration_s"]]
    _, ra, rp = ar.on_common_grid(a, p, "delta", ref_bus, ev)
    out = {}
    for b in sorted(a.pg):
        row = {}
        for series in ("pg", "omega", "delta", "vt"):
            _, xa, xp = ar.on_common_grid(a, p, series, b, ev)
            if series == "delta":
                xa, xp = xa - ra, xp - rp
            row[series] = float(np.abs(xa - xp).max() / max(np.ptp(xa), 1e-12))
            row[series + "_swing"] = float(np.ptp(xa))
        out[b] = row
    return out


def fault_figure(a, p, buses) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for b in buses:
        line, = ax[0].plot(a.t_s, a.omega[b], lw=1.6, label=f"ANDES, machine at bus {b}")
        ax[0].plot(p.t_s, p.omega[b], "--", color=line.get_color(), lw=1.0,
                   label=f"pssynth, bus {b}")
        line, = ax[1].plot(a.t_s, a.vt[b], lw=1.6)
        ax[1].plot(p.t_s, p.vt[b], "--", color=line.get_color(), lw=1.0)
    ax[0].set_ylabel("rotor speed (pu)")
    ax[1].set_ylabel("terminal voltage (pu)")
    ax[1].set_xlabel("time (s)")
    ax[0].legend(fontsize=7, ncol=2)
    ax[0].set_title(f"ieee39_full.xlsx: fault at bus {FAULT['bus']} "
                    f"(x_f = {FAULT['xf']:g} pu, {FAULT['duration_s']:g} s)")
    fig.tight_layout()
    fig.savefig(FIGURE, dpi=110)
    plt.close(fig)


def fault_section(base: Path) -> None:
    """ieee39_full: ANDES TDS and pssynth through the same fault, table and figure."""
    path = base / "ieee39" / "ieee39_full.xlsx"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PssynthWarning)
        case, _ = load_any(path)
        a = ar.andes_fault_run(path, **FAULT)
        p = ar.pssynth_fault_run(case, **FAULT)
    ref = 39
    err = fault_errors(a, p, ref)
    print(f"## ieee39_full.xlsx: {FAULT['t_end_s']:g} s through a bus fault\n")
    print(f"A shunt reactance x_f = {FAULT['xf']:g} pu (ANDES's `Fault`, pssynth's "
          f"`Fault(z_pu=1j*xf)`) at bus {FAULT['bus']} from t = {FAULT['t_on_s']:g} s for "
          f"{FAULT['duration_s']:g} s, no branch tripped; both tools at a fixed step of "
          f"{FAULT['step_s'] * 1000:g} ms (ANDES: its trapezoidal TDS, Newton tolerance "
          "1e-8; pssynth: `simulate`, defaults), the case's IEEEST on electrical power "
          "active and ANDES's IEEEST as in the file. Each entry is the largest gap over "
          "the run (the switching instants left out) divided by the ANDES swing "
          "(max − min) of that quantity; rotor angles relative to the machine at bus "
          f"{ref}. Target: {TRAJ_TOL:.0%}.\n")
    print("| machine bus | Pg | ω | δ − δ_ref | Vt | ω swing (pu) | Vt swing (pu) | within |")
    print("|---|---|---|---|---|---|---|---|")
    for b, r in err.items():
        keys = ("pg", "omega", "delta", "vt") if b != ref else ("pg", "omega", "vt")
        ok = all(r[k] < TRAJ_TOL for k in keys)
        d = "—" if b == ref else f"{100 * r['delta']:.2f} %"
        print(f"| {b} | {100 * r['pg']:.2f} % | {100 * r['omega']:.2f} % | {d} | "
              f"{100 * r['vt']:.2f} % | {r['omega_swing']:.4f} | {r['vt_swing']:.3f} | "
              f"{'yes' if ok else 'no'} |")
    fault_figure(a, p, (30, 34, 38))
    print(f"\n![ieee39_full fault: ANDES (solid) and pssynth (dashed)]({FIGURE.name})\n")


#: PST's electromechanical modes (f Hz, ζ) and largest real part (1/s), from svm_mgen
#: (state matrix by perturbation, PST's small-signal route) run under GNU Octave 7 on the
#: same files: PST 3.0 (RPI 2020, archived in PSTess as ``pstess/archive_pstV3p0/``) and
#: PSTess 1.1 (``pstess/``, the distribution the files come from).
PST3 = {
    "d2asb": (((0.56738, 0.03406), (1.08647, 0.07700), (1.09477, 0.07770)), 0.02648),
    "d2asbe": (((0.62088, -0.01717), (1.12570, 0.01278), (1.15979, 0.07998)), 0.06699),
    "d2asbeg": (((0.64123, -0.01102), (1.16134, 0.07580), (1.17428, 0.07505)), 0.04441),
}
PSTESS11 = {
    "d2asb": (((0.56735, 0.04464), (1.08723, 0.08267), (1.09556, 0.08333)), 0.03807),
    "d2asbe": (((0.61947, -0.02031), (1.11770, 0.01221), (1.15066, 0.07882)), 0.07907),
    "d2asbeg": (((0.64003, -0.01403), (1.15317, 0.07420), (1.16588, 0.07387)), 0.05643),
}
PST_DIR = Path(__file__).resolve().parents[1] / "tests" / "interop" / "data" / "pstess"


def _pst_rows(em, ref, tol: bool) -> None:
    print("| # | pssynth f (Hz) | pssynth ζ | PST f (Hz) | PST ζ | Δf (%) | Δζ |"
          + (" within |" if tol else ""))
    print("|---|---|---|---|---|---|---|" + ("---|" if tol else ""))
    for k, lam in enumerate(em):
        f, z = lam.imag / (2 * np.pi), -lam.real / abs(lam)
        fr, zr = ref[k]
        df, dz = 100 * (f - fr) / fr, z - zr
        ok = "yes |" if abs(df) < 0.1 and abs(dz) < 0.001 else "no |"
        print(f"| {k + 1} | {f:.5f} | {z:.5f} | {fr:.5f} | {zr:.5f} | {df:+.3f} | "
              f"{dz:+.5f} |" + (f" {ok}" if tol else ""))


def pst_section() -> None:
    """The PSTess two-area files: pssynth's modes against PST's own svm_mgen."""
    print("## PST two-area files (PSTess `data/`: d2asb, d2asbe, d2asbeg)\n")
    print("Copied unchanged into `tests/interop/data/pstess/` (see its README). Generation "
          "on a bus without machine data is a constant admittance (PST's red_ybus), PST's "
          "`tg` the `pst_tg` governor, `mac_con`'s S(1.0), S(1.2) are not applied (PSTess's "
          "mac_sub computes no saturation). PST's values: `svm_mgen` (the state matrix by "
          "perturbation of the nonlinear model, PST's small-signal route) run under GNU "
          "Octave 7 in batch mode, on PST 3.0 (RPI, August 2020, archived in the PSTess "
          "distribution as `pstess/archive_pstV3p0/`) and on PSTess 1.1 itself. Target "
          "(issue 20): 0.1 % in frequency and 0.001 in ζ.\n")
    print("**What differs.** The power flows agree to 1e-6 pu and the device parameters "
          "as read are PST's. pssynth's GENROU is PST 3.0's `mac_sub`: with the same "
          "saturation treatment (none) the spectra agree: d2asbe's 32 eigenvalues to 6e-6 "
          "relative (but PST's double zero eigenvalue, which its finite differences split "
          "into ±0.015), d2asbeg's 44 to 3e-4, d2asb's electromechanical modes to 1e-4 "
          "and its slow real modes (no exciter, constant field voltage) to 1.4 %. "
          "PSTess 1.1's `mac_sub` differs from PST 3.0 in three places: (1) it multiplies "
          "the subtransient flux by the rotor speed in the stator voltage and in the "
          "network interface (v = ω·ψ'' − …), (2) it takes the mechanical torque as "
          "P_m/ω, and (3) it computes no saturation (`No saturation for now`; PST 3.0 "
          "used a quadratic in e'q through (0.8, 0), (1.0, S(1.0)), (1.2, 1.2·S(1.2))). "
          "Removing (1) and (2) from a copy of PSTess 1.1 gives these spectra; "
          "(1) alone moves the d2asbe inter-area ζ by −0.011, (2) alone by +0.008 (the "
          "P_m/ω term is a damping of P_m per unit of speed). pssynth keeps the torque "
          "form without speed terms (as PST 3.0, ANDES's GENROU and the built-in cases). "
          "Applying the files' S(1.0), S(1.2) through GENROU's |ψ''| saturation (a "
          "different curve from PST 3.0's) moved the local modes by 1 %; PST 3.0's own "
          "saturation moves them by ≤ 0.07 %. The values reported with issue 20 for "
          "d2asbe (0.6217 Hz ζ −0.0176, 1.1281 Hz ζ 0.0066, 1.1646 Hz ζ 0.0774, largest "
          "real part +0.069) are reproduced by neither PST version.\n")
    for stem in ("d2asb", "d2asbe", "d2asbeg"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PssynthWarning)
            case, rep = load_any(PST_DIR / f"{stem}.m")
        lin = linearize_equilibrium(initialize(case, solve_power_flow(case, tol=1e-12)))
        m = ar.matrix_modes(lin.A, lin.state_names)
        em = [m.eigenvalues[i] for i in ar.electromechanical(m, ar.pssynth_is_mech)]
        (r3, mx3), (r11, mx11) = PST3[stem], PSTESS11[stem]
        print(f"### {stem}.m (largest real part: pssynth {max(m.eigenvalues.real):+.5f}, "
              f"PST 3.0 {mx3:+.5f}, PSTess 1.1 {mx11:+.5f} 1/s)\n")
        print("Against PST 3.0 (the target):\n")
        _pst_rows(em, r3, True)
        print("\nAgainst PSTess 1.1 (its speed terms; not the target):\n")
        _pst_rows(em, r11, False)
        if stem == "d2asb":
            print("\nThe largest real part here is a slow real eigenvalue (no exciter, "
                  "constant field voltage): PSTess 1.1 without its speed terms gives "
                  "+0.03619, PST 3.0's saturation moves it to +0.02648.")
        subst = [e for e in rep.substituted if not e.record.startswith(("basmva", "sys_freq"))]
        if subst:
            print("\nSubstitutions named by the import: "
                  + "; ".join(f"{e.record}: {e.detail}" for e in subst[:3])
                  + (f" and {len(subst) - 3} more" if len(subst) > 3 else "") + ".")
        print()


def main() -> None:
    import andes

    base = Path(os.path.dirname(andes.__file__)) / "cases"
    print("# Validation against ANDES\n")
    print(f"Generated by `docs/make_validation.py` (ANDES {andes.__version__}, its bundled "
          "cases in `andes/cases/`). Electromechanical modes: oscillatory, 0.05–4 Hz, "
          "angle + speed participation > 1/2, paired in order of frequency. Targets: "
          f"frequency within {F_TOL:.1%}, ζ within {Z_TOL}.\n")
    print("ANDES converts PQ loads to constant impedance in TDS and EIG "
          "(`PQ.config.p2z = q2z = 1`); pssynth's `--load-model impedance` "
          "(`cases.with_load_model(case, \"impedance\")`) is the same. The xlsx importer "
          "maps PQ to constant impedance already.\n")
    for run in RUNS:
        mode_table(base, *run)
    fault_section(base)
    pst_section()


if __name__ == "__main__":
    main()
