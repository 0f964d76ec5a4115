"""Several groups in one scenario (issue 11 sec. 3): per-group metrics in metrics.json
and the sweep store, and a colour per group in drawings."""

from __future__ import annotations

import json

import numpy as np

from robosquad.api import simulate
from robosquad.study import METRICS, metric_value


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


# --------------------------------------------------------------------------- linear graph passes
def _random_forest_dag(n, seed):
    """A random follow DAG on n robots: each follows up to 3 lower-index robots (so it is
    acyclic), about one in 50 is a group leader; then the indices are shuffled."""
    rng = np.random.default_rng(seed)
    leaders = []
    for k in range(n):
        if k == 0 or rng.random() < 0.02:
            leaders.append([])
        else:
            m = int(rng.integers(1, 4))
            leaders.append(sorted(set(rng.integers(0, k, size=m).tolist())))
    perm = rng.permutation(n)  # robot k becomes perm[k]
    out = [[] for _ in range(n)]
    for k, ls in enumerate(leaders):
        out[perm[k]] = [int(perm[j]) for j in ls]
    return out


def _walk_heads(leaders):
    heads = []
    for k in range(len(leaders)):
        j = k
        while leaders[j]:
            j = leaders[j][0]
        heads.append(j)
    return heads


def test_group_heads_match_walking_every_chain():
    from robosquad.scenario.graph import group_heads

    for seed in range(5):
        leaders = _random_forest_dag(400, seed)
        first = np.array([ls[0] if ls else k for k, ls in enumerate(leaders)])
        assert group_heads(first).tolist() == _walk_heads(leaders)
    # a single column of 5000 (depth 4999) takes about 13 pointer-jumping passes
    col = np.maximum(np.arange(5000) - 1, 0)
    assert (group_heads(col) == 0).all()


def test_leader_table_orders_and_depths_like_the_mapping_functions():
    from robosquad.scenario.graph import depth, leader_table

    for seed in range(5):
        leaders = _random_forest_dag(300, seed)
        ptr = np.cumsum([0] + [len(ls) for ls in leaders])
        flat = np.array([j for ls in leaders for j in ls], dtype=np.int64)
        order, dep = leader_table(ptr, flat)
        pos = np.empty(len(order), dtype=int)
        pos[order] = np.arange(len(order))
        assert sorted(order.tolist()) == list(range(300))
        assert all(pos[j] < pos[k] for k, ls in enumerate(leaders) for j in ls)
        want = depth(dict(enumerate(leaders)))
        assert dep.tolist() == [want[k] for k in range(300)]


def test_forest_order_puts_every_robot_after_its_first_leader():
    from robosquad.scenario.graph import forest_order

    leaders = _random_forest_dag(500, 7)
    first = np.array([ls[0] if ls else k for k, ls in enumerate(leaders)])
    order = forest_order(first)
    pos = np.empty(500, dtype=int)
    pos[order] = np.arange(500)
    assert sorted(order.tolist()) == list(range(500))
    assert all(pos[first[k]] < pos[k] for k in range(500) if first[k] != k)


def test_cycles_are_refused_by_the_array_passes():
    import pytest

    from robosquad.scenario.graph import FollowGraphError, forest_order, group_heads, leader_table

    first = np.array([1, 2, 0, 3])  # 0 -> 1 -> 2 -> 0
    with pytest.raises(FollowGraphError, match="cycle"):
        group_heads(first)
    with pytest.raises(FollowGraphError, match="cycle"):
        forest_order(first)
    with pytest.raises(FollowGraphError, match="cycle"):
        leader_table(np.array([0, 1, 2, 3, 3]), np.array([1, 2, 0]))
