"""Goal paths in the engine: planned waypoints in the position-speed tables, replanned
and slowed down between ticks (docs/model.md, "Goal-directed navigation").

The compiled tick knows nothing of goals: a leader with a ``goal`` path follows
position-speed rows like any other. Each plan is stored three times in that robot's
rows, at the goal speeds, at the slowed speeds and at speed 0 (waiting; "blocks"), each
ending in a park row that asks for no motion. Between ticks :func:`between_ticks`, a
pure function of the model, the state and the tick's
:class:`~robosquad.engine.state.StepInfo`, may

* replan: a replica's leader has seen an obstacle it did not know that cuts the rest of
  its plan (what it knows is what any robot of its group has seen); the new plan's
  copies are appended to the rows and that replica's ``seg_index`` jumps to it.
  Replicas share the rows and differ only in where they point;
* skip a waypoint the leader has passed beside (it would circle it);
* slow down, wait or speed up: the replica's ``seg_index`` moves to the same waypoint
  of another copy.

So the tick stays pure and compiled, and a replica's run stays that of a lone run.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..scenario.model import Scenario
from ..scenario.navigation import (
    GoalSetup,
    PlanningError,
    blocks,
    follower_lags,
    frame_flips,
    narrowing_events,
    remainders,
    turn_errors,
)
from .goals import Block, Navigation, plan_blocks

if TYPE_CHECKING:
    from .model import Model
    from .state import State, StepInfo

__all__ = ["between_ticks", "frame_headings", "frame_leaders", "frame_turns", "path_tables",
           "planned_routes", "run_events", "with_path_tables"]


@dataclass(frozen=True)
class _Rows:
    """One goal leader's rows as tables (row k of its position-speed table): the block
    that holds it (an index into the setup's blocks), the waypoint it stands for (``off``,
    ``npts`` of its plan: ``off == npts`` is the park row), the block's level and where its
    plan's first copy starts, the waypoint and the next one of the same goal (NaN where
    there is none), and the speed the row asks (GoalSetup.asked_speed)."""

    blocks: tuple[Block, ...]
    block: np.ndarray
    off: np.ndarray
    npts: np.ndarray
    level: np.ndarray
    first: np.ndarray
    size: np.ndarray
    w: np.ndarray  # (S, 2)
    nxt: np.ndarray  # (S, 2)
    asked: np.ndarray

    @staticmethod
    def of(setup: GoalSetup, blocks_: tuple[Block, ...]) -> _Rows:
        return _Rows.extended(None, setup, blocks_)

    @staticmethod
    def extended(old: _Rows | None, setup: GoalSetup, blocks_: tuple[Block, ...]) -> _Rows:
        """The tables of ``blocks_``, those of ``old`` (its blocks the first of them)
        kept and the later blocks' rows appended."""
        lo = len(old.blocks) if old is not None else 0
        top = len(old.block) if old is not None else 0
        cols: dict[str, list[Any]] = {n: [] for n in
                                      ("block", "off", "npts", "level", "first", "size",
                                       "w", "nxt", "asked")}
        for j in range(lo, len(blocks_)):
            b = blocks_[j]
            if b.start != top:
                raise ValueError(f"navigation: block {j} starts at row {b.start}, expected "
                                 f"{top} (blocks follow each other)")
            p, m = b.plan, b.size
            n = m - 1
            cols["block"].append(np.full(m, j))
            cols["off"].append(np.arange(m))
            cols["npts"].append(np.full(m, n))
            cols["level"].append(np.full(m, b.level))
            cols["first"].append(np.full(m, b.copy_start(0)))
            cols["size"].append(np.full(m, m))
            w = np.full((m, 2), np.nan)
            nxt = np.full((m, 2), np.nan)
            asked = np.zeros(m)
            for o in range(n):
                w[o] = p.points[o]
                if o + 1 < n and p.goal_of[o + 1] == p.goal_of[o]:
                    nxt[o] = p.points[o + 1]
                asked[o] = setup.asked_speed(p, o, b.level)
            cols["w"].append(w)
            cols["nxt"].append(nxt)
            cols["asked"].append(asked)
            top += m
        if old is not None and not cols["block"]:
            return dataclasses.replace(old, blocks=blocks_)
        parts = {}
        for name, new in cols.items():
            have = [getattr(old, name)] if old is not None else []
            empty = np.zeros((0, 2)) if name in ("w", "nxt") else np.zeros(0)
            parts[name] = np.concatenate([*have, *new]) if (have or new) else empty
        for name in ("block", "off", "npts", "level", "first", "size"):
            parts[name] = parts[name].astype(np.intp)
        return _Rows(blocks_, **parts)


