"""Algorithm I on a station that is unstable on its own (static_of.py).

Truths checked, without the LMI solver where possible: with U = C_D' the clustering
(5.15) forces C_i' to be an eigenvector of the station's Lyapunov matrix, so on the
station x1' = 0.1 x1 + x2, x2' = -x1 + 0.1 x2 + u, y = x2 (a diagonal Lyapunov matrix,
whose (1, 1) entry of A Q + Q A' is 0.2 q_1 > 0 for every gain) the local LMI is
infeasible and the best certified decay rate is -0.1 = minus the abscissa of A_1,
although u = F y with -10.1 < F < -0.2 stabilises it; U_i = Q_i C_i' from a local
stabilising gain certifies the plant, confirmed by the closed-loop eigenvalues; a
station no static gain stabilises gives a one-line error naming it.
"""

import numpy as np
import pytest

from pssynth.errors import SynthesisInputError
from pssynth.synthesis.plant import InterconnectedPlant
from pssynth.synthesis.algorithms.algorithm1_static import (local_decay_bound, local_feasible,
                                         require_local_stabilisable,
                                         static_output_feedback)


def _plant(unstabilisable=False):
    A = np.array([[0.1, 1.0, 0.05, 0.0], [-1.0, 0.1, 0.0, 0.0],
                  [0.0, 0.05, -1.0, 0.5], [0.05, 0.0, 0.0, -2.0]])
    B = np.zeros((4, 2))
    B[1, 0] = B[3, 1] = 1.0
    C = np.zeros((2, 4))
    C[0, 1] = C[1, 2] = 1.0
    if unstabilisable:
        # x1'' = 0.01 x1 + u with y = x1: s^2 - 0.01 - F is never Hurwitz
        A[:2, :2] = [[0.0, 1.0], [0.01, 0.0]]
        C[0] = 0.0
        C[0, 0] = 1.0
    return InterconnectedPlant(A=A, B=B, C=C, partition=((2, 1, 1), (2, 1, 1)),
                               subsystem_names=("G1", "G2"))


def test_U_C_prime_cannot_certify_the_locally_unstable_station():
    p = _plant()
    assert np.max(np.linalg.eigvals(p.block(0)[0]).real) == pytest.approx(0.1)
    assert local_feasible(p) == [False, True]
    a = local_decay_bound(p)
    assert a[0] == pytest.approx(-0.1, abs=2e-3)      # minus the abscissa of A_1
    assert a[1] > 0.5
    r = static_output_feedback(p, raise_on_failure=False)
    assert not r.success and "structure" in r.message


def test_local_lyapunov_U_certifies_and_the_eigenvalues_confirm():
    p = _plant()
    r = static_output_feedback(p, U="local")
    assert r.certified and r.success
    F = np.asarray(r.F)
    assert F[0, 1] == 0 and F[1, 0] == 0                       # decentralized
    assert -10.1 < F[0, 0] < -0.2                              # station 1 stabilised
    lam = np.linalg.eigvals(p.A + p.B @ F @ p.C)
    assert np.max(lam.real) < -0.1
    A1, B1, C1 = p.block(0)
    assert np.max(np.linalg.eigvals(A1 + B1 * F[0, 0] @ C1).real) < 0


def test_unstabilisable_station_is_a_one_line_error_naming_it():
    p = _plant(unstabilisable=True)
    with pytest.raises(SynthesisInputError) as ei:
        require_local_stabilisable(p)
    msg = str(ei.value)
    assert "\n" not in msg and "G1" in msg and "G2" not in msg
    assert "static gain" in msg and ei.value.field == "plant"
    F = require_local_stabilisable(_plant())
    assert F[0][1] < 0 and F[1][1] < 0


def test_schur_form_agrees_with_the_full_matrix_and_survives_huge_gamma():
    from pssynth.synthesis.algorithms._decentral import compress_rows
    from pssynth.synthesis.algorithms.algorithm1_static import (_certify, _pattern, closed_loop_lmi,
                                             lyapunov_point, schur_lmi_value)
    p = _plant()
    F = np.diag([-2.0, 0.0])
    Qs, gam = lyapunov_point(p, F)
    Acl = p.A_D + p.B @ F @ p.C
    Q = np.block([[Qs[0], np.zeros((2, 2))], [np.zeros((2, 2)), Qs[1]]])
    Hc = [compress_rows(np.asarray(h)) for h in p.H_list()]
    s = schur_lmi_value(Acl, Q, Hc, gam)
    full = -np.max(np.linalg.eigvalsh(closed_loop_lmi(Acl, Q, Hc, gam)))
    assert s >= 0.5 - 1e-9 and full > 0                   # Psi = -I, coupling <= I/2
    assert schur_lmi_value(Acl, Q, Hc, [1e-6 * g for g in gam]) < 0
    # the same point with H scaled by 1e9: gamma ~ 1e18, the Schur form is unchanged
    big = InterconnectedPlant(A=p.A, B=p.B, C=p.C, partition=p.partition,
                              H=[1e9 * h for h in p.H_list()])
    Qb, gb = lyapunov_point(big, F)
    assert min(gb) > 1e16
    cert, xi, by = _certify(big, Qb, F, gb, alpha=0.0, xi_min=None, gain_bounds=None,
                            margin=1e-6, pattern=_pattern(big, None))
    assert cert.certified and by == "lyapunov"         # xi_i scale with 1 / 1e9 too
    e = cert.lmi_min_eigs
    assert e["lmi_5_19 (-max eig)"] < 1e-7 < e["lmi_5_19 Schur complement (-max eig)"]
    assert lyapunov_point(p, np.diag([1.0, 0.0])) is None   # local loop 1 unstable
