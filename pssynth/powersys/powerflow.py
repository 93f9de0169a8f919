"""Newton–Raphson power flow in polar coordinates with a sparse Jacobian.

Bus types: the slack generator's bus is the slack (|V|, θ fixed); other buses with an
in-service generator are PV (P, |V| fixed) until a reactive limit is hit, when they
become PQ at that limit; the rest are PQ. Loads are constant power at this stage (their
voltage dependence matters only in the dynamics); shunts are constant admittances.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import MatrixRankWarning, spsolve

from pssynth.errors import ConvergenceError
from pssynth.powersys.case import Case


@dataclass(frozen=True)
class PowerFlowResult:
    """A solved (or failed) power flow; arrays are bus-ordered as ``case.buses``.

    Attributes
    ----------
    case : Case
        The case solved.
    converged : bool
    iterations : int
        Newton iterations in all (over every Q-limit round).
    mismatch_history : tuple of float
        Largest absolute power mismatch (pu) at every iteration.
    v_pu, va_rad : ndarray
        Bus voltage magnitudes and angles.
    p_inj_pu, q_inj_pu : ndarray
        Net bus injections on the system base (generation − load − shunt draw is
        included in the network side; these are generation minus load).
    gen_p_mw, gen_q_mvar : ndarray
        Per generator, ordered as ``case.generators`` (0 for out-of-service units).
    branch_flows : tuple of dict
        Per in-service branch: ``name``, ``from``, ``to`` (bus numbers), ``p_from_mw``,
        ``q_from_mvar``, ``p_to_mw``, ``q_to_mvar``, ``loss_mw``.
    losses_mw : float
        Total active network losses (branches and shunt conductances).
    q_limited : tuple of str
        Generators held at a reactive limit.
    """

    case: Case
    converged: bool
    iterations: int
    mismatch_history: tuple[float, ...]
    v_pu: np.ndarray
    va_rad: np.ndarray
    p_inj_pu: np.ndarray
    q_inj_pu: np.ndarray
    gen_p_mw: np.ndarray
    gen_q_mvar: np.ndarray
    branch_flows: tuple[dict[str, Any], ...]
    losses_mw: float
    q_limited: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        for name in ("v_pu", "va_rad", "p_inj_pu", "q_inj_pu", "gen_p_mw", "gen_q_mvar"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def v_complex(self) -> np.ndarray:
        """Complex bus voltages (pu)."""
        return self.v_pu * np.exp(1j * self.va_rad)

    @property
    def va_deg(self) -> np.ndarray:
        return np.degrees(self.va_rad)

    def bus_table(self) -> list[dict[str, Any]]:
        """Per bus: ``bus``, ``name``, ``v_pu``, ``va_deg``, ``p_mw``, ``q_mvar`` (net injection)."""
        base = self.case.base_mva
        return [dict(bus=b.number, name=b.name, v_pu=float(self.v_pu[k]),
                     va_deg=float(np.degrees(self.va_rad[k])),
                     p_mw=float(self.p_inj_pu[k] * base), q_mvar=float(self.q_inj_pu[k] * base))
                for k, b in enumerate(self.case.buses)]

    def generator_table(self) -> list[dict[str, Any]]:
        return [dict(name=g.name, bus=g.bus, p_mw=float(self.gen_p_mw[k]),
                     q_mvar=float(self.gen_q_mvar[k]))
                for k, g in enumerate(self.case.generators)]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the ``pssynth powerflow --json`` object)."""
        return {
            "case": self.case.name,
            "converged": self.converged,
            "iterations": self.iterations,
            "mismatch_history": list(self.mismatch_history),
            "buses": self.bus_table(),
            "generators": self.generator_table(),
            "branches": [{"name": b["name"], "from": b["from"], "to": b["to"],
                          "p_from_mw": b["p_from_mw"], "q_from_mvar": b["q_from_mvar"],
                          "p_to_mw": b["p_to_mw"], "q_to_mvar": b["q_to_mvar"]}
                         for b in self.branch_flows],
            "losses_mw": self.losses_mw,
            "q_limited": list(self.q_limited),
        }

    def load_power_pu(self) -> tuple[np.ndarray, np.ndarray]:
        """Bus-ordered load demand (P, Q) on the system base, as used by the solution."""
        return _load_vectors(self.case)


