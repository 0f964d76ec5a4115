"""Declarative, validated description of a formation-marching scenario.

Every quantity is in SI units. Conventions for files (and for this model):

* lengths in metres, times in seconds, masses in kilograms, forces in newtons;
* *geometric* angles (poses, follow angles, turn rates, obstacle rotations) in
  **degrees** (turn rates in degrees per second); the engine converts to radians;
* *noise* parameters on angles are in radians (variances in rad^2, uniform
  half-widths in rad), as the thesis reports them (Tang 1995, ch. 5).

Unknown keys are errors everywhere (``extra="forbid"``). Defaults describe a small
lab robot (0.3 m disc, 5 kg, 0.5 m/s wheels); see ``docs/scenario.md``.

Numbers are never booleans (``steps: true`` is an error, not one step), and every
quantity the run computes with has a range that keeps the arithmetic finite: world
coordinates within +-1e7 m (:data:`MAX_COORD`), ids below 2**31, forces, lengths
and speeds bounded away from 0 where the engine divides by them (``docs/scenario.md``,
"Limits"). So ``validate`` and ``run`` agree: what validates runs without overflow.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Annotated, Any, Literal, get_args, overload

import numpy as np
from pydantic import (
    Discriminator,
    Field,
    SerializerFunctionWrapHandler,
    StrictBool,
    Tag,
    TypeAdapter,
    ValidationError,
    ValidatorFunctionWrapHandler,
    WrapSerializer,
    WrapValidator,
    field_validator,
    model_validator,
)

from .events import Event, check_events
from .graph import check_follow_table, group_heads, leader_indices
from .quantities import MAX_COORD as MAX_COORD
from .quantities import MAX_ROBOT_ID as MAX_ROBOT_ID
from .quantities import MAX_SEED as MAX_SEED
from .quantities import SCHEMA_VERSION as SCHEMA_VERSION
from .quantities import AtLeast as AtLeast
from .quantities import Coord as Coord
from .quantities import Degrees as Degrees
from .quantities import Finite as Finite
from .quantities import GoalPath as GoalPath
from .quantities import GoalSegment as GoalSegment
from .quantities import Int as Int
from .quantities import LawName as LawName
from .quantities import NoBool as NoBool
from .quantities import NonNegFloat as NonNegFloat
from .quantities import Path as Path
from .quantities import Point as Point
from .quantities import PositionSpeedPath as PositionSpeedPath
from .quantities import PositionSpeedSegment as PositionSpeedSegment
from .quantities import PositionTimePath as PositionTimePath
from .quantities import PositionTimeSegment as PositionTimeSegment
from .quantities import PositiveFloat as PositiveFloat
from .quantities import RobotId as RobotId
from .quantities import SlowDown as SlowDown
from .quantities import SpeedTimePath as SpeedTimePath
from .quantities import SpeedTimeSegment as SpeedTimeSegment
from .quantities import _Model as _Model
from .radio import Fallback, Loss


# --------------------------------------------------------------------------- simulation
class SimulationConfig(_Model):
    """Time base and seed."""

    dt: Annotated[PositiveFloat, AtLeast(1e-6)] = Field(0.1, le=10.0, description="control tick, s")
    steps: Int = Field(600, ge=0, le=10_000_000, description="number of ticks")
    seed: Int = Field(0, ge=0, le=MAX_SEED, description="seed of the per-replica SeedSequence")


# --------------------------------------------------------------------------- robots
class RobotPhysics(_Model):
    """Physical parameters of a robot (thesis 3.2.3): a disc whose wheelbase is its diameter."""

    diameter: Annotated[PositiveFloat, AtLeast(1e-4)] = Field(
        0.3, le=100.0, description="disc diameter = wheelbase, m"
    )
    mass: Annotated[PositiveFloat, AtLeast(1e-6)] = Field(5.0, le=1e6, description="mass, kg")
    max_wheel_speed: Annotated[PositiveFloat, AtLeast(1e-6)] = Field(
        0.5, le=100.0, description="wheel speed bound, m/s"
    )
    max_wheel_acceleration: Annotated[PositiveFloat, AtLeast(1e-6)] = Field(
        2.0, le=1e4, description="wheel acceleration bound, m/s^2"
    )


class RobotPhysicsOverride(_Model):
    """Per-robot override of :class:`RobotPhysics`; unset fields take the scenario default."""

    diameter: Annotated[PositiveFloat, AtLeast(1e-4)] | None = Field(None, le=100.0)
    mass: Annotated[PositiveFloat, AtLeast(1e-6)] | None = Field(None, le=1e6)
    max_wheel_speed: Annotated[PositiveFloat, AtLeast(1e-6)] | None = Field(None, le=100.0)
    max_wheel_acceleration: Annotated[PositiveFloat, AtLeast(1e-6)] | None = Field(None, le=1e4)


class BehaviorSwitches(_Model):
    """Which behaviors are on (thesis 4.4: goal, follow, avoid can be toggled per robot)."""

    goal: StrictBool = True
    follow: StrictBool = True
    avoid: StrictBool = True


class BehaviorSwitchesOverride(_Model):
    goal: StrictBool | None = None
    follow: StrictBool | None = None
    avoid: StrictBool | None = None


class Follow(_Model):
    """The thesis' ``Follow`` record (4.3.2): where this robot sits in a leader's frame.

    ``distance`` is d2 and ``angle`` is gamma of eqs. 3.7-3.8: the follower's desired
    position is ``distance * (cos angle, sin angle)`` in the leader's frame
    (+x ahead of the leader, +y to its left). ``angle`` in degrees.
    """

    robot: RobotId = Field(description="id of the leader")
    distance: NonNegFloat = Field(le=1e6, description="d2, m")
    angle: Degrees = Field(description="gamma, degrees in the leader frame")
    weight: PositiveFloat = Field(1.0, le=1e6, description="W_i of the weighted mean (3.3)")


class Robot(_Model):
    id: RobotId = Field(description="unique robot id")
    pose: tuple[Coord, Coord, Degrees] = Field(description="x (m), y (m), heading (deg)")
    follow: list[Follow] = Field(default_factory=list, description="leaders; empty = group leader")
    path: Path | None = Field(None, description="goal behavior of a group leader")
    physics: RobotPhysicsOverride | None = None
    behaviors: BehaviorSwitchesOverride | None = None
    law: LawName | None = Field(
        None, description="this robot's control law (default: controller.law)"
    )

    @model_validator(mode="after")
    def _no_self_follow(self) -> Robot:
        for k, f in enumerate(self.follow):
            if f.robot == self.id:
                raise ValueError(f"follow[{k}].robot: robot {self.id} cannot follow itself")
        seen: set[int] = set()
        for k, f in enumerate(self.follow):
            if f.robot in seen:
                raise ValueError(f"follow[{k}].robot: leader {f.robot} is listed twice")
            seen.add(f.robot)
        return self


#: what a robot of a :class:`RobotTable` row holds beyond its id, pose and follow records
_EXTRA_FIELDS = ("path", "physics", "behaviors", "law")
#: the most robots whose problems a :class:`RobotTable` reports at once
MAX_REPORTED_ROBOTS = 100


class RobotTable(Sequence[Robot]):
    """The robots of a scenario as arrays: one row per robot, one per follow record.

    ``ids`` (N,), ``pose`` (N, 3) as written (x m, y m, heading deg), the follow
    records in compressed rows (robot k's are ``follow_ptr[k]:follow_ptr[k + 1]`` of
    ``follow_robot`` (leader ids), ``follow_distance``, ``follow_angle`` (deg) and
    ``follow_weight``), and ``extras``: the few robots that hold more than that (a
    path, overrides, a law), as validated :class:`Robot` models by row.

    A template-form scenario keeps its generated robots in this form only (no Python
    object per robot): :class:`Scenario` checks the rows in array form and reports a
    bad one by validating that robot as a :class:`Robot`, so the messages and field
    paths (``robots[123].pose[0]``) are those of a scenario written robot by robot.
    Indexing or iterating gives :class:`Robot` models built on demand. A scenario of
    listed robots has the same view (:meth:`Scenario.robot_table`), which the engine
    compiler reads.
    """

    __slots__ = ("ids", "pose", "follow_ptr", "follow_robot", "follow_distance",
                 "follow_angle", "follow_weight", "extras", "_pending", "_objects")

    def __init__(
        self,
        ids: np.ndarray,
        pose: np.ndarray,
        follow_ptr: np.ndarray,
        follow_robot: np.ndarray,
        follow_distance: np.ndarray,
        follow_angle: np.ndarray,
        follow_weight: np.ndarray | None = None,
        extras: Mapping[int, Robot | Mapping[str, Any]] | None = None,
        *,
        objects: Sequence[Robot] | None = None,
    ) -> None:
        def frozen(a: Any, dtype: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
            out = np.array(a, dtype=dtype)
            if shape is not None:
                out = out.reshape(shape)
            out.setflags(write=False)
            return out

        self.ids = frozen(ids, np.int64)
        n = len(self.ids)
        self.pose = frozen(pose, float, (n, 3))
        self.follow_ptr = frozen(follow_ptr, np.int64)
        if len(self.follow_ptr) != n + 1:
            raise ValueError("follow_ptr: expected N + 1 offsets")
        e = int(self.follow_ptr[-1])
        self.follow_robot = frozen(follow_robot, np.int64, (e,))
        self.follow_distance = frozen(follow_distance, float, (e,))
        self.follow_angle = frozen(follow_angle, float, (e,))
        self.follow_weight = frozen(np.ones(e) if follow_weight is None else follow_weight,
                                    float, (e,))
        extras = dict(extras or {})
        #: rows given as plain data, validated by :meth:`checked`
        self._pending = {k: v for k, v in extras.items() if not isinstance(v, Robot)}
        self.extras: dict[int, Robot] = {k: v for k, v in extras.items() if isinstance(v, Robot)}
        self._objects = objects

    @classmethod
    def of(cls, robots: Sequence[Robot]) -> RobotTable:
        """The table of validated robots (their own objects kept for indexing)."""
        if isinstance(robots, RobotTable):
            return robots
        n = len(robots)
        counts = np.fromiter((len(r.follow) for r in robots), dtype=np.int64, count=n)
        ptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(counts, out=ptr[1:])
        recs = [f for r in robots for f in r.follow]
        e = len(recs)
        return cls(
            np.fromiter((r.id for r in robots), dtype=np.int64, count=n),
            np.array([r.pose for r in robots], dtype=float).reshape(n, 3),
            ptr,
            np.fromiter((f.robot for f in recs), dtype=np.int64, count=e),
            np.fromiter((f.distance for f in recs), dtype=float, count=e),
            np.fromiter((f.angle for f in recs), dtype=float, count=e),
            np.fromiter((f.weight for f in recs), dtype=float, count=e),
            {k: r for k, r in enumerate(robots)
             if any(getattr(r, name) is not None for name in _EXTRA_FIELDS)},
            objects=robots,
        )

    # ----------------------------------------------------------------- sequence
    def __len__(self) -> int:
        return len(self.ids)

    @overload
    def __getitem__(self, k: int) -> Robot: ...
    @overload
    def __getitem__(self, k: slice) -> list[Robot]: ...
    def __getitem__(self, k: int | slice) -> Robot | list[Robot]:
        if isinstance(k, slice):
            return [self[j] for j in range(*k.indices(len(self)))]
        if self._objects is not None:
            return self._objects[k]
        n = len(self)
        j = int(k)
        if not -n <= j < n:
            raise IndexError("robot index out of range")
        j %= n
        hit = self.extras.get(j)
        return hit if hit is not None else self._construct(j)

    def __iter__(self) -> Iterator[Robot]:
        if self._objects is not None:
            yield from self._objects
            return
        for k in range(len(self)):
            yield self[k]

    def __eq__(self, other: object) -> bool:
        if isinstance(other, RobotTable) and other._objects is None and self._objects is None:
            return (self.extras == other.extras and not self._pending and not other._pending
                    and all(np.array_equal(getattr(self, a), getattr(other, a))
                            for a in self.__slots__[:7]))
        if isinstance(other, Sequence) and not isinstance(other, str):
            return len(self) == len(other) and all(a == b for a, b in zip(self, other,
                                                                          strict=True))
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"RobotTable({len(self)} robots, {len(self.follow_robot)} follow records)"

    def _construct(self, k: int) -> Robot:
        # the model a file's robot {id, pose, follow: [{robot, distance, angle}]} gives
        a, b = int(self.follow_ptr[k]), int(self.follow_ptr[k + 1])
        follow = [
            Follow.model_construct({"robot", "distance", "angle"}, robot=r, distance=d,
                                   angle=g, weight=w)
            for r, d, g, w in zip(self.follow_robot[a:b].tolist(),
                                  self.follow_distance[a:b].tolist(),
                                  self.follow_angle[a:b].tolist(),
                                  self.follow_weight[a:b].tolist(), strict=True)
        ]
        x, y, h = self.pose[k].tolist()
        return Robot.model_construct({"id", "pose", "follow"}, id=int(self.ids[k]),
                                     pose=(x, y, h), follow=follow)

    def row_data(self, k: int) -> dict[str, Any]:
        """Robot ``k`` of the arrays as a file writes it (for its own validation)."""
        a, b = int(self.follow_ptr[k]), int(self.follow_ptr[k + 1])
        return {
            "id": int(self.ids[k]),
            "pose": self.pose[k].tolist(),
            "follow": [{"robot": r, "distance": d, "angle": g}
                       for r, d, g in zip(self.follow_robot[a:b].tolist(),
                                          self.follow_distance[a:b].tolist(),
                                          self.follow_angle[a:b].tolist(), strict=True)],
        }

    # ----------------------------------------------------------------- columns
    @property
    def index_of_leader(self) -> np.ndarray:
        """(E,) each follow record's leader as a row index (-1: no such robot)."""
        return leader_indices(self.ids, self.follow_robot)

    @property
    def follow_count(self) -> np.ndarray:
        """(N,) follow records per robot."""
        out: np.ndarray = np.diff(self.follow_ptr)
        return out

    @property
    def follower(self) -> np.ndarray:
        """(E,) each follow record's robot, as a row index."""
        return np.repeat(np.arange(len(self), dtype=np.int64), self.follow_count)

    def first_leaders(self) -> np.ndarray:
        """(N,) each robot's first leader as a row index (itself for a group leader)."""
        out = np.arange(len(self), dtype=np.int64)
        has = self.follow_count > 0
        out[has] = self.index_of_leader[self.follow_ptr[:-1][has]]
        return out

    def has_path(self) -> np.ndarray:
        out = np.zeros(len(self), dtype=bool)
        out[[k for k, r in self.extras.items() if r.path is not None]] = True
        return out

    def paths(self) -> dict[int, Path]:
        """Row -> path of the robots that have one, in row order."""
        return {k: r.path for k, r in sorted(self.extras.items()) if r.path is not None}

    def laws(self) -> dict[int, str]:
        """Row -> law of the robots that name their own."""
        return {k: r.law for k, r in sorted(self.extras.items()) if r.law is not None}

    # ----------------------------------------------------------------- checks
    def checked(self) -> RobotTable:
        """The table with its plain rows validated as :class:`Robot` and its generated
        rows checked in array form; raises the :class:`pydantic.ValidationError` that
        the same robots written one by one give (locations relative to ``robots``)."""
        bad_rows = set(self._bad_rows().tolist())
        extras = dict(self.extras)
        errors: list[Any] = []
        reported = 0
        for k in sorted(bad_rows | set(self._pending)):
            if reported >= MAX_REPORTED_ROBOTS:
                break
            data = self._pending.get(k)
            try:
                robot = _ROBOT.validate_python(self.row_data(k) if data is None else data)
            except ValidationError as exc:
                reported += 1
                for err in exc.errors():
                    line = {"type": err["type"], "loc": (k, *err["loc"]), "input": err["input"]}
                    if "ctx" in err:
                        line["ctx"] = err["ctx"]
                    errors.append(line)
                continue
            if data is not None:
                extras[k] = robot
        if errors:
            raise ValidationError.from_exception_data("Scenario", errors)
        if bad_rows - set(self._pending):  # pragma: no cover - the checks below and the
            # model disagree; a bug, not bad input
            raise RuntimeError(f"robots[{min(bad_rows)}]: flagged by the array checks, "
                               "accepted by the robot model")
        if not self._pending:
            return self
        rows = sorted(self._pending)
        pose = self.pose.copy()
        ids = self.ids.copy()
        for k in rows:
            pose[k] = extras[k].pose
            ids[k] = extras[k].id
        # the follow records: the arrays' rows, those of the validated robots in place
        counts = self.follow_count.copy()
        counts[rows] = [len(extras[k].follow) for k in rows]
        ptr = np.zeros(len(self) + 1, dtype=np.int64)
        np.cumsum(counts, out=ptr[1:])
        e = int(ptr[-1])
        cols = [np.empty(e, dtype=np.int64), np.empty(e), np.empty(e), np.empty(e)]
        old = [self.follow_robot, self.follow_distance, self.follow_angle, self.follow_weight]
        follower = self.follower
        keep = np.ones(len(follower), dtype=bool)
        keep[np.isin(follower, rows)] = False
        kept = np.flatnonzero(keep)
        at = ptr[follower[kept]] + (kept - self.follow_ptr[follower[kept]])
        for new_col, old_col in zip(cols, old, strict=True):
            new_col[at] = old_col[kept]
        for k in rows:
            a, b = int(ptr[k]), int(ptr[k + 1])
            recs = extras[k].follow
            cols[0][a:b] = [f.robot for f in recs]
            cols[1][a:b] = [f.distance for f in recs]
            cols[2][a:b] = [f.angle for f in recs]
            cols[3][a:b] = [f.weight for f in recs]
        return RobotTable(ids, pose, ptr, cols[0], cols[1], cols[2], cols[3], extras)

    def _bad_rows(self) -> np.ndarray:
        """Rows (other than the plain ones) whose values the :class:`Robot` model would
        reject: the ranges of ``RobotId``, ``Coord``, ``Degrees`` and :class:`Follow`, no
        robot following itself, no leader listed twice."""

        def outside(v: np.ndarray, lo: float, hi: float) -> np.ndarray:
            with np.errstate(invalid="ignore"):
                return ~((v >= lo) & (v <= hi))  # NaN is outside

        bad = outside(self.ids, 0, MAX_ROBOT_ID)
        bad |= outside(self.pose[:, 0], -MAX_COORD, MAX_COORD)
        bad |= outside(self.pose[:, 1], -MAX_COORD, MAX_COORD)
        bad |= outside(self.pose[:, 2], -1e6, 1e6)
        rec = outside(self.follow_robot, 0, MAX_ROBOT_ID)
        rec |= outside(self.follow_distance, 0.0, 1e6)
        rec |= outside(self.follow_angle, -1e6, 1e6)
        with np.errstate(invalid="ignore"):
            rec |= ~((self.follow_weight > 0) & (self.follow_weight <= 1e6))
        follower = self.follower
        rec |= self.follow_robot == self.ids[follower]
        if len(follower):
            pairs = np.lexsort((self.follow_robot, follower))
            same = ((follower[pairs][1:] == follower[pairs][:-1])
                    & (self.follow_robot[pairs][1:] == self.follow_robot[pairs][:-1]))
            rec[pairs[1:][same]] = True
        bad[follower[rec]] = True
        bad[list(self.extras)] = False
        out: np.ndarray = np.flatnonzero(bad)
        return out


