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

from .graph import first_leaders, forest_levels
from .model import Scenario


def formation_slots(scenario: Scenario) -> np.ndarray:
    """Slots as an ``(n, 2)`` array in ``scenario.robots`` order, centred on their centroid."""
    ids = scenario.robot_ids
    if scenario.formation is not None:
        slots = np.array([scenario.formation.slots[i] for i in ids], dtype=float)
        given: np.ndarray = slots - slots.mean(axis=0)
        return given
    table = scenario.robot_table()
    first = first_leaders(scenario)
    n = len(table)
    head = first == np.arange(n)
    pose = table.pose
    ref = int(np.argmax(head))
    x0, y0, h0 = float(pose[ref, 0]), float(pose[ref, 1]), math.radians(float(pose[ref, 2]))
    c, s = math.cos(-h0), math.sin(-h0)
    pos = np.zeros((n, 2))
    dx, dy = pose[head, 0] - x0, pose[head, 1] - y0
    pos[head, 0] = c * dx - s * dy
    pos[head, 1] = s * dx + c * dy
    # each follower at its first record's offset from its first leader's slot, level
    # after level of the first-leader forest; the offsets by the C library, once per
    # distinct record
    rec = table.follow_ptr[:-1][~head]
    dist, ang = table.follow_distance[rec], table.follow_angle[rec]
    pairs = np.column_stack([dist, ang])
    uniq, inv = np.unique(pairs.view(np.int64), axis=0, return_inverse=True)
    offs = np.array([(d * math.cos(math.radians(a)), d * math.sin(math.radians(a)))
                     for d, a in uniq.view(np.float64).tolist()], dtype=float).reshape(-1, 2)
    off = np.zeros((n, 2))
    off[~head] = offs[np.asarray(inv).reshape(-1)]
    order, level = forest_levels(first)
    bounds = np.flatnonzero(np.diff(level[order])) + 1
    for rows in np.split(order, bounds):
        if level[rows[0]] == 0:
            continue
        pos[rows] = pos[first[rows]] + off[rows]
    derived: np.ndarray = pos - pos.mean(axis=0)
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
