"""The engine's two-half tick (sense, then act) is its tick: a caller that senses and
acts with the laws' own commands gets the run ``step`` gives, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from robosquad import api
from robosquad.examples import example_path


@pytest.mark.parametrize("name", ["fig10_column_prediction", "events_grid12_failure",
                                  "goal_wedge7_door"])
def test_sense_then_act_is_step(name):
    sc = api.load_scenario(example_path(name))
    a = api.BatchSimulation(sc, [3, 4])
    b = api.BatchSimulation(sc, [3, 4])
    for _ in range(60):
        a.step()
        sensed = b.sense()
        assert sensed.force.shape == (2, len(b.robot_ids), 2)
        b.act()
        np.testing.assert_array_equal(a.pose, b.pose)
        np.testing.assert_array_equal(a.velocity, b.velocity)
    assert a.steps_done == b.steps_done == 60


def test_act_drives_the_robots_with_the_force_given():
    sim = api.BatchSimulation(example_path("fig10_column_prediction"), [1])
    sensed = sim.sense()
    force = sensed.force.copy()
    force[:, 1:] = 0.0  # the followers stand still
    sim.act(force)
    np.testing.assert_array_equal(sim.velocity[0, 1:], 0.0)
    assert sim.velocity[0, 0, 0] > 0  # the leader moves off


def test_act_needs_a_sensed_tick_and_a_good_force():
    sim = api.BatchSimulation(example_path("fig10_column_prediction"), [1])
    with pytest.raises(RuntimeError, match="sense"):
        sim.act()
    sim.sense()
    with pytest.raises(ValueError, match="shape"):
        sim.act(np.zeros((1, 2, 2)))
    with pytest.raises(ValueError, match="finite|NaN"):
        sim.act(np.full((1, 3, 2), np.nan))
    with pytest.raises(ValueError, match="unknown groups"):
        sim.sense(["smell"])
