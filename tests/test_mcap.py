"""MCAP export (robosquad run --mcap, docs/ros.md): every topic decoded by
mcap-ros2-support's decoder from the schemas in the file, checked against the run."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

import robosquad as rs
from robosquad.cli import main
from robosquad.export.mcap import export_mcap
from robosquad.metrics import instantaneous_errors

STEPS = 40


@pytest.fixture(scope="module")
def run():
    return rs.simulate("fig18_row_right_turn_obstacles", steps=STEPS)


@pytest.fixture(scope="module")
def decoded(run, tmp_path_factory):
    path = tmp_path_factory.mktemp("mcap") / "run.mcap"
    export_mcap(run, path)
    topics = defaultdict(list)
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for schema, channel, message, msg in reader.iter_decoded_messages(log_time_order=True):
            topics[channel.topic].append((message.log_time, schema.name, msg))
    return path, topics


def _yaw(q) -> float:
    return 2.0 * math.atan2(q.z, q.w)


def test_counts_per_topic(run, decoded):
    _, topics = decoded
    n = len(run.robot_ids)
    names = [f"robot_{i}" for i in run.robot_ids]
    expected = {"/tf": STEPS + 1, "/obstacles": STEPS + 1, "/robots": STEPS + 1,
                "/formation/slots": STEPS, "/formation/error": STEPS}
    for name in names:
        expected[f"/{name}/odom"] = STEPS + 1
        expected[f"/{name}/cmd_vel"] = STEPS
    assert {t: len(m) for t, m in topics.items()} == expected
    assert len(expected) == 2 * n + 5


def test_odometry_and_tf_equal_the_trajectory(run, decoded):
    _, topics = decoded
    pose, vel = run.trajectory, run.velocities
    for j, rid in enumerate(run.robot_ids):
        odom = topics[f"/robot_{rid}/odom"]
        for k, (t_ns, schema, msg) in enumerate(odom):
            assert schema == "nav_msgs/msg/Odometry"
            assert t_ns == round(k * run.dt * 1e9)  # simulation time
            assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t_ns
            assert (msg.header.frame_id, msg.child_frame_id) == ("world", f"robot_{rid}")
            p = msg.pose.pose
            assert (p.position.x, p.position.y) == (pose[k, j, 0], pose[k, j, 1])
            assert math.isclose(_yaw(p.orientation), pose[k, j, 2], abs_tol=1e-12)
            assert msg.twist.twist.linear.x == vel[k, j, 0]
            assert msg.twist.twist.angular.z == vel[k, j, 1]
        # the last pose, spelled out
        last = odom[-1][2].pose.pose
        assert [last.position.x, last.position.y] == pose[-1, j, :2].tolist()
        cmds = topics[f"/robot_{rid}/cmd_vel"]
        got = np.array([[m.linear.x, m.angular.z] for _, _, m in cmds])
        assert np.array_equal(got, vel[1:, j])  # tick k -> k+1, sent at step k
        assert [t for t, _, _ in cmds] == [t for t, _, _ in odom[:-1]]
    tf_last = topics["/tf"][-1][2].transforms
    assert [t.child_frame_id for t in tf_last] == [f"robot_{i}" for i in run.robot_ids]
    xy = np.array([[t.transform.translation.x, t.transform.translation.y] for t in tf_last])
    assert np.array_equal(xy, pose[-1, :, :2])


def test_markers_and_formation_error(run, decoded):
    _, topics = decoded
    # sent at every step, the same each time, so a player that seeks anywhere has them
    (_, schema, obstacles) = topics["/obstacles"][0]
    assert schema == "visualization_msgs/msg/MarkerArray"
    def strips_of(msg):
        return [(mk.ns, mk.id, [(p.x, p.y) for p in mk.points]) for mk in msg.markers]

    assert all(strips_of(m) == strips_of(obstacles) for _, _, m in topics["/obstacles"])
    polys = rs.Simulation(run.scenario).polygons
    strips = [m for m in obstacles.markers if m.ns == "obstacles"]
    assert len(strips) == len(polys) > 0
    for m, poly in zip(strips, polys, strict=True):
        assert m.type == 4  # LINE_STRIP, closed
        pts = np.array([[p.x, p.y] for p in m.points])
        assert np.allclose(pts[:-1], poly) and np.array_equal(pts[0], pts[-1])
    errors = np.array([m.data for _, _, m in topics["/formation/error"]])
    e = instantaneous_errors(run.trajectory, run.formation).mean(axis=1)
    assert np.array_equal(errors, e)
    assert errors.mean() == pytest.approx(run.metrics["average_formation_error"], rel=1e-12)
    # the slots of the last step sit where the metric puts them: robot j's error is the
    # distance from robot j to slot j
    slots = topics["/formation/slots"][-1][2].markers[0]
    sp = np.array([[p.x, p.y] for p in slots.points])
    dist = np.hypot(*(run.trajectory[-1, :, :2] - sp).T)
    e_last = instantaneous_errors(run.trajectory, run.formation)[-1]
    assert np.allclose(dist, e_last, atol=1e-12)


def test_robot_bodies_follow_the_run(run, decoded):
    _, topics = decoded
    bodies = topics["/robots"]
    radii = rs.Simulation(run.scenario).radii
    for k in (0, STEPS // 2, STEPS):
        t_ns, schema, msg = bodies[k]
        assert schema == "visualization_msgs/msg/MarkerArray"
        assert t_ns == round(k * run.dt * 1e9)
        assert [m.id for m in msg.markers] == list(range(len(run.robot_ids)))
        for j, m in enumerate(msg.markers):
            assert (m.ns, m.type, m.action) == ("robots", 3, 0)  # CYLINDER, ADD
            assert m.header.frame_id == "world"
            assert (m.pose.position.x, m.pose.position.y) == tuple(run.trajectory[k, j, :2])
            assert math.isclose(_yaw(m.pose.orientation), run.trajectory[k, j, 2],
                                abs_tol=1e-12)
            assert m.scale.x == m.scale.y == pytest.approx(2 * radii[j])


def test_a_vanished_robot_is_deleted_and_a_failed_one_greyed(tmp_path):
    d = {"schema_version": 1, "simulation": {"steps": 12},
         "robots": [
             {"id": 0, "pose": [0, 0, 0], "path": {"mode": "speed-time", "segments": [
                 {"speed": 0.2, "duration": 10}]}},
             {"id": 1, "pose": [-1, 0, 0], "follow": [{"robot": 0, "distance": 1, "angle": 180}]},
             {"id": 2, "pose": [-2, 0, 0], "follow": [{"robot": 1, "distance": 1, "angle": 180}]},
         ],
         "events": [{"at": 0.5, "fail": {"robots": [1], "mode": "stop"}},
                    {"at": 0.5, "fail": {"robots": [2], "mode": "vanish"}}]}
    res = rs.simulate(d)
    path = tmp_path / "e.mcap"
    export_mcap(res, path)
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        bodies = [m for _, ch, _, m in reader.iter_decoded_messages(topics=["/robots"])]
    first, last = bodies[0].markers, bodies[-1].markers
    assert [m.action for m in first] == [0, 0, 0] and [m.action for m in last] == [0, 0, 2]
    assert last[0].color.b > last[0].color.r  # still active: blue
    assert last[1].color.r == last[1].color.g == last[1].color.b  # failed: grey


def test_same_run_same_bytes(run, decoded, tmp_path):
    path, _ = decoded
    again = tmp_path / "again.mcap"
    export_mcap(run, again)
    assert again.read_bytes() == path.read_bytes()


def test_an_mcap_cut_short_keeps_the_earlier_file(run, tmp_path, monkeypatch):
    """The MCAP writer streams into an open file: when it fails before its summary
    (here a full disk at the end), the file that was there stays and no partial
    recording or temporary is left beside it."""
    from mcap_ros2.writer import Writer

    target = tmp_path / "run.mcap"
    target.write_bytes(b"earlier recording")

    def disk_full(self, *args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Writer, "finish", disk_full)
    with pytest.raises(OSError, match="run.mcap: cannot write"):
        export_mcap(run, target)
    assert target.read_bytes() == b"earlier recording"
    assert [p.name for p in tmp_path.iterdir()] == ["run.mcap"]


def test_cli_run_writes_mcap(tmp_path, capsys):
    target = tmp_path / "logs" / "run.mcap"
    rc = main(["run", "fig10_column_prediction", "--steps", "5", "--out", str(tmp_path / "o"),
               "--no-snapshot", "--mcap", str(target)])
    assert rc == 0
    assert str(target) in capsys.readouterr().out
    with open(target, "rb") as fh:
        summary = make_reader(fh).get_summary()
    # per robot 6 odometry and 5 cmd_vel; /tf, /obstacles, /robots 6 each; slots, error 5
    assert summary is not None and summary.statistics.message_count == 3 * (6 + 5) + 3 * 6 + 5 + 5
    meta = {}
    with open(target, "rb") as fh:
        for record in make_reader(fh).iter_metadata():
            meta[record.name] = record.metadata
    m = meta["robosquad"]
    assert m["seed"] == "0" and m["steps"] == "5" and len(m["scenario_digest"]) == 64
    assert "name: fig10_column_prediction" in m["scenario"] and m["version"]
    assert not list(target.parent.glob(".run.*"))  # no temporary file left behind


def test_cli_mcap_into_a_folder_is_refused(tmp_path, capsys):
    rc = main(["run", "fig10_column_prediction", "--steps", "2", "--out", str(tmp_path / "o"),
               "--no-snapshot", "--mcap", str(tmp_path)])
    assert rc == 2
    assert "--mcap" in capsys.readouterr().err


def test_a_group_in_its_own_frame_exports_the_error_the_metrics_report(tmp_path):
    """A group that turns round in its own frame (``path.frame: group``, 40 s): the
    error layer is the one the metrics take, in the frame it steers by, whose mean is
    the run's E_ave, not the error along the motion (``along_motion``)."""
    from tests.test_navigation_frame import _pocket

    res = rs.simulate(_pocket(400))
    assert res.team_frame() is not None
    path = tmp_path / "frame.mcap"
    export_mcap(res, path)
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        errors = np.array([msg.data for _, ch, _, msg in reader.iter_decoded_messages(
            topics=["/formation/error"])])
    assert errors.mean() == pytest.approx(res.metrics["average_formation_error"], rel=1e-12)
    assert errors.mean() < res.metrics["along_motion"]["average_formation_error"]
