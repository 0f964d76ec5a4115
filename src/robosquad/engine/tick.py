"""Whole-tick kernels, composed of the per-robot stages of :mod:`.kernels`.

* :func:`tick_fused` - sense, neighbor following, actuation and contacts of every
  robot in one compiled call (the built-in controller's fast path);
* :func:`sense` -> a controller -> :func:`act` - the same tick split at the
  controller, for plug-in laws (percept arrays in, a force per robot out).

Robots are processed in blocks of :data:`BLOCK`; a block owns its scratch buffers.
The block loop is a ``prange``: each kernel exists compiled serially and with
``parallel=True`` (:func:`kernels`), and every robot's result depends only on the
state at the start of the tick, so both give the same bits for any number of
threads.

Why the code is shaped as it is (each measured, see ``docs/benchmarks.md``): the
per-robot work is compiled without reference counting (``_nrt=False``), because
numba's atomic reference-count updates on array arguments cost more than the
arithmetic; arrays reach it once per block (:func:`fused_block`), not once per
robot; and the stages are inlined into the block loop, their arrays passed in
tuples where a call would have more than 30 arguments (CPython then passes them
as ``*args``, which numba cannot inline).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import prange

from .jit import njit, variant
from .kernels import (
    ACTIVE,
    BLIND_DEAD_RECKON,
    BLIND_HOLD,
    BLIND_HOLD_WORLD,
    BLIND_MODE,
    BLIND_TICKS,
    DETECT_ROBOTS,
    DT,
    EST_WINDOW,
    K_C,
    MASS,
    OBSTACLE_RANGE,
    OCCLUSION,
    PAIR_RADIUS,
    PRESENT,
    R_MAX,
    RADIUS,
    REPAIR_TICKS,
    ROBOT_RANGE,
    SW_AVOID,
    SW_COMMUNICATION,
    SW_FOLLOW,
    SW_GOAL,
    SW_PREDICTION,
    W_AVOID,
    W_GOAL,
    actuate,
    avoid_force,
    build_grid,
    communicated,
    compass,
    escape,
    estimate_leader,
    estimate_window,
    formation_force,
    goal_force,
    neighbour_communicated,
    neighbour_reading,
    neighbours,
    path_demand,
    poly_candidates,
    poly_contains,
    poly_nearest,
    sense_leader,
    sense_obstacles,
    sight_blocked,
    to_current_frame,
    wrap_angle,
)

BLOCK = 64
_SCRATCH = 64



@njit()
def scratch(n, K):
    """A block's buffers for n neighbours and their readings (with K polygons):
    neighbour ids, then reading keys, distances, bearings and inside flags."""
    return (np.empty(n, dtype=np.int64), np.empty(n + K, dtype=np.int64), np.empty(n + K),
            np.empty(n + K), np.empty(n + K, dtype=np.bool_))


@njit()
def edge_outputs(R, E, fill):
    """Per-edge percepts of a tick: measured d1, alpha, in range, visible; communicated
    heading and speed (``fill`` where a follower does not communicate)."""
    return (np.empty((R, E)), np.empty((R, E)), np.empty((R, E), dtype=np.bool_),
            np.empty((R, E), dtype=np.bool_), np.full((R, E), fill), np.full((R, E), fill))


@njit()
def neighbor_outputs(n):
    """Room for n neighbour readings: robot index, distance, bearing, radio heading and
    speed."""
    return (np.empty(n, dtype=np.int64), np.empty(n), np.empty(n), np.empty(n),
            np.empty(n))


@njit()
def blind_outputs(reck, blind_t, held_hd, hist, hist_n):
    """The blind rule's and the window estimator's memory after a tick, starting as
    copies of the memory before it (robots and edges not touched keep theirs)."""
    return reck.copy(), blind_t.copy(), held_hd.copy(), hist.copy(), hist_n.copy()


@njit(_nrt=False, inline="always")
def sense_edges(r, i, tick, cf, sf, want_comm, world, grid, pbuf, out):
    """Every follow edge of robot i of replica r (4.3.1, 4.3.2 B): the measured (d1,
    alpha), in range, visible; and, when wanted and the follower communicates, the
    leader's heading and speed. The arrays come in tuples (see :func:`nf_robot`)."""
    (x, y, th, v, rp, sc, nz, sw, keys, estart, eleader, pa, pb, nv, plo, phi, gmeta, gshape,
     gstart, gflat) = world
    meta, shape, start, order = grid
    d1m, am, inr, vis, beta_c, v_c = out
    for e in range(estart[i], estart[i + 1]):
        l = eleader[e]
        d1m[r, e], am[r, e], inr[r, e], vis[r, e] = sense_leader(
            r, e, i, l, tick, x, y, th, cf, sf, rp, sc, nz, keys, pa, pb, nv, plo, phi, gmeta,
            gshape, gstart, gflat, meta, shape, start, order, pbuf)
        if want_comm and sw[i, SW_COMMUNICATION]:
            beta_c[r, e], v_c[r, e] = communicated(r, e, i, l, tick, th, v, rp, sc, nz, keys)


