"""A finished run as an MCAP file of ROS 2 messages (CDR), for Foxglove or ROS 2 tools.

Needs the ``ros`` extra (``mcap`` and ``mcap-ros2-support``); no ROS installation. The
message definitions travel inside the file: each schema below is the ROS 2 ``.msg``
field list of its type followed by those of the types it uses, in the concatenated
form that ROS 2 bags store (``MSG: package/Type`` after a line of ``=``), so every
reader decodes the file without having the packages installed.

Topics (robot ``k`` is named ``robot_<id>``, since a ROS name must not begin with a
digit; frames are ``world`` and ``robot_<id>``; ``docs/ros.md`` gives the details):

* ``/robot_<id>/odom`` (``nav_msgs/msg/Odometry``), one per step 0..T: the pose of
  step k and the (v, omega) of the tick that ended there, in the robot's frame;
* ``/robot_<id>/cmd_vel`` (``geometry_msgs/msg/Twist``), one per tick 1..T, stamped at
  the tick's start: the velocity the wheels carried out over that tick, i.e. the
  controller's demand after the wheel bound, the acceleration limit and the motion
  error (robosquad does not record the demand before the actuator);
* ``/tf`` (``tf2_msgs/msg/TFMessage``), one per step: ``world -> robot_<id>`` for every robot;
* ``/obstacles`` (``visualization_msgs/msg/MarkerArray``), one per step 0..T: each
  polygon and the world bounds as closed line strips;
* ``/formation/slots`` (``visualization_msgs/msg/MarkerArray``), one per step 1..T: the
  desired positions of thesis 5.2 (slots on the group centroid, turned to the
  direction of motion, or to the frame the team steers by where it is one group in its
  own frame, as the metrics take it) as a sphere list;
* ``/formation/error`` (``std_msgs/msg/Float64``), one per step 1..T: E(t), the mean
  over robots of each robot's distance from its slot, the quantity eq. 5.1 averages.

* ``/robots`` (``visualization_msgs/msg/MarkerArray``), one per step 0..T: each robot's
  body, a cylinder of its radius at its pose (id = its index), grey once it has failed
  and deleted while it is not present (vanished, or not yet joined);
* ``/obstacles`` is sent at every step too, so that a player that seeks to any time
  finds the obstacles and bodies of that time (a marker sent once at time 0 is lost
  after a seek).

The file's ``robosquad`` metadata record holds the robosquad version, the scenario's
digest (SHA-256 of the validated scenario), the seed, the steps and the resolved
scenario's YAML, which runs again to the same trajectory.

Time stamps (log, publish and header) are simulation time: step k at ``k * dt``
seconds after the epoch, so a file does not depend on when it was written (the same
run gives the same bytes).

The messages are written by mcap-ros2-support's writer (``mcap_ros2.writer.Writer``),
which encodes them (CDR) from the schemas below; ``tests/test_mcap.py`` decodes every
topic with its decoder and checks it against the run.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..api import Result
from ..fileio import atomic_open
from ..metrics import desired_positions as metric_desired_positions
from ..metrics import instantaneous_errors
from .scene import scene_of

__all__ = ["MSGDEFS", "McapInfo", "export_mcap", "robot_name"]

_SEP = "=" * 80 + "\n"


def _bundle(main: str, *deps: str) -> str:
    """A schema: the main type's fields, then ``MSG: name`` + fields of each type it uses."""
    parts = [_FIELDS[main]]
    for d in deps:
        parts.append(_SEP + f"MSG: {d}\n" + _FIELDS[d])
    return "".join(parts)


# Field lists of the ROS 2 (Humble and later) messages used, written from the message
# documentation: one "type name" line per field, nested types by package/Type.
_FIELDS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "std_msgs/Float64": "float64 data\n",
    "std_msgs/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/Pose": "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    "geometry_msgs/PoseWithCovariance": "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
    "geometry_msgs/Twist": "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
    "geometry_msgs/TwistWithCovariance": "geometry_msgs/Twist twist\nfloat64[36] covariance\n",
    "geometry_msgs/Transform": (
        "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"
    ),
    "geometry_msgs/TransformStamped": (
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n"
    ),
    "nav_msgs/Odometry": (
        "std_msgs/Header header\nstring child_frame_id\n"
        "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n"
    ),
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
    "sensor_msgs/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n",
    "visualization_msgs/UVCoordinate": "float32 u\nfloat32 v\n",
    "visualization_msgs/MeshFile": "string filename\nuint8[] data\n",
    "visualization_msgs/Marker": (
        "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\n"
        "int32 LINE_STRIP=4\nint32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\n"
        "int32 POINTS=8\nint32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\n"
        "int32 TRIANGLE_LIST=11\n"
        "int32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n"
        "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n"
        "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n"
        "builtin_interfaces/Duration lifetime\nbool frame_locked\n"
        "geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\n"
        "string texture_resource\nsensor_msgs/CompressedImage texture\n"
        "visualization_msgs/UVCoordinate[] uv_coordinates\n"
        "string text\nstring mesh_resource\nvisualization_msgs/MeshFile mesh_file\n"
        "bool mesh_use_embedded_materials\n"
    ),
    "visualization_msgs/MarkerArray": "visualization_msgs/Marker[] markers\n",
}

