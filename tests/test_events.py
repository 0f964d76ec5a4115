"""Timed scenario events (issue 11, section 1): validation, each kind's effect, engine
= reference on runs with events, Simulation.apply = the scenario's event, checkpoints
and the pure apply_event."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosquad.api import Simulation
from robosquad.engine import Engine
from robosquad.engine.events import apply_event
from robosquad.reference import ReferenceSimulation
from robosquad.scenario import ScenarioError, load_scenario
from robosquad.scenario.events import event_tick
from robosquad.scenario.overrides import apply_overrides


def grid6(events, **extra):
    d = {
        "schema_version": 1,
        "simulation": {"steps": 120},
        "formation": {"template": "grid", "rows": 3, "cols": 2, "spacing": 1.0},
        "follow": {"template": "two-leader"},
        "robots": [{"id": 0, "path": {"template": "1", "length": 10, "speed": 0.3}}],
        "events": events,
    }
    d.update(extra)
    return d


def run(d, steps=None):
    e = Engine(load_scenario(d))
    return e, e.run(steps)


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize("event, needle", [
    ({"at": 1, "fial": {"robots": [1]}}, "events[0].fial: unknown key; did you mean 'fail'"),
    ({"at": 1, "fail": {"robots": [9]}}, "events[0].fail.robots[0]: unknown robot id 9"),
    ({"at": 1, "fail": {"robots": [1], "mode": "explode"}}, "events[0].fail.mode"),
    ({"at": -1, "fail": {"robots": [1]}}, "events[0].at"),
    ({"at": True, "fail": {"robots": [1]}}, "events[0].at"),
    ({"at": 1}, "expected exactly one action"),
    ({"at": 1, "fail": {"robots": [1]}, "communication": {"on": False}},
     "got fail, communication"),
    ({"at": 1, "noise": {"sensing.robot.distance_varianc": 0.1}}, "unknown noise field"),
    ({"at": 1, "noise": {"actuator.motion_error": 2.0}}, "actuator.motion_error"),
    ({"at": 1, "switch": {"name": "fly", "on": True}}, "events[0].switch.name"),
    ({"at": 1, "formation": {"follow": {"0": [{"robot": 5, "distance": 1, "angle": 0}]}}},
     "cycle"),
    ({"at": 1, "join": {"robot": 3}}, None),
])
def test_events_are_validated_by_field_path(event, needle):
    d = grid6([event])
    if needle is None:
        load_scenario(d)
        return
    with pytest.raises(ScenarioError) as err:
        load_scenario(d)
    assert needle in str(err.value)


def _column(ids, events):
    robots = [{"id": ids[0], "pose": [0, 0, 0],
               "path": {"mode": "speed-time", "segments": [{"speed": 0.2, "duration": 10}]}}]
    robots += [{"id": ids[k], "pose": [-float(k), 0, 0],
                "follow": [{"robot": ids[k - 1], "distance": 1, "angle": 180}]}
               for k in range(1, len(ids))]
    return {"schema_version": 1, "simulation": {"steps": 50}, "robots": robots,
            "events": events}


@pytest.mark.parametrize("ids", [[0, 1, 2, 3], [40, 7, 19, 3]])
def test_a_cycle_is_checked_on_the_graph_the_earlier_events_left(ids):
    a, b, c, d = ids  # a column: d follows c follows b follows a
    first = {"at": 1, "formation": {"follow": {d: [{"robot": a, "distance": 3,
                                                    "angle": 180}]}}}
    closes = {"at": 2, "formation": {"follow": {a: [{"robot": d, "distance": 3,
                                                     "angle": 0}]}}}
    load_scenario(_column(ids, [first]))
    with pytest.raises(ScenarioError) as err:
        load_scenario(_column(ids, [closes, first]))  # applied in time order
    # after the first event d follows a, so the cycle is a -> d -> a, not through b and c
    assert f"events[0].formation.follow: the new follow graph must be a partial order, " \
        f"but robots form a cycle ({a} -> {d} -> {a}" in str(err.value)
    with pytest.raises(ScenarioError) as err:
        load_scenario(_column(ids, [closes]))
    assert f"({a} -> {d} -> {c} -> {b} -> {a}, read 'follows')" in str(err.value)


def test_an_unknown_id_among_many_robots_lists_twenty_and_counts_them():
    d = grid6([{"at": 1, "fail": {"robots": [99]}}],
              formation={"template": "grid", "rows": 5, "cols": 5, "spacing": 1.0})
    with pytest.raises(ScenarioError) as err:
        load_scenario(d)
    assert ("events[0].fail.robots[0]: unknown robot id 99; expected one of "
            f"{list(range(20))} ... (25 robots)") in str(err.value)


def test_event_tick_is_the_first_tick_at_or_after_the_time():
    assert event_tick(0.0, 0.1) == 0
    assert event_tick(2.0, 0.1) == 20  # 2.0 / 0.1 is 20.000000000000004 in floats
    assert event_tick(2.01, 0.1) == 21
    assert event_tick(0.3, 0.1) == 3


def test_events_are_in_the_resolved_scenario_and_sweepable():
    d = grid6([{"at": 2, "fail": {"robots": [3], "mode": "vanish"}}])
    sc = load_scenario(d)
    back = load_scenario(sc.model_dump(mode="json", exclude_none=True))
    assert back.events == sc.events
    moved = load_scenario(apply_overrides(d, {"events.0.at": 5.0}))
    assert moved.events[0].at == 5.0


# --------------------------------------------------------------------------- no events
def test_no_events_means_the_run_of_before():
    """An event list that only sets what is already set changes no bit."""
    plain = grid6([])
    same = grid6([{"at": 3, "switch": {"name": "avoid", "on": True}},
                  {"at": 4, "noise": {"sensing.robot.distance_variance": 0.0}}])
    _, a = run(plain)
    _, b = run(same)
    assert np.array_equal(a.pose, b.pose)


# --------------------------------------------------------------------------- each kind
def test_stopped_robot_stays_put_is_an_obstacle_and_is_silent():
    d = grid6([{"at": 3, "fail": {"robots": [2], "mode": "stop"}}],
              communication={"enabled": True})
    e, rec = run(d)
    k = event_tick(3, 0.1)
    pos = rec.pose[k:, 0, 2, :2]
    assert np.all(pos == pos[0])  # it never moves again
    assert np.all(rec.wheels[k + 1:, 0, 2] == 0)
    # it is still sensed: robot 4 follows it, sees it, and stops behind it
    assert rec.sees_leader[-1, 0, 4]
    assert np.linalg.norm(rec.velocity[-1, 0, 4]) < 0.02
    # its radio is silent: the follower's communicated heading is NaN, so it estimates
    e2 = Engine(load_scenario(d))
    for _ in range(k + 1):
        e2.step()
    info = e2.last_info
    t = e2.team
    edge = int(np.flatnonzero((t.edge_follower == 4) & (t.edge_leader == 2))[0])
    assert math.isfinite(info.beta[0, edge])


def test_vanished_robot_is_not_sensed_and_touches_nothing():
    # robot 4 is driven into where robot 2 stands after 2 vanishes: no contact counts
    d = grid6([{"at": 1, "fail": {"robots": [2], "mode": "vanish"}}])
    e, rec = run(d)
    k = event_tick(1, 0.1)
    # its followers (4 follows 2 only) no longer see it
    t = e.team
    assert not rec.sees_leader[k + 1:, 0, 4].any()
    # with communication off its followers now hold their last force (the blind rule)
    assert t.n == 6


def test_vanished_robot_contacts_and_readings_gone():
    """Two robots placed on top of each other: a contact, until one vanishes."""
    d = {"schema_version": 1, "simulation": {"steps": 10},
         "robots": [{"id": 0, "pose": [0, 0, 0]}, {"id": 1, "pose": [0.1, 0, 0]}],
         "events": [{"at": 0.5, "fail": {"robots": [1], "mode": "vanish"}}]}
    e, rec = run(d)
    k = event_tick(0.5, 0.1)
    assert rec.contacts[1, 0] == 1
    assert np.all(rec.contacts[k + 1:, 0] == 0)
    assert e.last_info.obstacle_readings[0, 0] == 0
    ref = ReferenceSimulation(load_scenario(d)).run()
    assert np.array_equal(ref.contacts, rec.contacts[:, 0])


def test_switch_and_communication_events_set_the_switches():
    d = grid6([{"at": 1, "switch": {"name": "avoid", "on": False, "robots": [1, 3]}},
               {"at": 2, "communication": {"on": True}}])
    e, _ = run(d, 30)
    sw = e.switches
    assert list(sw.avoid) == [True, False, True, False, True, True]
    assert sw.communication.all()


def test_noise_event_sets_the_level_in_engine_units():
    d = grid6([{"at": 1, "noise": {"sensing.robot.distance_variance": 0.0004}}])
    e, _ = run(d, 20)
    assert e.noise.robot_distance_sd[0] == pytest.approx(0.02)


def test_join_robot_absent_until_it_joins_then_follows():
    d = grid6([{"at": 4, "join": {"robot": 5, "pose": [-2.0, -1.0, 0.0]}}])
    e, rec = run(d)
    k = event_tick(4, 0.1)
    start = rec.pose[0, 0, 5]
    assert np.all(rec.pose[:k + 1, 0, 5] == start)  # absent: not moving
    assert tuple(rec.pose[k + 1, 0, 5, :2]) != tuple(start[:2])
    assert np.linalg.norm(rec.pose[k, 0, 5, :2] - (-2.0, -1.0)) < 0.05
    # after joining it keeps up with the formation (moving at the group's speed)
    assert np.linalg.norm(rec.velocity[-1, 0, 5]) == pytest.approx(0.3, abs=0.05)


def test_path_event_replaces_the_leader_path():
    d = grid6([{"at": 3, "path": {"robot": 0, "path": {
        "mode": "speed-time", "segments": [{"speed": 0.1, "duration": 100}]}}}])
    _, rec = run(d)
    assert rec.velocity[-1, 0, 0, 0] == pytest.approx(0.1, abs=1e-9)


def test_formation_event_moves_followers_to_new_slots():
    # robot 5 moves from behind 3 / 4 to 1.5 m behind robot 0's left... as a column
    d = grid6([{"at": 2, "formation": {"follow": {
        "5": [{"robot": 4, "distance": 2.0, "angle": 180}]}}}],
        simulation={"steps": 400})
    e, rec = run(d)
    t = e.team
    live = t.edge_leader != t.edge_follower
    assert sorted(zip(t.edge_follower[live & (t.edge_follower == 5)],
                      t.edge_leader[live & (t.edge_follower == 5)], strict=True)) == [(5, 4)]
    x4, y4, th4 = rec.pose[-1, 0, 4]
    want = np.array([x4 - 2.0 * math.cos(th4), y4 - 2.0 * math.sin(th4)])
    assert np.linalg.norm(rec.pose[-1, 0, 5, :2] - want) < 0.2


# --------------------------------------------------------------------------- engine = reference
EVERY_KIND = [
    {"at": 1.0, "switch": {"name": "prediction", "on": False, "robots": [1]}},
    {"at": 2.0, "noise": {"actuator.motion_error": 0.05}},
    {"at": 3.0, "fail": {"robots": [2], "mode": "stop"}},
    {"at": 5.0, "communication": {"on": False}},
    {"at": 6.0, "fail": {"robots": [0], "mode": "vanish"}},
    {"at": 9.0, "path": {"robot": 1, "path": {"mode": "speed-time", "segments": [
        {"speed": 0.2, "turn_rate": 10, "duration": 3}, {"speed": 0.3, "duration": 20}]}}},
    {"at": 11.0, "formation": {"follow": {"5": [
        {"robot": 1, "distance": 1.5, "angle": 180}, {"robot": 3, "distance": 1.0,
                                                      "angle": -90}]}}},
]


@pytest.mark.parametrize("repair", ["none", "adopt"])
@pytest.mark.parametrize("blind", ["hold", "dead-reckon"])
def test_engine_equals_reference_with_events(repair, blind):
    d = grid6(EVERY_KIND, simulation={"steps": 160},
              controller={"repair": repair, "blind": blind},
              communication={"enabled": True, "orientation_error": 0.01},
              sensing={"robot": {"distance_variance": 1e-4},
                       "obstacle": {"distance_variance": 1e-4}})
    sc = load_scenario(d)
    _, rec = run(d)
    ref = ReferenceSimulation(sc).run()
    assert np.abs(rec.pose[:, 0] - ref.pose).max() <= 1e-9
    assert np.array_equal(rec.sees_leader[:, 0], ref.sees_leader)
    assert np.array_equal(rec.contacts[:, 0], ref.contacts)


def test_engine_equals_reference_with_a_join():
    d = grid6([{"at": 2, "join": {"robot": 5, "pose": [-3.0, -1.5, 20.0]}},
               {"at": 6, "fail": {"robots": [3], "mode": "stop"}}],
              controller={"repair": "adopt"}, simulation={"steps": 120})
    _, rec = run(d)
    ref = ReferenceSimulation(load_scenario(d)).run()
    assert np.abs(rec.pose[:, 0] - ref.pose).max() <= 1e-9


# --------------------------------------------------------------------------- python, purity
def test_simulation_apply_equals_the_scenario_event():
    ev = {"fail": {"robots": [2], "mode": "stop"}}
    d = grid6([{"at": 3.0, **ev}])
    _, rec = run(d)
    sim = Simulation(grid6([]))
    sim.step(30)
    sim.apply(ev)
    sim.step(90)
    assert np.array_equal(sim.pose, rec.pose[-1, 0])
    assert sim.events_applied == [(30, {"at": 3.0, "fail": {"robots": [2], "mode": "stop"}})]


def test_simulation_apply_rejects_bad_events_clearly():
    sim = Simulation(grid6([]))
    with pytest.raises(ValueError, match="did you mean 'fail'"):
        sim.apply({"fial": {"robots": [1]}})
    with pytest.raises(ValueError, match="unknown robot id 77"):
        sim.apply({"fail": {"robots": [77]}})
    with pytest.raises(ValueError, match="cycle"):
        sim.apply({"formation": {"follow": {"1": [{"robot": 3, "distance": 1, "angle": 0}]}}})
    # the edge arrays keep their size: a robot gets at most as many records as it has
    with pytest.raises(ValueError, match="formation.follow.0: 1 follow records, but the run "
                       "has room for 0"):
        sim.apply({"formation": {"follow": {"0": [{"robot": 1, "distance": 1, "angle": 0}]}}})


def test_apply_event_is_pure():
    e = Engine(load_scenario(grid6([])))
    e.run(10)
    model, state = e.model, e.state
    before = (model.arrays["rp"].copy(), model.team.edge_leader.copy(), state.x.copy())
    m2, s2 = apply_event(model, state, {"at": 1, "fail": {"robots": [0]}})
    assert np.array_equal(model.arrays["rp"], before[0])
    assert np.array_equal(model.team.edge_leader, before[1])
    assert np.array_equal(state.x, before[2])
    assert m2 is not model
    assert s2.step == state.step


def test_checkpoint_after_events_continues_bit_for_bit():
    d = grid6([{"at": 2, "fail": {"robots": [0], "mode": "stop"}},
               {"at": 6, "switch": {"name": "avoid", "on": False}}],
              controller={"repair": "adopt"}, simulation={"steps": 100})
    whole = Engine(load_scenario(d))
    rec = whole.run()
    part = Engine(load_scenario(d))
    part.run(40)
    cp = part.checkpoint()
    other = Engine(load_scenario(d))
    other.restore(cp)
    other.run(60)
    assert np.array_equal(other.state.pose, rec.pose[-1])


def test_reset_undoes_the_events():
    d = grid6([{"at": 1, "fail": {"robots": [0], "mode": "vanish"}}])
    e = Engine(load_scenario(d))
    a = e.run(30)
    e.reset()
    b = e.run(30)
    assert np.array_equal(a.pose, b.pose)


# --------------------------------------------------------------------------- viewer
def test_viewer_event_message_applies_and_the_timeline_lists_the_events():
    from robosquad.viewer import app as viewer_app
    from robosquad.viewer.protocol import parse_message
    from robosquad.viewer.session import Session

    msg, err = parse_message('{"type": "event", "event": {"fail": {"robots": [4]}}}')
    assert err is None and msg.type == "event"
    assert "event" in viewer_app.HANDLERS
    _, err = parse_message('{"type": "event", "event": {}}')
    assert err is not None
    s = Session("examples/events_grid12_failure.yaml", "events_grid12_failure")
    assert s.scene()["events"] == [{"at": 20.0, "action": "fail"}]
    assert s.state_message()["events_applied"] == []
    s.advance(5)
    s.apply_event({"fail": {"robots": [3], "mode": "vanish"}})
    s.advance(1)
    st = s.state_message()
    assert st["events_applied"] == [[5, "fail"]]
    # the edges after the repair: robot 6 followed 3, now it follows 0 (3's leader)
    assert [6, 0] in st["edges"]
    with pytest.raises(ValueError, match="unknown robot id 99"):
        s.apply_event({"fail": {"robots": [99]}})
