"""Formation metrics over the robots in the formation (issue 11).

After a ``fail`` or before a ``join`` a robot is out of the formation; the metrics take a
per-step mask and leave it out of the centroid, the direction of motion, the slots'
centroid and every mean. The hand-built trajectories below are perfect formations, so
whatever the mask keeps must score exactly zero: that is the independent expectation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosquad.api import simulate
from robosquad.engine import Engine
from robosquad.metrics import (
    average_formation_error,
    comparison_measures,
    compute_metrics,
    group_errors,
    group_summary,
    instantaneous_errors,
    motion_directions,
)
from robosquad.scenario import load_scenario
from robosquad.scenario.events import event_tick

# a wedge of three about its slots' centroid (0, 0)
SLOTS = np.array([[0.5, 0.5], [0.5, -0.5], [-1.0, 0.0]])
HEADING = math.radians(30.0)
SPEED = 0.1  # m per step


def perfect(steps: int, slots: np.ndarray = SLOTS, heading: float = HEADING) -> np.ndarray:
    """(steps + 1, N, 3): the slots' frame marching straight along ``heading``."""
    c, s = math.cos(heading), math.sin(heading)
    t = np.arange(steps + 1)[:, None]
    x = SPEED * t * c + c * slots[:, 0] - s * slots[:, 1]
    y = SPEED * t * s + s * slots[:, 0] + c * slots[:, 1]
    return np.stack([x, y, np.full_like(x, heading)], axis=-1)


def stopped_at(pose: np.ndarray, robot: int, step: int) -> tuple[np.ndarray, np.ndarray]:
    """The trajectory with ``robot`` frozen from ``step`` on, and the mask that drops it
    after that step (the row of the tick it failed before still counts)."""
    p = pose.copy()
    p[step + 1:, robot] = p[step, robot]
    mask = np.ones(p.shape[:2], dtype=bool)
    mask[step + 1:, robot] = False
    return p, mask


def test_a_stopped_robot_masked_out_leaves_a_perfect_formation_at_zero():
    pose, mask = stopped_at(perfect(30), robot=2, step=10)
    plain = instantaneous_errors(pose, SLOTS)
    masked = instantaneous_errors(pose, SLOTS, mask)
    # unmasked: the stopped robot drags the centroid, everyone's error grows
    assert np.all(plain[10:, 2][1:] > plain[10:, 2][:-1])
    assert plain[-1].min() > 0.3
    # masked: the two that go on are exactly on their slots, the stopped one is undefined
    assert np.all(np.isnan(masked[10:, 2]))  # measurement t is row t + 1
    assert np.all(np.isfinite(masked[:10]))
    assert np.nanmax(np.abs(masked)) < 1e-12
    assert average_formation_error(pose, SLOTS, mask) < 1e-12
    assert average_formation_error(pose, SLOTS) > 0.3
    # the direction stays the march's (the frozen robot moves no centroid)
    assert np.allclose(motion_directions(pose, mask), HEADING, atol=1e-12)


def test_where_a_masked_out_robot_is_does_not_matter():
    pose, mask = stopped_at(perfect(20), robot=0, step=5)
    far = pose.copy()
    far[6:, 0, :2] = [1e3, -7e2]  # vanished: wherever its last pose says
    a = instantaneous_errors(pose, SLOTS, mask)
    b = instantaneous_errors(far, SLOTS, mask)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    assert np.nanmax(np.abs(a - b)) == 0.0


def test_a_robot_that_joins_later_counts_from_its_join():
    pose = perfect(25)
    pose[:8, 1, :2] = [40.0, 40.0]  # absent, parked far away, until it appears on its slot
    mask = np.ones(pose.shape[:2], dtype=bool)
    mask[:8, 1] = False
    e = instantaneous_errors(pose, SLOTS, mask)
    assert np.all(np.isnan(e[:7, 1])) and np.all(np.isfinite(e[7:, 1]))
    assert np.nanmax(np.abs(e)) < 1e-12
    assert instantaneous_errors(pose, SLOTS)[:7].min() > 10.0  # counted, it is far off
    m = compute_metrics(pose, SLOTS, **_plain_args(pose), in_formation=mask)
    assert m["average_formation_error"] < 1e-12
    assert m["per_robot_formation_error"][1] < 1e-12


def _plain_args(pose: np.ndarray) -> dict:
    T1, n = pose.shape[:2]
    return {
        "dt": 0.1,
        "followers": np.arange(n) > 0,
        "leader": 0,
        "sees_leader": np.ones((T1, n), dtype=bool),
        "collisions_robot": np.zeros(T1, dtype=np.int64),
        "collisions_obstacle": np.zeros(T1, dtype=np.int64),
        "lost_after": 5.0,
    }