_HEADER = ("std_msgs/Header", "builtin_interfaces/Time")
_POSE = ("geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion")
_TWIST = ("geometry_msgs/Twist", "geometry_msgs/Vector3")

#: ROS 2 type name -> the message definition text given to the MCAP writer
MSGDEFS: dict[str, str] = {
    "nav_msgs/msg/Odometry": _bundle(
        "nav_msgs/Odometry", *_HEADER, "geometry_msgs/PoseWithCovariance", *_POSE,
        "geometry_msgs/TwistWithCovariance", *_TWIST,
    ),
    "geometry_msgs/msg/Twist": _bundle("geometry_msgs/Twist", "geometry_msgs/Vector3"),
    "tf2_msgs/msg/TFMessage": _bundle(
        "tf2_msgs/TFMessage", "geometry_msgs/TransformStamped", *_HEADER,
        "geometry_msgs/Transform", "geometry_msgs/Vector3", "geometry_msgs/Quaternion",
    ),
    "visualization_msgs/msg/MarkerArray": _bundle(
        "visualization_msgs/MarkerArray", "visualization_msgs/Marker", *_HEADER, *_POSE,
        "geometry_msgs/Vector3", "std_msgs/ColorRGBA", "builtin_interfaces/Duration",
        "sensor_msgs/CompressedImage", "visualization_msgs/UVCoordinate",
        "visualization_msgs/MeshFile",
    ),
    "std_msgs/msg/Float64": _bundle("std_msgs/Float64"),
}

WORLD_FRAME = "world"
CYLINDER = 3
LINE_STRIP = 4
SPHERE_LIST = 7
ADD, DELETE = 0, 2
#: height of a robot's body marker, m
BODY_HEIGHT = 0.1


@dataclass
class McapInfo:
    path: Path
    messages: int
    topics: list[str]


def robot_name(robot_id: int) -> str:
    """Topic and frame prefix of a robot: ROS names may not begin with a digit."""
    return f"robot_{int(robot_id)}"


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _header(ns: int, frame: str = WORLD_FRAME) -> dict[str, object]:
    return {"stamp": _stamp(ns), "frame_id": frame}


