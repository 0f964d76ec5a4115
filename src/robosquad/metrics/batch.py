"""The metrics of a batch of runs of one team, in array passes over the replica axis.

:func:`runs_metrics` returns, run by run, the mappings :func:`robosquad.metrics.
compute_metrics` gives for each run alone, but every measure is computed once for
the whole batch over arrays ``(replicas, steps, robots)``: the cost is a fixed number
of passes whatever the number of replicas, instead of some sixty small calls per
replica. The expressions are those of the per-run functions with the replica axis in
front, so the numbers agree with the per-run path to rounding (the tests hold them to
1e-12; they are the same bits for teams of two robots or more). The elementwise
measures (each robot's distance from its slot in the team's, its group's and its
leader's frame, the slot lag, the steps of each path, the wheels' changes, the jerk)
are compiled loops (:mod:`.kernels`) that write only what the reductions read; the
frames' directions and the reductions over steps stay numpy's, in numpy's order.

:func:`robosquad.metrics.batch_metrics` sends here the runs in which every robot is in
the formation throughout; a run whose ``in_formation`` mask leaves a robot out (events)
takes the per-run path, one call each: its frames count other robots at every step.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .comparison import (
    SETTLE_FRACTION,
    control_efforts,
    formation_spacing,
    min_surface_distance,
    path_lengths,
    settling_time,
)
from .groups import group_frames, group_labels, group_summary, leader_frames
from .travel import steered, travelling


def _run_mean(a: np.ndarray, robots_first: bool = False) -> np.ndarray:
    """(R,) the mean of each run's block ``a[r]`` (steps, robots), in the order numpy
    sums the per-run array: numpy's sum of one array is pairwise in memory order, and
    the per-run blocks taken with an index over the robots (``lead[:, followers]``)
    lie robot by robot in memory (``robots_first``), the others step by step. Each
    run's block laid out so as one contiguous row, a reduction along the rows sums
    each row pairwise as that array alone."""
    block = np.swapaxes(a, -1, -2) if robots_first else a
    flat = np.ascontiguousarray(block).reshape(a.shape[0], -1)
    out: np.ndarray = flat.mean(axis=-1)
    return out


def _num(x: Any) -> float | None:
    v = float(x)
    return None if math.isnan(v) else v


def _nums(a: np.ndarray) -> list[float | None]:
    return [None if math.isnan(v) else v for v in np.asarray(a, dtype=float).ravel().tolist()]


def _rows(a: np.ndarray) -> list[list[float | None]]:
    """Each run's row of ``a`` (R, M) as JSON numbers (NaN: None)."""
    a = np.asarray(a, dtype=float)
    if not np.isnan(a).any():
        out: list[list[float | None]] = a.tolist()
        return out
    return [_nums(row) for row in a]


def _team_frames(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, T) :func:`.formation.motion_directions` of each run of ``pose`` (R, T+1, N, 3),
    and (R, T, 2) the centroid at measurements 1..T (that of :func:`.formation.
    desired_positions`: the mean over the robots of one step does not depend on the
    other steps)."""
    phi, c, _ = _team_frames_and_steps(pose)
    return phi, c


def _team_frames_and_steps(
    pose: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`_team_frames`, and the ``team`` argument of :func:`.groups.group_frames`:
    the centroid (R, T+1, 2), the latest travelling step at each measurement and its
    direction (R, T)."""
    from .kernels import centroids

    c = centroids(pose)  # (R, T+1, 2): pose[..., :2].mean(axis=-2)
    d = np.diff(c, axis=-2)
    moved = travelling(np.hypot(d[..., 0], d[..., 1]), axis=-1)
    ang = np.arctan2(d[..., 1], d[..., 0])  # (R, T)
    h0 = pose[:, 0, :, 2]
    start = np.arctan2(np.sin(h0).mean(axis=-1), np.cos(h0).mean(axis=-1))  # (R,)
    steps = ang.shape[-1]
    idx = np.where(moved, np.arange(steps), -1)
    if steps:
        idx = np.maximum.accumulate(idx, axis=-1)
    held = np.take_along_axis(ang, np.maximum(idx, 0), axis=-1)
    phi: np.ndarray = np.where(idx >= 0, held, start[:, None])
    return phi, c[:, 1:], (c, idx, held)


def motion_directions_batch(pose: np.ndarray) -> np.ndarray:
    """(R, T) :func:`.formation.motion_directions` of each run of ``pose`` (R, T+1, N, 3)."""
    return _team_frames(pose)[0]


