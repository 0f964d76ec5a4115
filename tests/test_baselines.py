"""The baseline formation controllers (robosquad.controllers.baselines).

* each keeps a noise-free formation on a straight path (E below 2% of the spacing
  once settled), except Balch and Arkin's neighbor-referenced rule, which has no
  prediction and so must trail each neighbour by K_c v (eq. 3.12): that lag is
  checked against its analytic value instead;
* the engine matches the scalar reference (robosquad.reference) to 1e-9, with and
  without noise, with obstacles and with occlusion;
* the neighbour readings hide an occluded robot; a non-rigid formation and bad
  parameters are refused naming the field.
"""

from __future__ import annotations

import numpy as np
import pytest

import robosquad as rs
from robosquad.controllers import ControllerError, available
from robosquad.engine import Engine
from robosquad.metrics import instantaneous_errors
from robosquad.scenario.loader import scenario_to_data
from tests.helpers import assert_matches_reference

SLOT_LAWS = ["leader-referenced", "unit-center", "local-center", "consensus", "distance-rigid"]
LAWS = [*SLOT_LAWS, "neighbor-referenced"]
SPACING = 1.0
SPEED = 0.2


def triangle(law: str, *, steps: int = 600, **extra) -> rs.Scenario:
    """A triangle of 6 (thesis fig. 5's follow graph) driving straight at SPEED."""
    doc = {
        "schema_version": 1,
        "name": f"triangle_{law}",
        "simulation": {"dt": 0.1, "steps": steps, "seed": 3},
        "formation": {"template": "triangle", "spacing": SPACING, "ids": [1, 2, 3, 4, 5, 6]},
        "follow": {"template": "triangle"},
        "controller": {"law": law},
        "robots": [{"id": 1, "path": {"mode": "speed-time",
                                      "segments": [{"speed": SPEED, "duration": 200.0}]}}],
    }
    sc = rs.load_scenario(doc)
    return rs.with_overrides(sc, extra) if extra else sc


def test_all_baselines_are_registered():
    assert set(LAWS) <= set(available())


