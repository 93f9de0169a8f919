"""Model reduction of an external subsystem (dissertation Sec. 3.5, eqs. 3.10–3.13).

The linearised DAE is split at boundary buses (Figure 3.2):

- the internal subsystem (kept in full): the devices and buses of the kept area(s), its
  inputs u and the boundary-bus voltages V_c;
- the external subsystem (reduced): the devices and buses of the rest, driven by V_c,
  answering with the current I_c it injects into the boundary buses, eq. (3.11):

      x_e' = A_e x_e + B_e V_c,    I_c = C_e x_e + D_e V_c,

  obtained exactly from the DAE Jacobian by eliminating the external algebraic variables.

(A_e, B_e, C_e, D_e) is reduced to (Â_e, B̂_e, Ĉ_e, D̂_e), eq. (3.12), by balanced
truncation, singular perturbation approximation or optimal Hankel-norm approximation
(Slycot's AB09AD, AB09BD and AB09CD through python-control's ``balred`` and Slycot
directly), and the whole reduced model of eq. (3.13) is rebuilt by putting the reduced
current injection back into the boundary-bus equations of the internal DAE and
eliminating the internal algebraic variables. With no reduction the rebuilt model is
the full model (same eigenvalues), which the tests check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import scipy.linalg as sla

from pssynth.errors import CaseDataError, ConvergenceError, OptionError
from pssynth.powersys.case import Case
from pssynth.powersys.initialize import initialize
from pssynth.powersys.linearize import LinearModel
from pssynth.powersys.powerflow import PowerFlowResult

METHODS = ("truncate", "spa", "hankel")


@dataclass(frozen=True)
class ExternalSplit:
    """The split of a case's DAE into internal and external parts."""

    internal_buses: tuple[int, ...]
    external_buses: tuple[int, ...]
    boundary_buses: tuple[int, ...]
    internal_generators: tuple[str, ...]
    external_generators: tuple[str, ...]


def split_case(case: Case, keep: Sequence[str]) -> ExternalSplit:
    """Internal buses: those of the kept areas (or of the kept generators' areas).

    Parameters
    ----------
    keep : sequence of str
        Area names (``"A"``) or generator names (``"G1"``); a generator stands for its
        bus's area.
    """
    gens = {g.name: g for g in case.generators}
    areas = {b.area for b in case.buses}
    kept_areas = set()
    for k in keep:
        if k in gens:
            kept_areas.add(case.bus(gens[k].bus).area)
        elif k in areas:
            kept_areas.add(k)
        else:
            raise OptionError(f"--keep: {k!r} is neither an area ({sorted(areas)}) nor a "
                              f"generator ({sorted(gens)})", field="keep", value=k)
    internal = tuple(b.number for b in case.buses if b.area in kept_areas)
    external = tuple(b.number for b in case.buses if b.area not in kept_areas)
    if not internal or not external:
        raise OptionError(f"--keep {list(keep)}: the split must leave buses on both sides "
                          f"(internal {list(internal)}, external {list(external)})",
                          field="keep", value=list(keep))
    ext = set(external)
    boundary = sorted({br.from_bus if br.to_bus in ext else br.to_bus
                       for br in case.branches if br.in_service
                       and ((br.from_bus in ext) != (br.to_bus in ext))})
    ig = tuple(g.name for g in case.generators if g.in_service and g.bus not in ext)
    eg = tuple(g.name for g in case.generators if g.in_service and g.bus in ext)
    return ExternalSplit(internal, external, tuple(boundary), ig, eg)