@dataclass(frozen=True)
class _Arrays:
    """A goal leader's navigation as arrays, each beside the Navigation field value it
    was taken from (used while that is the same object): its rows' tables, what each
    replica knows (R, K mask), each replica's frame (heading, reversed) and the time its
    last wait began."""

    rows: _Rows
    known: tuple[frozenset[int], ...]
    known_mask: np.ndarray
    frames: tuple[tuple[float, bool], ...]
    phi: np.ndarray
    flip: np.ndarray
    waits: tuple[float, ...]
    wait: np.ndarray


def _arrays(nav: Navigation, si: int, replicas: int) -> _Arrays:
    """Setup ``si``'s :class:`_Arrays`: those ``nav`` carries, where they were taken from
    its fields as they are, else (a checkpoint's navigation, a new one) taken afresh."""
    setup = nav.setups[si]
    old: _Arrays | None = nav.derived[si] if nav.derived is not None else None
    blocks_, known = nav.blocks[si], nav.known[si]
    frames = nav.frames[si] if nav.frames else ()
    waits = nav.waits[si] if nav.waits else (-math.inf,) * replicas
    if old is not None and old.rows.blocks is blocks_:
        rows = old.rows
    elif old is not None and old.rows.blocks == blocks_[:len(old.rows.blocks)]:
        rows = _Rows.extended(old.rows, setup, blocks_)
    else:
        rows = _Rows.of(setup, blocks_)
    if old is not None and old.known is known:
        mask = old.known_mask
    else:
        mask = np.zeros((len(known), len(setup.polygons)), dtype=bool)
        for r, k in enumerate(known):
            mask[r, sorted(k)] = True
    if old is not None and old.frames is frames:
        phi, flip = old.phi, old.flip
    else:
        phi = np.array([f[0] for f in frames], dtype=float)
        flip = np.array([f[1] for f in frames], dtype=bool)
    if old is not None and old.waits is waits:
        wait = old.wait
    else:
        wait = np.array(waits, dtype=float)
    return _Arrays(rows, known, mask, frames, phi, flip, waits, wait)


def _slots_blocked(setup: GoalSetup, x: np.ndarray, y: np.ndarray, on: np.ndarray,
                   phi: np.ndarray, known: tuple[frozenset[int], ...], j: int) -> bool:
    """GoalSetup.slots_blocked for row ``j`` of the replicas ``on`` (the leader at ``x``,
    ``y`` of that replica, its footprint heading ``phi[j]``)."""
    r = int(on[j])
    return setup.slots_blocked(float(x[r]), float(y[r]), float(phi[j]), known[r])