@njit(_nrt=False, inline="always")
def sense_neighbors(r, i, tick, cf, sf, want_comm, fill, world, grid, pbuf, nbr, n_nbr, base,
                    out):
    """The ``neighbors`` percepts of robot i of replica r: every other robot within
    sensor range and (with occlusion on) in line of sight, ascending, written into
    the ``out`` arrays from ``base`` (index, d, bearing, heading, speed); returns the
    count. ``nbr[:n_nbr]`` are the robots within range, ascending."""
    (x, y, th, v, rp, sc, nz, sw, keys, estart, eleader, pa, pb, nv, plo, phi, gmeta, gshape,
     gstart, gflat) = world
    meta, shape, start, order = grid
    o_j, o_d, o_b, o_h, o_v = out
    comm = want_comm and sw[i, SW_COMMUNICATION]
    n = 0
    for q in range(n_nbr):
        j = nbr[q]
        if rp[j, PRESENT] == 0.0:
            continue
        if sc[OCCLUSION] != 0.0 and sight_blocked(r, i, j, x, y, rp, sc, pa, pb, nv, plo, phi,
                                                  gmeta, gshape, gstart, gflat, meta, shape,
                                                  start, order, pbuf):
            continue
        slot = base + n
        o_j[slot] = j
        o_d[slot], o_b[slot] = neighbour_reading(r, i, j, tick, x, y, cf, sf, nz, keys)
        if comm:
            o_h[slot], o_v[slot] = neighbour_communicated(r, i, j, tick, th, v, rp, sc, nz,
                                                          keys)
        else:
            o_h[slot] = fill
            o_v[slot] = fill
        n += 1
    return n


@njit(_nrt=False)
def neighbors_block(g0, g1, N, tick, want_comm, world, grid, pbuf, nbr, c_start, n_count, out):
    """:func:`sense_neighbors` of robots g0 .. g1 - 1 into their candidate slots
    ``c_start[g] ..``, counts into ``n_count[g + 1]``. Compiled without reference
    counting, the arrays handed over once per block (see :func:`fused_block`).
    Returns (g, 0) when done, or (g, n) when robot g needs ``nbr`` of n entries."""
    x, y, th = world[0], world[1], world[2]
    sc = world[5]
    meta, shape, start, order = grid
    for g in range(g0, g1):
        a = c_start[g]
        b = c_start[g + 1]
        if a == b:
            continue
        if nbr.shape[0] < b - a:
            return g, b - a
        r = g // N
        i = g - r * N
        n_c = neighbours(r, i, sc[ROBOT_RANGE], x, y, meta, shape, start, order, nbr)
        n_count[g + 1] = sense_neighbors(r, i, tick, math.cos(th[r, i]), math.sin(th[r, i]),
                                         want_comm, np.nan, world, grid, pbuf, nbr, n_c, a, out)
    return g1, 0


@njit(_nrt=False, inline="always")
def nf_robot(r, i, ux, uy, rs, rn, heading, tick, percepts, memory, memory_out, blind_mem,
             blind_out, static, info):
    """Neighbor following for robot i of replica r: keep formation with prediction and
    estimation over its leaders (3.7-3.22, 3.3), the blind rule (4.3.2 B), goal, avoid,
    escape, summed (4.1). Returns the total force and whether a leader was seen.

    The arrays come in tuples (few arguments, so numba can inline the call):
    percepts (d1m, am, vis, beta_c, v_c, rd, rb, odo), its readings rd, rb[rs : rs + rn];
    memory and memory_out (held, prev_meas, prev_valid, beta_mem, esc); blind_mem and
    blind_out (reckoned, blind_ticks, held_heading, history, history_count); static
    (rp, sc, sw, has_leaders, estart, ed2, egcs, eweight); info (i_form, i_goal,
    i_avoid, i_esc, i_pp, i_beta, i_shift). ``heading`` is the robot's compass reading
    (used by the hold-world rule only).
    """
    d1m, am, vis, beta_c, v_c, rd, rb, odo = percepts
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
    tx, ty, o_esc[r, i] = combine_behaviors(r, i, ffx, ffy, ux, uy, rd, rb, rs, rn, esc[r, i],
                                            rp, sc, sw, has_leaders,
                                            (i_form, i_goal, i_avoid, i_esc))
    return tx, ty, seen


