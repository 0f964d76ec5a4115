"""Goal paths: the planner, the leader reaching its goal, replanning and slowing down
(issue 11 sec. 4; docs/model.md "Goal-directed navigation")."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from robosquad.engine import Engine
from robosquad.metrics import formation_lost
from robosquad.metrics.formation import instantaneous_errors
from robosquad.reference import ReferenceSimulation
from robosquad.scenario import ScenarioError, load_scenario
from robosquad.scenario.formation import formation_slots
from robosquad.scenario.navigation import (
    PlanningError,
    first_plan,
    goal_setups,
    plan,
    with_approach,
)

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


def _planned_time(setup, plan, start) -> float:
    """Seconds the plan's rows take at their own speeds (the slowed approach included)."""
    rows = setup.rows(plan, False)[:-1]
    pts = np.vstack([np.asarray(start[:2])[None], rows[:, :2]])
    return float((np.hypot(*np.diff(pts, axis=0).T) / rows[:, 2]).sum())


def _arrival(sc, rec, setup):
    """Final slot error (eq. 5.1, mean over the robots), the leader's distance from its
    goal after the run, and the time formation was lost (None: never)."""
    slots = formation_slots(sc)
    pose = rec.pose[:, 0]
    err = instantaneous_errors(pose, slots)[-1].mean()
    off = float(np.hypot(*(pose[-1, 0, :2] - np.array(setup.goals[-1]))))
    followers = np.array([bool(r.follow) for r in sc.robots])
    lost = formation_lost(rec.sees_leader[:, 0], followers, sc.simulation.dt,
                          sc.metrics.lost_after)
    return err, off, lost


GRID9 = {"schema_version": 1, "simulation": {"steps": 900},
         "formation": {"template": "grid", "rows": 3, "cols": 3, "spacing": 1.0},
         "follow": {"template": "nearest"},
         "robots": [{"id": 0, "path": {"goal": [{"to": [8.0, 4.0], "speed": 0.3},
                                                 {"to": [16.0, 0.0], "speed": 0.3}]}}],
         "world": {"obstacles": [{"polygon": [[10, -1], [11, -1], [11, 1], [10, 1]]}]}}


@pytest.mark.parametrize(("name", "past"), [
    ("goal_grid6_field", None), ("goal_wedge7_door", 10.4), ("grid9", None)])
def test_groups_reach_their_goal_and_come_to_rest_in_formation(name, past):
    """Noise-free, the leader reaches its goal within 1.1 x the time its plan's rows take
    (room for starting up and turning at the waypoints), passes an intermediate goal
    without stopping, and the group comes to rest there: the slot error falls to 0.05 m
    (on the way it is about 0.01-0.06 m), the leader stays within the goal tolerance, no
    formation loss, no collision."""
    sc = load_scenario(GRID9 if name == "grid9" else ROOT / "examples" / f"{name}.yaml")
    setup = goal_setups(sc)[0]
    planned = first_plan(setup, sc.robots[0].pose, 0)
    rec = Engine(sc).run()
    goal = np.array(setup.goals[-1])
    d = np.hypot(*(rec.pose[:, 0, 0, :2] - goal).T)
    reached = np.flatnonzero(d < sc.controller.goal.tolerance)
    assert reached.size, "the leader never reached its goal"
    assert reached[0] * sc.simulation.dt <= 1.1 * _planned_time(setup, planned,
                                                                  sc.robots[0].pose)
    assert rec.collisions_obstacle.sum() == 0 and rec.collisions_robot.sum() == 0
    err, off, lost = _arrival(sc, rec, setup)
    assert err <= 0.05 and lost is None
    assert off < sc.controller.goal.tolerance
    if past is not None:  # the whole wedge went through the door
        assert (rec.pose[-1, 0, :, 0] > past).all()
    if len(setup.goals) > 1:  # the intermediate goal is passed at cruise speed
        near = np.hypot(*(rec.pose[:, 0, 0, :2] - np.array(setup.goals[0])).T)
        k = int(np.argmin(near))
        assert rec.velocity[k, 0, 0, 0] > 0.8 * setup.speeds[0]


