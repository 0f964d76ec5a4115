"""Reinforcement-learning environments over robosquad scenarios (extra ``rl``:
gymnasium, pettingzoo). See docs/envs.md.

* :class:`FormationParallelEnv` (PettingZoo ``ParallelEnv``): one agent per follower;
* :class:`FormationEnv` (Gymnasium ``Env``): one shared policy for all followers;
* :class:`FormationVectorEnv` (Gymnasium ``VectorEnv``): replicas on the engine's
  replica axis, stepped in one call;
* :func:`make`: any scenario file as one of them.

The observation code (:mod:`robosquad.envs.observation`) and the ``policy`` control
law (:mod:`robosquad.envs.policy`) need numpy only; the environment classes are
imported on first use, so that a scenario running the ``policy`` law works without
gymnasium installed.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .observation import ObservationLayout, build_observation, percepts_from_observation
from .policy import FEATURES, PolicyLaw, features, load_policy, save_policy

__all__ = [
    "FEATURES",
    "FormationEnv",
    "FormationParallelEnv",
    "FormationVectorEnv",
    "ObservationLayout",
    "PolicyLaw",
    "build_observation",
    "features",
    "load_policy",
    "make",
    "percepts_from_observation",
    "save_policy",
]

_LAZY = {"FormationParallelEnv": ".parallel", "FormationEnv": ".single",
         "FormationVectorEnv": ".vector"}
APIS = ("parallel", "gymnasium", "vector")


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        try:
            mod = importlib.import_module(_LAZY[name], __name__)
        except ImportError as exc:
            raise ImportError(f"robosquad.envs.{name} needs the extra 'rl' "
                              f"(pip install 'robosquad[rl]'): {exc}") from exc
        return getattr(mod, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make(scenario: str | Mapping, api: str = "parallel", **options: Any) -> Any:
    """An environment of a scenario (file path, mapping or Scenario).

    ``api``: ``"parallel"`` (PettingZoo, the default), ``"gymnasium"`` or ``"vector"``
    (give ``num_envs``). ``options`` go to the environment (``render_mode``,
    ``action``, ``max_steps``, ...; docs/envs.md).
    """
    if api not in APIS:
        raise ValueError(f"api: expected one of {APIS}, got {api!r}")
    cls = {"parallel": "FormationParallelEnv", "gymnasium": "FormationEnv",
           "vector": "FormationVectorEnv"}[api]
    return __getattr__(cls)(scenario, **options)
