"""Goal paths: the planner, the leader reaching its goal, replanning and slowing down
(issue 11 sec. 4; docs/model.md "Goal-directed navigation")."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from robosquad.engine import Engine
from robosquad.reference import ReferenceSimulation
from robosquad.scenario import ScenarioError, load_scenario
from robosquad.scenario.navigation import PlanningError, first_plan, goal_setups, plan

ROOT = Path(__file__).resolve().parents[1]

# A maze in a box (inner y from -5 to 5): wall A (x 3..4) rises from the floor to y = 3,
# wall B (x 6..7) hangs from the ceiling to y = -3, so the way from (0, 0) to (10, 0)
# goes over A and under B.
BOX = [np.array([[-1, -6], [11, -6], [11, -5], [-1, -5]], float),
       np.array([[-1, 5], [11, 5], [11, 6], [-1, 6]], float),
       np.array([[-2, -6], [-1, -6], [-1, 6], [-2, 6]], float),
       np.array([[11, -6], [12, -6], [12, 6], [11, 6]], float)]
WALL_A = np.array([[3, -5], [4, -5], [4, 3], [3, 3]], float)
WALL_B = np.array([[6, -3], [7, -3], [7, 5], [6, 5]], float)


def _maze_length(c: float) -> float:
    """Shortest way through the maze by hand: the corners of the walls grown by c (a
    right-angled corner's mitre is the square corner, so they are exact)."""
    pts = [(0, 0), (3 - c, 3 + c), (4 + c, 3 + c), (6 - c, -3 - c), (7 + c, -3 - c), (10, 0)]
    return sum(math.dist(a, b) for a, b in zip(pts, pts[1:], strict=False))


@pytest.mark.parametrize("clearance", [0.0, 0.5])
def test_planner_finds_the_known_shortest_way_through_a_maze(clearance):
    p = plan((0, 0), (10, 0), [*BOX, WALL_A, WALL_B], clearance)
    assert p.length == pytest.approx(_maze_length(clearance), abs=1e-9)
    assert p.points[-1] == (10.0, 0.0)
    assert p.points[0] == pytest.approx((3 - clearance, 3 + clearance))


def test_planner_goes_straight_when_nothing_is_in_the_way():
    p = plan((0, 0), (10, 0), [np.array([[4, 2], [5, 2], [5, 3], [4, 3]], float)], 0.5)
    assert p.points == ((10.0, 0.0),) and p.length == 10.0


def test_planner_refuses_a_gap_narrower_than_the_group():
    # the door in wall A is 1 m wide: a group of half-width 0.6 does not pass
    upper = np.array([[3, 0.5], [4, 0.5], [4, 5], [3, 5]], float)
    lower = np.array([[3, -5], [4, -5], [4, -0.5], [3, -0.5]], float)
    assert plan((0, 0), (10, 0), [*BOX, upper, lower], 0.4).length == 10.0
    with pytest.raises(PlanningError, match="no way"):
        plan((0, 0), (10, 0), [*BOX, upper, lower], 0.6)


def _scenario(**path):
    robots = [
        {"id": 0, "pose": [0, 0, 0], "path": {"goal": {"to": [10, 0], "speed": 0.3}, **path}},
        {"id": 1, "pose": [-1, 0, 0], "follow": [{"robot": 0, "distance": 1, "angle": 180}]},
    ]
    return {
        "schema_version": 1,
        "simulation": {"steps": 500},
        "sensing": {"obstacle": {"range": 1.5}},
        "world": {"obstacles": [{"polygon": [[4, -2], [5, -2], [5, 2], [4, 2]]},
                                {"polygon": [[7, -1], [7.5, -1], [7.5, 3], [7, 3]]}]},
        "robots": robots,
    }


def test_goal_shorthand_and_errors_by_field():
    sc = load_scenario(_scenario())
    assert sc.robots[0].path.mode == "goal"
    assert sc.robots[0].path.segments[0].to == (10.0, 0.0)
    bad = _scenario()
    bad["robots"][0]["path"]["goal"]["to"] = [4.5, 0.0]
    with pytest.raises(ScenarioError, match=r"robots\[0\]\.path\.segments\[0\]: goal"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match=r"robots\[0\]\.path\.known: obstacle 5"):
        load_scenario(_scenario(known=[5]))
    with pytest.raises(ScenarioError, match="resume"):
        load_scenario(_scenario(slow_down={"distance": 0.5, "resume": 1.0}))


@pytest.mark.parametrize(("name", "speed", "past"), [
    ("goal_grid6_field", 0.3, None), ("goal_wedge7_door", 0.25, 10.4)])
def test_examples_reach_their_goal_without_a_collision(name, speed, past):
    """Noise-free, the leader reaches its goal within 1.1 x planned length / speed (the
    factor leaves room for starting up and turning at the waypoints)."""
    sc = load_scenario(ROOT / "examples" / f"{name}.yaml")
    setup = goal_setups(sc)[0]
    planned = first_plan(setup, sc.robots[0].pose, 0)
    engine = Engine(sc)
    rec = engine.run()
    goal = np.array(setup.goals[-1])
    d = np.hypot(*(rec.pose[:, 0, 0, :2] - goal).T)
    reached = np.flatnonzero(d < sc.controller.goal.tolerance)
    assert reached.size, "the leader never reached its goal"
    assert reached[0] * sc.simulation.dt <= 1.1 * planned.length / speed
    assert rec.collisions_obstacle.sum() == 0 and rec.collisions_robot.sum() == 0
    if past is not None:  # the whole wedge went through the door
        assert (rec.pose[-1, 0, :, 0] > past).all()


def test_unknown_obstacle_seen_on_the_way_makes_the_leader_replan():
    sc = load_scenario(_scenario(known="none"))
    engine = Engine(sc)
    rec = engine.run()
    blocks = engine.model.nav.blocks[0]
    assert len(blocks) > 2  # the first plan (and twin) and at least one replan
    assert blocks[0].plan.points == ((10.0, 0.0),)  # knowing nothing, it went straight
    assert np.hypot(*(rec.pose[-1, 0, 0, :2] - (10, 0))) < 0.1
    assert rec.collisions_obstacle.sum() == 0
    ref = ReferenceSimulation(sc).run()
    assert np.abs(rec.pose[:, 0] - ref.pose).max() < 1e-9


def test_leader_waits_for_a_slow_follower():
    """The follower's wheels allow 0.2 m/s, the leader cruises at 0.3: with slowing down
    the leader drops to 0.15 m/s when the follower is 1 m off its point, and the gap
    stays bounded; without it the follower falls ever further behind."""

    def run(slow):
        data = _scenario(slow_down=slow)
        data["world"]["obstacles"] = []
        data["simulation"]["steps"] = 300
        data["robots"][1]["physics"] = {"max_wheel_speed": 0.2}
        data["robots"][0]["path"]["goal"]["to"] = [60, 0]
        sc = load_scenario(data)
        rec = Engine(sc).run()
        gap = np.hypot(*(rec.pose[:, 0, 0, :2] - rec.pose[:, 0, 1, :2]).T)
        return rec, gap, sc

    rec, gap, sc = run({"distance": 1.0, "resume": 0.5, "factor": 0.5})
    assert np.isclose(rec.velocity[:, 0, 0, 0], 0.15, atol=1e-6).any()
    assert gap[100:].max() < 1.0 + 1.0 + 0.3  # slot distance + trigger + a tick's travel
    ref = ReferenceSimulation(sc).run()
    assert np.abs(rec.pose[:, 0] - ref.pose).max() < 1e-9
    _, gap_free, _ = run(None)
    assert gap_free[-1] > gap_free[100] + 2.0


def test_replicas_replan_on_their_own_and_each_is_its_lone_run():
    data = _scenario(known="none")
    data["sensing"]["robot"] = {"distance_variance": 0.001}
    data["actuator"] = {"motion_error": 0.1}
    sc = load_scenario(data)
    both = Engine(sc, seeds=[3, 4]).run()
    lone = Engine(sc, seeds=[4]).run()
    assert np.array_equal(both.pose[:, 1], lone.pose[:, 0])
    assert not np.array_equal(both.pose[:, 0], both.pose[:, 1])
