"""Leader-referenced formation keeping (Balch and Arkin 1998).

Every follower keeps its slot relative to its *group leader*, which it must sense
itself (within the robot sensor's range and, with occlusion on, in line of
sight); intermediate robots play no part. The leader's heading and speed come by
radio (the slot frame and the feed-forward); without communication the follower
takes its own heading as the formation's and has no feed-forward.

    P = B_L - R(phi) (s_L - s_i) + K_c v_L        (phi = mean of beta_L and 0)

See :mod:`.common` for the force map, the blind rule and the other behaviors.

What it reads: the ``neighbors`` percepts (robots of its group in range and, with
occlusion on, in line of sight: measured distance and bearing, and by radio their
relative heading and speed), of which it uses only its group leader's. The
leader's *position* always comes from the robot sensor, never by radio: where the
leader is out of range or hidden behind other robots the follower is blind and
holds its last force, so in large or deep formations this law measures the
sensing assumption as much as the rule (docs/compare.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

import numpy as np

from ...law import Percepts
from .common import Readings, SlotLaw, slot_tracking


class LeaderReferenced(SlotLaw):
    name: ClassVar[str] = "leader-referenced"

    def desired(self, percepts: Percepts, switches: Mapping[str, np.ndarray],
                ) -> tuple[np.ndarray, np.ndarray]:
        ctx = self.ctx
        assert ctx.group_leader is not None
        rd = Readings(percepts, ctx.n)
        mask = (rd.j == ctx.group_leader[rd.i]) & (rd.i != rd.j)
        return slot_tracking(ctx, rd, mask, switches)