_ROBOT: TypeAdapter[Robot] = TypeAdapter(Robot)


def _robots_or_table(v: Any, handler: ValidatorFunctionWrapHandler) -> Any:
    # a RobotTable (a template's robots) is checked in array form, anything else as a list
    if isinstance(v, RobotTable):
        if len(v) == 0:
            return handler([])  # the list's own message
        return v.checked()
    return handler(v)


def _dump_robots(v: Any, handler: SerializerFunctionWrapHandler) -> Any:
    return handler(list(v) if isinstance(v, RobotTable) else v)


#: ``robots:``, a list of :class:`Robot` or a :class:`RobotTable`
Robots = Annotated[list[Robot], WrapValidator(_robots_or_table), WrapSerializer(_dump_robots)]


# --------------------------------------------------------------------------- sensing
#: a sensor's field of view: degrees, centred on the robot's heading (360 = all round)
FieldOfView = Annotated[PositiveFloat, Field(le=360.0)]


#: ``controller.repair_links: group``: the largest group whose followers get links to
#: each other (their links are found pair by pair)
MAX_LINKED_GROUP = 1024


class RobotSensorConfig(_Model):
    """Robot sensors (4.3.1): distance d1 and bearing alpha of each leader, Gaussian errors."""

    range: PositiveFloat = Field(5.0, le=1e6, description="m; leaders farther away are invisible")
    distance_variance: NonNegFloat = Field(0.0, le=1e6, description="m^2")
    angle_variance: NonNegFloat = Field(0.0, le=1e6, description="rad^2")
    occlusion: StrictBool = Field(
        True, description="obstacles and robot bodies block the line of sight"
    )
    field_of_view: FieldOfView = Field(
        360.0, description="degrees, centred on the heading; leaders outside are unseen "
        "(360 = all round)")


