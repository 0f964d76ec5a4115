"""Scalar plane geometry for the reference tick: one point, one segment, one polygon.

Everything here works on Python floats with :mod:`math`, except :func:`hypot`
(see there; :func:`norm` is the length the engine's sensing and laws use). The
formulas are written out so that each one can be checked by hand against the
engine's compiled versions (``robosquad.engine.kernels``).
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2.0 * math.pi


def hypot(x: float, y: float) -> float:
    """sqrt(x^2 + y^2) as the C library's ``hypot`` computes it.

    That is the function the compiled engine calls (numba lowers ``math.hypot`` to
    it; ``numpy.hypot`` calls it too). CPython's ``math.hypot`` has its own, more
    carefully rounded algorithm, which differs from it in the last bit in about
    0.5% of calls; using the same elementary function keeps the two
    implementations equal bit for bit, so that any difference is one of logic.
    """
    return float(np.hypot(x, y))


def norm(x: float, y: float) -> float:
    """sqrt(x*x + y*y), the expression the compiled engine computes for the lengths of
    its sensing and control law (``robosquad.engine.kernels.norm``: the C library's
    ``hypot`` costs several times more); each operation is correctly rounded, so the
    two give the same bits."""
    return math.sqrt(x * x + y * y)


def wrap_angle(a: float) -> float:
    """Angle wrapped into [-pi, pi)."""
    return (a + math.pi) % TWO_PI - math.pi


# the coefficients of atan(z) = z + z t P(t), t = z*z, |z| <= tan(pi/8), the same
# as the engine's (robosquad.engine.kernels, where their fit is described)
_ATAN_P = (
    -0.3333333333333333, 0.19999999999995602, -0.14285714284680892, 0.1111111101632003,
    -0.09090904618277669, 0.07692184059889266, -0.0666452288346837, 0.05858242008173622,
    -0.050859077369226596, 0.03924413732450078, -0.019191344680773693)
_TAN_PI_8 = 0.41421356237309503
# j pi / 4 for j = 0 .. 4 as the double nearest plus the rest, rounded
_QUARTER_HI = (0.0, 0.7853981633974483, 1.5707963267948966, 2.356194490192345,
               3.141592653589793)
_QUARTER_LO = (0.0, 3.061616997868383e-17, 6.123233995736766e-17, 9.184850993605148e-17,
               1.2246467991473532e-16)


def arctan2(y: float, x: float) -> float:
    """atan2(y, x) as the compiled engine computes it (``robosquad.engine.kernels.
    arctan2``: a polynomial, within about 2.5 ulp, about a third of the C library's
    ``atan2`` there): the same operations in the same order, each correctly rounded,
    so the two give the same bits.

    Fold into the first octant: n = min(|x|, |y|), d = max; atan(n / d) is
    p = atan(z) with z = n / d, or pi/4 + p with z = (n - d) / (n + d) once n / d
    exceeds tan(pi/8), so that |z| <= tan(pi/8); undo the fold (pi/2 - angle when
    |y| > |x|, pi - angle when x < 0) as j pi/4 +- p; the sign is y's. Zero, infinite,
    NaN or huge (> 1e300) arguments: ``math.atan2``.
    """
    ax = abs(x)
    ay = abs(y)
    if not (ax < 1e300 and ay < 1e300 and (ax > 0.0 or ay > 0.0)):
        return math.atan2(y, x)
    swap = ay > ax
    n = min(ax, ay)
    d = max(ax, ay)
    big = n > _TAN_PI_8 * d
    z = (n - d if big else n) / (n + d if big else d)
    t = z * z
    t2 = t * t
    t4 = t2 * t2
    a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10 = _ATAN_P
    pt = ((((a0 + t * a1) + t2 * (a2 + t * a3))
           + t4 * ((a4 + t * a5) + t2 * (a6 + t * a7)))
          + (t4 * t4) * ((a8 + t * a9) + t2 * a10))
    p = z + z * (t * pt)
    j = 1 if big else 0
    if swap:
        j = 2 - j
    if x < 0.0:
        j = 4 - j
    if swap != (x < 0.0):
        p = -p
    return math.copysign(_QUARTER_HI[j] + (_QUARTER_LO[j] + p), y)


def bearing(fx: float, fy: float) -> float:
    """Direction of a robot-frame vector (:func:`arctan2`); 0 (straight ahead) for the
    zero vector, whatever the signs of its zeros (atan2 would give 0 or +-pi)."""
    if fx == 0 and fy == 0:
        return 0.0
    return arctan2(fy, fx)


def chord_factor(phi: float) -> float:
    """sin(phi / 2) / (phi / 2): chord length of an arc over its arc length.

    Below |phi / 2| = 1e-8 the series 1 - h^2 / 6 replaces the quotient (the
    engine switches at the same point).
    """
    h = 0.5 * phi
    if abs(h) < 1e-8:
        return 1.0 - h * h / 6.0
    return math.sin(h) / h


def world_to_robot(dx: float, dy: float, heading: float) -> tuple[float, float]:
    """A world-frame vector expressed in the frame of a robot with the given heading."""
    c = math.cos(heading)
    s = math.sin(heading)
    return c * dx + s * dy, c * dy - s * dx


def segment_nearest(
    px: float, py: float, ax: float, ay: float, bx: float, by: float
) -> tuple[float, float, float]:
    """Squared distance from P to the segment A-B, and the nearest point on it."""
    ex = bx - ax
    ey = by - ay
    length_sq = ex * ex + ey * ey
    if length_sq > 0:
        t = ((px - ax) * ex + (py - ay) * ey) / length_sq
    else:
        t = 0.0
    t = min(max(t, 0.0), 1.0)
    qx = ax + t * ex
    qy = ay + t * ey
    # squares as products: Python's float ** 2 calls C pow(), which may differ from
    # the correctly rounded x * x (the engine's) in the last bit
    dx = px - qx
    dy = py - qy
    return dx * dx + dy * dy, qx, qy


def sides(polygon: list[tuple[float, float]]):
    """The closed polygon's sides as ((ax, ay), (bx, by)), last vertex back to the first."""
    n = len(polygon)
    for v in range(n):
        yield polygon[v], polygon[(v + 1) % n]