@dataclass(frozen=True)
class ReductionResult:
    """A reduced model and how good it is.

    Attributes
    ----------
    full, reduced : LinearModel
        The full linear model and the rebuilt reduced one (eq. 3.13); same inputs and
        outputs (the kept generators' VS inputs and speeds).
    order_full, order_reduced : int
        Order of the external subsystem before and after reduction.
    hsv : ndarray
        Hankel singular values of the external subsystem.
    error_bound : float or None
        A priori H∞ error bound of the external model (2·Σ of the discarded σ for
        truncation and SPA; Σ of the discarded σ for the Hankel method).
    max_rel_fr_error : float
        max over 0.1–10 Hz of ‖G(jω) − G_r(jω)‖₂ / ‖G(jω)‖₂ for the kept inputs/outputs.
    interarea_f_hz_full, interarea_f_hz_reduced : float
        The least-damped inter-area mode (or, without one, the least-damped
        electromechanical mode) of each model.
    modes_kept, modes_lost : list of dict
        Electromechanical modes of the full model matched (within 2 %) or not in the
        reduced model.
    method, routine : str
    split : ExternalSplit
    """

    full: LinearModel
    reduced: LinearModel
    order_full: int
    order_reduced: int
    hsv: np.ndarray
    error_bound: float | None
    max_rel_fr_error: float
    interarea_f_hz_full: float
    interarea_f_hz_reduced: float
    modes_kept: list = field(default_factory=list)
    modes_lost: list = field(default_factory=list)
    method: str = "truncate"
    routine: str = ""
    split: ExternalSplit | None = None

    def to_dict(self) -> dict:
        return {"method": self.method, "routine": self.routine,
                "order_full": self.order_full, "order_reduced": self.order_reduced,
                "states_full": int(self.full.A.shape[0]),
                "states_reduced": int(self.reduced.A.shape[0]),
                "interarea_f_hz_full": self.interarea_f_hz_full,
                "interarea_f_hz_reduced": self.interarea_f_hz_reduced,
                "max_rel_fr_error": self.max_rel_fr_error,
                "error_bound": self.error_bound,
                "hsv": [float(v) for v in self.hsv],
                "modes_kept": self.modes_kept, "modes_lost": self.modes_lost,
                "internal_buses": list(self.split.internal_buses),
                "boundary_buses": list(self.split.boundary_buses),
                "kept_generators": list(self.split.internal_generators),
                "reduced_generators": list(self.split.external_generators)}


def _indices(model, split: ExternalSplit, case: Case):
    """Variable/equation indices of the external part and of the boundary voltages."""
    ext_buses = {f"bus{b}" for b in split.external_buses}
    ext_gens = set(split.external_generators)
    is_ext = []
    for k in range(model.n):
        root = model.names[k].split(".")[0]
        is_ext.append(root in ext_buses or root in ext_gens)
    is_ext = np.array(is_ext)
    nx = model.nx
    xe = np.flatnonzero(is_ext[:nx])
    xr = np.flatnonzero(~is_ext[:nx])
    ye = np.flatnonzero(is_ext[nx:])
    yr = np.flatnonzero(~is_ext[nx:])
    vc = np.array([model.index[f"bus{b}.{p}"] - nx for b in split.boundary_buses
                   for p in ("vr", "vi")])
    return xr, xe, yr, ye, vc


