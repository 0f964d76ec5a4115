"""Formation error (thesis 5.2, eq. 5.1) and the leader-referenced error.

The desired formation is a rigid frame centred on the group centroid and turned
to the group's direction of motion, the centroid's displacement between two
consecutive measurements. The direction is updated only while the group is
really travelling (:func:`travelling`): a displacement below ``STILL`` (0.1 mm,
1 mm/s at 0.1 s ticks) carries no direction, and the group has stopped where its
centroid moves less than ``CRUISE_FRACTION`` (a fifth) of its cruise displacement
(the 90th percentile of its displacements over the run) for at least
``STOP_STEPS`` consecutive measurements (1 s at 0.1 s ticks), or from some step to
the end of the run; there the last direction is kept. A shorter slowdown is
travel (a column weaving through a slalom slows its centroid for a few ticks at
each swing while every robot keeps going). A group that stops (its followers settle
by millimetres, the centroid creeps backwards) or pivots in place has no
meaningful direction of motion; without this rule a perfect formation that
stopped would score about twice each slot's distance, its frame turned round.
Before any motion the direction is the mean initial heading. Speeds are invariant
under rigid motions, so the metric stays so.

*The frame the group steers by.* A group that steers by its own formation frame
(``path.frame: group``, or ``auto`` choosing it for an exploring leader: docs/model.md,
"The group's frame") places its slots in a frame its leader keeps, which need not point
along the motion: after a turn-round out of a dead end it points against it, the group
walking on with its shape turned round. For such a group the desired formation is
turned to that frame's recorded heading (``frame``, a run's ``Record.frame`` /
``Result.frame``) instead of the direction of motion: the formation error in the frame
the group steers by (the centroid and slots as above). Without that frame there, a
display of its shape along the motion would read a perfect formation turned round as
twice each slot's distance from the centroid. A run with no such group (every run in
the leader's frame, the default on known maps) is measured as before, bit for bit; a
run with one also reports the error along the motion (``along_motion`` in
:func:`robosquad.metrics.compute_metrics`), so both are seen.

*Who counts.* A run with events (``fail``, ``join``) records which robots are in the
formation at each step (``in_formation``, present and active). Given that mask, every
number here is taken over the robots in the formation at that step only: the centroid,
the direction of motion (the members' mean displacement since the previous step, over
the robots in at both steps) and the centroid of their slots; a robot out of it has no
E_it (NaN). An all-True mask takes the code path without one, bit for bit.
"""

from __future__ import annotations

import numpy as np

from .groups import group_errors, masked_frames
from .length import length
from .travel import (
    CRUISE_FRACTION,
    CRUISE_PERCENTILE,
    STILL,
    STOP_STEPS,
    partial,
    steered,
    travelling,
)

__all__ = [
    "CRUISE_FRACTION", "CRUISE_PERCENTILE", "STILL", "STOP_STEPS", "average_formation_error",
    "desired_positions", "instantaneous_errors", "leader_referenced_errors",
    "motion_directions", "partial", "steered", "travelling",
]


def motion_directions(pose: np.ndarray, mask: np.ndarray | None = None, *,
                      stop_steps: int | None = None) -> np.ndarray:
    """(T,) direction of the group's motion at measurements 1..T, from ``pose`` (T+1, N, 3);
    ``mask`` (T+1, N): the robots in the formation at each step (default: all);
    ``stop_steps``: :func:`.travel.travelling`'s (without a mask only; the sensitivity
    study compares rules with it)."""
    if mask is not None and partial(mask):
        n = pose.shape[-2]
        return masked_frames(pose, np.zeros((n, 2)), np.zeros(n, dtype=np.intp), mask)[0][..., 0]
    c = pose[..., :2].mean(axis=1)
    d = np.diff(c, axis=0)
    moved = travelling(np.hypot(d[:, 0], d[:, 1]), stop_steps=stop_steps)
    ang = np.arctan2(d[:, 1], d[:, 0])
    h0 = pose[0, :, 2]
    start = float(np.arctan2(np.sin(h0).mean(), np.cos(h0).mean()))
    # carry the last valid direction forward over still steps
    idx = np.where(moved, np.arange(len(ang)), -1)
    idx = np.maximum.accumulate(idx) if len(idx) else idx
    return np.where(idx >= 0, ang[np.maximum(idx, 0)], start)


