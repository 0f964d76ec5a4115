"""Timed events of a scenario (``events:``): what changes between two ticks.

Each event is ``{at: seconds, <action>: {...}}`` with exactly one action. An event
takes effect before the first tick whose start time ``k dt`` is at or after ``at``
(:func:`event_tick`); events due at the same tick apply in file order. The engine
applies them with :func:`robosquad.engine.events.apply_event`, the reference with its
own scalar copy; ``docs/scenario.md`` ("Events") says what each action does.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Annotated, Any, Literal, Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, StrictBool, field_validator, model_validator

from .noise import NOISE_FIELDS, check_noise
from .radio import Fallback, Loss


class EventfulScenario(Protocol):
    """What :func:`check_events`, :func:`max_latency` and :func:`radio_used` read of a scenario
    (``scenario.model.Scenario``, which imports this module, so the events name only
    what they need of it)."""

    @property
    def robots(self) -> Sequence[Any]: ...

    def robot_table(self) -> Any: ...

    @property
    def events(self) -> Sequence[Event]: ...

    @property
    def communication(self) -> Any: ...

__all__ = ["ACTIONS", "RADIO_SETTINGS", "Event", "action_of", "check_events", "event_tick",
           "joining_robots", "max_latency", "radio_used"]

_Id = Annotated[int, Field(ge=0, le=2**31 - 1, strict=True)]
_Ids = Annotated[list[_Id], Field(min_length=1, max_length=1_000_000)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class FailAction(_Model):
    """Robots that fail. ``stop``: the robot stays where it is as an obstacle (sensed,
    collided with), its wheels stop and its radio goes silent. ``vanish``: it leaves
    the world (not sensed, no obstacle, no contacts)."""

    robots: _Ids = Field(description="ids of the robots that fail")
    mode: Literal["stop", "vanish"] = Field("stop", description="stop | vanish")


class SwitchAction(_Model):
    """A behavior switch, as ``Simulation.set_switch`` sets it."""

    name: Literal["goal", "follow", "avoid", "prediction", "communication"] = Field(
        description="goal | follow | avoid | prediction | communication")
    on: StrictBool = Field(description="the new value")
    robots: _Ids | None = Field(None, description="ids; all robots when left out")


#: the radio settings a ``communication`` event may change (communication.*)
RADIO_SETTINGS = ("range", "occlusion", "latency", "loss", "fallback")


class CommunicationAction(_Model):
    """Radio on or off (the ``communication`` switch; off: followers estimate), and
    the radio's settings for every robot (the fields of ``communication`` by name)."""

    on: StrictBool | None = Field(None, description="the new value of the switch")
    robots: _Ids | None = Field(None, description="ids; all robots when left out (the "
                                "switch only)")
    range: float | None = Field(None, gt=0, le=1e6, allow_inf_nan=False,
                                description="communication.range, m (null = everywhere)")
    occlusion: StrictBool | None = Field(None, description="communication.occlusion")
    latency: int | None = Field(None, ge=0, le=1000, strict=True,
                                description="communication.latency, ticks")
    loss: Loss | None = Field(None, description="communication.loss (a probability or a "
                              "burst model)")
    fallback: Fallback | None = Field(None, description="communication.fallback")

    @model_validator(mode="after")
    def _something(self) -> CommunicationAction:
        radio = [k for k in RADIO_SETTINGS if k in self.model_fields_set]
        if self.on is None and not radio:
            raise ValueError("expected 'on' or a radio setting "
                             f"({', '.join(RADIO_SETTINGS)})")
        if radio and self.robots is not None:
            raise ValueError(f"{radio[0]}: the radio settings apply to every robot; "
                             "leave out 'robots' (or give them in an event of their own)")
        for k in ("occlusion", "latency", "loss", "fallback"):
            if k in self.model_fields_set and getattr(self, k) is None:
                raise ValueError(f"{k}: expected a value, got null")
        return self

    def radio(self) -> dict[str, Any]:
        """The radio settings this event gives, by field name."""
        return {k: getattr(self, k) for k in RADIO_SETTINGS if k in self.model_fields_set}


def radio_used(sc: EventfulScenario) -> bool:
    """The scenario's radio is not the perfect one (docs/model.md, "Radio"), or one of
    its events changes a radio setting."""
    com = sc.communication
    if (com.range is not None or com.occlusion or com.latency or com.fallback != "estimate"
            or com.loss != 0.0):
        return True
    return any(ev.communication is not None and ev.communication.radio()
               for ev in sc.events)


def max_latency(sc: EventfulScenario) -> int:
    """The longest radio latency of a run, ticks: the scenario's or a later event's
    (the depth of the engine's message buffer)."""
    out = sc.communication.latency
    for ev in sc.events:
        if ev.communication is not None and ev.communication.latency is not None:
            out = max(out, ev.communication.latency)
    return int(out)


