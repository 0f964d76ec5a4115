"""The formation task shared by the environments: options, units, one tick's outcome
(rewards and their parts, termination, truncation) and the expert."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import api
from ..scenario import Scenario
from .core import ActionMap, Driver, check_penalty
from .observation import OBSERVATION_CLIP, formation_spacing, normalise, observation_scale

UNITS = ("normalised", "physical")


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
    ``action`` "velocity" (a (v, omega) command) or "force" (a force through the
    robot's dynamics); ``residual`` (the action is added to the expert's command);
    ``units`` "normalised" (float32 observations in documented scales, clipped to
    +-10; actions in [-1, 1], scaled inside) or "physical" (float64, the percepts' and
    the command's own units); ``obstacle_slots`` (obstacle readings in the
    observation); ``max_steps`` (truncation; default the scenario's
    ``simulation.steps``); ``contact_penalty``, ``effort_penalty`` (reward weights);
    ``terminate_on_collision``; ``overrides`` (dotted scenario fields, as ``--set``);
    ``threads`` (engine threads).
    """

    def __init__(self, scenario: Scenario | Mapping | str, replicas: int = 1, *,
                 action: str = "velocity", residual: bool = False,
                 units: str = "normalised", obstacle_slots: int = 4,
                 max_steps: int | None = None, contact_penalty: float = 1.0,
                 effort_penalty: float = 0.01, terminate_on_collision: bool = False,
                 overrides: Mapping[str, Any] | None = None,
                 noise: Sequence[Mapping[str, float]] | None = None,
                 threads: int = 1) -> None:
        sc = api.load_scenario(scenario)
        if overrides:
            sc = api.with_overrides(sc, overrides)
        if units not in UNITS:
            raise ValueError(f"units: expected one of {UNITS}, got {units!r}")
        if not isinstance(residual, bool | np.bool_):
            raise TypeError(f"residual: expected true or false, got {residual!r}")
        self.scenario = sc
        self.units = units
        self.max_steps = sc.simulation.steps if max_steps is None else int(max_steps)
        if self.max_steps < 1:
            raise ValueError(f"max_steps: expected an integer >= 1, got {max_steps!r}")
        self.contact_penalty = check_penalty("contact_penalty", contact_penalty)
        self.effort_penalty = check_penalty("effort_penalty", effort_penalty)
        self.terminate_on_collision = bool(terminate_on_collision)
        self.driver = Driver(sc, replicas, obstacle_slots=obstacle_slots, noise=noise,
                             threads=threads)
        self.actions = ActionMap(self.driver, action, bool(residual))
        self._scale = np.ascontiguousarray(self.actions.scale, dtype=float)
        self.layout = self.driver.layout
        self.agents = self.driver.agents
        self.context = self.driver.context
        self.spacing = formation_spacing(self.context)
        self.obs_scale = observation_scale(self.context, self.layout)
        ids = self.driver.robot_ids
        self.agent_names = [f"robot_{ids[i]}" for i in self.agents]

    # ------------------------------------------------------------------ spaces
    @property
    def normalised(self) -> bool:
        return self.units == "normalised"

    @property
    def action_high(self) -> np.ndarray:
        """(A, 2) the action bound: 1 normalised, :attr:`ActionMap.scale` physical."""
        if self.normalised:
            return np.ones_like(self.actions.scale)
        return self.actions.scale.copy()

    @property
    def obs_dtype(self) -> type:
        return np.float32 if self.normalised else np.float64

    @property
    def obs_high(self) -> float:
        return OBSERVATION_CLIP if self.normalised else np.inf

    @property
    def replicas(self) -> int:
        return self.driver.replicas

    # ------------------------------------------------------------------ ticks
    def _obs(self, raw: np.ndarray) -> np.ndarray:
        return normalise(raw, self.obs_scale) if self.normalised else raw

    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        return self._obs(self.driver.reset(seeds))

    def physical(self, actions: Any) -> np.ndarray:
        """Actions in the environment's units (R, A, 2) -> physical units (float64),
        checked; normalised actions are clipped to [-1, 1] first."""
        a = np.asarray(actions, dtype=float)
        want = (self.replicas, len(self.agents), 2)
        if a.shape != want:
            raise ValueError(f"actions: expected shape {want}, got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError("actions: NaN or infinite values")
        if self.normalised:
            a = np.clip(a, -1.0, 1.0) * self.actions.scale
        return a

    def expert_action(self) -> np.ndarray:
        """(R, A, 2) the action, in the environment's units, that gives every agent the
        command its scenario law (neighbor following by default) computes for the tick
        about to run; zero in residual mode. Normalised, it may leave [-1, 1] where the
        law commands more than the action's range (the actuator saturates either)."""
        a = self.actions.expert(self.driver)
        if self.normalised:
            out: np.ndarray = (a / self.actions.scale).astype(np.float32)
            return out
        return a

    def step(self, actions: Any) -> Outcome:
        phys = self.physical(actions)
        obs = self._obs(self.driver.advance(self.actions.to_force(phys, self.driver)))
        r, parts = self.rewards(phys)
        R = self.replicas
        terminated = np.zeros(R, dtype=bool)
        if self.terminate_on_collision:
            terminated = parts["contact"].any(axis=-1)
        truncated = np.full(R, self.driver.steps_done >= self.max_steps) & ~terminated
        return Outcome(obs, r, terminated, truncated, parts)

    def rewards(self, phys: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(R, A) reward of the tick just done and its parts:
        ``-slot_error / spacing - contact_penalty * contact - effort_penalty * effort``;
        ``contact`` 1 where the agent touches a robot or an obstacle after the tick (the
        engine's contacts), ``effort`` half the squared action as a fraction of its
        range (1 at the corner of the box; the residual's in residual mode)."""
        from .kernels import reward_rows  # compiled: imported when an environment steps

        d = self.driver
        err = d.slot_error(d.pose())
        contact = d.contact()
        scaled, effort, r = (np.empty(err.shape) for _ in range(3))
        reward_rows(err, contact, np.ascontiguousarray(phys, dtype=float), self._scale,
                    float(self.spacing), self.contact_penalty, self.effort_penalty, scaled,
                    effort, r)
        return r, {"slot_error": err, "slot_error_scaled": scaled, "contact": contact,
                   "effort": effort}

    def rewards_numpy(self, phys: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """:meth:`rewards` as numpy passes: the expression the compiled pass follows (the
        tests hold the two equal, bit for bit)."""
        err = self.driver.slot_error_numpy(self.driver.pose())
        contact = self.driver.in_contact().astype(float)
        frac = phys / self.actions.scale
        effort = 0.5 * (frac * frac).sum(-1)
        scaled = err / self.spacing
        r = -scaled - self.contact_penalty * contact - self.effort_penalty * effort
        return r, {"slot_error": err, "slot_error_scaled": scaled, "contact": contact,
                   "effort": effort}

    def close(self) -> None:
        self.driver.close()