class ObstacleSensorConfig(_Model):
    """Obstacle sensors (4.3.1): nearest point of every obstacle in range, Gaussian errors."""

    range: PositiveFloat = Field(1.0, le=1e6, description="m, measured from the robot centre")
    distance_variance: NonNegFloat = Field(0.0, le=1e6, description="m^2")
    angle_variance: NonNegFloat = Field(0.0, le=1e6, description="rad^2")
    detect_robots: StrictBool = Field(True, description="other robots count as obstacles")
    field_of_view: FieldOfView = Field(
        360.0, description="degrees, centred on the heading; an obstacle whose nearest point "
        "lies outside is not sensed (360 = all round)")


class CompassConfig(_Model):
    """Heading sensor. ``directions`` quantizes it (n directions; null = continuous)."""

    directions: Int | None = Field(None, ge=2, le=1_000_000)
    variance: NonNegFloat = Field(
        0.0, le=1e6, description="Gaussian error before quantization, rad^2"
    )


class OdometryConfig(_Model):
    """Dead reckoning of the robot's own motion between ticks (a, b, theta of eq. 3.16)."""

    distance_variance: NonNegFloat = Field(0.0, le=1e6, description="per tick, per axis, m^2")
    angle_variance: NonNegFloat = Field(0.0, le=1e6, description="per tick, rad^2")