def test_compute_metrics_with_a_failure_means_over_the_pairs_in_the_formation():
    # robot 1 drifts off its slot by 0.2 m sideways throughout; robot 2 stops at step 10
    pose, mask = stopped_at(perfect(30), robot=2, step=10)
    n_in = mask[1:].sum()
    off = np.array([-math.sin(HEADING), math.cos(HEADING)]) * 0.2
    drift = pose.copy()
    drift[:, 1, :2] += off
    m = compute_metrics(drift, SLOTS, **_plain_args(drift), in_formation=mask)
    e = instantaneous_errors(drift, SLOTS, mask)
    assert m["average_formation_error"] == pytest.approx(np.nansum(e) / n_in, rel=1e-12)
    # while all three are in, the offset splits 2:1 about the centroid (0.2 * 2/3 for
    # robot 1, 0.2 / 3 for the others); with two, 0.1 each: a known mean
    expect = (10 * (0.2 * 2 / 3 + 2 * 0.2 / 3) + 20 * (2 * 0.1)) / n_in
    assert m["average_formation_error"] == pytest.approx(expect, rel=1e-9)
    assert m["max_formation_error"] == pytest.approx(0.2 * 2 / 3, rel=1e-9)
    # robot 2's error is that of its ten steps in the formation: 0.2 / 3
    assert m["per_robot_formation_error"][2] == pytest.approx(0.2 / 3, rel=1e-9)
    assert m["group_formation_error"] == pytest.approx(expect, rel=1e-9)


def test_a_robot_never_in_the_formation_has_a_null_error():
    pose = perfect(10)
    mask = np.ones(pose.shape[:2], dtype=bool)
    mask[:, 2] = False
    m = compute_metrics(pose, SLOTS, **_plain_args(pose), in_formation=mask)
    assert m["per_robot_formation_error"][2] is None
    assert m["groups"][0]["per_robot_formation_error"][2] is None
    assert m["average_formation_error"] < 1e-12


def test_groups_each_count_their_own_members_in_the_formation():
    # two wedges side by side, each its own group (leaders 0 and 3); robot 5 stops
    slots = np.concatenate([SLOTS + [0.0, 3.0], SLOTS + [0.0, -3.0]])
    labels = np.array([0, 0, 0, 3, 3, 3])
    pose, mask = stopped_at(perfect(30, slots), robot=5, step=12)
    plain = group_errors(pose, slots, labels)
    masked = group_errors(pose, slots, labels, mask)
    assert np.nanmax(np.abs(masked)) < 1e-12
    assert np.all(np.isnan(masked[12:, 5]))
    assert plain[-1, 3:].min() > 0.3 and np.abs(plain[:, :3]).max() < 1e-12
    gs = group_summary(masked, labels)
    assert np.all(gs["average"] < 1e-12) and np.all(gs["max"] < 1e-12)
    assert np.all(np.isfinite(gs["per_step"]))
    # a batch of two runs, the mask per run: the same numbers run by run
    both = group_errors(np.stack([pose, perfect(30, slots)]), slots, labels,
                        np.stack([mask, np.ones_like(mask)]))
    assert np.array_equal(np.isnan(both[0]), np.isnan(masked))
    assert np.nanmax(np.abs(both)) < 1e-12


def test_a_group_with_nobody_in_has_undefined_numbers():
    e = np.full((4, 3), np.nan)
    e[:, :2] = 0.5
    gs = group_summary(e, np.array([0, 0, 2]))
    assert np.allclose(gs["average"][0], 0.5) and np.isnan(gs["average"][1])
    assert np.isnan(gs["max"][1]) and np.all(np.isnan(gs["per_step"][:, 1]))
    assert np.isnan(gs["per_robot"][2]) and gs["overall"] == pytest.approx(0.5)


# --------------------------------------------------------------------------- runs
def grid6(events):
    return {
        "schema_version": 1,
        "simulation": {"steps": 100},
        "formation": {"template": "grid", "rows": 3, "cols": 2, "spacing": 1.0},
        "follow": {"template": "two-leader"},
        "robots": [{"id": 0, "path": {"template": "1", "length": 10, "speed": 0.3}}],
        "events": events,
    }


def test_the_record_marks_failed_vanished_and_joining_robots():
    d = grid6([{"at": 3, "fail": {"robots": [3], "mode": "stop"}},
               {"at": 5, "fail": {"robots": [4], "mode": "vanish"}},
               {"at": 4, "join": {"robot": 5}}])
    rec = Engine(load_scenario(d), seeds=[1, 2]).run()
    k3, k4, k5 = (event_tick(t, 0.1) for t in (3, 5, 4))
    m = rec.in_formation
    assert m.shape == (101, 2, 6)
    assert m[:, :, :3].all()
    # the event before tick k + 1 takes the robot out (or in) from row k + 1 on
    assert m[: k3 + 1, :, 3].all() and not m[k3 + 1:, :, 3].any()
    assert m[: k4 + 1, :, 4].all() and not m[k4 + 1:, :, 4].any()
    assert not m[: k5 + 1, :, 5].any() and m[k5 + 1:, :, 5].all()