@njit(_nrt=False, inline="always")
def combine_behaviors(r, i, ffx, ffy, ux, uy, rd, rb, rs, rn, side, rp, sc, sw, has_leaders,
                      info):
    """Formation force (ffx, ffy) plus goal, avoid obstacle and local-minimum escape
    (4.3.2 A, C, D), summed by eq. 4.1 with the formation weight 1. Shared by every
    control law that keeps formation by a force (the built-in one and the baselines).
    Returns the total force and the escape side after this tick; writes the four
    behavior forces into ``info`` (i_form, i_goal, i_avoid, i_esc)."""
    i_form, i_goal, i_avoid, i_esc = info
    if not (sw[i, SW_FOLLOW] and has_leaders[i]):
        ffx = 0.0
        ffy = 0.0
    gx = gy = 0.0
    if sw[i, SW_GOAL]:
        gx, gy = goal_force(ux, uy, rp[i, MASS], sc)
        gx *= sc[W_GOAL]
        gy *= sc[W_GOAL]
    avoid_on = sw[i, SW_AVOID]
    avx, avy, nearest = avoid_force(rd, rb, rs, rn, rp[i, RADIUS], sc)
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

@njit()
def contacts(x, y, rp, sc, pa, pb, nv, plo, phi, gmeta, gshape, gstart, gflat, old_rr,
             old_ro):
    """Touching pairs of the new poses as sorted keys (robot-robot i < j:
    (r N + i) N + j; robot-polygon: (r N + i) K + k), and per replica the contacts
    that began (not in the old keys) and the contacts now."""
    R, N = x.shape
    K = plo.shape[0]
    G = R * N
    meta, shape, start, order = build_grid(x, y, max(2.0 * sc[R_MAX], 1e-6))
    n_rr = np.zeros(G + 1, dtype=np.int64)
    n_ro = np.zeros(G + 1, dtype=np.int64)
    nb_ = (G + BLOCK - 1) // BLOCK
    for blk in prange(nb_):
        buf = np.empty(_SCRATCH, dtype=np.int64)
        pbuf = np.empty(K + 1, dtype=np.int64)
        for g in range(blk * BLOCK, min(G, (blk + 1) * BLOCK)):
            r = g // N
            i = g - r * N
            n = neighbours(r, i, 2.0 * sc[R_MAX], x, y, meta, shape, start, order, buf)
            if n < 0:
                buf = np.empty(-n, dtype=np.int64)
                n = neighbours(r, i, 2.0 * sc[R_MAX], x, y, meta, shape, start, order, buf)
            c = 0
            here = rp[i, PRESENT] != 0.0
            for q in range(n if here else 0):
                j = buf[q]
                if j > i and rp[j, PRESENT] != 0.0:
                    d = math.sqrt((x[r, j] - x[r, i]) ** 2 + (y[r, j] - y[r, i]) ** 2)
                    if d < rp[i, RADIUS] + rp[j, RADIUS]:
                        c += 1
            n_rr[g + 1] = c
            c = 0
            if K and here:
                nc = poly_candidates(x[r, i], y[r, i], rp[i, RADIUS], plo, phi, gmeta,
                                     gshape, gstart, gflat, pbuf)
                for q in range(nc):
                    k = pbuf[q]
                    dist, _, _ = poly_nearest(x[r, i], y[r, i], pa, pb, k, nv)
                    if dist < rp[i, RADIUS] or poly_contains(x[r, i], y[r, i], pa, pb, k):
                        c += 1
            n_ro[g + 1] = c
    for g in range(G):
        n_rr[g + 1] += n_rr[g]
        n_ro[g + 1] += n_ro[g]
    rr = np.empty(n_rr[G], dtype=np.int64)
    ro = np.empty(n_ro[G], dtype=np.int64)
    for blk in prange(nb_):
        buf = np.empty(_SCRATCH, dtype=np.int64)
        pbuf = np.empty(K + 1, dtype=np.int64)
        for g in range(blk * BLOCK, min(G, (blk + 1) * BLOCK)):
            r = g // N
            i = g - r * N
            if n_rr[g + 1] > n_rr[g]:
                n = neighbours(r, i, 2.0 * sc[R_MAX], x, y, meta, shape, start, order, buf)
                if n < 0:
                    buf = np.empty(-n, dtype=np.int64)
                    n = neighbours(r, i, 2.0 * sc[R_MAX], x, y, meta, shape, start, order,
                                   buf)
                p = n_rr[g]
                for q in range(n):
                    j = buf[q]
                    if j > i and rp[j, PRESENT] != 0.0:
                        d = math.sqrt((x[r, j] - x[r, i]) ** 2 + (y[r, j] - y[r, i]) ** 2)
                        if d < rp[i, RADIUS] + rp[j, RADIUS]:
                            rr[p] = g * N + j
                            p += 1
            if n_ro[g + 1] > n_ro[g]:
                p = n_ro[g]
                nc = poly_candidates(x[r, i], y[r, i], rp[i, RADIUS], plo, phi, gmeta,
                                     gshape, gstart, gflat, pbuf)
                for q in range(nc):
                    k = pbuf[q]
                    dist, _, _ = poly_nearest(x[r, i], y[r, i], pa, pb, k, nv)
                    if dist < rp[i, RADIUS] or poly_contains(x[r, i], y[r, i], pa, pb, k):
                        ro[p] = g * K + k
                        p += 1
    began_rr = np.zeros(R, dtype=np.int64)
    began_ro = np.zeros(R, dtype=np.int64)
    now = np.zeros(R, dtype=np.int64)
    NN = N * N
    for q in range(rr.shape[0]):
        r = rr[q] // NN
        now[r] += 1
        p = np.searchsorted(old_rr, rr[q])
        if p >= old_rr.shape[0] or old_rr[p] != rr[q]:
            began_rr[r] += 1
    if K:
        NK = N * K
        for q in range(ro.shape[0]):
            r = ro[q] // NK
            now[r] += 1
            p = np.searchsorted(old_ro, ro[q])
            if p >= old_ro.shape[0] or old_ro[p] != ro[q]:
                began_ro[r] += 1
    return rr, ro, began_rr, began_ro, now

