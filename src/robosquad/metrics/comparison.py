"""Measures for comparing runs: settling time, clearance, path length, control effort,
time with the formation lost.

All are pure functions of recorded arrays. Each accepts optional leading batch axes
(replicas) in front of the time axis and returns one value per run (or per run and
robot) with those axes kept, so that comparing thousands of runs is a few vectorized
calls. NaN marks "undefined" (never settled, fewer than two robots);
:func:`robosquad.metrics.compute_metrics` turns it into JSON null.
"""

from __future__ import annotations

import numpy as np

from .groups import group_errors, group_labels, group_summary
from .length import length

#: default settling band: this fraction of the formation spacing (the smallest distance
#: between two slots); 0.1 of a 1 m grid is 0.1 m, a third of a 0.3 m robot
SETTLE_FRACTION = 0.1

#: steps per block of the clearance search, and most (pair x step) gaps evaluated at
#: once (bounds its memory to tens of MB whatever the team size and run length)
_BLOCK = 16
_PAIR_BLOCK = 1 << 21


def formation_spacing(slots: np.ndarray) -> float:
    """Smallest distance between two slots (m); inf for fewer than two robots."""
    s = np.asarray(slots, dtype=float)
    if s.shape[0] < 2:
        return float("inf")
    i, j = np.triu_indices(s.shape[0], 1)
    return float(np.hypot(*(s[i] - s[j]).T).min())


def settling_time(e_t: np.ndarray, dt: float, threshold: float) -> np.ndarray:
    """Time (s) after which ``e_t`` stays below ``threshold``; NaN if it never does.

    ``e_t`` (..., T) is a per-step error at measurements 1..T (times dt..T dt). The
    settling time is the time of the last measurement with ``e_t >= threshold`` (0 when
    there is none), so the error is below the threshold at every later measurement. When
    the last measurement itself is not below, the run has not settled: NaN.
    """
    e_t = np.asarray(e_t, dtype=float)
    steps = e_t.shape[-1]
    if steps == 0:
        return np.full(e_t.shape[:-1], np.nan)
    above = ~(e_t < threshold)  # NaN counts as not settled
    last = steps - np.argmax(above[..., ::-1], axis=-1)  # 1-based measurement number
    k = np.where(above.any(axis=-1), last, 0)
    return np.where(above[..., -1], np.nan, k * dt)


