"""Compiled passes of the metrics over (runs, steps, robots), for batches of runs.

Each kernel is the elementwise part of a numpy expression of :mod:`.formation`,
:mod:`.groups`, :mod:`.lag`, :mod:`.motion` or :mod:`.comparison`, written as one loop:
the same operations in the same order on the same values (no fast-math, so no
contraction into fused multiply-adds and no reassociation), with ``math.cos`` and
``math.sin``, the C library's functions, whose bits numpy's float64 ``cos`` and ``sin``
give here as well (numpy 2.4, glibc 2.36), and the lengths as ``sqrt(dx * dx + dy *
dy)`` (:mod:`.length`), correctly rounded operations in both (the tests hold the batch
to the per-run numpy path bit for bit; the clearance search alone keeps the C
library's ``hypot`` for the gaps it reports, its first looks using the square root).
So a kernel gives the bits of the numpy expression it replaces, without the
temporaries of (runs, steps, robots) values that expression allocates and walks again
for each operation. A reduction is either
numpy's, on the arrays these kernels write, or a loop that adds in numpy's order: along
a middle axis one step after the other, along a row of at most 128 values by numpy's
eight running sums (longer rows stay numpy's: the halving numpy does above that,
written as a recursive kernel, crashed when numba loaded it back from its cache).

The directions of motion are still computed in numpy (``np.arctan2``: its float64 loop
is not the C library's ``atan2`` bit for bit here); the kernels take their angles.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

from .. import compiling

F = TypeVar("F", bound=Callable[..., Any])
Arr = np.ndarray  # the compiled kernels' arrays (numba checks their types)


def jit(fn: F) -> F:
    """``numba.njit(cache=True, nogil=True)``: compiled once, then loaded from the cache
    (once between processes that share it: :func:`robosquad.compiling.njit`)."""
    return compiling.njit(nogil=True)(fn)


@jit
def _length(dx: float, dy: float) -> float:
    """sqrt(dx^2 + dy^2), :func:`.length.length` (the same bits; within a few ulp of
    ``hypot``, and inf where the squares overflow)."""
    return math.sqrt(dx * dx + dy * dy)


#: runs taken together step by step where a record lies step by step in memory: the
#: positions of a block's runs at one step are neighbours, and each run's rows of
#: the (runs, steps, ...) outputs are written in order, a few streams at a time
_RUNS_BLOCK = 64


@jit
def _block(steps_outer: bool) -> int:
    """The runs of a block of the loops over (run, step) pairs: ``_RUNS_BLOCK`` when
    ``steps_outer`` (a record that lies step by step in memory), else one (a run's steps
    one after the other). Each kernel's values do not depend on the order of the pairs;
    its sums over the steps take them in step order either way."""
    return _RUNS_BLOCK if steps_outer else 1


@jit
def _frame_errors(pose: Arr, phi: Arr, centre: Arr, group: Arr, rel: Arr, steps_outer: bool,
                  out: Arr) -> None:
    """``out[r, t, i]`` = the distance of robot i at step t + 1 from its slot ``rel[i]``
    in the frame of its group ``group[i]``: origin ``centre[r, t, g]``, turned by
    ``phi[r, t, g]``; (run, step) pairs taken by blocks of runs, step by step, when
    ``steps_outer`` (a record that lies step by step in memory), else run by run
    (:func:`_block`)."""
    runs, steps, n = out.shape
    groups = phi.shape[2]
    cs = np.empty(groups)
    sn = np.empty(groups)
    block = _block(steps_outer)
    for r0 in range(0, runs, block):  # nested loops, not one over k with a division per pair
        for t in range(steps):
            for r in range(r0, min(runs, r0 + block)):
                for g in range(groups):
                    cs[g] = math.cos(phi[r, t, g])
                    sn[g] = math.sin(phi[r, t, g])
                for i in range(n):
                    g = group[i]
                    wx = centre[r, t, g, 0] + cs[g] * rel[i, 0] - sn[g] * rel[i, 1]
                    wy = centre[r, t, g, 1] + sn[g] * rel[i, 0] + cs[g] * rel[i, 1]
                    out[r, t, i] = _length(pose[r, t + 1, i, 0] - wx, pose[r, t + 1, i, 1] - wy)


def _steps_outer(a: np.ndarray) -> bool:
    """Whether ``a`` (R, T+1, ...) lies step by step in memory (the engine's record,
    its runs moved in front): its loops then walk a block of runs step by step."""
    return bool(a.shape[0] > 1 and a.strides[0] < a.strides[1])


def frame_errors(pose: np.ndarray, phi: np.ndarray, centre: np.ndarray, group: np.ndarray,
                 rel: np.ndarray) -> np.ndarray:
    """(R, T, N) distance of each robot from its slot in its group's frame at steps
    1..T: ``pose`` (R, T+1, N, 3), ``phi`` (R, T, G) each group's direction,
    ``centre`` (R, T, G, 2) its origin, ``group`` (N,) robot -> group, ``rel`` (N, 2)
    the slots about the group's slot centroid. The bits of
    ``length(x - (cx + cos(phi) rel_x - sin(phi) rel_y), y - (cy + sin(phi) rel_x +
    cos(phi) rel_y))`` in numpy (:func:`.length.length`)."""
    runs, steps, n = pose.shape[0], pose.shape[1] - 1, pose.shape[2]
    out = np.empty((runs, steps, n))
    if out.size:
        _frame_errors(pose, np.ascontiguousarray(phi, dtype=float),
                      np.ascontiguousarray(centre, dtype=float),
                      np.ascontiguousarray(group, dtype=np.int64),
                      np.ascontiguousarray(rel, dtype=float), _steps_outer(pose), out)
    return out


@jit
def _same_bits(a: float, b: float) -> bool:
    """Whether ``a`` and ``b`` are the same float, bit for bit (not NaN)."""
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


@jit
def _two_frame_row(pose: Arr, r: int, t: int, phi: Arr, centre: Arr, slots: Arr, g_phi: Arr,
                   g_centre: Arr, group: Arr, rel: Arr, cs: Arr, sn: Arr, dst: Arr, d0: int,
                   g_out: Arr) -> None:
    """Run r's step t + 1 of :func:`_two_frame_errors`: the team's errors into ``dst[d0 +
    i]``, the groups' into ``g_out[r, t, i]`` (``cs``, ``sn``: scratch of one entry a
    group). A group's cosine and sine are those of the team's direction where the two
    directions are the same float (the same bits)."""
    a = phi[r, t]
    c0 = math.cos(a)
    s0 = math.sin(a)
    for g in range(g_phi.shape[2]):
        b = g_phi[r, t, g]
        if _same_bits(a, b):
            cs[g] = c0
            sn[g] = s0
        else:
            cs[g] = math.cos(b)
            sn[g] = math.sin(b)
    cx = centre[r, t, 0]
    cy = centre[r, t, 1]
    for i in range(pose.shape[2]):
        px = pose[r, t + 1, i, 0]
        py = pose[r, t + 1, i, 1]
        wx = cx + c0 * slots[i, 0] - s0 * slots[i, 1]
        wy = cy + s0 * slots[i, 0] + c0 * slots[i, 1]
        dst[d0 + i] = _length(px - wx, py - wy)
        g = group[i]
        wx = g_centre[r, t, g, 0] + cs[g] * rel[i, 0] - sn[g] * rel[i, 1]
        wy = g_centre[r, t, g, 1] + sn[g] * rel[i, 0] + cs[g] * rel[i, 1]
        g_out[r, t, i] = _length(px - wx, py - wy)


@jit
def _two_frame_errors(pose: Arr, phi: Arr, centre: Arr, slots: Arr, g_phi: Arr, g_centre: Arr,
                      group: Arr, rel: Arr, steps_outer: bool, out: Arr, g_out: Arr) -> None:
    """:func:`_frame_errors` of the team's frame (``phi`` (R, T), ``centre`` (R, T, 2),
    the slots ``slots``) into ``out`` and of the groups' frames into ``g_out``, in one
    pass: each robot's position read once."""
    runs, steps, n = out.shape
    cs = np.empty(g_phi.shape[2])
    sn = np.empty(g_phi.shape[2])
    flat = out.reshape(runs * steps * n)
    block = _block(steps_outer)
    for r0 in range(0, runs, block):
        for t in range(steps):
            for r in range(r0, min(runs, r0 + block)):
                _two_frame_row(pose, r, t, phi, centre, slots, g_phi, g_centre, group, rel, cs,
                               sn, flat, (r * steps + t) * n, g_out)


