"""The compiled parts of the built-in laws: neighbor following's per-robot stage
(thesis ch. 3-4) and the behaviors' sum (goal, avoid, escape; eq. 4.1) that the
baselines share with it.

:func:`nf_stage` is the stage neighbor following offers the engine
(:class:`robosquad.law.Fused`): the engine's fused tick inlines it between its own
sense and act stages, and :meth:`NeighborFollowing.command` runs the very same
function over the split tick's percepts (:func:`robosquad.engine.tick.law_kernel`),
so both paths give the same bits.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numba import prange

from ..engine.jit import DIGEST as ENGINE_DIGEST
from ..engine.jit import njit, variant
from ..engine.kernels import (
    AVOID_INFLUENCE,
    AVOID_MAX,
    BLIND_DEAD_RECKON,
    BLIND_HOLD,
    BLIND_HOLD_WORLD,
    BLIND_MODE,
    BLIND_TICKS,
    CLEAR_ANGLE,
    DT,
    ESCAPE_FORCE,
    EST_WINDOW,
    F_MAX,
    K_C,
    MASS,
    R_CTRL,
    RADIUS,
    REPAIR_TICKS,
    SETTLE,
    STAGNATION,
    STATIONARY,
    SW_AVOID,
    SW_COMMUNICATION,
    SW_FOLLOW,
    SW_GOAL,
    SW_PREDICTION,
    W_AVOID,
    W_GOAL,
    arctan2,
    complete_reading,
    norm,
    wrap_angle,
)

jit = njit(_nrt=False, inner=True)  # called by compiled code only (no Python wrappers)
#: the same, inlined by LLVM at every call (see robosquad.engine.kernels.inlined)
inlined = njit(_nrt=False, inner=True, forceinline=True)


# --------------------------------------------------------------------------- behaviors
# the per-robot rules of neighbor following (thesis ch. 3-4), compiled
@inlined
def estimate_leader(bx, by, visible, prev_x, prev_y, prev_valid, beta_prev, a, b, th, c, s, sc):
    """Leader heading and speed from two consecutive measurements (eqs. 3.16-3.22);
    (a, b, th) the follower's odometry, c, s = cos th, sin th."""
    x1p = prev_x * c + prev_y * s - (a * c + b * s)  # eq. 3.19
    y1p = -prev_x * s + prev_y * c + (a * s - b * c)  # eq. 3.20
    dx = bx - x1p
    dy = by - y1p
    moved = norm(dx, dy)
    if visible and prev_valid and moved > sc[STATIONARY]:
        return arctan2(dy, dx), moved / sc[DT]  # 3.21; 3.22 with the missing / dt
    # standing still: its world heading is unchanged, beta turns by our own rotation
    return wrap_angle(beta_prev - th), 0.0


@inlined
def to_current_frame(px, py, a, b, c, s):
    """A point of the previous tick's frame in the current one, the robot having moved
    by the odometry (a, b, theta), c, s = cos theta, sin theta (eqs. 3.19-3.20)."""
    return px * c + py * s - (a * c + b * s), -px * s + py * c + (a * s - b * c)


