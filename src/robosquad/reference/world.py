"""Read a scenario into plain Python records for the reference tick.

This deliberately does not use ``robosquad.engine.team``: constants are taken
from the scenario model directly (degrees become radians here), so that a slip in
the engine's compiler shows up as a mismatch instead of being shared.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..scenario.events import max_latency
from ..scenario.model import (
    GoalPath,
    NgonObstacle,
    PositionSpeedPath,
    PositionTimePath,
    Scenario,
    SpeedTimePath,
)
from ..scenario.navigation import first_plan, goal_setups
from .geometry import regular_polygon

WALL_THICKNESS = 1.0  # walls are boxes of this thickness just outside the bounds


@dataclass
class RobotSpec:
    """Constants of one robot (SI units, radians)."""

    index: int
    id: int
    pose: tuple[float, float, float]
    radius: float
    diameter: float
    mass: float
    max_wheel: float
    max_accel: float
    turn_length: float
    k_c: float  # eq. 3.13: K_c = d_max m / (F_max dt)
    has_leaders: bool
    goal_on: bool
    follow_on: bool
    avoid_on: bool
    prediction_on: bool  # per robot, for its own follow edges (scenario: one global switch)
    communication_on: bool
    path_mode: str | None  # "speed-time", "position-time", "position-speed" or None
    segments: list[tuple[float, float, float]] = field(default_factory=list)
    segment_ends: list[float] = field(default_factory=list)  # speed-time: cumulative, s
    present: bool = True  # in the world (an event may take it out or bring it in)
    active: bool = True  # moves and sends (False once failed, or before it joins)


@dataclass
class EdgeSpec:
    """One follow record: ``follower`` keeps its slot (d2, gamma) in ``leader``'s frame."""

    follower: int  # robot index (scenario order)
    leader: int
    d2: float
    gamma: float  # radians
    weight: float
    #: a fallback link (controller.repair_after), not one of the follower's records
    fallback: bool = False


@dataclass
class Noise:
    """Standard deviations (from the variances) and uniform half-widths."""

    robot_distance_sd: float
    robot_angle_sd: float
    obstacle_distance_sd: float
    obstacle_angle_sd: float
    compass_sd: float
    odometry_distance_sd: float
    odometry_angle_sd: float
    orientation_error: float
    motion_error: float


@dataclass
class World:
    dt: float
    robots: list[RobotSpec]
    edges: list[EdgeSpec]
    polygons: list[list[tuple[float, float]]]
    noise: Noise
    # controller
    f_max: float
    r_ctrl: float
    prediction: bool
    communication: bool
    stationary: float
    blind: str  # "hold", "hold-world" or "dead-reckon" (4.3.2 B)
    blind_ticks: int  # dead-reckon: the most ticks a follower steers blind
    window: int  # sightings in the leader estimate (1: eqs. 3.21-3.22 as written)
    w_goal: float
    w_avoid: float
    avoid_max: float
    avoid_influence: float
    escape_force: float
    stagnation_ratio: float
    clear_angle: float
    goal_tolerance: float
    goal_settle: float
    # the group leader each robot's first follow records lead to (arrival rule)
    group_leader: list[int]
    # sensing
    robot_range: float
    occlusion: bool
    obstacle_range: float
    detect_robots: bool
    compass_directions: int  # 0: continuous
    repair: str = "none"  # controller.repair
    # fields of view, degrees centred on the heading (360: all round)
    robot_fov: float = 360.0
    obstacle_fov: float = 360.0
    # the radio (docs/model.md, "Radio")
    comm_range: float = math.inf  # m (inf: everywhere)
    comm_occlusion: bool = False
    latency: int = 0  # ticks
    loss: Any = 0.0  # communication.loss: a probability or a burst model
    fallback: str = "estimate"  # or "last"
    depth: int = 1  # messages kept per robot: the longest latency of the run + 1
    #: controller.repair_after in ticks; a follower unseen longer re-attaches (inf: never)
    repair_ticks: float = math.inf


def _group_leaders(sc: Scenario) -> list[int]:
    """Each robot's group leader, by walking its first follow records up (acyclic)."""
    index = {r.id: k for k, r in enumerate(sc.robots)}
    out = []
    for k in range(len(sc.robots)):
        j = k
        while sc.robots[j].follow:
            j = index[sc.robots[j].follow[0].robot]
        out.append(j)
    return out