def two_frame_errors(pose: np.ndarray, phi: np.ndarray, centre: np.ndarray, slots: np.ndarray,
                     g_phi: np.ndarray, g_centre: np.ndarray, group: np.ndarray,
                     rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``frame_errors(pose, phi[..., None], centre[..., None, :], zeros, slots)`` (the
    team's frame) and ``frame_errors(pose, g_phi, g_centre, group, rel)`` (the groups'),
    the same bits, in one pass."""
    runs, steps, n = pose.shape[0], pose.shape[1] - 1, pose.shape[2]
    out, g_out = np.empty((runs, steps, n)), np.empty((runs, steps, n))
    if out.size:
        # the centres as they come (views of measurements 1..T): read in place, not copied
        _two_frame_errors(pose, np.ascontiguousarray(phi, dtype=float),
                          np.asarray(centre, dtype=float),
                          np.ascontiguousarray(slots, dtype=float),
                          np.ascontiguousarray(g_phi, dtype=float),
                          np.asarray(g_centre, dtype=float),
                          np.ascontiguousarray(group, dtype=np.int64),
                          np.ascontiguousarray(rel, dtype=float), _steps_outer(pose), out, g_out)
    return out, g_out


@jit
def _run_stats(row: Arr, base: int, r: int, steps: int, n: int, peak: Arr, per_robot: Arr,
               per_step: Arr) -> None:
    """Run r's largest error, mean per robot and mean per step (:func:`error_stats`) from
    its (steps, robots) errors laid out step by step in ``row`` from ``base`` (a NaN
    anywhere makes the largest NaN, as numpy's ``max`` does)."""
    top = -math.inf
    nan = False
    for i in range(n):
        per_robot[r, i] = 0.0
    for t in range(steps):
        per_step[r, t] = _pairwise(row, base + t * n, n) / n
        for i in range(n):
            v = row[base + t * n + i]
            per_robot[r, i] += v
            if v > top:
                top = v
            elif v != v:
                nan = True
    peak[r] = math.nan if nan else top
    for i in range(n):
        per_robot[r, i] /= steps


@jit
def _two_frame_stats(pose: Arr, phi: Arr, centre: Arr, slots: Arr, g_phi: Arr, g_centre: Arr,
                     group: Arr, rel: Arr, steps_outer: bool, g_out: Arr, ave: Arr, peak: Arr,
                     per_robot: Arr, per_step: Arr) -> None:
    """:func:`_two_frame_errors`, the team's errors of a block of runs held in a scratch
    array and reduced run by run as :func:`error_stats` reduces them (its ``ave``,
    ``peak``, ``per_robot``, ``per_step``), rather than written out (R, T, N)."""
    runs, steps, n = g_out.shape
    cs = np.empty(g_phi.shape[2])
    sn = np.empty(g_phi.shape[2])
    block = min(_block(steps_outer), runs)
    m = steps * n
    buf = np.empty(block * m)  # each run's (steps, robots) errors step by step
    for r0 in range(0, runs, block):
        r1 = min(runs, r0 + block)
        for t in range(steps):
            for r in range(r0, r1):
                _two_frame_row(pose, r, t, phi, centre, slots, g_phi, g_centre, group, rel, cs,
                               sn, buf, (r - r0) * m + t * n, g_out)
        for r in range(r0, r1):  # _error_stats of each run, on its row of buf
            base = (r - r0) * m
            ave[r] = _pairwise_sum(buf, base, m) / m
            _run_stats(buf, base, r, steps, n, peak, per_robot, per_step)


def two_frame_stats(pose: np.ndarray, phi: np.ndarray, centre: np.ndarray, slots: np.ndarray,
                    g_phi: np.ndarray, g_centre: np.ndarray, group: np.ndarray,
                    rel: np.ndarray) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray,
                                                                np.ndarray, np.ndarray]]:
    """The groups' errors of :func:`two_frame_errors` and, of the team's, what
    :func:`error_stats` gives (T >= 1, 2 <= N <= 128), the same bits, in one pass:
    the team's (R, T, N) errors are never written out, a block of runs at a time held
    instead."""
    runs, steps, n = pose.shape[0], pose.shape[1] - 1, pose.shape[2]
    if steps < 1 or not 2 <= n <= 128:
        raise ValueError("two_frame_stats: at least one step and 2 to 128 robots")
    g_out = np.empty((runs, steps, n))
    ave, peak = np.empty(runs), np.empty(runs)
    per_robot, per_step = np.empty((runs, n)), np.empty((runs, steps))
    if runs:
        _two_frame_stats(pose, np.ascontiguousarray(phi, dtype=float),
                         np.asarray(centre, dtype=float), np.ascontiguousarray(slots, dtype=float),
                         np.ascontiguousarray(g_phi, dtype=float),
                         np.asarray(g_centre, dtype=float),
                         np.ascontiguousarray(group, dtype=np.int64),
                         np.ascontiguousarray(rel, dtype=float), _steps_outer(pose), g_out, ave,
                         peak, per_robot, per_step)
    return g_out, (ave, peak, per_robot, per_step)


