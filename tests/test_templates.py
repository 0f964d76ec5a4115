"""Formation shapes, follow-graph templates, paths and the template file syntax."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robosquad.scenario import ScenarioError, load_scenario
from robosquad.scenario.expand import expand_scenario
from robosquad.scenario.formation import follow_offsets_consistent, formation_slots
from robosquad.scenario.graph import find_cycle
from robosquad.scenario.paths import (
    expand_path,
    figure_eight,
    l_path,
    path_length,
    path_points,
    straight,
    turn,
    waypoints,
)
from robosquad.scenario.templates import (
    SHAPES,
    TemplateError,
    build_robots,
    follow_graph,
    follow_records,
    initial_poses,
    shape_slots,
)

COUNT_SHAPES = [
    "column",
    "front",
    "echelon",
    "v",
    "j",
    "inverted-v",
    "inverted-j",
    "closed-line",
    "branched-v",
]


def min_gap(slots: np.ndarray) -> float:
    d = np.hypot(*(slots[:, None, :] - slots[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(d, np.inf)
    return float(d.min())


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(COUNT_SHAPES), n=st.integers(2, 80), spacing=st.floats(0.5, 3.0))
def test_count_shapes_any_size(name, n, spacing):
    s = shape_slots(name, n, spacing=spacing)
    assert s.shape == (n, 2)
    assert np.allclose(s[0], 0.0)
    # no two slots closer than 0.7 spacing: robots of diameter < 0.7 spacing never overlap
    assert min_gap(s) >= 0.7 * spacing - 1e-9


def test_catalogue_is_complete():
    assert set(COUNT_SHAPES) | {"grid", "pyramid", "triangle"} == set(SHAPES)


def test_specific_shapes():
    np.testing.assert_allclose(shape_slots("column", 3), [[0, 0], [-1, 0], [-2, 0]])
    np.testing.assert_allclose(shape_slots("front", 3), [[0, 0], [0, 1], [0, -1]])
    v = shape_slots("v", 5, angle=30)
    assert np.all(v[1:, 0] < 0)  # arms trail behind the apex
    assert np.all(shape_slots("inverted-v", 5)[1:, 0] > 0)
    ech = shape_slots("echelon", 4, side="left")
    assert np.all(np.diff(ech[:, 1]) > 0) and np.all(np.diff(ech[:, 0]) < 0)
    ring = shape_slots("closed-line", 8)
    centre = ring.mean(axis=0)
    r = np.hypot(*(ring - centre).T)
    np.testing.assert_allclose(r, r[0])
    j = shape_slots("j", 9, hook=2, side="left")
    assert (j[:, 1] > 1e-9).sum() == 2 and (j[:, 1] < -1e-9).sum() == 6
    assert shape_slots("branched-v", 7).shape == (7, 2)


def test_grid_pyramid_triangle():
    g = shape_slots("grid", rows=3, cols=2)
    np.testing.assert_allclose(g, [[0, 0], [0, -1], [-1, 0], [-1, -1], [-2, 0], [-2, -1]])
    assert shape_slots("grid", rows=20, cols=25).shape == (500, 2)
    assert shape_slots("grid", count=7, cols=3).shape == (7, 2)
    p = shape_slots("pyramid", rows=4)
    assert p.shape == (10, 2)
    rows = np.round(p[:, 0], 6)
    assert [int((rows == x).sum()) for x in sorted(set(rows), reverse=True)] == [1, 2, 3, 4]
    assert shape_slots("pyramid", count=8).shape == (8, 2)
    tri = shape_slots("triangle")
    assert tri.shape == (6, 2) and min_gap(tri) == pytest.approx(1.0)


def test_thesis_grid_sequences():
    """Fig. 26: single (1, 2 <- 0; 3, 4 <- 2; 5 <- 4) and two-leader (+3 <- 1, 5 <- 3)."""
    g = shape_slots("grid", rows=3, cols=2)
    assert follow_graph("nearest", g) == [[], [0], [0], [2], [2], [4]]
    two = follow_graph("two-leader", g)
    assert [sorted(x) for x in two] == [[], [0], [0], [1, 2], [2], [3, 4]]
    assert follow_graph("complete", g)[5] == [0, 1, 2, 3, 4]
    assert follow_graph("chain", g) == [[], [0], [1], [2], [3], [4]]


def test_fig5_triangle_graph():
    tri = shape_slots("triangle")
    leaders = follow_graph("triangle", tri)
    # thesis ids are 1..6: robot 5 (index 4) follows robots 2 and 3 (indices 1, 2)
    assert leaders == [[], [0], [0], [1], [1, 2], [2]]


@pytest.mark.parametrize("graph", ["chain", "nearest", "two-leader", "complete"])
@pytest.mark.parametrize(
    "shape,kw",
    [
        ("v", {"count": 9}),
        ("pyramid", {"rows": 4}),
        ("closed-line", {"count": 7}),
        ("grid", {"rows": 4, "cols": 3}),
    ],
)
def test_graphs_are_partial_orders_and_consistent(graph, shape, kw):
    slots = shape_slots(shape, **kw)
    leaders = follow_graph(graph, slots)
    assert leaders[0] == []
    assert all(leaders[k] for k in range(1, len(slots)))
    assert all(j < k for k, ls in enumerate(leaders) for j in ls)
    assert find_cycle({k: ls for k, ls in enumerate(leaders)}) is None
    # follow records derived from the slots reproduce the slots exactly
    recs = follow_records(slots, leaders)
    for k, rs in enumerate(recs):
        for r in rs:
            g = math.radians(r["angle"])
            want = slots[r["robot"]] + r["distance"] * np.array([math.cos(g), math.sin(g)])
            np.testing.assert_allclose(slots[k], want, atol=1e-8)


def test_group_leaders_and_errors():
    g = shape_slots("grid", rows=3, cols=2)
    assert follow_graph("nearest", g, group_leaders=[0, 1])[1] == []
    with pytest.raises(TemplateError, match="did you mean 'pyramid'"):
        shape_slots("pyramd", rows=3)
    with pytest.raises(TemplateError, match="needs 'count'"):
        shape_slots("column")
    with pytest.raises(TemplateError) as info:
        shape_slots("v", 5, wings=3)
    assert info.value.field == "wings"
    with pytest.raises(TemplateError):
        shape_slots("v", 5, angle=95)
    with pytest.raises(TemplateError):
        follow_graph("two-leader", g, ratio=0.5)


def test_initial_poses_rotation_and_jitter():
    slots = shape_slots("column", 3)
    poses = initial_poses(slots, origin=(2.0, 1.0), heading=90.0)
    np.testing.assert_allclose([p[:2] for p in poses], [[2, 1], [2, 0], [2, -1]], atol=1e-9)
    assert all(p[2] == 90.0 for p in poses)
    a = initial_poses(slots, jitter=0.1, heading_jitter=5.0, seed=3)
    b = initial_poses(slots, jitter=0.1, heading_jitter=5.0, seed=3)
    assert a == b
    d = np.array(a)[:, :2] - np.array(initial_poses(slots))[:, :2]
    assert np.all(np.abs(d) <= 0.1) and np.any(d != 0)
    robots = build_robots(slots, [[], [0], [1]], ids=[10, 11, 12])
    assert robots[2]["follow"] == [{"robot": 11, "distance": 1.0, "angle": 180.0}]


# --------------------------------------------------------------------------- paths
def test_straight_and_l():
    p = straight(10.0, 0.5)
    assert p == {"mode": "speed-time", "segments": [{"speed": 0.5, "duration": 20.0}]}
    for mode in ("speed-time", "position-time", "position-speed"):
        lp = l_path(8.0, 6.0, radius=2.0, mode=mode, start=(1.0, 2.0, 0.0))
        end = path_points(lp, (1.0, 2.0, 0.0))[-1]
        np.testing.assert_allclose(end, [9.0, 8.0], atol=1e-6)
        # arms of 8 and 6 m with a corner of radius 2: 4 + 6 + pi (quarter circle)
        assert path_length(lp, (1.0, 2.0, 0.0)) == pytest.approx(10 + math.pi, rel=0.01)
    right = l_path(8.0, 6.0, side="right")
    np.testing.assert_allclose(path_points(right, (0, 0, 0))[-1], [8.0, -6.0], atol=1e-6)


def test_figure_eight_closes():
    for mode in ("speed-time", "position-speed"):
        p = figure_eight(4.0, 0.3, mode=mode)
        pts = path_points(p, (0.0, 0.0, 0.0))
        np.testing.assert_allclose(pts[-1], [0.0, 0.0], atol=1e-6)
        assert pts[:, 1].max() == pytest.approx(8.0, abs=0.05)
        assert pts[:, 1].min() == pytest.approx(-8.0, abs=0.05)
    st_ = figure_eight(4.0, 0.3)
    assert st_["segments"][0]["turn_rate"] > 0 > st_["segments"][1]["turn_rate"]


def test_turn_and_waypoints():
    t = turn(2.0, 3.0, angle=-90.0, radius=1.0, mode="position-time")
    assert all(s["time"] > 0 for s in t["segments"])
    np.testing.assert_allclose(path_points(t, (0, 0, 0))[-1], [3.0, -4.0], atol=1e-6)
    w = waypoints([[1, 0], [1, 1]], speed=0.2)
    assert w["mode"] == "position-speed" and len(w["segments"]) == 2
    wt = waypoints([[3, 4]], mode="position-time", times=[10.0])
    assert wt["segments"] == [{"to": [3.0, 4.0], "time": 10.0}]
    with pytest.raises(TemplateError):
        waypoints([[1, 0]], mode="speed-time")


def test_expand_path_syntax():
    p = expand_path({"template": "L", "leg1": 5, "leg2": 5, "radius": 1}, (0, 0, 0))
    assert p["mode"] == "speed-time"
    p8 = expand_path({"template": "8", "radius": 3, "mode": "position-speed"}, (0, 0, 90))
    assert p8["mode"] == "position-speed"
    with pytest.raises(TemplateError, match="did you mean 'radius'"):
        expand_path({"template": "8", "raduis": 3}, (0, 0, 0))
    with pytest.raises(TemplateError, match="unknown path template"):
        expand_path({"template": "S"}, (0, 0, 0))


# --------------------------------------------------------------------------- file syntax
def test_template_scenario_expands_to_plain_model():
    data = {
        "formation": {"template": "grid", "rows": 3, "cols": 2, "origin": [5, 5], "heading": 90},
        "follow": {"template": "two-leader"},
        "robots": [{"id": 0, "path": {"template": "1", "length": 10}}],
    }
    plain = expand_scenario(data)
    assert "follow" not in plain and "formation" not in plain  # derivable from the records
    assert data["formation"]["template"] == "grid"  # input untouched
    sc = load_scenario(data)
    assert len(sc.robots) == 6 and sc.robots[0].pose == (5.0, 5.0, 90.0)
    assert [f.robot for f in sc.robots[5].follow] == [4, 3]
    slots = formation_slots(sc)
    assert follow_offsets_consistent(sc, slots) == []
    np.testing.assert_allclose(slots.mean(axis=0), 0.0, atol=1e-12)


def test_explicit_offsets_checked_against_shape():
    base = {"formation": {"template": "column", "count": 3}, "follow": {"template": "chain"}}
    ok = dict(base, robots=[{"id": 2, "follow": [{"robot": 0, "distance": 2.0, "angle": 180.0}]}])
    assert load_scenario(ok).robots[2].follow[0].robot == 0
    derived = dict(base, robots=[{"id": 2, "follow": [{"robot": 0}, {"robot": 1, "weight": 2}]}])
    recs = load_scenario(derived).robots[2].follow
    assert [(f.robot, f.distance, f.weight) for f in recs] == [(0, 2.0, 1.0), (1, 1.0, 2.0)]
    bad = dict(base, robots=[{"id": 2, "follow": [{"robot": 0, "distance": 1.0, "angle": 180.0}]}])
    with pytest.raises(ScenarioError, match=r"robots\[0\]\.follow\[0\].*1 m from its slot"):
        load_scenario(bad)


def test_slots_with_edges_and_ids():
    data = {
        "formation": {"slots": {7: [0, 0], 8: [-1, 1], 9: [-1, -1]}},
        "follow": {"edges": {8: [7], 9: [7, 8]}},
    }
    sc = load_scenario(data)
    assert sc.robot_ids == [7, 8, 9]
    assert [(f.robot, f.distance, f.angle) for f in sc.robots[1].follow] == [
        (7, pytest.approx(math.sqrt(2)), 135.0)
    ]
    assert [f.robot for f in sc.robots[2].follow] == [7, 8]
    ids = {"formation": {"template": "triangle", "ids": [1, 2, 3, 4, 5, 6]}, "follow": "triangle"}
    sc = load_scenario(ids)
    assert [f.robot for f in sc.robots[4].follow] == [2, 3]  # thesis robot 5 follows 2 and 3


def test_plain_file_path_template(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text(
        "schema_version: 1\nrobots:\n"
        "  - {id: 0, pose: [1, 2, 0], path: {template: '1', length: 3}}\n"
    )
    sc = load_scenario(f)
    assert sc.robots[0].path.mode == "speed-time"
    assert sc.robots[0].path.segments[0].duration == pytest.approx(10.0)


def test_slots_written_when_records_do_not_fix_the_shape():
    two_heads = {
        "formation": {"template": "front", "count": 4, "jitter": 0.05},
        "follow": {"template": "nearest", "group_leaders": [0, 3]},
        "robots": [
            {"id": 0, "path": {"template": "1", "length": 5}},
            {"id": 3, "path": {"template": "1", "length": 5}},
        ],
    }
    sc = load_scenario(two_heads)
    assert sc.formation is not None and set(sc.formation.slots) == {0, 1, 2, 3}
    slots = formation_slots(sc)
    want = shape_slots("front", 4)
    np.testing.assert_allclose(slots, want - want.mean(axis=0), atol=1e-9)


def test_thesis_groups_on_thesis_paths():
    from robosquad.scenario.expand import thesis_scenario
    from robosquad.scenario.paths import THESIS_PATHS, path_duration
    from robosquad.scenario.templates import THESIS_GROUPS

    sizes = {"A": 3, "B": 6, "C": 10}
    for g in THESIS_GROUPS:
        for p in THESIS_PATHS:
            data = thesis_scenario(g, p, follow="two-leader", sensing={"robot": {"range": 4.0}})
            sc = load_scenario(data, require_version=True)
            assert len(sc.robots) == sizes[g] and sc.sensing.robot.range == 4.0
            lead = sc.robots[0]
            t = path_duration(lead.path, lead.pose)
            assert sc.simulation.steps * sc.simulation.dt < t  # ends before the leader stops
    pos = thesis_scenario("A", "8", mode="position-speed")
    assert load_scenario(pos).robots[0].path.mode == "position-speed"
    with pytest.raises(ValueError, match="group"):
        thesis_scenario("D", "1")


# --------------------------------------------------------------------------- template models
def _problems(data):
    with pytest.raises(ScenarioError) as info:
        load_scenario(data)
    return info.value.problems


COLUMN3 = {"template": "column", "count": 3}


def test_file_model_gives_the_layout():
    from robosquad.scenario.expand import GridShape, ScenarioFile

    parsed = ScenarioFile.model_validate(
        {"formation": {"template": "Grid", "rows": 3, "cols": 2}, "follow": "two-leader"}
    )
    # the alias and case are resolved before the shape model is chosen
    assert isinstance(parsed.formation, GridShape) and parsed.formation.template == "grid"
    layout = parsed.layout
    assert layout is not None and layout.ids == [0, 1, 2, 3, 4, 5]
    np.testing.assert_allclose(layout.slots, shape_slots("grid", rows=3, cols=2))
    assert layout.leaders == follow_graph("two-leader", layout.slots)
    # the plain form has no layout: the Scenario model checks its robots
    plain = ScenarioFile.model_validate({"robots": [{"id": 0, "pose": [0, 0, 0]}]})
    assert plain.layout is None


def test_entry_errors_name_the_entry_not_the_expanded_robot():
    """The entry is robots[0] of the file even though it is for robot 2."""
    base = {"formation": COLUMN3, "follow": {"template": "chain"}}
    cases = {
        "robots[0].physics.mass: expected a value greater than 0": {"physics": {"mass": -1}},
        "robots[0].follow[0].weight: expected a value greater than 0": {
            "follow": [{"robot": 1, "weight": -1}]
        },
        "robots[0].follow[0].robot: robot 2 cannot follow itself": {"follow": [{"robot": 2}]},
        "robots[0].path: robot 2 follows other robots": {"path": {"template": "1", "length": 3}},
        "robots[0].follow[1].robot: leader 1 is listed twice": {"follow": [1, {"robot": 1}]},
    }
    for want, extra in cases.items():
        problems = _problems(dict(base, robots=[{"id": 2, **extra}]))
        assert any(p.startswith(want) for p in problems), (want, problems)


def test_edge_errors_name_the_edge():
    def edges(e):
        return _problems({"formation": COLUMN3, "follow": {"edges": e}})

    assert edges([[1, 0], [2, 7]]) == [
        "follow.edges[1]: unknown leader id 7; expected one of [0, 1, 2]"
    ]
    assert edges({1: [1], 2: [1]}) == ["follow.edges.1: robot 1 cannot follow itself"]
    # every unknown id at once, each at its own key
    assert edges({1: [5], 2: [6]}) == [
        "follow.edges.1: unknown leader id 5; expected one of [0, 1, 2]",
        "follow.edges.2: unknown leader id 6; expected one of [0, 1, 2]",
    ]
    (cycle,) = edges({1: [2], 2: [1]})
    assert cycle.startswith("follow.edges: the follow graph must be a partial order")
    assert edges({1: "0", 2: [1]}) == ["follow.edges.1: expected a valid list (got '0')"]
    # ``1: 0`` is short for ``1: [0]``
    sc = load_scenario({"formation": COLUMN3, "follow": {"edges": {1: 0, 2: 1}}})
    assert [[f.robot for f in r.follow] for r in sc.robots] == [[], [0], [1]]


def test_shape_models_check_their_own_parameters():
    def form(**kw):
        return _problems({"formation": kw, "follow": "nearest"})

    (angle,) = form(template="grid", rows=2, cols=2, angle=30)
    # a grid has no arm angle; the keys it does take are listed
    assert angle.startswith("formation.angle: unknown key") and "rows" in angle
    assert "side" not in angle
    assert form(template="column", count=True) == ["formation.count: expected an integer, got True"]
    assert form(template="column") == [
        "formation.count: required field is missing (number of robots)"
    ]
    assert form(template="j", count=5, hook=3) == [
        "formation.hook: expected 0 <= hook <= (count - 1) // 2 = 2, got 3"
    ]
    assert form(template="grid", rows=2, cols=2, count=5) == [
        "formation.count: count 5 does not fit in 2 x 2"
    ]
    assert form(slots={"a": [0, 0]})[0].startswith("formation.slots.a: invalid key")
    assert form(slots={0: [0, 0]}, ids=[0]) == [
        "formation.ids: not allowed with 'slots' (the slot keys are the ids)"
    ]
    assert form(template="v", count=5, angle=90) == [
        "formation.angle: expected a value less than 90 (got 90)"
    ]


def test_law_in_a_per_robot_entry():
    data = {
        "formation": COLUMN3,
        "follow": "chain",
        "robots": [{"id": 1, "law": "neighbor-following"}],
    }
    assert [r.law for r in load_scenario(data).robots] == [None, "neighbor-following", None]


def test_messages_never_name_model_classes():
    """Error text speaks the file's terms: no pydantic class name leaks into it."""
    import inspect

    from pydantic import BaseModel

    from robosquad.scenario import expand, model

    names = {
        n
        for mod in (expand, model)
        for n, obj in vars(mod).items()
        if inspect.isclass(obj) and issubclass(obj, BaseModel) and obj is not BaseModel
    }
    assert {"GridShape", "FollowSection", "PolygonObstacle"} <= names
    bad = [
        {"formation": 5, "follow": "chain"},
        {"formation": {"template": "grid", "rows": 2, "cols": 2}, "follow": 5},
        {"formation": COLUMN3, "follow": "chain", "robots": [3]},
        {"formation": COLUMN3, "follow": "chain", "robots": [{"id": 0, "physics": 5}]},
        {"robots": [{"id": 0, "pose": [0, 0, 0]}], "world": {"obstacles": [5, {"circle": 1}]}},
        {"robots": [{"id": 0, "pose": [0, 0, 0], "path": {"segments": []}}]},
    ]
    for data in bad:
        for p in _problems(data):
            assert not any(n in p for n in names), p


def test_the_engine_builds_a_generated_grid_without_a_robot_object_per_row(monkeypatch):
    """The million-robot build stays in array form (issue 20's scale row): building an
    engine from a template's table makes no Robot object for its generated rows (one
    per row cost more than the rest of the build at N = 1,000,000)."""
    from robosquad import controllers  # noqa: F401 (registers the built-in laws)
    from robosquad.bench import grid_team
    from robosquad.engine import Engine
    from robosquad.scenario import load_scenario
    from robosquad.scenario.model import RobotTable

    made: list[int] = []
    construct = RobotTable._construct

    def counted(self, j):
        made.append(j)
        return construct(self, j)

    monkeypatch.setattr(RobotTable, "_construct", counted)
    sc = load_scenario(grid_team(2000))
    assert isinstance(sc.robots, RobotTable)
    eng = Engine(sc)
    assert eng.state.x.shape == (1, 2000)
    assert made == []
