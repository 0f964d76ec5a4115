"""Metrics on synthetic trajectories with values known in closed form."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from robosquad.api import simulate
from robosquad.metrics import (
    average_formation_error,
    comparison_measures,
    compute_metrics,
    control_efforts,
    formation_lost,
    formation_lost_time,
    group_errors,
    group_labels,
    group_summary,
    instantaneous_errors,
    leader_referenced_errors,
    min_surface_distance,
    path_lengths,
    roughness,
    settling_time,
)
from robosquad.scenario import load_scenario

SLOTS = np.array([[1.0, 0.0], [0.0, 0.5], [0.0, -0.5], [-1.0, 0.0]])
SLOTS = SLOTS - SLOTS.mean(axis=0)


def rigid(steps=50, heading=0.3, speed=0.2, dt=0.1, origin=(2.0, -1.0)):
    """The formation translating rigidly along ``heading``."""
    t = np.arange(steps + 1) * dt
    c, s = math.cos(heading), math.sin(heading)
    rot = np.array([[c, -s], [s, c]])
    centre = np.array(origin) + np.outer(t * speed, [c, s])
    pos = centre[:, None, :] + SLOTS @ rot.T
    th = np.full(pos.shape[:2] + (1,), heading)
    return np.concatenate([pos, th], axis=-1)


def test_rigid_formation_has_zero_error():
    pose = rigid()
    assert average_formation_error(pose, SLOTS) == pytest.approx(0.0, abs=1e-12)
    assert np.abs(leader_referenced_errors(pose, SLOTS, 0)).max() < 1e-12


def test_one_displaced_robot_gives_the_closed_form_error():
    # Moving one of n robots by delta (sideways) shifts the centroid by delta / n:
    # that robot is (n-1) delta / n from its slot, the others delta / n, so
    # E_ave = 2 (n - 1) delta / n^2.
    pose = rigid(heading=0.0)
    delta = 0.12
    pose[:, 3, 1] += delta
    n = 4
    assert average_formation_error(pose, SLOTS) == pytest.approx(
        2 * (n - 1) * delta / n**2, rel=1e-9
    )
    e = instantaneous_errors(pose, SLOTS)
    assert e.shape == (pose.shape[0] - 1, 4)


def test_metric_invariant_under_rigid_motion():
    rng = np.random.default_rng(0)
    pose = rigid(heading=0.0)
    pose[..., :2] += rng.normal(0, 0.05, pose[..., :2].shape)
    a = average_formation_error(pose, SLOTS)
    ang = 1.1
    c, s = math.cos(ang), math.sin(ang)
    moved = pose.copy()
    moved[..., 0] = c * pose[..., 0] - s * pose[..., 1] + 5.0
    moved[..., 1] = s * pose[..., 0] + c * pose[..., 1] - 3.0
    moved[..., 2] = pose[..., 2] + ang
    assert average_formation_error(moved, SLOTS) == pytest.approx(a, rel=1e-9)


def test_standing_still_keeps_the_initial_direction():
    pose = np.repeat(rigid(steps=0, heading=0.7), 5, axis=0)
    assert average_formation_error(pose, SLOTS) == pytest.approx(0.0, abs=1e-12)


def test_roughness_zero_for_steady_motion_and_positive_for_zigzag():
    pose = rigid(steps=60)
    assert roughness(pose, 0.1) < 1e-9
    zig = pose.copy()
    zig[1::2, :, 1] += 0.01
    r = roughness(zig, 0.1)
    # third difference of 0, a, 0, a, ...: a - 3*0 + 3a - 0 = 4a in magnitude
    assert r == pytest.approx(4 * 0.01 / 0.1**3, rel=1e-6)


def test_formation_lost_after_configured_blind_time():
    sees = np.ones((101, 3), dtype=bool)
    followers = np.array([False, True, True])
    assert formation_lost(sees, followers, 0.1, 2.0) is None
    sees[40:80, 2] = False  # blind from tick 40 for 40 ticks = 4 s
    assert formation_lost(sees, followers, 0.1, 5.0) is None
    t = formation_lost(sees, followers, 0.1, 2.0)
    # ticks 40..59 are 20 ticks = 2.0 s (not longer); tick 60 makes 2.1 s
    assert t == pytest.approx(6.0)


def test_settling_drift_after_a_stop_keeps_the_last_direction():
    # the group moves along +x, then stops; one robot creeps sideways by 1e-5 m per
    # step: that drift must not turn the formation frame
    moving = rigid(steps=30, heading=0.0)
    still = np.repeat(moving[-1:], 30, axis=0)
    still[:, 1, 1] += 1e-5 * np.arange(1, 31)
    pose = np.concatenate([moving, still])
    e = instantaneous_errors(pose, SLOTS)
    assert e.max() < 1e-3


# ---------------------------------------------------------------- groups (issue 9)


def march(slots, heading, speed=0.2, steps=40, dt=0.1, origin=(0.0, 0.0)):
    """``slots`` (already centred) translating rigidly along ``heading``."""
    t = np.arange(steps + 1) * dt
    c, s = math.cos(heading), math.sin(heading)
    centre = np.array(origin) + np.outer(t * speed, [c, s])
    pos = centre[:, None, :] + slots @ np.array([[c, -s], [s, c]]).T
    return np.concatenate([pos, np.full(pos.shape[:2] + (1,), heading)], axis=-1)


def test_group_labels_follow_first_records_up_to_a_group_leader():
    # 0 and 3 lead; 1 -> 0, 2 -> 1, 4 -> 3, 5 -> 2 (its first record; it may follow 4 too)
    labels = group_labels(np.array([-1, 0, 1, -1, 3, 2]))
    assert labels.tolist() == [0, 0, 0, 3, 3, 0]
    # a chain as long as the team resolves
    chain = group_labels(np.r_[-1, np.arange(99)])
    assert (chain == 0).all()
    with pytest.raises(ValueError, match="cycle"):
        group_labels(np.array([-1, 2, 1]))


def test_two_groups_holding_formation_have_zero_group_error_but_not_team_error():
    a = np.array([[0.5, 0.0], [-0.5, 0.5], [-0.5, -0.5]])
    b = np.array([[0.0, 0.6], [0.0, -0.6]])
    ga = march(a, heading=0.0, origin=(0.0, 2.0))
    gb = march(b, heading=1.2, origin=(0.0, -2.0))
    pose = np.concatenate([ga, gb], axis=1)
    # the team's slots: each group's shape, side by side, about the team centroid
    team = np.concatenate([a + [0.0, 2.0], b + [0.0, -2.0]])
    team = team - team.mean(axis=0)
    labels = np.array([0, 0, 0, 3, 3])
    eg = group_errors(pose, team, labels)
    assert np.abs(eg).max() < 1e-12
    # the two groups part ways: the whole-team frame cannot fit both
    assert average_formation_error(pose, team) > 0.1
    m = _metrics(pose, team, first_leader=np.array([-1, 0, 0, -1, 3]))
    assert [g["robots"] for g in m["groups"]] == [[0, 1, 2], [3, 4]]
    assert [g["leader"] for g in m["groups"]] == [0, 3]
    assert max(g["max_formation_error"] for g in m["groups"]) < 1e-12
    assert m["group_formation_error"] < 1e-12 < m["average_formation_error"]


def test_one_group_gives_the_team_error():
    rng = np.random.default_rng(3)
    pose = rigid(heading=0.4)
    pose[..., :2] += rng.normal(0, 0.03, pose[..., :2].shape)
    np.testing.assert_allclose(
        group_errors(pose, SLOTS, np.zeros(4, dtype=int)),
        instantaneous_errors(pose, SLOTS),
        atol=1e-12,
    )


def test_group_summary_by_hand():
    # T = 2 measurements, robots 0 and 1 in group 0, robot 2 alone in group 2
    e = np.array([[1.0, 3.0, 10.0], [2.0, 6.0, 0.0]])
    s = group_summary(e, np.array([0, 0, 2]))
    assert s["leaders"].tolist() == [0, 2]
    assert s["average"].tolist() == [3.0, 5.0]  # (1+3+2+6)/4, (10+0)/2
    assert s["max"].tolist() == [6.0, 10.0]
    assert s["per_step"].tolist() == [[2.0, 10.0], [4.0, 0.0]]
    assert s["per_robot"].tolist() == [1.5, 4.5, 5.0]
    assert s["overall"] == pytest.approx(22 / 6)


def test_group_errors_of_a_batch_equal_the_runs_one_by_one():
    rng = np.random.default_rng(5)
    runs = np.stack([rigid(heading=h) for h in (0.0, 0.5, -1.0)])
    runs[..., :2] += rng.normal(0, 0.05, runs[..., :2].shape)
    labels = np.array([0, 0, 2, 2])
    batch = group_errors(runs, SLOTS, labels)
    for r in range(3):
        np.testing.assert_allclose(batch[r], group_errors(runs[r], SLOTS, labels), atol=1e-14)
    assert group_summary(batch, labels)["average"].shape == (3, 2)


# ------------------------------------------------------ comparison measures (issue 9)


def test_settling_time_of_a_step_and_of_a_run_that_never_settles():
    dt = 0.1
    step = np.r_[np.full(30, 0.5), np.full(20, 0.01)]  # measurements 1..50
    assert settling_time(step, dt, 0.05) == pytest.approx(3.0)  # last one above: 30
    assert settling_time(np.full(10, 0.01), dt, 0.05) == 0.0
    assert math.isnan(settling_time(np.r_[np.zeros(5), 1.0], dt, 0.05))
    # a late spike resets it; a value equal to the threshold is not below it
    spike = step.copy()
    spike[44] = 0.05
    assert settling_time(spike, dt, 0.05) == pytest.approx(4.5)
    both = settling_time(np.stack([step, spike]), dt, 0.05)
    np.testing.assert_allclose(both, [3.0, 4.5])


def test_min_surface_distance_of_two_robots_approaching():
    steps = 50
    pose = np.zeros((steps + 1, 2, 3))
    x = np.r_[np.linspace(2.0, 0.5, 26), np.linspace(0.5, 2.0, 26)[1:]]
    pose[:, 1, 0] = x  # robot 1 comes to 0.5 m of robot 0 and leaves
    radii = np.array([0.15, 0.2])
    assert min_surface_distance(pose, radii) == pytest.approx(0.5 - 0.35)
    pose[:, 1, 0] = x - 0.3  # now the centres come 0.2 m apart: 0.15 m overlap
    assert min_surface_distance(pose, radii) == pytest.approx(-0.15)
    assert math.isnan(min_surface_distance(pose[:, :1], radii[:1]))


def test_min_surface_distance_equals_checking_every_pair_at_every_step():
    rng = np.random.default_rng(7)
    # random walks long enough to span several blocks, in a batch of 5 runs
    pose = np.cumsum(rng.normal(0, 0.05, (5, 70, 9, 3)), axis=1)
    pose[..., :2] += rng.uniform(-2, 2, (5, 1, 9, 2))
    radii = rng.uniform(0.1, 0.3, 9)
    i, j = np.triu_indices(9, 1)
    d = pose[..., i, :2] - pose[..., j, :2]
    brute = (np.hypot(d[..., 0], d[..., 1]) - radii[i] - radii[j]).min(axis=(-2, -1))
    np.testing.assert_allclose(min_surface_distance(pose, radii), brute, rtol=0, atol=1e-12)


def test_path_length_of_constant_speed_and_of_a_square():
    dt, v, steps = 0.1, 0.3, 40
    assert path_lengths(rigid(steps=steps, speed=v, dt=dt)) == pytest.approx(
        np.full(4, v * steps * dt)
    )
    corners = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], dtype=float)
    sides = zip(corners[:-1], corners[1:], strict=True)
    pts = np.concatenate([np.linspace(a, b, 5)[:-1] for a, b in sides])
    pose = np.zeros((len(pts) + 1, 1, 3))
    pose[:-1, 0, :2] = pts
    assert path_lengths(pose)[0] == pytest.approx(4.0)


def test_control_effort_counts_every_change_of_wheel_speed():
    w = np.zeros((21, 2, 2))
    w[1:, :, :] = np.r_[0.1, 0.2, np.full(18, 0.3)][:, None, None]  # 0 -> 0.3 m/s
    w[10:13, 1, 0] = 0.0  # robot 1 stops its left wheel for 3 ticks and restarts
    effort = control_efforts(w)
    # from rest to 0.3 on both wheels is 0.6; the stop and restart add 0.3 + 0.3
    np.testing.assert_allclose(effort, [0.6, 1.2])


def test_formation_lost_time_counts_the_ticks_lost_once():
    sees = np.ones((101, 3), dtype=bool)
    followers = np.array([False, True, True])
    assert formation_lost_time(sees, followers, 0.1, 2.0) == 0.0
    sees[40:80, 2] = False  # blind ticks 40..79: over 2 s from tick 60 to 79
    assert formation_lost_time(sees, followers, 0.1, 2.0) == pytest.approx(2.0)
    sees[50:75, 1] = False  # robot 1 over 2 s at ticks 70..74, inside the same stretch
    assert formation_lost_time(sees, followers, 0.1, 2.0) == pytest.approx(2.0)
    assert formation_lost(sees, followers, 0.1, 2.0) == pytest.approx(6.0)


def _metrics(pose, slots, **kw):
    n = pose.shape[1]
    steps = pose.shape[0]
    base = dict(
        dt=0.1,
        followers=np.arange(n) > 0,
        leader=0,
        sees_leader=np.ones((steps, n), dtype=bool),
        collisions_robot=np.zeros(steps, dtype=int),
        collisions_obstacle=np.zeros(steps, dtype=int),
        lost_after=5.0,
        wheels=np.zeros((steps, n, 2)),
        radii=np.full(n, 0.15),
    )
    base.update(kw)
    return compute_metrics(pose, slots, **base)


def test_compute_metrics_is_json_ready_with_nulls_for_undefined_values():
    pose = rigid(heading=0.0)
    pose[-1, 3, 1] += 0.5  # a jump at the last measurement: never settles
    m = _metrics(pose, SLOTS)
    json.dumps(m, allow_nan=False)
    assert m["settling_time"] is None
    # default band: 0.1 of the smallest slot distance (robots 1 and 2, 1 m apart)
    assert m["settling_threshold"] == pytest.approx(0.1)
    assert _metrics(rigid(), SLOTS)["settling_time"] == 0.0
    lone = _metrics(rigid()[:, :1], SLOTS[:1] * 0, followers=np.array([False]))
    json.dumps(lone, allow_nan=False)
    assert lone["min_surface_distance"] is None and lone["settling_time"] == 0.0


# ------------------------------------------------------------------ end to end (issue 9)

FIG29 = Path(__file__).resolve().parents[1] / "examples" / "fig29_grid6_obstacles_two_leader.yaml"


def _check_groups(m, ids):
    groups = m["groups"]
    members = [i for g in groups for i in g["robots"]]
    assert sorted(members) == sorted(ids)  # the groups partition the team
    n = len(ids)
    # every robot's mean error is one number of its group; over the team, the robot-count
    # weighted mean of the groups' E_ave is the mean of those per-robot numbers
    per_robot = [e for g in groups for e in g["per_robot_formation_error"]]
    weighted = sum(len(g["robots"]) * g["average_formation_error"] for g in groups) / n
    assert weighted == pytest.approx(sum(per_robot) / n, rel=1e-12)
    assert m["group_formation_error"] == pytest.approx(weighted, rel=1e-12)
    for g in groups:
        assert g["max_formation_error"] >= max(g["per_robot_formation_error"])
        assert len(g["per_robot_formation_error"]) == len(g["robots"])


def test_fig29_metrics_end_to_end():
    res = simulate(FIG29, steps=300)
    m = res.metrics
    json.dumps(m, allow_nan=False)
    _check_groups(m, res.robot_ids)
    # one group leader: the group is the team and its error eq. 5.1's
    (g,) = m["groups"]
    assert g["leader"] == 0
    assert g["average_formation_error"] == pytest.approx(m["average_formation_error"], rel=1e-12)
    np.testing.assert_allclose(g["per_robot_formation_error"], m["per_robot_formation_error"])
    assert g["settling_time"] == m["settling_time"]
    # no robot-robot contact was recorded, so the discs never touched; on a 1 m grid of
    # 0.3 m robots the gap cannot exceed 0.7 m
    assert m["collisions"]["robot_robot"] == 0
    assert 0 < m["min_surface_distance"] < 0.7
    # the leader heads straight for its goal at 0.3 m/s: 300 ticks of 0.1 s cover at
    # most 9 m, and it starts from rest with the acceleration limit
    leader_path = m["per_robot_path_length"][0]
    assert 8.0 < leader_path <= 9.0 + 1e-9
    assert m["control_effort"] >= 0.6 - 1e-9  # every robot gets both wheels to ~0.3 m/s
    assert m["formation_lost_time"] == 0.0 and m["formation_lost"] is None


def test_two_group_leaders_end_to_end():
    # fig. 29's grid split in two files: 1 leads its own file on a parallel lane and
    # 3, 5 follow it first (3 also keeps an eye on 2, 5 on 4, as in two-leader following)
    data = load_scenario(FIG29).model_dump(mode="json", exclude_none=True)
    robots = {r["id"]: r for r in data["robots"]}
    robots[1]["follow"] = []
    robots[1]["path"] = {"mode": "position-speed", "segments": [{"to": [24.0, -1.0], "speed": 0.3}]}
    robots[3]["follow"] = [
        {"robot": 1, "distance": 1.0, "angle": 180.0},
        {"robot": 2, "distance": 1.0, "angle": -90.0},
    ]
    robots[5]["follow"] = [
        {"robot": 3, "distance": 1.0, "angle": 180.0},
        {"robot": 4, "distance": 1.0, "angle": -90.0},
    ]
    data["simulation"]["steps"] = 300
    res = simulate(data)
    m = res.metrics
    json.dumps(m, allow_nan=False)
    _check_groups(m, res.robot_ids)
    assert [(g["leader"], g["robots"]) for g in m["groups"]] == [(0, [0, 2, 4]), (1, [1, 3, 5])]


def test_a_sweep_stores_and_summarizes_the_comparison_measures(tmp_path):
    from robosquad.sweep import load_sweep, run_sweep, summarize

    kept = [
        "average_formation_error",
        "group_formation_error",
        "settling_time",
        "min_surface_distance",
        "path_length",
        "control_effort",
        "formation_lost_time",
    ]
    base = load_scenario(FIG29).model_dump(mode="json", exclude_none=True)
    sw = load_sweep({"base": base, "steps": 60, "replicates": 2, "metrics": kept})
    run_sweep(sw, tmp_path, workers=1)
    _, mcols, (point,) = summarize(tmp_path)
    assert set(kept) <= set(mcols) and point["n"] == 2
    alone = simulate(base, steps=60).metrics  # noise-free: every seed gives this run
    for name in ("group_formation_error", "min_surface_distance", "path_length"):
        assert point[name] == pytest.approx(alone[name], rel=1e-12)
        assert point[name + ":std"] == pytest.approx(0.0, abs=1e-12)
    # 60 ticks from rest: still accelerating into formation; settled or not, the
    # fraction says which share of the runs the settling mean leaves out
    assert point["unsettled_fraction"] == (0.0 if alone["settling_time"] is not None else 1.0)


def test_model_doc_metrics_example_runs(monkeypatch, capsys):
    """docs/model.md's example of the comparison measures runs as written."""
    import re

    root = FIG29.parents[1]
    text = (root / "docs" / "model.md").read_text(encoding="utf-8")
    # the page has other python blocks (repair_after): this one prints the groups
    (block,) = [b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S)
                if "m[\"groups\"]" in b]
    monkeypatch.chdir(root)
    env: dict = {}
    exec(compile(block, "docs/model.md", "exec"), env)  # noqa: S102 - our own documentation
    m = env["m"]
    assert capsys.readouterr().out.startswith("[(0, [0, 2, 4]), (1, [1, 3, 5])]")
    # two files, each led on its own lane: the team frame also charges the files'
    # drift relative to each other (only 3's and 5's second records tie them), groups do not
    assert m["group_formation_error"] < m["average_formation_error"]


