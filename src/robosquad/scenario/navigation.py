"""A group leader's way to its goals: a shortest path around the polygons it knows.

The leader of a ``goal`` path (``docs/model.md``, "Goal-directed navigation") treats
its whole group as one disc-swept body of half-width ``clearance``: every obstacle it
knows is grown by that much (Minkowski sum with a disc, mitred corners so that the
grown polygon contains the round one), overlapping grown obstacles merge, and the
shortest collision-free polyline from the start to the goal runs along the vertices of
the grown region. That polyline is found on the visibility graph: its nodes are the
start, the goal and the convex vertices of the grown region; two nodes are joined when
the straight segment between them stays out of the region's interior; Dijkstra's
algorithm, with ties broken by node number, gives the same path every time.

API summary
-----------
``grow(polygons, clearance) -> shapely geometry``: the forbidden region;
``plan(start, goal, polygons, clearance) -> Plan``: waypoints (not the start) and length;
``plan_route(start, goals, polygons, clearance) -> Plan``: through several goals in turn;
``half_width(scenario, leader_index)``: the lateral half-width of a leader's group;
``blocks(points, start, region)``: whether the polyline from ``start`` crosses ``region``.

Raises :class:`PlanningError` (with the field it concerns) when a goal lies inside the
grown region or no way leads there.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient
from shapely.ops import nearest_points

from .graph import group_leaders

if TYPE_CHECKING:
    from .model import Scenario

__all__ = ["Plan", "PlanningError", "blocks", "grow", "half_width", "plan",
           "plan_route"]

#: a segment may run along the grown region's boundary; its interior is this much smaller
_EPS = 1e-7
#: mitred corners reach at most this many clearances from the polygon (then bevelled)
_MITRE_LIMIT = 2.0


class PlanningError(ValueError):
    """No way to a goal; ``field`` is the goal's place in the path (e.g. ``segments[1]``)."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}" if field else message)
        self.field = field
        self.message = message


@dataclass(frozen=True)
class Plan:
    """Waypoints in order (the start left out), the index of the goal each one leads to,
    and the polyline's length."""

    points: tuple[tuple[float, float], ...]
    goal_of: tuple[int, ...]
    length: float


def grow(polygons: Sequence[np.ndarray], clearance: float) -> BaseGeometry:
    """The union of the polygons grown by ``clearance`` (an empty geometry without any)."""
    shapes = [Polygon(np.asarray(p, dtype=float)).buffer(0) for p in polygons]
    if clearance > 0:
        shapes = [s.buffer(clearance, join_style="mitre", mitre_limit=_MITRE_LIMIT)
                  for s in shapes]
    if not shapes:
        return Polygon()
    return shapely.union_all(shapes)


def _convex_vertices(region: BaseGeometry) -> np.ndarray:
    """Vertices where the region's boundary turns away from free space: a shortest path
    bends only there (at a reflex vertex it could cut the corner)."""
    out = []
    parts = getattr(region, "geoms", [region])
    for part in parts:
        if part.is_empty or not isinstance(part, Polygon):
            continue
        part = orient(part, sign=1.0)  # exterior counter-clockwise, holes clockwise
        for ring in [part.exterior, *part.interiors]:
            v = np.asarray(ring.coords)[:-1]
            if len(v) < 3:
                continue
            prev, nxt = np.roll(v, 1, axis=0), np.roll(v, -1, axis=0)
            cross = ((v[:, 0] - prev[:, 0]) * (nxt[:, 1] - v[:, 1])
                     - (v[:, 1] - prev[:, 1]) * (nxt[:, 0] - v[:, 0]))
            # oriented so that the obstacle lies on the left of every ring (holes run
            # clockwise): a left turn is a corner that juts into free space
            out.append(v[cross > 0])
    return np.concatenate(out) if out else np.zeros((0, 2))


