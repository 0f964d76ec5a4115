"""Who is near whom: candidate pairs found without a per-robot Python loop.

Small teams use dense all-pairs arrays; large ones a k-d tree (scipy) over all
replicas at once, the replicas laid side by side far enough apart that no pair
crosses between them. Either way candidates are then filtered with the same
exact formula, so both paths give the same pairs, bit for bit.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

DENSE_MAX = 48  # robots per replica below which all-pairs arrays are cheaper than a tree


class Layout:
    """Positions of all replicas, with a k-d tree when the team is large."""

    def __init__(self, x: np.ndarray, y: np.ndarray, reach: float):
        self.x, self.y = x, y
        self.R, self.N = x.shape
        self.dense = self.N <= DENSE_MAX
        self.tree = None
        if not self.dense:
            span = float(np.ptp(x)) if x.size else 0.0
            self.shift = span + 2.0 * reach + 1.0
            self.ox = (x + (np.arange(self.R) * self.shift)[:, None]).ravel()
            self.slack = 1e-9 * (1.0 + abs(self.shift) * self.R + float(np.abs(x).max()))
            self.tree = cKDTree(np.column_stack([self.ox, y.ravel()]))

    def pairs(self, radius: float):
        """Ordered pairs (rep, i, j), i != j, centre distance <= radius, sorted by (rep, i, j)."""
        N = self.N
        if self.dense:
            dx = self.x[:, None, :] - self.x[:, :, None]
            dy = self.y[:, None, :] - self.y[:, :, None]
            d = np.sqrt(dx * dx + dy * dy)
            mask = d <= radius
            mask[:, np.arange(N), np.arange(N)] = False
            rep, i, j = np.nonzero(mask)
            return rep, i, j, d[rep, i, j]
        p = self.tree.query_pairs(radius + self.slack, output_type="ndarray")
        a = np.concatenate([p[:, 0], p[:, 1]])
        b = np.concatenate([p[:, 1], p[:, 0]])
        rep = a // N
        i = a - rep * N
        j = b - rep * N
        order = np.argsort(a * N + j)  # keys are unique: any sort gives one order
        rep, i, j = rep[order], i[order], j[order]
        xf, yf = self.x.ravel(), self.y.ravel()
        ga, gb = rep * N + i, rep * N + j
        dx = xf[gb] - xf[ga]
        dy = yf[gb] - yf[ga]
        d = np.sqrt(dx * dx + dy * dy)
        keep = d <= radius
        return rep[keep], i[keep], j[keep], d[keep]

    def near_points(self, rep: np.ndarray, px: np.ndarray, py: np.ndarray, reach: np.ndarray):
        """Candidates (query m, robot k) with robot k of replica rep[m] within reach[m] of P[m].

        A superset: callers apply their exact test.
        """
        N = self.N
        if len(rep) == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        if self.dense:
            d = np.hypot(self.x[rep] - px[:, None], self.y[rep] - py[:, None])
            m, k = np.nonzero(d <= reach[:, None] + 1e-9)
            return m, k
        qx = px + rep * self.shift
        res = self.tree.query_ball_point(
            np.column_stack([qx, py]), reach + self.slack, return_sorted=False
        )
        lens = np.fromiter((len(r) for r in res), dtype=np.int64, count=len(res))
        flat = np.fromiter((g for r in res for g in r), dtype=np.int64, count=int(lens.sum()))
        m = np.repeat(np.arange(len(rep)), lens)
        return m, flat - rep[m] * N


class Pairs:
    """Sorted ordered pairs (rep, i, j, d) within ``radius``, with a per-robot index (CSR)."""

    def __init__(self, rep, i, j, d, dx, dy, radius: float, R: int, N: int):
        self.radius = radius
        self.rep, self.i, self.j, self.d = rep, i, j, d
        self.dx, self.dy = dx, dy  # position of j minus position of i
        counts = np.bincount(self.rep * N + self.i, minlength=R * N)
        self.start = np.cumsum(counts) - counts  # (R*N,)
        self.count = counts

    def __iter__(self):
        return iter((self.rep, self.i, self.j, self.d))

    def of(self, g: np.ndarray):
        """All pairs of robots ``g`` (global index rep * N + i): (query m, pair index p)."""
        cnt = self.count[g]
        total = int(cnt.sum())
        m = np.repeat(np.arange(len(g)), cnt)
        first = np.cumsum(cnt) - cnt
        p = np.repeat(self.start[g], cnt) + (np.arange(total) - np.repeat(first, cnt))
        return m, p


class NeighborCache:
    """Verlet list: candidate pairs within ``radius + skin``, rebuilt only once some
    robot has moved more than ``skin / 2`` since the last build.

    Every tick the candidates are filtered with the exact distance, so the pairs
    are exactly those within ``radius``, in sorted order, whenever the list was
    built: lone runs and batches see the same pairs bit for bit.
    """

    def __init__(self, radius: float, skin: float):
        self.radius = radius
        self.skin = skin
        self.layout: Layout | None = None
        self._cand = None
        self._x0 = self._y0 = None

    def update(self, x: np.ndarray, y: np.ndarray) -> Pairs:
        R, N = x.shape
        if self._cand is None or self._moved(x, y) > 0.5 * self.skin:
            self.layout = Layout(x, y, self.radius + self.skin)
            rep, i, j, _ = self.layout.pairs(self.radius + self.skin)
            self._cand = (rep, i, j, rep * N + i, rep * N + j)
            self._x0, self._y0 = x.copy(), y.copy()
        rep, i, j, ga, gb = self._cand
        xf, yf = x.ravel(), y.ravel()
        dx = xf[gb] - xf[ga]
        dy = yf[gb] - yf[ga]
        d2 = dx * dx + dy * dy
        keep = np.flatnonzero(d2 <= self.radius * self.radius)
        return Pairs(
            rep[keep], i[keep], j[keep], np.sqrt(d2[keep]), dx[keep], dy[keep], self.radius, R, N
        )

    def _moved(self, x, y) -> float:
        if x.size == 0:
            return 0.0
        return float(np.max(np.hypot(x - self._x0, y - self._y0)))

    def near_points(self, rep, px, py, reach):
        """Superset of robots within ``reach`` of P now (the tree may be stale by skin/2)."""
        assert self.layout is not None
        return self.layout.near_points(rep, px, py, reach + 0.5 * self.skin)
