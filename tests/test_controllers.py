"""Control laws as plug-ins: the documented example, custom laws, mixed laws per robot,
the split path against the fused tick, communication requirements, the registry (names,
entry points) and the command line's handling of a law that cannot run."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from importlib.metadata import EntryPoint
from pathlib import Path

import numpy as np
import pytest
import yaml

import robosquad as rs
import robosquad.controllers
from robosquad.cli import main
from robosquad.controllers import (
    Command,
    Controller,
    ControllerError,
    NeighborFollowing,
    assign_laws,
    context_of,
    registry,
)
from robosquad.engine import Engine, compile_team
from robosquad.engine.model import pack

from .helpers import column, grid6

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "controllers.md"
ROBOSQUAD = Path(sys.executable).with_name("robosquad")
NF = "neighbor-following"


# --------------------------------------------------------------------------- fixtures
@pytest.fixture
def law():
    """``law(name, cls)`` registers a law for one test and unregisters it afterwards."""
    names: list[str] = []

    def reg(name: str, cls: type) -> type:
        robosquad.controllers.register(name, cls)
        names.append(name)
        return cls

    yield reg
    for n in names:
        robosquad.controllers.unregister(n)


def doc_blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)


@pytest.fixture(scope="module")
def docs_law():
    """The example law of docs/controllers.md, executed as written (it registers itself)."""
    code = [b for b in doc_blocks("python") if "class SlotTracker" in b]
    assert len(code) == 1, "docs/controllers.md: expected one SlotTracker example"
    namespace: dict = {"__name__": "controllers_doc_example"}
    exec(compile(code[0], str(DOC), "exec"), namespace)  # noqa: S102 - our own document
    assert "slot-tracker" in robosquad.controllers.available()
    yield namespace
    robosquad.controllers.unregister("slot-tracker")


def docs_scenario() -> dict:
    blocks = [b for b in doc_blocks("yaml") if b.startswith("schema_version")]
    assert len(blocks) == 1
    return yaml.safe_load(blocks[0])


def slot_error(traj: np.ndarray, follower: int, leader: int, d2: float, gamma: float):
    """(T+1,) distance of ``follower`` from its slot in ``leader``'s frame, world frame."""
    x, y, th = traj[:, leader, 0], traj[:, leader, 1], traj[:, leader, 2]
    sx = x + d2 * np.cos(th + gamma)
    sy = y + d2 * np.sin(th + gamma)
    return np.hypot(traj[:, follower, 0] - sx, traj[:, follower, 1] - sy)


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


# --------------------------------------------------------------------------- test laws
class ConstantVelocity:
    """Every robot it drives: the centre velocity (v, omega) of its parameters."""

    name = "constant-velocity"
    needs: frozenset[str] = frozenset()
    communication = "none"
    kind = "velocity"

    def __init__(self, context, params):
        bad = set(params) - {"v", "omega"}
        if bad:
            raise ValueError(f"unknown parameters {sorted(bad)}")
        self.ctx = context
        self.v = float(params.get("v", 0.0))
        self.omega = float(params.get("omega", 0.0))

    def init_memory(self, replicas):
        return {}

    def demand(self, replicas):
        out = np.empty((replicas, self.ctx.n, 2))
        out[..., 0], out[..., 1] = self.v, self.omega
        return out

    def command(self, percepts, memory, robots, switches):
        # it declared nothing, so it was handed nothing but the tick and the replica count
        assert all(getattr(percepts, f) is None for fs in percepts.GROUPS.values() for f in fs)
        return Command(self.demand(percepts.replicas), {}, self.kind)


class ConstantForce(ConstantVelocity):
    """The same demand as a force: F = m / dt (v, l omega)."""

    name = "constant-force"
    kind = "force"

    def demand(self, replicas):
        c = self.ctx
        out = np.empty((replicas, c.n, 2))
        out[..., 0] = c.mass / c.dt * self.v
        out[..., 1] = c.mass / c.dt * c.turn_length * self.omega
        return out