@njit(_nrt=False)
def fused_block(g0, g1, N, tick, now_t, reach, detect, x, y, th, v, wl, wr, odo, seg_idx, seg_start,
                held, prev_meas, prev_valid, beta_mem, esc, blind_mem, rp, sc, nz, sw, keys,
                has_leaders, estart, eleader, ed2, egcs, eweight, mode, seg, seg_count, seg_end,
                pa, pb, nv, plo, phi, gmeta, gshape, gstart, gflat, meta, shape, start, order,
                nbr, pbuf, rk, rd, rb, rin, o_x, o_y, o_th, o_v, o_om, o_wl, o_wr, o_odo,
                o_seg_idx, o_seg_start, o_held, o_prev_meas, o_prev_valid, o_beta_mem, o_esc,
                blind_out, d1m, am, inr,
                vis, beta_c, v_c, i_sees, i_form, i_goal, i_avoid, i_esc, i_total, i_pp, i_beta,
                i_shift, i_nread):
    """The whole tick of robots g0 .. g1 - 1 (g = r N + i): sense, neighbor following,
    actuation.

    Compiled without reference counting (it allocates nothing): an array handed to a
    function from reference-counted code costs an atomic increment and decrement, so
    the arrays are handed over once per block, not once per robot. Returns (g, 0)
    when done, or (g, n) when robot g needs scratch buffers of n entries.
    """
    world = (x, y, th, v, rp, sc, nz, sw, keys, estart, eleader, pa, pb, nv, plo, phi, gmeta,
             gshape, gstart, gflat)
    grid = (meta, shape, start, order)
    edges_out = (d1m, am, inr, vis, beta_c, v_c)
    for g in range(g0, g1):
        r = g // N
        i = g - r * N
        n_nbr = 0
        if detect:
            n_nbr = neighbours(r, i, reach, x, y, meta, shape, start, order, nbr)
            if n_nbr < 0:  # scratch() sizes the readings for the neighbours and K polygons
                return g, -n_nbr
        cf = math.cos(th[r, i])  # one sin/cos per robot, reused by its edges and readings
        sf = math.sin(th[r, i])
        sense_edges(r, i, tick, cf, sf, True, world, grid, pbuf, edges_out)
        ux, uy, o_seg_idx[r, i], o_seg_start[r, i] = path_demand(
            r, i, now_t, x, y, cf, sf, mode, seg, seg_count, seg_end, rp, sc, seg_idx, seg_start)
        nread = sense_obstacles(r, i, tick, x, y, cf, sf, rp, sc, nz, keys, pa, pb, nv, plo, phi,
                                gmeta, gshape, gstart, gflat, nbr, n_nbr, pbuf, rk, rd, rb, rin)
        i_nread[r, i] = nread
        hd = 0.0
        if sc[BLIND_MODE] == BLIND_HOLD_WORLD:
            hd = compass(r, i, tick, th, sc, nz, keys)
        tx, ty, seen = nf_robot(
            r, i, ux, uy, 0, nread, hd, tick, (d1m, am, vis, beta_c, v_c, rd, rb, odo),
            (held, prev_meas, prev_valid, beta_mem, esc),
            (o_held, o_prev_meas, o_prev_valid, o_beta_mem, o_esc), blind_mem, blind_out,
            (rp, sc, sw, has_leaders, estart, ed2, egcs, eweight),
            (i_form, i_goal, i_avoid, i_esc, i_pp, i_beta, i_shift))
        i_sees[r, i] = seen or not has_leaders[i] or rp[i, ACTIVE] == 0.0
        i_total[r, i, 0] = tx
        i_total[r, i, 1] = ty
        (o_wl[r, i], o_wr[r, i], o_x[r, i], o_y[r, i], o_th[r, i], o_v[r, i], o_om[r, i],
         o_odo[r, i, 0], o_odo[r, i, 1], o_odo[r, i, 2]) = actuate(
            r, i, tick, tx, ty, wl[r, i], wr[r, i], x, y, th, cf, sf, rp, sc, nz, keys)
    return g1, 0


