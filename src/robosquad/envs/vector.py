"""``FormationVectorEnv``: R replicas of :class:`FormationEnv` on the engine's replica
axis, reset and stepped in one call each (one engine tick for all of them)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..scenario import Scenario
from .task import Task


class FormationVectorEnv(VectorEnv):
    """``num_envs`` replicas of a scenario's formation task, each with its own seed (and,
    with ``noise``, its own noise levels: one mapping of noise fields per replica).

    The replicas share the episode clock: they start together and end together at
    ``max_steps`` (truncation), so ``terminate_on_collision`` is not offered here.
    Autoreset is gymnasium's next-step mode: the ``step`` after the last one resets
    every replica, ignores the actions and returns zero rewards.
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, scenario: Scenario | Mapping | str, num_envs: int, *,
                 noise: Sequence[Mapping[str, float]] | None = None, **options: Any) -> None:
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs: expected an integer >= 1, got {num_envs!r}")
        if options.get("terminate_on_collision"):
            raise ValueError("terminate_on_collision: not offered by the vector environment "
                             "(its replicas share one episode clock)")
        self.task = Task(scenario, int(num_envs), noise=noise, **options)
        self.num_envs = int(num_envs)
        A, size = len(self.task.agents), self.task.layout.size
        self.single_observation_space = spaces.Box(-np.inf, np.inf, shape=(A, size),
                                                   dtype=np.float64)
        b = self.task.bounds
        self.single_action_space = spaces.Box(-b, b, dtype=np.float64)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self._needs_reset = True
        self._seed_rng = np.random.default_rng()

    @property
    def agents_per_env(self) -> int:
        return len(self.task.agents)

    def reset(self, *, seed: int | Sequence[int] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        R = self.num_envs
        if seed is None:
            seeds = [int(s) for s in self._seed_rng.integers(2**31, size=R)]
        elif isinstance(seed, int | np.integer):
            # gymnasium's convention: replica r gets seed + r
            self._seed_rng = np.random.default_rng(int(seed))
            seeds = [int(seed) + r for r in range(R)]
        else:
            seeds = [int(s) for s in seed]
            if len(seeds) != R:
                raise ValueError(f"seed: expected {R} seeds, got {len(seeds)}")
            self._seed_rng = np.random.default_rng(seeds)
        obs = self.task.reset(seeds)
        self._needs_reset = False
        self.seeds = seeds
        return obs, {"seed": np.array(seeds)}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        R = self.num_envs
        if self._needs_reset:
            obs, info = self.reset()
            z = np.zeros(R, dtype=bool)
            return obs, np.zeros(R), z, z.copy(), info
        out = self.task.step(np.asarray(actions, dtype=float))
        done = out.terminated | out.truncated
        self._needs_reset = bool(done.all())
        info = dict(out.parts)
        info["agent_rewards"] = out.rewards
        return out.obs, out.rewards.mean(axis=-1), out.terminated, out.truncated, info

    def close_extras(self, **kwargs: Any) -> None:
        self.task.close()