def instantaneous_errors_batch(pose: np.ndarray, slots: np.ndarray) -> np.ndarray:
    """(R, T, N) :func:`.formation.instantaneous_errors` of each run (no mask), the
    same bits (:func:`.kernels.frame_errors`)."""
    from .kernels import frame_errors  # numba, imported when a batch is measured

    phi, c = _team_frames(pose)
    n = pose.shape[-2]
    return frame_errors(pose, phi[..., None], c[..., None, :], np.zeros(n, dtype=np.int64),
                        np.asarray(slots, dtype=float))


def _roughness(jerk2: np.ndarray, steps1: int, which: np.ndarray,
               robots: np.ndarray) -> list[float]:
    """:func:`.motion.roughness` of each run over ``robots`` (some of ``which``), from
    the squared jerk (R, K, T-2) of the robots ``which`` (:func:`.kernels.motion_sums`)."""
    if steps1 < 4 or robots.size == 0:
        return [0.0] * jerk2.shape[0]
    if robots.size == which.size:
        block = jerk2
    else:
        block = jerk2[:, np.searchsorted(which, robots)]
    out: list[float] = np.sqrt(block.reshape(block.shape[0], -1).mean(axis=-1)).tolist()
    return out


def _lost(
    sees: np.ndarray, fol: np.ndarray, dt: float, after: float
) -> tuple[list[float | None], np.ndarray]:
    """:func:`.motion.formation_lost` and :func:`.comparison.formation_lost_time` of
    each run, from one count of the blind runs."""
    runs = sees.shape[0]
    if not fol.any() or sees.shape[1] <= 1:
        return [None] * runs, np.zeros(runs)
    from .kernels import blind_over

    # (blind_runs(sees, fol) > after / dt + 1e-9).any(axis=-1), counted tick by tick
    over = blind_over(sees, np.flatnonzero(fol), after / dt + 1e-9)  # (R, T)
    hit: list[bool] = np.asarray(over.any(axis=-1)).tolist()
    first: list[int] = np.argmax(over, axis=-1).tolist()
    lost: np.ndarray = over.sum(axis=-1) * dt
    return [float((k + 1) * dt) if h else None for k, h in zip(first, hit, strict=True)], lost


