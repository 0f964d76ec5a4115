"""Formation and follow-graph templates: build the robots of a scenario from a shape.

API summary
-----------
Shapes (slots in the formation frame: +x = direction of motion, +y = left; index 0
is the group leader, indices run roughly front to back; ``spacing`` in metres,
angles in degrees)::

    shape_slots(name, count=None, *, spacing=1.0, **params) -> np.ndarray  # (n, 2)
    SHAPES                      # name -> builder; names below (aliases in ALIASES)

    column        count                      single file behind the leader
    front         count                      line abreast, leader in the middle
    echelon       count, angle=45, side      diagonal line trailing to one side
    v             count, angle=45            leader at the apex, arms trailing back
    j             count, angle=45, hook, side  a V with one short arm
    inverted-v    count, angle=45            apex at the back, arms reaching forward
    inverted-j    count, angle=45, hook, side
    closed-line   count                      a ring, leader at its front
    branched-v    count, angle=45            a V with a trailing branch from each arm
    grid          rows, cols (or count+cols) ranks front to back, files left to right
    pyramid       rows (or count)            rows of 1, 2, 3, ... robots, apex leading
    triangle      (6 robots)                 the 6-robot triangle of Tang's figure 5

Follow graphs (on indices into the slot array; ``leaders[k]`` = indices robot k
follows; index 0 and any ``group_leaders`` follow nobody)::

    follow_graph(name, slots, *, group_leaders=(0,), **params) -> list[list[int]]
    chain         k follows k - 1
    nearest       k follows the nearest lower-index slot (ties: the shallowest in the
                  tree so far, then the highest index); a tree
    two-leader    like nearest, plus the second-nearest lower-index slot when it is
                  at most ``ratio`` (1.25) times as far
    complete      k follows every lower index
    triangle      figure 5: 1, 2 follow 0; 3 follows 1; 4 follows 1 and 2; 5 follows 2

Poses and records::

    initial_poses(slots, origin=(0, 0), heading=0, jitter=0, heading_jitter=0, seed=0)
        -> list[(x, y, heading_deg)]    # robot 0 starts at ``origin``
    follow_records(slots, leaders, ids) -> list[list[dict]]   # {robot, distance, angle}
    build_robots(...) -> list[dict]     # plain-model robot mappings

Thesis groups (ch. 5) as ``formation:`` sections: ``THESIS_GROUPS["A" | "B" | "C"]``
(line of 3, grid of 6 as 3 ranks x 2 files, pyramid of 10); see also
:func:`robosquad.scenario.expand.thesis_scenario`.

The scenario-file syntax (``formation: {template: ...}``, ``follow: {template: ...}``)
is expanded by :func:`robosquad.scenario.expand.expand_scenario`, which calls these.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = [
    "ALIASES",
    "THESIS_GROUPS",
    "GRAPHS",
    "SHAPES",
    "TemplateError",
    "build_robots",
    "follow_graph",
    "follow_arrays",
    "follow_records",
    "initial_pose_array",
    "initial_poses",
    "leader_rows",
    "offset_of",
    "shape_slots",
]


class TemplateError(ValueError):
    """Bad template parameters. ``field`` names the offending parameter (may be '')."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(message)


def _need_count(count: int | None, name: str, minimum: int = 1, field: str = "count") -> int:
    what = "number of robots" if field == "count" else field
    if count is None:
        raise TemplateError(field, f"shape '{name}' needs '{field}' ({what})")
    if isinstance(count, bool) or not isinstance(count, int | np.integer):
        raise TemplateError(field, f"expected an integer {what}, got {count!r}")
    if count < minimum:
        raise TemplateError(
            field, f"shape '{name}' needs {field} of at least {minimum}, got {count}"
        )
    if count > 1_000_000:
        raise TemplateError(field, f"at most 1000000 robots, got {field} {count}")
    return int(count)


def _side(side: str) -> float:
    if not isinstance(side, str) or side not in ("left", "right"):
        raise TemplateError("side", f"expected 'left' or 'right', got {side!r}")
    return 1.0 if side == "left" else -1.0


def _angle(angle: float) -> float:
    ok = isinstance(angle, int | float) and not isinstance(angle, bool)
    if not ok or not (0.0 < float(angle) < 90.0):
        raise TemplateError(
            "angle", f"expected an arm angle between 0 and 90 degrees, got {angle!r}"
        )
    return math.radians(float(angle))


