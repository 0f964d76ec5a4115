"""Behavior of the vectorized engine against the thesis' claims and the physics."""

from __future__ import annotations

import math

import numpy as np
import pytest

import robosquad as rs
from robosquad.engine import Engine

from .helpers import column, grid6

SPACING = 1.0


def steady_lags(res):
    """Distance shortfall of each follower behind its leader at the end (m)."""
    p = res.trajectory[-1]
    return [p[k - 1, 0] - p[k, 0] - SPACING for k in range(1, p.shape[0])]


@pytest.mark.parametrize("speed", [0.1, 0.25])
def test_lag_without_prediction_is_proportional_to_speed(speed):
    # With F = F_max d3 / r inside the controlled radius and velocity u = F dt / m,
    # a follower matching the leader's speed v needs d3 = K_c v, K_c = r m / (F_max dt)
    # (eq. 3.13): the steady lag is K_c * v.
    sc = rs.load_scenario(column(speed=speed, prediction=False, steps=900))
    kc = (
        sc.controller.controlled_radius
        * sc.robot.mass
        / (sc.controller.max_force * sc.simulation.dt)
    )
    res = rs.simulate(sc)
    for lag in steady_lags(res):
        assert lag == pytest.approx(kc * speed, rel=0.02)


def test_lag_ratio_between_two_speeds():
    slow = steady_lags(rs.simulate(column(speed=0.1, prediction=False, steps=900)))
    fast = steady_lags(rs.simulate(column(speed=0.25, prediction=False, steps=900)))
    for a, b in zip(slow, fast, strict=True):
        assert b / a == pytest.approx(2.5, rel=0.02)


@pytest.mark.parametrize("speed", [0.1, 0.25])
def test_prediction_cancels_static_lag(speed):
    res = rs.simulate(column(speed=speed, prediction=True, steps=900))
    for lag in steady_lags(res):
        assert abs(lag) < 0.02 * SPACING
    v = res.velocities[-1, :, 0]
    np.testing.assert_allclose(v, speed, rtol=1e-3)


def test_noise_free_straight_line_keeps_formation():
    from robosquad.metrics import instantaneous_errors

    res = rs.simulate(grid6(steps=600))

    e = instantaneous_errors(res.trajectory, res.formation)
    assert e[300:].max() < 0.01  # after the start-up transient, near zero


def test_noise_raises_formation_error_monotonically():
    variances = [0.0, 0.001, 0.004, 0.016]
    seeds = list(range(6))
    means = []
    for var in variances:
        noise = [
            {"sensing.robot.distance_variance": var, "sensing.robot.angle_variance": var}
        ] * len(seeds)
        out = rs.simulate_batch(grid6(steps=300), seeds, noise=noise)
        means.append(np.mean([r.metrics["average_formation_error"] for r in out]))
    assert all(b > a for a, b in zip(means, means[1:], strict=False)), means


def test_estimation_tracks_leader_heading_without_noise():
    sc = column(speed=0.2, prediction=True, communication=False, steps=200, n=2)
    sc["robots"][0]["path"] = {
        "mode": "speed-time",
        "segments": [
            {"speed": 0.2, "turn_rate": 0.0, "duration": 5},
            {"speed": 0.2, "turn_rate": 6.0, "duration": 100},
        ],
    }
    eng = Engine(rs.load_scenario(sc))
    errs = []
    for k in range(200):
        eng.step()
        if k >= 5:
            st = eng.state
            true_beta = st.theta[0, 0] - st.theta[0, 1]
            est = st.memory["neighbor-following"]["beta_memory"][0, 0]
            errs.append(abs(math.remainder(est - true_beta, 2 * math.pi)))
    # the chord of an arc leads the heading by half the turn per tick, and the
    # leader's heading changes while the follower lags: a few degrees at most
    assert max(errs) < math.radians(6)
    assert np.mean(errs[-100:]) < math.radians(2)


