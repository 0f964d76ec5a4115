"""Compile a validated :class:`~robosquad.scenario.Scenario` into engine arrays.

Angles become radians here; per-robot overrides are resolved; the follow records
become a flat edge list (one edge per follower-leader pair) so that sensing and
the keep-formation behavior run over all edges at once.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields

import numpy as np

from ..scenario.events import joining_robots, max_latency
from ..scenario.formation import formation_slots
from ..scenario.graph import first_leaders, group_heads
from ..scenario.model import (
    PositionSpeedPath,
    PositionTimePath,
    Scenario,
    SpeedTimePath,
)
from ..scenario.noise import NOISE_FIELDS, levels_of, noise_value
from ..scenario.obstacles import obstacle_polygons
from .geometry import Polygons
from .goals import goal_rows
from .radio import channel_parameters

PATH_NONE, PATH_SPEED_TIME, PATH_POSITION_TIME, PATH_POSITION_SPEED = 0, 1, 2, 3


@dataclass(frozen=True)
class Team:
    """Everything that stays fixed during a run, as arrays indexed by robot or edge."""

    ids: np.ndarray  # (N,) robot ids, in scenario order
    dt: float
    radius: np.ndarray  # (N,) d / 2
    diameter: np.ndarray
    mass: np.ndarray
    max_wheel: np.ndarray
    max_accel: np.ndarray
    turn_length: np.ndarray  # l: lateral demand u_y -> turn rate u_y / l
    k_c: np.ndarray  # K_c of eq. 3.13 per robot
    # follow edges
    edge_follower: np.ndarray  # (E,)
    edge_leader: np.ndarray
    edge_d2: np.ndarray
    edge_gamma: np.ndarray
    edge_weight: np.ndarray
    has_leaders: np.ndarray  # (N,) bool
    slots: np.ndarray  # (N, 2) formation slots (scenario.formation.formation_slots)
    group_leader: np.ndarray  # (N,) index of the group leader the first follow records reach
    # goal paths, padded to S segments
    path_mode: np.ndarray  # (N,) int
    seg: np.ndarray  # (N, S, 3)
    seg_count: np.ndarray  # (N,)
    seg_end_time: np.ndarray  # (N, S) cumulative durations (speed-time), inf padding
    # world
    polygons: Polygons
    # controller scalars
    f_max: float
    r_ctrl: float
    stationary: float
    blind: str  # scenario.model.BLIND_RULES
    blind_timeout: float
    estimation_window: int
    w_goal: float
    w_avoid: float
    avoid_max: float
    avoid_influence: float
    escape_force: float
    stagnation_ratio: float
    clear_angle: float
    goal_tolerance: float
    goal_settle: float
    robot_range: float
    occlusion: bool
    obstacle_range: float
    detect_robots: bool
    compass_directions: int
    # initial state
    pose0: np.ndarray  # (N, 3)
    #: (N,) bool: absent until a ``join`` event (scenario.events)
    joins_later: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, bool))
    #: controller.repair: what a fail event does to the follow graph (engine.events)
    repair: str = "none"
    #: (E,) bool: a fallback link (:func:`fallback_links`), not a follow record; empty
    #: when the scenario has none (every edge is a follow record)
    edge_fallback: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, bool))
    #: controller.repair_after, s (None: fallback links are never used)
    repair_after: float | None = None
    #: sensing.robot / sensing.obstacle field_of_view, degrees
    robot_fov: float = 360.0
    obstacle_fov: float = 360.0
    #: the radio (docs/model.md, "Radio"): range (m, inf: everywhere), occlusion,
    #: latency (ticks), the channel's thresholds (engine.radio.channel_parameters) and
    #: the fallback rule (scenario.radio.FALLBACKS)
    comm_range: float = math.inf
    comm_occlusion: bool = False
    latency: int = 0
    channel: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fallback: str = "estimate"
    #: messages kept per robot: the longest latency of the run (events included) + 1
    message_depth: int = 1
    #: some radio setting is off the perfect radio, in the scenario or an event: the
    #: tick runs the radio stage (engine.comms)
    radio_used: bool = False

    @property
    def n(self) -> int:
        return len(self.ids)

    @property
    def n_edges(self) -> int:
        return len(self.edge_follower)

    @property
    def primary_edges(self) -> np.ndarray:
        """(E,) bool: the edges that are follow records (or dormant room for them)."""
        if len(self.edge_fallback) == 0:
            return np.ones(self.n_edges, dtype=bool)
        return ~self.edge_fallback


@dataclass
class NoiseLevels:
    """Noise parameters, one value per replica (standard deviations, half-widths)."""

    robot_distance_sd: np.ndarray
    robot_angle_sd: np.ndarray
    obstacle_distance_sd: np.ndarray
    obstacle_angle_sd: np.ndarray
    compass_sd: np.ndarray
    odometry_distance_sd: np.ndarray
    odometry_angle_sd: np.ndarray
    orientation_error: np.ndarray
    motion_error: np.ndarray

    @classmethod
    def from_scenario(cls, sc: Scenario, replicas: int = 1) -> NoiseLevels:
        vals = levels_of({path: noise_value(sc, path) for path in NOISE_FIELDS})
        return cls(**{k: np.full(replicas, v, dtype=float) for k, v in vals.items()})

    def replicas(self) -> int:
        return len(self.robot_distance_sd)

    def any(self, *names: str) -> bool:
        return any(bool(np.any(getattr(self, n) != 0)) for n in names)

    def copy(self) -> NoiseLevels:
        return NoiseLevels(**{f.name: getattr(self, f.name).copy() for f in fields(self)})


@dataclass
class Switches:
    """Per-robot switches that may change between steps (the viewer flips them live)."""

    goal: np.ndarray
    follow: np.ndarray
    avoid: np.ndarray
    prediction: np.ndarray
    communication: np.ndarray

    @classmethod
    def from_scenario(cls, sc: Scenario) -> Switches:
        sw = [sc.switches_of(r) for r in sc.robots]
        n = len(sc.robots)
        return cls(
            goal=np.array([s.goal for s in sw], dtype=bool),
            follow=np.array([s.follow for s in sw], dtype=bool),
            avoid=np.array([s.avoid for s in sw], dtype=bool),
            prediction=np.full(n, sc.controller.prediction, dtype=bool),
            communication=np.full(n, sc.communication.enabled, dtype=bool),
        )

    def copy(self) -> Switches:
        return Switches(
            self.goal.copy(),
            self.follow.copy(),
            self.avoid.copy(),
            self.prediction.copy(),
            self.communication.copy(),
        )


def _group_leaders(sc: Scenario) -> np.ndarray:
    """(N,) for each robot the group leader reached by following first follow records
    (the graph is acyclic, checked by the scenario layer)."""
    return group_heads(first_leaders(sc))


def compile_team(sc: Scenario) -> Team:
    robots = sc.robots
    n = len(robots)
    index = {r.id: k for k, r in enumerate(robots)}
    phys = [sc.physics_of(r) for r in robots]
    diameter = np.array([p.diameter for p in phys])
    mass = np.array([p.mass for p in phys])
    ctrl = sc.controller
    dt = sc.simulation.dt
    turn = np.array(
        [ctrl.turn_length if ctrl.turn_length is not None else p.diameter / 2 for p in phys]
    )
    ef, el, d2, gam, w, fb = [], [], [], [], [], []
    slots_of = _edge_slots(sc)
    links = fallback_links(sc) if ctrl.repair_after is not None else [[] for _ in robots]
    for k, r in enumerate(robots):
        for f in r.follow:
            ef.append(k)
            el.append(index[f.robot])
            d2.append(f.distance)
            gam.append(math.radians(f.angle))
            w.append(f.weight)
        for _ in range(slots_of[k] - len(r.follow)):
            # a dormant edge (leader = follower) that a formation event may fill
            ef.append(k)
            el.append(k)
            d2.append(0.0)
            gam.append(0.0)
            w.append(1.0)
        fb.extend([False] * slots_of[k])
        for lead, dist, ang, weight in links[k]:
            # last in the follower's group: the follow records keep their places
            ef.append(k)
            el.append(lead)
            d2.append(dist)
            gam.append(ang)
            w.append(weight)
            fb.append(True)
    # goal paths are planned here into position-speed rows (engine.goals)
    planned = goal_rows(sc)
    smax = max([len(r.path.segments) for r in robots if r.path is not None]
               + [len(v) for v in planned.values()] + [1])
    mode = np.zeros(n, dtype=np.int64)
    seg = np.zeros((n, smax, 3))
    count = np.zeros(n, dtype=np.int64)
    end_time = np.full((n, smax), np.inf)
    for k, r in enumerate(robots):
        p = r.path
        if p is None:
            continue
        count[k] = len(p.segments)
        if isinstance(p, SpeedTimePath):
            mode[k] = PATH_SPEED_TIME
            for j, st in enumerate(p.segments):
                seg[k, j] = (st.speed, math.radians(st.turn_rate), st.duration)
            end_time[k, : count[k]] = np.cumsum(seg[k, : count[k], 2])
        elif isinstance(p, PositionTimePath):
            mode[k] = PATH_POSITION_TIME
            for j, pt in enumerate(p.segments):
                seg[k, j] = (pt.to[0], pt.to[1], pt.time)
        elif isinstance(p, PositionSpeedPath):
            mode[k] = PATH_POSITION_SPEED
            for j, ps in enumerate(p.segments):
                seg[k, j] = (ps.to[0], ps.to[1], ps.speed)
        elif k in planned:
            mode[k] = PATH_POSITION_SPEED
            count[k] = len(planned[k])
            seg[k, : count[k]] = planned[k]
    pose0 = np.array([(r.pose[0], r.pose[1], math.radians(r.pose[2])) for r in robots])
    later = joining_robots(sc.events)
    polygons = Polygons(obstacle_polygons(sc))
    # queries reach at most: half a sight line, the obstacle range, a robot radius
    polygons.index(
        max(sc.sensing.robot.range / 2, sc.sensing.obstacle.range, float(diameter.max()) / 2)
    )
    av = ctrl.avoid
    com = sc.communication
    return Team(
        ids=np.array([r.id for r in robots], dtype=np.int64),
        dt=dt,
        radius=diameter / 2,
        diameter=diameter,
        mass=mass,
        max_wheel=np.array([p.max_wheel_speed for p in phys]),
        max_accel=np.array([p.max_wheel_acceleration for p in phys]),
        turn_length=turn,
        k_c=ctrl.controlled_radius * mass / (ctrl.max_force * dt),
        edge_follower=np.array(ef, dtype=np.int64),
        edge_leader=np.array(el, dtype=np.int64),
        edge_d2=np.array(d2, dtype=float),
        edge_gamma=np.array(gam, dtype=float),
        edge_weight=np.array(w, dtype=float),
        has_leaders=np.array([bool(r.follow) for r in robots]),
        slots=formation_slots(sc),
        group_leader=_group_leaders(sc),
        path_mode=mode,
        seg=seg,
        seg_count=count,
        seg_end_time=end_time,
        polygons=polygons,
        f_max=ctrl.max_force,
        r_ctrl=ctrl.controlled_radius,
        stationary=ctrl.stationary_threshold,
        blind=ctrl.blind,
        blind_timeout=ctrl.blind_timeout,
        estimation_window=ctrl.estimation.window,
        w_goal=ctrl.weights.goal,
        w_avoid=ctrl.weights.avoid,
        avoid_max=av.max_force,
        avoid_influence=av.influence,
        escape_force=av.escape_force,
        stagnation_ratio=av.stagnation_ratio,
        clear_angle=math.radians(av.clear_angle),
        goal_tolerance=ctrl.goal.tolerance,
        goal_settle=ctrl.goal.settle,
        robot_range=sc.sensing.robot.range,
        occlusion=sc.sensing.robot.occlusion,
        obstacle_range=sc.sensing.obstacle.range,
        detect_robots=sc.sensing.obstacle.detect_robots,
        compass_directions=sc.sensing.compass.directions or 0,
        pose0=pose0,
        joins_later=np.array([r.id in later for r in robots], dtype=bool),
        repair=ctrl.repair,
        edge_fallback=np.array(fb, dtype=bool),
        repair_after=ctrl.repair_after,
        robot_fov=sc.sensing.robot.field_of_view,
        obstacle_fov=sc.sensing.obstacle.field_of_view,
        comm_range=math.inf if com.range is None else com.range,
        comm_occlusion=com.occlusion,
        latency=com.latency,
        channel=channel_parameters(com.loss),
        fallback=com.fallback,
        message_depth=max_latency(sc) + 1,
        radio_used=radio_used(sc),
    )


def radio_used(sc: Scenario) -> bool:
    """The scenario's radio is not the perfect one (docs/model.md, "Radio"), or one of
    its events changes a radio setting."""
    com = sc.communication
    if (com.range is not None or com.occlusion or com.latency or com.fallback != "estimate"
            or com.loss != 0.0):
        return True
    return any(ev.communication is not None and ev.communication.radio()
               for ev in sc.events)


def fallback_links(sc: Scenario) -> list[list[tuple[int, float, float, float]]]:
    """Per robot, its fallback links as (leader index, d2, gamma in radians, weight).

    For each follow record (leader L, slot s_f in L's frame, weight W) whose leader
    follows someone itself, the link goes to L's first leader G at the slot
    s_f + s_L, L's own slot in G's frame added as a Cartesian point (d2 cos gamma,
    d2 sin gamma) of eq. 3.5: the composition the ``adopt`` repair uses (docs/model.md,
    "Events and repair"), exact when the column marches straight. G is skipped when
    it is already among the robot's leaders or reached by an earlier record. The
    links point to ancestors only, so following them keeps the graph acyclic.
    """
    index = {r.id: k for k, r in enumerate(sc.robots)}
    out: list[list[tuple[int, float, float, float]]] = []
    for r in sc.robots:
        mine = {index[f.robot] for f in r.follow}
        taken: set[int] = set()
        links: list[tuple[int, float, float, float]] = []
        for f in r.follow:
            lead = sc.robots[index[f.robot]]
            if not lead.follow:
                continue
            up = lead.follow[0]
            g = index[up.robot]
            if g in mine or g in taken:
                continue
            taken.add(g)
            x = f.distance * math.cos(math.radians(f.angle)) + up.distance * math.cos(
                math.radians(up.angle))
            y = f.distance * math.sin(math.radians(f.angle)) + up.distance * math.sin(
                math.radians(up.angle))
            links.append((g, math.hypot(x, y), math.atan2(y, x), f.weight))
        out.append(links)
    return out


def _edge_slots(sc: Scenario) -> list[int]:
    """Follow edges per robot: its records, or more when a ``formation`` event gives
    it more (the edge arrays keep one size for the whole run)."""
    index = {r.id: k for k, r in enumerate(sc.robots)}
    out = [len(r.follow) for r in sc.robots]
    for ev in sc.events:
        if ev.formation is not None:
            for rid, recs in ev.formation.follow.items():
                k = index[rid]
                out[k] = max(out[k], len(recs))
    return out
