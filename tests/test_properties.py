"""Property tests over random scenarios: physics stays physical, metrics are frame-free.

Examples are derandomized so that CI runs exactly the cases run here.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import robosquad as rs

SETTINGS = settings(
    max_examples=25,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)

coord = st.floats(-3.0, 3.0, allow_nan=False).map(lambda v: round(v, 2))


@st.composite
def scenarios(draw, allow_coincident=True):
    n = draw(st.integers(1, 6))
    robots = []
    coincide = allow_coincident and draw(st.booleans())
    for i in range(n):
        if coincide and i == 1:
            pose = list(robots[0]["pose"])  # two robots on the same spot
        else:
            pose = [draw(coord), draw(coord), draw(st.floats(-180, 180).map(lambda v: round(v, 1)))]
            if not allow_coincident:
                # generic positions: no exact coincidences or symmetries
                pose[0] += 0.1 * (i + 1) + 0.0123457 * math.sqrt(i + 2)
                pose[1] -= 0.07 * (i + 1) + 0.0098765 * math.sqrt(i + 3)
        r = {"id": i, "pose": pose}
        leaders = draw(st.lists(st.integers(0, i - 1), unique=True, max_size=3)) if i else []
        if leaders:
            r["follow"] = [
                {
                    "robot": j,
                    "distance": draw(st.floats(0.0, 2.0).map(lambda v: round(v, 2))),
                    "angle": draw(st.floats(-180, 180).map(lambda v: round(v, 1))),
                    "weight": draw(st.floats(0.5, 2.0).map(lambda v: round(v, 2))),
                }
                for j in leaders
            ]
        else:
            mode = draw(st.sampled_from(["speed-time", "position-time", "position-speed", "none"]))
            if mode == "speed-time":
                r["path"] = {
                    "mode": mode,
                    "segments": [
                        {
                            "speed": draw(st.sampled_from([0.0, 0.1, 0.3, -0.2, 2.0])),
                            "turn_rate": draw(st.sampled_from([0.0, 10.0, -45.0, 400.0])),
                            "duration": 2.0,
                        }
                    ],
                }
            elif mode == "position-time":
                r["path"] = {
                    "mode": mode,
                    "segments": [{"to": [draw(coord), draw(coord)], "time": 3.0}],
                }
            elif mode == "position-speed":
                r["path"] = {
                    "mode": mode,
                    "segments": [{"to": [draw(coord), draw(coord)], "speed": 0.3}],
                }
        robots.append(r)
    obstacles = []
    for k in range(draw(st.integers(0, 3))):
        jitter = 0 if allow_coincident else 0.0171 * math.sqrt(k + 5)
        obstacles.append(
            {
                "ngon": {
                    "center": [draw(coord) + jitter, draw(coord) - jitter],
                    "radius": draw(st.sampled_from([0.2, 0.6, 1.5])),
                    "sides": draw(st.integers(3, 7)),
                    "rotation": 7.3 * k + (0 if allow_coincident else 3.1),
                }
            }
        )
    var = draw(st.sampled_from([0.0, 0.001, 0.05]))
    return {
        "schema_version": 1,
        "simulation": {"dt": 0.1, "steps": 40, "seed": draw(st.integers(0, 1000))},
        "sensing": {
            "robot": {
                "range": draw(st.sampled_from([0.5, 3.0, 10.0])),
                "distance_variance": var,
                "angle_variance": var,
            },
            "obstacle": {"distance_variance": var / 10, "angle_variance": var / 10},
        },
        "communication": {
            "enabled": draw(st.booleans()),
            "orientation_error": 0.05 * draw(st.integers(0, 1)),
        },
        "actuator": {"motion_error": draw(st.sampled_from([0.0, 0.1]))},
        "controller": {"prediction": draw(st.booleans())},
        "world": {"obstacles": obstacles},
        "robots": robots,
    }


@SETTINGS
@given(scenarios())
def test_physics_stays_physical(sc):
    res = rs.simulate(sc)
    limit = rs.load_scenario(sc).robot.max_wheel_speed
    assert np.isfinite(res.trajectory).all()
    assert np.isfinite(res.velocities).all()
    assert np.abs(res.wheel_speeds).max() <= limit + 1e-12
    # no sideways motion: each tick's displacement lies along the mid-tick heading
    p = res.trajectory
    d = np.diff(p[..., :2], axis=0)
    mid = p[:-1, :, 2] + 0.5 * res.velocities[1:, :, 1] * res.dt
    side = -d[..., 0] * np.sin(mid) + d[..., 1] * np.cos(mid)
    assert np.abs(side).max() < 1e-12
    m = res.metrics
    for key in (
        "average_formation_error",
        "max_formation_error",
        "leader_referenced_error",
        "roughness",
    ):
        assert math.isfinite(m[key]) and m[key] >= 0
    assert all(math.isfinite(v) for v in m["per_robot_formation_error"])
    c = m["collisions"]
    # the tally adds up, and matches the per-step contact starts of the trajectory
    assert c["total"] == c["robot_robot"] + c["robot_obstacle"]
    assert c["robot_robot"] == int(res.collisions_robot.sum())
    assert c["robot_obstacle"] == int(res.collisions_obstacle.sum())


def moved_scene(sc, angle_deg, shift):
    """The whole scene turned by ``angle_deg`` about the origin and shifted."""
    a = math.radians(angle_deg)
    c, s = math.cos(a), math.sin(a)

    def pt(x, y):
        return [c * x - s * y + shift[0], s * x + c * y + shift[1]]

    out = {**sc, "robots": [], "world": {"obstacles": []}}
    for r in sc["robots"]:
        r2 = {**r, "pose": pt(r["pose"][0], r["pose"][1]) + [r["pose"][2] + angle_deg]}
        if "path" in r and r["path"]["mode"] != "speed-time":
            r2["path"] = {
                "mode": r["path"]["mode"],
                "segments": [{**g, "to": pt(*g["to"])} for g in r["path"]["segments"]],
            }
        out["robots"].append(r2)
    for ob in sc["world"]["obstacles"]:
        g = ob["ngon"]
        out["world"]["obstacles"].append(
            {
                "ngon": {
                    **g,
                    "center": pt(*g["center"]),
                    "rotation": g.get("rotation", 0.0) + angle_deg,
                }
            }
        )
    return out


@settings(SETTINGS, max_examples=15)
@given(
    scenarios(allow_coincident=False),
    st.sampled_from([90.0, 33.0, -120.0]),
    st.tuples(coord, coord),
)
def test_metric_invariant_under_rigid_motion_of_the_scene(sc, angle, shift):
    # Exactly coincident robots are excluded here: their separation is zero in one
    # frame and a rounding residue in the other, and the direction of a rounding
    # residue is arbitrary (a singular configuration, not a frame dependence).
    a = rs.simulate(sc).metrics
    b = rs.simulate(moved_scene(sc, angle, shift)).metrics
    for key in ("average_formation_error", "max_formation_error", "leader_referenced_error"):
        assert math.isclose(a[key], b[key], rel_tol=1e-6, abs_tol=1e-8), key
    assert a["collisions"] == b["collisions"]