def _tick_fused(tick, x, y, th, v, om, wl, wr, odo, seg_idx, seg_start, held, prev_meas,
               prev_valid, beta_mem, esc, reck, blind_t, held_hd, hist, hist_n, old_rr, old_ro,
               rp, sc, nz, sw, keys, has_leaders, estart, eleader, ed2, egcs, eweight, mode, seg,
               seg_count, seg_end, pa, pb, nv, plo, phi, gmeta, gshape, gstart, gflat):
    R, N = x.shape
    E = ed2.shape[0]
    K = plo.shape[0]
    G = R * N
    now_t = tick * sc[DT]
    meta, shape, start, order = build_grid(x, y, sc[PAIR_RADIUS])
    o_x = np.empty((R, N))
    o_y = np.empty((R, N))
    o_th = np.empty((R, N))
    o_v = np.empty((R, N))
    o_om = np.empty((R, N))
    o_wl = np.empty((R, N))
    o_wr = np.empty((R, N))
    o_odo = np.empty((R, N, 3))
    o_seg_idx = np.empty((R, N), dtype=np.int64)
    o_seg_start = np.empty((R, N))
    o_held = np.empty((R, N, 2))
    o_prev_meas = np.empty((R, E, 2))
    o_prev_valid = np.empty((R, E), dtype=np.bool_)
    o_beta_mem = np.empty((R, E))
    o_esc = np.empty((R, N))
    blind_mem = (reck, blind_t, held_hd, hist, hist_n)
    blind_out = blind_outputs(reck, blind_t, held_hd, hist, hist_n)
    d1m, am, inr, vis, beta_c, v_c = edge_outputs(R, E, 0.0)
    i_sees = np.empty((R, N), dtype=np.bool_)
    i_form = np.empty((R, N, 2))
    i_goal = np.empty((R, N, 2))
    i_avoid = np.empty((R, N, 2))
    i_esc = np.empty((R, N, 2))
    i_total = np.empty((R, N, 2))
    i_pp = np.empty((R, E, 2))
    i_beta = np.empty((R, E))
    i_shift = np.empty((R, E))
    i_nread = np.empty((R, N), dtype=np.int64)
    reach = sc[OBSTACLE_RANGE] + sc[R_MAX]
    detect = sc[DETECT_ROBOTS] != 0.0
    nb_ = (G + BLOCK - 1) // BLOCK
    for blk in prange(nb_):
        nbr, rk, rd, rb, rin = scratch(_SCRATCH, K)
        pbuf = np.empty(K + 1, dtype=np.int64)
        g = blk * BLOCK
        end = min(G, (blk + 1) * BLOCK)
        while g < end:
            g, need = fused_block(
                g, end, N, tick, now_t, reach, detect, x, y, th, v, wl, wr, odo, seg_idx,
                seg_start, held, prev_meas, prev_valid, beta_mem, esc, blind_mem, rp, sc, nz,
                sw, keys, has_leaders, estart, eleader, ed2, egcs, eweight, mode, seg,
                seg_count, seg_end, pa, pb, nv, plo, phi, gmeta, gshape, gstart, gflat, meta,
                shape, start, order, nbr, pbuf, rk, rd, rb, rin, o_x, o_y, o_th, o_v, o_om,
                o_wl, o_wr, o_odo, o_seg_idx, o_seg_start, o_held, o_prev_meas, o_prev_valid,
                o_beta_mem, o_esc, blind_out, d1m, am, inr, vis, beta_c, v_c, i_sees, i_form,
                i_goal, i_avoid, i_esc, i_total, i_pp, i_beta, i_shift, i_nread)
            if need:
                # scratch too small (a crowd): grow it, then go on from that robot
                nbr, rk, rd, rb, rin = scratch(need, K)
    rr, ro, c_rr, c_ro, c_now = contacts(o_x, o_y, rp, sc, pa, pb, nv, plo, phi, gmeta,
                                         gshape, gstart, gflat, old_rr, old_ro)
    return (o_x, o_y, o_th, o_v, o_om, o_wl, o_wr, o_odo, o_seg_idx, o_seg_start, o_held,
            o_prev_meas, o_prev_valid, o_beta_mem, o_esc, blind_out, rr, ro, vis, inr, i_sees,
            i_form,
            i_goal, i_avoid, i_esc, i_total, i_pp, i_beta, i_shift, i_nread, c_rr, c_ro,
            c_now)