def test_the_approach_slows_down_in_steps_toward_the_last_goal_only():
    p = plan((0, 0), (10, 0), [], 0.0)
    q = with_approach(p, (0, 0), 2.0, steps=4, floor=0.1)
    assert q.length == p.length and q.points[-1] == (10.0, 0.0)
    assert [x for x, _ in q.points] == pytest.approx([8.0, 8.5, 9.0, 9.5, 10.0])
    assert q.factors == pytest.approx((1.0, 1.0, 0.75, 0.5, 0.25))
    # a leg shorter than the approach starts slowed
    s = with_approach(plan((9, 0), (10, 0), [], 0.0), (9, 0), 2.0, steps=4, floor=0.1)
    assert [x for x, _ in s.points] == pytest.approx([9.5, 10.0])
    assert s.factors == pytest.approx((0.5, 0.25))


def test_unknown_obstacle_seen_on_the_way_makes_the_leader_replan():
    data = _scenario(known="none")
    data["simulation"]["steps"] = 600  # it slows down over the last 2 m
    sc = load_scenario(data)
    engine = Engine(sc)
    rec = engine.run()
    blocks = engine.model.nav.blocks[0]
    assert len(blocks) > 2  # the first plan (and twin) and at least one replan
    first = blocks[0].plan.points  # knowing nothing, it went straight (slowing at the end)
    assert first[-1] == (10.0, 0.0) and all(y == 0.0 for _, y in first)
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


def _corner_led_grid9(gap: float) -> dict:
    """A 3 x 3 grid at 0.8 m spacing led from its front-left corner (1.9 m wide with its
    0.3 m robots), its goal behind a wall with a ``gap`` centred on the straight line."""
    return {"schema_version": 1, "simulation": {"steps": 800},
            "formation": {"template": "grid", "rows": 3, "cols": 3, "spacing": 0.8},
            "follow": {"template": "nearest"},
            "robots": [{"id": 0, "path": {"goal": {"to": [16.0, 0.0], "speed": 0.25}}}],
            "world": {"bounds": [-4, -8, 20, 8], "walls": True, "obstacles": [
                {"polygon": [[8, -8], [8.4, -8], [8.4, -gap / 2], [8, -gap / 2]]},
                {"polygon": [[8, gap / 2], [8.4, gap / 2], [8.4, 8], [8, 8]]}]}}


def test_the_plan_keeps_clearance_for_the_footprint_not_the_leaders_largest_offset():
    sc = load_scenario(_corner_led_grid9(2.6))
    setup = goal_setups(sc)[0]
    # the footprint: slots 0, -0.8, -1.6 m to the leader's side, widened by 0.15 m radii
    assert setup.clearance == pytest.approx(1.9 / 2 + 0.2)
    assert setup.offset == pytest.approx(-0.8)
    p = first_plan(setup, sc.robots[0].pose, 0)
    pts = np.array(p.points)
    # through the gap (the wall grown by 1.15 m: x from 6.85 to 9.55) the leader runs
    # 0.8 m left of the footprint's centre line, which keeps 1.15 m from the lower side
    # of the gap: y = 0.65 (the centre at -0.15), to 0.01 m (its bend points lie on the
    # bisectors of the legs' normals)
    near = (pts[:, 0] > 6.5) & (pts[:, 0] < 9.9)
    assert near.sum() == 2 and np.allclose(pts[near, 1], 0.65, atol=0.01)
    # and the leader itself keeps clearance - offset = 0.35 m from the walls
    import shapely

    line = shapely.LineString([sc.robots[0].pose[:2], *p.points])
    for ob in sc.world.obstacles:
        assert line.distance(shapely.Polygon(ob.polygon)) >= 0.35 - 1e-6
    # 2.2 m is narrower than the footprint needs (2 x 1.15 m): no way for the grid, so
    # it would pass as a column (test_navigation_narrowing), or, told not to, none
    assert goal_setups(load_scenario(_corner_led_grid9(2.2)))[0].narrowing is not None
    narrow_off = _corner_led_grid9(2.2)
    narrow_off["robots"][0]["path"]["narrow"] = False
    with pytest.raises(ScenarioError, match="no way"):
        load_scenario(narrow_off)


@pytest.mark.slow
def test_a_corner_led_grid_passes_a_gap_a_little_wider_than_itself():
    sc = load_scenario(_corner_led_grid9(2.6))
    rec = Engine(sc).run()
    assert (rec.pose[-1, 0, :, 0] > 8.4 + 0.15).all()  # every robot is through
    assert rec.collisions_obstacle.sum() == 0 and rec.collisions_robot.sum() == 0


