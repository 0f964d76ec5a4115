"""The vectorized engine against the scalar reference (``robosquad.reference``).

Every case runs one scenario through both and demands agreement to 1e-9 on
poses, wheel speeds and per-step collision counts (exactly for counts), plus
the diagnostics that explain a mismatch (leader visibility, total force, escape
latch). Each case also asserts that the feature it is about actually fired
(noise drawn, an occlusion, an escape, a contact, ...), so a case cannot pass by
never reaching the code it covers.

The engine switches from all-pairs neighbour search to a cell grid above
``robosquad.engine.kernels.DENSE_MAX`` robots per replica; the cases marked
dense / grid cover both sides. Random scenarios are in ``test_reference_fuzz.py``.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

import robosquad
from robosquad.engine import Engine
from robosquad.engine.kernels import DENSE_MAX
from robosquad.reference import ReferenceSimulation

TOL = 1e-9
LAW = "neighbor-following"  # the built-in control law's memory in the engine state


# --------------------------------------------------------------------------- helpers
def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def engine_trace(scenario, seeds, steps, noise=None):
    """Step an Engine by hand and keep what the reference also records, (T+1, R, ...)."""
    eng = Engine(robosquad.load_scenario(scenario), seeds=seeds, noise=noise)
    R, N, E = eng.R, eng.team.n, eng.team.n_edges
    T = steps + 1
    out = {
        "pose": np.zeros((T, R, N, 3)),
        "wheels": np.zeros((T, R, N, 2)),
        "velocity": np.zeros((T, R, N, 2)),
        "total_force": np.zeros((T, R, N, 2)),
        "visible": np.zeros((T, R, E), dtype=bool),
        "in_range": np.zeros((T, R, E), dtype=bool),
        "sees_leader": np.ones((T, R, N), dtype=bool),
        "escape_side": np.zeros((T, R, N)),
        "collisions_robot": np.zeros((T, R), dtype=np.int64),
        "collisions_obstacle": np.zeros((T, R), dtype=np.int64),
        "contacts": np.zeros((T, R), dtype=np.int64),
    }

    def store(t):
        s = eng.state
        out["pose"][t] = s.pose
        out["wheels"][t] = np.stack([s.wheel_left, s.wheel_right], axis=-1)
        out["velocity"][t] = np.stack([s.v, s.omega], axis=-1)
        out["escape_side"][t] = s.memory[LAW]["escape_side"]

    store(0)
    out["contacts"][0] = eng.initial_contacts
    for t in range(1, T):
        info = eng.step()
        store(t)
        out["total_force"][t] = info.total_force
        out["visible"][t] = info.leader_visible
        out["in_range"][t] = info.leader_in_range
        out["sees_leader"][t] = info.sees_leader
        out["collisions_robot"][t] = info.collisions_robot
        out["collisions_obstacle"][t] = info.collisions_obstacle
        out["contacts"][t] = info.contacts
    return out


def first_bad(a, b, tol=TOL, angle=False):
    """Index of the first step where a and b differ beyond tol (None if they agree)."""
    d = np.abs(wrap(a - b)) if angle else np.abs(a - b)
    d = d.reshape(d.shape[0], -1)
    bad = np.flatnonzero((d > tol).any(axis=1) | ~np.isfinite(d).all(axis=1))
    return None if len(bad) == 0 else int(bad[0])


def assert_same(eng: dict, r: int, ref, label=""):
    """Replica r of an engine trace equals a reference record."""
    checks = [
        # diagnostics first: they name the cause when poses diverge later
        ("visible", eng["visible"][:, r], ref.visible, 0, False),
        ("sees_leader", eng["sees_leader"][:, r], ref.sees_leader, 0, False),
        ("total_force", eng["total_force"][:, r], ref.total_force, 1e-7, False),
        ("escape_side", eng["escape_side"][:, r], ref.escape_side, 0, False),
        ("x, y", eng["pose"][:, r, :, :2], ref.pose[:, :, :2], TOL, False),
        ("theta", eng["pose"][:, r, :, 2], ref.pose[:, :, 2], TOL, True),
        ("wheels", eng["wheels"][:, r], ref.wheels, TOL, False),
        ("velocity", eng["velocity"][:, r], ref.velocity, TOL, False),
        ("collisions_robot", eng["collisions_robot"][:, r], ref.collisions_robot, 0, False),
        ("collisions_obstacle", eng["collisions_obstacle"][:, r], ref.collisions_obstacle, 0,
         False),
        ("contacts", eng["contacts"][:, r], ref.contacts, 0, False),
    ]
    problems = []
    for name, a, b, tol, angle in checks:
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float)
        assert a.shape == b.shape, f"{label} {name}: shapes {a.shape} vs {b.shape}"
        t = first_bad(a, b, tol, angle)
        if t is not None:
            diff = np.abs(wrap(a[t] - b[t]) if angle else a[t] - b[t])
            problems.append(f"{name}: first differs at step {t} (max |diff| {diff.max():.3g})")
    assert not problems, f"{label}: engine and reference disagree:\n  " + "\n  ".join(problems)


def check(scenario, seed=0, steps=150):
    """Run engine (stepped by hand and via robosquad.simulate) and reference; compare."""
    sc = robosquad.load_scenario(scenario)
    eng = engine_trace(sc, [seed], steps)
    ref = ReferenceSimulation(sc, seed).run(steps)
    assert_same(eng, 0, ref, sc.name)
    res = robosquad.simulate(sc, seed=seed, steps=steps)
    assert res.trajectory.shape == ref.pose.shape
    assert np.abs(res.trajectory[..., :2] - ref.pose[..., :2]).max() <= TOL
    assert np.abs(wrap(res.trajectory[..., 2] - ref.pose[..., 2])).max() <= TOL
    assert np.abs(res.wheel_speeds - ref.wheels).max() <= TOL
    assert np.array_equal(res.collisions_robot, ref.collisions_robot)
    assert np.array_equal(res.collisions_obstacle, ref.collisions_obstacle)
    assert np.array_equal(res.contacts, ref.contacts)
    # the run must be doing something: the group moved
    assert np.abs(ref.pose[-1, :, :2] - ref.pose[0, :, :2]).max() > 0.3
    return ref, eng


def draws_used(sim: ReferenceSimulation, source: str) -> bool:
    """Has the reference drawn values from this noise source?"""
    return sim.draws[source] > 0


# --------------------------------------------------------------------------- scenarios
L_PATH = {
    "mode": "speed-time",
    "segments": [
        {"speed": 0.3, "duration": 5.0},
        {"speed": 0.3, "turn_rate": 18.0, "duration": 5.0},
        {"speed": 0.3, "duration": 5.0},
    ],
}


def column(name="column", **sections):
    """Leader on an 'L' path, two followers in a column (fig. 9/10), a bit off-slot."""
    sc = {
        "name": name,
        "simulation": {"dt": 0.1, "steps": 150, "seed": 1},
        "robots": [
            {"id": 0, "pose": [0.0, 0.0, 0.0], "path": copy.deepcopy(L_PATH)},
            {"id": 1, "pose": [-1.1, 0.15, 5.0],
             "follow": [{"robot": 0, "distance": 1.0, "angle": 180.0}]},
            {"id": 2, "pose": [-2.0, -0.2, -10.0],
             "follow": [{"robot": 1, "distance": 1.0, "angle": 180.0}]},
        ],
    }
    sc.update(copy.deepcopy(sections))
    return sc


def grid6(name="grid6", weights=(1.0, 1.0), **sections):
    """Grid of 6 (fig. 26/27) with two-leader following and given (W_first, W_second)."""
    w1, w2 = weights
    s = 0.8
    sc = {
        "name": name,
        "simulation": {"dt": 0.1, "steps": 150},
        "robots": [
            {"id": 0, "pose": [0.0, 0.0, 0.0], "path": copy.deepcopy(L_PATH)},
            {"id": 1, "pose": [0.0, -s, 0.0],
             "follow": [{"robot": 0, "distance": s, "angle": -90.0}]},
            {"id": 2, "pose": [-s, 0.1, 0.0],
             "follow": [{"robot": 0, "distance": s, "angle": 180.0}]},
            {"id": 3, "pose": [-s, -s, 0.0],
             "follow": [{"robot": 2, "distance": s, "angle": -90.0, "weight": w1},
                        {"robot": 1, "distance": s, "angle": 180.0, "weight": w2}]},
            {"id": 4, "pose": [-2 * s, 0.0, 0.0],
             "follow": [{"robot": 2, "distance": s, "angle": 180.0}]},
            {"id": 5, "pose": [-2 * s - 0.1, -s, 0.0],
             "follow": [{"robot": 4, "distance": s, "angle": -90.0, "weight": w1},
                        {"robot": 3, "distance": s, "angle": 180.0, "weight": w2},
                        {"robot": 1, "distance": 2 * s, "angle": 180.0, "weight": 0.5}]},
        ],
    }
    sc.update(copy.deepcopy(sections))
    return sc


# --------------------------------------------------------------------------- sensing noise
def test_robot_sensor_noise_communication_prediction():
    sc = column(
        "sensor-noise",
        sensing={"robot": {"distance_variance": 0.002, "angle_variance": 0.002}},
    )
    ref, _ = check(sc, seed=7)
    sim = ReferenceSimulation(sc, 7)
    sim.run(3)
    assert draws_used(sim, "robot_sensor")
    assert not draws_used(sim, "communication")
    # and the noise mattered
    clean = ReferenceSimulation(column("clean"), 7).run(150)
    assert np.abs(clean.pose[-1] - ref.pose[-1]).max() > 1e-3


@pytest.mark.parametrize("communication", [True, False], ids=["communicated", "estimated"])
def test_communication_versus_estimation(communication):
    sc = column(
        f"comm-{communication}",
        communication={"enabled": communication, "orientation_error": 0.05},
        sensing={"robot": {"distance_variance": 1e-5, "angle_variance": 1e-5}},
    )
    ref, eng = check(sc, seed=11)
    sim = ReferenceSimulation(sc, 11)
    sim.run(2)
    # the orientation error is drawn for the edges of communicating followers only
    assert draws_used(sim, "communication") == communication
    # and it matters exactly when it is used (counter-based numbers: an unused source
    # shifts no other source's numbers)
    quiet = column("quiet", communication={"enabled": communication},
                   sensing=sc["sensing"])
    other = ReferenceSimulation(quiet, 11).run(150)
    moved = np.abs(other.pose[-1] - ref.pose[-1]).max()
    assert moved > 1e-4 if communication else moved == 0


def test_estimation_without_noise_tracks_the_leader():
    """Noise-free estimation (3.16-3.22): the stationary rule and the moving rule both run."""
    sc = column("estimate-clean", communication={"enabled": False})
    ref, _ = check(sc, seed=0)
    # followers must end up following (not standing still)
    assert np.hypot(*(ref.pose[-1, 2, :2] - ref.pose[0, 2, :2])) > 2.0
    infos = ReferenceSimulation(sc, 0).run(150, keep_infos=True).infos
    speeds = np.array([info.leader_speed for info in infos])  # (T, E)
    assert (speeds[0] == 0).all()  # no previous fix: taken as standing still
    # on the move: |B - A'| / dt recovers the leader's 0.3 m/s (eq. 3.22 with / dt)
    assert abs(np.median(speeds[20:50, 0]) - 0.3) < 0.02


@pytest.mark.parametrize("prediction", [True, False], ids=["prediction", "no-prediction"])
def test_dynamic_prediction_on_off(prediction):
    sc = column(f"prediction-{prediction}", controller={"prediction": prediction})
    ref, _ = check(sc, seed=0, steps=120)
    # with prediction the column closes up to its slot spacing on the straight; without,
    # the follower lags (thesis fig. 9/10) - the two runs must really differ
    other = ReferenceSimulation(
        column("other", controller={"prediction": not prediction}), 0
    ).run(120)
    assert np.abs(other.pose[-1] - ref.pose[-1]).max() > 0.05


def test_multiple_leaders_unequal_weights():
    sc = grid6(
        "two-leader-weights",
        weights=(1.0, 3.0),
        sensing={"robot": {"distance_variance": 0.001, "angle_variance": 0.001}},
    )
    ref, _ = check(sc, seed=5)
    # unequal weights matter: the same run with equal weights goes elsewhere
    flat = ReferenceSimulation(grid6("flat", weights=(1.0, 1.0), sensing=sc["sensing"]), 5)
    assert np.abs(flat.run(150).pose[-1] - ref.pose[-1]).max() > 1e-4


def test_compass_quantization_and_noise():
    sc = column(
        "compass",
        sensing={"compass": {"directions": 16, "variance": 0.001}},
    )
    ref, _ = check(sc, seed=3)
    sim = ReferenceSimulation(sc, 3)
    sim.run(1)
    assert draws_used(sim, "compass")
    exact = ReferenceSimulation(column("exact", sensing={"compass": {"directions": 16}}),
                                3).run(150)
    assert np.abs(exact.pose[-1] - ref.pose[-1]).max() > 1e-4  # the noise moved a quantum
    # quantization alone (no compass noise) too
    check(column("compass-8", sensing={"compass": {"directions": 8}}), seed=0)


def test_motion_error():
    sc = column("motion-error", actuator={"motion_error": 0.1})
    ref, _ = check(sc, seed=9)
    clean = ReferenceSimulation(column("clean"), 9).run(150)
    assert np.abs(clean.pose[-1] - ref.pose[-1]).max() > 1e-3


def test_odometry_noise_with_estimation():
    sc = column(
        "odometry",
        communication={"enabled": False},
        sensing={"odometry": {"distance_variance": 1e-6, "angle_variance": 1e-6}},
    )
    ref, _ = check(sc, seed=4)
    sim = ReferenceSimulation(sc, 4)
    sim.run(1)
    assert draws_used(sim, "odometry")
    clean = ReferenceSimulation(column("clean", communication={"enabled": False}), 4).run(150)
    assert np.abs(clean.pose[-1] - ref.pose[-1]).max() > 1e-4


# --------------------------------------------------------------------------- occlusion
def test_occlusion_by_obstacle_with_avoid():
    """A pillar passes between a follower and its leader: the follower loses sight and
    holds its last formation force. The other follower is pushed off a block by avoid."""
    sc = {
        "name": "occlusion-pillar",
        "simulation": {"dt": 0.1, "steps": 160},
        "controller": {"avoid": {"influence": 0.25}},
        "sensing": {"obstacle": {"distance_variance": 1e-4, "angle_variance": 1e-4}},
        "world": {"obstacles": [
            {"ngon": {"center": [2.6, 0.625], "radius": 0.2, "sides": 8, "rotation": 10.0}},
            {"polygon": [[1.0, -1.9], [1.6, -1.9], [1.6, -1.5], [1.0, -1.5]]},
        ]},
        "robots": [
            {"id": 0, "pose": [0.0, 0.0, 0.0],
             "path": {"mode": "speed-time", "segments": [{"speed": 0.3, "duration": 20}]}},
            {"id": 1, "pose": [-2.165, 1.25, 0.0],
             "follow": [{"robot": 0, "distance": 2.5, "angle": 150.0}]},
            {"id": 2, "pose": [-2.165, -1.25, 0.0],
             "follow": [{"robot": 0, "distance": 2.5, "angle": -150.0}]},
        ],
    }
    ref, eng = check(sc, seed=2, steps=160)
    blocked = ref.blocked_by_polygon[:, 0]
    assert blocked.sum() >= 10, "the pillar never cut the sight line"
    assert not ref.blocked_by_polygon[:, 1].any()
    # the engine saw the same: in range but not visible, and the follower held its force
    occluded = eng["in_range"][:, 0, 0] & ~eng["visible"][:, 0, 0]
    assert np.array_equal(occluded, blocked)
    assert not ref.sees_leader[blocked, 1].any()
    t = np.flatnonzero(blocked)
    assert np.array_equal(ref.total_force[t, 1], ref.total_force[t - 1, 1][:1].repeat(len(t), 0))
    # the block was sensed by robot 2 and pushed it sideways
    assert ref.readings.max() > 0
    assert np.abs(ref.total_force[:, 2, 1]).max() > 1.0


def occlusion_column(parked: int = 0) -> dict:
    """Robot 4 follows robot 3 (1 m) and the head of the column (4 m) through 1-3;
    robot 3 also follows robot 1 (2 m) through robot 2. ``parked`` more robots stand
    in a row 8 m away (no path, no leaders): they change nothing but the team size."""
    rob = [{"id": 0, "pose": [0.0, 0.0, 0.0], "path": copy.deepcopy(L_PATH)}]
    for k in range(1, 4):
        rob.append({"id": k, "pose": [-1.0 * k, 0.05 * (-1) ** k, 0.0],
                    "follow": [{"robot": k - 1, "distance": 1.0, "angle": 180.0}]})
    rob[3]["follow"].append({"robot": 1, "distance": 2.0, "angle": 180.0, "weight": 0.5})
    rob.append({"id": 4, "pose": [-4.0, 0.0, 0.0],
                "follow": [{"robot": 3, "distance": 1.0, "angle": 180.0},
                           {"robot": 0, "distance": 4.0, "angle": 180.0, "weight": 2.0}]})
    for k in range(parked):
        rob.append({"id": 5 + k, "pose": [-6.0 + 0.5 * k, -8.0, 90.0]})
    return {"name": f"occlusion-robots+{parked}", "simulation": {"dt": 0.1, "steps": 150},
            "sensing": {"obstacle": {"detect_robots": False}}, "robots": rob}


@pytest.mark.parametrize("parked", [0, 31], ids=["dense-5", "grid-36"])
def test_occlusion_by_robots_short_and_long_sight_lines(parked):
    """Sight lines of 1, 2 and 4 m cut by the robots between. With 5 robots the engine
    tests every robot against a sight line; with 36 (parked ones far away) it looks
    only in the grid cells around the line, several cells long for the 4 m edge."""
    sc = robosquad.load_scenario(occlusion_column(parked))
    assert (len(sc.robots) <= DENSE_MAX) == (parked == 0)
    ref, eng = check(sc, seed=0)
    short_edge, long_edge = 3, 5  # edges: 1->0, 2->1, 3->2, 3->1, 4->3, 4->0
    assert ref.blocked_by_robot[1:, long_edge].sum() > 20, "the column never hid its head"
    assert ref.visible[1:, long_edge].sum() > 0, "the head never reappeared (turn)"
    assert ref.blocked_by_robot[1:, short_edge].sum() > 20, "robot 2 never hid robot 1 from 3"
    assert not ref.blocked_by_polygon.any()
    occluded = eng["in_range"][:, 0] & ~eng["visible"][:, 0]
    assert np.array_equal(occluded, ref.blocked_by_robot | ref.blocked_by_polygon)
    if parked:
        # the parked robots stood still and the column did exactly what it does alone
        assert np.array_equal(eng["pose"][:, 0, 5:], eng["pose"][:1, 0, 5:].repeat(151, 0))
        alone = engine_trace(occlusion_column(0), [0], 150)
        assert np.array_equal(eng["pose"][:, 0, :5], alone["pose"][:, 0])


def test_total_occlusion_holds_the_last_force():
    """The only leader hidden behind a wall: the follower keeps its last formation force."""
    sc = {
        "name": "hold-force",
        "simulation": {"dt": 0.1, "steps": 100},
        "behaviors": {"avoid": False},
        "world": {"obstacles": [{"polygon": [[1.0, 0.6], [4.0, 0.6], [4.0, 0.8], [1.0, 0.8]]}]},
        "robots": [
            {"id": 0, "pose": [0.0, 0.0, 0.0],
             "path": {"mode": "speed-time", "segments": [{"speed": 0.25, "duration": 20}]}},
            {"id": 1, "pose": [-0.8, 1.4, 0.0],
             "follow": [{"robot": 0, "distance": 1.5, "angle": 120.0}]},
        ],
    }
    ref, eng = check(sc, seed=0, steps=100)
    hidden = np.flatnonzero(~ref.visible[1:, 0]) + 1
    assert len(hidden) > 5
    assert not ref.sees_leader[hidden, 1].any()


# --------------------------------------------------------------------------- obstacles
def test_avoid_escape_walls_and_position_speed():
    """A leader aims (position-speed) at a point behind a wall: attraction and repulsion
    cancel, the escape force latches to one side until the wall is off the bow."""
    sc = {
        "name": "escape",
        "simulation": {"dt": 0.1, "steps": 200},
        "sensing": {"obstacle": {"range": 1.0}},
        "world": {"bounds": [-3.0, -4.0, 9.0, 4.0], "walls": True,
                  "obstacles": [{"polygon": [[3.0, -1.5], [3.2, -1.5], [3.2, 1.5], [3.0, 1.5]]}]},
        "robots": [
            {"id": 0, "pose": [0.0, 0.0, 0.0],
             "path": {"mode": "position-speed",
                      "segments": [{"to": [6.0, 0.4], "speed": 0.3}, {"to": [7.0, -2.0],
                                                                       "speed": 0.2}]}},
            {"id": 1, "pose": [-1.0, 0.0, 0.0],
             "follow": [{"robot": 0, "distance": 1.0, "angle": 180.0}]},
        ],
    }
    ref, eng = check(sc, seed=0, steps=200)
    esc = ref.escape_side[:, 0]
    assert (esc != 0).any(), "no local minimum escape happened"
    # the latch holds for several consecutive ticks, and is released again
    on = (esc != 0).astype(int)
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], on, [0]]))))[::2]
    assert runs.max() >= 3
    assert ((esc[:-1] != 0) & (esc[1:] == 0)).any()
    assert np.array_equal(eng["escape_side"][:, 0], ref.escape_side)


def test_inside_obstacle_and_contacts():
    """Weak avoidance: robots drive into a block and into each other. Readings from
    inside the polygon (distance 0, flipped direction) and contact counting both run."""
    sc = {
        "name": "contacts",
        "simulation": {"dt": 0.1, "steps": 150},
        "controller": {"weights": {"avoid": 0.15}},
        "sensing": {"obstacle": {"distance_variance": 1e-4, "angle_variance": 1e-4}},
        "world": {"obstacles": [{"polygon": [[2.0, -0.3], [2.6, -0.3], [2.6, 0.3], [2.0, 0.3]]}]},
        "robots": [
            {"id": 0, "pose": [0.0, 0.0, 0.0],
             "path": {"mode": "position-time",
                      "segments": [{"to": [5.0, 0.0], "time": 12.0},
                                   {"to": [5.0, 2.0], "time": 5.0}]}},
            # 1 and 2 start on the wrong sides and swap: they meet behind the leader
            {"id": 1, "pose": [-0.8, 0.5, 0.0],
             "follow": [{"robot": 0, "distance": 0.6, "angle": -135.0}]},
            {"id": 2, "pose": [-0.8, -0.5, 0.0],
             "follow": [{"robot": 0, "distance": 0.6, "angle": 135.0}]},
        ],
    }
    ref, _ = check(sc, seed=1, steps=150)
    assert ref.inside_readings.sum() > 0, "no robot entered the block"
    assert ref.collisions_obstacle.sum() > 0
    assert ref.collisions_robot.sum() > 0
    assert ref.contacts.max() > 0


# --------------------------------------------------------------------------- path modes
@pytest.mark.parametrize("mode", ["speed-time", "position-time", "position-speed"])
def test_path_modes(mode):
    paths = {
        "speed-time": {"mode": "speed-time", "segments": [
            {"speed": 0.3, "duration": 4.0}, {"speed": 0.2, "turn_rate": -25.0, "duration": 4.0},
            {"speed": 0.35, "turn_rate": 10.0, "duration": 3.0}]},
        "position-time": {"mode": "position-time", "segments": [
            {"to": [2.0, 0.0], "time": 6.0}, {"to": [3.0, 2.0], "time": 6.0},
            {"to": [1.0, 3.0], "time": 5.0}]},
        "position-speed": {"mode": "position-speed", "segments": [
            {"to": [2.0, 0.0], "speed": 0.3}, {"to": [3.0, 2.0], "speed": 0.25},
            {"to": [1.0, 3.0], "speed": 0.4}]},
    }
    sc = column(f"path-{mode}")
    sc["robots"][0]["path"] = paths[mode]
    sc["sensing"] = {"robot": {"distance_variance": 1e-4, "angle_variance": 1e-4}}
    ref, _ = check(sc, seed=6, steps=180)
    if mode != "speed-time":
        # the leader reached its first goal point and moved on
        first = np.array(paths[mode]["segments"][0]["to"])
        assert np.hypot(*(ref.pose[:, 0, :2] - first).T).min() < 0.1
        assert np.hypot(*(ref.pose[-1, 0, :2] - first)) > 1.0


# --------------------------------------------------------------------------- batches
BATCH_NOISE = [
    {},
    {"sensing.robot.distance_variance": 0.002, "sensing.robot.angle_variance": 0.001},
    {"sensing.obstacle.distance_variance": 1e-3, "sensing.obstacle.angle_variance": 1e-3,
     "actuator.motion_error": 0.05},
    {"sensing.compass.variance": 1e-3, "communication.orientation_error": 0.05,
     "sensing.odometry.distance_variance": 1e-6, "sensing.odometry.angle_variance": 1e-6,
     "sensing.robot.distance_variance": 1e-4},
]


@pytest.mark.parametrize("communication", [True, False], ids=["communicated", "estimated"])
def test_batch_replicas_match_reference_with_their_seeds(communication):
    """simulate_batch with per-replica seeds and noise: every replica is the reference
    run of the scenario with that replica's overrides and seed."""
    sc = robosquad.load_scenario(grid6(
        f"batch-{communication}",
        weights=(2.0, 1.0),
        communication={"enabled": communication},
        sensing={"compass": {"directions": 32}},
        world={"obstacles": [
            {"ngon": {"center": [3.8, 0.2], "radius": 0.25, "sides": 6}},
        ]},
    ))
    seeds = [3, 17, 17, 91]  # a repeated seed with other noise must still differ
    steps = 120
    results = robosquad.simulate_batch(sc, seeds, noise=BATCH_NOISE, steps=steps)
    levels, _ = robosquad.api.batch_noise(sc, BATCH_NOISE)
    eng = engine_trace(sc, seeds, steps, noise=levels)
    finals, seen_obstacle = [], []
    for r, (seed, ov) in enumerate(zip(seeds, BATCH_NOISE, strict=True)):
        sc_r = robosquad.with_overrides(sc, ov) if ov else sc
        ref = ReferenceSimulation(sc_r, seed).run(steps)
        assert_same(eng, r, ref, f"replica {r}")
        res = results[r]
        assert res.seed == seed
        assert np.abs(res.trajectory[..., :2] - ref.pose[..., :2]).max() <= TOL
        assert np.abs(wrap(res.trajectory[..., 2] - ref.pose[..., 2])).max() <= TOL
        assert np.abs(res.wheel_speeds - ref.wheels).max() <= TOL
        assert np.array_equal(res.collisions_robot, ref.collisions_robot)
        assert np.array_equal(res.collisions_obstacle, ref.collisions_obstacle)
        finals.append(ref.pose[-1])
        seen_obstacle.append(ref.polygon_readings.sum())
    # the replicas are really different runs, and some saw the obstacle
    for a in range(len(finals)):
        for b in range(a):
            assert np.abs(finals[a] - finals[b]).max() > 1e-6
    assert min(seen_obstacle) > 0


