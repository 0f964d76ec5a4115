"""The follow graph (thesis 3.4): who follows whom must be a partial order.

Single following gives a tree, multiple following a directed acyclic graph. Robots
without leaders are group leaders; there may be several.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence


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
