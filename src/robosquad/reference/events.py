"""Scenario events for the reference: the same rules as ``robosquad.engine.events``,
written again on the reference's per-robot lists (one robot or edge at a time).

:func:`apply_event` changes a :class:`~robosquad.reference.simulation.ReferenceSimulation`
in place between two ticks; the reference calls it for the scenario's events before
the tick they are due at, and a test compares both implementations on runs with every
kind of event.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, Protocol

from ..scenario.events import Event, action_of
from ..scenario.noise import NOISE
from .state import EdgeState, RobotState
from .world import World


class ReferenceSimulation(Protocol):
    """What an event reads and changes of a reference run
    (:class:`robosquad.reference.simulation.ReferenceSimulation`)."""

    world: World
    robots: list[RobotState]
    edges: list[EdgeState]
    step_count: int

    @property
    def n(self) -> int: ...

    def set_switch(self, name: str, on: bool, robots: Any = None) -> None: ...

__all__ = ["apply_event"]


def _index(sim: ReferenceSimulation, ids: list[int] | None) -> list[int]:
    where = {spec.id: spec.index for spec in sim.world.robots}
    return list(range(sim.n)) if ids is None else [where[i] for i in ids]


def _path_lists(path: Any, start: float) -> tuple[str, list[tuple[float, float, float]],
                                                  list[float]]:
    from pydantic import TypeAdapter

    from ..scenario.model import Path

    p = TypeAdapter(Path).validate_python(path)
    if p.mode == "speed-time":
        segs, ends, t = [], [], start
        for s in p.segments:
            segs.append((s.speed, math.radians(s.turn_rate), s.duration))
            t += s.duration
            ends.append(t)
        return p.mode, segs, ends
    last = "time" if p.mode == "position-time" else "speed"
    return p.mode, [(float(s.to[0]), float(s.to[1]), getattr(s, last))
                    for s in p.segments], []


def _fresh_edge(sim: ReferenceSimulation, k: int) -> None:

    sim.edges[k] = EdgeState()


def _own_edges(sim: ReferenceSimulation, f: int) -> list[int]:
    """Robot f's live edges (its leader is another robot), in file order; its
    fallback links are not follow records and are not among them."""
    return [k for k, e in enumerate(sim.world.edges)
            if e.follower == f and e.leader != f and not e.fallback]


def _offset(e: Any) -> tuple[float, float]:
    return e.d2 * math.cos(e.gamma), e.d2 * math.sin(e.gamma)


def _repair(sim: ReferenceSimulation, newly: list[int]) -> dict[int, int]:
    """``controller.repair: adopt`` after the robots ``newly`` failed (see the engine's
    ``repair_edges`` and docs/model.md "Repair"); returns {group leader: successor}."""
    w = sim.world
    down = [not spec.active for spec in w.robots]
    successor: dict[int, tuple[int, tuple[float, float]]] = {}
    for lead in newly:
        if _own_edges(sim, lead):
            continue  # not a group leader
        first = next((k for k, e in enumerate(w.edges)
                      if e.leader == lead and e.leader != e.follower and not e.fallback
                      and not down[e.follower]),
                     None)
        if first is None:
            continue
        heir = w.edges[first].follower
        successor[lead] = (heir, _offset(w.edges[first]))
        a, b = w.robots[lead], w.robots[heir]
        b.path_mode, b.segments, b.segment_ends = a.path_mode, list(a.segments), list(
            a.segment_ends)
        a.path_mode = None
        for k in _own_edges(sim, heir):
            w.edges[k].leader, w.edges[k].d2, w.edges[k].gamma = heir, 0.0, 0.0
            _fresh_edge(sim, k)
    for f in range(sim.n):
        if down[f]:
            continue
        mine = _own_edges(sim, f)
        if not mine or all(not down[w.edges[k].leader] for k in mine):
            continue
        if all(down[w.edges[k].leader] for k in mine):
            k0 = mine[0]
            ox, oy = _offset(w.edges[k0])
            cur = w.edges[k0].leader
            target = None
            for _ in range(sim.n + 1):
                if not down[cur]:
                    target = cur
                    break
                up = _own_edges(sim, cur)
                if up:
                    ux, uy = _offset(w.edges[up[0]])
                    ox, oy = ox + ux, oy + uy
                    cur = w.edges[up[0]].leader
                    continue
                if cur in successor and successor[cur][0] != f:
                    heir, (sx, sy) = successor[cur]
                    ox, oy = ox - sx, oy - sy
                    target = heir
                break
            if target is not None:
                e = w.edges[k0]
                e.leader, e.d2, e.gamma = target, math.hypot(ox, oy), math.atan2(oy, ox)
                _fresh_edge(sim, k0)
                mine = mine[1:]
        for k in mine:
            if down[w.edges[k].leader]:
                w.edges[k].leader, w.edges[k].d2, w.edges[k].gamma = f, 0.0, 0.0
                _fresh_edge(sim, k)
    return {lead: heir for lead, (heir, _) in successor.items()}


def _update_leaders(sim: ReferenceSimulation) -> None:
    for spec in sim.world.robots:
        spec.has_leaders = bool(_own_edges(sim, spec.index))


def apply_event(sim: ReferenceSimulation, event: Event | Mapping[str, Any]) -> None:
    """Apply one event to the reference run, between ticks."""
    ev = event if isinstance(event, Event) else Event.model_validate(dict(event))
    name, act = action_of(ev)
    w = sim.world
    now = sim.step_count * w.dt
    if name == "communication":
        for k, v in act.radio().items():  # the radio's settings, for every robot
            if k == "range":
                w.comm_range = math.inf if v is None else float(v)
            elif k == "occlusion":
                w.comm_occlusion = bool(v)
            elif k == "latency" and v >= w.depth:
                raise ValueError(f"event: communication.latency {v} is longer than the "
                                 f"run's message buffer ({w.depth - 1} ticks)")
            else:
                setattr(w, k, v)
        if act.on is not None:
            sim.set_switch("communication", act.on,
                           None if act.robots is None else list(act.robots))
    elif name == "switch":
        sim.set_switch(act.name, act.on, None if act.robots is None else list(act.robots))
    elif name == "noise":
        level = {f.path: f for f in NOISE}
        for path, v in act.items():
            f = level[path]
            setattr(w.noise, f.level, math.sqrt(v) if f.variance else float(v))
    elif name == "fail":
        newly = []
        for i in _index(sim, act.robots):
            spec = w.robots[i]
            if spec.active:
                newly.append(i)
            spec.active = False
            if act.mode == "vanish":
                spec.present = False
            st = sim.robots[i]
            st.v = st.omega = st.wheel_left = st.wheel_right = 0.0
        if w.repair == "adopt":
            for lead, heir in _repair(sim, newly).items():
                sim.robots[heir].seg_index = sim.robots[lead].seg_index
                sim.robots[heir].seg_start = sim.robots[lead].seg_start
                w.robots[heir].goal_on = w.robots[lead].goal_on
        _update_leaders(sim)
    elif name == "join":
        (i,) = _index(sim, [act.robot])
        spec = w.robots[i]
        spec.present = spec.active = True
        old = sim.robots[i]
        x, y, th = (old.x, old.y, old.theta) if act.pose is None else (
            act.pose[0], act.pose[1], math.radians(act.pose[2]))
        sim.robots[i] = RobotState(x, y, th, seg_index=old.seg_index, seg_start=old.seg_start)
        for k, e in enumerate(w.edges):
            if e.follower == i:
                _fresh_edge(sim, k)
    elif name == "path":
        (i,) = _index(sim, [act.robot])
        spec = w.robots[i]
        spec.path_mode, spec.segments, spec.segment_ends = _path_lists(act.path, now)
        sim.robots[i].seg_index = 0
        sim.robots[i].seg_start = now
    elif name == "formation":
        where = {spec.id: spec.index for spec in w.robots}
        for rid, recs in act.follow.items():
            i = where[rid]
            rows = [k for k, e in enumerate(w.edges) if e.follower == i and not e.fallback]
            for q, k in enumerate(rows):
                e = w.edges[k]
                if q < len(recs):
                    r = recs[q]
                    e.leader, e.d2, e.gamma = where[r.robot], r.distance, math.radians(r.angle)
                    e.weight = r.weight
                else:
                    e.leader, e.d2, e.gamma, e.weight = i, 0.0, 0.0, 1.0
                _fresh_edge(sim, k)
            w.robots[i].path_mode = None
        for k, e in enumerate(w.edges):
            if e.fallback:  # composed from the records this event replaces: retired
                e.leader, e.d2, e.gamma = e.follower, 0.0, 0.0
                _fresh_edge(sim, k)
        _update_leaders(sim)