# --------------------------------------------------------------------------- neighbour paths
def big_grid(rows: int, cols: int = 6, s: float = 0.7):
    """rows x cols grid marching +x past two obstacles; each robot follows the one ahead
    of it (and the one two ahead, through it, from the third row on)."""
    robots = []

    def rid(r, c):
        return r * cols + c

    for r in range(rows):
        for c in range(cols):
            y = (c - (cols - 1) / 2) * s
            x = -r * s
            rob = {"id": rid(r, c), "pose": [x + 0.03 * ((r + c) % 3 - 1), y, 0.0]}
            if r == 0:
                if c == 0:
                    rob["path"] = {"mode": "speed-time", "segments": [
                        {"speed": 0.3, "duration": 2.0},
                        {"speed": 0.3, "turn_rate": 10.0, "duration": 10.0}]}
                else:
                    rob["follow"] = [{"robot": rid(0, c - 1), "distance": s, "angle": 90.0}]
            else:
                rob["follow"] = [{"robot": rid(r - 1, c), "distance": s, "angle": 180.0}]
                if r >= 2:
                    rob["follow"].append(
                        {"robot": rid(r - 2, c), "distance": 2 * s, "angle": 180.0,
                         "weight": 0.5})
            robots.append(rob)
    return {
        "name": f"grid-{rows}x{cols}",
        "simulation": {"dt": 0.1, "steps": 30},
        "sensing": {"robot": {"distance_variance": 1e-4, "angle_variance": 1e-4},
                    "obstacle": {"distance_variance": 1e-4, "angle_variance": 1e-4}},
        "world": {"obstacles": [
            {"ngon": {"center": [1.2, 2.6], "radius": 0.4, "sides": 5}},
            {"polygon": [[0.5, -2.6], [1.4, -2.6], [1.4, -2.2], [0.5, -2.2]]},
        ]},
        "robots": robots,
    }


