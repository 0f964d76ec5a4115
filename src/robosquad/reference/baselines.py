"""The baseline formation rules, one robot at a time (the oracle for
``robosquad.controllers.baselines``).

Each function returns the desired displacement P of one robot, in its own frame,
and whether it sensed what its rule tracks; :meth:`ReferenceSimulation.step`
then applies the force map (3.11), the blind rule (4.3.2 B) and the other
behaviors exactly as for neighbor following. Written from the rules' equations
(see each controller's docstring and ``docs/controllers.md``), not from the
vectorized code: loops over one robot's readings, in ascending robot order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..scenario.formation import formation_slots
from ..scenario.model import Scenario
from .geometry import hypot

SLOT_LAWS = ("leader-referenced", "unit-center", "local-center", "consensus",
             "distance-rigid")
BASELINE_LAWS = (*SLOT_LAWS, "neighbor-referenced")


@dataclass
class NeighborReading:
    """Robot j as robot i senses it: measured centre distance and bearing; heading
    relative to i's and speed by radio (None without radio)."""

    j: int
    d: float
    bearing: float
    heading: float | None
    speed: float | None

    @property
    def bx(self) -> float:
        return self.d * math.cos(self.bearing)

    @property
    def by(self) -> float:
        return self.d * math.sin(self.bearing)


@dataclass
class BaselineSetup:
    """What the rules need beyond the reference world: the law of each robot, its
    parameters, the slots, the group leaders and the rigid graph's links."""

    law: list[str]
    params: dict[str, dict]
    slots: np.ndarray
    group: list[int]
    rigid_links: set[tuple[int, int]]

    @classmethod
    def of(cls, sc: Scenario) -> BaselineSetup:
        default = sc.controller.law
        law = [r.law if r.law is not None else default for r in sc.robots]
        index = {r.id: k for k, r in enumerate(sc.robots)}
        group = []
        for r in sc.robots:  # follow first records up to a robot without any
            k = index[r.id]
            while sc.robots[k].follow:
                k = index[sc.robots[k].follow[0].robot]
            group.append(k)
        slots = formation_slots(sc)
        params = {name: dict(block) for name, block in sc.controller.laws.items()}
        links: set[tuple[int, int]] = set()
        rp = params.get("distance-rigid", {})
        if "distance-rigid" in law:
            if rp.get("graph", "range") == "follow":
                for k, r in enumerate(sc.robots):
                    for f in r.follow:
                        a, b = k, index[f.robot]
                        if group[a] == group[b]:
                            links.update({(a, b), (b, a)})
            else:
                for a in range(len(law)):
                    for b in range(len(law)):
                        if a != b and group[a] == group[b] and \
                                math.dist(slots[a], slots[b]) <= sc.sensing.robot.range:
                            links.add((a, b))
        return cls(law, params, slots, group, links)


def _heading(readings: list[NeighborReading]) -> float:
    """The formation's heading in the robot's frame: circular mean of the tracked
    robots' reported headings and the robot's own (0)."""
    s = c = 0.0
    for q in readings:
        if q.heading is not None:
            s += math.sin(q.heading)
            c += math.cos(q.heading)
    return math.atan2(s, 1.0 + c)


def _feed_forward(readings: list[NeighborReading], k_c: float, on: bool):
    """K_c times the tracked robots' mean reported velocity, in the robot's frame."""
    vx = vy = 0.0
    n = 0
    for q in readings:
        if q.heading is not None and q.speed is not None:
            vx += q.speed * math.cos(q.heading)
            vy += q.speed * math.sin(q.heading)
            n += 1
    if not on or n == 0:
        return 0.0, 0.0
    return k_c * vx / n, k_c * vy / n


def _slot_sum(setup: BaselineSetup, i: int, readings: list[NeighborReading]):
    """sum_j (B_j - R(phi) (s_j - s_i)) over the tracked readings."""
    phi = _heading(readings)
    c, s = math.cos(phi), math.sin(phi)
    sx = sy = 0.0
    for q in readings:
        ox = setup.slots[q.j, 0] - setup.slots[i, 0]
        oy = setup.slots[q.j, 1] - setup.slots[i, 1]
        sx += q.bx - (c * ox - s * oy)
        sy += q.by - (s * ox + c * oy)
    return sx, sy