def _load_vectors(case: Case) -> tuple[np.ndarray, np.ndarray]:
    idx = case.bus_index
    p = np.zeros(len(case.buses))
    q = np.zeros(len(case.buses))
    for ld in case.loads:
        if ld.in_service:
            p[idx[ld.bus]] += ld.p_mw / case.base_mva
            q[idx[ld.bus]] += ld.q_mvar / case.base_mva
    return p, q


def _dS_dV(Y: sp.csr_matrix, V: np.ndarray) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Partial derivatives of S = V·conj(Y V) w.r.t. angle and magnitude (sparse)."""
    I = Y @ V
    dV = sp.diags(V)
    dI = sp.diags(I)
    dVn = sp.diags(V / np.abs(V))
    dS_dVa = 1j * dV @ np.conj(dI - Y @ dV)
    dS_dVm = dV @ np.conj(Y @ dVn) + np.conj(dI) @ dVn
    return sp.csr_matrix(dS_dVa), sp.csr_matrix(dS_dVm)


@dataclass
class _Network:
    """What every Newton round needs of the case: the bus admittance matrix, the load and
    scheduled generation vectors, the slack and PV buses (bus indices)."""

    case: Case
    Y: sp.csr_matrix
    p_load: np.ndarray
    q_load: np.ndarray
    gens: list
    slack_k: int
    p_gen_set: np.ndarray
    vset: dict[int, float]
    pv_buses: list[int]

    @property
    def n(self) -> int:
        return len(self.case.buses)

    @classmethod
    def of(cls, case: Case) -> "_Network":
        idx = case.bus_index
        p_load, q_load = _load_vectors(case)
        gens = [g for g in case.generators if g.in_service]
        slack_k = idx[case.slack_generator.bus]
        p_gen_set = np.zeros(len(case.buses))
        vset: dict[int, float] = {}
        for g in gens:
            if not g.slack:
                p_gen_set[idx[g.bus]] += g.p_mw / case.base_mva
            vset[idx[g.bus]] = g.v_set_pu
        return cls(case=case, Y=case.ybus(), p_load=p_load, q_load=q_load, gens=gens,
                   slack_k=slack_k, p_gen_set=p_gen_set, vset=vset,
                   pv_buses=sorted(k for k in vset if k != slack_k))

    def start(self, flat_start: bool) -> tuple[np.ndarray, np.ndarray]:
        """Initial magnitudes and angles: the buses' own or flat, |V| of the PV buses set."""
        case = self.case
        Vm = np.array([b.v_pu for b in case.buses], dtype=float)
        Va = np.radians([b.va_deg for b in case.buses])
        if flat_start:
            Vm[:] = 1.0
            Va[:] = math.radians(case.bus(case.slack_generator.bus).va_deg)
        for k, v in self.vset.items():
            Vm[k] = v
        return Vm, Va


@dataclass
class _Round:
    """One Q-limit round: the bus types and the specified injections."""

    pv: list[int]
    pq: list[int]
    non_slack: list[int]
    p_spec: np.ndarray
    q_spec: np.ndarray

    @classmethod
    def of(cls, net: _Network, q_fixed: dict[int, float]) -> "_Round":
        n, slack_k = net.n, net.slack_k
        pv = [k for k in net.pv_buses if k not in q_fixed]
        q_spec = -net.q_load.copy()
        for k, qg in q_fixed.items():
            q_spec[k] += qg
        return cls(pv=pv, pq=[k for k in range(n) if k != slack_k and k not in pv],
                   non_slack=[k for k in range(n) if k != slack_k],
                   p_spec=net.p_gen_set - net.p_load, q_spec=q_spec)


