"""Warnings for setups that validate but cannot work as written.

A valid scenario may still ask for the impossible: a leader's path faster than its
wheels allow (the actuator caps it without a word, docs/model.md "From force to
wheels"), robots that start inside an obstacle or overlapping each other (contacts
from step 0, counted as collisions), or a follower that starts farther from every
one of its leaders than the robot sensor reaches (it sees nobody until the others
come close). None of these is an error: the run is well defined, and some
experiments want exactly that. :func:`scenario_warnings` says so in words that
name the field; the command line prints them on stderr and ``robosquad run`` keeps
them in ``metrics.json`` under ``warnings``.
"""

from __future__ import annotations

import math

import numpy as np

from .model import GoalPath, PositionSpeedPath, PositionTimePath, Scenario, SpeedTimePath
from .obstacles import obstacle_polygons

#: at most this many warnings of one kind are spelled out; the rest are counted
MAX_PER_KIND = 5
#: beyond this many robot pairs closer than the largest diameter, overlaps are counted
MAX_PAIRS = 1_000_000
#: up to this many robots, every pair is a candidate (no spatial index)
ALL_PAIRS = 1000


def _capped(items: list[str], what: str) -> list[str]:
    if len(items) <= MAX_PER_KIND:
        return items
    rest = len(items) - MAX_PER_KIND
    return [*items[:MAX_PER_KIND], f"... and {rest} more {what}"]


def path_speed_warnings(sc: Scenario) -> list[str]:
    """Path segments whose speed needs a wheel faster than ``max_wheel_speed``.

    A speed-time segment (v, omega) needs wheels ``|v| + |omega| d / 2`` (the wheel
    speeds ``v -+ omega d / 2`` of 4.3.3); a position-speed segment its cruise speed; a
    position-time segment the length of its leg over its time; a goal its speed.
    """
    out = []
    table = sc.robot_table()
    for k, p in table.paths().items():
        r = table[k]
        phys = sc.physics_of(r)
        bound = phys.max_wheel_speed
        need: list[tuple[float, str]] = []  # per segment: wheel speed needed, its words
        if isinstance(p, SpeedTimePath):
            for st in p.segments:
                w = math.radians(st.turn_rate)
                need.append((abs(st.speed) + abs(w) * phys.diameter / 2,
                             f"speed {st.speed:g} m/s at {st.turn_rate:g} deg/s"))
        elif isinstance(p, PositionSpeedPath | GoalPath):
            need = [(ps.speed, f"speed {ps.speed:g} m/s") for ps in p.segments]
        else:
            assert isinstance(p, PositionTimePath)
            x, y = float(r.pose[0]), float(r.pose[1])
            for pt in p.segments:
                leg = math.hypot(pt.to[0] - x, pt.to[1] - y)
                need.append((leg / pt.time, f"{leg:.3g} m in {pt.time:g} s"))
                x, y = float(pt.to[0]), float(pt.to[1])
        for j, (speed, what) in enumerate(need):
            if speed > bound * (1 + 1e-9):
                out.append(
                    f"robots[{k}].path.segments[{j}]: {what} needs a wheel speed of "
                    f"{speed:.3g} m/s, more than max_wheel_speed {bound:g} m/s; robot {r.id} "
                    "will be slower than its path"
                )
    return _capped(out, "path segments too fast for the wheels")


