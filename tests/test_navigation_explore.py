"""Exploring unknown maps (issue 21, "Unknown maps"; docs/model.md, "Exploring"): the
group's robots report what they see, the leader skips a waypoint it would circle and
waits for followers far behind; engine and reference agree while it does."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import robosquad as rs
from robosquad.engine import Engine
from robosquad.examples import example_path
from robosquad.metrics.formation import instantaneous_errors
from robosquad.reference import ReferenceSimulation
from robosquad.scenario import load_scenario
from robosquad.scenario.formation import formation_slots
from robosquad.scenario.navigation import (
    WAIT_LAG,
    WAIT_MAX,
    WAIT_TURN,
    goal_setups,
    plan,
    turn_error,
)
from tests.helpers import restored_engine

POCKET = example_path("goal_grid9_pocket")


def _setup():
    return goal_setups(load_scenario(POCKET))[0]


def _pocket_north():
    """The pocket map with the pocket 0.4 m north (benchmarks/explore_pocket_family.py,
    "pocket y+0.4"), each follower in its own leader's frame (``frame: leader``; the
    default for an exploring leader is the group's): there the leader waits for its
    followers in the pocket (on the shipped map it no longer does)."""
    import yaml

    assert POCKET is not None
    doc = yaml.safe_load(POCKET.read_text())
    for ob in doc["world"]["obstacles"][:3]:
        ob["polygon"] = [[x, y + 0.4] for x, y in ob["polygon"]]
    doc["robots"][0]["path"]["frame"] = "leader"
    return rs.load_scenario(doc)


def test_the_leader_waits_for_a_follower_far_behind_and_goes_on_slowed():
    s = _setup()
    d, resume = s.slow_distance, s.slow_resume
    far = WAIT_LAG * d + 0.1
    assert s.level_next(0, [far], 0.0, math.inf) == 2  # far behind: it stands still
    assert s.level_next(0, [math.inf], 0.0, math.inf) == 2  # a follower sees no leader
    # a leader turning round finishes its turn first
    assert s.level_next(0, [far], WAIT_TURN + 0.01, math.inf) == 1
    # it waits until every follower is within distance, then goes on at full speed (the
    # followers re-form on the move; it slows again if one falls behind) ...
    assert s.level_next(2, [d + 0.01], 0.0, 1.0) == 2
    assert s.level_next(2, [d], 0.0, 1.0) == 0
    assert s.level_next(0, [d + 0.01], 0.0, 1.0) == 1
    assert s.level_next(1, [resume], 0.0, 1.0) == 0
    # ... for at most WAIT_MAX, and not again before it has gone on as long
    assert s.level_next(2, [math.inf], 0.0, WAIT_MAX) == 1
    assert s.level_next(1, [math.inf], 0.0, 2 * WAIT_MAX - 0.1) == 1
    assert s.level_next(1, [math.inf], 0.0, 2 * WAIT_MAX) == 2


def test_waiting_rows_ask_for_no_motion_and_are_the_third_copy():
    sc = load_scenario(POCKET)
    eng = Engine(sc)
    blocks = eng.model.nav.blocks[0]
    assert [b.level for b in blocks] == [0, 1, 2]
    m = blocks[0].size
    seg = eng.model.team.seg[0]
    assert (seg[2 * m:3 * m, 2] == 0.0).all()  # speed 0: it holds, as at its goal
    assert (seg[:m - 1, 2] > 0).all() and (seg[m:2 * m - 1, 2] > 0).all()
    assert all(b.copy_start(2) == 2 * m for b in blocks)


def test_a_waypoint_passed_beside_it_is_skipped_never_the_goal():
    s = _setup()
    p = plan((0, 0), (10, 0), [], 0.0)
    p = type(p)(((5.0, 0.0), (10.0, 0.0)), (0, 0), 10.0)
    assert s.passed(5.3, 0.5, p, 0)  # beyond it along the next leg, within clearance
    assert not s.passed(4.7, 0.5, p, 0)  # not yet beyond it
    assert not s.passed(5.3, s.clearance + 0.1, p, 0)  # too far from it
    assert not s.passed(10.3, 0.0, p, 1)  # the last goal is never skipped
    # nor when the way on to the next waypoint cuts an obstacle the leader knows (it
    # would head through it, into a wall's end): a square across the leg, 0.2 m wide
    square = np.array([[7.0, -0.1], [7.2, -0.1], [7.2, 0.6], [7.0, 0.6]])
    aside = np.array([[7.0, 4.0], [7.2, 4.0], [7.2, 4.6], [7.0, 4.6]])
    s2 = dataclasses.replace(s, polygons=(square, aside))
    assert s2.passed(5.3, 0.5, p, 0)  # knowing neither: skipped
    assert s2.passed(5.3, 0.5, p, 0, frozenset({1}))  # the one it knows is off the way
    assert not s2.passed(5.3, 0.5, p, 0, frozenset({0}))
    # the leader keeps its own clearance (the group's less the footprint's offset)
    own = s2.clearance - abs(s2.offset)
    above = np.array([[6.0, own + 0.05], [6.2, own + 0.05], [6.2, 3.0], [6.0, 3.0]])
    s3 = dataclasses.replace(s, polygons=(above,))
    assert s3.passed(5.3, 0.0, p, 0, frozenset({0}))  # its way on runs along y = 0
    s4 = dataclasses.replace(s3, polygons=(above - [0.0, 0.1],))
    assert not s4.passed(5.3, 0.0, p, 0, frozenset({0}))
    assert turn_error(0, 0, 0.0, (0, 1)) == pytest.approx(math.pi / 2)
    assert turn_error(0, 0, math.pi - 0.1, (1, 0)) == pytest.approx(math.pi - 0.1)


def test_a_follower_reports_an_obstacle_the_leader_does_not_see():
    """The leader at (0, 0), its follower 1.5 m to its right; an obstacle 0.5 m beyond
    the follower is 2 m from the leader, beyond its 1 m sight: the leader learns it
    after the first tick from its follower's report."""
    doc = {"schema_version": 1, "simulation": {"steps": 1},
           "robots": [{"id": 0, "pose": [0, 0, 0], "path": {
               "goal": {"to": [10, 0], "speed": 0.3}, "known": "none"}},
               {"id": 1, "pose": [0, -1.5, 0],
                "follow": [{"robot": 0, "distance": 1.5, "angle": -90}]}],
           "world": {"obstacles": [{"polygon": [[-0.5, -2.5], [0.5, -2.5], [0.5, -3],
                                                [-0.5, -3]]}]}}
    sc = load_scenario(doc)
    eng = Engine(sc)
    assert eng.model.nav.known[0][0] == frozenset()
    eng.run(1, record=False)
    assert eng.model.nav.known[0][0] == frozenset({0})


