"""Whole-tick kernels, composed of the per-robot stages of :mod:`.kernels`.

The same per-robot sensing (:func:`sense_robot`; on the fused tick the same calls in
the same order, a block of robots at a time, :func:`sense_stage`) and acting
(:func:`act_robot`) serve both ticks:

* the split tick: :func:`sense` (``kernels()["sense"]``) -> the laws ->
  :func:`act` (percept arrays in, a force per robot out);
* the fused tick: :func:`fused_kernel` compiles the templates :func:`_fused_block`
  and :func:`_tick_fused` around the stage a law offers (:class:`robosquad.law.Fused`),
  so that sense, the law and act of every robot are one compiled call. The same
  stage runs on the split tick through :func:`law_kernel`.

Robots are processed in blocks of :data:`BLOCK`; a block owns its scratch buffers.
The block loop is a ``prange``: each kernel exists compiled serially and with
``parallel=True`` (:func:`kernels`), and every robot's result depends only on the
state at the start of the tick, so both give the same bits for any number of
threads.

Why the code is shaped as it is (each measured, see ``docs/benchmarks.md``): the
per-robot work is compiled without reference counting (``_nrt=False``), because
numba's atomic reference-count updates on array arguments cost more than the
arithmetic; arrays reach it once per block (:func:`_fused_block`), not once per
robot; the stages are inlined into the block function, their arrays passed in
tuples where a call would have more than 30 arguments (CPython then passes them
as ``*args``, which numba cannot inline); and the block runs each stage as a loop
over its robots (sense all, the law for all, act for all), blocks of 128 robots.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from numba import prange, types
from numba.core import cgutils
from numba.extending import intrinsic, overload

from ..law import Fused
from .jit import DIGEST, njit, rebound, variant
from .kernels import (
    ACTIVE,
    DENSE_MAX,
    DETECT_ROBOTS,
    DT,
    MAX_WHEEL,
    NZ_COMPASS,
    NZ_MOTION,
    NZ_OBST_A,
    NZ_OBST_D,
    NZ_ODO_A,
    NZ_ODO_D,
    NZ_ORIENT,
    NZ_ROBOT_A,
    NZ_ROBOT_D,
    OBSTACLE_RANGE,
    OCCLUSION,
    PAIR_RADIUS,
    PRESENT,
    R_MAX,
    RADIUS,
    ROBOT_FOV,
    ROBOT_RANGE,
    SW_COMMUNICATION,
    act_draws,
    actuate,
    bearing,
    build_grid,
    cells_box,
    communicated,
    compass_drawn,
    grid_fill,
    grid_frame,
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
)
from .radio import in_view
from .rng import (
    ACTUATOR,
    COMMUNICATION,
    COMPASS,
    ODOMETRY,
    ROBOT_SENSOR,
    draw_units,
    units_to_normals,
)

BLOCK = 128
_SCRATCH = 64
#: a block counter's room: its own 64-byte cache line (and the line's neighbour
#: prefetched with it), so that no other datum shares it
_COUNTER = 16


@intrinsic
def _fetch_add(typingctx, counter, amount):
    """``counter[0]`` before adding ``amount`` to it, in one atomic step."""
    sig = types.int64(counter, types.int64)

    def codegen(context, builder, sig, args):
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, sig.args[0], ary,
                                       [context.get_constant(types.intp, 0)])
        return builder.atomic_rmw("add", ptr, args[1], "monotonic")

    return sig, codegen


fetch_add = cast(Callable[[np.ndarray, int], int], _fetch_add)

#: a claim from the back: :func:`claim_from`'s counter keeps those in its high 32 bits
_BACK = 1 << 32
_LOW = (1 << 32) - 1


@njit(_nrt=False, inline="always")
def claim_from(taken, nb_, w, nw):
    """The next of ``nb_`` blocks for a worker of a parallel loop (:func:`workers`): from
    the front (0, 1, ...) or from the back (nb_ - 1, nb_ - 2, ...), or ``nb_`` when none
    is left: worker ``w`` of the loop's ``nw``. The counter holds the claims from the
    front in its low 32 bits and those from the back in its high ones, so each claim sees
    both in one atomic step: a claim counts while the two together are below ``nb_``, and
    front and back meet without overlap. The first half of the workers (the first thread
    of two) take blocks from the front, the others from the back, so that on each tick
    each thread takes about the same robots as on the tick before: the state they read
    was written by the same core (taken in one order, a block went to either thread by
    turns, and its arrays came from the other core's cache half of the time). Which
    thread computes a block does not change a bit of its results."""
    front = 2 * w + 1 < nw
    old = fetch_add(taken, 1 if front else _BACK)
    lo = old & _LOW
    hi = old >> 32
    if lo + hi >= nb_:
        return nb_
    return lo if front else nb_ - 1 - hi


@njit(inner=True)
def workers(nb_):
    """The workers of a parallel loop over ``nb_`` blocks and their shared block
    counter.

    A ``prange`` over the blocks gives each thread an equal, fixed share (numba
    schedules statically), so a loop lasts as long as its slowest thread: on a shared
    machine, where one thread may wait for its core, the other then idles. A worker
    instead takes the next block from the counter (:func:`claim_from`) until none is left.
    There is one worker per block (the thread count is not known to cached code): a
    thread's first worker runs until the blocks are gone, its others find none. Which
    thread computes a block does not change a bit of its results."""
    return nb_, np.zeros(_COUNTER, dtype=np.int64)



@njit(inner=True)
def scratch(n, K, robots=1):
    """A block's buffers for n neighbours and room for ``robots`` n + K readings (one
    robot's at most n + K, with K polygons; :func:`sense_stage` stops a block early
    where the next robot's might not fit): neighbour ids, then reading keys,
    distances, bearings, inside flags and the robot-frame vectors of deferred
    readings (see :func:`sense_obstacles`)."""
    m = robots * n + K
    return (np.empty(n, dtype=np.int64), np.empty(m, dtype=np.int64), np.empty(m),
            np.empty(m), np.empty(m, dtype=np.bool_), np.empty((m, 2)))


@njit(_nrt=False, inner=True)
def compass_block(g0, g1, N, tick, th, sc, nz, keys, heads, dc):
    """Every robot's compass reading of this tick into ``heads`` (robots g0 .. g1 - 1):
    once per robot, read by its own law and by every follower's radio link. A noisy
    replica's normals first, for the block at once (see :func:`block_draws`), into the
    scratch rows ``dc`` (3 of BLOCK)."""
    g = g0
    while g < g1:
        r = g // N
        ia = g - r * N
        ib = min(N, ia + g1 - g)
        a = g - g0
        b = a + ib - ia
        if nz[r, NZ_COMPASS] != 0.0:
            draw_units(keys[r, 0], keys[r, 1], tick, COMPASS, 0, ia, dc[0, a:b], dc[1, a:b])
            units_to_normals(dc[0, a:b], dc[1, a:b], dc[2, a:b])
        for i in range(ia, ib):
            heads[r, i] = compass_drawn(r, i, th, sc, nz, dc[0, a + i - ia])
        g += ib - ia


@njit(_nrt=False, inner=True)
def block_edges(G, N, estart):
    """The most follow edges a block of robots has (g = r N + i, BLOCK robots a block)."""
    eb = 0
    for g0 in range(0, G, BLOCK):
        g1 = min(G, g0 + BLOCK)
        n = 0
        g = g0
        while g < g1:
            r = g // N
            ia = g - r * N
            ib = min(N, ia + g1 - g)
            n += estart[ib] - estart[ia]
            g += ib - ia
        eb = max(eb, n)
    return eb


@njit(inline="always")
def draw_scratch(eb):
    """A block's buffers for :func:`block_draws`: 8 rows of BLOCK robots' draws, 5 rows
    of ``eb`` edges' (:func:`block_edges`)."""
    return np.empty((8, BLOCK)), np.empty((5, eb))


@njit(_nrt=False, inner=True)
def block_draws(g0, g1, N, tick, want_comm, nz, keys, estart, dr, de):
    """The draws every robot g0 .. g1 - 1 reads on every tick its noise is on, for the
    whole block first, each source in a loop LLVM vectorises (see
    :func:`robosquad.engine.rng.draw_units`): robot q = g - g0 finds its wheels'
    uniforms in ``dr[0:2, q]``, its odometry's normals (a, b) in ``dr[2:4, q]`` and
    theta in ``dr[5, q]``; the follow edges of the block, in order, their robot
    sensor's normals in ``de[0:2]`` and their radio's uniform in ``de[3]``. The same
    bits as drawn one at a time, drawn where the replica's noise is on (a draw a
    robot does not read changes nothing)."""
    g = g0
    eo = 0
    while g < g1:
        r = g // N
        ia = g - r * N
        ib = min(N, ia + g1 - g)
        a = g - g0
        b = a + ib - ia
        k0 = keys[r, 0]
        k1 = keys[r, 1]
        if nz[r, NZ_MOTION] != 0.0:
            draw_units(k0, k1, tick, ACTUATOR, 0, ia, dr[0, a:b], dr[1, a:b])
            units_to_uniforms(dr[0, a:b], dr[1, a:b])
        if nz[r, NZ_ODO_D] != 0.0 or nz[r, NZ_ODO_A] != 0.0:
            draw_units(k0, k1, tick, ODOMETRY, 0, ia, dr[2, a:b], dr[3, a:b])
            units_to_normals(dr[2, a:b], dr[3, a:b], dr[4, a:b])
            draw_units(k0, k1, tick, ODOMETRY, 1, ia, dr[5, a:b], dr[6, a:b])
            units_to_normals(dr[5, a:b], dr[6, a:b], dr[7, a:b])
        ea = estart[ia]
        n = estart[ib] - ea
        if n:
            if nz[r, NZ_ROBOT_D] != 0.0 or nz[r, NZ_ROBOT_A] != 0.0:
                draw_units(k0, k1, tick, ROBOT_SENSOR, 0, ea, de[0, eo:eo + n],
                           de[1, eo:eo + n])
                units_to_normals(de[0, eo:eo + n], de[1, eo:eo + n], de[2, eo:eo + n])
            if want_comm and nz[r, NZ_ORIENT] != 0.0:
                draw_units(k0, k1, tick, COMMUNICATION, 0, ea, de[3, eo:eo + n],
                           de[4, eo:eo + n])
                units_to_uniforms(de[3, eo:eo + n], de[4, eo:eo + n])
        eo += n
        g += ib - ia


@njit(_nrt=False, inner=True)
def units_to_uniforms(u, w):
    """:func:`robosquad.engine.rng.uniforms` in place on a block's units: 2 u - 1."""
    for q in range(u.shape[0]):
        u[q] = 2.0 * u[q] - 1.0
        w[q] = 2.0 * w[q] - 1.0


@njit(inline="always")
def edge_outputs(R, E, fill):
    """Per-edge percepts of a tick: measured d1, alpha, in range, visible; communicated
    heading and speed (``fill`` where a follower does not communicate)."""
    return (np.empty((R, E)), np.empty((R, E)), np.empty((R, E), dtype=np.bool_),
            np.empty((R, E), dtype=np.bool_), np.full((R, E), fill), np.full((R, E), fill))


@njit(inner=True)
def neighbor_outputs(n):
    """Room for n neighbour readings: robot index, distance, bearing, radio heading and
    speed."""
    return (np.empty(n, dtype=np.int64), np.empty(n), np.empty(n), np.empty(n),
            np.empty(n))


@njit(inner=True)
def blind_outputs(reck, blind_t, held_hd, hist, hist_n):
    """The blind rule's and the window estimator's memory after a tick, starting as
    copies of the memory before it (robots and edges not touched keep theirs)."""
    return reck.copy(), blind_t.copy(), held_hd.copy(), hist.copy(), hist_n.copy()


@njit(_nrt=False, inline="always")
def sense_edges(r, i, tick, cf, sf, want_comm, heads, world, grid, pbuf, draws, out):
    """Every follow edge of robot i of replica r (4.3.1, 4.3.2 B): the measured (d1,
    alpha), in range, visible; and, when wanted and the follower communicates, the
    leader's heading (from ``heads``, the compass readings of the tick) and speed. The
    arrays come in tuples (see :func:`nf_robot`); ``draws``: :func:`block_draws`' edge
    rows and where robot i's edges start in them."""
    (x, y, th, v, rp, sc, nz, sw, keys, estart, eleader, pa, pb, nv, plo, phi, gmeta, gshape,
     gstart, gflat, frame) = world
    meta, shape, start, order = grid
    d1m, am, inr, vis, beta_c, v_c = out
    comm = want_comm and sw[i, SW_COMMUNICATION]
    de, eo = draws
    eo -= estart[i]
    for e in range(estart[i], estart[i + 1]):
        l = eleader[e]
        d1m[r, e], am[r, e], inr[r, e], vis[r, e] = sense_leader(
            r, e, i, l, tick, x, y, th, cf, sf, rp, sc, nz, keys, pa, pb, nv, plo, phi, gmeta,
            gshape, gstart, gflat, meta, shape, start, order, pbuf, de[0, eo + e],
            de[1, eo + e])
        if comm:
            beta_c[r, e], v_c[r, e] = communicated(r, e, i, l, tick, heads, v, rp, sc, nz, keys,
                                                   de[3, eo + e], frame)


@njit(_nrt=False, inline="always")
def sense_neighbors(r, i, tick, cf, sf, want_comm, fill, world, grid, pbuf, nbr, n_nbr, base,
                    out):
    """The ``neighbors`` percepts of robot i of replica r: every other robot within
    sensor range and (with occlusion on) in line of sight, ascending, written into
    the ``out`` arrays from ``base`` (index, d, bearing, heading, speed); returns the
    count. ``nbr[:n_nbr]`` are the robots within range, ascending."""
    (x, y, th, v, rp, sc, nz, sw, keys, estart, eleader, pa, pb, nv, plo, phi, gmeta, gshape,
     gstart, gflat, frame) = world
    meta, shape, start, order = grid
    o_j, o_d, o_b, o_h, o_v = out
    comm = want_comm and sw[i, SW_COMMUNICATION]
    n = 0
    for q in range(n_nbr):
        j = nbr[q]
        if rp[j, PRESENT] == 0.0:
            continue
        if sc[ROBOT_FOV] < math.pi and not in_view(bearing(
                cf * (x[r, j] - x[r, i]) + sf * (y[r, j] - y[r, i]),
                cf * (y[r, j] - y[r, i]) - sf * (x[r, j] - x[r, i])), sc[ROBOT_FOV]):
            continue  # outside the robot sensor's field of view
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


@njit(_nrt=False, inner=True)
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
def robot_contacts(r, i, g, n, buf, x, y, rp, keys, p):
    """The present robots j > i among the ``n`` neighbours in ``buf`` that robot i of
    replica r (g = r N + i) touches: their count; where ``keys`` has room, their keys
    g N + j are written into it from ``p`` on (the contacts' second pass)."""
    N = x.shape[1]
    c = 0
    for q in range(n):
        j = buf[q]
        if j > i and rp[j, PRESENT] != 0.0:
            d = math.sqrt((x[r, j] - x[r, i]) ** 2 + (y[r, j] - y[r, i]) ** 2)
            if d < rp[i, RADIUS] + rp[j, RADIUS]:
                if keys.shape[0]:
                    keys[p + c] = g * N + j
                c += 1
    return c


@njit(_nrt=False, inline="always")
def _touches(r, i, j, rr, x, y, rp):
    """Whether robot j of replica r is a neighbour of robot i within the radius whose
    square is ``rr`` (the test of :func:`neighbours`) that is present and touches it
    (the test of :func:`robot_contacts`)."""
    dx = x[r, j] - x[r, i]
    dy = y[r, j] - y[r, i]
    if dx * dx + dy * dy <= rr and rp[j, PRESENT] != 0.0:
        d = math.sqrt((x[r, j] - x[r, i]) ** 2 + (y[r, j] - y[r, i]) ** 2)
        return d < rp[i, RADIUS] + rp[j, RADIUS]
    return False


@njit(_nrt=False, inline="always")
def count_touching(r, i, radius, x, y, rp, meta, shape, start, order):
    """What :func:`robot_contacts` counts over :func:`neighbours` within ``radius``
    (the present robots j > i that robot i touches), counted in the cells directly:
    no neighbour list written, sorted or grown (the contacts' first pass, which only
    counts)."""
    N = x.shape[1]
    rr = radius * radius
    c = 0
    if N <= DENSE_MAX:
        for j in range(i + 1, N):
            if _touches(r, i, j, rr, x, y, rp):
                c += 1
        return c
    px = x[r, i]
    py = y[r, i]
    i0, i1, j0, j1 = cells_box(r, px - radius, py - radius, px + radius, py + radius, meta,
                               shape)
    ny = shape[r, 1]
    base = shape[r, 2]
    for ci in range(i0, i1 + 1 if j0 <= j1 else i0):  # a column's cells in one run
        cell = base + ci * ny
        for q in range(start[cell + j0], start[cell + j1 + 1]):
            j = order[q]
            if j > i and _touches(r, i, j, rr, x, y, rp):
                c += 1
    return c


@njit(_nrt=False, inline="always")
def polygon_contacts(r, i, g, x, y, rp, pa, pb, nv, plo, phi, gmeta, gshape, gstart, gflat,
                     pbuf, keys, p):
    """The polygons k that robot i of replica r (g = r N + i) touches or stands in:
    their count; where ``keys`` has room, their keys g K + k are written into it from
    ``p`` on (the contacts' second pass)."""
    K = plo.shape[0]
    nc = poly_candidates(x[r, i], y[r, i], rp[i, RADIUS], plo, phi, gmeta, gshape, gstart,
                         gflat, pbuf)
    c = 0
    for q in range(nc):
        k = pbuf[q]
        dist, _, _ = poly_nearest(x[r, i], y[r, i], pa, pb, k, nv)
        if dist < rp[i, RADIUS] or poly_contains(x[r, i], y[r, i], pa, pb, k):
            if keys.shape[0]:
                keys[p + c] = g * K + k
            c += 1
    return c


@njit(_nrt=False, inline="always")
def held(keys, key):
    """Whether the sorted ``keys`` hold ``key`` (a binary search: numpy's
    ``searchsorted`` compiles for about 1.5 s of CPU on a first run)."""
    lo = 0
    hi = keys.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if keys[mid] < key:
            lo = mid + 1
        else:
            hi = mid
    return lo < keys.shape[0] and keys[lo] == key


def _contacts(x, y, rp, sc, pa, pb, nv, plo, phi, gmeta, gshape, gstart, gflat, old_rr,
              old_ro, near):
    """Touching pairs of the new poses as sorted keys (robot-robot i < j:
    (r N + i) N + j; robot-polygon: (r N + i) K + k), and per replica the contacts
    that began (not in the old keys) and the contacts now: a pass that counts each
    robot's contacts, then one that writes the keys of the robots that have some.

    ``near`` (R, N): the robots that may touch another robot (the fused tick's
    :func:`may_touch`); a robot not near touches none, and it is not searched. Of
    shape (0, 0) (:data:`ALL_NEAR`): every robot is searched."""
    R, N = x.shape
    K = plo.shape[0]
    G = R * N
    every = near.shape[0] == 0
    searched = every
    for r in range(0 if every else R):
        for i in range(N):
            if near[r, i]:
                searched = True
                break
        if searched:
            break
    if not searched and K == 0:  # no robot searched, no polygon: no contact
        none = np.zeros(R, dtype=np.int64)
        return (np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), none, none.copy(),
                none.copy())
    # the cell grid only when some robot is searched (on most ticks of a formation none)
    meta, shape, start, order = build_grid(x if searched else np.empty((R, 0)),
                                           y if searched else np.empty((R, 0)),
                                           max(2.0 * sc[R_MAX], 1e-6))
    n_rr = np.zeros(G + 1, dtype=np.int64)
    n_ro = np.zeros(G + 1, dtype=np.int64)
    nb_ = (G + BLOCK - 1) // BLOCK
    counting = np.empty(0, dtype=np.int64)  # no room: the first pass only counts
    nw, taken = workers(nb_)
    for _w in prange(nw):
        blk = claim_from(taken, nb_, _w, nw)
        if blk >= nb_:
            continue
        pbuf = np.empty(K + 1, dtype=np.int64)
        while blk < nb_:
            for g in range(blk * BLOCK, min(G, (blk + 1) * BLOCK)):
                r = g // N
                i = g - r * N
                if rp[i, PRESENT] == 0.0:
                    continue  # counted 0, in no contact
                if every or near[r, i]:
                    n_rr[g + 1] = count_touching(r, i, 2.0 * sc[R_MAX], x, y, rp, meta, shape,
                                                 start, order)
                if K:
                    n_ro[g + 1] = polygon_contacts(r, i, g, x, y, rp, pa, pb, nv, plo, phi,
                                                   gmeta, gshape, gstart, gflat, pbuf,
                                                   counting, 0)
            blk = claim_from(taken, nb_, _w, nw)
    for g in range(G):
        n_rr[g + 1] += n_rr[g]
        n_ro[g + 1] += n_ro[g]
    rr = np.empty(n_rr[G], dtype=np.int64)
    ro = np.empty(n_ro[G], dtype=np.int64)
    # the keys, when there are any (none on most ticks: no parallel loop then)
    if n_rr[G] + n_ro[G]:
        for blk in prange(nb_):
            buf = np.empty(_SCRATCH, dtype=np.int64)
            pbuf = np.empty(K + 1, dtype=np.int64)
            for g in range(blk * BLOCK, min(G, (blk + 1) * BLOCK)):
                r = g // N
                i = g - r * N
                if n_rr[g + 1] > n_rr[g]:
                    n = -1
                    while n < 0:
                        n = neighbours(r, i, 2.0 * sc[R_MAX], x, y, meta, shape, start, order,
                                       buf)
                        if n < 0:
                            buf = np.empty(-n, dtype=np.int64)
                    robot_contacts(r, i, g, n, buf, x, y, rp, rr, n_rr[g])
                if n_ro[g + 1] > n_ro[g]:
                    polygon_contacts(r, i, g, x, y, rp, pa, pb, nv, plo, phi, gmeta, gshape,
                                     gstart, gflat, pbuf, ro, n_ro[g])
    began_rr = np.zeros(R, dtype=np.int64)
    began_ro = np.zeros(R, dtype=np.int64)
    now = np.zeros(R, dtype=np.int64)
    NN = N * N
    for q in range(rr.shape[0]):
        r = rr[q] // NN
        now[r] += 1
        if not held(old_rr, rr[q]):
            began_rr[r] += 1
    if K:
        NK = N * K
        for q in range(ro.shape[0]):
            r = ro[q] // NK
            now[r] += 1
            if not held(old_ro, ro[q]):
                began_ro[r] += 1
    return rr, ro, began_rr, began_ro, now


