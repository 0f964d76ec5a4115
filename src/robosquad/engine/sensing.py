"""What each robot senses, in its own frame (thesis 3.2.3 B, 4.3.1).

Robot sensors give distance d1 and bearing alpha of each leader within range and
in line of sight; obstacle sensors give distance and bearing of the nearest point
of every obstacle (and, optionally, every other robot) within range; the compass
gives the robot's own heading. All with noise drawn from the replica's streams.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import bearing, point_segment_sq, to_frame, wrap_angle
from .neighbors import NeighborCache
from .team import NoiseLevels, Team


def compass(team: Team, theta: np.ndarray, noise: NoiseLevels, streams) -> np.ndarray:
    """Measured heading: Gaussian error, then quantization to n directions."""
    h = theta
    if noise.any("compass_sd"):
        h = h + noise.compass_sd[:, None] * streams["compass"].take_fixed(team.n)
    n = team.compass_directions
    if n:
        step = 2.0 * np.pi / n
        h = np.round(h / step) * step
    return wrap_angle(h)


@dataclass
class LeaderReadings:
    """Per edge (R, E): true and measured leader distance/bearing, and visibility."""

    d1: np.ndarray
    alpha: np.ndarray
    in_range: np.ndarray
    visible: np.ndarray
    d1_measured: np.ndarray
    alpha_measured: np.ndarray


def sense_leaders(
    team: Team, x, y, theta, layout: NeighborCache, pairs, noise: NoiseLevels, streams
):
    f, l = team.edge_follower, team.edge_leader
    E = team.n_edges
    c, s = np.cos(theta)[:, f], np.sin(theta)[:, f]  # per robot, then per edge
    bx, by = to_frame(x[:, l] - x[:, f], y[:, l] - y[:, f], c, s)
    d1 = np.hypot(bx, by)
    alpha = bearing(bx, by)
    in_range = d1 <= team.robot_range
    occluded = np.zeros_like(in_range)
    if team.occlusion and E:
        occluded = line_of_sight_blocked(team, x, y, layout, pairs, in_range)
    visible = in_range & ~occluded
    if noise.any("robot_distance_sd", "robot_angle_sd"):
        z = streams["robot_sensor"].take_fixed(2 * E)
        d1m = np.maximum(d1 + noise.robot_distance_sd[:, None] * z[:, :E], 0.0)
        am = alpha + noise.robot_angle_sd[:, None] * z[:, E:]
    else:
        d1m, am = d1, alpha
    return LeaderReadings(d1, alpha, in_range, visible, d1m, am)


def line_of_sight_blocked(
    team: Team, x, y, layout: NeighborCache, pairs, in_range: np.ndarray
) -> np.ndarray:
    """(R, E): the segment between follower and leader centres is cut by an obstacle
    polygon or passes within another robot's radius (4.3.2 B, occlusion)."""
    f, l = team.edge_follower, team.edge_leader
    R, E = in_range.shape
    blocked = np.zeros((R, E), dtype=bool)
    rep, e = np.nonzero(in_range)
    if len(rep) == 0:
        return blocked
    px, py = x[rep, f[e]], y[rep, f[e]]
    qx, qy = x[rep, l[e]], y[rep, l[e]]
    mx, my = 0.5 * (px + qx), 0.5 * (py + qy)
    half = 0.5 * np.hypot(qx - px, qy - py)
    polys = team.polygons
    if polys.count:
        m, k = polys.near(mx, my, half)
        if len(m):
            hit = polys.blocks(px[m], py[m], qx[m], qy[m], k)
            blocked[rep[m[hit]], e[m[hit]]] = True
    # Another robot k can only block the sight line f -> l if it is within
    # d1 + R_k of f; for edges up to the pair radius, f's pair list holds every
    # candidate together with its offset from f, so no positions are gathered.
    rmax = float(team.radius.max())
    ex, ey = qx - px, qy - py
    length = 2.0 * half
    safe = np.where(length > 0, length, 1.0)
    ux = np.where(length > 0, ex / safe, 1.0)
    uy = np.where(length > 0, ey / safe, 0.0)
    short = length + rmax <= pairs.radius
    idx = np.flatnonzero(short)
    ms, ps = pairs.of(rep[idx] * x.shape[1] + f[e[idx]])
    ms = idx[ms]
    near = np.flatnonzero(pairs.d[ps] < length[ms] + rmax)  # cheap cut before the exact test
    ms, ps = ms[near], ps[near]
    ks = pairs.j[ps]
    rx, ry = pairs.dx[ps], pairs.dy[ps]
    along = rx * ux[ms] + ry * uy[ms]
    perp = ry * ux[ms] - rx * uy[ms]
    t = np.clip(along, 0.0, length[ms])
    d2 = (along - t) ** 2 + perp * perp
    r2 = team.radius**2
    hit = (d2 < (r2[0] if team.uniform_radius else r2[ks])) & (ks != l[e[ms]])
    blocked[rep[ms[hit]], e[ms[hit]]] = True
    if not short.all():
        lg = np.flatnonzero(~short)
        m, k = layout.near_points(rep[lg], mx[lg], my[lg], half[lg] + rmax)
        m = lg[m]
        keep = (k != f[e[m]]) & (k != l[e[m]])
        m, k = m[keep], k[keep]
        if len(m):
            d2, _, _ = point_segment_sq(x[rep[m], k], y[rep[m], k], px[m], py[m], qx[m], qy[m])
            hit = d2 < team.radius[k] ** 2
            blocked[rep[m[hit]], e[m[hit]]] = True
    return blocked


