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
* ``/obstacles`` (``visualization_msgs/msg/MarkerArray``), once at time 0: each polygon
  and the world bounds as closed line strips;
* ``/formation/slots`` (``visualization_msgs/msg/MarkerArray``), one per step 1..T: the
  desired positions of thesis 5.2 (slots on the group centroid, turned to the
  direction of motion) as a sphere list;
* ``/formation/error`` (``std_msgs/msg/Float64``), one per step 1..T: E(t), the mean
  over robots of each robot's distance from its slot, the quantity eq. 5.1 averages.

Time stamps (log, publish and header) are simulation time: step k at ``k * dt``
seconds after the epoch, so a file does not depend on when it was written (the same
run gives the same bytes).

The messages are packed here (CDR, little endian) rather than by mcap-ros2-support's
encoder, whose pure-Python packing took about 0.4 ms a message (minutes for 500
robots); the schemas are the same text that package's writer registers, and
``tests/test_mcap.py`` decodes every topic with its decoder.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..api import Result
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
LINE_STRIP = 4
SPHERE_LIST = 7
PROFILE = "ros2"
_CDR_LE = b"\x00\x01\x00\x00"  # encapsulation header: plain CDR, little endian
_ZERO36 = (0.0,) * 36


@dataclass
class McapInfo:
    path: Path
    messages: int
    topics: list[str]


def robot_name(robot_id: int) -> str:
    """Topic and frame prefix of a robot: ROS names may not begin with a digit."""
    return f"robot_{int(robot_id)}"


class _Cdr:
    """Little-endian CDR (XCDR1) as ROS 2 writes it: each primitive aligned to its
    size, counted from the end of the 4-byte encapsulation header."""

    def __init__(self) -> None:
        self.buf = bytearray(_CDR_LE)

    def _align(self, n: int) -> None:
        pad = (-(len(self.buf) - 4)) % n
        self.buf.extend(b"\x00" * pad)

    def put(self, fmt: str, *values) -> int:
        """Append ``values`` packed as ``fmt`` (one primitive kind); returns their offset."""
        self._align(struct.calcsize("<" + fmt.lstrip("0123456789")[0]))
        at = len(self.buf)
        self.buf.extend(struct.pack("<" + fmt, *values))
        return at

    def string(self, text: str) -> None:
        raw = text.encode("utf-8") + b"\x00"
        self.put("I", len(raw))
        self.buf.extend(raw)

    def header(self, t_ns: int, frame: str) -> int:
        at = self.put("iI", *_stamp(t_ns))
        self.string(frame)
        return at

    def marker(self, t_ns: int, ns: str, mid: int, kind: int, points, scale: float, rgba):
        self.header(t_ns, WORLD_FRAME)
        self.string(ns)
        self.put("iii", mid, kind, 0)  # id, type, action ADD
        self.put("7d", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)  # pose: identity
        self.put("3d", scale, scale, scale)
        self.put("4f", *rgba)
        self.put("iI", 0, 0)  # lifetime 0: kept until replaced
        self.put("B", 0)  # frame_locked
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        self.put("I", len(pts))
        if len(pts):
            xyz = np.zeros((len(pts), 3))
            xyz[:, :2] = pts
            self._align(8)
            self.buf.extend(xyz.astype("<f8").tobytes())
        self.put("I", 0)  # colors
        self.string("")  # texture_resource
        self.header(0, "")  # texture.header
        self.string("")  # texture.format
        self.put("I", 0)  # texture.data
        self.put("I", 0)  # uv_coordinates
        self.string("")  # text
        self.string("")  # mesh_resource
        self.string("")  # mesh_file.filename
        self.put("I", 0)  # mesh_file.data
        self.put("B", 0)  # mesh_use_embedded_materials


def _stamp(ns: int) -> tuple[int, int]:
    return ns // 1_000_000_000, ns % 1_000_000_000