@njit(_nrt=False)
def sense_block(g0, g1, N, tick, now_t, reach, detect, want_comm, world, grid, paths, nbr,
                pbuf, rk, rd, rb, rin, heading, edges_out, goal_out, counts):
    """The split path's percepts of robots g0 .. g1 - 1: compass, follow edges, the
    path's demand, and the number of obstacle readings (into ``counts[g + 1]``).
    Compiled without reference counting, the arrays handed over once per block (see
    :func:`fused_block`). Returns (g, 0) when done, or (g, n) when robot g needs
    scratch buffers of n entries."""
    x, y, th = world[0], world[1], world[2]
    rp, sc, nz, keys = world[4], world[5], world[6], world[8]
    pa, pb, nv, plo, phi, gmeta, gshape, gstart, gflat = (
        world[11], world[12], world[13], world[14], world[15], world[16], world[17],
        world[18], world[19])
    meta, shape, start, order = grid
    mode, seg, seg_count, seg_end, seg_idx, seg_start = paths
    goal, o_seg_idx, o_seg_start = goal_out
    for g in range(g0, g1):
        r = g // N
        i = g - r * N
        n_nbr = 0
        if detect:
            n_nbr = neighbours(r, i, reach, x, y, meta, shape, start, order, nbr)
            if n_nbr < 0:
                return g, -n_nbr
        cf = math.cos(th[r, i])
        sf = math.sin(th[r, i])
        heading[r, i] = compass(r, i, tick, th, sc, nz, keys)
        sense_edges(r, i, tick, cf, sf, want_comm, world, grid, pbuf, edges_out)
        goal[r, i, 0], goal[r, i, 1], o_seg_idx[r, i], o_seg_start[r, i] = path_demand(
            r, i, now_t, x, y, cf, sf, mode, seg, seg_count, seg_end, rp, sc, seg_idx,
            seg_start)
        counts[g + 1] = sense_obstacles(r, i, tick, x, y, cf, sf, rp, sc, nz, keys, pa, pb, nv,
                                        plo, phi, gmeta, gshape, gstart, gflat, nbr, n_nbr,
                                        pbuf, rk, rd, rb, rin)
    return g1, 0


@njit(_nrt=False)
def readings_block(g0, g1, N, tick, reach, detect, world, grid, nbr, pbuf, rk, rd, rb, rin,
                   counts, out):
    """The obstacle readings of robots g0 .. g1 - 1, sensed into the scratch buffers
    and copied to their places ``counts[g] ..`` in ``out`` (key, distance, bearing,
    inside). Returns as :func:`sense_block` does."""
    x, y, th = world[0], world[1], world[2]
    rp, sc, nz, keys = world[4], world[5], world[6], world[8]
    pa, pb, nv, plo, phi, gmeta, gshape, gstart, gflat = (
        world[11], world[12], world[13], world[14], world[15], world[16], world[17],
        world[18], world[19])
    meta, shape, start, order = grid
    o_key, o_d, o_b, o_in = out
    for g in range(g0, g1):
        a = counts[g]
        if counts[g + 1] == a:
            continue
        r = g // N
        i = g - r * N
        n_nbr = 0
        if detect:
            n_nbr = neighbours(r, i, reach, x, y, meta, shape, start, order, nbr)
            if n_nbr < 0:
                return g, -n_nbr
        n = sense_obstacles(r, i, tick, x, y, math.cos(th[r, i]), math.sin(th[r, i]), rp, sc,
                            nz, keys, pa, pb, nv, plo, phi, gmeta, gshape, gstart, gflat, nbr,
                            n_nbr, pbuf, rk, rd, rb, rin)
        for q in range(n):
            o_key[a + q] = rk[q]
            o_d[a + q] = rd[q]
            o_b[a + q] = rb[q]
            o_in[a + q] = rin[q]
    return g1, 0


