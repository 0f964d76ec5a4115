"""Fallback links to the follower's group (``controller.repair_links: group``,
docs/model.md "Events and repair" and "Exploring"): a follower whose leaders are all
hidden, for instance by a teammate's body, follows the teammates it sees at the
difference of their slots.

The expected links come from the formations' geometry (a 3 x 3 grid at 0.8 m spacing
led from its front-left corner; a column of three), not from a run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosquad.engine import Engine
from robosquad.reference import ReferenceSimulation
from robosquad.scenario import ScenarioError, load_scenario

from .helpers import column

GRID9 = {
    "schema_version": 1,
    "simulation": {"dt": 0.1, "steps": 10, "seed": 0},
    "formation": {"template": "grid", "rows": 3, "cols": 3, "spacing": 0.8},
    "follow": {"template": "nearest"},
    "controller": {"repair_after": 0.3, "repair_links": "group"},
    "robots": [{"id": 0, "path": {"mode": "speed-time",
                                   "segments": [{"speed": 0.2, "duration": 60}]}}],
}


def links(team):
    fb = team.edge_fallback
    x = team.edge_d2[fb] * np.cos(team.edge_gamma[fb])
    y = team.edge_d2[fb] * np.sin(team.edge_gamma[fb])
    return team.edge_follower[fb], team.edge_leader[fb], np.stack([x, y], axis=1)


def test_a_grid_follower_links_to_each_teammate_but_its_leader_at_the_slot_difference():
    team = Engine(load_scenario(GRID9)).team
    f, g, xy = links(team)
    # slots of the grid about the leader (robot k: row k // 3 behind, column k % 3 right)
    slot = {k: np.array([-0.8 * (k // 3), -0.8 * (k % 3)]) for k in range(9)}
    sc = load_scenario(GRID9)
    leaders = {k: {r.robot for r in sc.robots[k].follow} for k in range(9)}
    for k in range(1, 9):
        mine = g[f == k].tolist()
        assert sorted(mine) == sorted(set(range(9)) - {k} - leaders[k])
        for t, off in zip(mine, xy[f == k], strict=True):
            assert np.allclose(off, slot[k] - slot[t], atol=1e-12)
        d = np.hypot(*xy[f == k].T)
        assert np.all(np.diff(d) >= -1e-12)  # nearest first
    assert not (f == 0).any()  # the group leader follows nobody


def test_group_links_reach_only_the_robot_sensors_range():
    d = {**GRID9, "sensing": {"robot": {"range": 1.0}}}
    f, g, _ = links(Engine(load_scenario(d)).team)
    # robot 8 (back-right corner) follows 7; within 1 m of its slot only robot 5
    # (0.8 m ahead); robot 4 lies 1.13 m away, diagonally
    assert g[f == 8].tolist() == [5]


def test_grand_leader_links_stay_the_default():
    d = {**GRID9, "controller": {"repair_after": 0.3}}
    f, g, _ = links(Engine(load_scenario(d)).team)
    # robot 2 follows 1, which follows 0: its one link goes to 0
    assert g[f == 2].tolist() == [0]


def test_an_unknown_kind_of_links_is_refused_by_its_field():
    d = {**GRID9, "controller": {"repair_after": 0.3, "repair_links": "everyone"}}
    with pytest.raises(ScenarioError, match=r"controller\.repair_links"):
        load_scenario(d)


def hidden_column(links_kind=None, noise=0.0, steps=400):
    """Three in a column along +x, 1 m apart; robot 2 follows robot 0 (2 m ahead), whose
    body robot 1 hides from it the whole run (occlusion on, the column straight)."""
    d = column(n=3, steps=steps, noise=noise)
    d["robots"][2]["follow"] = [{"robot": 0, "distance": 2.0, "angle": 180.0}]
    if links_kind is not None:
        d["controller"].update(repair_after=0.3, repair_links=links_kind)
    return d


def test_a_follower_hidden_behind_a_teammate_follows_it():
    rec = Engine(load_scenario(hidden_column("group"))).run()
    pose = rec.pose[:, 0]
    gap = np.hypot(pose[:, 0, 0] - pose[:, 2, 0], pose[:, 0, 1] - pose[:, 2, 1])
    late = round(20.0 / 0.1)
    # its slot is 2 m behind robot 0, 1 m behind robot 1, which it sees
    assert np.abs(gap[late:] - 2.0).max() < 0.1
    assert not rec.sees_leader[1:, 0, 2].any()  # robot 0 stays hidden
    assert rec.collisions_robot.sum() == 0
    # without links it never sees its leader, holds no force and is left behind
    alone = Engine(load_scenario(hidden_column(None))).run().pose[:, 0]
    left = math.hypot(alone[-1, 0, 0] - alone[-1, 2, 0], alone[-1, 0, 1] - alone[-1, 2, 1])
    assert left > 5.0


@pytest.mark.parametrize("noise", [0.0, 1e-4])
def test_engine_equals_reference_with_group_links(noise):
    sc = load_scenario(hidden_column("group", noise=noise, steps=200))
    rec = Engine(sc).run()
    ref = ReferenceSimulation(sc).run()
    assert np.abs(rec.pose[:, 0] - ref.pose).max() <= 1e-9


def test_engine_equals_reference_on_a_grid_with_group_links_occlusion_and_noise():
    # robot 3 (behind the leader) vanishes at 2 s: robots 4 and 6, which follow it,
    # go on by their links to the teammates they see
    d = {**GRID9, "simulation": {"dt": 0.1, "steps": 150, "seed": 0},
         "sensing": {"robot": {"distance_variance": 1e-4, "angle_variance": 1e-4}},
         "events": [{"at": 2.0, "fail": {"robots": [3], "mode": "vanish"}}]}
    sc = load_scenario(d)
    rec = Engine(sc).run()
    assert not rec.sees_leader[-1, 0, [4, 6]].any()
    ref = ReferenceSimulation(sc).run()
    assert np.abs(rec.pose[:, 0] - ref.pose).max() <= 1e-9


def test_a_group_too_large_for_links_is_refused_by_its_field():
    d = {**GRID9, "formation": {"template": "grid", "rows": 33, "cols": 32, "spacing": 0.8}}
    with pytest.raises(ScenarioError, match=r"controller\.repair_links: group: expected "
                                            r"groups of at most 1024 robots"):
        load_scenario(d)
    d["controller"] = {"repair_after": 0.3}  # grand-leader links have no such bound
    assert len(load_scenario(d).robot_table()) == 33 * 32


def test_drawings_tell_the_fallback_links_from_the_follow_records():
    """The 3 x 3 grid has 8 followers; its follow records are the nearest-template
    edges the scenario lists, every other edge is a fallback link: the exports draw
    the records only, the viewer's scene marks the links so the page draws them only
    while their follower is blind."""
    from robosquad.api import Simulation, simulate
    from robosquad.export.scene import scene_of
    from robosquad.viewer import ViewerServer

    sc = load_scenario(GRID9)
    records = sorted((k, r.robot) for k in range(9) for r in sc.robots[k].follow)
    sim = Simulation(sc)
    fb = sim.fallback_edges
    assert len(fb) == len(sim.edges)
    assert sorted(e for e, f in zip(sim.edges, fb, strict=True) if not f) == records
    assert sum(fb) == len(links(Engine(sc).team)[0]) > 0
    assert sorted(scene_of(simulate(sc, steps=2)).edges) == records
    scene = ViewerServer(sc, examples={}).session.scene()
    assert scene["fallback"] == fb and len(scene["edges"]) == len(fb)