def instantaneous_errors(
    pose: np.ndarray, slots: np.ndarray, mask: np.ndarray | None = None, *,
    stop_steps: int | None = None, frame: np.ndarray | None = None,
) -> np.ndarray:
    """E_it: (T, N) distance of each robot from its slot at measurements 1..T (eq. 5.1's
    terms). With ``mask`` (T+1, N) the frame is that of the robots in the formation at
    each step, about the centroid of their slots, and E_it is NaN for the others.
    ``frame`` (T+1,): the heading of the frame the team steers by as one group, at
    measurements 0..T (NaN or None: none; module docstring), turning the frame instead
    of the direction of motion."""
    if partial(mask):
        n = pose.shape[-2]  # one group, led from column 0 of the frame given
        return group_errors(pose, slots, np.zeros(n, dtype=np.intp), mask,
                            None if frame is None else np.asarray(frame, dtype=float)[:, None])
    want = desired_positions(pose, slots, stop_steps=stop_steps, frame=frame)
    errors = length(pose[1:, :, 0] - want[..., 0], pose[1:, :, 1] - want[..., 1])
    return errors


def desired_positions(pose: np.ndarray, slots: np.ndarray, *,
                      stop_steps: int | None = None,
                      frame: np.ndarray | None = None) -> np.ndarray:
    """(T, N, 2): each robot's slot in the world at measurements 1..T, in the frame of
    eq. 5.1 (on the group centroid, turned to its direction of motion, or to ``frame``
    (T+1,), the heading of the frame the group steers by, where given)."""
    phi = steered(motion_directions(pose, stop_steps=stop_steps), frame)
    c = pose[1:, :, :2].mean(axis=1)  # (T, 2)
    cs, sn = np.cos(phi)[:, None], np.sin(phi)[:, None]
    wx = c[:, 0:1] + cs * slots[:, 0] - sn * slots[:, 1]
    wy = c[:, 1:2] + sn * slots[:, 0] + cs * slots[:, 1]
    return np.stack([wx, wy], axis=-1)


def average_formation_error(
    pose: np.ndarray, slots: np.ndarray, mask: np.ndarray | None = None, *,
    stop_steps: int | None = None, frame: np.ndarray | None = None,
) -> float:
    """E_ave = (1 / (n m)) sum_t sum_i E_it (eq. 5.1), m; with ``mask`` the mean over the
    (robot, step) pairs in the formation (0 when there is none); ``frame``: as for
    :func:`instantaneous_errors`."""
    e = instantaneous_errors(pose, slots, mask, stop_steps=stop_steps, frame=frame)
    if partial(mask):
        e = e[~np.isnan(e)]
    return float(e.mean()) if e.size else 0.0


def leader_referenced_errors(pose: np.ndarray, slots: np.ndarray, leader: int,
                             frame: np.ndarray | None = None) -> np.ndarray:
    """(T, N): distance of each robot from its slot placed on the group leader's pose
    (Parker 1993's leader-referenced measure; zero for the leader itself). ``frame``
    (T+1,): the heading of the frame the leader's group steers by (NaN or None: none;
    module docstring); where given the slots are turned by it, as its followers place
    them about the leader, instead of by the leader's heading."""
    p = pose[1:]
    lx, ly, lt = p[:, leader, 0:1], p[:, leader, 1:2], p[:, leader, 2:3]
    if frame is not None:
        lt = steered(lt[:, 0], frame)[:, None]
    rel = slots - slots[leader]
    cs, sn = np.cos(lt), np.sin(lt)
    wx = lx + cs * rel[:, 0] - sn * rel[:, 1]
    wy = ly + sn * rel[:, 0] + cs * rel[:, 1]
    errors = length(p[..., 0] - wx, p[..., 1] - wy)
    return errors