class NFSplit(NeighborFollowing):
    """The built-in law under another name, kept off the fused tick."""

    name = "nf-split"
    fused = False


def make_spy(law_name: str, needs: set[str], comm: str = "none") -> type:
    """A law that records what it is handed; with ``leaders`` it pursues its first leader
    (1 m off), else it creeps ahead at 0.1 m/s."""

    class Spy:
        name = law_name
        communication = comm
        calls: list[dict] = []

        def __init__(self, context, params):
            self.ctx = context

        def init_memory(self, replicas):
            return {"ticks": np.zeros(replicas, dtype=np.int64)}

        def command(self, percepts, memory, robots, switches):
            Spy.calls.append({"percepts": percepts, "robots": robots.copy(),
                              "ticks": memory["ticks"].copy()})
            c = self.ctx
            cmd = np.zeros((percepts.replicas, c.n, 2))
            if percepts.leader_distance is not None:
                first = np.minimum(np.searchsorted(c.edge_follower, np.arange(c.n)),
                                   c.n_edges - 1)
                d1 = percepts.leader_distance[:, first]
                alpha = percepts.leader_bearing[:, first]
                vis = percepts.leader_visible[:, first]
                cmd[..., 0] = np.where(vis, d1 * np.cos(alpha) - 1.0, 0.0)
                cmd[..., 1] = np.where(vis, 2.0 * alpha, 0.0)
            else:
                cmd[..., 0] = 0.1
            return Command(cmd, {"ticks": memory["ticks"] + 1}, "velocity")

    Spy.needs = frozenset(needs)
    return Spy


def lone_robot(law_name: str, **params) -> dict:
    return {
        "schema_version": 1,
        "simulation": {"dt": 0.1, "steps": 60, "seed": 0},
        "controller": {"law": law_name, "laws": {law_name: params} if params else {}},
        "robots": [{"id": 0, "pose": [1.0, 2.0, 30.0]}],
    }


# --------------------------------------------------------------------------- (a) the docs
def test_docs_example_drives_followers_onto_their_slots(docs_law):
    sc = docs_scenario()
    assert sc["controller"]["law"] == "slot-tracker"
    res = rs.simulate(sc)
    traj = res.trajectory
    for follower, leader in ((1, 0), (2, 1)):
        err = slot_error(traj, follower, leader, 1.0, math.pi)
        assert err[0] > 0.5  # they start well off their slots
        assert err[-1] < 0.02  # and end on them
        assert err[-100:].max() < 0.02  # straight stretch after the turn
        # heading lined up with the leader's
        assert abs(wrap(traj[-1, follower, 2] - traj[-1, leader, 2])) < 0.02
    # the group leader drove its path: 90 degrees left, 0.3 m/s
    assert abs(wrap(traj[-1, 0, 2] - math.pi / 2)) < 1e-9
    assert np.allclose(res.velocities[5:, 0, 0], 0.3)
    assert res.metrics["collisions"]["total"] == 0


def test_docs_example_parameters_are_checked(docs_law):
    sc = docs_scenario()
    sc["controller"]["laws"]["slot-tracker"] = {"gian": 1.0}
    with pytest.raises(ControllerError) as exc:
        rs.simulate(sc)
    assert exc.value.field_path == "controller.laws.slot-tracker"
    assert "gian" in str(exc.value)
    sc["controller"]["laws"]["slot-tracker"] = {"gain": 2.5}
    law = Engine(rs.load_scenario(sc)).model.laws[0].controller
    assert isinstance(law, docs_law["SlotTracker"]) and law.gain == 2.5


