"""Follow-graph repair (issue 11, section 2): a grid of 12 whose middle robot, or its
group leader, fails at 20 s. With ``controller.repair: adopt`` every remaining robot is
back within 0.2 m of its slot in the repaired graph within 30 s and moves on with the
group; with ``repair: none`` the robots behind the failed one stop (as before events
existed). The slot is checked against each follower's leader after repair, which the
test computes from the graph (not from the run)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosquad.engine import Engine
from robosquad.reference import ReferenceSimulation
from robosquad.scenario import load_scenario
from robosquad.scenario.graph import find_cycle

MIDDLE = "examples/events_grid12_failure.yaml"
LEADER = "examples/events_grid12_leader_failure.yaml"
FAIL_AT = 20.0


def scenario(path, repair, mode="stop"):
    d = load_scenario(path).model_dump(mode="json", exclude_none=True)
    d["controller"]["repair"] = repair
    d["events"][0]["fail"]["mode"] = mode
    return load_scenario(d)


def live_edges(team):
    return [(int(f), int(l), float(d), float(g)) for f, l, d, g in
            zip(team.edge_follower, team.edge_leader, team.edge_d2, team.edge_gamma,
                strict=True) if f != l]


def slot_error(team, pose):
    """(T, N) distance of each follower from d2 (cos, sin)(theta_l + gamma) beside its
    first leader (eqs. 3.7-3.8 in the world frame); 0 for group leaders."""
    out = np.zeros(pose.shape[:2])
    first = {}
    for f, l, d, g in live_edges(team):
        first.setdefault(f, (l, d, g))
    for f, (l, d, g) in first.items():
        want = pose[:, l, :2] + d * np.stack([np.cos(pose[:, l, 2] + g),
                                              np.sin(pose[:, l, 2] + g)], axis=-1)
        out[:, f] = np.linalg.norm(pose[:, f, :2] - want, axis=1)
    return out


def run(sc):
    e = Engine(sc)
    return e, e.run()


@pytest.mark.parametrize("path, failed, mode", [
    (MIDDLE, 4, "stop"), (MIDDLE, 4, "vanish"), (LEADER, 0, "stop")])
def test_with_repair_every_robot_is_back_in_its_slot_within_30_s(path, failed, mode):
    e, rec = run(scenario(path, "adopt", mode))
    team = e.team
    dt = team.dt
    others = [i for i in range(team.n) if i != failed]
    err = slot_error(team, rec.pose[:, 0])
    back = round((FAIL_AT + 30.0) / dt)
    assert err[back:, others].max() < 0.2
    # none stranded: each moves on at the group's cruise speed, 0.3 m/s
    assert np.allclose(rec.velocity[-1, 0, others, 0], 0.3, atol=0.02)
    assert rec.collisions_robot.sum() == 0
    # the repaired graph is acyclic and reaches one group leader from every robot
    graph = {i: [l for f, l, _, _ in live_edges(team) if f == i] for i in others}
    assert find_cycle(graph) is None
    roots = [i for i in others if not graph[i]]
    assert len(roots) == 1
    assert all(failed not in graph[i] for i in others)


def test_repair_adopts_the_failed_leaders_leader_at_the_composed_offset():
    e, _ = run(scenario(MIDDLE, "adopt"))
    # robot 7 followed 4 (1 m behind), 4 followed 1 (1 m behind): 7 follows 1, 2 m behind
    (f, l, d, g), = [x for x in live_edges(e.team) if x[0] == 7]
    assert (l, d) == (1, pytest.approx(2.0))
    assert abs(abs(g) - math.pi) < 1e-12


def test_a_failed_group_leader_is_succeeded_by_its_first_follower():
    e, rec = run(scenario(LEADER, "adopt"))
    t = e.team
    assert not t.has_leaders[1] and t.path_mode[1] == t.path_mode.max()
    # robot 3 was 1 m behind 0, robot 1 1 m right of 0: 3 is now behind-left of 1
    (f, l, d, g), = [x for x in live_edges(t) if x[0] == 3]
    assert l == 1 and d == pytest.approx(math.sqrt(2.0))
    assert math.degrees(g) == pytest.approx(135.0)
    # robot 1 goes on along robot 0's path: straight ahead at 0.3 m/s
    assert rec.velocity[-1, 0, 1, 0] == pytest.approx(0.3, abs=1e-6)


@pytest.mark.parametrize("path, failed, behind", [
    (MIDDLE, 4, [7, 10]), (LEADER, 0, list(range(1, 12)))])
def test_without_repair_the_robots_behind_it_stop(path, failed, behind):
    e, rec = run(scenario(path, "none"))
    v = np.abs(rec.velocity[-100:, 0, :, 0])  # the last 10 s
    assert v[:, behind].max() < 0.01
    moving = [i for i in range(12) if i != failed and i not in behind]
    if moving:
        assert np.allclose(rec.velocity[-1, 0, moving, 0], 0.3, atol=0.02)
    # the graph is as the file wrote it
    assert live_edges(e.team) == live_edges(Engine(scenario(path, "none")).team)


def test_repair_engine_equals_reference():
    sc = scenario(MIDDLE, "adopt")
    d = sc.model_dump(mode="json", exclude_none=True)
    d["simulation"]["steps"] = 260
    d["events"][0]["at"] = 5.0
    sc = load_scenario(d)
    _, rec = run(sc)
    ref = ReferenceSimulation(sc).run()
    assert np.abs(rec.pose[:, 0] - ref.pose).max() <= 1e-9