@jit
def estimate_window(r, e, bx, by, visible, hist, count, o_hist, o_count, tick, beta_prev, a, b,
                    th, c, s, sc):
    """Leader heading and speed from a least-squares line through its last sightings
    (the thesis' "two or more" measurements, 3.16-3.22 generalized): the stored ones
    moved into the current frame by odometry (3.19-3.20), plus this one when visible;
    the slope of x(t), y(t) is the leader's velocity in the current frame. Keeps the
    last ``hist.shape[2]`` sightings for the next tick."""
    W = hist.shape[2]
    n = count[r, e]
    keep = n
    if visible:
        keep = min(n + 1, W)
    skip = n + (1 if visible else 0) - keep  # the oldest are dropped
    q = 0
    st = 0.0
    sx = 0.0
    sy = 0.0
    for k in range(n):
        x1, y1 = to_current_frame(hist[r, e, k, 0], hist[r, e, k, 1], a, b, c, s)
        if k >= skip:
            o_hist[r, e, q, 0] = x1
            o_hist[r, e, q, 1] = y1
            o_hist[r, e, q, 2] = hist[r, e, k, 2]
            q += 1
    if visible:
        o_hist[r, e, q, 0] = bx
        o_hist[r, e, q, 1] = by
        o_hist[r, e, q, 2] = tick
        q += 1
    o_count[r, e] = q
    for k in range(q, W):
        o_hist[r, e, k, 0] = 0.0
        o_hist[r, e, k, 1] = 0.0
        o_hist[r, e, k, 2] = 0.0
    if not visible or q < 2:
        return wrap_angle(beta_prev - th), 0.0
    for k in range(q):
        st += o_hist[r, e, k, 2]
        sx += o_hist[r, e, k, 0]
        sy += o_hist[r, e, k, 1]
    mt = st / q
    mx = sx / q
    my = sy / q
    stt = 0.0
    stx = 0.0
    sty = 0.0
    for k in range(q):
        dt_k = o_hist[r, e, k, 2] - mt
        stt += dt_k * dt_k
        stx += dt_k * (o_hist[r, e, k, 0] - mx)
        sty += dt_k * (o_hist[r, e, k, 1] - my)
    vx = stx / stt  # per tick
    vy = sty / stt
    step = norm(vx, vy)
    if step > sc[STATIONARY]:
        return arctan2(vy, vx), step / sc[DT]
    return wrap_angle(beta_prev - th), 0.0


@inlined
def formation_force(bx, by, beta, v_lead, d2, cos_g, sin_g, k_c, predict, sc):
    """Force toward the desired point P (3.7-3.11), shifted by d_c = K_c v_l (3.12-3.15).

    cos(beta + gamma) and sin(beta + gamma) by the angle-sum rule from beta's and the
    slot's (fixed) cosine and sine: two libm calls per edge instead of four.
    """
    dc = k_c * v_lead if predict else 0.0
    cb = math.cos(beta)
    sb = math.sin(beta)
    cbg = cb * cos_g - sb * sin_g
    sbg = sb * cos_g + cb * sin_g
    px = d2 * cbg + bx + dc * cb  # 3.7 / 3.14
    py = d2 * sbg + by + dc * sb  # 3.8 / 3.15
    d3 = norm(px, py)  # 3.9
    scale = sc[F_MAX] / max(d3, sc[R_CTRL])  # 3.11 along psi = atan2(py, px) (3.10)
    return px * scale, py * scale, px, py, dc


@inlined
def goal_force(ux, uy, mass, sc):
    """A velocity demand u needs the force m u / dt, capped at F_max."""
    gain = mass / sc[DT]
    fx = gain * ux
    fy = gain * uy
    mag = norm(fx, fy)
    if mag > sc[F_MAX]:
        cap = sc[F_MAX] / mag
        fx *= cap
        fy *= cap
    return fx, fy


@njit(_nrt=False, inline="always")
def avoid_reach(i, rp, sc):
    """How far robot i's avoid behavior reads an obstacle reading in full: a reading
    measuring beyond radius + influence pushes with exactly zero (the offer's
    ``reading_reach``, see :class:`robosquad.law.Fused`); its bearing is asked for
    only when it may be the nearest one an escape needs (:func:`combine_behaviors`)."""
    return rp[i, RADIUS] + sc[AVOID_INFLUENCE]


@inlined
def avoid_force(dist, bear, start, count, radius, sc):
    """Sum of repulsions (4.3.2 C), the nearest reading's bearing (NaN: none) and the
    number of deferred readings (bearing NaN, beyond :func:`avoid_reach`: they push with
    zero, and they are left out of the nearest)."""
    sx = 0.0
    sy = 0.0
    nd = np.inf
    nb = np.nan
    deferred = 0
    for q in range(start, start + count):
        if bear[q] != bear[q]:
            deferred += 1
            continue
        clear = dist[q] - radius
        mag = sc[AVOID_MAX] * min(max(1.0 - clear / sc[AVOID_INFLUENCE], 0.0), 1.0)
        if mag != 0.0:  # adding a signed zero changes no sum: skip its cos and sin
            sx += -mag * math.cos(bear[q])
            sy += -mag * math.sin(bear[q])
        if dist[q] < nd:  # first reading wins a tie (key order)
            nd = dist[q]
            nb = bear[q]
    return sx, sy, nb, deferred