def test_docs_example_memory_is_checkpointed(docs_law):
    """The law's memory lives in the state: a restored run continues bit for bit."""
    sc = rs.load_scenario(docs_scenario())
    whole = Engine(sc, seeds=[4])
    whole.run(80, record=False)
    part = Engine(sc, seeds=[4])
    part.run(30, record=False)
    cp = part.checkpoint()
    assert set(part.state.memory) == {"slot-tracker"}
    resumed = Engine(sc, seeds=[4])
    resumed.restore(cp)
    resumed.run(50, record=False)
    for name in ("x", "y", "theta", "v", "omega"):
        assert np.array_equal(getattr(resumed.state, name), getattr(whole.state, name))
    assert np.array_equal(resumed.state.memory["slot-tracker"]["last"],
                          whole.state.memory["slot-tracker"]["last"])


# --------------------------------------------------------------------------- (b) custom law
def test_velocity_command_within_limits_is_obeyed_exactly(law):
    law("constant-velocity", ConstantVelocity)
    v, omega = 0.2, 0.5  # wheels 0.2 -+ 0.075 m/s: inside the 0.5 m/s bound
    res = rs.simulate(lone_robot("constant-velocity", v=v, omega=omega))
    vel = res.velocities[:, 0]
    # the acceleration limit (2 m/s^2 x 0.1 s per tick) is reached after two ticks
    assert np.allclose(vel[2:], [v, omega], rtol=0, atol=1e-12)
    turn = np.diff(np.unwrap(res.trajectory[:, 0, 2]))
    assert np.allclose(turn[2:], omega * 0.1, atol=1e-12)
    step = np.hypot(*np.diff(res.trajectory[:, 0, :2], axis=0).T)
    chord = 2 * v / omega * math.sin(omega * 0.1 / 2)  # an arc of radius v / omega
    assert np.allclose(step[2:], chord, atol=1e-12)
    # the same demand as a force gives the same motion
    law("constant-force", ConstantForce)
    res_f = rs.simulate(lone_robot("constant-force", v=v, omega=omega))
    assert np.allclose(res_f.trajectory, res.trajectory, atol=1e-9)


def test_velocity_command_beyond_the_wheels_is_scaled(law):
    law("constant-velocity", ConstantVelocity)
    res = rs.simulate(lone_robot("constant-velocity", v=1.0, omega=1.0))
    wheels = res.wheel_speeds[:, 0]
    assert np.abs(wheels).max() <= 0.5 + 1e-12
    assert np.abs(np.diff(wheels, axis=0)).max() <= 0.2 + 1e-12  # acceleration limit
    # both wheels scaled together: the ratio omega / v of the command is kept
    v, om = res.velocities[-1, 0]
    assert abs(wheels[-1, 1] - 0.5) < 1e-12
    assert v == pytest.approx(0.5 / 1.15) and om == pytest.approx(v)


