"""Scenario warnings (robosquad.scenario.feasibility): none for a sound set-up; paths
faster than the wheels, overlaps, robots in obstacles, followers beyond sensor range;
printed by the CLI and kept in metrics."""

from __future__ import annotations

import json

import numpy as np
import pytest

import robosquad as rs
from robosquad.cli import main
from robosquad.scenario.feasibility import (
    ALL_PAIRS,
    MAX_PAIRS,
    MAX_PER_KIND,
    scenario_warnings,
)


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


def _crowd(xy):
    d = _column()
    d["robots"] = [d["robots"][0]] + [
        {"id": k, "pose": [float(x), float(y), 0], "follow": [{"robot": 0, "distance": 1,
                                                                "angle": 180}]}
        for k, (x, y) in enumerate(xy[1:], start=1)]
    d["robots"][0]["pose"] = [float(xy[0][0]), float(xy[0][1]), 0]
    return d


@pytest.mark.parametrize("n, side", [(60, 2.5), (1200, 14.0)])  # all pairs; a k-d tree
def test_overlapping_pairs_are_every_pair_closer_than_a_diameter(n, side):
    # an independent all-pairs count of discs of 0.3 m that overlap, in a random crowd
    assert (n > ALL_PAIRS) == (n == 1200)  # each way of finding the candidates
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, side, size=(n, 2))
    a, b = np.triu_indices(n, 1)
    close = np.hypot(xy[a, 0] - xy[b, 0], xy[a, 1] - xy[b, 1]) < 0.3
    expected = {f"robots[{p}] (id {p}) and robots[{q}] (id {q}) start overlapping"
                for p, q in zip(a[close].tolist(), b[close].tolist(), strict=True)}
    assert len(expected) > MAX_PER_KIND
    ws = scenario_warnings(rs.load_scenario(_crowd(xy)))
    listed = [w for w in ws if "start overlapping" in w]
    assert len(listed) == MAX_PER_KIND and set(listed) <= expected
    assert f"... and {len(expected) - MAX_PER_KIND} more overlapping pairs" in ws


def test_a_pile_of_robots_is_counted_not_listed():
    # 1500 robots on one spot: 1500 * 1499 / 2 pairs, more than are listed one by one
    n = 1500
    ws = scenario_warnings(rs.load_scenario(_crowd(np.zeros((n, 2)))))
    pile = [w for w in ws if "pairs of robots start closer" in w]
    assert pile == [f"{n * (n - 1) // 2} pairs of robots start closer than the largest "
                    "diameter (0.3 m) to each other; many of them overlap (not listed one by one)"]
    assert n * (n - 1) // 2 > MAX_PAIRS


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