@dataclass
class ObstacleReadings:
    """Flat list of readings, sorted by (replica, robot, obstacle key).

    Obstacle keys: polygon k -> k, robot j -> K + j. Distances are from the sensing
    robot's centre to the obstacle's nearest point, bearings in its frame.
    """

    rep: np.ndarray
    robot: np.ndarray
    key: np.ndarray
    distance: np.ndarray
    bearing: np.ndarray


def sense_obstacles(
    team: Team, x, y, theta, pairs, noise: NoiseLevels, streams
) -> ObstacleReadings:
    R, N = x.shape
    K = team.polygons.count
    rng = team.obstacle_range
    parts_rep, parts_i, parts_key, parts_d, parts_dx, parts_dy = [], [], [], [], [], []
    if team.detect_robots:
        rj = team.radius[0] if team.uniform_radius else team.radius[pairs.j]
        surf = np.maximum(pairs.d - rj, 0.0)  # inside j's disc: its nearest point is 0 away
        ok = np.flatnonzero(surf <= rng)
        parts_rep.append(pairs.rep[ok])
        parts_i.append(pairs.i[ok])
        parts_key.append(K + pairs.j[ok])
        parts_d.append(surf[ok])
        parts_dx.append(pairs.dx[ok])
        parts_dy.append(pairs.dy[ok])
    if K:
        polys = team.polygons
        m, k = polys.near(x.ravel(), y.ravel(), np.full(x.size, rng))
        rep, i = np.divmod(m, N)
        px, py = x[rep, i], y[rep, i]
        dist, qx, qy, inside = polys.nearest(px, py, k)
        dist = np.where(inside, 0.0, dist)
        ok = dist <= rng
        sign = np.where(inside, -1.0, 1.0)  # inside: the obstacle lies away from the exit
        parts_rep.append(rep[ok])
        parts_i.append(i[ok])
        parts_key.append(k[ok])
        parts_d.append(dist[ok])
        parts_dx.append((sign * (qx - px))[ok])
        parts_dy.append((sign * (qy - py))[ok])
    if not parts_rep:
        z = np.zeros(0)
        zi = np.zeros(0, dtype=np.int64)
        return ObstacleReadings(zi, zi, zi, z, z)
    rep = np.concatenate(parts_rep)
    i = np.concatenate(parts_i)
    key = np.concatenate(parts_key)
    dist = np.concatenate(parts_d)
    dx = np.concatenate(parts_dx)
    dy = np.concatenate(parts_dy)
    if len(parts_rep) > 1:
        # two runs, each already sorted: a stable sort merges them in linear time
        order = np.argsort((rep * N + i) * (K + N) + key, kind="stable")
        rep, i, key = rep[order], i[order], key[order]
        dist, dx, dy = dist[order], dx[order], dy[order]
    c, s = np.cos(theta)[rep, i], np.sin(theta)[rep, i]
    fx, fy = to_frame(dx, dy, c, s)
    bearing_ = bearing(fx, fy)
    if noise.any("obstacle_distance_sd", "obstacle_angle_sd"):
        counts = np.bincount(rep, minlength=R)
        z = streams["obstacle_sensor"].take_ragged(2 * counts).reshape(-1, 2)
        dist = np.maximum(dist + noise.obstacle_distance_sd[rep] * z[:, 0], 0.0)
        bearing_ = bearing_ + noise.obstacle_angle_sd[rep] * z[:, 1]
    return ObstacleReadings(rep, i, key, dist, bearing_)