def test_comparison_measures_of_a_batch_equal_each_runs_metrics():
    rng = np.random.default_rng(11)
    runs = np.stack([rigid(heading=h) for h in (0.0, 0.8, 2.0)])
    runs[..., :2] += rng.normal(0, 0.04, runs[..., :2].shape)
    runs[2, -1, 3, 1] += 1.0  # the last run ends off its slot: never settles
    steps = runs.shape[1]
    wheels = rng.uniform(0, 0.3, (3, steps, 4, 2))
    sees = rng.random((3, steps, 4)) > 0.02
    first = np.array([-1, 0, 0, 1])
    common = dict(followers=np.arange(4) > 0, lost_after=0.2, first_leader=first)
    batch = comparison_measures(
        runs, SLOTS, dt=0.1, wheels=wheels, radii=np.full(4, 0.15), sees_leader=sees, **common
    )
    for r in range(3):
        m = _metrics(runs[r], SLOTS, wheels=wheels[r], sees_leader=sees[r], **common)
        for name, values in batch.items():
            want = np.nan if m[name] is None else m[name]
            assert values[r] == pytest.approx(want, rel=1e-12, abs=1e-15, nan_ok=True), name
    assert np.isnan(batch["settling_time"][2])


# --------------------------------------------------------------------------- a group that stops
def _formation_track(centres, angles, slots, jitter=None):
    """Poses (T+1, N, 3) of a perfect formation: slots turned by ``angles`` about the
    centroid path ``centres`` (plus an optional per-step offset of every robot)."""
    T1 = len(centres)
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    x = centres[:, 0:1] + c * slots[:, 0] - s * slots[:, 1]
    y = centres[:, 1:2] + s * slots[:, 0] + c * slots[:, 1]
    pose = np.stack([x, y, np.repeat(angles[:, None], len(slots), axis=1)], axis=-1)
    if jitter is not None:
        pose[..., :2] += jitter
    assert pose.shape[0] == T1
    return pose


