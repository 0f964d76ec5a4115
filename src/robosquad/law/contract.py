"""The contract between the engine and its control laws: what a law receives each
tick (:class:`Percepts`), what it returns (:class:`Command`), what stays fixed
(:class:`Context`), and the :class:`Controller` protocol itself.

The engine and every law, the built-in neighbor following included, meet here and
nowhere else: the engine imports no law, and a law imports no more of the engine
than the compiled stages it may declare (:class:`Fused`).

A control law turns one tick's batched *percepts* (what each robot senses, in its
own frame, with the scenario's noise already applied) and its own memory into a
command per robot. Everything is batched over R replicas and N robots (E follow
edges), so a law written in numpy runs every robot of every replica in one call.

A law declares what it uses (:attr:`Controller.needs`): percepts it does not
declare are not handed to it (``None``), so a law cannot use information its
robots do not have without saying so. A law that needs the leaders' heading and
speed by radio says ``communication = "required"``; the engine then refuses a
scenario where communication is off for one of its robots.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Literal, Protocol, runtime_checkable

import numpy as np

#: the percepts a law may ask for (see :class:`Percepts`)
PERCEPTS = frozenset(
    {"leaders", "neighbors", "communication", "obstacles", "compass", "odometry", "velocity",
     "goal"}
)


class ControllerError(ValueError):
    """A law cannot run in this scenario; ``str(err)`` names the field and the reason."""

    def __init__(self, field_path: str, message: str):
        self.field_path = field_path
        super().__init__(f"{field_path}: {message}")


@dataclass(frozen=True)
class Context:
    """What stays fixed during a run and a law may read when it is built.

    Per robot (N,): ``mass`` (kg), ``diameter`` (m), ``max_wheel`` (m/s),
    ``turn_length`` (m; the actuator turns a lateral demand u_y into omega = u_y / l),
    ``has_leaders``, ``slots``, ``group_leader``, ``k_c``. Per follow edge (E,):
    ``edge_follower`` and ``edge_leader``
    (robot indices), the slot ``edge_distance`` (d2, m) and ``edge_angle``
    (gamma, rad) in the leader's frame, ``edge_weight``. ``dt`` is the tick (s),
    ``max_force`` the actuator's F_max (N), ``robot_ids`` the scenario ids.
    """

    robot_ids: np.ndarray
    dt: float
    max_force: float
    mass: np.ndarray
    diameter: np.ndarray
    max_wheel: np.ndarray
    turn_length: np.ndarray
    has_leaders: np.ndarray
    edge_follower: np.ndarray
    edge_leader: np.ndarray
    edge_distance: np.ndarray
    edge_angle: np.ndarray
    edge_weight: np.ndarray
    #: (N, 2) each robot's slot in the formation frame (+x the direction of motion,
    #: origin the slots' centroid; :func:`robosquad.scenario.formation.formation_slots`)
    slots: np.ndarray | None = None
    #: (N,) the group leader each robot's first follow records lead back to (itself
    #: for a group leader)
    group_leader: np.ndarray | None = None
    #: (N,) K_c of eq. 3.13, s: the steady lag per unit speed of the force map (3.11)
    k_c: np.ndarray | None = None
    #: r of eq. 3.11, m: the force is F_max beyond it, proportional inside it
    control_radius: float = 0.0
    #: the robot sensor's range (``sensing.robot.range``), m
    robot_range: float = float("inf")
    #: (N, 3) each robot's start pose (x, y, heading in rad) in the scenario's frame: what
    #: a robot is told where it is set down, the origin of its dead reckoning
    start_pose: np.ndarray | None = None
    #: the engine's packed constants, for compiled laws (others ignore it)
    engine_arrays: Any = None

    @property
    def n(self) -> int:
        return len(self.robot_ids)

    @property
    def n_edges(self) -> int:
        return len(self.edge_follower)


@dataclass(frozen=True)
class Percepts:
    """One tick's percepts of every robot, arrays over replicas (R) first.

    leaders (per edge, (R, E)): ``leader_distance`` d1 (m) and ``leader_bearing``
        alpha (rad) as measured, in the follower's frame; ``leader_visible``
        (in range and in line of sight; a hidden leader's numbers are not to be
        used) and ``leader_in_range``.
    neighbors (flat, grouped by replica then robot, like the obstacle readings):
        every other robot within the robot sensor's range and (with occlusion on)
        in line of sight; those of robot i of replica r are ``neighbor_*[
        neighbor_start[r*N + i] : neighbor_start[r*N + i + 1]]``, ascending by
        ``neighbor_index`` (the robot index j), with ``neighbor_distance`` (m,
        centre to centre) and ``neighbor_bearing`` (rad, robot frame) measured with
        the robot-sensor noise; and, by radio, ``neighbor_heading`` (j's heading
        relative to i's) and ``neighbor_speed`` (m/s), NaN where i's communication
        is off or the law did not declare ``communication``.
    communication ((R, E)): ``leader_heading`` beta, the leader's heading relative
        to the follower's (from both compasses, plus the orientation error) and
        ``leader_speed`` (m/s); NaN where the follower's communication is off.
    obstacles: every robot's readings, flat, grouped by replica then robot:
        those of robot i of replica r are ``obstacle_*[obstacle_start[r*N + i] :
        obstacle_start[r*N + i + 1]]``, with ``obstacle_distance`` (m, centre to
        the obstacle's nearest point), ``obstacle_bearing`` (rad, robot frame),
        ``obstacle_key`` (polygon k -> k, robot j -> K + j, ascending).
    compass ((R, N)): ``heading``, measured (world frame; quantized if so set).
    odometry ((R, N, 3)): ``odometry`` the measured (a, b, theta) of the last tick
        (eq. 3.16's frame change).
    velocity ((R, N, 2)): ``velocity`` own (v, omega) from the wheel encoders.
    goal ((R, N, 2)): ``goal`` the group leader's path as a centre-velocity demand
        (u_x, u_y) in its frame, zero for robots without a path or past its end;
        ``goal_hold`` ((R, N) bool) the arrival rule's flag: the robot's group leader
        holds, at its last goal or waiting for its group (a row of speed 0;
        docs/model.md, "Arrival" and "Exploring").

    ``replicas`` (R) is always there, like ``tick`` and ``time``, so a law that
    declares no percepts still knows the shape of its command.
    """

    tick: int
    time: float
    leader_distance: np.ndarray | None = None
    leader_bearing: np.ndarray | None = None
    leader_visible: np.ndarray | None = None
    leader_in_range: np.ndarray | None = None
    leader_heading: np.ndarray | None = None
    leader_speed: np.ndarray | None = None
    obstacle_start: np.ndarray | None = None
    obstacle_distance: np.ndarray | None = None
    obstacle_bearing: np.ndarray | None = None
    obstacle_key: np.ndarray | None = None
    neighbor_start: np.ndarray | None = None
    neighbor_index: np.ndarray | None = None
    neighbor_distance: np.ndarray | None = None
    neighbor_bearing: np.ndarray | None = None
    neighbor_heading: np.ndarray | None = None
    neighbor_speed: np.ndarray | None = None
    heading: np.ndarray | None = None
    odometry: np.ndarray | None = None
    velocity: np.ndarray | None = None
    goal: np.ndarray | None = None
    goal_hold: np.ndarray | None = None
    #: R; derived from the arrays when not given (see :meth:`replica_count`)
    replicas: int | None = None

    GROUPS: ClassVar[dict[str, tuple[str, ...]]] = {
        "leaders": ("leader_distance", "leader_bearing", "leader_visible", "leader_in_range"),
        "neighbors": ("neighbor_start", "neighbor_index", "neighbor_distance",
                      "neighbor_bearing", "neighbor_heading", "neighbor_speed"),
        "communication": ("leader_heading", "leader_speed"),
        "obstacles": ("obstacle_start", "obstacle_distance", "obstacle_bearing", "obstacle_key"),
        "compass": ("heading",),
        "odometry": ("odometry",),
        "velocity": ("velocity",),
        "goal": ("goal", "goal_hold"),
    }

    def replica_count(self) -> int:
        """R, from ``replicas`` or from the shape of a per-replica array."""
        if self.replicas is not None:
            return int(self.replicas)
        for name in ("heading", "velocity", "odometry", "goal", "leader_distance",
                     "leader_heading"):
            a = getattr(self, name)
            if a is not None:
                return int(np.shape(a)[0])
        raise ValueError("percepts: the replica count is unknown (no per-replica array)")

    def restricted(self, needs: frozenset[str]) -> Percepts:
        """A copy holding only the declared groups (the others are None) and the
        replica count."""
        keep = {"tick", "time"}
        for g in needs:
            keep.update(self.GROUPS[g])
        kept = {f.name: getattr(self, f.name) for f in fields(self) if f.name in keep}
        if "neighbors" in needs and "communication" not in needs:
            # the radio part of the neighbour readings belongs to the communication group
            for name in ("neighbor_heading", "neighbor_speed"):
                if kept.get(name) is not None:
                    kept[name] = np.full_like(kept[name], np.nan)
        return Percepts(replicas=self.replica_count(), **kept)


@dataclass
class Command:
    """A law's output for one tick.

    ``value`` (R, N, 2): a force (N) in each robot's frame when ``kind`` is
    "force" (the actuator asks for the centre velocity F dt / m), or a centre
    velocity (v m/s, omega rad/s) when it is "velocity". Rows of robots the law
    does not drive are ignored. ``memory`` is the law's memory after the tick
    (arrays; it goes into the engine state, so checkpoints hold it). ``info``
    may carry (R, N, 2) arrays named like :class:`robosquad.engine.StepInfo`'s
    force fields (``formation_force``, ...) for the viewer's overlay.
    """

    value: np.ndarray
    memory: dict[str, np.ndarray]
    kind: Literal["force", "velocity"] = "force"
    info: dict[str, np.ndarray] | None = None


@runtime_checkable
class Controller(Protocol):
    """A control law. Construct with ``cls(context, params)``.

    ``params`` is the scenario's parameter block for the law
    (``controller.laws.<name>``); validate it in ``__init__`` and raise
    :class:`ControllerError` (or ``ValueError``) with a clear message.
    """

    name: ClassVar[str]
    needs: ClassVar[frozenset[str]]
    communication: ClassVar[Literal["none", "optional", "required"]]

    def __init__(self, context: Context, params: Mapping[str, Any]) -> None: ...

    def init_memory(self, replicas: int) -> dict[str, np.ndarray]:
        """The law's memory at the start of a run (arrays with a leading replica axis)."""
        ...

    def command(
        self,
        percepts: Percepts,
        memory: dict[str, np.ndarray],
        robots: np.ndarray,
        switches: Mapping[str, np.ndarray],
    ) -> Command:
        """One tick for the robots listed (indices), all replicas at once."""
        ...


@dataclass(frozen=True)
class Fused:
    """A compiled law's offer to run inside the engine's compiled tick.

    A law class that states ``fused`` (a ``Fused``, or a method returning one)
    *in its own class body* (a subclass
    inherits the arithmetic it may change, so it must state the offer again) lets
    the engine run the whole tick (sense, this law, act) as one compiled call when
    every robot runs it. The engine builds that call from the same per-robot sense
    and act stages as the split tick, and from ``robot``, so both paths give the
    same bits (``docs/controllers.md``, "A compiled law on the fused tick").

    ``robot`` is a numba function compiled with ``inline="always"`` and
    ``_nrt=False`` (see :func:`robosquad.engine.jit.njit`) of the signature the
    engine calls for robot i of replica r::

        robot(r, i, tick, goal_x, goal_y, heading, readings, percepts, memory,
              memory_out, static, info) -> (fx, fy, seen)

    with robot i's path demand (goal_x, goal_y) and compass ``heading``; ``readings``
    = (key, distance, bearing, first, count): its obstacle readings are
    ``distance[first : first + count]``...; ``percepts`` = the (R, E) leader arrays
    (distance, bearing, in range, visible, radio heading, radio speed) and the (R, N, 3)
    odometry; ``memory`` and ``memory_out`` the law's memory arrays before and after
    the tick (``memory_out`` starts as a copy; write robot i's rows and its edges');
    ``static`` = (rp, sc, sw, has_leaders, estart, ed2, egcs, eweight) of the packed
    model; ``info`` the overlay arrays (formation, goal, avoid, escape force (R, N, 2),
    predicted point (R, E, 2), beta, prediction shift (R, E)). It returns robot i's
    force in its frame and whether it sees a leader it follows. ``memory`` names the
    law's memory arrays in the order ``robot`` takes them; ``key`` names the
    compiled tick in numba's on-disk cache and must change whenever the compiled
    source of ``robot`` (or of ``reading_reach``) does (a digest of its files, say).
    """

    robot: Callable[..., Any]
    memory: tuple[str, ...]
    key: str
    #: the stage reads the compass heading; False lets the fused tick skip the compass
    #: (the stage gets 0.0)
    compass: bool = True
    #: a compiled function (i, rp, sc) -> distance (``inline="always"``, ``_nrt=False``):
    #: the stage needs an obstacle reading of robot i only in full when it measures at
    #: or below that distance, or when it asks for it. The fused tick then may hand
    #: over a reading that surely measures beyond it deferred (bearing NaN, distance the
    #: one before noise; neither computed), ``readings`` gains a sixth entry, and
    #: ``robosquad.engine.kernels.complete_reading(readings, r, i, q)`` gives reading
    #: q's measured (distance, bearing), the same bits as sensed in full. None: every
    #: reading in full (``readings`` as above)
    reading_reach: Callable[..., Any] | None = None


def fused_offer(law: object) -> Fused | None:
    """The :class:`Fused` offer a law's own class states (``fused``, a :class:`Fused` or
    a method returning one, so that a law may import its compiled parts only when a
    run starts), or None. An inherited offer does not count (see :class:`Fused`)."""
    offer = vars(type(law)).get("fused")
    if callable(offer):
        offer = offer(law)
    return offer if isinstance(offer, Fused) else None


@dataclass(frozen=True)
class LawAssignment:
    """One control law and the robots (indices, ascending) it drives."""

    name: str
    controller: Controller
    robots: np.ndarray