class SensingConfig(_Model):
    robot: RobotSensorConfig = Field(default_factory=RobotSensorConfig)
    obstacle: ObstacleSensorConfig = Field(default_factory=ObstacleSensorConfig)
    compass: CompassConfig = Field(default_factory=CompassConfig)
    odometry: OdometryConfig = Field(default_factory=OdometryConfig)


class CommunicationConfig(_Model):
    """Local communication: a leader sends its compass heading and its speed.

    Off: the follower estimates them from consecutive measurements (eqs. 3.16-3.22).
    The radio's range, latency and loss, and what a follower does without a fresh
    message, are docs/model.md's "Radio".
    """

    enabled: StrictBool = True
    orientation_error: NonNegFloat = Field(
        0.0, le=math.pi, description="half-width of a uniform error on beta, rad"
    )
    range: PositiveFloat | None = Field(
        None, le=1e6, description="m; a follower hears a leader only within it "
        "(null = everywhere)")
    occlusion: StrictBool = Field(
        False, description="obstacles and robot bodies block the radio as they block sight")
    latency: Int = Field(
        0, ge=0, le=1000, description="ticks; the follower hears the message sent that "
        "many ticks ago")
    loss: Loss = Field(
        0.0, description="probability that a message is lost, independently per message "
        "and link; or {model: burst, ...}")
    fallback: Fallback = Field(
        "estimate", description="with no fresh message: estimate = as without radio "
        "(eqs. 3.16-3.22); last = the last message heard, however old")