def test_a_group_that_stops_keeps_its_frame():
    """Cruise along +x at 0.03 m per step, stop, and creep back 0.3 mm per step as the
    followers settle (more than STILL): the formation is perfect throughout, so E
    must stay at the creep's size, not jump to twice each slot's distance as a
    frame turned round would give."""
    slots = np.array([[1.0, 0.0], [0.0, 0.5], [0.0, -0.5], [-1.0, 0.0]])
    slots -= slots.mean(axis=0)
    cruise = [(0.03 * k, 0.0) for k in range(101)]
    creep = [(3.0 - 3e-4 * k, 0.0) for k in range(1, 51)]
    centres = np.array(cruise + creep)
    pose = _formation_track(centres, np.zeros(len(centres)), slots)
    e = instantaneous_errors(pose, slots)
    assert e.max() < 1e-9  # the creep is a rigid shift: the centroid frame follows it
    # the old rule (any displacement above STILL sets the direction) turns the frame
    # round: a check that the case really exercises the rule
    d = np.diff(centres, axis=0)
    assert (np.hypot(d[:, 0], d[:, 1])[100:] > 1e-4).all() and (d[100:, 0] < 0).all()


def test_a_group_that_pivots_in_place_and_goes_on():
    """Cruise +x, stop, turn the whole formation 90 degrees about its centroid over 30
    steps, then cruise +y: E is zero while cruising either way, and during the pivot
    it is the rotation's chord (the frame stays on the old direction)."""
    slots = np.array([[0.5, 0.0], [-0.5, 0.0], [0.0, 0.8]])
    slots -= slots.mean(axis=0)
    go = [(0.03 * k, 0.0) for k in range(60)]
    pivot = [(0.03 * 59, 0.0)] * 30
    on = [(0.03 * 59, 0.03 * k) for k in range(1, 60)]
    centres = np.array(go + pivot + on)
    angles = np.concatenate([np.zeros(60), np.linspace(0, np.pi / 2, 31)[1:],
                             np.full(59, np.pi / 2)])
    pose = _formation_track(centres, angles, slots)
    e = instantaneous_errors(pose, slots)  # rows are measurements 1..T
    assert e[:59].max() < 1e-12
    assert e[90:].max() < 1e-12  # cruising +y: the frame turned with the travel
    r = np.hypot(slots[:, 0], slots[:, 1])
    turned = angles[60:90]
    np.testing.assert_allclose(e[59:89], 2 * r * np.abs(np.sin(turned[:, None] / 2)),
                               atol=1e-12)
    # the same frame under a rigid motion of the whole scene
    th = 0.7
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    moved = pose.copy()
    moved[..., :2] = pose[..., :2] @ rot.T + np.array([5.0, -2.0])
    moved[..., 2] += th
    np.testing.assert_allclose(instantaneous_errors(moved, slots), e, atol=1e-9)