def external_model(case: Case, pf: PowerFlowResult, split: ExternalSplit):
    """(A_e, B_e, C_e, D_e) of eq. (3.11) and the internal DAE blocks (exact).

    Returns
    -------
    dict
        ``Ae, Be, Ce, De`` and the blocks needed to rebuild the whole model.
    """
    eq = initialize(case, pf)
    model, w = eq.model, np.asarray(eq.w0)
    J = model.jacobian_blocks(w)
    fx, fy, gx, gy = (J.fx.toarray(), J.fy.toarray(), J.gx.toarray(), J.gy.toarray())
    fu, gu = J.fu.toarray(), J.gu.toarray()
    xr, xe, yr, ye, vc = _indices(model, split, case)
    # external: f_e(x_e, y_e), g_e(x_e, y_e, V_c)
    if np.abs(fy[np.ix_(xe, yr)]).max(initial=0) > 0 or np.abs(gx[np.ix_(ye, xr)]).max(initial=0) > 0:
        raise CaseDataError("reduction: an external device depends on an internal variable "
                            "other than the boundary voltages; move the boundary",
                            field="keep", value=None)
    other_yr = np.setdiff1d(np.arange(len(yr)), np.searchsorted(yr, vc))
    if np.abs(gy[np.ix_(ye, yr[other_yr])]).max(initial=0) > 0:
        raise CaseDataError("reduction: external equations couple to internal buses beyond "
                            "the boundary", field="keep", value=None)
    Gey = gy[np.ix_(ye, ye)]
    lu = sla.lu_factor(Gey)
    Gex, Gec = gx[np.ix_(ye, xe)], gy[np.ix_(ye, vc)]
    Fex, Fey = fx[np.ix_(xe, xe)], fy[np.ix_(xe, ye)]
    X, V = sla.lu_solve(lu, Gex), sla.lu_solve(lu, Gec)
    Ae = Fex - Fey @ X
    Be = -Fey @ V
    # I_c: the terms of the internal boundary-bus equations that depend on y_e
    rows = np.flatnonzero(np.abs(gy[np.ix_(yr, ye)]).sum(axis=1) > 0)
    Gre = gy[np.ix_(yr[rows], ye)]
    Ce = -Gre @ X
    De = -Gre @ V
    return dict(model=model, w=w, fx=fx, fy=fy, gx=gx, gy=gy, fu=fu, gu=gu, xr=xr, xe=xe,
                yr=yr, ye=ye, vc=vc, rows=rows, Ae=Ae, Be=Be, Ce=Ce, De=De)


def _reduce(Ae, Be, Ce, De, order: int, method: str):
    import control

    sys = control.ss(Ae, Be, Ce, De)
    if method in ("truncate", "spa"):
        r = control.balred(sys, order, method="truncate" if method == "truncate" else "matchdc")
        routine = ("python-control balred(method='truncate') → Slycot AB09AD (balanced "
                   "truncation)" if method == "truncate" else
                   "python-control balred(method='matchdc') → Slycot AB09BD (singular "
                   "perturbation approximation)")
        return r.A, r.B, r.C, r.D, routine
    if method == "hankel":
        Ar, Br, Cr, Dr = hankel_approximation(Ae, Be, Ce, De, order)
        return (Ar, Br, Cr, Dr, "pssynth.powersys.reduction.hankel_approximation (Glover's "
                "optimal Hankel-norm approximation on a balanced minimal realization from "
                "python-control balred (AB09AD); Slycot 0.7 has no AB09CD)")
    raise OptionError(f"--method: expected one of {list(METHODS)}, got {method!r}",
                      field="method", value=method)


def hankel_singular_values(A, B, C) -> np.ndarray:
    """Hankel singular values of a stable (A, B, C), descending, never NaN.

    sqrt(eig(W_c W_o)) with the Gramians from the Lyapunov equations
    A W_c + W_c A' + B B' = 0, A' W_o + W_o A + C' C = 0. Round-off makes the products'
    eigenvalues of non-minimal states slightly negative (python-control's ``hsvd``
    then returns NaN); they are clipped to 0, i.e. an uncontrollable or unobservable
    state has singular value 0.
    """
    A, B, C = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (A, B, C))
    Wc = sla.solve_continuous_lyapunov(A, -B @ B.T)
    Wo = sla.solve_continuous_lyapunov(A.T, -C.T @ C)
    ev = np.real(np.linalg.eigvals(Wc @ Wo))
    return np.sort(np.sqrt(np.clip(ev, 0.0, None)))[::-1]