def _yaw(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """z and w of the quaternion of a rotation by theta about +z."""
    return np.sin(0.5 * theta), np.cos(0.5 * theta)


def _closed(poly: np.ndarray) -> np.ndarray:
    pts = np.asarray(poly, dtype=float)
    return np.vstack([pts, pts[:1]])


def _points(xy: np.ndarray) -> list[dict[str, float]]:
    return [{"x": float(x), "y": float(y), "z": 0.0}
            for x, y in np.asarray(xy, dtype=float).reshape(-1, 2)]


def _marker(ns_: int, ns: str, mid: int, kind: int, *, points=(), scale=(0.0, 0.0, 0.0),
            rgba=(1.0, 1.0, 1.0, 1.0), pose=(0.0, 0.0, 0.0, 1.0),
            action: int = ADD) -> dict[str, object]:
    """A Marker in the world frame; lifetime 0 (kept until replaced); ``pose`` is
    (x, y, qz, qw)."""
    x, y, qz, qw = pose
    return {
        "header": _header(ns_), "ns": ns, "id": mid, "type": kind, "action": action,
        "pose": {"position": {"x": float(x), "y": float(y), "z": 0.0},
                 "orientation": {"x": 0.0, "y": 0.0, "z": float(qz), "w": float(qw)}},
        "scale": dict(zip("xyz", map(float, scale), strict=True)),
        "color": dict(zip("rgba", map(float, rgba), strict=True)),
        "points": _points(points) if len(points) else [],
    }


def desired_positions(result: Result) -> np.ndarray:
    """(T, N, 2) slot positions in the world at steps 1..T (thesis 5.2; the frame of
    :func:`robosquad.metrics.instantaneous_errors`: the frame the team steers by where
    it is one group in its own frame, :meth:`robosquad.api.Result.team_frame`)."""
    return metric_desired_positions(result.trajectory, np.asarray(result.formation, dtype=float),
                                    frame=result.team_frame())


def export_mcap(result: Result, path: str | os.PathLike[str],
                metadata: dict[str, str] | None = None) -> McapInfo:
    """Write ``result`` to ``path`` as an MCAP file of ROS 2 messages (see the module doc);
    ``metadata``: the ``robosquad`` metadata record (version, digest, seed, scenario)."""
    try:
        from mcap_ros2.writer import Writer
    except ImportError:
        raise ImportError(
            "--mcap needs the mcap and mcap-ros2-support packages: pip install 'robosquad[ros]'"
        ) from None

    path = Path(path)
    dt_ns = int(round(result.dt * 1e9))
    pose = np.asarray(result.trajectory, dtype=float)
    vel = np.asarray(result.velocities, dtype=float)
    T, N = pose.shape[0] - 1, pose.shape[1]
    names = [robot_name(i) for i in result.robot_ids]
    scene = scene_of(result)
    radii = np.asarray(scene.radii, dtype=float)
    error = instantaneous_errors(pose, np.asarray(result.formation, dtype=float),
                                 frame=result.team_frame())
    e_t = error.mean(axis=1) if N else np.zeros(T)
    slots_world = desired_positions(result)
    qz, qw = _yaw(pose[:, :, 2])
    present = np.asarray(result.present, dtype=bool)
    active = np.asarray(result.active, dtype=bool)
    bounds = result.scenario.world.bounds
    slot_size = float(2 * radii.mean()) if len(radii) else 0.3
    zero36 = [0.0] * 36

    with atomic_open(path) as fh:
        w = Writer(fh)
        schema = {name: w.register_msgdef(name, text) for name, text in MSGDEFS.items()}
        if metadata:
            w.add_metadata("robosquad", dict(metadata))
        topics: set[str] = set()
        count = 0

        def put(topic: str, kind: str, msg: dict, t_ns: int) -> None:
            nonlocal count
            w.write_message(topic, schema[kind], msg, log_time=t_ns, publish_time=t_ns,
                            sequence=count)
            topics.add(topic)
            count += 1

        for k in range(T + 1):
            t_ns = k * dt_ns
            obstacles = [_marker(t_ns, "obstacles", j, LINE_STRIP, points=_closed(p),
                                 scale=(0.03, 0.0, 0.0), rgba=(0.35, 0.35, 0.35, 1.0))
                         for j, p in enumerate(scene.polygons)]
            if bounds is not None:
                x0, y0, x1, y1 = bounds
                box = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
                obstacles.append(_marker(t_ns, "bounds", 0, LINE_STRIP, points=_closed(box),
                                         scale=(0.02, 0.0, 0.0), rgba=(0.2, 0.2, 0.2, 1.0)))
            put("/obstacles", "visualization_msgs/msg/MarkerArray", {"markers": obstacles},
                t_ns)
            bodies = []
            for j in range(N):
                d = float(2 * radii[j]) if len(radii) else 0.3
                colour = (0.2, 0.4, 0.9, 0.9) if active[k, j] else (0.5, 0.5, 0.5, 0.9)
                bodies.append(_marker(
                    t_ns, "robots", j, CYLINDER, scale=(d, d, BODY_HEIGHT), rgba=colour,
                    pose=(pose[k, j, 0], pose[k, j, 1], qz[k, j], qw[k, j]),
                    action=ADD if present[k, j] else DELETE))
            put("/robots", "visualization_msgs/msg/MarkerArray", {"markers": bodies}, t_ns)
            transforms = []
            for j, name in enumerate(names):
                p = {"position": {"x": pose[k, j, 0], "y": pose[k, j, 1], "z": 0.0},
                     "orientation": {"x": 0.0, "y": 0.0, "z": qz[k, j], "w": qw[k, j]}}
                put(f"/{name}/odom", "nav_msgs/msg/Odometry", {
                    "header": _header(t_ns), "child_frame_id": name,
                    "pose": {"pose": p, "covariance": zero36},
                    "twist": {"twist": {"linear": {"x": vel[k, j, 0], "y": 0.0, "z": 0.0},
                                        "angular": {"x": 0.0, "y": 0.0, "z": vel[k, j, 1]}},
                              "covariance": zero36},
                }, t_ns)
                if k < T:  # the velocity of the tick k -> k + 1, sent at its start
                    put(f"/{name}/cmd_vel", "geometry_msgs/msg/Twist", {
                        "linear": {"x": vel[k + 1, j, 0], "y": 0.0, "z": 0.0},
                        "angular": {"x": 0.0, "y": 0.0, "z": vel[k + 1, j, 1]}}, t_ns)
                transforms.append({
                    "header": _header(t_ns), "child_frame_id": name,
                    "transform": {"translation": p["position"], "rotation": p["orientation"]},
                })
            put("/tf", "tf2_msgs/msg/TFMessage", {"transforms": transforms}, t_ns)
            if k >= 1:
                put("/formation/slots", "visualization_msgs/msg/MarkerArray", {"markers": [
                    _marker(t_ns, "slots", 0, SPHERE_LIST, points=slots_world[k - 1],
                            scale=(slot_size,) * 3, rgba=(0.1, 0.6, 0.2, 0.5))]}, t_ns)
                put("/formation/error", "std_msgs/msg/Float64", {"data": float(e_t[k - 1])},
                    t_ns)
        w.finish()
    return McapInfo(path, count, sorted(topics))
