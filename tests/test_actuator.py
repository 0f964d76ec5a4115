"""The actuator model: commanded turn radius from the first tick, braking turns that keep
their circle, motion error within the acceleration bound."""

from __future__ import annotations

import math

import numpy as np

import robosquad as rs


def lone(segments, steps=None, **extra):
    dur = sum(s["duration"] for s in segments)
    sc = {
        "schema_version": 1,
        "name": "lone",
        "simulation": {"dt": 0.1, "steps": steps or int(round(dur * 10)) + 30, "seed": 0},
        "robots": [{"id": 0, "pose": [0, 0, 0],
                    "path": {"mode": "speed-time", "segments": segments}}],
    }
    sc.update(extra)
    return sc


# --------------------------------------------------------------------------- actuator
def test_arc_from_rest_keeps_the_commanded_turn_radius_from_the_first_tick():
    # v 0.3 m/s at 30 deg/s: wheels 0.3 -+ 0.0785 m/s, more than one tick's 0.2 m/s
    # change; clipping each wheel alone drove the first tick straight
    v, rate = 0.3, 30.0
    res = rs.simulate(lone([{"speed": v, "turn_rate": rate, "duration": 3.0}]))
    vel = res.velocities[:, 0]
    moving = np.abs(vel[:, 0]) > 1e-9
    assert moving.sum() > 30
    radius = vel[moving, 0] / vel[moving, 1]
    assert np.allclose(radius, v / math.radians(rate), rtol=1e-12)


def test_a_turn_that_brakes_to_a_stop_stays_on_its_circle():
    # straight, then a 90 degree arc at the end of the path: the robot brakes on the
    # arc's circle (the radius kept while slowing) instead of turning faster
    v, rate = 0.3, 30.0
    res = rs.simulate(lone([{"speed": v, "duration": 2.0},
                            {"speed": v, "turn_rate": rate, "duration": 3.0}]))
    r = v / math.radians(rate)
    x0, y0 = res.trajectory[20, 0, :2]  # the arc starts at 2 s, heading +x
    centre = np.array([x0, y0 + r])
    on_arc = res.trajectory[21:, 0, :2]
    assert np.allclose(np.hypot(*(on_arc - centre).T), r, atol=1e-9)
    end = math.degrees(res.trajectory[-1, 0, 2])
    assert 90.0 <= end < 92.0  # the braking arc: before, each wheel clipped alone gave 93


def test_motion_error_never_breaks_the_acceleration_bound():
    sc = lone([{"speed": 0.0, "turn_rate": 90.0, "duration": 1.0},
               {"speed": 0.4, "duration": 3.0}], actuator={"motion_error": 0.2})
    res = rs.simulate(sc)
    w = res.wheel_speeds[:, 0]
    assert np.abs(np.diff(w, axis=0)).max() <= 2.0 * 0.1 * (1 + 1e-12)
    assert np.abs(w).max() <= 0.5 * (1 + 1e-12)
    assert not np.allclose(np.diff(w, axis=0)[:, 0], np.diff(w, axis=0)[:, 1])  # error drawn
