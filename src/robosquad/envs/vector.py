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
from .observation import ObservationLayout
from .task import Task


def _with_masks(parts: Mapping[str, np.ndarray], R: int) -> dict[str, Any]:
    """Gymnasium's vector ``info``: every key an array over the sub-environments, with
    ``_key`` saying which of them carry it (all, here)."""
    out: dict[str, Any] = {}
    for k, v in parts.items():
        out[k] = v
        out[f"_{k}"] = np.ones(R, dtype=bool)
    return out


class FormationVectorEnv(VectorEnv):
    """``num_envs`` replicas of a scenario's formation task, each with its own seed (and,
    with ``noise``, its own noise levels: one mapping of noise fields per replica).
    Observations (num_envs, A * size) and actions (num_envs, A * 2), each row what
    :class:`~robosquad.envs.FormationEnv` has.

    The replicas share the episode clock: they start together and all end at
    ``max_steps`` (truncation), so ``terminate_on_collision`` is not offered here.
    Autoreset follows Gymnasium's modes (``autoreset_mode``): ``"next_step"`` (the
    default: the step after the last one resets the replicas, ignores the actions and
    returns zero rewards, no termination or truncation) or ``"same_step"`` (the last
    step returns the first observation of the next episodes, its own in
    ``info["final_obs"]`` and its info in ``info["final_info"]``). The next episodes'
    seeds continue from the replicas' generator (seeded by ``reset(seed=...)``).
    """

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, scenario: Scenario | Mapping | str, num_envs: int, *,
                 noise: Sequence[Mapping[str, float]] | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
                 **options: Any) -> None:
        if isinstance(num_envs, bool) or int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs: expected an integer >= 1, got {num_envs!r}")
        if options.get("terminate_on_collision"):
            raise ValueError("terminate_on_collision: not offered by the vector environment "
                             "(its replicas share one episode clock)")
        modes = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
        names = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}
        mode = names.get(autoreset_mode, autoreset_mode) if isinstance(autoreset_mode, str) \
            else autoreset_mode
        if mode not in modes:
            raise ValueError(f"autoreset_mode: expected one of {sorted(names)}, "
                             f"got {autoreset_mode!r}")
        self.autoreset_mode = mode
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.task = Task(scenario, int(num_envs), noise=noise, **options)
        self.num_envs = int(num_envs)
        A, size = len(self.task.agents), self.task.layout.size
        dt = self.task.obs_dtype
        hi = self.task.obs_high
        self.single_observation_space = spaces.Box(-hi, hi, shape=(A * size,), dtype=dt)
        b = self.task.action_high.ravel().astype(dt)
        self.single_action_space = spaces.Box(-b, b, dtype=dt)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self._needs_reset = True
        self._started = False
        self._seed_rng = np.random.default_rng()

    @property
    def agents_per_env(self) -> int:
        return len(self.task.agents)

    @property
    def layout(self) -> ObservationLayout:
        return self.task.layout

    def expert_action(self) -> np.ndarray:
        """(num_envs, A * 2): every follower's scenario-law action for the next step."""
        return self.task.expert_action().reshape(self.num_envs, -1).astype(
            self.single_action_space.dtype)

    def _flat(self, obs: np.ndarray) -> np.ndarray:
        return obs.reshape(self.num_envs, -1)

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
        self._started = True
        self.seeds = seeds
        return self._flat(obs), _with_masks({"seed": np.array(seeds)}, R)

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        R = self.num_envs
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if self._needs_reset:  # next-step autoreset
            obs, info = self.reset()
            z = np.zeros(R, dtype=bool)
            return obs, np.zeros(R), z, z.copy(), info
        a = np.asarray(actions, dtype=float)
        A = self.agents_per_env
        if a.shape != (R, 2 * A):
            raise ValueError(f"actions: expected shape {(R, 2 * A)}, got {a.shape}")
        out = self.task.step(a.reshape(R, A, 2))
        parts = dict(out.parts)
        parts["agent_rewards"] = out.rewards
        info = _with_masks(parts, R)
        obs = self._flat(out.obs)
        done = out.terminated | out.truncated
        if done.all():
            if self.autoreset_mode == AutoresetMode.SAME_STEP:
                final_obs = obs
                obs, reset_info = self.reset_replicas()
                info.update(_with_masks({"final_obs": final_obs, "final_info": parts}, R))
                info.update(reset_info)
            else:
                self._needs_reset = True
        return obs, out.rewards.mean(axis=-1), out.terminated, out.truncated, info

    def reset_replicas(self) -> tuple[np.ndarray, dict[str, Any]]:
        """The next episodes of every replica, seeded from the replicas' generator."""
        seeds = [int(s) for s in self._seed_rng.integers(2**31, size=self.num_envs)]
        self.seeds = seeds
        obs = self.task.reset(seeds)
        return self._flat(obs), _with_masks({"seed": np.array(seeds)}, self.num_envs)

    def close_extras(self, **kwargs: Any) -> None:
        self.task.close()