def between_ticks(model: Model, state: State, info: StepInfo) -> tuple[Model, State]:
    """Replans and speed changes of the goal leaders after a tick (pure: new objects).

    Array passes over the replicas for what every tick decides (the waypoint passed
    beside, the turn still to make, the group's frame, the pace), each the scalar rule's
    own arithmetic (scenario.navigation's ``*_rows``, ``frames_next``, ``turn_errors``);
    Python per replica only where something happens: a replica whose group may have seen
    an obstacle it did not know (then a replan), whose waypoint may be passed, whose
    followers' slots may be blocked. Fields that did not change are the same objects in
    the new navigation."""
    nav: Navigation | None = getattr(model, "nav", None)
    if nav is None:
        return model, state
    team = model.team
    R = state.replicas
    now = state.step * team.dt
    seg_index = state.seg_index.copy()
    seg_start = state.seg_start.copy()
    added: dict[int, list[np.ndarray]] = {}  # robot -> rows appended this time
    counts = team.seg_count.copy()
    desired = info.desired_point
    visible = info.leader_visible & team.primary_edges
    out_blocks, out_known, out_waits, out_frames, out_arrays = [], [], [], [], []
    for si, setup in enumerate(nav.setups):
        a = _arrays(nav, si, R)
        blocks_, known = nav.blocks[si], nav.known[si]
        rows = a.rows
        i = setup.index
        k = seg_index[:, i].astype(np.intp)
        act = rows.off[k] < rows.npts[k]  # a replica at its park row has reached its goal
        on = np.flatnonzero(act)
        if not on.size:
            out_blocks.append(blocks_)
            out_known.append(known)
            out_waits.append(a.waits)
            out_frames.append(a.frames)
            out_arrays.append(a)
            continue
        x, y = state.x[:, i], state.y[:, i]
        theta, v = state.theta[:, i], state.v[:, i]
        group = setup.members
        gfr = setup.group_frame
        # the footprint is placed in the group's frame where it has one
        phi = a.phi if gfr else theta
        flip = a.flip.copy() if gfr else np.zeros(R, dtype=bool)
        # ---- the rare events, replica by replica: an obstacle newly seen, a replan
        new_blocks: list[Block] = []
        known_l: list[frozenset[int]] | None = None
        mask = a.known_mask
        maybe = setup.maybe_seen(~a.known_mask[on], state.x[on][:, group],
                                 state.y[on][:, group])
        for r in on[maybe].tolist():
            kn = known[r]
            seen = setup.newly_seen(kn, state.x[r, group], state.y[r, group])
            if not seen:
                continue
            if known_l is None:
                known_l, mask = list(known), mask.copy()
            kn = known_l[r] = kn | seen
            mask[r, sorted(seen)] = True
            kr = int(k[r])
            b = blocks_[rows.block[kr]]  # its row is one of the blocks it started the tick in
            off = kr - b.start
            xr, yr = float(x[r]), float(y[r])
            rest = b.plan.points[off:]
            p = None
            if setup.replan and blocks(rest, (xr, yr), setup.region(seen)):
                try:
                    p = setup.route((xr, yr), b.plan.goal_of[off], kn, float(phi[r]))
                except PlanningError:
                    # no way round what it now knows: it keeps its plan (and its avoid
                    # behavior meets the obstacle), rather than stopping the run
                    p = None
            if p is not None:
                copies = plan_blocks(int(counts[i]), p, int(state.step), (xr, yr), r)
                new_blocks += copies
                added.setdefault(i, []).extend(setup.rows(p, lv) for lv in range(3))
                counts[i] += 3 * copies[0].size
                k[r] = copies[b.level].start
                seg_start[r, i] = now
                if gfr:  # a replan turns the frame round, or not (GoalSetup.frame_next)
                    flip[r] = frame_flips((xr, yr), p.points[0], float(phi[r]))
        if new_blocks:
            blocks_ = blocks_ + tuple(new_blocks)
            rows = _Rows.extended(rows, setup, blocks_)
        if known_l is not None:
            known = tuple(known_l)
        # ---- passed beside its waypoint: it would circle it
        w, nxt = rows.w[k[on]], rows.nxt[k[on]]
        near = setup.passed_near(x[on], y[on], w, nxt)
        for j in np.flatnonzero(near).tolist():
            r = int(on[j])
            kr = int(k[r])
            b = blocks_[rows.block[kr]]
            if setup.passed(float(x[r]), float(y[r]), b.plan, kr - b.start, known[r]):
                k[r] += 1
                seg_start[r, i] = now
        # ---- the turn, the frame and the pace, in arrays
        ko = k[on]
        px, py = rows.w[ko, 0], rows.w[ko, 1]
        xo, yo, to = x[on], y[on], theta[on]
        turn = turn_errors(xo, yo, to, px, py)
        frames = a.frames
        if gfr:
            phi_on = setup.frames_next(a.phi[on], flip[on], to, v[on], team.dt, xo, yo,
                                       px, py, rows.asked[ko], turn)
            phi = a.phi.copy()
            phi[on] = phi_on
            frames = tuple(zip(phi.tolist(), flip.tolist(), strict=True))
            swinging = setup.frames_swinging(phi_on, flip[on], to)
        else:
            phi_on = to
            swinging = np.zeros(len(on), dtype=bool)
        lags = follower_lags(desired[on], visible[on], team.edge_follower, setup.followers)
        level_now = rows.level[ko]
        waited = now - a.wait[on]

        blocked = functools.partial(_slots_blocked, setup, x, y, on, phi_on, known)
        level = setup.pace_rows(level_now, lags, turn, waited, swinging, blocked)
        wait, waits = a.wait, a.waits
        starts = (level == 2) & (level_now != 2)
        if starts.any() or not nav.waits:
            wait = a.wait.copy()
            wait[on[starts]] = now
            waits = tuple(wait.tolist())
        moved = level != level_now
        ko = np.where(moved, rows.first[ko] + level * rows.size[ko] + rows.off[ko], ko)
        k[on] = ko
        seg_index[:, i] = k
        out_blocks.append(blocks_)
        out_known.append(known)
        out_waits.append(waits)
        out_frames.append(frames)
        out_arrays.append(_Arrays(rows, known, mask, frames, phi if gfr else a.phi,
                                  flip if gfr else a.flip, waits, wait))
    new_nav = Navigation(nav.setups, tuple(out_blocks), tuple(out_known), tuple(out_waits),
                         tuple(out_frames), tuple(out_arrays))
    if added:
        model = _with_rows(model, added, counts)
    model = dataclasses.replace(model, nav=new_nav)
    return model, dataclasses.replace(state, seg_index=seg_index, seg_start=seg_start)


