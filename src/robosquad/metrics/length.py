"""The length of a plane vector as every metric computes it.

``sqrt(dx * dx + dy * dy)``: two products, a sum and a square root, each correctly
rounded (IEEE 754), so numpy's array loops and the compiled loops of :mod:`.kernels`
(numba without fast-math: no fused multiply-add) give the same bits for the same
operands. The C library's ``hypot`` (what ``np.hypot`` and ``math.hypot`` call) costs
about 20 ns a call here against a few for this, and the metrics call it millions of
times per batch; it differs from it in the last bit or so, and it guards against
overflowing squares, which coordinates bounded as the scenario's (``MAX_COORD``, 1e7 m:
squares below 1e15) cannot reach.
"""

from __future__ import annotations

import numpy as np


def length(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Elementwise ``sqrt(dx * dx + dy * dy)`` of two arrays of the same shape."""
    out: np.ndarray = np.sqrt(dx * dx + dy * dy)
    return out
