"""``path.frame: auto``, the default (docs/model.md, "The group's frame"): the group's
frame for an exploring leader (``known`` other than ``all``) over the perfect radio, on;
each follower's own leader's frame otherwise, so a map known from the start runs as
with ``frame: leader``. Cheap: setups, and two short runs of shipped examples."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import yaml

import robosquad as rs
from robosquad.cli import main
from robosquad.engine import Engine
from robosquad.examples import example_path
from robosquad.scenario.navigation import frame_roots, goal_setups

POCKET = example_path("goal_grid9_pocket")
DOOR = example_path("goal_wedge7_door")


def _pocket(**changes: Any) -> rs.Scenario:
    assert POCKET is not None
    return rs.with_overrides(rs.load_scenario(POCKET), changes) if changes else (
        rs.load_scenario(POCKET))


def test_an_exploring_leader_uses_the_group_frame_by_default():
    sc = _pocket()
    assert sc.robots[0].path.frame == "auto"
    assert sc.robots[0].path.known == "none"
    assert goal_setups(sc)[0].group_frame
    # every robot of the grid relays its leader's frame (the group leader is robot 0)
    roots = frame_roots(sc)
    assert roots is not None and list(roots) == [0] * len(sc.robots)
    # a list of known obstacles that leaves one out explores as well
    assert goal_setups(_pocket(**{"robots.0.path.known": [0, 1, 2, 3]}))[0].group_frame
    # the first 60 s (the grid turns at the pocket's back wall at about 39 s): the
    # default runs as `frame: group` does, bit for bit, and not as `frame: leader`
    short = {"simulation.steps": 600}
    runs = {f: Engine(_pocket(**short, **{"robots.0.path.frame": f})).run().pose
            for f in ("auto", "group", "leader")}
    assert np.array_equal(runs["auto"], runs["group"])
    assert not np.array_equal(runs["auto"], runs["leader"])


@pytest.mark.parametrize("changes", [
    {"robots.0.path.known": "all"},  # a known map
    {"robots.0.path.known": [0, 1, 2, 3, 4]},  # every obstacle listed: known
    {"robots.0.path.frame": "leader"},
    {"communication.latency": 2},  # not the perfect radio: auto is not refused
    {"communication.enabled": False},  # no radio to relay the frame
])
def test_auto_is_the_leaders_frame_on_a_known_map_or_without_the_perfect_radio(changes):
    sc = _pocket(**changes)
    assert not goal_setups(sc)[0].group_frame
    assert frame_roots(sc) is None


def test_a_known_map_runs_as_in_the_leaders_frame():
    # goal_wedge7_door knows its map: the default (auto) and `frame: leader` give the
    # same trajectory bit for bit over its first 40 s (through the door)
    assert DOOR is not None
    sc = rs.with_overrides(rs.load_scenario(DOOR), {"simulation.steps": 400})
    assert sc.robots[0].path.frame == "auto" and sc.robots[0].path.known == "all"
    leader = rs.with_overrides(sc, {"robots.0.path.frame": "leader"})
    assert frame_roots(sc) is None
    assert np.array_equal(Engine(sc).run().pose, Engine(leader).run().pose)


def test_a_bad_frame_is_refused_naming_the_file_field_and_values(tmp_path, capsys):
    assert POCKET is not None
    doc = yaml.safe_load(POCKET.read_text())
    doc["robots"][0]["path"]["frame"] = "sideways"
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "robots[0].path.frame" in err
    assert "'auto', 'leader' or 'group'" in err and "sideways" in err
    assert "Traceback" not in err