@pytest.mark.parametrize("law", SLOT_LAWS)
def test_slot_laws_hold_a_noise_free_formation(law):
    # in the triangle, robots 4 and 6 see their group leader only through robots 2
    # and 3 (collinear): a leader-referenced follower must see the leader, so there
    # the test looks through bodies (what occlusion does to it: docs/compare.md)
    extra = {"sensing.robot.occlusion": False} if law == "leader-referenced" else {}
    if law == "local-center":
        # with k = 3 no follower of this triangle need count the leader among its
        # nearest (the distances tie at 1 m) and the group can stay behind; k = 4
        # puts robot 1 in the sets of robots 2 and 3 (docs/compare.md)
        extra = {"controller.laws.local-center": {"k": 4}}
    res = rs.simulate(triangle(law, **extra))
    e = instantaneous_errors(res.trajectory, res.formation)  # (T, N) E_it, eq. 5.1
    settled = e[len(e) // 2:]  # the second half of the run
    assert settled.mean() < 0.02 * SPACING, (law, settled.mean())
    assert res.metrics["collisions"]["total"] == 0


def test_neighbor_referenced_trails_by_the_missing_prediction():
    """Without the shift d_c = K_c v_l a follower settles where the force map asks
    for exactly v_l: K_c v_l behind its slot (eqs. 3.11-3.13)."""
    sc = triangle("neighbor-referenced")
    res = rs.simulate(sc)
    mass = sc.physics_of(sc.robots[0]).mass
    k_c = sc.controller.controlled_radius * mass / (sc.controller.max_force * sc.simulation.dt)
    pose = res.trajectory[-1]
    ids = sc.robot_ids
    # robot 2 follows robot 1 only; its slot is 1 m at its follow angle, lag along -x
    r2 = sc.robots[ids.index(2)]
    f = r2.follow[0]
    lead = pose[ids.index(f.robot)]
    g = np.radians(f.angle)
    slot = lead[:2] + f.distance * np.array([np.cos(lead[2] + g), np.sin(lead[2] + g)])
    lag = slot - pose[ids.index(2), :2]
    assert lag[0] == pytest.approx(k_c * SPEED, rel=0.02)
    assert abs(lag[1]) < 0.01 * SPACING


CASES = [
    ("plain", {}),
    ("noisy", {"sensing.robot.distance_variance": 0.002, "sensing.robot.angle_variance": 0.002,
               "sensing.compass.variance": 0.001, "communication.orientation_error": 0.05,
               "sensing.obstacle.distance_variance": 0.001, "actuator.motion_error": 0.05}),
    ("no_radio", {"communication.enabled": False}),
    ("no_occlusion", {"sensing.robot.occlusion": False, "sensing.robot.range": 2.5}),
]


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("case", [c[0] for c in CASES])
def test_engine_matches_the_reference(law, case):
    over = dict(CASES[[c[0] for c in CASES].index(case)][1])
    sc = triangle(law, steps=120, **over)
    # start off the slots, so that every rule works (robots by index: the resolved data,
    # not the template document, whose robots list holds only the leader's path)
    sc = rs.with_overrides(scenario_to_data(sc), {"robots.3.pose": [-1.2, 0.9, 25.0],
                                "robots.5.pose": [-2.3, -1.6, -30.0]})
    assert_matches_reference(sc, 120)


@pytest.mark.parametrize("law", ["unit-center", "neighbor-referenced", "consensus"])
def test_engine_matches_the_reference_among_obstacles(law):
    sc = rs.load_scenario("examples/fig18_row_right_turn_obstacles.yaml")
    sc = rs.with_overrides(sc, {"controller.law": law, "simulation.steps": 200,
                                "sensing.robot.angle_variance": 0.001})
    assert_matches_reference(sc, 200, each_tick=False)


def test_batched_replicas_equal_lone_runs():
    sc = triangle("consensus", steps=80, **{"sensing.robot.angle_variance": 0.01})
    batch = Engine(sc, seeds=[5, 6])
    batch.run(80, record=False)
    for r, seed in enumerate([5, 6]):
        lone = Engine(sc, seeds=[seed])
        lone.run(80, record=False)
        assert np.array_equal(batch.state.pose[r], lone.state.pose[0])


def test_neighbor_readings_hide_an_occluded_robot():
    """Three robots on a line: the far one is behind the middle one's body."""
    from robosquad.controllers import Command, Percepts, register, unregister

    seen: dict[str, np.ndarray] = {}

    class Spy:
        name = "spy"
        needs = frozenset({"neighbors"})
        communication = "none"

        def __init__(self, context, params):
            self.n = context.n

        def init_memory(self, replicas):
            return {}

        def command(self, percepts: Percepts, memory, robots, switches):
            seen["start"] = percepts.neighbor_start.copy()
            seen["index"] = percepts.neighbor_index.copy()
            seen["distance"] = percepts.neighbor_distance.copy()
            seen["heading"] = percepts.neighbor_heading.copy()
            return Command(np.zeros((percepts.replica_count(), self.n, 2)), {})

    register("spy", Spy)
    try:
        for occlusion, want in ((True, [1]), (False, [1, 2])):
            doc = {"schema_version": 1, "name": "line",
                   "simulation": {"dt": 0.1, "steps": 1},
                   "sensing": {"robot": {"range": 5.0, "occlusion": occlusion}},
                   "controller": {"law": "spy"},
                   "robots": [{"id": 0, "pose": [0, 0, 0]}, {"id": 1, "pose": [1, 0, 0]},
                              {"id": 2, "pose": [2, 0, 0]}]}
            rs.simulate(rs.load_scenario(doc))
            first = seen["index"][seen["start"][0]:seen["start"][1]]
            assert list(first) == want
            np.testing.assert_allclose(seen["distance"][: len(want)], [1.0, 2.0][: len(want)])
            # the law did not declare communication: no radio part
            assert np.isnan(seen["heading"]).all()
    finally:
        unregister("spy")


def test_distance_rigid_refuses_a_column():
    sc = rs.load_scenario("examples/fig10_column_prediction.yaml")
    with pytest.raises(ControllerError) as err:
        Engine(rs.with_overrides(sc, {"controller.law": "distance-rigid"}))
    assert err.value.field_path == "controller.laws.distance-rigid.graph"
    assert "not rigid" in str(err.value) and "rank 2, 3 needed" in str(err.value)


def test_a_triangle_is_rigid_and_a_square_without_diagonals_is_not():
    from robosquad.controllers.baselines import rigidity_rank

    tri = np.array([[0, 0], [1, 0], [0.5, 0.8]])
    assert rigidity_rank(tri, [(0, 1), (1, 2), (0, 2)]) == 3
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
    ring = [(0, 1), (1, 2), (2, 3), (3, 0)]
    assert rigidity_rank(sq, ring) == 4  # 2n - 3 = 5: it shears
    assert rigidity_rank(sq, [*ring, (0, 2)]) == 5


@pytest.mark.parametrize(("law", "params", "field", "text"), [
    ("local-center", {"k": 0}, "controller.laws.local-center.k", "integer >= 1"),
    ("consensus", {"gain": -1}, "controller.laws.consensus.gain", "positive"),
    ("consensus", {"gian": 1}, "controller.laws.consensus", "unknown parameter"),
    ("distance-rigid", {"graph": "all"}, "controller.laws.distance-rigid.graph", "one of"),
    ("leader-referenced", {"radio_position": "yes"},
     "controller.laws.leader-referenced.radio_position", "true or false"),
])
def test_bad_parameters_name_the_field(law, params, field, text):
    sc = triangle(law, steps=5, **{f"controller.laws.{law}": params})
    with pytest.raises(ControllerError) as err:
        Engine(sc)
    assert err.value.field_path == field
    assert text in str(err.value)


# ------------------------------------------------------------ leader-referenced by radio
def _settled_error(sc) -> np.ndarray:
    res = rs.simulate(sc)
    e = instantaneous_errors(res.trajectory, res.formation)
    return e[len(e) // 2:].mean(axis=0)  # per robot, the second half of the run


def test_leader_referenced_hears_a_hidden_leader_by_radio():
    """In the triangle robots 4 and 6 (indices 3 and 5) start with robot 1 hidden behind
    robots 2 and 3. With the radio on they read its position from its message and hold
    their slots; on the robot sensor alone (radio_position false) they are blind from
    the first tick and hold a force of zero, so they stay behind."""
    radio = _settled_error(triangle("leader-referenced"))
    assert radio.mean() < 0.02 * SPACING, radio
    alone = _settled_error(triangle("leader-referenced", **{
        "controller.laws.leader-referenced": {"radio_position": False}}))
    # the hidden robots fall behind and pull the metric's centroid with them
    assert min(alone[3], alone[5]) > 0.2, alone
    assert min(alone[3], alone[5]) > 10 * radio.max(), (alone, radio)
    # without communication nothing is heard: the same run as on the sensor alone
    mute = {"communication.enabled": False}
    a = rs.simulate(triangle("leader-referenced", steps=200, **mute))
    b = rs.simulate(triangle("leader-referenced", steps=200, **mute, **{
        "controller.laws.leader-referenced": {"radio_position": False}}))
    assert np.array_equal(a.trajectory, b.trajectory)


def test_the_radio_position_is_the_dead_reckoning_exact_without_odometry_noise():
    """Each robot integrates its measured odometry from its start pose; without odometry
    noise that is its true pose (motion error and sensor noise do not enter it). The
    memory after tick t holds the pose at the start of tick t (the odometry read at a
    tick is the last tick's)."""
    sc = triangle("leader-referenced", steps=150,
                  **{"sensing.robot.angle_variance": 0.002, "actuator.motion_error": 0.05})
    eng = Engine(sc, seeds=[4])
    eng.run(150, record=False)
    got = eng.state.memory["leader-referenced"]["reckoned"][0]
    before = Engine(sc, seeds=[4])
    before.run(149, record=False)
    truth = before.state.pose[0]
    np.testing.assert_allclose(got[:, :2], truth[:, :2], rtol=0, atol=1e-9)
    dth = np.angle(np.exp(1j * (got[:, 2] - truth[:, 2])))
    assert np.abs(dth).max() < 1e-9


@pytest.mark.parametrize("over", [
    {"sensing.odometry.distance_variance": 1e-4, "sensing.odometry.angle_variance": 1e-4,
     "sensing.robot.distance_variance": 0.002},
    {"controller.laws.leader-referenced": {"radio_position": False}},
], ids=["odometry_noise", "sensor_only"])
def test_leader_referenced_by_radio_matches_the_reference(over):
    sc = triangle("leader-referenced", steps=120, **over)
    sc = rs.with_overrides(scenario_to_data(sc), {"robots.3.pose": [-1.2, 0.9, 25.0]})
    assert_matches_reference(sc, 120)


def test_leader_referenced_batch_equals_lone_runs_on_any_thread_count():
    sc = triangle("leader-referenced", steps=80, **{
        "sensing.robot.angle_variance": 0.01, "sensing.odometry.distance_variance": 1e-4})
    batch = rs.simulate_batch(sc, seeds=[5, 6])
    for r, seed in enumerate([5, 6]):
        lone = rs.simulate(sc, seed=seed)
        assert np.array_equal(batch[r].trajectory, lone.trajectory)
    two = rs.simulate(sc, seed=6, threads=2)
    assert np.array_equal(two.trajectory, batch[1].trajectory)


def test_leader_referenced_restores_its_dead_reckoning_from_a_checkpoint():
    sc = triangle("leader-referenced", steps=60, **{"sensing.odometry.distance_variance": 1e-4})
    sim = rs.Simulation(sc, seed=5)
    sim.step(25)
    cp = sim.checkpoint()
    sim.step(20)
    after = sim.pose
    fresh = rs.Simulation(sc, seed=5)
    fresh.restore(cp)
    fresh.step(20)
    assert (fresh.pose == after).all()
