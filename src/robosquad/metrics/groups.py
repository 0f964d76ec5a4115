"""Per-group formation error: eq. 5.1 applied to each group leader's own group.

A scenario may hold several group leaders (robots with no follow record), each
marching its own sub-formation. Measured against the centroid of the whole team, two
groups that each keep their shape perfectly still score an error as soon as they move
apart or in different directions; measured per group they score zero.

*Groups.* Each follower belongs to the group of the leader named in its **first**
follow record, recursively up to a group leader; this is also the record that places
its slot when the shape is derived (``scenario.formation``). A robot that follows robots
of two groups is therefore counted once, in the group of its first leader, and the
groups partition the team.

Every function takes arrays with optional leading batch axes (replicas): ``pose`` is
``(..., T+1, N, 3)``, and results keep those axes in front, so a batch of R runs costs
one vectorized call rather than R.

*Who counts.* ``mask`` (..., T+1, N), the robots in the formation at each step (a run's
``in_formation``), restricts each group's centroid, direction of motion and slot centroid
to its members in the formation at that step; E^g_it is NaN for the others and
:func:`group_summary` leaves NaN out of every mean. Without a mask, or with an all-True
one, the numbers are those of the code without masks, bit for bit.

*The frame a group steers by.* ``frame`` (..., T+1, N), read at each group leader's
column: the heading of the formation frame that group steers by (``path.frame: group``,
a run's ``Result.frame``; NaN or no ``frame``: none). A group that has one is measured
in it, its frame turned to that heading rather than to its direction of motion
(:mod:`.formation`, "The frame the group steers by"); the others as before, bit for bit.
"""

from __future__ import annotations

import numpy as np

from .length import length
from .travel import partial, steered, travelling


def group_labels(first_leader: np.ndarray) -> np.ndarray:
    """(N,) index of each robot's group leader.

    ``first_leader[i]`` is the index of the robot named by robot ``i``'s first follow
    record, or a negative number for a group leader. Raises ``ValueError`` when a chain
    of first leaders does not end in a group leader (a cycle or an index out of range).
    """
    up = np.asarray(first_leader, dtype=np.intp).reshape(-1)
    n = up.shape[0]
    if n and (up >= n).any():
        raise ValueError(f"first_leader: indices must be below {n} (robots) or negative")
    root = up < 0
    lab = np.where(root, np.arange(n), up)
    # pointer doubling: after k rounds every robot points 2**k links up its chain, so
    # bit_length(n) + 1 rounds resolve any chain of at most n robots
    for _ in range(int(n).bit_length() + 1):
        lab = lab[lab]
    if n and not root[lab].all():
        bad = int(np.flatnonzero(~root[lab])[0])
        raise ValueError(
            f"first_leader: robot index {bad} is on a chain of first leaders that never "
            "reaches a group leader (a cycle)"
        )
    return lab


