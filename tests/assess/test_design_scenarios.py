"""The one design-scenario pattern of the design layer (:mod:`pssynth.assess.design_scenarios`)."""

from __future__ import annotations

import numpy as np
import pytest

from pssynth import cases
from pssynth.assess.design_scenarios import DesignScenarios


@pytest.fixture(scope="module")
def two_area():
    return cases.load("two-area")


def test_base_alone_keeps_the_single_point_form(two_area):
    sc = DesignScenarios.resolve(two_area, None)
    assert not sc.multi and sc.labels == ["base"] and sc.points is None
    (c, pf), = sc.sites()
    assert c is two_area and pf.converged
    assert sc.envelope({}) == {}, "the single-point form has no envelope entries"


def test_base_alone_as_design_points_when_asked(two_area):
    sc = DesignScenarios.resolve(two_area, "base", base_alone=True)
    assert sc.multi and sc.labels == ["base"]


def test_one_plant_per_scenario_in_label_order(two_area):
    sc = DesignScenarios.resolve(two_area, "base,share=0.25/tie-out")
    assert sc.multi and len(sc.labels) == 2 and sc.labels[0] == "base"
    seen = sc.plants(lambda c, pf: (c.name, float(np.max(pf.va_rad) - np.min(pf.va_rad))))
    assert len(seen) == 2
    # the stressed point (other load split, a tie circuit out) has a wider angle spread
    assert seen[1][1] != pytest.approx(seen[0][1], rel=1e-3)


def test_envelope_checks_every_point_open_loop_too(two_area):
    sc = DesignScenarios.resolve(two_area, "base,share=0.25")
    env = sc.envelope(None)         # no controllers: the open loop at every point
    assert env["scenarios"] == sc.labels
    assert set(env["per_scenario"]) == set(sc.labels)
    assert env["worst_min_damping"] == pytest.approx(env["open_loop_worst_min_damping"])
    assert env["worst_min_damping"] == min(c["min_damping"]
                                           for c in env["per_scenario"].values())