def test_group_errors_share_the_frame_rule():
    slots = np.array([[1.0, 0.0], [0.0, 0.5], [0.0, -0.5], [-1.0, 0.0]])
    slots -= slots.mean(axis=0)
    centres = np.array([(0.03 * k, 0.0) for k in range(101)]
                       + [(3.0 - 3e-4 * k, 0.0) for k in range(1, 51)])
    pose = _formation_track(centres, np.zeros(len(centres)), slots)
    from robosquad.metrics.groups import group_errors

    np.testing.assert_allclose(group_errors(pose, slots, np.zeros(4, dtype=int)),
                               instantaneous_errors(pose, slots), atol=1e-12)


# --------------------------------------------------------------------------- the stop window
def test_a_slowdown_shorter_than_the_stop_window_is_travel():
    """A perfect formation turns 45 degrees while its centroid slows to a tenth of its
    cruise for 4 steps (a swing of a slalom): it never stops, so the frame follows its
    travel and E is zero throughout; the rule before the window (``stop_steps=1``)
    froze the frame on those slow steps and scored the turn as error."""
    from robosquad.metrics.formation import STOP_STEPS

    assert STOP_STEPS > 4
    slots = np.array([[1.0, 0.0], [0.0, 0.5], [0.0, -0.5], [-1.0, 0.0]])
    slots -= slots.mean(axis=0)
    heading = np.concatenate([np.zeros(51), np.radians([10, 20, 30, 40]), np.full(40, np.pi / 4)])
    speed = np.where((np.arange(len(heading)) > 50) & (np.arange(len(heading)) < 55), 0.003, 0.03)
    steps = np.stack([speed * np.cos(heading), speed * np.sin(heading)], axis=1)[1:]
    centres = np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])
    pose = _formation_track(centres, heading, slots)
    assert instantaneous_errors(pose, slots).max() < 1e-9
    assert instantaneous_errors(pose, slots, stop_steps=1).max() > 0.1