def _sense(tick, x, y, th, v, seg_idx, seg_start, rp, sc, nz, sw, keys, estart, eleader,
          mode, seg, seg_count, seg_end, pa, pb, nv, plo, phi, gmeta, gshape, gstart, gflat,
          want_comm, want_nbrs):
    """Every robot's percepts of this tick (the split path's first half); the
    ``neighbors`` group only when ``want_nbrs`` (else its arrays are empty)."""
    R, N = x.shape
    E = eleader.shape[0]
    K = plo.shape[0]
    G = R * N
    now_t = tick * sc[DT]
    meta, shape, start, order = build_grid(x, y, sc[PAIR_RADIUS])
    heading = np.empty((R, N))
    d1m, am, inr, vis, beta_c, v_c = edge_outputs(R, E, np.nan)
    goal = np.empty((R, N, 2))
    o_seg_idx = np.empty((R, N), dtype=np.int64)
    o_seg_start = np.empty((R, N))
    counts = np.zeros(G + 1, dtype=np.int64)
    reach = sc[OBSTACLE_RANGE] + sc[R_MAX]
    detect = sc[DETECT_ROBOTS] != 0.0
    world = (x, y, th, v, rp, sc, nz, sw, keys, estart, eleader, pa, pb, nv, plo, phi, gmeta,
             gshape, gstart, gflat)
    grid = (meta, shape, start, order)
    edges_out = (d1m, am, inr, vis, beta_c, v_c)
    paths = (mode, seg, seg_count, seg_end, seg_idx, seg_start)
    goal_out = (goal, o_seg_idx, o_seg_start)
    nb_ = (G + BLOCK - 1) // BLOCK
    for blk in prange(nb_):
        nbr, rk, rd, rb, rin = scratch(_SCRATCH, K)
        pbuf = np.empty(K + 1, dtype=np.int64)
        g = blk * BLOCK
        end = min(G, (blk + 1) * BLOCK)
        while g < end:
            g, need = sense_block(g, end, N, tick, now_t, reach, detect, want_comm, world, grid,
                                  paths, nbr, pbuf, rk, rd, rb, rin, heading, edges_out,
                                  goal_out, counts)
            if need:
                nbr, rk, rd, rb, rin = scratch(need, K)
    for g in range(G):
        counts[g + 1] += counts[g]
    total = counts[G]
    o_key = np.empty(total, dtype=np.int64)
    o_d = np.empty(total)
    o_b = np.empty(total)
    o_in = np.empty(total, dtype=np.bool_)
    readings = (o_key, o_d, o_b, o_in)
    for blk in prange(nb_):
        nbr, rk, rd, rb, rin = scratch(_SCRATCH, K)
        pbuf = np.empty(K + 1, dtype=np.int64)
        g = blk * BLOCK
        end = min(G, (blk + 1) * BLOCK)
        while g < end:
            g, need = readings_block(g, end, N, tick, reach, detect, world, grid, nbr, pbuf, rk,
                                     rd, rb, rin, counts, readings)
            if need:
                nbr, rk, rd, rb, rin = scratch(need, K)
    n_start = np.zeros(G + 1, dtype=np.int64)
    c_start = np.zeros(G + 1, dtype=np.int64)
    rng_r = sc[ROBOT_RANGE]
    if want_nbrs:
        # the robots in range bound each robot's readings: count them (cheap), then
        # sense into those slots (sight lines checked once) and pack the visible ones
        for blk in prange(nb_):
            nbr = np.empty(_SCRATCH, dtype=np.int64)
            for g in range(blk * BLOCK, min(G, (blk + 1) * BLOCK)):
                r = g // N
                n_c = neighbours(r, g - r * N, rng_r, x, y, meta, shape, start, order, nbr)
                c_start[g + 1] = n_c if n_c >= 0 else -n_c
        for g in range(G):
            c_start[g + 1] += c_start[g]
    c_j, c_d, c_b, c_h, c_v = neighbor_outputs(c_start[G])
    if want_nbrs:
        out_c = (c_j, c_d, c_b, c_h, c_v)
        for blk in prange(nb_):
            nbr = np.empty(_SCRATCH, dtype=np.int64)
            pbuf = np.empty(K + 1, dtype=np.int64)
            g = blk * BLOCK
            end = min(G, (blk + 1) * BLOCK)
            while g < end:
                g, need = neighbors_block(g, end, N, tick, want_comm, world, grid, pbuf, nbr,
                                          c_start, n_start, out_c)
                if need:
                    nbr = np.empty(need, dtype=np.int64)
        for g in range(G):
            n_start[g + 1] += n_start[g]
    n_j, n_d, n_b, n_h, n_v = neighbor_outputs(n_start[G])
    for g in prange(G):
        a = c_start[g]
        o = n_start[g]
        for q in range(n_start[g + 1] - o):
            n_j[o + q] = c_j[a + q]
            n_d[o + q] = c_d[a + q]
            n_b[o + q] = c_b[a + q]
            n_h[o + q] = c_h[a + q]
            n_v[o + q] = c_v[a + q]
    return (heading, d1m, am, inr, vis, beta_c, v_c, goal, o_seg_idx, o_seg_start, counts,
            o_key, o_d, o_b, o_in, n_start, n_j, n_d, n_b, n_h, n_v)

@njit(_nrt=False)
def _control_block(q0, q1, robots, N, tick, goal, heading, counts, percepts, memory,
                   memory_out, blind_mem, blind_out, static, info, force, seen_out):
    M = robots.shape[0]
    for q in range(q0, q1):
        r = q // M
        i = robots[q - r * M]
        g = r * N + i
        tx, ty, seen = nf_robot(r, i, goal[r, i, 0], goal[r, i, 1], counts[g],
                                counts[g + 1] - counts[g], heading[r, i], tick, percepts, memory,
                                memory_out, blind_mem, blind_out, static, info)
        force[r, i, 0] = tx
        force[r, i, 1] = ty
        seen_out[r, i] = seen