def inside_polygon(px: float, py: float, polygon: list[tuple[float, float]]) -> bool:
    """Even-odd rule: count the sides that a ray from P toward +x crosses."""
    crossings = 0
    for (ax, ay), (bx, by) in sides(polygon):
        if (ay > py) != (by > py):
            x_at = ax + (py - ay) * (bx - ax) / (by - ay)
            if px < x_at:
                crossings += 1
    return crossings % 2 == 1


def polygon_nearest(
    px: float, py: float, polygon: list[tuple[float, float]]
) -> tuple[float, float, float, bool]:
    """Distance from P to the polygon's boundary, the boundary point, and whether P is inside.

    Among sides at the same distance the first one (in vertex order) wins.
    """
    best = math.inf
    qx = qy = 0.0
    for (ax, ay), (bx, by) in sides(polygon):
        d2, cx, cy = segment_nearest(px, py, ax, ay, bx, by)
        if d2 < best:
            best, qx, qy = d2, cx, cy
    return math.sqrt(best), qx, qy, inside_polygon(px, py, polygon)


def _turn(ux: float, uy: float, vx: float, vy: float, wx: float, wy: float) -> float:
    """Twice the signed area of the triangle U, V, W (> 0: W lies left of U->V)."""
    return (vx - ux) * (wy - uy) - (vy - uy) * (wx - ux)


def polygon_blocks(
    px: float, py: float, qx: float, qy: float, polygon: list[tuple[float, float]]
) -> bool:
    """Does the polygon cut the sight line P-Q (a proper crossing of one of its sides),
    or contain one of its ends?"""
    for (ax, ay), (bx, by) in sides(polygon):
        o1 = _turn(ax, ay, bx, by, px, py)
        o2 = _turn(ax, ay, bx, by, qx, qy)
        o3 = _turn(px, py, qx, qy, ax, ay)
        o4 = _turn(px, py, qx, qy, bx, by)
        if o1 * o2 < 0 and o3 * o4 < 0:
            return True
    return inside_polygon(px, py, polygon) or inside_polygon(qx, qy, polygon)


def regular_polygon(
    cx: float, cy: float, radius: float, n_sides: int, rotation: float
) -> list[tuple[float, float]]:
    """Counter-clockwise vertices of a regular polygon; ``rotation`` in radians."""
    step = TWO_PI / n_sides
    out = []
    for k in range(n_sides):
        ang = rotation + k * step
        out.append((cx + radius * math.cos(ang), cy + radius * math.sin(ang)))
    return out
