"""Neighbor-referenced formation keeping as Balch and Arkin (1998) define it.

Each robot keeps its slot relative to one fixed neighbour: the leader of its
first follow record, at that record's offset (distance d2, angle gamma) in the
neighbour's frame. By default there is no velocity feed-forward (so it lags its
neighbour by K_c v at speed v, eq. 3.12), no estimation of the neighbour's
heading (with communication off the neighbour's frame is taken to be the robot's
own), and only one neighbour:

    P = B + d2 (cos(beta + gamma), sin(beta + gamma))          (eqs. 3.7-3.8)

What it reads: the ``leaders`` percepts of that one record (the neighbour's
measured distance and bearing, B, and whether it is in sight) and, by radio
(``communication``), the neighbour's relative heading beta (0 without
communication) and, with ``feed_forward``, its speed v.

``feed_forward: true`` (parameter, default false) adds the feed-forward the
other slot laws have (:mod:`.common`): P is shifted by K_c v (cos beta, sin beta),
the neighbour's reported velocity, where the robot's ``prediction`` switch is on
and the radio gives it. The force map, blind rule and other behaviors are those
of :mod:`.common`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ...law import Context, ControllerError, Percepts
from .common import SlotLaw


class NeighborReferenced(SlotLaw):
    name: ClassVar[str] = "neighbor-referenced"
    needs: ClassVar[frozenset[str]] = frozenset(
        {"leaders", "communication", "obstacles", "goal"})
    DEFAULTS: ClassVar[dict[str, Any]] = {"feed_forward": False}

    def __init__(self, context: Context, params: Mapping[str, object]) -> None:
        super().__init__(context, params)
        if not isinstance(self.params["feed_forward"], bool):
            raise ControllerError(f"controller.laws.{self.name}.feed_forward",
                                  f"expected true or false, got {self.params['feed_forward']!r}")
        f = context.edge_follower
        # the first follow record of each follower: edges are grouped by follower
        self.followers, self.first = np.unique(f, return_index=True)

    def desired(self, percepts: Percepts, switches: Mapping[str, np.ndarray],
                ) -> tuple[np.ndarray, np.ndarray]:
        ctx, p = self.ctx, percepts
        R, N = p.replica_count(), ctx.n
        out = np.zeros((R, N, 2))
        seen = np.zeros((R, N), dtype=bool)
        if len(self.first) == 0:
            return out, seen
        assert p.leader_distance is not None and p.leader_bearing is not None
        assert p.leader_visible is not None
        e = self.first
        d1, alpha = p.leader_distance[:, e], p.leader_bearing[:, e]
        beta = np.zeros_like(d1) if p.leader_heading is None else p.leader_heading[:, e]
        beta = np.where(np.isfinite(beta), beta, 0.0)
        g = beta + ctx.edge_angle[e]
        out[:, self.followers, 0] = d1 * np.cos(alpha) + ctx.edge_distance[e] * np.cos(g)
        out[:, self.followers, 1] = d1 * np.sin(alpha) + ctx.edge_distance[e] * np.sin(g)
        if self.params["feed_forward"] and p.leader_speed is not None:
            assert ctx.k_c is not None
            v = p.leader_speed[:, e]
            on = switches["prediction"][None, self.followers] & np.isfinite(v)
            shift = np.where(on, ctx.k_c[self.followers][None, :] * np.where(on, v, 0.0), 0.0)
            out[:, self.followers, 0] += shift * np.cos(beta)
            out[:, self.followers, 1] += shift * np.sin(beta)
        seen[:, self.followers] = p.leader_visible[:, e]
        return out, seen