#: the contacts, compiled serial (called by the serial ticks and between runs); the
#: parallel ticks call their own parallel copy (:func:`_with_contacts`): a prange in a
#: function compiled without ``parallel=True`` runs serially even when a parallel tick
#: calls it, and the contacts were the largest serial part of a parallel tick
contacts = njit()(_contacts)
#: :func:`_contacts`' ``near`` that searches every robot
ALL_NEAR = np.zeros((0, 0), dtype=np.bool_)
_PARALLEL_CONTACTS: list[Callable[..., Any]] = []


def _with_contacts(names: dict[str, Any], parallel: bool) -> dict[str, Any]:
    """``names`` with ``contacts`` bound to the serial or the parallel compiled copy."""
    if parallel:
        if not _PARALLEL_CONTACTS:
            _PARALLEL_CONTACTS.append(variant(_contacts, True))
        names["contacts"] = _PARALLEL_CONTACTS[0]
    return names

@njit(inline="always")
def touch_reach(rp, sc):
    """How near robot centres must be at the start of a tick for two robots to touch
    after it: a robot moves at most its wheel bound times dt (the arc's chord is at most
    v dt, and |v| is at most the wheel bound), so two that touch after the tick
    (centres within their radii's sum) were within twice the largest radius plus twice
    the largest step before it; a relative margin of 1e-9 covers the roundings."""
    step = 0.0
    for i in range(rp.shape[0]):
        step = max(step, rp[i, MAX_WHEEL])
    return 2.0 * (sc[R_MAX] + step * sc[DT]) * (1.0 + 1e-9)