def min_surface_distance(pose: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(...) smallest gap between two robots' discs over the whole run, m.

    Centre distance minus both radii, minimized over every pair and every recorded
    step (including the initial one); negative means the discs overlapped. NaN with
    fewer than two robots.

    Checking every pair at every step costs N^2 T. Instead the run is cut into blocks of
    ``_BLOCK`` steps: by the triangle inequality a pair's gap inside a block is at least
    its gap at the block's first step minus how far each of the two robots gets from
    where it was then, so only pairs whose bound beats the best gap so far are checked
    step by step. The result is the same minimum; a formation spread over a field costs
    about N^2 T / _BLOCK.
    """
    pose = np.asarray(pose, dtype=float)
    r = np.asarray(radii, dtype=float).reshape(-1)
    batch, steps, n = pose.shape[:-3], pose.shape[-3], pose.shape[-2]
    if n < 2 or steps == 0:
        return np.full(batch, np.nan)
    xy = pose[..., :2].reshape((-1, steps, n, 2))  # runs flattened: (B, T+1, N, 2)
    from .kernels import min_gaps  # numba, imported when a run is measured

    compiled = min_gaps(xy, r, _BLOCK)  # the same search compiled (finite values)
    if compiled is not None:
        return compiled.reshape(batch)
    i, j = np.triu_indices(n, 1)
    reach = r[i] + r[j]
    first = xy[:, 0]
    d0 = first[:, i] - first[:, j]
    best = (np.hypot(d0[..., 0], d0[..., 1]) - reach).min(axis=-1)  # (B,)
    for t0 in range(0, steps, _BLOCK):
        blk = xy[:, t0 : t0 + _BLOCK]  # (B, L, N, 2)
        ref = blk[:, 0]
        away = np.hypot(*np.moveaxis(blk - ref[:, None], -1, 0)).max(axis=1)  # (B, N)
        d = ref[:, i] - ref[:, j]
        bound = np.hypot(d[..., 0], d[..., 1]) - reach - away[:, i] - away[:, j]
        # the margin keeps a pair whose bound ties the best gap up to rounding
        run, pair = np.nonzero(bound < best[:, None] + 1e-9)
        step = max(1, _PAIR_BLOCK // blk.shape[1])
        for c0 in range(0, len(run), step):
            rr, pp = run[c0 : c0 + step], pair[c0 : c0 + step]
            dd = blk[rr, :, i[pp]] - blk[rr, :, j[pp]]  # (C, L, 2)
            gap = np.hypot(dd[..., 0], dd[..., 1]).min(axis=-1) - reach[pp]
            np.minimum.at(best, rr, gap)
    shaped: np.ndarray = best.reshape(batch)
    return shaped


def path_lengths(pose: np.ndarray) -> np.ndarray:
    """(..., N) length of each robot centre's recorded path, m.

    The polyline through the recorded positions. Within a tick a robot follows an arc
    of turn ``omega dt``; the chord is shorter by a factor about ``(omega dt)^2 / 24``
    (4e-4 at a 0.1 s tick turning 90 deg/s), which this ignores.
    """
    d = np.diff(np.asarray(pose, dtype=float)[..., :2], axis=-3)
    lengths: np.ndarray = length(d[..., 0], d[..., 1]).sum(axis=-2)
    return lengths


def control_efforts(wheels: np.ndarray) -> np.ndarray:
    """(..., N) integral over time of |left wheel acceleration| + |right wheel
    acceleration|, m/s.

    Wheel speeds are constant within a tick and change between ticks, so the integral is
    the sum of the absolute changes of the recorded wheel speeds (``wheels`` (..., T+1,
    N, 2)), whatever the tick. Starting from rest and cruising at ``v`` costs ``2 v``;
    every stop, start, turn and wobble adds to it.
    """
    effort: np.ndarray = np.abs(np.diff(np.asarray(wheels, dtype=float), axis=-3)).sum(
        axis=(-3, -1)
    )
    return effort


def blind_runs(sees_leader: np.ndarray, followers: np.ndarray) -> np.ndarray:
    """(..., T, F) ticks each follower has been seeing none of its leaders, at ticks
    1..T (``sees_leader`` (..., T+1, N), row k = tick k)."""
    blind = ~np.asarray(sees_leader, dtype=bool)[..., 1:, :][..., np.asarray(followers, bool)]
    # length of the current blind run at each tick: ticks blind so far minus the
    # count at the last tick the follower saw a leader
    total = np.cumsum(blind, axis=-2)
    at_sight = np.maximum.accumulate(np.where(blind, 0, total), axis=-2)
    runs: np.ndarray = total - at_sight
    return runs


def formation_lost_time(
    sees_leader: np.ndarray, followers: np.ndarray, dt: float, after: float
) -> np.ndarray:
    """(...) seconds during which the formation was lost, s.

    The formation counts as lost at a tick when some follower has seen none of its
    leaders for longer than ``after`` seconds (as :func:`formation_lost`, which gives
    the first such tick); this counts all such ticks, times dt. Zero without followers.
    """
    sees = np.asarray(sees_leader, dtype=bool)
    fol = np.asarray(followers, dtype=bool)
    if not fol.any() or sees.shape[-2] <= 1:
        return np.zeros(sees.shape[:-2])
    over = (blind_runs(sees, fol) > after / dt + 1e-9).any(axis=-1)
    lost: np.ndarray = over.sum(axis=-1) * dt
    return lost


def comparison_measures(
    pose: np.ndarray,
    slots: np.ndarray,
    *,
    dt: float,
    wheels: np.ndarray,
    radii: np.ndarray,
    sees_leader: np.ndarray,
    followers: np.ndarray,
    lost_after: float,
    first_leader: np.ndarray | None = None,
    settle_threshold: float | None = None,
    in_formation: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """The scalar comparison measures of a batch of runs of one team, as arrays.

    ``pose`` (R, T+1, N, 3), ``wheels`` (R, T+1, N, 2), ``sees_leader`` (R, T+1, N): runs
    on the leading axis (``Record`` arrays with their replica axis moved first). Each
    entry is an (R,) array equal, run by run and up to rounding (the centroids are summed
    in another order), to the number of the same name in
    :func:`robosquad.metrics.compute_metrics` (NaN where that one is null).
    ``in_formation`` ((R,) T+1, N): the robots in the formation at each step, as there
    (the formation errors and settling count only them).
    """
    n = pose.shape[-2]
    labels = np.zeros(n, dtype=np.intp) if first_leader is None else group_labels(first_leader)
    thr = settle_threshold
    if thr is None:
        thr = SETTLE_FRACTION * formation_spacing(slots)
    gs = group_summary(group_errors(pose, slots, labels, in_formation), labels)
    one = np.zeros(n, dtype=np.intp)
    team = group_summary(group_errors(pose, slots, one, in_formation), one)
    return {
        "average_formation_error": team["overall"],
        "group_formation_error": gs["overall"],
        "settling_time": settling_time(team["per_step"][..., 0], dt, thr),
        "min_surface_distance": min_surface_distance(pose, radii),
        "path_length": path_lengths(pose).mean(axis=-1),
        "control_effort": control_efforts(wheels).mean(axis=-1),
        "formation_lost_time": formation_lost_time(sees_leader, followers, dt, lost_after),
    }