def _free_segments(region_inner: BaseGeometry, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(len(a),) whether each segment a[k] -> b[k] misses the region's interior."""
    if region_inner.is_empty or len(a) == 0:
        return np.ones(len(a), dtype=bool)
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    free: np.ndarray = ~np.asarray(shapely.intersects(region_inner, lines), dtype=bool)
    return free


def _inner(region: BaseGeometry) -> BaseGeometry:
    inner = region.buffer(-_EPS) if not region.is_empty else region
    shapely.prepare(inner)
    return inner


def _escape(start: np.ndarray, region: BaseGeometry) -> list[tuple[float, float]]:
    """A start inside the grown region first steps to its nearest free point."""
    if region.is_empty or not region.buffer(-_EPS).contains(Point(start)):
        return []
    q = nearest_points(region.boundary, Point(start))[0]
    # a hair outside, so that the next leg begins in free space
    d = np.array([q.x, q.y]) - start
    n = float(np.hypot(*d))
    out = np.array([q.x, q.y]) + (d / n * 10 * _EPS if n > 0 else 0.0)
    return [(float(out[0]), float(out[1]))]


def plan(start: Sequence[float], goal: Sequence[float], polygons: Sequence[np.ndarray],
         clearance: float, *, field: str = "", region: BaseGeometry | None = None) -> Plan:
    """The shortest polyline from ``start`` to ``goal`` outside the grown polygons."""
    return plan_route(start, [goal], polygons, clearance, fields=[field], region=region)


def plan_route(start: Sequence[float], goals: Sequence[Sequence[float]],
               polygons: Sequence[np.ndarray], clearance: float, *,
               fields: Sequence[str] | None = None,
               region: BaseGeometry | None = None) -> Plan:
    """Shortest legs from ``start`` through each goal in turn."""
    region = grow(polygons, clearance) if region is None else region
    inner = _inner(region)
    corners = _convex_vertices(region)
    here = np.asarray(start[:2], dtype=float)
    pts = _escape(here, region)
    goal_of = [0] * len(pts)
    length = float(math.dist(here, pts[0])) if pts else 0.0
    if pts:
        here = np.asarray(pts[-1])
    for g, goal in enumerate(goals):
        name = fields[g] if fields else f"goals[{g}]"
        target = np.asarray(goal[:2], dtype=float)
        if not inner.is_empty and inner.contains(Point(target)):
            raise PlanningError(name, f"goal {tuple(float(c) for c in target)} lies within "
                                f"{clearance:g} m (the group's clearance) of an obstacle")
        leg, leg_len = _shortest(here, target, corners, inner, name)
        pts.extend(leg)
        goal_of.extend([g] * len(leg))
        length += leg_len
        here = target
    return Plan(tuple(pts), tuple(goal_of), length)


def _shortest(a: np.ndarray, b: np.ndarray, corners: np.ndarray, inner: BaseGeometry,
              name: str) -> tuple[list[tuple[float, float]], float]:
    if bool(_free_segments(inner, a[None], b[None])[0]):
        return [(float(b[0]), float(b[1]))], float(np.hypot(*(b - a)))
    nodes = np.concatenate([a[None], b[None], corners])
    n = len(nodes)
    i, j = np.triu_indices(n, k=1)
    ok = _free_segments(inner, nodes[i], nodes[j])
    i, j = i[ok], j[ok]
    w = np.hypot(*(nodes[j] - nodes[i]).T)
    adj: list[list[tuple[float, int]]] = [[] for _ in range(n)]
    for u, v, c in zip(i.tolist(), j.tolist(), w.tolist(), strict=True):
        adj[u].append((c, v))
        adj[v].append((c, u))
    dist = [math.inf] * n
    prev = [-1] * n
    dist[0] = 0.0
    heap = [(0.0, 0)]
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist[u]:
            continue
        if u == 1:
            break
        for c, v in adj[u]:
            nd = d + c
            if nd < dist[v]:
                dist[v] = nd
                prev[v] = u
                heapq.heappush(heap, (nd, v))
    if math.isinf(dist[1]):
        raise PlanningError(name, f"no way from {tuple(float(c) for c in a)} to "
                            f"{tuple(float(c) for c in b)} keeps the group's clearance from the "
                            "obstacles (a gap too narrow, or the goal enclosed)")
    path = []
    u = 1
    while u != 0:
        path.append((float(nodes[u, 0]), float(nodes[u, 1])))
        u = prev[u]
    return path[::-1], float(dist[1])


def blocks(points: Sequence[Sequence[float]], start: Sequence[float],
           region: BaseGeometry) -> bool:
    """Whether the polyline ``start -> points...`` enters the interior of ``region``."""
    if region.is_empty or not points:
        return False
    line = LineString([tuple(start[:2]), *[tuple(p[:2]) for p in points]])
    return bool(line.intersects(_inner(region)))


def half_width(slots: np.ndarray, group: np.ndarray, leader: int, radius: np.ndarray) -> float:
    """Lateral half-width of a group: the largest sideways offset of a member's slot from
    the leader's slot (the formation frame's +x is the direction of motion), plus that
    member's radius."""
    members = np.flatnonzero(group == leader)
    lateral = np.abs(slots[members, 1] - slots[leader, 1]) + radius[members]
    return float(lateral.max())


# --------------------------------------------------------------------------- goal paths
#: a park row's point lies this far beyond the last goal: never reached, and with speed 0
#: it asks for no motion, so that a plan block ends like a finished path
PARK_OFFSET = 1e9


@dataclass(frozen=True)
class GoalSetup:
    """What the leader of a ``goal`` path (robot ``index``) plans with; fixed for a run."""

    index: int
    goals: tuple[tuple[float, float], ...]
    speeds: tuple[float, ...]
    clearance: float
    sight: float
    replan: bool
    slow_distance: float | None  # None: no slowing down
    slow_resume: float
    slow_factor: float
    polygons: tuple[np.ndarray, ...]  # every obstacle, walls last (obstacle_polygons)
    known0: frozenset[int]
    followers: tuple[int, ...]  # robot indices of the group, the leader left out

    def region(self, known: frozenset[int]) -> BaseGeometry:
        return grow([self.polygons[k] for k in sorted(known)], self.clearance)

    def route(self, start: Sequence[float], first_goal: int, known: frozenset[int]) -> Plan:
        """The plan from ``start`` through goals ``first_goal``, ... (goal numbers kept)."""
        fields = [f"segments[{g}]" for g in range(first_goal, len(self.goals))]
        p = plan_route(start, self.goals[first_goal:], [], self.clearance, fields=fields,
                       region=self.region(known))
        return Plan(p.points, tuple(g + first_goal for g in p.goal_of), p.length)

    def rows(self, p: Plan, slowed: bool) -> np.ndarray:
        """The plan as position-speed rows ``(x, y, speed)`` and a final park row."""
        f = self.slow_factor if slowed else 1.0
        out = np.zeros((len(p.points) + 1, 3))
        for k, (pt, g) in enumerate(zip(p.points, p.goal_of, strict=True)):
            out[k] = (pt[0], pt[1], self.speeds[g] * f)
        last = self.goals[-1]
        out[-1] = (last[0] + PARK_OFFSET, last[1], 0.0)
        return out

    def newly_seen(self, known: frozenset[int], x: float, y: float) -> frozenset[int]:
        """Obstacles the leader did not know and now sees: within ``sight`` of its centre."""
        if len(known) == len(self.polygons):
            return frozenset()
        here = Point(x, y)
        return frozenset(k for k in range(len(self.polygons)) if k not in known
                         and Polygon(self.polygons[k]).distance(here) <= self.sight)

    def slowed_next(self, slowed: bool, lags: Sequence[float]) -> bool:
        """Hysteresis: slow once a follower lags more than ``distance``; full speed once
        every follower lags at most ``resume``."""
        if self.slow_distance is None or not lags:
            return False
        worst = max(lags)
        if not slowed:
            return worst > self.slow_distance
        return worst > self.slow_resume


def goal_setups(sc: Scenario) -> list[GoalSetup]:
    """The planning setup of every leader with a ``goal`` path, in robot order."""
    from .formation import formation_slots
    from .model import GoalPath
    from .obstacles import obstacle_polygons

    polys = tuple(np.asarray(p, dtype=float) for p in obstacle_polygons(sc))
    n_file = len(sc.world.obstacles)
    walls = frozenset(range(n_file, len(polys)))
    slots = formation_slots(sc)
    group = np.asarray(group_leaders(sc))
    radius = np.array([sc.physics_of(r).diameter / 2 for r in sc.robots])
    out = []
    for k, r in enumerate(sc.robots):
        p = r.path
        if not isinstance(p, GoalPath):
            continue
        if p.known == "all":
            known = frozenset(range(len(polys)))
        elif p.known == "none":
            known = walls
        else:
            bad = [j for j in p.known if isinstance(j, bool) or not 0 <= j < n_file]
            if bad:
                raise PlanningError(f"robots[{k}].path.known", f"obstacle {bad[0]} does not "
                                    f"exist (world.obstacles has {n_file})")
            known = frozenset(p.known) | walls
        clearance = (p.clearance if p.clearance is not None
                     else half_width(slots, group, k, radius) + p.margin)
        sd = p.slow_down
        out.append(GoalSetup(
            index=k,
            goals=tuple((float(g.to[0]), float(g.to[1])) for g in p.segments),
            speeds=tuple(float(g.speed) for g in p.segments),
            clearance=float(clearance),
            sight=float(p.sight if p.sight is not None else sc.sensing.obstacle.range),
            replan=p.replan,
            slow_distance=None if sd is None else sd.distance,
            slow_resume=0.0 if sd is None else sd.resume,
            slow_factor=1.0 if sd is None else sd.factor,
            polygons=polys,
            known0=known,
            followers=tuple(int(j) for j in np.flatnonzero(group == k) if j != k),
        ))
    return out


def first_plan(setup: GoalSetup, start: Sequence[float], robot: int) -> Plan:
    """The plan at tick 0; a :class:`PlanningError` names the robot's path field."""
    try:
        return setup.route(start, 0, setup.known0)
    except PlanningError as exc:
        raise PlanningError(f"robots[{robot}].path.{exc.field}", exc.message) from None


def follower_lag(points: np.ndarray, visible: np.ndarray, follower_of: np.ndarray,
                 followers: Sequence[int]) -> list[float]:
    """What each follower reports to its group leader: how far it is from the point it
    steers to (the largest ``d3 = |P|`` of eqs. 3.7-3.9 over the leaders it sees, without
    the prediction shift), ``inf`` when it sees none of its leaders.

    ``points`` (E, 2) are the followers' desired points in their own frames, ``visible``
    (E,) which leaders they see, ``follower_of`` (E,) the follower of each edge.
    """
    d3 = np.hypot(points[:, 0], points[:, 1]) if len(points) else np.zeros(0)
    out = []
    for f in followers:
        mine = (follower_of == f) & visible
        out.append(float(d3[mine].max()) if mine.any() else math.inf)
    return out


def check_goal_paths(sc: Scenario) -> list[str]:
    """Problems of the goal paths, by field path: a goal no way leads to, within the
    clearance of an obstacle, or an unknown obstacle index (the scenario's validator
    calls this, so that ``validate`` and ``run`` agree)."""
    try:
        setups = goal_setups(sc)
    except PlanningError as exc:
        return [str(exc)]
    out = []
    for s in setups:
        try:
            first_plan(s, sc.robots[s.index].pose, s.index)
        except PlanningError as exc:
            out.append(str(exc))
    return out
