"""The linear model predicts the nonlinear free response after a small disturbance.

A mild shunt fault (1 pu reactance on the system base, 0.1 s) pushes the state a little
away from the equilibrium; from the state at clearing, the nonlinear DAE and the linear
model x' = A x (same states, absolute angles) must agree within 1 % of the swing over
10 s. This checks A = fx − fy gy⁻¹ gx against the simulator independently of both.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from pssynth import cases
from pssynth.powersys import Fault, linearize, simulate, solve_power_flow


@pytest.mark.parametrize("name,x_fault", [("two-area", 1.0), ("two-area-weak", 20.0),
                                          ("kundur", 5.0)])
def test_free_response_after_small_fault_matches_linear_model(name, x_fault):
    """The fault reactance is chosen per case so that no limit is reached (the
    two-area-weak regulator, KA = 1000, saturates for a voltage dip of 2 mV)."""
    c = cases.load(name)
    pf = solve_power_flow(c)
    lin = linearize(c, pf)
    t_on, dur = 0.5, 0.1
    tr = simulate(c, pf, events=[Fault(bus=6, t_on_s=t_on, duration_s=dur, z_pu=1j * x_fault)],
                  t_end_s=t_on + dur + 10.0, step_s=0.002)
    names = list(tr.state_names)
    for g in c.generators:
        if g.exciter.model == "dc1a":
            vr = tr[f"{g.name}.exc.vr"]
            assert np.max(np.abs(vr)) < 0.999 * g.exciter.values["vr_max_pu"]
    assert names == list(lin.state_names)
    X = np.asarray(tr.x)
    x0 = X[0]
    t = np.asarray(tr.t_s)
    # the last sample at the clearing time is the post-event state
    k0 = int(np.flatnonzero(np.isclose(t, t_on + dur))[-1])
    dx0 = X[k0] - x0
    A = np.asarray(lin.A)
    ts = t[k0:] - t[k0]
    step = ts[1] - ts[0]
    Phi = expm(A * 0.05)
    samples = np.arange(0, len(ts), int(round(0.05 / step)))
    pred = [dx0]
    for _ in samples[1:]:
        pred.append(Phi @ pred[-1])
    pred = np.array(pred)
    for g in [x.name for x in c.generators]:
        j = names.index(f"{g}.omega")
        actual = X[k0 + samples, j] - x0[j]
        swing = np.max(np.abs(actual))
        assert swing > 1e-5  # the disturbance did something
        assert np.max(np.abs(actual - pred[:, j])) <= 0.01 * swing, g


@pytest.mark.parametrize("name,inp", [("two-area", "G2.vs"), ("kundur", "G3.vs"),
                                      ("two-area", "G1.dtm")])
def test_small_input_step_matches_linear_model(name, inp):
    """A small step in a PSS input (VS of one machine; and a torque step): the speeds
    and Pg of every machine from the nonlinear simulation and from the linear model
    (B column of that input) agree within 1 % of the response over 10 s."""
    from scipy.signal import StateSpace, lsim

    from pssynth.powersys import InputStep

    c = cases.load(name)
    pf = solve_power_flow(c)
    gens = [g.name for g in c.generators]
    outs = [f"{g}.omega" for g in gens] + [f"{g}.Pg" for g in gens]
    lin = linearize(c, pf, inputs=[inp], outputs=outs)
    amp = 1e-3
    tr = simulate(c, pf, events=[InputStep(name=inp, t_s=0.0, value=amp)], t_end_s=10.0,
                  step_s=0.002)
    t = np.linspace(0.0, 10.0, 1001)
    _, y_lin, _ = lsim(StateSpace(lin.A, lin.B, lin.C, lin.D), amp * np.ones_like(t), t)
    for k, o in enumerate(outs):
        y_nl = np.interp(t, tr.t_s, tr.delta_of(o))
        scale = np.max(np.abs(y_lin[:, k]))
        assert scale > 0
        assert np.max(np.abs(y_nl - y_lin[:, k])) <= 0.01 * scale, o


def test_input_step_bad_input():
    from pssynth.errors import CaseDataError
    from pssynth.powersys import InputStep

    c = cases.load("two-area")
    pf = solve_power_flow(c)
    with pytest.raises(CaseDataError, match="InputStep.name"):
        simulate(c, pf, events=[InputStep(name="G9.vs", t_s=0.0, value=0.01)], t_end_s=0.1)
    with pytest.raises(CaseDataError, match="InputStep.value"):
        InputStep(name="G1.vs", t_s=0.0, value=float("nan"))


def test_statespace_round_trip_keeps_the_names():
    from pssynth.powersys.linearize import LinearModel

    c = cases.load("two-area")
    lin = linearize(c, solve_power_flow(c), inputs=["pss", "dtm"], outputs=["speed", "Pg"],
                    angle_reference="G1")
    back = LinearModel.from_statespace(lin.to_statespace(), angle_reference="G1")
    assert back.state_names == lin.state_names and "G2.exc.vr" in back.state_names
    assert back.input_names == lin.input_names and back.output_names == lin.output_names
    assert dict(back.partition) == dict(lin.partition)
    for m in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(getattr(back, m), getattr(lin, m))