def hankel_approximation(A, B, C, D, order: int):
    """Optimal Hankel-norm approximation of a stable system (Glover 1984).

    On a balanced realization with Gramian diag(Σ1, σ I_r), σ = σ_{k+1} of
    multiplicity r, the all-pass dilation

        Γ = Σ1² − σ² I,  Â = Γ⁻¹(σ² A11ᵀ + Σ1 A11 Σ1 − σ C1ᵀ U B1ᵀ),
        B̂ = Γ⁻¹(Σ1 B1 + σ C1ᵀ U),  Ĉ = C1 Σ1 + σ U B1ᵀ,  D̂ = D − σ U,

    with B2 = −C2ᵀ U, has a stable part of order k whose Hankel-norm distance to the
    system is σ_{k+1}; that stable part is returned. (The H∞ error is at most
    Σ_{j>k} σ_j for the best constant term; the D term returned is D̂.)
    """
    import control

    sys = control.ss(A, B, C, D)
    hsv_all = hankel_singular_values(A, B, C)
    # the minimal part first: balancing a non-minimal realization is ill-conditioned
    nb = int(np.count_nonzero(hsv_all > 1e-9 * hsv_all[0]))
    bal = control.balred(sys, nb, method="truncate")
    Ab, Bb, Cb, Db = (np.asarray(bal.A), np.asarray(bal.B), np.asarray(bal.C),
                      np.asarray(bal.D))
    hsv = hsv_all[:nb]
    if not 1 <= order < nb:
        raise OptionError(f"order: expected 1..{nb - 1}, got {order}", field="order",
                          value=order)
    sigma = hsv[order]
    tie = np.abs(hsv - sigma) <= 1e-9 * max(sigma, 1e-300)
    idx1, idx2 = np.flatnonzero(~tie), np.flatnonzero(tie)
    perm = np.concatenate([idx1, idx2])
    Ap, Bp, Cp = Ab[np.ix_(perm, perm)], Bb[perm], Cb[:, perm]
    k1 = len(idx1)
    A11 = Ap[:k1, :k1]
    B1, B2 = Bp[:k1], Bp[k1:]
    C1, C2 = Cp[:, :k1], Cp[:, k1:]
    S1 = np.diag(hsv[idx1])
    U = -np.linalg.pinv(C2.T) @ B2
    Gam = S1 @ S1 - sigma ** 2 * np.eye(k1)
    Ah = np.linalg.solve(Gam, sigma ** 2 * A11.T + S1 @ A11 @ S1 - sigma * C1.T @ U @ B1.T)
    Bh = np.linalg.solve(Gam, S1 @ B1 + sigma * C1.T @ U)
    Ch = C1 @ S1 + sigma * U @ B1.T
    Dh = Db - sigma * U
    # stable projection: ordered Schur form, then decouple by a Sylvester equation
    T, Z, sdim = sla.schur(Ah, output="real", sort="lhp")
    Bz, Cz = Z.T @ Bh, Ch @ Z
    if sdim == T.shape[0]:
        return T, Bz, Cz, Dh
    X = sla.solve_sylvester(T[:sdim, :sdim], -T[sdim:, sdim:], -T[:sdim, sdim:])
    As = T[:sdim, :sdim]
    Bs = Bz[:sdim] - X @ Bz[sdim:]
    Cs = Cz[:, :sdim]
    return As, Bs, Cs, Dh


