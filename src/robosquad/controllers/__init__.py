"""Control laws as plug-ins: the :class:`Controller` protocol, the registry, and the
built-in :class:`NeighborFollowing` (the default).

A scenario picks a law for all robots (``controller.law``) and, optionally, per
robot (``robots[k].law``); ``controller.laws.<name>`` is a law's parameter block.
See ``docs/controllers.md`` for writing one.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..scenario.model import Scenario
from .base import PERCEPTS, Command, Context, Controller, ControllerError, Percepts
from .baselines import BASELINES
from .neighbor_following import NeighborFollowing
from .registry import ENTRY_POINT_GROUP, available, get, register, unregister

if TYPE_CHECKING:  # the engine imports this package: its types only for the checker
    from ..engine.model import LawAssignment
    from ..engine.team import Team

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
    "NeighborFollowing",
    "Percepts",
    "assign_laws",
    "available",
    "context_of",
    "get",
    "register",
    "unregister",
]


def context_of(team: Team, engine_arrays: dict[str, np.ndarray] | None = None) -> Context:
    """The :class:`Context` of a compiled team (``robosquad.engine.Team``)."""
    return Context(
        robot_ids=team.ids.copy(),
        dt=team.dt,
        max_force=team.f_max,
        mass=team.mass.copy(),
        diameter=team.diameter.copy(),
        max_wheel=team.max_wheel.copy(),
        turn_length=team.turn_length.copy(),
        has_leaders=team.has_leaders.copy(),
        edge_follower=team.edge_follower.copy(),
        edge_leader=team.edge_leader.copy(),
        edge_distance=team.edge_d2.copy(),
        edge_angle=team.edge_gamma.copy(),
        edge_weight=team.edge_weight.copy(),
        slots=team.slots.copy(),
        group_leader=team.group_leader.copy(),
        k_c=team.k_c.copy(),
        control_radius=team.r_ctrl,
        robot_range=team.robot_range,
        engine_arrays=engine_arrays,
    )


def assign_laws(
    scenario: Scenario, team: Team, engine_arrays: dict[str, np.ndarray] | None = None
) -> tuple[LawAssignment, ...]:
    """The laws of a scenario and the robots each drives, checked against what the
    scenario's robots can sense and send.

    ``team`` is ``robosquad.engine.compile_team(scenario)``; ``engine_arrays`` its
    packed constants (computed here when not given), which the built-in law needs.
    Raises :class:`ControllerError` naming the field (``controller.law``,
    ``robots[k].law``, ``controller.laws.<name>``) when a law cannot run.
    """
    from ..engine.model import LawAssignment, pack

    if engine_arrays is None:
        engine_arrays = pack(team)

    default = scenario.controller.law
    chosen: dict[str, list[int]] = {}
    where: dict[str, str] = {}
    for k, rb in enumerate(scenario.robots):
        name = rb.law if rb.law is not None else default
        chosen.setdefault(name, []).append(k)
        where.setdefault(name, f"robots[{k}].law" if rb.law is not None else "controller.law")
    for name in scenario.controller.laws:
        get(name, f"controller.laws.{name}")
    ctx = context_of(team, engine_arrays)
    out = []
    for name, robots in chosen.items():
        cls = get(name, where[name])
        if cls.communication == "required" and not scenario.communication.enabled:
            raise ControllerError(
                where[name],
                f"law {name!r} needs communication (the leaders' heading and speed by "
                "radio), but communication.enabled is false",
            )
        params = scenario.controller.laws.get(name, {})
        try:
            ctrl = cls(ctx, params)
        except ControllerError:
            raise
        except (TypeError, ValueError) as exc:
            raise ControllerError(f"controller.laws.{name}", str(exc)) from None
        out.append(LawAssignment(name, ctrl, np.array(robots, dtype=np.int64)))
    return tuple(out)
