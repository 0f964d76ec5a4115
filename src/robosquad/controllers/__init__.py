"""Control laws as plug-ins: the built-in :class:`NeighborFollowing` (the default)
and the baselines, written against the tick contract (:mod:`robosquad.law`) and
registered under their names.

A scenario picks a law for all robots (``controller.law``) and, optionally, per
robot (``robots[k].law``); ``controller.laws.<name>`` is a law's parameter block.
See ``docs/controllers.md`` for writing one. The protocol and the registry live
in :mod:`robosquad.law` (re-exported here); the engine finds a law by its name
there and imports nothing of this package.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..law import (
    ENTRY_POINT_GROUP,
    PERCEPTS,
    Command,
    Context,
    Controller,
    ControllerError,
    Fused,
    Percepts,
    available,
    get,
    register,
    unregister,
)
from ..law import registry as registry
from .baselines import BASELINES
from .neighbor_following import NeighborFollowing

if TYPE_CHECKING:  # pragma: no cover - imported on first use (they need numba)
    from ..engine.laws import assign_laws, context_of

register(NeighborFollowing.name, NeighborFollowing)
for _law in BASELINES:
    register(_law.name, _law)

__all__ = [
    "ENTRY_POINT_GROUP",
    "PERCEPTS",
    "Command",
    "Context",
    "Controller",
    "ControllerError",
    "Fused",
    "NeighborFollowing",
    "Percepts",
    "assign_laws",
    "available",
    "context_of",
    "get",
    "register",
    "unregister",
]


def __getattr__(name: str) -> Any:
    # the engine's functions that build a team's laws, for scripts that build them by
    # hand; imported when asked for, so that this package loads without numba
    if name in ("assign_laws", "context_of"):
        from ..engine import laws

        return getattr(laws, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
