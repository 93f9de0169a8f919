"""Full-order H-infinity output feedback of a discrete-time plant by LMIs.

The discrete counterpart of Theorem 4.2 (eqs. 4.16-4.31): the bounded-real lemma of
x+ = A_cl x + B_cl w, z = C_cl x + D_cl w with ||T_zw||_inf < gamma on the unit circle,

    [[-P^-1, A_cl, B_cl, 0], [A_cl', -P, 0, C_cl'], [B_cl', 0, -gamma I, D_cl'],
     [0, C_cl, D_cl, -gamma I]] < 0,   P > 0,

with the controller eliminated (Gahinet and Apkarian's projection, discrete form): with
N_R a basis of ker [B2', D12'] and N_S a basis of ker [C2, D21],

    bd(N_R, I)' [[A R A' - R, A R C1', B1], [C1 R A', C1 R C1' - gamma I, D11],
                 [B1', D11', -gamma I]] bd(N_R, I) < 0,
    bd(N_S, I)' [[A' S A - S, A' S B1, C1'], [B1' S A, B1' S B1 - gamma I, D11'],
                 [C1, D11, -gamma I]] bd(N_S, I) < 0,
    [[R, I], [I, S]] >= 0,

linear in R, S and gamma. Step 1 minimises gamma; step 2 fixes P_cl from R, S
(``P_cl^-1 = [[R, M], [M', *]]``, :func:`hinf._reconstruct_Pcl`) at a level a little
above the optimum and solves the bounded-real LMI, affine in the controller
K = [[A_K, B_K], [C_K, D_K]], in coordinates where P_cl = I (P_cl = L L',
A~ = L' A_cl L^-T, B~ = L' B_cl, C~ = C_cl L^-T). The certificate is independent: the
closed loop formed again, its spectral radius, and its H-infinity norm on the unit
circle (AB13DD).
"""

from __future__ import annotations

import time

import cvxpy as cp
import numpy as np

from pssynth.errors import SynthesisInputError
from pssynth.synthesis.certify import closed_loop
from pssynth.synthesis.lmi import (DEFAULT_MARGIN, CompiledProblem, negdef, posdef,
                                   null_space_basis, sym_bmat)
from pssynth.synthesis.norms import hinf_norm
from pssynth.synthesis.plant import GeneralizedPlant
from pssynth.synthesis.results import Certificate, StateSpaceController

__all__ = ["hinf_output_feedback_discrete"]


def _projected(g: GeneralizedPlant, R, S, gam, margin):
    """The two projected LMIs and the coupling (module docstring)."""
    n, nw, nz = g.n, g.nw, g.nz
    NR = null_space_basis(np.hstack([g.B2.T, g.D12.T]), method="orthonormal")
    NS = null_space_basis(np.hstack([g.C2, g.D21]), method="orthonormal")
    A, B1, C1, D11 = g.A, g.B1, g.C1, g.D11
    MR = sym_bmat([[A @ R @ A.T - R], [C1 @ R @ A.T, C1 @ R @ C1.T - gam * np.eye(nz)]])
    kR = NR.shape[1]
    top = NR.T @ MR @ NR
    side = NR.T @ np.vstack([B1, D11])
    lmi_r = sym_bmat([[top], [side.T, -gam * np.eye(nw)]]) if kR else None
    MS = sym_bmat([[A.T @ S @ A - S], [B1.T @ S @ A, B1.T @ S @ B1 - gam * np.eye(nw)]])
    kS = NS.shape[1]
    topS = NS.T @ MS @ NS
    sideS = NS.T @ np.hstack([C1, D11]).T
    lmi_s = sym_bmat([[topS], [sideS.T, -gam * np.eye(nz)]]) if kS else None
    out = [posdef("coupling [[R, I], [I, S]]", sym_bmat([[R], [np.eye(n), S]]), 0.0)]
    if lmi_r is not None:
        out.append(negdef("projected R (discrete BRL)", lmi_r, margin))
    if lmi_s is not None:
        out.append(negdef("projected S (discrete BRL)", lmi_s, margin))
    return out


def _controller(g: GeneralizedPlant, P, gamma, margin, solver, solver_options):
    """The controller LMI at fixed P_cl (module docstring); K or None."""
    from pssynth.synthesis.hinf import _augmented

    n, nw, nu, nz, ny = g.n, g.nw, g.nu, g.nz, g.ny
    nc = n
    L = np.linalg.cholesky(P)
    Lt, Lit = L.T, np.linalg.inv(L.T)
    A0, B0, C0, B1, C1, D12, D21 = _augmented(g, g.A, nc)
    K = cp.Variable((nc + nu, nc + ny), name="K")
    At = Lt @ A0 @ Lit + (Lt @ B0) @ K @ (C0 @ Lit)
    Bt = Lt @ B1 + (Lt @ B0) @ K @ D21
    Ct = C1 @ Lit + D12 @ K @ (C0 @ Lit)
    Dt = g.D11 + D12 @ K @ D21
    m = 2 * n
    brl = sym_bmat([[-np.eye(m)], [At.T, -np.eye(m)], [Bt.T, np.zeros((nw, m)),
                                                       -gamma * np.eye(nw)],
                    [np.zeros((nz, m)), Ct, Dt, -gamma * np.eye(nz)]])
    prob = CompiledProblem(cp.Problem(cp.Minimize(0), [brl << -margin * np.eye(
        brl.shape[0])]), solver=solver, solver_options=solver_options)
    info = prob.solve()
    return (np.array(K.value) if info.ok and K.value is not None else None), info


