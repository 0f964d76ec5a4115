"""The followers' lag behind their slots, along the group leader's heading.

E_ave (eq. 5.1) mixes every kind of error into one distance. When the commanded
speed saturates, the followers on the outside of a turn cannot keep up and fall
behind; that shows as a signed along-track error, which this measure isolates.
Each follower's slot is placed on the group leader's pose (as for
:func:`~robosquad.metrics.formation.leader_referenced_errors`) and the lag is the
component of (slot - position) along the leader's heading: positive = behind.
"""

from __future__ import annotations

import numpy as np


def slot_lags(pose: np.ndarray, slots: np.ndarray, leader: int) -> np.ndarray:
    """(T, N) signed lag (m) of each robot behind its leader-referenced slot at
    measurements 1..T, along the leader's heading; zero for the leader itself."""
    p = pose[1:]
    lx, ly, lt = p[:, leader, 0:1], p[:, leader, 1:2], p[:, leader, 2:3]
    rel = slots - slots[leader]
    cs, sn = np.cos(lt), np.sin(lt)
    wx = lx + cs * rel[:, 0] - sn * rel[:, 1]
    wy = ly + sn * rel[:, 0] + cs * rel[:, 1]
    lag: np.ndarray = (wx - p[..., 0]) * cs + (wy - p[..., 1]) * sn
    return lag
