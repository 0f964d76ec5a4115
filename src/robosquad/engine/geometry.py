"""Obstacle polygons packed for the compiled kernels, with a bucket grid.

The per-robot geometry itself (nearest points, crossings, sight lines) is compiled
in :mod:`.kernels`; the plain scalar versions live in :mod:`robosquad.reference`.
"""

from __future__ import annotations

import numpy as np

Grid = tuple[np.ndarray, float, np.ndarray, np.ndarray, np.ndarray, float]


class Polygons:
    """Obstacle polygons padded to a common vertex count.

    Padding repeats the first vertex, which adds zero-length sides: they neither
    change nearest points nor count as crossings.
    """

    def __init__(self, polygons: list[np.ndarray]) -> None:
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
            self.lo = np.array([p.min(axis=0) for p in polygons])  # bounding boxes
            self.hi = np.array([p.max(axis=0) for p in polygons])
        else:
            self.lo = self.hi = np.zeros((0, 2))
        #: (lower corner, cell size, cells per axis, cell starts, polygon ids, reach)
        self._grid: Grid | None = None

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