@pytest.mark.parametrize("rows", [5, 10], ids=["dense-30", "grid-60"])
def test_neighbor_search_paths(rows):
    sc = robosquad.load_scenario(big_grid(rows))
    n = len(sc.robots)
    assert (n <= DENSE_MAX) == (rows == 5)
    seeds = [5, 6]
    noise = [{}, {"actuator.motion_error": 0.05, "sensing.obstacle.distance_variance": 4e-4}]
    steps = 30
    levels, _ = robosquad.api.batch_noise(sc, noise)
    eng = engine_trace(sc, seeds, steps, noise=levels)
    for r in range(2):
        sc_r = robosquad.with_overrides(sc, noise[r]) if noise[r] else sc
        ref = ReferenceSimulation(sc_r, seeds[r]).run(steps)
        assert_same(eng, r, ref, f"{n} robots, replica {r}")
        # robots see each other as obstacles, and rows hide the robots two rows ahead
        assert ref.readings[1:].min() > n
        assert ref.blocked_by_robot.any()
    assert np.abs(ref.pose[-1, :, :2] - ref.pose[0, :, :2]).max() > 0.5


# --------------------------------------------------------------------------- live switches
def test_interactive_switches_and_noise_changes():
    """robosquad.Simulation with behavior switches and noise levels changed between
    steps (as the viewer does) against the reference given the same changes."""
    sc = robosquad.load_scenario(grid6(
        "live",
        weights=(1.0, 2.0),
        world={"obstacles": [{"ngon": {"center": [3.8, 0.2], "radius": 0.25, "sides": 6}}]},
    ))
    schedule = {
        20: [("switch", "communication", False, [3, 5])],  # estimation for two robots
        40: [("switch", "prediction", False, None)],
        55: [("noise", {"sensing.robot.distance_variance": 0.0009,
                        "communication.orientation_error": 0.05})],
        70: [("switch", "avoid", False, [1]), ("switch", "follow", False, [4])],
        85: [("switch", "follow", True, [4]), ("noise", {"actuator.motion_error": 0.1,
                                                         "sensing.odometry.angle_variance": 1e-4})],
        100: [("switch", "goal", False, [0]), ("switch", "communication", True, None)],
    }
    live = robosquad.Simulation(sc, seed=8)
    ref = ReferenceSimulation(sc, 8)
    for t in range(130):
        for kind, *args in schedule.get(t, []):
            if kind == "switch":
                live.set_switch(*args)
                ref.set_switch(*args)
            else:
                live.set_noise(args[0])
                ref.set_noise(args[0])
        live.step()
        ref.step()
        assert np.abs(live.pose[:, :2] - ref.pose()[:, :2]).max() <= TOL, f"tick {t}"
        assert np.abs(wrap(live.pose[:, 2] - ref.pose()[:, 2])).max() <= TOL, f"tick {t}"
        wheels = np.array([(q.wheel_left, q.wheel_right) for q in ref.robots])
        assert np.abs(live.wheel_speeds - wheels).max() <= TOL, f"tick {t}"
    # the changes mattered: without them the run ends elsewhere
    plain = ReferenceSimulation(sc, 8).run(130)
    assert np.abs(plain.pose[-1] - ref.pose()).max() > 0.05
    assert not live.switch("goal")[0] and live.switch("communication").all()