def occlusion_scenario():
    """Follower 1 trails leader 0; robot 2 (another group leader) crosses the sight line."""
    return {
        "schema_version": 1,
        "simulation": {"dt": 0.1, "steps": 160, "seed": 0},
        "behaviors": {"avoid": False},
        "robots": [
            {
                "id": 0,
                "pose": [0, 0, 0],
                "path": {"mode": "speed-time", "segments": [{"speed": 0.1, "duration": 1e4}]},
            },
            {
                "id": 1,
                "pose": [-1.5, 0, 0],
                "follow": [{"robot": 0, "distance": 1.5, "angle": 180}],
            },
            {
                "id": 2,
                "pose": [0.0, -2.0, 90],
                "path": {"mode": "speed-time", "segments": [{"speed": 0.4, "duration": 1e4}]},
            },
        ],
    }


def test_occluded_leader_holds_last_force_then_recovers():
    eng = Engine(rs.load_scenario(occlusion_scenario()))
    seen, forces = [], []
    for _ in range(160):
        info = eng.step()
        seen.append(bool(info.leader_visible[0, 0]))
        forces.append(info.formation_force[0, 1].copy())
    seen = np.array(seen)
    hidden = np.flatnonzero(~seen)
    assert len(hidden) >= 2, "robot 2 should block the sight line for a while"
    first, last = hidden[0], hidden[-1]
    assert seen[:first].all() and seen[last + 1 :].all()
    held = forces[first - 1]
    for k in hidden:
        np.testing.assert_array_equal(forces[k], held)
    # after the crossing the force follows the leader again
    assert not np.array_equal(forces[last + 5], held)
    assert not np.all(np.array(forces[last + 1 :]) == held)


def test_collisions_are_counted():
    sc = {
        "schema_version": 1,
        "simulation": {"dt": 0.1, "steps": 80, "seed": 0},
        "behaviors": {"avoid": False},
        "world": {"obstacles": [{"ngon": {"center": [3.0, 3.0], "radius": 0.5, "sides": 4}}]},
        "robots": [
            {
                "id": 0,
                "pose": [0, 0, 0],
                "path": {"mode": "speed-time", "segments": [{"speed": 0.3, "duration": 100}]},
            },
            {
                "id": 1,
                "pose": [3, 0, 180],
                "path": {"mode": "speed-time", "segments": [{"speed": 0.3, "duration": 100}]},
            },
            {
                "id": 2,
                "pose": [3, 1, 90],
                "path": {"mode": "speed-time", "segments": [{"speed": 0.3, "duration": 100}]},
            },
        ],
    }
    res = rs.simulate(sc)
    c = res.metrics["collisions"]
    assert c["robot_robot"] >= 1  # 0 and 1 drive head on
    assert c["robot_obstacle"] >= 1  # 2 drives into the square
    assert res.contacts.max() >= 1


def test_avoid_prevents_collision_with_obstacle():
    # position-speed: the leader heads for its goal again after the detour (a
    # speed-time leader would keep the heading the avoidance gave it)
    sc = column(speed=0.2, steps=400, n=1)
    sc["robots"][0]["path"] = {
        "mode": "position-speed",
        "segments": [{"to": [6.0, 0.0], "speed": 0.2}],
    }
    sc["world"] = {"obstacles": [{"ngon": {"center": [3.0, 0.3], "radius": 0.4, "sides": 6}}]}
    off = rs.simulate({**sc, "behaviors": {"avoid": False}})
    on = rs.simulate(sc)
    assert off.metrics["collisions"]["robot_obstacle"] >= 1
    assert on.metrics["collisions"]["robot_obstacle"] == 0
    assert np.hypot(*(on.trajectory[-1, 0, :2] - [6.0, 0.0])) < 0.15  # got past it


def test_determinism_and_batch_equals_lone_run():
    sc = grid6(steps=150, noise=0.002, communication=False)
    sc["actuator"] = {"motion_error": 0.05}
    a = rs.simulate(sc, seed=7)
    b = rs.simulate(sc, seed=7)
    np.testing.assert_array_equal(a.trajectory, b.trajectory)
    np.testing.assert_array_equal(a.wheel_speeds, b.wheel_speeds)
    c = rs.simulate(sc, seed=8)
    assert not np.array_equal(a.trajectory, c.trajectory)
    batch = rs.simulate_batch(sc, [8, 7, 9])
    np.testing.assert_array_equal(batch[1].trajectory, a.trajectory)
    np.testing.assert_array_equal(batch[0].trajectory, c.trajectory)


