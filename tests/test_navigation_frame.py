"""The group's frame (``path.frame: group``; docs/model.md, "The group's frame"): the
followers place their slots in the formation frame their group leader keeps, which
turns at most ``FRAME_CURVATURE`` per metre travelled and keeps its place while the
leader turns round; engine and reference agree, a checkpoint and a batch keep it."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import robosquad as rs
from robosquad.engine import Engine
from robosquad.examples import example_path
from robosquad.reference import ReferenceSimulation
from robosquad.scenario.navigation import (
    FRAME_AIM,
    FRAME_CURVATURE,
    FRAME_SWING,
    WAIT_TURN,
    GoalSetup,
    goal_setups,
    turn_error,
)
from tests.helpers import restored_engine

POCKET = example_path("goal_grid9_pocket")


def _pocket(steps: int, mouth: float = 8.0) -> rs.Scenario:
    """``goal_grid9_pocket`` in the group's frame, its obstacles 7.5 m nearer the start
    (so that the group turns round in the pocket within 30 s), the pocket's mouth at
    ``mouth`` - 7.5 m (as shipped 8 m)."""
    import yaml

    assert POCKET is not None
    doc = yaml.safe_load(POCKET.read_text())
    for k, ob in enumerate(doc["world"]["obstacles"]):
        ob["polygon"] = [[(max(x, mouth) if k < 2 else x) - 7.5, y] for x, y in ob["polygon"]]
    doc["robots"][0]["path"]["frame"] = "group"
    doc["simulation"]["steps"] = steps
    return rs.load_scenario(doc)


def test_the_frame_turns_at_most_its_curvature_and_a_turn_round_reverses_it():
    setup = goal_setups(_pocket(10))[0]
    # the leader heading north at 0.3 m/s: the frame, heading east, turns toward it by
    # at most FRAME_CURVATURE x 0.03 m in a tick of 0.1 s
    phi, flip = setup.frame_next(0.0, False, math.pi / 2, 0.3, 0.1)
    assert phi == pytest.approx(FRAME_CURVATURE * 0.03, abs=1e-15) and not flip
    # standing still (turning in place) it does not turn
    assert setup.frame_next(0.0, False, math.pi / 2, 0.0, 0.1) == (0.0, False)
    # a replan whose first waypoint lies behind the frame (the leader about to turn
    # round in place): the frame is reversed and keeps its place
    phi, flip = setup.frame_next(0.0, False, 0.0, 0.0, 0.1, first=(-1.0, 0.2), at=(0.0, 0.0))
    assert flip and phi == 0.0
    # once the leader faces its new way and moves on, the frame still points east,
    # against the leader's heading, instead of turning to it
    phi, flip = setup.frame_next(phi, flip, math.pi, 0.3, 0.1)
    assert flip and phi == 0.0
    # a replan ahead of the frame keeps it pointing along the leader's heading
    assert not setup.frame_next(0.0, True, 0.0, 0.0, 0.1, first=(1.0, 0.9), at=(0.0, 0.0))[1]


def test_a_reversed_frame_turns_toward_the_leaders_way_not_its_heading():
    setup = goal_setups(_pocket(10))[0]
    lim = FRAME_CURVATURE * 0.03  # 0.3 m/s for a tick of 0.1 s
    # reversed, pointing west (the group ahead of a leader heading east), the leader's
    # next waypoint 1 m north of it: the frame turns toward that way turned round
    # (south, -90 degrees), the short way from west, so its heading grows past 180
    # degrees by the limit (wrapped to -180 + lim)
    phi, flip = setup.frame_next(math.pi, True, 0.0, 0.3, 0.1, at=(0.0, 0.0),
                                 toward=(0.0, 1.0))
    assert flip and phi == pytest.approx(-math.pi + lim, abs=1e-12)
    # the same waypoint nearer than FRAME_AIM: toward the leader's heading turned round
    # (west, where the frame already points): it stays
    near = (0.0, 0.5 * FRAME_AIM)
    assert setup.frame_next(math.pi, True, 0.0, 0.3, 0.1, at=(0.0, 0.0),
                            toward=near) == (math.pi, True)
    # a frame not reversed follows the leader's heading whatever its way
    assert setup.frame_next(0.0, False, 0.0, 0.3, 0.1, at=(0.0, 0.0),
                            toward=(0.0, 1.0)) == (0.0, False)


def test_a_reversed_frame_aimed_at_the_way_turns_by_the_distance_the_leader_is_asked():
    setup = goal_setups(_pocket(10))[0]
    # reversed, pointing west (the group ahead of a leader heading east), the leader's
    # next waypoint ahead of it to the north-east, 39 degrees off its heading (it faces
    # it: within WAIT_TURN), the leader held up to 0.05 m/s while its rows ask 0.3 m/s:
    # the frame turns by the 0.03 m asked in a tick of 0.1 s, not by the 0.005 m made
    way = (1.0, 0.8)
    turn = turn_error(0.0, 0.0, 0.0, way)
    assert turn <= WAIT_TURN
    phi, flip = setup.frame_next(math.pi, True, 0.0, 0.05, 0.1, at=(0.0, 0.0),
                                 toward=way, asked=0.3, turn=turn)
    assert flip and phi == pytest.approx(-math.pi + FRAME_CURVATURE * 0.03, abs=1e-12)
    # moving faster than asked: by the distance made
    phi, _ = setup.frame_next(math.pi, True, 0.0, 0.4, 0.1, at=(0.0, 0.0), toward=way,
                              asked=0.3, turn=turn)
    assert phi == pytest.approx(-math.pi + FRAME_CURVATURE * 0.04, abs=1e-12)
    # a leader still turning toward its way (more than WAIT_TURN off it), a frame not
    # reversed, or a waypoint nearer than FRAME_AIM: by the distance made
    for args in ((math.pi, True, 0.0, 0.05, 0.1, (0.0, 0.0), way, 0.3, 1.5 * WAIT_TURN),
                 (0.0, False, 0.5, 0.05, 0.1, (0.0, 0.0), way, 0.3, turn),
                 (math.pi, True, 0.0, 0.05, 0.1, (0.0, 0.0), (0.5 * FRAME_AIM, 0.0), 0.3,
                  0.0)):
        phi0, flip0, theta, v, dt, at, toward, asked, tn = args
        moved = setup.frame_next(phi0, flip0, theta, v, dt, at=at, toward=toward)
        assert setup.frame_next(phi0, flip0, theta, v, dt, at=at, toward=toward,
                                asked=asked, turn=tn) == moved
    # the speed asked: the goal's 0.3 m/s at full speed, slowed by slow_down.factor,
    # 0 while it waits (the first waypoint lies before the approach to the goal)
    p = setup.route((0.0, 0.0), 0, setup.known0)
    assert [setup.asked_speed(p, 0, lv) for lv in range(3)] == pytest.approx(
        [0.3, 0.3 * setup.slow_factor, 0.0], abs=1e-15)
    assert setup.slow_factor < 1.0


def test_the_leader_goes_on_at_full_speed_while_a_reversed_frame_swings_its_group_round():
    setup = goal_setups(_pocket(10))[0]
    n = len(setup.followers)
    # a reversed frame pointing east, the leader heading north: the frame, which turns
    # toward the leader's heading turned round (south), is 90 degrees from it
    assert setup.frame_swinging(0.0, True, math.pi / 2)
    # within FRAME_SWING of it, or not reversed: not swinging
    assert not setup.frame_swinging(0.0, True, math.pi + 0.5 * FRAME_SWING)
    assert not setup.frame_swinging(0.0, False, math.pi / 2)
    d = setup.slow_distance
    assert d is not None
    # a follower more than `distance` from its point: slowed, unless the frame swings
    lags = [0.0] * (n - 1) + [1.5 * d]
    assert setup.level_next(0, lags, 0.0, math.inf) == 1
    assert setup.level_next(0, lags, 0.0, math.inf, swinging=True) == 0
    # more than twice `distance`, facing its way: it waits, unless the frame swings
    lags = [0.0] * (n - 1) + [2.5 * d]
    assert setup.level_next(0, lags, 0.0, math.inf) == 2
    assert setup.level_next(2, lags, 0.0, 1.0, swinging=True) == 0
    # a follower that sees none of its leaders is waited for all the same
    lags = [0.0] * (n - 1) + [math.inf]
    assert setup.level_next(0, lags, 0.0, math.inf, swinging=True) == 2


def test_engine_and_reference_agree_while_the_group_turns_round_in_its_frame(monkeypatch):
    # the first 50 s: the group meets the back wall of a pocket 2 m deep, turns round in
    # it and leaves it, its reversed frame swinging the group round the leader (the
    # leader then at full speed, frame_swinging), and at times turning by the distance
    # the leader is asked rather than the distance it makes (frame_next's `asked`)
    sc = _pocket(500, mouth=11.0)
    swings: list[bool] = []
    asked: list[bool] = []
    # the engine's rules over its replicas' rows (frames_swinging, frames_next: the
    # reference's frame_swinging and frame_next row by row, tests/test_navigation_rows.py)
    swinging, turned = GoalSetup.frames_swinging, GoalSetup.frames_next

    def counted(self: GoalSetup, *args: Any) -> np.ndarray:
        out = swinging(self, *args)
        swings.append(bool(out.any()))
        return out

    def frames_next(self: GoalSetup, *args: Any) -> np.ndarray:
        out = turned(self, *args)
        slow = turned(self, *args[:9], np.zeros_like(args[9]), *args[10:])
        asked.append(bool((out != slow).any()))
        return out

    monkeypatch.setattr(GoalSetup, "frames_swinging", counted)
    monkeypatch.setattr(GoalSetup, "frames_next", frames_next)
    eng = Engine(sc)
    rec = eng.run()
    assert any(swings) and any(asked)
    frames = eng.model.nav.frames[0][0]
    assert frames[1]  # the frame ends reversed: the leader leads from the other end
    ref = ReferenceSimulation(sc).run()
    assert np.abs(rec.pose[:, 0] - ref.pose).max() < 1e-9


def test_a_batch_and_a_checkpoint_keep_each_replicas_frame(tmp_path):
    sc = rs.with_overrides(_pocket(400), {"sensing.compass.variance": 0.0004})
    batch = Engine(sc, seeds=[3, 4])
    batch.run(300, record=False)
    lone = Engine(sc, seeds=[4])
    lone.run(300, record=False)
    assert np.array_equal(batch.state.pose[1], lone.state.pose[0])
    assert batch.model.nav.frames[0][1] == lone.model.nav.frames[0][0]
    assert batch.model.nav.frames[0][0] != batch.model.nav.frames[0][1]  # per replica
    other = restored_engine(sc, [4], lone.checkpoint(), tmp_path)
    lone.run(100, record=False)
    other.run(100, record=False)
    assert np.array_equal(other.state.pose, lone.state.pose)


def test_the_group_frame_needs_the_perfect_radio():
    with pytest.raises(rs.ScenarioError, match=r"robots\[0\]\.path\.frame"):
        rs.with_overrides(_pocket(10), {"communication.latency": 2})
