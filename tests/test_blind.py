"""The blind rules (controller.blind, thesis 4.3.2 B) and the estimation window
(controller.estimation.window, eqs. 3.16-3.22 over more than two sightings).

Each expected value comes from the rule's geometry, not from a run: a body-frame
force held while blind is a constant (v, omega), i.e. a circle; the same force held
in the compass frame is a fixed world direction, i.e. a straight line; a
dead-reckoning follower steers toward where its leader should be, and stops
following after ``blind_timeout``; a least-squares line through k + 1 sightings
has a slope variance 12 / (k (k + 1) (k + 2)) of the two-point form's 2 (per axis,
in units of the sighting variance over a tick squared).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import robosquad as rs
from robosquad.engine import Engine
from robosquad.reference import ReferenceSimulation


def runaway(blind: str, **extra) -> rs.Scenario:
    """A leader that outruns its follower (slower wheels, a short sensor range): the
    follower sees it for a few seconds, then never again."""
    doc = {
        "schema_version": 1, "name": f"runaway_{blind}",
        "simulation": {"dt": 0.1, "steps": 900, "seed": 1},
        "sensing": {"robot": {"range": 1.6}},
        "controller": {"blind": blind, "blind_timeout": 3.0},
        "robots": [
            {"id": 0, "pose": [0, 0, 0],
             "path": {"mode": "speed-time", "segments": [{"speed": 0.45, "duration": 200.0}]}},
            {"id": 1, "pose": [-1.0, 0.05, 0], "physics": {"max_wheel_speed": 0.2},
             "follow": [{"robot": 0, "distance": 1.0, "angle": 170.0}]},
        ],
    }
    sc = rs.load_scenario(doc)
    return rs.with_overrides(sc, extra) if extra else sc


def _blind_from(res) -> int:
    """The first step from which the follower never sees its leader again."""
    seen = res.sees_leader[:, 1]
    last = int(np.flatnonzero(seen)[-1])
    assert last < len(seen) - 300, "the follower must be blind for the last 30 s"
    return last + 1


def test_hold_drives_a_circle():
    res = rs.simulate(runaway("hold"))
    k = _blind_from(res)
    # a constant body-frame force with a lateral part: a constant (v, omega), so the
    # follower drives a circle (arc)
    tail = res.velocities[k + 20:, 1]
    assert np.ptp(tail[:, 0]) < 1e-9 and np.ptp(tail[:, 1]) < 1e-9
    assert abs(tail[0, 1]) > 0.01 and tail[0, 0] > 0.05


def test_hold_world_keeps_a_world_direction():
    res = rs.simulate(runaway("hold-world"))
    k = _blind_from(res)
    th = np.unwrap(res.trajectory[k:, 1, 2])
    tail = th[len(th) // 2:]
    assert np.ptp(tail) < 0.05  # straight: the heading settles on the held direction
    v = res.velocities[k:, 1, 0]
    assert v[len(v) // 2:].min() > 0.1  # and it keeps driving


def test_dead_reckon_follows_then_stops():
    res = rs.simulate(runaway("dead-reckon"))
    k = _blind_from(res)
    dt = res.dt
    timeout = int(round(3.0 / dt))
    th = res.trajectory[k:k + timeout, 1, 2]
    # the reckoned leader drives on along +x: the follower keeps that heading
    assert np.abs(np.angle(np.exp(1j * th))).max() < 0.2
    assert res.velocities[k + timeout // 2, 1, 0] > 0.1
    # after the timeout the formation force is zero and nothing else drives it
    assert abs(res.velocities[-1, 1, 0]) < 1e-6 and abs(res.velocities[-1, 1, 1]) < 1e-6


def leader_and_follower(window: int, noise: float, *, stop_after: float = 200.0,
                        threshold: float = 1e-4) -> rs.Scenario:
    doc = {
        "schema_version": 1, "name": "estimate",
        "simulation": {"dt": 0.1, "steps": 400, "seed": 4},
        "communication": {"enabled": False},
        # robots are not obstacles here, so that a stopped leader is not pushed on by
        # the follower closing in behind it
        "sensing": {"robot": {"distance_variance": noise, "angle_variance": noise},
                    "obstacle": {"detect_robots": False}},
        "controller": {"estimation": {"window": window}, "stationary_threshold": threshold},
        "robots": [
            {"id": 0, "pose": [0, 0, 0],
             "path": {"mode": "speed-time",
                      "segments": [{"speed": 0.2, "duration": stop_after}]}},
            {"id": 1, "pose": [-1.0, 0.0, 0],
             "follow": [{"robot": 0, "distance": 1.0, "angle": 180.0}]},
        ],
    }
    return rs.load_scenario(doc)


def _estimates(sc: rs.Scenario):
    """Per tick: the estimated relative heading beta and speed of the leader (from
    StepInfo: the shift d_c = K_c v_l with prediction on), and the true ones."""
    eng = Engine(sc, seeds=[sc.simulation.seed])
    k_c = eng.team.k_c[1]
    out = []
    for _ in range(sc.simulation.steps):
        before = eng.state.copy()
        info = eng.step()
        true_beta = np.angle(np.exp(1j * (before.theta[0, 0] - before.theta[0, 1])))
        out.append((info.beta[0, 0], info.prediction_shift[0, 0] / k_c, true_beta,
                    before.v[0, 0]))
    return np.array(out)


def test_window_is_exact_for_a_straight_leader():
    est = _estimates(leader_and_follower(4, 0.0))
    late = est[100:]  # both at cruise: positions lie on a line at constant speed
    np.testing.assert_allclose(late[:, 0], late[:, 2], atol=1e-9)
    np.testing.assert_allclose(late[:, 1], late[:, 3], rtol=1e-6)


def test_window_shrinks_the_estimate_noise():
    """sd ratio of the slopes: sqrt((12 / (k (k + 1) (k + 2))) / 2) = 0.17 for k = 5."""
    errs = {}
    for w in (1, 5):
        est = _estimates(leader_and_follower(w, 1e-5))[100:]
        errs[w] = np.sqrt(np.mean((est[:, 1] - est[:, 3]) ** 2))
    assert errs[5] < 0.5 * errs[1], errs


def test_a_stopped_leader_is_recognised_with_a_window():
    """After the leader stops, a threshold above the slope's noise floor (1 cm
    sightings, k = 10: sd about 1 cm * sqrt(2 * 12 / 1320) = 1.3 mm per tick) says
    it stands still; the two-point form, whose floor is sqrt(2) * 1 cm, cannot."""
    counts = {}
    for w in (1, 10):
        sc = leader_and_follower(w, 1e-4, stop_after=15.0, threshold=0.005)
        est = _estimates(sc)
        stopped = est[250:]  # the leader stopped at 15 s and has come to rest
        assert np.abs(stopped[:, 3]).max() < 1e-6
        counts[w] = float(np.mean(stopped[:, 1] == 0.0))
    assert counts[10] > 0.9 and counts[1] < 0.3, counts


CASES = list(itertools.product(["hold", "hold-world", "dead-reckon"], [1, 4], [True, False]))


@pytest.mark.parametrize(("blind", "window", "comm"), CASES)
def test_engine_matches_the_reference(blind, window, comm):
    sc = rs.load_scenario("examples/fig28_grid6_obstacles_single.yaml")
    sc = rs.with_overrides(sc, {
        "controller.blind": blind, "controller.blind_timeout": 3.0,
        "controller.estimation.window": window, "communication.enabled": comm,
        "simulation.steps": 250, "sensing.robot.distance_variance": 0.001,
        "sensing.robot.angle_variance": 0.001, "sensing.compass.variance": 0.001,
        "sensing.odometry.distance_variance": 1e-6})
    eng = Engine(sc, seeds=[7])
    ref = ReferenceSimulation(sc, seed=7)
    blind_steps = 0
    for _ in range(250):
        info = eng.step()
        ref.step()
        blind_steps += int((~info.sees_leader).sum())
        np.testing.assert_allclose(eng.state.pose[0], ref.pose(), rtol=0, atol=1e-9)
    assert blind_steps > 10  # the rule was in play


def test_split_path_equals_the_fused_tick_for_every_rule():
    from robosquad.controllers import NeighborFollowing, register, unregister

    class Copy(NeighborFollowing):  # the built-in law, run through the split path
        name = "nf-copy"

    register("nf-copy", Copy)
    try:
        for blind, window in itertools.product(["hold-world", "dead-reckon"], [1, 4]):
            over = {"controller.blind": blind, "controller.estimation.window": window,
                    "simulation.steps": 200, "communication.enabled": False,
                    "sensing.robot.angle_variance": 0.002, "sensing.compass.variance": 1e-3}
            sc = rs.with_overrides(
                rs.load_scenario("examples/fig28_grid6_obstacles_single.yaml"), over)
            a = Engine(sc, seeds=[3, 4])
            b = Engine(rs.with_overrides(sc, {"controller.law": "nf-copy"}), seeds=[3, 4])
            assert a.model.fused and not b.model.fused
            a.run(200, record=False)
            b.run(200, record=False)
            assert np.array_equal(a.state.pose, b.state.pose), (blind, window)
            for key, arr in a.state.memory["neighbor-following"].items():
                assert np.array_equal(arr, b.state.memory["nf-copy"][key]), key
    finally:
        unregister("nf-copy")