# --------------------------------------------------------------------------- shapes
def _column(n: int, s: float) -> np.ndarray:
    return np.column_stack([-s * np.arange(n), np.zeros(n)])


def _front(n: int, s: float) -> np.ndarray:
    # 0 in the middle, then alternately left and right: 0, +1, -1, +2, -2, ...
    k = np.arange(n)
    rank = (k + 1) // 2
    sign = np.where(k % 2 == 1, 1.0, -1.0)
    return np.column_stack([np.zeros(n), sign * rank * s])


def _echelon(n: int, s: float, angle: float, side: str) -> np.ndarray:
    a, sg = _angle(angle), _side(side)
    k = np.arange(n)
    return np.column_stack([-k * s * math.cos(a), sg * k * s * math.sin(a)])


def _v(n: int, s: float, angle: float, forward: bool = False) -> np.ndarray:
    a = _angle(angle)
    k = np.arange(n)
    rank = (k + 1) // 2
    sign = np.where(k % 2 == 1, 1.0, -1.0)
    dx = rank * s * math.cos(a) * (1.0 if forward else -1.0)
    return np.column_stack([dx, sign * rank * s * math.sin(a)])


def _j(n: int, s: float, angle: float, hook: int | None, side: str, forward: bool) -> np.ndarray:
    """Leader at the apex; the short arm (``hook`` robots) on ``side``, the long arm opposite."""
    a, sg = _angle(angle), _side(side)
    if hook is None:
        hook = max(1, (n - 1) // 4) if n > 2 else 0
    if (
        isinstance(hook, bool)
        or not isinstance(hook, int)
        or hook < 0
        or (n > 1 and hook > (n - 1) // 2)
    ):
        raise TemplateError(
            "hook", f"expected 0 <= hook <= (count - 1) // 2 = {(n - 1) // 2}, got {hook!r}"
        )
    fx = 1.0 if forward else -1.0
    out = [(0.0, 0.0)]
    short = 0
    long_ = 0
    for k in range(1, n):
        # alternate while the short arm has room, then fill the long arm
        if short < hook and k % 2 == 0:
            short += 1
            out.append((fx * short * s * math.cos(a), sg * short * s * math.sin(a)))
        else:
            long_ += 1
            out.append((fx * long_ * s * math.cos(a), -sg * long_ * s * math.sin(a)))
    return np.array(out, dtype=float).reshape(n, 2)


def _closed_line(n: int, s: float) -> np.ndarray:
    if n < 3:
        return _column(n, s)
    # ring whose chord between neighbours is the spacing; 0 at the front, then alternately
    # counter-clockwise and clockwise so that low indices stay near the leader
    radius = s / (2.0 * math.sin(math.pi / n))
    k = np.arange(n)
    pos = np.where(k % 2 == 1, (k + 1) // 2, -((k + 1) // 2)) % n
    phi = 2.0 * math.pi * pos / n
    return np.column_stack([radius * (np.cos(phi) - 1.0), radius * np.sin(phi)])


def _branched_v(n: int, s: float, angle: float) -> np.ndarray:
    """A V whose first robot on each arm also heads a branch running straight back."""
    a = _angle(angle)
    out = [(0.0, 0.0)]
    arms = [0, 0, 0, 0]  # outer left, outer right, branch left, branch right
    k = 1
    while len(out) < n:
        arm = (k - 1) % 4
        # branches start only once both outer arms have their first robot
        if arm >= 2 and arms[arm - 2] == 0:
            arm -= 2
        arms[arm] += 1
        m = arms[arm]
        sign = 1.0 if arm % 2 == 0 else -1.0
        if arm < 2:
            out.append((-m * s * math.cos(a), sign * m * s * math.sin(a)))
        else:
            root = (-s * math.cos(a), sign * s * math.sin(a))
            out.append((root[0] - m * s, root[1]))
        k += 1
    return np.array(out, dtype=float)


def _grid(rows: int | None, cols: int | None, count: int | None, s: float) -> np.ndarray:
    if cols is None:
        raise TemplateError("cols", "shape 'grid' needs 'cols' (and 'rows' or 'count')")
    cols = _need_count(cols, "grid", field="cols")
    if rows is None and count is None:
        raise TemplateError("rows", "shape 'grid' needs 'rows' (or 'count')")
    if rows is not None:
        rows = _need_count(rows, "grid", field="rows")
        if count is None:
            count = rows * cols
    n = _need_count(count, "grid")
    if rows is not None and n > rows * cols:
        raise TemplateError("count", f"count {n} does not fit in {rows} x {cols}")
    k = np.arange(n)
    r, c = k // cols, k % cols
    return np.column_stack([-r * s, -(c - (cols - 1) / 2.0) * s])


def _pyramid(rows: int | None, count: int | None, s: float) -> np.ndarray:
    if rows is None and count is None:
        raise TemplateError("rows", "shape 'pyramid' needs 'rows' (or 'count')")
    if count is None:
        rows = _need_count(rows, "pyramid", field="rows")
        count = rows * (rows + 1) // 2
    n = _need_count(count, "pyramid")
    out: list[tuple[float, float]] = []
    row = 0
    while len(out) < n:
        for j in range(row + 1):
            if len(out) == n:
                break
            out.append((-row * s * math.sqrt(3.0) / 2.0, (row / 2.0 - j) * s))
        row += 1
    return np.array(out, dtype=float)


def _triangle(count: int | None, s: float) -> np.ndarray:
    if count not in (None, 6):
        raise TemplateError(
            "count", f"shape 'triangle' (figure 5) has 6 robots, got count {count!r}"
        )
    return _pyramid(3, None, s)


SHAPES: dict[str, Callable[..., np.ndarray]] = {
    "column": lambda count, s, **kw: _column(_need_count(count, "column"), s),
    "front": lambda count, s, **kw: _front(_need_count(count, "front"), s),
    "echelon": lambda count, s, angle=45.0, side="right", **kw: _echelon(
        _need_count(count, "echelon"), s, angle, side
    ),
    "v": lambda count, s, angle=45.0, **kw: _v(_need_count(count, "v"), s, angle),
    "inverted-v": lambda count, s, angle=45.0, **kw: _v(
        _need_count(count, "inverted-v"), s, angle, forward=True
    ),
    "j": lambda count, s, angle=45.0, hook=None, side="left", **kw: _j(
        _need_count(count, "j"), s, angle, hook, side, forward=False
    ),
    "inverted-j": lambda count, s, angle=45.0, hook=None, side="left", **kw: _j(
        _need_count(count, "inverted-j"), s, angle, hook, side, forward=True
    ),
    "closed-line": lambda count, s, **kw: _closed_line(_need_count(count, "closed-line"), s),
    "branched-v": lambda count, s, angle=45.0, **kw: _branched_v(
        _need_count(count, "branched-v"), s, angle
    ),
    "grid": lambda count, s, rows=None, cols=None, **kw: _grid(rows, cols, count, s),
    "pyramid": lambda count, s, rows=None, **kw: _pyramid(rows, count, s),
    "triangle": lambda count, s, **kw: _triangle(count, s),
}

#: Parameters each shape accepts besides ``count`` and ``spacing``.
SHAPE_PARAMS: dict[str, tuple[str, ...]] = {
    "column": (),
    "front": (),
    "echelon": ("angle", "side"),
    "v": ("angle",),
    "inverted-v": ("angle",),
    "j": ("angle", "hook", "side"),
    "inverted-j": ("angle", "hook", "side"),
    "closed-line": (),
    "branched-v": ("angle",),
    "grid": ("rows", "cols"),
    "pyramid": ("rows",),
    "triangle": (),
}

#: The thesis' experiment groups (figs. 19, 22) as ``formation:`` template sections.
THESIS_GROUPS: dict[str, dict[str, Any]] = {
    "A": {"template": "front", "count": 3, "spacing": 1.0},
    "B": {"template": "grid", "rows": 3, "cols": 2, "spacing": 1.0},
    "C": {"template": "pyramid", "rows": 4, "spacing": 1.0},
}

ALIASES = {
    "line": "front",
    "row": "front",
    "abreast": "front",
    "file": "column",
    "wedge": "v",
    "ring": "closed-line",
    "circle": "closed-line",
    "fig5": "triangle",
    "inverted_v": "inverted-v",
    "inverted_j": "inverted-j",
    "closed_line": "closed-line",
    "branched_v": "branched-v",
    "two_leader": "two-leader",
    "nearest-slot": "nearest",
    "tree": "nearest",
}


def canonical(name: str, table: dict[str, Any], what: str) -> str:
    """Resolve aliases and case; raise :class:`TemplateError` with the closest name."""
    import difflib

    if not isinstance(name, str):
        raise TemplateError("template", f"expected a {what} name, got {name!r}")
    key = name.strip().lower().replace(" ", "-")
    key = ALIASES.get(key, key)
    if key in table:
        return key
    close = difflib.get_close_matches(key, list(table), n=1)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    raise TemplateError(
        "template", f"unknown {what} {name!r}{hint} (expected one of {', '.join(table)})"
    )


def shape_slots(
    name: str, count: int | None = None, *, spacing: float = 1.0, **params: Any
) -> np.ndarray:
    """Slots of a named shape as an ``(n, 2)`` array; robot 0 (the leader) at the origin."""
    key = canonical(name, SHAPES, "formation template")
    unknown = sorted(set(params) - set(SHAPE_PARAMS[key]))
    if unknown:
        allowed = ", ".join(("count", "spacing", *SHAPE_PARAMS[key]))
        raise TemplateError(
            unknown[0], f"shape '{key}' takes no parameter '{unknown[0]}' (allowed: {allowed})"
        )
    if (
        isinstance(spacing, bool)
        or not isinstance(spacing, int | float)
        or not math.isfinite(spacing)
        or spacing <= 0
    ):
        raise TemplateError("spacing", f"expected a positive spacing in metres, got {spacing!r}")
    slots = SHAPES[key](count, float(spacing), **params)
    slots = np.asarray(slots, dtype=float).reshape(-1, 2)
    placed: np.ndarray = slots - slots[0]
    return placed


# --------------------------------------------------------------------------- follow graphs
def _nearest_lower(
    slots: np.ndarray, k: int, depth: list[int], want: int = 2
) -> list[tuple[float, int]]:
    """The ``want`` nearest lower-index robots as (distance, index); among equal
    distances the shallowest in the tree so far, then the highest index."""
    if k == 0:
        return []
    d = np.round(np.hypot(*(slots[:k] - slots[k]).T), 9)
    dep = np.asarray(depth[:k])
    idx = np.arange(k)
    order = np.lexsort((-idx, dep, d))[:want]
    return [(float(d[j]), int(j)) for j in order]


#: formations up to this size search their nearest lower-index slots by brute force
#: (O(n^2) time, n <= 4096); larger ones through one k-d tree (O(n log n))
BRUTE_FORCE_MAX = 4096
#: the most follow records the 'complete' template may produce (n (n - 1) / 2)
MAX_COMPLETE_RECORDS = 1_000_000
#: neighbours asked of the tree per slot, then for the slots they did not settle (a
#: slot of a grid is settled by its 8 nearest; the answer does not depend on the probes)
_PROBES = (8, 16, 96)


def _rounded_distance(slots: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    # the exact expression of _nearest_lower, so both searches rank by the same numbers
    diff = slots[cols] - slots[rows]
    out: np.ndarray = np.round(np.hypot(diff[..., 0], diff[..., 1]), 9)
    return out


def _settle(
    slots: np.ndarray, rows: np.ndarray, probe: int, want: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The candidates of ``rows`` among their ``probe`` nearest slots: (sure (M,),
    keep (M, probe), rounded distances, indices). A row is sure when every lower-index
    slot that ties the ``want``-th smallest rounded distance is among them: the
    farthest slot probed lies beyond that distance (by more than the rounding), or
    every lower-index slot was probed."""
    from scipy.spatial import cKDTree

    n = len(slots)
    m = min(probe, n)
    found = cKDTree(slots).query(slots[rows], k=m)
    dist = np.asarray(found[0], dtype=float).reshape(len(rows), m)
    idx = np.asarray(found[1], dtype=np.int64).reshape(len(rows), m)
    valid = idx < rows[:, None]
    d = np.where(valid, _rounded_distance(slots, rows[:, None], np.minimum(idx, n - 1)), np.inf)
    count = valid.sum(axis=1)
    kth = min(want, m) - 1
    t = np.where(count >= want, np.partition(d, kth, axis=1)[:, kth], np.inf)
    reach = dist[:, -1]
    sure = (count == rows) | ((count >= want) & (reach > t + 1e-9 + np.abs(t) * 1e-12))
    return sure, valid & (d <= t[:, None]), d, idx


def _lower_ties(slots: np.ndarray, want: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For every k, the lower-index slots j whose rounded distance is at most the
    ``want``-th smallest (so every slot :func:`_nearest_lower` could pick, ties
    included), in compressed rows: ``(ptr (n+1,), distances, indices)``, each row
    ordered by distance, then by index from the highest.

    One k-d tree over all slots answers each slot's nearest neighbours; a slot whose
    probe cannot rule out a tie beyond the probed neighbours asks for more, then
    falls back to the full search over the slots before it.
    """
    n = len(slots)
    rows_d: list[np.ndarray] = []
    rows_i: list[np.ndarray] = []
    rows_k: list[np.ndarray] = []
    todo = np.arange(n)
    for probe in _PROBES:
        if not len(todo):
            break
        sure, keep, d, idx = _settle(slots, todo, probe, want)
        r, c = np.nonzero(keep[sure])
        rows_k.append(todo[sure][r])
        rows_d.append(d[sure][r, c])
        rows_i.append(idx[sure][r, c])
        todo = todo[~sure]
    for k in todo.tolist():  # the full search, as _nearest_lower's
        d = np.round(np.hypot(*(slots[:k] - slots[k]).T), 9)
        j = np.arange(k)
        keep = d <= d[np.argsort(d)[min(want, k) - 1]]
        rows_k.append(np.full(int(keep.sum()), k))
        rows_d.append(d[keep])
        rows_i.append(j[keep])
    kk = np.concatenate(rows_k) if rows_k else np.zeros(0, dtype=np.int64)
    dd = np.concatenate(rows_d) if rows_d else np.zeros(0)
    ii = np.concatenate(rows_i).astype(np.int64) if rows_i else np.zeros(0, dtype=np.int64)
    order = np.lexsort((-ii, dd, kk))
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(kk, minlength=n), out=ptr[1:])
    return ptr, dd[order], ii[order]


def _graph_chain(slots: np.ndarray, heads: set[int], **kw: Any) -> list[list[int]]:
    return [[] if k in heads else [k - 1] for k in range(len(slots))]


def _graph_nearest(slots: np.ndarray, heads: set[int], **kw: Any) -> list[list[int]]:
    return _graph_two(slots, heads, ratio=None)


def _graph_two(
    slots: np.ndarray, heads: set[int], ratio: float | None = 1.25, **kw: Any
) -> list[list[int]]:
    if ratio is not None and (
        isinstance(ratio, bool) or not isinstance(ratio, int | float) or not ratio >= 1
    ):
        raise TemplateError("ratio", f"expected a ratio >= 1, got {ratio!r}")
    n = len(slots)
    if n <= BRUTE_FORCE_MAX:
        out: list[list[int]] = []
        depth: list[int] = []
        for k in range(n):
            if k in heads:
                out.append([])
                depth.append(0)
                continue
            near = _nearest_lower(slots, k, depth)
            pick = [near[0][1]]
            if ratio is not None and len(near) > 1 and near[1][0] <= ratio * near[0][0] + 1e-9:
                pick.append(near[1][1])
            out.append(pick)
            depth.append(1 + max(depth[j] for j in pick))
        return out
    return _graph_two_large(slots, heads, ratio)


def _graph_two_large(slots: np.ndarray, heads: set[int], ratio: float | None) -> list[list[int]]:
    """:func:`_graph_two` over the candidates of :func:`_lower_ties`: the same order
    as :func:`_nearest_lower` (distance, then the shallowest, then the highest index)."""
    p, dd, ii = _lower_ties(slots)
    ptr, dist, idx = p.tolist(), dd.tolist(), ii.tolist()
    n = len(slots)
    out: list[list[int]] = []
    depth = [0] * n
    for k in range(n):
        if k in heads:
            out.append([])
            continue
        a, b = ptr[k], ptr[k + 1]
        if b - a == 1 or dist[a] < dist[a + 1] and (b - a == 2 or dist[a + 1] < dist[a + 2]):
            # no tie decides the first two: the rows are ordered by distance already
            near = list(range(a, min(b, a + 2)))
        else:
            near = sorted(range(a, b), key=lambda i: (dist[i], depth[idx[i]], -idx[i]))[:2]
        pick = [idx[near[0]]]
        if ratio is not None and len(near) > 1 and dist[near[1]] <= ratio * dist[near[0]] + 1e-9:
            pick.append(idx[near[1]])
        out.append(pick)
        depth[k] = 1 + max(depth[j] for j in pick)
    return out


def _graph_complete(slots: np.ndarray, heads: set[int], **kw: Any) -> list[list[int]]:
    n = len(slots)
    if n * (n - 1) // 2 > MAX_COMPLETE_RECORDS:
        raise TemplateError(
            "template",
            f"follow graph 'complete' on {n} robots gives {n * (n - 1) // 2} follow records; "
            f"at most {MAX_COMPLETE_RECORDS} (about {int((2 * MAX_COMPLETE_RECORDS) ** 0.5)} "
            "robots): use 'nearest' or 'two-leader' for large formations",
        )
    return [[] if k in heads else list(range(k)) for k in range(len(slots))]


def _graph_triangle(slots: np.ndarray, heads: set[int], **kw: Any) -> list[list[int]]:
    if len(slots) != 6:
        raise TemplateError("template", f"follow graph 'triangle' needs 6 robots, got {len(slots)}")
    return [[], [0], [0], [1], [1, 2], [2]]


GRAPHS: dict[str, Callable[..., list[list[int]]]] = {
    "chain": _graph_chain,
    "nearest": _graph_nearest,
    "two-leader": _graph_two,
    "complete": _graph_complete,
    "triangle": _graph_triangle,
}
GRAPH_PARAMS = {
    "chain": (),
    "nearest": (),
    "two-leader": ("ratio",),
    "complete": (),
    "triangle": (),
}


def follow_graph(
    name: str, slots: np.ndarray, *, group_leaders: Sequence[int] = (0,), **params: Any
) -> list[list[int]]:
    """Leader indices of each robot under a named follow-graph template.

    Leaders always have lower indices, so the result is acyclic by construction.
    ``group_leaders`` are indices that follow nobody (index 0 always does).
    """
    key = canonical(name, GRAPHS, "follow template")
    unknown = sorted(set(params) - set(GRAPH_PARAMS[key]))
    if unknown:
        raise TemplateError(
            unknown[0], f"follow template '{key}' takes no parameter '{unknown[0]}'"
        )
    n = len(slots)
    heads = {0}
    for g in group_leaders:
        if isinstance(g, bool) or not isinstance(g, int) or not 0 <= g < n:
            raise TemplateError("group_leaders", f"expected robot indices 0..{n - 1}, got {g!r}")
        heads.add(int(g))
    return GRAPHS[key](np.asarray(slots, dtype=float), heads, **params)


# --------------------------------------------------------------------------- poses, records
def initial_poses(
    slots: np.ndarray,
    origin: Sequence[float] = (0.0, 0.0),
    heading: float = 0.0,
    *,
    jitter: float = 0.0,
    heading_jitter: float = 0.0,
    seed: int = 0,
) -> list[tuple[float, float, float]]:
    """World poses ``(x, y, heading_deg)`` placing the formation with robot 0 at ``origin``.

    ``jitter`` (m) and ``heading_jitter`` (deg) are half-widths of uniform perturbations
    drawn from ``numpy.random.default_rng(seed)``; robot 0 is perturbed too. The rows of
    :func:`initial_pose_array` as tuples.
    """
    arr = initial_pose_array(
        slots, origin, heading, jitter=jitter, heading_jitter=heading_jitter, seed=seed
    )
    return [(x, y, h) for x, y, h in arr.tolist()]


def initial_pose_array(
    slots: np.ndarray,
    origin: Sequence[float] = (0.0, 0.0),
    heading: float = 0.0,
    *,
    jitter: float = 0.0,
    heading_jitter: float = 0.0,
    seed: int = 0,
) -> np.ndarray:
    """:func:`initial_poses` as an ``(n, 3)`` array (no Python object per robot)."""
    slots = np.asarray(slots, dtype=float)
    h = math.radians(heading)
    c, s = math.cos(h), math.sin(h)
    rel = slots - slots[0]
    xy = np.column_stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]])
    xy += np.asarray(origin, dtype=float)
    heads = np.full(len(slots), float(heading))
    if jitter or heading_jitter:
        rng = np.random.default_rng(seed)
        xy += rng.uniform(-jitter, jitter, size=xy.shape) if jitter else 0.0
        heads += (
            rng.uniform(-heading_jitter, heading_jitter, size=heads.shape)
            if heading_jitter
            else 0.0
        )
    # round_nm once per distinct coordinate (a grid has rows + cols of them)
    vals, inv = np.unique(np.column_stack([xy, heads]).ravel(), return_inverse=True)
    rounded = np.array([_r(v) for v in vals.tolist()], dtype=float)
    out: np.ndarray = rounded[np.asarray(inv).reshape(-1)].reshape(-1, 3)
    return out


def round_nm(v: float) -> float:
    """Round away float noise so files read well (nanometre resolution; no -0.0)."""
    out = round(float(v), 9)
    return 0.0 if out == 0 else out


_r = round_nm


def offset_of(follower_slot: Sequence[float], leader_slot: Sequence[float]) -> tuple[float, float]:
    """``(distance m, angle deg)`` of the follower's slot in its leader's frame."""
    dx = float(follower_slot[0]) - float(leader_slot[0])
    dy = float(follower_slot[1]) - float(leader_slot[1])
    return _r(math.hypot(dx, dy)), _r(math.degrees(math.atan2(dy, dx)))


def follow_records(
    slots: np.ndarray, leaders: Sequence[Sequence[int]], ids: Sequence[int] | None = None
) -> list[list[dict[str, Any]]]:
    """Follow records ``{robot, distance, angle}`` derived from the slots: the rows of
    :func:`follow_arrays` as mappings."""
    n = len(slots)
    ids = list(range(n)) if ids is None else [int(i) for i in ids]
    ptr, lead, dist, ang = follow_arrays(slots, leader_rows(leaders))
    ptr_l, lead_l, dist_l, ang_l = ptr.tolist(), lead.tolist(), dist.tolist(), ang.tolist()
    return [
        [{"robot": ids[lead_l[e]], "distance": dist_l[e], "angle": ang_l[e]}
         for e in range(ptr_l[k], ptr_l[k + 1])]
        for k in range(n)
    ]


def leader_rows(leaders: Sequence[Sequence[int]]) -> tuple[np.ndarray, np.ndarray]:
    """A follow graph as compressed rows ``(ptr (n+1,), leader indices (E,))``: robot k
    follows ``leaders[ptr[k]:ptr[k + 1]]``."""
    counts = np.fromiter((len(ls) for ls in leaders), dtype=np.int64, count=len(leaders))
    ptr = np.zeros(len(leaders) + 1, dtype=np.int64)
    np.cumsum(counts, out=ptr[1:])
    lead = np.fromiter((j for ls in leaders for j in ls), dtype=np.int64, count=int(ptr[-1]))
    return ptr, lead


def follow_arrays(
    slots: np.ndarray, rows: tuple[np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The follow records of a graph in compressed rows (:func:`leader_rows`) as arrays
    ``(ptr, leader indices, distance m, angle deg)``, each :func:`offset_of` its two slots.

    The offsets are worked out once per distinct slot difference (a grid of a million
    robots has a handful), which gives the same numbers since the differences are exact
    float subtractions either way.
    """
    slots = np.asarray(slots, dtype=float)
    ptr, lead = rows
    f = np.repeat(np.arange(len(slots)), np.diff(ptr))
    diff = np.ascontiguousarray(slots[f] - slots[lead])
    # distinct by their bits: -0.0 and 0.0 give angles of -180 and 180 degrees
    bits = diff.view(np.int64)
    uniq, inv = np.unique(bits, axis=0, return_inverse=True) if len(diff) else (bits, f)
    offsets = np.array([offset_of(u, (0.0, 0.0)) for u in uniq.view(np.float64).tolist()],
                       dtype=float).reshape(-1, 2)
    inv = np.asarray(inv, dtype=np.int64).reshape(-1)
    return ptr, lead, offsets[inv, 0], offsets[inv, 1]


def build_robots(
    slots: np.ndarray,
    leaders: Sequence[Sequence[int]],
    *,
    ids: Sequence[int] | None = None,
    origin: Sequence[float] = (0.0, 0.0),
    heading: float = 0.0,
    jitter: float = 0.0,
    heading_jitter: float = 0.0,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Plain-model robot mappings (``id``, ``pose``, ``follow``) for a shape and graph."""
    n = len(slots)
    ids = list(range(n)) if ids is None else [int(i) for i in ids]
    poses = initial_poses(
        slots, origin, heading, jitter=jitter, heading_jitter=heading_jitter, seed=seed
    )
    recs = follow_records(slots, leaders, ids)
    return [{"id": ids[k], "pose": list(poses[k]), "follow": recs[k]} for k in range(n)]