def _polygons(sc: Scenario) -> list[list[tuple[float, float]]]:
    out: list[list[tuple[float, float]]] = []
    for ob in sc.world.obstacles:
        if isinstance(ob, NgonObstacle):
            g = ob.ngon
            out.append(
                regular_polygon(
                    float(g.center[0]), float(g.center[1]), g.radius, g.sides,
                    math.radians(g.rotation),
                )
            )
        else:
            out.append([(float(px), float(py)) for px, py in ob.polygon])
    if sc.world.walls and sc.world.bounds is not None:
        x0, y0, x1, y1 = sc.world.bounds
        t = WALL_THICKNESS
        for bx0, by0, bx1, by1 in (
            (x0 - t, y0 - t, x1 + t, y0),  # bottom
            (x0 - t, y1, x1 + t, y1 + t),  # top
            (x0 - t, y0, x0, y1),  # left
            (x1, y0, x1 + t, y1),  # right
        ):
            out.append([(bx0, by0), (bx1, by0), (bx1, by1), (bx0, by1)])
    return out


def read_world(sc: Scenario) -> World:
    ctrl = sc.controller
    dt = sc.simulation.dt
    index = {r.id: k for k, r in enumerate(sc.robots)}
    later = {ev.join.robot for ev in sc.events if ev.join is not None}
    robots: list[RobotSpec] = []
    edges: list[EdgeSpec] = []
    for k, r in enumerate(sc.robots):
        ph = sc.physics_of(r)
        sw = sc.switches_of(r)
        turn = ctrl.turn_length if ctrl.turn_length is not None else ph.diameter / 2
        spec = RobotSpec(
            index=k,
            id=r.id,
            pose=(float(r.pose[0]), float(r.pose[1]), math.radians(r.pose[2])),
            radius=ph.diameter / 2,
            diameter=ph.diameter,
            mass=ph.mass,
            max_wheel=ph.max_wheel_speed,
            max_accel=ph.max_wheel_acceleration,
            turn_length=turn,
            k_c=ctrl.controlled_radius * ph.mass / (ctrl.max_force * dt),  # eq. 3.13
            has_leaders=bool(r.follow),
            goal_on=sw.goal,
            follow_on=sw.follow,
            avoid_on=sw.avoid,
            prediction_on=ctrl.prediction,
            communication_on=sc.communication.enabled,
            path_mode=None if r.path is None else r.path.mode,
            present=r.id not in later,
            active=r.id not in later,
        )
        p = r.path
        if isinstance(p, SpeedTimePath):
            end = 0.0
            for s in p.segments:
                spec.segments.append((s.speed, math.radians(s.turn_rate), s.duration))
                end += s.duration
                spec.segment_ends.append(end)
        elif isinstance(p, PositionTimePath):
            spec.segments = [(float(s.to[0]), float(s.to[1]), s.time) for s in p.segments]
        elif isinstance(p, PositionSpeedPath):
            spec.segments = [(float(s.to[0]), float(s.to[1]), s.speed) for s in p.segments]
        elif isinstance(p, GoalPath):
            # the leader's own plan, as position-speed rows (scenario.navigation)
            spec.path_mode = "position-speed"
            setup = next(g for g in goal_setups(sc) if g.index == k)
            rows = setup.rows(first_plan(setup, r.pose, k), 0)
            spec.segments = [(float(a), float(b), float(c)) for a, b, c in rows]
        robots.append(spec)
        for f in r.follow:
            edges.append(
                EdgeSpec(k, index[f.robot], f.distance, math.radians(f.angle), f.weight)
            )
        # room for the most follow records a formation event gives this robot: an
        # edge that follows its own follower is dormant (never in sight)
        most = max([len(r.follow)] + [len(ev.formation.follow.get(r.id, ()))
                                      for ev in sc.events if ev.formation is not None])
        for _ in range(most - len(r.follow)):
            edges.append(EdgeSpec(k, k, 0.0, 0.0, 1.0))
        if ctrl.repair_after is not None:
            edges.extend(_fallbacks(sc, k, index) if ctrl.repair_links == "grand-leader"
                         else _group_links(sc, k, index))
    s = sc.sensing
    noise = Noise(
        robot_distance_sd=math.sqrt(s.robot.distance_variance),
        robot_angle_sd=math.sqrt(s.robot.angle_variance),
        obstacle_distance_sd=math.sqrt(s.obstacle.distance_variance),
        obstacle_angle_sd=math.sqrt(s.obstacle.angle_variance),
        compass_sd=math.sqrt(s.compass.variance),
        odometry_distance_sd=math.sqrt(s.odometry.distance_variance),
        odometry_angle_sd=math.sqrt(s.odometry.angle_variance),
        orientation_error=sc.communication.orientation_error,
        motion_error=sc.actuator.motion_error,
    )
    av = ctrl.avoid
    return World(
        dt=dt,
        robots=robots,
        edges=edges,
        polygons=_polygons(sc),
        noise=noise,
        f_max=ctrl.max_force,
        r_ctrl=ctrl.controlled_radius,
        prediction=ctrl.prediction,
        communication=sc.communication.enabled,
        stationary=ctrl.stationary_threshold,
        blind=ctrl.blind,
        blind_ticks=round(ctrl.blind_timeout / dt),
        window=ctrl.estimation.window,
        w_goal=ctrl.weights.goal,
        w_avoid=ctrl.weights.avoid,
        avoid_max=av.max_force,
        avoid_influence=av.influence,
        escape_force=av.escape_force,
        stagnation_ratio=av.stagnation_ratio,
        clear_angle=math.radians(av.clear_angle),
        goal_tolerance=ctrl.goal.tolerance,
        goal_settle=ctrl.goal.settle,
        group_leader=_group_leaders(sc),
        robot_range=s.robot.range,
        occlusion=s.robot.occlusion,
        obstacle_range=s.obstacle.range,
        detect_robots=s.obstacle.detect_robots,
        compass_directions=s.compass.directions or 0,
        repair=ctrl.repair,
        robot_fov=s.robot.field_of_view,
        obstacle_fov=s.obstacle.field_of_view,
        comm_range=math.inf if sc.communication.range is None else sc.communication.range,
        comm_occlusion=sc.communication.occlusion,
        latency=sc.communication.latency,
        loss=sc.communication.loss,
        fallback=sc.communication.fallback,
        depth=max_latency(sc) + 1,
        repair_ticks=(math.inf if ctrl.repair_after is None
                      else float(round(ctrl.repair_after / dt))),
    )


