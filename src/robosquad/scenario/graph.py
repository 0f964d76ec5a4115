"""The follow graph (thesis 3.4): who follows whom must be a partial order.

Single following gives a tree, multiple following a directed acyclic graph. Robots
without leaders are group leaders; there may be several.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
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


#: an error lists at most this many robot ids of the ones a field could name
LISTED_IDS = 20


def expected_ids(ids: Sequence[int]) -> str:
    """The "expected one of ..." of an unknown-id message: every id where there are few,
    else the first :data:`LISTED_IDS` and how many there are (a message stays short for a
    million robots)."""
    if len(ids) <= LISTED_IDS:
        return f"expected one of {list(ids)}"
    return f"expected one of {list(ids[:LISTED_IDS])} ... ({len(ids)} robots)"


def find_cycle(leaders: Mapping[int, Sequence[int]],
               roots: Iterable[int] | None = None) -> list[int] | None:
    """Return one cycle ``[a, b, ..., a]`` of the relation "a follows b", or ``None``.

    With ``roots``, only the cycles reachable from those robots are looked for (all
    of them where the graph was acyclic before those robots' leaders changed: a new
    cycle runs through a changed robot)."""
    state: dict[int, int] = {}  # 1 = on the stack, 2 = done
    for root in leaders if roots is None else roots:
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


def forest_levels(first: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(order, depth)``: :func:`forest_order` and each robot's depth in the forest of
    first leaders (a group leader 0), by the same pointer jumping."""
    ptr = np.asarray(first, dtype=np.int64).copy()
    n = len(ptr)
    dist = (ptr != np.arange(n)).astype(np.int64)
    for _ in range(max(1, int(n).bit_length()) + 1):
        nxt = ptr[ptr]
        if np.array_equal(nxt, ptr):
            return np.argsort(dist, kind="stable"), dist
        dist = dist + dist[ptr]
        ptr = nxt
    raise FollowGraphError("follow graph has a cycle")


def first_leaders(sc: _Team) -> np.ndarray:
    """(N,) each robot's first leader as an index into ``sc.robots`` (itself for a
    group leader)."""
    table = getattr(sc, "robot_table", None)
    if table is not None:  # a Scenario: its robots in array form
        out: np.ndarray = table().first_leaders()
        return out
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
    messages name the field path. :func:`check_follow_table` on lists."""
    counts = np.fromiter((len(ls) for ls in leaders), dtype=np.int64, count=len(leaders))
    ptr = np.zeros(len(leaders) + 1, dtype=np.int64)
    np.cumsum(counts, out=ptr[1:])
    flat = np.fromiter((j for ls in leaders for j in ls), dtype=np.int64, count=int(ptr[-1]))
    check_follow_table(np.asarray(ids, dtype=np.int64).reshape(-1), ptr, flat,
                       np.asarray(has_path, dtype=bool).reshape(-1))


def leader_indices(ids: np.ndarray, leader_ids: np.ndarray) -> np.ndarray:
    """(E,) the row of each leader id in ``ids`` (its first, for a repeated id; -1 for
    an id not there), by sorting: O((N + E) log N)."""
    ids = np.asarray(ids, dtype=np.int64)
    leader_ids = np.asarray(leader_ids, dtype=np.int64)
    n = len(ids)
    if n and ids[0] == 0 and ids[-1] == n - 1 and np.array_equal(ids, np.arange(n)):
        out = leader_ids.copy()
        out[(leader_ids < 0) | (leader_ids >= n)] = -1
        return out
    order = np.argsort(ids, kind="stable")
    pos = np.searchsorted(ids[order], leader_ids)
    pos_c = np.minimum(pos, max(n - 1, 0))
    found = (pos < n) & (ids[order][pos_c] == leader_ids) if n else np.zeros(len(pos), bool)
    res: np.ndarray = np.where(found, order[pos_c] if n else -1, -1)
    return res


def check_follow_table(
    ids: np.ndarray, follow_ptr: np.ndarray, follow_robot: np.ndarray, has_path: np.ndarray
) -> None:
    """Validate ids, leader references and acyclicity of robots in compressed rows
    (robot k: id ``ids[k]``, leader ids ``follow_robot[follow_ptr[k]:follow_ptr[k + 1]]``,
    whether it has a path), in array passes; the messages name the field path of the
    first problem in file order."""
    ids = np.asarray(ids, dtype=np.int64)
    ptr = np.asarray(follow_ptr, dtype=np.int64)
    lead = np.asarray(follow_robot, dtype=np.int64)
    n = len(ids)
    order = np.argsort(ids, kind="stable")
    srt = ids[order]
    repeat = np.flatnonzero(srt[1:] == srt[:-1]) + 1
    if len(repeat):
        # the first robot in file order whose id an earlier one has
        k = int(order[repeat].min())
        first = int(order[np.searchsorted(srt, ids[k])])
        raise FollowGraphError(
            f"robots[{k}].id: duplicate robot id {int(ids[k])} (also robots[{first}])"
        )
    idx = leader_indices(ids, lead)
    counts = np.diff(ptr)
    follower = np.repeat(np.arange(n, dtype=np.int64), counts)
    unknown = np.flatnonzero(idx < 0)
    pathed = np.flatnonzero((counts > 0) & np.asarray(has_path, dtype=bool))
    k_unknown = int(follower[unknown[0]]) if len(unknown) else n
    k_path = int(pathed[0]) if len(pathed) else n
    if k_unknown <= k_path and k_unknown < n:
        e = int(unknown[0])
        raise FollowGraphError(
            f"robots[{k_unknown}].follow[{e - int(ptr[k_unknown])}].robot: unknown robot id "
            f"{int(lead[e])}; {expected_ids(np.sort(ids).tolist())}"
        )
    if k_path < n:
        raise FollowGraphError(
            f"robots[{k_path}].path: robot {int(ids[k_path])} follows other robots; "
            "only group leaders (no follow entries) take a path"
        )
    if np.all(idx < follower):
        return  # every leader comes earlier in the file: no cycle
    try:
        leader_table(ptr, idx)
    except FollowGraphError:
        pass
    else:
        return
    id_l, lead_l, ptr_l = ids.tolist(), lead.tolist(), ptr.tolist()
    cycle = find_cycle({id_l[k]: lead_l[ptr_l[k]:ptr_l[k + 1]] for k in range(n)})
    assert cycle is not None
    chain = " -> ".join(str(c) for c in cycle)
    raise FollowGraphError(
        f"robots: the follow graph must be a partial order, but robots {sorted(set(cycle))} "
        f"form a cycle ({chain}, read 'follows')"
    )
