"""Goal leaders' plans as the engine holds them: the blocks of position-speed rows each
plan takes and what each replica's leader knows (docs/model.md, "Goal-directed
navigation").

Data and their first values only, below the model and the team that store them;
replanning between ticks, which reads the model and the tick's outputs, is
:mod:`.navigation`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scenario.model import Scenario
from ..scenario.navigation import GoalSetup, Plan, first_plan, goal_setups

__all__ = ["Block", "Navigation", "goal_rows", "initial_navigation"]


@dataclass(frozen=True)
class Block:
    """One plan in a leader's rows: rows ``start`` to ``start + len(plan.points)`` (the
    last one its park row), at the slowed speeds or not; ``twin`` is the other copy."""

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


@dataclass(frozen=True)
class Navigation:
    """Every goal leader's setup, its blocks, and what each replica's leader knows."""

    setups: tuple[GoalSetup, ...]
    blocks: tuple[tuple[Block, ...], ...]  # per setup
    known: tuple[tuple[frozenset[int], ...], ...]  # per setup, per replica


def _plans(sc: Scenario) -> list[tuple[GoalSetup, Plan]]:
    return [(s, first_plan(s, sc.robots[s.index].pose, s.index)) for s in goal_setups(sc)]


def goal_rows(sc: Scenario) -> dict[int, np.ndarray]:
    """Robot index -> its first plan's position-speed rows (the block, then its twin)."""
    return {s.index: np.concatenate([s.rows(p, False), s.rows(p, True)])
            for s, p in _plans(sc)}


def initial_navigation(sc: Scenario, replicas: int) -> Navigation | None:
    """The navigation bookkeeping at tick 0 (None without goal paths)."""
    if not sc.has_goal_paths():
        return None
    plans = _plans(sc)
    blocks_ = []
    for s, p in plans:
        m = len(p.points) + 1
        o = (float(sc.robots[s.index].pose[0]), float(sc.robots[s.index].pose[1]))
        blocks_.append((Block(0, p, False, m, origin=o), Block(m, p, True, 0, origin=o)))
    return Navigation(
        setups=tuple(s for s, _ in plans),
        blocks=tuple(blocks_),
        known=tuple((s.known0,) * replicas for s, _ in plans),
    )
