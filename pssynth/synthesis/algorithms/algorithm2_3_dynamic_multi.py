"""Algorithms II + III over several operating points: one decentralized dynamic
controller K_D for every scenario plant.

1. Algorithms II + III (cone complementarity, eqs. 5.39-5.49, then the LMI in K_D) on
   every scenario plant s on its own: its Lyapunov matrix Y*_s and its own K_D^s.
2. A common start: the first K_D^s for which every scenario's BMI (5.35) holds with
   some Q_s — for K_D fixed the BMI is an LMI in (Q_s, Gamma_s), the P-step. Without
   one, Q_s = Y*_s.
3. Algorithm III over all scenarios: with the Q_s fixed, the BMI (5.35) of every
   scenario is an LMI in the shared block-diagonal K_D; the worst scenario's
   tr(Gamma_s) is minimised, then (with each Gamma_s relaxed by ``relax``) the least-norm
   K_D (or the largest common margin, ``k_step="max_margin"``). P-steps and K-steps
   alternate while the worst tr(Gamma_s) falls by 0.1 % or more (at most 6 rounds).

The certificate is per scenario
(:func:`pssynth.synthesis.algorithms.algorithm2_3_dynamic._certify`, numpy only): the BMI
(5.35) at (Y*_s, K_D), xi_i^s, and the eigenvalues of the full closed loop of each scenario.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Sequence

import numpy as np

from pssynth.errors import InfeasibleError
from pssynth.synthesis.algorithms import _decentral as dc
from pssynth.synthesis.algorithms.algorithm2_3_dynamic import (
    DynamicOFResult, DynamicOptions, _certify, _check_k_step, _design, _gain_norm_lmi,
    _kstep_bmi, _orders, _tf_coeffs, _validate, _xi_vector, full_closed_loop)
from pssynth.synthesis.damping_band import least_band_damping
from pssynth.synthesis.lmi import negdef, posdef
from pssynth.synthesis.plant import (InterconnectedPlant, check_scenario_set,
                                     scenario_labels)
from pssynth.synthesis.results import (Certificate, DecentralizedController,
                                       StateSpaceController, package_versions)

__all__ = ["dynamic_output_feedback_multi"]

ALGORITHM = ("Algorithms II+III over scenarios: Algorithm II per scenario, Algorithm III "
             "with one K_D for every scenario's BMI (5.35)")


def _check(plants, labels):
    plants = check_scenario_set(plants, InterconnectedPlant)
    return scenario_labels(labels, len(plants))


def _kstep_multi(es, Qs, *, margin, xi_min, relax, k_step, k_bound, name, opts,
                 named_out: list | None = None):
    """Algorithm III with one K_D for every scenario (Q_s fixed). Returns
    (ok, K blocks, per-scenario gammas, infos, message); ``named_out`` receives the
    named LMIs of the stage whose K_D is returned."""
    import cvxpy as cp
    e0 = es[0]
    N = e0.N
    K = [cp.Variable((e0.nc[i] + e0.m[i], e0.nc[i] + e0.q[i]), name=f"K{i}")
         for i in range(N)]
    tau = cp.Variable(nonneg=True, name="tau")
    cons, gams, bmis, sums = [], [], [], []
    for s, (e, Q) in enumerate(zip(es, Qs)):
        gam = [cp.Variable(nonneg=True, name=f"g{k}_s{s}") if e.hk[k] else None
               for k in range(N)]
        bmi, dim = _kstep_bmi(e, [dc.sym(q) for q in Q], K, gam)
        bmis.append((bmi, dim))
        gams.append(gam)
        act = [k for k in range(N) if e.hk[k]]
        if xi_min is not None:
            cons += [gam[k] <= (1.0 - 1e-7) / xi_min[k] ** 2 for k in act]
        sums.append(sum(e.hk[k] * gam[k] for k in act) if act else cp.Constant(0.0))
    norms = [L for L in (_gain_norm_lmi(K[i], tau, i) for i in range(N)) if L is not None]
    cons += [L.constraint for L in norms]
    worst = cp.Variable(name="worst_tr_gamma")
    named = [negdef(f"BMI (5.35) in K_D at Q_s = Y*_s [scenario {s}]", b, margin)
             for s, (b, _) in enumerate(bmis)]
    strict = [L.constraint for L in named]
    prob1 = cp.Problem(cp.Minimize(worst + 1e-6 * tau),
                       cons + strict + [sm <= worst for sm in sums])
    info1 = dc.solve(prob1, name, opts)
    infos = [info1]
    if info1["status"] not in dc.OK_STATUSES:
        bind = dc.binding_lmi(named + norms)
        return False, None, None, infos, (
            f"Algorithm III over {len(es)} scenarios: the LMI in one K_D at Q_s = Y*_s is "
            f"infeasible (status {info1['status']})"
            + (f"; most violated: {bind}" if bind else ""))
    g1 = [[None if g is None else float(g.value) for g in gam] for gam in gams]
    K1 = [np.asarray(k.value, float) for k in K]
    caps = [gam[k] <= g1[s][k] * (1.0 + relax) + 1e-9 for s, gam in enumerate(gams)
            for k in range(N) if gam[k] is not None]
    if k_step == "max_margin":
        s_m = cp.Variable(name="s_margin")
        named_mm = [negdef(f"BMI (5.35) + s I in K_D [scenario {s}] (max-margin stage)",
                           b + s_m * np.eye(d), margin) for s, (b, d) in enumerate(bmis)]
        mm = [L.constraint for L in named_mm]
        prob2 = cp.Problem(cp.Maximize(s_m), cons + caps + mm +
                           [s_m >= 0, s_m <= 1, tau <= float(k_bound) ** 2])
        what = f"max-margin K_D (||K_i|| <= {k_bound:g}, Gamma_s relaxed by {relax:.0e})"
    else:
        prob2 = cp.Problem(cp.Minimize(tau), cons + caps + strict)
        what = f"least-norm K_D (Gamma_s relaxed by {relax:.0e})"
    info2 = dc.solve(prob2, name, opts)
    infos.append(info2)
    if info2["status"] in dc.OK_STATUSES:
        g = [[None if x is None else float(x.value) for x in gam] for gam in gams]
        if named_out is not None:
            named_out[:] = named + norms + (named_mm if k_step == "max_margin" else [])
        return True, [np.asarray(k.value, float) for k in K], g, infos, what
    return True, K1, g1, infos, f"least worst-case Gamma K_D ({k_step} stage failed)"


def _pstep(e, K, *, margin, xi_min, name, opts, tag: str = "",
           named_out: list | None = None):
    """The BMI (5.35) of one scenario for a fixed K_D: an LMI in Q = bd(Q_i) > 0 and the
    gamma_k (least tr(Gamma)). Returns (ok, Q blocks, gammas, info); ``named_out``
    receives its named LMIs (their names end in ``tag``)."""
    import cvxpy as cp
    N = e.N
    Q = [cp.Variable((e.ne[i], e.ne[i]), symmetric=True, name=f"Q{i}") for i in range(N)]
    gam = [cp.Variable(nonneg=True, name=f"g{k}") if e.hk[k] else None for k in range(N)]
    bmi, _ = _kstep_bmi(e, Q, K, gam)
    act = [k for k in range(N) if e.hk[k]]
    named = [negdef(f"BMI (5.35) in Q at K_D fixed (P-step){tag}", bmi, margin)] + [
        posdef(f"station {i} Lyapunov Q_{i} > 0 (5.35){tag}", q, margin)
        for i, q in enumerate(Q)]
    if named_out is not None:
        named_out += named
    cons = [L.constraint for L in named]
    if xi_min is not None:
        cons += [gam[k] <= (1.0 - 1e-7) / xi_min[k] ** 2 for k in act]
    obj = cp.Minimize(sum(e.hk[k] * gam[k] for k in act)) if act else cp.Minimize(0)
    info = dc.solve(cp.Problem(obj, cons), name, opts)
    if info["status"] not in dc.OK_STATUSES:
        return False, None, None, info
    return (True, [dc.sym(np.asarray(q.value, float)) for q in Q],
            [None if g is None else float(g.value) for g in gam], info)


def _lyapunov_pstep(e, K, eps: float = 0.5):
    """A point of the BMI (5.35) for a fixed K_D without a solver (the P-step's
    fallback where the LMI solver fails on a badly scaled problem): per station the
    Lyapunov solution of A_cl,i Q_i + Q_i A_cl,i' = -2 W_i (A_cl,i = A~_i + B~_i K_i
    C~_i, which must be stable), so that the diagonal of (5.35) is -W; then
    gamma_k = n_act lambda_max(W^-1/2 Q H_k' H_k Q W^-1/2) / (1 - eps), so that its
    Schur complement is at most -eps W. Valid, not optimal: the xi_k = gamma_k^-1/2 it
    gives are small. Returns (ok, Q blocks, gammas)."""
    import scipy.linalg as sla

    N = e.N
    Q = []
    for i in range(N):
        Acl = e.A[i] + e.B[i] @ K[i] @ e.C[i]
        if np.linalg.eigvals(Acl).real.max() >= 0:
            return False, None, None
        Qi = sla.solve_continuous_lyapunov(Acl, -2.0 * np.diag(e.w[i]))
        Qi = 0.5 * (Qi + Qi.T)
        if np.linalg.eigvalsh(Qi).min() <= 0:
            return False, None, None
        Q.append(Qi)
    Qb = dc.block_diag(Q)
    wis = 1.0 / np.sqrt(np.concatenate([np.asarray(w, float) for w in e.w]))
    act = [k for k in range(N) if e.hk[k]]
    gam = [None] * N
    for k in act:
        R = (Qb @ e.Hc[k].T) * wis[:, None]
        gam[k] = len(act) * float(np.linalg.eigvalsh(R @ R.T).max()) / (1.0 - eps)
        gam[k] = max(gam[k], 1e-12)
    return True, Q, gam


def _shifted(Kb, nc, alpha):
    """K_D in the alpha-shifted extended coordinates (A_ci + alpha I)."""
    out = [np.array(K, float) for K in Kb]
    if alpha:
        for i, K in enumerate(out):
            K[:nc[i], :nc[i]] += alpha * np.eye(nc[i])
    return out


def _worst_tr(es, gams):
    return max(sum(e.hk[k] * g[k] for k in range(e.N) if g[k] is not None)
               for e, g in zip(es, gams))


def _algorithm_ii_each(plants, labels, nc, xi_v, o: DynamicOptions, log: list):
    """Step 1: Algorithms II + III on every scenario plant on its own.

    Returns ``(Ys, es, cands, no_y)``: per scenario its Lyapunov matrix Y*_s (None
    without one) and its extended data (prepared once, in
    :func:`~pssynth.synthesis.algorithms.algorithm2_3_dynamic._design`, and shared with
    steps 2-3), the scenarios' own certified K_D (in the alpha-shifted coordinates) and the
    messages of the scenarios without Y*_s."""
    Ys, es, cands, no_y = [], [], [], []
    for p, lab in zip(plants, labels):
        def prog(entry, lab=lab):
            entry = {**entry, "scenario": lab}
            log.append(entry)
            if o.progress:
                o.progress(entry)
        one = replace(o, progress=prog, raise_on_failure=False, xi_min=xi_v)
        t_s = time.perf_counter()
        nc_s, xi_s = _validate(p, nc, one)          # as dynamic_output_feedback does
        r, e = _design(p, nc_s, xi_s, one, t_s)
        Y = (r.variables or {}).get("Y_i")
        if Y is None:
            # kept going: another scenario's K_D may still serve this one (P-step)
            log.append({"stage": f"Algorithm II on {lab}", "message": r.message})
            no_y.append(f"{lab}: {r.message}")
        Ys.append(None if Y is None else [np.asarray(y, float) for y in Y])
        es.append(e)
        if r.success:
            cands.append((lab, _shifted(r.variables["K_i"], nc, o.alpha)))
    return Ys, es, cands, no_y


def _common_start(es, cands, kw: dict, log: list):
    """Step 2: the first scenario's own K_D for which every scenario's BMI (5.35) holds
    with some Q_s (the P-step, an LMI in Q_s for K_D fixed). Returns
    ``(Qs, label, gammas)``, all None without one."""
    for lab, K in cands:
        steps = [_pstep(e, K, **kw) for e in es]
        log.append({"stage": f"P-step at the K_D of {lab}",
                    "feasible": [x[0] for x in steps]})
        if all(x[0] for x in steps):
            return [x[1] for x in steps], lab, [x[2] for x in steps]
    return None, None, None


def _pk_rounds(es, Qs, start, gams, o: DynamicOptions, kw: dict, log: list,
               named: list):
    """Step 3: Algorithm III over all scenarios (one K_D, Q_s fixed) alternating with
    P-steps while the worst tr(Gamma_s) falls by 0.1 % or more (at most 6 rounds).

    Returns ``(K blocks, gammas, Qs, message, infos)``; K blocks None (and the message
    saying why) when the first K-step fails. ``named`` receives the named LMIs of the
    solves that gave the returned (K_D, Q_s): the last P-steps, else the last K-step."""
    Kb, infos, kmsg = None, [], ""
    prev = np.inf if start is None else _worst_tr(es, gams)
    for it in range(1, 7):
        k_named: list = []
        ok, Kn, gn, infos, msg = _kstep_multi(es, Qs, relax=o.relax, k_step=o.k_step,
                                              k_bound=o.k_bound, named_out=k_named, **kw)
        log.append({"stage": f"Algorithm III over the scenarios, round {it}",
                    "message": msg, "statuses": [i["status"] for i in infos],
                    "wall_s": sum(i["wall_s"] for i in infos)})
        if not ok:
            if Kb is None:
                why = (f"{msg}; at the Y*_s of Algorithm II" if start is None else msg) + (
                    "" if start is not None else "; no scenario's own K_D satisfies the "
                    "BMI (5.35) of every scenario either (P-steps infeasible)")
                return None, None, Qs, why, infos
            break
        Kb, gams, kmsg = Kn, gn, msg + (f" (start: the K_D of {start})" if start else "")
        named[:] = k_named
        p_named: list = []
        steps = [_pstep(e, Kb, tag=f" [scenario {s}]", named_out=p_named, **kw)
                 for s, e in enumerate(es)]
        if not all(x[0] for x in steps):
            break
        Qs, gams = [x[1] for x in steps], [x[2] for x in steps]
        named[:] = p_named
        worst = _worst_tr(es, gams)
        log.append({"stage": f"P-step, round {it}", "worst_tr_gamma": float(worst)})
        if not worst < prev * (1 - 1e-3):
            break
        prev = worst
    if o.alpha:
        Kb = [np.array(K) for K in Kb]
        for i, K in enumerate(Kb):
            K[:es[0].nc[i], :es[0].nc[i]] -= o.alpha * np.eye(es[0].nc[i])
    return Kb, gams, Qs, kmsg, infos


def _blocks_to_params(K, nc: int) -> np.ndarray:
    """A station's realization block [[A_c, B_c], [C_c, D_c]] as the parameters of
    :class:`~pssynth.synthesis.algorithms.tuner.FreeLocalStructure` (A, B, C, D
    row-major)."""
    K = np.asarray(K, float)
    return np.concatenate([K[:nc, :nc].ravel(), K[:nc, nc:].ravel(), K[nc:, :nc].ravel(),
                           K[nc:, nc:].ravel()])


def _worst_band_damping(plants, Kb, nc, band) -> float:
    """min over scenarios of the least band damping (guard included) of the full closed
    loop with the realization blocks Kb."""
    out = []
    for p in plants:
        ctrl = DecentralizedController(tuple(
            StateSpaceController(A=K[:n, :n], B=K[:n, n:], C=K[n:, :n], D=K[n:, n:])
            for K, n in zip(Kb, nc)))
        out.append(least_band_damping(full_closed_loop(p, ctrl), band))
    return float(min(out))


def _damping_stage(plants, es, Kb, Qs, gams, o: DynamicOptions, kw: dict, log: list,
                   named: list):
    """The damping stage (``zeta_min``; :class:`DynamicOptions`): when Algorithm III's
    K_D leaves a scenario's band damping under ``zeta_min``, the multi-scenario tuner's
    max-min damping (:func:`~pssynth.synthesis.algorithms.tuner.tune_decentralized`, the
    guard below the band on) on the free entries of every station's realization, over
    every scenario's full and decoupled loops (the P-step needs the decoupled loops
    stable), its first start K_D and ``damping_starts`` - 1 seeded random ones; then a
    P-step of (5.35) per scenario at the damped K_D. Returns
    ``(Kb, Qs, gams, message)``: the damped K_D when it is better (its P-steps' Q_s when
    they are all feasible, else the message says which are not and the certificate
    fails), else the input."""
    from pssynth.synthesis.algorithms.tuner import FreeLocalStructure, tune_decentralized

    nc = list(es[0].nc)
    band, guarded = o.damping_band_rad_s, _guarded_band(o)
    z0 = _worst_band_damping(plants, Kb, nc, guarded)
    if z0 >= o.zeta_min:
        log.append({"stage": "damping stage", "worst_damping": z0,
                    "message": "Algorithm III's K_D meets zeta_min"})
        return Kb, Qs, gams, ""
    sizes = {(n, K.shape[0] - n, K.shape[1] - n) for K, n in zip(Kb, nc)}
    if len(sizes) != 1:
        log.append({"stage": "damping stage", "worst_damping": z0,
                    "message": "skipped: the stations' controllers differ in size"})
        return Kb, Qs, gams, "damping stage skipped (stations of different sizes)"
    n, m, q = sizes.pop()
    bound = max(100.0, 5.0 * max(float(np.abs(K).max(initial=0.0)) for K in Kb))
    form = FreeLocalStructure(order=n, bound=bound, n_in=q, n_out=m)
    band_hz = (0.0, np.inf) if band is None else (band[0] / (2 * np.pi),
                                                 band[1] / (2 * np.pi))
    t0 = time.perf_counter()
    # the decoupled loops (A_D: every interconnection removed) are tuned too: the P-step
    # of (5.35) has a block-diagonal Q_s only if each station's own loop is stable
    r = tune_decentralized([(p.A, p.B, p.C) for p in plants]
                           + [(p.A_D, p.B, p.C) for p in plants], form, band_hz=band_hz,
                           guard_below_band=band is not None,
                           starts=max(1, int(o.damping_starts)), seed=0,
                           initial=[_blocks_to_params(K, n) for K in Kb],
                           max_iter=int(o.damping_iter), polish_iter=int(o.damping_iter))
    Kn = []
    for par in r.parameters:
        A, B, C, D = (np.asarray(par[k], float).reshape(sh) for k, sh in
                      (("A", (n, n)), ("B", (n, q)), ("C", (m, n)), ("D", (m, q))))
        Kn.append(np.block([[A, B], [C, D]]))
    z1 = _worst_band_damping(plants, Kn, nc, guarded)
    entry = {"stage": "damping stage (max-min damping, tuner)", "worst_damping": z1,
             "from": z0, "accepted": bool(z1 > z0), "wall_s": time.perf_counter() - t0}
    log.append(entry)
    if o.progress:
        o.progress(entry)
    if not z1 > z0:
        return Kb, Qs, gams, "damping stage: no better K_D"
    p_named: list = []
    Ks = _shifted(Kn, nc, o.alpha)
    steps, how = [], []
    for s, e in enumerate(es):
        s_named: list = []
        x = _pstep(e, Ks, tag=f" [scenario {s}]", named_out=s_named, **kw)
        if x[0]:
            p_named += s_named        # the solved LMIs are listed in the certificate
            how.append("lmi")
        else:                         # the solver failed: Lyapunov equations instead
            ok, Q, g = _lyapunov_pstep(e, Ks)
            x = (ok, Q, g, None)
            how.append("lyapunov" if ok else "none")
        steps.append(x)
    bad = [s for s, x in enumerate(steps) if not x[0]]
    log.append({"stage": "P-step at the damped K_D", "feasible": [x[0] for x in steps],
                "route": how})
    if bad:
        return Kn, Qs, gams, (f"damping stage: worst band damping {z0:.4f} -> {z1:.4f}, "
                              f"but the BMI (5.35) has no Q_s at the damped K_D in "
                              f"scenarios {bad}")
    named[:] = p_named
    n_lyap = how.count("lyapunov")
    return (Kn, [x[1] for x in steps], [x[2] for x in steps],
            f"damping stage: worst band damping {z0:.4f} -> {z1:.4f}"
            + (f"; (5.35)'s Q_s from Lyapunov equations in {n_lyap} of {len(es)} "
               "scenarios (the LMI solver failed there; valid, small xi)" if n_lyap else ""))


def _certify_all(plants, es, Qs, gams, labels, Kb, o: DynamicOptions, xi_v):
    """Per-scenario certificates
    (:func:`~pssynth.synthesis.algorithms.algorithm2_3_dynamic._certify`, numpy only) and
    their conjunction. Returns ``(certificate, per, certs, ctrl, xi_least, worst,
    fails)``."""
    per, certs = [], []
    ctrl = None
    for p, e, Y, g, lab in zip(plants, es, Qs, gams, labels):
        cert, ctrl_s, _, xi, by, unstable = _certify(p, e, Y, Kb, g, None, None,
                                                     margin=o.margin, xi_min=xi_v,
                                                     alpha=o.alpha)
        ctrl = ctrl or ctrl_s
        certs.append(cert)
        per.append({"label": lab, "certified": cert.certified, "xi": [float(v) for v in xi],
                    "spectral_abscissa": cert.spectral_abscissa,
                    "min_damping": cert.details.get("min_damping_oscillatory"),
                    "nominal_certified_by": by,
                    "reasons": [r for r in cert.reasons if not r.startswith("note:")]})
    fails = [f"{x['label']}: {'; '.join(x['reasons'])}" for x in per if not x["certified"]]
    xi_least = tuple(float(min(x["xi"][i] for x in per)) for i in range(es[0].N))
    worst = max(range(len(per)), key=lambda s: per[s]["spectral_abscissa"])
    by = "lyapunov" if all(x["nominal_certified_by"] == "lyapunov" for x in per) else (
        "eigenvalues" if all(x["nominal_certified_by"] != "none" for x in per) else "none")
    cert = Certificate(
        certified=not fails, reasons=tuple(fails),
        spectral_abscissa=max(x["spectral_abscissa"] for x in per),
        min_damping=min(c.min_damping for c in certs), xi=xi_least,
        lmi_min_eigs={f"{x['label']}: {k}": v for x, c in zip(per, certs)
                      for k, v in c.lmi_min_eigs.items()}, margin=certs[0].margin,
        details={"per_scenario": per, "binding_scenario": per[worst]["label"],
                 "nominal_certified_by": by,
                 "gain_norms_K_i": certs[0].details["gain_norms_K_i"],
                 "unstable_controllers": certs[0].details["unstable_controllers"]})
    return cert, per, certs, ctrl, xi_least, worst, fails


def _guarded_band(o: DynamicOptions):
    """The requirement's band with its guard below the lower edge, or None."""
    band = o.damping_band_rad_s
    return None if band is None else (float(band[0]), float(band[1]), True)