def hinf_output_feedback_discrete(plant: GeneralizedPlant, *, gamma: float | None = None,
                                  backoff: float = 1e-3, margin: float = DEFAULT_MARGIN,
                                  solver: str | None = None,
                                  solver_options: dict | None = None,
                                  lyap_bound: float = 1e6):
    """Full-order discrete-time H-infinity output feedback (module docstring).

    Parameters
    ----------
    plant : GeneralizedPlant
        Discrete-time (``dt`` set), D22 = 0.
    gamma : float, optional
        The level; default the LMI optimum times (1 + ``backoff``).
    backoff : float
        Relative back-off above the optimum for the controller step (x2.5 up to 10
        times while the controller LMI fails).
    margin, solver, solver_options : as :class:`~pssynth.synthesis.hinf.LMIOptions`.
    lyap_bound : float
        Bound on R and S in the minimisation (keeps P_cl well conditioned).

    Returns
    -------
    HinfResult
        ``bounds["gamma_opt_lmi"]`` the LMI optimum; the certificate: spectral radius
        below 1 and ||T_zw||_inf (unit circle, AB13DD) at most gamma (1 + 1e-6).

    Raises
    ------
    SynthesisInputError
        A continuous plant, D22 != 0, or an infeasible level.
    """
    from pssynth.synthesis.hinf import HinfResult, _reconstruct_Pcl, _versions

    if getattr(plant, "dt", None) is None:
        raise SynthesisInputError("hinf_output_feedback_discrete: expected a discrete "
                                  "plant (dt set), got dt=None; use hinf_output_feedback",
                                  field="dt", expected="> 0", got=None)
    if np.any(plant.D22 != 0):
        raise SynthesisInputError(
            "D22: expected 0 for hinf_output_feedback_discrete; remove the feedthrough "
            "u -> y by a loop shift first", field="D22", expected=0, got="nonzero")
    g, n = plant, plant.n
    t0 = time.perf_counter()
    R = cp.Variable((n, n), symmetric=True, name="R")
    S = cp.Variable((n, n), symmetric=True, name="S")
    gv = cp.Variable(name="gamma")
    lmis = _projected(g, R, S, gv, margin)
    cons = [lm.constraint for lm in lmis]
    cons += [R << lyap_bound * np.eye(n), S << lyap_bound * np.eye(n), gv >= 0]
    iters = []
    p1 = CompiledProblem(cp.Problem(cp.Minimize(gv), cons), solver=solver,
                         solver_options=solver_options)
    info = p1.solve()
    iters.append({"phase": "minimise gamma", "status": info.status,
                  "gamma": None if gv.value is None else float(gv.value)})
    if not info.ok or gv.value is None:
        raise SynthesisInputError(f"hinf_output_feedback_discrete: the projected LMIs "
                                  f"have no solution ({info.status}): the plant is not "
                                  "stabilisable/detectable or the level is unbounded",
                                  field="plant", expected="feasible", got=info.status)
    g_opt = float(gv.value)
    K, level, b = None, gamma, backoff
    for _ in range(6):
        level = gamma if gamma is not None else g_opt * (1 + b)
        p2 = CompiledProblem(cp.Problem(cp.Minimize(0), [c for c in cons[:-1]]
                                        + [gv == level]), solver=solver,
                             solver_options=solver_options)
        info2 = p2.solve()
        if info2.ok and R.value is not None:
            P = _reconstruct_Pcl(np.array(R.value), np.array(S.value))
            if np.linalg.eigvalsh(P).min() > 0:
                K, info3 = _controller(g, P, level, margin, solver, solver_options)
                iters.append({"phase": "controller", "gamma": level,
                              "status": info3.status})
                if K is not None:
                    break
        if gamma is not None:
            break
        b *= 2.5
    return _result(g, K, level, g_opt, iters, t0, HinfResult, _versions,
                   dict(gamma=gamma, backoff=backoff, margin=margin, solver=solver))


def _result(g, K, level, g_opt, iters, t0, HinfResult, versions, settings):
    """The result with its independent certificate."""
    reasons, rho, nrm, ctrl = [], float("nan"), float("inf"), None
    if K is None:
        reasons.append(f"no controller at gamma = {level:.6g} (controller LMI failed)")
    else:
        n = g.n
        ctrl = StateSpaceController(K[:n, :n], K[:n, n:], K[n:, :n], K[n:, n:],
                                    name="hinf_discrete")
        cl = closed_loop(g, ctrl)
        rho = float(np.max(np.abs(np.linalg.eigvals(cl[0])))) if cl[0].size else 0.0
        if not rho < 1.0:
            reasons.append(f"closed loop unstable: spectral radius {rho:.6g} >= 1")
        else:
            nrm = float(hinf_norm(cl, dt=g.dt))
            if not nrm <= level * (1 + 1e-6):
                reasons.append(f"||T_zw||_inf = {nrm:.6g} above gamma = {level:.6g}")
    cert = Certificate(certified=not reasons, reasons=tuple(reasons),
                       hinf_norm=nrm if np.isfinite(nrm) else None,
                       details={"spectral_radius": rho, "dt": g.dt})
    return HinfResult(algorithm="hinf_output_feedback_discrete (discrete projected LMIs)",
                      controller=ctrl, gamma=level, bounds={"gamma_opt_lmi": g_opt},
                      iterations=tuple(iters), certificate=cert, settings=settings,
                      versions=versions(), success=cert.certified,
                      timings={"total_s": time.perf_counter() - t0},
                      message=("certified, ||T_zw||_inf = %.6g" % nrm) if cert.certified
                      else "; ".join(reasons))