@njit(_nrt=False, inline="always")
def nearest_bearing(r, i, readings):
    """The bearing of robot i's nearest reading (first of equal distances, NaN: none),
    deferred readings completed (:func:`robosquad.engine.kernels.complete_reading`)."""
    nd = np.inf
    nb = np.nan
    for q in range(readings[3], readings[3] + readings[4]):
        d, b = complete_reading(readings, r, i, q)
        if d < nd:
            nd = d
            nb = b
    return nb


@inlined
def escape(ax, ay, rx, ry, nearest, side, avoid_on, sc):
    """Local-minimum escape (4.3.2 D): a sideways push, latched until clear."""
    has = not math.isnan(nearest)
    nb = nearest if has else 0.0
    a = norm(ax, ay)
    if side != 0.0:
        if not has or a == 0.0:
            side = 0.0
        elif abs(wrap_angle(arctan2(ay, ax) - nb)) >= sc[CLEAR_ANGLE]:
            side = 0.0
    rep = norm(rx, ry)
    total = norm(ax + rx, ay + ry)
    if side == 0.0 and avoid_on and has and rep > 0 and a > 0 and total < sc[STAGNATION] * a:
        cross = ax * math.sin(nb) - ay * math.cos(nb)
        side = -1.0 if cross > 0 else 1.0
    if not avoid_on:
        side = 0.0
    if a > 0:
        ux, uy = ax / a, ay / a
    else:
        ux, uy = 1.0, 0.0
    mag = side * sc[ESCAPE_FORCE]
    return mag * -uy, mag * ux, side



#: names the compiled tick built around :func:`nf_stage` in numba's cache: it changes
#: with this file and with the engine's compiled sources
DIGEST = hashlib.sha256(ENGINE_DIGEST.encode()
                        + Path(__file__).read_bytes()).hexdigest()[:12]


@njit(_nrt=False, inline="always")
def nf_stage(r, i, tick, ux, uy, heading, readings, percepts, memory, memory_out, static,
             info):
    """Neighbor following's stage in the engine's per-robot signature
    (:class:`robosquad.law.Fused`): the memory tuples in
    :attr:`NeighborFollowing.MEMORY`'s order."""
    d1m, am, _inr, vis, beta_c, v_c, odo, hold = percepts
    held, prev_meas, prev_valid, beta_mem, esc, reck, blind_t, held_hd, hist, hist_n = memory
    (o_held, o_prev_meas, o_prev_valid, o_beta_mem, o_esc, o_reck, o_blind_t, o_held_hd,
     o_hist, o_hist_n) = memory_out
    return nf_robot(r, i, ux, uy, readings, heading, tick,
                    (d1m, am, vis, beta_c, v_c, odo, hold),
                    (held, prev_meas, prev_valid, beta_mem, esc),
                    (o_held, o_prev_meas, o_prev_valid, o_beta_mem, o_esc),
                    (reck, blind_t, held_hd, hist, hist_n),
                    (o_reck, o_blind_t, o_held_hd, o_hist, o_hist_n), static, info)


