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

import dataclasses
import heapq
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
from shapely.geometry import Point, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient
from shapely.ops import nearest_points

from .graph import group_leaders

if TYPE_CHECKING:
    from .model import Scenario

__all__ = ["Plan", "PlanningError", "blocks", "footprint", "grow", "half_width", "plan",
           "plan_route"]

#: a segment may run along the grown region's boundary; its interior is this much smaller
_EPS = 1e-7
#: mitred corners reach at most this many clearances from the polygon (then bevelled)
_MITRE_LIMIT = 2.0
#: the approach to the last goal slows down in this many steps, to this fraction at least
APPROACH_STEPS = 6
APPROACH_FLOOR = 0.1
#: up to this many nodes (start, goal, corners) every pair is tested: the exact
#: visibility graph; above, each node only with its NEAR nearest (then doubled, at most
#: three times, when that finds no way), and the way found is pulled straight
EXACT_NODES = 800
NEAR = 16
#: a pruned graph's way is pulled straight over at most this many vertices ahead
_PULL = 16
#: segments tested per call of the spatial index (bounds the memory: each segment
#: with every part whose box it meets)
_CHUNK = 10_000
#: an obstacle whose bounding box lies farther than sight plus this (m) from every robot
#: of a group is out of its sight without its exact distance (GoalSetup.newly_seen):
#: far more than the rounding of a box's distance against GEOS's distance to the polygon
BOX_MARGIN = 1e-6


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
    #: each waypoint's speed as a fraction of its goal's (empty: all 1); the approach
    #: to the last goal slows down in steps (:func:`with_approach`)
    factors: tuple[float, ...] = ()

    def factor(self, k: int) -> float:
        return self.factors[k] if self.factors else 1.0


def with_approach(p: Plan, start: Sequence[float], distance: float, steps: int = APPROACH_STEPS,
                  floor: float = APPROACH_FLOOR) -> Plan:
    """``p`` with its last leg's final ``distance`` cut into ``steps`` pieces of falling
    speed: the piece that ends ``d`` before the goal runs at ``max(d_prev / distance,
    floor)`` of the goal's speed, so the leader comes to rest at its goal smoothly and its
    followers' prediction shift (``K_c v``, eq. 3.13) shrinks with it."""
    if distance <= 0 or not p.points:
        return p
    goal = np.asarray(p.points[-1])
    prev = np.asarray(p.points[-2] if len(p.points) > 1 else start[:2], dtype=float)
    leg = float(np.hypot(*(goal - prev)))
    if leg <= 0:
        return p
    u = (goal - prev) / leg
    pts = list(p.points[:-1])
    goal_of = list(p.goal_of[:-1])
    factors = list(p.factors[:-1]) if p.factors else [1.0] * len(pts)
    last = p.goal_of[-1]
    before = 1.0
    for j in range(steps, 0, -1):
        d = distance * j / steps  # this piece ends d before the goal
        if d < leg:
            q = goal - u * d
            pts.append((float(q[0]), float(q[1])))
            goal_of.append(last)
            factors.append(before)
        before = max(min(d, leg) / distance, floor)
    pts.append(p.points[-1])
    goal_of.append(last)
    factors.append(before)
    return Plan(tuple(pts), tuple(goal_of), p.length, tuple(factors))


def grow(polygons: Sequence[np.ndarray], clearance: float) -> BaseGeometry:
    """The union of the polygons grown by ``clearance`` (an empty geometry without any)."""
    if not len(polygons):
        return Polygon()
    shapes = shapely.buffer(np.array([Polygon(np.asarray(p, dtype=float)) for p in polygons]),
                            0)
    if clearance > 0:
        shapes = shapely.buffer(shapes, clearance, join_style="mitre",
                                mitre_limit=_MITRE_LIMIT)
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


class _Index:
    """The grown region's parts, each shrunk by ``_EPS`` (a segment may run along the
    boundary), in a spatial index (shapely's STRtree): a segment or point is tested
    against the few parts whose boxes it meets, not against the whole region."""

    def __init__(self, region: BaseGeometry) -> None:
        parts = shapely.get_parts(region) if not region.is_empty else np.array([])
        inner = shapely.buffer(parts, -_EPS) if len(parts) else parts
        self.parts = inner[~shapely.is_empty(inner)] if len(inner) else inner
        # each part prepared once (its own index of edges), so that the segments are
        # tested against it, not each segment prepared against the parts
        shapely.prepare(self.parts)
        self.tree = shapely.STRtree(self.parts)
        #: the exact visibility graph's pairs among the region's corners (those of
        #: :func:`_convex_vertices`, row-major as ``np.triu_indices``) that are free, worked
        #: out once (:meth:`corner_pairs`): every plan in the region tests only its start's
        #: and its goal's pairs
        self._corners: np.ndarray | None = None
        self._corner_ok: np.ndarray | None = None

    def corner_pairs(self, corners: np.ndarray) -> np.ndarray:
        """Whether each pair ``i < j`` of ``corners`` (``np.triu_indices`` order) sees
        each other: :meth:`free` of every pair, kept for the last corners asked."""
        if self._corners is not corners or self._corner_ok is None:
            i, j = np.triu_indices(len(corners), k=1)
            self._corner_ok = self.free(corners[i], corners[j])
            self._corners = corners
        return self._corner_ok

    def free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(len(a),) whether each segment a[k] -> b[k] misses the region's interior."""
        out = np.ones(len(a), dtype=bool)
        if len(self.parts) == 0:
            return out
        for lo in range(0, len(a), _CHUNK):
            hi = min(lo + _CHUNK, len(a))
            lines = np.asarray(shapely.linestrings(np.stack([a[lo:hi], b[lo:hi]], axis=1)))
            # the parts whose boxes each segment meets, then the exact test of those
            # pairs in one call, each part prepared (the same answers as the index's
            # ``predicate="intersects"``, which prepares every segment:
            # tests/test_navigation_visibility.py)
            line, part = self.tree.query(lines)
            hit = shapely.intersects(self.parts[part], lines[line])
            out[lo + line[hit]] = False
        return out

    def contains(self, pt: np.ndarray) -> bool:
        if len(self.parts) == 0:
            return False
        return bool(shapely.intersects_xy(self.parts, float(pt[0]), float(pt[1])).any())


def _escape(start: np.ndarray, region: BaseGeometry, index: _Index) -> list[tuple[float, float]]:
    """A start inside the grown region first steps to its nearest free point."""
    if region.is_empty or not index.contains(start):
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
    index, corners = _prepared(region)
    here = np.asarray(start[:2], dtype=float)
    pts = _escape(here, region, index)
    goal_of = [0] * len(pts)
    length = float(math.dist(here, pts[0])) if pts else 0.0
    if pts:
        here = np.asarray(pts[-1])
    for g, goal in enumerate(goals):
        name = fields[g] if fields else f"goals[{g}]"
        target = np.asarray(goal[:2], dtype=float)
        if index.contains(target):
            raise PlanningError(name, f"goal {tuple(float(c) for c in target)} lies within "
                                f"{clearance:g} m (the group's clearance) of an obstacle")
        leg, leg_len = _shortest(here, target, corners, index, name)
        pts.extend(leg)
        goal_of.extend([g] * len(leg))
        length += leg_len
        here = target
    return Plan(tuple(pts), tuple(goal_of), length)