def test_what_a_group_sees_is_every_obstacle_within_sight_of_some_robot():
    """``newly_seen`` (which skips the exact distance of an obstacle whose bounding box
    is out of sight) against the rule itself, obstacle by obstacle and robot by robot
    with shapely's distance: random robots over the pocket map, and robots at sight
    from a box corner, just inside and just outside, where the box and the polygon meet."""
    import shapely

    setup = _setup()
    polys = setup.polygons
    rng = np.random.default_rng(21)
    lo = np.min([p.min(axis=0) for p in polys], axis=0) - 2
    hi = np.max([p.max(axis=0) for p in polys], axis=0) + 2
    corner = polys[0].min(axis=0)  # a rectangle's box corner is a vertex of it
    towards = np.array([-1.0, -1.0]) / math.sqrt(2)  # away from the rectangle
    cases = [rng.uniform(lo, hi, (n, 2)) for n in (1, 3, 9, 9, 9)]
    cases += [corner + (setup.sight + e) * towards for e in (-1e-12, 0.0, 1e-12)]
    cases += [np.empty((0, 2))]
    known_sets = [frozenset(), frozenset(range(0, len(polys), 2))]
    for pts in cases:
        pts = np.atleast_2d(pts)
        for known in known_sets:
            want = frozenset(
                k for k in range(len(polys)) if k not in known
                and any(shapely.Polygon(polys[k]).distance(shapely.Point(px, py))
                        <= setup.sight for px, py in pts))
            assert setup.newly_seen(known, pts[:, 0], pts[:, 1]) == want


