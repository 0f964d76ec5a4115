"""The follow graph (thesis 3.4): who follows whom must be a partial order.

Single following gives a tree, multiple following a directed acyclic graph. Robots
without leaders are group leaders; there may be several.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import Protocol

import numpy as np


class _Record(Protocol):
    @property
    def robot(self) -> int: ...


class _Robot(Protocol):
    @property
    def id(self) -> int: ...
    @property
    def follow(self) -> Sequence[_Record]: ...


class _Team(Protocol):
    @property
    def robots(self) -> Sequence[_Robot]: ...


class FollowGraphError(ValueError):
    """The follow relation is not a partial order, or names unknown robots."""


def find_cycle(leaders: Mapping[int, Sequence[int]]) -> list[int] | None:
    """Return one cycle ``[a, b, ..., a]`` of the relation "a follows b", or ``None``."""
    state: dict[int, int] = {}  # 1 = on the stack, 2 = done
    for root in leaders:
        if state.get(root):
            continue
        stack: list[tuple[int, Iterator[int]]] = [(root, iter(leaders.get(root, ())))]
        path = [root]
        state[root] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                stack.pop()
                path.pop()
                state[node] = 2
                continue
            s = state.get(nxt, 0)
            if s == 1:
                return path[path.index(nxt) :] + [nxt]
            if s == 0:
                state[nxt] = 1
                path.append(nxt)
                stack.append((nxt, iter(leaders.get(nxt, ()))))
    return None


def topological_order(leaders: Mapping[int, Sequence[int]]) -> list[int]:
    """Robots ordered so that every leader comes before its followers (ties by id)."""
    import heapq

    indeg = {r: 0 for r in leaders}
    followers: dict[int, list[int]] = {r: [] for r in leaders}
    for f, ls in leaders.items():
        for leader in ls:
            indeg[f] += 1
            followers[leader].append(f)
    ready = [r for r, d in indeg.items() if d == 0]
    heapq.heapify(ready)
    out: list[int] = []
    while ready:
        r = heapq.heappop(ready)
        out.append(r)
        for f in followers[r]:
            indeg[f] -= 1
            if indeg[f] == 0:
                heapq.heappush(ready, f)
    if len(out) != len(leaders):
        raise FollowGraphError("follow graph has a cycle")
    return out


def depth(leaders: Mapping[int, Sequence[int]]) -> dict[int, int]:
    """Longest chain of leaders above each robot (group leaders have depth 0)."""
    out: dict[int, int] = {}
    for r in topological_order(leaders):
        out[r] = 1 + max((out[leader] for leader in leaders[r]), default=-1)
    return out


def group_heads(first: np.ndarray) -> np.ndarray:
    """For each robot the group leader its first follow records lead to.

    ``first`` (N,) is each robot's first leader as an index, or itself for a group
    leader. Pointer jumping (each pass doubles the chain every robot has climbed), so
    about ``log2(depth)`` array passes of O(N): N = 1,000,000 on a grid in tens of ms,
    where walking every chain to its root grows as N^1.5. Raises
    :class:`FollowGraphError` when the first leaders form a cycle.
    """
    head = np.asarray(first, dtype=np.int64).copy()
    n = len(head)
    if n and (head.min() < 0 or head.max() >= n):
        raise FollowGraphError("first leaders: expected indices 0..N-1")
    for _ in range(max(1, int(n).bit_length()) + 1):
        nxt = head[head]
        if np.array_equal(nxt, head):
            return head
        head = nxt
    raise FollowGraphError("follow graph has a cycle")


def forest_order(first: np.ndarray) -> np.ndarray:
    """The robots ordered so that each comes after its first leader (``first`` as in
    :func:`group_heads`): by depth in that forest, then by index, found by pointer
    jumping over exact integer distances."""
    ptr = np.asarray(first, dtype=np.int64).copy()
    n = len(ptr)
    dist = (ptr != np.arange(n)).astype(np.int64)  # robot -> ptr[robot], in records
    for _ in range(max(1, int(n).bit_length()) + 1):
        nxt = ptr[ptr]
        if np.array_equal(nxt, ptr):
            out: np.ndarray = np.argsort(dist, kind="stable")
            return out
        dist = dist + dist[ptr]
        ptr = nxt
    raise FollowGraphError("follow graph has a cycle")


def first_leaders(sc: _Team) -> np.ndarray:
    """(N,) each robot's first leader as an index into ``sc.robots`` (itself for a
    group leader)."""
    index = {r.id: k for k, r in enumerate(sc.robots)}
    return np.array(
        [index[r.follow[0].robot] if r.follow else k for k, r in enumerate(sc.robots)],
        dtype=np.int64,
    )


def group_leaders(sc: _Team) -> list[int]:
    """For each robot the index of the group leader its first follow records lead to
    (the groups of the metrics, ``robosquad.metrics.groups``), in O(N log depth)."""
    out: list[int] = group_heads(first_leaders(sc)).tolist()
    return out


def leader_table(
    follow_ptr: np.ndarray, follow_leader: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Topological order and depth of a follow graph in compressed rows.

    Robot k follows ``follow_leader[follow_ptr[k]:follow_ptr[k + 1]]`` (indices).
    Returns ``(order, depth)``: every leader comes before its followers in ``order``
    (Kahn's algorithm, O(N + E)), and ``depth[k]`` is the longest chain of leaders
    above k (group leaders 0). Raises :class:`FollowGraphError` on a cycle.
    """
    ptr = np.asarray(follow_ptr, dtype=np.int64)
    lead = np.asarray(follow_leader, dtype=np.int64)
    n = len(ptr) - 1
    follower = np.repeat(np.arange(n, dtype=np.int64), np.diff(ptr))
    # followers of each robot, in compressed rows too
    by_leader = np.argsort(lead, kind="stable")
    fl_ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(lead, minlength=n), out=fl_ptr[1:])
    fl = follower[by_leader].tolist()
    fp = fl_ptr.tolist()
    indeg = np.diff(ptr).tolist()
    order = [k for k in range(n) if indeg[k] == 0]
    depth = [0] * n
    i = 0
    while i < len(order):  # order grows while it is read: a queue
        k = order[i]
        i += 1
        dk = depth[k] + 1
        for f in fl[fp[k] : fp[k + 1]]:
            if depth[f] < dk:
                depth[f] = dk
            indeg[f] -= 1
            if indeg[f] == 0:
                order.append(f)
    if len(order) != n:
        raise FollowGraphError("follow graph has a cycle")
    return np.asarray(order, dtype=np.int64), np.asarray(depth, dtype=np.int64)