def test_a_stop_in_the_middle_keeps_the_frame_and_travel_resumes():
    """Cruise +x, stop for 2 s with the centroid creeping back 0.3 mm a step, cruise on:
    the stop is longer than the window, so the frame stays on +x; the same with the
    rule off (``stop_steps=0``) turns it round."""
    slots = np.array([[0.5, 0.0], [-0.5, 0.0], [0.0, 0.8]])
    slots -= slots.mean(axis=0)
    go = [(0.03 * k, 0.0) for k in range(50)]
    back = [(0.03 * 49 - 3e-4 * k, 0.0) for k in range(1, 21)]
    on = [(0.03 * 49 - 3e-4 * 20 + 0.03 * k, 0.0) for k in range(1, 40)]
    centres = np.array(go + back + on)
    pose = _formation_track(centres, np.zeros(len(centres)), slots)
    assert instantaneous_errors(pose, slots).max() < 1e-9
    r = np.hypot(slots[:, 0], slots[:, 1])
    assert instantaneous_errors(pose, slots, stop_steps=0).max() == pytest.approx(2 * r.max())


def test_travelling_stop_runs():
    """The window rule on hand-made displacements: cruise 1.0, slow runs of 3 and 12 in
    the middle and one at the end; along either axis of a 2-D array alike."""
    from robosquad.metrics.formation import travelling

    step = np.ones(40)
    step[5:8] = 0.01  # 3 slow: travel
    step[15:27] = 0.01  # 12 slow: a stop
    step[37:] = 0.01  # slow to the end: a stop
    got = travelling(step, stop_steps=10)
    want = np.ones(40, dtype=bool)
    want[15:27] = want[37:] = False
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(travelling(step, stop_steps=1), step > 0.2)
    np.testing.assert_array_equal(travelling(step, stop_steps=0), step > 1e-4)
    both = np.stack([step, np.ones(40)])
    np.testing.assert_array_equal(travelling(both, axis=-1, stop_steps=10)[0], want)
    np.testing.assert_array_equal(travelling(both.T, axis=0, stop_steps=10)[:, 0], want)
    assert travelling(both.T, axis=0, stop_steps=10)[:, 1].all()


