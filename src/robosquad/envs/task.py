"""The formation task shared by the three environments: options, spaces, one tick's
outcome (rewards, termination, truncation)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import api
from ..scenario import Scenario, load_scenario
from .core import Driver, check_penalty, rewards


@dataclass
class Outcome:
    """What one tick gives every replica: observations (R, A, size), rewards (R, A),
    terminated and truncated (R,), and the reward's parts (R, A) for ``info``."""

    obs: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    parts: dict[str, np.ndarray]


class Task:
    """A scenario as a learning task for its followers, R replicas at once.

    Options (the same for every environment, see docs/envs.md):
    ``action`` "force" (N, robot frame) or "velocity" ((v, omega)); ``obstacle_slots``
    (obstacle readings in the observation); ``max_steps`` (truncation; default the
    scenario's ``simulation.steps``); ``collision_penalty``, ``effort_penalty``
    (reward weights); ``terminate_on_collision``; ``overrides`` (dotted scenario fields,
    as ``--set``); ``threads`` (engine threads).
    """

    def __init__(self, scenario: Scenario | Mapping | str, replicas: int = 1, *,
                 action: str = "force", obstacle_slots: int = 4, max_steps: int | None = None,
                 collision_penalty: float = 1.0, effort_penalty: float = 0.01,
                 terminate_on_collision: bool = False,
                 overrides: Mapping[str, Any] | None = None,
                 noise: Sequence[Mapping[str, float]] | None = None,
                 threads: int = 1) -> None:
        sc = load_scenario(scenario)
        if overrides:
            sc = api.with_overrides(sc, overrides)
        self.scenario = sc
        self.max_steps = sc.simulation.steps if max_steps is None else int(max_steps)
        if self.max_steps < 1:
            raise ValueError(f"max_steps: expected an integer >= 1, got {max_steps!r}")
        self.collision_penalty = check_penalty("collision_penalty", collision_penalty)
        self.effort_penalty = check_penalty("effort_penalty", effort_penalty)
        self.terminate_on_collision = bool(terminate_on_collision)
        self.driver = Driver(sc, replicas, action=action, obstacle_slots=obstacle_slots,
                             noise=noise, threads=threads)
        self.layout = self.driver.layout
        self.agents = self.driver.agents
        self.bounds = self.driver.bounds
        ids = self.driver.robot_ids
        self.agent_names = [f"robot_{ids[i]}" for i in self.agents]

    @property
    def replicas(self) -> int:
        return self.driver.replicas

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        return self.driver.reset(seeds)

    def step(self, actions: np.ndarray) -> Outcome:
        actions = np.asarray(actions, dtype=float)
        want = (self.replicas, len(self.agents), 2)
        if actions.shape != want:
            raise ValueError(f"actions: expected shape {want}, got {actions.shape}")
        if not np.isfinite(actions).all():
            raise ValueError("actions: NaN or infinite values")
        obs = self.driver.advance(actions)
        r, parts = rewards(self.driver, actions, collision_penalty=self.collision_penalty,
                           effort_penalty=self.effort_penalty)
        R = self.replicas
        terminated = np.zeros(R, dtype=bool)
        if self.terminate_on_collision:
            terminated = parts["in_contact"].any(axis=-1)
        truncated = np.full(R, self.driver.steps_done >= self.max_steps) & ~terminated
        return Outcome(obs, r, terminated, truncated, parts)

    def close(self) -> None:
        self.driver.close()
