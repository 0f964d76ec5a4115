"""Motor-schema behaviours: each returns a force vector in the robot's frame.

* keep formation (eqs. 3.7-3.11), with dynamic prediction (3.12-3.15) and several
  leaders combined by a weighted mean (3.3);
* leader heading and speed, communicated or estimated (3.16-3.22);
* goal behaviour of group leaders (4.3.2 A, three path modes);
* avoid obstacle: repulsive potential and local-minimum escape (4.3.2 C, D).
"""

from __future__ import annotations

import numpy as np

from .geometry import to_frame, wrap_angle
from .team import PATH_POSITION_SPEED, PATH_POSITION_TIME, PATH_SPEED_TIME, Team


def communicated(team: Team, heading_measured, v, noise, streams):
    """beta from the two compass headings (+ uniform error) and the leader's speed."""
    f, l = team.edge_follower, team.edge_leader
    beta = heading_measured[:, l] - heading_measured[:, f]
    if noise.any("orientation_error"):
        beta = beta + noise.orientation_error[:, None] * streams["communication"].take_fixed(
            team.n_edges
        )
    return wrap_angle(beta), v[:, l]


def estimated(team: Team, bx, by, visible, prev, prev_valid, beta_prev, odo):
    """Leader heading and speed from two consecutive measurements (eqs. 3.16-3.22).

    The previous measurement A (frame {1}) is moved into the current frame {2} with
    the follower's own odometry (a, b, theta): A' = Rot(-theta) Trans(-a, -b) A
    (3.16, 3.19, 3.20). beta = atan2(B - A') (3.21); speed = |B - A'| / dt (3.22
    with the thesis' missing division by dt restored). When |B - A'| is below the
    stationary threshold, or there is no previous measurement, the leader is taken
    as standing still and beta keeps its previous value turned by the follower's
    own rotation (its heading in the world is unchanged).
    """
    f = team.edge_follower
    a, b, th = odo[:, f, 0], odo[:, f, 1], odo[:, f, 2]
    c, s = np.cos(odo[..., 2])[:, f], np.sin(odo[..., 2])[:, f]  # per robot, then per edge
    ax = prev[..., 0] * c + prev[..., 1] * s - (a * c + b * s)  # 3.19
    ay = -prev[..., 0] * s + prev[..., 1] * c + (a * s - b * c)  # 3.20
    dx, dy = bx - ax, by - ay
    step = np.hypot(dx, dy)
    moving = visible & prev_valid & (step > team.stationary)
    beta_hold = wrap_angle(beta_prev - th)
    beta = np.where(moving, np.arctan2(dy, dx), beta_hold)  # 3.21
    speed = np.where(moving, step / team.dt, 0.0)  # 3.22 / dt
    return beta, speed


def keep_formation(team: Team, bx, by, beta, v_leader, predict_edge):
    """Per-edge force toward the desired point P (eqs. 3.7-3.11, 3.14-3.15); also P
    itself and the prediction shift d_c.

    P = d2 (cos(beta + gamma), sin(beta + gamma)) + B + d_c (cos beta, sin beta),
    with B = d1 (cos alpha, sin alpha) the leader in the follower frame and
    d_c = K_c v_l when prediction is on. |F| = F_max min(d3 / r, 1) along P.
    """
    f = team.edge_follower
    d2, g = team.edge_d2, team.edge_gamma
    dc = np.where(predict_edge, team.k_c[f] * v_leader, 0.0)  # 3.12-3.13
    px = d2 * np.cos(beta + g) + bx + dc * np.cos(beta)  # 3.7 / 3.14
    py = d2 * np.sin(beta + g) + by + dc * np.sin(beta)  # 3.8 / 3.15
    d3 = np.hypot(px, py)  # 3.9
    scale = team.f_max / np.maximum(d3, team.r_ctrl)  # 3.11 along psi = atan2(py, px)
    return px * scale, py * scale, px, py, dc


def combine_leaders(team: Team, fx, fy, visible, held):
    """Weighted mean over visible leaders (3.3, normalized by the sum of weights);
    with none visible, the last formation force is held (4.3.2 B)."""
    R, E = fx.shape
    N = team.n
    idx = (np.arange(R)[:, None] * N + team.edge_follower).ravel()
    w = np.where(visible, team.edge_weight, 0.0).ravel()
    den = np.bincount(idx, weights=w, minlength=R * N).reshape(R, N)
    nx = np.bincount(idx, weights=w * fx.ravel(), minlength=R * N).reshape(R, N)
    ny = np.bincount(idx, weights=w * fy.ravel(), minlength=R * N).reshape(R, N)
    seen = den > 0
    safe = np.where(seen, den, 1.0)
    out = np.where(seen[..., None], np.stack([nx / safe, ny / safe], axis=-1), held)
    return out, seen


