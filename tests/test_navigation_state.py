"""Goal navigation across the engine's state changes: replanning that finds no way,
reset after replanning, checkpoints taken after a replan, and path events (which may
not touch goal paths). Each expectation is an identity: a reset run equals a fresh
one, a restored run equals the uninterrupted one."""

from __future__ import annotations

import numpy as np
import pytest

import robosquad as rs
from robosquad.engine import Engine
from robosquad.examples import example_path
from robosquad.scenario import ScenarioError
from tests.helpers import restored_engine

FIELD = example_path("goal_grid6_field")


def unknown_field(steps: int = 700) -> rs.Scenario:
    """The field of 30 polygons, none known at the start: the leader learns each one
    when it comes within sight and replans around it."""
    sc = rs.load_scenario(FIELD)
    return rs.with_overrides(sc, {"robots.0.path.known": "none", "simulation.steps": steps})


def _blocks(eng: Engine) -> int:
    return sum(len(b) for b in eng.model.nav.blocks)


def test_replans_happen_and_the_run_goes_on():
    eng = Engine(unknown_field(), seeds=[1])
    before = _blocks(eng)
    eng.run(700, record=False)  # used to stop with a PlanningError mid-run
    assert _blocks(eng) > before  # it did replan
    assert np.isfinite(eng.state.pose).all()


def test_reset_undoes_the_replanning():
    sc = unknown_field()
    fresh = Engine(sc, seeds=[1])
    fresh.run(400, record=False)
    again = Engine(sc, seeds=[1])
    again.run(400, record=False)
    assert _blocks(again) > _blocks(Engine(sc, seeds=[1]))  # it replanned
    again.reset()
    again.run(400, record=False)
    assert np.array_equal(again.state.pose, fresh.state.pose)


def test_a_checkpoint_after_a_replan_continues_bit_for_bit(tmp_path):
    sc = unknown_field()
    whole = Engine(sc, seeds=[2])
    whole.run(300, record=False)
    assert _blocks(whole) > _blocks(Engine(sc, seeds=[2]))
    other = restored_engine(sc, [2], whole.checkpoint(), tmp_path)
    whole.run(300, record=False)
    other.run(300, record=False)
    assert np.array_equal(other.state.pose, whole.state.pose)


def test_path_events_may_not_touch_goal_paths():
    with pytest.raises(ScenarioError, match="cannot replace a goal path"):
        rs.load_scenario(rs.with_overrides(rs.load_scenario(FIELD), {}).model_dump(
            mode="json", exclude_none=True) | {"events": [
                {"at": 5, "path": {"robot": 0, "path": {
                    "mode": "speed-time", "segments": [{"speed": 0.2, "duration": 5}]}}}]})
    sim = rs.Simulation(FIELD)
    with pytest.raises(ValueError, match="goal path"):
        sim.apply({"path": {"robot": 0, "path": {
            "mode": "speed-time", "segments": [{"speed": 0.2, "duration": 5}]}}})
    sim.step(3)  # the refused event left the simulation usable


@pytest.mark.slow
def test_exploring_the_field_at_the_default_sight_reaches_the_goal_about_as_soon():
    """``goal_grid6_explore``: knowing none of the 30 polygons, its robots seeing 1 m
    (the obstacle sensor's range, the default sight), the leader reaches its goal within
    1.6 x the time it takes knowing them all (measured 1.05 x), nobody collides,
    no follower loses sight of its leaders for long (no formation loss), and the group
    comes to rest at the goal in formation."""
    from robosquad.metrics import formation_lost
    from robosquad.metrics.formation import instantaneous_errors
    from robosquad.scenario.formation import formation_slots

    def reached(sc):
        rec = Engine(sc).run()
        d = np.hypot(*(rec.pose[:, 0, 0, :2] - (40, 0)).T)
        hit = np.flatnonzero(d < sc.controller.goal.tolerance)
        assert hit.size
        return rec, hit[0] * sc.simulation.dt

    explore = rs.load_scenario(example_path("goal_grid6_explore"))
    known = rs.with_overrides(explore, {"robots.0.path.known": "all"})
    rec, t_explore = reached(explore)
    _, t_known = reached(known)
    assert t_explore <= 1.6 * t_known
    assert rec.collisions_obstacle.sum() == 0 and rec.collisions_robot.sum() == 0
    followers = np.array([bool(r.follow) for r in explore.robots])
    assert formation_lost(rec.sees_leader[:, 0], followers, explore.simulation.dt,
                          explore.metrics.lost_after) is None
    assert instantaneous_errors(rec.pose[:, 0], formation_slots(explore))[-1].mean() <= 0.05
