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

from ..scenario.events import joining_robots, max_latency, radio_used
from ..scenario.formation import formation_slots
from ..scenario.graph import first_leaders, group_heads, leader_indices
from ..scenario.model import (
    PositionSpeedPath,
    PositionTimePath,
    Scenario,
    SpeedTimePath,
)
from ..scenario.navigation import frame_roots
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
    #: (N,) the robot whose formation frame each robot's radio messages carry: itself, or
    #: its group leader when that leader's goal path has ``frame: group`` (None: itself;
    #: scenario.navigation.frame_roots)
    frame_root: np.ndarray | None = None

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
        table = sc.robot_table()
        n = len(table)
        on = {name: np.full(n, getattr(sc.behaviors, name), dtype=bool)
              for name in ("goal", "follow", "avoid")}
        for k, r in table.extras.items():
            if r.behaviors is not None:
                s = sc.switches_of(r)
                for name, arr in on.items():
                    arr[k] = getattr(s, name)
        return cls(
            goal=on["goal"],
            follow=on["follow"],
            avoid=on["avoid"],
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


def _rows_at(start: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Positions ``start[k] + j`` for ``j < counts[k]``, robot after robot."""
    first = np.repeat(start, counts)
    ptr = np.zeros(len(counts) + 1, dtype=np.int64)
    np.cumsum(counts, out=ptr[1:])
    out: np.ndarray = first + np.arange(int(ptr[-1]), dtype=np.int64) - np.repeat(ptr[:-1],
                                                                                    counts)
    return out


def compile_team(sc: Scenario) -> Team:
    """The engine's arrays of a validated scenario, in array passes over its robots'
    :class:`~robosquad.scenario.model.RobotTable` (listed robots and a template's
    generated ones alike)."""
    table = sc.robot_table()
    n = len(table)
    ctrl = sc.controller
    dt = sc.simulation.dt
    phys = sc.physics_columns()
    diameter, mass = phys["diameter"], phys["mass"]
    max_wheel, max_accel = phys["max_wheel_speed"], phys["max_wheel_acceleration"]
    turn = np.full(n, ctrl.turn_length) if ctrl.turn_length is not None else diameter / 2
    # follow edges, robot by robot: its records, dormant room for a formation event's
    # records (leader = follower), then its fallback links
    rec = table.follow_count
    slots_of = _edge_slots(sc)
    if ctrl.repair_after is not None:
        lf, lg, ld, la, lw = fallback_arrays(sc)
        links = np.bincount(lf, minlength=n).astype(np.int64)
    else:
        lf = lg = np.zeros(0, dtype=np.int64)
        ld = la = lw = np.zeros(0)
        links = np.zeros(n, dtype=np.int64)
    per = slots_of + links
    start = np.zeros(n, dtype=np.int64)
    np.cumsum(per[:-1], out=start[1:])
    total = int(per.sum())
    ef = np.repeat(np.arange(n, dtype=np.int64), per)
    el = ef.copy()  # dormant edges point at their follower
    d2 = np.zeros(total)
    gam = np.zeros(total)
    w = np.ones(total)
    fb = np.zeros(total, dtype=bool)
    at = _rows_at(start, rec)
    el[at] = table.index_of_leader
    d2[at] = table.follow_distance
    gam[at] = np.radians(table.follow_angle)  # math.radians' product, bit for bit
    w[at] = table.follow_weight
    at = _rows_at(start + slots_of, links)
    el[at], d2[at], gam[at], w[at], fb[at] = lg, ld, la, lw, True
    # goal paths are planned here into position-speed rows (engine.goals)
    paths = table.paths()
    planned = goal_rows(sc) if sc.has_goal_paths() else {}
    smax = max([len(p.segments) for p in paths.values()]
               + [len(v) for v in planned.values()] + [1])
    mode = np.zeros(n, dtype=np.int64)
    seg = np.zeros((n, smax, 3))
    count = np.zeros(n, dtype=np.int64)
    end_time = np.full((n, smax), np.inf)
    for k, p in paths.items():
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
    pose0 = np.column_stack([table.pose[:, 0], table.pose[:, 1], np.radians(table.pose[:, 2])])
    later = joining_robots(sc.events)
    polygons = Polygons(obstacle_polygons(sc))
    # queries reach at most: half a sight line, the obstacle range, a robot radius
    polygons.index(
        max(sc.sensing.robot.range / 2, sc.sensing.obstacle.range, float(diameter.max()) / 2)
    )
    av = ctrl.avoid
    com = sc.communication
    return Team(
        ids=np.array(table.ids, dtype=np.int64),
        dt=dt,
        radius=diameter / 2,
        diameter=diameter,
        mass=mass,
        max_wheel=max_wheel,
        max_accel=max_accel,
        turn_length=turn,
        k_c=ctrl.controlled_radius * mass / (ctrl.max_force * dt),
        edge_follower=ef,
        edge_leader=el,
        edge_d2=d2,
        edge_gamma=gam,
        edge_weight=w,
        has_leaders=rec > 0,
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
        joins_later=np.isin(table.ids, np.array(sorted(later), dtype=np.int64)),
        repair=ctrl.repair,
        edge_fallback=fb,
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
        frame_root=frame_roots(sc),
    )


def fallback_links(sc: Scenario) -> list[list[tuple[int, float, float, float]]]:
    """Per robot, its fallback links as (leader index, d2, gamma in radians, weight):
    the rows of :func:`fallback_arrays`."""
    f, g, d, a, w = fallback_arrays(sc)
    out: list[list[tuple[int, float, float, float]]] = [[] for _ in range(len(sc.robots))]
    for k, *link in zip(f.tolist(), g.tolist(), d.tolist(), a.tolist(), w.tolist(),
                        strict=True):
        out[k].append((int(link[0]), link[1], link[2], link[3]))
    return out


def fallback_arrays(
    sc: Scenario,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The fallback links as arrays (follower index, leader index, d2, gamma in
    radians, weight), robot after robot.

    For each follow record (leader L, slot s_f in L's frame, weight W) whose leader
    follows someone itself, the link goes to L's first leader G at the slot
    s_f + s_L, L's own slot in G's frame added as a Cartesian point (d2 cos gamma,
    d2 sin gamma) of eq. 3.5: the composition the ``adopt`` repair uses (docs/model.md,
    "Events and repair"), exact when the column marches straight. G is skipped when
    it is already among the robot's leaders or reached by an earlier record. The
    links point to ancestors only, so following them keeps the graph acyclic.

    With ``controller.repair_links: group`` the links are :func:`group_link_arrays`'.
    """
    if sc.controller.repair_links == "group":
        return group_link_arrays(sc)
    table = sc.robot_table()
    ptr = table.follow_ptr.tolist()
    lead = table.index_of_leader.tolist()
    dist, ang = table.follow_distance.tolist(), table.follow_angle.tolist()
    weight = table.follow_weight.tolist()
    out_f: list[int] = []
    out_g: list[int] = []
    out_d: list[float] = []
    out_a: list[float] = []
    out_w: list[float] = []
    for k in range(len(table)):
        a, b = ptr[k], ptr[k + 1]
        mine = set(lead[a:b])
        taken: set[int] = set()
        for e in range(a, b):
            up_at = ptr[lead[e]]
            if up_at == ptr[lead[e] + 1]:
                continue  # the leader follows nobody
            g = lead[up_at]
            if g in mine or g in taken:
                continue
            taken.add(g)
            x = dist[e] * math.cos(math.radians(ang[e])) + dist[up_at] * math.cos(
                math.radians(ang[up_at]))
            y = dist[e] * math.sin(math.radians(ang[e])) + dist[up_at] * math.sin(
                math.radians(ang[up_at]))
            out_f.append(k)
            out_g.append(g)
            out_d.append(math.hypot(x, y))
            out_a.append(math.atan2(y, x))
            out_w.append(weight[e])
    return (np.array(out_f, dtype=np.int64), np.array(out_g, dtype=np.int64),
            np.array(out_d, dtype=float), np.array(out_a, dtype=float),
            np.array(out_w, dtype=float))


#: ``repair_links: group``: at most this many links per follower, the nearest slots
GROUP_LINKS = 16


def group_link_arrays(
    sc: Scenario,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The fallback links of ``controller.repair_links: group``, as :func:`fallback_arrays`'
    (follower, leader, d2, gamma in radians, weight 1), robot after robot.

    Each robot's slot about its group leader is composed along first follow records
    (the group leader at the origin; a follower at its first leader's slot plus its
    record's offset, a Cartesian point of eq. 3.5, added from the group leader down). A
    follower gets one link to each robot of its group, the group leader included, that
    is neither itself nor one of its leaders and whose slot lies within
    ``sensing.robot.range`` of its own, at the difference of the two slots (exact while
    the formation frames share a heading), nearest first (ties by index), at most
    ``GROUP_LINKS``. A blind follower then follows the teammates it sees, such as the one
    whose body hides its leader. Links may point both ways between two followers (each
    is read only while its follower sees none of its leaders). Found pair by pair within
    each group (the validator bounds a linked group's size, ``MAX_LINKED_GROUP``).
    """
    table = sc.robot_table()
    n = len(table)
    ptr = table.follow_ptr.tolist()
    lead = table.index_of_leader.tolist()
    dist, ang = table.follow_distance.tolist(), table.follow_angle.tolist()
    first = [lead[ptr[k]] if ptr[k + 1] > ptr[k] else -1 for k in range(n)]
    px = [0.0] * n
    py = [0.0] * n
    done = [False] * n
    root = list(range(n))
    for k in range(n):
        chain: list[int] = []
        j = k
        while not done[j] and first[j] >= 0 and len(chain) <= n:
            chain.append(j)
            j = first[j]
        done[j] = True  # placed before, or a group leader (at the origin)
        for c in reversed(chain):  # from the group leader down
            a = math.radians(ang[ptr[c]])
            up = first[c]
            px[c] = px[up] + dist[ptr[c]] * math.cos(a)
            py[c] = py[up] + dist[ptr[c]] * math.sin(a)
            root[c] = root[up]
            done[c] = True
    reach = float(sc.sensing.robot.range)
    members: dict[int, list[int]] = {}
    for k in range(n):
        members.setdefault(root[k], []).append(k)
    out_f: list[int] = []
    out_g: list[int] = []
    out_d: list[float] = []
    out_a: list[float] = []
    for k in range(n):
        if first[k] < 0:
            continue
        mine = set(lead[ptr[k]:ptr[k + 1]])
        cands = []
        for t in members[root[k]]:
            if t == k or t in mine:
                continue
            ox, oy = px[k] - px[t], py[k] - py[t]
            d = math.hypot(ox, oy)
            if d <= reach:
                cands.append((d, t, math.atan2(oy, ox)))
        for d, t, a in sorted(cands)[:GROUP_LINKS]:
            out_f.append(k)
            out_g.append(t)
            out_d.append(d)
            out_a.append(a)
    return (np.array(out_f, dtype=np.int64), np.array(out_g, dtype=np.int64),
            np.array(out_d, dtype=float), np.array(out_a, dtype=float),
            np.ones(len(out_f)))


def _edge_slots(sc: Scenario) -> np.ndarray:
    """(N,) follow edges per robot: its records, or more when a ``formation`` event gives
    it more (the edge arrays keep one size for the whole run)."""
    table = sc.robot_table()
    out = table.follow_count.copy()
    changes = [(rid, len(recs)) for ev in sc.events if ev.formation is not None
               for rid, recs in ev.formation.follow.items()]
    if changes:
        rows = leader_indices(table.ids, np.array([c[0] for c in changes], dtype=np.int64))
        for k, m in zip(rows.tolist(), [c[1] for c in changes], strict=True):
            out[k] = max(out[k], m)
    return out