def passing_column(rows: int, length: int):
    """A standing rows x 6 block, and a column of ``length`` robots driving past its
    top edge: pairs between the two groups appear as the column moves, so the
    engine's neighbour search must follow the current positions (a rigidly moving
    group would not notice stale neighbours)."""
    sc = big_grid(rows)
    sc["name"] = f"passing-{rows}x6+{length}"
    sc["world"] = {"obstacles": []}
    sc["robots"][0]["path"] = {"mode": "speed-time", "segments": [{"speed": 0.0,
                                                                    "duration": 100.0}]}
    for rob in sc["robots"]:
        rob["behaviors"] = {"avoid": False}  # the block stands; only the column avoids
    top = 2.5 * 0.7 + 0.75
    base = len(sc["robots"])
    for k in range(length):
        rob = {"id": base + k, "pose": [1.0 + 0.7 * k, top, 180.0]}
        if k == 0:
            rob["path"] = {"mode": "speed-time", "segments": [{"speed": 0.4, "duration": 100}]}
        else:
            rob["follow"] = [{"robot": base + k - 1, "distance": 0.7, "angle": 180.0}]
        sc["robots"].append(rob)
    return sc


@pytest.mark.parametrize(("rows", "steps"), [(2, 80), (8, 40)], ids=["dense-16", "grid-54"])
def test_neighbor_lists_follow_relative_motion(rows, steps):
    sc = robosquad.load_scenario(passing_column(rows, 6 if rows > 2 else 4))
    n = len(sc.robots)
    assert (n <= DENSE_MAX) == (rows == 2)
    eng = engine_trace(sc, [4], steps)
    sim = ReferenceSimulation(sc, 4)
    ref = sim.run(steps, keep_infos=True)
    assert_same(eng, 0, ref, sc.name)
    # readings between the groups: a column robot sensed by a block robot it started
    # far from (more than 2.5 m away)
    start = np.array([r.pose[:2] for r in sc.robots])
    block = 6 * rows
    far_pairs = {
        (i, j) for i in range(block) for j in range(block, n)
        if np.hypot(*(start[i] - start[j])) > 2.5
    }
    K = 0  # no polygons in this scenario
    late = {(rd.robot, rd.key - K) for info in ref.infos[steps // 2:] for rd in info.readings}
    assert far_pairs & late, "the column never came near block robots it started far from"
    # and the column felt them (it avoids; the block does not)
    assert np.abs(ref.pose[-1, block:, 1] - start[block:, 1]).max() > 0.01


def test_overlapping_robots_read_zero_distance_alone_and_in_a_batch():
    # A robot whose centre is inside another's disc reads that robot at distance 0
    # (its nearest point), whether or not obstacle noise is drawn for some replica.
    sc = {
        "schema_version": 1,
        "simulation": {"dt": 0.1, "steps": 20, "seed": 1},
        "robots": [{"id": 0, "pose": [0, 0, 0]}, {"id": 1, "pose": [0.1, 0, 0]},
                   {"id": 2, "pose": [0, 0.05, 0]}],
    }
    import robosquad as rs

    lone = rs.simulate(sc, seed=1)
    batch = rs.simulate_batch(
        sc, [1, 2], noise=[{}, {"sensing.obstacle.distance_variance": 1e-4}]
    )
    np.testing.assert_array_equal(lone.trajectory, batch[0].trajectory)
    ref = ReferenceSimulation(sc, seed=1).run(20)
    np.testing.assert_allclose(lone.trajectory, ref.pose, atol=1e-9, rtol=0)
