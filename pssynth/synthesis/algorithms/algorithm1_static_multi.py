"""Algorithm I over several operating points: one static output gain F_D for all.

The multi-model form of Section 5.2's Theorem 5.1 with the clustering (5.15)-(5.18).
For scenario plants s = 1..S (the same decentralized structure: partition, C_D, U)::

    find  L_C, Q_C            (shared: they define F_D = L_C (I + C_D U Q_C)^-1)
          Q_O^s, gamma_i^s    (per scenario)
    s.t.  LMI (5.19) of scenario s with Q_D^s = Q_O^s + U Q_C U', L_D = L_C U',
          Q_O^s C_D' = U,  Q_D^s > 0,  gain bounds (5.20) on L_D and every Q_D^s,
    minimise  max_s sum_i gamma_i^s.

Why it is exact: with Q_O^s C_D' = U for every s, U' (Q_D^s)^-1 = (I + C_D U Q_C)^-1 C_D
for every s, so K_D^s = L_D (Q_D^s)^-1 = F_D C_D is the same gain in every scenario; the
Lyapunov matrices differ, so this is less conservative than one common Lyapunov matrix.
Each scenario's LMI proves robust stability of that scenario's interconnected plant for
its own bounds xi_i^s = (gamma_i^s)^-1/2 (eq. 5.2).

The certificate is per scenario
(:func:`pssynth.synthesis.algorithms.algorithm1_static._certify`, in numpy without the
solver) and the result's certificate is their conjunction.
"""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np

from pssynth.errors import InfeasibleError, SynthesisInputError
from pssynth.synthesis.algorithms import _decentral as dc
from pssynth.synthesis.algorithms.algorithm1_static import (
    StaticOFResult, _certify, _diagnose, _extract, _inputs, _loginfo, _prepare, _resolve_U,
    _solve_lmi, _solver_version, controller_from_F, static_output_feedback)
from pssynth.synthesis.fixed_modes import require_no_unstable_fixed_modes
from pssynth.synthesis.lmi import CERTIFIED_LMI_MARGIN
from pssynth.synthesis.plant import (InterconnectedPlant, check_scenario_set,
                                     require_continuous, scenario_labels)
from pssynth.synthesis.results import Certificate, package_versions

__all__ = ["static_output_feedback_multi"]

ALGORITHM = ("Algorithm I over scenarios: decentralized static output feedback, BBD "
             "clustering, one F_D, per-scenario Lyapunov (Theorem 5.1, eqs. 5.15-5.20)")


def _check_plants(plants: Sequence[InterconnectedPlant]) -> None:
    plants = check_scenario_set(plants, InterconnectedPlant)
    for s, p in enumerate(plants):
        require_continuous(p, "static_output_feedback_multi")
        require_no_unstable_fixed_modes(p, f"static_output_feedback_multi: plants[{s}]")
    p0 = plants[0]
    for s, p in enumerate(plants[1:], start=1):
        scale = max(float(np.abs(p0.C).max()), 1e-300)
        if np.abs(p.C - p0.C).max() > 1e-9 * scale:
            raise SynthesisInputError(
                f"plants[{s}]: expected the output matrix C_D of plants[0] (F_D = "
                "L_C (I + C_D U Q_C)^-1 is one gain only when every scenario measures the "
                f"same state combination), got a difference of "
                f"{np.abs(p.C - p0.C).max():.3g}; give the scenario plants in the same "
                "state coordinates", field=f"plants[{s}].C", expected="C of plants[0]",
                got="different C")