def _segment_distance(px: np.ndarray, py: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance of each point to the polygon's boundary."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    ab = b - a
    length2 = np.maximum((ab**2).sum(axis=1), 1e-300)
    dx = px[:, None] - a[None, :, 0]
    dy = py[:, None] - a[None, :, 1]
    t = np.clip((dx * ab[None, :, 0] + dy * ab[None, :, 1]) / length2[None, :], 0.0, 1.0)
    ex = dx - t * ab[None, :, 0]
    ey = dy - t * ab[None, :, 1]
    dist: np.ndarray = np.sqrt(ex**2 + ey**2).min(axis=1)
    return dist


def _inside(px: np.ndarray, py: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd rule: whether each point lies inside the polygon."""
    inside = np.zeros(len(px), dtype=bool)
    n = len(poly)
    for i in range(n):
        x0, y0 = poly[i]
        x1, y1 = poly[(i + 1) % n]
        crosses = (y0 > py) != (y1 > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
        inside ^= crosses & (px < xc)
    return inside


def start_overlap_warnings(sc: Scenario) -> list[str]:
    """Robots whose disc starts inside or across an obstacle polygon (walls included),
    and pairs of robots whose discs overlap at the start."""
    if not sc.robots:
        return []
    table = sc.robot_table()
    xy = np.array(table.pose[:, :2], dtype=float)
    radii = sc.physics_columns()["diameter"] / 2
    ids = table.ids.tolist()
    n_file = len(sc.world.obstacles)
    in_poly = []
    for m, poly in enumerate(obstacle_polygons(sc)):
        inside = _inside(xy[:, 0], xy[:, 1], poly)
        touching = inside | (_segment_distance(xy[:, 0], xy[:, 1], poly) < radii)
        name = f"world.obstacles[{m}]" if m < n_file else "a wall of world.bounds"
        for k in np.flatnonzero(touching):
            how = "inside" if inside[k] else "overlapping"
            in_poly.append(f"robots[{k}] (id {ids[k]}) starts {how} {name}")
    pairs = []
    # candidate pairs: all of them for a small team; for a large one from a k-d tree
    # (closer than the largest diameter), each then tested against its own two radii,
    # so every overlapping pair is found without comparing all N^2; a pile of robots
    # in one place is counted, not listed, so the work stays bounded whatever the input
    reach = 2.0 * float(radii.max())
    if len(xy) <= ALL_PAIRS:
        cand = np.stack(np.triu_indices(len(xy), 1), axis=-1)
    else:
        # scipy.spatial costs about 0.2 s to import: only the large teams pay it
        from scipy.spatial import cKDTree

        tree = cKDTree(xy)
        near = (int(tree.count_neighbors(tree, reach)) - len(xy)) // 2
        if near > MAX_PAIRS:
            return _capped(in_poly, "robots starting in obstacles") + [
                f"{near} pairs of robots start closer than the largest diameter ({reach:g} m)"
                " to each other; many of them overlap (not listed one by one)"]
        cand = tree.query_pairs(reach, output_type="ndarray")
    if len(cand):
        i, j = cand[:, 0], cand[:, 1]
        gap = np.hypot(xy[j, 0] - xy[i, 0], xy[j, 1] - xy[i, 1])
        hit = gap < radii[i] + radii[j]
        for a, b in zip(i[hit].tolist(), j[hit].tolist(), strict=True):
            a, b = min(a, b), max(a, b)
            pairs.append(
                f"robots[{a}] (id {ids[a]}) and robots[{b}] (id {ids[b]}) start overlapping"
            )
    pairs.sort()
    return _capped(in_poly, "robots starting in obstacles") + _capped(
        pairs, "overlapping pairs"
    )


def sensor_range_warnings(sc: Scenario) -> list[str]:
    """Followers that start beyond ``sensing.robot.range`` of every one of their leaders."""
    reach = sc.sensing.robot.range
    table = sc.robot_table()
    pose = table.pose
    lead = table.index_of_leader
    follower = table.follower
    count = table.follow_count
    out: list[str] = []
    if not len(follower):
        return out
    # a screen in array passes, then each follower it leaves, robot by robot
    gap = np.hypot(pose[lead, 0] - pose[follower, 0], pose[lead, 1] - pose[follower, 1])
    starts = table.follow_ptr[:-1][count > 0]
    nearest = np.full(len(table), np.inf)
    nearest[count > 0] = np.minimum.reduceat(gap, starts)
    for k in np.flatnonzero((count > 0) & (nearest > reach * (1 - 1e-9))).tolist():
        r = table[k]
        gaps = [
            math.hypot(float(pose[lead[e], 0]) - r.pose[0], float(pose[lead[e], 1]) - r.pose[1])
            for e in range(int(table.follow_ptr[k]), int(table.follow_ptr[k + 1]))
        ]
        if min(gaps) > reach:
            leaders = ", ".join(str(f.robot) for f in r.follow)
            out.append(
                f"robots[{k}].follow: robot {r.id} starts {min(gaps):.3g} m from its nearest "
                f"leader (of {leaders}), beyond sensing.robot.range {reach:g} m; it sees no "
                "leader at the start"
            )
    return _capped(out, "followers out of sensor range")


def scenario_warnings(sc: Scenario) -> list[str]:
    """Every warning for ``sc``, in the order: path speeds, overlaps, sensor range."""
    return path_speed_warnings(sc) + start_overlap_warnings(sc) + sensor_range_warnings(sc)
