"""The tick contract: the one interface between the engine and every control law.

Below both: the engine (:mod:`robosquad.engine`) runs laws through it and imports
none; the laws (:mod:`robosquad.controllers`, and any plug-in) are written against
it. See ``docs/architecture.md`` ("The tick contract") and ``docs/controllers.md``.
"""

from .contract import (
    PERCEPTS,
    Command,
    Context,
    Controller,
    ControllerError,
    Fused,
    LawAssignment,
    Percepts,
    fused_offer,
)
from .registry import ENTRY_POINT_GROUP, available, get, register, unregister

__all__ = [
    "ENTRY_POINT_GROUP",
    "PERCEPTS",
    "Command",
    "Context",
    "Controller",
    "ControllerError",
    "Fused",
    "LawAssignment",
    "Percepts",
    "available",
    "fused_offer",
    "get",
    "register",
    "unregister",
]