def _certify_all(plants, ds, b, labels, *, alpha, xi_v, gb, margin, P):
    """Every scenario's numpy certificate at the shared F_D, and their summary.
    Returns (F, per-scenario list, Certificate, failures, least xi_i, worst index)."""
    F = None
    per, certs = [], []
    N = plants[0].N
    for s, (p, d) in enumerate(zip(plants, ds)):
        Qorig, Fs, gam = _extract(d, b, N, p.m, p.q, scenario=s)
        F = Fs if F is None else F
        cert, xi, by = _certify(p, Qorig, F, gam, alpha=alpha, xi_min=xi_v,
                                gain_bounds=gb, margin=margin, pattern=P)
        certs.append(cert)
        per.append({"label": labels[s], "certified": cert.certified, "xi": list(xi),
                    "spectral_abscissa": cert.spectral_abscissa,
                    "min_damping": cert.details.get("min_damping_oscillatory"),
                    "nominal_certified_by": by,
                    "reasons": [r for r in cert.reasons if not r.startswith("note:")]})
    fails = [f"{x['label']}: {'; '.join(x['reasons'])}" for x in per if not x["certified"]]
    xi_min_over = [float(min(x["xi"][i] for x in per)) for i in range(N)]
    worst = max(range(len(per)), key=lambda s: per[s]["spectral_abscissa"])
    cert = Certificate(
        certified=not fails, reasons=tuple(fails),
        spectral_abscissa=max(x["spectral_abscissa"] for x in per),
        min_damping=min(c.min_damping for c in certs), xi=tuple(xi_min_over),
        lmi_min_eigs={f"{x['label']}: {k}": v for x, c in zip(per, certs)
                      for k, v in c.lmi_min_eigs.items()},
        margin=certs[0].margin,
        details={"per_scenario": per, "binding_scenario": per[worst]["label"],
                 "nominal_certified_by": "lyapunov" if all(
                     x["nominal_certified_by"] == "lyapunov" for x in per) else (
                     "eigenvalues" if all(x["nominal_certified_by"] != "none" for x in per)
                     else "none"),
                 "gamma_certified": certs[worst].details["gamma_certified"]})
    return F, per, dc.with_named_lmis(cert, b.named), fails, xi_min_over, worst


def _single(plant, label, kw) -> StaticOFResult:
    """One scenario: :func:`static_output_feedback` with its per-scenario entry."""
    import dataclasses
    r = static_output_feedback(plant, **kw)
    per = ({"label": label, "certified": r.certified, "xi": list(r.xi),
            "spectral_abscissa": r.certificate.spectral_abscissa if r.certificate
            else float("nan"),
            "min_damping": r.certificate.details.get("min_damping_oscillatory")
            if r.certificate else float("nan"),
            "nominal_certified_by": r.nominal_certified_by},)
    return dataclasses.replace(r, per_scenario=per)