def test_the_pruned_graph_for_large_maps_finds_a_way_close_to_the_shortest(monkeypatch):
    """Forced onto the pruned graph (each node tested against its 2 nearest, then more),
    the planner still finds a way through the maze: outside the grown walls, no shorter
    than the exact shortest, and within 5 % of it after pulling it straight."""
    import robosquad.scenario.navigation as nav

    exact = plan((0, 0), (10, 0), [*BOX, WALL_A, WALL_B], 0.5)
    monkeypatch.setattr(nav, "EXACT_NODES", 3)
    monkeypatch.setattr(nav, "NEAR", 2)
    pruned = plan((0, 0), (10, 0), [*BOX, WALL_A, WALL_B], 0.5)
    assert pruned.points[-1] == (10.0, 0.0)
    region = nav.grow([*BOX, WALL_A, WALL_B], 0.5)
    assert not nav.blocks(pruned.points, (0, 0), region)
    assert exact.length - 1e-9 <= pruned.length <= 1.05 * exact.length


def test_the_benchmark_field_loads_and_plans():
    from robosquad.bench import triangle_field

    sc = load_scenario(triangle_field(60))
    assert len(sc.world.obstacles) == 60
    p = first_plan(goal_setups(sc)[0], sc.robots[0].pose, 0)
    assert p.points[-1] == pytest.approx(sc.robots[0].path.segments[0].to)


def test_engine_and_reference_agree_on_a_footprint_route_and_the_approach():
    """A follower beside its leader puts the footprint's centre line off the leader's
    track: the offset route, its bends and the slowed approach, engine = reference."""
    data = _scenario()
    data["robots"][1]["pose"] = [0, -1, 0]
    data["robots"][1]["follow"] = [{"robot": 0, "distance": 1, "angle": -90}]
    data["simulation"]["steps"] = 700
    sc = load_scenario(data)
    setup = goal_setups(sc)[0]
    assert setup.offset == pytest.approx(-0.5)
    plan_ = first_plan(setup, sc.robots[0].pose, 0)
    assert len(plan_.points) > 7  # it bends round the two walls, then slows down
    rec = Engine(sc).run()
    ref = ReferenceSimulation(sc).run()
    assert np.abs(rec.pose[:, 0] - ref.pose).max() < 1e-9
    assert np.hypot(*(rec.pose[-1, 0, 0, :2] - (10, 0))) < sc.controller.goal.tolerance


def test_a_dense_grid_holds_at_its_goal():
    """Arrival rule (docs/model.md "Arrival"): a 3 x 3 grid at 0.8 m spacing (its slots at
    the edge of the avoid influence). Before the rule its rear ranks pushed the leader
    about 1.8 m off the goal and the slot error grew to 0.6-0.9 m; now the leader holds
    within the goal tolerance, the followers come to rest, and the slots about the
    leader's pose (the frame the follow records are written in) are kept to 0.05 m.
    Eq. 5.1's frame turns to the centroid's last direction of motion, 4 degrees off the
    leader's heading here, so its error stays at the 0.08 m it had on arrival."""
    doc = dict(GRID9, formation={"template": "grid", "rows": 3, "cols": 3, "spacing": 0.8})
    sc = load_scenario(doc)
    setup = goal_setups(sc)[0]
    rec = Engine(sc).run()
    err, off, lost = _arrival(sc, rec, setup)
    assert off < sc.controller.goal.tolerance and lost is None
    assert rec.collisions_obstacle.sum() == 0 and rec.collisions_robot.sum() == 0
    assert err < 0.1
    slots = formation_slots(sc)
    pose = rec.pose[-1, 0]
    c, s = math.cos(pose[0, 2]), math.sin(pose[0, 2])
    rel = slots - slots[0]  # each slot from the leader's, turned into the world by its heading
    want = pose[0, :2] + np.stack([c * rel[:, 0] - s * rel[:, 1],
                                   s * rel[:, 0] + c * rel[:, 1]], axis=-1)
    assert np.hypot(*(pose[:, :2] - want).T).mean() <= 0.05
    tail = instantaneous_errors(rec.pose[-100:, 0], slots).mean(axis=1)
    assert np.ptp(tail) < 1e-3  # at rest: nothing moves any more
    assert np.abs(rec.velocity[-1, 0, :, 0]).max() == 0.0