# --------------------------------------------------------------------------- (c) mixed laws
def test_mixed_laws_each_get_only_what_they_declared(law):
    spy_a = law("spy-leaders", make_spy("spy-leaders", {"leaders"}))
    spy_b = law("spy-rest", make_spy("spy-rest", {"compass", "odometry", "velocity",
                                                  "obstacles", "goal", "communication"},
                                     comm="optional"))
    sc = column(n=4, steps=300, noise=0.0)
    sc["robots"][2]["law"] = "spy-leaders"  # robot 2 pursues robot 1
    sc["robots"][3]["law"] = "spy-rest"  # robot 3 creeps ahead
    sc["robots"][3]["follow"] = []
    sc["robots"][3]["pose"] = [-3.0, -2.0, 0.0]
    eng = Engine(rs.load_scenario(sc), seeds=[1, 2])
    assert not eng.model.fused
    assert {a.name: a.robots.tolist() for a in eng.model.laws} == {
        NF: [0, 1], "spy-leaders": [2], "spy-rest": [3]}
    rec = eng.run()
    for spy, groups in ((spy_a, {"leaders"}), (spy_b, set(spy_b.needs))):
        assert len(spy.calls) == 300
        for call in spy.calls[:3] + spy.calls[-3:]:
            p = call["percepts"]
            assert p.replicas == 2
            for g, names in p.GROUPS.items():
                for f in names:
                    assert (getattr(p, f) is not None) == (g in groups), (spy.name, f)
        assert [c["robots"].tolist() for c in spy.calls] == [[2] if spy is spy_a else [3]] * 300
        # memory handed back is the memory returned the tick before
        assert [int(c["ticks"][1]) for c in spy.calls] == list(range(300))
    p = spy_a.calls[0]["percepts"]
    assert p.leader_distance.shape == (2, 2) and p.leader_visible.dtype == bool
    p = spy_b.calls[0]["percepts"]
    assert p.heading.shape == (2, 4) and p.odometry.shape == (2, 4, 3)
    assert p.velocity.shape == (2, 4, 2) and p.goal.shape == (2, 4, 2)
    assert p.obstacle_start.shape == (2 * 4 + 1,) and p.leader_heading.shape == (2, 2)
    pose = rec.pose
    # the built-in law still holds robot 1 on its slot behind robot 0
    err1 = slot_error(pose[:, 0], 1, 0, 1.0, math.pi)
    assert err1[-1] < 0.05
    # robot 2 pursued robot 1 (about 1 m off) and robot 3 crept ahead at 0.1 m/s
    gap = np.hypot(*(pose[-1, 0, 1, :2] - pose[-1, 0, 2, :2]))
    assert 1.0 < gap < 1.5
    assert pose[-1, 0, 2, 0] - pose[0, 0, 2, 0] > 4.0
    assert pose[-1, 0, 3, 0] - pose[0, 0, 3, 0] == pytest.approx(0.1 * 30, abs=0.02)
    assert abs(pose[-1, 0, 3, 1] - pose[0, 0, 3, 1]) < 1e-9


# --------------------------------------------------------------------------- (d) split = fused
@pytest.mark.parametrize("communication", [True, False])
def test_split_neighbor_following_equals_the_fused_tick(law, communication):
    law("nf-split", NFSplit)
    sc = grid6(steps=250, noise=0.002, communication=communication)
    sc["world"] = {"obstacles": [
        {"ngon": {"center": [2.5, 0.4], "radius": 0.25, "sides": 6}},
        {"polygon": [[4.0, -1.6], [4.6, -1.6], [4.3, -0.9]]},
    ]}
    sc["sensing"]["obstacle"] = {"distance_variance": 1e-4, "angle_variance": 1e-3}
    sc["sensing"]["compass"] = {"variance": 1e-4}
    sc["sensing"]["odometry"] = {"distance_variance": 1e-6, "angle_variance": 1e-5}
    sc["communication"]["orientation_error"] = 0.01
    sc["actuator"] = {"motion_error": 0.05}
    fused = Engine(rs.load_scenario(sc), seeds=[3, 8])
    sc["controller"] = {"law": "nf-split"}
    split = Engine(rs.load_scenario(sc), seeds=[3, 8])
    assert fused.model.fused and not split.model.fused
    readings = avoiding = 0
    for _ in range(250):
        ia, ib = fused.step(), split.step()
        for f in ("leader_visible", "sees_leader", "formation_force", "goal_force",
                  "avoid_force", "escape_force", "total_force", "predicted_point", "beta",
                  "prediction_shift", "obstacle_readings", "contacts"):
            assert np.array_equal(getattr(ia, f), getattr(ib, f)), f
        readings += int(ia.obstacle_readings.sum())
        avoiding += int(np.any(ia.avoid_force != 0))
    for f in ("x", "y", "theta", "v", "omega", "wheel_left", "wheel_right", "odometry"):
        assert np.array_equal(getattr(fused.state, f), getattr(split.state, f)), f
    for k, arr in fused.state.memory[NF].items():
        assert np.array_equal(arr, split.state.memory["nf-split"][k]), k
    assert readings > 0 and avoiding > 10  # the obstacles (and neighbours) were in play
    # every robot made headway (the noisy, radio-less replicas are the slowest)
    assert (fused.state.x - compile_team(rs.load_scenario(sc)).pose0[:, 0]).min() > 1.5