def test_the_lags_of_every_replica_at_once_are_each_replicas_own():
    """``follower_lags`` (the engine's, over the replica axis) row by row against
    ``follower_lag`` (the reference's, one replica): random desired points, edges seen or
    not, a follower that sees none of its leaders (inf), one with no edge, a NaN point,
    an edge of a robot outside the group, and no edges at all."""
    from robosquad.scenario.navigation import follower_lag, follower_lags

    rng = np.random.default_rng(7)
    R, E = 6, 9
    points = rng.normal(size=(R, E, 2))
    points[2, 4] = np.nan
    visible = rng.random((R, E)) < 0.6
    visible[3, [0, 1]] = False  # robot 1's two edges unseen in replica 3
    follower_of = np.array([1, 1, 2, 3, 3, 3, 4, 7, 2])
    followers = [1, 2, 3, 4, 5]  # 5 has no edge; 7 is of another group
    got = follower_lags(points, visible, follower_of, followers)
    assert got.shape == (R, len(followers))
    for r in range(R):
        want = follower_lag(points[r], visible[r], follower_of, followers)
        np.testing.assert_array_equal(got[r], np.array(want))
    assert np.isinf(got[3, 0]) and np.isinf(got[:, 4]).all()
    none = follower_lags(np.zeros((2, 0, 2)), np.zeros((2, 0), dtype=bool),
                         np.zeros(0, dtype=np.int64), [1, 2])
    assert none.shape == (2, 2) and np.isinf(none).all()


def _reached(sc, engine=False):
    eng = Engine(sc)
    rec = eng.run()
    goal = np.array(sc.robots[0].path.segments[-1].to)
    d = np.hypot(*(rec.pose[:, 0, 0, :2] - goal).T)
    hit = np.flatnonzero(d < sc.controller.goal.tolerance)
    assert hit.size, "the leader never reached its goal"
    return (rec, hit[0] * sc.simulation.dt) + ((eng,) if engine else ())


def test_the_grid_of_nine_backs_out_of_the_pocket_and_reaches_the_goal():
    """``goal_grid9_pocket``, nothing known, the default 1 m sight: the goal is reached
    within the 1.6 x the known-map time that issue 21 asks for (1.53 x measured, in the
    group's frame, the default of an exploring leader; the known map in the leader's),
    with no collision and no formation loss, and every robot ends at rest in its slot
    (slot error <= 0.05 m) as the run's metrics report it: in the frame the group steers
    by, which ends reversed, since the group turned round in the pocket in it."""
    sc = rs.load_scenario(POCKET)
    rec, t_explore, eng = _reached(sc, engine=True)
    _, t_known = _reached(rs.with_overrides(sc, {"robots.0.path.known": "all"}))
    assert t_explore <= 1.6 * t_known
    assert eng.model.nav.frames[0][0][1]  # it ends reversed
    m = _no_one_left(sc, rec, eng)
    # the shape turned round: along the motion each robot stands where the slot opposite
    # its own about the centroid lies, twice each slot's distance from it (1.72 m on the
    # 3 x 3 grid at 0.8 m), which the metrics report apart, not as the formation error
    slots = np.asarray(formation_slots(sc))
    turned = 2 * np.hypot(*(slots - slots.mean(axis=0)).T).mean()
    assert m["along_motion"]["average_formation_error"] > m["average_formation_error"]
    assert m["along_motion"]["max_formation_error"] >= turned
    # so do the leader-referenced slots turned by the leader's heading, not by the frame
    assert m["along_motion"]["leader_referenced_error"] > m["leader_referenced_error"]


