"""Formation error (thesis 5.2, eq. 5.1) and the leader-referenced error.

The desired formation is a rigid frame centred on the group centroid and turned
to the group's direction of motion, the centroid's displacement between two
consecutive measurements. The direction is updated only while the group is
really travelling: when the centroid moves less than ``CRUISE_FRACTION`` (a
fifth) of its cruise displacement (the 90th percentile of its displacements over
the run), or less than ``STILL`` (0.1 mm, 1 mm/s at 0.1 s ticks), the last
direction is kept. A group that stops (its followers settle by millimetres, the
centroid creeps backwards) or pivots in place has no meaningful direction of
motion; without this rule a perfect formation that stopped would score about
twice each slot's distance, its frame turned round. Before any motion the
direction is the mean initial heading. Speeds are invariant under rigid motions,
so the metric stays so.
"""

from __future__ import annotations

import numpy as np

STILL = 1e-4  # m: a centroid displacement below this carries no direction
#: a displacement below this fraction of the cruise displacement carries none either
CRUISE_FRACTION = 0.2
CRUISE_PERCENTILE = 90.0


def travelling(step: np.ndarray, axis: int = -1) -> np.ndarray:
    """Whether each centroid displacement magnitude ``step`` (along ``axis``, the
    measurements) counts as travel: above ``STILL`` and above ``CRUISE_FRACTION`` of
    the run's cruise displacement (its ``CRUISE_PERCENTILE``-th percentile)."""
    if step.shape[axis] == 0:
        return step > STILL
    cruise = np.percentile(step, CRUISE_PERCENTILE, axis=axis, keepdims=True)
    moving: np.ndarray = (step > STILL) & (step > CRUISE_FRACTION * cruise)
    return moving


def motion_directions(pose: np.ndarray) -> np.ndarray:
    """(T,) direction of the group's motion at measurements 1..T, from ``pose`` (T+1, N, 3)."""
    c = pose[..., :2].mean(axis=1)
    d = np.diff(c, axis=0)
    moved = travelling(np.hypot(d[:, 0], d[:, 1]))
    ang = np.arctan2(d[:, 1], d[:, 0])
    h0 = pose[0, :, 2]
    start = float(np.arctan2(np.sin(h0).mean(), np.cos(h0).mean()))
    # carry the last valid direction forward over still steps
    idx = np.where(moved, np.arange(len(ang)), -1)
    idx = np.maximum.accumulate(idx) if len(idx) else idx
    return np.where(idx >= 0, ang[np.maximum(idx, 0)], start)


def instantaneous_errors(pose: np.ndarray, slots: np.ndarray) -> np.ndarray:
    """E_it: (T, N) distance of each robot from its slot at measurements 1..T."""
    phi = motion_directions(pose)
    c = pose[1:, :, :2].mean(axis=1)  # (T, 2)
    cs, sn = np.cos(phi)[:, None], np.sin(phi)[:, None]
    wx = c[:, 0:1] + cs * slots[:, 0] - sn * slots[:, 1]
    wy = c[:, 1:2] + sn * slots[:, 0] + cs * slots[:, 1]
    errors: np.ndarray = np.hypot(pose[1:, :, 0] - wx, pose[1:, :, 1] - wy)
    return errors


def average_formation_error(pose: np.ndarray, slots: np.ndarray) -> float:
    """E_ave = (1 / (n m)) sum_t sum_i E_it (eq. 5.1), m."""
    e = instantaneous_errors(pose, slots)
    return float(e.mean()) if e.size else 0.0


def leader_referenced_errors(pose: np.ndarray, slots: np.ndarray, leader: int) -> np.ndarray:
    """(T, N): distance of each robot from its slot placed on the group leader's pose
    (Parker 1993's leader-referenced measure; zero for the leader itself)."""
    p = pose[1:]
    lx, ly, lt = p[:, leader, 0:1], p[:, leader, 1:2], p[:, leader, 2:3]
    rel = slots - slots[leader]
    cs, sn = np.cos(lt), np.sin(lt)
    wx = lx + cs * rel[:, 0] - sn * rel[:, 1]
    wy = ly + sn * rel[:, 0] + cs * rel[:, 1]
    errors: np.ndarray = np.hypot(p[..., 0] - wx, p[..., 1] - wy)
    return errors
