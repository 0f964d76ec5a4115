"""Follow-graph candidates for a formation (thesis 3.4) and the checks they must pass.

A candidate gives every robot but the group leader one or more leaders among the other
robots. It must be a partial order (a tree for single following, a DAG for multiple
following), and every link must be usable when the group starts in its slots: the
leader within ``sensing.robot.range`` of the follower and no third robot's disc on the
segment between the two centres (the engine's line-of-sight rule, ``docs/model.md``).

Small formations are enumerated exhaustively; larger ones are sampled (random orders
of the followers, each picking its leaders among the robots before it) and the best
samples improved by local search. Every random choice comes from
``numpy.random.default_rng(seed)``, so the candidate list is a pure function of the
formation and the options.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from itertools import combinations
from typing import Any

import numpy as np

#: the sensing noise the design's models read: the scenario fields of the robot
#: sensor's distance and bearing variances (m^2, rad^2)
NOISE_D = "sensing.robot.distance_variance"
NOISE_A = "sensing.robot.angle_variance"

#: a follow graph on slot indices: ``graph[k]`` = sorted leader indices of robot k
Graph = tuple[tuple[int, ...], ...]


class DesignError(ValueError):
    """Bad formation or design option; ``field`` names the offending input."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}" if field else message)


@dataclass
class Formation:
    """What the design needs to know about a group: slots, ids, body size, sensing.

    ``slots`` is ``(n, 2)`` in the formation frame (+x = direction of motion); the
    group starts with every robot on its slot, so these are also the start positions
    on which links are checked. ``base`` is a plain scenario mapping (without robots)
    whose settings the validation runs and the written scenario inherit.
    """

    name: str
    slots: np.ndarray
    ids: list[int]
    leader: int  # index of the group leader (it follows nobody)
    diameter: float
    sensor_range: float
    base: dict[str, Any] = field(default_factory=dict)
    path: dict[str, Any] | None = None  # the group leader's path (plain model), if known

    @property
    def n(self) -> int:
        return len(self.slots)


def link_problem(form: Formation, follower: int, leader: int) -> str | None:
    """Why ``follower`` cannot sense ``leader`` from the start slots, or ``None``."""
    a, b = form.slots[follower], form.slots[leader]
    ab = b - a
    length = float(math.hypot(*ab))
    if length > form.sensor_range + 1e-9:
        return f"{length:.3g} m apart, beyond the sensor range {form.sensor_range:g} m"
    radius = form.diameter / 2.0
    for k in range(form.n):
        if k in (follower, leader):
            continue
        p = form.slots[k]
        t = 0.0 if length == 0 else float(np.clip(np.dot(p - a, ab) / length**2, 0.0, 1.0))
        gap = float(math.hypot(*(p - (a + t * ab))))
        # strict, as the engine's line-of-sight test: a disc that only touches does not block
        if gap < radius - 1e-9:
            return f"robot {form.ids[k]} stands on the line of sight"
    return None


def usable_leaders(form: Formation) -> dict[int, list[int]]:
    """For every follower, the robots it could follow (in range, not occluded)."""
    return {
        i: [j for j in range(form.n) if j != i and link_problem(form, i, j) is None]
        for i in range(form.n)
        if i != form.leader
    }


def check_graph(form: Formation, graph: Graph) -> list[str]:
    """Problems of a candidate (empty when it is a valid, usable follow graph)."""
    problems = []
    for i, leaders in enumerate(graph):
        if i == form.leader:
            if leaders:
                problems.append(f"robot {form.ids[i]} is the group leader and follows nobody")
            continue
        if not leaders:
            problems.append(f"robot {form.ids[i]} has no leader")
        for j in leaders:
            why = link_problem(form, i, j)
            if why:
                problems.append(f"robot {form.ids[i]} cannot follow {form.ids[j]}: {why}")
    if _has_cycle(graph):
        problems.append("the follow relation has a cycle")
    return problems


def _has_cycle(graph: Graph) -> bool:
    from ..scenario import find_cycle

    return find_cycle({i: list(ls) for i, ls in enumerate(graph)}) is not None


def depths(graph: Graph) -> list[int]:
    """Longest chain of leaders above each robot (thesis 3.4: shallow graphs are better)."""
    from ..scenario import depth

    d = depth({i: list(ls) for i, ls in enumerate(graph)})
    return [d[i] for i in range(len(graph))]


def graph_stats(form: Formation, graph: Graph) -> dict[str, float]:
    """Depth, mean and longest leader distance, and leaders per robot of a candidate."""
    dist = [
        float(math.hypot(*(form.slots[i] - form.slots[j]))) for i, ls in enumerate(graph)
        for j in ls
    ]
    nl = [len(ls) for i, ls in enumerate(graph) if i != form.leader]
    return {
        "depth": max(depths(graph)),
        "mean_depth": float(np.mean([d for i, d in enumerate(depths(graph)) if i != form.leader]))
        if nl else 0.0,
        "mean_leader_distance": float(np.mean(dist)) if dist else 0.0,
        "max_leader_distance": max(dist) if dist else 0.0,
        "leaders_per_robot": float(np.mean(nl)) if nl else 0.0,
        "links": len(dist),
    }