def test_slots_in_a_known_obstacle_are_blocked_and_the_leader_goes_on():
    """A follower whose slot about the leader lies in an obstacle the leader knows cannot
    reach it: while every follower sees one of its leaders, the leader goes on at full
    speed instead of slowing down or waiting; a follower that sees none is waited for."""
    s = _setup()
    # the grid led from its front-left corner, heading +x: the slots lie behind (x < 0)
    # and to the right (y < 0), down to 1.6 m each way at 0.8 m spacing
    assert min(o[0] for o in s.slot_offsets) == pytest.approx(-1.6)
    assert min(o[1] for o in s.slot_offsets) == pytest.approx(-1.6)
    back_wall = 2  # the pocket's back wall, x from 12.6 to 13, y from -3 to 3
    # in the open, clear of it
    assert not s.slots_blocked(5.0, 0.0, 0.0, frozenset({back_wall}))
    # facing away from it 0.4 m in front of it, the slots behind the leader lie in it
    assert s.slots_blocked(12.2, 0.0, math.pi, frozenset({back_wall}))
    # ... but only once the leader knows that wall
    assert not s.slots_blocked(12.2, 0.0, math.pi, frozenset())
    d = s.slow_distance
    far = WAIT_LAG * d + 0.1
    assert s.level_next(0, [far, 0.2], 0.0, math.inf) == 2  # it would wait ...
    assert s.level_next(0, [far, 0.2], 0.0, math.inf, True) == 0  # ... blocked: goes on
    assert s.level_next(1, [d + 0.1], 0.0, 1.0, True) == 0
    assert s.level_next(2, [d + 0.1], 0.0, 1.0, True) == 0
    # a follower that sees none of its leaders is waited for, blocked or not
    assert s.level_next(0, [math.inf], 0.0, math.inf, True) == 2
    # pace asks for the slots only when the answer can change, and gives level_next's
    pose = (12.2, 0.0, math.pi)
    wall = frozenset({back_wall})
    assert s.pace(0, [far], 0.0, math.inf, pose, wall) == 0
    assert s.pace(0, [far], 0.0, math.inf, (5.0, 0.0, 0.0), wall) == 2
    assert s.pace(0, [math.inf], 0.0, math.inf, pose, wall) == 2


def _no_one_left(sc, rec, eng):
    """No collision, no formation loss, every robot at rest in its slot at the end and
    none far from its leader, as the run's metrics report them (``robosquad.results_of``
    of the run): the formation error in the frame the group steers by (docs/model.md,
    "Formation shape and metrics"), here the group's own, which may end reversed. The
    metrics' mapping is returned."""
    from robosquad.api import results_of
    from robosquad.metrics import formation_spacing

    res = results_of(eng, rec, [sc])[0]
    m = res.metrics
    assert m["collisions"]["total"] == 0
    assert m["formation_lost"] is None
    assert res.frame is not None  # exploring: the group's frame, recorded per tick
    # at rest in its slots at the end: the metrics' own E_it (with the recorded frame)
    # at the last step within the 0.05 m of issue 21, and the team's error below the
    # settling threshold (a tenth of the spacing) from some time on
    e = instantaneous_errors(res.trajectory, res.formation, frame=res.frame[:, 0])
    assert e[-1].mean() <= 0.05
    assert m["settling_time"] is not None and m["settling_time"] < res.steps * res.dt
    # over the run, with the turn-rounds and the swings of the frame in it, the robots
    # keep within half a spacing of their slots on average (the shape turned round
    # reads 1.72 m along the motion)
    assert m["average_formation_error"] < formation_spacing(res.formation) / 2
    assert m["groups"][0]["average_formation_error"] == pytest.approx(
        m["average_formation_error"], abs=1e-12)  # one group: the team's frame is its own
    # nobody left behind: every robot within the formation's own size of its leader
    d = np.hypot(*(rec.pose[-1, 0, :, :2] - rec.pose[-1, 0, 0, :2]).T)
    assert d.max() <= 1.6 * math.sqrt(2) + 0.05
    return m