@pytest.mark.parametrize(("blind", "window"), [("hold", 1), ("dead-reckon", 4)])
def test_law_memory_copied_whole_where_robots_and_edges_are_as_many(law, blind, window):
    """The fused tick copies the law's memory into the arrays it writes block by block,
    a robot's rows where an array has N rows and an edge's where it has E; with N == E
    (robot 2 follows robots 1 and 0: three robots, three edges) a row's owner cannot be
    told, and those arrays are copied whole first. The split tick copies in numpy: the
    same memory, tick by tick (the blind rule's and the window's arrays included)."""
    law("nf-split", NFSplit)
    sc = column(steps=120, n=3, noise=1e-3)
    sc["robots"][2]["follow"].append({"robot": 0, "distance": 2.0, "angle": 180.0})
    sc["controller"] = {**sc["controller"], "blind": blind, "estimation": {"window": window}}
    sc["sensing"]["odometry"] = {"distance_variance": 1e-6, "angle_variance": 1e-5}
    sc["world"] = {"obstacles": [{"ngon": {"center": [3.0, 0.3], "radius": 0.2, "sides": 5}}]}
    fused = Engine(rs.load_scenario(sc), seeds=[2, 9])
    sc["controller"] = {**sc["controller"], "law": "nf-split"}
    split = Engine(rs.load_scenario(sc), seeds=[2, 9])
    assert fused.model.fused and not split.model.fused
    assert fused.state.x.shape[1] == len(fused.model.arrays.edge_leader) == 3
    unseen = 0
    for _ in range(120):
        ia, ib = fused.step(), split.step()
        for k, arr in fused.state.memory[NF].items():
            assert np.array_equal(arr, split.state.memory["nf-split"][k]), k
        assert np.array_equal(ia.total_force, ib.total_force)
        unseen += int((~ia.leader_visible).sum())
    assert unseen > 0  # some leader unseen on some ticks: the blind rule's memory in play


def test_far_readings_deferred_on_the_fused_tick_give_the_split_bits(law):
    """The fused tick leaves out the bearing and the draw of an obstacle reading beyond
    the avoid reach (radius + influence, plus the largest distance error); the split
    tick senses every reading in full. A latched escape reads the nearest reading's
    bearing whatever its distance: with a 3 m sensor the octagon stays in range, beyond
    the reach, while the escape is still latched, and those ticks must agree too."""
    law("nf-split", NFSplit)
    sc = column(steps=300, n=3, noise=1e-4)
    sc["robots"][0]["path"] = {"mode": "position-speed",
                               "segments": [{"to": [6.0, 0.0], "speed": 0.2}]}
    sc["world"] = {"obstacles": [
        {"ngon": {"center": [3.0, 0.0], "radius": 0.6, "sides": 8, "rotation": 22.5}},
        {"ngon": {"center": [1.5, 2.2], "radius": 0.3, "sides": 5}},
    ]}
    sc["sensing"]["obstacle"] = {"range": 3.0, "distance_variance": 1e-4,
                                 "angle_variance": 1e-3}
    sc["actuator"] = {"motion_error": 0.02}
    fused = Engine(rs.load_scenario(sc), seeds=[1, 2, 5])
    sc["controller"] = {**sc["controller"], "law": "nf-split"}
    split = Engine(rs.load_scenario(sc), seeds=[1, 2, 5])
    assert fused.model.fused and not split.model.fused
    latched_far = 0
    for _ in range(300):
        side = fused.state.memory[NF]["escape_side"]
        ia, ib = fused.step(), split.step()
        for f in ("avoid_force", "escape_force", "total_force", "obstacle_readings",
                  "formation_force", "contacts"):
            assert np.array_equal(getattr(ia, f), getattr(ib, f)), f
        # an escape latched before this tick, no reading pushing, some in range
        latched_far += int(np.sum((side != 0) & (np.abs(ia.avoid_force).sum(axis=-1) == 0)
                                  & (ia.obstacle_readings > 0)))
    for f in ("x", "y", "theta", "v", "omega", "wheel_left", "wheel_right", "odometry"):
        assert np.array_equal(getattr(fused.state, f), getattr(split.state, f)), f
    for k, arr in fused.state.memory[NF].items():
        assert np.array_equal(arr, split.state.memory["nf-split"][k]), k
    assert latched_far > 0