def _rebuild(blk, Ar, Br, Cr, Dr, inputs, outputs, case_name: str) -> LinearModel:
    """The whole model with the external part replaced (eq. 3.13)."""
    model = blk["model"]
    xr, yr, vc, rows = blk["xr"], blk["yr"], blk["vc"], blk["rows"]
    fx, fy, gx, gy, fu, gu = (blk[k] for k in ("fx", "fy", "gx", "gy", "fu", "gu"))
    nr, ne = len(xr), Ar.shape[0]
    ny = len(yr)
    pos = {v: k for k, v in enumerate(yr)}
    S = np.zeros((len(vc), ny))                       # V_c = S y_r
    for k, v in enumerate(vc):
        S[k, pos[v]] = 1.0
    E = np.zeros((ny, len(rows)))                      # I_c enters these rows
    for k, r in enumerate(rows):
        E[r, k] = 1.0
    # descriptor form in (x_r, x̂_e; y_r)
    Fx = np.block([[fx[np.ix_(xr, xr)], np.zeros((nr, ne))],
                   [np.zeros((ne, nr)), Ar]])
    Fy = np.vstack([fy[np.ix_(xr, yr)], Br @ S])
    Gx = np.hstack([gx[np.ix_(yr, xr)], E @ Cr])
    Gy = gy[np.ix_(yr, yr)] + E @ Dr @ S
    u_idx = model.idx(*inputs) - model.n
    Fu = np.vstack([fu[np.ix_(xr, u_idx)], np.zeros((ne, len(u_idx)))])
    Gu = gu[np.ix_(yr, u_idx)]
    lu = sla.lu_factor(Gy)
    X, U = sla.lu_solve(lu, Gx), sla.lu_solve(lu, Gu)
    A = Fx - Fy @ X
    B = Fu - Fy @ U
    # outputs: speeds of kept generators (states)
    names = [model.state_names[k] for k in xr] + [f"ext.x{k}" for k in range(ne)]
    C = np.zeros((len(outputs), len(names)))
    for k, o in enumerate(outputs):
        C[k, names.index(o)] = 1.0
    part: dict[str, list[int]] = {}
    for k, nm in enumerate(names):
        part.setdefault(nm.split(".")[0], []).append(k)
    return LinearModel(A=A, B=B, C=C, D=np.zeros((len(outputs), len(inputs))),
                       state_names=tuple(names), input_names=tuple(inputs),
                       output_names=tuple(outputs),
                       partition={g: tuple(v) for g, v in part.items()},
                       case_name=case_name)


def _em_modes(lin: LinearModel):
    lam = np.linalg.eigvals(lin.A)
    f = np.abs(lam.imag) / (2 * np.pi)
    zeta = -lam.real / np.maximum(np.abs(lam), 1e-300)
    sel = (lam.imag > 0) & (f >= 0.1) & (f <= 3.0)
    return lam[sel], f[sel], zeta[sel]


