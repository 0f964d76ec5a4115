"""Distance-based (rigid) formation control: the gradient of the squared
distance errors over a rigid graph (Krick, Broucke and Francis 2009; Oh, Park and
Ahn 2015, "distance-based").

With V = (1/4) sum over graph edges of (|p_i - p_j|^2 - d_ij^2)^2, the gradient
flow -dV/dp_i = sum_j (|p_i - p_j|^2 - d_ij^2)(p_j - p_i) needs only each
neighbour's measured position B_j in the robot's own frame (no common frame; the
gradient itself uses no headings). Scaled per edge by 1 / (2 d_ij^2), so that a
small error delta along an edge asks for a displacement delta along it:

    P = gain * sum_{j in G_i, sensed} (|B_j|^2 - d_ij^2) / (2 d_ij^2) B_j + K_c v_ff

d_ij are the slot distances. The graph (``graph``) is ``range`` (default: every
pair of a group whose slots lie within the robot sensor's range) or ``follow``
(the follow records, both ways). Distances fix a shape only if the graph is
rigid: each group's graph is checked for infinitesimal rigidity (its rigidity
matrix has rank 2n - 3) and refused otherwise. Distances do not fix the
formation's orientation or a reflection; the group leader's path and the start
poses do, so a disturbed formation may settle rotated about its leader.

What it reads: the ``neighbors`` percepts of its graph neighbours in range and in
sight (measured distance and bearing: B_j) for the gradient, and, by radio
(``communication``), their relative headings and speeds for the feed-forward
K_c v_ff only (where the robot's ``prediction`` switch is on and the radio gives
them; with communication off there is none).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ...law import Context, ControllerError, Percepts
from .common import Readings, SlotLaw, feed_forward, positive

GRAPHS = ("range", "follow")


def rigidity_rank(points: np.ndarray, edges: list[tuple[int, int]]) -> int:
    """Rank of the rigidity matrix of a framework in the plane."""
    m = np.zeros((len(edges), 2 * len(points)))
    for k, (a, b) in enumerate(edges):
        d = points[a] - points[b]
        m[k, 2 * a: 2 * a + 2] = d
        m[k, 2 * b: 2 * b + 2] = -d
    return int(np.linalg.matrix_rank(m)) if len(edges) else 0


def rigid_graph(ctx: Context, graph: str, sensor_range: float) -> set[tuple[int, int]]:
    """The undirected edges (i < j) of each group's graph; refuses one that is not
    infinitesimally rigid, naming the group and what is missing."""
    assert ctx.slots is not None and ctx.group_leader is not None
    slots, group = ctx.slots, ctx.group_leader
    edges: set[tuple[int, int]] = set()
    if graph == "follow":
        for f, lead in zip(ctx.edge_follower, ctx.edge_leader, strict=True):
            if group[f] == group[lead]:
                edges.add((int(min(f, lead)), int(max(f, lead))))
    else:
        n = ctx.n
        for a in range(n):
            for b in range(a + 1, n):
                if group[a] == group[b] and np.hypot(*(slots[a] - slots[b])) <= sensor_range:
                    edges.add((a, b))
    for leader in np.unique(group):
        members = [int(k) for k in np.flatnonzero(group == leader)]
        if len(members) < 2:
            continue
        local = {k: q for q, k in enumerate(members)}
        mine = [(local[a], local[b]) for a, b in sorted(edges) if a in local and b in local]
        rank = rigidity_rank(slots[members], mine)
        need = 2 * len(members) - 3
        if rank < need:
            ids = [int(ctx.robot_ids[k]) for k in members]
            raise ControllerError(
                "controller.laws.distance-rigid.graph",
                f"the formation of group leader {int(ctx.robot_ids[leader])} (robots {ids}) "
                f"is not rigid under graph {graph!r}: its {len(mine)} links give rigidity "
                f"rank {rank}, {need} needed (collinear robots, a line or a column, are never "
                "rigid); add links (graph 'range' with a larger sensing.robot.range, or more "
                "follow records) or use another law")
    return edges


class DistanceRigid(SlotLaw):
    name: ClassVar[str] = "distance-rigid"
    DEFAULTS: ClassVar[dict[str, Any]] = {"gain": 1.0, "graph": "range"}

    def __init__(self, context: Context, params: Mapping[str, Any]) -> None:
        super().__init__(context, params)
        self.gain = positive(self.name, "gain", self.params["gain"])
        graph = self.params["graph"]
        if graph not in GRAPHS:
            raise ControllerError(f"controller.laws.{self.name}.graph",
                                  f"expected one of {list(GRAPHS)}, got {graph!r}")
        assert context.slots is not None
        edges = rigid_graph(context, graph, context.robot_range)
        n = context.n
        keys = sorted(a * n + b for a, b in edges) + sorted(b * n + a for a, b in edges)
        self.keys = np.array(sorted(keys), dtype=np.int64)
        d = context.slots[:, None, :] - context.slots[None, :, :]
        self.d2 = np.hypot(d[..., 0], d[..., 1]) ** 2  # desired squared distances

    def desired(self, percepts: Percepts, switches: Mapping[str, np.ndarray],
                ) -> tuple[np.ndarray, np.ndarray]:
        rd = Readings(percepts, self.ctx.n)
        key = rd.i * self.ctx.n + rd.j
        pos = np.minimum(np.searchsorted(self.keys, key), max(len(self.keys) - 1, 0))
        mask = (self.keys[pos] == key) if len(self.keys) else np.zeros(len(key), dtype=bool)
        want = self.d2[rd.i, rd.j]
        w = (rd.bx ** 2 + rd.by ** 2 - want) / (2.0 * np.where(want > 0, want, 1.0))
        px = self.gain * rd.total(w * rd.bx, mask)
        py = self.gain * rd.total(w * rd.by, mask)
        fx, fy = feed_forward(self.ctx, rd, np.isfinite(rd.heading) & mask, switches)
        seen = rd.total(np.ones(len(key)), mask) > 0
        return np.stack([px + fx, py + fy], axis=-1), seen
