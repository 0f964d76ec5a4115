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
    BLIND_DEAD_RECKON,
    BLIND_HOLD,
    BLIND_HOLD_WORLD,
    BLIND_MODE,
    BLIND_TICKS,
    DT,
    EST_WINDOW,
    K_C,
    MASS,
    RADIUS,
    REPAIR_TICKS,
    SETTLE,
    STATIONARY,
    SW_AVOID,
    SW_COMMUNICATION,
    SW_FOLLOW,
    SW_GOAL,
    SW_PREDICTION,
    W_AVOID,
    W_GOAL,
    avoid_force,
    escape,
    estimate_leader,
    estimate_window,
    formation_force,
    goal_force,
    to_current_frame,
    wrap_angle,
)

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
    _rk, rd, rb, rs, rn = readings
    d1m, am, _inr, vis, beta_c, v_c, odo, hold = percepts
    held, prev_meas, prev_valid, beta_mem, esc, reck, blind_t, held_hd, hist, hist_n = memory
    (o_held, o_prev_meas, o_prev_valid, o_beta_mem, o_esc, o_reck, o_blind_t, o_held_hd,
     o_hist, o_hist_n) = memory_out
    return nf_robot(r, i, ux, uy, rs, rn, heading, tick,
                    (d1m, am, vis, beta_c, v_c, rd, rb, odo, hold),
                    (held, prev_meas, prev_valid, beta_mem, esc),
                    (o_held, o_prev_meas, o_prev_valid, o_beta_mem, o_esc),
                    (reck, blind_t, held_hd, hist, hist_n),
                    (o_reck, o_blind_t, o_held_hd, o_hist, o_hist_n), static, info)


@njit(_nrt=False, inline="always")
def nf_robot(r, i, ux, uy, rs, rn, heading, tick, percepts, memory, memory_out, blind_mem,
             blind_out, static, info):
    """Neighbor following for robot i of replica r: keep formation with prediction and
    estimation over its leaders (3.7-3.22, 3.3), the blind rule (4.3.2 B), goal, avoid,
    escape, summed (4.1). Returns the total force and whether a leader was seen.

    The arrays come in tuples (few arguments, so numba can inline the call):
    percepts (d1m, am, vis, beta_c, v_c, rd, rb, odo, hold), its readings rd, rb[rs : rs + rn];
    memory and memory_out (held, prev_meas, prev_valid, beta_mem, esc); blind_mem and
    blind_out (reckoned, blind_ticks, held_heading, history, history_count); static
    (rp, sc, sw, has_leaders, estart, ed2, egcs, eweight); info (i_form, i_goal,
    i_avoid, i_esc, i_pp, i_beta, i_shift). ``heading`` is the robot's compass reading
    (used by the hold-world rule only).
    """
    d1m, am, vis, beta_c, v_c, rd, rb, odo, hold = percepts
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
                                                or math.hypot(px, py) >= sc[SETTLE]):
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
    tx, ty, o_esc[r, i] = combine_behaviors(r, i, ffx, ffy, ux, uy, rd, rb, rs, rn, esc[r, i],
                                            rp, sc, sw, has_leaders, rest,
                                            (i_form, i_goal, i_avoid, i_esc))
    return tx, ty, seen


@njit(_nrt=False, inline="always")
def combine_behaviors(r, i, ffx, ffy, ux, uy, rd, rb, rs, rn, side, rp, sc, sw, has_leaders,
                      rest, info):
    """Formation force (ffx, ffy) plus goal, avoid obstacle and local-minimum escape
    (4.3.2 A, C, D), summed by eq. 4.1 with the formation weight 1. Shared by every
    control law that keeps formation by a force (the built-in one and the baselines).
    Returns the total force and the escape side after this tick; writes the four
    behavior forces into ``info`` (i_form, i_goal, i_avoid, i_esc).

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
    for q in prange(R * M):
        r = q // M
        i = robots[q - r * M]
        g = r * N + i
        tx, ty, o_esc[r, i] = combine_behaviors(
            r, i, formation[r, i, 0], formation[r, i, 1], goal[r, i, 0], goal[r, i, 1], rd, rb,
            counts[g], counts[g + 1] - counts[g], esc[r, i], rp, sc, sw, has_leaders,
            hold[r, i] and not has_leaders[i], (i_form, i_goal, i_avoid, i_esc))
        force[r, i, 0] = tx
        force[r, i, 1] = ty
    return force, o_esc, i_form, i_goal, i_avoid, i_esc


#: the behaviors' sum for the robots of a law that gives a formation force (compiled on
#: first use)
behaviors: Callable[..., Any] = variant(_behaviors, False)
