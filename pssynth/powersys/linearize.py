"""Linearization of the DAE at its equilibrium (dissertation eqs. 3.2–3.5).

    A = fx − fy gy⁻¹ gx,   B = fu − fy gy⁻¹ gu,   C = hx − hy gy⁻¹ gx,   D = hu − hy gy⁻¹ gu

from the analytic sparse Jacobian of :mod:`pssynth.powersys.dae` (gy factorised once by
sparse LU). Inputs and outputs are named; states keep their DAE names and are
partitioned by generator.

Inputs (per generator G): ``G.vs`` (stabilizing signal at the exciter summing junction,
the PSS slot), ``G.vref``, ``G.pref``, ``G.dtm`` (mechanical torque disturbance).
Groups: ``"pss"`` (all ``.vs``), ``"vref"``, ``"pref"``, ``"dtm"`` (alias ``"pm"``).

Outputs (per generator G): ``G.omega`` (speed, pu), ``G.washout`` (washout output of the
PSS slot, needs a controller with a washout there, e.g.
:meth:`~pssynth.powersys.models.pss.PssController.washout_only`), ``G.Pg`` (pu, system
base), ``G.Vt`` (pu), ``G.verr`` (voltage error at the regulator input). Groups:
``"speed"`` (alias ``"omega"``), ``"washout"``, ``"Pg"``, ``"Vt"``, ``"verr"``.

Rotor-angle reference (``docs/models.md``, "Rotor-angle reference"): without an infinite
bus the absolute angles carry a zero eigenvalue; ``angle_reference="G1"`` expresses the
other angles relative to G1's and drops G1's angle state (x' = T x, A' = T A P with A·1_δ = 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping, Sequence

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from pssynth.errors import CaseDataError
from pssynth.powersys.case import Case
from pssynth.powersys.dae import DaeModel
from pssynth.powersys.initialize import Equilibrium, initialize
from pssynth.powersys.models.pss import PssController
from pssynth.powersys.powerflow import PowerFlowResult

_INPUT_GROUPS = {"pss": "vs", "vs": "vs", "vref": "vref", "pref": "pref", "dtm": "dtm",
                 "pm": "dtm"}
_OUTPUT_GROUPS = {"speed": "omega", "omega": "omega", "washout": "washout", "Pg": "Pg",
                  "Vt": "Vt", "verr": "verr"}


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class LinearModel:
    """A named linear state-space model  x' = A x + B u,  y = C x + D u  (deviations).

    Attributes
    ----------
    A, B, C, D : ndarray
    state_names, input_names, output_names : tuple of str
    partition : Mapping[str, tuple of int]
        State indices of each generator (all states belong to one generator).
    angle_reference : str or None
        Generator whose angle is the reference (its angle state dropped), or None.
    case_name : str
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    partition: Mapping[str, tuple[int, ...]]
    angle_reference: str | None = None
    case_name: str = ""

    def __post_init__(self) -> None:
        for k in ("A", "B", "C", "D"):
            object.__setattr__(self, k, _frozen(getattr(self, k)))
        object.__setattr__(self, "partition", MappingProxyType(dict(self.partition)))

    def __reduce__(self):
        # MappingProxyType does not pickle: rebuild from a plain dict
        return (LinearModel, (self.A, self.B, self.C, self.D, self.state_names,
                              self.input_names, self.output_names, dict(self.partition),
                              self.angle_reference, self.case_name))

    @property
    def generators(self) -> tuple[str, ...]:
        return tuple(self.partition)

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of A (dense)."""
        return np.linalg.eigvals(self.A)

    def to_statespace(self):
        """A ``control.StateSpace`` with the state, input and output names.

        python-control does not allow ``.`` in signal names, so ``G2.exc.vr`` becomes
        ``G2:exc:vr`` there (``.`` and ``:`` are not used otherwise in names).
        """
        import control

        def conv(names):
            return [n.replace(".", ":") for n in names]

        return control.ss(self.A, self.B, self.C, self.D, states=conv(self.state_names),
                          inputs=conv(self.input_names), outputs=conv(self.output_names),
                          name=(self.case_name or "lin").replace(".", ":"))

    @classmethod
    def from_statespace(cls, sys, *, angle_reference: str | None = None) -> "LinearModel":
        """The inverse of :meth:`to_statespace`: names come back with ``.``; the state
        partition follows the generator prefix of each state name (``G2:omega`` → G2)."""
        def back(names):
            return tuple(str(n).replace(":", ".") for n in names)

        states = back(sys.state_labels)
        part: dict[str, list[int]] = {}
        for k, nm in enumerate(states):
            part.setdefault(nm.split(".")[0], []).append(k)
        return cls(A=sys.A, B=sys.B, C=sys.C, D=sys.D, state_names=states,
                   input_names=back(sys.input_labels), output_names=back(sys.output_labels),
                   partition={g: tuple(v) for g, v in part.items()},
                   angle_reference=angle_reference,
                   case_name=str(sys.name).replace(":", "."))


def _select(spec, groups: Mapping[str, str], gens: Sequence[str], what: str) -> list[str]:
    items = [spec] if isinstance(spec, str) else list(spec)
    out: list[str] = []
    for it in items:
        if it in groups:
            out += [f"{g}.{groups[it]}" for g in gens]
        else:
            out.append(it)
    if not out:
        raise CaseDataError(f"linearize: no {what} selected", field=what, value=spec)
    if len(set(out)) != len(out):
        raise CaseDataError(f"linearize: repeated {what} in {out}", field=what, value=out)
    return out


def _output_rows(model: DaeModel, w: np.ndarray, names: Sequence[str]) -> sp.csr_matrix:
    """Analytic Jacobian rows dh/dw of the named outputs."""
    ix = model.index
    rows, cols, vals = [], [], []

    def put(r, name, v):
        rows.append(r)
        cols.append(ix[name])
        vals.append(float(v))

    for r, out in enumerate(names):
        g, _, kind = out.rpartition(".")
        if g not in model.generators:
            raise CaseDataError(f"linearize: unknown output {out!r}; outputs are "
                                f"<generator>.omega|washout|Pg|Vt|verr", field="outputs",
                                value=out)
        if kind == "omega":
            put(r, f"{g}.omega", 1.0)
        elif kind == "washout":
            if f"{g}.pss.xw" not in ix:
                raise CaseDataError(f"linearize: output {out!r} needs a washout in the PSS slot "
                                    f"of {g}; pass pss={{'{g}': PssController.washout_only("
                                    "tw_s=...)}}", field="outputs", value=out)
            put(r, f"{g}.omega", 1.0)
            put(r, f"{g}.pss.xw", -1.0)
        elif kind in ("Pg", "Vt"):
            b, j = model.block_of("machine", g)
            v = {k: val[j] for k, val in b.values(w).items()}
            vr_name = model.names[b.var_idx[b.kernel.variables.index("v_re"), j]]
            vi_name = model.names[b.var_idx[b.kernel.variables.index("v_im"), j]]
            if kind == "Vt":
                vt = np.hypot(v["v_re"], v["v_im"])
                put(r, vr_name, v["v_re"] / vt)
                put(r, vi_name, v["v_im"] / vt)
            else:
                m = b.params["m"][j]
                s, c = np.sin(v["delta"]), np.cos(v["delta"])
                vd = v["v_re"] * s - v["v_im"] * c
                vq = v["v_re"] * c + v["v_im"] * s
                i_d, i_q = v["id"], v["iq"]
                put(r, f"{g}.id", m * vd)
                put(r, f"{g}.iq", m * vq)
                put(r, f"{g}.delta", m * (vq * i_d - vd * i_q))
                put(r, vr_name, m * (s * i_d + c * i_q))
                put(r, vi_name, m * (-c * i_d + s * i_q))
        elif kind == "verr":
            b, j = model.block_of("exciter", g)
            p = b.params
            kv = b.kernel.variables
            name_of = {var: model.names[b.var_idx[kv.index(var), j]] for var in kv}
            put(r, name_of["vref"], 1.0)
            put(r, name_of["vm"], -1.0)
            put(r, name_of["vs_pss"], p["has_pss"][j])
            put(r, name_of["vs_in"], 1.0)
            if "xf" in kv:
                kf = p["kf"][j] / p["tf_s"][j]
                put(r, name_of["efd"], -kf)
                put(r, name_of["xf"], kf)
        else:
            raise CaseDataError(f"linearize: unknown output {out!r}; outputs are "
                                f"<generator>.omega|washout|Pg|Vt|verr", field="outputs",
                                value=out)
    return sp.coo_matrix((vals, (rows, cols)), shape=(len(names), len(model.names))).tocsr()


def linearize_equilibrium(eq: Equilibrium, *, inputs="pss", outputs="speed",
                          angle_reference: str | None = None) -> LinearModel:
    """The :class:`LinearModel` of an initialised equilibrium (see :func:`linearize`)."""
    model, w = eq.model, np.asarray(eq.w0)
    gens = model.generators
    in_names = _select(inputs, _INPUT_GROUPS, gens, "inputs")
    out_names = _select(outputs, _OUTPUT_GROUPS, gens, "outputs")
    for nm in in_names:
        if nm not in model.index or model.index[nm] < model.n:
            raise CaseDataError(f"linearize: unknown input {nm!r}; inputs are "
                                f"<generator>.vs|vref|pref|dtm", field="inputs", value=nm)
    J = model.jacobian_blocks(w)
    u_cols = model.idx(*in_names) - model.n
    fu = J.fu[:, u_cols]
    gu = J.gu[:, u_cols]
    lu = splu(J.gy.tocsc())
    gx = J.gx.toarray()
    gud = gu.toarray()
    X = lu.solve(gx) if gx.size else gx
    U = lu.solve(gud) if gud.size else gud
    A = J.fx.toarray() - J.fy @ X
    B = fu.toarray() - J.fy @ U
    H = _output_rows(model, w, out_names)
    nx, n = model.nx, model.n
    hx, hy, hu = H[:, :nx], H[:, nx:n], H[:, n:][:, u_cols]
    C = hx.toarray() - hy @ X
    D = hu.toarray() - hy @ U
    names = list(model.state_names)
    if angle_reference is not None:
        if angle_reference not in gens or f"{angle_reference}.delta" not in names:
            raise CaseDataError(f"linearize: angle_reference {angle_reference!r} is not a "
                                f"generator with an angle state ({list(gens)})",
                                field="angle_reference", value=angle_reference)
        ref = names.index(f"{angle_reference}.delta")
        deltas = [k for k, nm in enumerate(names) if nm.endswith(".delta")]
        keep = [k for k in range(nx) if k != ref]
        T = np.eye(nx)[keep]
        for k in deltas:
            if k != ref:
                T[keep.index(k), ref] = -1.0
        P = np.eye(nx)[:, keep]
        A, B, C = T @ A @ P, T @ B, C @ P
        names = [names[k] for k in keep]
    part: dict[str, list[int]] = {g: [] for g in gens}
    for k, nm in enumerate(names):
        part[nm.split(".")[0]].append(k)
    return LinearModel(A=A, B=B, C=C, D=D, state_names=tuple(names),
                       input_names=tuple(in_names), output_names=tuple(out_names),
                       partition={g: tuple(v) for g, v in part.items()},
                       angle_reference=angle_reference, case_name=model.case.name)


def linearize(case: Case, pf: PowerFlowResult, *, inputs="pss", outputs="speed",
              pss: Mapping[str, PssController | None] | None = None,
              angle_reference: str | None = None) -> LinearModel:
    """Linearize ``case`` at the equilibrium of ``pf``.

    Parameters
    ----------
    case : Case
    pf : PowerFlowResult
    inputs : str or sequence of str
        Input names or groups (module docstring); default ``"pss"`` (every ``G.vs``).
    outputs : str or sequence of str
        Output names or groups; default ``"speed"``.
    pss : mapping, optional
        PSS slot controllers, as for :func:`~pssynth.powersys.simulate` (closed loop);
        an open slot with washout is ``PssController.washout_only(tw_s)``.
    angle_reference : str, optional
        Generator whose rotor angle becomes the reference (its angle state dropped).

    Returns
    -------
    LinearModel

    Examples
    --------
    >>> from pssynth import cases
    >>> from pssynth.powersys import solve_power_flow
    >>> c = cases.load("two-area")
    >>> lin = linearize(c, solve_power_flow(c), angle_reference="G1")
    >>> lin.A.shape[0], lin.input_names[0], lin.output_names[0]
    (43, 'G1.vs', 'G1.omega')
    """
    return linearize_equilibrium(initialize(case, pf, pss=pss), inputs=inputs,
                                 outputs=outputs, angle_reference=angle_reference)