def reduce_external(case: Case, pf: PowerFlowResult, *, keep: Sequence[str],
                    order: int | None = None, tol: float | None = None,
                    method: str = "truncate", n_freq: int = 300) -> ReductionResult:
    """Reduce the external subsystem and rebuild the whole model (Sec. 3.5).

    Parameters
    ----------
    case, pf : Case, PowerFlowResult
    keep : sequence of str
        Areas or generators kept in full detail (e.g. ``["A"]``).
    order : int, optional
        Order of the reduced external model.
    tol : float, optional
        Instead of ``order``: the smallest order whose a priori H∞ error bound of the
        external model is below ``tol``.
    method : {"truncate", "spa", "hankel"}
    n_freq : int
        Frequency points over 0.1–10 Hz for the error report.

    Returns
    -------
    ReductionResult

    Raises
    ------
    OptionError
        An unknown ``method``, ``tol`` not a positive finite number, ``order`` not a
        positive integer (or above the external order), or neither given.
    """
    if method not in METHODS:
        raise OptionError(f"method: expected one of {list(METHODS)}, got {method!r}",
                          field="method", value=method)
    if tol is not None and (isinstance(tol, bool) or not isinstance(tol, (int, float))
                            or not math.isfinite(tol) or tol <= 0):
        raise OptionError(f"tol: expected a positive finite H∞ error bound (e.g. 0.01), "
                          f"got {tol!r}", field="tol", value=tol)
    if order is not None and (isinstance(order, bool) or not isinstance(order, int)
                              or order < 1):
        raise OptionError(f"order: expected a positive integer, got {order!r}",
                          field="order", value=order)
    split = split_case(case, keep)
    blk = external_model(case, pf, split)
    Ae, Be, Ce, De = blk["Ae"], blk["Be"], blk["Ce"], blk["De"]
    ne = Ae.shape[0]
    if np.max(np.linalg.eigvals(Ae).real) >= 0:
        raise ConvergenceError("reduction: the external subsystem (with its boundary "
                               "voltages held) is not stable; balanced reduction needs a "
                               "stable external part - move the boundary")
    import control

    hsv = hankel_singular_values(Ae, Be, Ce)
    if order is None:
        if tol is None:
            raise OptionError("give --order R or --tol", field="order", value=None)
        factor = 1.0 if method == "hankel" else 2.0
        order = next((r for r in range(1, ne + 1) if factor * hsv[r:].sum() <= tol), ne)
    if not 1 <= order <= ne:
        raise OptionError(f"order: expected 1..{ne} (the external order), got {order}",
                          field="order", value=order)
    if order == ne:
        Ar, Br, Cr, Dr, routine = Ae, Be, Ce, De, "none (full order)"
    else:
        Ar, Br, Cr, Dr, routine = _reduce(Ae, Be, Ce, De, order, method)
    bound = None if order == ne else float((1.0 if method == "hankel" else 2.0)
                                           * hsv[order:].sum())
    inputs = [f"{g}.vs" for g in split.internal_generators]
    outputs = [f"{g}.omega" for g in split.internal_generators]
    full = _rebuild(blk, Ae, Be, Ce, De, inputs, outputs, case.name)
    red = _rebuild(blk, Ar, Br, Cr, Dr, inputs, outputs, case.name + "-reduced")
    # frequency-response error over 0.1–10 Hz
    err = 0.0
    for f in np.logspace(-1, 1, n_freq):
        s = 2j * np.pi * f
        G = full.C @ np.linalg.solve(s * np.eye(full.A.shape[0]) - full.A, full.B)
        Gr = red.C @ np.linalg.solve(s * np.eye(red.A.shape[0]) - red.A, red.B)
        err = max(err, float(np.linalg.norm(G - Gr, 2) / max(np.linalg.norm(G, 2), 1e-300)))
    lam_f, f_f, z_f = _em_modes(full)
    lam_r, f_r, z_r = _em_modes(red)
    kept, lost = [], []
    for lam, f, z in zip(lam_f, f_f, z_f):
        j = int(np.argmin(np.abs(lam_r - lam))) if lam_r.size else -1
        rec = {"f_hz": float(f), "zeta": float(z)}
        if j >= 0 and abs(f_r[j] - f) <= 0.02 * f:
            rec.update(f_hz_reduced=float(f_r[j]), zeta_reduced=float(z_r[j]))
            kept.append(rec)
        else:
            lost.append(rec)
    ia_full, ia_red = _interarea_pair(case, pf, red)
    return ReductionResult(full=full, reduced=red, order_full=ne, order_reduced=order,
                           hsv=hsv, error_bound=bound, max_rel_fr_error=err,
                           interarea_f_hz_full=ia_full, interarea_f_hz_reduced=ia_red,
                           modes_kept=kept, modes_lost=lost, method=method, routine=routine,
                           split=split)


def _interarea_pair(case: Case, pf: PowerFlowResult, red: LinearModel
                    ) -> tuple[float, float]:
    """The inter-area mode of the full model (classified by the coherent groups of its
    speed mode shape) and the reduced model's eigenvalue nearest to it."""
    from pssynth.powersys.modal import modal_analysis

    from pssynth.powersys.linearize import linearize

    m = modal_analysis(linearize(case, pf),
                       areas={g.name: case.bus(g.bus).area for g in case.generators})
    i = m.interarea()
    if i is None:
        return float("nan"), float("nan")
    lam = m.eigenvalues[i]
    lr = np.linalg.eigvals(red.A)
    j = int(np.argmin(np.abs(lr - lam)))
    return float(m.f_hz[i]), float(abs(lr[j].imag) / (2 * np.pi))
