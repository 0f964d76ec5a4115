"""``FormationEnv``: the Gymnasium API, one shared policy for all the followers.

Why shared rather than one learning follower: the followers are the same robots doing
the same thing relative to their own leaders, so one policy applied to each follower's
own observation is the natural controller (it is what the ``policy`` law runs), and a
single learner among fixed neighbours would learn to exploit them rather than to
follow. The observation is the followers' rows one after the other, flat (A * size,);
the action likewise (A * 2,), agent k's (v, omega) or force at ``2k, 2k + 1``; the
reward is the mean of the followers' rewards (a team reward; ``info["agent_rewards"]``
has each one). Registered as ``robosquad/Formation-v0`` (``import robosquad.envs``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from ..scenario import Scenario
from .observation import ObservationLayout
from .render import RENDER_MODES, Renderer, Rendering, check_render_mode
from .task import Task


class FormationEnv(Rendering, gymnasium.Env):
    """The formation task of a scenario as a single-agent Gymnasium environment (see
    docs/envs.md); the options are :class:`robosquad.envs.task.Task`'s."""

    metadata: dict[str, Any] = {"render_modes": list(RENDER_MODES), "render_fps": 10}

    def __init__(self, scenario: Scenario | Mapping | str, *, render_mode: str | None = None,
                 **options: Any) -> None:
        self.render_mode = check_render_mode(render_mode)
        self.task = Task(scenario, 1, **options)
        A, size = len(self.task.agents), self.task.layout.size
        hi = self.task.obs_high
        self.observation_space = spaces.Box(-hi, hi, shape=(A * size,),
                                            dtype=self.task.obs_dtype)
        b = self.task.action_high.ravel()
        self.action_space = spaces.Box(-b.astype(self.task.obs_dtype),
                                       b.astype(self.task.obs_dtype),
                                       dtype=self.task.obs_dtype)
        self._renderer: Renderer | None = None

    @property
    def layout(self) -> ObservationLayout:
        """Where each number sits in an agent's row (:class:`ObservationLayout`)."""
        return self.task.layout

    def expert_action(self) -> np.ndarray:
        """The action (flat, like :attr:`action_space`) that gives every follower its
        scenario law's command for the next step (:meth:`Task.expert_action`)."""
        return self.task.expert_action()[0].ravel().astype(self.action_space.dtype)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        engine_seed = int(seed) if seed is not None else int(self.np_random.integers(2**31))
        obs = self.task.reset([engine_seed])[0]
        if self.render_mode == "human":
            self.render()
        return obs.ravel(), {"seed": engine_seed}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        A = len(self.task.agents)
        a = np.asarray(action, dtype=float)
        if a.size != 2 * A:
            raise ValueError(f"action: expected {2 * A} numbers (2 per follower), got "
                             f"shape {a.shape}")
        out = self.task.step(a.reshape(1, A, 2))
        info: dict[str, Any] = {k: v[0] for k, v in out.parts.items()}
        info["agent_rewards"] = out.rewards[0]
        if self.render_mode == "human":
            self.render()
        return (out.obs[0].ravel(), float(out.rewards[0].mean()), bool(out.terminated[0]),
                bool(out.truncated[0]), info)
