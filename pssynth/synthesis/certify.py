"""Independent a-posteriori checks of a design, computed without the LMI solver.

A design is a report: the certificate says whether the closed loop is stable, what its
damping is, whether ||T_zw||_inf and ||T_zw||_2 are below the claimed bounds, which
interconnection bounds xi_i it achieves, and whether each LMI evaluated in numpy at the
returned point is definite by the required margin. A failed check makes the design
NOT certified, with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from pssynth.errors import SynthesisInputError
from pssynth.synthesis.lmi import NamedLMI
from pssynth.synthesis.norms import (h2_norm, hinf_norm, least_damping,
                                     spectral_abscissa)
from pssynth.options import with_overrides
from pssynth.synthesis.plant import (GeneralizedPlant, InterconnectedPlant,
                                     require_continuous)
from pssynth.synthesis.results import (Certificate, DecentralizedController,
                                       StateSpaceController)

__all__ = ["as_controller", "closed_loop", "state_feedback_plant",
           "interconnected_closed_loop", "achieved_xi", "certify", "Claims",
           "lmi_check_values"]


def as_controller(controller) -> StateSpaceController:
    """Coerce a controller (StateSpaceController, DecentralizedController,
    ``control.StateSpace``, or a static gain matrix) to a StateSpaceController."""
    if isinstance(controller, StateSpaceController):
        return controller
    if isinstance(controller, DecentralizedController):
        return controller.to_full()
    if hasattr(controller, "A") and hasattr(controller, "D"):
        return StateSpaceController(np.asarray(controller.A), np.asarray(controller.B),
                                    np.asarray(controller.C), np.asarray(controller.D))
    K = np.atleast_2d(np.asarray(controller, dtype=float))
    return StateSpaceController.static(K)


def state_feedback_plant(g: GeneralizedPlant) -> GeneralizedPlant:
    """The plant with y = x (C2 = I, D21 = 0, D22 = 0), for state-feedback gains."""
    n = g.n
    return g.with_matrices(C2=np.eye(n), D21=np.zeros((n, g.nw)),
                           D22=np.zeros((n, g.nu)), y_names=g.state_names,
                           partition=None)


def _sized_controller(controller, n_in: int, n_out: int, in_what: str = "",
                      out_what: str = ""):
    """``controller`` as a state-space controller, checked to have ``n_in`` inputs and
    ``n_out`` outputs."""
    K = as_controller(controller)
    if K.n_inputs != n_in or K.n_outputs != n_out:
        raise SynthesisInputError(
            f"controller: expected {n_in} inputs{in_what} and {n_out} outputs{out_what}, "
            f"got {K.n_inputs} and {K.n_outputs}", field="controller",
            expected=(n_out, n_in), got=(K.n_outputs, K.n_inputs))
    return K


def closed_loop(g: GeneralizedPlant, controller, *, as_statespace: bool = False):
    """Lower LFT F_l(P, K) of the generalized plant with a (dynamic) controller.

    With the controller x_c' = A_k x_c + B_k y, u = C_k x_c + D_k y, and a general D22,
    the loop is well posed iff R = I - D_k D22 is invertible; then
    u = R^-1 (D_k C2 x + C_k x_c + D_k D21 w) and y = S^-1 (C2 x + D22 C_k x_c + D21 w)
    with S = I - D22 D_k (eqs. 4.20-4.21 for D22 = 0).

    Parameters
    ----------
    g : GeneralizedPlant
    controller : StateSpaceController, DecentralizedController, StateSpace or matrix
    as_statespace : bool
        Return a ``control.StateSpace`` instead of a tuple.

    Returns
    -------
    (A_cl, B_cl, C_cl, D_cl) : tuple of arrays (closed-loop state [x; x_c], w -> z)

    Raises
    ------
    SynthesisInputError
        Wrong controller sizes, or an ill-posed loop (I - D_k D22 singular).
    """
    K = _sized_controller(controller, g.ny, g.nu, " (y)", " (u)")
    Ak, Bk, Ck, Dk = K.A, K.B, K.C, K.D
    R = np.eye(g.nu) - Dk @ g.D22
    S = np.eye(g.ny) - g.D22 @ Dk
    if np.linalg.cond(R) > 1e12:
        raise SynthesisInputError(
            "controller: the loop is ill posed, I - D_k D22 is singular; change D_k or "
            "remove the direct feedthrough D22", field="controller.D",
            expected="I - Dk D22 invertible", got="singular")
    Ri, Si = np.linalg.inv(R), np.linalg.inv(S)
    # u = Fu_x x + Fu_c xc + Fu_w w ;  y = Fy_x x + Fy_c xc + Fy_w w
    Fu_x, Fu_c, Fu_w = Ri @ Dk @ g.C2, Ri @ Ck, Ri @ Dk @ g.D21
    Fy_x, Fy_c, Fy_w = Si @ g.C2, Si @ g.D22 @ Ck, Si @ g.D21
    A = np.block([[g.A + g.B2 @ Fu_x, g.B2 @ Fu_c], [Bk @ Fy_x, Ak + Bk @ Fy_c]])
    B = np.vstack([g.B1 + g.B2 @ Fu_w, Bk @ Fy_w])
    C = np.hstack([g.C1 + g.D12 @ Fu_x, g.D12 @ Fu_c])
    D = g.D11 + g.D12 @ Fu_w
    if as_statespace:
        import control
        return control.ss(A, B, C, D)
    return A, B, C, D


def interconnected_closed_loop(plant: InterconnectedPlant, controller, *,
                               include_M: bool = True) -> tuple[np.ndarray, np.ndarray,
                                                                np.ndarray]:
    """Closed loop of an interconnected plant with u = K(s) y.

    Returns ``(A_cl, E, Htil)``: the closed-loop state matrix on [x; x_c] (with the
    interconnection M if ``include_M``, else the decentralized part A_D only), the
    matrix E = [I; 0] by which the interconnection h enters, and Htil = [H_1; ...; H_N]
    padded with zero columns for the controller states.
    """
    K = _sized_controller(controller, plant.q, plant.m)
    A0 = plant.A if include_M else plant.A_D
    B, C = plant.B, plant.C
    nc = K.order
    A = np.block([[A0 + B @ K.D @ C, B @ K.C], [K.B @ C, K.A]])
    E = np.vstack([np.eye(plant.n), np.zeros((nc, plant.n))])
    H = np.vstack(plant.H_list())
    Ht = np.hstack([H, np.zeros((H.shape[0], nc))])
    return A, E, Ht


def achieved_xi(plant: InterconnectedPlant, controller,
                direction: Sequence[float] | None = None) -> tuple[float, ...]:
    """Interconnection bounds xi_i certified for the closed loop, without an LMI.

    For h_i' h_i <= xi_i^2 x' H_i' H_i x (eq. 5.2) one has ||h|| <= ||Xi H x|| with
    Xi = bd(xi_i I), so the decentralized closed loop x' = A_cl x + h is robustly
    (quadratically) stable iff ||Xi H (sI - A_cl)^-1||_inf < 1 - which is exactly the
    bounded-real form of the condition of Theorem 5.1. Along the given direction
    (default all ones) the largest certified scaling is rho = 1/||D H (sI - A_cl)^-1||_inf
    and the returned bounds are xi_i = rho * direction_i. A closed loop whose
    decentralized part is unstable gets xi_i = 0.
    """
    require_continuous(plant, "achieved_xi")
    A, E, Ht = interconnected_closed_loop(plant, controller, include_M=False)
    rows = [h.shape[0] for h in plant.H_list()]
    d = np.ones(plant.N) if direction is None else np.asarray(direction, dtype=float)
    if d.shape != (plant.N,) or np.any(d <= 0):
        raise SynthesisInputError(
            f"direction: expected {plant.N} positive numbers, got {direction!r}",
            field="direction", expected=plant.N, got=direction)
    scale = np.repeat(d, rows)
    if spectral_abscissa(A) >= 0:
        return tuple(0.0 for _ in range(plant.N))
    nrm = hinf_norm((A, E, scale[:, None] * Ht, np.zeros((Ht.shape[0], plant.n))))
    rho = float("inf") if nrm == 0 else 1.0 / nrm
    return tuple(float(rho * di) for di in d)


def lmi_check_values(lmis: Sequence[NamedLMI] | Mapping[str, Any]) -> dict[str, tuple]:
    """Evaluate LMIs at the current point: name -> (signed extreme eig, margin)."""
    out = {}
    if isinstance(lmis, Mapping):
        for name, (M, sense, margin) in lmis.items():
            M = np.asarray(M, dtype=float)
            ev = np.linalg.eigvalsh((M + M.T) / 2)
            out[name] = (float(ev[0]) if sense > 0 else float(-ev[-1]), float(margin))
        return out
    for L in lmis:
        out[L.name] = (L.check(), L.margin)
    return out


@dataclass(frozen=True)
class Claims:
    """What a design claims, for :func:`certify` to check; every field can also be given
    to it by name.

    Parameters
    ----------
    gamma_hinf, gamma_h2 : float, optional
        Claimed bounds; the certificate fails if ||T_zw|| exceeds them by more than
        ``rtol`` (relative).
    lmis : sequence of NamedLMI, or mapping name -> (matrix, sense, margin)
        LMIs to re-evaluate in numpy at the returned point; each must be definite with
        at least ``lmi_accept * margin`` (the solver meets ``<< -margin*I`` only to
        within its feasibility tolerance, ~1e-9, so half the margin is demanded).
    margin : float
        Reported margin.
    alpha : float
        Required degree of stability: spectral abscissa must be < -alpha (+ rtol).
    rtol : float
        Relative tolerance of every comparison.
    lmi_accept : float
        Fraction of each LMI's margin demanded at the returned point.
    plant : InterconnectedPlant, optional
        For eigenvalues of the full interconnected loop and achieved xi_i (eq. 5.2).
    xi_claimed : sequence of float, optional
        Bounds claimed by the synthesis; must be <= achieved (to ``rtol``).
    xi_required : float, optional
        If given, every achieved xi_i must be >= it (e.g. 1.0 for nominal stability).
    extra_details : dict, optional
        Copied into the certificate's ``details``.
    """

    gamma_hinf: float | None = None
    gamma_h2: float | None = None
    lmis: Sequence[NamedLMI] | Mapping[str, Any] = ()
    margin: float = 0.0
    alpha: float = 0.0
    rtol: float = 1e-6
    lmi_accept: float = 0.5
    plant: InterconnectedPlant | None = None
    xi_claimed: Sequence[float] | None = None
    xi_required: float | None = None
    extra_details: dict | None = None


def certify(g: GeneralizedPlant | None, controller, claims: Claims | None = None,
            **overrides) -> Certificate:
    """Check a design independently of the LMI that produced it.

    Parameters
    ----------
    g : GeneralizedPlant or None
        Plant for the closed-loop norms (None: only the interconnected checks).
    controller : controller or static gain
    claims : Claims, optional
        The bounds, LMIs, degree of stability and xi the design claims; see
        :class:`Claims`.
    **overrides
        Any field of :class:`Claims` by name (``gamma_hinf=1.2``, ``lmis=...``).

    Returns
    -------
    Certificate
        Eigenvalues of the closed loop (the full interconnected one with ``plant``),
        the norms by :mod:`pssynth.synthesis.norms`, the achieved xi, and each LMI
        re-evaluated in numpy; ``certified`` when every claim holds.
    """
    c = with_overrides(Claims, claims, overrides, "certify")
    details: dict = dict(c.extra_details or {})
    K = as_controller(controller)
    plant, rtol = c.plant, c.rtol
    if plant is not None:
        require_continuous(plant, "certify")
    dt = getattr(g, "dt", None) if g is not None else None
    if dt is not None:
        return _certify_discrete(g, K, c, details)
    if g is not None:
        A, B, C, D = closed_loop(g, K)
    elif plant is not None:
        A = interconnected_closed_loop(plant, K)[0]
    else:
        raise SynthesisInputError("certify: expected a GeneralizedPlant or an "
                                  "InterconnectedPlant, got neither", field="g")
    A_full = interconnected_closed_loop(plant, K)[0] if plant is not None else A
    eigs = np.linalg.eigvals(A_full) if A_full.size else np.zeros(0, complex)
    sa = spectral_abscissa(eigs)
    zmin = least_damping(eigs)
    details["min_damping_oscillatory"] = least_damping(eigs, oscillatory_only=True)
    details["closed_loop_order"] = int(A_full.shape[0])
    reasons: list[str] = []
    if not sa < -c.alpha + rtol * max(1.0, abs(c.alpha)):
        reasons.append(f"closed loop not stable enough: spectral abscissa {sa:.6g} "
                       f">= {-c.alpha:.6g}")
    hinf, h2 = (_check_norms((A, B, C, D), c, reasons) if g is not None else (None, None))
    xi = None
    if plant is not None:
        xi = _check_xi(plant, K, c, reasons)
        details["xi_ge_1"] = bool(min(xi) >= 1.0)
    lmi_min = _check_lmis(c, reasons)
    return Certificate(certified=not reasons, reasons=tuple(reasons),
                       spectral_abscissa=sa, min_damping=float(zmin) if zmin is not None
                       else float("nan"), hinf_norm=hinf, h2_norm=h2, xi=xi,
                       lmi_min_eigs=lmi_min, margin=c.margin, details=details)


def _check_lmis(c: Claims, reasons: list) -> dict:
    """Every claimed LMI re-evaluated in numpy: {name: signed extreme eigenvalue}, a
    reason for each below ``lmi_accept`` times its margin."""
    lmi_min = {}
    for name, (v, mg) in lmi_check_values(c.lmis).items():
        lmi_min[name] = v
        if not v >= c.lmi_accept * mg:
            reasons.append(f"LMI {name!r} not definite at the returned point: signed "
                           f"extreme eigenvalue {v:.3e} < {c.lmi_accept * mg:.3e}")
    return lmi_min


def _certify_discrete(g, K, c: Claims, details: dict) -> Certificate:
    """:func:`certify` for a discrete plant: the spectral radius of the closed loop
    below 1, the norms on the unit circle; ``spectral_abscissa`` and ``min_damping``
    of the equivalent continuous eigenvalues log(z)/dt (LMIs re-evaluated as usual)."""
    if c.alpha:
        raise SynthesisInputError(f"certify: alpha is a continuous-time shift; got "
                                  f"alpha={c.alpha} for a discrete plant (dt={g.dt})",
                                  field="alpha", expected=0.0, got=c.alpha)
    cl = closed_loop(g, K)
    z = np.linalg.eigvals(cl[0]) if cl[0].size else np.zeros(0, complex)
    rho = float(np.max(np.abs(z))) if z.size else 0.0
    s = np.log(z.astype(complex)) / g.dt if z.size else z
    details.update({"spectral_radius": rho, "dt": g.dt,
                    "closed_loop_order": int(cl[0].shape[0])})
    reasons: list[str] = []
    if not rho < 1.0:
        reasons.append(f"closed loop unstable: spectral radius {rho:.6g} >= 1")
    hinf, h2 = _check_norms(cl, c, reasons, dt=g.dt)
    lmi_min = _check_lmis(c, reasons)
    zmin = least_damping(s) if z.size else None
    return Certificate(certified=not reasons, reasons=tuple(reasons),
                       spectral_abscissa=float(spectral_abscissa(s)) if z.size
                       else float("-inf"),
                       min_damping=float(zmin) if zmin is not None else float("nan"),
                       hinf_norm=hinf, h2_norm=h2, lmi_min_eigs=lmi_min, margin=c.margin,
                       details=details)


def _check_norms(cl, c: Claims, reasons: list, dt: float | None = None):
    """The claimed H-inf and H2 bounds against the independent norms of the loop
    (``dt``: on the unit circle)."""
    A = cl[0]
    hinf = h2 = None
    stable = (np.max(np.abs(np.linalg.eigvals(A))) < 1.0 if A.size else True) \
        if dt is not None else spectral_abscissa(A) < 0
    if c.gamma_hinf is not None:
        hinf = hinf_norm(cl, dt=dt) if stable else float("inf")
        if not hinf <= c.gamma_hinf * (1 + c.rtol):
            reasons.append(f"||T_zw||_inf = {hinf:.8g} exceeds the claimed gamma "
                           f"{c.gamma_hinf:.8g}")
    if c.gamma_h2 is not None:
        h2 = h2_norm(cl, dt=dt)
        if not h2 <= c.gamma_h2 * (1 + c.rtol):
            reasons.append(f"||T_zw||_2 = {h2:.8g} exceeds the claimed bound "
                           f"{c.gamma_h2:.8g}")
    return hinf, h2


def _check_xi(plant, K, c: Claims, reasons: list):
    """The achieved xi (eq. 5.2) against the claimed and the required ones."""
    xi = achieved_xi(plant, K, direction=c.xi_claimed)
    if c.xi_claimed is not None:
        # direction = claimed, so certified iff the scaling rho >= 1
        if not xi[0] >= c.xi_claimed[0] * (1 - c.rtol):
            reasons.append(f"claimed xi {tuple(round(v, 6) for v in c.xi_claimed)} "
                           f"not certified: only {tuple(round(v, 6) for v in xi)} "
                           f"along that direction")
    if c.xi_required is not None and min(xi) < c.xi_required:
        reasons.append(f"achieved xi {tuple(round(v, 6) for v in xi)} below the "
                       f"required {c.xi_required}")
    return xi