@njit(_nrt=False, inline="always")
def nf_robot(r, i, ux, uy, readings, heading, tick, percepts, memory, memory_out, blind_mem,
             blind_out, static, info):
    """Neighbor following for robot i of replica r: keep formation with prediction and
    estimation over its leaders (3.7-3.22, 3.3), the blind rule (4.3.2 B), goal, avoid,
    escape, summed (4.1). Returns the total force and whether a leader was seen.

    The arrays come in tuples (few arguments, so numba can inline the call):
    percepts (d1m, am, vis, beta_c, v_c, odo, hold); its obstacle readings as the stage gets
    them (:class:`robosquad.law.Fused`, with the sixth entry of ``reading_reach``);
    memory and memory_out (held, prev_meas, prev_valid, beta_mem, esc); blind_mem and
    blind_out (reckoned, blind_ticks, held_heading, history, history_count); static
    (rp, sc, sw, has_leaders, estart, ed2, egcs, eweight); info (i_form, i_goal,
    i_avoid, i_esc, i_pp, i_beta, i_shift). ``heading`` is the robot's compass reading
    (used by the hold-world rule only).
    """
    d1m, am, vis, beta_c, v_c, odo, hold = percepts
    held, prev_meas, prev_valid, beta_mem, esc = memory
    o_held, o_prev_meas, o_prev_valid, o_beta_mem, o_esc = memory_out
    reck, blind_t, held_hd, hist, hist_n = blind_mem
    o_reck, o_blind_t, o_held_hd, o_hist, o_hist_n = blind_out
    rp, sc, sw, has_leaders, estart, ed2, egcs, eweight = static
    i_form, i_goal, i_avoid, i_esc, i_pp, i_beta, i_shift = info
    a_odo, b_odo, th_odo = odo[r, i, 0], odo[r, i, 1], odo[r, i, 2]
    c_odo = math.cos(th_odo)  # once per robot, for all its edges (3.19-3.20)
    s_odo = math.sin(th_odo)
    comm = sw[i, SW_COMMUNICATION]
    predict = sw[i, SW_PREDICTION]
    k_c = rp[i, K_C]
    mode = sc[BLIND_MODE]
    window = sc[EST_WINDOW] > 1.0
    wsum = 0.0
    nx = 0.0
    ny = 0.0
    wsum_r = 0.0  # the same over the dead-reckoned leaders (used only when blind)
    rx = 0.0
    ry = 0.0
    wsum_f = 0.0  # the same over the visible fallback links (used only when re-attached)
    fbx = 0.0
    fby = 0.0
    still = True  # every visible leader at rest, its desired point within settle
    for e in range(estart[i], estart[i + 1]):
        bx = d1m[r, e] * math.cos(am[r, e])  # a = d1 cos alpha (3.3)
        by = d1m[r, e] * math.sin(am[r, e])  # b = d1 sin alpha (3.4)
        if window:
            beta_e, v_e = estimate_window(r, e, bx, by, vis[r, e], hist, hist_n, o_hist,
                                          o_hist_n, tick, beta_mem[r, e], a_odo, b_odo, th_odo,
                                          c_odo, s_odo, sc)
        else:
            beta_e, v_e = estimate_leader(bx, by, vis[r, e], prev_meas[r, e, 0],
                                          prev_meas[r, e, 1], prev_valid[r, e], beta_mem[r, e],
                                          a_odo, b_odo, th_odo, c_odo, s_odo, sc)
        # a silent radio (NaN: the leader failed) leaves the follower its own estimate
        comm_e = comm and beta_c[r, e] == beta_c[r, e]
        if comm_e:
            beta = beta_c[r, e]
            vl = v_c[r, e]
        else:
            beta = beta_e
            vl = v_e
        fx, fy, px, py, dc = formation_force(bx, by, beta, vl, ed2[e], egcs[e, 0], egcs[e, 1], k_c,
                                             predict, sc)
        i_pp[r, e, 0] = px
        i_pp[r, e, 1] = py
        if eweight[e] > 0.0 and vis[r, e] and (vl * sc[DT] > sc[STATIONARY]
                                                or norm(px, py) >= sc[SETTLE]):
            still = False
        i_beta[r, e] = beta
        i_shift[r, e] = dc
        if vis[r, e]:
            o_prev_meas[r, e, 0] = bx
            o_prev_meas[r, e, 1] = by
            wk = eweight[e]
        else:
            o_prev_meas[r, e, 0] = prev_meas[r, e, 0]
            o_prev_meas[r, e, 1] = prev_meas[r, e, 1]
            wk = 0.0
        o_prev_valid[r, e] = vis[r, e]
        o_beta_mem[r, e] = beta_e
        if eweight[e] < 0.0:
            # a fallback link (packed with its weight negated): measured and estimated
            # like a follow record, but summed apart and never dead-reckoned
            if vis[r, e]:
                wsum_f -= wk
                fbx -= wk * fx
                fby -= wk * fy
            continue
        # multiple neighbour following (3.3): sum(W_i F_i) / sum(W_i), visible only
        wsum += wk
        nx += wk * fx
        ny += wk * fy
        if mode == BLIND_DEAD_RECKON:
            if vis[r, e]:  # the leader as last seen, and how it moved then
                o_reck[r, e, 0] = bx
                o_reck[r, e, 1] = by
                o_reck[r, e, 2] = beta
                o_reck[r, e, 3] = vl
                o_reck[r, e, 4] = 1.0
            elif reck[r, e, 4] != 0.0:
                # hidden: its last position moved into this frame by our own odometry
                # (3.19-3.20), then on along its heading at its speed for one tick;
                # by radio (if on) the heading and speed are today's
                qx, qy = to_current_frame(reck[r, e, 0], reck[r, e, 1], a_odo, b_odo, c_odo,
                                          s_odo)
                if comm_e:
                    bd = beta
                    vd = vl
                else:
                    bd = wrap_angle(reck[r, e, 2] - th_odo)
                    vd = reck[r, e, 3]
                o_reck[r, e, 0] = qx + vd * sc[DT] * math.cos(bd)
                o_reck[r, e, 1] = qy + vd * sc[DT] * math.sin(bd)
                o_reck[r, e, 2] = bd
                o_reck[r, e, 3] = vd
                o_reck[r, e, 4] = 1.0
                gx_, gy_, _, _, _ = formation_force(o_reck[r, e, 0], o_reck[r, e, 1], bd, vd,
                                                    ed2[e], egcs[e, 0], egcs[e, 1], k_c,
                                                    predict, sc)
                wsum_r += eweight[e]
                rx += eweight[e] * gx_
                ry += eweight[e] * gy_
            # else: never seen, nothing to reckon from (o_reck starts as a copy)
    seen = wsum > 0
    if seen:
        ffx = nx / wsum
        ffy = ny / wsum
        o_held[r, i, 0] = ffx
        o_held[r, i, 1] = ffy
        if mode == BLIND_HOLD_WORLD:  # the only rule that reads it
            o_held_hd[r, i] = heading
        o_blind_t[r, i] = 0.0
    else:  # blind (4.3.2 B)
        o_held[r, i, 0] = held[r, i, 0]
        o_held[r, i, 1] = held[r, i, 1]
        o_blind_t[r, i] = blind_t[r, i] + 1.0
        if wsum_f > 0 and o_blind_t[r, i] > sc[REPAIR_TICKS]:
            # unseen too long: re-attached to the visible fallback links (eq. 3.3 over
            # them), until a follow record's leader is seen again
            ffx = fbx / wsum_f
            ffy = fby / wsum_f
        elif mode == BLIND_HOLD:  # the last formation force, as the body frame had it
            ffx = held[r, i, 0]
            ffy = held[r, i, 1]
        elif mode == BLIND_HOLD_WORLD:  # the same force, fixed in the compass frame
            turn = held_hd[r, i] - heading
            ct = math.cos(turn)
            st = math.sin(turn)
            ffx = ct * held[r, i, 0] - st * held[r, i, 1]
            ffy = st * held[r, i, 0] + ct * held[r, i, 1]
        elif wsum_r > 0 and o_blind_t[r, i] <= sc[BLIND_TICKS]:  # toward the reckoned leaders
            ffx = rx / wsum_r
            ffy = ry / wsum_r
        else:  # reckoned too long, or nothing to reckon from: stop following
            ffx = 0.0
            ffy = 0.0
    # arrival (docs/model.md): the group leader holds at its last goal; a follower
    # rests once every leader it sees stands still and its desired point is near
    rest = hold[r, i] and (seen and still if has_leaders[i] else True)
    tx, ty, o_esc[r, i] = combine_behaviors(r, i, ffx, ffy, ux, uy, readings, esc[r, i],
                                            rp, sc, sw, has_leaders, rest,
                                            (i_form, i_goal, i_avoid, i_esc))
    return tx, ty, seen


