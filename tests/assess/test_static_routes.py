"""Algorithm I's routes on the power side (``designs._static_single``) on small plants,
and the ieee68 design itself (slow).

Truths checked: a plant whose stations pass the local check takes the dissertation's
route (U = C_D', gain bounds kept); a station unstable on its own is designed through
the fallbacks, the last one (U_i = Q_i C_i' from local gains) certifying when the
per-station coordinates fail, confirmed by the closed-loop eigenvalues; a station no
static gain stabilises ends in one line naming it and the failed condition.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from pssynth.assess import designs
from pssynth.errors import InfeasibleError, SynthesisInputError
from pssynth.synthesis.algorithms import algorithm1_static as static_of
from pssynth.synthesis.plant import InterconnectedPlant


def _dp(A11, C1):
    A = np.array([[0.1, 1.0, 0.05, 0.0], [-1.0, 0.1, 0.0, 0.0],
                  [0.0, 0.05, -1.0, 0.5], [0.05, 0.0, 0.0, -2.0]])
    A[:2, :2] = A11
    B = np.zeros((4, 2))
    B[1, 0] = B[3, 1] = 1.0
    C = np.zeros((2, 4))
    C[0, :2] = C1
    C[1, 2] = 1.0
    p = InterconnectedPlant(A=A, B=B, C=C, partition=((2, 1, 1), (2, 1, 1)),
                            subsystem_names=("G1", "G2"))
    return SimpleNamespace(plant=p, generators=("G1", "G2"))


def _run(dp, gain_bounds=(4.0, 5.0)):
    return designs._static_single("test", dp, gain_bounds=gain_bounds, xi_min=None,
                                  alpha=0.0, solver=None)


def test_locally_feasible_plant_keeps_the_dissertation_route():
    dp = _dp([[-0.1, 1.0], [-1.0, -0.1]], [0.0, 1.0])
    res, coords, gb = _run(dp)
    assert res.certified and gb == (4.0, 5.0) and coords.endswith("U = C_D'")


def test_unstable_station_falls_back_to_local_lyapunov_U(monkeypatch):
    dp = _dp([[0.1, 1.0], [-1.0, 0.1]], [0.0, 1.0])

    def fail(_plant):
        raise InfeasibleError("forced failure of the local coordinates")
    monkeypatch.setattr(static_of, "local_coordinates", fail)
    res, coords, gb = _run(dp)
    assert res.certified and gb is None
    assert "Q_i C_i'" in coords and "G1 (best certified decay rate" in coords
    p = dp.plant
    lam = np.linalg.eigvals(p.A + p.B @ np.asarray(res.F) @ p.C)
    assert np.max(lam.real) < 0


def test_unstabilisable_station_is_one_line_naming_it():
    dp = _dp([[0.0, 1.0], [0.01, 0.0]], [1.0, 0.0])
    with pytest.raises(SynthesisInputError) as ei:
        _run(dp)
    msg = str(ei.value)
    assert "\n" not in msg and ei.value.field == "plant"
    assert "local LMI (5.19) of G1" in msg and "no static gain" in msg


@pytest.mark.slow
def test_ieee68_static_design_raises_the_least_damping_by_two_points():
    from pssynth import cases

    d = designs.design_static(cases.load("ieee68"))
    c = d.certificate
    assert c["certified"] and c["full_model_check"]["stable"]
    assert c["damping_rise"] >= 0.02
    assert "Q_i C_i'" in d.settings["coordinates"]


def test_cli_refusal_is_one_line_exit_2(monkeypatch, tmp_path):
    from typer.testing import CliRunner

    from pssynth.cli import app
    dp = _dp([[0.0, 1.0], [0.01, 0.0]], [1.0, 0.0])
    routes = designs._static_single
    monkeypatch.setattr(designs, "_static_single",             # the small plant's routes
                        lambda name, _dp, **kw: routes(name, dp, **kw))
    res = CliRunner().invoke(app, ["design", "two-area", "--method", "static", "-o",
                                   str(tmp_path / "d.json")])
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "G1" in lines[0] and "no static gain" in lines[0]