def test_batch_noise_levels_match_lone_runs():
    sc = grid6(steps=120)
    levels = [0.0, 0.003, 0.01]
    noise = [{"sensing.robot.angle_variance": v, "actuator.motion_error": v} for v in levels]
    batch = rs.simulate_batch(sc, [3, 3, 3], noise=noise)
    for ov, res in zip(noise, batch, strict=True):
        lone = rs.simulate(rs.with_overrides(sc, ov), seed=3)
        np.testing.assert_array_equal(res.trajectory, lone.trajectory)


def test_batch_rejects_non_noise_differences():
    with pytest.raises(ValueError, match="only noise fields"):
        rs.simulate_batch(grid6(steps=5), [1], noise=[{"robot.mass": 3.0}])


def test_wheel_speeds_respect_limits_and_acceleration():
    sc = grid6(steps=300, noise=0.01)
    sc["actuator"] = {"motion_error": 0.2}
    sc["robot"] = {"max_wheel_speed": 0.4, "max_wheel_acceleration": 1.0}
    res = rs.simulate(sc)
    assert np.abs(res.wheel_speeds).max() <= 0.4 + 1e-12
    dw = np.abs(np.diff(res.wheel_speeds, axis=0))
    # acceleration bound, widened by the motion error applied after it
    assert dw.max() <= 1.0 * 0.1 + 0.2 * 0.4 * 2 + 1e-12


def test_position_time_path_reaches_waypoints_on_time():
    sc = column(n=1, steps=400)
    sc["robots"][0]["path"] = {
        "mode": "position-time",
        "segments": [{"to": [4.0, 0.0], "time": 20.0}, {"to": [4.0, 3.0], "time": 15.0}],
    }
    res = rs.simulate(sc)
    p = res.trajectory[:, 0, :2]
    d1 = np.hypot(p[:, 0] - 4.0, p[:, 1])
    reach1 = np.argmax(d1 < 0.1) * 0.1
    assert 15.0 < reach1 < 23.0
    d2 = np.hypot(p[:, 0] - 4.0, p[:, 1] - 3.0)
    assert d2.min() < 0.1


def test_position_speed_path_cruises_at_its_speed():
    sc = column(n=1, steps=300)
    sc["robots"][0]["path"] = {
        "mode": "position-speed",
        "segments": [{"to": [6.0, 0.0], "speed": 0.25}],
    }
    res = rs.simulate(sc)
    v = res.velocities[:, 0, 0]
    cruise = v[50:200]
    np.testing.assert_allclose(cruise, 0.25, rtol=1e-6)
    assert np.hypot(*(res.trajectory[-1, 0, :2] - [6.0, 0.0])) < 0.1


def test_speed_time_turn_gives_the_commanded_rates():
    sc = column(n=1, steps=200)
    sc["robots"][0]["path"] = {
        "mode": "speed-time",
        "segments": [{"speed": 0.2, "turn_rate": 9.0, "duration": 100}],
    }
    res = rs.simulate(sc)
    np.testing.assert_allclose(res.velocities[50:, 0, 0], 0.2, rtol=1e-9)
    np.testing.assert_allclose(res.velocities[50:, 0, 1], math.radians(9.0), rtol=1e-9)


def test_switches_change_between_steps():
    sim = rs.Simulation(column(speed=0.2, steps=100))
    sim.step(20)
    sim.set_switch("follow", False, robots=[2])
    info = sim.step()
    assert np.all(info.formation_force[0, 2] == 0)
    assert np.any(info.formation_force[0, 1] != 0)
    with pytest.raises(KeyError):
        sim.set_switch("dance", True)
    # noise by scenario field and in its units: a variance of 0.01 m^2 is a 0.1 m sd
    sim.set_noise({"sensing.robot.distance_variance": 0.01})
    assert sim.noise["sensing.robot.distance_variance"] == 0.01
    assert sim._engine.noise.robot_distance_sd[0] == 0.1
    with pytest.raises(ValueError, match="distance_variance"):
        sim.set_noise({"sensing.robot.distance_variance": float("nan")})
    with pytest.raises(ValueError, match="<= 1"):
        sim.set_noise({"actuator.motion_error": 1.5})
    with pytest.raises(KeyError, match="unknown noise field"):
        sim.set_noise({"robot_distance_sd": 0.1})


