"""Displacement-based consensus formation control (e.g. Ren and Beard's
formation consensus; Oh, Park and Ahn's 2015 survey, "displacement-based").

Over the sensing graph (a_ij = 1 when robot i senses robot j of its group,
else 0):

    u_i = gain * sum_j a_ij ((p_j - p_i) - (p*_j - p*_i)) + v_ff

with p* the slots turned to the formation's heading. In the robot's frame
p_j - p_i is the measured B_j, so the desired displacement is
P = gain * sum_j a_ij (B_j - R(phi) (s_j - s_i)) + K_c v_ff; unlike the unit
centre it is a sum, not a mean, so robots with more neighbours correct faster.

The unicycle mapping is the engine's actuator: the centre-velocity demand
u = F dt / m gives v = u_x and omega = u_y / l, i.e. the robot steers a point a
look-ahead distance l ahead of its centre (l = ``controller.turn_length``).
Parameter: ``gain`` (default 0.5).

What it reads: the ``neighbors`` percepts of its group (measured distance and
bearing of each robot in range and in sight; by radio their relative headings, for
the frame phi, and speeds, for the feed-forward v_ff).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ...law import Context, Percepts
from .common import Readings, SlotLaw, positive, same_group, slot_tracking


class Consensus(SlotLaw):
    name: ClassVar[str] = "consensus"
    DEFAULTS: ClassVar[dict[str, Any]] = {"gain": 0.5}

    def __init__(self, context: Context, params: Mapping[str, Any]) -> None:
        super().__init__(context, params)
        self.gain = positive(self.name, "gain", self.params["gain"])

    def desired(self, percepts: Percepts, switches: Mapping[str, np.ndarray],
                ) -> tuple[np.ndarray, np.ndarray]:
        rd = Readings(percepts, self.ctx.n)
        return slot_tracking(self.ctx, rd, same_group(self.ctx, rd), switches, gain=self.gain,
                             normalize=False)
