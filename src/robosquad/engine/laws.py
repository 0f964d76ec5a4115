"""The laws of a compiled team: each found by name in the law registry
(:mod:`robosquad.law`), built with the team's :class:`~robosquad.law.Context`, and
checked against what the scenario's robots can sense and send.

The engine names no law: the built-in ones are registered like any plug-in.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..law import Command, Context, ControllerError, Fused, LawAssignment, Percepts, get
from ..scenario.model import SWITCH_NAMES, Scenario
from .packed import pack
from .team import Team

__all__ = ["assign_laws", "context_of", "stage_command"]


def context_of(team: Team, engine_arrays: Any = None) -> Context:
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
        start_pose=team.pose0.copy(),
        engine_arrays=engine_arrays,
    )


def assign_laws(
    scenario: Scenario, team: Team, engine_arrays: Any = None
) -> tuple[LawAssignment, ...]:
    """The laws of a scenario and the robots each drives, checked against what the
    scenario's robots can sense and send.

    ``team`` is ``robosquad.engine.compile_team(scenario)``; ``engine_arrays`` its
    packed constants (computed here when not given), which compiled laws read.
    Raises :class:`ControllerError` naming the field (``controller.law``,
    ``robots[k].law``, ``controller.laws.<name>``) when a law cannot run.
    """
    if engine_arrays is None:
        engine_arrays = pack(team)

    default = scenario.controller.law
    chosen: dict[str, list[int]] = {}
    where: dict[str, str] = {}
    own = scenario.robot_table().laws()
    if not own:  # every robot runs the default law
        chosen[default] = list(range(len(scenario.robots)))
        where[default] = "controller.law"
    for k in range(len(scenario.robots)) if own else ():
        law = own.get(k)
        name = law if law is not None else default
        chosen.setdefault(name, []).append(k)
        where.setdefault(name, f"robots[{k}].law" if law is not None else "controller.law")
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


def stage_command(offer: Fused, percepts: Percepts, memory: Mapping[str, np.ndarray],
                  robots: np.ndarray, switches: Mapping[str, np.ndarray],
                  engine_arrays: Any) -> Command:
    """A compiled law's command on the split tick: the stage it offers the fused tick
    (:class:`robosquad.law.Fused`), run over the split tick's percepts for the robots
    listed (:func:`robosquad.engine.tick.law_kernel`), so that the law gives the same
    bits on both paths. Groups the law did not declare reach the stage as zeros (no
    leader visible, no readings; the radio NaN)."""
    from .tick import law_kernel  # compiled: imported when a run needs it

    a = engine_arrays
    p = percepts
    R, N, E = p.replica_count(), len(a.robot_params), len(a.edge_distance)

    def given(arr: np.ndarray | None, shape: tuple[int, ...], dtype: Any = float,
              fill: float = 0.0) -> np.ndarray:
        return np.full(shape, fill, dtype=dtype) if arr is None else arr

    sw = np.ascontiguousarray(np.stack([switches[n] for n in SWITCH_NAMES], axis=1),
                              dtype=np.bool_)
    mem = tuple(memory[k] for k in offer.memory)
    out = tuple(arr.copy() for arr in mem)
    force, _seen, (form, goal_f, avoid_f, esc_f, pp, beta, shift) = law_kernel(offer)(
        p.tick, np.ascontiguousarray(robots, dtype=np.int64), given(p.goal, (R, N, 2)),
        given(p.heading, (R, N)), given(p.obstacle_start, (R * N + 1,), np.int64),
        (given(p.obstacle_key, (0,), np.int64), given(p.obstacle_distance, (0,)),
         given(p.obstacle_bearing, (0,))),
        (given(p.leader_distance, (R, E)), given(p.leader_bearing, (R, E)),
         given(p.leader_in_range, (R, E), np.bool_), given(p.leader_visible, (R, E), np.bool_),
         given(p.leader_heading, (R, E), fill=np.nan), given(p.leader_speed, (R, E), fill=np.nan),
         given(p.odometry, (R, N, 3)), given(p.goal_hold, (R, N), np.bool_)),
        mem, out, (a.robot_params, a.scalars, sw, a.has_leaders, a.edge_start, a.edge_distance,
                   a.edge_angle_cos_sin, a.edge_weight))
    info = {"formation_force": form, "goal_force": goal_f, "avoid_force": avoid_f,
            "escape_force": esc_f, "predicted_point": pp, "beta": beta,
            "prediction_shift": shift}
    return Command(force, dict(zip(offer.memory, out, strict=True)), "force", info)
