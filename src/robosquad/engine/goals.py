"""Goal leaders' plans as the engine holds them: the blocks of position-speed rows each
plan takes and what each replica's leader knows (docs/model.md, "Goal-directed
navigation").

Data and their first values only, below the model and the team that store them;
replanning between ticks, which reads the model and the tick's outputs, is
:mod:`.navigation`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..scenario.model import Scenario
from ..scenario.navigation import GoalSetup, Plan, first_plan, goal_setups

__all__ = ["Block", "Navigation", "goal_rows", "initial_navigation", "plan_blocks"]


@dataclass(frozen=True)
class Block:
    """One plan in a leader's rows: rows ``start`` to ``start + len(plan.points)`` (the
    last one its park row). Each plan is written three times, one copy after the other:
    at the goal speeds (``slowed`` false, ``twin`` the slowed copy), slowed (``twin`` the
    first copy) and waiting (slowed too, ``twin`` the first copy, two copies on)."""

    start: int
    plan: Plan
    slowed: bool
    twin: int
    #: the tick it was planned at, where the leader stood, the replica it is for (-1: all)
    tick: int = 0
    origin: tuple[float, float] = (0.0, 0.0)
    replica: int = -1

    def holds(self, k: int) -> bool:
        return self.start <= k <= self.start + len(self.plan.points)

    @property
    def size(self) -> int:
        """Rows of one copy: the waypoints and the park row."""
        return len(self.plan.points) + 1

    @property
    def level(self) -> int:
        """0 at the goal speeds, 1 slowed, 2 waiting (scenario.navigation.GoalSetup.rows)."""
        if not self.slowed:
            return 0
        return 2 if self.start == self.twin + 2 * self.size else 1

    def copy_start(self, level: int) -> int:
        """Where the copy at ``level`` of this block's plan starts."""
        first = self.start if not self.slowed else self.twin
        return first + level * self.size


def plan_blocks(start: int, plan: Plan, tick: int = 0, origin: tuple[float, float] = (0.0, 0.0),
                replica: int = -1) -> list[Block]:
    """The three copies of a plan written from row ``start`` on."""
    m = len(plan.points) + 1
    return [Block(start, plan, False, start + m, tick, origin, replica),
            Block(start + m, plan, True, start, tick, origin, replica),
            Block(start + 2 * m, plan, True, start, tick, origin, replica)]


@dataclass(frozen=True)
class Navigation:
    """Every goal leader's setup, its blocks, and what each replica's leader knows."""

    setups: tuple[GoalSetup, ...]
    blocks: tuple[tuple[Block, ...], ...]  # per setup
    known: tuple[tuple[frozenset[int], ...], ...]  # per setup, per replica
    #: per setup, per replica: the time (s) the leader's last wait began (-inf: never;
    #: empty: never for any)
    waits: tuple[tuple[float, ...], ...] = ()
    #: per setup, per replica: the group's formation frame, (heading in radians, whether
    #: it points against the leader's heading), for a ``path.frame: group`` leader
    #: (empty for the others; GoalSetup.frame_next)
    frames: tuple[tuple[tuple[float, bool], ...], ...] = ()
    #: per setup, arrays derived from the fields above (engine.navigation: each leader's
    #: rows as tables, what each replica knows as a mask, its frame and wait as arrays),
    #: each beside the field value it was taken from and used only while that is the
    #: same object; not part of the value (None: taken afresh when needed)
    derived: Any = field(default=None, compare=False, repr=False)


def _plans(sc: Scenario) -> list[tuple[GoalSetup, Plan]]:
    return [(s, first_plan(s, sc.robots[s.index].pose, s.index)) for s in goal_setups(sc)]


def goal_rows(sc: Scenario) -> dict[int, np.ndarray]:
    """Robot index -> its first plan's position-speed rows (its three copies)."""
    return {s.index: np.concatenate([s.rows(p, 0), s.rows(p, 1), s.rows(p, 2)])
            for s, p in _plans(sc)}


def initial_navigation(sc: Scenario, replicas: int) -> Navigation | None:
    """The navigation bookkeeping at tick 0 (None without goal paths)."""
    if not sc.has_goal_paths():
        return None
    plans = _plans(sc)
    blocks_ = []
    for s, p in plans:
        o = (float(sc.robots[s.index].pose[0]), float(sc.robots[s.index].pose[1]))
        blocks_.append(tuple(plan_blocks(0, p, origin=o)))
    return Navigation(
        setups=tuple(s for s, _ in plans),
        blocks=tuple(blocks_),
        known=tuple((s.known0,) * replicas for s, _ in plans),
        frames=tuple(((math.radians(float(sc.robots[s.index].pose[2])), False),) * replicas
                     if s.group_frame else () for s, _ in plans),
    )