def frame_turns(model: Model, state: State) -> np.ndarray:
    """(R, N): how far each robot's radio messages turn its compass heading, the
    group's formation frame less its leader's heading at the leader of a ``path.frame:
    group`` path (docs/model.md, "The group's frame"), 0 elsewhere; read by the tick's
    radio percepts (engine.kernels.communicated) when some group has that frame."""
    out = np.zeros(state.x.shape)
    nav: Navigation | None = getattr(model, "nav", None)
    if nav is None or not nav.frames:
        return out
    for si, (setup, per) in enumerate(zip(nav.setups, nav.frames, strict=True)):
        if per:
            i = setup.index
            out[:, i] = remainders(_headings(nav, si) - state.theta[:, i])
    return out


def _headings(nav: Navigation, si: int) -> np.ndarray:
    """(R,): setup ``si``'s frame headings, from the arrays ``nav`` carries where they are
    those of its frames."""
    per = nav.frames[si]
    d = nav.derived[si] if nav.derived is not None else None
    if d is not None and d.frames is per:
        return np.asarray(d.phi, dtype=float)
    return np.array([phi for phi, _flip in per], dtype=float)


def frame_leaders(model: Model) -> tuple[int, ...]:
    """The robots (indices) that lead a group steering by the group's own formation
    frame (``path.frame: group``, or ``auto`` choosing it; docs/model.md, "The group's
    frame"), in the order of the navigation setups; empty when no group does."""
    nav: Navigation | None = getattr(model, "nav", None)
    if nav is None or not nav.frames:
        return ()
    return tuple(s.index for s, per in zip(nav.setups, nav.frames, strict=True) if per)


