"""The followers' lag behind their slots, along the group leader's heading.

E_ave (eq. 5.1) mixes every kind of error into one distance. When the commanded
speed saturates, the followers on the outside of a turn cannot keep up and fall
behind; that shows as a signed along-track error, which this measure isolates.
Each follower's slot is placed on the group leader's pose (as for
:func:`~robosquad.metrics.formation.leader_referenced_errors`) and the lag is the
component of (slot - position) along the leader's heading: positive = behind. A
leader whose group steers by its own frame (``frame``; :mod:`.formation`, "The frame
the group steers by") has its followers' slots turned by that frame, as they place
them; the lag is still taken along the leader's heading, the way it goes.
"""

from __future__ import annotations

import numpy as np

from .travel import steered


def slot_lags(pose: np.ndarray, slots: np.ndarray, leader: int,
              frame: np.ndarray | None = None) -> np.ndarray:
    """(T, N) signed lag (m) of each robot behind its leader-referenced slot at
    measurements 1..T, along the leader's heading; zero for the leader itself.
    ``frame`` (T+1,): the heading of the frame the leader's group steers by (NaN or
    None: none), which turns the slots instead of the leader's heading."""
    p = pose[1:]
    lx, ly, lt = p[:, leader, 0:1], p[:, leader, 1:2], p[:, leader, 2:3]
    rel = slots - slots[leader]
    cs, sn = np.cos(lt), np.sin(lt)
    fc, fs = cs, sn  # the slots turned by the leader's heading, or by its group's frame
    if frame is not None:
        ft = steered(lt[:, 0], frame)[:, None]
        fc, fs = np.cos(ft), np.sin(ft)
    wx = lx + fc * rel[:, 0] - fs * rel[:, 1]
    wy = ly + fs * rel[:, 0] + fc * rel[:, 1]
    lag: np.ndarray = (wx - p[..., 0]) * cs + (wy - p[..., 1]) * sn
    return lag
