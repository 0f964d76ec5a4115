"""The viewer's live metrics: step-by-step numbers equal the batch metrics of the same run,
the chart series is decimated, and pages get O(groups) numbers at a bounded rate."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from robosquad.api import simulate
from robosquad.viewer import ViewerConfig, ViewerServer
from robosquad.viewer.metrics_stream import LISTED_GROUPS, LiveMetrics, MetricsFeed
from tests.test_viewer_support import column3, grid
from tests.test_viewer_ws import FakeClock, run_clock_for


def two_groups(steps: int = 220) -> dict:
    """Two groups marching apart in different directions; the second group's leader
    drives into a box with avoidance off, so there are obstacle collisions, and one
    follower starts beyond sensor range of its leader (it sees nobody at first)."""
    return {
        "schema_version": 1,
        "name": "two groups",
        "simulation": {"dt": 0.1, "steps": steps, "seed": 3},
        "sensing": {"robot": {"range": 3.0}},
        "world": {"obstacles": [{"polygon": [[3, -6.3], [5, -6.3], [5, -3.7], [3, -3.7]]}]},
        "robots": [
            {"id": 0, "pose": [0, 0, 0],
             "path": {"mode": "speed-time", "segments": [
                 {"speed": 0.3, "duration": 8}, {"speed": 0.3, "turn_rate": 10, "duration": 9},
                 {"speed": 0, "duration": 5}]}},
            {"id": 1, "pose": [-1, 0.2, 0], "follow": [{"robot": 0, "distance": 1, "angle": 180}]},
            {"id": 2, "pose": [-5, 0, 0], "follow": [{"robot": 1, "distance": 1, "angle": 180}]},
            {"id": 10, "pose": [0, -5, 0], "behaviors": {"avoid": False},
             "path": {"mode": "position-speed", "segments": [{"to": [6, -5], "speed": 0.4}]}},
            {"id": 11, "pose": [-1, -5.3, 0], "behaviors": {"avoid": False},
             "follow": [{"robot": 10, "distance": 1, "angle": 180}]},
        ],
    }


class StandInPage:
    """A stand-in for a connected page (the feed remembers pages by weak reference)."""


def drive(viewer: ViewerServer, chunks) -> None:
    for n in chunks:
        viewer.session.advance(n)


def causal_errors(traj: np.ndarray, slots: np.ndarray, members: np.ndarray) -> np.ndarray:
    """(T, M) eq. 5.1's E_it for the robots ``members`` in their own frame, written out
    step by step: origin on their centroid, turned to its displacement when that is
    above 0.1 mm and above a fifth of the 90th percentile of the displacements so far,
    else kept (before any, the members' mean initial heading)."""
    p = traj[:, members]
    rel = slots[members] - slots[members].mean(axis=0)
    phi = math.atan2(np.sin(p[0, :, 2]).sum(), np.cos(p[0, :, 2]).sum())
    seen, out = [], []
    for t in range(1, len(p)):
        c0, c1 = p[t - 1, :, :2].mean(axis=0), p[t, :, :2].mean(axis=0)
        d = float(np.hypot(*(c1 - c0)))
        seen.append(d)
        if d > 1e-4 and d > 0.2 * np.percentile(seen, 90):
            phi = math.atan2(c1[1] - c0[1], c1[0] - c0[0])
        rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
        out.append(np.hypot(*(p[t, :, :2] - c1 - rel @ rot.T).T))
    return np.array(out)


def test_step_by_step_numbers_follow_eq_5_1_with_the_cruise_so_far():
    scen = two_groups()
    viewer = ViewerServer(scen, examples={})
    # uneven chunks: the numbers must not depend on how steps are grouped per frame
    drive(viewer, [1, 7, 13, 1, 50, 148])
    live = viewer.session.live
    assert live.steps == 220 == viewer.session.sim.steps_done
    res = simulate(scen)
    assert np.array_equal(viewer.session.sim.pose, res.trajectory[-1])
    team = causal_errors(res.trajectory, res.formation, np.arange(5))
    s = live.summary()
    assert s["error"] == pytest.approx(team[-1].mean(), rel=1e-9)
    assert live.average == pytest.approx(team.mean(), rel=1e-9)
    for k in range(5):
        assert live.robot(k)["average_error"] == pytest.approx(team[:, k].mean(), rel=1e-9)
    for g, members in enumerate([np.array([0, 1, 2]), np.array([3, 4])]):
        eg = causal_errors(res.trajectory, res.formation, members)
        assert s["groups"][g]["leader"] == [0, 10][g] and s["groups"][g]["robots"] == len(members)
        assert s["groups"][g]["error"] == pytest.approx(eg[-1].mean(), rel=1e-9)
        assert s["groups"][g]["average"] == pytest.approx(eg.mean(), rel=1e-9)
        assert live.robot(int(members[-1]))["group_error"] == pytest.approx(eg[-1, -1], rel=1e-9)
    # collisions begun so far, and who sees a leader at the last step: as the run's
    m = res.metrics
    assert m["collisions"]["robot_obstacle"] > 0, "the scenario is meant to collide"
    assert s["collisions"]["robot_obstacle"] == m["collisions"]["robot_obstacle"]
    assert s["collisions"]["robot_robot"] == m["collisions"]["robot_robot"]
    followers = np.array([False, True, True, False, True])
    assert s["visible"]["followers"] == 3
    assert s["visible"]["followers_seeing"] == int(res.sees_leader[-1][followers].sum())


def test_a_run_at_one_speed_ends_with_the_batch_e_ave():
    """Where the cruise displacement so far is the run's (a leader at one speed from
    the start), the live E_ave is the run's metric."""
    scen = column3(steps=120)
    scen["robots"][0]["path"] = {"mode": "speed-time", "segments": [{"speed": 0.3, "duration": 20}]}
    viewer = ViewerServer(scen, examples={})
    drive(viewer, [120])
    m = simulate(scen).metrics
    assert viewer.session.live.average == pytest.approx(m["average_formation_error"], rel=1e-9)
    assert viewer.session.live.summary()["groups"][0]["average"] == pytest.approx(
        m["groups"][0]["average_formation_error"], rel=1e-9
    )


def test_sensing_counts_follow_the_steps():
    viewer = ViewerServer(two_groups(), examples={})
    s0 = viewer.session.live.summary()
    # before any step nothing has been sensed: the page shows a dash, not a zero
    assert s0["visible"]["followers_seeing"] is None and s0["groups"][0]["seeing"] is None
    viewer.session.advance(1)
    info = viewer.session.last_info
    s1 = viewer.session.live.summary()
    # robot 2 starts 4 m behind robot 1, beyond the 3 m sensor range
    assert not info.sees_leader[0, 2]
    assert s1["visible"]["edges"] == 3
    assert s1["visible"]["edges_visible"] == int(info.leader_visible[0].sum()) < 3
    assert s1["visible"]["edges_in_range"] == int(info.leader_in_range[0].sum())
    assert s1["groups"][0]["seeing"] == 1 and s1["groups"][0]["followers"] == 2


def test_the_series_is_decimated_to_bucket_means_of_the_per_step_errors():
    scen = column3(steps=300)
    viewer = ViewerServer(scen, examples={}, config=ViewerConfig(chart_points=16))
    live = viewer.session.live
    drive(viewer, [300])
    # 300 steps into at most 16 points: the stride doubled until they fit
    assert len(live.series) < 16 and live.stride == 32
    assert live.revision == 5  # 1 -> 2 -> 4 -> 8 -> 16 -> 32
    res = simulate(scen)
    team = causal_errors(res.trajectory, res.formation, np.arange(3)).mean(axis=1)  # 1..300
    for k, point in enumerate(live.series):
        step, t, mean, peak = point[:4]
        bucket = team[k * 32 : (k + 1) * 32]
        assert step == (k + 1) * 32 and t == pytest.approx(step * 0.1)
        assert mean == pytest.approx(bucket.mean(), rel=1e-9)
        assert peak == pytest.approx(bucket.max(), rel=1e-12)
        assert point[4] == pytest.approx(bucket.mean(), rel=1e-9)  # the one group = the team


def test_a_page_gets_new_points_only_and_o_groups_numbers():
    viewer = ViewerServer(column3(steps=1000), examples={})
    s, feed, page = viewer.session, MetricsFeed(10.0), StandInPage()
    s.advance(5)
    m1 = s.metrics_message(feed, page, None, 0.0)
    assert m1["series"]["replace"] and [p[0] for p in m1["series"]["points"]] == [1, 2, 3, 4, 5]
    s.advance(3)
    assert not feed.due(page, 0.05, s.sim.steps_done, s.epoch)  # 10 a second at most
    assert feed.due(page, 0.1, s.sim.steps_done, s.epoch)
    m2 = s.metrics_message(feed, page, 1, 0.1)
    assert not m2["series"]["replace"] and [p[0] for p in m2["series"]["points"]] == [6, 7, 8]
    assert m2["selected"]["id"] == 1 and m2["selected"]["error"] == s.live.robot(1)["error"]
    s.reset()  # a new epoch: the page gets the (empty) series afresh
    m3 = s.metrics_message(feed, page, None, 0.2)
    assert m3["series"]["replace"] and m3["series"]["points"] == [] and m3["step"] == 0

    # the size of a message does not grow with the robots (1,000 robots vs 100)
    def size(rows, cols):
        v = ViewerServer(grid(rows, cols), examples={})
        v.session.advance(2)
        msg = v.session.metrics_message(MetricsFeed(), StandInPage(), None, 0.0)
        msg["series"]["points"] = []
        return len(json.dumps(msg))

    assert size(25, 40) < 1.1 * size(10, 10)


def test_many_groups_are_listed_up_to_a_bound():
    n = LISTED_GROUPS + 30
    live = LiveMetrics(np.zeros((n, 2)), -np.ones(n), np.zeros(n, bool), list(range(n)))
    live.reset(np.zeros((n, 3)), 0)
    s = live.summary()
    assert s["groups_total"] == n and len(s["groups"]) == LISTED_GROUPS


def test_the_clock_loop_sends_metrics_at_the_set_rate_with_every_step_once():
    clock = FakeClock()
    cfg = ViewerConfig(speed=32, max_fps=64, metrics_hz=4)
    viewer = ViewerServer(column3(steps=100_000), examples={}, config=cfg, clock=clock)
    viewer.session.start()
    sink = run_clock_for(viewer, clock, 2.0)
    msgs = [m for m in sink.json if m["type"] == "metrics"]
    # the first state, then every 1/4 s of clock time: 2 s -> 9 messages
    assert len(msgs) == 9
    steps = [p[0] for m in msgs for p in m["series"]["points"]]
    assert steps == list(range(1, 65))  # every step's point, each once
    assert msgs[-1]["average"] == viewer.session.live.average


def test_updating_ten_thousand_robots_is_cheap_next_to_a_step():
    """Measured, not asserted against the clock beyond a generous bound: the metrics'
    share of a step for 10,000 robots (printed)."""
    viewer = ViewerServer(grid(100, 100), examples={})
    s = viewer.session
    s.advance(1)
    info, pose = s.last_info, s.sim.pose
    live = s.live
    t0 = time.perf_counter()
    for _ in range(10):
        live.update(pose, info, s.sim.time, 0.1)
    per_update = (time.perf_counter() - t0) / 10 * 1000
    msg = s.metrics_message(MetricsFeed(), StandInPage(), None, 0.0)
    print(f"live metrics, 10,000 robots: {per_update:.2f} ms per step, "
          f"message {len(json.dumps(msg))} bytes")
    assert per_update < 250


def test_a_group_in_its_own_frame_is_measured_live_as_the_run_is():
    """A group turning round in its own frame (``path.frame: group``, 40 s): the live
    numbers take the frame it steers by after each step, as the run's metrics do, so
    the live E_ave is the run's, not the error along the motion."""
    from tests.test_navigation_frame import _pocket

    sc = _pocket(400)
    viewer = ViewerServer(sc.model_dump(mode="json", exclude_none=True), examples={})
    drive(viewer, [150, 250])
    m = simulate(sc).metrics
    live = viewer.session.live
    assert live.average == pytest.approx(m["average_formation_error"], rel=1e-9)
    assert live.summary()["groups"][0]["average"] == pytest.approx(
        m["groups"][0]["average_formation_error"], rel=1e-9)
    assert abs(live.average - m["along_motion"]["average_formation_error"]) > 0.01