def goal(team: Team, t: float, x, y, theta, seg_idx, seg_start):
    """Goal force of group leaders (4.3.2 A) and the updated segment bookkeeping.

    speed-time: hold (v, omega) per segment; the force asks for centre velocity
    (v, l omega), which the actuator turns into exactly (v, omega).
    position-time: head for the point at distance / time-left.
    position-speed: head for the point at the cruise speed (slower on arrival).
    A point counts as reached within the goal tolerance; then the next segment.
    """
    R, N = x.shape
    mode = team.path_mode
    ux = np.zeros((R, N))
    uy = np.zeros((R, N))
    # speed-time: the segment follows from the clock alone
    st = mode == PATH_SPEED_TIME
    if st.any():
        k = np.count_nonzero(team.seg_end_time <= t, axis=1)  # (N,)
        active = st & (k < team.seg_count)
        kk = np.minimum(k, team.seg.shape[1] - 1)
        rows = np.arange(N)
        v = team.seg[rows, kk, 0]
        w = team.seg[rows, kk, 1]
        ux = np.where(active, v, ux)
        uy = np.where(active, team.turn_length * w, uy)
    pos = (mode == PATH_POSITION_TIME) | (mode == PATH_POSITION_SPEED)
    if pos.any():
        rows = np.arange(N)
        kk = np.minimum(seg_idx, team.seg.shape[1] - 1)
        gx = team.seg[rows, kk, 0]
        gy = team.seg[rows, kk, 1]
        dist = np.hypot(gx - x, gy - y)
        reached = pos & (seg_idx < team.seg_count) & (dist < team.goal_tolerance)
        seg_idx = np.where(reached, seg_idx + 1, seg_idx)
        seg_start = np.where(reached, t, seg_start)
        kk = np.minimum(seg_idx, team.seg.shape[1] - 1)
        gx = team.seg[rows, kk, 0]
        gy = team.seg[rows, kk, 1]
        p3 = team.seg[rows, kk, 2]
        dx, dy = gx - x, gy - y
        dist = np.hypot(dx, dy)
        left = p3 - (t - seg_start)
        speed = np.where(
            mode == PATH_POSITION_TIME,
            dist / np.maximum(left, team.dt),
            np.minimum(p3, dist / team.dt),
        )
        active = pos & (seg_idx < team.seg_count) & (dist > 0)
        c, s = np.cos(theta), np.sin(theta)
        fx, fy = to_frame(dx, dy, c, s)
        safe = np.where(dist > 0, dist, 1.0)
        ux = np.where(active, speed * fx / safe, ux)
        uy = np.where(active, speed * fy / safe, uy)
    gain = team.mass / team.dt
    fx, fy = gain * ux, gain * uy
    mag = np.hypot(fx, fy)
    cap = np.where(mag > team.f_max, team.f_max / np.where(mag > 0, mag, 1.0), 1.0)
    return np.stack([fx * cap, fy * cap], axis=-1), seg_idx, seg_start


def avoid(team: Team, readings, R: int):
    """Sum of repulsions from every sensed obstacle point (4.3.2 C).

    Each point at clearance c (measured distance minus own radius) pushes away with
    F_avoid_max * clip(1 - c / influence, 0, 1): the gradient of a quadratic
    potential that vanishes at the influence distance and is largest at contact.
    Also returns the nearest reading's bearing per robot (NaN when none).
    """
    N = team.n
    g = readings.rep * N + readings.robot
    clear = readings.distance - team.radius[readings.robot]
    mag = team.avoid_max * np.clip(1.0 - clear / team.avoid_influence, 0.0, 1.0)
    fx = -mag * np.cos(readings.bearing)
    fy = -mag * np.sin(readings.bearing)
    sx = np.bincount(g, weights=fx, minlength=R * N).reshape(R, N)
    sy = np.bincount(g, weights=fy, minlength=R * N).reshape(R, N)
    nearest = np.full(R * N, np.nan)
    if len(g):
        # readings are sorted by robot: the first reading at its robot's minimum
        # distance is the nearest (ties: the lowest obstacle key)
        new_group = np.ones(len(g), dtype=bool)
        new_group[1:] = g[1:] != g[:-1]
        starts = np.flatnonzero(new_group)
        low = np.minimum.reduceat(readings.distance, starts)
        gid = np.cumsum(new_group) - 1
        at_min = np.flatnonzero(readings.distance == low[gid])
        first = np.ones(len(at_min), dtype=bool)
        first[1:] = gid[at_min][1:] != gid[at_min][:-1]
        sel = at_min[first]
        nearest[g[sel]] = readings.bearing[sel]
    return np.stack([sx, sy], axis=-1), nearest.reshape(R, N)


def escape(team: Team, attraction, repulsion, nearest_bearing, side, avoid_on):
    """Local-minimum escape (4.3.2 D).

    A robot stagnates when repulsion is on and the total force is below
    ``stagnation_ratio`` times the attraction. It then picks a side, away from the
    nearest obstacle (the side of the attraction opposite to it), and adds a force
    perpendicular to the attraction toward that side, until the direction it is
    drawn to (the attraction, not the body heading: a differential-drive robot turns
    in place at once, so its heading clears long before its path does) is at least
    ``clear_angle`` off the nearest obstacle's bearing, or no obstacle is sensed.
    """
    has = ~np.isnan(nearest_bearing)
    nb = np.where(has, nearest_bearing, 0.0)
    a = np.hypot(attraction[..., 0], attraction[..., 1])
    pull = np.arctan2(attraction[..., 1], attraction[..., 0])
    clear = ~has | (a == 0) | (np.abs(wrap_angle(pull - nb)) >= team.clear_angle)
    side = np.where((side != 0) & clear, 0.0, side)
    rep_mag = np.hypot(repulsion[..., 0], repulsion[..., 1])
    total = attraction + repulsion
    tmag = np.hypot(total[..., 0], total[..., 1])
    stuck = (
        (side == 0) & avoid_on & has & (rep_mag > 0) & (a > 0) & (tmag < team.stagnation_ratio * a)
    )
    cross = attraction[..., 0] * np.sin(nb) - attraction[..., 1] * np.cos(nb)
    side = np.where(stuck, np.where(cross > 0, -1.0, 1.0), side)
    side = np.where(avoid_on, side, 0.0)
    safe = np.where(a > 0, a, 1.0)
    ax = np.where(a > 0, attraction[..., 0] / safe, 1.0)
    ay = np.where(a > 0, attraction[..., 1] / safe, 0.0)
    force = (side * team.escape_force)[..., None] * np.stack([-ay, ax], axis=-1)
    return force, side