def test_no_events_means_everyone_and_the_numbers_of_no_mask():
    sc = load_scenario("examples/fig29_grid6_obstacles_two_leader.yaml")
    res = simulate(sc, steps=150)
    assert res.in_formation.shape == res.trajectory.shape[:2] and res.in_formation.all()
    first = {r.id: k for k, r in enumerate(sc.robots)}
    args = dict(
        dt=res.dt, followers=np.array([bool(r.follow) for r in sc.robots]), leader=0,
        sees_leader=res.sees_leader, collisions_robot=res.collisions_robot,
        collisions_obstacle=res.collisions_obstacle, lost_after=sc.metrics.lost_after,
        wheels=res.wheel_speeds,
        first_leader=np.array([first[r.follow[0].robot] if r.follow else -1
                               for r in sc.robots]),
    )
    plain = compute_metrics(res.trajectory, res.formation, **args)
    ones = compute_metrics(res.trajectory, res.formation, **args,
                           in_formation=np.ones(res.in_formation.shape, dtype=bool))
    assert ones == plain  # bit for bit: the same path


@pytest.fixture(scope="module")
def grid12():
    return simulate("examples/events_grid12_failure.yaml")


def test_grid12_failure_error_is_that_of_the_robots_that_carried_on(grid12):
    res = grid12
    ids = res.robot_ids
    k = event_tick(20, res.dt)
    assert not res.in_formation[k + 1:, ids.index(4)].any()
    assert res.in_formation.sum() == res.in_formation.size - (res.steps - k)
    sc = res.scenario
    index = {r.id: j for j, r in enumerate(sc.robots)}
    args = dict(
        dt=res.dt, followers=np.array([bool(r.follow) for r in sc.robots]), leader=0,
        sees_leader=res.sees_leader, collisions_robot=res.collisions_robot,
        collisions_obstacle=res.collisions_obstacle, lost_after=sc.metrics.lost_after,
        first_leader=np.array([index[r.follow[0].robot] if r.follow else -1
                               for r in sc.robots]),
    )
    masked = res.metrics["average_formation_error"]
    plain = compute_metrics(res.trajectory, res.formation, **args)["average_formation_error"]
    # docs/model.md measured 0.64 m unmasked, most of it the stopped robot; the robots
    # that carried on are within 0.2 m of their slots 14 s after the failure
    assert plain > 0.4
    assert masked < 0.1 and masked < plain / 5
    # the stopped robot's own error covers its 20 s in the formation, a tidy grid
    assert res.metrics["per_robot_formation_error"][ids.index(4)] < 0.1
    # the batch measures agree with the run's metrics
    cm = comparison_measures(
        res.trajectory[None], res.formation, dt=res.dt, wheels=res.wheel_speeds[None],
        radii=np.full(len(ids), 0.15), sees_leader=res.sees_leader[None],
        followers=args["followers"], lost_after=args["lost_after"],
        first_leader=args["first_leader"], in_formation=res.in_formation[None])
    assert cm["average_formation_error"][0] == pytest.approx(masked, rel=1e-9)
    assert cm["group_formation_error"][0] == pytest.approx(
        res.metrics["group_formation_error"], rel=1e-9)


def test_model_doc_example_of_the_mask_runs(monkeypatch, capsys):
    """docs/model.md's example in "Events and repair" runs and prints what it says."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    text = (root / "docs" / "model.md").read_text(encoding="utf-8")
    (block,) = [b for b in re.findall(r"```py(?:thon)?\n(.*?)```", text, flags=re.S)
                if "in_formation" in b]
    monkeypatch.chdir(root)
    exec(compile(block, "docs/model.md", "exec"), {})  # noqa: S102 - our own documentation
    out = capsys.readouterr().out.splitlines()
    promised = [line.split("#")[1].strip() for line in block.splitlines() if "# " in line
                and line.startswith("print")]
    assert out == promised


def test_a_mask_of_the_wrong_shape_is_refused_clearly():
    pose = perfect(5)
    with pytest.raises(ValueError, match=r"in_formation: expected shape \(6, 3\)"):
        instantaneous_errors(pose, SLOTS, np.zeros((5, 3), dtype=bool))
    with pytest.raises(ValueError, match=r"in_formation: expected shape \(6, 3\)"):
        compute_metrics(pose, SLOTS, **_plain_args(pose), in_formation=np.ones((6, 2), bool))


def test_a_run_in_pieces_knows_who_failed_before_it():
    from robosquad.api import Simulation

    sim = Simulation(grid6([]))
    first = sim.run(30)
    sim.apply({"fail": {"robots": [2], "mode": "stop"}})
    second = sim.run(40)
    assert first.in_formation.all()
    # the second piece starts after the failure: robot 2 is out from its row 0 on
    k = sim.robot_ids.index(2)
    assert not second.in_formation[:, k].any()
    assert np.delete(second.in_formation, k, axis=1).all()
    assert second.metrics["per_robot_formation_error"][k] is None
