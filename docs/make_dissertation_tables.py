"""Regenerate docs/dissertation_tables.md: pssynth's base-point designs beside the
dissertation's published controllers (its Tables 5.1-5.5), with the modelling reasons
where they differ in sign or size.

Every design is made at the base point of the named case, as the dissertation's were
(one operating point); its closed loop is judged on a fresh linearization of the full
model (`closed_loop_check`), independent of the design's own certificate. The
dissertation's figures are quoted from its tables; it does not give its excitation
system's constants, so exact agreement is not expected.

    python docs/make_dissertation_tables.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from pssynth import cases
from pssynth.assess.designs import closed_loop_check, run_design
from pssynth.errors import (CertificateError, InfeasibleError, NotUsefulError,
                            SynthesisInputError)

#: Table 5.1 (Section 5.2): the LMI static gains and the nonlinear-optimisation baseline.
T51_LMI = (0.6544, 4.8921, 4.3837, 0.2458)
T51_NBO = (9.15, 0.0, 0.0, 0.0)
#: Table 5.3: Algorithm II's convergence (outer iterations, final tr(YX), final J).
T53 = (7, 36.0, 72.06)
#: Table 5.4 (Section 5.4): the H2/H-infinity lead-lag PSS gains and lead constants.
T54_K = (1.2565, 1.0005, 0.8778, 1.1065)
T54_T1 = "0.534-0.536"


def _design(case, method: str, **opts):
    """(design or None, the reason it was refused or None, run time s)."""
    t0 = time.perf_counter()
    try:
        d = run_design(case, method, **opts)
        return d, None, time.perf_counter() - t0
    except NotUsefulError as e:
        return e.design, f"certified but not useful: {str(e)[:160]}", time.perf_counter() - t0
    except (CertificateError, InfeasibleError, SynthesisInputError) as e:
        return None, str(e)[:220], time.perf_counter() - t0


def _gains(d) -> list[float]:
    """Static gains K_i (the feedthrough of each PSS after its washout)."""
    return [float(np.atleast_2d(k.D)[0, 0]) for k in d.controllers.values()] if d else []


def _fmt(v, p=4) -> str:
    return ", ".join(f"{x:.{p}g}" for x in v)


def _damping(case, d) -> str:
    if d is None:
        return "–"
    ol = closed_loop_check(case, None)
    cl = closed_loop_check(case, dict(d.controllers))
    return f"{100 * ol['min_damping']:.2f} → {100 * cl['min_damping']:.2f}"


def table_51() -> list[str]:
    out = ["## Table 5.1: static output feedback (Algorithm I)", "",
           "PSS K_i (1 + 0.154 s)/(1 + 0.033 s) after a 1.4 s washout, gain bounds of "
           "(5.20) κ_L = 4, κ_Q = 5, at the base point.", "",
           "| source | K_1 | K_2 | K_3 | K_4 | least ζ no PSS → PSS (%, 0.05–4 Hz) | "
           "design time (s) | note |", "|---|---|---|---|---|---|---|---|",
           f"| dissertation, LMI | {' | '.join(f'{k:g}' for k in T51_LMI)} | | | |",
           f"| dissertation, nonlinear optimisation | "
           f"{' | '.join(f'{k:g}' for k in T51_NBO)} | | | |"]
    sizes = {}
    runs = [(n, "static", {}, f"pssynth `{n}`, Algorithm I")
            for n in ("two-area", "two-area-weak", "kundur")]
    # the same structure tuned directly (gain before the fixed lead-lag, 1.4 s washout):
    # the sign that damps, where Algorithm I refuses or returns no gain
    runs += [(n, "tune", {"structure": "gain", "tw_s": 1.4, "require_certified": False},
              f"pssynth `{n}`, the same structure tuned (`--method tune --structure gain "
              "--tw 1.4`)") for n in ("two-area", "kundur")]
    for name, method, opts, label in runs:
        case = cases.load(name)
        d, why, t = _design(case, method, **opts)
        k = _gains(d)
        if method == "tune" and d is not None:
            k = [p["K"] for p in d.parameters.values()]
        if k and why is None and method == "static":
            sizes[name] = max(abs(x) for x in k)
        cells = " | ".join(f"{x:.4f}" for x in k) if k else "– | – | – | –"
        out.append(f"| {label} | {cells} | {_damping(case, d)} | {t:.0f} | "
                   f"{(why or '').replace('|', '/')} |")
    biggest = ", ".join(f"{v:.2f} on `{k}`" for k, v in sizes.items())
    out += ["", "Sign: a speed-input PSS damps a mode with the gain sign that turns the "
            "residue R_i H(λ) to the left half plane (`docs/gain_sign.md`). `two-area`'s "
            "rotating DC1A exciters (T_A = 0.89 s, T_E = 1.15 s) lag VS → electrical "
            "torque by about 250° at 1.2–1.7 Hz, so a negative gain damps; the fast "
            "static ST1A exciters of `kundur` leave R_i near 180°, a positive gain damps, "
            "and the tuned gains of the same structure on `kundur` come out positive, as "
            "in Table 5.1. (Algorithm I itself refuses `kundur`: its zero "
            "common-frequency mode, with no governor and no machine damping, is a "
            "decentralized fixed mode hidden from every PSS by its washout.) The "
            "dissertation's positive gains therefore point to a faster excitation system "
            "than the DC1A data `two-area` assumes (its constants are not given).", "",
            f"Size: Algorithm I's largest |K_i| is {biggest}; Table 5.1's is 4.89. Both "
            "sit inside the (5.20) bound ‖K_i‖² < κ_L κ_Q² = 100 (the tuned rows are "
            "bounded by ±100 only). Algorithm I's criterion (Σγ_i in "
            "(5.19), the robustness to the interconnection) does not ask for damping: on "
            "`two-area-weak` its optimum is K ≈ 0 (the interconnection that carries the "
            "inter-area mode is bounded, not damped), so the design is refused as not "
            "useful.", ""]
    return out


def _tf_rows(d) -> list[str]:
    rows = []
    for g, k in d.controllers.items():
        A = np.atleast_2d(np.asarray(k.A, float))
        B = np.asarray(k.B, float).reshape(A.shape[0], -1)
        C = np.asarray(k.C, float).reshape(-1, A.shape[0])
        D = float(np.atleast_2d(k.D)[0, 0])
        poles = np.linalg.eigvals(A) if A.size else np.array([])
        dc = D - (C @ np.linalg.solve(A, B)).item() if A.size and np.all(
            np.abs(poles) > 1e-12) else D
        ps = ", ".join(f"{p.real:.3g}{p.imag:+.3g}j" if abs(p.imag) > 1e-9
                       else f"{p.real:.3g}" for p in poles)
        rows.append(f"| {g} | {dc:.4g} | {ps} |")
    return rows


def table_52_55(method: str, title: str, opts: dict) -> list[str]:
    out = [f"## {title}", "",
           "The dissertation's tables give second-order PSS transfer functions with DC "
           "gains of order 0.3–1 and poles between −3 and −15 rad/s.", ""]
    for name in ("two-area", "two-area-weak"):
        case = cases.load(name)
        d, why, t = _design(case, method, **opts)
        out += [f"### pssynth `{name}` ({t:.0f} s)", ""]
        if why:
            out += [f"{why}", ""]
        if d is None:
            continue
        out += ["| unit | DC gain (pu VS / pu washout output) | poles (1/s) |",
                "|---|---|---|", *_tf_rows(d), "",
                f"Least ζ (0.05–4 Hz), no PSS → PSS: {_damping(case, d)} %.", ""]
        if method == "dynamic":
            out += _convergence(d)
    return out


def _convergence(d) -> list[str]:
    log = [e for e in (d.log or []) if isinstance(e, dict)
           and e.get("trace_XY") is not None]
    if not log:
        return []
    last = log[-1]
    nc = 2 * len(d.controllers)
    n_plant = round(last["trace_XY"]) - nc
    return [f"Algorithm II: {len(log)} outer iterations, tr(XY) → {last['trace_XY']:.5f}, "
            f"J → {last.get('objective', float('nan')):.5g} (Table 5.3: {T53[0]} "
            f"iterations, tr(YX) → {T53[1]:.5f}, J → {T53[2]:g}). The trace's limit is "
            f"the total extended order Σ(n_i + n_ci) in both: here {n_plant} plant states "
            f"(5th-order machines, 4-state DC1A exciters, washouts, less the reference "
            f"angle) and {nc} controller states; the dissertation's 36 = 4 × (7 + 2) "
            "points to 7-state subsystems, a smaller machine or exciter model.", ""]


def table_54() -> list[str]:
    out = ["## Table 5.4: structure-constrained H2/H∞ (Algorithms IV–V)", "",
           "PSS K_i (1 + s T1_i)/(1 + 0.29 s) after a 1.4 s washout.", "",
           "| source | K_1 | K_2 | K_3 | K_4 | T1 (s) | least ζ no PSS → PSS (%) |",
           "|---|---|---|---|---|---|---|",
           f"| dissertation | {' | '.join(f'{k:g}' for k in T54_K)} | {T54_T1} | |"]
    for name in ("two-area", "two-area-weak"):
        case = cases.load(name)
        d, why, t = _design(case, "h2hinf")
        if d is None:
            out.append(f"| pssynth `{name}` | {why} | | | | | |")
            continue
        ks = [p["K"] for p in d.parameters.values()]
        t1 = [p["T1_s"] for p in d.parameters.values()]
        out.append(f"| pssynth `{name}` | {' | '.join(f'{k:.4f}' for k in ks)} | "
                   f"{_fmt(t1, 3)} | {_damping(case, d)} |")
    out += ["", "The dissertation's K_i are positive with T1 > T2 (phase lead); pssynth's "
            "signs follow the residues of each case (`docs/gain_sign.md`), and a negative "
            "T1 is a stage with a right-half-plane zero, which the fixed lag allows.", ""]
    return out


def main() -> None:
    text = ["# pssynth's designs beside the dissertation's Tables 5.1–5.5", "",
            "Generated by `docs/make_dissertation_tables.py`. Each pssynth design is "
            "made at the base point (as the dissertation's); its damping is judged on a "
            "fresh linearization of the full model with the PSSs in their slots. "
            "`docs/robust_envelope.md` and `docs/multi_model_designs.md` judge designs "
            "over the whole envelope.", ""]
    text += table_51()
    text += table_52_55("dynamic", "Tables 5.2 and 5.3: dynamic output feedback "
                        "(Algorithms II–III, order 2)", {"order": 2})
    text += table_54()
    text += table_52_55("homotopy", "Table 5.5: homotopy (Algorithm VI, order 2)",
                        {"order": 2})
    Path(__file__).with_name("dissertation_tables.md").write_text("\n".join(text) + "\n",
                                                                  encoding="utf-8")
    print("\n".join(text))


if __name__ == "__main__":
    main()
