"""Objective measures of motion quality that the thesis lacked."""

from __future__ import annotations

import numpy as np

from .comparison import blind_runs


def roughness(pose: np.ndarray, dt: float, robots: np.ndarray | None = None) -> float:
    """RMS jerk of the robots' centres, m/s^3 (lower is smoother).

    Jerk is the third finite difference of the recorded positions divided by dt^3;
    the value is the root mean square of its magnitude over the chosen robots (the
    followers, by default in :func:`robosquad.metrics.compute_metrics`) and all steps
    where it is defined. A formation moving at constant velocity, or turning at a
    steady rate with constant speed, scores (close to) zero; sensing noise, stop-go
    motion and zig-zags score high.
    """
    p = pose[:, :, :2] if robots is None else pose[:, robots, :2]
    if p.shape[0] < 4 or p.shape[1] == 0:
        return 0.0
    j = np.diff(p, n=3, axis=0) / dt**3
    return float(np.sqrt(np.mean(np.sum(j * j, axis=-1))))


def formation_lost(
    sees_leader: np.ndarray, followers: np.ndarray, dt: float, after: float
) -> float | None:
    """Time (s) at which some follower has seen none of its leaders for longer than
    ``after`` seconds, or None. ``sees_leader`` is (T+1, N), row k = tick k."""
    if not followers.any() or sees_leader.shape[0] <= 1:
        return None
    run = blind_runs(sees_leader, followers)
    over = np.flatnonzero((run > after / dt + 1e-9).any(axis=1))
    return float((over[0] + 1) * dt) if len(over) else None
