"""Metrics layer: computed from recorded trajectories, never from engine internals."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, SupportsFloat

import numpy as np
from numpy.typing import ArrayLike

from .batch import runs_metrics
from .comparison import (
    SETTLE_FRACTION,
    blind_runs,
    comparison_measures,
    control_efforts,
    formation_lost_time,
    formation_spacing,
    min_surface_distance,
    path_lengths,
    settling_time,
)
from .formation import (
    average_formation_error,
    desired_positions,
    instantaneous_errors,
    leader_referenced_errors,
    motion_directions,
    partial,
)
from .groups import group_errors, group_labels, group_summary, leader_frames
from .lag import slot_lags
from .motion import formation_lost, roughness

__all__ = [
    "SETTLE_FRACTION",
    "average_formation_error",
    "batch_metrics",
    "blind_runs",
    "comparison_measures",
    "compute_metrics",
    "control_efforts",
    "formation_lost",
    "formation_lost_time",
    "formation_spacing",
    "group_errors",
    "group_labels",
    "group_summary",
    "instantaneous_errors",
    "leader_referenced_errors",
    "min_surface_distance",
    "motion_directions",
    "desired_positions",
    "path_lengths",
    "roughness",
    "settling_time",
    "slot_lags",
    "team_steers",
]


def _num(x: SupportsFloat) -> float | None:
    """A float for JSON: NaN (undefined) becomes None."""
    v = float(x)
    return None if math.isnan(v) else v


def _nums(a: ArrayLike) -> list[float | None]:
    return [_num(v) for v in np.asarray(a, dtype=float).reshape(-1)]


def compute_metrics(
    pose: np.ndarray,
    slots: np.ndarray,
    *,
    dt: float,
    followers: np.ndarray,
    leader: int,
    sees_leader: np.ndarray,
    collisions_robot: np.ndarray,
    collisions_obstacle: np.ndarray,
    lost_after: float,
    wheels: np.ndarray | None = None,
    radii: np.ndarray | None = None,
    first_leader: np.ndarray | None = None,
    robot_ids: Sequence[int] | None = None,
    settle_threshold: float | None = None,
    in_formation: np.ndarray | None = None,
    frame: np.ndarray | None = None,
) -> dict[str, Any]:
    """All headline metrics of one run as plain Python numbers (JSON-ready).

    ``first_leader`` (N,): index of the robot named in each robot's first follow record,
    -1 for group leaders (default: every robot in one group). ``settle_threshold`` (m)
    defaults to :data:`SETTLE_FRACTION` times :func:`formation_spacing`. The metrics of
    ``wheels`` (control effort) and ``radii`` (surface distance) are null when those
    arrays are not given. Undefined values (never settled, a lone robot) are null.

    ``in_formation`` (T+1, N), the robots in the formation at each step (a result's
    ``in_formation``; default: all): the formation errors (E_it, E_ave, its maximum, the
    per-robot and per-group errors, settling) count only the (robot, step) pairs in it,
    with each step's frame on the robots in it (:mod:`.formation`); a robot never in it
    has a null per-robot error. ``leader_referenced_error`` and ``slot_lag`` count the
    followers in the formation while the leader is in it too. Path length, control
    effort, roughness, collisions and the loss of sight are physical and count every
    robot. An all-True mask gives the numbers of no mask, bit for bit.

    ``frame`` (T+1, N), read at each group leader's column: the heading (radians, world)
    of the formation frame that group steers by (``path.frame: group``, or ``auto``
    choosing it; a result's ``frame``), NaN where it steers by none. Each such group's
    formation errors (E_it, E_ave, their maxima, per robot, per group, settling) are
    taken in that frame instead of along its direction of motion (:mod:`.formation`,
    "The frame the group steers by"); the team's too where the team is that one group.
    The first group leader's group in its frame also has its followers'
    ``leader_referenced_error`` and ``slot_lag`` slots turned by it (as they place them),
    the lag still along the leader's heading. The mapping then also holds
    ``along_motion``: ``average_formation_error``, ``max_formation_error`` and
    ``group_formation_error`` with every frame along the motion, and
    ``leader_referenced_error`` and ``slot_lag`` with the slots turned by the leader's
    heading, as a run without such a frame measures them. Without ``frame``, or NaN at
    every group leader, the mapping is the one it was, bit for bit (no ``along_motion``).
    """
    mask = None
    if in_formation is not None and np.shape(in_formation) != pose.shape[:2]:
        raise ValueError(f"in_formation: expected shape {pose.shape[:2]} (steps + 1, robots) "
                         f"like the trajectory, got {np.shape(in_formation)}")
    if in_formation is not None and partial(in_formation):
        mask = np.asarray(in_formation, dtype=bool)
    n = pose.shape[1]
    ids = list(range(n)) if robot_ids is None else [int(i) for i in robot_ids]
    labels = np.zeros(n, dtype=np.intp) if first_leader is None else group_labels(first_leader)
    frame = _frame_arg(frame, pose.shape[:2], labels)
    team_frame = None if frame is None else team_steers(frame, labels)
    lead_frame = None if frame is None else _leader_steers(frame, leader)
    e = instantaneous_errors(pose, slots, mask, frame=team_frame)
    lead = leader_referenced_errors(pose, slots, leader, lead_frame)
    fol = np.asarray(followers, dtype=bool)
    gs = group_summary(group_errors(pose, slots, labels, mask, frame), labels)
    thr = settle_threshold
    if thr is None:
        thr = SETTLE_FRACTION * formation_spacing(slots)
    out = _metrics(e, lead, gs, pose, slots, dt=dt, fol=fol, leader=leader,
                   sees_leader=sees_leader, collisions_robot=collisions_robot,
                   collisions_obstacle=collisions_obstacle, lost_after=lost_after,
                   wheels=wheels, radii=radii, ids=ids, thr=thr, lead_frame=lead_frame)
    if mask is not None:
        out = _masked(e, lead, mask, gs, pose, slots, leader, fol, thr, dt, out, lead_frame)
    if frame is not None:  # what the same run reads along the motion
        out["along_motion"] = _along_motion(pose, slots, labels, mask, leader, fol)
    return out


def _leader_steers(frame: np.ndarray, leader: int) -> np.ndarray | None:
    """(..., T+1) the heading of the frame the group of ``leader`` steers by (``frame``
    (..., T+1, N) at its column), or None where it has none."""
    f: np.ndarray = np.asarray(frame, dtype=float)[..., leader]
    return None if np.isnan(f).all() else f


def _along_motion(pose: np.ndarray, slots: np.ndarray, labels: np.ndarray,
                  mask: np.ndarray | None, leader: int, fol: np.ndarray) -> dict[str, Any]:
    """The team's and groups' formation errors of one run with every frame along the
    motion, and the leader-referenced ones with the slots turned by the leader's
    heading: the numbers :func:`compute_metrics` gives that run without ``frame``."""
    e = instantaneous_errors(pose, slots, mask)
    overall = group_summary(group_errors(pose, slots, labels, mask), labels)["overall"]
    lead = leader_referenced_errors(pose, slots, leader)
    if mask is None:
        ave = float(e.mean()) if e.size else 0.0
        top = float(e.max()) if e.size else 0.0
        some = lead.size and fol.any()
        lead_ave = float(lead[:, fol].mean()) if some else 0.0
        lag = float(slot_lags(pose, slots, leader)[:, fol].mean()) if some else 0.0
    else:  # as _masked takes them
        inside = ~np.isnan(e)
        total = int(inside.sum())
        ave = float(np.where(inside, e, 0.0).sum() / total) if total else 0.0
        top = float(e[inside].max()) if total else 0.0
        pairs = mask[1:] & mask[1:, leader : leader + 1] & fol
        k = int(pairs.sum())
        lead_ave = float(lead[pairs].mean()) if k else 0.0
        lag = float(slot_lags(pose, slots, leader)[pairs].mean()) if k else 0.0
    return {"average_formation_error": ave, "max_formation_error": top,
            "group_formation_error": _num(overall), "leader_referenced_error": lead_ave,
            "slot_lag": lag}


def _frame_arg(frame: np.ndarray | None, shape: tuple[int, ...],
               labels: np.ndarray) -> np.ndarray | None:
    """``frame`` checked against the trajectory's (steps + 1, robots) ``shape`` (runs in
    front for a batch); None where no group leader has a heading in it."""
    if frame is None:
        return None
    f = np.asarray(frame, dtype=float)
    if f.shape != tuple(shape):
        raise ValueError(f"frame: expected shape {tuple(shape)} (steps + 1, robots) like the "
                         f"trajectory, got {f.shape}")
    return None if leader_frames(f, labels) is None else f


def team_steers(frame: np.ndarray, labels: np.ndarray) -> np.ndarray | None:
    """(..., T+1) the heading of the frame the team steers by where the whole team is one
    group with such a frame (``frame`` (..., T+1, N) at its leader's column), else None:
    a team of several groups is measured along its motion, each group in its own frame."""
    leaders = np.unique(np.asarray(labels))
    if leaders.size != 1:
        return None
    f: np.ndarray = np.asarray(frame, dtype=float)[..., int(leaders[0])]
    return None if np.isnan(f).all() else f


def batch_metrics(
    pose: np.ndarray,
    slots: np.ndarray,
    *,
    dt: float,
    followers: np.ndarray,
    leader: int,
    sees_leader: np.ndarray,
    collisions_robot: np.ndarray,
    collisions_obstacle: np.ndarray,
    lost_after: float,
    wheels: np.ndarray | None = None,
    radii: np.ndarray | None = None,
    first_leader: np.ndarray | None = None,
    robot_ids: Sequence[int] | None = None,
    settle_threshold: float | None = None,
    in_formation: np.ndarray | None = None,
    frame: np.ndarray | None = None,
) -> list[dict[str, Any]]:
    """:func:`compute_metrics` of each of R runs of one team, computed together.

    The arguments are those of :func:`compute_metrics` with the runs on a leading axis:
    ``pose`` (R, T+1, N, 3), ``sees_leader`` and ``in_formation`` (R, T+1, N),
    ``collisions_*`` (R, T+1), ``wheels`` (R, T+1, N, 2), ``frame`` (R, T+1, N); the
    team's arrays (``slots``, ``followers``, ``radii``, ``first_leader``, ``robot_ids``)
    are shared. The runs in
    which every robot is in the formation throughout are measured in array passes over
    the replica axis (:mod:`.batch`), the others one by one; the numbers agree with
    :func:`compute_metrics` run by run to rounding (1e-12).
    """
    pose = np.asarray(pose, dtype=float)
    if pose.ndim != 4 or pose.shape[-1] != 3:
        raise ValueError(f"pose: expected (runs, steps + 1, robots, 3), got {pose.shape}")
    runs = pose.shape[0]
    full: np.ndarray = np.ones(runs, dtype=bool)
    if in_formation is not None:
        mask = np.asarray(in_formation, dtype=bool)
        if mask.shape != pose.shape[:3]:
            raise ValueError(f"in_formation: expected shape {pose.shape[:3]} (runs, steps + 1, "
                             f"robots) like the trajectories, got {mask.shape}")
        # every robot in throughout, the usual case: one pass in memory order first
        full = np.ones(runs, dtype=bool) if mask.all() else np.asarray(mask.all(axis=(1, 2)))
    sees = np.asarray(sees_leader, dtype=bool)
    coll_r, coll_o = np.asarray(collisions_robot), np.asarray(collisions_obstacle)
    out: list[dict[str, Any]] = [{} for _ in range(runs)]
    for r in np.flatnonzero(~full).tolist():
        out[r] = compute_metrics(
            pose[r], slots, dt=dt, followers=followers, leader=leader, sees_leader=sees[r],
            collisions_robot=coll_r[r], collisions_obstacle=coll_o[r], lost_after=lost_after,
            wheels=None if wheels is None else wheels[r], radii=radii,
            first_leader=first_leader, robot_ids=robot_ids, settle_threshold=settle_threshold,
            in_formation=None if in_formation is None else in_formation[r],
            frame=None if frame is None else frame[r])
    keep = np.flatnonzero(full)
    if len(keep):
        pick = keep if len(keep) < runs else slice(None)
        n = pose.shape[2]
        labels = np.zeros(n, dtype=np.intp) if first_leader is None else group_labels(
            first_leader)
        steer = _frame_arg(frame, pose.shape[:3], labels)
        rows = runs_metrics(
            pose[pick], np.asarray(slots, dtype=float), dt=dt,
            fol=np.asarray(followers, dtype=bool), leader=leader, sees=sees[pick],
            coll_r=coll_r[pick], coll_o=coll_o[pick], lost_after=lost_after,
            wheels=None if wheels is None else np.asarray(wheels, dtype=float)[pick],
            radii=radii, first_leader=first_leader,
            ids=list(range(n)) if robot_ids is None else [int(i) for i in robot_ids],
            thr=settle_threshold, frame=None if steer is None else steer[pick])
        for r, row in zip(keep.tolist(), rows, strict=True):
            out[r] = row
    return out


def _metrics(
    e: np.ndarray, lead: np.ndarray, gs: dict[str, np.ndarray], pose: np.ndarray,
    slots: np.ndarray, *, dt: float, fol: np.ndarray, leader: int, sees_leader: np.ndarray,
    collisions_robot: np.ndarray, collisions_obstacle: np.ndarray, lost_after: float,
    wheels: np.ndarray | None, radii: np.ndarray | None, ids: list[int], thr: float,
    lead_frame: np.ndarray | None = None,
) -> dict[str, Any]:
    n = pose.shape[1]
    team_step = e.mean(axis=1) if e.size else np.zeros(e.shape[0])
    group_settle = settling_time(gs["per_step"].T, dt, thr)
    lengths = path_lengths(pose)
    groups = []
    for g, k in enumerate(gs["leaders"]):
        members = np.flatnonzero(gs["group"] == g)
        in_group = gs["group"] == g
        groups.append(
            {
                "leader": ids[int(k)],
                "robots": [ids[int(i)] for i in members],
                "average_formation_error": _num(gs["average"][g]),
                "max_formation_error": _num(gs["max"][g]),
                "per_robot_formation_error": _nums(gs["per_robot"][members]),
                "settling_time": _num(group_settle[g]),
                # the whole-team numbers below restricted to this group's followers
                "roughness": roughness(pose, dt, members[fol[members]]),
                "formation_lost": formation_lost(sees_leader, fol & in_group, dt, lost_after),
                "formation_lost_time": float(
                    formation_lost_time(sees_leader, fol & in_group, dt, lost_after)),
            }
        )
    effort = None if wheels is None else control_efforts(wheels)
    return {
        "average_formation_error": float(e.mean()) if e.size else 0.0,
        "max_formation_error": float(e.max()) if e.size else 0.0,
        "per_robot_formation_error": [
            float(v) for v in (e.mean(axis=0) if e.size else np.zeros(pose.shape[1]))
        ],
        "leader_referenced_error": float(lead[:, fol].mean()) if lead.size and fol.any() else 0.0,
        "slot_lag": (
            float(slot_lags(pose, slots, leader, lead_frame)[:, fol].mean())
            if lead.size and fol.any() else 0.0
        ),
        "roughness": roughness(pose, dt, np.flatnonzero(fol)),
        "collisions": {
            "robot_robot": int(collisions_robot.sum()),
            "robot_obstacle": int(collisions_obstacle.sum()),
            "total": int(collisions_robot.sum() + collisions_obstacle.sum()),
        },
        "formation_lost": formation_lost(sees_leader, fol, dt, lost_after),
        "formation_lost_time": float(formation_lost_time(sees_leader, fol, dt, lost_after)),
        "group_formation_error": float(gs["overall"]),
        "groups": groups,
        "settling_threshold": _num(thr) if math.isfinite(thr) else None,
        "settling_time": _num(settling_time(team_step, dt, thr)),
        "min_surface_distance": None if radii is None else _num(min_surface_distance(pose, radii)),
        "path_length": float(lengths.mean()) if n else 0.0,
        "per_robot_path_length": _nums(lengths),
        "control_effort": None if effort is None else (float(effort.mean()) if n else 0.0),
        "per_robot_control_effort": None if effort is None else _nums(effort),
    }


def _masked(
    e: np.ndarray, lead: np.ndarray, mask: np.ndarray, gs: dict[str, np.ndarray],
    pose: np.ndarray, slots: np.ndarray, leader: int, fol: np.ndarray, thr: float, dt: float,
    out: dict[str, Any], lead_frame: np.ndarray | None = None,
) -> dict[str, Any]:
    """The formation numbers of ``out`` redone over the (robot, step) pairs in ``mask``
    (``e`` already NaN outside it; the group entries come from a NaN-aware summary)."""
    inside = ~np.isnan(e)
    z = np.where(inside, e, 0.0)
    count = inside.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):  # nobody in: NaN, then null
        per_robot = z.sum(axis=0) / count
        team_step = z.sum(axis=1) / inside.sum(axis=1)
    total = int(inside.sum())
    out["average_formation_error"] = float(z.sum() / total) if total else 0.0
    out["max_formation_error"] = float(e[inside].max()) if total else 0.0
    out["per_robot_formation_error"] = _nums(per_robot)
    # leader-referenced pairs: a follower in the formation while the leader is too
    pairs = mask[1:] & mask[1:, leader : leader + 1] & fol
    k = int(pairs.sum())
    out["leader_referenced_error"] = float(lead[pairs].mean()) if k else 0.0
    out["slot_lag"] = float(slot_lags(pose, slots, leader, lead_frame)[pairs].mean()) if k else 0.0
    out["group_formation_error"] = _num(gs["overall"])
    out["settling_time"] = _num(settling_time(team_step, dt, thr))
    return out