@pytest.mark.slow
def test_with_a_narrow_passage_the_grid_backs_out_and_passes_without_losing_anyone():
    """The pocket map with its passage narrowed to 2.6 m (y = 4.7 to 7.3), a little wider
    than the 1.9 m grid plus its margins: the group used to lose a follower at the wall it
    learns just before the passage, while the leader, back from waiting, still crawled on
    slowed; going on at full speed once its followers have closed up, it arrives, nobody
    left behind, no collision (docs/model.md, "Exploring")."""
    import yaml

    assert POCKET is not None
    doc = yaml.safe_load(POCKET.read_text())
    obstacles = doc["world"]["obstacles"]
    obstacles[3]["polygon"] = [[20, -10], [20.4, -10], [20.4, 4.7], [20, 4.7]]
    obstacles[4]["polygon"] = [[20, 7.3], [20.4, 7.3], [20.4, 10], [20, 10]]
    sc = rs.load_scenario(doc)
    rec, _, eng = _reached(sc, engine=True)
    _no_one_left(sc, rec, eng)


@pytest.mark.slow
def test_engine_and_reference_agree_while_the_leader_explores_waits_and_skips():
    import robosquad.scenario.navigation as nav

    # its run waits, goes on past slots in a wall and skips waypoints in its first 130 s
    sc = rs.with_overrides(_pocket_north(), {"simulation.steps": 1300})
    seen = {"wait": 0, "skip": 0, "blocked": 0}
    # the engine decides the pace of all its replicas in arrays (level_rows), the
    # reference one at a time (level_next); both ask passed and slots_blocked per replica
    level_next, passed = nav.GoalSetup.level_next, nav.GoalSetup.passed
    level_rows = nav.GoalSetup.level_rows
    slots_blocked = nav.GoalSetup.slots_blocked

    def spy_level(self, *a):
        out = level_next(self, *a)
        seen["wait"] += out == 2
        return out

    def spy_rows(self, *a):
        out = level_rows(self, *a)
        seen["wait"] += int((out == 2).sum())
        return out

    def spy_blocked(self, *a):
        out = slots_blocked(self, *a)
        seen["blocked"] += out
        return out

    def spy_passed(self, *a):
        out = passed(self, *a)
        seen["skip"] += out
        return out

    mp = pytest.MonkeyPatch()
    mp.setattr(nav.GoalSetup, "level_next", spy_level)
    mp.setattr(nav.GoalSetup, "level_rows", spy_rows)
    mp.setattr(nav.GoalSetup, "passed", spy_passed)
    mp.setattr(nav.GoalSetup, "slots_blocked", spy_blocked)
    try:
        eng = Engine(sc)
        rec = eng.run()
        # the run exercises waiting, skipping and going on past blocked slots
        assert seen["wait"] > 0 and seen["skip"] > 0 and seen["blocked"] > 0
        ref = ReferenceSimulation(sc).run()
    finally:
        mp.undo()
    assert len(eng.model.nav.blocks[0]) > 6  # it replanned
    assert np.abs(rec.pose[:, 0] - ref.pose).max() < 1e-9


def test_a_checkpoint_taken_while_the_leader_waits_continues_bit_for_bit(tmp_path):
    sc = _pocket_north()
    whole = Engine(sc, seeds=[0])
    # run until the leader waits (its segment index in the third copy of a plan)
    for _ in range(1200):
        whole.run(1, record=False)
        k = int(whole.state.seg_index[0, 0])
        if next(b for b in whole.model.nav.blocks[0] if b.holds(k)).level == 2:
            break
    else:
        pytest.fail("the leader never waited")
    assert math.isfinite(whole.model.nav.waits[0][0])
    waits = whole.model.nav.waits
    other = restored_engine(sc, [0], whole.checkpoint(), tmp_path)
    whole.run(400, record=False)
    # without the time its wait began, the restored leader would stop waiting at once
    assert other.model.nav.waits == waits
    other.run(400, record=False)
    assert np.array_equal(other.state.pose, whole.state.pose)