def check_follow_graph(
    ids: Sequence[int], leaders: Sequence[Sequence[int]], has_path: Sequence[bool]
) -> None:
    """Validate ids, leader references and acyclicity of robots given in file order
    (robot k: id ``ids[k]``, leader ids ``leaders[k]``, whether it has a path);
    messages name the field path."""
    index: dict[int, int] = {}
    for k, rid in enumerate(ids):
        if rid in index:
            raise FollowGraphError(
                f"robots[{k}].id: duplicate robot id {rid} (also robots[{index[rid]}])"
            )
        index[rid] = k
    for k, (rid, ls) in enumerate(zip(ids, leaders, strict=True)):
        for j, leader in enumerate(ls):
            if leader not in index:
                raise FollowGraphError(
                    f"robots[{k}].follow[{j}].robot: unknown robot id {leader}; "
                    f"expected one of {sorted(index)}"
                )
        if ls and has_path[k]:
            raise FollowGraphError(
                f"robots[{k}].path: robot {rid} follows other robots; "
                "only group leaders (no follow entries) take a path"
            )
    cycle = find_cycle({rid: list(ls) for rid, ls in zip(ids, leaders, strict=True)})
    if cycle is not None:
        chain = " -> ".join(str(c) for c in cycle)
        raise FollowGraphError(
            f"robots: the follow graph must be a partial order, but robots {sorted(set(cycle))} "
            f"form a cycle ({chain}, read 'follows')"
        )
