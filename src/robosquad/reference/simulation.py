"""The reference tick: one replica, one robot / edge / obstacle at a time.

The order of work inside :meth:`ReferenceSimulation.step` is the engine's:

1. sense from the pose at the start of the tick: compass, leaders (range and
   occlusion, then noise), obstacles (polygons and other robots, then noise);
2. leader heading and speed (communicated or estimated), keep formation per
   edge, weighted mean per follower, goal, avoid, local-minimum escape, sum;
3. wheel speeds, arc integration, odometry of the tick;
4. contacts of the new poses, counted.

Random numbers are counter-based (:mod:`robosquad.reference.rng`, a plain-Python
Philox4x32-10 written apart from the engine's compiled one): every value is a
pure function of (seed, tick, source, sub-draw, index, second index), where the
tick is the step count at the start of the tick and the indices are scenario
robot order, follow-edge order and obstacle key. So the order in which this
file visits robots, edges and readings does not matter; only the address of each
draw does. A source is drawn only when its noise level is non-zero, and
``ReferenceSimulation.draws`` counts the values drawn per source.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..scenario import Scenario, load_scenario
from ..scenario.events import event_tick
from ..scenario.model import SWITCH_NAMES, GoalPath
from ..scenario.navigation import (
    PlanningError,
    blocks,
    first_plan,
    follower_lag,
    frame_roots,
    goal_setups,
    narrowing_events,
    turn_error,
)
from ..scenario.noise import NOISE, check_noise
from . import rng as philox
from .baselines import (
    BASELINE_LAWS,
    SLOT_LAWS,
    BaselineSetup,
    NeighborReading,
    leader_by_radio,
    neighbor_referenced,
    reckon,
    slot_rule,
)
from .events import apply_event
from .geometry import (
    arctan2,
    bearing,
    chord_factor,
    hypot,
    norm,
    polygon_blocks,
    polygon_nearest,
    segment_nearest,
    world_to_robot,
    wrap_angle,
)
from .radio import Channel, in_view
from .state import EdgeState, RobotState
from .world import World, read_world


@dataclass
class Reading:
    """One obstacle-sensor reading of robot ``robot``: nearest point of obstacle ``key``."""

    robot: int
    key: int  # polygon k -> k, robot j -> K + j
    distance: float
    bearing: float
    inside: bool = False  # the robot's centre lies inside this polygon


@dataclass
class TickInfo:
    """What one reference tick computed (for the tests and for debugging)."""

    in_range: list[bool]
    visible: list[bool]
    blocked_by_polygon: list[bool]
    blocked_by_robot: list[bool]
    sees_leader: list[bool]
    leader_beta: list[float]  # per edge: beta used (communicated or estimated)
    leader_speed: list[float]  # per edge: v_l used
    total_force: list[tuple[float, float]]
    escape_side: list[float]
    readings: list[Reading]
    collisions_robot: int
    collisions_obstacle: int
    contacts: int
    #: per edge: ticks since the message used was sent (NaN: none used)
    message_age: list[float] = field(default_factory=list)


@dataclass
class ReferenceRecord:
    """A reference run, leading axis steps + 1 (row 0 is the initial state)."""

    pose: np.ndarray  # (T+1, N, 3)
    velocity: np.ndarray  # (T+1, N, 2)
    wheels: np.ndarray  # (T+1, N, 2)
    total_force: np.ndarray  # (T+1, N, 2), row 0 zero
    sees_leader: np.ndarray  # (T+1, N)
    visible: np.ndarray  # (T+1, E), row 0 False
    blocked_by_polygon: np.ndarray  # (T+1, E)
    blocked_by_robot: np.ndarray  # (T+1, E)
    escape_side: np.ndarray  # (T+1, N)
    collisions_robot: np.ndarray  # (T+1,)
    collisions_obstacle: np.ndarray
    contacts: np.ndarray
    readings: np.ndarray  # (T+1,) obstacle-sensor readings taken during each tick
    inside_readings: np.ndarray  # (T+1,) of those, readings from inside a polygon
    polygon_readings: np.ndarray  # (T+1,) of those, readings of polygons (not robots)
    infos: list[TickInfo] = field(default_factory=list)


class ReferenceSimulation:
    """Plain per-robot implementation of one engine replica.

    ``scenario`` is anything :func:`robosquad.scenario.load_scenario` accepts;
    noise levels come from the scenario (apply per-replica overrides to the
    scenario first, e.g. with :func:`robosquad.with_overrides`).
    """

    def __init__(self, scenario: Scenario | Mapping[str, Any] | str, seed: int | None = None):
        self.scenario = load_scenario(scenario)
        self.world: World = read_world(self.scenario)
        self.laws = BaselineSetup.of(self.scenario)
        unknown = sorted(set(self.laws.law) - {"neighbor-following", *BASELINE_LAWS})
        if unknown:
            raise ValueError(f"the reference implements neighbor-following and the baselines "
                             f"{list(BASELINE_LAWS)}, not {unknown}")
        self.seed = self.scenario.simulation.seed if seed is None else int(seed)
        goals = any(isinstance(r.path, GoalPath) for r in self.scenario.robots)
        # the scenario's events, then a narrowing group's formation events
        self._events = [*self.scenario.events,
                        *(narrowing_events(self.scenario) if goals else [])]
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        w = self.world
        self.robots = [RobotState(*r.pose) for r in w.robots]
        for st in self.robots:
            st.reckoned = (st.x, st.y, st.theta)
        self.edges = [EdgeState() for _ in w.edges]
        self.key = philox.key_of(self.seed)  # Philox key of the seed
        self.draws: dict[str, int] = dict.fromkeys(philox.SOURCES, 0)  # values drawn
        self.step_count = 0
        self.sent: dict[int, list[tuple[float, float, bool]]] = {}  # tick -> messages
        self.contact_set = self._contacts()
        evs = self._events  # the scenario's and a narrowing group's (engine.navigation)
        self._scheduled = [evs[k] for k in sorted(range(len(evs)), key=lambda k: evs[k].at)]
        self._next_event = 0
        self.initial_contacts = len(self.contact_set[0]) + len(self.contact_set[1])
        self._reset_navigation()

    def _reset_navigation(self) -> None:
        """Goal leaders start on their first plans, at full speed, knowing what the
        scenario says they know (scenario.navigation; the engine: engine.navigation)."""
        self.nav = []
        for setup in goal_setups(self.scenario):
            p = first_plan(setup, self.scenario.robots[setup.index].pose, setup.index)
            self.world.robots[setup.index].segments = [tuple(map(float, row))
                                                       for row in setup.rows(p, 0)]
            # the group's formation frame (path.frame: group): heading, reversed
            self.nav.append({"setup": setup, "plan": p, "level": 0, "wait": -math.inf,
                             "known": setup.known0,
                             "frame": (math.radians(float(
                                 self.scenario.robots[setup.index].pose[2])), False)})
        self.frame_root = frame_roots(self.scenario)

    def _navigate(self, bx, by, beta, visible) -> None:
        """Between ticks: a goal leader replans when an obstacle it just saw cuts the rest
        of its plan, and slows down or speeds up by what its followers report."""
        w = self.world
        now = self.step_count * w.dt
        desired = np.zeros((len(w.edges), 2))
        for k, e in enumerate(w.edges):
            c = math.cos(beta[k] + e.gamma)
            s = math.sin(beta[k] + e.gamma)
            desired[k] = (e.d2 * c + bx[k], e.d2 * s + by[k])  # P of eqs. 3.7-3.8
        follower_of = np.array([e.follower for e in w.edges], dtype=np.int64)
        # what a follower reports is about its follow records, not its fallback links
        seen_edges = np.array([v and not e.fallback for v, e in zip(visible, w.edges,
                                                                   strict=True)], dtype=bool)
        for nv in self.nav:
            setup = nv["setup"]
            i = setup.index
            st = self.robots[i]
            spec = w.robots[i]
            p = nv["plan"]
            if st.seg_index >= len(p.points):
                continue  # the last goal is reached
            group = setup.members
            # the footprint is placed in the group's frame where it has one
            phi, flip = nv["frame"] if setup.group_frame else (st.theta, False)
            first = None  # a replan's first waypoint
            seen = setup.newly_seen(nv["known"], [self.robots[j].x for j in group],
                                    [self.robots[j].y for j in group])
            if seen:
                nv["known"] = nv["known"] | seen
                rest = p.points[st.seg_index:]
                if setup.replan and blocks(rest, (st.x, st.y), setup.region(seen)):
                    try:
                        new = setup.route((st.x, st.y), p.goal_of[st.seg_index], nv["known"],
                                          phi)
                    except PlanningError:  # no way round: keep the plan, as the engine
                        new = None
                    if new is not None:
                        p = new
                        nv["plan"] = p
                        st.seg_index = 0
                        st.seg_start = now
                        first = p.points[0]
            # it would circle that waypoint
            if setup.passed(st.x, st.y, p, st.seg_index, nv["known"]):
                st.seg_index += 1
                st.seg_start = now
            lags = follower_lag(desired, seen_edges, follower_of, setup.followers)
            turn = turn_error(st.x, st.y, st.theta, p.points[st.seg_index])
            if setup.group_frame:
                phi, flip = setup.frame_next(phi, flip, st.theta, st.v, w.dt, first,
                                             (st.x, st.y), p.points[st.seg_index],
                                             setup.asked_speed(p, st.seg_index, nv["level"]),
                                             turn)
                nv["frame"] = (phi, flip)
            swinging = setup.group_frame and setup.frame_swinging(phi, flip, st.theta)
            level = setup.pace(nv["level"], lags, turn, now - nv["wait"], (st.x, st.y, phi),
                               nv["known"], swinging)
            if level == 2 and nv["level"] != 2:
                nv["wait"] = now
            nv["level"] = level
            spec.segments = [tuple(map(float, row)) for row in setup.rows(p, nv["level"])]

    @property
    def n(self) -> int:
        return len(self.world.robots)

    def pose(self) -> np.ndarray:
        return np.array([(r.x, r.y, r.theta) for r in self.robots], dtype=float)

    # ------------------------------------------------------------------ live changes
    SWITCHES = SWITCH_NAMES

    def set_switch(self, name: str, on: bool, robots=None) -> None:
        """Turn a behavior on or off for the given robot ids (all when None), as
        :meth:`robosquad.Simulation.set_switch` does between steps."""
        if name not in self.SWITCHES:
            raise KeyError(f"unknown switch {name!r}; expected one of {self.SWITCHES}")
        wanted = None if robots is None else set(robots)
        for spec in self.world.robots:
            if wanted is None or spec.id in wanted:
                setattr(spec, f"{name}_on", bool(on))

    def set_noise(self, levels) -> None:
        """Change noise levels between steps, by scenario field and in its units, as
        :meth:`robosquad.Simulation.set_noise` does (variances become deviations here)."""
        for path, v in levels.items():
            f = next((f for f in NOISE if f.path == path), None)
            if f is None:
                raise KeyError(f"unknown noise field {path!r}")
            value = check_noise(path, v)
            self.set_noise_levels(**{f.level: math.sqrt(value) if f.variance else value})

    def set_noise_levels(self, **levels: float) -> None:
        """Change noise levels by the engine's ``NoiseLevels`` names and quantities
        (standard deviations, half-widths), as ``Engine.set_noise`` takes them."""
        for k, v in levels.items():
            if not hasattr(self.world.noise, k):
                raise KeyError(f"unknown noise level {k!r}")
            setattr(self.world.noise, k, float(v))

    # ------------------------------------------------------------------ noise
    def _normals(self, source: str, sub: int, index: int, index2: int = 0, used: int = 2):
        """Two standard normals at this tick's address (source, sub, index, index2);
        ``used`` of them are counted as drawn."""
        self.draws[source] += used
        return philox.normal_pair(self.key, self.step_count, philox.SOURCES[source], sub,
                                  index, index2)

    def _uniforms(self, source: str, sub: int, index: int, index2: int = 0, used: int = 2):
        """Two uniforms on [-1, 1) (as 2 U[0, 1) - 1) at this tick's address."""
        self.draws[source] += used
        return philox.uniform_pair(self.key, self.step_count, philox.SOURCES[source], sub,
                                   index, index2)

    # ------------------------------------------------------------------ sensing
    def _compass(self) -> list[float]:
        """Measured headings: Gaussian error, then quantization to n directions."""
        w = self.world
        nz = w.noise
        out = []
        noisy = [r.theta for r in self.robots]
        if nz.compass_sd != 0:
            for i in range(self.n):
                z, _ = self._normals("compass", 0, i, used=1)
                noisy[i] = noisy[i] + nz.compass_sd * z
        for i in range(self.n):
            h = noisy[i]
            if w.compass_directions:
                quantum = 2.0 * math.pi / w.compass_directions
                h = round(h / quantum) * quantum  # half-way cases to even, like numpy
            out.append(wrap_angle(h))
        return out

    def _sight_blocked(self, f: int, leader: int) -> tuple[bool, bool]:
        """(by a polygon, by another robot's body) for the sight line follower -> leader."""
        w = self.world
        rs = self.robots
        px, py = rs[f].x, rs[f].y
        qx, qy = rs[leader].x, rs[leader].y
        by_polygon = False
        for poly in w.polygons:
            if polygon_blocks(px, py, qx, qy, poly):
                by_polygon = True
                break
        by_robot = False
        for k in range(self.n):
            if k == f or k == leader or not w.robots[k].present:
                continue
            d2, _, _ = segment_nearest(rs[k].x, rs[k].y, px, py, qx, qy)
            if d2 < w.robots[k].radius * w.robots[k].radius:
                by_robot = True
                break
        return by_polygon, by_robot

    def _sense_leaders(self):
        """Per edge: measured (d1, alpha) and visibility (thesis 4.3.1, 4.3.2 B)."""
        w = self.world
        rs = self.robots
        d1s, alphas, in_range, visible, by_poly, by_robot = [], [], [], [], [], []
        for e in w.edges:
            fol, lead = rs[e.follower], rs[e.leader]
            bx, by = world_to_robot(lead.x - fol.x, lead.y - fol.y, fol.theta)
            d1 = norm(bx, by)  # d1 of eqs. 3.3-3.4
            alpha = bearing(bx, by)  # alpha of eqs. 3.3-3.4
            # a dormant edge (follows its own follower) or an absent leader: never seen
            near = (d1 <= w.robot_range and e.leader != e.follower
                    and w.robots[e.leader].present and in_view(alpha, w.robot_fov))
            bp = br = False
            if near and w.occlusion:
                bp, br = self._sight_blocked(e.follower, e.leader)
            d1s.append(d1)
            alphas.append(alpha)
            in_range.append(near)
            visible.append(near and not (bp or br))
            by_poly.append(bp)
            by_robot.append(br)
        nz = w.noise
        if nz.robot_distance_sd != 0 or nz.robot_angle_sd != 0:
            for k in range(len(w.edges)):
                zd, za = self._normals("robot_sensor", 0, k)
                d1s[k] = max(d1s[k] + nz.robot_distance_sd * zd, 0.0)
                alphas[k] = alphas[k] + nz.robot_angle_sd * za
        return d1s, alphas, in_range, visible, by_poly, by_robot

    def _sense_neighbors(self, heading: list[float]) -> list[list[NeighborReading]]:
        """Per robot, every other robot within the robot sensor's range and (with
        occlusion on) in line of sight, ascending: measured distance and bearing
        (robot-sensor noise at sub-draw 1, address (i, j)), and by radio j's heading
        relative to i's (orientation error at (communication, 1, i, j)) and speed."""
        w = self.world
        rs = self.robots
        nz = w.noise
        out = []
        for i in range(self.n):
            me = rs[i]
            mine = []
            for j in range(self.n):
                if j == i or not w.robots[j].present:
                    continue
                dx, dy = rs[j].x - me.x, rs[j].y - me.y
                if dx * dx + dy * dy > w.robot_range * w.robot_range:
                    continue
                if w.occlusion and any(self._sight_blocked(i, j)):
                    continue
                bx, by = world_to_robot(dx, dy, me.theta)
                d, b = norm(bx, by), bearing(bx, by)
                if not in_view(b, w.robot_fov):
                    continue
                if nz.robot_distance_sd != 0 or nz.robot_angle_sd != 0:
                    zd, za = self._normals("robot_sensor", 1, i, j)
                    d = max(d + nz.robot_distance_sd * zd, 0.0)
                    b = b + nz.robot_angle_sd * za
                h = v = None
                if w.robots[i].communication_on and not w.robots[j].active:
                    h = v = math.nan  # j's radio is silent
                elif w.robots[i].communication_on:
                    h = heading[j] - heading[i]
                    if nz.orientation_error != 0:
                        u, _ = self._uniforms("communication", 1, i, j, used=1)
                        h = h + nz.orientation_error * u
                    h, v = wrap_angle(h), rs[j].v
                mine.append(NeighborReading(j, d, b, h, v))
            out.append(mine)
        return out

    def _sense_obstacles(self) -> list[Reading]:
        """Nearest point of every polygon and (optionally) every other robot in range."""
        w = self.world
        rs = self.robots
        K = len(w.polygons)
        rng = w.obstacle_range
        readings: list[tuple[Reading, float, float]] = []  # with the world vector to the point
        for i in range(self.n):
            me = rs[i]
            for k, poly in enumerate(w.polygons):
                dist, qx, qy, inside = polygon_nearest(me.x, me.y, poly)
                if inside:
                    # inside an obstacle: distance 0, and the obstacle is taken to lie on
                    # the far side of the nearest exit (repulsion then pushes out)
                    dist = 0.0
                    vx, vy = -(qx - me.x), -(qy - me.y)
                else:
                    vx, vy = qx - me.x, qy - me.y
                if dist <= rng:
                    readings.append((Reading(i, k, dist, 0.0, inside), vx, vy))
            if w.detect_robots:
                for j in range(self.n):
                    if j == i or not w.robots[j].present:
                        continue
                    vx, vy = rs[j].x - me.x, rs[j].y - me.y
                    # nearest point of robot j's disc; 0 once our centre is inside it
                    # (as for polygons), with or without noise
                    surface = max(norm(vx, vy) - w.robots[j].radius, 0.0)
                    if surface <= rng:
                        readings.append((Reading(i, K + j, surface, 0.0), vx, vy))
        # polygon keys come before robot keys for each robot already
        out = []
        for rd, vx, vy in readings:
            fx, fy = world_to_robot(vx, vy, rs[rd.robot].theta)
            rd.bearing = bearing(fx, fy)
            # outside the field of view: unseen, unless touching (distance 0)
            if rd.inside or rd.distance == 0.0 or in_view(rd.bearing, w.obstacle_fov):
                out.append(rd)
        nz = w.noise
        if nz.obstacle_distance_sd != 0 or nz.obstacle_angle_sd != 0:
            for rd in out:
                zd, za = self._normals("obstacle_sensor", 0, rd.robot, rd.key)
                rd.distance = max(rd.distance + nz.obstacle_distance_sd * zd, 0.0)
                rd.bearing = rd.bearing + nz.obstacle_angle_sd * za
        return out

    # ------------------------------------------------------------------ behaviors
    def _message(self, j: int, heading: list[float]) -> tuple[float, float, bool]:
        """What robot j sends: its compass heading and speed, and whether it works. With
        ``path.frame: group`` (docs/model.md, "The group's frame") the heading is its
        group's formation frame, relayed from the group leader g (g's compass turned by
        the frame less g's heading) and the speed g's along that frame."""
        w = self.world
        g = j if self.frame_root is None else int(self.frame_root[j])
        if self.frame_root is None or not w.robots[g].active:
            return heading[j], self.robots[j].v, w.robots[j].active
        turn = 0.0
        for nv in self.nav:
            if nv["setup"].index == g and nv["setup"].group_frame:
                turn = math.remainder(nv["frame"][0] - self.robots[g].theta, math.tau)
        return (heading[g] + turn, self.robots[g].v * math.cos(turn),
                w.robots[j].active)

    def _communicated(self, heading: list[float]) -> tuple[list[float], list[float]]:
        """beta and the leader's speed by radio, per edge whose follower communicates
        (the others: unused, 0 and NaN); NaN for both where the follower must estimate.

        Every working robot sends its compass heading and speed each tick; the follower
        hears, ``latency`` ticks later, the message its leader sent then, if the leader
        is in the world, within ``communication.range`` (and in line of sight with
        ``communication.occlusion``) now, and the link's channel does not lose it. beta
        is the message's heading less the follower's own compass now (plus the uniform
        orientation error). With no fresh message, ``fallback: last`` uses the last one
        heard, however old; ``estimate`` (and ``last`` before any) estimates."""
        w = self.world
        t = self.step_count
        self.sent[t] = [self._message(j, heading) for j in range(self.n)]
        self.sent.pop(t - w.depth, None)  # older than the longest latency: never read
        channel = Channel.of(w.loss)
        betas, speeds, ages = [], [], []
        for k, e in enumerate(w.edges):
            mem = self.edges[k]
            # the link's channel runs every tick, heard or not
            before = mem.channel_bad
            mem.channel_bad, lost = channel.step(before, self.key, t, k)
            if before or channel.to_bad > 0.0:
                self.draws["communication"] += 2
            if not w.robots[e.follower].communication_on:
                betas.append(0.0)
                speeds.append(math.nan)
                ages.append(math.nan)
                continue
            sent = t - w.latency
            msg = self.sent.get(sent) if sent >= 0 else None
            heard = (msg is not None and msg[e.leader][2] and e.leader != e.follower
                     and w.robots[e.leader].present and not lost)
            if heard and not math.isinf(w.comm_range):
                fol, lead = self.robots[e.follower], self.robots[e.leader]
                heard = hypot(lead.x - fol.x, lead.y - fol.y) <= w.comm_range
            if heard and w.comm_occlusion:
                heard = not any(self._sight_blocked(e.follower, e.leader))
            if heard:
                h, v = msg[e.leader][0], msg[e.leader][1]
                mem.last_message = (h, v, sent)
            elif w.fallback == "last" and mem.last_message is not None:
                h, v, sent = mem.last_message
            else:
                betas.append(math.nan)  # no message: the follower must estimate
                speeds.append(math.nan)
                ages.append(math.nan)
                continue
            beta = h - heading[e.follower]
            if w.noise.orientation_error != 0:
                u, _ = self._uniforms("communication", 0, k, used=1)
                beta = beta + w.noise.orientation_error * u
            betas.append(wrap_angle(beta))
            speeds.append(v)
            ages.append(float(t - sent))
        self._message_age = ages
        return betas, speeds

    def _estimated(self, bx: list[float], by: list[float], visible: list[bool]):
        """Leader heading and speed from consecutive measurements (eqs. 3.16-3.22)."""
        w = self.world
        if w.window > 1:
            return self._estimated_window(bx, by, visible)
        betas, speeds = [], []
        for k, e in enumerate(w.edges):
            mem = self.edges[k]
            a, b, th = self.robots[e.follower].odometry  # follower's own motion (3.16)
            c, s = math.cos(th), math.sin(th)
            x1, y1 = mem.prev_meas  # A, in the previous frame {1}
            # A' = Rot(-theta) Trans(-a, -b) A (3.16, with 3.17-3.18 multiplied out):
            x1p = x1 * c + y1 * s - (a * c + b * s)  # eq. 3.19
            y1p = -x1 * s + y1 * c + (a * s - b * c)  # eq. 3.20
            dx, dy = bx[k] - x1p, by[k] - y1p
            moved = norm(dx, dy)
            if visible[k] and mem.prev_valid and moved > w.stationary:
                betas.append(arctan2(dy, dx))  # eq. 3.21 (atan2, not arctan)
                speeds.append(moved / w.dt)  # eq. 3.22 with the erratum fixed: / dt
            else:
                # standing still (or no previous fix): the leader's world heading is
                # unchanged, so beta turns by the follower's own rotation
                betas.append(wrap_angle(mem.beta_memory - th))
                speeds.append(0.0)
        return betas, speeds

    def _estimated_window(self, bx: list[float], by: list[float], visible: list[bool]):
        """The thesis' "two or more" measurements: a least-squares line through the
        last sightings of each leader, each moved into the current frame by the
        follower's odometry (eqs. 3.19-3.20); its slope is the leader's velocity."""
        w = self.world
        betas, speeds = [], []
        for k, e in enumerate(w.edges):
            mem = self.edges[k]
            a, b, th = self.robots[e.follower].odometry
            c, s = math.cos(th), math.sin(th)
            points = [(x * c + y * s - (a * c + b * s), -x * s + y * c + (a * s - b * c), t)
                      for x, y, t in mem.history]
            if visible[k]:
                points.append((bx[k], by[k], self.step_count))
            points = points[-w.window:]
            mem.history = points  # for the next tick (kept when the leader is hidden)
            fallback = (wrap_angle(mem.beta_memory - th), 0.0)
            if not visible[k] or len(points) < 2:
                betas.append(fallback[0])
                speeds.append(fallback[1])
                continue
            n = len(points)
            st = sx = sy = 0.0
            for x, y, t in points:
                st += t
                sx += x
                sy += y
            mt, mx, my = st / n, sx / n, sy / n
            stt = stx = sty = 0.0
            for x, y, t in points:
                stt += (t - mt) * (t - mt)
                stx += (t - mt) * (x - mx)
                sty += (t - mt) * (y - my)
            vx, vy = stx / stt, sty / stt  # displacement per tick, current frame
            step = norm(vx, vy)
            if step > w.stationary:
                betas.append(arctan2(vy, vx))
                speeds.append(step / w.dt)
            else:
                betas.append(fallback[0])
                speeds.append(fallback[1])
        return betas, speeds

    def _formation_point_force(self, bx, by, beta, v_lead, e, follower):
        """Force toward the desired point (3.7-3.11) with d_c = K_c v_l (3.12-3.15)."""
        w = self.world
        d_c = follower.k_c * v_lead if follower.prediction_on else 0.0  # eq. 3.12
        # cos(beta + gamma), sin(beta + gamma) by the angle-sum rule (as the engine)
        cb, sb = math.cos(beta), math.sin(beta)
        cg, sg = math.cos(e.gamma), math.sin(e.gamma)
        cbg = cb * cg - sb * sg
        sbg = sb * cg + cb * sg
        px = e.d2 * cbg + bx + d_c * cb  # 3.7 / 3.14
        py = e.d2 * sbg + by + d_c * sb  # 3.8 / 3.15
        d3 = norm(px, py)  # eq. 3.9
        self._last_d3 = d3
        # eq. 3.11 along psi = atan2(py, px) (3.10): F_max d3 / r inside r, F_max outside
        scale = w.f_max / max(d3, w.r_ctrl)
        return px * scale, py * scale

    def _dead_reckon(self, k, e, visible, bx, by, beta, v_lead):
        """Where the hidden leader of edge k should be (4.3: the robot's "small memory
        system"): its last position moved into the current frame by the follower's
        odometry (3.19-3.20), then on for one tick along its heading at its speed
        (today's by radio, else the last known, turned by the follower's rotation)."""
        w = self.world
        mem = self.edges[k]
        if visible:
            mem.reckoned = (bx, by, beta, v_lead)
            return None
        if mem.reckoned is None:
            return None
        x, y, b0, v0 = mem.reckoned
        a, b, th = self.robots[e.follower].odometry
        c, s = math.cos(th), math.sin(th)
        qx, qy = x * c + y * s - (a * c + b * s), -x * s + y * c + (a * s - b * c)
        if w.robots[e.follower].communication_on and not math.isnan(self._beta_c[k]):
            bd, vd = beta, v_lead
        else:
            bd, vd = wrap_angle(b0 - th), v0
        mem.reckoned = (qx + vd * w.dt * math.cos(bd), qy + vd * w.dt * math.sin(bd), bd, vd)
        return self._formation_point_force(mem.reckoned[0], mem.reckoned[1], bd, vd, e,
                                           w.robots[e.follower])

    def _baseline_force(self, i, law, neighbors, d1, alpha, visible, beta_c, v_c):
        """A baseline's formation force of robot i and whether it saw whom it tracks:
        its desired displacement P through the force map (3.11), else (blind, 4.3.2 B)
        the held force."""
        w = self.world
        spec = w.robots[i]
        if law == "neighbor-referenced":
            first = [k for k, e in enumerate(w.edges) if e.follower == i][:1]
            if not first or not visible[first[0]]:
                return self.robots[i].held_force, False
            k = first[0]
            e = w.edges[k]
            beta = beta_c[k] if spec.communication_on else None
            p = neighbor_referenced(d1[k], alpha[k], beta, e.d2, e.gamma)
            ff = self.laws.params.get(law, {}).get("feed_forward", False)
            if ff and spec.prediction_on and beta is not None and not math.isnan(v_c[k]):
                # the neighbour's reported velocity, K_c v (cos beta, sin beta)
                p = (p[0] + spec.k_c * v_c[k] * math.cos(beta),
                     p[1] + spec.k_c * v_c[k] * math.sin(beta))
        else:
            p, seen = slot_rule(self.laws, law, i, neighbors[i], spec.k_c, spec.prediction_on)
            if not seen and law == "leader-referenced" and spec.communication_on \
                    and self.laws.params.get(law, {}).get("radio_position", True) \
                    and self.laws.group[i] != i:
                lead = self.robots[self.laws.group[i]]
                p = leader_by_radio(self.laws, i, self.robots[i].reckoned, lead.reckoned,
                                    lead.v, spec.k_c, spec.prediction_on)
                seen = True
            if not seen:
                return self.robots[i].held_force, False
        scale = w.f_max / max(hypot(p[0], p[1]), w.r_ctrl)  # eq. 3.11
        return (p[0] * scale, p[1] * scale), True

    def _blind(self, i, heading, reckoned_force):
        """The formation force of a follower that sees none of its leaders (4.3.2 B)."""
        w = self.world
        st = self.robots[i]
        if w.blind == "hold":  # the last force, as the body frame had it
            return st.held_force
        if w.blind == "hold-world":  # the same force, fixed in the compass frame
            turn = st.held_heading - heading
            c, s = math.cos(turn), math.sin(turn)
            fx, fy = st.held_force
            return (c * fx - s * fy, s * fx + c * fy)
        # dead-reckon: the weighted mean over the reckoned leaders, for a while
        wsum = nx = ny = 0.0
        for k, e in enumerate(w.edges):
            if e.follower == i and reckoned_force[k] is not None:
                wsum += e.weight
                nx += e.weight * reckoned_force[k][0]
                ny += e.weight * reckoned_force[k][1]
        if wsum > 0 and st.blind_ticks + 1 <= w.blind_ticks:
            return (nx / wsum, ny / wsum)
        return (0.0, 0.0)  # reckoned too long, or never seen: stop following

    def _parked(self, j: int) -> bool:
        """Robot j is on a row of speed 0 of its position-speed rows (a goal plan's park
        row): it has reached its last goal and holds (docs/model.md, "Arrival")."""
        spec = self.world.robots[j]
        k = self.robots[j].seg_index
        return (spec.path_mode == "position-speed" and k < len(spec.segments)
                and spec.segments[k][2] == 0.0)

    def _goal(self, i: int, now: float) -> tuple[float, float]:
        """Goal force of a group leader (4.3.2 A), robot frame; updates segment bookkeeping."""
        w = self.world
        spec = w.robots[i]
        st = self.robots[i]
        ux = uy = 0.0
        if spec.path_mode == "speed-time":
            k = sum(1 for end in spec.segment_ends if end <= now)
            if k < len(spec.segments):
                v, omega, _ = spec.segments[k]
                ux = v
                uy = spec.turn_length * omega  # the actuator turns u_y / l back into omega
        elif spec.path_mode in ("position-time", "position-speed"):
            n_seg = len(spec.segments)
            if st.seg_index < n_seg:
                gx, gy, _ = spec.segments[st.seg_index]
                if norm(gx - st.x, gy - st.y) < w.goal_tolerance:
                    st.seg_index += 1
                    st.seg_start = now
            if st.seg_index < n_seg:
                gx, gy, p3 = spec.segments[st.seg_index]
                dx, dy = gx - st.x, gy - st.y
                dist = norm(dx, dy)
                if spec.path_mode == "position-time":
                    left = p3 - (now - st.seg_start)
                    speed = dist / max(left, w.dt)
                else:
                    speed = min(p3, dist / w.dt)
                if dist > 0:
                    fx, fy = world_to_robot(dx, dy, st.theta)
                    ux = speed * fx / dist
                    uy = speed * fy / dist
        gain = spec.mass / w.dt  # a velocity demand u needs the force m u / dt
        gfx, gfy = gain * ux, gain * uy
        mag = norm(gfx, gfy)
        if mag > w.f_max:
            cap = w.f_max / mag
            gfx, gfy = gfx * cap, gfy * cap
        return gfx, gfy

    def _avoid(self, i: int, readings: list[Reading]) -> tuple[float, float, float | None]:
        """Summed repulsion of robot i's readings (4.3.2 C) and the nearest one's bearing."""
        w = self.world
        radius = w.robots[i].radius
        sx = sy = 0.0
        nearest_d = math.inf
        nearest_b: float | None = None
        for rd in readings:
            if rd.robot != i:
                continue
            clearance = rd.distance - radius
            mag = w.avoid_max * min(max(1.0 - clearance / w.avoid_influence, 0.0), 1.0)
            sx += -mag * math.cos(rd.bearing)
            sy += -mag * math.sin(rd.bearing)
            if rd.distance < nearest_d:  # first reading wins a tie (key order)
                nearest_d = rd.distance
                nearest_b = rd.bearing
        return sx, sy, nearest_b

    def _escape(self, i, attraction, repulsion, nearest_bearing, avoid_on):
        """Local-minimum escape (4.3.2 D): a sideways push, latched until clear."""
        w = self.world
        st = self.robots[i]
        side = st.escape_side
        has = nearest_bearing is not None
        nb = nearest_bearing if has else 0.0
        a = norm(attraction[0], attraction[1])
        if side != 0:
            # released once nothing is sensed, nothing attracts, or the direction the
            # robot is drawn to (not its body heading) is clear_angle off the obstacle
            if not has or a == 0:
                side = 0.0
            else:
                pull = arctan2(attraction[1], attraction[0])
                if abs(wrap_angle(pull - nb)) >= w.clear_angle:
                    side = 0.0
        rep = norm(repulsion[0], repulsion[1])
        tx, ty = attraction[0] + repulsion[0], attraction[1] + repulsion[1]
        total = norm(tx, ty)
        stuck = (
            side == 0 and avoid_on and has and rep > 0 and a > 0
            and total < w.stagnation_ratio * a
        )
        if stuck:
            # turn away from the obstacle: right if it lies left of the attraction
            cross = attraction[0] * math.sin(nb) - attraction[1] * math.cos(nb)
            side = -1.0 if cross > 0 else 1.0
        if not avoid_on:
            side = 0.0
        if a > 0:
            ux, uy = attraction[0] / a, attraction[1] / a
        else:
            ux, uy = 1.0, 0.0
        mag = side * w.escape_force
        return (mag * -uy, mag * ux), side

    # ------------------------------------------------------------------ actuation
    def _wheels(self, i: int, force: tuple[float, float]) -> tuple[float, float]:
        """Force -> demanded wheel speeds: velocity demand and saturation (4.3.3)."""
        w = self.world
        spec = w.robots[i]
        k = w.dt / spec.mass
        ux, uy = force[0] * k, force[1] * k  # u = F dt / m
        v = ux
        omega = uy / spec.turn_length  # no sideways motion: lateral demand becomes a turn
        half = 0.5 * spec.diameter
        return _saturate(v - omega * half, v + omega * half, spec.max_wheel)

    def _motion_error(self, wheels: list[tuple[float, float]]) -> list[tuple[float, float]]:
        """Demanded wheels -> wheel speeds: motion error, bound again, then the
        acceleration limit on the change (both wheels' changes scaled together, so the
        change keeps its direction in (v, omega); limited last, so the error cannot
        break the bound)."""
        w = self.world
        e = w.noise.motion_error
        out = []
        for i, (wl, wr) in enumerate(wheels):
            spec = w.robots[i]
            m = spec.max_wheel
            if e != 0:
                zl, zr = self._uniforms("actuator", 0, i)
                wl, wr = _saturate(wl * (1.0 + e * zl), wr * (1.0 + e * zr), m)
            st = self.robots[i]
            dl, dr = wl - st.wheel_left, wr - st.wheel_right
            dv = spec.max_accel * w.dt
            step = max(abs(dl), abs(dr))
            if step > dv:
                s = dv / step
                wl, wr = st.wheel_left + dl * s, st.wheel_right + dr * s
            out.append((min(max(wl, -m), m), min(max(wr, -m), m)))
        return out

    def _move(self, i: int, wl: float, wr: float):
        """Exact motion at constant (v, omega) over one tick: an arc. Returns the new
        pose, (v, omega) and the true (a, b, phi) in the start frame."""
        w = self.world
        st = self.robots[i]
        v = 0.5 * (wl + wr)
        omega = (wr - wl) / w.robots[i].diameter
        phi = omega * w.dt
        h = 0.5 * phi  # the chord points along the mid heading theta + h
        chord = v * w.dt * chord_factor(phi)
        # cos(theta + h), sin(theta + h) by the angle-sum rule (the engine's arithmetic)
        ct, st_ = math.cos(st.theta), math.sin(st.theta)
        ch, sh = math.cos(h), math.sin(h)
        x = st.x + chord * (ct * ch - st_ * sh)
        y = st.y + chord * (st_ * ch + ct * sh)
        theta = wrap_angle(st.theta + phi)
        a = chord * ch
        b = chord * sh
        return x, y, theta, v, omega, (a, b, phi)

    # ------------------------------------------------------------------ contacts
    def _contacts(self) -> tuple[set[tuple[int, int]], set[tuple[int, int]]]:
        """Pairs touching now: robot-robot (i < j) and robot-polygon (i, k)."""
        w = self.world
        rs = self.robots
        rr: set[tuple[int, int]] = set()
        ro: set[tuple[int, int]] = set()
        for i in range(self.n):
            if not w.robots[i].present:
                continue  # absent: touches nothing
            for j in range(i + 1, self.n):
                if not w.robots[j].present:
                    continue
                d = hypot(rs[j].x - rs[i].x, rs[j].y - rs[i].y)
                if d < w.robots[i].radius + w.robots[j].radius:
                    rr.add((i, j))
            for k, poly in enumerate(w.polygons):
                dist, _, _, inside = polygon_nearest(rs[i].x, rs[i].y, poly)
                if inside or dist < w.robots[i].radius:
                    ro.add((i, k))
        return rr, ro

    # ------------------------------------------------------------------ one tick
    def apply(self, event) -> None:
        """Apply an event now, before the next tick (:mod:`robosquad.reference.events`)."""
        apply_event(self, event)

    def _due_events(self) -> None:
        dt = self.world.dt
        while (self._next_event < len(self._scheduled)
               and event_tick(self._scheduled[self._next_event].at, dt) <= self.step_count):
            self._next_event += 1
            self.apply(self._scheduled[self._next_event - 1])

    def step(self) -> TickInfo:
        self._due_events()
        w = self.world
        rs = self.robots
        n = self.n
        now = self.step_count * w.dt

        # 1. sensing (all from the poses at the start of the tick)
        heading = self._compass()
        d1, alpha, in_range, visible, by_poly, by_robot = self._sense_leaders()
        bx = [d1[k] * math.cos(alpha[k]) for k in range(len(w.edges))]  # a = d1 cos alpha, eq. 3.3
        by = [d1[k] * math.sin(alpha[k]) for k in range(len(w.edges))]  # b = d1 sin alpha, eq. 3.4
        beta_c, v_c = self._communicated(heading)
        self._beta_c = beta_c
        beta_e, v_e = self._estimated(bx, by, visible)
        readings = self._sense_obstacles()
        neighbors = (self._sense_neighbors(heading)
                     if any(law in SLOT_LAWS for law in self.laws.law) else None)
        if "leader-referenced" in self.laws.law:  # each robot's own dead reckoning
            for st in rs:
                st.reckoned = reckon(st.reckoned, st.odometry)

        # 2. behaviors, per edge then per robot
        edge_force, used_beta, used_speed, reckoned_force, edge_d3 = [], [], [], [], []
        # arrival (docs/model.md): whose group leader holds at its last goal (a row of
        # speed 0), from the state at the start of the tick
        parked = [self._parked(j) for j in range(n)]
        for k, e in enumerate(w.edges):
            follower = w.robots[e.follower]
            if follower.communication_on and not math.isnan(beta_c[k]):
                beta, v_lead = beta_c[k], v_c[k]
            else:
                beta, v_lead = beta_e[k], v_e[k]
            used_beta.append(beta)
            used_speed.append(v_lead)
            edge_force.append(self._formation_point_force(bx[k], by[k], beta, v_lead, e,
                                                          follower))
            edge_d3.append(self._last_d3)
            reckoned_force.append(self._dead_reckon(k, e, visible[k], bx[k], by[k], beta,
                                                    v_lead)
                                  if w.blind == "dead-reckon" and not e.fallback else None)

        new_held, seen_list, totals, sides = [], [], [], []
        for i in range(n):
            spec = w.robots[i]
            st = rs[i]
            # section 3.3, multiple neighbour following (unnumbered equation there):
            # F_f = sum(W_i F_i) / sum(W_i) over the visible leaders
            wsum = nx = ny = 0.0
            fsum = fx = fy = 0.0  # the same over the visible fallback links
            for k, e in enumerate(w.edges):
                if e.follower != i:
                    continue
                wk = e.weight if visible[k] else 0.0
                if e.fallback:
                    fsum += wk
                    fx += wk * edge_force[k][0]
                    fy += wk * edge_force[k][1]
                    continue
                wsum += wk
                nx += wk * edge_force[k][0]
                ny += wk * edge_force[k][1]
            seen = wsum > 0
            if seen:
                form = (nx / wsum, ny / wsum)
            elif fsum > 0 and st.blind_ticks + 1 > w.repair_ticks:
                # no leader seen for longer than controller.repair_after: re-attached
                # to the grand-leaders in sight, by the same weighted mean (3.3)
                form = (fx / fsum, fy / fsum)
            else:
                form = self._blind(i, heading[i], reckoned_force)
            tracked = seen
            law = self.laws.law[i]
            if law in BASELINE_LAWS:  # sees_leader stays a fact about the follow records
                form, tracked = self._baseline_force(i, law, neighbors, d1, alpha, visible,
                                                     beta_c, v_c)
            new_held.append(form if tracked else st.held_force)
            seen_list.append(seen)
            if spec.follow_on and spec.has_leaders:
                form_used = form
            else:
                form_used = (0.0, 0.0)
            gfx, gfy = self._goal(i, now)
            goal_used = (w.w_goal * gfx, w.w_goal * gfy) if spec.goal_on else (0.0, 0.0)
            afx, afy, nearest = self._avoid(i, readings)
            avoid_used = (w.w_avoid * afx, w.w_avoid * afy) if spec.avoid_on else (0.0, 0.0)
            attraction = (form_used[0] + goal_used[0], form_used[1] + goal_used[1])
            esc, side = self._escape(i, attraction, avoid_used, nearest, spec.avoid_on)
            # eq. 4.1: weighted sum of the behaviors, formation weight 1
            tx = attraction[0] + avoid_used[0] + esc[0]
            ty = attraction[1] + avoid_used[1] + esc[1]
            if parked[w.group_leader[i]]:
                if not spec.has_leaders:
                    rest = True  # the leader holds: no behavior moves it
                elif law in BASELINE_LAWS:
                    rest = False
                else:  # a follower rests once its seen leaders stand still near its point
                    rest = seen and all(
                        used_speed[k] * w.dt <= w.stationary and edge_d3[k] < w.goal_settle
                        for k, e in enumerate(w.edges)
                        if e.follower == i and not e.fallback and e.weight > 0 and visible[k])
                if rest:
                    tx = ty = 0.0
                    side = 0.0
            totals.append((tx, ty))
            sides.append(side)

        # 3. actuation and motion
        wheels = [self._wheels(i, totals[i]) for i in range(n)]
        wheels = self._motion_error(wheels)
        for i in range(n):
            if not w.robots[i].active:  # failed or not yet joined: stopped at once
                wheels[i] = (0.0, 0.0)
        moves = [self._move(i, wl, wr) if w.robots[i].active
                 else (rs[i].x, rs[i].y, rs[i].theta, 0.0, 0.0, (0.0, 0.0, 0.0))
                 for i, (wl, wr) in enumerate(wheels)]
        nz = w.noise
        odo_noise = nz.odometry_distance_sd != 0 or nz.odometry_angle_sd != 0
        for i in range(n):
            x, y, theta, v, omega, (a, b, phi) = moves[i]
            if odo_noise and w.robots[i].active:
                za, zb = self._normals("odometry", 0, i)
                zphi, _ = self._normals("odometry", 1, i, used=1)
                a = a + nz.odometry_distance_sd * za
                b = b + nz.odometry_distance_sd * zb
                phi = phi + nz.odometry_angle_sd * zphi
            st = rs[i]
            st.x, st.y, st.theta, st.v, st.omega = x, y, theta, v, omega
            st.wheel_left, st.wheel_right = wheels[i]
            st.held_force = new_held[i]
            if seen_list[i]:
                st.blind_ticks = 0
                if w.blind == "hold-world":
                    st.held_heading = heading[i]
            else:
                st.blind_ticks += 1
            st.odometry = (a, b, phi)
            st.escape_side = sides[i]
        for k in range(len(w.edges)):
            mem = self.edges[k]
            if visible[k]:
                mem.prev_meas = (bx[k], by[k])
            mem.prev_valid = visible[k]
            mem.beta_memory = beta_e[k]

        # 4. contacts of the new poses
        rr, ro = self._contacts()
        old_rr, old_ro = self.contact_set
        self.contact_set = (rr, ro)
        self.step_count += 1
        if self.nav:
            self._navigate(bx, by, used_beta, visible)
        return TickInfo(
            in_range=in_range,
            visible=visible,
            blocked_by_polygon=by_poly,
            blocked_by_robot=by_robot,
            sees_leader=[seen_list[i] or not w.robots[i].has_leaders or not w.robots[i].active
                         for i in range(n)],
            leader_beta=used_beta,
            leader_speed=used_speed,
            total_force=totals,
            escape_side=sides,
            readings=readings,
            collisions_robot=len(rr - old_rr),
            collisions_obstacle=len(ro - old_ro),
            contacts=len(rr) + len(ro),
            message_age=self._message_age,
        )

    # ------------------------------------------------------------------ a run
    def run(self, steps: int | None = None, keep_infos: bool = False) -> ReferenceRecord:
        steps = self.scenario.simulation.steps if steps is None else int(steps)
        n, n_e = self.n, len(self.world.edges)
        T = steps + 1
        rec = ReferenceRecord(
            pose=np.zeros((T, n, 3)),
            velocity=np.zeros((T, n, 2)),
            wheels=np.zeros((T, n, 2)),
            total_force=np.zeros((T, n, 2)),
            sees_leader=np.ones((T, n), dtype=bool),
            visible=np.zeros((T, n_e), dtype=bool),
            blocked_by_polygon=np.zeros((T, n_e), dtype=bool),
            blocked_by_robot=np.zeros((T, n_e), dtype=bool),
            escape_side=np.zeros((T, n)),
            collisions_robot=np.zeros(T, dtype=np.int64),
            collisions_obstacle=np.zeros(T, dtype=np.int64),
            contacts=np.zeros(T, dtype=np.int64),
            readings=np.zeros(T, dtype=np.int64),
            inside_readings=np.zeros(T, dtype=np.int64),
            polygon_readings=np.zeros(T, dtype=np.int64),
        )
        self._store(rec, 0)
        rec.contacts[0] = len(self.contact_set[0]) + len(self.contact_set[1])
        for t in range(1, T):
            info = self.step()
            self._store(rec, t)
            rec.total_force[t] = info.total_force if n else 0.0
            rec.sees_leader[t] = info.sees_leader
            if n_e:
                rec.visible[t] = info.visible
                rec.blocked_by_polygon[t] = info.blocked_by_polygon
                rec.blocked_by_robot[t] = info.blocked_by_robot
            rec.collisions_robot[t] = info.collisions_robot
            rec.collisions_obstacle[t] = info.collisions_obstacle
            rec.contacts[t] = info.contacts
            rec.readings[t] = len(info.readings)
            rec.inside_readings[t] = sum(1 for rd in info.readings if rd.inside)
            n_poly = len(self.world.polygons)
            rec.polygon_readings[t] = sum(1 for rd in info.readings if rd.key < n_poly)
            if keep_infos:
                rec.infos.append(info)
        return rec

    def _store(self, rec: ReferenceRecord, t: int) -> None:
        rs = self.robots
        rec.pose[t] = [(r.x, r.y, r.theta) for r in rs]
        rec.velocity[t] = [(r.v, r.omega) for r in rs]
        rec.wheels[t] = [(r.wheel_left, r.wheel_right) for r in rs]
        rec.escape_side[t] = [r.escape_side for r in rs]


def _saturate(wl: float, wr: float, bound: float) -> tuple[float, float]:
    """Both wheels scaled together to the bound: the turn radius is kept."""
    peak = max(abs(wl), abs(wr))
    if peak > bound:
        scale = bound / peak
        return wl * scale, wr * scale
    return wl, wr


def run_reference(
    scenario: Scenario | Mapping[str, Any] | str, seed: int | None = None, steps: int | None = None
) -> ReferenceRecord:
    """Convenience: one reference run."""
    return ReferenceSimulation(scenario, seed).run(steps)
