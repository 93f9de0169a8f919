"""Running ANDES (its public API) and pssynth on the same case, for the validation tests.

Nothing here copies ANDES code: ANDES is loaded with ``andes.load``, events are added
with ``System.add`` and results are read from ``System.dae.ts`` and ``System.EIG``.

Model facts of ANDES 2.0.0 used by the comparison (read from its installed source):

- ``Line``: series admittance ``1/((r + 1e-8) + j(x + 1e-8))`` (a regularisation that
  pssynth does not add); ``PQ``: constant power in the power flow, constant impedance in
  TDS and EIG (``PQ.config.p2z = q2z = 1``).
- ``EXDC2``: regulator limits VRMAX, VRMIN fixed (not multiplied by Vt); the field
  voltage is ``vout = ω·vp`` (speed times the exciter state); saturation is the quadratic
  ``SE(E)·E = B(E − A)²`` through (E1, SE1), (E2, SE2).
- ``Fault``: a shunt ``1/(rf + j·xf)`` (system base) at the bus between ``tf`` and ``tc``.
- ``GENROU``: Pe, Id, Iq on the system base; quadratic saturation through S(1.0), S(1.2)
  (``S10 = 0`` disables it).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np


def quiet_andes():
    import andes

    andes.config_logger(stream_level=40)
    return andes


def load_andes(path: Path, *, dyr: Path | None = None, fault: dict | None = None,
               pflow_tol: float = 1e-12, prepare=None):
    """Load a case in ANDES, add a fault, switch its own timed events off, solve the PF.

    Parameters
    ----------
    fault : dict, optional
        ``Fault`` parameters (bus, tf, tc, xf, rf).
    prepare : callable, optional
        ``prepare(ss)`` before ``ss.setup()`` (parameter changes, e.g.
        :func:`ieeest_filter_regularised`).
    """
    andes = quiet_andes()
    kw = dict(no_output=True, default_config=True)
    if dyr is not None:
        kw["addfile"] = str(dyr)
    ss = andes.load(str(path), setup=False, **kw)
    if fault is not None:
        ss.add("Fault", fault)
    if prepare is not None:
        prepare(ss)
    ss.setup()
    for model in ("Toggler", "Toggle"):   # the bundled Kundur case trips Line_8 at 2 s
        mdl = getattr(ss, model, None)
        if mdl is not None and mdl.n:
            mdl.u.v[:] = 0.0
    ss.PFlow.config.tol = pflow_tol
    ss.PFlow.run()
    if not ss.PFlow.converged:
        raise RuntimeError(f"ANDES power flow of {path} did not converge")
    return ss


def ieeest_filter_regularised(eps: float = 1e-4):
    """A ``prepare`` for :func:`load_andes`: IEEEST's A1 and A3 set to ``eps`` where 0.

    ANDES builds IEEEST's filter F(s) = (1 + A5 s + A6 s²)/((1 + A1 s + A2 s²)(1 + A3 s +
    A4 s²)) from two second-order blocks whose first state has the time constant A2
    (A4) and whose second is a pure integrator of it. With A1 = A2 = 0 the pair is the
    constraint y = u on a state (an index-2 DAE, F = 1 only in the limit), which its EIG
    reduces with the state constraint eliminated in a way that changes the modes when
    the input is algebraic (electrical power): on ``ieee39_full`` by up to 0.4 % and
    0.005 in ζ. A1 = A3 = eps makes both blocks the lags 1/(1 + eps·s), index 1 and
    within eps·ω (1e-3 rad at 1.6 Hz for 1e-4 s) of F = 1 at the electromechanical
    frequencies.
    """
    def prepare(ss):
        m = ss.IEEEST
        for i in range(m.n):
            for name in ("A1", "A3"):
                par = getattr(m, name)
                if par.v[i] == 0.0:
                    par.v[i] = eps
    return prepare


def with_constant_impedance_loads(case):
    """The case with every load constant impedance in P and Q (ANDES's PQ in TDS/EIG)."""
    return case.replace(loads=tuple(dataclasses.replace(
        ld, p_z=1.0, p_i=0.0, p_p=0.0, q_z=1.0, q_i=0.0, q_p=0.0) for ld in case.loads))


def with_andes_branch_regularisation(case, eps: float = 1e-8):
    """The case with ANDES's ``r + 1e-8``, ``x + 1e-8`` on every branch (system base)."""
    lines = tuple(dataclasses.replace(ln, r_pu=ln.r_pu + eps, x_pu=ln.x_pu + eps)
                  for ln in case.lines)
    trs = []
    for tr in case.transformers:
        k = tr.mva_base / case.base_mva      # r, x on the transformer base
        trs.append(dataclasses.replace(tr, r_pu=tr.r_pu + eps * k, x_pu=tr.x_pu + eps * k))
    return case.replace(lines=lines, transformers=tuple(trs))


# ------------------------------------------------------------------------ modes
@dataclass(frozen=True)
class Modes:
    """Eigenvalues with participation (states × modes) and state names."""

    eigenvalues: np.ndarray
    participation: np.ndarray
    state_names: tuple[str, ...]

    def angle_speed_share(self, i: int, is_mech) -> float:
        p = self.participation[:, i]
        return float(sum(p[k] for k, nm in enumerate(self.state_names) if is_mech(nm)))

    def top_generators(self, i: int, gen_of, k: int = 2) -> tuple[str, ...]:
        """Generators with the largest angle+speed participation in mode ``i``."""
        share: dict[str, float] = {}
        for j, nm in enumerate(self.state_names):
            g = gen_of(nm)
            if g is not None:
                share[g] = share.get(g, 0.0) + float(self.participation[j, i])
        return tuple(sorted(share, key=share.get, reverse=True)[:k])


def participation(right: np.ndarray, left_rows: np.ndarray) -> np.ndarray:
    """|φ_ki ψ_ik| normalised to sum 1 per mode (states × modes)."""
    p = np.abs(right * left_rows.T)
    return p / p.sum(axis=0, keepdims=True)


def andes_modes(ss) -> Modes:
    """Run ANDES's EIG; participation from its own right eigenvectors."""
    ss.EIG.run()
    mu = np.asarray(ss.EIG.mu)
    N = np.asarray(ss.EIG.N)
    return Modes(mu, participation(N, np.linalg.inv(N)), tuple(ss.EIG.x_name))


def matrix_modes(A: np.ndarray, names) -> Modes:
    import scipy.linalg as sla

    lam, N = sla.eig(A)
    return Modes(lam, participation(N, np.linalg.inv(N)), tuple(names))


def electromechanical(m: Modes, is_mech, band_hz=(0.05, 4.0)) -> list[int]:
    """Oscillatory modes (Im > 0) in the band whose angle+speed participation is > 1/2."""
    out = []
    for i, lam in enumerate(m.eigenvalues):
        f = lam.imag / (2 * np.pi)
        if lam.imag > 0 and band_hz[0] <= f <= band_hz[1] and m.angle_speed_share(i, is_mech) > 0.5:
            out.append(i)
    return sorted(out, key=lambda i: m.eigenvalues[i].imag)


def andes_is_mech(name: str) -> bool:
    return name.split()[0] in ("delta", "omega") and "GENROU" in name


def pssynth_is_mech(name: str) -> bool:
    return name.endswith((".delta", ".omega"))


def exdc2_speed_term(case, eq, A: np.ndarray, state_names) -> np.ndarray:
    """A with ANDES EXDC2's Efd = ω·vp: the e'q row gains Efd0/T'd0 · Δω.

    Linearising ω·vp at ω = 1 gives ΔEfd = Δvp + vp0·Δω; pssynth's dc1a applies its
    state to the field directly, so the difference is the rank-one term added here.
    """
    A = np.array(A, dtype=float)
    names = list(state_names)
    w = dict(zip(eq.model.names, eq.w0))
    for g in case.generators:
        if g.exciter.model != "dc1a":
            continue
        i = names.index(f"{g.name}.eq_p")
        j = names.index(f"{g.name}.omega")
        A[i, j] += w[f"{g.name}.exc.efd"] / g.machine.values["td0_p_s"]
    return A


def match_eigenvalues(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One-to-one pairing of two spectra minimising the total distance."""
    from scipy.optimize import linear_sum_assignment

    cost = np.abs(a[:, None] - b[None, :])
    i, j = linear_sum_assignment(cost)
    return i, j


# ------------------------------------------------------------------------ faults
@dataclass(frozen=True)
class FaultRun:
    t_s: np.ndarray
    pg: dict[str, np.ndarray]        # by bus number of the machine, system base pu
    omega: dict[str, np.ndarray]
    wall_s: float
    delta: dict = dataclasses.field(default_factory=dict)   # rotor angle (rad), by bus
    vt: dict = dataclasses.field(default_factory=dict)      # terminal voltage (pu), by bus


def andes_fault_run(path: Path, *, bus: int, t_on_s: float, duration_s: float, xf: float,
                    t_end_s: float, step_s: float, tol: float = 1e-8,
                    prepare=None) -> FaultRun:
    """ANDES TDS through a bus fault (fixed step, trapezoidal rule, its default method)."""
    import time

    ss = load_andes(path, fault=dict(bus=bus, tf=t_on_s, tc=t_on_s + duration_s, xf=xf,
                                     rf=0.0), prepare=prepare)
    ss.TDS.config.tf = t_end_s
    ss.TDS.config.tstep = step_s
    ss.TDS.config.tol = tol
    ss.TDS.config.no_tqdm = 1
    t0 = time.perf_counter()
    ss.TDS.run()
    wall = time.perf_counter() - t0
    if ss.exit_code != 0:
        raise RuntimeError(f"ANDES TDS failed (exit code {ss.exit_code})")
    t = np.asarray(ss.dae.ts.t)
    y = np.asarray(ss.dae.ts.y)
    x = np.asarray(ss.dae.ts.x)
    buses = [int(b) for b in ss.GENROU.bus.v]
    pg = {b: y[:, a] for b, a in zip(buses, ss.GENROU.Pe.a)}
    om = {b: x[:, a] for b, a in zip(buses, ss.GENROU.omega.a)}
    de = {b: x[:, a] for b, a in zip(buses, ss.GENROU.delta.a)}
    bus_pos = {int(b): k for k, b in enumerate(ss.Bus.idx.v)}
    vt = {b: y[:, ss.Bus.v.a[bus_pos[b]]] for b in buses}
    return FaultRun(t, pg, om, wall, de, vt)


def pssynth_fault_run(case, *, bus: int, t_on_s: float, duration_s: float, xf: float,
                      t_end_s: float, step_s: float) -> FaultRun:
    import time

    from pssynth.powersys import Fault, simulate, solve_power_flow

    t0 = time.perf_counter()
    pf = solve_power_flow(case, tol=1e-12)
    tr = simulate(case, pf, events=[Fault(bus=bus, t_on_s=t_on_s, duration_s=duration_s,
                                          z_pu=complex(0.0, xf))],
                  t_end_s=t_end_s, step_s=step_s)
    wall = time.perf_counter() - t0
    pg = {g.bus: np.asarray(tr[f"{g.name}.Pg"]) for g in case.generators}
    om = {g.bus: np.asarray(tr[f"{g.name}.omega"]) for g in case.generators}
    de = {g.bus: np.asarray(tr[f"{g.name}.delta"]) for g in case.generators}
    vt = {g.bus: np.asarray(tr[f"{g.name}.Vt"]) for g in case.generators}
    return FaultRun(np.asarray(tr.t_s), pg, om, wall, de, vt)


def on_common_grid(ref: FaultRun, other: FaultRun, series: str, key, events_s,
                   eps: float = 1e-9) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Both runs' ``series[key]`` at ``ref``'s times, event instants left out.

    Both tools store two points (before and after the switching) at an event time; the
    samples within ``eps`` of an event are dropped so that like is compared with like.
    """
    t = ref.t_s
    keep = np.ones(t.shape, dtype=bool)
    for te in events_s:
        keep &= np.abs(t - te) > eps
    a = getattr(ref, series)[key][keep]
    b = np.interp(t[keep], other.t_s, getattr(other, series)[key])
    return t[keep], a, b