@njit(_nrt=False, inline="always")
def may_touch(r, i, x, y, rp, nbr, n_nbr, touch, reach):
    """Whether another robot may touch robot i of replica r after this tick: some present
    robot among its ``n_nbr`` neighbours ``nbr`` (every robot within ``reach`` of it) has
    its centre within ``touch`` (:func:`touch_reach`, widened by the roundings of i's
    coordinates after its move); True when ``reach`` does not cover that."""
    t = touch + 1e-9 * (1.0 + abs(x[r, i]) + abs(y[r, i]))
    if t > reach:
        return True
    tt = t * t
    for q in range(n_nbr):
        j = nbr[q]
        if rp[j, PRESENT] != 0.0:
            dx = x[r, j] - x[r, i]
            dy = y[r, j] - y[r, i]
            if dx * dx + dy * dy <= tt:
                return True
    return False


@njit(_nrt=False, inline="always")
def sense_robot(r, i, tick, now_t, reach, detect, want_comm, world, grid, paths, nbr, pbuf, rk,
                rd, rb, rin, rv, cutoff, touch, heads, draws, edges_out, goal_out):
    """The percepts of robot i of replica r, the sensing of both ticks (the fused tick
    makes the same calls in :func:`sense_stage`, a block of robots at a time): its
    follow edges (into ``edges_out``), the path's demand and the path bookkeeping
    after the tick (into ``goal_out``: goal, seg_index, seg_start), and its obstacle
    readings (into the scratch buffers rk, rd, rb, rin, rv; those surely measuring
    beyond ``cutoff`` deferred, see :func:`sense_obstacles`).

    ``touch`` > 0 (see :func:`touch_reach`): whether another robot may touch this one
    after the tick, from the robots within ``reach`` (True when it cannot tell: robots
    not sensed, or ``touch`` beyond ``reach``).

    Returns (need, cos theta, sin theta, readings, near): ``need`` > 0 when the
    scratch buffers must hold that many neighbours first (nothing written then)."""
    (x, y, th, _v, rp, sc, nz, _sw, keys, _estart, _eleader, pa, pb, nv, plo, phi, gmeta,
     gshape, gstart, gflat, frame) = world
    meta, shape, start, order = grid
    mode, seg, seg_count, seg_end, seg_idx, seg_start = paths
    goal, o_seg_idx, o_seg_start = goal_out
    n_nbr = 0
    if detect:
        n_nbr = neighbours(r, i, reach, x, y, meta, shape, start, order, nbr)
        if n_nbr < 0:  # scratch() sizes the readings for the neighbours and K polygons
            return -n_nbr, 0.0, 0.0, 0, True
    near = True
    if detect and touch > 0.0:
        near = may_touch(r, i, x, y, rp, nbr, n_nbr, touch, reach)
    cf = math.cos(th[r, i])  # one sin/cos per robot, reused by its edges and readings
    sf = math.sin(th[r, i])
    sense_edges(r, i, tick, cf, sf, want_comm, heads, world, grid, pbuf, draws, edges_out)
    goal[r, i, 0], goal[r, i, 1], o_seg_idx[r, i], o_seg_start[r, i] = path_demand(
        r, i, now_t, x, y, cf, sf, mode, seg, seg_count, seg_end, rp, sc, seg_idx, seg_start)
    nread = sense_obstacles(r, i, tick, x, y, cf, sf, rp, sc, nz, keys, pa, pb, nv, plo, phi,
                            gmeta, gshape, gstart, gflat, nbr, n_nbr, pbuf, rk, rd, rb, rin,
                            cutoff, rv)
    return 0, cf, sf, nread, near