def _dijkstra(n: int, i: np.ndarray, j: np.ndarray, w: np.ndarray) -> tuple[list[float],
                                                                            list[int]]:
    """Distances from node 0 and predecessors, stopping at node 1; ties broken by node
    number, so the path is the same every time."""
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
    return dist, prev


def _near_pairs(nodes: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Each node with its ``k`` nearest (the start and the goal with ``4 k``), as
    unique pairs ``i < j``."""
    from scipy.spatial import cKDTree

    tree = cKDTree(nodes)
    kk = min(k + 1, len(nodes))
    _, nb = tree.query(nodes, k=kk)
    rows = [np.repeat(np.arange(len(nodes)), kk), nb.ravel()]
    ends = min(4 * k + 1, len(nodes))
    _, nb2 = tree.query(nodes[:2], k=ends)
    rows[0] = np.concatenate([rows[0], np.repeat([0, 1], ends)])
    rows[1] = np.concatenate([rows[1], nb2.ravel()])
    a = np.minimum(rows[0], rows[1])
    b = np.maximum(rows[0], rows[1])
    keep = a != b
    key = np.unique(a[keep].astype(np.int64) * len(nodes) + b[keep])
    return key // len(nodes), key % len(nodes)


def _pull(path: np.ndarray, index: _Index) -> np.ndarray:
    """A polyline shortened by going straight to the farthest of the next ``_PULL``
    vertices in sight (a window: a long segment meets many boxes of the index)."""
    out = [0]
    while out[-1] < len(path) - 1:
        u = out[-1]
        later = np.arange(u + 1, min(u + 1 + _PULL, len(path)))
        ok = index.free(np.repeat(path[u][None], len(later), axis=0), path[later])
        out.append(int(later[ok].max()) if ok.any() else u + 1)
    return path[out]


def _exact_free(nodes: np.ndarray, corners: np.ndarray, index: _Index) -> np.ndarray:
    """``index.free`` of every pair ``i < j`` of ``nodes`` (the start, the goal, then
    ``corners``; ``np.triu_indices`` order), the start-goal pair known blocked: row-major,
    the start's pairs, the goal's, then the corners' among themselves, which are the same
    in every plan of the region and tested once (:meth:`_Index.corner_pairs`)."""
    n = len(nodes)
    ends = np.concatenate([np.zeros(n - 2, dtype=np.intp), np.ones(n - 2, dtype=np.intp)])
    others = np.concatenate([np.arange(2, n), np.arange(2, n)])
    return np.concatenate([[False], index.free(nodes[ends], nodes[others]),
                           index.corner_pairs(corners)])


def _shortest(a: np.ndarray, b: np.ndarray, corners: np.ndarray, index: _Index,
              name: str) -> tuple[list[tuple[float, float]], float]:
    if bool(index.free(a[None], b[None])[0]):
        return [(float(b[0]), float(b[1]))], float(np.hypot(*(b - a)))
    nodes = np.concatenate([a[None], b[None], corners])
    n = len(nodes)
    exact = n <= EXACT_NODES
    k = NEAR
    for _ in range(4):  # a pruned graph may miss a way: more neighbours, a bounded number
        if exact:
            i, j = np.triu_indices(n, k=1)
            ok = _exact_free(nodes, corners, index)
        else:
            i, j = _near_pairs(nodes, k)
            ok = index.free(nodes[i], nodes[j])
        i, j = i[ok], j[ok]
        w = np.hypot(*(nodes[j] - nodes[i]).T)
        dist, prev = _dijkstra(n, i, j, w)
        if exact or not math.isinf(dist[1]) or k >= n:
            break
        k *= 2
    if math.isinf(dist[1]):
        raise PlanningError(name, f"no way from {tuple(float(c) for c in a)} to "
                            f"{tuple(float(c) for c in b)} keeps the group's clearance from the "
                            "obstacles (a gap too narrow, or the goal enclosed)")
    path = []
    u = 1
    while u != 0:
        path.append((float(nodes[u, 0]), float(nodes[u, 1])))
        u = prev[u]
    if exact:
        return path[::-1], float(dist[1])
    pulled = _pull(np.array([tuple(a), *path[::-1]]), index)
    length = float(np.hypot(*np.diff(pulled, axis=0).T).sum())
    return [(float(x), float(y)) for x, y in pulled[1:]], length


def blocks(points: Sequence[Sequence[float]], start: Sequence[float],
           region: BaseGeometry) -> bool:
    """Whether the polyline ``start -> points...`` enters the interior of ``region``."""
    if region.is_empty or not points:
        return False
    line = np.array([tuple(start[:2]), *[tuple(p[:2]) for p in points]], dtype=float)
    return not bool(_prepared(region)[0].free(line[:-1], line[1:]).all())


class _LastFew:
    """What was made for the last ``size`` keys, each value beside the object it was
    made from: a key holds an ``id``, which Python reuses once that object is gone, so a
    hit counts only where the object is the same one."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._kept: dict[Any, tuple[Any, Any]] = {}

    def get(self, key: Any, owner: Any, make: Callable[[], Any]) -> Any:
        hit = self._kept.get(key)
        if hit is not None and hit[0] is owner:
            return hit[1]
        value = make()
        while len(self._kept) >= self.size:
            self._kept.pop(next(iter(self._kept)))
        self._kept[key] = (owner, value)
        return value


#: the spatial index and the convex corners of the last few grown regions: a replan
#: plans the offset footprint two or three times in the same region, and replicas of a
#: batch replan in the regions of the same obstacles
_PREPARED = _LastFew(16)


def _prepared(region: BaseGeometry) -> tuple[_Index, np.ndarray]:
    out: tuple[_Index, np.ndarray] = _PREPARED.get(
        id(region), region, lambda: (_Index(region), _convex_vertices(region)))
    return out


def footprint(slots: np.ndarray, group: np.ndarray, leader: int,
              radius: np.ndarray) -> tuple[float, float]:
    """The group's footprint across its direction of motion, for the slots as they are
    placed about the leader (the formation frame's +x is the direction of motion): its
    half-width about its own centre line (members' sideways offsets from the leader's
    slot, each widened by that member's radius) and where that centre line lies, as a
    sideways offset from the leader (left positive)."""
    members = np.flatnonzero(group == leader)
    lateral = slots[members, 1] - slots[leader, 1]
    lo = float((lateral - radius[members]).min())
    hi = float((lateral + radius[members]).max())
    return 0.5 * (hi - lo), 0.5 * (hi + lo)


def half_width(slots: np.ndarray, group: np.ndarray, leader: int, radius: np.ndarray) -> float:
    """The footprint's half-width about its own centre line (:func:`footprint`)."""
    return footprint(slots, group, leader, radius)[0]


def _left(d: np.ndarray) -> np.ndarray:
    return np.array([-d[1], d[0]])


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    """``np.allclose(a, b, atol=1e-9)`` of two finite points, in Python floats (the same
    operations: ``|a - b| <= atol + rtol |b|``, rtol 1e-5)."""
    return all(abs(x - y) <= 1e-9 + 1e-5 * abs(y)
               for x, y in zip(a.tolist(), b.tolist(), strict=True))


def _offset_route(start: Sequence[float], heading: float, goals: Sequence[Sequence[float]],
                  offset: float, clearance: float, fields: Sequence[str],
                  region: BaseGeometry) -> Plan:
    """The leader's way when the footprint's centre line runs ``offset`` to its left: the
    centre line is planned with the footprint's clearance, from the centre's place at the
    start to each goal moved by ``offset`` across the leg that arrives there (found by
    planning twice), and the leader's waypoints lie ``offset`` to the right of the
    centre's, along the bisector of the legs' normals at each bend: those points, and so
    the legs between them, stay within ``offset`` of the centre line, and the leader keeps
    ``clearance - |offset|`` from the obstacles."""
    here = np.asarray(start[:2], dtype=float)
    c0 = here + offset * _left(np.array([math.cos(heading), math.sin(heading)]))
    tg = [np.asarray(g[:2], dtype=float) for g in goals]
    shifted = list(tg)
    p = plan_route(c0, [tuple(q) for q in shifted], [], clearance, fields=fields, region=region)
    for _ in range(2):  # the leg arriving at each goal gives its shift
        pts = [c0, *[np.asarray(q) for q in p.points]]
        arrive = {}
        for k in range(1, len(pts)):
            d = pts[k] - pts[k - 1]
            n = float(np.hypot(*d))
            if n > 0:
                arrive[p.goal_of[k - 1]] = d / n
        moved = [tg[g] + offset * _left(arrive[g]) if g in arrive else tg[g]
                 for g in range(len(tg))]
        if all(_close(a, b) for a, b in zip(moved, shifted, strict=True)):
            break
        shifted = moved
        p = plan_route(c0, [tuple(q) for q in shifted], [], clearance, fields=fields,
                       region=region)
    cpts = [c0, *[np.asarray(q) for q in p.points]]
    legs = [cpts[k] - cpts[k - 1] for k in range(1, len(cpts))]
    normals = [_left(d / n) if (n := float(np.hypot(*d))) > 0 else None for d in legs]
    out: list[tuple[float, float]] = []
    goal_of: list[int] = []
    for k in range(1, len(cpts)):
        g = p.goal_of[k - 1]
        last = k == len(cpts) - 1 or p.goal_of[k] != g
        if last:  # a goal is where the leader itself is to be
            q = tg[g]
        else:
            # beside the centre's waypoint along the bisector of the two legs' normals,
            # ``offset`` from it: the leader's legs then stay within ``offset`` of the
            # centre line's (one point per bend, so the leader never steps back)
            n1 = normals[k - 1]
            n2 = normals[k] if k < len(normals) else None
            n1 = n2 if n1 is None else n1
            n2 = n1 if n2 is None else n2
            if n1 is None or n2 is None:
                continue
            m = n1 + n2
            mn = float(np.hypot(*m))
            side = m / mn if mn > 1e-9 else n1
            q = cpts[k] - offset * side
        if out and math.dist(out[-1], q) <= 1e-9:
            goal_of[-1] = g
            continue
        out.append((float(q[0]), float(q[1])))
        goal_of.append(g)
    length = float(sum(math.dist(a, b) for a, b in zip([tuple(here), *out], out,
                                                       strict=False)))
    return Plan(tuple(out), tuple(goal_of), length)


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
    approach: float = 0.0  # the leader slows down over this last stretch, m
    #: the footprint's centre line lies this far to the leader's left (negative: right), m
    offset: float = 0.0
    #: passing a narrow part as a column (None: the formation fits the whole way)
    narrowing: Narrowing | None = None
    #: the first plan's legs from arc length s0 to s1 at factor f of their speed: (s0, s1,
    #: f), for a plan from ``origin`` (the start); a replan from elsewhere has none
    span: tuple[float, float, float] | None = None
    origin: tuple[float, float] = (0.0, 0.0)
    #: each follower's slot about the leader's (formation frame: +x the direction of
    #: motion, m) and its radius, m; empty: the leader does not check them (a group that
    #: narrows into a column has other slots for a while)
    slot_offsets: tuple[tuple[float, float], ...] = ()
    slot_radii: tuple[float, ...] = ()
    #: ``path.frame: group``: the followers place their slots in the formation frame the
    #: leader keeps (:meth:`frame_next`), not in their own leaders' headings
    group_frame: bool = False

    @property
    def members(self) -> list[int]:
        """The group's robots, the leader first."""
        return [self.index, *self.followers]

    def region(self, known: frozenset[int]) -> BaseGeometry:
        """The obstacles ``known`` grown by the clearance (:func:`grow`; the last few
        kept, by the polygons, the clearance and the set)."""
        out: BaseGeometry = _REGIONS.get(
            (id(self.polygons), self.clearance, known), self.polygons,
            lambda: grow([self.polygons[k] for k in sorted(known)], self.clearance))
        return out

    def route(self, start: Sequence[float], first_goal: int, known: frozenset[int],
              heading: float = 0.0) -> Plan:
        """The plan from ``start`` (the leader heading ``heading``, radians; with the
        group's frame, the frame's heading) through goals ``first_goal``, ... (goal
        numbers kept), ending in the slowed approach. With the group's frame, a way whose
        first waypoint lies more than ``FRAME_FLIP`` from the frame's heading is planned
        for the footprint mirrored (the frame keeps its place while the leader turns
        round, so the leader then leads from the formation's other end)."""
        fields = [f"segments[{g}]" for g in range(first_goal, len(self.goals))]
        region = self.region(known)
        goals = self.goals[first_goal:]
        if abs(self.offset) <= _EPS:
            p = plan_route(start, goals, [], self.clearance, fields=fields, region=region)
        else:
            p = _offset_route(start, heading, goals, self.offset, self.clearance, fields,
                              region)
            if self.group_frame and p.points and frame_flips(start, p.points[0], heading):
                p = _offset_route(start, heading + math.pi, goals, -self.offset,
                                  self.clearance, fields, region)
        p = Plan(p.points, tuple(g + first_goal for g in p.goal_of), p.length)
        p = with_approach(p, start, self.approach)
        if self.span is not None and first_goal == 0 and math.dist(start[:2],
                                                                   self.origin) <= 1e-12:
            p = _slowed_span(p, start, *self.span)
        return p

    def rows(self, p: Plan, level: int) -> np.ndarray:
        """The plan as position-speed rows ``(x, y, speed)`` and a final park row, at
        ``level`` 0 (the goal speeds), 1 (slowed: ``slow_factor`` of them) or 2 (waiting:
        ``WAIT_FACTOR`` of them)."""
        out = np.zeros((len(p.points) + 1, 3))
        for k, pt in enumerate(p.points):
            out[k] = (pt[0], pt[1], self.asked_speed(p, k, level))
        last = self.goals[-1]
        out[-1] = (last[0] + PARK_OFFSET, last[1], 0.0)
        return out

    def newly_seen(self, known: frozenset[int], x: Any, y: Any) -> frozenset[int]:
        """Obstacles the leader did not know and now learns: within ``sight`` of the
        centre of a robot at ``(x, y)`` (arrays: the group's robots, the leader first;
        each follower reports what it sees to its leader as it reports its lag)."""
        if len(known) == len(self.polygons):
            return frozenset()
        todo = np.array([k for k in range(len(self.polygons)) if k not in known],
                        dtype=np.intp)
        xs = np.atleast_1d(np.asarray(x, dtype=float))
        ys = np.atleast_1d(np.asarray(y, dtype=float))
        # a polygon is no nearer to a robot than its bounding box: only those whose box
        # some robot has in sight (with a margin for the two computations' rounding)
        # need the exact distance, which is the cost of an exploring tick
        box = _boxes(self.polygons)[todo]
        dx = np.maximum(np.maximum(box[:, 0, None] - xs, xs - box[:, 2, None]), 0.0)
        dy = np.maximum(np.maximum(box[:, 1, None] - ys, ys - box[:, 3, None]), 0.0)
        reach = self.sight + BOX_MARGIN
        todo = todo[(dx * dx + dy * dy <= reach * reach).any(axis=1)]
        if not todo.size:
            return frozenset()
        pts = np.asarray(shapely.points(xs, ys), dtype=object)
        d = shapely.distance(_shapes(self.polygons)[todo][:, None], pts[None, :])
        return frozenset(todo[(d <= self.sight).any(axis=1)].tolist())

    def maybe_seen(self, unknown: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """(R,): for each replica (row), whether :meth:`newly_seen` can find something:
        some obstacle it does not know (``unknown`` (R, K)) has its bounding box within
        sight (plus ``BOX_MARGIN``) of a robot at ``x[r], y[r]`` (R, M: the group's robots,
        the leader first). The same arithmetic as :meth:`newly_seen`'s box step, so a row
        where this is false has no newly seen obstacle; where true, :meth:`newly_seen`
        decides (the exact distances). The robots of a replica are first taken together
        (their bounding box, a hair wider than sight from the obstacle's on each axis: it
        holds every pair the robot by robot test holds), and only those pairs tested
        robot by robot."""
        out = np.zeros(len(unknown), dtype=bool)
        cols = np.flatnonzero(unknown.any(axis=0))
        if not cols.size:
            return out
        box = _boxes(self.polygons)[cols]
        xs = np.asarray(x, dtype=float)
        ys = np.asarray(y, dtype=float)
        reach = self.sight + BOX_MARGIN
        pad = reach * (1.0 + 1e-6)
        # fmin and fmax pass over a NaN robot (which sees nothing) to the others
        gx0, gx1 = np.fmin.reduce(xs, axis=1), np.fmax.reduce(xs, axis=1)
        gy0, gy1 = np.fmin.reduce(ys, axis=1), np.fmax.reduce(ys, axis=1)
        pair = ((box[None, :, 0] - gx1[:, None] <= pad) & (gx0[:, None] - box[None, :, 2] <= pad)
                & (box[None, :, 1] - gy1[:, None] <= pad)
                & (gy0[:, None] - box[None, :, 3] <= pad) & unknown[:, cols])
        r, c = np.nonzero(pair)
        if not r.size:
            return out
        b, px, py = box[c], xs[r], ys[r]
        dx = np.maximum(np.maximum(b[:, 0, None] - px, px - b[:, 2, None]), 0.0)
        dy = np.maximum(np.maximum(b[:, 1, None] - py, py - b[:, 3, None]), 0.0)
        out[r[(dx * dx + dy * dy <= reach * reach).any(axis=1)]] = True
        return out

    def slowed_next(self, slowed: bool, lags: Sequence[float]) -> bool:
        """Hysteresis: slow once a follower lags more than ``distance``; full speed once
        every follower lags at most ``resume``."""
        if self.slow_distance is None or not lags:
            return False
        worst = max(lags)
        if not slowed:
            return worst > self.slow_distance
        return worst > self.slow_resume

    def slots_blocked(self, x: float, y: float, theta: float, known: frozenset[int]) -> bool:
        """Whether some follower's slot, placed about the leader at ``(x, y)`` heading
        ``theta`` (radians), lies within that follower's radius of an obstacle the
        leader knows (``known``): a robot there would overlap it, so the follower cannot
        reach its slot however long the leader waits for it."""
        if not self.slot_offsets or not known:
            return False
        c, s = math.cos(theta), math.sin(theta)
        off = np.asarray(self.slot_offsets, dtype=float)
        px = x + c * off[:, 0] - s * off[:, 1]
        py = y + s * off[:, 0] + c * off[:, 1]
        shapes = _shapes(self.polygons)[sorted(known)]
        d = shapely.distance(shapes[:, None], shapely.points(px, py)[None, :]).min(axis=0)
        return bool(np.any(d < np.asarray(self.slot_radii, dtype=float)))

    def frame_next(self, phi: float, flip: bool, theta: float, speed: float, dt: float,
                   first: Sequence[float] | None = None,
                   at: Sequence[float] = (0.0, 0.0),
                   toward: Sequence[float] | None = None, asked: float = 0.0,
                   turn: float = math.pi) -> tuple[float, bool]:
        """The group's formation frame after a tick (``path.frame: group``; docs/model.md,
        "The group's frame"): its heading ``phi`` (radians, world frame) turns toward
        the leader's heading ``theta`` (or its opposite, ``flip``) by at most
        ``FRAME_CURVATURE`` times the distance the leader moved (``|speed| dt``). A
        replan (``first``: its first waypoint, the leader at ``at``) sets ``flip`` to
        whether that waypoint lies more than ``FRAME_FLIP`` from ``phi``: the leader
        turns round and the frame keeps its place. A reversed frame turns toward the
        bearing from the leader to ``toward`` (its next waypoint) turned round instead,
        while that lies more than ``FRAME_AIM`` away: its group, ahead of the leader, is
        then placed along the leader's way, not along its heading, which swings as it
        meets its own group (the collisions at the passage, docs/model.md). While it
        turns so and the leader faces that waypoint (``turn``, the leader's
        :func:`turn_error` to it, at most ``WAIT_TURN``), the frame turns by at least the
        distance the leader's rows ask of it (``asked``, m/s, :meth:`asked_speed`), not
        only by the distance it manages: a leader leading from the rear is held up by
        its own followers ahead of it, in its way until the frame turns them out of it
        (docs/model.md, "The group's frame", the frame by the distance asked)."""
        if first is not None:
            flip = frame_flips(at, first, phi)
        aim = theta
        aimed = flip and toward is not None and math.dist(at[:2], toward[:2]) > FRAME_AIM
        if aimed:
            assert toward is not None
            aim = math.atan2(float(toward[1]) - float(at[1]), float(toward[0]) - float(at[0]))
        target = aim + math.pi if flip else aim
        step = math.remainder(target - phi, math.tau)
        if aimed and turn <= WAIT_TURN:  # held up by its own group, ahead of it
            speed = max(abs(speed), asked)
        lim = FRAME_CURVATURE * abs(speed) * dt
        return math.remainder(phi + max(-lim, min(lim, step)), math.tau), flip

    def asked_speed(self, p: Plan, off: int, level: int) -> float:
        """The speed the leader's rows ask of it at waypoint ``off`` of plan ``p`` at
        pace ``level`` (:meth:`rows`), m/s."""
        f = (1.0, self.slow_factor, WAIT_FACTOR)[int(level)]
        return self.speeds[p.goal_of[off]] * f * p.factor(off)

    def frame_swinging(self, phi: float, flip: bool, theta: float) -> bool:
        """Whether the group's frame (``path.frame: group``), heading ``phi``, is reversed
        and still more than ``FRAME_SWING`` from the leader's heading ``theta`` turned
        round (radians): it is swinging the group round its leader, as after the U-turn
        out of a dead end (docs/model.md, "The group's frame")."""
        return flip and abs(math.remainder(theta + math.pi - phi, math.tau)) > FRAME_SWING

    def frames_next(self, phi: np.ndarray, flip: np.ndarray, theta: np.ndarray,
                    speed: np.ndarray, dt: float, x: np.ndarray, y: np.ndarray,
                    px: np.ndarray, py: np.ndarray, asked: np.ndarray,
                    turn: np.ndarray) -> np.ndarray:
        """:meth:`frame_next` of many rows at once (no replan: ``first`` None; a replan
        sets its row's ``flip`` by :func:`frame_flips` before), each row's leader at
        ``(x, y)`` and its next waypoint at ``(px, py)``: the new headings, bit for bit
        the scalar rule's (the same IEEE operations, Python's ``math`` for atan2,
        remainder and dist)."""
        phi = np.asarray(phi, dtype=float)
        flip = np.asarray(flip, dtype=bool)
        aim = np.array(theta, dtype=float)
        aimed = np.zeros(len(phi), dtype=bool)
        fr = np.flatnonzero(flip)
        if fr.size:
            far = np.array(list(map(math.dist, zip(x[fr].tolist(), y[fr].tolist(), strict=True),
                                    zip(px[fr].tolist(), py[fr].tolist(), strict=True))))
            aimed[fr] = far > FRAME_AIM
            on = np.flatnonzero(aimed)
            if on.size:
                aim[on] = atan2s(py[on] - y[on], px[on] - x[on])
        target = np.where(flip, aim + math.pi, aim)
        step = remainders(target - phi)
        speed = np.asarray(speed, dtype=float)
        held = aimed & (turn <= WAIT_TURN)  # held up by its own group, ahead of it
        a = np.abs(speed)
        speed = np.where(held, np.where(asked > a, asked, a), speed)  # Python's max
        lim = FRAME_CURVATURE * np.abs(speed) * dt
        m = np.where(step < lim, step, lim)  # Python's min(lim, step)
        m = np.where(m > -lim, m, -lim)  # max(-lim, ...)
        return remainders(phi + m)

    def frames_swinging(self, phi: np.ndarray, flip: np.ndarray,
                        theta: np.ndarray) -> np.ndarray:
        """:meth:`frame_swinging` of many rows at once."""
        out = np.zeros(len(phi), dtype=bool)
        fr = np.flatnonzero(flip)
        if fr.size:
            out[fr] = np.abs(remainders(theta[fr] + math.pi - phi[fr])) > FRAME_SWING
        return out

    def pace(self, level: int, lags: Sequence[float], turn: float, waited: float,
             pose: tuple[float, float, float], known: frozenset[int],
             swinging: bool = False) -> int:
        """:meth:`level_next`, with whether the followers' slots about the leader's
        ``pose`` (x, y, heading in radians) are blocked by what it knows
        (:meth:`slots_blocked`, asked only when it can change the answer) and whether
        a reversed frame is swinging (``swinging``, :meth:`frame_swinging`)."""
        blocked = False
        if (not swinging and self.slow_distance is not None and lags
                and max(lags) > self.slow_resume and all(math.isfinite(lg) for lg in lags)):
            blocked = self.slots_blocked(pose[0], pose[1], pose[2], known)
        return self.level_next(level, lags, turn, waited, blocked, swinging)

    def level_next(self, level: int, lags: Sequence[float], turn: float,
                   waited: float, blocked: bool = False, swinging: bool = False) -> int:
        """The leader's speed level after a tick (0 full, 1 slowed, 2 waiting), from what
        its followers report (``lags``, :func:`follower_lag`), how far it must still
        turn toward its next waypoint (``turn``, radians, :func:`turn_error`) and how
        long ago its last wait began (``waited``, s; ``inf``: never).

        Waiting (hysteresis, like slowing down): once a follower reports more than
        ``WAIT_LAG`` times ``slow_down.distance`` (or sees none of its leaders) and the
        leader faces its way (within ``WAIT_TURN``: a leader turning round finishes its
        turn first), it stands still until every follower reports at most ``distance``
        (then it goes on at full speed: its followers re-form on the move, and the slow-down
        rule slows it again once one falls more than ``distance`` behind), for at most
        ``WAIT_MAX`` seconds (then it goes on slowed), and not again until
        it has gone on as long (a follower that cannot come back does not stop the group
        for good). Without ``slow_down`` it neither slows down nor waits.

        ``blocked``: some follower's slot about the leader lies in an obstacle it knows
        (:meth:`slots_blocked`). Then, while every follower still sees one of its
        leaders, the leader goes on at full speed: slowing down or waiting cannot bring
        that follower to its slot, only moving on, which takes the slots out of the
        obstacle, can (the followers' lags are then no measure of the group coming
        apart). A follower that sees none of its leaders is waited for as always.

        ``swinging``: the group's reversed frame is swinging the group round the leader
        (:meth:`frame_swinging`). Then too, while every follower sees one of its leaders,
        the leader goes on at full speed: the frame turns by the metre the leader
        travels, so the slots the followers lag behind move round it as the leader
        moves, and a slowed leader only turns the frame later (and, turning in place,
        turns itself at half the rate)."""
        if self.slow_distance is None:
            return 0
        worst = max(lags) if lags else 0.0
        if (blocked or swinging) and all(math.isfinite(lg) for lg in lags):
            return 0
        if level == 2:
            if worst <= self.slow_distance:
                return 0  # the group has closed up: it re-forms on the move
            return 2 if waited < WAIT_MAX else 1
        if (worst > WAIT_LAG * self.slow_distance and turn <= WAIT_TURN
                and waited >= 2 * WAIT_MAX):
            return 2
        return int(self.slowed_next(level == 1, lags))

    def level_rows(self, level: np.ndarray, lags: np.ndarray, turn: np.ndarray,
                   waited: np.ndarray, blocked: np.ndarray,
                   swinging: np.ndarray) -> np.ndarray:
        """:meth:`level_next` of many rows at once: ``level`` (R,), ``lags`` (R, F)
        (:func:`follower_lags`), ``turn``, ``waited``, ``blocked`` and ``swinging`` (R,);
        row r is ``level_next(level[r], list(lags[r]), ...)`` (the largest lag taken as
        Python's ``max`` takes it, a NaN first in a row kept, a later one passed over)."""
        level = np.asarray(level)
        out = np.zeros(len(level), dtype=np.int64)
        if self.slow_distance is None:
            return out
        sd = self.slow_distance
        nf = lags.shape[1]
        worst = _python_max(lags)
        finite = np.isfinite(lags).all(axis=1)
        if nf:
            out[:] = np.where(level == 1, worst > self.slow_resume, worst > sd)
        wait_now = (worst > WAIT_LAG * sd) & (turn <= WAIT_TURN) & (waited >= 2 * WAIT_MAX)
        out = np.where(wait_now, 2, out)
        at2 = np.where(worst <= sd, 0, np.where(waited < WAIT_MAX, 2, 1))
        out = np.where(level == 2, at2, out)
        return np.where((blocked | swinging) & finite, 0, out)

    def pace_rows(self, level: np.ndarray, lags: np.ndarray, turn: np.ndarray,
                  waited: np.ndarray, swinging: np.ndarray,
                  blocked: Callable[[int], bool]) -> np.ndarray:
        """:meth:`pace` of many rows at once: :meth:`level_rows`, with ``blocked(r)``
        (row r's :meth:`slots_blocked`) asked only of the rows where its answer can change
        the level (where :meth:`pace` asks it and the level without it is not 0)."""
        out = self.level_rows(level, lags, turn, waited, np.zeros(len(level), dtype=bool),
                              swinging)
        if self.slow_distance is None or not lags.shape[1]:
            return out
        need = ((out != 0) & ~swinging & (_python_max(lags) > self.slow_resume)
                & np.isfinite(lags).all(axis=1))
        for r in np.flatnonzero(need).tolist():
            if blocked(r):
                out[r] = 0
        return out

    def passed_near(self, x: np.ndarray, y: np.ndarray, w: np.ndarray,
                    nxt: np.ndarray) -> np.ndarray:
        """(R,): the rows where :meth:`passed` can be true, for a leader at ``(x, y)``,
        its next waypoint ``w`` (R, 2) and the one after ``nxt`` (R, 2; NaN where there is
        none of the same goal): within the clearance of the waypoint (a squared distance
        with a margin far above the rounding of ``math.hypot``) and not before it along
        the next leg. Where false :meth:`passed` is false; where true it decides."""
        dx = x - w[:, 0]
        dy = y - w[:, 1]
        bound = self.clearance * (1.0 + 1e-6)
        dot = dx * (nxt[:, 0] - w[:, 0]) + dy * (nxt[:, 1] - w[:, 1])
        return np.asarray(~np.isnan(nxt[:, 0]) & ~(dx * dx + dy * dy > bound * bound)
                          & ~(dot <= 0.0))

    def passed(self, x: float, y: float, p: Plan, off: int,
               known: frozenset[int] = frozenset()) -> bool:
        """Whether the leader at ``(x, y)`` has passed its next waypoint ``p.points[off]``
        without coming within the goal tolerance of it: it is within the group's
        clearance of it and beyond it along the leg after it (never the last goal), and
        its straight way on to the waypoint after keeps its own clearance (the group's
        less the footprint's offset) from every obstacle it knows (``known``). A
        waypoint planned from inside the grown region, close to an obstacle just learnt,
        may lie where the leader's avoid behavior keeps it from ever reaching; it would
        circle it. Skipped where the way on cuts a wall's end, it would head through
        the wall instead and be held against it."""
        if off + 1 >= len(p.points) or p.goal_of[off + 1] != p.goal_of[off]:
            return False
        w = p.points[off]
        nxt = p.points[off + 1]
        dx, dy = x - w[0], y - w[1]
        if math.hypot(dx, dy) > self.clearance:
            return False
        if dx * (nxt[0] - w[0]) + dy * (nxt[1] - w[1]) <= 0.0:
            return False
        if not known:
            return True
        own = max(self.clearance - abs(self.offset), 0.0)
        way = shapely.LineString([(x, y), (float(nxt[0]), float(nxt[1]))])
        near = shapely.dwithin(_shapes(self.polygons)[sorted(known)], way, own)
        return not bool(np.any(near))


#: a waiting leader's rows ask for no motion (speed 0: it holds, as at its last goal)
WAIT_FACTOR = 0.0
#: it waits while a follower reports more than this many ``slow_down.distance`` ...
WAIT_LAG = 2.0
#: ... once it faces its next waypoint within this (radians) ...
WAIT_TURN = math.radians(45.0)
#: ... for at most this long, s
WAIT_MAX = 15.0
#: the group's frame (``path.frame: group``) turns at most this much per metre its leader
#: travels, rad/m
FRAME_CURVATURE = 1.0 / 3.0
#: a replan whose first waypoint lies more than this (radians) from the frame's heading
#: turns the leader round in it (the frame keeps its place; the footprint is mirrored)
FRAME_FLIP = math.radians(90.0)
#: while a reversed frame is more than this (radians) from the leader's heading turned
#: round, it is still swinging its group round the leader: the leader goes on at full
#: speed (every follower seeing a leader), neither slowing down nor waiting
FRAME_SWING = math.radians(60.0)
#: a reversed frame turns toward the bearing of the leader's next waypoint while that
#: lies more than this far away (m), instead of toward the leader's heading
FRAME_AIM = 0.3


def frame_flips(start: Sequence[float], first: Sequence[float], phi: float) -> bool:
    """Whether a way from ``start`` whose first waypoint is ``first`` starts more than
    ``FRAME_FLIP`` from the frame's heading ``phi`` (radians)."""
    want = math.atan2(float(first[1]) - float(start[1]), float(first[0]) - float(start[0]))
    return abs(math.remainder(want - phi, math.tau)) > FRAME_FLIP


def turn_error(x: float, y: float, theta: float, point: Sequence[float]) -> float:
    """How far (radians, 0 to pi) a leader at ``(x, y)`` heading ``theta`` must turn to
    face ``point``."""
    want = math.atan2(float(point[1]) - y, float(point[0]) - x)
    return abs(math.remainder(want - theta, math.tau))


def turn_errors(x: np.ndarray, y: np.ndarray, theta: np.ndarray, px: np.ndarray,
                py: np.ndarray) -> np.ndarray:
    """:func:`turn_error` of many rows at once (each leader at ``(x, y)`` heading
    ``theta``, its point ``(px, py)``), bit for bit: the same IEEE operations, Python's
    ``math.atan2`` and ``math.remainder``."""
    want = atan2s(np.asarray(py, dtype=float) - y, np.asarray(px, dtype=float) - x)
    return np.asarray(np.abs(remainders(want - theta)), dtype=float)


def atan2s(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Elementwise ``math.atan2`` (the C library's, as the scalar rules use: numpy's
    arctan2 may take another implementation and differ in the last bit)."""
    return np.array(list(map(math.atan2, a.tolist(), b.tolist())), dtype=float)


def remainders(a: np.ndarray) -> np.ndarray:
    """Elementwise ``math.remainder(a, tau)``."""
    return np.array(list(map(math.remainder, a.tolist(), itertools.repeat(math.tau))),
                    dtype=float)


def _python_max(a: np.ndarray) -> np.ndarray:
    """(R,): each row's largest value as Python's ``max`` of the row takes it (a value
    replaces the running one only when greater: a NaN first is kept, a later one passed
    over); 0 for rows of no columns (:meth:`GoalSetup.level_next`'s empty lags)."""
    if not a.shape[1]:
        return np.zeros(len(a))
    cur = a[:, 0].copy()
    for c in range(1, a.shape[1]):
        col = a[:, c]
        cur = np.where(col > cur, col, cur)
    return cur


#: the grown regions of the last few (polygons, clearance, known set), by (id of the
#: polygons, clearance, set) (GoalSetup.region)
_REGIONS = _LastFew(64)


#: shapely polygons of the last few obstacle lists and their bounding boxes, by the
#: tuple's id
_SHAPES = _LastFew(8)


def _shapes(polygons: tuple[np.ndarray, ...]) -> np.ndarray:
    return _cached(polygons)[0]


def _boxes(polygons: tuple[np.ndarray, ...]) -> np.ndarray:
    """(K, 4) each polygon's bounding box: min x, min y, max x, max y."""
    return _cached(polygons)[1]


def _cached(polygons: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
    def make() -> tuple[np.ndarray, np.ndarray]:
        shapes = np.array([Polygon(p) for p in polygons], dtype=object)
        return shapes, np.array(shapely.bounds(shapes), dtype=float).reshape(len(polygons), 4)

    out: tuple[np.ndarray, np.ndarray] = _SHAPES.get(id(polygons), polygons, make)
    return out


#: the last few scenarios' setups (finding whether a group must narrow plans once):
#: id -> (the scenario, its JSON when it was planned, the setups)
_SETUPS: dict[int, tuple[Scenario, str, list[GoalSetup]]] = {}


def goal_setups(sc: Scenario) -> list[GoalSetup]:
    """The planning setup of every leader with a ``goal`` path, in robot order (kept for
    the last few scenarios, checked against the scenario's content)."""
    text = sc.model_dump_json()
    hit = _SETUPS.get(id(sc))
    if hit is not None and hit[0] is sc and hit[1] == text:
        return list(hit[2])
    out = _goal_setups(sc)
    while len(_SETUPS) >= 4:
        _SETUPS.pop(next(iter(_SETUPS)))
    _SETUPS[id(sc)] = (sc, text, out)
    return list(out)


def _check_simple(polygons: Sequence[np.ndarray]) -> None:
    """Refuse a polygon whose edges cross. The engine senses and collides with any
    polygon (inside by the even-odd rule), but the planner's set operations are only
    defined for simple ones: GEOS would fail, or repair the shape into another one."""
    rings = [shapely.LinearRing(p) for p in polygons]
    for j in np.flatnonzero(~shapely.is_simple(np.array(rings, dtype=object))):
        raise PlanningError(f"world.obstacles[{j}].polygon", "the edges cross each other; "
                            "goal paths plan round simple polygons only (vertices in order "
                            "around the boundary)")


def frame_roots(sc: Scenario) -> np.ndarray | None:
    """(N,): the robot whose formation frame each robot's radio messages carry: itself,
    or its group leader where that leader's goal path has ``frame: group`` (docs/model.md,
    "The group's frame"); None when no group has."""
    from .model import GoalPath

    # the table's paths, not its robots: a robot object per row of a million-robot
    # table costs more than the rest of the engine's build
    paths = sc.robot_table().paths()
    if not any(isinstance(p, GoalPath) and p.frame != "leader" for p in paths.values()):
        return None
    perfect = radio_perfect(sc)
    roots = [k for k, p in paths.items() if isinstance(p, GoalPath)
             and group_frame(p, len(sc.world.obstacles), perfect)]
    if not roots:
        return None
    group = np.asarray(group_leaders(sc), dtype=np.int64)
    out = np.arange(len(group), dtype=np.int64)
    on = np.isin(group, np.array(roots, dtype=np.int64))
    out[on] = group[on]
    return out


def radio_perfect(sc: Scenario) -> bool:
    """The scenario's radio is the perfect one (:func:`.events.radio_used` false) and
    on: ``communication.enabled``, and no event switches it (the frame ``frame: auto``
    turns to, :func:`group_frame`)."""
    from .events import radio_used

    return (sc.communication.enabled and not radio_used(sc)
            and not any(ev.communication is not None and ev.communication.on is not None
                        for ev in sc.events))


def group_frame(p: Any, n_obstacles: int, perfect: bool) -> bool:
    """Whether the followers of goal path ``p``'s leader place their slots in its group's
    frame (docs/model.md, "The group's frame"): ``frame: group``; or ``frame: auto``
    (the default) for an exploring leader, one that does not know every one of the
    scenario's ``n_obstacles`` obstacles from the start (``known`` other than ``all``),
    over the perfect radio, on (``perfect``, :func:`radio_perfect`). ``frame: leader``,
    and ``auto`` on a known map or over another radio: each follower places its slot in
    its own leader's heading."""
    if p.frame != "auto":
        return bool(p.frame == "group")
    if not perfect or p.known == "all":
        return False
    return p.known == "none" or not set(range(n_obstacles)) <= set(p.known)


def _goal_setups(sc: Scenario) -> list[GoalSetup]:
    from .events import radio_used
    from .formation import formation_slots
    from .model import GoalPath
    from .obstacles import obstacle_polygons

    polys = tuple(np.asarray(p, dtype=float) for p in obstacle_polygons(sc))
    n_file = len(sc.world.obstacles)
    walls = frozenset(range(n_file, len(polys)))
    slots = formation_slots(sc)
    group = np.asarray(group_leaders(sc))
    radius = np.array([sc.physics_of(r).diameter / 2 for r in sc.robots])
    if any(isinstance(r.path, GoalPath) for r in sc.robots):
        _check_simple(polys[:n_file])
    radio, perfect = radio_used(sc), radio_perfect(sc)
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
        if p.frame == "group" and radio:
            raise PlanningError(f"robots[{k}].path.frame", "'group' needs the perfect radio "
                                "(communication: no range, occlusion, latency, loss or "
                                "fallback, and no event changing them)")
        width, offset = footprint(slots, group, k, radius)
        if p.clearance is not None:  # given: about the leader's own track
            width, offset = p.clearance, 0.0
        else:
            width += p.margin
        sd = p.slow_down
        setup = GoalSetup(
            index=k,
            goals=tuple((float(g.to[0]), float(g.to[1])) for g in p.segments),
            speeds=tuple(float(g.speed) for g in p.segments),
            clearance=float(width),
            sight=float(p.sight if p.sight is not None else sc.sensing.obstacle.range),
            replan=p.replan,
            slow_distance=None if sd is None else sd.distance,
            slow_resume=0.0 if sd is None else sd.resume,
            slow_factor=1.0 if sd is None else sd.factor,
            polygons=polys,
            known0=known,
            followers=tuple(int(j) for j in np.flatnonzero(group == k) if j != k),
            approach=float(p.approach),
            offset=float(offset),
            slot_offsets=tuple((float(slots[j, 0] - slots[k, 0]), float(slots[j, 1] - slots[k, 1]))
                               for j in np.flatnonzero(group == k) if j != k),
            group_frame=group_frame(p, n_file, perfect),
            slot_radii=tuple(float(radius[j]) for j in np.flatnonzero(group == k) if j != k),
        )
        if p.narrow and p.clearance is None and setup.followers:
            setup = _narrowed(sc, setup, slots, radius, p.margin)
        out.append(setup)
    return out


# --------------------------------------------------------------------------- narrowing
#: the group slows to this fraction of the goal speed from re-forming into a column until
#: it has re-formed after the narrow part
NARROW_FACTOR = 0.5
#: the column forms this far (plus its length) before the narrow part and stays this far
#: (plus its length) after it, m
NARROW_ROOM = 2.0
#: the switch back comes this many times later than the plan's speeds bring the leader
#: to its place
NARROW_LATE = 1.2


@dataclass(frozen=True)
class Narrowing:
    """A column's follow records and the times (s) the group switches to it and back."""

    column: tuple[tuple[int, int, float], ...]  # (robot id, leader id, distance) each
    restore: tuple[tuple[int, tuple[tuple[int, float, float, float], ...]], ...]
    into: float
    back: float
    footprint: float  # the formation's own clearance, m


def _narrowed(sc: Scenario, setup: GoalSetup, slots: np.ndarray, radius: np.ndarray,
              margin: float) -> GoalSetup:
    """``setup`` as planned for a column when no way keeps the formation's footprint but
    one keeps a single robot's (else unchanged: a way for the formation, or none at all,
    which the planner then reports)."""
    pose = sc.robots[setup.index].pose
    try:
        first_plan(setup, pose, setup.index)
        return setup
    except PlanningError:
        pass
    members = [setup.index, *setup.followers]
    col = dataclasses.replace(setup, clearance=float(radius[members].max() + margin),
                              offset=0.0)
    try:
        p = first_plan(col, pose, setup.index)
    except PlanningError:
        return setup
    pts = np.array([pose[:2], *p.points], dtype=float)
    seg = np.diff(pts, axis=0)
    lens = np.hypot(seg[:, 0], seg[:, 1])
    arc = np.concatenate([[0.0], np.cumsum(lens)])
    # samples every 0.05 m along the way: where the obstacles come nearer than the
    # formation's clearance is the narrow part
    s = np.arange(0.0, arc[-1], 0.05)
    k = np.clip(np.searchsorted(arc, s, side="right") - 1, 0, len(lens) - 1)
    t = (s - arc[k]) / np.where(lens[k] > 0, lens[k], 1.0)
    q = pts[k] + seg[k] * t[:, None]
    shapes = shapely.union_all([Polygon(setup.polygons[j]) for j in sorted(setup.known0)])
    d = shapely.distance(shapes, shapely.points(q))
    tight = np.flatnonzero(d < setup.clearance)
    if not len(tight):
        return setup
    gap = 2.0 * float(radius[members].max()) + sc.controller.avoid.influence + 0.2
    order = sorted(members[1:], key=lambda j: (-(slots[j, 0] - slots[setup.index, 0]), j))
    ids = [sc.robots[j].id for j in [setup.index, *order]]
    length = gap * len(order)
    s_in = max(float(s[tight[0]]) - length - NARROW_ROOM, 0.0)
    s_out = min(float(s[tight[-1]]) + length + NARROW_ROOM, float(arc[-1]))
    p = _slowed_span(p, pose, s_in, s_out, NARROW_FACTOR)
    speeds = np.array([col.speeds[g] * p.factor(j) for j, g in enumerate(p.goal_of)])
    full = _arc_times(np.array([pose[:2], *p.points]), speeds)
    # back a fifth later than the plan's own speeds bring the leader there (room for
    # waiting on its followers)
    slow = full.copy()
    slow[1] *= NARROW_LATE
    restore = tuple((sc.robots[j].id, tuple((f.robot, f.distance, f.angle, f.weight)
                                            for f in sc.robots[j].follow)) for j in order)
    return dataclasses.replace(col, narrowing=Narrowing(
        column=tuple((ids[m + 1], ids[m], gap) for m in range(len(order))),
        restore=restore, into=float(np.interp(s_in, full[0], full[1])),
        back=float(np.interp(s_out, slow[0], slow[1])), footprint=setup.clearance),
        span=(s_in, s_out, NARROW_FACTOR), origin=(float(pose[0]), float(pose[1])),
        slot_offsets=(), slot_radii=())


def _arc_times(pts: np.ndarray, speeds: np.ndarray) -> np.ndarray:
    """(2, k+1): arc length and the time the leader reaches each vertex at ``speeds``."""
    lens = np.hypot(*np.diff(pts, axis=0).T)
    return np.stack([np.concatenate([[0.0], np.cumsum(lens)]),
                     np.concatenate([[0.0], np.cumsum(lens / speeds)])])


def _slowed_span(p: Plan, start: Sequence[float], s0: float, s1: float, f: float) -> Plan:
    """``p`` with waypoints added at arc lengths ``s0`` and ``s1`` and the legs between
    them at ``f`` times their speed."""
    pts = [np.asarray(start[:2], dtype=float), *[np.asarray(q) for q in p.points]]
    out: list[tuple[float, float]] = []
    goal_of: list[int] = []
    factors: list[float] = []
    here = 0.0
    for j in range(1, len(pts)):
        a, b = pts[j - 1], pts[j]
        n = float(np.hypot(*(b - a)))
        for cut in (s0, s1):
            if here < cut < here + n - 1e-9:
                q = a + (b - a) * ((cut - here) / n)
                out.append((float(q[0]), float(q[1])))
                goal_of.append(p.goal_of[j - 1])
                factors.append(p.factor(j - 1) * (f if cut == s1 else 1.0))
        mid = here + n  # the leg's end: slowed when the leg ends within the span
        out.append(p.points[j - 1])
        goal_of.append(p.goal_of[j - 1])
        factors.append(p.factor(j - 1) * (f if s0 < mid <= s1 + 1e-9 else 1.0))
        here = mid
    return Plan(tuple(out), tuple(goal_of), p.length, tuple(factors))


def narrowing_events(sc: Scenario) -> list[Any]:
    """The formation events of every group that passes a narrow part as a column:
    into the column, then back to the scenario's follow records (engine and reference
    schedule them with the scenario's own events)."""
    from .events import Event

    out = []
    for s in goal_setups(sc):
        n = s.narrowing
        if n is None:
            continue
        out.append(Event.model_validate({"at": n.into, "formation": {"follow": {
            rid: [{"robot": lead, "distance": d, "angle": 180.0}]
            for rid, lead, d in n.column}}}))
        out.append(Event.model_validate({"at": n.back, "formation": {"follow": {
            rid: [{"robot": a, "distance": d, "angle": g, "weight": w} for a, d, g, w in recs]
            for rid, recs in n.restore}}}))
    return out


def first_plan(setup: GoalSetup, start: Sequence[float], robot: int) -> Plan:
    """The plan at tick 0; a :class:`PlanningError` names the robot's path field."""
    try:
        return setup.route(start, 0, setup.known0, math.radians(start[2]))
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


def follower_lags(points: np.ndarray, visible: np.ndarray, follower_of: np.ndarray,
                  followers: Sequence[int]) -> np.ndarray:
    """:func:`follower_lag` of every replica at once: (R, F), row r that of ``points[r]``
    (E, 2) and ``visible[r]`` (E,) (max is exact, so each row holds the same numbers)."""
    R, E = visible.shape
    out = np.full((R, len(followers)), -math.inf)
    lookup = {int(f): k for k, f in enumerate(followers)}
    slot = np.array([lookup.get(int(f), -1) for f in follower_of], dtype=np.intp)
    mine = slot >= 0
    if E and mine.any():
        # the edges grouped by follower (stable), each group's largest in one reduceat
        edges = np.flatnonzero(mine)
        edges = edges[np.argsort(slot[edges], kind="stable")]
        cols, starts = np.unique(slot[edges], return_index=True)
        d3 = np.hypot(points[:, edges, 0], points[:, edges, 1])
        vals = np.where(visible[:, edges], d3, -math.inf)
        out[:, cols] = np.maximum.reduceat(vals, starts, axis=1)
    out[out == -math.inf] = math.inf  # sees none of its leaders
    return out


def check_goal_paths(sc: Scenario) -> list[str]:
    """Problems of the goal paths, by field path: a goal no way leads to, within the
    clearance of an obstacle, or an unknown obstacle index. The loader calls this after
    the model's validation (``scenario.loader.validate_mapping``), so that ``validate``
    and ``run`` agree; the model itself never plans."""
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