@pytest.fixture(scope="module")
def compiled_law():
    """The compiled example law of docs/controllers.md, executed as written."""
    code = [b for b in doc_blocks("python") if "class CloseIn" in b]
    assert len(code) == 1, "docs/controllers.md: expected one CloseIn example"
    namespace: dict = {"__name__": "controllers_compiled_example"}
    exec(compile(code[0], str(DOC), "exec"), namespace)  # noqa: S102 - our own document
    yield namespace
    robosquad.controllers.unregister("close-in")


def test_docs_compiled_law_runs_fused_and_split_alike(law, compiled_law):
    class Split(compiled_law["CloseIn"]):  # inherits the offer, so it runs split
        name = "close-in-split"

    law("close-in-split", Split)
    sc = column(n=3, steps=300, noise=0.002)
    sc["controller"]["law"] = "close-in"
    fused = Engine(rs.load_scenario(sc), seeds=[4, 5])
    sc["controller"]["law"] = "close-in-split"
    split = Engine(rs.load_scenario(sc), seeds=[4, 5])
    assert fused.model.fused and not split.model.fused
    for _ in range(300):
        ia, ib = fused.step(), split.step()
        for f in ("sees_leader", "total_force", "leader_visible", "contacts"):
            assert np.array_equal(getattr(ia, f), getattr(ib, f)), f
    for f in ("x", "y", "theta", "v", "omega", "wheel_left", "wheel_right", "odometry"):
        assert np.array_equal(getattr(fused.state, f), getattr(split.state, f)), f
    assert np.array_equal(fused.state.memory["close-in"]["unseen"],
                          split.state.memory["close-in-split"]["unseen"])
    # what the law says it does: the leader in sight throughout, each follower settles
    # where its demand 0.5 (d - 1) m/s equals the column's 0.2 m/s, d = 1.4 m behind
    assert not fused.state.memory["close-in"]["unseen"].any()
    pose = fused.state.pose
    for k in (1, 2):
        gap = np.hypot(*(pose[:, k - 1, :2] - pose[:, k, :2]).T)
        np.testing.assert_allclose(gap, 1.4, atol=0.03)


# --------------------------------------------------------------------------- (e) communication
class NeedsRadio(ConstantVelocity):
    name = "needs-radio"
    needs = frozenset({"communication"})
    communication = "required"

    def command(self, percepts, memory, robots, switches):
        return Command(self.demand(percepts.replicas), {}, "velocity")


def test_required_communication_that_is_off_is_refused(law):
    law("needs-radio", NeedsRadio)
    sc = column(n=3, steps=20, communication=False)
    sc["controller"]["law"] = "needs-radio"
    with pytest.raises(ControllerError) as exc:
        rs.simulate(sc)
    assert exc.value.field_path == "controller.law"
    assert "communication.enabled is false" in str(exc.value)
    assert str(exc.value).startswith("controller.law: law 'needs-radio' needs communication")
    del sc["controller"]["law"]
    sc["robots"][2]["law"] = "needs-radio"
    with pytest.raises(ControllerError, match=r"^robots\[2\]\.law: ") as exc:
        Engine(rs.load_scenario(sc))
    assert exc.value.field_path == "robots[2].law"
    sc["communication"]["enabled"] = True
    assert rs.simulate(sc).steps == 20  # with the radio on it runs