class ActuatorConfig(_Model):
    """Force -> wheel speeds (4.3.3) with a uniform motion error."""

    motion_error: NonNegFloat = Field(
        0.0, le=1.0, description="each wheel's speed is scaled by 1 + U(-e, e)"
    )


# --------------------------------------------------------------------------- controller
class BehaviorWeights(_Model):
    """Weights W_i of eq. 4.1. The formation weight is fixed to 1 (thesis 4.3.2)."""

    goal: NonNegFloat = Field(1.0, le=1e6)
    avoid: NonNegFloat = Field(1.0, le=1e6)


class AvoidConfig(_Model):
    """Repulsive potential field and local-minimum escape (thesis 4.3.2 C, D)."""

    max_force: NonNegFloat = Field(40.0, le=1e9, description="repulsion at contact, N")
    influence: Annotated[PositiveFloat, AtLeast(1e-6)] = Field(
        0.5,
        le=1e6,
        description="clearance (surface to surface) below which repulsion acts, m",
    )
    escape_force: NonNegFloat = Field(15.0, le=1e9, description="injected sideways force, N")
    stagnation_ratio: NonNegFloat = Field(
        0.15,
        le=1.0,
        description="local minimum when |total| < ratio * |attraction| with repulsion on",
    )
    clear_angle: PositiveFloat = Field(
        75.0, le=180.0, description="escape ends once the obstacle bearing exceeds this, deg"
    )