@jit
def _leader_means(pose: Arr, leader: int, rel: Arr, which: Arr, steps_outer: bool,
                  lead_ave: Arr, lag_ave: Arr) -> None:
    runs, steps, robots = pose.shape[0], pose.shape[1] - 1, which.shape[0]
    block = min(_block(steps_outer), runs)
    m = robots * steps
    # one block of runs' (robots, steps) rows at a time, each run's row robot by robot
    lead = np.empty(block * m)
    lag = np.empty(block * m)
    for r0 in range(0, runs, block):
        r1 = min(runs, r0 + block)
        for t in range(steps):
            for r in range(r0, r1):
                lx = pose[r, t + 1, leader, 0]
                ly = pose[r, t + 1, leader, 1]
                lt = pose[r, t + 1, leader, 2]
                cs = math.cos(lt)
                sn = math.sin(lt)
                row = (r - r0) * m + t
                for k in range(robots):
                    i = which[k]
                    px = pose[r, t + 1, i, 0]
                    py = pose[r, t + 1, i, 1]
                    wx = lx + cs * rel[i, 0] - sn * rel[i, 1]
                    wy = ly + sn * rel[i, 0] + cs * rel[i, 1]
                    lead[row + k * steps] = _length(px - wx, py - wy)
                    lag[row + k * steps] = (wx - px) * cs + (wy - py) * sn
        for r in range(r0, r1):
            lead_ave[r] = _pairwise_sum(lead, (r - r0) * m, m) / m
            lag_ave[r] = _pairwise_sum(lag, (r - r0) * m, m) / m