def leader_sets(options: Sequence[int], max_leaders: int) -> list[tuple[int, ...]]:
    """Every non-empty set of at most ``max_leaders`` of ``options`` (sorted tuples)."""
    out: list[tuple[int, ...]] = []
    for k in range(1, max_leaders + 1):
        out.extend(combinations(sorted(options), k))
    return out


def search_space_size(form: Formation, max_leaders: int) -> int:
    """Number of leader assignments before the acyclicity filter (an upper bound)."""
    size = 1
    for opts in usable_leaders(form).values():
        size *= len(leader_sets(opts, max_leaders))
    return size


def _reaches(graph: list[tuple[int, ...] | None], start: int, target: int) -> bool:
    """Whether ``target`` is among the (transitive) leaders of ``start``, assigned so far."""
    stack, seen = [start], set()
    while stack:
        k = stack.pop()
        if k == target:
            return True
        if k in seen:
            continue
        seen.add(k)
        stack.extend(graph[k] or ())
    return False


def enumerate_graphs(form: Formation, max_leaders: int) -> Iterator[Graph]:
    """Every acyclic assignment of usable leader sets, in lexicographic order.

    Followers are assigned one by one; a choice that closes a cycle with the links
    chosen so far is pruned at once, so the acyclic graphs are produced without
    visiting the (much larger) full product.
    """
    usable = usable_leaders(form)
    followers = sorted(usable)
    choices = {i: leader_sets(usable[i], max_leaders) for i in followers}
    graph: list[tuple[int, ...] | None] = [None] * form.n
    graph[form.leader] = ()

    def rec(pos: int) -> Iterator[Graph]:
        if pos == len(followers):
            yield tuple(g or () for g in graph)
            return
        i = followers[pos]
        for ls in choices[i]:
            if any(_reaches(graph, j, i) for j in ls):
                continue
            graph[i] = ls
            yield from rec(pos + 1)
        graph[i] = None

    yield from rec(0)


def sample_graphs(
    form: Formation, max_leaders: int, count: int, rng: np.random.Generator
) -> list[Graph]:
    """Up to ``count`` distinct random candidates.

    Each draw orders the followers at random after the group leader; every follower
    then takes 1 to ``max_leaders`` leaders (the number uniform, the set uniform) among
    the usable robots earlier in that order, which makes the result acyclic by
    construction. A draw where some follower has nothing usable before it is dropped.
    """
    usable = usable_leaders(form)
    followers = sorted(usable)
    seen: set[Graph] = set()
    out: list[Graph] = []
    for _ in range(20 * count):
        if len(out) >= count:
            break
        order = [form.leader] + [followers[k] for k in rng.permutation(len(followers))]
        graph: list[tuple[int, ...]] = [()] * form.n
        placed = {form.leader}
        ok = True
        for i in order[1:]:
            opts = [j for j in usable[i] if j in placed]
            if not opts:
                ok = False
                break
            k = int(rng.integers(1, min(max_leaders, len(opts)) + 1))
            pick = rng.choice(len(opts), size=k, replace=False)
            graph[i] = tuple(sorted(opts[int(p)] for p in pick))
            placed.add(i)
        g = tuple(graph)
        if ok and g not in seen:
            seen.add(g)
            out.append(g)
    return out


def improve(
    form: Formation,
    start: Graph,
    score: Callable[[Graph], float],
    max_leaders: int,
    max_rounds: int = 50,
) -> list[Graph]:
    """Steepest descent on ``score`` from ``start``: each round changes one robot's
    leader set to the best acyclic alternative. Returns the graphs passed through."""
    usable = usable_leaders(form)
    choices = {i: leader_sets(usable[i], max_leaders) for i in usable}
    path = [start]
    current, best = start, score(start)
    for _ in range(max_rounds):
        step = None
        for i in sorted(choices):
            for ls in choices[i]:
                if ls == current[i]:
                    continue
                g = tuple(ls if k == i else current[k] for k in range(form.n))
                if _has_cycle(g):
                    continue
                s = score(g)
                if s < best - 1e-15:
                    best, step = s, g
        if step is None:
            break
        current = step
        path.append(step)
    return path


def graph_from_leaders(form: Formation, leaders: dict[int, Sequence[int]]) -> Graph:
    """A candidate from ``{follower index: [leader indices]}`` (others follow nobody)."""
    out: list[tuple[int, ...]] = [()] * form.n
    for k, ls in leaders.items():
        out[int(k)] = tuple(sorted(int(j) for j in ls))
    return tuple(out)


def describe(form: Formation, graph: Graph) -> str:
    """``"1<-0; 2<-0; 3<-2,1"``: each follower's id and its leaders' ids."""
    parts = []
    for i, ls in enumerate(graph):
        if ls:
            parts.append(f"{form.ids[i]}<-" + ",".join(str(form.ids[j]) for j in ls))
    return "; ".join(parts)
