"""The conventional phase-compensation PSS baseline (residue method).

The method engineers use today, as the industrial reference next to the dissertation's
designs: for every machine i the PSS is K_i·sTw/(1 + sTw)·[(1 + sT1)/(1 + sT2)]²,

1. R_ik = (c_i φ_k)(ψ_k b_i), the residue of the electromechanical mode λ_k in the
   transfer function from VS_i to the washout output of machine i (the PSS input);
   the mode of each machine is the electromechanical mode with the largest |R_ik|;
2. the lead-lag compensates the phase of R_ik so that the eigenvalue shift
   Δλ_k ≈ K_i R_ik H_i(λ_k) points to the left (two equal stages, each at most 60°;
   a compensation beyond ±90° is done with the gain sign reversed), with
   α = (1 − sin β)/(1 + sin β), T1 = 1/(ω_k √α), T2 = α T1 per stage of angle β;
3. the gains are K_i ∝ Δσ / |R_ik H_i(λ_k)|, Δσ the shift that would bring the mode to
   ``zeta_target`` (the first-order estimate), normalised to a largest gain of 1; the
   common factor (the largest gain, at most ``gain_max``) is chosen on the closed-loop
   linearization (a scan, then a bounded search) to maximise the least damping ratio of
   all oscillatory modes from 0.05 to 4 Hz (so that no exciter mode is traded for damping).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from pssynth.assess.design import Design
from pssynth.powersys import linearize, solve_power_flow
from pssynth.powersys.case import Case
from pssynth.powersys.modal import modal_analysis
from pssynth.powersys.models.pss import PssController


@dataclass(frozen=True)
class ConventionalSettings:
    """Settings of the residue-based phase-compensation tuning."""

    tw_s: float = 1.4
    zeta_target: float = 0.15
    max_stage_deg: float = 60.0
    gain_max: float = 50.0


def _stages(phi_rad: float, omega: float, max_stage: float):
    """Two equal lead (or lag) stages giving ``phi_rad`` at ``omega``."""
    beta = phi_rad / 2.0
    beta = max(-max_stage, min(max_stage, beta))
    a = (1 - math.sin(beta)) / (1 + math.sin(beta))
    t1 = 1.0 / (omega * math.sqrt(a))
    return t1, a * t1


def _h(s: complex, t1: float, t2: float) -> complex:
    return ((1 + s * t1) / (1 + s * t2)) ** 2


def conventional_design(case: Case, *, settings: ConventionalSettings | None = None
                        ) -> Design:
    """Residue-based lead-lag PSS tuning on every machine (see the module notes).

    Returns
    -------
    Design
        Method ``conventional``; ``parameters`` holds K, T1, T2 (two equal stages), the
        target mode of each machine and its residue.
    """
    s = settings or ConventionalSettings()
    pf = solve_power_flow(case)
    gens = [g.name for g in case.generators if g.in_service]
    areas = {g.name: case.bus(g.bus).area for g in case.generators}
    pss0 = {g: PssController.washout_only(s.tw_s) for g in gens}
    lin = linearize(case, pf, inputs=[f"{g}.vs" for g in gens],
                    outputs=[f"{g}.washout" for g in gens], pss=pss0,
                    angle_reference=case.slack_generator.name)
    m = modal_analysis(lin, areas=areas)
    em = [i for i in m.electromechanical() if m.eigenvalues[i].imag > 0]
    if not em:
        raise RuntimeError(f"case {case.name!r}: no electromechanical mode found to tune for")
    params = {}
    raw = []
    for j, g in enumerate(gens):
        res = [(m.eigenvalues[i], (lin.C[j] @ m.right[:, i]) * (m.left[i] @ lin.B[:, j]), i)
               for i in em]
        lam, R, i = max(res, key=lambda r: abs(r[1]))
        phi = math.pi - np.angle(R)            # H(λ) must add this phase
        phi = (phi + math.pi) % (2 * math.pi) - math.pi
        sign = 1.0
        if abs(phi) > math.pi / 2:
            sign = -1.0
            phi = phi - math.copysign(math.pi, phi)
        t1, t2 = _stages(phi, abs(lam.imag), math.radians(s.max_stage_deg))
        z = s.zeta_target
        sigma_t = -z * abs(lam.imag) / math.sqrt(1 - z * z)
        dsig = min(sigma_t - lam.real, 0.0)
        k = sign * abs(dsig) / max(abs(R * _h(lam, t1, t2)), 1e-12)
        raw.append((g, k, t1, t2))
        params[g] = {"T1_s": t1, "T2_s": t2, "stages": 2, "Tw_s": s.tw_s,
                     "mode_hz": float(abs(lam.imag) / (2 * math.pi)),
                     "mode_kind": m.kind[i], "residue_abs": float(abs(R)),
                     "residue_deg": float(np.degrees(np.angle(R)))}

    # gains in proportion to the residue estimates, largest magnitude 1; the common
    # factor (the largest gain) is chosen on the closed loop below
    kmax = max(abs(k) for _, k, _, _ in raw) or 1.0
    raw = [(g, k / kmax, t1, t2) for g, k, t1, t2 in raw]

    def controllers(scale: float):
        return {g: PssController.lead_lag(tw_s=s.tw_s, k=float(scale * k), t1_s=t1, t2_s=t2,
                                          t3_s=t1, t4_s=t2)
                for g, k, t1, t2 in raw}

    def least_damping(scale: float) -> float:
        lin_c = linearize(case, pf, pss=controllers(scale))
        mc = modal_analysis(lin_c, areas=areas)
        lam = mc.eigenvalues
        if np.max(lam.real) > 1e-6 and not np.isclose(np.max(lam.real), 0, atol=1e-6):
            return -1.0 - float(np.max(lam.real))
        # every oscillatory mode of the electromechanical band counts, so that the
        # gain cannot buy inter-area damping by undamping an exciter mode
        idx = [i for i in range(len(lam)) if lam[i].imag > 0 and 0.05 <= mc.f_hz[i] <= 4.0]
        return float(min(mc.zeta[i] for i in idx)) if idx else 1.0

    # the damping is not unimodal in the scale (modes trade places): scan, then refine
    grid = np.linspace(0.0, s.gain_max, 41)
    vals = [least_damping(c) for c in grid]
    k0 = int(np.argmax(vals))
    lo, hi = grid[max(k0 - 1, 0)], grid[min(k0 + 1, len(grid) - 1)]
    best = minimize_scalar(lambda c: -least_damping(c), bounds=(lo, hi), method="bounded",
                           options={"xatol": 1e-3})
    scale = float(best.x) if -best.fun >= vals[k0] else float(grid[k0])
    ctrls = controllers(scale)
    for g, k, t1, t2 in raw:
        params[g]["K"] = float(scale * k)
    zeta = least_damping(scale)
    return Design(method="conventional", case=case.name, controllers=ctrls,
                  parameters=params,
                  certificate={"certified": None, "method": "none (classical tuning); "
                               "closed-loop least damping ratio (modes up to 4 Hz) reported",
                               "min_damping": zeta, "gain_scale": scale},
                  settings={k: getattr(s, k) for k in s.__dataclass_fields__})
