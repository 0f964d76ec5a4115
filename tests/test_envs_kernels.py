"""The environments' compiled step (robosquad.envs.kernels) against the numpy
expressions it replaces, bit for bit: the observation rows (record blocks with
padding, the nearest obstacle readings with ties, infinite and NaN distances, fewer
readings than slots), the normalised rows (NaN, infinities, signed zeros, values past
the clip) and the slot error of the reward."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import robosquad.envs as envs
from robosquad.controllers import Percepts
from robosquad.envs.observation import (
    OBSERVATION_CLIP,
    ObservationLayout,
    build_observation,
    normalise,
    observation_numpy,
)

ROOT = Path(__file__).resolve().parents[1]
OBSTACLES = str(ROOT / "examples/fig29_grid6_obstacles_two_leader.yaml")


def _same(a: np.ndarray, b: np.ndarray) -> None:
    assert a.dtype == b.dtype and a.shape == b.shape
    assert a.tobytes() == b.tobytes()  # bits: NaN and the sign of zero included


def _percepts(rng: np.random.Generator, R: int, N: int, E: int, counts: np.ndarray,
              distances: np.ndarray) -> Percepts:
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    M = int(start[-1])
    heading = rng.normal(size=(R, E))
    heading[rng.random((R, E)) < 0.3] = np.nan  # radio silent on some edges
    speed = rng.normal(size=(R, E))
    speed[rng.random((R, E)) < 0.2] = np.nan
    return Percepts(
        tick=3, time=0.3, leader_distance=rng.normal(size=(R, E)),
        leader_bearing=rng.normal(size=(R, E)), leader_visible=rng.random((R, E)) < 0.7,
        leader_in_range=rng.random((R, E)) < 0.8, leader_heading=heading, leader_speed=speed,
        obstacle_start=start, obstacle_distance=distances[:M],
        obstacle_bearing=rng.normal(size=M), obstacle_key=np.arange(M, dtype=np.int64),
        heading=rng.normal(size=(R, N)), velocity=rng.normal(size=(R, N, 2)),
        odometry=rng.normal(size=(R, N, 3)), goal=np.zeros((R, N, 2)), replicas=R)


@pytest.mark.parametrize("slots", [0, 1, 3, 4, 9])
def test_observation_rows_are_the_numpy_ones_bit_for_bit(slots):
    env = envs.Task(OBSTACLES, 1)  # a team with one and two follow records
    ctx = env.context
    layout = ObservationLayout.of(ctx, slots)
    assert (layout.edge_of < 0).any()  # padded record blocks
    rng = np.random.default_rng(slots)
    R, N, E = 3, ctx.n, ctx.n_edges
    counts = rng.integers(0, 8, R * N)
    counts[1] = 0  # an agent without readings
    total = int(counts.sum())
    # distances with ties, zeros, infinities and NaN among finite ones
    dist = np.round(rng.uniform(0.0, 2.0, total), 1)
    pick = rng.random(total)
    dist[pick < 0.1] = np.inf
    dist[(pick >= 0.1) & (pick < 0.2)] = np.nan
    dist[(pick >= 0.2) & (pick < 0.25)] = 0.0
    p = _percepts(rng, R, N, E, counts, dist)
    _same(build_observation(p, ctx, layout), observation_numpy(p, ctx, layout))
    # no readings at all, and no NaN
    p0 = _percepts(rng, R, N, E, np.zeros(R * N, dtype=np.int64), np.zeros(0))
    _same(build_observation(p0, ctx, layout), observation_numpy(p0, ctx, layout))
    p1 = _percepts(rng, R, N, E, counts, np.round(rng.uniform(0.0, 1.0, total), 1))
    _same(build_observation(p1, ctx, layout), observation_numpy(p1, ctx, layout))


def test_normalised_rows_are_the_numpy_ones_bit_for_bit():
    rng = np.random.default_rng(0)
    x = rng.normal(0.0, 20.0, (4, 5, 13))
    x.flat[:6] = [np.nan, np.inf, -np.inf, -0.0, 0.0, 1e300]
    scale = rng.uniform(0.1, 3.0, 13)
    want = np.clip(x / scale, -OBSERVATION_CLIP, OBSERVATION_CLIP).astype(np.float32)
    _same(normalise(x, scale), want)
    _same(normalise(x[0, 0], scale), want[0, 0])  # one row
    x32 = np.where(np.abs(x) < 1e30, x, 1e30).astype(np.float32)
    _same(normalise(x32, scale), np.clip(x32 / scale, -10, 10).astype(np.float32))


def test_slot_error_is_the_numpy_one_bit_for_bit():
    noisy = {"sensing.robot.distance_variance": 0.01, "actuator.motion_error": 0.05}
    task = envs.Task(OBSTACLES, 3, overrides=noisy)
    task.reset([1, 2, 3])
    rng = np.random.default_rng(4)
    d = task.driver
    for _ in range(15):
        task.step(rng.uniform(-1, 1, (3, len(task.agents), 2)))
        pose = d.pose()
        _same(d.slot_error(pose), d.slot_error_numpy(pose))
    # any pose, not only the engine's
    pose = rng.normal(0.0, 5.0, d.pose().shape)
    _same(d.slot_error(pose), d.slot_error_numpy(pose))


def test_rewards_are_the_numpy_ones_bit_for_bit():
    # a dense grid whose robots touch (contacts), and obstacles; both action kinds
    for action, residual in (("velocity", False), ("force", True)):
        task = envs.Task(OBSTACLES, 2, action=action, residual=residual,
                         contact_penalty=1.5, effort_penalty=0.3,
                         overrides={"formation.spacing": 0.3})
        task.reset([5, 6])
        rng = np.random.default_rng(2)
        touched = 0.0
        for _ in range(12):
            act = rng.uniform(-1.3, 1.3, (2, len(task.agents), 2))
            out = task.step(act)
            phys = task.physical(act)  # what the step was given, clipped and scaled
            r, parts = task.rewards(phys)
            r0, parts0 = task.rewards_numpy(phys)
            _same(r, r0)
            assert parts.keys() == parts0.keys()
            for k in parts:
                _same(parts[k], parts0[k])
            _same(out.rewards, r0)
            touched += parts["contact"].sum()
        assert touched > 0  # contacts were there to count