def runs_metrics(
    pose: np.ndarray, slots: np.ndarray, *, dt: float, fol: np.ndarray, leader: int,
    sees: np.ndarray, coll_r: np.ndarray, coll_o: np.ndarray, lost_after: float,
    wheels: np.ndarray | None, radii: np.ndarray | None, first_leader: np.ndarray | None,
    ids: list[int], thr: float | None, frame: np.ndarray | None = None,
) -> list[dict[str, Any]]:
    """The mappings of :func:`robosquad.metrics.compute_metrics` for R runs of one team
    in which every robot is in the formation throughout (``pose`` (R, T+1, N, 3), the
    other per-run arrays likewise with the runs in front; ``frame`` (R, T+1, N) the
    headings of the frames groups steer by, at their leaders' columns, or None)."""
    runs, n = pose.shape[0], pose.shape[-2]
    from .kernels import (
        error_stats,
        frame_errors,
        leader_error_means,
        motion_sums,
        two_frame_errors,
        two_frame_stats,
    )

    slots = np.asarray(slots, dtype=float)
    phi, c, team = _team_frames_and_steps(pose)
    fol_idx = np.flatnonzero(fol)
    labels = np.zeros(n, dtype=np.intp) if first_leader is None else group_labels(first_leader)
    along: list[dict[str, Any] | None] = [None] * runs
    if frame is not None:  # each run's numbers along the motion first, then in its frames
        along = _along_motion(pose, slots, labels, phi, c, team, leader_frames(frame, labels))
        if len(np.unique(labels)) == 1:  # the team is the group: its frame too
            phi = steered(phi, frame[..., int(labels[0])])
    g_phi, g_centre, group, rel = group_frames(pose, slots, labels, team, frame)
    if (g_phi.shape[-1] == 1 and np.array_equal(rel, slots)  # the small test first
            and np.array_equal(g_phi[..., 0], phi) and np.array_equal(g_centre[..., 0, :], c)):
        # one group in the team's own frame, to the bit: the same errors
        e = eg = frame_errors(pose, phi[..., None], c[..., None, :], np.zeros(n, dtype=np.int64),
                              slots)
    elif pose.shape[1] > 1 and 2 <= n <= 128:  # both frames in one pass, the team's reduced
        eg, stats = two_frame_stats(pose, phi, c, slots, g_phi, g_centre, group, rel)
        e = None
    else:  # the team's frame and the groups' in one pass
        e, eg = two_frame_errors(pose, phi, c, slots, g_phi, g_centre, group, rel)
    gs = group_summary(eg, labels)
    if thr is None:
        thr = SETTLE_FRACTION * formation_spacing(slots)
    has = pose.shape[1] > 1 and n > 0
    zeros = np.zeros(runs)
    group_settle = settling_time(np.swapaxes(gs["per_step"], -1, -2), dt, thr)  # (R, G)
    if n >= 2:  # numpy sums a lone robot's steps pairwise, not one by one
        lengths, effort, jerk2 = motion_sums(pose, wheels, dt, fol_idx)  # (R, N), ...
    else:
        lengths = path_lengths(pose)
        effort = None if wheels is None else control_efforts(wheels)
        jerk2 = motion_sums(pose, None, dt, fol_idx)[2]
    if e is None:  # reduced in the frames' pass
        ave, peak, per_robot, team_step = stats
    elif has and 2 <= n <= 128:  # numpy sums a lone robot's steps pairwise (T inner)
        ave, peak, per_robot, team_step = error_stats(e)
    else:
        ave = _run_mean(e) if has else zeros
        peak = e.max(axis=(-2, -1)) if has else zeros
        per_robot = e.mean(axis=-2) if has else np.zeros((runs, n))
        team_step = e.mean(axis=-1) if has else np.zeros(e.shape[:2])
    any_f = bool(fol.any())
    # each run's block robot by robot, as numpy lays out one run's lead[:, followers]
    lead_ave, lag_ave = (leader_error_means(pose, slots, leader, fol_idx) if has and any_f
                         else (zeros, zeros))
    if frame is not None:  # the first leader's group in its own frame: its followers' slots
        lead_ave, lag_ave = _leader_in_frame(pose, slots, leader, fol, frame[..., leader],
                                             lead_ave, lag_ave, along)
    # the motion measures by set of followers: a lone group's are the team's
    motion: dict[bytes, tuple[list[float], list[float | None], np.ndarray]] = {}

    def of_followers(which: np.ndarray) -> tuple[list[float], list[float | None], np.ndarray]:
        key = which.tobytes()
        if key not in motion:
            motion[key] = (_roughness(jerk2, pose.shape[1], fol_idx, np.flatnonzero(which)),
                           *_lost(sees, which, dt, lost_after))
        return motion[key]

    rough, lost, lost_t = of_followers(fol)
    settle = settling_time(team_step, dt, thr)
    gap = None if radii is None else min_surface_distance(pose, radii)
    path = lengths.mean(axis=-1) if n else zeros
    effort_mean = None if effort is None else (effort.mean(axis=-1) if n else zeros)
    cr = coll_r.sum(axis=-1).tolist()
    co = coll_o.sum(axis=-1).tolist()
    groups = []
    for g, k in enumerate(gs["leaders"]):
        in_group = gs["group"] == g
        members = np.flatnonzero(in_group)
        groups.append((
            ids[int(k)], [ids[int(i)] for i in members], members,
            *of_followers(fol & in_group),
        ))
    thr_out = _num(thr) if math.isfinite(thr) else None
    lengths_l = _rows(lengths)
    effort_l = None if effort is None else _rows(effort)
    group_rows = [_rows(gs["per_robot"][:, members]) for _, _, members, *_ in groups]
    # each array as Python numbers once (NaN: None where the mapping says so), then
    # taken run by run: float(a[r]) on a numpy array costs a scalar object per number
    ave_l, peak_l, per_robot_l = ave.tolist(), peak.tolist(), per_robot.tolist()
    lead_l, lag_l, lost_t_l = lead_ave.tolist(), lag_ave.tolist(), lost_t.tolist()
    overall_l, path_l = gs["overall"].tolist(), path.tolist()
    g_ave_l, g_max_l, g_settle_l = _rows(gs["average"]), _rows(gs["max"]), _rows(group_settle)
    settle_l = _nums(settle)
    gap_l = None if gap is None else _nums(gap)
    effort_mean_l = None if effort_mean is None else effort_mean.tolist()
    groups_l = [(lid, rids, g_rough, g_lost, g_lost_t.tolist())
                for lid, rids, _, g_rough, g_lost, g_lost_t in groups]
    out = []
    for r in range(runs):
        out.append({
            "average_formation_error": float(ave_l[r]),
            "max_formation_error": float(peak_l[r]),
            "per_robot_formation_error": per_robot_l[r],
            "leader_referenced_error": float(lead_l[r]),
            "slot_lag": float(lag_l[r]),
            "roughness": rough[r],
            "collisions": {"robot_robot": int(cr[r]), "robot_obstacle": int(co[r]),
                           "total": int(cr[r] + co[r])},
            "formation_lost": lost[r],
            "formation_lost_time": float(lost_t_l[r]),
            "group_formation_error": float(overall_l[r]),
            "groups": [
                {
                    "leader": lid,
                    "robots": rids,
                    "average_formation_error": g_ave_l[r][g],
                    "max_formation_error": g_max_l[r][g],
                    "per_robot_formation_error": group_rows[g][r],
                    "settling_time": g_settle_l[r][g],
                    "roughness": g_rough[r],
                    "formation_lost": g_lost[r],
                    "formation_lost_time": float(g_lost_t[r]),
                }
                for g, (lid, rids, g_rough, g_lost, g_lost_t) in enumerate(groups_l)
            ],
            "settling_threshold": thr_out,
            "settling_time": settle_l[r],
            "min_surface_distance": None if gap_l is None else gap_l[r],
            "path_length": float(path_l[r]),
            "per_robot_path_length": lengths_l[r],
            "control_effort": None if effort_mean_l is None else float(effort_mean_l[r]),
            "per_robot_control_effort": None if effort_l is None else effort_l[r],
        })
        if along[r] is not None:
            out[r]["along_motion"] = along[r]
    return out