@njit(_nrt=False, inline="always")
def combine_behaviors(r, i, ffx, ffy, ux, uy, readings, side, rp, sc, sw, has_leaders,
                      rest, info):
    """Formation force (ffx, ffy) plus goal, avoid obstacle and local-minimum escape
    (4.3.2 A, C, D), summed by eq. 4.1 with the formation weight 1. Shared by every
    control law that keeps formation by a force (the built-in one and the baselines).
    Returns the total force and the escape side after this tick; writes the four
    behavior forces into ``info`` (i_form, i_goal, i_avoid, i_esc). ``readings``: the
    obstacle readings as a fused stage offering ``reading_reach`` gets them (key,
    distance, bearing, first, count, deferred; :class:`robosquad.law.Fused`).

    ``rest`` (the arrival rule, docs/model.md "Arrival"): a group leader that holds at
    its last goal, or a follower its law lets rest there, asks for no motion: every
    behavior off (its own group cannot push it), the escape side cleared."""
    i_form, i_goal, i_avoid, i_esc = info
    if rest:
        for arr in (i_form, i_goal, i_avoid, i_esc):
            arr[r, i, 0] = 0.0
            arr[r, i, 1] = 0.0
        return 0.0, 0.0, 0.0
    if not (sw[i, SW_FOLLOW] and has_leaders[i]):
        ffx = 0.0
        ffy = 0.0
    gx = gy = 0.0
    if sw[i, SW_GOAL]:
        gx, gy = goal_force(ux, uy, rp[i, MASS], sc)
        gx *= sc[W_GOAL]
        gy *= sc[W_GOAL]
    avoid_on = sw[i, SW_AVOID]
    avx, avy, nearest, deferred = avoid_force(readings[1], readings[2], readings[3], readings[4],
                                              rp[i, RADIUS], sc)
    if deferred and side != 0.0:
        # a latched escape reads the nearest reading's bearing, whatever its distance
        # (without a latch it needs it only when a reading pushes, and a deferred
        # one measures beyond every pushing one)
        nearest = nearest_bearing(r, i, readings)
    if avoid_on:
        avx *= sc[W_AVOID]
        avy *= sc[W_AVOID]
    else:
        avx = avy = 0.0
    atx = ffx + gx
    aty = ffy + gy
    ex, ey, side = escape(atx, aty, avx, avy, nearest, side, avoid_on, sc)
    i_form[r, i, 0] = ffx
    i_form[r, i, 1] = ffy
    i_goal[r, i, 0] = gx
    i_goal[r, i, 1] = gy
    i_avoid[r, i, 0] = avx
    i_avoid[r, i, 1] = avy
    i_esc[r, i, 0] = ex
    i_esc[r, i, 1] = ey
    # eq. 4.1: weighted sum of the behaviors, formation weight 1
    return atx + avx + ex, aty + avy + ey, side


