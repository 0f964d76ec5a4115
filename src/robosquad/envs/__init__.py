"""Reinforcement-learning environments over robosquad scenarios (extra ``rl``:
gymnasium, pettingzoo; extra ``learn`` adds Stable-Baselines3 on CPU torch). See
docs/envs.md and docs/learning.md.

* :class:`FormationParallelEnv` (PettingZoo ``ParallelEnv``; :func:`parallel_env`):
  one agent per follower;
* :class:`FormationEnv` (Gymnasium ``Env``, registered as ``robosquad/Formation-v0``):
  one shared policy for all followers;
* :class:`FormationVectorEnv` (Gymnasium ``VectorEnv``): replicas on the engine's
  replica axis, stepped in one call;
* :class:`FormationSB3VecEnv` (Stable-Baselines3 ``VecEnv``): every follower of every
  replica a row, for ``PPO("MlpPolicy", env)`` as it is;
* :func:`make`: any scenario file as one of them; :func:`expert_action`: the action
  the scenario's own law (neighbor following) takes, in any of them.

The observation code (:mod:`robosquad.envs.observation`) and the ``policy`` control
law (:mod:`robosquad.envs.policy`) need numpy only; the environment classes are
imported on first use, so that a scenario running the ``policy`` law works without
gymnasium installed.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Mapping
from typing import Any

from .observation import (
    ObservationLayout,
    build_observation,
    normalise,
    observation_scale,
    percepts_from_observation,
)
from .policy import FEATURES, PolicyLaw, features, load_policy, save_policy
from .task import Task

__all__ = [
    "ENV_ID",
    "FEATURES",
    "FormationEnv",
    "FormationParallelEnv",
    "FormationSB3VecEnv",
    "FormationVectorEnv",
    "ObservationLayout",
    "PolicyLaw",
    "Task",
    "build_observation",
    "expert_action",
    "features",
    "load_policy",
    "make",
    "normalise",
    "observation_scale",
    "parallel_env",
    "percepts_from_observation",
    "save_policy",
]

#: the Gymnasium id of :class:`FormationEnv` (``gymnasium.make(ENV_ID, scenario=...)``)
ENV_ID = "robosquad/Formation-v0"
_LAZY = {"FormationParallelEnv": (".parallel", "rl"), "FormationEnv": (".single", "rl"),
         "FormationVectorEnv": (".vector", "rl"), "parallel_env": (".parallel", "rl"),
         "FormationSB3VecEnv": (".sb3", "learn")}
APIS = ("parallel", "gymnasium", "vector", "sb3")


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module, extra = _LAZY[name]
        try:
            mod = importlib.import_module(module, __name__)
        except ImportError as exc:
            raise ImportError(f"robosquad.envs.{name} needs the extra {extra!r} "
                              f"(pip install 'robosquad[{extra}]'): {exc}") from exc
        return getattr(mod, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _register() -> None:
    """``robosquad/Formation-v0`` in Gymnasium's registry (when gymnasium is there),
    with the vector environment as its vector entry point."""
    if importlib.util.find_spec("gymnasium") is None:
        return
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(ENV_ID, entry_point="robosquad.envs.single:FormationEnv",
                           vector_entry_point="robosquad.envs.vector:FormationVectorEnv",
                           disable_env_checker=False)


_register()


def make(scenario: str | Mapping, api: str = "parallel", **options: Any) -> Any:
    """An environment of a scenario (file path, example name, mapping or Scenario).

    ``api``: ``"parallel"`` (PettingZoo, the default), ``"gymnasium"``, ``"vector"``
    (give ``num_envs``) or ``"sb3"`` (give ``replicas``). ``options`` go to the
    environment (``render_mode``, ``action``, ``residual``, ``units``, ``max_steps``,
    ...; docs/envs.md).
    """
    if api not in APIS:
        raise ValueError(f"api: expected one of {APIS}, got {api!r}")
    cls = {"parallel": "FormationParallelEnv", "gymnasium": "FormationEnv",
           "vector": "FormationVectorEnv", "sb3": "FormationSB3VecEnv"}[api]
    return __getattr__(cls)(scenario, **options)


def expert_action(env: Any) -> Any:
    """The action, in ``env``'s own action format, with which every follower does what
    its scenario law (neighbor following by default) does at this step: bit for bit
    the law's command (docs/envs.md "Expert and residual"). ``env`` is any of this
    package's environments, Gymnasium wrappers around one included."""
    inner = getattr(env, "unwrapped", env)
    if not hasattr(inner, "expert_action"):
        raise TypeError(f"expert_action: {type(env).__name__} is not a robosquad "
                        "environment")
    return inner.expert_action()
