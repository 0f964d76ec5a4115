"""What a new user tripped on (issue 13, section 4): each with the behaviour now promised."""

from __future__ import annotations

import json
import math

import numpy as np

import robosquad as rs
from robosquad.cli import main
from robosquad.cli.plots import extent
from robosquad.scenario.feasibility import scenario_warnings
from robosquad.scenario.obstacles import obstacle_polygons
from robosquad.scenario.paths import path_points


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


# --------------------------------------------------------------------------- api
def test_simulate_accepts_example_names_like_the_cli():
    from robosquad.examples import example_path

    by_name = rs.simulate("fig10_column_prediction", steps=5)
    path = example_path("fig10_column_prediction")
    by_path = rs.simulate(str(path), steps=5)
    assert np.array_equal(by_name.trajectory, by_path.trajectory)
    assert rs.Simulation("fig10_column_prediction").scenario.name == "fig10_column_prediction"


# --------------------------------------------------------------------------- show
def test_show_frames_obstacles_bounds_and_the_whole_leader_path(tmp_path):
    sc = rs.with_overrides("fig18_row_right_turn_obstacles", {"world.bounds": [-5, -30, 40, 8]})
    pose = np.array([r.pose[:2] for r in sc.robots], dtype=float)
    x0, y0, x1, y1 = extent(sc, pose)
    pts = [pose, *obstacle_polygons(sc), path_points(sc.robots[0].path, sc.robots[0].pose)]
    a = np.concatenate(pts)
    assert x0 <= a[:, 0].min() and a[:, 0].max() <= x1
    assert y0 <= a[:, 1].min() and a[:, 1].max() <= y1
    assert (x0, y0) <= (-5, -30) and (x1, y1) >= (40, 8)
    assert main(["show", "fig18_row_right_turn_obstacles", "-o", str(tmp_path / "l.png")]) == 0
    assert (tmp_path / "l.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# --------------------------------------------------------------------------- warnings
def _column(**extra):
    sc = {
        "schema_version": 1,
        "name": "w",
        "simulation": {"dt": 0.1, "steps": 5, "seed": 0},
        "robots": [
            {"id": 0, "pose": [0, 0, 0],
             "path": {"mode": "speed-time", "segments": [{"speed": 0.2, "duration": 10}]}},
            {"id": 1, "pose": [-1, 0, 0], "follow": [{"robot": 0, "distance": 1, "angle": 180}]},
        ],
    }
    sc.update(extra)
    return sc


def test_no_warning_for_a_sound_setup():
    assert scenario_warnings(rs.load_scenario(_column())) == []


def test_warning_for_a_path_faster_than_the_wheels():
    d = _column()
    d["robots"][0]["path"]["segments"] = [{"speed": 0.45, "turn_rate": 30, "duration": 5}]
    # 0.45 + (pi / 6) * 0.15 = 0.529 m/s > 0.5
    (w,) = scenario_warnings(rs.load_scenario(d))
    assert "robots[0].path.segments[0]" in w and "0.529" in w and "max_wheel_speed 0.5" in w
    d["robots"][0]["path"] = {"mode": "position-time", "segments": [{"to": [6, 0], "time": 10}]}
    (w,) = scenario_warnings(rs.load_scenario(d))
    assert "0.6 m/s" in w


def test_warnings_for_overlaps_and_a_robot_in_an_obstacle():
    d = _column()
    d["robots"][1]["pose"] = [-0.2, 0, 0]  # 0.2 m apart, discs of 0.3 m
    d["world"] = {"obstacles": [{"polygon": [[-3, -3], [-1.5, -3], [-1.5, 3], [-3, 3]]}]}
    d["robots"].append({"id": 2, "pose": [-2, 0, 0], "follow": [{"robot": 1, "distance": 1,
                                                                  "angle": 180}]})
    ws = scenario_warnings(rs.load_scenario(d))
    assert "robots[2] (id 2) starts inside world.obstacles[0]" in ws
    assert "robots[0] (id 0) and robots[1] (id 1) start overlapping" in ws
    assert len(ws) == 2


def test_warning_for_a_follower_beyond_sensor_range():
    d = _column(sensing={"robot": {"range": 3.0}})
    d["robots"][1]["pose"] = [-4, 0, 0]
    (w,) = scenario_warnings(rs.load_scenario(d))
    assert w.startswith("robots[1].follow: robot 1 starts 4 m") and "range 3 m" in w


def test_cli_prints_warnings_and_keeps_them_in_metrics(tmp_path, capsys):
    d = _column()
    d["robots"][1]["pose"] = [-0.2, 0, 0]
    import yaml

    f = tmp_path / "overlap.yaml"
    f.write_text(yaml.safe_dump(d))
    assert main(["validate", str(f)]) == 0  # a warning, not a failure
    assert "warning:" in capsys.readouterr().err
    assert main(["run", str(f), "--out", str(tmp_path / "o"), "--no-snapshot", "-q"]) == 0
    err = capsys.readouterr().err
    doc = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert doc["warnings"] == ["robots[0] (id 0) and robots[1] (id 1) start overlapping"]
    assert doc["warnings"][0] in err
    # the contact present at step 0 is counted: as a contact of row 0, and as a
    # collision of step 0 (docs/model.md, "Collisions")
    res = rs.simulate(d)
    assert res.contacts[0] == 1
    assert res.collisions_robot[0] == 1 and res.metrics["collisions"]["robot_robot"] >= 1
    assert doc["collisions"]["robot_robot"] >= 1


# --------------------------------------------------------------------------- cli
def test_version(capsys):
    from importlib.metadata import version

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"robosquad {version('robosquad')}"


def test_cli_doc_sample_line_is_what_the_run_prints():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "cli.md").read_text(encoding="utf-8")
    (line,) = [ln for ln in doc.splitlines() if ln.startswith("fig10_column_prediction: 3 robots")]
    m = rs.simulate("fig10_column_prediction").metrics
    assert f"E_ave = {m['average_formation_error']:.4f} m" in line
    assert f"collisions {m['collisions']['total']}," in line