def slot_rule(setup: BaselineSetup, law: str, i: int, readings: list[NeighborReading],
              k_c: float, feed_forward_on: bool) -> tuple[tuple[float, float], bool]:
    """P of robot i under one of the neighbour-reading rules, and whether it tracked
    anyone. ``readings``: every robot i senses, ascending."""
    mine = [q for q in readings if setup.group[q.j] == setup.group[i]]
    params = setup.params.get(law, {})
    if law == "leader-referenced":  # Balch and Arkin 1998: the group leader only
        tracked = [q for q in mine if q.j == setup.group[i] and q.j != i]
        scale_of = len(tracked)
        gain = 1.0
    elif law == "unit-center":  # the centroid of the group robots seen and itself
        tracked = mine
        scale_of = len(tracked) + 1
        gain = 1.0
    elif law == "local-center":  # the centre of the k nearest (thesis ch. 6)
        k = int(params.get("k", 3))
        tracked = sorted(mine, key=lambda q: (q.d, q.j))[:k]
        tracked.sort(key=lambda q: q.j)
        scale_of = len(tracked)
        gain = 1.0
    elif law == "consensus":  # sum over the sensing graph, a_ij = 1
        tracked = mine
        scale_of = 0
        gain = float(params.get("gain", 0.5))
    elif law == "distance-rigid":
        return _rigid(setup, i, mine, k_c, feed_forward_on, float(params.get("gain", 1.0)))
    else:
        raise ValueError(f"not a neighbour-reading rule: {law!r}")
    if not tracked:
        return (0.0, 0.0), False
    sx, sy = _slot_sum(setup, i, tracked)
    scale = gain / scale_of if scale_of else gain
    fx, fy = _feed_forward(tracked, k_c, feed_forward_on)
    return (sx * scale + fx, sy * scale + fy), True


def _rigid(setup: BaselineSetup, i: int, mine: list[NeighborReading], k_c: float, on: bool,
           gain: float):
    """-grad of (1/4) sum (|p_i - p_j|^2 - d_ij^2)^2, each link scaled by 1 / (2 d_ij^2)."""
    tracked = [q for q in mine if (i, q.j) in setup.rigid_links]
    if not tracked:
        return (0.0, 0.0), False
    sx = sy = 0.0
    for q in tracked:
        want = float(hypot(*(setup.slots[i] - setup.slots[q.j]))) ** 2
        w = (q.bx ** 2 + q.by ** 2 - want) / (2.0 * want)
        sx += w * q.bx
        sy += w * q.by
    fx, fy = _feed_forward(tracked, k_c, on)
    return (gain * sx + fx, gain * sy + fy), True


def neighbor_referenced(d1: float, alpha: float, beta: float | None, d2: float,
                        gamma: float) -> tuple[float, float]:
    """Balch and Arkin's neighbor-referenced rule on the first follow record:
    P = B + d2 (cos(beta + gamma), sin(beta + gamma)) (eqs. 3.7-3.8, no d_c)."""
    b = 0.0 if beta is None else beta
    return (d1 * math.cos(alpha) + d2 * math.cos(b + gamma),
            d1 * math.sin(alpha) + d2 * math.sin(b + gamma))


def reckon(pose: tuple[float, float, float], odometry: tuple[float, float, float],
           ) -> tuple[float, float, float]:
    """A robot's dead-reckoned pose after one tick of its measured odometry (a, b,
    phi): the displacement (a, b) in the frame of the pose at the start of the tick,
    then the turn phi."""
    x, y, th = pose
    a, b, phi = odometry
    c, s = math.cos(th), math.sin(th)
    return x + a * c - b * s, y + a * s + b * c, th + phi


def leader_by_radio(setup: BaselineSetup, i: int, own: tuple[float, float, float],
                    leader: tuple[float, float, float], speed: float, k_c: float,
                    feed_forward_on: bool) -> tuple[float, float]:
    """Leader-referenced P of robot i from its group leader's broadcast pose (its dead
    reckoning) and speed, taken into i's frame with i's own reckoned pose:
    B_L - R(phi) (s_L - s_i) + K_c v_L (cos beta, sin beta)."""
    lead = setup.group[i]
    dx, dy = leader[0] - own[0], leader[1] - own[1]
    c, s = math.cos(own[2]), math.sin(own[2])
    bx, by = c * dx + s * dy, c * dy - s * dx
    d = leader[2] - own[2]
    beta = math.atan2(math.sin(d), math.cos(d))
    phi = math.atan2(math.sin(beta), 1.0 + math.cos(beta))
    ox = setup.slots[lead, 0] - setup.slots[i, 0]
    oy = setup.slots[lead, 1] - setup.slots[i, 1]
    px = bx - (math.cos(phi) * ox - math.sin(phi) * oy)
    py = by - (math.sin(phi) * ox + math.cos(phi) * oy)
    if feed_forward_on:
        px += k_c * speed * math.cos(beta)
        py += k_c * speed * math.sin(beta)
    return px, py
