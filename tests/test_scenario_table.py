"""Template robots in array form (scenario.model.RobotTable): the same scenario, the same
engine arrays and the same messages as the robots written one by one."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from robosquad.bench import grid_team
from robosquad.engine.team import Switches, compile_team
from robosquad.scenario import ScenarioError, load_scenario
from robosquad.scenario.expand import expand_scenario, thesis_scenario
from robosquad.scenario.formation import formation_slots
from robosquad.scenario.graph import (
    FollowGraphError,
    check_follow_graph,
    depth,
    forest_levels,
)
from robosquad.scenario.loader import describe_errors, scenario_to_data
from robosquad.scenario.model import MAX_COORD, Robot, RobotTable, Scenario

SPEED = {"mode": "speed-time", "segments": [{"speed": 0.2, "duration": 30.0}]}


def _docs() -> dict[str, dict]:
    grid = thesis_scenario("B", "8", follow="two-leader")
    return {
        "grid 2x3 two-leader": grid,
        "pyramid chain": thesis_scenario("C", "L", follow="chain"),
        "line nearest": thesis_scenario("A", "1"),
        "grid 400 two-leader": grid_team(400),
        "v jittered, turned": {
            **thesis_scenario("A", "1"),
            "formation": {"template": "v", "count": 9, "spacing": 1.5, "heading": 30.0,
                          "origin": [4.0, -2.0], "jitter": 0.1, "heading_jitter": 5.0,
                          "jitter_seed": 3},
        },
        "entries and ids": {
            **grid,
            "formation": {"template": "grid", "rows": 2, "cols": 3, "ids": [10, 4, 7, 2, 9, 5]},
            "robots": [
                {"id": 10, "path": {"template": "8", "radius": 5.0, "speed": 0.3}},
                {"id": 7, "physics": {"mass": 7.0}, "behaviors": {"avoid": False},
                 "law": "neighbor-following"},
                {"id": 9, "follow": [{"robot": 7}, {"robot": 4, "weight": 2.0}]},
                {"id": 5, "pose": [0.5, 0.25, 10.0]},
            ],
        },
        "two group leaders": {
            **grid,
            "follow": {"template": "chain", "group_leaders": [0, 3]},
            "robots": [{"id": 0, "path": SPEED}, {"id": 3, "path": SPEED}],
        },
        "slots one by one, repair links": {
            **grid,
            "formation": {"slots": {0: [0, 0], 1: [-1, 0.5], 2: [-1, -0.5], 3: [-2, 0]}},
            "follow": {"edges": {1: [0], 2: [0], 3: [1, 2]}},
            "controller": {"repair_after": 2.0},
            "robots": [{"id": 0, "path": SPEED}],
        },
    }


def _listed(doc: dict) -> Scenario:
    """The same document validated robot by robot (the plain model's list)."""
    plain = expand_scenario(doc)
    assert isinstance(plain["robots"], list)
    return Scenario.model_validate(plain)


def _same_team(a: Scenario, b: Scenario) -> None:
    ta, tb = compile_team(a), compile_team(b)
    for f in dataclasses.fields(ta):
        va, vb = getattr(ta, f.name), getattr(tb, f.name)
        if isinstance(va, np.ndarray):
            assert va.dtype == vb.dtype and va.shape == vb.shape, f.name
            assert va.tobytes() == vb.tobytes(), f.name  # bit for bit
        elif f.name != "polygons":
            assert va == vb, f.name
    sa, sb = Switches.from_scenario(a), Switches.from_scenario(b)
    for f in dataclasses.fields(sa):
        assert np.array_equal(getattr(sa, f.name), getattr(sb, f.name)), f.name


@pytest.mark.parametrize("name", list(_docs()))
def test_array_form_gives_the_listed_scenario(name):
    doc = _docs()[name]
    table = load_scenario(doc)
    listed = _listed(doc)
    assert isinstance(table.robots, RobotTable)
    assert isinstance(listed.robots, list)
    assert len(table.robots) == len(listed.robots)
    # the robots built on demand are the validated ones, field for field
    assert [r.model_dump() for r in table.robots] == [r.model_dump() for r in listed.robots]
    assert table.robots == listed.robots
    assert scenario_to_data(table) == scenario_to_data(listed)
    _same_team(table, listed)
    assert np.array_equal(formation_slots(table), formation_slots(listed))


def test_table_of_listed_robots_round_trips():
    listed = _listed(_docs()["entries and ids"])
    table = RobotTable.of(listed.robots)
    assert table.ids.tolist() == [10, 4, 7, 2, 9, 5]
    assert table.follow_count.tolist() == [len(r.follow) for r in listed.robots]
    index = {r.id: k for k, r in enumerate(listed.robots)}
    assert table.first_leaders().tolist() == [
        index[r.follow[0].robot] if r.follow else k for k, r in enumerate(listed.robots)]
    assert sorted(table.extras) == [0, 2]  # a path, overrides and a law: ids 10 and 7
    assert table[-1] is listed.robots[-1]
    with pytest.raises(ValueError):
        table.ids[0] = 3  # read-only: a scenario's robots change by assignment only


def test_generated_robots_are_indexed_like_a_list():
    sc = load_scenario(grid_team(30))
    robots = sc.robots
    assert isinstance(robots, RobotTable)
    assert robots[-1].id == 29 and robots[29] == robots[-1]
    assert [r.id for r in robots[2:5]] == [2, 3, 4]
    with pytest.raises(IndexError):
        robots[30]
    # a generated robot is what the model makes of its row as a file writes it
    assert robots[17] == Robot.model_validate(robots.row_data(17))


def _messages(doc: dict) -> tuple[list[str], list[str]]:
    with pytest.raises(ScenarioError) as arrays:
        load_scenario(doc)
    with pytest.raises(Exception) as listed:
        _listed(doc)
    return arrays.value.problems, describe_errors(listed.value)


@pytest.mark.parametrize(
    "formation, where",
    [
        # a column reaching past the world's +-1e7 m: the last robots' x
        ({"template": "column", "count": 4, "spacing": 4e6, "origin": [-1e6, 0.0]},
         "robots[3].pose[0]"),
        # slots 2e6 m apart: follow distances past the record's 1e6 m
        ({"template": "column", "count": 3, "spacing": 2e6}, "robots[1].follow[0].distance"),
        # an id past 2**31 - 1
        ({"template": "column", "count": 3, "ids": [0, 5, 2**31]}, "robots[2].id"),
        # a heading past +-1e6 degrees
        ({"template": "front", "count": 3, "heading": 2e6}, "robots[0].pose[2]"),
    ],
)
def test_bad_generated_value_named_by_its_robot(formation, where):
    doc = {"formation": formation, "follow": "chain"}
    arrays, listed = _messages(doc)
    assert arrays == listed
    assert any(line.startswith(where + ":") for line in arrays), arrays


def test_coordinate_bound_is_the_models():
    # just inside the bound validates in array form; just past it does not
    edge = {"template": "column", "count": 2, "spacing": 1.0, "origin": [MAX_COORD, 0.0]}
    assert load_scenario({"formation": edge, "follow": "chain"}).robots.pose[0, 0] == MAX_COORD
    past = {**edge, "origin": [math.nextafter(MAX_COORD, math.inf), 0.0]}
    arrays, listed = _messages({"formation": past, "follow": "chain"})
    assert arrays == listed and arrays[0].startswith("robots[0].pose[0]:")


def test_bad_entry_of_a_template_reported_at_its_robot():
    doc = {**_docs()["entries and ids"]}
    # the entry's own checks pass (any number); the robot model's range does not
    doc["robots"] = [{"id": 7, "pose": [2e7, 0.0, 0.0]}]
    arrays, listed = _messages(doc)
    assert arrays == listed
    assert arrays[0].startswith("robots[2].pose[0]:")  # id 7 is the third slot


def test_follow_graph_errors_as_before():
    with pytest.raises(FollowGraphError, match=r"robots\[3\]\.id: duplicate robot id 1 "
                                                r"\(also robots\[1\]\)"):
        check_follow_graph([0, 1, 2, 1], [[], [0], [0], [0]], [True, False, False, False])
    with pytest.raises(FollowGraphError, match=r"robots\[2\]\.follow\[1\]\.robot: unknown "
                                                r"robot id 7"):
        check_follow_graph([0, 1, 2], [[], [0], [1, 7]], [True, False, False])
    with pytest.raises(FollowGraphError, match=r"robots\[1\]\.path"):
        check_follow_graph([0, 1, 2], [[], [0], [1, 7]], [True, True, False])
    with pytest.raises(FollowGraphError, match=r"robots \[1, 2\] form a cycle"):
        check_follow_graph([0, 1, 2], [[], [2], [1]], [True, False, False])
    check_follow_graph([5, 3, 9], [[9], [], [3]], [False, True, False])  # leaders later: fine


def test_forest_levels_are_the_depths_of_first_leaders():
    rng = np.random.default_rng(4)
    n = 300
    first = np.array([k if k == 0 or rng.random() < 0.05 else int(rng.integers(0, k))
                      for k in range(n)])
    order, level = forest_levels(first)
    want = depth({k: [] if first[k] == k else [int(first[k])] for k in range(n)})
    assert level.tolist() == [want[k] for k in range(n)]
    assert np.all(np.diff(level[order]) >= 0)
    at = np.empty(n, dtype=np.int64)
    at[order] = np.arange(n)
    follows = first != np.arange(n)
    assert np.all(at[first[follows]] < at[follows])  # each after its first leader


def test_docs_example_prints_what_it_says(capsys):
    """The RobotTable example of docs/scenario.md runs and prints its comment lines."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "scenario.md").read_text("utf-8")
    block = next(b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S)
                 if "RobotTable" in b)
    exec(compile(block, "docs/scenario.md", "exec"), {})  # noqa: S102 - our own docs
    want = [line[2:] for line in block.splitlines() if line.startswith("# ")]
    assert capsys.readouterr().out.splitlines() == want