def leader_error_means(pose: np.ndarray, slots: np.ndarray, leader: int,
                       which: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R,) twice: each run's mean of :func:`.formation.leader_referenced_errors` and of
    :func:`.lag.slot_lags` over the robots ``which`` (K,) and steps 1..T of ``pose``
    (R, T+1, N, 3), K and T >= 1: the bits of ``errors[:, which].mean()`` of each run
    alone, numpy's pairwise sum of its (K, T) block robot by robot
    (:func:`_pairwise_sum`), with a block of runs' values held at a time rather than
    (R, K, T) arrays."""
    runs, steps = pose.shape[0], pose.shape[1] - 1
    idx = np.ascontiguousarray(which, dtype=np.int64)
    if idx.size == 0 or steps < 1:
        raise ValueError("leader_error_means: no follower or no step")
    lead, lag = np.empty(runs), np.empty(runs)
    if runs:
        s = np.asarray(slots, dtype=float)
        _leader_means(pose, int(leader), np.ascontiguousarray(s - s[leader]), idx,
                      _steps_outer(pose), lead, lag)
    return lead, lag


@jit
def _motion(pose: Arr, wheels: Arr, jerk_scale: float, which: Arr, steps_outer: bool,
            lengths: Arr, effort: Arr, jerk2: Arr) -> None:
    runs, steps1, n = pose.shape[0], pose.shape[1], pose.shape[2]
    lengths[:] = 0.0
    with_effort = effort.shape[0] > 0
    if with_effort:
        effort[:] = 0.0
    jerks = jerk2.shape[2]
    block = _block(steps_outer)
    for r0 in range(0, runs, block):  # each sum over the steps in step order
        for t in range(steps1 - 1):
            for r in range(r0, min(runs, r0 + block)):
                for i in range(n):
                    lengths[r, i] += _length(pose[r, t + 1, i, 0] - pose[r, t, i, 0],
                                             pose[r, t + 1, i, 1] - pose[r, t, i, 1])
                if with_effort:
                    for i in range(n):
                        effort[r, i] += (abs(wheels[r, t + 1, i, 0] - wheels[r, t, i, 0])
                                         + abs(wheels[r, t + 1, i, 1] - wheels[r, t, i, 1]))
                if t < jerks:
                    for k in range(jerk2.shape[1]):
                        i = which[k]
                        # np.diff(n=3): three first differences, each of the one before
                        jx = ((pose[r, t + 3, i, 0] - pose[r, t + 2, i, 0])
                              - (pose[r, t + 2, i, 0] - pose[r, t + 1, i, 0])) - (
                            (pose[r, t + 2, i, 0] - pose[r, t + 1, i, 0])
                            - (pose[r, t + 1, i, 0] - pose[r, t, i, 0]))
                        jy = ((pose[r, t + 3, i, 1] - pose[r, t + 2, i, 1])
                              - (pose[r, t + 2, i, 1] - pose[r, t + 1, i, 1])) - (
                            (pose[r, t + 2, i, 1] - pose[r, t + 1, i, 1])
                            - (pose[r, t + 1, i, 1] - pose[r, t, i, 1]))
                        jx = jx / jerk_scale
                        jy = jy / jerk_scale
                        jerk2[r, k, t] = jx * jx + jy * jy


def motion_sums(pose: np.ndarray, wheels: np.ndarray | None, dt: float,
                which: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """Each run's (R, N) :func:`.comparison.path_lengths` and (R, N)
    :func:`.comparison.control_efforts` (None without ``wheels``), summed step by step
    as numpy sums them along a middle axis (N >= 2), and (R, K, T-2) the squared jerk
    of :func:`.motion.roughness` of the robots ``which`` (K,), each run's block robot by
    robot (T+1 >= 4): one pass over the record instead of the differences of each."""
    runs, steps1, n = pose.shape[0], pose.shape[1], pose.shape[2]
    idx = np.ascontiguousarray(which, dtype=np.int64)
    lengths = np.empty((runs, n))
    effort = np.empty((runs, n)) if wheels is not None else np.empty((0, 0))
    jerk2 = np.empty((runs, idx.size, max(steps1 - 3, 0)))
    _motion(pose, np.empty((0, 0, 0, 2)) if wheels is None else wheels,
            float(dt ** 3), idx, _steps_outer(pose), lengths, effort, jerk2)
    return lengths, (effort if wheels is not None else None), jerk2


#: what the filters below leave for rounding: an absolute part (that of the numpy
#: search) and a relative part that covers ``_length`` against ``hypot``
_SLACK, _SLACK_REL = 1e-9, 1e-14


@jit
def _min_gap(xy: Arr, reach_i: Arr, reach_j: Arr, ii: Arr, jj: Arr, block: int, best: Arr) -> bool:
    """The smallest ``hypot(xy_i - xy_j) - (r_i + r_j)`` over the pairs and steps of
    each run, searched block by block as :func:`.comparison.min_surface_distance`
    describes; ``best`` (B,) holds each run's gap at step 0 on entry. The bounds and a
    first look at each gap use ``_length``; ``hypot`` is called only where that look
    comes within the slack of the best gap, so the minimum is that of the hypot gaps.
    False (``best`` left unfinished) at the first position that is not finite."""
    runs, steps, n = xy.shape[0], xy.shape[1], xy.shape[2]
    pairs = ii.shape[0]
    away = np.empty(n)
    for b in range(runs):
        for t0 in range(0, steps, block):
            t1 = min(steps, t0 + block)
            for k in range(n):
                far = 0.0
                x0, y0 = xy[b, t0, k, 0], xy[b, t0, k, 1]
                if not (math.isfinite(x0) and math.isfinite(y0)):
                    return False
                for t in range(t0 + 1, t1):
                    if not (math.isfinite(xy[b, t, k, 0]) and math.isfinite(xy[b, t, k, 1])):
                        return False
                    d = _length(xy[b, t, k, 0] - x0, xy[b, t, k, 1] - y0)
                    if not d <= far:  # inf (overflow) or NaN never pass as small
                        far = d if d == d else math.inf
                away[k] = far
            for p in range(pairs):
                i, j = ii[p], jj[p]
                reach = reach_i[p] + reach_j[p]
                dist = _length(xy[b, t0, i, 0] - xy[b, t0, j, 0],
                               xy[b, t0, i, 1] - xy[b, t0, j, 1])
                span = dist + reach + away[i] + away[j]
                bound = dist - reach - away[i] - away[j]
                if not bound < best[b] + _SLACK + _SLACK_REL * span and math.isfinite(span):
                    continue
                for t in range(t0, t1):
                    dx = xy[b, t, i, 0] - xy[b, t, j, 0]
                    dy = xy[b, t, i, 1] - xy[b, t, j, 1]
                    near = _length(dx, dy)
                    if near - reach < best[b] + _SLACK + _SLACK_REL * (near + reach) or not (
                            near < math.inf):
                        gap = math.hypot(dx, dy) - reach
                        if gap < best[b]:
                            best[b] = gap
    return True


def min_gaps(xy: np.ndarray, radii: np.ndarray, block: int) -> np.ndarray | None:
    """(B,) the smallest surface gap of each run of ``xy`` (B, T+1, N, 2), N >= 2 and
    T + 1 >= 1: the minimum of the same differences that numpy forms (a minimum does
    not depend on the order it is taken in); None when a position or radius is not
    finite (numpy's search, with its handling of NaN, is then the one to use)."""
    r = np.asarray(radii, dtype=float).reshape(-1)
    if not np.isfinite(r).all():
        return None
    n = xy.shape[2]
    i, j = np.triu_indices(n, 1)
    first = xy[:, 0]
    d0 = first[:, i] - first[:, j]
    best = np.ascontiguousarray(
        (np.hypot(d0[..., 0], d0[..., 1]) - (r[i] + r[j])).min(axis=-1))
    if not _min_gap(xy, r[i], r[j], i.astype(np.int64), j.astype(np.int64), int(block), best):
        return None
    return best


@jit
def _centroids(pose: Arr, out: Arr) -> None:
    runs, steps1, n = pose.shape[0], pose.shape[1], pose.shape[2]
    for t in range(steps1):  # steps outside: the record lies step by step in memory
        for r in range(runs):
            sx = 0.0
            sy = 0.0
            for i in range(n):
                sx += pose[r, t, i, 0]
                sy += pose[r, t, i, 1]
            out[r, t, 0] = sx / n
            out[r, t, 1] = sy / n


def centroids(pose: np.ndarray) -> np.ndarray:
    """(R, T+1, 2) ``pose[..., :2].mean(axis=-2)`` of ``pose`` (R, T+1, N, 3), N >= 1:
    numpy sums a middle axis one robot after the other, as this loop does."""
    out = np.empty((pose.shape[0], pose.shape[1], 2))
    _centroids(pose, out)
    return out


@jit
def _pairwise(a: Arr, lo: int, n: int) -> float:
    """numpy's sum of ``a[lo : lo + n]`` (contiguous, n <= 128): below 8 values one
    after the other, else eight running sums (numpy halves longer runs; not here, see
    the module docstring)."""
    if n < 8:
        res = -0.0
        for i in range(n):
            res += a[lo + i]
        return res
    if n <= 128:
        r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
        r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
        m = n - n % 8
        for i in range(lo + 8, lo + m, 8):
            r0 += a[i]
            r1 += a[i + 1]
            r2 += a[i + 2]
            r3 += a[i + 3]
            r4 += a[i + 4]
            r5 += a[i + 5]
            r6 += a[i + 6]
            r7 += a[i + 7]
        total: float = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        for i in range(lo + m, lo + n):
            total += a[i]
        return total
    return math.nan  # not for n > 128


@jit
def _half(n: int) -> int:
    """Where numpy's pairwise sum splits a run of ``n`` > 128 values: half, down to a
    multiple of eight."""
    h = n // 2
    return h - h % 8


@jit
def _pairwise_sum(a: Arr, lo: int, n: int) -> float:
    """numpy's sum of ``a[lo : lo + n]`` (contiguous), any n: :func:`_pairwise` up to 128
    values, above that the sum of the two halves numpy splits the run into
    (:func:`_half`), each summed the same way; the recursion walked with a stack of its
    own (a recursive kernel crashed when numba loaded it back from its cache)."""
    if n <= 128:
        return _pairwise(a, lo, n)
    los = np.empty(64, dtype=np.int64)  # 2**64 values before the stack is full
    ns = np.empty(64, dtype=np.int64)
    state = np.zeros(64, dtype=np.int64)  # 0 new, 1 left half pending, 2 right half pending
    left = np.empty(64)
    sp = 0
    los[0] = lo
    ns[0] = n
    while True:
        if ns[sp] > 128:  # split: the left half first
            h = _half(ns[sp])
            state[sp] = 1
            los[sp + 1] = los[sp]
            ns[sp + 1] = h
            state[sp + 1] = 0
            sp += 1
            continue
        v = _pairwise(a, los[sp], ns[sp])
        while True:  # hand v up to the frames it completes
            sp -= 1
            if sp < 0:
                return v
            if state[sp] == 1:  # its left half: now the right one
                left[sp] = v
                state[sp] = 2
                h = _half(ns[sp])
                los[sp + 1] = los[sp] + h
                ns[sp + 1] = ns[sp] - h
                state[sp + 1] = 0
                sp += 1
                break
            v = left[sp] + v


@jit
def _error_stats(e: Arr, peak: Arr, per_robot: Arr, per_step: Arr) -> None:
    runs, steps, n = e.shape
    for r in range(runs):
        _run_stats(e[r].ravel(), 0, r, steps, n, peak, per_robot, per_step)


def error_stats(e: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Of errors ``e`` (R, T, N) (T >= 1, 2 <= N <= 128): each run's mean over its block,
    its maximum, (R, N) the time mean of each robot (numpy sums a middle axis step
    after step) and (R, T) the mean over the robots at each step (numpy's pairwise sum
    of each row): the bits of ``e.reshape(R, -1).mean(-1)``, ``e.max((-2, -1))``,
    ``e.mean(-2)`` and ``e.mean(-1)``, the last three in one pass."""
    runs, steps, n = e.shape
    e = np.ascontiguousarray(e, dtype=float)
    ave: np.ndarray = e.reshape(runs, -1).mean(axis=-1)  # numpy's pairwise sum of each block
    peak = np.empty(runs)
    per_robot, per_step = np.empty((runs, n)), np.empty((runs, steps))
    _error_stats(e, peak, per_robot, per_step)
    return ave, peak, per_robot, per_step


@jit
def _blind_over(sees: Arr, which: Arr, limit: float, over: Arr) -> None:
    runs, steps = over.shape
    run = np.zeros(which.size, dtype=np.int64)
    for r in range(runs):
        run[:] = 0
        for t in range(steps):
            hit = False
            for k in range(which.size):
                if sees[r, t + 1, which[k]]:
                    run[k] = 0
                else:
                    run[k] += 1
                if run[k] > limit:
                    hit = True
            over[r, t] = hit


def blind_over(sees: np.ndarray, which: np.ndarray, limit: float) -> np.ndarray:
    """(R, T) whether some robot of ``which`` has seen none of its leaders for more than
    ``limit`` ticks at ticks 1..T of ``sees`` (R, T+1, N): ``(blind_runs(sees, ...) >
    limit).any(-1)`` of :mod:`.comparison`, counted tick by tick (integers: exact)."""
    over = np.empty((sees.shape[0], sees.shape[1] - 1), dtype=np.bool_)
    _blind_over(sees, np.ascontiguousarray(which, dtype=np.int64), float(limit), over)
    return over


@jit
def _robot_max(e: Arr, out: Arr) -> None:
    runs, steps, n = e.shape
    for r in range(runs):
        for i in range(n):
            out[r, i] = e[r, 0, i]
        for t in range(1, steps):
            for i in range(n):
                if e[r, t, i] > out[r, i]:
                    out[r, i] = e[r, t, i]


def robot_max(e: np.ndarray) -> np.ndarray:
    """(R, N) ``e.max(axis=-2)`` of errors ``e`` (R, T, N), T >= 1, without NaN (a
    maximum does not depend on the order it is taken in)."""
    out = np.empty((e.shape[0], e.shape[2]))
    _robot_max(np.asarray(e, dtype=float), out)
    return out
