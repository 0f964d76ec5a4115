"""Compiled per-robot stages of one tick (numba, no fastmath, plain libm).

Each function here works on one robot (or one edge) of one replica and reads
only the state at the start of the tick, so the loops over robots that call them
may run in any order or on any number of threads with bit-identical results.
The stage functions are composed in :mod:`.tick` into whole-tick kernels.

Index constants name the columns of the packed model arrays built by
:mod:`.model`. Equation numbers are the thesis'.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import njit
from .radio import in_view
from .rng import (
    ACTUATOR,
    COMMUNICATION,
    COMPASS,
    OBSTACLE_SENSOR,
    ODOMETRY,
    ROBOT_SENSOR,
    normal_first,
    normal_pair,
    normals,
    uniform_pair,
    uniforms,
)
from .team import PATH_POSITION_SPEED, PATH_POSITION_TIME, PATH_SPEED_TIME

# robot parameter columns (model.rp); PRESENT and ACTIVE are 1.0 or 0.0, changed only
# by events between ticks (engine.events): an absent robot is not in the world (not
# sensed, no obstacle, no contacts), an inactive one does not move and sends nothing
(RADIUS, DIAMETER, MASS, MAX_WHEEL, MAX_ACCEL, TURN_LENGTH, K_C, PRESENT, ACTIVE,
 FRAME_ROOT) = range(10)
N_ROBOT_PARAMS = 10
# FRAME_ROOT: the robot whose formation frame robot i's radio messages carry (itself, or
# its group leader with ``path.frame: group``; engine.navigation.frame_turns)
# scalar slots (model.sc)
(
    DT,
    F_MAX,
    R_CTRL,
    STATIONARY,
    W_GOAL,
    W_AVOID,
    AVOID_MAX,
    AVOID_INFLUENCE,
    ESCAPE_FORCE,
    STAGNATION,
    CLEAR_ANGLE,
    GOAL_TOL,
    ROBOT_RANGE,
    OBSTACLE_RANGE,
    OCCLUSION,
    DETECT_ROBOTS,
    COMPASS_N,
    PAIR_RADIUS,
    R_MAX,
    POLY_REACH,
    BLIND_MODE,
    BLIND_TICKS,
    EST_WINDOW,
    REPAIR_TICKS,
    SETTLE,
    ROBOT_FOV,
    OBSTACLE_FOV,
    COMM_RANGE,
    COMM_OCCLUSION,
    LATENCY,
    CH_GOOD,
    CH_BAD,
    CH_LOSS,
    FALLBACK,
    FRAME_GROUP,
) = range(35)
N_SCALARS = 35
# ROBOT_FOV, OBSTACLE_FOV: half-angles of the sensors' fields of view, rad (pi: all
# round); COMM_*, LATENCY, CH_* (the channel's thresholds) and FALLBACK: the radio
# (engine.radio, engine.comms); FRAME_GROUP: 1 when some group places its slots in its
# leader's formation frame (``path.frame: group``, :func:`communicated`)
# blind rules (sc[BLIND_MODE]), in the order of scenario.model.BLIND_RULES
BLIND_HOLD, BLIND_HOLD_WORLD, BLIND_DEAD_RECKON = range(3)
# noise columns (model.nz), the order of NoiseLevels' fields
(
    NZ_ROBOT_D,
    NZ_ROBOT_A,
    NZ_OBST_D,
    NZ_OBST_A,
    NZ_COMPASS,
    NZ_ODO_D,
    NZ_ODO_A,
    NZ_ORIENT,
    NZ_MOTION,
) = range(9)
# switch columns (model.sw)
SW_GOAL, SW_FOLLOW, SW_AVOID, SW_PREDICTION, SW_COMMUNICATION = range(5)

TWO_PI = 2.0 * math.pi
#: teams up to this size search neighbours by all pairs, larger ones by a cell grid
DENSE_MAX = 32

jit = njit(_nrt=False)
#: the same, for a function that only compiled code calls (no Python wrappers)
inner = njit(_nrt=False, inner=True)
#: per-robot stages, inlined into the block loops (no per-call argument marshalling)
stage = njit(_nrt=False, inline="always")
#: a small function that only compiled code calls, inlined by LLVM at every call
#: (numba's ``forceinline``: LLVM's ``alwaysinline``, cheap to compile, unlike numba's
#: own inlining of ``inline="always"``), so that a call does not hold its caller's
#: arithmetic back
inlined = njit(_nrt=False, inner=True, forceinline=True)


# --------------------------------------------------------------------------- geometry
@njit(_nrt=False, forceinline=True)
def wrap_angle(a):
    """Wrap to [-pi, pi): ``(a + pi) % TWO_PI - pi`` with Python's float ``%`` (as the
    reference computes it), bit for bit, but without its call of the C library's
    ``fmod`` where ``a + pi`` lies within two turns of 0, as every angle of a tick does:
    there ``fmod`` is ``x``, or ``x`` less one turn (exact, by Sterbenz' lemma), and the
    sign rule of ``%`` follows (a negative rest gains a turn, a zero is +0)."""
    x = a + math.pi
    if not abs(x) < 2.0 * TWO_PI:  # far out, infinite or NaN: the operator itself
        return x % TWO_PI - math.pi
    if x >= TWO_PI:
        m = x - TWO_PI
    elif x <= -TWO_PI:
        m = x + TWO_PI
    else:
        m = x
    if m < 0.0:
        m += TWO_PI
    elif m == 0.0:
        m = 0.0  # fmod keeps the sign of a zero, % gives +0
    return m - math.pi


@inlined
def norm(x, y):
    """The length of (x, y) as sqrt(x*x + y*y): about 3 ns against about 20 ns for the
    C library's ``hypot``, which guards against an overflow or underflow of the squares
    that coordinates and forces bounded as the scenario's (``MAX_COORD``) cannot reach;
    the two differ in the last bit in some calls. The reference computes the same
    expression (``robosquad.reference.geometry.norm``)."""
    return math.sqrt(x * x + y * y)


# atan(z) = z + z t P(t), t = z*z, on |z| <= tan(pi/8): P's coefficients from a
# least-squares fit (in long double, Chebyshev basis, weighted to level the relative
# error) of (atan(z)/z - 1)/t on [0, tan(pi/8)**2], rounded once; the fit is within
# 1e-16 of P, 1e-17 of atan (tests/test_arctan2.py measures the whole function)
(_A0, _A1, _A2, _A3, _A4, _A5, _A6, _A7, _A8, _A9, _A10) = (
    -0.3333333333333333, 0.19999999999995602, -0.14285714284680892, 0.1111111101632003,
    -0.09090904618277669, 0.07692184059889266, -0.0666452288346837, 0.05858242008173622,
    -0.050859077369226596, 0.03924413732450078, -0.019191344680773693)
TAN_PI_8 = 0.41421356237309503
# j pi / 4, j = 0 .. 4, as hi + lo (hi the double nearest, lo the rest rounded)
_QUARTER_HI = np.array([0.0, 0.7853981633974483, 1.5707963267948966, 2.356194490192345,
                        3.141592653589793])
_QUARTER_LO = np.array([0.0, 3.061616997868383e-17, 6.123233995736766e-17,
                        9.184850993605148e-17, 1.2246467991473532e-16])
#: beyond this size (or for zero, infinite or NaN arguments) :func:`arctan2` is libm's
ARCTAN2_BIG = 1e300


@inlined
def arctan2(y, x):
    """atan2(y, x) in plain arithmetic (``+ - * /``, ``abs``, ``copysign``): within
    about 2.5 ulp of the exact angle, and the same bits on any IEEE-754 machine. The
    plane folded into the first octant (n = min(|x|, |y|) <= d = max), atan(n / d) as
    p = atan(z) with z = n / d, or pi/4 + atan(z) with z = (n - d) / (n + d) beyond
    tan(pi/8); then the angle j pi/4 +- p (j pi/4 in two parts), the sign of y's; the
    choices are selects, not branches (the quadrants of a tick's bearings do not
    follow a pattern a branch predictor learns). Both zero, either infinite or NaN,
    or either beyond ``ARCTAN2_BIG``: ``math.atan2``. The reference computes the same
    operations in the same order (``robosquad.reference.geometry.arctan2``)."""
    ax = abs(x)
    ay = abs(y)
    if not (ax < ARCTAN2_BIG and ay < ARCTAN2_BIG and (ax > 0.0 or ay > 0.0)):
        return math.atan2(y, x)
    swap = ay > ax
    n = min(ax, ay)
    d = max(ax, ay)
    big = n > TAN_PI_8 * d
    z = (n - d if big else n) / (n + d if big else d)
    t = z * z
    t2 = t * t
    t4 = t2 * t2
    pt = ((((_A0 + t * _A1) + t2 * (_A2 + t * _A3))
           + t4 * ((_A4 + t * _A5) + t2 * (_A6 + t * _A7)))
          + (t4 * t4) * ((_A8 + t * _A9) + t2 * _A10))
    p = z + z * (t * pt)
    j = 1 if big else 0
    j = 2 - j if swap else j  # pi/2 - angle
    j = 4 - j if x < 0.0 else j  # pi - angle
    p = -p if swap != (x < 0.0) else p
    return math.copysign(_QUARTER_HI[j] + (_QUARTER_LO[j] + p), y)


@inlined
def bearing(fx, fy):
    """Angle of a robot-frame vector (:func:`arctan2`); 0 (straight ahead) for the zero
    vector."""
    if fx == 0.0 and fy == 0.0:
        return 0.0
    return arctan2(fy, fx)


@inner
def chord_factor(phi):
    """sin(phi/2) / (phi/2), continuous at 0."""
    h = 0.5 * phi
    if abs(h) < 1e-8:
        return 1.0 - h * h / 6.0
    return math.sin(h) / h


@inlined
def segment_dist_sq(px, py, ax, ay, bx, by):
    """Squared distance from P to segment AB and its nearest point."""
    ex = bx - ax
    ey = by - ay
    ll = ex * ex + ey * ey
    t = ((px - ax) * ex + (py - ay) * ey) / ll if ll > 0 else 0.0
    t = min(max(t, 0.0), 1.0)
    qx = ax + t * ex
    qy = ay + t * ey
    dx = px - qx  # x * x: the bits of x ** 2, without numba's power loop
    dy = py - qy
    return dx * dx + dy * dy, qx, qy


@inner
def poly_contains(px, py, pa, pb, k):
    """Even-odd rule for point P in polygon k (sides pa[k, v] -> pb[k, v])."""
    inside = False
    for v in range(pa.shape[1]):
        ay = pa[k, v, 1]
        by = pb[k, v, 1]
        if (ay > py) != (by > py):
            ax = pa[k, v, 0]
            x_at = ax + (py - ay) * (pb[k, v, 0] - ax) / (by - ay)
            if px < x_at:
                inside = not inside
    return inside


@inner
def poly_nearest(px, py, pa, pb, k, nv):
    """Distance from P to polygon k's boundary (first of equal sides wins) and the point."""
    best = np.inf
    qx = qy = 0.0
    for v in range(nv[k]):
        d2, cx, cy = segment_dist_sq(px, py, pa[k, v, 0], pa[k, v, 1], pb[k, v, 0], pb[k, v, 1])
        if d2 < best:
            best = d2
            qx = cx
            qy = cy
    return math.sqrt(best), qx, qy


@inner
def _turn(ux, uy, vx, vy, wx, wy):
    return (vx - ux) * (wy - uy) - (vy - uy) * (wx - ux)


@inner
def poly_blocks(px, py, qx, qy, pa, pb, k, nv):
    """Polygon k cuts the segment P-Q (proper crossing of a side) or contains an end."""
    for v in range(nv[k]):
        ax, ay, bx, by = pa[k, v, 0], pa[k, v, 1], pb[k, v, 0], pb[k, v, 1]
        o1 = _turn(ax, ay, bx, by, px, py)
        o2 = _turn(ax, ay, bx, by, qx, qy)
        o3 = _turn(px, py, qx, qy, ax, ay)
        o4 = _turn(px, py, qx, qy, bx, by)
        if o1 * o2 < 0 and o3 * o4 < 0:
            return True
    return poly_contains(px, py, pa, pb, k) or poly_contains(qx, qy, pa, pb, k)


@inner
def poly_candidates(px, py, reach, plo, phi, gmeta, gshape, gstart, gflat, out):
    """Polygons whose bounding box is within ``reach`` of P, in ascending order, into
    ``out``; returns their count. Uses the bucket grid when the reach is covered."""
    K = plo.shape[0]
    n = 0
    r2 = (reach + 1e-9) ** 2
    if K <= 4 or reach > gmeta[3]:
        for k in range(K):
            dx = max(max(plo[k, 0] - px, px - phi[k, 0]), 0.0)
            dy = max(max(plo[k, 1] - py, py - phi[k, 1]), 0.0)
            if dx * dx + dy * dy <= r2:
                out[n] = k
                n += 1
        return n
    h = gmeta[2]
    ix = int(math.floor((px - gmeta[0]) / h))
    iy = int(math.floor((py - gmeta[1]) / h))
    if ix < 0 or ix >= gshape[0] or iy < 0 or iy >= gshape[1]:
        return 0
    c = ix * gshape[1] + iy
    for q in range(gstart[c], gstart[c + 1]):
        k = gflat[q]
        dx = max(max(plo[k, 0] - px, px - phi[k, 0]), 0.0)
        dy = max(max(plo[k, 1] - py, py - phi[k, 1]), 0.0)
        if dx * dx + dy * dy <= r2:
            out[n] = k
            n += 1
    return n


# --------------------------------------------------------------------------- neighbour grid
@njit(inner=True)
def build_grid(x, y, cell):
    """Cell grid per replica for neighbour queries (a pure function of positions).

    Returns (meta (R, 3): origin x, y and cell size; shape (R, 3): columns, rows,
    first cell; start (cells + 1,); order (R * N,): robot indices by cell, each
    cell in ascending index): :func:`grid_frame`, then :func:`grid_fill`.
    """
    meta, shape, start, order = grid_frame(x, y, cell)
    grid_fill(x, y, meta, shape, start, order)
    return meta, shape, start, order


@njit(inner=True)
def grid_frame(x, y, cell):
    """:func:`build_grid`'s frame: meta and shape, start zero and order not filled (the
    fused tick fills them beside the compass readings, :func:`grid_fill`)."""
    R, N = x.shape
    if N <= DENSE_MAX:  # small teams search all pairs: no grid needed
        return (np.zeros((R, 3)), np.zeros((R, 3), dtype=np.int64), np.zeros(1, dtype=np.int64),
                np.zeros(0, dtype=np.int64))
    meta = np.empty((R, 3))
    shape = np.empty((R, 3), dtype=np.int64)
    total = 0
    for r in range(R):
        x0 = x[r, 0]
        x1 = x0
        y0 = y[r, 0]
        y1 = y0
        for i in range(1, N):
            x0 = min(x0, x[r, i])
            x1 = max(x1, x[r, i])
            y0 = min(y0, y[r, i])
            y1 = max(y1, y[r, i])
        h = cell
        cap = 4 * N + 16
        while True:
            nx = int((x1 - x0) / h) + 1
            ny = int((y1 - y0) / h) + 1
            if nx * ny <= cap:
                break
            h *= 2.0
        meta[r, 0] = x0
        meta[r, 1] = y0
        meta[r, 2] = h
        shape[r, 0] = nx
        shape[r, 1] = ny
        shape[r, 2] = total
        total += nx * ny
    return meta, shape, np.zeros(total + 1, dtype=np.int64), np.empty(R * N, dtype=np.int64)


@njit(inner=True)
def grid_fill(x, y, meta, shape, start, order):
    """The cells of :func:`grid_frame`'s grid: ``start`` (zero before) and ``order``."""
    R, N = x.shape
    if N <= DENSE_MAX:
        return
    total = start.shape[0] - 1
    cell_of = np.empty(R * N, dtype=np.int64)
    for r in range(R):
        x0, y0, h = meta[r, 0], meta[r, 1], meta[r, 2]
        ny = shape[r, 1]
        for i in range(N):
            cx = int((x[r, i] - x0) / h)
            cy = int((y[r, i] - y0) / h)
            c = shape[r, 2] + cx * ny + cy
            cell_of[r * N + i] = c
            start[c + 1] += 1
    for c in range(total):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    for g in range(R * N):
        c = cell_of[g]
        order[fill[c]] = g % N if N > 0 else 0
        fill[c] += 1


@inner
def _insertion_sort(a, n):
    for p in range(1, n):
        v = a[p]
        q = p - 1
        while q >= 0 and a[q] > v:
            a[q + 1] = a[q]
            q -= 1
        a[q + 1] = v


@inlined
def cells_box(r, ax, ay, bx, by, meta, shape):
    """Cell index ranges of replica r's grid covering the box [ax, bx] x [ay, by]."""
    x0, y0, h = meta[r, 0], meta[r, 1], meta[r, 2]
    nx, ny = shape[r, 0], shape[r, 1]
    i0 = max(int(math.floor((ax - x0) / h)), 0)
    i1 = min(int(math.floor((bx - x0) / h)), nx - 1)
    j0 = max(int(math.floor((ay - y0) / h)), 0)
    j1 = min(int(math.floor((by - y0) / h)), ny - 1)
    return i0, i1, j0, j1


@stage
def neighbours(r, i, radius, x, y, meta, shape, start, order, out):
    """Robots j != i of replica r with centre distance <= radius, ascending, into out.

    Returns the count; -(needed) when ``out`` is too small.
    """
    N = x.shape[1]
    px = x[r, i]
    py = y[r, i]
    rr = radius * radius
    n = 0
    if N <= DENSE_MAX:
        for j in range(N):
            if j != i:
                dx = x[r, j] - px
                dy = y[r, j] - py
                if dx * dx + dy * dy <= rr:
                    if n < out.shape[0]:
                        out[n] = j
                    n += 1
    else:
        i0, i1, j0, j1 = cells_box(r, px - radius, py - radius, px + radius, py + radius, meta,
                                   shape)
        ny = shape[r, 1]
        base = shape[r, 2]
        # a column's cells j0 .. j1 are consecutive cells, so their robots one run of
        # ``order`` (the same robots in the same order as cell by cell, one loop not three)
        for ci in range(i0, i1 + 1 if j0 <= j1 else i0):
            c = base + ci * ny
            for q in range(start[c + j0], start[c + j1 + 1]):
                j = order[q]
                if j != i:
                    dx = x[r, j] - px
                    dy = y[r, j] - py
                    if dx * dx + dy * dy <= rr:
                        if n < out.shape[0]:
                            out[n] = j
                        n += 1
        if n <= out.shape[0]:
            _insertion_sort(out, n)
    if n > out.shape[0]:
        return -n
    return n


# --------------------------------------------------------------------------- sensing
@stage
def compass(r, i, tick, theta, sc, nz, keys):
    """Measured heading: Gaussian error, then quantization to n directions."""
    z = 0.0
    if nz[r, NZ_COMPASS] != 0.0:
        z = normal_first(keys[r], tick, COMPASS, 0, i, 0)
    return compass_drawn(r, i, theta, sc, nz, z)


@stage
def compass_drawn(r, i, theta, sc, nz, z):
    """:func:`compass` with its normal z (compass, sub 0, i) drawn before (for a block
    of robots at once, see :func:`robosquad.engine.tick.compass_block`), read only when
    the compass is noisy."""
    h = theta[r, i]
    if nz[r, NZ_COMPASS] != 0.0:
        h = h + nz[r, NZ_COMPASS] * z
    n = sc[COMPASS_N]
    if n > 0:
        q = TWO_PI / n
        h = np.rint(h / q) * q  # half-way cases to even, like Python's round
    return wrap_angle(h)


@stage
def sight_blocked(r, f, l, x, y, rp, sc, pa, pb, nv, plo, phi, gmeta, gshape, gstart, gflat,
                  meta, shape, start, order, pbuf):
    """The sight line follower -> leader is cut by a polygon or another robot's body."""
    N = x.shape[1]
    px, py = x[r, f], y[r, f]
    qx, qy = x[r, l], y[r, l]
    if plo.shape[0]:
        mx, my = 0.5 * (px + qx), 0.5 * (py + qy)
        half = 0.5 * norm(qx - px, qy - py)
        nc = poly_candidates(mx, my, half, plo, phi, gmeta, gshape, gstart, gflat, pbuf)
        for q in range(nc):
            if poly_blocks(px, py, qx, qy, pa, pb, pbuf[q], nv):
                return True
    rmax = sc[R_MAX]
    if N <= DENSE_MAX:
        for k in range(N):
            if k != f and k != l and rp[k, PRESENT] != 0.0:
                d2, _, _ = segment_dist_sq(x[r, k], y[r, k], px, py, qx, qy)
                if d2 < rp[k, RADIUS] * rp[k, RADIUS]:
                    return True
        return False
    i0, i1, j0, j1 = cells_box(r, min(px, qx) - rmax, min(py, qy) - rmax, max(px, qx) + rmax,
                               max(py, qy) + rmax, meta, shape)
    ny = shape[r, 1]
    base = shape[r, 2]
    # a robot whose centre lies outside the segment's box widened by rmax (and by a margin
    # far above the roundings of the distance below: 1e-9 relative, 1e-9 times the
    # coordinates) is farther than its radius from the segment, so its distance, with
    # its division, need not be computed: the same answer (most robots of the cells
    # searched lie outside that box)
    m = rmax * (1.0 + 1e-9) + 1e-9 * (1.0 + abs(px) + abs(py) + abs(qx) + abs(qy))
    lox = min(px, qx) - m
    hix = max(px, qx) + m
    loy = min(py, qy) - m
    hiy = max(py, qy) + m
    for ci in range(i0, i1 + 1 if j0 <= j1 else i0):  # a column's cells in one run
        c = base + ci * ny
        for q in range(start[c + j0], start[c + j1 + 1]):
            k = order[q]
            kx = x[r, k]
            ky = y[r, k]
            if kx < lox or kx > hix or ky < loy or ky > hiy:
                continue
            if k != f and k != l and rp[k, PRESENT] != 0.0:
                d2, _, _ = segment_dist_sq(kx, ky, px, py, qx, qy)
                if d2 < rp[k, RADIUS] * rp[k, RADIUS]:
                    return True
    return False


@stage
def sense_leader(r, e, f, l, tick, x, y, theta, cf, sf, rp, sc, nz, keys, pa, pb, nv, plo, phi,
                 gmeta, gshape, gstart, gflat, meta, shape, start, order, pbuf, zd, za):
    """One follow edge (4.3.1, 4.3.2 B): measured (d1, alpha), in range, visible; (zd,
    za) the edge's normals of the tick (robot_sensor, sub 0, e), drawn before (for a
    block of robots at once, see :func:`robosquad.engine.tick.block_draws`), read only
    when the robot sensor is noisy."""
    dx = x[r, l] - x[r, f]
    dy = y[r, l] - y[r, f]
    bx = cf * dx + sf * dy
    by = cf * dy - sf * dx
    d1 = norm(bx, by)  # d1 of eqs. 3.3-3.4
    alpha = bearing(bx, by)  # alpha of eqs. 3.3-3.4
    # a dormant edge (leader = follower, see engine.events) or an absent leader is
    # never in sight, nor one outside the field of view
    near = (d1 <= sc[ROBOT_RANGE] and l != f and rp[l, PRESENT] != 0.0
            and in_view(alpha, sc[ROBOT_FOV]))
    vis = near
    if near and sc[OCCLUSION] != 0.0:
        vis = not sight_blocked(r, f, l, x, y, rp, sc, pa, pb, nv, plo, phi, gmeta, gshape,
                                gstart, gflat, meta, shape, start, order, pbuf)
    if nz[r, NZ_ROBOT_D] != 0.0 or nz[r, NZ_ROBOT_A] != 0.0:
        d1 = max(d1 + nz[r, NZ_ROBOT_D] * zd, 0.0)
        alpha = alpha + nz[r, NZ_ROBOT_A] * za
    return d1, alpha, near, vis


@stage
def communicated(r, e, f, l, tick, heads, v, rp, sc, nz, keys, u, frame):
    """beta from the two compass headings (+ uniform error), and the leader's speed;
    NaN for both when the leader's radio is silent (failed or absent). ``heads``: every
    robot's :func:`compass` reading of this tick (drawn once per robot, not per edge);
    ``u`` the edge's uniform on [-1, 1) (communication, sub 0, e), drawn before.

    With ``path.frame: group`` (``sc[FRAME_GROUP]``) the leader's message carries its
    group leader's formation frame instead (relayed): that robot's compass turned by
    ``frame[r, g]`` (the frame's heading less the robot's, :func:`frame_turns` of
    engine.navigation), and its speed along that frame."""
    if rp[l, ACTIVE] == 0.0 or l == f:
        return np.nan, np.nan
    if sc[FRAME_GROUP] != 0.0:
        g = int(rp[l, FRAME_ROOT])
        if rp[g, ACTIVE] == 0.0:
            g = l
        turn = frame[r, g]
        beta = heads[r, g] + turn - heads[r, f]
        vl = v[r, g] * math.cos(turn)
    else:
        beta = heads[r, l] - heads[r, f]
        vl = v[r, l]
    if nz[r, NZ_ORIENT] != 0.0:
        beta = beta + nz[r, NZ_ORIENT] * u
    return wrap_angle(beta), vl


@stage
def neighbour_reading(r, i, j, tick, x, y, cf, sf, nz, keys):
    """Robot j as robot i's robot sensor measures it (the ``neighbors`` percepts):
    centre distance and bearing in i's frame, with the robot-sensor noise drawn at
    (robot_sensor, sub 1, i, j), apart from the follow edges' draws (sub 0)."""
    dx = x[r, j] - x[r, i]
    dy = y[r, j] - y[r, i]
    bx = cf * dx + sf * dy
    by = cf * dy - sf * dx
    d = norm(bx, by)
    b = bearing(bx, by)
    if nz[r, NZ_ROBOT_D] != 0.0 or nz[r, NZ_ROBOT_A] != 0.0:
        zd, za = normal_pair(keys[r], tick, ROBOT_SENSOR, 1, i, j)
        d = max(d + nz[r, NZ_ROBOT_D] * zd, 0.0)
        b = b + nz[r, NZ_ROBOT_A] * za
    return d, b


@stage
def neighbour_communicated(r, i, j, tick, theta, v, rp, sc, nz, keys):
    """Robot j's heading relative to robot i's (both compasses, plus the orientation
    error drawn at (communication, sub 1, i, j)) and j's speed, by radio (NaN when
    j's radio is silent)."""
    if rp[j, ACTIVE] == 0.0:
        return np.nan, np.nan
    beta = compass(r, j, tick, theta, sc, nz, keys) - compass(r, i, tick, theta, sc, nz, keys)
    if nz[r, NZ_ORIENT] != 0.0:
        u, _ = uniform_pair(keys[r], tick, COMMUNICATION, 1, i, j)
        beta = beta + nz[r, NZ_ORIENT] * u
    return wrap_angle(beta), v[r, j]


#: the largest |z| of :func:`robosquad.engine.rng.normal_pair`: sqrt(-2 ln 2**-53) =
#: 8.5718 (its uniform is at most 1 - 2**-53), rounded up
NORMAL_BOUND = 8.6


@stage
def _store_reading(n, fx, fy, dist, key, inside, far, fov, out_key, out_d, out_b, out_inside,
                   out_v):
    """Write one obstacle reading (robot-frame vector fx, fy) at slot ``n`` of the out_*
    buffers of :func:`sense_obstacles`, deferred beyond ``far``; returns the next free
    slot (``n`` again for a reading outside the field of view: unseen, unless touching,
    at distance 0)."""
    if dist > far:
        b = np.nan
        out_v[n, 0] = fx
        out_v[n, 1] = fy
    else:
        b = bearing(fx, fy)
        if not (inside or dist == 0.0 or in_view(b, fov)):
            return n
    out_key[n] = key
    out_d[n] = dist
    out_b[n] = b
    out_inside[n] = inside
    return n + 1


@stage
def sense_obstacles(r, i, tick, x, y, cf, sf, rp, sc, nz, keys, pa, pb, nv, plo, phi, gmeta,
                    gshape, gstart, gflat, nbr, n_nbr, pbuf, out_key, out_d, out_b, out_inside,
                    cutoff, out_v):
    """Obstacle-sensor readings of robot i (4.3.1): nearest point of every polygon, then
    of every other robot (``nbr``: its neighbours, ascending), within range.

    Writes into the out_* buffers from 0 and returns the count (key order: polygon k
    -> k, robot j -> K + j; noise keyed by (robot, key)).

    A reading that measures beyond ``cutoff`` whatever its noise draw (its distance
    less the largest distance error, with a sensor seeing all round) is written
    deferred: its bearing NaN, its distance the one before noise, its robot-frame
    vector in ``out_v``; neither its bearing nor its draw is computed
    (:func:`complete_reading` gives the same numbers later). The draws are addressed
    by (robot, key), so skipping one moves no other. ``cutoff`` = inf: none deferred.
    """
    K = plo.shape[0]
    rng = sc[OBSTACLE_RANGE]
    px, py = x[r, i], y[r, i]
    # a reading whose distance exceeds this cannot measure at or below the cutoff (the
    # relative margin covers the roundings of the noisy distance and of the law's test)
    far = np.inf
    if sc[OBSTACLE_FOV] >= math.pi:
        far = (cutoff + NORMAL_BOUND * abs(nz[r, NZ_OBST_D])) * (1.0 + 1e-9) + 1e-12
    n = 0
    if K:
        nc = poly_candidates(px, py, rng, plo, phi, gmeta, gshape, gstart, gflat, pbuf)
        for q in range(nc):
            k = pbuf[q]
            dist, qx, qy = poly_nearest(px, py, pa, pb, k, nv)
            inside = poly_contains(px, py, pa, pb, k)
            if inside:
                # inside: distance 0, the obstacle taken to lie beyond the nearest exit
                dist = 0.0
                vx, vy = px - qx, py - qy
            else:
                vx, vy = qx - px, qy - py
            if dist <= rng:
                n = _store_reading(n, cf * vx + sf * vy, cf * vy - sf * vx, dist, k, inside,
                                   far, sc[OBSTACLE_FOV], out_key, out_d, out_b, out_inside,
                                   out_v)
    if sc[DETECT_ROBOTS] != 0.0:
        for q in range(n_nbr):
            j = nbr[q]
            if rp[j, PRESENT] == 0.0:
                continue
            vx = x[r, j] - px
            vy = y[r, j] - py
            # nearest point of j's disc; 0 once our centre is inside it
            surface = max(norm(vx, vy) - rp[j, RADIUS], 0.0)
            if surface <= rng:
                n = _store_reading(n, cf * vx + sf * vy, cf * vy - sf * vx, surface, K + j,
                                   False, far, sc[OBSTACLE_FOV], out_key, out_d, out_b,
                                   out_inside, out_v)
    if nz[r, NZ_OBST_D] != 0.0 or nz[r, NZ_OBST_A] != 0.0:
        for q in range(n):
            if out_b[q] != out_b[q]:
                continue  # deferred
            out_d[q], out_b[q] = measured_reading(out_d[q], out_b[q], keys[r], tick, i,
                                                  out_key[q], nz[r, NZ_OBST_D],
                                                  nz[r, NZ_OBST_A])
    return n


@stage
def measured_reading(d, b, key, tick, i, reading_key, sd, sa):
    """The obstacle sensor's noise on a true (distance, bearing) of robot i (4.3.1): a
    normal pair keyed by (robot, reading key), scaled by the deviations ``sd``, ``sa``;
    the distance not below 0."""
    zd, za = normal_pair(key, tick, OBSTACLE_SENSOR, 0, i, reading_key)
    return max(d + sd * zd, 0.0), b + sa * za


@stage
def complete_reading(readings, r, i, q):
    """The measured (distance, bearing) of reading q of robot i of replica r in a
    fused stage's ``readings`` (key, distance, bearing, first, count, deferred), as
    :func:`sense_obstacles` would have measured it had it not deferred it (see
    :class:`robosquad.law.Fused`, ``reading_reach``); a reading not deferred as it is."""
    rk, rd, rb = readings[0], readings[1], readings[2]
    rv, keys, tick, sd, sa = readings[5]
    d = rd[q]
    b = rb[q]
    if b == b or q >= rv.shape[0]:
        return d, b
    b = bearing(rv[q, 0], rv[q, 1])
    if sd != 0.0 or sa != 0.0:
        d, b = measured_reading(d, b, keys[r], tick, i, rk[q], sd, sa)
    return d, b


@stage
def path_demand(r, i, now, x, y, cf, sf, mode, seg, seg_count, seg_end, rp, sc, seg_idx,
                seg_start):
    """Velocity demand (u_x, u_y) of a group leader's path (4.3.2 A), robot frame, and the
    segment bookkeeping after this tick (index, start time).

    speed-time: (v, l omega), which the actuator turns into exactly (v, omega);
    position-time: toward the point at distance / time left; position-speed: at the
    cruise speed, slower on arrival. A point counts as reached within the tolerance.
    """
    m = mode[i]
    ux = 0.0
    uy = 0.0
    k = seg_idx[r, i]
    t0 = seg_start[r, i]
    if m == PATH_SPEED_TIME:
        j = 0
        while j < seg_count[i] and seg_end[i, j] <= now:
            j += 1
        if j < seg_count[i]:
            ux = seg[i, j, 0]
            uy = rp[i, TURN_LENGTH] * seg[i, j, 1]
    elif m == PATH_POSITION_TIME or m == PATH_POSITION_SPEED:
        n_seg = seg_count[i]
        if k < n_seg:
            if norm(seg[i, k, 0] - x[r, i], seg[i, k, 1] - y[r, i]) < sc[GOAL_TOL]:
                k += 1
                t0 = now
        if k < n_seg:
            dx = seg[i, k, 0] - x[r, i]
            dy = seg[i, k, 1] - y[r, i]
            dist = norm(dx, dy)
            if m == PATH_POSITION_TIME:
                left = seg[i, k, 2] - (now - t0)
                speed = dist / max(left, sc[DT])
            else:
                speed = min(seg[i, k, 2], dist / sc[DT])
            if dist > 0:
                ux = speed * (cf * dx + sf * dy) / dist
                uy = speed * (cf * dy - sf * dx) / dist
    return ux, uy, k, t0


# --------------------------------------------------------------------------- actuation
@stage
def actuate(r, i, tick, fx, fy, wl_prev, wr_prev, x, y, theta, cf, sf, rp, sc, nz, keys, draws):
    """Force -> wheel speeds -> one arc of motion -> odometry (4.3.3, docs/model.md).

    u = F dt / m; v = u_x, omega = u_y / l (no sideways motion); both wheels scaled
    together to the bound; motion error; bound again; then the acceleration limit on
    the change from the previous tick, both wheels' changes scaled together. Scaling
    the change as a whole keeps the ratio of the change in v to the change in omega
    (from rest: the commanded turn radius), where clipping each wheel alone would
    bend the path (a 90 degree speed-time turn ended at 93); limiting last means
    neither the error nor the bound can break the acceleration limit. Returns
    wl, wr, new x, y, theta, v, omega and the measured odometry (a, b, phi);
    cf, sf are cos and sin of the heading at the start of the tick; ``draws`` the
    robot's draws of the tick (:func:`act_draws`), read only where their noise is on.
    """
    if rp[i, ACTIVE] == 0.0:
        # failed or not yet joined: the wheels are stopped at once and it stays put
        return 0.0, 0.0, x[r, i], y[r, i], theta[r, i], 0.0, 0.0, 0.0, 0.0, 0.0
    dt = sc[DT]
    k = dt / rp[i, MASS]
    v = fx * k
    omega = fy * k / rp[i, TURN_LENGTH]
    half = 0.5 * rp[i, DIAMETER]
    wl = v - omega * half
    wr = v + omega * half
    mw = rp[i, MAX_WHEEL]
    peak = max(abs(wl), abs(wr))
    if peak > mw:
        scale = mw / peak
        wl *= scale
        wr *= scale
    e = nz[r, NZ_MOTION]
    zl, zr, za, zb, zp = draws
    if e != 0.0:
        wl = wl * (1.0 + e * zl)
        wr = wr * (1.0 + e * zr)
        peak = max(abs(wl), abs(wr))
        if peak > mw:
            scale = mw / peak
            wl *= scale
            wr *= scale
    dl = wl - wl_prev
    dr = wr - wr_prev
    dv = rp[i, MAX_ACCEL] * dt
    step = max(abs(dl), abs(dr))
    if step > dv:
        s = dv / step
        wl = wl_prev + dl * s
        wr = wr_prev + dr * s
    # the last rounding of a step between two in-bound speeds may land an ulp outside
    wl = min(max(wl, -mw), mw)
    wr = min(max(wr, -mw), mw)
    # exact motion at constant (v, omega) over the tick: an arc, whose chord of length
    # v dt sin(h) / h (h = phi / 2) points along the mid heading theta + h; its cosine
    # and sine by the angle-sum rule from theta's (cf, sf) and h's
    v = 0.5 * (wl + wr)
    omega = (wr - wl) / rp[i, DIAMETER]
    phi = omega * dt
    h = 0.5 * phi
    sh = math.sin(h)
    ch = math.cos(h)
    chord = v * dt * ((1.0 - h * h / 6.0) if abs(h) < 1e-8 else sh / h)
    nxp = x[r, i] + chord * (cf * ch - sf * sh)
    nyp = y[r, i] + chord * (sf * ch + cf * sh)
    nth = wrap_angle(theta[r, i] + phi)
    a = chord * ch
    b = chord * sh
    if nz[r, NZ_ODO_D] != 0.0 or nz[r, NZ_ODO_A] != 0.0:
        a = a + nz[r, NZ_ODO_D] * za
        b = b + nz[r, NZ_ODO_D] * zb
        phi = phi + nz[r, NZ_ODO_A] * zp
    return wl, wr, nxp, nyp, nth, v, omega, a, b, phi


@stage
def act_draws(r, i, tick, nz, keys):
    """Robot i's draws of the tick for :func:`actuate`, one robot at a time (the split
    tick; the fused one draws a block of robots at once): the wheels' uniforms
    (actuator), the odometry's normals (a, b) and theta; zeros where the noise is off."""
    zl = zr = za = zb = zp = 0.0
    if nz[r, NZ_MOTION] != 0.0:
        zl, zr = uniforms(keys[r], tick, ACTUATOR, 0, i, 0)
    if nz[r, NZ_ODO_D] != 0.0 or nz[r, NZ_ODO_A] != 0.0:
        za, zb = normals(keys[r], tick, ODOMETRY, 0, i, 0)
        zp = normal_first(keys[r], tick, ODOMETRY, 1, i, 0)
    return zl, zr, za, zb, zp