def _behaviors(formation, goal, hold, counts, rd, rb, esc, rp, sc, sw, has_leaders, robots):
    """:func:`combine_behaviors` for the robots listed, over all replicas: a law's
    formation forces (R, N, 2) in, the total forces, the new escape sides and the
    four behavior forces out (rows of other robots zero; escape sides kept)."""
    R, N = esc.shape
    force = np.zeros((R, N, 2))
    o_esc = esc.copy()
    i_form = np.zeros((R, N, 2))
    i_goal = np.zeros((R, N, 2))
    i_avoid = np.zeros((R, N, 2))
    i_esc = np.zeros((R, N, 2))
    M = robots.shape[0]
    # the split tick's readings, complete (nothing deferred)
    keys = np.zeros(0, dtype=np.int64)
    deferred = (np.empty((0, 2)), np.zeros((1, 2), dtype=np.uint64), 0, 0.0, 0.0)
    for q in prange(R * M):
        r = q // M
        i = robots[q - r * M]
        g = r * N + i
        tx, ty, o_esc[r, i] = combine_behaviors(
            r, i, formation[r, i, 0], formation[r, i, 1], goal[r, i, 0], goal[r, i, 1],
            (keys, rd, rb, counts[g], counts[g + 1] - counts[g], deferred), esc[r, i], rp, sc,
            sw, has_leaders,
            hold[r, i] and not has_leaders[i], (i_form, i_goal, i_avoid, i_esc))
        force[r, i, 0] = tx
        force[r, i, 1] = ty
    return force, o_esc, i_form, i_goal, i_avoid, i_esc


#: the behaviors' sum for the robots of a law that gives a formation force (compiled on
#: first use)
behaviors: Callable[..., Any] = variant(_behaviors, False)
