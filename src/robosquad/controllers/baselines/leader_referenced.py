"""Leader-referenced formation keeping (Balch and Arkin 1998).

Every follower keeps its slot relative to its *group leader*; intermediate robots
play no part:

    P = B_L - R(phi) (s_L - s_i) + K_c v_L        (phi = mean of beta_L and 0)

See :mod:`.common` for the force map, the blind rule and the other behaviors.

What it reads, in this order:

* **sensed**: the ``neighbors`` percepts (robots of its group in range and, with
  occlusion on, in line of sight: measured distance and bearing, and by radio their
  relative heading and speed), of which it uses only its group leader's;
* **by radio**, where the leader is not sensed and the follower's communication is on
  (``radio_position``, default true): the leader's position and heading from the
  leader's own message. Every robot dead-reckons its pose (x, y, heading) from the
  start pose it was set down at (:attr:`Context.start_pose`, the scenario's frame)
  by integrating its own measured odometry (a, b, phi) of each tick, and broadcasts
  that pose with its encoder speed. The robots share no frame beyond this: the
  message carries the sender's pose *as it knows it*, so its error is the sender's
  and the receiver's accumulated odometry error (none without
  ``sensing.odometry`` noise), not the robot sensor's. The follower turns the
  leader's reckoned position into its own frame with its own reckoned pose: B_L =
  R(-th_i) (p_L - p_i), beta_L = th_L - th_i. The broadcast is the perfect radio of
  the neighbour readings' headings and speeds (heard whenever the follower's
  communication is on; the lossy radio's range, loss and latency,
  ``communication.*``, act on the follow records' messages only);
* otherwise it is blind and holds its last force (4.3.2 B), as with
  ``radio_position: false`` wherever the leader is hidden (Balch and Arkin's rule
  on the robot sensor alone).

Without communication the follower takes its own heading as the formation's and
has no feed-forward.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ...law import Context, ControllerError, Percepts
from .common import Readings, SlotLaw, slot_tracking


class LeaderReferenced(SlotLaw):
    name: ClassVar[str] = "leader-referenced"
    needs: ClassVar[frozenset[str]] = frozenset(
        {"neighbors", "communication", "obstacles", "goal", "odometry", "velocity"})
    DEFAULTS: ClassVar[dict[str, Any]] = {"radio_position": True}

    def __init__(self, context: Context, params: Mapping[str, Any]) -> None:
        super().__init__(context, params)
        if not isinstance(self.params["radio_position"], bool):
            raise ControllerError(f"controller.laws.{self.name}.radio_position",
                                  f"expected true or false, got {self.params['radio_position']!r}")
        if context.start_pose is None:
            raise ControllerError("controller.law", f"{self.name} needs the robots' start poses")

    def init_memory(self, replicas: int) -> dict[str, np.ndarray]:
        assert self.ctx.start_pose is not None
        start = np.asarray(self.ctx.start_pose, dtype=float)
        return {**super().init_memory(replicas),
                # every robot's dead-reckoned pose (x, y, heading), in the scenario's frame
                "reckoned": np.repeat(start[None, :, :], replicas, axis=0)}

    def desired(self, percepts: Percepts, switches: Mapping[str, np.ndarray],
                ) -> tuple[np.ndarray, np.ndarray]:
        """The rule on the robot sensor alone (the sensed leader, no radio position)."""
        assert self.ctx.group_leader is not None
        rd = Readings(percepts, self.ctx.n)
        mask = (rd.j == self.ctx.group_leader[rd.i]) & (rd.i != rd.j)
        return slot_tracking(self.ctx, rd, mask, switches)

    def desired_with_memory(self, percepts: Percepts, memory: dict[str, np.ndarray],
                            switches: Mapping[str, np.ndarray],
                            ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        ctx = self.ctx
        assert ctx.group_leader is not None and ctx.slots is not None and ctx.k_c is not None
        p, seen = self.desired(percepts, switches)
        reckoned = reckon(memory["reckoned"], percepts.odometry)
        kept = {"reckoned": reckoned}
        if not self.params["radio_position"]:
            return p, seen, kept
        lead = ctx.group_leader
        hears = switches["communication"][None, :] & (lead != np.arange(ctx.n))[None, :]
        use = hears & ~seen
        if not use.any():
            return p, seen, kept
        assert percepts.velocity is not None
        x, y, th = reckoned[..., 0], reckoned[..., 1], reckoned[..., 2]
        dx, dy = x[:, lead] - x, y[:, lead] - y
        c, s = np.cos(th), np.sin(th)
        bx, by = c * dx + s * dy, c * dy - s * dx  # the leader in the follower's frame
        d = th[:, lead] - th
        beta = np.arctan2(np.sin(d), np.cos(d))
        phi = np.arctan2(np.sin(beta), 1.0 + np.cos(beta))  # circular mean of beta and 0
        cp, sp = np.cos(phi), np.sin(phi)
        ox = ctx.slots[lead, 0] - ctx.slots[:, 0]
        oy = ctx.slots[lead, 1] - ctx.slots[:, 1]
        px = bx - (cp * ox - sp * oy)
        py = by - (sp * ox + cp * oy)
        on = switches["prediction"][None, :]
        v = percepts.velocity[:, lead, 0]
        px = px + np.where(on, ctx.k_c[None, :] * v * np.cos(beta), 0.0)
        py = py + np.where(on, ctx.k_c[None, :] * v * np.sin(beta), 0.0)
        radio = np.stack([px, py], axis=-1)
        return np.where(use[..., None], radio, p), seen | use, kept


def reckon(pose: np.ndarray, odometry: np.ndarray | None) -> np.ndarray:
    """Each robot's pose (R, N, 3) after one tick of its own measured odometry
    (a, b, phi): the displacement (a, b) in the frame of the pose it started the tick
    at, then the turn phi (eq. 3.16's frame change, composed)."""
    if odometry is None:
        return pose.copy()
    a, b, ph = odometry[..., 0], odometry[..., 1], odometry[..., 2]
    th = pose[..., 2]
    c, s = np.cos(th), np.sin(th)
    return np.stack([pose[..., 0] + a * c - b * s, pose[..., 1] + a * s + b * c, th + ph],
                    axis=-1)
