"""Metrics layer: computed from recorded trajectories, never from engine internals."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, SupportsFloat

import numpy as np
from numpy.typing import ArrayLike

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
    instantaneous_errors,
    leader_referenced_errors,
    motion_directions,
)
from .groups import group_errors, group_labels, group_summary
from .lag import slot_lags
from .motion import formation_lost, roughness

__all__ = [
    "SETTLE_FRACTION",
    "average_formation_error",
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
    "path_lengths",
    "roughness",
    "settling_time",
    "slot_lags",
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
) -> dict[str, Any]:
    """All headline metrics of one run as plain Python numbers (JSON-ready).

    ``first_leader`` (N,): index of the robot named in each robot's first follow record,
    -1 for group leaders (default: every robot in one group). ``settle_threshold`` (m)
    defaults to :data:`SETTLE_FRACTION` times :func:`formation_spacing`. The metrics of
    ``wheels`` (control effort) and ``radii`` (surface distance) are null when those
    arrays are not given. Undefined values (never settled, a lone robot) are null.
    """
    n = pose.shape[1]
    e = instantaneous_errors(pose, slots)
    lead = leader_referenced_errors(pose, slots, leader)
    fol = np.asarray(followers, dtype=bool)
    ids = list(range(n)) if robot_ids is None else [int(i) for i in robot_ids]
    labels = np.zeros(n, dtype=np.intp) if first_leader is None else group_labels(first_leader)
    gs = group_summary(group_errors(pose, slots, labels), labels)
    thr = settle_threshold
    if thr is None:
        thr = SETTLE_FRACTION * formation_spacing(slots)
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
                "average_formation_error": float(gs["average"][g]),
                "max_formation_error": float(gs["max"][g]),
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
            float(slot_lags(pose, slots, leader)[:, fol].mean()) if lead.size and fol.any() else 0.0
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
