"""Metrics on synthetic trajectories with values known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosquad.metrics import (
    average_formation_error,
    formation_lost,
    instantaneous_errors,
    leader_referenced_errors,
    roughness,
)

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