def write_yaml(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_cli_reports_required_communication_with_exit_2(law, tmp_path, capsys):
    law("needs-radio", NeedsRadio)
    sc = column(n=3, steps=20, communication=False)
    sc["robots"][1]["law"] = "needs-radio"
    f = write_yaml(tmp_path / "radio.yaml", sc)
    for args in (["validate", str(f)], ["run", str(f), "--out", str(tmp_path / "o"), "-q"],
                 ["show", str(f), "--out", str(tmp_path / "l.png")]):
        assert main(args) == 2, args
        cap = capsys.readouterr()
        assert str(f) in cap.err and "robots[1].law" in cap.err, cap.err
        assert "communication.enabled is false" in cap.err
        assert "Traceback" not in cap.err + cap.out
    assert not (tmp_path / "o" / "metrics.json").exists()
    # a --set that turns the radio on makes it valid
    assert main(["validate", str(f), "--set", "communication.enabled=true"]) == 0
    assert ": ok" in capsys.readouterr().out
    # and one that turns it off is caught as well
    sc["communication"]["enabled"] = True
    g = write_yaml(tmp_path / "radio_on.yaml", sc)
    assert main(["validate", str(g), "--set", "communication.enabled=false"]) == 2
    assert "--set communication.enabled=false" in capsys.readouterr().err


def test_cli_names_the_file_for_a_law_that_fails_during_the_run(law, tmp_path, capsys):
    class BadShape(ConstantVelocity):
        def command(self, percepts, memory, robots, switches):
            return Command(np.zeros((percepts.replicas, 2)), {}, "velocity")

    law("bad-shape", BadShape)
    f = write_yaml(tmp_path / "bad.yaml", lone_robot("bad-shape"))
    assert main(["run", str(f), "--out", str(tmp_path / "o"), "-q"]) == 2
    err = capsys.readouterr().err
    assert str(f) in err and "law 'bad-shape'" in err and "shape" in err
    assert "Traceback" not in err


# --------------------------------------------------------------------------- (f) unknown names
def test_unknown_law_names_get_a_did_you_mean():
    sc = column(n=3, steps=5)
    sc["controller"]["law"] = "neighbour-following"
    with pytest.raises(ControllerError) as exc:
        rs.simulate(sc)
    assert exc.value.field_path == "controller.law"
    assert "did you mean 'neighbor-following'?" in str(exc.value)
    assert "registered: " in str(exc.value) and NF in str(exc.value)
    sc["controller"]["law"] = NF
    sc["robots"][1]["law"] = "neighbor-folowing"
    loaded = rs.load_scenario(sc)
    with pytest.raises(ControllerError, match=r"robots\[1\]\.law: unknown law .*did you mean"):
        assign_laws(loaded, compile_team(loaded))
    sc["robots"][1]["law"] = None
    sc["controller"]["laws"] = {"slot-trackr": {"gain": 1}}
    with pytest.raises(ControllerError) as exc:
        Engine(rs.load_scenario(sc))
    assert exc.value.field_path == "controller.laws.slot-trackr"
    sc["controller"]["laws"] = {NF: {"max_force": 3}}  # the built-in law takes no block
    with pytest.raises(ControllerError, match="takes no parameters"):
        rs.simulate(sc)


def test_cli_unknown_law_exit_2_through_the_console_script(tmp_path):
    sc = column(n=3, steps=5)
    sc["controller"]["law"] = "neighbour-following"
    f = write_yaml(tmp_path / "typo.yaml", sc)
    proc = subprocess.run([str(ROBOSQUAD), "validate", str(f)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert f"{f}: invalid scenario" in proc.stderr
    assert "controller.law: unknown law 'neighbour-following' (did you mean " \
           "'neighbor-following'?)" in proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""


def test_cli_view_checks_the_laws_before_serving(tmp_path, capsys):
    pytest.importorskip("starlette")
    sc = column(n=3, steps=5)
    sc["robots"][2]["law"] = "no-such-law"
    f = write_yaml(tmp_path / "view.yaml", sc)
    assert main(["view", str(f), "--no-browser", "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert str(f) in err and "robots[2].law: unknown law 'no-such-law'" in err


# --------------------------------------------------------------------------- (g) entry points
def test_entry_point_laws_are_loaded(monkeypatch):
    group = robosquad.controllers.ENTRY_POINT_GROUP
    eps = [
        EntryPoint("ep-constant", f"{__name__}:ConstantVelocity", group),
        EntryPoint("ep-broken", "robosquad_no_such_plugin.laws:Law", group),
    ]
    asked = []

    def fake_entry_points(*, group):
        asked.append(group)
        return [ep for ep in eps if ep.group == group]

    monkeypatch.setattr(registry, "entry_points", fake_entry_points)
    monkeypatch.setattr(registry, "_entry_points_loaded", False)
    try:
        names = robosquad.controllers.available()
        assert asked == ["robosquad.controllers"]
        assert "ep-constant" in names and NF in names and "ep-broken" not in names
        assert robosquad.controllers.get("ep-constant") is ConstantVelocity
        robosquad.controllers.available()
        assert len(asked) == 1  # loaded once
        # a broken plug-in is reported when asked for, and does not break the others
        with pytest.raises(ControllerError) as exc:
            robosquad.controllers.get("ep-broken", "robots[0].law")
        assert exc.value.field_path == "robots[0].law"
        assert "robosquad_no_such_plugin.laws:Law" in str(exc.value)
        assert "failed to load" in str(exc.value)
        res = rs.simulate(lone_robot("ep-constant", v=0.1))
        assert np.allclose(res.velocities[-1, 0], [0.1, 0.0])
        assert res.trajectory[-1, 0, 0] > res.trajectory[0, 0, 0] + 0.4
    finally:
        robosquad.controllers.unregister("ep-constant")
        robosquad.controllers.unregister("ep-broken")


# --------------------------------------------------------------------------- (h) the protocol
def test_controller_protocol_is_runtime_checkable(docs_law):
    sc = rs.load_scenario(column(n=3, steps=5))
    team = compile_team(sc)
    ctx = context_of(team, pack(team))
    nf = NeighborFollowing(ctx, {})
    assert isinstance(nf, Controller)
    assert isinstance(ConstantVelocity(ctx, {}), Controller)
    assert isinstance(docs_law["SlotTracker"](ctx, {}), Controller)
    assert not isinstance(object(), Controller)
    assert NeighborFollowing.communication == "optional"
    # every percept group but the neighbour readings, which only the baselines use
    assert NeighborFollowing.needs == robosquad.controllers.PERCEPTS - {"neighbors"}
    mem = nf.init_memory(3)
    assert all(a.shape[0] == 3 for a in mem.values())
    assert robosquad.controllers.get(NF) is NeighborFollowing
    # without packed constants assign_laws packs them itself
    (only,) = assign_laws(sc, team)
    assert only.name == NF and only.robots.tolist() == [0, 1, 2]


def test_register_checks_the_class(law):
    class NoCommand:
        needs = frozenset()
        communication = "none"

        def init_memory(self, replicas):
            return {}

    with pytest.raises(TypeError, match="has no 'command'"):
        robosquad.controllers.register("no-command", NoCommand)

    class BadNeeds(ConstantVelocity):
        needs = frozenset({"lidar"})

    with pytest.raises(TypeError, match="unknown percepts"):
        robosquad.controllers.register("bad-needs", BadNeeds)

    class BadComm(ConstantVelocity):
        communication = "sometimes"

    with pytest.raises(TypeError, match="communication must be"):
        robosquad.controllers.register("bad-comm", BadComm)
    law("constant-velocity", ConstantVelocity)
    with pytest.raises(ValueError, match="already registered"):
        robosquad.controllers.register("constant-velocity", ConstantForce)
    robosquad.controllers.register("constant-velocity", ConstantVelocity)  # same: fine
    assert "no-command" not in robosquad.controllers.available()
