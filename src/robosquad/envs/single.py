"""``FormationEnv``: the Gymnasium API, one shared policy for all the followers.

Why shared rather than one learning follower: the followers are the same robots doing
the same thing relative to their own leaders, so one policy applied to each follower's
own observation is the natural controller (it is what the ``policy`` law runs), and a
single learner among fixed neighbours would learn to exploit them rather than to
follow. The observation is the followers' rows stacked, (A, size); the action is one
row per follower, (A, 2); the reward is the mean of the followers' rewards (a team
reward; ``info["agent_rewards"]`` has each one).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from ..scenario import Scenario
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
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(A, size), dtype=np.float64)
        b = self.task.bounds
        self.action_space = spaces.Box(-b, b, dtype=np.float64)
        self._renderer: Renderer | None = None

    @property
    def layout(self):  # type: ignore[no-untyped-def]
        return self.task.layout

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        engine_seed = int(seed) if seed is not None else int(self.np_random.integers(2**31))
        obs = self.task.reset([engine_seed])[0]
        if self.render_mode == "human":
            self.render()
        return obs, {"seed": engine_seed}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        out = self.task.step(np.asarray(action, dtype=float)[None])
        info = {k: v[0] for k, v in out.parts.items()}
        info["agent_rewards"] = out.rewards[0]
        if self.render_mode == "human":
            self.render()
        return (out.obs[0], float(out.rewards[0].mean()), bool(out.terminated[0]),
                bool(out.truncated[0]), info)