class GoalConfig(_Model):
    tolerance: Annotated[PositiveFloat, AtLeast(1e-9)] = Field(
        0.1, le=1e6, description="a goal point counts as reached within, m"
    )
    settle: NonNegFloat = Field(
        0.02, le=1e6,
        description="arrival: a follower of a group leader holding at its last goal rests "
        "once its desired point is within this and its leaders stand still, m",
    )


#: what a follower does while it sees none of its leaders (thesis 4.3.2 B)
BLIND_RULES = ("hold", "hold-world", "dead-reckon")


class EstimationConfig(_Model):
    """Estimating a leader's heading and speed from its sightings (eqs. 3.16-3.22)."""

    window: Int = Field(
        1, ge=1, le=50,
        description="past sightings in the estimate: 1 = the thesis' two-point form "
        "(eqs. 3.21-3.22); k > 1 = a least-squares line through the last k + 1, each moved "
        "into the current frame by odometry (eqs. 3.19-3.20)",
    )


class ControllerConfig(_Model):
    max_force: Annotated[PositiveFloat, AtLeast(1e-6)] = Field(
        25.0, le=1e9, description="F_max of eq. 3.11, N"
    )
    controlled_radius: Annotated[PositiveFloat, AtLeast(1e-6)] = Field(
        1.0, le=1e6, description="r = d_max of eqs. 3.11, 3.13, m"
    )
    prediction: StrictBool = Field(True, description="dynamic prediction (eqs. 3.12-3.15)")
    turn_length: Annotated[PositiveFloat, AtLeast(1e-6)] | None = Field(
        None,
        le=1e6,
        description="lateral velocity demand -> turn rate divisor, m (null = diameter / 2)",
    )
    stationary_threshold: NonNegFloat = Field(
        1e-4, le=1e6, description="estimation: |B - A'| below this means the leader stood still, m"
    )
    blind: Literal["hold", "hold-world", "dead-reckon"] = Field(
        "hold",
        description="with no leader in sight (4.3.2 B): hold = keep the last formation force "
        "in the body frame; hold-world = keep it fixed in the compass frame; dead-reckon = "
        "move the hidden leaders' last positions by odometry and their last motion, for at "
        "most blind_timeout, then stop following",
    )
    blind_timeout: PositiveFloat = Field(
        10.0, le=1e6, description="dead-reckon: the longest a follower steers blind, s"
    )
    estimation: EstimationConfig = Field(default_factory=EstimationConfig)
    repair: Literal["none", "adopt"] = Field(
        "none",
        description="follow-graph repair when a robot fails: none | adopt (docs/model.md, "
        "'Repair')",
    )
    repair_after: PositiveFloat | None = Field(
        None,
        le=1e6,
        description="a follower that has seen none of its leaders for longer than this "
        "follows its visible fallback links (each leader's own first leader) until one "
        "is seen again, s (null = never; docs/model.md, 'Events and repair')",
    )
    repair_links: Literal["grand-leader", "group"] = Field(
        "grand-leader",
        description="with repair_after, the fallback links: grand-leader = each leader's own "
        "first leader; group = the follower's teammates of its group within the robot "
        "sensor's range of its slot (the 16 nearest), at the slots' difference; groups of "
        "at most 1024 robots (docs/model.md, 'Events and repair')",
    )
    weights: BehaviorWeights = Field(default_factory=BehaviorWeights)
    avoid: AvoidConfig = Field(default_factory=AvoidConfig)
    goal: GoalConfig = Field(default_factory=GoalConfig)
    law: LawName = Field(
        "neighbor-following",
        description="control law of every robot without its own (robosquad.controllers)",
    )
    laws: dict[LawName, dict[str, Any]] = Field(
        default_factory=dict, description="parameter block of each law, by law name"
    )