@njit(_nrt=False, inline="always")
def act_robot(r, i, tick, fx, fy, cf, sf, x, y, th, rp, sc, nz, keys, wheels, draws, out):
    """Robot i of replica r moves under the force (fx, fy) of its frame: wheels, exact
    arc, odometry, into ``out`` (the one acting stage of both ticks); ``draws`` its
    draws of the tick (see :func:`actuate`)."""
    wl, wr = wheels
    o_x, o_y, o_th, o_v, o_om, o_wl, o_wr, o_odo = out
    (o_wl[r, i], o_wr[r, i], o_x[r, i], o_y[r, i], o_th[r, i], o_v[r, i], o_om[r, i],
     o_odo[r, i, 0], o_odo[r, i, 1], o_odo[r, i, 2]) = actuate(
        r, i, tick, fx, fy, wl[r, i], wr[r, i], x, y, th, cf, sf, rp, sc, nz, keys, draws)


@njit(inline="always")
def sense_outputs(R, N, E):
    """What :func:`sense_robot` writes for a tick: the edge percepts (radio NaN where a
    follower does not communicate), the goal demand and the path bookkeeping."""
    d1m, am, inr, vis, beta_c, v_c = edge_outputs(R, E, np.nan)
    return ((d1m, am, inr, vis, beta_c, v_c),
            (np.empty((R, N, 2)), np.empty((R, N), dtype=np.int64), np.empty((R, N))))


@njit(inline="always")
def act_outputs(R, N):
    """What :func:`act_robot` writes for a tick: x, y, theta, v, omega, the wheels and
    the odometry."""
    return (np.empty((R, N)), np.empty((R, N)), np.empty((R, N)), np.empty((R, N)),
            np.empty((R, N)), np.empty((R, N)), np.empty((R, N)), np.empty((R, N, 3)))


@njit(inline="always")
def law_outputs(R, N, E):
    """A law stage's overlay arrays (StepInfo's force fields; zero where not written):
    formation, goal, avoid and escape forces, predicted point, beta, prediction shift."""
    return (np.zeros((R, N, 2)), np.zeros((R, N, 2)), np.zeros((R, N, 2)), np.zeros((R, N, 2)),
            np.zeros((R, E, 2)), np.zeros((R, E)), np.zeros((R, E)))


@njit(inline="always")
def fused_outputs(R, N, E):
    """:func:`sense_outputs` and :func:`law_outputs` as the fused tick allocates them:
    not filled (NaN radio, zero overlay), each block fills its robots' rows
    (:func:`fill_block`) on the thread that computes it, instead of the whole arrays on
    one thread before the parallel loop."""
    return (((np.empty((R, E)), np.empty((R, E)), np.empty((R, E), dtype=np.bool_),
              np.empty((R, E), dtype=np.bool_), np.empty((R, E)), np.empty((R, E))),
             (np.empty((R, N, 2)), np.empty((R, N), dtype=np.int64), np.empty((R, N)))),
            (np.empty((R, N, 2)), np.empty((R, N, 2)), np.empty((R, N, 2)),
             np.empty((R, N, 2)), np.empty((R, E, 2)), np.empty((R, E)), np.empty((R, E))))


