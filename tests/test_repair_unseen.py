"""Re-attachment of a follower whose leaders have been unseen too long (issue 11,
section 2, ``controller.repair_after``): each follower gets fallback links to its
leaders' own first leaders; once none of its leaders has been seen for longer than
``repair_after`` it follows the fallback links in sight, until a leader is seen again.

The scenarios are columns along +x, robot k 1 m behind robot k - 1, so a robot's
grand-leader is 2 m ahead of it: the slots below come from that geometry, not from
a run."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from robosquad.cli import main
from robosquad.engine import Engine
from robosquad.reference import ReferenceSimulation
from robosquad.scenario import load_scenario

from .helpers import column, grid6

SPEED = 0.2
DT = 0.1


def with_repair(d, after=1.0, **ctrl):
    d.setdefault("controller", {})["repair_after"] = after
    d["controller"].update(ctrl)
    return d


def vanish_column(after=1.0, at=10.0, steps=600, noise=0.0, **ctrl):
    """Four in a column; robot 1 vanishes at ``at`` s (no adopt repair); ``ctrl``
    goes into the controller section."""
    d = with_repair(column(speed=SPEED, steps=steps, n=4, noise=noise), after, **ctrl)
    d["events"] = [{"at": at, "fail": {"robots": [1], "mode": "vanish"}}]
    return d


def join_column(after=1.0, join_at=20.0, steps=500, noise=0.0, **ctrl):
    """Four in a column; robot 1 is absent until ``join_at``, then appears in its slot
    (1 m behind robot 0, which has moved SPEED * join_at m by then)."""
    d = with_repair(column(speed=SPEED, steps=steps, n=4, noise=noise), after, **ctrl)
    d["events"] = [{"at": join_at, "join": {"robot": 1,
                                            "pose": [SPEED * join_at - 1.0, 0.0, 0.0]}}]
    return d


def behind(pose, lead, follower):
    """(T,) distance of ``follower`` from its slot straight behind ``lead``, the gap
    given per pair below."""
    return np.hypot(pose[:, follower, 0] - pose[:, lead, 0], pose[:, follower, 1]
                    - pose[:, lead, 1])


def test_no_fallback_links_without_repair_after():
    team = Engine(load_scenario(column(n=4))).team
    assert team.n_edges == 3  # one per follow record
    assert not team.primary_edges.size or team.primary_edges.all()


def test_fallback_links_go_to_the_grand_leader_at_the_composed_slot():
    team = Engine(load_scenario(with_repair(column(n=4)))).team
    fb = team.edge_fallback
    # robot 2 -> 0 and robot 3 -> 1 (robot 1's leader is the group leader: none)
    assert list(zip(team.edge_follower[fb], team.edge_leader[fb], strict=True)) == [(2, 0),
                                                                                   (3, 1)]
    # 1 m behind plus 1 m behind: 2 m behind, angle 180 degrees
    assert np.allclose(team.edge_d2[fb], 2.0)
    assert np.allclose(np.cos(team.edge_gamma[fb]), -1.0)
    # edges stay grouped by follower, each follower's record first
    assert np.all(np.diff(team.edge_follower) >= 0)
    assert list(team.edge_fallback) == [False, False, True, False, True]


def test_a_grand_leader_already_followed_gets_no_fallback_link():
    # grid6: 3 follows 0 and 1, and 1's leader 0 is already its leader: no link; 4
    # follows 1 and 3, whose first leaders are both 0: one link to 0; 5 likewise
    team = Engine(load_scenario(with_repair(grid6()))).team
    fb = team.edge_fallback
    assert list(zip(team.edge_follower[fb], team.edge_leader[fb], strict=True)) == [(4, 0),
                                                                                   (5, 0)]
    # the composed slot is the grid offset of the follower from robot 0
    x = team.edge_d2[fb] * np.cos(team.edge_gamma[fb])
    y = team.edge_d2[fb] * np.sin(team.edge_gamma[fb])
    assert np.allclose(np.stack([x, y], axis=1), [[-1.0, 1.0], [-1.0, -1.0]])


def test_behind_a_vanished_robot_the_column_closes_up_on_the_grand_leader():
    rec = Engine(load_scenario(vanish_column(after=1.0))).run()
    pose = rec.pose[:, 0]
    late = round(40.0 / DT)  # 30 s after the failure
    # robot 2 re-attached to robot 0 at 2 m; robot 3 still follows robot 2 at 1 m
    assert np.abs(behind(pose, 0, 2)[late:] - 2.0).max() < 0.2
    assert np.abs(behind(pose, 2, 3)[late:] - 1.0).max() < 0.2
    assert np.allclose(rec.velocity[-1, 0, [0, 2, 3], 0], SPEED, atol=0.02)
    # sees_leader stays about the follow records: robot 2's leader is gone for good
    gone = round(11.0 / DT)
    assert not rec.sees_leader[gone:, 0, 2].any()
    assert rec.sees_leader[gone:, 0, 3].all()
    assert rec.collisions_robot.sum() == 0


@pytest.mark.parametrize("after", [None, 5.0])
def test_dead_reckoning_gives_up_and_repair_after_brings_it_back(after):
    # dead-reckon for 2 s, then stop following: without repair_after robot 2 stops for
    # good; with it, it re-attaches 5 s after the failure and catches up
    d = vanish_column(after=after or 1.0, blind="dead-reckon", blind_timeout=2.0)
    if after is None:
        del d["controller"]["repair_after"]
    rec = Engine(load_scenario(d)).run()
    if after is None:
        assert abs(rec.velocity[-1, 0, 2, 0]) < 0.01
        assert behind(rec.pose[:, 0], 0, 2)[-1] > 2.0 + 0.5 * SPEED * 50.0
    else:
        assert np.abs(behind(rec.pose[:, 0], 0, 2)[round(40.0 / DT):] - 2.0).max() < 0.2
        assert abs(rec.velocity[-1, 0, 2, 0] - SPEED) < 0.02


def test_re_attachment_waits_for_repair_after():
    after = 5.0
    rec = Engine(load_scenario(vanish_column(after=after, at=10.0))).run()
    e0 = Engine(load_scenario(vanish_column(after=1e6, at=10.0)))
    ref = e0.run()
    # up to repair_after the run is the one that never re-attaches; just after, not
    until = round((10.0 + after) / DT)
    assert np.array_equal(rec.pose[:until], ref.pose[:until])
    assert not np.array_equal(rec.pose[until + 2], ref.pose[until + 2])


def test_a_leader_seen_again_takes_over_from_the_fallback_link():
    rec = Engine(load_scenario(join_column(after=1.0, join_at=20.0))).run()
    pose = rec.pose[:, 0]
    before = round(19.0 / DT)
    after = round(21.0 / DT)
    # before robot 1 joins, robot 2 holds 2 m behind robot 0 on its fallback link
    assert np.abs(behind(pose, 0, 2)[round(12.0 / DT):before] - 2.0).max() < 0.2
    assert not rec.sees_leader[1:before, 0, 2].any()  # (row 0: the start, no tick yet)
    # once it has joined, robot 2 sees its own leader again, 1 m ahead
    assert rec.sees_leader[after:, 0, 2].all()
    assert np.abs(behind(pose, 1, 2)[after:] - 1.0).max() < 0.2
    assert rec.collisions_robot.sum() == 0


def split(engine):
    """The same run through the split tick (sense -> law -> act), not the fused one."""
    engine.model = dataclasses.replace(engine.model, fused=False)
    engine._compiled = engine.model
    return engine


@pytest.mark.parametrize("build, kw", [
    (vanish_column, {}),
    (vanish_column, {"noise": 1e-4}),
    (join_column, {"noise": 1e-4}),
])
@pytest.mark.parametrize("blind", ["hold", "dead-reckon"])
@pytest.mark.parametrize("path", ["fused", "split"])
def test_engine_equals_reference_with_fallback_links(build, kw, blind, path):
    d = build(steps=220, **kw)
    d["controller"]["blind"] = blind
    d["controller"]["blind_timeout"] = 0.5
    d["events"][0]["at"] = 8.0
    if "join" in d["events"][0]:
        d["events"][0]["join"]["pose"] = [SPEED * 8.0 - 1.0, 0.0, 0.0]
    sc = load_scenario(d)
    e = Engine(sc)
    if path == "split":
        split(e)
    rec = e.run()
    ref = ReferenceSimulation(sc).run()
    assert np.abs(rec.pose[:, 0] - ref.pose).max() <= 1e-9
    # the fallback links were in play: robot 2 left the blind rule for robot 0
    assert abs(math.hypot(*(rec.pose[-1, 0, 2, :2] - rec.pose[-1, 0, 0, :2])) - 2.0) < 0.5


def test_a_formation_event_retires_the_fallback_links():
    d = vanish_column(steps=200)
    d["events"] = [{"at": 5.0, "formation": {"follow": {
        "3": [{"robot": 1, "distance": 2.0, "angle": 180.0}]}}}]
    sc = load_scenario(d)
    e = Engine(sc)
    e.run(steps=60)
    team = e.team
    fb = team.edge_fallback
    assert fb.any()
    assert np.array_equal(team.edge_leader[fb], team.edge_follower[fb])  # dormant
    rec = Engine(sc).run()
    ref = ReferenceSimulation(sc).run()
    assert np.abs(rec.pose[:, 0] - ref.pose).max() <= 1e-9


def test_repair_after_with_another_law_is_refused():
    d = with_repair(column(n=3))
    d["robots"][2]["law"] = "neighbor-referenced"
    with pytest.raises(ValueError, match=r"controller\.repair_after: expected every robot "
                                         r"to run the neighbor-following law \(robot 2"):
        load_scenario(d)


@pytest.mark.parametrize("value, says", [
    (0, "expected a value greater than 0"), (True, "expected a number"),
    (-1.0, "expected a value greater than 0")])
def test_a_bad_repair_after_is_refused_with_its_field_path(tmp_path, capsys, value, says):
    d = with_repair(column(n=3), value)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(d), encoding="utf-8")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "controller.repair_after" in err and says in err
    assert "Traceback" not in err


def test_the_example_of_docs_model_md_runs(capsys):
    text = (Path(__file__).parents[1] / "docs" / "model.md").read_text(encoding="utf-8")
    section = text[text.index("**Re-attaching when unseen**"):]
    block = re.search(r"```python\n(.*?)```", section, flags=re.S).group(1)
    exec(compile(block, "docs/model.md", "exec"), {})  # noqa: S102 - our own documentation
    # the numbers its comment promises: 2 m behind robot 0, robot 1 out of sight
    assert capsys.readouterr().out.split() == ["2.0", "False"]


@pytest.mark.parametrize("repair", ["adopt", "none"])
def test_engine_equals_reference_on_the_grid_with_adopt_occlusion_and_noise(repair):
    d = load_scenario("examples/events_grid12_failure.yaml").model_dump(mode="json",
                                                                        exclude_none=True)
    d["controller"].update(repair=repair, repair_after=0.5)
    d["simulation"]["steps"] = 200
    d["events"][0]["at"] = 5.0
    d["events"][0]["fail"]["mode"] = "vanish"
    d["sensing"]["robot"].update(occlusion=True, distance_variance=1e-4)
    sc = load_scenario(d)
    e = Engine(sc)
    assert e.team.edge_fallback.any()
    rec = e.run()
    ref = ReferenceSimulation(sc).run()
    assert np.abs(rec.pose[:, 0] - ref.pose).max() <= 1e-9