def _damping_requirement(cert, per, certs, o: DynamicOptions, fails):
    """``zeta_min`` checked per scenario on the eigenvalues of the full closed loop that
    its certificate computed (the band with its guard); the certificate's
    ``min_damping`` becomes the worst band damping. Returns (certificate, fails)."""
    band = o.damping_band_rad_s
    zs = [least_band_damping(np.asarray(c.details["eigenvalues"]), _guarded_band(o))
          for c in certs]
    for x, z in zip(per, zs):
        x["band_damping"] = z
    short = [f"{x['label']}: least band damping {z:.4f} < zeta_min {o.zeta_min:.4f}"
             for x, z in zip(per, zs) if not z >= o.zeta_min]
    fails = list(fails) + short
    cert = replace(cert, certified=not fails, reasons=tuple(cert.reasons) + tuple(short),
                   min_damping=float(min(zs)),
                   details={**cert.details, "zeta_min": float(o.zeta_min),
                            "damping_band_rad_s": None if band is None else list(band)})
    return cert, fails


def dynamic_output_feedback_multi(plants: Sequence[InterconnectedPlant], orders,
                                  options: DynamicOptions | None = None, *,
                                  labels: Sequence[str] | None = None,
                                  **overrides) -> DynamicOFResult:
    """Robust decentralized dynamic output feedback for several scenario plants.

    Parameters
    ----------
    plants : sequence of InterconnectedPlant
        Scenario plants with the same partition (their state coordinates may differ:
        K_D acts on the measurements, the controls and its own states only).
    orders : int or sequence of int
        Controller order n_ci per subsystem.
    options : DynamicOptions, optional
        As in
        :func:`~pssynth.synthesis.algorithms.algorithm2_3_dynamic.dynamic_output_feedback`;
        ``time_limit_s`` is per scenario's Algorithm II, ``progress`` is called with each
        Algorithm II iteration's log entry (with its ``scenario``), ``raise_on_failure``
        raises :class:`~pssynth.errors.InfeasibleError` on failure.
    labels : sequence of str, optional
        Scenario names in the certificate.
    **overrides
        Any field of
        :class:`~pssynth.synthesis.algorithms.algorithm2_3_dynamic.DynamicOptions` by name.

    Returns
    -------
    DynamicOFResult
        ``controller`` (one DecentralizedController), ``xi`` (the least xi_i over the
        scenarios), ``per_scenario`` (label, xi, spectral abscissa, certified, reasons);
        the certificate is their conjunction.

    Notes
    -----
    The steps of the module docstring: :func:`_algorithm_ii_each`,
    :func:`_common_start`, :func:`_pk_rounds`, :func:`_certify_all`.
    With identical scenarios the problem of Algorithm III is the single-model one (each
    scenario's LMI is the same), so the multi-model design equals the single-model one.
    """
    from pssynth.options import with_overrides

    t_start = time.perf_counter()
    o = with_overrides(DynamicOptions, options, overrides, "dynamic_output_feedback_multi")
    plants = list(plants)
    labels = _check(plants, labels)
    N = plants[0].N
    nc = _orders(orders, N)
    _check_k_step(o.k_step)
    xi_v = _xi_vector(o.xi_min, N)
    # the multi-model K- and P-steps are cvxpy problems: with solver="barrier" (used by
    # each scenario's Algorithm II) they take the default SDP solver
    barrier = isinstance(o.solver, str) and o.solver.strip().upper() == "BARRIER"
    name, opts = dc.resolve_solver(None if barrier else o.solver,
                                   None if barrier else o.solver_options)
    log: list[dict] = []
    Ys, es, cands, no_y = _algorithm_ii_each(plants, labels, nc, xi_v, o, log)
    kw = dict(margin=o.margin, xi_min=xi_v, name=name, opts=opts)
    Qs, start, gams = _common_start(es, cands, kw, log)
    if Qs is None and no_y:
        return _fail("Algorithm II gave no Lyapunov matrix Y* on " + "; ".join(no_y)[:300]
                     + "; and no scenario's own K_D satisfies the BMI (5.35) of every "
                     "scenario (P-steps infeasible)", "lmi_B_C", o.raise_on_failure, log,
                     t_start, labels, nc)
    named: list = []
    Kb, gams, Qs, kmsg, infos = _pk_rounds(es, Qs or Ys, start, gams, o, kw, log, named)
    if Kb is None:
        return _fail(kmsg, "scenarios", o.raise_on_failure, log, t_start, labels, nc)
    if o.zeta_min is not None:
        Kb, Qs, gams, dmsg = _damping_stage(plants, es, Kb, Qs, gams, o, kw, log, named)
        kmsg = f"{kmsg}; {dmsg}" if dmsg else kmsg
    cert, per, certs, ctrl, xi_least, worst, fails = _certify_all(
        plants, es, Qs, gams, labels, Kb, o, xi_v)
    if o.zeta_min is not None:
        cert, fails = _damping_requirement(cert, per, certs, o, fails)
    cert = dc.with_named_lmis(cert, named)
    timings = {"total_s": time.perf_counter() - t_start}
    settings = {"orders": tuple(nc), "gamma_weight": o.gamma_weight, "alpha": o.alpha,
                "max_iter": int(o.max_iter), "tol": o.tol, "margin": o.margin,
                "relax": o.relax, "k_step": o.k_step, "k_bound": o.k_bound, "solver": name,
                "scenarios": list(labels)}
    msg = (f"certified in all {len(plants)} scenarios: orders {tuple(nc)}, least xi = "
           f"[{', '.join(f'{v:.4g}' for v in xi_least)}], worst spectral abscissa "
           f"{cert.spectral_abscissa:.4g} ({per[worst]['label']}); {kmsg}"
           if not fails else "failed (certificate): " + "; ".join(fails)[:400])
    res = DynamicOFResult(
        algorithm=ALGORITHM, controller=ctrl if not fails else None,
        gamma=float(max(sum(v for v in g if v is not None) for g in gams)),
        bounds={"xi": xi_least}, solver={"name": name, "version": dc.solver_version(name),
                                         "status": infos[-1]["status"], "tolerances": opts},
        iterations=tuple(log), timings=timings, certificate=cert, settings=settings,
        versions=package_versions(), variables={"K_i": tuple(Kb)}, success=not fails,
        message=msg, orders=tuple(nc), xi=xi_least, nominal_certified_by=cert.details[
            "nominal_certified_by"], stop_reason=kmsg, unstable_controllers=tuple(
            certs[0].details["unstable_controllers"]),
        tf_coefficients=_tf_coeffs(ctrl), per_scenario=tuple(per))
    if fails and o.raise_on_failure:
        raise InfeasibleError(f"dynamic_output_feedback_multi: {msg}", status="certificate",
                              binding="certificate", partial=tuple(log))
    return res


def _fail(msg, binding, raise_on_failure, log, t_start, labels, nc):
    if raise_on_failure:
        raise InfeasibleError(f"dynamic_output_feedback_multi: {msg}", status="failed",
                              binding=binding, partial=tuple(log))
    return DynamicOFResult(algorithm=ALGORITHM, controller=None, iterations=tuple(log),
                           timings={"total_s": time.perf_counter() - t_start},
                           certificate=None, settings={"scenarios": list(labels)},
                           versions=package_versions(), success=False,
                           message=f"failed ({binding}): {msg}", orders=tuple(nc),
                           stop_reason=msg)