def test_model_doc_frame_rule_example(capsys):
    """docs/model.md's slalom, stop and pivot run as written and print what its comments
    say; and what the rule is for: on the stop the window agrees with the rule without it
    and the frame without a stop rule turns round (several times the error), on the
    slalom the window changes nothing against no stop rule."""
    import re
    import textwrap

    root = FIG29.parents[1]
    text = (root / "docs" / "model.md").read_text(encoding="utf-8")
    (block,) = [textwrap.dedent(b) for b in re.findall(r"```python\n(.*?)```", text, flags=re.S)
                if "stop_steps" in b]
    exec(compile(block, "docs/model.md", "exec"), {})  # noqa: S102 - our own documentation
    got = {line.split(" ", 1)[0]: json.loads(line.split(" ", 1)[1])
           for line in capsys.readouterr().out.splitlines()}
    promised = {m.group(1): json.loads(m.group(2))
                for m in re.finditer(r"# (\w+) (\[[^\]]*\])", block)}
    assert got == promised
    off, before, window = got["stop"]
    assert window == before and off > 20 * window
    off, before, window = got["slalom"]
    assert window == off and before != off


def test_a_group_in_its_own_frame_is_measured_in_it_and_along_its_motion_apart():
    """A group walking with its shape turned round (its frame reversed, as after a
    turn-round in the group's frame): in the frame it steers by (the heading at its
    leader's column of ``frame``) every robot is in its slot; along the motion each robot
    reads the slot opposite its own about the centroid, twice its slot's distance from
    it, which ``along_motion`` reports, as the mapping without ``frame`` does."""
    heading = 0.3
    pose = rigid(heading=heading)
    c, s = math.cos(heading), math.sin(heading)
    centre = pose[:, :, :2].mean(axis=1)
    pose[:, :, :2] = centre[:, None, :] - SLOTS @ np.array([[c, -s], [s, c]]).T
    steps, n = pose.shape[:2]
    frame = np.full((steps, n), np.nan)
    frame[:, 0] = heading + math.pi  # the shape faces against the motion
    frame[:, 2] = 5.0  # not a group leader's column: not read
    turned = float(np.mean(2 * np.hypot(*SLOTS.T)))
    m = _metrics(pose, SLOTS, frame=frame)
    json.dumps(m, allow_nan=False)
    assert m["average_formation_error"] == pytest.approx(0.0, abs=1e-12)
    assert m["groups"][0]["average_formation_error"] == pytest.approx(0.0, abs=1e-12)
    assert m["settling_time"] == 0.0
    along = m["along_motion"]
    assert along["average_formation_error"] == pytest.approx(turned, rel=1e-12)
    assert along["max_formation_error"] == pytest.approx(2 * np.hypot(*SLOTS.T).max(), rel=1e-12)
    # the leader-referenced slots turned by the frame too: its followers are in them,
    # where by the leader's heading each is twice its offset from the leader away
    assert m["leader_referenced_error"] == pytest.approx(0.0, abs=1e-12)
    assert m["slot_lag"] == pytest.approx(0.0, abs=1e-12)
    offsets = 2 * np.hypot(*(SLOTS[1:] - SLOTS[0]).T)
    assert along["leader_referenced_error"] == pytest.approx(offsets.mean(), rel=1e-12)
    plain = _metrics(pose, SLOTS)
    assert "along_motion" not in plain and plain["settling_time"] is None
    assert along == {k: plain[k] for k in along}
    # no heading at the leader's column: the mapping without frame, to the bit
    frame[:, 0] = np.nan
    assert _metrics(pose, SLOTS, frame=frame) == plain
    # the functions: the team's E_it in the frame, and a group's by its leader's column
    frame[:, 0] = heading + math.pi
    assert np.abs(instantaneous_errors(pose, SLOTS, frame=frame[:, 0])).max() < 1e-12
    labels = np.zeros(n, dtype=np.intp)
    assert np.abs(group_errors(pose, SLOTS, labels, frame=frame)).max() < 1e-12
    assert np.abs(group_errors(pose, SLOTS, labels) - 2 * np.hypot(*SLOTS.T)).max() < 1e-12
    # with robots out of the formation (events): the frame of those in, turned alike
    mask = np.ones((steps, n), dtype=bool)
    mask[20:, 3] = False
    mm = _metrics(pose, SLOTS, frame=frame, in_formation=mask)
    assert mm["average_formation_error"] == pytest.approx(0.0, abs=1e-12)
    masked = _metrics(pose, SLOTS, in_formation=mask)
    assert masked["average_formation_error"] > 1.0  # turned round along the motion
    assert mm["along_motion"] == {k: masked[k] for k in mm["along_motion"]}
    e = instantaneous_errors(pose, SLOTS, mask, frame=frame[:, 0])
    assert np.nanmax(np.abs(e)) < 1e-12 and np.isnan(e[19:, 3]).all()


def test_model_doc_frame_the_group_steers_by_example(monkeypatch, capsys):
    """docs/model.md's example of the frame the group steers by runs as written and
    prints what its comment says (the pocket map with the defaults, about 3 s)."""
    import re
    import textwrap

    root = FIG29.parents[1]
    text = (root / "docs" / "model.md").read_text(encoding="utf-8")
    (block,) = [textwrap.dedent(b) for b in re.findall(r"```python\n(.*?)```", text, flags=re.S)
                if "along_motion" in b]
    monkeypatch.chdir(root)
    exec(compile(block, "docs/model.md", "exec"), {})  # noqa: S102 - our own documentation
    promised = re.search(r"# ([\d.]+ [\d.]+):", block)
    assert promised is not None
    assert capsys.readouterr().out.strip() == promised.group(1)
