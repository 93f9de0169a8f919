"""Loss of synchronism and the critical clearing time on the two-area case (fault at bus 6)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pssynth import cases
from pssynth.errors import CaseDataError, OptionError
from pssynth.powersys import Fault, simulate, solve_power_flow
from pssynth.powersys.stability import critical_clearing_time
from pssynth.powersys.trajectory import synchronism


@pytest.fixture(scope="module")
def two_area():
    c = cases.load("two-area")
    return c, solve_power_flow(c)


def _run(two_area, dur, t_end):
    c, pf = two_area
    return simulate(c, pf, events=[Fault(bus=6, t_on_s=1.0, duration_s=dur)], t_end_s=t_end)


def test_150ms_fault_stays_in_synchronism(two_area):
    tr = _run(two_area, 0.15, 30.0)
    s = tr.stats["synchronism"]
    assert not tr.lost_synchronism and not s["lost"] and s["t_loss_s"] is None
    assert 5.0 < s["max_coi_deviation_deg"] < 60.0 and s["pole_slips"] == 0


def test_800ms_fault_loses_synchronism_with_pole_slips(two_area):
    tr = _run(two_area, 0.8, 10.0)
    s = tr.stats["synchronism"]
    assert tr.lost_synchronism and s["lost"]
    assert 1.8 < s["t_loss_s"] < 5.0           # after the clearing at 1.8 s
    assert s["max_coi_deviation_deg"] > 180.0 and s["pole_slips"] >= 1
    assert "centre of inertia" in s["reason"]
    # the truth behind it: G1 (area 1) and G3 (area 2) turn against each other by > 360°
    d13 = np.degrees(np.asarray(tr["G1.delta"]) - np.asarray(tr["G3.delta"]))
    assert np.ptp(d13) > 360.0


def test_cct_at_bus_6_lies_between_450_and_500_ms(two_area):
    c, pf = two_area
    r = critical_clearing_time(c, 6, pf=pf, post_clear_s=4.0, tol_s=0.005)
    assert 0.45 <= r.stable_s < r.unstable_s <= 0.5
    assert r.unstable_s - r.stable_s <= 0.005
    assert r.stable_s <= r.cct_s <= r.unstable_s
    assert len(r.runs) <= 14
    # checked by longer simulations: the bracket's ends hold over 10 s
    assert not _run(two_area, r.stable_s, 10.0).lost_synchronism
    assert _run(two_area, r.unstable_s, 10.0).lost_synchronism


def test_cct_refuses_bad_input(two_area):
    c, pf = two_area
    with pytest.raises(CaseDataError, match="unknown bus 99"):
        critical_clearing_time(c, 99, pf=pf)
    with pytest.raises(OptionError, match="tol_s"):
        critical_clearing_time(c, 6, pf=pf, tol_s=-1)
    with pytest.raises(OptionError, match="min_s < max_s"):
        critical_clearing_time(c, 6, pf=pf, min_s=0.5, max_s=0.1)


def test_sync_limit_must_be_positive(two_area):
    c, pf = two_area
    with pytest.raises(OptionError, match="sync limit"):
        simulate(c, pf, events=[Fault(6, 1.0, 0.1)], t_end_s=2.0, sync_limit_deg=0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=2, max_size=5),
       st.floats(-0.2, 0.2), st.floats(1.0, 300.0))
def test_synchronism_of_rigid_motion_and_of_a_slip(angles, drift, limit):
    """Machines that move together (any common drift) stay in synchronism; one that turns
    by more than 360° against the others has slipped a pole."""
    t = np.linspace(0.0, 10.0, 201)
    d0 = np.array(angles)
    common = {f"G{k}": a + drift * t for k, a in enumerate(d0)}
    m = {g: 1.0 + k for k, g in enumerate(common)}
    s = synchronism(t, common, m, limit_deg=max(limit, np.degrees(np.ptp(d0)) + 1.0))
    assert not s["lost"] and s["max_pair_change_deg"] < 1e-9
    slip = dict(common, G0=common["G0"] + np.radians(400.0) * t / 10.0)
    s = synchronism(t, slip, m, limit_deg=1e9)
    assert s["lost"] and s["pole_slips"] == 1 and "pole slip" in s["reason"]
