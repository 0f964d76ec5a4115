"""The metrics of a batch in array passes over the replica axis (metrics.batch_metrics)
against the per-run path (compute_metrics), run by run, to 1e-12."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosquad.api import simulate_batch
from robosquad.bench import grid6, lattice_team
from robosquad.engine import Engine
from robosquad.metrics import batch_metrics, compute_metrics, min_surface_distance
from robosquad.scenario import load_scenario
from robosquad.scenario.formation import formation_slots


def _close(a, b, where=""):
    """Nested metric mappings equal: same keys and nulls, integers exact, floats to 1e-12
    (absolute, or relative for large values); the count of floats not the same bits."""
    if isinstance(a, dict):
        assert set(a) == set(b), where
        return sum(_close(a[k], b[k], f"{where}.{k}") for k in a)
    if isinstance(a, list):
        assert len(a) == len(b), where
        return sum(_close(x, y, f"{where}[{i}]") for i, (x, y) in enumerate(zip(a, b, strict=True)))
    if a is None or b is None or isinstance(a, bool | int | str):
        assert a == b and type(a) is type(b), (where, a, b)
        return 0
    if math.isnan(a) or math.isnan(b):
        assert math.isnan(a) and math.isnan(b), (where, a, b)
        return 0
    assert abs(a - b) <= 1e-12 * max(1.0, abs(a)), (where, a, b)
    return int(a != b)


def _per_run(sc, res):
    """compute_metrics of each result alone, as the per-replica path computes it."""
    index = {rb.id: k for k, rb in enumerate(sc.robots)}
    first = np.array([index[rb.follow[0].robot] if rb.follow else -1 for rb in sc.robots])
    radii = np.array([sc.physics_of(rb).diameter / 2 for rb in sc.robots])
    return [
        compute_metrics(
            r.trajectory, formation_slots(sc), dt=sc.simulation.dt,
            followers=np.array([bool(rb.follow) for rb in sc.robots]),
            leader=next(k for k, rb in enumerate(sc.robots) if not rb.follow),
            sees_leader=r.sees_leader, collisions_robot=r.collisions_robot,
            collisions_obstacle=r.collisions_obstacle, lost_after=sc.metrics.lost_after,
            wheels=r.wheel_speeds, radii=radii, first_leader=first, robot_ids=r.robot_ids,
            in_formation=r.in_formation, frame=r.frame)
        for r in res
    ]


def _two_groups():
    robots = []
    for lead, y in ((0, 0.0), (10, 6.0)):
        robots.append({"id": lead, "pose": [0.0, y, 0.0],
                       "path": {"mode": "speed-time",
                                "segments": [{"speed": 0.25, "turn_rate": 4.0 if y else 0.0,
                                              "duration": 100}]}})
        for k in (1, 2, 3):
            robots.append({"id": lead + k, "pose": [-1.0 * k, y + 0.3 * (k % 2), 0.0],
                           "follow": [{"robot": lead + k - 1, "distance": 1.0, "angle": 180}]})
    return {"schema_version": 1, "simulation": {"steps": 120},
            "sensing": {"robot": {"distance_variance": 1e-3, "angle_variance": 1e-3}},
            "robots": robots}


@pytest.mark.parametrize("case", ["grid6", "two-groups", "obstacles", "lattice20"])
def test_a_batch_gives_the_numbers_of_its_runs_one_by_one(case):
    if case == "grid6":
        data = grid6()
    elif case == "lattice20":
        data = lattice_team(20)  # more robots than numpy's pairwise sums take at once
    elif case == "two-groups":
        data = _two_groups()
    else:
        data = load_scenario("examples/fig29_grid6_obstacles_two_leader.yaml")
    sc = load_scenario(data)
    noise = [{"sensing.robot.angle_variance": 1e-3 * (1 + k % 3)} for k in range(12)]
    res = simulate_batch(sc, list(range(12)), steps=150, noise=noise)
    want = _per_run(sc, res)
    differ = sum(_close(r.metrics, w, f"run {k}") for k, (r, w) in
                 enumerate(zip(res, want, strict=True)))
    assert len(res) == 12
    # beyond the 1e-12 of the contract: the same bits, so that the studies built on
    # batches (sweeps, reproduce) report what they reported before
    assert differ == 0
    # the runs differ from each other: the comparison is not of twelve copies
    assert len({r.metrics["average_formation_error"] for r in res}) > 1


def test_a_batch_of_groups_in_their_own_frames_gives_the_numbers_of_its_runs():
    """A group steering by its own frame (``path.frame: group``), turning round in a
    pocket within the 40 s run, two replicas with their own compass noise, so their own
    frames: the batch's metrics, in the frames the groups steer by and along the motion,
    are those of each run alone given its recorded frame, to the bit."""
    import robosquad as rs
    from tests.test_navigation_frame import _pocket

    sc = rs.with_overrides(_pocket(400), {"sensing.compass.variance": 0.0004})
    res = simulate_batch(sc, [3, 4])
    want = _per_run(sc, res)
    assert sum(_close(r.metrics, w, f"run {k}") for k, (r, w) in
               enumerate(zip(res, want, strict=True))) == 0
    for r in res:
        assert r.frame is not None and np.isfinite(r.frame[:, 0]).all()
        assert np.isnan(r.frame[:, 1:]).all()  # the leader's column only
        # the frame turns the group round: along the motion the error reads otherwise
        assert r.metrics["along_motion"]["average_formation_error"] != r.metrics[
            "average_formation_error"]
    assert res[0].metrics["along_motion"] != res[1].metrics["along_motion"]
    # without the frame, the mapping is the one along the motion, and has no such block
    plain = compute_metrics(
        res[0].trajectory, formation_slots(sc), dt=sc.simulation.dt,
        followers=np.array([bool(rb.follow) for rb in sc.robots]), leader=0,
        sees_leader=res[0].sees_leader, collisions_robot=res[0].collisions_robot,
        collisions_obstacle=res[0].collisions_obstacle, lost_after=sc.metrics.lost_after)
    assert "along_motion" not in plain
    assert plain["average_formation_error"] == res[0].metrics["along_motion"][
        "average_formation_error"]


def test_runs_with_robots_out_of_the_formation_take_the_per_run_path():
    sc = load_scenario("examples/events_grid12_failure.yaml")
    res = simulate_batch(sc, [3, 4, 5], steps=260)
    assert not res[0].in_formation.all()  # robot 4 fails at 20 s
    for r, w in zip(res, _per_run(sc, res), strict=True):
        assert r.metrics == w  # the same function, so the same bits


def test_mixed_batch_puts_each_run_in_its_place():
    """Some runs all in, some with a robot out: each mapping lands at its own index."""
    sc = load_scenario(grid6())
    res = simulate_batch(sc, [0, 1, 2, 3], steps=60)
    pose = np.stack([r.trajectory for r in res])
    mask = np.ones(pose.shape[:3], dtype=bool)
    mask[1, 30:, 4] = False  # robot 4 of run 1 leaves at step 30
    kw = dict(dt=0.1, followers=np.arange(6) > 0, leader=0,
              sees_leader=np.stack([r.sees_leader for r in res]),
              collisions_robot=np.stack([r.collisions_robot for r in res]),
              collisions_obstacle=np.stack([r.collisions_obstacle for r in res]),
              lost_after=5.0)
    slots = formation_slots(sc)
    got = batch_metrics(pose, slots, in_formation=mask, **kw)
    for k in range(4):
        one = compute_metrics(pose[k], slots, in_formation=mask[k],
                              **{n: (v[k] if n in ("sees_leader", "collisions_robot",
                                                   "collisions_obstacle") else v)
                                 for n, v in kw.items()})
        _close(got[k], one, f"run {k}")
    assert got[1]["per_robot_formation_error"] != got[0]["per_robot_formation_error"]


def test_the_record_as_it_lies_in_memory_and_a_copy_run_first_give_the_same_bits():
    """The compiled passes walk a record that lies step by step in memory (the engine's,
    its runs moved in front) by blocks of runs step by step, a run-first array run by
    run: the order of the loops, not of any sum, so the same bits either way."""
    sc = load_scenario(_two_groups())
    eng = Engine(sc, seeds=[5, 6, 7])
    rec = eng.run(90)
    slots = formation_slots(sc)
    kw = dict(dt=0.1, followers=np.array([bool(rb.follow) for rb in sc.robots]), leader=0,
              lost_after=5.0, radii=np.full(len(sc.robots), 0.15),
              first_leader=np.array([k - 1 if rb.follow else -1
                                     for k, rb in enumerate(sc.robots)]))

    def runs_first(a, copy):
        a = np.moveaxis(a, 1, 0)
        return np.ascontiguousarray(a) if copy else a

    got = [batch_metrics(runs_first(rec.pose, c), slots,
                         sees_leader=runs_first(rec.sees_leader, c),
                         collisions_robot=runs_first(rec.collisions_robot, c),
                         collisions_obstacle=runs_first(rec.collisions_obstacle, c),
                         wheels=runs_first(rec.wheels, c), **kw) for c in (False, True)]
    assert np.moveaxis(rec.pose, 1, 0).strides[0] < np.moveaxis(rec.pose, 1, 0).strides[1]
    assert got[0] == got[1]
    assert len({m["average_formation_error"] for m in got[0]}) == 3


def test_more_runs_than_a_block_give_each_run_its_own_numbers():
    """70 runs: a full block of 64 and a part block in the record's step-by-step walk.
    Every run's numbers are those of its run alone, and the engine's record and a
    run-first copy of it (walked run by run) give the same bits."""
    sc = load_scenario(grid6())
    res = simulate_batch(sc, list(range(70)), steps=40)
    for k in (0, 1, 63, 64, 69):  # either side of the block boundary, and the last
        assert res[k].metrics == _per_run(sc, [res[k]])[0], k
    pose = np.stack([r.trajectory for r in res])  # a run-first copy
    index = {rb.id: k for k, rb in enumerate(sc.robots)}
    kw = dict(dt=sc.simulation.dt, followers=np.array([bool(rb.follow) for rb in sc.robots]),
              leader=next(k for k, rb in enumerate(sc.robots) if not rb.follow),
              sees_leader=np.stack([r.sees_leader for r in res]),
              collisions_robot=np.stack([r.collisions_robot for r in res]),
              collisions_obstacle=np.stack([r.collisions_obstacle for r in res]),
              wheels=np.stack([r.wheel_speeds for r in res]), lost_after=sc.metrics.lost_after,
              radii=np.array([sc.physics_of(rb).diameter / 2 for rb in sc.robots]),
              first_leader=np.array([index[rb.follow[0].robot] if rb.follow else -1
                                     for rb in sc.robots]), robot_ids=res[0].robot_ids)
    assert [r.metrics for r in res] == batch_metrics(pose, formation_slots(sc), **kw)
    assert len({r.metrics["average_formation_error"] for r in res}) > 1


def test_bad_shapes_are_refused_with_the_argument_named():
    pose = np.zeros((2, 5, 3, 3))
    kw = dict(dt=0.1, followers=np.array([False, True, True]), leader=0,
              sees_leader=np.ones((2, 5, 3), bool), collisions_robot=np.zeros((2, 5), int),
              collisions_obstacle=np.zeros((2, 5), int), lost_after=5.0)
    with pytest.raises(ValueError, match="pose: expected"):
        batch_metrics(pose[0], np.zeros((3, 2)), **kw)
    with pytest.raises(ValueError, match="in_formation: expected shape"):
        batch_metrics(pose, np.zeros((3, 2)), in_formation=np.ones((2, 4, 3), bool), **kw)


def _few(n):
    """A leader on a curve and n - 1 followers in a column behind it (n = 1: alone)."""
    robots = [{"id": 0, "pose": [0.0, 0.0, 0.0],
               "path": {"mode": "speed-time",
                        "segments": [{"speed": 0.3, "turn_rate": 6.0, "duration": 100}]}}]
    robots += [{"id": k, "pose": [-1.0 * k, 0.2 * k, 0.0],
                "follow": [{"robot": k - 1, "distance": 1.0, "angle": 180}]}
               for k in range(1, n)]
    return {"schema_version": 1, "simulation": {"steps": 80},
            "sensing": {"robot": {"distance_variance": 1e-3, "angle_variance": 1e-3}},
            "robots": robots}


@pytest.mark.parametrize("n", [1, 2, 3])
def test_small_teams_give_the_numbers_of_their_runs_one_by_one(n):
    """One robot, two (the least the compiled sums take) and three: to 1e-12, and the
    same bits from two robots on. A lone robot's path length is numpy's sum of the
    batch (R, T, 1) against that of the run's (T, 1), which numpy orders differently
    (the last bit of ``path_length``, as before the compiled sums)."""
    sc = load_scenario(_few(n))
    res = simulate_batch(sc, [1, 2, 3], steps=80)
    want = _per_run(sc, res)
    differ = sum(_close(r.metrics, w, f"run {k}") for k, (r, w) in
                 enumerate(zip(res, want, strict=True)))
    assert differ == 0 or n == 1
    assert res[0].metrics["path_length"] > 0


def _brute_gap(pose, radii):
    """Every pair at every step, the gap as the search forms it: hypot - (r_i + r_j)."""
    i, j = np.triu_indices(pose.shape[-2], 1)
    d = pose[..., i, :2] - pose[..., j, :2]
    return (np.hypot(d[..., 0], d[..., 1]) - (radii[i] + radii[j])).min(axis=(-2, -1))


def test_the_compiled_clearance_search_finds_the_exact_minimum():
    rng = np.random.default_rng(11)
    radii = rng.uniform(0.1, 0.3, 7)
    walks = np.cumsum(rng.normal(0, 0.05, (6, 75, 7, 3)), axis=1)
    walks[..., :2] += rng.uniform(-3, 3, (6, 1, 7, 2))
    # a rigid formation translated: every step ties the best gap up to rounding
    rigid = np.zeros((2, 60, 7, 3))
    rigid[..., :2] = rng.uniform(-2, 2, (2, 1, 7, 2)) + np.linspace(0, 5, 60)[None, :, None, None]
    # robots on top of each other, and coordinates whose squares overflow
    stacked = np.zeros((1, 20, 7, 3))
    huge = walks[:1] * 1e160
    for pose in (walks, rigid, stacked, huge, walks[:, :1], walks[:, :, :2]):
        got = min_surface_distance(pose, radii[: pose.shape[-2]])
        assert np.array_equal(got, _brute_gap(pose, radii[: pose.shape[-2]])), pose.shape
    # one run alone, no run axis
    assert min_surface_distance(walks[2], radii) == _brute_gap(walks[2], radii)
    # a NaN position leaves the compiled search for numpy's
    bad = walks.copy()
    bad[3, 40, 2, 0] = np.nan
    got = min_surface_distance(bad, radii)
    assert np.array_equal(got[:3], _brute_gap(walks[:3], radii))


def test_the_compiled_pairwise_sum_adds_in_numpys_order_at_any_length():
    """kernels._pairwise_sum against numpy's own sum of the same values, lengths on both
    sides of numpy's splits (128, 256, ...), values whose sum depends on the order."""
    from robosquad.metrics.kernels import _pairwise_sum

    rng = np.random.default_rng(7)
    a = rng.standard_normal(12_000) * 10.0 ** rng.integers(-9, 9, 12_000)
    differs = 0
    for n in (1, 7, 8, 128, 129, 136, 255, 256, 257, 1000, 1001, 1200, 4097, 11_000):
        for lo in (0, 5, 1000 - n % 17):
            x = a[lo:lo + n]
            assert _pairwise_sum(a, lo, n) == np.add.reduce(x), (n, lo)
            differs += float(np.cumsum(x)[-1]) != np.add.reduce(x)  # one by one
    assert differs > 10  # the order matters for these values: a wrong one would show
