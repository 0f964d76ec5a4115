"""The desired formation shape: each robot's slot in the formation frame.

The formation frame (thesis 5.2) has +x along the group's direction of motion and
its origin on the centroid of the slots. The shape is either given explicitly
(``formation.slots``) or derived from the follow records: the first group leader
sits at the origin heading +x, other group leaders keep their initial placement
relative to it, and every follower sits at ``distance * (cos angle, sin angle)``
of its first leader's slot (all robots share the formation heading).
"""

from __future__ import annotations

import math

import numpy as np

from .graph import first_leaders, forest_order
from .model import Scenario


def formation_slots(scenario: Scenario) -> np.ndarray:
    """Slots as an ``(n, 2)`` array in ``scenario.robots`` order, centred on their centroid."""
    ids = scenario.robot_ids
    if scenario.formation is not None:
        slots = np.array([scenario.formation.slots[i] for i in ids], dtype=float)
        given: np.ndarray = slots - slots.mean(axis=0)
        return given
    robots = scenario.robots
    heads = [r for r in robots if not r.follow]
    ref = heads[0]
    x0, y0, h0 = ref.pose[0], ref.pose[1], math.radians(ref.pose[2])
    c, s = math.cos(-h0), math.sin(-h0)
    pos: dict[int, tuple[float, float]] = {}
    for r in heads:
        dx, dy = r.pose[0] - x0, r.pose[1] - y0
        pos[r.id] = (c * dx - s * dy, s * dx + c * dy)
    for k in forest_order(first_leaders(scenario)).tolist():
        robot = robots[k]
        if not robot.follow:
            continue
        f = robot.follow[0]
        lx, ly = pos[f.robot]
        g = math.radians(f.angle)
        pos[robot.id] = (lx + f.distance * math.cos(g), ly + f.distance * math.sin(g))
    slots = np.array([pos[i] for i in ids], dtype=float)
    derived: np.ndarray = slots - slots.mean(axis=0)
    return derived


def follow_offsets_consistent(
    scenario: Scenario, slots: np.ndarray, tol: float = 1e-6
) -> list[str]:
    """Follow records that disagree with ``slots`` (empty list when consistent)."""
    index = {rid: k for k, rid in enumerate(scenario.robot_ids)}
    problems = []
    for k, robot in enumerate(scenario.robots):
        for j, f in enumerate(robot.follow):
            g = math.radians(f.angle)
            want = slots[index[f.robot]] + f.distance * np.array([math.cos(g), math.sin(g)])
            err = float(np.hypot(*(slots[k] - want)))
            if err > tol:
                problems.append(
                    f"robots[{k}].follow[{j}]: offset puts robot {robot.id} {err:.3g} m away "
                    "from its slot in the formation"
                )
    return problems