def _yaw(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """z and w of the quaternion of a rotation by theta about +z."""
    return np.sin(0.5 * theta), np.cos(0.5 * theta)


def _closed(poly: np.ndarray) -> np.ndarray:
    pts = np.asarray(poly, dtype=float)
    return np.vstack([pts, pts[:1]])


def desired_positions(result: Result) -> np.ndarray:
    """(T, N, 2) slot positions in the world at steps 1..T (thesis 5.2; the frame of
    :func:`robosquad.metrics.instantaneous_errors`)."""
    return metric_desired_positions(result.trajectory, np.asarray(result.formation, dtype=float))


def _odom_template(name: str) -> tuple[bytearray, int, int]:
    """An Odometry message of robot ``name``: bytes, offset of the stamp, offset of the
    85 float64 (pose 7, covariance 36, twist 6, covariance 36)."""
    c = _Cdr()
    t_at = c.header(0, WORLD_FRAME)
    c.string(name)
    f_at = c.put("85d", *([0.0] * 85))
    return c.buf, t_at, f_at


def _tf_template(names: list[str]) -> tuple[bytearray, list[int], list[int]]:
    c = _Cdr()
    c.put("I", len(names))
    stamps, floats = [], []
    for name in names:
        stamps.append(c.header(0, WORLD_FRAME))
        c.string(name)
        floats.append(c.put("7d", *([0.0] * 7)))
    return c.buf, stamps, floats


def export_mcap(result: Result, path: str | os.PathLike[str]) -> McapInfo:
    """Write ``result`` to ``path`` as an MCAP file of ROS 2 messages (see the module doc)."""
    try:
        from mcap.writer import CompressionType, Writer
        from mcap_ros2 import __version__ as ros2_version
    except ImportError:
        raise ImportError(
            "--mcap needs the mcap and mcap-ros2-support packages: pip install 'robosquad[ros]'"
        ) from None
    from mcap import __version__ as mcap_version

    path = Path(path)
    dt_ns = int(round(result.dt * 1e9))
    pose = np.asarray(result.trajectory, dtype=float)
    vel = np.asarray(result.velocities, dtype=float)
    T, N = pose.shape[0] - 1, pose.shape[1]
    names = [robot_name(i) for i in result.robot_ids]
    scene = scene_of(result)
    radii = np.asarray(scene.radii, dtype=float)
    error = instantaneous_errors(pose, np.asarray(result.formation, dtype=float))
    e_t = error.mean(axis=1) if N else np.zeros(T)
    slots_world = desired_positions(result)
    qz, qw = _yaw(pose[:, :, 2])

    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile=PROFILE, library=f"robosquad (python mcap {mcap_version}, "
                f"mcap-ros2-support {ros2_version} schemas)")
        sid = {
            name: w.register_schema(name=name, encoding="ros2msg", data=text.encode())
            for name, text in MSGDEFS.items()
        }
        channels: dict[str, int] = {}
        count = 0

        def put(topic: str, schema: str, data, t_ns: int) -> None:
            nonlocal count
            ch = channels.get(topic)
            if ch is None:
                ch = channels[topic] = w.register_channel(
                    topic=topic, message_encoding="cdr", schema_id=sid[schema]
                )
            w.add_message(channel_id=ch, log_time=t_ns, data=bytes(data),
                          publish_time=t_ns, sequence=count)
            count += 1

        c = _Cdr()
        c.put("I", len(scene.polygons) + (result.scenario.world.bounds is not None))
        for k, p in enumerate(scene.polygons):
            c.marker(0, "obstacles", k, LINE_STRIP, _closed(p), 0.03, (0.35, 0.35, 0.35, 1.0))
        if result.scenario.world.bounds is not None:
            x0, y0, x1, y1 = result.scenario.world.bounds
            box = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
            c.marker(0, "bounds", 0, LINE_STRIP, _closed(box), 0.02, (0.2, 0.2, 0.2, 1.0))
        put("/obstacles", "visualization_msgs/msg/MarkerArray", c.buf, 0)

        odom = [_odom_template(n) for n in names]
        tf_buf, tf_stamps, tf_floats = _tf_template(names)
        # 85 floats of each odometry: position, orientation, covariance, twist, covariance
        block = np.zeros((N, 85))
        slot_size = float(2 * radii.mean()) if len(radii) else 0.3
        for k in range(T + 1):
            t_ns = k * dt_ns
            stamp = _stamp(t_ns)
            block[:, 0] = pose[k, :, 0]
            block[:, 1] = pose[k, :, 1]
            block[:, 5] = qz[k]
            block[:, 6] = qw[k]
            block[:, 43] = vel[k, :, 0]
            block[:, 48] = vel[k, :, 1]
            for j, name in enumerate(names):
                buf, t_at, f_at = odom[j]
                struct.pack_into("<iI", buf, t_at, *stamp)
                buf[f_at:f_at + 680] = block[j].astype("<f8").tobytes()
                put(f"/{name}/odom", "nav_msgs/msg/Odometry", buf, t_ns)
                if k < T:  # the velocity of the tick k -> k + 1, sent at its start
                    tw = struct.pack("<6d", vel[k + 1, j, 0], 0.0, 0.0, 0.0, 0.0,
                                     vel[k + 1, j, 1])
                    put(f"/{name}/cmd_vel", "geometry_msgs/msg/Twist", _CDR_LE + tw, t_ns)
                struct.pack_into("<iI", tf_buf, tf_stamps[j], *stamp)
                struct.pack_into("<7d", tf_buf, tf_floats[j], pose[k, j, 0], pose[k, j, 1], 0.0,
                                 0.0, 0.0, qz[k, j], qw[k, j])
            put("/tf", "tf2_msgs/msg/TFMessage", tf_buf, t_ns)
            if k >= 1:
                c = _Cdr()
                c.put("I", 1)
                c.marker(t_ns, "slots", 0, SPHERE_LIST, slots_world[k - 1], slot_size,
                         (0.1, 0.6, 0.2, 0.5))
                put("/formation/slots", "visualization_msgs/msg/MarkerArray", c.buf, t_ns)
                c = _Cdr()
                c.put("d", float(e_t[k - 1]))
                put("/formation/error", "std_msgs/msg/Float64", c.buf, t_ns)
        w.finish()
    return McapInfo(path, count, sorted(channels))
