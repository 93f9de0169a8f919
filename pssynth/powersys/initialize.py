"""Initialisation of the DAE from a power flow (``docs/models.md``, "Initialisation").

Machine internal states from the terminal P, Q, V; Efd from the field equation; KE of
each DC1A with ``ke_computed`` from VR = 0; Vref from the regulator equation; Pref from
Pm; PSS states zero. The residuals f(x0, y0, u0) and g(x0, y0, u0) are then evaluated
and reported; an equilibrium whose residuals exceed the tolerance is an error.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Mapping

import numpy as np

from pssynth.errors import CaseDataError, ConvergenceError
from pssynth.powersys.case import Case
from pssynth.powersys.dae import DaeModel, assemble
from pssynth.powersys.models import exciter as exc_mod
from pssynth.powersys.models import governor as gov_mod
from pssynth.powersys.models import machine as mach_mod
from pssynth.powersys.models import pss_input as pss_in
from pssynth.powersys.models.pss import PssController
from pssynth.powersys.powerflow import PowerFlowResult


@dataclass(frozen=True)
class Equilibrium:
    """An initialised model and its equilibrium point.

    Attributes
    ----------
    model : DaeModel
        With the parameters set at initialisation (KE, classical E').
    w0 : ndarray
        ``[x0; y0; u0]`` (read-only).
    f_max, g_max : float
        Largest |f| (pu/s) and |g| (pu) at ``w0``.
    worst : str
        Name of the equation with the largest residual.
    """

    model: DaeModel
    w0: np.ndarray
    f_max: float
    g_max: float
    worst: str

    @property
    def x0(self) -> np.ndarray:
        return self.w0[:self.model.nx]

    @property
    def y0(self) -> np.ndarray:
        return self.w0[self.model.nx:self.model.n]

    @property
    def u0(self) -> np.ndarray:
        return self.w0[self.model.n:]

    def value(self, name: str) -> float:
        return float(self.w0[self.model.index[name]])


def _check_pf(case: Case, pf: PowerFlowResult) -> None:
    if not isinstance(pf, PowerFlowResult):
        raise CaseDataError(f"pf: expected a PowerFlowResult, got {type(pf).__name__}",
                            field="pf", value=pf)
    if not pf.converged:
        raise CaseDataError("pf: the power flow did not converge; no equilibrium to start from",
                            field="pf", value=None)
    if len(pf.v_pu) != len(case.buses) or len(pf.gen_p_mw) != len(case.generators):
        raise CaseDataError(f"pf: power flow of case {pf.case.name!r} does not match case "
                            f"{case.name!r} (bus or generator count differs)", field="pf",
                            value=pf.case.name)


def initialize(case: Case, pf: PowerFlowResult, *,
               pss: Mapping[str, PssController | None] | None = None,
               tol: float = 1e-8) -> Equilibrium:
    """Assemble the DAE of ``case`` and initialise it at the power-flow solution ``pf``.

    Parameters
    ----------
    case : Case
    pf : PowerFlowResult
        A converged power flow of ``case``.
    pss : mapping, optional
        PSS slot overrides (see :func:`pssynth.powersys.simulate`).
    tol : float
        Largest admissible |f| and |g| at the equilibrium.

    Returns
    -------
    Equilibrium

    Raises
    ------
    CaseDataError
        Power flow not converged or not of this case; a control limit violated at the
        operating point.
    ConvergenceError
        The residuals at the computed equilibrium exceed ``tol`` (a modelling error).

    Examples
    --------
    >>> from pssynth import cases
    >>> from pssynth.powersys import solve_power_flow
    >>> c = cases.load("two-area")
    >>> eq = initialize(c, solve_power_flow(c))
    >>> eq.f_max < 1e-8 and eq.g_max < 1e-8
    True
    """
    _check_pf(case, pf)
    model = assemble(case, pss=pss, v0_load=pf.v_pu)
    ix = model.index
    w = np.zeros(len(model.names))
    V = pf.v_complex
    w[model.bus_vr] = V.real
    w[model.bus_vi] = V.imag
    bidx = case.bus_index
    gpos = {g.name: k for k, g in enumerate(case.generators)}
    efd0: dict[str, float] = {}
    tm0: dict[str, float] = {}
    vt0: dict[str, float] = {}
    blocks = list(model.blocks)
    for k, b in enumerate(blocks):
        if b.family != "machine":
            continue
        gens = [case.generator(nm) for nm in b.labels]
        vt = np.array([V[bidx[g.bus]] for g in gens])
        s = np.array([complex(pf.gen_p_mw[gpos[g.name]], pf.gen_q_mvar[gpos[g.name]]) / g.mva_base
                      for g in gens])
        model_name = b.kernel.model.split(".")[1]
        vals, upd, efd, tm = mach_mod.initial_state(model_name, b.params, vt, s)
        for var, arr in vals.items():
            w[b.var_idx[b.kernel.variables.index(var)]] = arr
        if upd:
            blocks[k] = replace(b, params=MappingProxyType({**b.params, **upd}))
        for j, g in enumerate(gens):
            efd0[g.name], tm0[g.name], vt0[g.name] = efd[j], tm[j], abs(vt[j])
    for k, b in enumerate(blocks):
        if b.family == "exciter":
            names = b.labels
            model_name = b.kernel.model.split(".")[1]
            vals, upd, vref = exc_mod.initial_state(
                model_name, b.params, np.array([vt0[n] for n in names]),
                np.array([efd0[n] for n in names]), np.zeros(len(names)),
                ports=b.values(w))
            for var, arr in vals.items():
                w[b.var_idx[b.kernel.variables.index(var)]] = arr
            w[[ix[f"{n}.vref"] for n in names]] = vref
            if upd:
                blocks[k] = replace(b, params=MappingProxyType({**b.params, **upd}))
        elif b.family == "governor":
            names = b.labels
            model_name = b.kernel.model.split(".")[1]
            vals, pref = gov_mod.initial_state(model_name, b.params,
                                               np.array([tm0[n] for n in names]), names)
            for var, arr in vals.items():
                w[b.var_idx[b.kernel.variables.index(var)]] = arr
            w[[ix[f"{n}.pref"] for n in names]] = pref
    for g in case.generators:
        if not g.in_service:
            continue
        if g.exciter.model == "none":
            w[ix[f"{g.name}.vref"]] = efd0[g.name]
        if g.governor.model == "none":
            w[ix[f"{g.name}.pref"]] = tm0[g.name]
    for k, b in enumerate(blocks):             # PSS input signals (pss_input.py)
        if b.family == "pss_input":
            vals, upd = pss_in.initial_state(b.kernel.model.split(".")[1], b.params,
                                             b.values(w))
            for var, arr in vals.items():
                w[b.var_idx[b.kernel.variables.index(var)]] = arr
            blocks[k] = replace(b, params=MappingProxyType({**b.params, **upd}))
    model = replace(model, blocks=tuple(blocks))
    lo, hi = model.limit_lo, model.limit_hi
    val = w[model.limit_idx]
    bad = (val < lo - 1e-9) | (val > hi + 1e-9)
    if np.any(bad):
        k = int(np.flatnonzero(bad)[0])
        nm = model.names[model.limit_idx[k]]
        raise CaseDataError(f"{nm}: steady-state value {val[k]:.6g} outside its limits "
                            f"[{lo[k]:g}, {hi[k]:g}] at the operating point", field=nm,
                            value=float(val[k]))
    F = model.residual(w)
    f_max = float(np.max(np.abs(F[:model.nx]))) if model.nx else 0.0
    g_max = float(np.max(np.abs(F[model.nx:]))) if model.ny else 0.0
    worst = model.names[int(np.argmax(np.abs(F)))]
    if not (f_max < tol and g_max < tol):
        raise ConvergenceError(
            f"initialisation of case {case.name!r}: residuals |f| = {f_max:.3g}, |g| = "
            f"{g_max:.3g} exceed {tol:g} (largest at equation {worst!r}, device "
            f"{model.owner(int(np.argmax(np.abs(F))))!r})", partial=w, equation=worst)
    w.setflags(write=False)
    return Equilibrium(model=model, w0=w, f_max=f_max, g_max=g_max, worst=worst)
