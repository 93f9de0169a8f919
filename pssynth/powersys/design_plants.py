"""Design plants for PSS synthesis: the interconnected form and the generalized plant.

The power side turns a linear model into the plain matrices the synthesis layer works
on (dissertation eqs. 3.6–3.9, 5.1 and 5.55, 5.79), and turns designed local
controllers back into PSS-slot controllers that simulate and linearise unchanged.

- :func:`interconnected` — any :class:`~pssynth.powersys.linearize.LinearModel` whose
  inputs and outputs are local to generators → :class:`InterconnectedPlant` (states
  ordered by generator, A_D + M = A exactly).
- :func:`pss_design_plant` — the PSS design plant of Sections 5.2/5.3: per generator the
  machine with its exciter and governor, the washout sTw/(1 + sTw) on Δω and, for the
  static-gain design, a fixed lead-lag (1 + sT1)/(1 + sT2); input VS, output the
  lead-lag output (or the washout output).
- :func:`pss_generalized_plant` — the H2/H∞ plant of Sections 5.4/5.5 (channels w0, w1,
  z, y of ``docs/algorithms.md``, "Design plants"; weights in :class:`PssWeights`).

Rotor angles are taken relative to a reference machine (default: the slack), which
removes the rigid-angle zero eigenvalue that no speed feedback can move.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from pssynth.errors import CaseDataError
from pssynth.powersys.case import Case
from pssynth.powersys.linearize import LinearModel, linearize
from pssynth.powersys.models.pss import PssController
from pssynth.powersys.powerflow import PowerFlowResult
from pssynth.synthesis.plant import GeneralizedPlant, InterconnectedPlant

__all__ = ["interconnected", "balance_plant", "balancing_scale", "pss_design_plant", "PssDesignPlant", "PssWeights",
           "pss_generalized_plant", "PssGeneralizedPlant", "interconnection_norms"]


def _generator_of(name: str) -> str:
    return name.split(".")[0]


def _order(lin: LinearModel) -> tuple[list[str], list[int]]:
    gens = list(lin.partition)
    perm = [k for g in gens for k in lin.partition[g]]
    if sorted(perm) != list(range(lin.A.shape[0])):
        raise CaseDataError("interconnected: the state partition must cover every state "
                            "once", field="partition", value=None)
    return gens, perm


def _local_rows(names: Sequence[str], gens: Sequence[str], what: str) -> list[list[int]]:
    out = []
    for g in gens:
        out.append([k for k, nm in enumerate(names) if _generator_of(nm) == g])
    if sum(len(r) for r in out) != len(names):
        unknown = [nm for nm in names if _generator_of(nm) not in gens]
        raise CaseDataError(f"interconnected: {what} {unknown} belong to no generator",
                            field=what, value=unknown)
    return out


def _block_clean(mat: np.ndarray, rows: Sequence[Sequence[int]], cols: Sequence[Sequence[int]],
                 what: str, *, rtol: float = 1e-10) -> np.ndarray:
    """Zero the round-off outside the diagonal blocks; refuse real off-block coupling."""
    out = np.zeros_like(mat)
    for r, c in zip(rows, cols):
        out[np.ix_(r, c)] = mat[np.ix_(r, c)]
    off = np.abs(mat - out).max() if mat.size else 0.0
    scale = max(np.abs(mat).max() if mat.size else 0.0, 1.0)
    if off > rtol * scale:
        raise CaseDataError(
            f"interconnected: {what} is not decentralized (an input or output of one "
            f"generator acts on another's states; largest off-block entry {off:.3g}); use "
            "local signals such as G.vs inputs and G.omega or G.washout outputs",
            field=what, value=off)
    return out


def balancing_scale(A: np.ndarray) -> np.ndarray:
    """Diagonal scaling s (powers of 2) that balances A: Ã = S⁻¹ A S, S = diag(s).

    A diagonal similarity is block diagonal for every partition, so it keeps the
    subsystem structure (``docs/algorithms.md``, "Numerical conditioning"). Per-unit models
    mix rows of size 0.1 (rotor speed) and 10³ (a fast regulator), and the LMIs of
    Chapter 5 with their "+ I" terms are then badly conditioned; balanced, they solve.
    """
    import scipy.linalg as sla

    _, (scale, _) = sla.matrix_balance(np.asarray(A, dtype=float), permute=False,
                                       separate=True)
    return np.asarray(scale, dtype=float)


def interconnected(lin: LinearModel, *, H: Sequence[np.ndarray] | None = None,
                   envelope: Sequence[LinearModel] | None = None) -> InterconnectedPlant:
    """The interconnected form (A_D, B_D, C_D, M) of a linear model, eqs. (3.6)–(3.9).

    Parameters
    ----------
    lin : LinearModel
        Inputs and outputs must be local to generators (names ``G.*``); states are
        reordered generator by generator.
    H : sequence of arrays, optional
        Bounding matrices H_i of eq. (5.2); default the block rows of M.
    envelope : sequence of LinearModel, optional
        Models at other operating points (same states): H_i is built so that
        H_iᵀH_i = Σ_s M_i^(s)ᵀ M_i^(s) over ``lin`` and these (the envelope of
        ``docs/algorithms.md``, "Interconnected plant").

    Returns
    -------
    InterconnectedPlant
        With state, input, output and subsystem names; A_D + M equals the reordered A.
    """
    gens, perm = _order(lin)
    A = np.asarray(lin.A)[np.ix_(perm, perm)]
    names = [lin.state_names[k] for k in perm]
    sx, k0 = [], 0
    for g in gens:
        sx.append(list(range(k0, k0 + len(lin.partition[g]))))
        k0 += len(lin.partition[g])
    ru = _local_rows(lin.input_names, gens, "inputs")
    ry = _local_rows(lin.output_names, gens, "outputs")
    uperm = [k for r in ru for k in r]
    yperm = [k for r in ry for k in r]
    B = np.asarray(lin.B)[np.ix_(perm, uperm)]
    C = np.asarray(lin.C)[np.ix_(yperm, perm)]
    su, sy, a, b = [], [], 0, 0
    for r in ru:
        su.append(list(range(a, a + len(r))))
        a += len(r)
    for r in ry:
        sy.append(list(range(b, b + len(r))))
        b += len(r)
    B = _block_clean(B, sx, su, "B")
    C = _block_clean(C.T, sx, sy, "C").T

    part = tuple((len(sx[i]), len(su[i]), len(sy[i])) for i in range(len(gens)))
    plant = InterconnectedPlant(A=A, B=B, C=C, partition=part, H=H, state_names=tuple(names),
                                input_names=tuple(lin.input_names[k] for k in uperm),
                                output_names=tuple(lin.output_names[k] for k in yperm),
                                subsystem_names=tuple(gens))
    if envelope:
        Ms = [plant.A]
        for other in envelope:
            g2, p2 = _order(other)
            if [other.state_names[k] for k in p2] != names:
                raise CaseDataError("interconnected: envelope models must have the same "
                                    "states", field="envelope", value=None)
            Ms.append(np.asarray(other.A)[np.ix_(p2, p2)])
        plant = plant.with_envelope(Ms)
    return plant


def balance_plant(plant: InterconnectedPlant, scale: np.ndarray | None = None
                  ) -> tuple[InterconnectedPlant, np.ndarray]:
    """The plant in balanced coordinates x = diag(s) x̃, and s.

    Output-feedback controllers (static or dynamic, from y to u) are the same in both
    coordinates. The default H_i (block rows of M), and so the ξ_i a design reports,
    are those of the balanced coordinates. ``scale`` imposes s (e.g. the nominal
    scenario's, so that several scenario plants share one set of coordinates).
    """
    sc = balancing_scale(plant.A) if scale is None else np.asarray(scale, dtype=float)
    A = plant.A * (1.0 / sc)[:, None] * sc[None, :]
    return InterconnectedPlant(A=A, B=plant.B / sc[:, None], C=plant.C * sc[None, :],
                               partition=plant.partition, state_names=plant.state_names,
                               input_names=plant.input_names,
                               output_names=plant.output_names,
                               subsystem_names=plant.subsystem_names), sc


def interconnection_norms(plant: InterconnectedPlant) -> dict[str, float]:
    """‖M_i‖ (spectral norm of the i-th block row of M) per subsystem."""
    M = plant.M
    return {nm: float(np.linalg.norm(M[s, :], 2))
            for nm, s in zip(plant.subsystem_names, plant.state_slices)}


def _resolve_reference(case: Case, angle_reference: str | None) -> str | None:
    if angle_reference == "slack":
        return case.slack_generator.name
    return angle_reference


def append_leadlag(lin: LinearModel, t1_s: float, t2_s: float) -> LinearModel:
    """Series lead-lag (1 + sT1)/(1 + sT2) on every output of ``lin`` (one per generator)."""
    n, p = lin.A.shape[0], lin.C.shape[0]
    a = 1.0 / t2_s
    A = np.block([[lin.A, np.zeros((n, p))], [a * lin.C, -a * np.eye(p)]])
    B = np.vstack([lin.B, a * lin.D])
    C = np.hstack([(t1_s / t2_s) * lin.C, (1 - t1_s / t2_s) * np.eye(p)])
    D = (t1_s / t2_s) * lin.D
    names = list(lin.state_names) + [f"{_generator_of(o)}.pss.xll" for o in lin.output_names]
    part = {g: list(idx) for g, idx in lin.partition.items()}
    for j, o in enumerate(lin.output_names):
        part[_generator_of(o)].append(n + j)
    outs = [f"{_generator_of(o)}.leadlag" for o in lin.output_names]
    return LinearModel(A=A, B=B, C=C, D=D, state_names=tuple(names),
                       input_names=lin.input_names, output_names=tuple(outs),
                       partition={g: tuple(v) for g, v in part.items()},
                       angle_reference=lin.angle_reference, case_name=lin.case_name)


def append_washout(lin: LinearModel, tw_s: float) -> LinearModel:
    """Washout sTw/(1 + sTw) on every output of ``lin`` (one per generator)."""
    n, p = lin.A.shape[0], lin.C.shape[0]
    a = 1.0 / tw_s
    A = np.block([[lin.A, np.zeros((n, p))], [a * lin.C, -a * np.eye(p)]])
    B = np.vstack([lin.B, a * lin.D])
    C = np.hstack([lin.C, -np.eye(p)])
    names = list(lin.state_names) + [f"{o.split('.')[0]}.pss.xw" for o in lin.output_names]
    part = {g: list(v) for g, v in lin.partition.items()}
    for j, o in enumerate(lin.output_names):
        part[o.split(".")[0]].append(n + j)
    return LinearModel(A=A, B=B, C=C, D=lin.D, state_names=tuple(names),
                       input_names=lin.input_names,
                       output_names=tuple(f"{o.split('.')[0]}.washout"
                                          for o in lin.output_names),
                       partition={g: tuple(v) for g, v in part.items()},
                       case_name=lin.case_name)


@dataclass(frozen=True)
class PssDesignPlant:
    """The PSS design plant and the way back to PSS-slot controllers.

    Attributes
    ----------
    plant : InterconnectedPlant
        Per generator: states of machine, exciter, governor, washout (and the fixed
        lead-lag); input ``G.vs``; output ``G.leadlag`` or ``G.washout``.
    linear : LinearModel
        The same model before reordering (names kept).
    generators : tuple of str
    tw_s : float
        Washout time constant.
    lead_lag_s : (T1, T2) or None
        The fixed lead-lag of the static-gain design.
    scale : ndarray or None
        When balanced: x = diag(scale) x̃ (``plant`` is in x̃; ``linear`` in x).
    """

    plant: InterconnectedPlant
    linear: LinearModel
    generators: tuple[str, ...]
    tw_s: float
    lead_lag_s: tuple[float, float] | None = None
    scale: np.ndarray | None = None

    def controllers_from_gains(self, gains: Sequence[float] | np.ndarray,
                               **limits: float) -> dict[str, PssController]:
        """PSS-slot controllers for static gains K_i on the design output (Sec. 5.2).

        With a fixed lead-lag this is K_i (1 + sT1)/(1 + sT2) after the washout.
        """
        g = np.asarray(gains, dtype=float).ravel()
        if g.size != len(self.generators):
            raise CaseDataError(f"expected {len(self.generators)} gains, got {g.size}",
                                field="gains", value=g.size)
        out = {}
        for name, k in zip(self.generators, g):
            if self.lead_lag_s is None:
                out[name] = PssController.static_gain(self.tw_s, float(k), **limits)
            else:
                t1, t2 = self.lead_lag_s
                out[name] = PssController.lead_lag(self.tw_s, float(k), t1_s=t1, t2_s=t2,
                                                   **limits)
        return out

    def controllers_from_local(self, local: Sequence[tuple], **limits: float
                               ) -> dict[str, PssController]:
        """PSS-slot controllers from local (A_ci, B_ci, C_ci, D_ci) acting on the design
        output (washout output, or lead-lag output when a lead-lag is fixed)."""
        if len(local) != len(self.generators):
            raise CaseDataError(f"expected {len(self.generators)} local controllers, got "
                                f"{len(local)}", field="controllers", value=len(local))
        out = {}
        for name, (Ac, Bc, Cc, Dc) in zip(self.generators, local):
            Ac, Bc = np.atleast_2d(Ac), np.asarray(Bc, dtype=float).reshape(-1, 1)
            Cc, Dc = np.asarray(Cc, dtype=float).reshape(1, -1), np.atleast_2d(Dc)
            nc = Ac.shape[0] if Ac.size else 0
            if nc == 0:
                Ac, Bc, Cc = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0))
            if self.lead_lag_s is not None:
                # series: lead-lag (state xl) then the local controller
                t1, t2 = self.lead_lag_s
                a = 1.0 / t2
                A = np.block([[np.array([[-a]]), np.zeros((1, nc))],
                              [Bc * (1 - t1 / t2), Ac]])
                B = np.vstack([[a], Bc * (t1 / t2)])
                C = np.hstack([Dc * (1 - t1 / t2), Cc])
                D = Dc * (t1 / t2)
                Ac, Bc, Cc, Dc = A, B, C, D
            out[name] = PssController(tw_s=self.tw_s, A=Ac, B=Bc, C=Cc, D=Dc, **limits)
        return out


def pss_design_plant(case: Case, pf: PowerFlowResult, *, tw_s: float = 1.4,
                     lead_lag_s: tuple[float, float] | None = None,
                     angle_reference: str | None = "slack",
                     generators: Sequence[str] | None = None,
                     balance: bool = True) -> PssDesignPlant:
    """The augmented PSS design plant (washout + optional fixed lead-lag per machine).

    Parameters
    ----------
    case, pf : Case, PowerFlowResult
    tw_s : float
        Washout time constant (s); 1.40 s in Sec. 5.2.
    lead_lag_s : (T1, T2), optional
        Fixed lead-lag of the static-gain design (0.154, 0.033 s in Sec. 5.2). Without
        it the design output is the washout output (Sec. 5.3).
    angle_reference : str or None
        ``"slack"`` (default), a generator name, or None (keep absolute angles).
    generators : sequence of str, optional
        Generators that get a PSS; default all. (Others keep their case PSS.)
    balance : bool
        Hand synthesis the plant in balanced coordinates (:func:`balance_plant`), the
        default: the per-unit model is too badly scaled for the LMIs otherwise.

    Returns
    -------
    PssDesignPlant

    Notes
    -----
    The design plant is the linearization (eqs. 3.2–3.5) at ``pf`` with the washout
    in every PSS slot; the interconnected form follows eqs. (3.6)–(3.9), (5.1).
    """
    gens = list(generators) if generators is not None else [g.name for g in case.generators
                                                              if g.in_service]
    if not tw_s > 0:
        raise CaseDataError(f"tw_s: expected a positive washout time constant, got {tw_s!r}",
                            field="tw_s", value=tw_s)
    if lead_lag_s is not None and not (lead_lag_s[0] >= 0 and lead_lag_s[1] > 0):
        raise CaseDataError(f"lead_lag_s: expected (T1 >= 0, T2 > 0), got {lead_lag_s!r}",
                            field="lead_lag_s", value=lead_lag_s)
    pss = {g: PssController.washout_only(tw_s) for g in gens}
    lin = linearize(case, pf, inputs=[f"{g}.vs" for g in gens],
                    outputs=[f"{g}.washout" for g in gens], pss=pss,
                    angle_reference=_resolve_reference(case, angle_reference))
    if lead_lag_s is not None:
        lin = append_leadlag(lin, *lead_lag_s)
    plant = interconnected(lin)
    scale = None
    if balance:
        plant, scale = balance_plant(plant)
    return PssDesignPlant(plant=plant, linear=lin, generators=tuple(gens), tw_s=tw_s,
                          lead_lag_s=lead_lag_s, scale=scale)


@dataclass(frozen=True)
class PssWeights:
    """Weights of the generalized PSS plant (``docs/algorithms.md``, "Design plants").

    z_i = [speed·Δω_i; voltage·(Vref − Vt)_i; effort·VS_i]; w0_i a mechanical torque
    disturbance (H2 channel) of size ``torque``; w1_i a disturbance of size ``vs_dist``
    at the exciter summing junction and a measurement noise of size ``noise`` on y_i
    (H∞ channel).

    Defaults put the regulated signals of a typical swing on the same scale: a speed
    deviation of 1e-3 pu counts like a voltage error of 1e-2 pu or a VS of 0.1 pu.
    """

    speed: float = 100.0
    voltage: float = 10.0
    effort: float = 1.0
    torque: float = 0.1
    vs_dist: float = 0.1
    noise: float = 0.01

    def __post_init__(self):
        for k in ("speed", "voltage", "effort", "torque", "vs_dist", "noise"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
                raise CaseDataError(f"PssWeights.{k}: expected a finite value >= 0, got {v!r}",
                                    field=k, value=v)


@dataclass(frozen=True)
class PssGeneralizedPlant:
    """The generalized PSS plant and its bookkeeping.

    Attributes
    ----------
    plant : GeneralizedPlant
        w = [w0_1..w0_N, w1_1..w1_2N] (torque; then VS-disturbance and noise per
        generator), u = VS_i, z = 3 signals per generator, y = washout outputs;
        ``partition`` per generator (n_i, 1, 1).
    design : PssDesignPlant
        The underlying interconnected design plant (same states).
    weights : PssWeights
    n_w0 : int
        Number of H2 channels (the first columns of w).
    """

    plant: GeneralizedPlant
    design: PssDesignPlant
    weights: PssWeights = field(default_factory=PssWeights)
    n_w0: int = 0

    def select(self, *, w: Sequence[str] | None = None, z: Sequence[str] | None = None
               ) -> GeneralizedPlant:
        """The plant restricted to some w and z channels (by name)."""
        p = self.plant
        wi = list(range(p.nw)) if w is None else [p.w_names.index(x) for x in w]
        zi = list(range(p.nz)) if z is None else [p.z_names.index(x) for x in z]
        return GeneralizedPlant(A=p.A, B1=p.B1[:, wi], B2=p.B2, C1=p.C1[zi], C2=p.C2,
                                D11=p.D11[np.ix_(zi, wi)], D12=p.D12[zi], D21=p.D21[:, wi],
                                D22=p.D22, state_names=p.state_names,
                                w_names=tuple(p.w_names[k] for k in wi), u_names=p.u_names,
                                z_names=tuple(p.z_names[k] for k in zi), y_names=p.y_names,
                                partition=p.partition)


def pss_generalized_plant(case: Case, pf: PowerFlowResult, *, tw_s: float = 1.4,
                          weights: PssWeights | None = None,
                          angle_reference: str | None = "slack",
                          regulated: Sequence[str] = ("speed", "voltage", "effort"),
                          balance: bool = True) -> PssGeneralizedPlant:
    """The generalized plant (w0, w1, z, y) of the H2/H∞ PSS designs (eqs. 5.55, 5.79).

    Parameters
    ----------
    case, pf : Case, PowerFlowResult
    tw_s : float
        Washout time constant (s); y_i is the washout output.
    weights : PssWeights, optional
    angle_reference : str or None
        As in :func:`pss_design_plant`.
    regulated : sequence of {"speed", "voltage", "effort"}
        Which regulated outputs z_i contains (Sec. 5.4: all three; Sec. 5.5: speed and
        voltage with a small effort weight).
    balance : bool
        Balanced state coordinates (as :func:`pss_design_plant`); norms and controllers
        (from y to u) do not depend on it.

    Returns
    -------
    PssGeneralizedPlant
    """
    wts = weights or PssWeights()
    bad = [r for r in regulated if r not in ("speed", "voltage", "effort")]
    if bad or not regulated:
        raise CaseDataError(f"regulated: expected a subset of speed, voltage, effort, got "
                            f"{list(regulated)}", field="regulated", value=list(regulated))
    gens = [g.name for g in case.generators if g.in_service]
    pss = {g: PssController.washout_only(tw_s) for g in gens}
    ins = [f"{g}.vs" for g in gens] + [f"{g}.dtm" for g in gens]
    outs = ([f"{g}.washout" for g in gens] + [f"{g}.omega" for g in gens]
            + [f"{g}.Vt" for g in gens])
    lin = linearize(case, pf, inputs=ins, outputs=outs, pss=pss,
                    angle_reference=_resolve_reference(case, angle_reference))
    N = len(gens)
    gens_o, perm = _order(lin)
    A = np.asarray(lin.A)[np.ix_(perm, perm)]
    B = np.asarray(lin.B)[perm]
    C = np.asarray(lin.C)[:, perm]
    D = np.asarray(lin.D)
    Bvs, Btm = B[:, :N], B[:, N:]
    Cw, Cs, Cv = C[:N], C[N:2 * N], C[2 * N:]
    Dw_vs, Ds_vs, Dv_vs = D[:N, :N], D[N:2 * N, :N], D[2 * N:, :N]
    Dw_tm, Ds_tm, Dv_tm = D[:N, N:], D[N:2 * N, N:], D[2 * N:, N:]
    n = A.shape[0]
    # w = [torque (N); vs disturbance (N); noise (N)]
    B1 = np.hstack([wts.torque * Btm, wts.vs_dist * Bvs, np.zeros((n, N))])
    D21 = np.hstack([wts.torque * Dw_tm, wts.vs_dist * Dw_vs, wts.noise * np.eye(N)])
    z_rows_C, z_rows_D11, z_rows_D12, z_names = [], [], [], []
    for i, g in enumerate(gens):
        if "speed" in regulated:
            z_rows_C.append(wts.speed * Cs[i])
            z_rows_D11.append(np.hstack([wts.speed * wts.torque * Ds_tm[i],
                                         wts.speed * wts.vs_dist * Ds_vs[i], np.zeros(N)]))
            z_rows_D12.append(wts.speed * Ds_vs[i])
            z_names.append(f"{g}.z_speed")
        if "voltage" in regulated:
            z_rows_C.append(-wts.voltage * Cv[i])
            z_rows_D11.append(np.hstack([-wts.voltage * wts.torque * Dv_tm[i],
                                         -wts.voltage * wts.vs_dist * Dv_vs[i], np.zeros(N)]))
            z_rows_D12.append(-wts.voltage * Dv_vs[i])
            z_names.append(f"{g}.z_voltage")
        if "effort" in regulated:
            z_rows_C.append(np.zeros(n))
            z_rows_D11.append(np.zeros(3 * N))
            e = np.zeros(N)
            e[i] = wts.effort
            z_rows_D12.append(e)
            z_names.append(f"{g}.z_effort")
    w_names = ([f"{g}.w_torque" for g in gens] + [f"{g}.w_vs" for g in gens]
               + [f"{g}.w_noise" for g in gens])
    part = tuple((len(lin.partition[g]), 1, 1) for g in gens_o)
    C1 = np.array(z_rows_C)
    if balance:
        sc = balancing_scale(A)
        A = A * (1.0 / sc)[:, None] * sc[None, :]
        B1, Bvs = B1 / sc[:, None], Bvs / sc[:, None]
        C1, Cw = C1 * sc[None, :], Cw * sc[None, :]
    gp = GeneralizedPlant(A=A, B1=B1, B2=Bvs, C1=C1, C2=Cw,
                          D11=np.array(z_rows_D11), D12=np.array(z_rows_D12), D21=D21,
                          D22=Dw_vs, state_names=tuple(lin.state_names[k] for k in perm),
                          w_names=tuple(w_names), u_names=tuple(f"{g}.vs" for g in gens),
                          z_names=tuple(z_names), y_names=tuple(f"{g}.washout" for g in gens),
                          partition=part)
    design = pss_design_plant(case, pf, tw_s=tw_s, angle_reference=angle_reference,
                              balance=balance)
    return PssGeneralizedPlant(plant=gp, design=design, weights=wts, n_w0=N)
