"""Compiled passes of the environments' step: the observation rows, their normalised
form and the slot error of the reward.

Each kernel is one loop doing what the numpy expression beside it in
:mod:`.observation` and :mod:`.core` does, the same operations on the same values in
the same order (no fast-math; IEEE division, ``error_model="numpy"``), so the numbers
are the same bits: the observation entries are copies of the percepts (or zeros), the
nearest obstacle readings the same choice as a stable sort of the distances, the
normalised row ``float32(clip(x / scale))``, and the slot error the C library's
``cos``, ``sin`` and ``hypot`` (which numpy's float64 loops call here too; the tests
hold the compiled step to the numpy one bit for bit). What they save is the Python
and the temporaries of a dozen numpy passes per step, most of the environment's own
cost at N = 1000 robots.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

from .. import compiling

F = TypeVar("F", bound=Callable[..., Any])
Arr = np.ndarray


def jit(fn: F) -> F:
    """``numba.njit(cache=True, nogil=True, error_model="numpy")``: IEEE division (a
    zero scale gives inf or NaN, as in numpy), compiled once, then loaded from the cache
    (once between processes that share it: :func:`robosquad.compiling.njit`)."""
    return compiling.njit(nogil=True, error_model="numpy")(fn)


@jit
def _before(da: float, a: int, db: float, b: int) -> bool:
    """Reading ``a`` (distance ``da``) sorts before reading ``b`` in a stable ascending
    sort: NaN last, ties to the earlier index."""
    if da != da:
        return db != db and a < b
    if db != db:
        return True
    return da < db or (da == db and a < b)


@jit
def observe(agents: Arr, edge_of: Arr, n: int, slots: int, vis: Arr, inr: Arr, dist: Arr,
            bear: Arr, head: Arr, speed: Arr, e_dist: Arr, e_angle: Arr, e_weight: Arr,
            o_start: Arr, o_dist: Arr, o_bear: Arr, velocity: Arr, odometry: Arr,
            heading: Arr, out: Arr) -> None:
    """``out`` (R, A, size): every agent's observation row (:func:`.observation.
    build_observation`), filled whole.

    The obstacle blocks hold the ``slots`` readings that come first in a stable sort
    of the agent's distances (NaN last) padded, as the numpy version pads them, to the
    most readings any agent of the replicas has with infinite distances after the real
    ones, written in sensor order (so a NaN reading loses its place to the padding,
    as it does there)."""
    R, A = out.shape[0], out.shape[1]
    L = edge_of.shape[1]
    M = 0  # the most readings of an agent (the numpy version's padded width)
    for r in range(R):
        for a in range(A):
            i = r * n + agents[a]
            c = o_start[i + 1] - o_start[i]
            if c > M:
                M = c
    k_take = min(slots, M)
    for r in range(R):
        for a in range(A):
            row = out[r, a]
            for j in range(L):
                b = j * 11
                e = edge_of[a, j]
                if e < 0:
                    for f in range(11):
                        row[b + f] = 0.0
                    continue
                v = vis[r, e]
                h = head[r, e]
                s = speed[r, e]
                comm = math.isfinite(h) and math.isfinite(s)
                row[b] = 1.0
                row[b + 1] = 1.0 if v else 0.0
                row[b + 2] = 1.0 if inr[r, e] else 0.0
                row[b + 3] = dist[r, e] if v else 0.0
                row[b + 4] = bear[r, e] if v else 0.0
                row[b + 5] = 1.0 if comm else 0.0
                row[b + 6] = h if comm else 0.0
                row[b + 7] = s if comm else 0.0
                row[b + 8] = e_dist[e]
                row[b + 9] = e_angle[e]
                row[b + 10] = e_weight[e]
            ob = L * 11
            for f in range(3 * slots):
                row[ob + f] = 0.0
            i = r * n + agents[a]
            first = o_start[i]
            c = o_start[i + 1] - first
            w = 0  # the next obstacle block to write
            finite = 0  # readings that sort before the padding (not NaN)
            for q in range(c):
                if o_dist[first + q] == o_dist[first + q]:
                    finite += 1
            for q in range(c):
                d = o_dist[first + q]
                if d == d:
                    rank = 0
                    for u in range(c):
                        if u != q and _before(o_dist[first + u], u, d, q):
                            rank += 1
                else:  # after the other readings and the padding, ties by index
                    rank = finite + (M - c)
                    for u in range(q):
                        if o_dist[first + u] != o_dist[first + u]:
                            rank += 1
                if rank < k_take:
                    row[ob + 3 * w] = 1.0
                    row[ob + 3 * w + 1] = d
                    row[ob + 3 * w + 2] = o_bear[first + q]
                    w += 1
            own = ob + 3 * slots
            g = agents[a]
            row[own] = velocity[r, g, 0]
            row[own + 1] = velocity[r, g, 1]
            row[own + 2] = odometry[r, g, 0]
            row[own + 3] = odometry[r, g, 1]
            row[own + 4] = odometry[r, g, 2]
            row[own + 5] = heading[r, g]


@jit
def normalise_rows(obs: Arr, scale: Arr, clip: float, out: Arr) -> None:
    """``out`` (M, size) float32 = ``clip(obs / scale, -clip, clip)`` of ``obs`` (M,
    size) float64, NaN kept (numpy's clip passes NaN through)."""
    rows, size = obs.shape
    for m in range(rows):
        for f in range(size):
            v = obs[m, f] / scale[f]
            if v < -clip:
                v = -clip
            elif v > clip:
                v = clip
            out[m, f] = v


@jit
def slot_errors(pose: Arr, agents: Arr, e_agent: Arr, e_leader: Arr, e_angle: Arr,
                e_distance: Arr, e_weight: Arr, total: Arr, sx: Arr, sy: Arr,
                out: Arr) -> None:
    """``out`` (R, A): each agent's distance from the weighted mean of its records'
    points (:meth:`.core.Driver.slot_error`): the sums over its records in their order
    from zero (``np.bincount``'s), then ``hypot``; ``sx``, ``sy`` (A,) scratch."""
    R, A = out.shape
    E = e_agent.shape[0]
    for r in range(R):
        for a in range(A):
            sx[a] = 0.0
            sy[a] = 0.0
        for k in range(E):
            ld = e_leader[k]
            ang = pose[r, ld, 2] + e_angle[k]
            w = e_weight[k]
            sx[e_agent[k]] += w * (pose[r, ld, 0] + e_distance[k] * math.cos(ang))
            sy[e_agent[k]] += w * (pose[r, ld, 1] + e_distance[k] * math.sin(ang))
        for a in range(A):
            g = agents[a]
            out[r, a] = math.hypot(pose[r, g, 0] - sx[a] / total[a],
                                   pose[r, g, 1] - sy[a] / total[a])


@jit
def contact_rows(pairs: Arr, polys: Arr, agent_of: Arr, out: Arr) -> None:
    """``out`` (R, A) 1.0 where the agent is in one of the robot pairs (P, 3) ``replica,
    i, j`` or robot-polygon contacts (Q, 3) ``replica, robot, polygon``, else 0.0
    (:meth:`.core.Driver.in_contact` as numbers)."""
    out[:] = 0.0
    for p in range(pairs.shape[0]):
        for col in (1, 2):
            k = agent_of[pairs[p, col]]
            if k >= 0:
                out[pairs[p, 0], k] = 1.0
    for p in range(polys.shape[0]):
        k = agent_of[polys[p, 1]]
        if k >= 0:
            out[polys[p, 0], k] = 1.0


@jit
def reward_rows(err: Arr, contact: Arr, phys: Arr, scale: Arr, spacing: float,
                contact_penalty: float, effort_penalty: float, scaled: Arr, effort: Arr,
                reward: Arr) -> None:
    """The reward (R, A) and its parts of :meth:`.task.Task.rewards`, in its order:
    ``scaled = err / spacing``, ``effort = 0.5 * ((a_0 / s_0)^2 + (a_1 / s_1)^2)``,
    ``reward = -scaled - contact_penalty * contact - effort_penalty * effort``."""
    R, A = err.shape
    for r in range(R):
        for a in range(A):
            f0 = phys[r, a, 0] / scale[a, 0]
            f1 = phys[r, a, 1] / scale[a, 1]
            e = 0.5 * (f0 * f0 + f1 * f1)
            s = err[r, a] / spacing
            scaled[r, a] = s
            effort[r, a] = e
            reward[r, a] = -s - contact_penalty * contact[r, a] - effort_penalty * e
