"""The pure step and its state: nothing a tick needs lives outside ``State``.

Checkpoints continue bit-identically, the step never changes its inputs, the
contacts of the first recorded row are those of the state a run starts from,
and the number of threads changes no bit of the result.
"""

from __future__ import annotations

import numpy as np
import pytest

import robosquad as rs
from robosquad.engine import Checkpoint, Engine, State, compile_model, initial_state, step

from .helpers import grid6

NF = "neighbor-following"


def _states_equal(a: State, b: State) -> None:
    for name in ("x", "y", "theta", "v", "omega", "wheel_left", "wheel_right", "odometry",
                 "seg_index", "seg_start", "contacts_rr", "contacts_ro", "keys"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.step == b.step
    assert a.memory.keys() == b.memory.keys()
    for law in a.memory:
        for k in a.memory[law]:
            np.testing.assert_array_equal(a.memory[law][k], b.memory[law][k], err_msg=k)


def apart_after_overlap():
    """Robots 0 and 1 start overlapping and drive apart; robot 2 is alone."""
    seg = [{"speed": 0.3, "duration": 1e4}]
    return {
        "schema_version": 1,
        "simulation": {"dt": 0.1, "steps": 60, "seed": 0},
        "behaviors": {"avoid": False},
        "robots": [
            {"id": 0, "pose": [0.0, 0.0, 0.0], "path": {"mode": "speed-time", "segments": seg}},
            {"id": 1, "pose": [0.1, 0.0, 180.0],
             "path": {"mode": "speed-time", "segments": seg}},
            {"id": 2, "pose": [5.0, 5.0, 90.0], "path": {"mode": "speed-time", "segments": seg}},
        ],
    }


def test_contacts_of_the_first_row_are_those_of_the_current_state():
    """Regression: a run started mid-way reported the contacts of tick 0 in its row 0."""
    sim = rs.Simulation(apart_after_overlap())
    first = sim.run(1)
    assert first.contacts[0] == 1  # they start overlapping (centres 0.1 m apart, d = 0.3 m)
    assert first.collisions_robot[0] == 1  # and the scenario's start counts it
    sim.step(30)
    gap = np.hypot(*(sim.pose[0, :2] - sim.pose[1, :2]))
    assert gap > 0.3 * 2  # well apart now
    later = sim.run(5)
    np.testing.assert_array_equal(later.contacts, np.zeros(6, dtype=np.int64))
    np.testing.assert_array_equal(later.collisions_robot, np.zeros(6, dtype=np.int64))


def hard_scenario():
    """Noise everywhere, estimation (no communication), a crossing robot that hides a
    leader, and an obstacle on the group leader's way that needs the escape."""
    sc = grid6(steps=400, noise=0.0004, communication=False)
    sc["robots"][0]["path"] = {
        "mode": "position-speed", "segments": [{"to": [9.0, 0.0], "speed": 0.2}]
    }
    sc["world"] = {"obstacles": [
        {"ngon": {"center": [3.5, 0.0], "radius": 0.5, "sides": 8, "rotation": 22.5}}
    ]}
    sc["sensing"].update({
        "obstacle": {"distance_variance": 1e-4, "angle_variance": 1e-4},
        "compass": {"variance": 1e-4},
        "odometry": {"distance_variance": 1e-6, "angle_variance": 1e-6},
    })
    sc["actuator"] = {"motion_error": 0.03}
    sc["robots"].append({
        "id": 6, "pose": [-0.5, -4.0, 90.0],
        "path": {"mode": "speed-time", "segments": [{"speed": 0.25, "duration": 1e4}]},
    })
    return rs.load_scenario(sc)


def test_checkpoint_restores_mid_escape_with_a_hidden_leader(tmp_path):
    sc = hard_scenario()
    full = Engine(sc, seeds=[11])
    # find a tick where a robot escapes and a leader is hidden, checkpoint there
    at = None
    for k in range(400):
        info = full.step()
        mem = full.state.memory[NF]
        hidden = info.leader_in_range & ~info.leader_visible
        if (mem["escape_side"] != 0).any() and hidden.any():
            at = k + 1
            break
    assert at is not None, "the scenario never had an escape and a hidden leader at once"
    cp = full.checkpoint()
    path = tmp_path / "run.ckpt"
    cp.save(path)
    rest = [full.step() for _ in range(80)]
    # a fresh engine of the same scenario, restored from the file
    other = Engine(sc, seeds=[999])  # its own seed is replaced by the checkpoint's
    other.restore(Checkpoint.load(path))
    assert other.state.step == at
    again = [other.step() for _ in range(80)]
    _states_equal(full.state, other.state)
    for a, b in zip(rest, again, strict=True):
        np.testing.assert_array_equal(a.total_force, b.total_force)
        np.testing.assert_array_equal(a.contacts, b.contacts)


def test_simulation_checkpoint_keeps_switches_and_noise():
    sc = hard_scenario()
    a = rs.Simulation(sc, seed=3)
    a.step(40)
    a.set_switch("avoid", False, robots=[2])
    a.set_noise({"sensing.robot.angle_variance": 0.0004})
    cp = a.checkpoint()
    b = rs.Simulation(sc, seed=3)  # default switches and noise
    b.restore(cp)
    assert not b.switch("avoid")[2]
    assert b.noise["sensing.robot.angle_variance"] == pytest.approx(0.0004, rel=1e-12)
    ra, rb = a.run(60), b.run(60)
    np.testing.assert_array_equal(ra.trajectory, rb.trajectory)


def test_checkpoint_of_another_scenario_is_refused():
    cp = Engine(hard_scenario()).checkpoint()
    other = Engine(rs.load_scenario(grid6(steps=10)))
    with pytest.raises(ValueError, match="another scenario"):
        other.restore(cp)


def test_step_is_pure():
    sc = hard_scenario()
    model = compile_model(sc, replicas=2)
    s0 = initial_state(model, [1, 2])
    for _ in range(30):
        s0, _ = step(model, s0)
    before = s0.copy()
    s1, i1 = step(model, s0)
    _states_equal(s0, before)  # the input state is untouched
    s2, i2 = step(model, s0)  # the same input gives the same output
    _states_equal(s1, s2)
    np.testing.assert_array_equal(i1.total_force, i2.total_force)
    assert s1.step == s0.step + 1


def test_state_file_round_trip():
    model = compile_model(hard_scenario(), replicas=3)
    s = initial_state(model, [5, 6, 7])
    for _ in range(20):
        s, _ = step(model, s)
    _states_equal(State.from_bytes(s.to_bytes()), s)


def test_one_replica_of_a_batch_state_continues_as_the_lone_run():
    sc = hard_scenario()
    batch = compile_model(sc, replicas=3)
    sb = initial_state(batch, [4, 5, 6])
    for _ in range(50):
        sb, _ = step(batch, sb)
    lone_model = compile_model(sc, replicas=1)
    sl = initial_state(lone_model, [5])
    for _ in range(50):
        sl, _ = step(lone_model, sl)
    _states_equal(sb.select([1], batch.team.polygons.count), sl)


def big_scenario():
    """More robots than the all-pairs limit, so the cell grid is used."""
    from robosquad.bench import lattice_team

    sc = lattice_team(120, obstacles=6)
    sc["sensing"]["compass"] = {"variance": 1e-4}
    sc["sensing"]["odometry"] = {"distance_variance": 1e-6, "angle_variance": 1e-6}
    return rs.load_scenario(sc)


def test_thread_count_changes_no_bit():
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.fail("numba reports fewer than 2 threads; the test needs 2")
    sc = big_scenario()
    one = rs.simulate_batch(sc, [1, 2], steps=40, threads=1)
    two = rs.simulate_batch(sc, [1, 2], steps=40, threads=2)
    for a, b in zip(one, two, strict=True):
        np.testing.assert_array_equal(a.trajectory, b.trajectory)
        np.testing.assert_array_equal(a.wheel_speeds, b.wheel_speeds)
        np.testing.assert_array_equal(a.contacts, b.contacts)
    assert np.abs(one[0].trajectory[-1, :, :2] - one[0].trajectory[0, :, :2]).max() > 0.5


def test_thread_count_changes_no_bit_in_a_crowd():
    """Ten blocks of robots on two threads, taken in turn (engine.tick.workers), with
    contacts on every tick (discs wider than the lattice's spacing): the same bits as one
    thread, contact counts and keys included."""
    import numba

    from robosquad.bench import lattice_team

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.fail("numba reports fewer than 2 threads; the test needs 2")
    sc = lattice_team(300, obstacles=6)
    sc["robot"] = {"diameter": 1.05}
    scenario = rs.load_scenario(sc)
    runs = []
    for threads in (1, 2):
        eng = Engine(scenario, seeds=[3, 4], threads=threads)
        infos = [eng.step() for _ in range(15)]
        runs.append((eng.state, infos))
    (s1, i1), (s2, i2) = runs
    _states_equal(s1, s2)
    assert s1.contacts_rr.size > 0  # the contact keys' loop ran
    for a, b in zip(i1, i2, strict=True):
        for name in ("collisions_robot", "collisions_obstacle", "contacts", "total_force",
                     "obstacle_readings"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_waiting_threads_sleep_unless_the_user_chose(monkeypatch):
    from robosquad.engine import simulation

    monkeypatch.delenv("OMP_WAIT_POLICY", raising=False)
    monkeypatch.delenv("GOMP_SPINCOUNT", raising=False)
    simulation._sleeping_waits()
    assert simulation.os.environ["OMP_WAIT_POLICY"] == "PASSIVE"
    monkeypatch.setenv("OMP_WAIT_POLICY", "ACTIVE")
    simulation._sleeping_waits()
    assert simulation.os.environ["OMP_WAIT_POLICY"] == "ACTIVE"
    monkeypatch.delenv("OMP_WAIT_POLICY")
    monkeypatch.setenv("GOMP_SPINCOUNT", "1000")
    simulation._sleeping_waits()
    assert "OMP_WAIT_POLICY" not in simulation.os.environ


def test_threads_must_be_positive():
    with pytest.raises(ValueError, match="threads"):
        Engine(rs.load_scenario(grid6(steps=5)), threads=0)


def test_engine_takes_a_validated_scenario_only():
    with pytest.raises(TypeError, match="load_scenario"):
        Engine(grid6(steps=5))
