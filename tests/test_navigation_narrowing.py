"""Narrowing: a group whose formation fits no way passes the narrow part as a column
and re-forms after it (issue 21 sec. 2, "Narrowing"; docs/model.md, "Narrowing")."""

from __future__ import annotations

import numpy as np
import pytest

import robosquad as rs
from robosquad.engine import Engine
from robosquad.examples import example_path
from robosquad.metrics.formation import instantaneous_errors
from robosquad.reference import ReferenceSimulation
from robosquad.scenario import ScenarioError
from robosquad.scenario.formation import formation_slots
from robosquad.scenario.navigation import goal_setups, narrowing_events

EXAMPLE = example_path("goal_grid6_narrowing")


def test_no_way_for_the_grid_so_it_plans_a_column_and_its_two_switches():
    sc = rs.load_scenario(EXAMPLE)
    setup = goal_setups(sc)[0]
    n = setup.narrowing
    assert n is not None and n.footprint == pytest.approx(0.65 + 0.2)
    assert setup.clearance == pytest.approx(0.15 + 0.2) and setup.offset == 0.0
    # the column: every follower behind the one before it, 0.7 m apart (rims + 0.2 m
    # influence + 0.2 m), the leader first
    leaders = {rid: lead for rid, lead, _ in n.column}
    assert sorted(leaders) == [1, 2, 3, 4, 5] and all(d == pytest.approx(0.7)
                                                      for *_, d in n.column)
    chain = [0]
    while len(chain) < 6:
        chain.append(next(r for r, lead in leaders.items() if lead == chain[-1]))
    into, back = narrowing_events(sc)
    assert into.at == pytest.approx(n.into) and back.at == pytest.approx(n.back)
    # the narrow part: where the door posts (x 10..10.4, y +-0.5) come nearer the track
    # (y = 0) than the grid's clearance; the column forms its length (3.5 m) plus 2 m
    # before it, at 0.25 m/s; from there the leader goes at half speed until as far past
    # it, and the group switches back 1.2 times later than that brings the leader there
    reach = np.sqrt(0.85**2 - 0.5**2)
    x_in, x_out = 10 - reach - 5.5, 10.4 + reach + 5.5
    assert n.into == pytest.approx(x_in / 0.25, abs=0.05 / 0.25)
    # (to a sample: 0.05 m at 0.125 m/s, times 1.2)
    assert n.back == pytest.approx(1.2 * (x_in / 0.25 + (x_out - x_in) / 0.125), abs=1.0)
    # back to the scenario's own follow records
    assert {rid: [(f.robot, f.distance, f.angle) for f in recs]
            for rid, recs in back.formation.follow.items()} == {
        r.id: [(f.robot, f.distance, f.angle) for f in r.follow] for r in sc.robots if r.follow}


def test_narrowing_can_be_turned_off_and_never_goes_below_one_robot():
    with pytest.raises(ScenarioError, match="no way"):
        rs.with_overrides(EXAMPLE, {"robots.0.path.narrow": False})
    data = rs.load_scenario(EXAMPLE).model_dump(mode="json", exclude_none=True)
    data["world"]["obstacles"][0]["polygon"][2][1] = -0.3  # a 0.6 m door: < 2 x 0.35 m
    data["world"]["obstacles"][0]["polygon"][3][1] = -0.3
    data["world"]["obstacles"][1]["polygon"][0][1] = 0.3
    data["world"]["obstacles"][1]["polygon"][1][1] = 0.3
    with pytest.raises(ScenarioError, match=r"robots\[0\]\.path\.segments\[0\]: no way"):
        rs.load_scenario(data)


def test_engine_and_reference_agree_through_the_switch_into_the_column():
    sc = rs.with_overrides(EXAMPLE, {"simulation.steps": 260})
    rec = Engine(sc).run()
    ref = ReferenceSimulation(sc).run()
    assert np.abs(rec.pose[:, 0] - ref.pose).max() < 1e-9


@pytest.mark.slow
def test_the_grid_passes_the_door_as_a_column_and_arrives_re_formed():
    sc = rs.load_scenario(EXAMPLE)
    rec = Engine(sc).run()
    pose = rec.pose[:, 0]
    assert rec.collisions_obstacle.sum() == 0 and rec.collisions_robot.sum() == 0
    assert (pose[-1, :, 0] > 10.4 + 5).all()
    n = goal_setups(sc)[0].narrowing
    dt = sc.simulation.dt
    k_in, k_back = int(n.into / dt) + 1, int(n.back / dt) + 1
    # a column while it passes: every robot within 0.2 m of the leader's track (y = 0)
    passing = [k for k in range(k_in, k_back) if 9.5 < pose[k, :, 0].mean() < 11]
    assert passing and np.abs(pose[passing, :, 1]).max() < 0.2
    # it came to rest at the goal in its grid again
    err = instantaneous_errors(pose, formation_slots(sc))[-1].mean()
    assert err <= 0.05 and np.hypot(*(pose[-1, 0, :2] - (30, 0))) < 0.1
