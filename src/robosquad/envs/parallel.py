"""``FormationParallelEnv``: the PettingZoo parallel API, one agent per follower."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from ..scenario import Scenario
from .observation import ObservationLayout
from .render import RENDER_MODES, Renderer, Rendering, check_render_mode
from .task import Task


class FormationParallelEnv(Rendering, ParallelEnv):
    """Every follower of a scenario is an agent (``robot_<id>``); group leaders drive
    their paths with their own law. See docs/envs.md for the observation, the action,
    the reward, termination and truncation.

    >>> env = parallel_env("examples/groupB_grid6_eight.yaml")  # doctest: +SKIP
    >>> obs, infos = env.reset(seed=1)  # doctest: +SKIP
    """

    metadata: dict[str, Any] = {"render_modes": list(RENDER_MODES),
                                "name": "robosquad_formation_v0", "render_fps": 10,
                                "is_parallelizable": True}

    def __init__(self, scenario: Scenario | Mapping | str, *, render_mode: str | None = None,
                 **options: Any) -> None:
        self.render_mode = check_render_mode(render_mode)
        self.task = Task(scenario, 1, **options)
        self.possible_agents = list(self.task.agent_names)
        self.agents: list[str] = []
        self._index = {a: k for k, a in enumerate(self.possible_agents)}
        size = self.task.layout.size
        dt = self.task.obs_dtype
        hi = self.task.obs_high
        self._obs_spaces = {a: spaces.Box(-hi, hi, shape=(size,), dtype=dt)
                            for a in self.possible_agents}
        b = self.task.action_high.astype(dt)
        self._act_spaces = {a: spaces.Box(-b[k], b[k], dtype=dt)
                            for a, k in self._index.items()}
        self._np_random, _ = seeding.np_random(None)
        self._renderer: Renderer | None = None
        self.timestep = 0

    # the spaces are fixed objects: PettingZoo's checkers compare them by identity
    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_spaces[agent]

    @property
    def layout(self) -> ObservationLayout:
        """Where each number sits in an observation (:class:`ObservationLayout`)."""
        return self.task.layout

    def expert_action(self) -> dict[str, np.ndarray]:
        """Every live agent's scenario-law action for the next step
        (:meth:`Task.expert_action`), in its action space's units."""
        e = self.task.expert_action()[0]
        return {a: e[self._index[a]].astype(self._act_spaces[a].dtype) for a in self.agents}

    def reset(self, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[dict, dict]:
        if seed is not None:
            self._np_random, _ = seeding.np_random(seed)
            engine_seed = int(seed)
        else:
            engine_seed = int(self._np_random.integers(2**31))
        obs = self.task.reset([engine_seed])
        self.agents = list(self.possible_agents)
        self.timestep = 0
        self.seed_used = engine_seed
        if self.render_mode == "human":
            self.render()
        return self._split(obs[0]), {a: {} for a in self.agents}

    def _split(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        return {a: rows[self._index[a]] for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError("the episode is over (no live agents): call reset()")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"actions: no action for agents {missing}")
        acts = np.zeros((1, len(self.possible_agents), 2))
        for a in self.agents:
            acts[0, self._index[a]] = np.asarray(actions[a], dtype=float).reshape(2)
        out = self.task.step(acts)
        self.timestep += 1
        live = list(self.agents)
        obs = self._split(out.obs[0])
        rew = {a: float(out.rewards[0, self._index[a]]) for a in live}
        term = {a: bool(out.terminated[0]) for a in live}
        trunc = {a: bool(out.truncated[0]) for a in live}
        infos = {a: {k: float(v[0, self._index[a]]) for k, v in out.parts.items()} for a in live}
        if out.terminated[0] or out.truncated[0]:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rew, term, trunc, infos


def parallel_env(scenario: Scenario | Mapping | str, **options: Any) -> FormationParallelEnv:
    """PettingZoo's entry point: the followers of ``scenario`` as a parallel
    environment (``robosquad.envs.parallel_env(...)``; options as
    :class:`FormationParallelEnv`)."""
    return FormationParallelEnv(scenario, **options)
