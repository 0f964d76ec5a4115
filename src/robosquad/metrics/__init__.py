"""Metrics layer: computed from recorded trajectories, never from engine internals."""

from __future__ import annotations

import numpy as np

from .formation import (
    average_formation_error,
    instantaneous_errors,
    leader_referenced_errors,
    motion_directions,
)
from .motion import formation_lost, roughness

__all__ = [
    "average_formation_error",
    "compute_metrics",
    "formation_lost",
    "instantaneous_errors",
    "leader_referenced_errors",
    "motion_directions",
    "roughness",
]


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
) -> dict:
    """All headline metrics of one run as plain Python numbers (JSON-ready)."""
    e = instantaneous_errors(pose, slots)
    lead = leader_referenced_errors(pose, slots, leader)
    fol = np.asarray(followers, dtype=bool)
    return {
        "average_formation_error": float(e.mean()) if e.size else 0.0,
        "max_formation_error": float(e.max()) if e.size else 0.0,
        "per_robot_formation_error": [
            float(v) for v in (e.mean(axis=0) if e.size else np.zeros(pose.shape[1]))
        ],
        "leader_referenced_error": float(lead[:, fol].mean()) if lead.size and fol.any() else 0.0,
        "roughness": roughness(pose, dt, np.flatnonzero(fol)),
        "collisions": {
            "robot_robot": int(collisions_robot.sum()),
            "robot_obstacle": int(collisions_obstacle.sum()),
            "total": int(collisions_robot.sum() + collisions_obstacle.sum()),
        },
        "formation_lost": formation_lost(sees_leader, fol, dt, lost_after),
    }