def frame_headings(model: Model, out: np.ndarray) -> None:
    """Write into ``out`` (R, S) the heading (radians, world frame) of each replica's
    formation frame of each group of :func:`frame_leaders`: the direction the group's
    shape faces, its slots placed about the leader turned by it (the heading its radio
    messages carry, :func:`frame_turns`); reversed (``flip``) it points against the
    leader's heading, and the heading is still the shape's."""
    nav: Navigation | None = getattr(model, "nav", None)
    if nav is None or not nav.frames:
        return
    col = 0
    for si, per in enumerate(nav.frames):
        if per:
            out[:, col] = _headings(nav, si)
            col += 1


def _with_rows(model: Model, added: dict[int, list[np.ndarray]], counts: np.ndarray) -> Model:
    """The model with rows appended to some robots' position-speed tables."""
    team = model.team
    n, s_old, _ = team.seg.shape
    s_new = max(s_old, int(counts.max()))
    seg = np.zeros((n, s_new, 3))
    seg[:, :s_old] = team.seg
    end = np.full((n, s_new), np.inf)
    end[:, :s_old] = team.seg_end_time
    for i, rows in added.items():
        block = np.concatenate(rows)
        lo = int(team.seg_count[i])
        seg[i, lo:lo + len(block)] = block
    team = dataclasses.replace(team, seg=seg, seg_count=counts, seg_end_time=end)
    arrays = model.arrays.replace(
        seg=np.ascontiguousarray(seg), seg_count=np.ascontiguousarray(counts, dtype=np.int64),
        seg_end=np.ascontiguousarray(end))
    return dataclasses.replace(model, team=team, arrays=arrays)


def path_tables(model: Model) -> dict[str, Any] | None:
    """What replanning changes in a model (the path tables and the navigation
    bookkeeping), for a checkpoint; None without goal paths."""
    if getattr(model, "nav", None) is None:
        return None
    t = model.team
    return {"seg": t.seg.copy(), "seg_count": t.seg_count.copy(),
            "seg_end_time": t.seg_end_time.copy(), "path_mode": t.path_mode.copy(),
            "nav": model.nav}


def with_path_tables(model: Model, tables: dict[str, Any]) -> Model:
    """``model`` with the path tables and navigation of :func:`path_tables` put back."""
    seg = np.asarray(tables["seg"], dtype=float)
    count = np.asarray(tables["seg_count"], dtype=np.int64)
    end = np.asarray(tables["seg_end_time"], dtype=float)
    mode = np.asarray(tables["path_mode"], dtype=np.int64)
    team = dataclasses.replace(model.team, seg=seg, seg_count=count, seg_end_time=end,
                               path_mode=mode)
    arrays = model.arrays.replace(
        seg=np.ascontiguousarray(seg), seg_count=np.ascontiguousarray(count),
        seg_end=np.ascontiguousarray(end), mode=np.ascontiguousarray(mode))
    nav: Navigation | None = tables["nav"]
    return dataclasses.replace(model, team=team, arrays=arrays, nav=nav)


def planned_routes(model: Model, replica: int = 0) -> list[tuple[int, int, np.ndarray]]:
    """Every plan a replica's goal leaders followed, in the order they were made:
    ``(robot index, tick planned, (k, 2) polyline from where the leader stood)``; the
    first plans at tick 0, then each replan (for drawing: snapshots and exports)."""
    nav: Navigation | None = getattr(model, "nav", None)
    if nav is None:
        return []
    out = []
    for setup, blocks_ in zip(nav.setups, nav.blocks, strict=True):
        for b in blocks_:
            if b.slowed or b.replica not in (-1, replica):
                continue
            pts = np.array([b.origin, *b.plan.points], dtype=float)
            out.append((setup.index, b.tick, pts))
    return out


def run_events(sc: Scenario) -> list[Any]:
    """The events a run schedules: the scenario's, then the formation events of groups
    that pass a narrow part as a column (scenario.navigation.narrowing_events)."""
    if not sc.has_goal_paths():
        return list(sc.events)
    return [*sc.events, *narrowing_events(sc)]