class JoinAction(_Model):
    """A robot declared in ``robots`` that is absent (not sensed, no obstacle, does not
    move) from the start until this event, then appears with its declared follow
    records and path."""

    robot: _Id = Field(description="id of the joining robot")
    pose: tuple[float, float, float] | None = Field(
        None, description="x (m), y (m), heading (deg) where it appears; default: its pose")

    @field_validator("pose")
    @classmethod
    def _finite(cls, v: tuple[float, float, float] | None) -> tuple[float, float, float] | None:
        if v is not None:
            for c in v:
                if not math.isfinite(c) or abs(c) > 1e7:
                    raise ValueError("expected finite coordinates within +-1e7")
        return v


class PathAction(_Model):
    """A new path for a robot (speed-time, position-time or position-speed; not a goal
    path, which is planned when the scenario is compiled), meant for a group leader: the
    path starts from its first segment at the event's tick. Not checked against the
    follow graph: a successor (``controller.repair``) may be a follower when the file is
    read."""

    robot: _Id = Field(description="id of the group leader")
    path: dict[str, Any] = Field(description="a path, as robots[].path takes it (no goal)")

    @field_validator("path")
    @classmethod
    def _path(cls, v: dict[str, Any]) -> dict[str, Any]:
        out: dict[str, Any] = _path_adapter().validate_python(v).model_dump(mode="json")
        return out


@functools.cache
def _path_adapter() -> Any:
    """The validator of a robot's path, built once (building it costs milliseconds, which
    a file of many path events would pay for each)."""
    from pydantic import TypeAdapter

    from .quantities import Path

    return TypeAdapter(Path)


class FollowRecord(_Model):
    robot: _Id = Field(description="id of the leader")
    distance: float = Field(ge=0, le=1e6, allow_inf_nan=False, description="d2, m")
    angle: float = Field(ge=-1e6, le=1e6, allow_inf_nan=False, description="gamma, deg")
    weight: float = Field(1.0, gt=0, le=1e6, allow_inf_nan=False, description="W_i")


class FormationAction(_Model):
    """New follow records for the robots listed (the others keep theirs): the new
    slots and follow graph; the followers move to their new slots."""

    follow: dict[Annotated[int, Field(ge=0, le=2**31 - 1)], list[FollowRecord]] = Field(
        min_length=1, description="robot id -> its new follow records (at least one each)")

    @field_validator("follow")
    @classmethod
    def _records(cls, v: dict[int, list[FollowRecord]]) -> dict[int, list[FollowRecord]]:
        for rid, recs in v.items():
            if not recs:
                raise ValueError(f"{rid}: expected at least one follow record")
            leaders = [r.robot for r in recs]
            if rid in leaders:
                raise ValueError(f"{rid}: robot {rid} cannot follow itself")
            if len(set(leaders)) != len(leaders):
                raise ValueError(f"{rid}: a leader is listed twice")
        return v


class Event(_Model):
    """One timed event: ``at`` and exactly one action."""

    at: float = Field(ge=0, le=1e9, allow_inf_nan=False, description="time, s")
    fail: FailAction | None = Field(None, description="robots fail (stop or vanish)")
    switch: SwitchAction | None = Field(None, description="set a behavior switch")
    communication: CommunicationAction | None = Field(None, description="radio on or off")
    noise: dict[str, float] | None = Field(
        None, description="noise fields by dotted scenario path -> new value (scenario units)")
    join: JoinAction | None = Field(None, description="a robot absent until now appears")
    path: PathAction | None = Field(None, description="replace a robot's path (not a goal path)")
    formation: FormationAction | None = Field(
        None, description="new follow records (slots and follow graph) for some robots")

    @field_validator("at", mode="before")
    @classmethod
    def _no_bool(cls, v: Any) -> Any:
        if isinstance(v, bool):
            raise ValueError(f"expected a number, got {v!r}")
        return v

    @field_validator("noise")
    @classmethod
    def _noise(cls, v: dict[str, float] | None) -> dict[str, float] | None:
        if v is None:
            return v
        if not v:
            raise ValueError("expected at least one noise field")
        for path, value in v.items():
            if path not in NOISE_FIELDS:
                raise ValueError(f"{path}: unknown noise field; expected one of "
                                 f"{', '.join(NOISE_FIELDS)}")
            check_noise(path, value)
        return v

    @model_validator(mode="after")
    def _one_action(self) -> Event:
        given = [a for a in ACTIONS if getattr(self, a) is not None]
        if len(given) != 1:
            raise ValueError(f"expected exactly one action of {', '.join(ACTIONS)}; "
                             f"got {', '.join(given) if given else 'none'}")
        return self