def _control_nf(tick, d1m, am, vis, beta_c, v_c, goal, heading, counts, rd, rb, odo, held,
               prev_meas, prev_valid, beta_mem, esc, reck, blind_t, held_hd, hist, hist_n, rp,
               sc, sw, has_leaders, estart, ed2, egcs, eweight, robots):
    """Neighbor following over percept arrays, for the robots listed (split path)."""
    R, N = held.shape[0], held.shape[1]
    E = ed2.shape[0]
    force = np.zeros((R, N, 2))
    o_held = held.copy()
    o_prev_meas = prev_meas.copy()
    o_prev_valid = prev_valid.copy()
    o_beta_mem = beta_mem.copy()
    o_esc = esc.copy()
    blind_mem = (reck, blind_t, held_hd, hist, hist_n)
    blind_out = blind_outputs(reck, blind_t, held_hd, hist, hist_n)
    seen_out = np.zeros((R, N), dtype=np.bool_)
    i_form = np.zeros((R, N, 2))
    i_goal = np.zeros((R, N, 2))
    i_avoid = np.zeros((R, N, 2))
    i_esc = np.zeros((R, N, 2))
    i_pp = np.zeros((R, E, 2))
    i_beta = np.zeros((R, E))
    i_shift = np.zeros((R, E))
    M = robots.shape[0]
    nb_ = (R * M + BLOCK - 1) // BLOCK
    for blk in prange(nb_):
        _control_block(blk * BLOCK, min(R * M, (blk + 1) * BLOCK), robots, N, tick, goal,
                       heading, counts, (d1m, am, vis, beta_c, v_c, rd, rb, odo),
                       (held, prev_meas, prev_valid, beta_mem, esc),
                       (o_held, o_prev_meas, o_prev_valid, o_beta_mem, o_esc), blind_mem,
                       blind_out, (rp, sc, sw, has_leaders, estart, ed2, egcs, eweight),
                       (i_form, i_goal, i_avoid, i_esc, i_pp, i_beta, i_shift), force, seen_out)
    return (force, o_held, o_prev_meas, o_prev_valid, o_beta_mem, o_esc, blind_out, seen_out,
            i_form, i_goal, i_avoid, i_esc, i_pp, i_beta, i_shift)

def _behaviors(formation, goal, counts, rd, rb, esc, rp, sc, sw, has_leaders, robots):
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
    for q in prange(R * M):
        r = q // M
        i = robots[q - r * M]
        g = r * N + i
        tx, ty, o_esc[r, i] = combine_behaviors(
            r, i, formation[r, i, 0], formation[r, i, 1], goal[r, i, 0], goal[r, i, 1], rd, rb,
            counts[g], counts[g + 1] - counts[g], esc[r, i], rp, sc, sw, has_leaders,
            (i_form, i_goal, i_avoid, i_esc))
        force[r, i, 0] = tx
        force[r, i, 1] = ty
    return force, o_esc, i_form, i_goal, i_avoid, i_esc


def _act(tick, force, x, y, th, wl, wr, rp, sc, nz, keys, pa, pb, nv, plo, phi, gmeta,
        gshape, gstart, gflat, old_rr, old_ro):
    """Wheels, motion and odometry of every robot, then the contacts (second half)."""
    R, N = x.shape
    o_x = np.empty((R, N))
    o_y = np.empty((R, N))
    o_th = np.empty((R, N))
    o_v = np.empty((R, N))
    o_om = np.empty((R, N))
    o_wl = np.empty((R, N))
    o_wr = np.empty((R, N))
    o_odo = np.empty((R, N, 3))
    for g in prange(R * N):
        r = g // N
        i = g - r * N
        (o_wl[r, i], o_wr[r, i], o_x[r, i], o_y[r, i], o_th[r, i], o_v[r, i], o_om[r, i],
         o_odo[r, i, 0], o_odo[r, i, 1], o_odo[r, i, 2]) = actuate(
            r, i, tick, force[r, i, 0], force[r, i, 1], wl[r, i], wr[r, i], x, y, th,
            math.cos(th[r, i]), math.sin(th[r, i]), rp, sc, nz, keys)
    rr, ro, c_rr, c_ro, c_now = contacts(o_x, o_y, rp, sc, pa, pb, nv, plo, phi, gmeta,
                                         gshape, gstart, gflat, old_rr, old_ro)
    return o_x, o_y, o_th, o_v, o_om, o_wl, o_wr, o_odo, rr, ro, c_rr, c_ro, c_now


_OUTER: dict[str, Callable[..., Any]] = {
    "tick_fused": _tick_fused, "sense": _sense, "control_nf": _control_nf,
    "behaviors": _behaviors, "act": _act}
_CACHE: dict[bool, dict[str, Callable[..., Any]]] = {}


def kernels(parallel: bool = False) -> dict[str, Callable[..., Any]]:
    """The tick kernels, serial or parallel, compiled on first use (cached on disk)."""
    if parallel not in _CACHE:
        _CACHE[parallel] = {k: variant(f, parallel) for k, f in _OUTER.items()}
        _CACHE[parallel]["contacts"] = contacts
    return _CACHE[parallel]