def _newton(net: _Network, rnd: _Round, Vm: np.ndarray, Va: np.ndarray, *, tol: float,
            max_iter: int, history: list[float]) -> tuple[np.ndarray, bool, int | None, int]:
    """Newton–Raphson iterations of one round; ``Vm``, ``Va`` are updated in place and
    every mismatch is appended to ``history``.

    Returns
    -------
    (V, converged, worst_bus, iterations)
        The complex voltages reached, whether the mismatch fell below ``tol``, the bus of
        the largest mismatch at the last Jacobian built (None if none was), and the number
        of Newton steps taken.
    """
    Y, n, pq, non_slack = net.Y, net.n, rnd.pq, rnd.non_slack
    V = Vm * np.exp(1j * Va)
    worst_bus, steps = None, 0
    for it in range(max_iter + 1):
        S = V * np.conj(Y @ V)
        dP = S.real - rnd.p_spec
        dQ = S.imag - rnd.q_spec
        mis = np.concatenate([dP[non_slack], dQ[pq]])
        err = float(np.max(np.abs(mis))) if mis.size else 0.0
        history.append(err)
        if not np.isfinite(err):
            break
        if err < tol:
            return V, True, worst_bus, steps
        if it == max_iter:
            break
        full = np.zeros(n)
        full[non_slack] = np.abs(dP[non_slack])
        fq = np.zeros(n)
        fq[pq] = np.abs(dQ[pq])
        worst_bus = int(np.argmax(np.maximum(full, fq)))
        dS_dVa, dS_dVm = _dS_dV(Y, V)
        J = sp.vstack([
            sp.hstack([dS_dVa.real[non_slack][:, non_slack], dS_dVm.real[non_slack][:, pq]]),
            sp.hstack([dS_dVa.imag[pq][:, non_slack], dS_dVm.imag[pq][:, pq]]),
        ]).tocsc()
        with warnings.catch_warnings():
            # SuperLU warns on an exactly singular Jacobian (and returns NaN), UMFPACK
            # raises RuntimeError; either ends the iteration as not converged
            warnings.simplefilter("error", MatrixRankWarning)
            try:
                dx = spsolve(J, -mis)
            except (MatrixRankWarning, RuntimeError):
                break
        if not np.all(np.isfinite(dx)):
            break
        Va[non_slack] += dx[:len(non_slack)]
        Vm[pq] += dx[len(non_slack):]
        V = Vm * np.exp(1j * Va)
        steps += 1
    return V, False, worst_bus, steps


def _not_converged(net: _Network, rnd: _Round, V: np.ndarray, worst_bus: int | None,
                   history: list[float], total_iter: int) -> ConvergenceError:
    """The error of a failed round, naming the bus of the largest mismatch."""
    case, n = net.case, net.n
    S = V * np.conj(net.Y @ V)
    mism = np.abs(S - (rnd.p_spec + 1j * rnd.q_spec))
    mism[net.slack_k] = 0.0
    for k in rnd.pv:
        mism[k] = abs(S[k].real - rnd.p_spec[k])
    worst = int(np.nanargmax(np.nan_to_num(mism, nan=np.inf))) if n > 1 else 0
    if worst_bus is not None and not np.isfinite(history[-1]):
        worst = worst_bus
    return ConvergenceError(
        f"power flow of case {case.name!r} did not converge after {total_iter} Newton "
        f"iterations (largest mismatch {history[-1]:.3g} pu at bus "
        f"{case.buses[worst].number}); check loads and dispatch, try a flat start or "
        "a lighter loading", partial=tuple(history), iterations=total_iter,
        bus=case.buses[worst].number)


def _switch_at_q_limits(net: _Network, pv: list[int], q_gen_bus: np.ndarray,
                        q_fixed: dict[int, float]) -> bool:
    """Fix at its limit the reactive generation of every PV bus outside its limits
    (``q_fixed`` updated); True when a bus was switched."""
    case, idx = net.case, net.case.bus_index
    changed = False
    for k in pv:
        on_bus = [g for g in net.gens if idx[g.bus] == k]
        qmin = sum((g.q_min_mvar if g.q_min_mvar is not None else -np.inf)
                   for g in on_bus) / case.base_mva
        qmax = sum((g.q_max_mvar if g.q_max_mvar is not None else np.inf)
                   for g in on_bus) / case.base_mva
        if q_gen_bus[k] > qmax + 1e-9:
            q_fixed[k] = qmax
            changed = True
        elif q_gen_bus[k] < qmin - 1e-9:
            q_fixed[k] = qmin
            changed = True
    return changed