def _leader_in_frame(pose: np.ndarray, slots: np.ndarray, leader: int, fol: np.ndarray,
                     heading: np.ndarray, lead_ave: np.ndarray, lag_ave: np.ndarray,
                     along: list[dict[str, Any] | None]) -> tuple[np.ndarray, np.ndarray]:
    """``lead_ave`` and ``lag_ave`` (R,) (the slots turned by the leader's heading) with
    the runs whose first leader's group steers by its own frame, ``heading`` (R, T+1),
    measured in it, run by run with the per-run functions (the same bits); the former
    values go to those runs' ``along``."""
    from .formation import leader_referenced_errors
    from .lag import slot_lags

    lead_ave, lag_ave = np.array(lead_ave, dtype=float), np.array(lag_ave, dtype=float)
    some = pose.shape[1] > 1 and pose.shape[2] > 0 and bool(fol.any())
    for r in range(pose.shape[0]):
        row = along[r]
        if row is not None:
            row["leader_referenced_error"] = float(lead_ave[r])
            row["slot_lag"] = float(lag_ave[r])
        if np.isnan(heading[r]).all():
            continue
        if some:
            lead_ave[r] = leader_referenced_errors(pose[r], slots, leader, heading[r])[
                :, fol].mean()
            lag_ave[r] = slot_lags(pose[r], slots, leader, heading[r])[:, fol].mean()
    return lead_ave, lag_ave


def _along_motion(pose: np.ndarray, slots: np.ndarray, labels: np.ndarray, phi: np.ndarray,
                  c: np.ndarray, team: tuple[np.ndarray, np.ndarray, np.ndarray],
                  frames: np.ndarray | None) -> list[dict[str, Any] | None]:
    """Each run's ``along_motion`` (:func:`robosquad.metrics.compute_metrics`): the
    team's and groups' errors with every frame along the motion (``phi``, ``c``: the
    team's frame of :func:`_team_frames_and_steps`), for the runs in which some group
    leader has a heading in ``frames`` (R, T+1, G); None for the others."""
    from .kernels import frame_errors

    runs, n = pose.shape[0], pose.shape[-2]
    if frames is None:
        return [None] * runs
    has = ~np.isnan(frames).all(axis=(-2, -1))  # (R,)
    e = frame_errors(pose, phi[..., None], c[..., None, :], np.zeros(n, dtype=np.int64), slots)
    g_phi, g_centre, group, rel = group_frames(pose, slots, labels, team)
    overall = group_summary(frame_errors(pose, g_phi, g_centre, group, rel), labels)["overall"]
    some = e.shape[1] > 0 and n > 0
    ave = _run_mean(e).tolist() if some else [0.0] * runs
    top = e.max(axis=(-2, -1)).tolist() if some else [0.0] * runs
    out: list[dict[str, Any] | None] = []
    for r in range(runs):
        out.append({"average_formation_error": float(ave[r]), "max_formation_error":
                    float(top[r]), "group_formation_error": float(overall[r])}
                   if has[r] else None)
    return out
