"""Events between ticks: a pure ``(model, state, event) -> (model, state)``.

The tick (:func:`robosquad.engine.step`) stays a function of a frozen model and a
state; what an event changes is written into new copies of both, so the run that
receives an event is as deterministic as one without. Every replica gets the same
event (a scenario's events are the same for all its seeds).

What lives where:

* robot presence and failure: columns ``PRESENT`` and ``ACTIVE`` of the model's robot
  parameters (``arrays.robot_params``), read by the compiled kernels (an absent robot is not
  sensed, blocks no sight line and touches nothing; an inactive one keeps its pose,
  its wheels at 0, and its radio is silent, so its followers estimate);
* the follow graph: the edge arrays (leader, d2, gamma, weight) of the team and of
  the packed arrays, one size for the whole run: an edge whose leader is its own
  follower is *dormant* (never in sight);
* a group leader's path: the padded segment arrays (``mode``, ``seg``...), and the
  segment bookkeeping (``seg_index``, ``seg_start``) in the state.

:func:`apply_event` never reads the state to change the model, so a checkpoint
restores the model by replaying the events it lists (``Engine.restore``).

Repair (``controller.repair``, docs/model.md "Repair") runs inside a ``fail``
event, in numpy: it is rare and changes only edge rows.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..scenario.events import Event, action_of
from ..scenario.graph import expected_ids, find_cycle
from ..scenario.noise import NOISE, engine_level
from . import comms, kernels
from .model import Model, packed_weights
from .packed import pack_radio
from .radio import channel_parameters
from .state import State
from .team import PATH_NONE, PATH_POSITION_SPEED, PATH_POSITION_TIME, PATH_SPEED_TIME

__all__ = ["EDGE_MEMORY", "apply_event", "as_event", "dormant", "repair_edges"]

#: the built-in law's memories kept per follow edge (reset when an edge changes leader)
EDGE_MEMORY = ("prev_meas", "prev_valid", "beta_memory", "reckoned", "history",
               "history_count")
_LEVEL = {f.path: f.level for f in NOISE}


def as_event(event: Event | Mapping[str, Any]) -> Event:
    """A validated event (a mapping is validated like a scenario's ``events`` item)."""
    from pydantic import ValidationError

    from ..scenario.loader import describe_errors

    if isinstance(event, Event):
        return event
    try:
        return Event.model_validate(dict(event))
    except ValidationError as err:
        raise ValueError("event: " + "; ".join(describe_errors(err, Event))) from None


def dormant(model: Model) -> np.ndarray:
    """(E,) edges that follow nobody (leader = follower)."""
    t = model.team
    return np.asarray(t.edge_leader == t.edge_follower)


class _Edit:
    """Copies of the arrays an event may change, put back into a new model and state."""

    def __init__(self, model: Model, state: State):
        self.model = model
        self.state = state
        t = model.team
        self.rp = model.arrays.robot_params.copy()
        self.leader = t.edge_leader.copy()
        self.d2 = t.edge_d2.copy()
        self.gamma = t.edge_gamma.copy()
        self.weight = t.edge_weight.copy()
        self.mode = t.path_mode.copy()
        self.seg = t.seg.copy()
        self.seg_count = t.seg_count.copy()
        self.seg_end = t.seg_end_time.copy()
        self.changed_edges: set[int] = set()
        self.reset_robots: set[int] = set()
        # computed once: edges_of runs once per robot in a repair
        self.primary = t.primary_edges
        self.all_primary = bool(self.primary.all())

    def index(self, ids: list[int] | None) -> np.ndarray:
        t = self.model.team
        if ids is None:
            return np.arange(t.n)
        where = {int(r): k for k, r in enumerate(t.ids)}
        bad = [int(r) for r in ids if int(r) not in where]
        if bad:
            raise ValueError(f"event: unknown robot id {bad[0]}; {expected_ids(sorted(where))}")
        return np.array([where[int(r)] for r in ids], dtype=np.int64)

    def edges_of(self, k: int) -> list[int]:
        """Robot k's follow-record edges (its fallback links are not among them)."""
        e = self.model.arrays.edge_start
        if self.all_primary:  # no fallback links: the whole group (no scan per call)
            return list(range(int(e[k]), int(e[k + 1])))
        return [q for q in range(int(e[k]), int(e[k + 1])) if self.primary[q]]

    def drop_fallbacks(self) -> None:
        """Make every fallback link dormant: they were composed from the scenario's
        follow records, which a formation event replaces."""
        t = self.model.team
        for e in np.flatnonzero(~t.primary_edges):
            self.set_edge(int(e), int(t.edge_follower[e]), 0.0, 0.0, self.weight[e])

    def set_edge(self, e: int, leader: int, d2: float, gamma: float, weight: float) -> None:
        self.leader[e], self.d2[e], self.gamma[e], self.weight[e] = leader, d2, gamma, weight
        self.changed_edges.add(e)

    def set_path(self, k: int, mode: int, rows: np.ndarray, ends: np.ndarray) -> None:
        S = max(self.seg.shape[1], len(rows))
        if S > self.seg.shape[1]:  # a longer path: pad every robot's arrays to it
            pad = S - self.seg.shape[1]
            self.seg = np.concatenate([self.seg, np.zeros((len(self.seg), pad, 3))], axis=1)
            self.seg_end = np.concatenate(
                [self.seg_end, np.full((len(self.seg_end), pad), np.inf)], axis=1)
        self.mode[k] = mode
        self.seg[k] = 0.0
        self.seg[k, : len(rows)] = rows
        self.seg_count[k] = len(rows)
        self.seg_end[k] = np.inf
        self.seg_end[k, : len(ends)] = ends

    def finish(self) -> tuple[Model, State]:
        m, s = self.model, self.state
        t = m.team
        has = np.zeros(t.n, dtype=bool)
        live = (self.leader != t.edge_follower) & t.primary_edges
        has[t.edge_follower[live]] = True
        team = dataclasses.replace(
            t, edge_leader=self.leader, edge_d2=self.d2, edge_gamma=self.gamma,
            edge_weight=self.weight, has_leaders=has, path_mode=self.mode, seg=self.seg,
            seg_count=self.seg_count, seg_end_time=self.seg_end)
        c = np.ascontiguousarray
        arrays = m.arrays.replace(
            rp=c(self.rp), has_leaders=c(has), eleader=c(self.leader, dtype=np.int64),
            ed2=c(self.d2, dtype=float), eweight=c(packed_weights(team), dtype=float),
            egcs=c(np.array([[math.cos(g), math.sin(g)] for g in self.gamma],
                            dtype=float).reshape(-1, 2)),
            mode=c(self.mode, dtype=np.int64), seg=c(self.seg, dtype=float),
            seg_count=c(self.seg_count, dtype=np.int64), seg_end=c(self.seg_end, dtype=float))
        model = dataclasses.replace(m, team=team, arrays=arrays,
                                    laws=_rebound_laws(m.laws, arrays))
        if self.changed_edges or self.reset_robots:
            s = s.copy()
            _reset_memory(model, s, sorted(self.changed_edges), sorted(self.reset_robots))
        return model, s


def _rebound_laws(laws: Sequence[Any], arrays: Any) -> tuple[Any, ...]:
    """The laws with controllers that read ``arrays``: a law reads the arrays it was
    built with, so a change of them gives each controller a copy bound to the new ones."""
    out = []
    for law in laws:
        ctrl = copy.copy(law.controller)
        if hasattr(ctrl, "arrays"):
            ctrl.arrays = arrays
        out.append(dataclasses.replace(law, controller=ctrl))
    return tuple(out)


def _radio_settings(model: Model, state: State, given: dict[str, Any]) -> tuple[Model, State]:
    """The model with the radio settings of a ``communication`` event (every robot); a
    run whose radio was perfect until now gets the radio stage and its memory."""
    t = model.team
    changes: dict[str, Any] = {}
    for k, v in given.items():
        if k == "range":
            changes["comm_range"] = math.inf if v is None else float(v)
        elif k == "occlusion":
            changes["comm_occlusion"] = bool(v)
        elif k == "loss":
            changes["channel"] = channel_parameters(v)
        elif k == "latency":
            if int(v) >= t.message_depth:
                raise ValueError(f"event: communication.latency {v} is longer than the "
                                 f"run's message buffer ({t.message_depth - 1} ticks: the "
                                 "scenario's longest latency, events included)")
            changes["latency"] = int(v)
        else:
            changes[k] = v
    team = dataclasses.replace(t, radio_used=True, **changes)
    sc = model.arrays["sc"].copy()
    pack_radio(sc, team.comm_range, team.comm_occlusion, team.latency, team.channel,
               team.fallback)
    arrays = model.arrays.replace(sc=sc)
    model = dataclasses.replace(model, team=team, arrays=arrays,
                                laws=_rebound_laws(model.laws, arrays), fused=False)
    if comms.MEMORY_KEY not in state.memory:
        state = state.copy()
        state.memory[comms.MEMORY_KEY] = comms.init_memory(
            state.replicas, t.n, t.n_edges, t.message_depth)
    return model, state


def _reset_memory(model: Model, s: State, edges: list[int], robots: list[int]) -> None:
    """A new edge starts as a fresh one (no previous sighting, nothing reckoned, a
    good radio link that heard nothing); a robot that (re)appears starts with fresh
    per-robot memory as well."""
    t = model.team
    radio = s.memory.get(comms.MEMORY_KEY)
    if radio is not None:
        rows = sorted(set(edges) | {q for q in range(t.n_edges)
                                    if int(t.edge_follower[q]) in set(robots)})
        fresh = comms.init_memory(s.replicas, t.n, t.n_edges, 1)
        for name in ("bad", "last"):
            radio[name][:, rows] = fresh[name][:, rows]
    for law in model.laws:
        mem = s.memory.get(law.name)
        if mem is None:
            continue
        fresh = law.controller.init_memory(s.replicas)
        mine = [e for e in edges if np.isin(t.edge_follower[e], law.robots)]
        for name, arr in mem.items():
            if name not in fresh:
                continue
            if name in EDGE_MEMORY and arr.ndim >= 2 and arr.shape[1] == t.n_edges:
                arr[:, mine] = fresh[name][:, mine]
            elif name not in EDGE_MEMORY and arr.ndim >= 2 and arr.shape[1] == t.n:
                arr[:, robots] = fresh[name][:, robots]
        for e in robots:  # and the edges of a robot that reappears
            rows = [q for q in range(len(t.edge_follower)) if t.edge_follower[q] == e]
            for name, arr in mem.items():
                if name in EDGE_MEMORY and name in fresh and arr.shape[1] == t.n_edges:
                    arr[:, rows] = fresh[name][:, rows]


def _path_rows(path: Any, start: float) -> tuple[int, np.ndarray, np.ndarray]:
    """A validated path as (mode, segment rows, speed-time end times from ``start``)."""
    from pydantic import TypeAdapter

    from ..scenario.model import Path

    p = TypeAdapter(Path).validate_python(path)
    if p.mode == "speed-time":
        rows = np.array([(s.speed, math.radians(s.turn_rate), s.duration) for s in p.segments])
        # the ends added one after the other from the start (as the reference does)
        return PATH_SPEED_TIME, rows, np.cumsum(np.concatenate([[start], rows[:, 2]]))[1:]
    mode = PATH_POSITION_TIME if p.mode == "position-time" else PATH_POSITION_SPEED
    last = "time" if p.mode == "position-time" else "speed"
    rows = np.array([(s.to[0], s.to[1], getattr(s, last)) for s in p.segments])
    return mode, rows, np.zeros(0)


def _slot(e: int, ed: _Edit) -> np.ndarray:
    return np.array([ed.d2[e] * math.cos(ed.gamma[e]), ed.d2[e] * math.sin(ed.gamma[e])])


def repair_edges(ed: _Edit, failed_now: np.ndarray) -> dict[int, int]:
    """The ``adopt`` rule, in place on ``ed``; returns {failed group leader: successor}.

    1. A failed group leader is succeeded by its first follower (the follower of the
       first edge, in file order, that names it and is itself working): the successor
       takes over its path and segment bookkeeping and stops following.
    2. A working follower drops its edges to failed robots. If none is left, its first
       edge adopts the failed leader's own first leader, at the composed offset (slot
       in the failed leader's frame plus the failed leader's slot in its leader's),
       walking further up while that one failed too; reaching a failed group leader
       it follows the successor at its slot minus the successor's. The new leader is
       an ancestor of the follower (or the successor, now a root), so the graph stays
       acyclic.
    """
    t = ed.model.team
    N = t.n
    failed = ed.rp[:, kernels.ACTIVE] == 0.0
    follower = t.edge_follower
    live = (ed.leader != follower) & t.primary_edges
    first_live = {}
    for e in range(len(follower)):
        if live[e] and int(follower[e]) not in first_live:
            first_live[int(follower[e])] = e
    succ: dict[int, tuple[int, np.ndarray]] = {}
    for L_np in np.flatnonzero(failed_now):
        L = int(L_np)
        if L in first_live:
            continue  # a follower: its followers adopt its leader below
        cands = [e for e in range(len(follower))
                 if live[e] and ed.leader[e] == L and not failed[follower[e]]]
        if not cands:
            continue
        e0 = min(cands)
        S = int(follower[e0])
        succ[L] = (S, _slot(e0, ed))
        ed.set_path(S, int(ed.mode[L]), ed.seg[L, : ed.seg_count[L]].copy(),
                    ed.seg_end[L, : ed.seg_count[L]].copy())
        ed.mode[L] = PATH_NONE
        for e in ed.edges_of(S):
            if ed.leader[e] != S:
                ed.set_edge(e, S, 0.0, 0.0, ed.weight[e])
    for f in range(N):
        if failed[f]:
            continue
        mine = [e for e in ed.edges_of(f) if ed.leader[e] != f]
        if not mine:
            continue
        alive = [e for e in mine if not failed[ed.leader[e]]]
        if alive and len(alive) == len(mine):
            continue
        if not alive:
            e0 = mine[0]
            s = _slot(e0, ed)
            cur = int(ed.leader[e0])
            target = -1
            for _ in range(N + 1):  # at most N robots above it (acyclic)
                if not failed[cur]:
                    target = cur
                    break
                up = [e for e in ed.edges_of(cur) if ed.leader[e] != cur]
                if up:
                    s = s + _slot(up[0], ed)
                    cur = int(ed.leader[up[0]])
                elif cur in succ:
                    S, sS = succ[cur]
                    if S == f:
                        break
                    s = s - sS
                    target = S
                    break
                else:
                    break
            if target >= 0:
                ed.set_edge(e0, target, float(math.hypot(s[0], s[1])),
                            float(math.atan2(s[1], s[0])), ed.weight[e0])
                mine = mine[1:]
        for e in mine:
            if failed[ed.leader[e]]:
                ed.set_edge(e, f, 0.0, 0.0, ed.weight[e])
    return {L: S for L, (S, _) in succ.items()}


def apply_event(model: Model, state: State, event: Event | Mapping[str, Any]) -> tuple[
        Model, State]:
    """The model and state after ``event`` (neither argument is changed).

    The model's part depends only on the model and the event, never on the state.
    """
    ev = as_event(event)
    name, act = action_of(ev)
    if name == "communication" and act.radio():
        model, state = _radio_settings(model, state, act.radio())
        if act.on is None:
            return model, state
    if name in ("switch", "communication"):
        sw = model.switches.copy()
        which = act.name if name == "switch" else "communication"
        ed = _Edit(model, state)
        getattr(sw, which)[ed.index(act.robots)] = bool(act.on)
        return model.with_switches(sw), state
    if name == "noise":
        nz = model.noise.copy()
        for path, v in act.items():
            getattr(nz, _LEVEL[path])[:] = engine_level(path, float(v))
        return model.with_noise(nz), state
    ed = _Edit(model, state)
    s = state
    if name == "fail":
        idx = ed.index(act.robots)
        now = np.zeros(model.team.n, dtype=bool)
        now[idx] = ed.rp[idx, kernels.ACTIVE] != 0.0
        ed.rp[idx, kernels.ACTIVE] = 0.0
        if act.mode == "vanish":
            ed.rp[idx, kernels.PRESENT] = 0.0
        succ: dict[int, int] = {}
        if model.team.repair == "adopt":
            succ = repair_edges(ed, now)
        new_model, s = ed.finish()
        s = s.copy() if s is state else s
        for arr in (s.v, s.omega, s.wheel_left, s.wheel_right):
            arr[:, idx] = 0.0
        for L, S in succ.items():  # the successor goes on where its leader was
            s.seg_index[:, S] = s.seg_index[:, L]
            s.seg_start[:, S] = s.seg_start[:, L]
            goal = new_model.switches.copy()
            goal.goal[S] = goal.goal[L]
            new_model = new_model.with_switches(goal)
        return new_model, s
    if name == "join":
        (k,) = ed.index([act.robot])
        ed.rp[k, kernels.ACTIVE] = 1.0
        ed.rp[k, kernels.PRESENT] = 1.0
        ed.reset_robots.add(int(k))
        new_model, s = ed.finish()
        s = s.copy() if s is state else s
        if act.pose is not None:
            s.x[:, k], s.y[:, k] = act.pose[0], act.pose[1]
            s.theta[:, k] = math.radians(act.pose[2])
        for arr in (s.v, s.omega, s.wheel_left, s.wheel_right):
            arr[:, k] = 0.0
        s.odometry[:, k] = 0.0
        return new_model, s
    if name == "path":
        (k,) = ed.index([act.robot])
        nav = getattr(model, "nav", None)
        if act.path.get("mode") == "goal" or (
                nav is not None and any(g.index == int(k) for g in nav.setups)):
            # as scenario.events.check_events says for files: the plan's bookkeeping
            # cannot follow a replaced goal path
            raise ValueError(f"path: robot {act.robot}: an event cannot give or replace a "
                             "goal path")
        mode, rows, ends = _path_rows(act.path, state.step * model.team.dt)
        ed.set_path(int(k), mode, rows, ends)
        new_model, s = ed.finish()
        s = s.copy()
        s.seg_index[:, k] = 0
        s.seg_start[:, k] = state.step * model.team.dt
        return new_model, s
    if name == "formation":
        ids = {int(r): q for q, r in enumerate(model.team.ids)}
        ed.index([*act.follow, *(r.robot for recs in act.follow.values() for r in recs)])
        for rid, recs in act.follow.items():
            k = ids[int(rid)]
            slots = list(ed.edges_of(k))
            if len(recs) > len(slots):  # the scenario's own events have room (padded)
                raise ValueError(f"event: formation.follow.{rid}: {len(recs)} follow records,"
                                 f" but the run has room for {len(slots)} (a formation event "
                                 "of the scenario may give a robot more)")
            for q, e in enumerate(slots):
                if q < len(recs):
                    r = recs[q]
                    ed.set_edge(e, ids[r.robot], r.distance, math.radians(r.angle), r.weight)
                else:
                    ed.set_edge(e, k, 0.0, 0.0, 1.0)
            ed.mode[k] = PATH_NONE  # a follower keeps no path of its own
        ed.drop_fallbacks()
        t = model.team
        graph: dict[int, list[int]] = {int(i): [] for i in t.ids}
        for f, lead, prim in zip(t.edge_follower, ed.leader, t.primary_edges, strict=True):
            if f != lead and prim:
                graph[int(t.ids[f])].append(int(t.ids[lead]))
        cycle = find_cycle(graph)
        if cycle is not None:
            raise ValueError("event: formation.follow: the follow graph would have a cycle ("
                             + " -> ".join(str(c) for c in cycle) + ", read 'follows')")
        return ed.finish()
    raise ValueError(f"unknown event action {name!r}")  # pragma: no cover - validated