def _fallbacks(sc: Scenario, k: int, index: dict[int, int]) -> list[EdgeSpec]:
    """Robot k's fallback links: through each of its leaders that follows someone, to
    that leader's first leader, at the two slots added as points (the composition of
    the adopt repair); a grand-leader already led by k, or reached before, is left
    out."""
    r = sc.robots[k]
    leaders = [index[f.robot] for f in r.follow]
    out: list[EdgeSpec] = []
    for rec in r.follow:
        mid = sc.robots[index[rec.robot]]
        if not mid.follow:
            continue
        top = mid.follow[0]
        g = index[top.robot]
        if g in leaders or any(e.leader == g for e in out):
            continue
        a1, a2 = math.radians(rec.angle), math.radians(top.angle)
        px = rec.distance * math.cos(a1) + top.distance * math.cos(a2)
        py = rec.distance * math.sin(a1) + top.distance * math.sin(a2)
        out.append(EdgeSpec(k, g, math.hypot(px, py), math.atan2(py, px), rec.weight,
                            fallback=True))
    return out


def _composed_slots(sc: Scenario, index: dict[int, int]) -> list[tuple[int, float, float]]:
    """Per robot: its group leader and its slot about it, composed along first follow
    records from the group leader down (each record's offset added as a point)."""
    out: list[tuple[int, float, float] | None] = [None] * len(sc.robots)

    def slot(k: int, depth: int = 0) -> tuple[int, float, float]:
        got = out[k]
        if got is not None:
            return got
        r = sc.robots[k]
        if not r.follow or depth > len(sc.robots):
            res = (k, 0.0, 0.0)
        else:
            rec = r.follow[0]
            top, x, y = slot(index[rec.robot], depth + 1)
            a = math.radians(rec.angle)
            res = (top, x + rec.distance * math.cos(a), y + rec.distance * math.sin(a))
        out[k] = res
        return res

    return [slot(k) for k in range(len(sc.robots))]


def _group_links(sc: Scenario, k: int, index: dict[int, int]) -> list[EdgeSpec]:
    """Robot k's fallback links of ``repair_links: group``: to every other robot of its
    group that is not one of its leaders, whose slot is within the robot sensor's range
    of its own, at the slots' difference; nearest first (ties by index), at most 16."""
    r = sc.robots[k]
    if not r.follow:
        return []
    slots = _composed_slots(sc, index)
    leaders = {index[f.robot] for f in r.follow}
    top, x, y = slots[k]
    reach = sc.sensing.robot.range
    cands = []
    for t, (g, tx, ty) in enumerate(slots):
        if t == k or t in leaders or g != top:
            continue
        ox, oy = x - tx, y - ty
        d = math.hypot(ox, oy)
        if d <= reach:
            cands.append((d, t, math.atan2(oy, ox)))
    return [EdgeSpec(k, t, d, a, 1.0, fallback=True) for d, t, a in sorted(cands)[:16]]
