"""Unit-center-referenced formation keeping (Balch and Arkin 1998).

Every robot keeps its slot relative to the centroid of its group. Here the robot
knows the centroid from what it senses: the robots of its group within the
robot sensor's range and in line of sight, each measured with the robot-sensor
noise, plus itself. The centroid of a subset is compared with the centroid of
the same subset's slots, so robots out of sight shift neither:

    P = sum_{j in V} (B_j - R(phi) (s_j - s_i)) / (|V| + 1) + K_c v_ff

with V the group's robots it sees (the ``+ 1`` is the robot itself, on its own
slot by definition). When the whole group is in sight this is the centroid of
the whole group, as Balch and Arkin define it; in a large formation it is the
local centroid of what the robot can see (see docs/compare.md).

What it reads: the ``neighbors`` percepts of its group (measured distance and
bearing of each robot in range and in sight; by radio their relative headings, for
the frame phi, and speeds, for the feed-forward K_c v_ff).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

import numpy as np

from ...law import Percepts
from .common import Readings, SlotLaw, same_group, slot_tracking


class UnitCenterReferenced(SlotLaw):
    name: ClassVar[str] = "unit-center"

    def desired(self, percepts: Percepts, switches: Mapping[str, np.ndarray],
                ) -> tuple[np.ndarray, np.ndarray]:
        rd = Readings(percepts, self.ctx.n)
        return slot_tracking(self.ctx, rd, same_group(self.ctx, rd), switches, self_weight=1.0)