# --------------------------------------------------------------------------- world
class PolygonObstacle(_Model):
    polygon: list[Point] = Field(
        min_length=3, max_length=100_000, description="vertices in the world frame, m"
    )

    @field_validator("polygon")
    @classmethod
    def _non_degenerate(cls, v: list[Point]) -> list[Point]:
        area2 = 0.0
        for (x0, y0), (x1, y1) in zip(v, v[1:] + v[:1], strict=True):
            area2 += x0 * y1 - x1 * y0
        if abs(area2) < 1e-12:
            raise ValueError("polygon has zero area")
        return v


class NgonSpec(_Model):
    center: Point
    radius: Annotated[PositiveFloat, AtLeast(1e-6)] = Field(
        le=MAX_COORD, description="circumradius, m"
    )
    sides: Int = Field(ge=3, le=64)
    rotation: Degrees = Field(0.0, description="deg")


class NgonObstacle(_Model):
    ngon: NgonSpec


def _obstacle_kind(v: Any) -> str | None:
    # a tagged union, so that a bad obstacle gets the errors of the kind it looks like
    if isinstance(v, PolygonObstacle | NgonObstacle):
        return "ngon" if isinstance(v, NgonObstacle) else "polygon"
    if isinstance(v, Mapping):
        return "ngon" if "ngon" in v else "polygon" if "polygon" in v else None
    return None


Obstacle = Annotated[
    Annotated[PolygonObstacle, Tag("polygon")] | Annotated[NgonObstacle, Tag("ngon")],
    Discriminator(
        _obstacle_kind,
        custom_error_type="variant_unknown",
        custom_error_message="expected an obstacle 'polygon: [[x, y], ...]' or "
        "'ngon: {center, radius, sides}'",
    ),
]


class WorldConfig(_Model):
    bounds: tuple[Coord, Coord, Coord, Coord] | None = Field(
        None, description="xmin, ymin, xmax, ymax, m (view extent)"
    )
    walls: StrictBool = Field(False, description="the bounds are walls (sensed and collided with)")
    obstacles: list[Obstacle] = Field(default_factory=list)

    @model_validator(mode="after")
    def _bounds_ordered(self) -> WorldConfig:
        if self.bounds is not None:
            x0, y0, x1, y1 = self.bounds
            if not (x1 > x0 and y1 > y0):
                raise ValueError("bounds: expected xmin < xmax and ymin < ymax")
        if self.walls and self.bounds is None:
            raise ValueError("walls: true needs bounds")
        return self


# --------------------------------------------------------------------------- metrics
class MetricsConfig(_Model):
    lost_after: PositiveFloat = Field(
        5.0,
        le=1e9,
        description="formation lost: a follower sees none of its leaders longer than, s",
    )


class FormationConfig(_Model):
    """Optional explicit formation shape: each robot's slot in the formation frame.

    Without it the shape is derived from the follow records (see ``formation.py``).
    """

    slots: dict[Annotated[int, Field(ge=0, le=MAX_ROBOT_ID)], Point]


