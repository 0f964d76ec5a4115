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
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ..scenario.model import Scenario
from ..scenario.navigation import (
    PlanningError,
    blocks,
    follower_lags,
    narrowing_events,
    turn_error,
)
from .goals import Navigation, plan_blocks

if TYPE_CHECKING:
    from .model import Model
    from .state import State, StepInfo

__all__ = ["between_ticks", "frame_headings", "frame_leaders", "frame_turns", "path_tables",
           "planned_routes", "run_events", "with_path_tables"]


def between_ticks(model: Model, state: State, info: StepInfo) -> tuple[Model, State]:
    """Replans and speed changes of the goal leaders after a tick (pure: new objects)."""
    nav: Navigation | None = getattr(model, "nav", None)
    if nav is None:
        return model, state
    team = model.team
    now = state.step * team.dt
    seg_index = state.seg_index.copy()
    seg_start = state.seg_start.copy()
    all_blocks = [list(b) for b in nav.blocks]
    known = [list(k) for k in nav.known]
    waits = [list(w) for w in nav.waits] if nav.waits else [
        [-math.inf] * state.replicas for _ in nav.setups]
    frames = [list(f) for f in nav.frames] if nav.frames else [[] for _ in nav.setups]
    added: dict[int, list[np.ndarray]] = {}  # robot -> rows appended this time
    counts = team.seg_count.copy()
    desired = info.desired_point
    for si, setup in enumerate(nav.setups):
        i = setup.index
        # what each follower reports of its lag, for every replica in one pass
        lag_rows = follower_lags(desired, info.leader_visible & team.primary_edges,
                                 team.edge_follower, setup.followers)
        for r in range(state.replicas):
            k = int(seg_index[r, i])
            b = next(b for b in all_blocks[si] if b.holds(k))
            off = k - b.start
            if off >= len(b.plan.points):
                continue  # at its park row: the last goal is reached
            x, y = float(state.x[r, i]), float(state.y[r, i])
            theta = float(state.theta[r, i])
            # the footprint is placed in the group's frame where it has one
            phi, flip = frames[si][r] if setup.group_frame else (theta, False)
            first = None  # a replan's first waypoint
            group = setup.members
            seen = setup.newly_seen(known[si][r], state.x[r, group], state.y[r, group])
            if seen:
                known[si][r] = known[si][r] | seen
                rest = b.plan.points[off:]
                p = None
                if setup.replan and blocks(rest, (x, y), setup.region(seen)):
                    try:
                        p = setup.route((x, y), b.plan.goal_of[off], known[si][r], phi)
                    except PlanningError:
                        # no way round what it now knows: it keeps its plan (and its
                        # avoid behavior meets the obstacle), rather than stopping the run
                        p = None
                if p is not None:
                    copies = plan_blocks(int(counts[i]), p, int(state.step), (x, y), r)
                    all_blocks[si] += copies
                    added.setdefault(i, []).extend(setup.rows(p, lv) for lv in range(3))
                    counts[i] += 3 * copies[0].size
                    b, off = copies[b.level], 0
                    seg_start[r, i] = now
                    first = p.points[0]
            if setup.passed(x, y, b.plan, off, known[si][r]):  # it would circle that waypoint
                off += 1
                seg_start[r, i] = now
            lags = lag_rows[r].tolist()
            turn = turn_error(x, y, theta, b.plan.points[off])
            if setup.group_frame:
                phi, flip = setup.frame_next(phi, flip, theta, float(state.v[r, i]), team.dt,
                                             first, (x, y), b.plan.points[off],
                                             setup.asked_speed(b.plan, off, b.level), turn)
                frames[si][r] = (phi, flip)
            swinging = setup.group_frame and setup.frame_swinging(phi, flip, theta)
            level = setup.pace(b.level, lags, turn, now - waits[si][r], (x, y, phi),
                               known[si][r], swinging)
            if level == 2 and b.level != 2:
                waits[si][r] = now
            if level != b.level:
                want = b.copy_start(level)
                b = next(t for t in all_blocks[si] if t.start == want)
            seg_index[r, i] = b.start + off
    new_nav = Navigation(nav.setups, tuple(tuple(b) for b in all_blocks),
                         tuple(tuple(k) for k in known), tuple(tuple(w) for w in waits),
                         tuple(tuple(f) for f in frames))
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
    for setup, per in zip(nav.setups, nav.frames, strict=True):
        i = setup.index
        for r, (phi, _flip) in enumerate(per):
            out[r, i] = math.remainder(phi - float(state.theta[r, i]), math.tau)
    return out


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
    for per in nav.frames:
        if per:
            out[:, col] = [phi for phi, _flip in per]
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
