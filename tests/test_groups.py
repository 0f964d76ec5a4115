"""Several groups in one scenario (issue 11 sec. 3): per-group metrics in metrics.json
and the sweep store, and a colour per group in drawings."""

from __future__ import annotations

import json

import numpy as np

from robosquad.api import simulate
from robosquad.sweep.batches import metric_value
from robosquad.sweep.spec import METRICS


def _column(leader, start, heading, length, followers):
    """A group leader and a column of followers behind it, 1 m apart."""
    robots = [{"id": leader, "pose": [*start, heading],
               "path": {"template": "1", "length": length, "speed": 0.3}}]
    back = np.radians(heading + 180)
    ahead = leader
    for k, rid in enumerate(followers, start=1):
        pose = [start[0] + k * np.cos(back), start[1] + k * np.sin(back), heading]
        robots.append({"id": rid, "pose": [round(float(v), 9) for v in pose],
                       "follow": [{"robot": ahead, "distance": 1.0, "angle": 180}]})
        ahead = rid
    return robots


def crossing():
    """Group A (leader 0) drives east along y = 0, group B (leader 10) north along
    x = 10: their paths cross at (10, 0), B some 14 s after A's tail has passed."""
    return {
        "schema_version": 1,
        "simulation": {"steps": 900},
        "robots": _column(0, (0.0, 0.0), 0.0, 24.0, [1, 2])
        + _column(10, (10.0, -14.0), 90.0, 24.0, [11, 12]),
    }


def test_two_crossing_groups_each_keep_their_shape_the_team_does_not():
    m = simulate(crossing()).metrics
    groups = {g["leader"]: g for g in m["groups"]}
    assert sorted(groups) == [0, 10]
    assert groups[0]["robots"] == [0, 1, 2] and groups[10]["robots"] == [10, 11, 12]
    for g in groups.values():
        # a column following a straight leader: small errors, never lost
        assert g["average_formation_error"] < 0.15
        assert g["max_formation_error"] < 0.5
        assert len(g["per_robot_formation_error"]) == 3
        assert g["formation_lost"] is None and g["formation_lost_time"] == 0.0
        assert g["roughness"] >= 0.0
    # measured against one team frame, two groups that move at right angles drift
    # metres from the slots of the shape they started in (each leader travels 24 m)
    assert m["average_formation_error"] > 3.0
    assert m["collisions"]["total"] == 0


def test_sweep_store_keeps_the_groups_as_json():
    assert METRICS["groups"] == "TEXT"
    m = simulate(crossing(), steps=50).metrics
    stored = json.loads(metric_value(m, "groups"))
    assert [g["leader"] for g in stored] == [0, 10]
    assert stored[1]["average_formation_error"] == m["groups"][1]["average_formation_error"]


def test_snapshot_colours_robots_by_group():
    from robosquad.cli.plots import _robot_colors
    from robosquad.scenario import load_scenario

    sc = load_scenario(crossing())
    colors = _robot_colors(sc, len(sc.robots))
    # robots 0, 1, 2 are group A, 10, 11, 12 group B (scenario order)
    assert colors[0] == colors[1] == colors[2]
    assert colors[3] == colors[4] == colors[5]
    assert colors[0] != colors[3]


def test_viewer_scene_numbers_the_groups_for_the_page():
    from robosquad.viewer import Session
    from robosquad.viewer.config import COLOUR

    scene = Session(crossing(), "crossing").scene()
    # scenario order 0, 1, 2 (leader 0) then 10, 11, 12 (leader 10)
    assert scene["groups"] == [0, 0, 0, 1, 1, 1]
    assert scene["leaders"] == [True, False, False, True, False, False]
    assert len(set(COLOUR.groups[:2])) == 2  # two groups, two follower colours