@njit(_nrt=False, inline="always")
def fill_block(g0, g1, N, estart, edges_out, info):
    """The fills of :func:`sense_outputs` (the radio's heading and speed NaN) and
    :func:`law_outputs` (zero) for robots g0 .. g1 - 1 and their follow edges: every
    edge belongs to one robot (``estart``), so the blocks together fill every row."""
    beta_c, v_c = edges_out[4], edges_out[5]
    i_form, i_goal, i_avoid, i_esc, i_pp, i_beta, i_shift = info
    g = g0
    while g < g1:
        r = g // N
        ia = g - r * N
        ib = min(N, ia + g1 - g)
        for i in range(ia, ib):
            for c in range(2):
                i_form[r, i, c] = 0.0
                i_goal[r, i, c] = 0.0
                i_avoid[r, i, c] = 0.0
                i_esc[r, i, c] = 0.0
        for e in range(estart[ia], estart[ib]):
            beta_c[r, e] = np.nan
            v_c[r, e] = np.nan
            i_pp[r, e, 0] = 0.0
            i_pp[r, e, 1] = 0.0
            i_beta[r, e] = 0.0
            i_shift[r, e] = 0.0
        g += ib - ia


# --------------------------------------------------------------------------- law memory
# ``memory_out`` starts as a copy of ``memory`` (robosquad.law.Fused): on the fused tick
# each block copies its own robots' rows (and their edges') before its law stage runs,
# on the thread that computes it, where Python copied every array before the call
# (serial on two threads, and a second pass over memory the law then reads again).
# An array's rows are a robot's when its second axis has N entries, an edge's when it
# has E (the stage writes only robot i's rows and its edges', the contract); an array
# of any other shape, or where N == E cannot tell which, is copied whole before the
# blocks (:func:`memory_whole`).
@njit(_nrt=False, inner=True, forceinline=True)
def rows_axis(a, R, N, E):
    """Which of robots (1) or edges (2) the rows of law memory ``a`` (an array of 2 axes
    or more, the replicas first) belong to, or 0: copied whole."""
    if a.shape[0] != R:
        return 0
    if a.shape[1] == N and N != E:
        return 1
    if a.shape[1] == E and E != N:
        return 2
    return 0


@intrinsic
def _copy_span(typingctx, dst, src, start, count):
    """Elements ``start .. start + count - 1`` of C-contiguous ``src`` into the same
    elements of ``dst`` (the same dtype), counted in the arrays' flat order: one
    ``memcpy``."""
    if dst.dtype != src.dtype or dst.layout != "C" or src.layout != "C":
        return None
    sig = types.void(dst, src, types.intp, types.intp)

    def codegen(context, builder, sig, args):
        d = context.make_array(sig.args[0])(context, builder, args[0])
        s = context.make_array(sig.args[1])(context, builder, args[1])
        size = context.get_abi_sizeof(context.get_data_type(sig.args[0].dtype))
        cgutils.raw_memcpy(builder, builder.gep(d.data, [args[2]]),
                           builder.gep(s.data, [args[2]]), args[3], size)
        return context.get_dummy_value()

    return sig, codegen


copy_span = cast(Callable[[np.ndarray, np.ndarray, int, int], None], _copy_span)


@njit(inner=True)
def _whole(a, o, R, N, E):
    """All of law memory ``a`` into ``o`` (one of another layout or dtype than its copy:
    not copied by rows or by one ``memcpy``)."""
    o[...] = a


def memory_rows(memory, memory_out, r, ia, ib, ea, eb, R, N, E):
    """Robots ia .. ib - 1 of replica r (their follow edges ea .. eb - 1) of every law
    memory array into ``memory_out`` (see above; compiled for the tuples' types)."""


def memory_whole(memory, memory_out, R, N, E):
    """Every law memory array not copied by block (see above) whole into ``memory_out``."""


def _one_span(a, o):
    """Whether law memory ``a`` can be copied into ``o`` as one span of memory (both
    C-contiguous, one dtype)."""
    return a.layout == "C" and o.layout == "C" and a.dtype == o.dtype


def _by_rows(a, o):
    """Whether law memory ``a`` (and ``o``) can be copied by rows: :func:`_one_span`, 2
    axes at least (the replicas, then robots or edges)."""
    return a.ndim >= 2 and _one_span(a, o)


def _unrolled(args, lines):
    """A function of ``args`` running ``lines`` (numba indexes a tuple of mixed types
    only by a constant, so the arrays' calls are written out one by one)."""
    src = f"def impl({args}):\n" + "".join(f"    {ln}\n" for ln in lines) + "    return None\n"
    scope: dict[str, Any] = {"rows_axis": rows_axis, "_whole": _whole, "copy_span": copy_span}
    exec(compile(src, "<robosquad.engine.tick law memory>", "exec"), scope)  # noqa: S102
    return scope["impl"]


@overload(memory_rows, jit_options={"_nrt": False})  # type: ignore[typeddict-unknown-key]
def _memory_rows(memory, memory_out, r, ia, ib, ea, eb, R, N, E):
    lines = []
    for k, (a, o) in enumerate(zip(memory, memory_out, strict=True)):
        if _by_rows(a, o):
            m, w = f"memory[{k}]", "".join(f" * memory[{k}].shape[{d}]" for d in range(2, a.ndim))
            lines += [f"axis = rows_axis({m}, R, N, E)",
                      "if axis == 1:",
                      f"    copy_span(memory_out[{k}], {m}, (r * N + ia){w}, (ib - ia){w})",
                      "elif axis == 2:",
                      f"    copy_span(memory_out[{k}], {m}, (r * E + ea){w}, (eb - ea){w})"]
    return _unrolled("memory, memory_out, r, ia, ib, ea, eb, R, N, E", lines)


@overload(memory_whole)
def _memory_whole(memory, memory_out, R, N, E):
    lines = []
    for k, (a, o) in enumerate(zip(memory, memory_out, strict=True)):
        m, out = f"memory[{k}]", f"memory_out[{k}]"
        # one memcpy where the layouts allow: an array assignment compiles numpy's
        # broadcasting and its error messages for each array type (about 9 s of CPU
        # of a first run for neighbor following's memory)
        whole = f"copy_span({out}, {m}, 0, {m}.size)"
        if _by_rows(a, o):
            lines += [f"if rows_axis({m}, R, N, E) == 0:", f"    {whole}"]
        elif _one_span(a, o):
            lines.append(whole)
        else:
            lines.append(f"_whole({m}, {out}, R, N, E)")
    return _unrolled("memory, memory_out, R, N, E", lines)


@njit(_nrt=False, inline="always")
def memory_block(g0, g1, N, estart, memory, memory_out, R, E):
    """:func:`memory_rows` of robots g0 .. g1 - 1 (g = r N + i), a replica's run at a
    time."""
    g = g0
    while g < g1:
        r = g // N
        ia = g - r * N
        ib = min(N, ia + g1 - g)
        memory_rows(memory, memory_out, r, ia, ib, estart[ia], estart[ib], R, N, E)
        g += ib - ia


