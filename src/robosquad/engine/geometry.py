"""Vectorized plane geometry: angles, frames, polygons and segments.

All functions take numpy arrays that broadcast together and loop over nothing in
Python; the plain scalar versions live in :mod:`robosquad.reference`.
"""

from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap to [-pi, pi)."""
    return (a + np.pi) % TWO_PI - np.pi


def bearing(fx: np.ndarray, fy: np.ndarray) -> np.ndarray:
    """Angle of a vector in a robot frame; straight ahead (0) for the zero vector.

    atan2 of signed zeros gives 0 or +-pi depending on rounding signs, which would
    make coincident robots see each other ahead in one frame and behind in another.
    """
    zero = (fx == 0) & (fy == 0)
    return np.where(zero, 0.0, np.arctan2(fy, fx))


def sinc_half(phi: np.ndarray) -> np.ndarray:
    """sin(phi/2) / (phi/2), continuous at 0 (chord factor of an arc of angle phi)."""
    h = 0.5 * phi
    small = np.abs(h) < 1e-8
    safe = np.where(small, 1.0, h)
    return np.where(small, 1.0 - h * h / 6.0, np.sin(safe) / safe)


def to_frame(dx, dy, c, s):
    """World vector (dx, dy) in the frame of a robot with heading cos c, sin s."""
    return c * dx + s * dy, c * dy - s * dx


def point_segment_sq(px, py, ax, ay, bx, by):
    """Squared distance from P to segment AB, and the parameter t of the nearest point."""
    ex, ey = bx - ax, by - ay
    ll = ex * ex + ey * ey
    t = ((px - ax) * ex + (py - ay) * ey) / np.where(ll > 0, ll, 1.0)
    t = np.clip(np.where(ll > 0, t, 0.0), 0.0, 1.0)
    qx, qy = ax + t * ex, ay + t * ey
    return (px - qx) ** 2 + (py - qy) ** 2, qx, qy


class Polygons:
    """Obstacle polygons padded to a common vertex count.

    Padding repeats the first vertex, which adds zero-length sides: they neither
    change nearest points nor count as crossings.
    """

    def __init__(self, polygons: list[np.ndarray]):
        self.count = len(polygons)
        vmax = max((len(p) for p in polygons), default=3)
        a = np.zeros((self.count, vmax, 2))
        for k, p in enumerate(polygons):
            a[k, : len(p)] = p
            a[k, len(p) :] = p[0]
        b = np.concatenate([a[:, 1:], a[:, :1]], axis=1)
        for k, p in enumerate(polygons):
            b[k, len(p) - 1] = p[0]
            b[k, len(p) :] = p[0]
        self.a, self.b = a, b  # side k of polygon: a[k, v] -> b[k, v]
        self.vertices = [np.asarray(p, float) for p in polygons]
        if self.count:
            self.center = np.array([p.mean(axis=0) for p in polygons])
            self.radius = np.array(
                [np.max(np.hypot(*(p - c).T)) for p, c in zip(polygons, self.center, strict=True)]
            )
            self.lo = np.array([p.min(axis=0) for p in polygons])  # bounding boxes
            self.hi = np.array([p.max(axis=0) for p in polygons])
        else:
            self.center = np.zeros((0, 2))
            self.radius = np.zeros(0)
            self.lo = self.hi = np.zeros((0, 2))
        self._grid = None

    def index(self, max_reach: float) -> None:
        """Bucket the polygons on a uniform grid for queries reaching up to ``max_reach``.

        Each cell lists the polygons whose bounding box, grown by ``max_reach`` and
        half a cell diagonal, meets it; a query then looks at its own cell only.
        """
        if self.count == 0:
            return
        lo = self.lo.min(axis=0) - max_reach
        hi = self.hi.max(axis=0) + max_reach
        h = max(max_reach, float(np.max(hi - lo)) / 1000.0, 1e-3)
        shape = np.maximum(np.ceil((hi - lo) / h).astype(np.int64), 1)
        grow = max_reach + h * 0.7072
        cells: list[list[int]] = [[] for _ in range(int(shape[0] * shape[1]))]
        for k in range(self.count):
            a = np.clip(np.floor((self.lo[k] - grow - lo) / h).astype(np.int64), 0, shape - 1)
            b = np.clip(np.floor((self.hi[k] + grow - lo) / h).astype(np.int64), 0, shape - 1)
            for ix in range(a[0], b[0] + 1):
                for iy in range(a[1], b[1] + 1):
                    cells[ix * shape[1] + iy].append(k)
        counts = np.array([len(c) for c in cells], dtype=np.int64)
        start = np.concatenate([[0], np.cumsum(counts)])
        flat = np.array([k for c in cells for k in c], dtype=np.int64)
        self._grid = (lo, h, shape, start, flat, max_reach)

    def near(self, px, py, reach):
        """Candidates (m, k): the bounding box of polygon k within ``reach[m]`` of P[m].

        A polygon lies inside its bounding box, so this keeps every polygon that is
        within reach (and a few that are not: callers apply their exact test).
        """
        px, py, reach = np.asarray(px), np.asarray(py), np.asarray(reach)
        if self.count == 0 or len(px) == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        g = self._grid
        if g is None or float(reach.max()) > g[5] or self.count <= 4:
            m = np.repeat(np.arange(len(px)), self.count)
            k = np.tile(np.arange(self.count), len(px))
        else:
            lo, h, shape, start, flat, _ = g
            ix = np.floor((px - lo[0]) / h).astype(np.int64)
            iy = np.floor((py - lo[1]) / h).astype(np.int64)
            ok = (ix >= 0) & (ix < shape[0]) & (iy >= 0) & (iy < shape[1])
            q = np.flatnonzero(ok)
            cell = ix[q] * shape[1] + iy[q]
            cnt = start[cell + 1] - start[cell]
            m = np.repeat(q, cnt)
            first = np.cumsum(cnt) - cnt
            k = flat[
                np.repeat(start[cell], cnt) + (np.arange(int(cnt.sum())) - np.repeat(first, cnt))
            ]
        dx = np.maximum(np.maximum(self.lo[k, 0] - px[m], px[m] - self.hi[k, 0]), 0.0)
        dy = np.maximum(np.maximum(self.lo[k, 1] - py[m], py[m] - self.hi[k, 1]), 0.0)
        r = reach[m] + 1e-9
        keep = dx * dx + dy * dy <= r * r
        return m[keep], k[keep]

    def nearest(self, px, py, k):
        """Nearest boundary point of polygon ``k[m]`` to point ``(px[m], py[m])``.

        Returns distance to the boundary, the point, and whether P lies inside.
        """
        ax, ay = self.a[k, :, 0], self.a[k, :, 1]
        bx, by = self.b[k, :, 0], self.b[k, :, 1]
        pxe, pye = px[:, None], py[:, None]
        d2, qx, qy = point_segment_sq(pxe, pye, ax, ay, bx, by)
        j = np.argmin(d2, axis=1)
        rows = np.arange(len(k))
        inside = self.contains(px, py, k)
        return np.sqrt(d2[rows, j]), qx[rows, j], qy[rows, j], inside

    def contains(self, px, py, k):
        """Even-odd rule (crossing number) for point m in polygon k[m]."""
        ax, ay = self.a[k, :, 0], self.a[k, :, 1]
        bx, by = self.b[k, :, 0], self.b[k, :, 1]
        pxe, pye = px[:, None], py[:, None]
        straddle = (ay > pye) != (by > pye)
        dy = np.where(straddle, by - ay, 1.0)
        xcross = ax + (pye - ay) * (bx - ax) / dy
        hits = straddle & (pxe < xcross)
        return (np.count_nonzero(hits, axis=1) % 2) == 1

    def blocks(self, px, py, qx, qy, k):
        """Does polygon k[m] cut the segment P[m] -> Q[m] (or contain an end)?"""
        ax, ay = self.a[k, :, 0], self.a[k, :, 1]
        bx, by = self.b[k, :, 0], self.b[k, :, 1]
        pxe, pye, qxe, qye = px[:, None], py[:, None], qx[:, None], qy[:, None]

        def orient(ux, uy, vx, vy, wx, wy):
            return (vx - ux) * (wy - uy) - (vy - uy) * (wx - ux)

        o1 = orient(ax, ay, bx, by, pxe, pye)
        o2 = orient(ax, ay, bx, by, qxe, qye)
        o3 = orient(pxe, pye, qxe, qye, ax, ay)
        o4 = orient(pxe, pye, qxe, qye, bx, by)
        cross = ((o1 * o2) < 0) & ((o3 * o4) < 0)
        return cross.any(axis=1) | self.contains(px, py, k) | self.contains(qx, qy, k)