# --------------------------------------------------------------------------- scenario
class Scenario(_Model):
    schema_version: Annotated[Literal[1], NoBool] = SCHEMA_VERSION
    name: str = "scenario"
    description: str = ""
    simulation: SimulationConfig = Field(default_factory=SimulationConfig)
    robot: RobotPhysics = Field(default_factory=RobotPhysics)
    behaviors: BehaviorSwitches = Field(default_factory=BehaviorSwitches)
    sensing: SensingConfig = Field(default_factory=SensingConfig)
    communication: CommunicationConfig = Field(default_factory=CommunicationConfig)
    actuator: ActuatorConfig = Field(default_factory=ActuatorConfig)
    controller: ControllerConfig = Field(default_factory=ControllerConfig)
    world: WorldConfig = Field(default_factory=WorldConfig)
    metrics: MetricsConfig = Field(default_factory=MetricsConfig)
    formation: FormationConfig | None = None
    robots: Robots = Field(min_length=1)
    events: list[Event] = Field(
        default_factory=list, max_length=100_000,
        description="timed events: {at: s, <action>: ...} (docs/scenario.md, 'Events')",
    )

    @model_validator(mode="after")
    def _graph(self) -> Scenario:
        table = self.robot_table()
        check_follow_table(table.ids, table.follow_ptr, table.follow_robot, table.has_path())
        if self.formation is not None:
            ids = set(table.ids.tolist())
            missing = sorted(ids - set(self.formation.slots))
            extra = sorted(set(self.formation.slots) - ids)
            if missing or extra:
                raise ValueError(
                    "formation.slots: expected one slot per robot; "
                    f"missing {missing}, unknown {extra}"
                )
        if self.controller.repair_after is not None:
            # the fallback links are read by the built-in law only (engine.tick)
            if self.controller.law != "neighbor-following":
                first = next((k for k in range(len(table)) if k not in table.laws()), None)
            else:
                first = None
            own = {k: law for k, law in table.laws().items() if law != "neighbor-following"}
            rows = sorted([*own, *([] if first is None else [first])])
            if rows:
                k = rows[0]
                law = own.get(k, self.controller.law)
                raise ValueError(
                    "controller.repair_after: expected every robot to run the "
                    f"neighbor-following law (robot {int(table.ids[k])} runs {law!r})")
            if self.controller.repair_links == "group" and len(table):
                # links within each group, found pair by pair: bounded by the group's size
                heads = np.bincount(group_heads(table.first_leaders()), minlength=len(table))
                big = int(np.argmax(heads))
                if heads[big] > MAX_LINKED_GROUP:
                    raise ValueError(
                        f"controller.repair_links: group: expected groups of at most "
                        f"{MAX_LINKED_GROUP} robots (robot {int(table.ids[big])} leads "
                        f"{int(heads[big])})")
        if self.events:
            problems = check_events(self)
            if problems:
                raise ValueError("; ".join(problems))
        return self

    def robot_table(self) -> RobotTable:
        """The robots as a :class:`RobotTable` (the scenario's own, or a view of its list,
        built anew each call since a listed robot may be changed in place)."""
        if isinstance(self.robots, RobotTable):
            return self.robots
        return RobotTable.of(self.robots)

    def has_goal_paths(self) -> bool:
        """Some robot has a ``goal`` path (planned by robosquad.scenario.navigation)."""
        return any(isinstance(p, GoalPath) for p in self.robot_table().paths().values())

    # Convenience accessors used by the engine compiler and front ends.
    @property
    def robot_ids(self) -> list[int]:
        if isinstance(self.robots, RobotTable):
            out: list[int] = self.robots.ids.tolist()
            return out
        return [r.id for r in self.robots]

    def physics_columns(self) -> dict[str, np.ndarray]:
        """Each field of :class:`RobotPhysics` as an (N,) array, overrides resolved (the
        values :meth:`physics_of` gives, robot by robot)."""
        table = self.robot_table()
        out = {name: np.full(len(table), float(getattr(self.robot, name)))
               for name in RobotPhysics.model_fields}
        for k, r in table.extras.items():
            if r.physics is not None:
                p = self.physics_of(r)
                for name, col in out.items():
                    col[k] = getattr(p, name)
        return out

    def physics_of(self, robot: Robot) -> RobotPhysics:
        if robot.physics is None:
            return self.robot
        data = self.robot.model_dump()
        data.update({k: v for k, v in robot.physics.model_dump().items() if v is not None})
        return RobotPhysics(**data)

    def switches_of(self, robot: Robot) -> BehaviorSwitches:
        if robot.behaviors is None:
            return self.behaviors
        data = self.behaviors.model_dump()
        data.update({k: v for k, v in robot.behaviors.model_dump().items() if v is not None})
        return BehaviorSwitches(**data)


#: the behaviors a robot may have switched off (thesis 4.4), fields of BehaviorSwitches
BEHAVIORS: tuple[str, ...] = tuple(BehaviorSwitches.model_fields)
#: every per-robot switch the engine honours between ticks: the behaviors, then
#: dynamic prediction (``controller.prediction``) and communication
#: (``communication.enabled``)
SWITCH_NAMES: tuple[str, ...] = (*BEHAVIORS, "prediction", "communication")
#: the goal modes of a group leader's path, the ``mode`` tags of the path models
PATH_MODES: tuple[str, ...] = tuple(
    get_args(cls.model_fields["mode"].annotation)[0]
    for cls in (SpeedTimePath, PositionTimePath, PositionSpeedPath)
)