@njit(_nrt=False, inline="always")
def sense_stage(g0, g1, N, tick, now_t, reach, detect, want_comm, world, grid, paths, nbr, pbuf,
                rk, rd, rb, rin, rv, touch, heads, edges_out, goal_out, i_nread, i_near, de, cs,
                rstart):
    """The fused tick's sensing of robots g0 .. g1 - 1 (:func:`sense_robot`, its cos and
    sin theta ``cs[0:2, q]`` computed before): robot q = g - g0's obstacle readings
    into the scratch buffers from ``rstart[q]`` to ``rstart[q + 1]`` (deferred beyond
    ``cs[2, q]``); ``de`` the block's edge draws (:func:`block_draws`). Returns (g1, 0);
    (g, n) when robot g needs scratch buffers of n entries, or (g, 0) when its readings
    might not fit in the room left (robots g0 .. g - 1 sensed, either way)."""
    (x, y, th, _v, rp, sc, nz, _sw, keys, estart, _eleader, pa, pb, nv, plo, phi, gmeta,
     gshape, gstart, gflat, frame) = world
    meta, shape, start, order = grid
    mode, seg, seg_count, seg_end, seg_idx, seg_start = paths
    goal, o_seg_idx, o_seg_start = goal_out
    K = plo.shape[0]
    n = 0
    rstart[0] = 0
    eo = 0
    for g in range(g0, g1):
        if g > g0 and n + nbr.shape[0] + K > rk.shape[0]:
            return g, 0  # the readings' room is full: the block goes on from robot g
        r = g // N
        i = g - r * N
        q = g - g0
        n_nbr = 0
        if detect:
            n_nbr = neighbours(r, i, reach, x, y, meta, shape, start, order, nbr)
            if n_nbr < 0:  # scratch() sizes the readings for the neighbours and K polygons
                return g, -n_nbr
        near = True
        if detect and touch > 0.0:
            near = may_touch(r, i, x, y, rp, nbr, n_nbr, touch, reach)
        cf = cs[0, q]
        sf = cs[1, q]
        sense_edges(r, i, tick, cf, sf, want_comm, heads, world, grid, pbuf, (de, eo),
                    edges_out)
        eo += estart[i + 1] - estart[i]
        goal[r, i, 0], goal[r, i, 1], o_seg_idx[r, i], o_seg_start[r, i] = path_demand(
            r, i, now_t, x, y, cf, sf, mode, seg, seg_count, seg_end, rp, sc, seg_idx,
            seg_start)
        nread = sense_obstacles(r, i, tick, x, y, cf, sf, rp, sc, nz, keys, pa, pb, nv, plo,
                                phi, gmeta, gshape, gstart, gflat, nbr, n_nbr, pbuf, rk[n:],
                                rd[n:], rb[n:], rin[n:], cs[2, q], rv[n:])
        i_nread[r, i] = nread
        i_near[r, i] = near
        n += nread
        rstart[q + 1] = n
    return g1, 0


@njit(_nrt=False, inline="always")
def act_stage(g0, g1, N, tick, world, wheels, i_total, dr, cs, act_out):
    """The fused tick's acting of robots g0 .. g1 - 1 (:func:`act_robot`) under the
    forces ``i_total``; ``dr`` the block's draws (:func:`block_draws`), ``cs`` the
    robots' cos and sin theta (:func:`sense_stage`)."""
    x, y, th = world[0], world[1], world[2]
    rp, sc, nz, keys = world[4], world[5], world[6], world[8]
    for g in range(g0, g1):
        r = g // N
        i = g - r * N
        q = g - g0
        act_robot(r, i, tick, i_total[r, i, 0], i_total[r, i, 1], cs[0, q], cs[1, q], x, y, th,
                  rp, sc, nz, keys, wheels, (dr[0, q], dr[1, q], dr[2, q], dr[3, q], dr[5, q]),
                  act_out)


@njit(inline="always")
def stage_scratch():
    """A block's buffers for the fused tick's stages: its robots' cos and sin theta and
    reading reach (3 rows of BLOCK), where each robot's readings start (BLOCK + 1)."""
    return np.empty((3, BLOCK)), np.empty(BLOCK + 1, dtype=np.int64)


# --------------------------------------------------------------------------- fused tick
# The two functions below are templates: :func:`fused_kernel` compiles them around a
# law's stage (the global name ``law_stage``), see robosquad.law.Fused.
def law_stage(*args: Any) -> Any:
    """Stands for a law's stage in the templates (they are compiled with the real one)."""
    raise RuntimeError("a template of robosquad.engine.tick called uncompiled")


fused_block = law_block = reading_reach = pack_readings = law_stage


@njit(_nrt=False, inline="always")
def no_reach(i, rp, sc):
    """A stage that reads every obstacle reading in full: none deferred."""
    return np.inf


@njit(_nrt=False, inline="always")
def readings5(rk, rd, rb, first, count, deferred):
    """A stage's ``readings`` as :class:`robosquad.law.Fused` describes them."""
    return rk, rd, rb, first, count


@njit(_nrt=False, inline="always")
def readings6(rk, rd, rb, first, count, deferred):
    """A stage's ``readings`` with the deferred readings' means of completion (a stage
    offering ``reading_reach``, see :func:`robosquad.engine.kernels.complete_reading`)."""
    return rk, rd, rb, first, count, deferred


def _fused_block(g0, g1, N, tick, now_t, reach, detect, want_comm, want_heading, world, grid,
                 paths, wheels, odo, hold, memory, memory_out, static, nbr, pbuf, rk, rd, rb, rin,
                 rv, touch, heads, edges_out, goal_out, act_out, info, i_sees, i_total, i_nread,
                 i_near, dr, de, staged):
    """The whole tick of robots g0 .. g1 - 1 (g = r N + i) in three loops over the block:
    sense every robot (:func:`sense_stage`: its readings one after another in the
    block's scratch buffers), the law's stage of every robot, then act
    (:func:`act_stage`). Each robot reads only the state at the start of the tick, so
    the order changes no bit; each loop keeps a smaller working set than one loop
    doing all three for each robot in turn.

    Compiled without reference counting (it allocates nothing): an array handed to a
    function from reference-counted code costs an atomic increment and decrement, so
    the arrays are handed over once per block, not once per robot. Returns (g1, 0)
    when done; (g, n) when robot g needs scratch buffers of n entries, or (g, 0) when
    the readings' room was full at robot g (the robots before it done: the caller goes
    on from robot g).
    """
    rp, sc, nz, keys = world[4], world[5], world[6], world[8]
    has_leaders = static[3]
    goal = goal_out[0]
    d1m, am, inr, vis, beta_c, v_c = edges_out
    cs, rstart = staged
    fill_block(g0, g1, N, world[9], edges_out, info)
    block_draws(g0, g1, N, tick, want_comm, nz, keys, world[9], dr, de)
    th = world[2]
    for g in range(g0, g1):
        r = g // N
        i = g - r * N
        cs[0, g - g0] = math.cos(th[r, i])  # one sin/cos per robot, for its edges and readings
        cs[1, g - g0] = math.sin(th[r, i])
        cs[2, g - g0] = reading_reach(i, rp, sc)
    g_end, need = sense_stage(g0, g1, N, tick, now_t, reach, detect, want_comm, world, grid,
                              paths, nbr, pbuf, rk, rd, rb, rin, rv, touch, heads, edges_out,
                              goal_out, i_nread, i_near, de, cs, rstart)
    # memory_out starts as a copy (robosquad.law.Fused): these robots' rows, just before
    # their stages read the same rows of memory
    memory_block(g0, g_end, N, world[9], memory, memory_out, world[0].shape[0],
                 static[5].shape[0])
    for g in range(g0, g_end):
        r = g // N
        i = g - r * N
        q = g - g0
        hd = heads[r, i] if want_heading else 0.0
        tx, ty, seen = law_stage(r, i, tick, goal[r, i, 0], goal[r, i, 1], hd,
                                 pack_readings(rk, rd, rb, rstart[q], rstart[q + 1] - rstart[q],
                                               (rv, keys, tick, nz[r, NZ_OBST_D],
                                                nz[r, NZ_OBST_A])),
                                 (d1m, am, inr, vis, beta_c, v_c, odo, hold),
                                 memory, memory_out, static, info)
        i_sees[r, i] = seen or not has_leaders[i] or rp[i, ACTIVE] == 0.0
        i_total[r, i, 0] = tx
        i_total[r, i, 1] = ty
    act_stage(g0, g_end, N, tick, world, wheels, i_total, dr, cs, act_out)
    return g_end, need


