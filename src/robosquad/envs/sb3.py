"""``FormationSB3VecEnv``: the followers of R replicas as Stable-Baselines3's vectorised
environment, one sub-environment per follower (extra ``learn``).

Stable-Baselines3 trains one policy on the rows of a ``VecEnv``; with every follower of
every replica a row, ``PPO("MlpPolicy", FormationSB3VecEnv(scenario, replicas=8))``
learns the shared policy that :class:`~robosquad.envs.FormationEnv` describes (each
follower acts on its own observation, size ``layout.size``, and gets its own reward)
from R x A transitions a step, with no wrapper. Episodes of all replicas end together
(truncation at ``max_steps``); the step that ends them returns the next episodes' first
observations, the last ones in ``info["terminal_observation"]`` and
``info["TimeLimit.truncated"]`` set, as Stable-Baselines3's own vectorised environments
do.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from ..scenario import Scenario
from .task import Task


class FormationSB3VecEnv(VecEnv):
    """R replicas x A followers as R * A sub-environments of Stable-Baselines3 (options
    as :class:`~robosquad.envs.task.Task`'s, ``terminate_on_collision`` excepted)."""

    def __init__(self, scenario: Scenario | Mapping | str, replicas: int = 1, *,
                 noise: Sequence[Mapping[str, float]] | None = None, seed: int = 0,
                 **options: Any) -> None:
        if options.get("terminate_on_collision"):
            raise ValueError("terminate_on_collision: not offered here (the replicas share "
                             "one episode clock)")
        if isinstance(replicas, bool) or int(replicas) != replicas or replicas < 1:
            raise ValueError(f"replicas: expected an integer >= 1, got {replicas!r}")
        self.task = Task(scenario, int(replicas), noise=noise, **options)
        self.replicas = int(replicas)
        A, size = len(self.task.agents), self.task.layout.size
        dt = self.task.obs_dtype
        hi = self.task.obs_high
        obs_space = spaces.Box(-hi, hi, shape=(size,), dtype=dt)
        b = self.task.action_high.max(axis=0).astype(dt)
        if not self.task.normalised and not np.allclose(self.task.action_high, b):
            raise ValueError("units='physical': the followers' action bounds differ, so no "
                             "one action space fits them all; use units='normalised'")
        act_space = spaces.Box(-b, b, dtype=dt)
        self.render_mode = None
        super().__init__(self.replicas * A, obs_space, act_space)
        self.agents_per_replica = A
        self._rng = np.random.default_rng(seed)
        self._actions: np.ndarray | None = None
        self._returns = np.zeros(self.num_envs)
        self._lengths = 0

    def _replica_seeds(self) -> list[int]:
        given = [s for s in self._seeds[:: self.agents_per_replica]] if any(
            s is not None for s in self._seeds) else None
        if given is not None:
            self._rng = np.random.default_rng([int(s) for s in given if s is not None])
        return [int(s) for s in self._rng.integers(2**31, size=self.replicas)]

    def reset(self) -> np.ndarray:
        obs = self.task.reset(self._replica_seeds())
        self._reset_seeds()
        self._reset_options()
        self._returns[:] = 0.0
        self._lengths = 0
        return obs.reshape(self.num_envs, -1)

    def expert_action(self) -> np.ndarray:
        """(R * A, 2) every follower's scenario-law action for the next step."""
        return self.task.expert_action().reshape(self.num_envs, 2).astype(
            self.action_space.dtype)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=float)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        assert self._actions is not None, "step_async first"
        R, A = self.replicas, self.agents_per_replica
        out = self.task.step(self._actions.reshape(R, A, 2))
        obs = out.obs.reshape(self.num_envs, -1)
        rew = out.rewards.reshape(-1).astype(np.float32)
        self._returns += rew
        self._lengths += 1
        done_r = out.terminated | out.truncated
        dones = np.repeat(done_r, A)
        parts = {k: v.reshape(-1) for k, v in out.parts.items()}
        infos: list[dict[str, Any]] = [{k: float(v[i]) for k, v in parts.items()}
                                       for i in range(self.num_envs)]
        if done_r.all():
            trunc = np.repeat(out.truncated & ~out.terminated, A)
            for i in range(self.num_envs):
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(trunc[i])
                infos[i]["episode"] = {"r": float(self._returns[i]), "l": self._lengths}
            obs = self.reset()
        return obs, rew, dones, infos

    def close(self) -> None:
        self.task.close()

    # ---- the rest of Stable-Baselines3's VecEnv interface: one process, no wrappers
    def _indices(self, indices: None | int | Iterable[int]) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: None | int | Iterable[int] = None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any,
                 indices: None | int | Iterable[int] = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any,
                   indices: None | int | Iterable[int] = None, **method_kwargs: Any) -> list[Any]:
        return [getattr(self, method_name)(*method_args, **method_kwargs)
                for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type,
                       indices: None | int | Iterable[int] = None) -> list[bool]:
        return [False for _ in self._indices(indices)]