#: the action keys of an event, in the order the documentation lists them
ACTIONS: tuple[str, ...] = ("fail", "switch", "communication", "noise", "join", "path",
                            "formation")


def action_of(event: Event) -> tuple[str, Any]:
    """(action key, its value) of an event."""
    for a in ACTIONS:
        v = getattr(event, a)
        if v is not None:
            return a, v
    raise ValueError("event without an action")  # pragma: no cover - validated


def event_tick(at: float, dt: float) -> int:
    """The tick before which an event at time ``at`` applies: the first k with
    ``k dt >= at`` (a relative 1e-9 forgives ``at`` written in decimal)."""
    return max(0, math.ceil(at / dt - 1e-9))


def joining_robots(events: Sequence[Event]) -> set[int]:
    """Ids of the robots absent until a ``join`` event."""
    return {e.join.robot for e in events if e.join is not None}


def check_events(sc: EventfulScenario) -> list[str]:
    """Problems of the events against the scenario's robots (field paths, expectations).

    Reads the robots as arrays (:meth:`Scenario.robot_table`), so a scenario of a
    million template robots is not built robot by robot; after a ``formation`` event
    only the robots it changed are searched for a cycle (the graph before it had
    none, so a new cycle runs through one of them)."""
    from .graph import expected_ids, find_cycle
    from .quantities import GoalPath

    table = sc.robot_table()
    ids = table.ids
    known = set(ids.tolist())
    expected = expected_ids(np.sort(ids).tolist())
    problems: list[str] = []

    def unknown(where: str, rid: int) -> None:
        problems.append(f"{where}: unknown robot id {rid}; {expected}")

    # a robot's row from its id: the ids themselves where they are 0..N-1 (templates),
    # else a sorted index (no dict of every robot)
    dense = bool(np.array_equal(ids, np.arange(len(ids))))
    sorter = None if dense else np.argsort(ids, kind="stable")

    def row(rid: int) -> int:
        if sorter is None:
            return rid
        return int(sorter[np.searchsorted(ids, rid, sorter=sorter)])

    joined: set[int] = set()
    changed: dict[int, list[int]] = {}  # leaders set by formation events so far

    class Leaders(Mapping[int, Sequence[int]]):
        """Each robot's leaders: the events' where they set them, else the table's."""

        def __getitem__(self, rid: int) -> Sequence[int]:
            if rid in changed:
                return changed[rid]
            if rid not in known:
                raise KeyError(rid)
            k = row(rid)
            a, b = table.follow_ptr[k], table.follow_ptr[k + 1]
            out: list[int] = table.follow_robot[a:b].tolist()
            return out

        def __iter__(self) -> Iterator[int]:
            every: list[int] = ids.tolist()
            return iter(every)

        def __len__(self) -> int:
            return len(ids)

    order = sorted(range(len(sc.events)), key=lambda k: sc.events[k].at)
    for k in order:
        ev = sc.events[k]
        where = f"events[{k}]"
        name, act = action_of(ev)
        if name in ("fail", "switch", "communication"):
            for j, rid in enumerate(act.robots or []):
                if rid not in known:
                    unknown(f"{where}.{name}.robots[{j}]", rid)
        elif name in ("join", "path"):
            if act.robot not in known:
                unknown(f"{where}.{name}.robot", act.robot)
            elif name == "path" and isinstance(table[row(act.robot)].path, GoalPath):
                # a goal path is planned when the scenario is compiled, and its plan's
                # bookkeeping cannot follow a replaced path between ticks
                problems.append(f"{where}.path: robot {act.robot} navigates to a goal "
                                "(robots[].path.goal); an event cannot replace a goal path")
            elif name == "path" and act.path.get("mode") == "goal":
                problems.append(f"{where}.path.path: an event cannot give a goal path (it is "
                                "planned when the scenario is compiled); use a speed-time, "
                                "position-time or position-speed path, or give the goal in "
                                "the robot's own path")
            elif name == "join":
                if act.robot in joined:
                    problems.append(f"{where}.join.robot: robot {act.robot} joins twice")
                joined.add(act.robot)
        elif name == "formation":
            for rid, recs in act.follow.items():
                if rid not in known:
                    unknown(f"{where}.formation.follow.{rid}", rid)
                    continue
                for j, rec in enumerate(recs):
                    if rec.robot not in known:
                        unknown(f"{where}.formation.follow.{rid}[{j}].robot", rec.robot)
                changed[rid] = [rec.robot for rec in recs]
            cycle = find_cycle(Leaders(), roots=[r for r in act.follow if r in known])
            if cycle is not None:
                chain = " -> ".join(str(c) for c in cycle)
                problems.append(f"{where}.formation.follow: the new follow graph must be a "
                                f"partial order, but robots form a cycle ({chain}, read "
                                "'follows')")
    return problems