def _tick_fused(tick, want_comm, want_heading, x, y, th, v, wl, wr, odo, seg_idx, seg_start,
                hold, memory, memory_out, old_rr, old_ro, rp, sc, nz, sw, keys, has_leaders, estart,
                eleader, ed2, egcs, eweight, mode, seg, seg_count, seg_end, pa, pb, nv, plo, phi,
                gmeta, gshape, gstart, gflat, frame):
    """Sense, the law's stage, act and contacts of every robot in one compiled call.
    ``memory_out``, of ``memory``'s shapes, comes unfilled and is written in place: it
    starts as a copy of ``memory`` for the law (each block copies its own robots' rows
    before their stages, :func:`memory_block`; the arrays whose rows are neither a
    robot's nor an edge's first, whole, :func:`memory_whole`)."""
    R, N = x.shape
    E = ed2.shape[0]
    K = plo.shape[0]
    G = R * N
    now_t = tick * sc[DT]
    # the cell grid's frame here, its cells beside the compass readings (below)
    meta, shape, start, order = grid_frame(x, y, sc[PAIR_RADIUS])
    (edges_out, goal_out), info = fused_outputs(R, N, E)
    act_out = act_outputs(R, N)
    i_sees = np.empty((R, N), dtype=np.bool_)
    i_total = np.empty((R, N, 2))
    i_nread = np.empty((R, N), dtype=np.int64)
    # which robots may touch another after the tick: the contacts look only at those
    i_near = np.empty((R, N), dtype=np.bool_)
    reach = sc[OBSTACLE_RANGE] + sc[R_MAX]
    detect = sc[DETECT_ROBOTS] != 0.0
    touch = touch_reach(rp, sc)
    world = (x, y, th, v, rp, sc, nz, sw, keys, estart, eleader, pa, pb, nv, plo, phi, gmeta,
             gshape, gstart, gflat, frame)
    grid = (meta, shape, start, order)
    paths = (mode, seg, seg_count, seg_end, seg_idx, seg_start)
    static = (rp, sc, sw, has_leaders, estart, ed2, egcs, eweight)
    nb_ = (G + BLOCK - 1) // BLOCK
    memory_whole(memory, memory_out, R, N, E)
    # the compass readings first, when the law or the radio reads them, and the cell
    # grid's cells as one more job of that loop (the last from the front, the first from
    # the back: on two threads the second fills the grid while the first reads compasses)
    nh = N if want_comm or want_heading else 0
    heads = np.empty((R if nh else 0, nh))
    if nh:
        nw, taken = workers(nb_ + 1)
        for _w in prange(nw):
            blk = claim_from(taken, nb_ + 1, _w, nw)
            if blk > nb_:
                continue
            dc = np.empty((3, BLOCK))
            while blk <= nb_:
                if blk == nb_:
                    grid_fill(x, y, meta, shape, start, order)
                else:
                    compass_block(blk * BLOCK, min(G, (blk + 1) * BLOCK), N, tick, th, sc, nz,
                                  keys, heads, dc)
                blk = claim_from(taken, nb_ + 1, _w, nw)
    else:
        grid_fill(x, y, meta, shape, start, order)
    eb = block_edges(G, N, estart)
    nw, taken = workers(nb_)
    for _w in prange(nw):
        blk = claim_from(taken, nb_, _w, nw)
        if blk >= nb_:
            continue  # the blocks are taken: a thread's first worker ran them
        nbr, rk, rd, rb, rin, rv = scratch(_SCRATCH, K, BLOCK)
        pbuf = np.empty(K + 1, dtype=np.int64)
        dr, de = draw_scratch(eb)
        staged = stage_scratch()
        while blk < nb_:
            g = blk * BLOCK
            end = min(G, (blk + 1) * BLOCK)
            while g < end:
                g, need = fused_block(g, end, N, tick, now_t, reach, detect, want_comm,
                                      want_heading, world, grid, paths, (wl, wr), odo, hold,
                                      memory, memory_out, static, nbr, pbuf, rk, rd, rb, rin, rv,
                                      touch, heads, edges_out, goal_out, act_out, info, i_sees,
                                      i_total, i_nread, i_near, dr, de, staged)
                if need:
                    # scratch too small (a crowd): grow it, then go on from that robot
                    nbr, rk, rd, rb, rin, rv = scratch(need, K, BLOCK)
            blk = claim_from(taken, nb_, _w, nw)
    o_x, o_y = act_out[0], act_out[1]
    rr, ro, c_rr, c_ro, c_now = contacts(o_x, o_y, rp, sc, pa, pb, nv, plo, phi, gmeta,
                                         gshape, gstart, gflat, old_rr, old_ro, i_near)
    return (act_out, goal_out[1], goal_out[2], rr, ro, edges_out[3], edges_out[2], i_sees,
            info, i_total, i_nread, c_rr, c_ro, c_now)


# --------------------------------------------------------------------------- split tick
@njit(_nrt=False, inner=True)
def sense_block(g0, g1, N, tick, now_t, reach, detect, want_comm, world, grid, paths, nbr,
                pbuf, rk, rd, rb, rin, rv, heading, edges_out, goal_out, counts, dr, de):
    """The split tick's percepts of robots g0 .. g1 - 1: :func:`sense_robot` (the
    number of obstacle readings into ``counts[g + 1]``; ``heading``, every robot's
    compass reading, is written before). Compiled without reference counting, the
    arrays handed over once per block (see :func:`_fused_block`). Returns (g, 0) when
    done, or (g, n) when robot g needs scratch buffers of n entries."""
    estart = world[9]
    block_draws(g0, g1, N, tick, want_comm, world[6], world[8], estart, dr, de)
    eo = 0
    for g in range(g0, g1):
        r = g // N
        i = g - r * N
        need, _, _, nread, _ = sense_robot(r, i, tick, now_t, reach, detect, want_comm, world,
                                           grid, paths, nbr, pbuf, rk, rd, rb, rin, rv, np.inf,
                                           0.0, heading, (de, eo), edges_out, goal_out)
        if need:
            return g, need
        eo += estart[i + 1] - estart[i]
        counts[g + 1] = nread
    return g1, 0


@njit(_nrt=False, inner=True)
def readings_block(g0, g1, N, tick, reach, detect, world, grid, nbr, pbuf, rk, rd, rb, rin, rv,
                   counts, out):
    """The obstacle readings of robots g0 .. g1 - 1, sensed into the scratch buffers
    and copied to their places ``counts[g] ..`` in ``out`` (key, distance, bearing,
    inside). Returns as :func:`sense_block` does."""
    (x, y, th, _v, rp, sc, nz, _sw, keys, _estart, _eleader, pa, pb, nv, plo, phi, gmeta,
     gshape, gstart, gflat, frame) = world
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
                            n_nbr, pbuf, rk, rd, rb, rin, np.inf, rv)
        for q in range(n):
            o_key[a + q] = rk[q]
            o_d[a + q] = rd[q]
            o_b[a + q] = rb[q]
            o_in[a + q] = rin[q]
    return g1, 0