def _membership(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(group leader indices (G,), group of each robot (N,) in 0..G-1, one-hot (N, G))."""
    leaders, inv = np.unique(np.asarray(labels), return_inverse=True)
    inv = inv.reshape(-1)
    member = np.zeros((inv.shape[0], leaders.shape[0]))
    member[np.arange(inv.shape[0]), inv] = 1.0
    return leaders, inv, member


def leader_frames(frame: np.ndarray | None, labels: np.ndarray) -> np.ndarray | None:
    """(..., T+1, G) the headings of the frames the groups steer by, from ``frame``
    (..., T+1, N) at each group leader's column (module docstring); None when no group
    has one (``frame`` None or NaN at every leader)."""
    if frame is None:
        return None
    leaders, _, _ = _membership(labels)
    f = np.asarray(frame, dtype=float)[..., leaders]
    return None if np.isnan(f).all() else f


def _mask_of(mask: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """``mask`` as booleans of the pose's shape less its last axis (runs, steps, robots)."""
    m = np.asarray(mask, dtype=bool)
    try:
        return np.broadcast_to(m, pose.shape[:-1])
    except ValueError:
        raise ValueError(
            f"in_formation: expected shape {pose.shape[:-1]} (steps + 1, robots) like the "
            f"trajectory, got {m.shape}") from None


def masked_frames(
    pose: np.ndarray, slots: np.ndarray, labels: np.ndarray, mask: np.ndarray,
    frame: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each group's frame at measurements 1..T counting only the robots in ``mask``.

    Returns ``phi`` (..., T, G) the direction of motion, ``centre`` (..., T, G, 2) the
    centroid of the members in the formation at that step, ``slot_centre`` (..., T, G, 2)
    the centroid of their slots (NaN where a group has nobody in). The direction is the
    mean displacement since the previous step of the members in the formation at both
    steps (so a robot that stops, vanishes or joins moves no centroid), kept while that is
    not travelling (:func:`.formation.travelling`, NaN steps not counted); before any
    motion, the mean initial heading of the members in at step 0 (all members if none).
    A group with a ``frame`` to steer by (module docstring) takes its heading instead.
    """
    pose = np.asarray(pose, dtype=float)
    slots = np.asarray(slots, dtype=float)
    _, _, member = _membership(labels)
    m = _mask_of(mask, pose).astype(float)
    xy = pose[..., :2]
    w = m[..., None] * member  # (..., T+1, N, G)
    both = m[..., 1:, :] * m[..., :-1, :]
    wb = both[..., None] * member  # (..., T, N, G)
    with np.errstate(invalid="ignore", divide="ignore"):  # an empty group: NaN
        cnt = w.sum(axis=-2)[..., None]  # (..., T+1, G, 1)
        centre = np.einsum("...ni,...ng->...gi", xy, w) / cnt
        slot_centre = np.einsum("ni,...ng->...gi", slots, w) / cnt
        d = np.einsum("...ni,...ng->...gi", np.diff(xy, axis=-3), wb) / wb.sum(axis=-2)[
            ..., None]
    moved = travelling(np.hypot(d[..., 0], d[..., 1]), axis=-2)
    ang = np.arctan2(d[..., 1], d[..., 0])  # (..., T, G)
    h0 = pose[..., 0, :, 2]  # (..., N)
    w0 = w[..., 0, :, :]
    w0 = np.where(w0.sum(axis=-2, keepdims=True) > 0, w0, member)
    start = np.arctan2(np.einsum("...n,...ng->...g", np.sin(h0), w0),
                       np.einsum("...n,...ng->...g", np.cos(h0), w0))
    steps = ang.shape[-2]
    idx = np.where(moved, np.arange(steps)[:, None], -1)
    if steps:
        idx = np.maximum.accumulate(idx, axis=-2)
    held = np.take_along_axis(ang, np.maximum(idx, 0), axis=-2)
    phi = steered(np.where(idx >= 0, held, start[..., None, :]), leader_frames(frame, labels),
                  axis=-2)
    return phi, centre[..., 1:, :, :], slot_centre[..., 1:, :, :]


def _masked_errors(
    pose: np.ndarray, slots: np.ndarray, labels: np.ndarray, mask: np.ndarray,
    frame: np.ndarray | None = None,
) -> np.ndarray:
    pose = np.asarray(pose, dtype=float)
    slots = np.asarray(slots, dtype=float)
    _, inv, _ = _membership(labels)
    phi, centre, slot_centre = masked_frames(pose, slots, labels, mask, frame)
    ph = phi[..., inv]  # (..., T, N)
    cr = centre[..., inv, :]  # (..., T, N, 2)
    rel = slots - slot_centre[..., inv, :]
    cs, sn = np.cos(ph), np.sin(ph)
    wx = cr[..., 0] + cs * rel[..., 0] - sn * rel[..., 1]
    wy = cr[..., 1] + sn * rel[..., 0] + cs * rel[..., 1]
    inside = _mask_of(mask, pose)[..., 1:, :]
    errors: np.ndarray = np.where(
        inside, length(pose[..., 1:, :, 0] - wx, pose[..., 1:, :, 1] - wy), np.nan)
    return errors


def group_errors(
    pose: np.ndarray, slots: np.ndarray, labels: np.ndarray, mask: np.ndarray | None = None,
    frame: np.ndarray | None = None,
) -> np.ndarray:
    """E^g_it: (..., T, N) distance of each robot from its slot in its own group's frame.

    The frame of eq. 5.1 with everything restricted to the robot's group: origin on the
    group's centroid, +x along the group centroid's displacement since the previous
    measurement (kept while it is not travelling, :func:`.formation.travelling`; the
    members' mean initial
    heading before any motion), slots taken relative to the centroid of the group's
    slots. With a single group this is :func:`robosquad.metrics.instantaneous_errors`.
    ``mask`` (..., T+1, N): only the robots in the formation at each step count (module
    docstring); NaN for the others. ``frame`` (..., T+1, N): the heading of the frame
    each group steers by, at its leader's column (module docstring).
    """
    if mask is not None and partial(mask):
        return _masked_errors(pose, slots, labels, mask, frame)
    phi, cr, inv, rel = group_frames(pose, slots, labels, frame=frame)
    cr = cr[..., inv, :]  # (..., T, N, 2)
    # each group's direction turned once, then handed to its members (the same values)
    cs, sn = np.cos(phi)[..., inv], np.sin(phi)[..., inv]  # (..., T, N)
    wx = cr[..., 0] + cs * rel[:, 0] - sn * rel[:, 1]
    wy = cr[..., 1] + sn * rel[:, 0] + cs * rel[:, 1]
    pose = np.asarray(pose, dtype=float)
    errors = length(pose[..., 1:, :, 0] - wx, pose[..., 1:, :, 1] - wy)
    return errors


def group_frames(
    pose: np.ndarray, slots: np.ndarray, labels: np.ndarray,
    team: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    frame: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The frames of :func:`group_errors` without a mask: ``phi`` (..., T, G) each
    group's direction at measurements 1..T, ``centre`` (..., T, G, 2) its centroid
    there, ``group`` (N,) each robot's group (0..G-1) and ``rel`` (N, 2) each robot's
    slot about its group's slot centroid.

    ``team``: the whole team's centroid (..., T+1, 2) at measurements 0..T, and from its
    displacements the latest travelling step at or before each measurement (..., T)
    (-1 before any) and the direction of that step (..., T), as a caller that measures
    the team's own frame has them. A lone group whose centroid is that one, to the bit,
    then takes them rather than finding them again (the same arithmetic on the same
    values: the same bits); only its initial heading is its own. ``frame`` (..., T+1,
    N): a group with a heading to steer by at its leader's column takes that one
    (module docstring)."""
    pose = np.asarray(pose, dtype=float)
    slots = np.asarray(slots, dtype=float)
    _, inv, member = _membership(labels)
    count = member.sum(axis=0)  # (G,)
    xy = pose[..., :2]
    c = np.einsum("...ni,ng->...gi", xy, member) / count[:, None]  # (..., T+1, G, 2)
    h0 = pose[..., 0, :, 2]  # (..., N)
    start = np.arctan2(np.sin(h0) @ member, np.cos(h0) @ member)  # (..., G)
    if team is not None and c.shape[-2] == 1 and np.array_equal(c[..., 0, :], team[0]):
        idx, held = team[1][..., None], team[2][..., None]
    else:
        d = np.diff(c, axis=-3)  # (..., T, G, 2)
        moved = travelling(np.hypot(d[..., 0], d[..., 1]), axis=-2)
        ang = np.arctan2(d[..., 1], d[..., 0])  # (..., T, G)
        steps = ang.shape[-2]
        idx = np.where(moved, np.arange(steps)[:, None], -1)
        if steps:
            idx = np.maximum.accumulate(idx, axis=-2)
        held = np.take_along_axis(ang, np.maximum(idx, 0), axis=-2)
    phi = steered(np.where(idx >= 0, held, start[..., None, :]),  # (..., T, G)
                  leader_frames(frame, labels), axis=-2)
    rel = slots - ((member.T @ slots) / count[:, None])[inv]  # (N, 2)
    return phi, c[..., 1:, :, :], inv, rel


def group_summary(e: np.ndarray, labels: np.ndarray) -> dict[str, np.ndarray]:
    """Per-group statistics of errors ``e`` (..., T, N) (from :func:`group_errors`).

    Returns arrays, batch axes in front: ``leaders`` (G,) and ``group`` (N,) (robot ->
    0..G-1), ``per_robot`` (..., N) time means, ``average`` (..., G) each group's
    E_ave (eq. 5.1 over its members), ``max`` (..., G), ``per_step`` (..., T, G) the
    members' mean at each measurement, and ``overall`` (...) the mean over all robots
    and steps, which is the robot-count weighted mean of ``average``.

    NaN in ``e`` (a robot out of the formation, :func:`group_errors` with a mask) is
    left out: every mean is over the (robot, step) pairs that have an error, and a
    robot, step or group with none gets NaN.
    """
    if np.isnan(e).any():
        return _summary_without_nan(e, labels)
    leaders, inv, member = _membership(labels)
    count = member.sum(axis=0)
    n_steps = e.shape[-2]
    if n_steps == 0:
        batch = e.shape[:-2]
        zeros = np.zeros(batch + (len(leaders),))
        return {
            "leaders": leaders,
            "group": inv,
            "per_robot": np.zeros(batch + (len(inv),)),
            "average": zeros,
            "max": zeros.copy(),
            "per_step": np.zeros(batch + (0, len(leaders))),
            "overall": np.zeros(batch),
        }
    per_robot = e.mean(axis=-2)
    per_step = (e @ member) / count
    # groups' maxima in one reduction: robots sorted by group, split at group starts
    order = np.argsort(inv, kind="stable")
    starts = np.searchsorted(inv[order], np.arange(len(leaders)))
    if e.ndim == 3 and e.dtype == np.float64:  # a batch: the maxima in one compiled pass
        from .kernels import robot_max

        top = robot_max(e)
    else:
        top = e.max(axis=-2)
    peak = np.maximum.reduceat(top[..., order], starts, axis=-1)
    return {
        "leaders": leaders,
        "group": inv,
        "per_robot": per_robot,
        "average": per_step.mean(axis=-2),
        "max": peak,
        "per_step": per_step,
        "overall": per_robot.mean(axis=-1),
    }


def _summary_without_nan(e: np.ndarray, labels: np.ndarray) -> dict[str, np.ndarray]:
    leaders, inv, member = _membership(labels)
    inside = ~np.isnan(e)
    z = np.where(inside, e, 0.0)
    k = inside.astype(float)
    order = np.argsort(inv, kind="stable")
    starts = np.searchsorted(inv[order], np.arange(len(leaders)))
    with np.errstate(invalid="ignore", divide="ignore"):  # 0 / 0: nobody in, NaN
        per_robot = z.sum(axis=-2) / k.sum(axis=-2)
        sums, counts = z @ member, k @ member  # (..., T, G)
        per_step = sums / counts
        average = sums.sum(axis=-2) / counts.sum(axis=-2)
        overall = z.sum(axis=(-2, -1)) / k.sum(axis=(-2, -1))
    top = np.where(inside, e, -np.inf).max(axis=-2)[..., order]
    peak = np.maximum.reduceat(top, starts, axis=-1)
    return {
        "leaders": leaders,
        "group": inv,
        "per_robot": per_robot,
        "average": average,
        "max": np.where(np.isinf(peak), np.nan, peak),
        "per_step": per_step,
        "overall": overall,
    }
