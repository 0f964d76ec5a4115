"""Local center following, the thesis' proposal for future work (ch. 6).

Each robot tracks a fixed offset from the centre of its k nearest visible robots
of its group: the offset is where the formation puts the robot relative to the
centre of those k robots' slots, so

    P = (1/k') sum_{j in K} (B_j - R(phi) (s_j - s_i)) + K_c v_ff

with K the (at most) k robots of its group it sees nearest (by measured
distance; ties by robot index) and k' = |K|. k = 1 is neighbor-referenced
tracking of the nearest robot; k = N - 1 with the whole group in sight is the
unit centre without the robot itself. Parameter: ``k`` (default 3).

What it reads: the ``neighbors`` percepts of its group (measured distance and
bearing, which also pick the k nearest; by radio their relative headings, for the
frame phi, and speeds, for the feed-forward K_c v_ff).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ...law import Context, Percepts
from .common import Readings, SlotLaw, positive, same_group, slot_tracking


def nearest_k(rd: Readings, candidate: np.ndarray, k: int) -> np.ndarray:
    """Of each robot's candidate readings, the k with the smallest distance (ties:
    lower robot index)."""
    order = np.lexsort((rd.j, rd.d, ~candidate, rd.g))
    g_sorted = rd.g[order]
    first = np.searchsorted(g_sorted, g_sorted, side="left")
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order)) - first
    nearest: np.ndarray = candidate & (rank < k)
    return nearest


class LocalCenter(SlotLaw):
    name: ClassVar[str] = "local-center"
    DEFAULTS: ClassVar[dict[str, Any]] = {"k": 3}

    def __init__(self, context: Context, params: Mapping[str, Any]) -> None:
        super().__init__(context, params)
        self.k = int(positive(self.name, "k", self.params["k"], integer=True))

    def desired(self, percepts: Percepts, switches: Mapping[str, np.ndarray],
                ) -> tuple[np.ndarray, np.ndarray]:
        rd = Readings(percepts, self.ctx.n)
        mask = nearest_k(rd, same_group(self.ctx, rd), self.k)
        return slot_tracking(self.ctx, rd, mask, switches)