def _generator_outputs(net: _Network, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per generator (``case.generators`` order) P (MW) and Q (Mvar): each bus's
    generation shared among its units by rating (P for the slack, Q always)."""
    case, idx = net.case, net.case.bus_index
    s_gen_bus = S + (net.p_load + 1j * net.q_load)
    gen_p = np.zeros(len(case.generators))
    gen_q = np.zeros(len(case.generators))
    for k in set(idx[g.bus] for g in net.gens):
        on_bus = [(j, g) for j, g in enumerate(case.generators)
                  if g.in_service and idx[g.bus] == k]
        total_mva = sum(g.mva_base for _, g in on_bus)
        p_fixed = sum(g.p_mw for _, g in on_bus if not g.slack)
        for j, g in on_bus:
            share = g.mva_base / total_mva
            if g.slack:
                gen_p[j] = s_gen_bus[k].real * case.base_mva - p_fixed
            else:
                gen_p[j] = g.p_mw
            gen_q[j] = s_gen_bus[k].imag * case.base_mva * share
    return gen_p, gen_q


def _branch_flows(case: Case, V: np.ndarray, Vm: np.ndarray) -> tuple[list[dict], float]:
    """Per in-service branch the flows at both ends, and the total losses (MW, branches
    and shunt conductances)."""
    flows = []
    losses = 0.0
    for br in case.branch_admittances():
        f, t = br["f"], br["t"]
        i_f = br["yff"] * V[f] + br["yft"] * V[t]
        i_t = br["ytf"] * V[f] + br["ytt"] * V[t]
        s_f = V[f] * np.conj(i_f) * case.base_mva
        s_t = V[t] * np.conj(i_t) * case.base_mva
        losses += (s_f + s_t).real
        flows.append(dict(name=br["name"], **{"from": case.buses[f].number,
                                              "to": case.buses[t].number},
                          p_from_mw=float(s_f.real), q_from_mvar=float(s_f.imag),
                          p_to_mw=float(s_t.real), q_to_mvar=float(s_t.imag),
                          loss_mw=float((s_f + s_t).real)))
    idx = case.bus_index
    for sh in case.shunts:
        if sh.in_service:
            losses += sh.g_mw * Vm[idx[sh.bus]] ** 2
    return flows, losses


def solve_power_flow(case: Case, *, tol: float = 1e-10, max_iter: int = 30,
                     enforce_q_limits: bool = False, flat_start: bool = False,
                     max_q_rounds: int = 10) -> PowerFlowResult:
    """Solve the power flow of ``case`` by Newton–Raphson.

    Parameters
    ----------
    case : Case
        The case; it is not modified.
    tol : float, keyword-only
        Convergence tolerance on the largest absolute P/Q mismatch (pu, system base).
    max_iter : int
        Newton iterations allowed per Q-limit round.
    enforce_q_limits : bool
        Switch PV buses to PQ at a violated reactive limit (generator ``q_min_mvar``/
        ``q_max_mvar``) and solve again.
    flat_start : bool
        Start from 1∠0 at PQ buses (otherwise from the buses' ``v_pu``/``va_deg``).
    max_q_rounds : int
        Largest number of PV→PQ switching rounds.

    Returns
    -------
    PowerFlowResult

    Raises
    ------
    ConvergenceError
        When Newton does not converge; the message names the iteration count and the bus
        with the largest mismatch, ``partial`` holds the mismatch history.

    Examples
    --------
    >>> from pssynth import cases
    >>> pf = solve_power_flow(cases.load("two-area"))
    >>> bool(pf.converged)
    True
    """
    net = _Network.of(case)
    Vm, Va = net.start(flat_start)
    q_fixed: dict[int, float] = {}  # PV buses switched to PQ → fixed generator Q (pu)
    history: list[float] = []
    total_iter = 0
    for _round in range(max_q_rounds + 1):
        rnd = _Round.of(net, q_fixed)
        V, converged, worst_bus, steps = _newton(net, rnd, Vm, Va, tol=tol,
                                                 max_iter=max_iter, history=history)
        total_iter += steps
        if not converged:
            raise _not_converged(net, rnd, V, worst_bus, history, total_iter)
        Vm, Va = np.abs(V), np.angle(V)
        if not enforce_q_limits:
            break
        S = V * np.conj(net.Y @ V)
        if not _switch_at_q_limits(net, rnd.pv, S.imag + net.q_load, q_fixed):
            break
    idx = case.bus_index
    q_limited = [g.name for g in net.gens if idx[g.bus] in q_fixed]
    V = Vm * np.exp(1j * Va)
    S = V * np.conj(net.Y @ V)
    gen_p, gen_q = _generator_outputs(net, S)
    flows, losses = _branch_flows(case, V, Vm)
    return PowerFlowResult(case=case, converged=True, iterations=total_iter,
                           mismatch_history=tuple(history), v_pu=Vm, va_rad=Va,
                           p_inj_pu=S.real, q_inj_pu=S.imag, gen_p_mw=gen_p, gen_q_mvar=gen_q,
                           branch_flows=tuple(flows), losses_mw=float(losses),
                           q_limited=tuple(q_limited))
