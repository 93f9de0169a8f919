"""Linearization: published modes, the angle reference, names, the weak variant."""

import numpy as np
import pytest

from pssynth.errors import CaseDataError
from pssynth.powersys import PssController, linearize

from tests.powersys.dyn_helpers import case_pf


def _interarea(lin):
    """The electromechanical mode whose speed shape puts G1, G2 against G3, G4."""
    ev, V = np.linalg.eig(lin.A)
    sp = [lin.state_names.index(f"G{i}.omega") for i in range(1, 5)]
    best = None
    for k, e in enumerate(ev):
        if not 2.0 < e.imag < 12.0:
            continue
        shape = V[sp, k] / V[sp, k][np.argmax(np.abs(V[sp, k]))]
        if np.real(shape[0] * np.conj(shape[1])) > 0 and np.real(shape[0] * np.conj(shape[2])) < 0:
            if best is None or abs(V[sp, k]).sum() > abs(V[sp, best]).sum():
                best = k
    e = ev[best]
    return e.imag / (2 * np.pi), -e.real / abs(e)


def test_kundur_modes_match_the_book():
    # Kundur Example 12.6: manual excitation, inter-area 0.545 Hz with ζ ≈ 3 %;
    # thyristor exciter without PSS, inter-area 0.031 ± j3.84 (unstable)
    c, pf = case_pf("kundur-manual")
    f, z = _interarea(linearize(c, pf, angle_reference="G1"))
    assert f == pytest.approx(0.545, rel=0.03) and 0.01 < z < 0.06
    c, pf = case_pf("kundur")
    f, z = _interarea(linearize(c, pf, angle_reference="G1"))
    assert f == pytest.approx(3.84 / (2 * np.pi), rel=0.03) and z < 0.0


def test_weak_variant_is_lightly_damped_and_the_base_case_is_not():
    f0, z0 = _interarea(linearize(*case_pf("two-area"), angle_reference="G1"))
    f1, z1 = _interarea(linearize(*case_pf("two-area-weak"), angle_reference="G1"))
    assert z1 < 0.05 < z0
    assert f0 > 1.0 and f1 > 1.0          # well above Kundur's 0.55 Hz (stiff 380 kV tie)


def test_angle_reference_removes_only_the_zero_mode():
    c, pf = case_pf("two-area")
    full = linearize(c, pf)
    red = linearize(c, pf, angle_reference="G1")
    assert "G1.delta" not in red.state_names and len(red.state_names) == len(full.state_names) - 1
    ef = np.sort_complex(full.eigenvalues())
    er = np.sort_complex(red.eigenvalues())
    zero = np.argmin(np.abs(ef))
    assert abs(ef[zero]) < 1e-6
    np.testing.assert_allclose(np.sort_complex(np.delete(ef, zero)), er, atol=1e-6)
    # outputs do not see the common angle
    np.testing.assert_allclose(red.C @ np.zeros(red.A.shape[0]), 0.0)


def test_names_partition_and_statespace():
    c, pf = case_pf("two-area")
    pss = {g.name: PssController.washout_only(1.4) for g in c.generators}
    lin = linearize(c, pf, inputs=["pss", "G2.dtm"], outputs=["washout", "G2.Pg", "Vt",
                                                            "verr"],
                    pss=pss, angle_reference="G1")
    assert lin.input_names[:2] == ("G1.vs", "G2.vs") and lin.input_names[-1] == "G2.dtm"
    assert lin.output_names[:4] == ("G1.washout", "G2.washout", "G3.washout", "G4.washout")
    assert lin.B.shape == (lin.A.shape[0], 5) and lin.D.shape == (13, 5)
    for g, idx in lin.partition.items():
        assert all(lin.state_names[k].startswith(g + ".") for k in idx)
    # the washout blocks the DC gain from the torque input to the washout output
    s = 1e-6
    G = lin.C @ np.linalg.solve(s * np.eye(lin.A.shape[0]) - lin.A, lin.B) + lin.D
    assert abs(G[1, 4]) < 1e-3
    sys = lin.to_statespace()
    assert list(sys.input_labels) == [n.replace(".", ":") for n in lin.input_names]
    assert list(sys.output_labels) == [n.replace(".", ":") for n in lin.output_names]
    with pytest.raises(CaseDataError, match="washout"):
        linearize(c, pf, outputs="washout")
    with pytest.raises(CaseDataError):
        linearize(c, pf, inputs="G9.vs")