def static_output_feedback_multi(plants: Sequence[InterconnectedPlant], *, U=None,
                                 xi_min=None, gain_bounds=None, alpha: float = 0.0,
                                 pattern=None, margin: float = CERTIFIED_LMI_MARGIN,
                                 solver=None,
                                 solver_options: dict | None = None,
                                 raise_on_failure: bool = True,
                                 labels: Sequence[str] | None = None) -> StaticOFResult:
    """One output gain F_D (u = F_D y) for several scenario plants: every scenario's
    LMI (5.19)-(5.20) with its own Lyapunov matrix (see the module docstring).

    Parameters
    ----------
    plants : sequence of InterconnectedPlant
        The scenario plants, same partition and the same C_D; plants[0] is the nominal
        one (it chooses U for ``U="state_feedback"``).
    U, xi_min, gain_bounds, alpha, pattern, margin, solver, solver_options
        As in
        :func:`~pssynth.synthesis.algorithms.algorithm1_static.static_output_feedback`, for
        every scenario (the gain bounds (5.20) bound L_D and every Q_D^s).
    raise_on_failure : bool
        Raise :class:`~pssynth.errors.InfeasibleError` on infeasibility or a failed
        scenario certificate.
    labels : sequence of str, optional
        Scenario names (default "scenario 0", ...).

    Returns
    -------
    StaticOFResult
        ``F``, ``local_gains``, ``xi`` (least xi_i over the scenarios);
        ``per_scenario`` (= certificate ``details["per_scenario"]``): per scenario
        xi_i, spectral abscissa, least damping, ``nominal_certified_by``, certified.

    Examples
    --------
    >>> from pssynth.synthesis.testing import two_unstable_stations
    >>> r = static_output_feedback_multi([two_unstable_stations(1.0),
    ...                                   two_unstable_stations(1.5)])
    >>> bool(r.success), len(r.per_scenario)
    (True, 2)
    """
    t_start = time.perf_counter()
    plants = list(plants)
    _check_plants(plants)
    labels = scenario_labels(labels, len(plants))
    if len(plants) == 1:
        return _single(plants[0], labels[0], dict(
            U=U, xi_min=xi_min, gain_bounds=gain_bounds, alpha=alpha, pattern=pattern,
            margin=margin, solver=solver, solver_options=solver_options,
            raise_on_failure=raise_on_failure))
    p0 = plants[0]
    alpha, margin, xi_v, gb, P, name, opts, settings = _inputs(
        p0, U=U, alpha=alpha, margin=margin, xi_min=xi_min, gain_bounds=gain_bounds,
        pattern=pattern, scaling=None, solver=solver, solver_options=solver_options)
    log: list[dict] = []
    Ub = _resolve_U(p0, U, P, None, alpha=alpha, xi_min=xi_v, margin=margin, name=name,
                    opts=opts, log=log)
    ds = [_prepare(p, Ub, P, None) for p in plants]
    settings.update({"solver": name, "solver_options": opts, "scenarios": list(labels)})

    def attempt(xi_, gb_, alpha_, stage):
        b, info = _solve_lmi(ds, mode="output", alpha=alpha_, xi_min=xi_, gain_bounds=gb_,
                             margin=margin, name=name, opts=opts)
        log.append({"stage": stage, "scenarios": len(ds), **_loginfo(info, b)})
        return b, info

    b, info = attempt(xi_v, gb, alpha, "main")
    solver_info = {"name": name, "version": _solver_version(name),
                   "status": info["status"], "tolerances": opts,
                   "iterations": info["iterations"]}
    if info["status"] not in dc.OK_STATUSES:
        binding, failure = _diagnose(attempt, info, xi_v, gb, alpha)
        failure = (f"over {len(plants)} scenarios: {failure} (each scenario's LMI must "
                   "hold with one F_D; a scenario that no gain of this structure "
                   "stabilises makes the set infeasible)")
        if raise_on_failure:
            raise InfeasibleError(failure, status=info["status"], binding=binding,
                                  partial=tuple(log))
        return StaticOFResult(algorithm=ALGORITHM, controller=None, bounds={},
                              solver=solver_info, iterations=tuple(log),
                              timings={"total_s": time.perf_counter() - t_start},
                              certificate=None, settings=settings,
                              versions=package_versions(), success=False,
                              message=f"failed ({binding}): {failure}")
    F, per, cert, fails, xi_min_over, worst = _certify_all(
        plants, ds, b, labels, alpha=alpha, xi_v=xi_v, gb=gb, margin=margin, P=P)
    total = time.perf_counter() - t_start
    timings = {"compile_s": info["compile_s"], "solve_s": info["solve_s"], "total_s": total}
    by = cert.details["nominal_certified_by"]
    if fails:
        msg = "failed (certificate): " + "; ".join(fails)[:400]
        if raise_on_failure:
            raise InfeasibleError(f"static_output_feedback_multi: {msg}", status="certificate",
                                  binding="certificate", partial=tuple(log))
        return StaticOFResult(algorithm=ALGORITHM, controller=None, bounds={},
                              solver=solver_info, iterations=tuple(log), timings=timings,
                              certificate=cert, settings=settings,
                              versions=package_versions(), success=False, message=msg, F=F,
                              xi=tuple(xi_min_over), nominal_certified_by=by,
                              per_scenario=tuple(per))
    local, controller = controller_from_F(p0, P, F)
    msg = (f"certified in all {len(plants)} scenarios: least xi = "
           f"[{', '.join(f'{v:.4g}' for v in xi_min_over)}], worst spectral abscissa "
           f"{cert.spectral_abscissa:.4g} ({per[worst]['label']})")
    return StaticOFResult(
        algorithm=ALGORITHM, controller=controller,
        gamma=float(max(sum(1.0 / v ** 2 for v in x["xi"] if np.isfinite(v) and v > 0)
                        for x in per)),
        bounds={"xi": tuple(xi_min_over)}, solver=solver_info, iterations=tuple(log),
        timings=timings, certificate=cert, settings=settings, versions=package_versions(),
        variables={"U_i": tuple(Ub)}, success=True, message=msg, F=F,
        local_gains=tuple(local), xi=tuple(xi_min_over), nominal_certified_by=by,
        per_scenario=tuple(per))