def test_cycle_is_rejected_with_members_named():
    sc = column(n=3)
    sc["robots"][0] = {
        "id": 0,
        "pose": [0, 0, 0],
        "follow": [{"robot": 2, "distance": 1, "angle": 0}],
    }
    with pytest.raises(rs.ScenarioError) as err:
        rs.load_scenario(sc)
    msg = str(err.value)
    assert "cycle" in msg and "[0, 1, 2]" in msg and "0 -> 2 -> 1 -> 0" in msg


def test_several_group_leaders():
    sc = column(n=3, steps=200)
    sc["robots"][2] = {
        "id": 2,
        "pose": [0.0, 2.0, 0.0],
        "path": {"mode": "speed-time", "segments": [{"speed": 0.2, "duration": 1e4}]},
    }
    res = rs.simulate(sc)
    assert res.metrics["average_formation_error"] < 0.1
    assert res.formation.shape == (3, 2)


def test_local_minimum_escape_gets_around_a_symmetric_obstacle():
    # Goal straight behind a symmetric octagon: attraction and repulsion cancel on
    # the axis, a pure potential field stalls there; the escape must take over.
    sc = column(steps=450, n=1)
    sc["robots"][0]["path"] = {
        "mode": "position-speed",
        "segments": [{"to": [6.0, 0.0], "speed": 0.2}],
    }
    sc["world"] = {
        "obstacles": [{"ngon": {"center": [3.0, 0.0], "radius": 0.6, "sides": 8, "rotation": 22.5}}]
    }
    eng = Engine(rs.load_scenario(sc))
    escaping = 0
    for _ in range(450):
        eng.step()
        escaping += int(eng.state.memory["neighbor-following"]["escape_side"][0, 0] != 0)
    assert escaping > 0
    assert math.hypot(eng.state.x[0, 0] - 6.0, eng.state.y[0, 0]) < 0.15
    no_escape = {**sc, "controller": {"avoid": {"escape_force": 0.0}}}
    stuck = rs.simulate(no_escape)
    assert stuck.trajectory[-1, 0, 0] < 2.5  # stalls in front of the obstacle


@pytest.mark.parametrize("variant", ["crowd", "short obstacle range", "robots not sensed"])
def test_contacts_searched_only_near_robots_are_all_the_contacts(variant):
    """The fused tick searches contacts only around robots that another robot was near at
    the start of the tick (engine.tick.may_touch); the keys must be those of a search
    around every robot of the new poses, on a crowd of more than DENSE_MAX robots (the
    cell grid) whose robots bump into each other, and where the sensing cannot tell
    (an obstacle range below the reach of a touch, robots not sensed as obstacles)."""
    from robosquad.bench import lattice_team
    from robosquad.engine.packed import world_arrays
    from robosquad.engine.tick import ALL_NEAR, kernels

    sc = lattice_team(64)
    for rb in sc["robots"][:24]:  # the first three rows 0.33 m apart (radius 0.15): they
        # touch as they jostle; the others 1 m apart, 3 m behind, touch none
        rb["pose"] = [0.33 * rb["pose"][0], 0.33 * rb["pose"][1], rb["pose"][2]]
    sc["robots"][0]["pose"][2] = 30.0
    if variant == "short obstacle range":
        sc["sensing"]["obstacle"]["range"] = 0.05
    if variant == "robots not sensed":
        sc["sensing"]["obstacle"]["detect_robots"] = False
    eng = Engine(rs.load_scenario(sc), seeds=[0, 1])
    a = eng.model.arrays
    full = kernels(False)["contacts"]
    touched = 0
    for _ in range(40):
        eng.step()
        s = eng.state
        rr, ro, _, _, now = full(s.x, s.y, a.robot_params, a.scalars, *world_arrays(a),
                                 np.zeros(0, np.int64), np.zeros(0, np.int64), ALL_NEAR)
        np.testing.assert_array_equal(s.contacts_rr, rr)
        np.testing.assert_array_equal(s.contacts_ro, ro)
        touched += int(now.sum())
    assert touched > 0  # there were contacts to find