def _sense(tick, x, y, th, v, seg_idx, seg_start, rp, sc, nz, sw, keys, estart, eleader,
          mode, seg, seg_count, seg_end, pa, pb, nv, plo, phi, gmeta, gshape, gstart, gflat,
          frame, want_comm, want_nbrs):
    """Every robot's percepts of this tick (the split path's first half); the
    ``neighbors`` group only when ``want_nbrs`` (else its arrays are empty)."""
    R, N = x.shape
    E = eleader.shape[0]
    K = plo.shape[0]
    G = R * N
    now_t = tick * sc[DT]
    meta, shape, start, order = build_grid(x, y, sc[PAIR_RADIUS])
    heading = np.empty((R, N))
    edges_out, goal_out = sense_outputs(R, N, E)
    d1m, am, inr, vis, beta_c, v_c = edges_out
    goal, o_seg_idx, o_seg_start = goal_out
    counts = np.zeros(G + 1, dtype=np.int64)
    reach = sc[OBSTACLE_RANGE] + sc[R_MAX]
    detect = sc[DETECT_ROBOTS] != 0.0
    world = (x, y, th, v, rp, sc, nz, sw, keys, estart, eleader, pa, pb, nv, plo, phi, gmeta,
             gshape, gstart, gflat, frame)
    grid = (meta, shape, start, order)
    paths = (mode, seg, seg_count, seg_end, seg_idx, seg_start)
    nb_ = (G + BLOCK - 1) // BLOCK
    eb = block_edges(G, N, estart)
    for blk in prange(nb_):
        compass_block(blk * BLOCK, min(G, (blk + 1) * BLOCK), N, tick, th, sc, nz, keys,
                      heading, np.empty((3, BLOCK)))
    for blk in prange(nb_):
        nbr, rk, rd, rb, rin, rv = scratch(_SCRATCH, K)
        pbuf = np.empty(K + 1, dtype=np.int64)
        dr, de = draw_scratch(eb)
        g = blk * BLOCK
        end = min(G, (blk + 1) * BLOCK)
        while g < end:
            g, need = sense_block(g, end, N, tick, now_t, reach, detect, want_comm, world, grid,
                                  paths, nbr, pbuf, rk, rd, rb, rin, rv, heading, edges_out,
                                  goal_out, counts, dr, de)
            if need:
                nbr, rk, rd, rb, rin, rv = scratch(need, K)
    for g in range(G):
        counts[g + 1] += counts[g]
    total = counts[G]
    o_key = np.empty(total, dtype=np.int64)
    o_d = np.empty(total)
    o_b = np.empty(total)
    o_in = np.empty(total, dtype=np.bool_)
    readings = (o_key, o_d, o_b, o_in)
    for blk in prange(nb_):
        nbr, rk, rd, rb, rin, rv = scratch(_SCRATCH, K)
        pbuf = np.empty(K + 1, dtype=np.int64)
        g = blk * BLOCK
        end = min(G, (blk + 1) * BLOCK)
        while g < end:
            g, need = readings_block(g, end, N, tick, reach, detect, world, grid, nbr, pbuf, rk,
                                     rd, rb, rin, rv, counts, readings)
            if need:
                nbr, rk, rd, rb, rin, rv = scratch(need, K)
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

def _act(tick, force, x, y, th, wl, wr, rp, sc, nz, keys, pa, pb, nv, plo, phi, gmeta,
         gshape, gstart, gflat, old_rr, old_ro):
    """Every robot moves under its force (:func:`act_robot`), then the contacts (the
    split tick's second half)."""
    R, N = x.shape
    # the stage's assignment written out in the parallel loop: with act_robot's output
    # tuple there, numba's parallel loop lost the writes (2 threads gave garbage)
    o_x, o_y, o_th, o_v, o_om, o_wl, o_wr, o_odo = act_outputs(R, N)
    for g in prange(R * N):
        r = g // N
        i = g - r * N
        (o_wl[r, i], o_wr[r, i], o_x[r, i], o_y[r, i], o_th[r, i], o_v[r, i], o_om[r, i],
         o_odo[r, i, 0], o_odo[r, i, 1], o_odo[r, i, 2]) = actuate(
            r, i, tick, force[r, i, 0], force[r, i, 1], wl[r, i], wr[r, i], x, y, th,
            math.cos(th[r, i]), math.sin(th[r, i]), rp, sc, nz, keys,
            act_draws(r, i, tick, nz, keys))
    rr, ro, c_rr, c_ro, c_now = contacts(o_x, o_y, rp, sc, pa, pb, nv, plo, phi, gmeta,
                                         gshape, gstart, gflat, old_rr, old_ro, ALL_NEAR)
    return o_x, o_y, o_th, o_v, o_om, o_wl, o_wr, o_odo, rr, ro, c_rr, c_ro, c_now


# --------------------------------------------------------------------------- a law's stage
# A template like the fused tick's: :func:`law_kernel` compiles it around a law's stage.
def _law_block(q0, q1, robots, N, tick, goal, heading, counts, readings, percepts, memory,
               memory_out, static, info, force, seen_out):
    rk, rd, rb, deferred = readings
    M = robots.shape[0]
    for q in range(q0, q1):
        r = q // M
        i = robots[q - r * M]
        g = r * N + i
        tx, ty, seen = law_stage(r, i, tick, goal[r, i, 0], goal[r, i, 1], heading[r, i],
                                 pack_readings(rk, rd, rb, counts[g], counts[g + 1] - counts[g],
                                               deferred), percepts,
                                 memory, memory_out, static, info)
        force[r, i, 0] = tx
        force[r, i, 1] = ty
        seen_out[r, i] = seen


def _law_tick(tick, robots, goal, heading, counts, readings, percepts, memory, memory_out,
              static):
    """A law's stage over the split tick's percepts, for the robots listed: the force
    per robot (rows of other robots zero), whether each sees its leaders, and the
    overlay arrays (``memory_out`` starts as a copy of ``memory``, written in place)."""
    R, N = heading.shape
    E = static[5].shape[0]
    force = np.zeros((R, N, 2))
    seen_out = np.zeros((R, N), dtype=np.bool_)
    info = law_outputs(R, N, E)
    M = robots.shape[0]
    nb_ = (R * M + BLOCK - 1) // BLOCK
    # the split tick's readings are complete: nothing deferred (see sense_obstacles)
    full = (readings[0], readings[1], readings[2],
            (np.empty((0, 2)), np.zeros((1, 2), dtype=np.uint64), tick, 0.0, 0.0))
    for blk in prange(nb_):
        law_block(blk * BLOCK, min(R * M, (blk + 1) * BLOCK), robots, N, tick, goal, heading,
                  counts, full, percepts, memory, memory_out, static, info, force, seen_out)
    return force, seen_out, info


_OUTER: dict[str, Callable[..., Any]] = {"sense": _sense, "act": _act}
_CACHE: dict[bool, dict[str, Callable[..., Any]]] = {}


def kernels(parallel: bool = False) -> dict[str, Callable[..., Any]]:
    """The tick kernels, serial or parallel, compiled on first use (cached on disk)."""
    if parallel not in _CACHE:
        names = _with_contacts(dict(globals()), parallel)
        tag = ("parallel_" if parallel else "serial_") + DIGEST
        _CACHE[parallel] = {k: rebound(f, names, tag, parallel=parallel, link_last=True)
                            for k, f in _OUTER.items()}
        _CACHE[parallel]["contacts"] = names["contacts"]
    return _CACHE[parallel]


#: the kernels compiled around a law's stage: (stage, key, kind, parallel) -> kernel
_AROUND: dict[tuple[int, str, str, bool], Callable[..., Any]] = {}


def _around(offer: Fused, kind: str, parallel: bool) -> Callable[..., Any]:
    """A template of this module compiled with ``law_stage`` bound to the offer's stage:
    its block function (serial, without reference counting) and its outer loop."""
    key = (id(offer.robot), offer.key, kind, parallel)
    if key not in _AROUND:
        block_src, outer_src, block_name = (
            (_fused_block, _tick_fused, "fused_block") if kind == "fused"
            else (_law_block, _law_tick, "law_block"))
        names = _with_contacts(dict(globals()), parallel)
        names["law_stage"] = offer.robot
        deferring = offer.reading_reach is not None
        names["reading_reach"] = offer.reading_reach if deferring else no_reach
        names["pack_readings"] = readings6 if deferring else readings5
        tag = f"{offer.key}_{DIGEST}"
        names[block_name] = rebound(block_src, names, tag, _nrt=False, inner=True)
        _AROUND[key] = rebound(outer_src, names, ("parallel_" if parallel else "serial_") + tag,
                               parallel=parallel, link_last=True)
    return _AROUND[key]


def fused_kernel(offer: Fused, parallel: bool = False) -> Callable[..., Any]:
    """The whole tick (:func:`sense_robot`, the offer's stage, :func:`act_robot`, the
    contacts) as one compiled call, serial or parallel, compiled on first use and
    cached on disk under the offer's key."""
    return _around(offer, "fused", parallel)


def law_kernel(offer: Fused, parallel: bool = False) -> Callable[..., Any]:
    """The offer's stage over the split tick's percepts, for the robots listed: how a
    compiled law's ``command`` runs the same arithmetic as on the fused tick."""
    return _around(offer, "law", parallel)
