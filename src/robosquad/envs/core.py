"""The machinery the environments share: a driver that runs the engine's tick in its
two halves, the action maps, the expert and the reward.

How a step works. One engine tick senses, calls the control laws, then moves the
robots; an environment must return the observation of the new state *before* it is
given the next action. The engine's tick comes in two halves
(``BatchSimulation.sense`` and ``.act``), so the driver simply stops between them: after
each ``act`` it calls ``sense`` for the next tick, builds the observation from those
percepts and waits. Every tick senses once, exactly as in ``robosquad.simulate``, and the
scenario's own laws run as usual: their commands for the learning followers are the
*expert* (what neighbor following would do there), the followers' rows of the force the
engine is then given come from the agents' actions.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .. import api
from ..scenario import Scenario
from .observation import (
    ACTION_KINDS,
    OBSERVATION_NEEDS,
    ObservationLayout,
    action_bounds,
    build_observation,
)


class Driver:
    """R replicas of a scenario whose followers may take their commands from outside.

    ``reset(seeds)`` and ``advance(force)`` return the observation (R, A, size), physical
    units, of the state they leave, built from the percepts that state's tick has just
    sensed; :attr:`expert_force` is what the scenario's laws command the agents there.
    """

    def __init__(self, scenario: Scenario | Mapping | str, replicas: int = 1, *,
                 obstacle_slots: int = 4, noise: Sequence[Mapping[str, float]] | None = None,
                 threads: int = 1) -> None:
        self.scenario = api.load_scenario(scenario)
        if not any(rb.follow for rb in self.scenario.robots):
            raise ValueError(f"scenario {self.scenario.name!r}: no robot has follow records, "
                             "so there is no follower to learn")
        self.sim = api.BatchSimulation(
            self.scenario, [self.scenario.simulation.seed] * int(replicas), noise=noise,
            threads=threads)
        ctx = self.sim.context
        self.context = ctx
        self.layout = ObservationLayout.of(ctx, obstacle_slots)
        self.agents = self.layout.agents
        self.replicas = int(replicas)
        self.robot_ids = self.sim.robot_ids
        N = ctx.n
        self._agent_of = np.full(N, -1, dtype=np.int64)
        self._agent_of[self.agents] = np.arange(len(self.agents))
        # the agents' rows of a (R, N, ...) array: a slice where they are consecutive
        # robots (most teams: every robot but the leader), so that reading and writing
        # them are views and block copies rather than gathers and scatters
        a = self.agents
        consecutive = len(a) > 0 and bool((np.diff(a) == 1).all())
        self._rows: slice | np.ndarray = slice(int(a[0]), int(a[-1]) + 1) if consecutive else a
        # slot error: each agent's records (edges) and their weights
        f = ctx.edge_follower
        self._edges = np.flatnonzero(self._agent_of[f] >= 0) if len(f) else np.zeros(0, int)
        self._e_agent = self._agent_of[f[self._edges]]
        self._e_weight = ctx.edge_weight[self._edges]
        self._e_total = np.bincount(self._e_agent, weights=self._e_weight,
                                    minlength=len(self.agents))
        # the same, laid out for the compiled slot error
        self._agents64 = np.ascontiguousarray(self.agents, dtype=np.int64)
        self._e_agent = np.ascontiguousarray(self._e_agent, dtype=np.int64)
        self._e_weight = np.ascontiguousarray(self._e_weight, dtype=float)
        self._e_leader = np.ascontiguousarray(ctx.edge_leader[self._edges], dtype=np.int64)
        self._e_angle = np.ascontiguousarray(ctx.edge_angle[self._edges], dtype=float)
        self._e_distance = np.ascontiguousarray(ctx.edge_distance[self._edges], dtype=float)
        self._sensed: Any = None  # the engine's Sensed of the tick about to run
        self.obs: np.ndarray | None = None

    # ------------------------------------------------------------------ lifecycle
    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        self.sim.reset(seeds)
        return self._sense()

    def _sense(self) -> np.ndarray:
        self._sensed = self.sim.sense(OBSERVATION_NEEDS)
        self.obs = build_observation(self._sensed.percepts, self.context, self.layout)
        return self.obs

    def advance(self, agent_force: np.ndarray) -> np.ndarray:
        """One tick: the agents' commands (R, A, 2) as forces in their frames (the
        engine's command unit), the other robots' as their laws gave them."""
        if self._sensed is None:
            raise RuntimeError("call reset() before step()")
        force = self._sensed.force.copy()
        force[:, self._rows] = agent_force
        self._sensed = None
        self.sim.act(force)
        return self._sense()

    def close(self) -> None:
        self._sensed = None

    # ------------------------------------------------------------------ what the tick holds
    @property
    def expert_force(self) -> np.ndarray:
        """(R, A, 2) the scenario's laws' command of every agent for the tick about to
        run (neighbor following's, by default), as a force."""
        if self._sensed is None:
            raise RuntimeError("call reset() first")
        out: np.ndarray = self._sensed.force[:, self._rows].copy()
        return out

    @property
    def velocity(self) -> np.ndarray:
        """(R, A, 2) the agents' (v, omega) as their encoders read them now."""
        if self._sensed is None:
            raise RuntimeError("call reset() first")
        vel = self._sensed.percepts.velocity
        assert vel is not None
        out: np.ndarray = vel[:, self._rows].copy()
        return out

    @property
    def steps_done(self) -> int:
        return self.sim.steps_done

    def pose(self) -> np.ndarray:
        return self.sim.pose

    def slot_error(self, pose: np.ndarray) -> np.ndarray:
        """(R, A) distance of each agent from its desired point, world frame, noise-free:
        the weighted mean (3.3) of its records' points d2 (cos(theta_l + gamma),
        sin(theta_l + gamma)) from the leader's true pose (eqs. 3.7-3.8)."""
        from .kernels import slot_errors  # compiled: imported when an environment steps

        R, A = pose.shape[0], len(self.agents)
        if not len(self._edges):
            return np.zeros((R, A))
        out = np.empty((R, A))
        slot_errors(np.ascontiguousarray(pose, dtype=float), self._agents64, self._e_agent,
                    self._e_leader, self._e_angle, self._e_distance, self._e_weight,
                    self._e_total, np.empty(A), np.empty(A), out)
        return out

    def slot_error_numpy(self, pose: np.ndarray) -> np.ndarray:
        """:meth:`slot_error` as numpy passes: the expression the compiled pass follows
        (the tests hold the two equal, bit for bit)."""
        c = self.context
        R, A = pose.shape[0], len(self.agents)
        if not len(self._edges):
            return np.zeros((R, A))
        e = self._edges
        lead = c.edge_leader[e]
        ang = pose[:, lead, 2] + c.edge_angle[e]
        d2 = c.edge_distance[e]
        w = self._e_weight
        px = w * (pose[:, lead, 0] + d2 * np.cos(ang))
        py = w * (pose[:, lead, 1] + d2 * np.sin(ang))
        # per-agent sums over its records, all replicas in one bincount
        key = (np.arange(R)[:, None] * A + self._e_agent).ravel()
        sx = np.bincount(key, weights=px.ravel(), minlength=R * A).reshape(R, A)
        sy = np.bincount(key, weights=py.ravel(), minlength=R * A).reshape(R, A)
        a = self.agents
        return np.hypot(pose[:, a, 0] - sx / self._e_total, pose[:, a, 1] - sy / self._e_total)

    def contact(self) -> np.ndarray:
        """(R, A) :meth:`in_contact` as numbers, 1.0 or 0.0, in one compiled pass."""
        from .kernels import contact_rows  # compiled: imported when an environment steps

        pairs, polys = self.sim.contacts()
        out = np.empty((self.replicas, len(self.agents)))
        contact_rows(np.ascontiguousarray(pairs, dtype=np.int64),
                     np.ascontiguousarray(polys, dtype=np.int64), self._agent_of, out)
        return out

    def in_contact(self) -> np.ndarray:
        """(R, A) the agent touches another robot or an obstacle polygon now: the
        engine's own contacts of the state (present robots only)."""
        pairs, polys = self.sim.contacts()
        A = len(self.agents)
        hit = np.zeros(self.replicas * A, dtype=bool)
        for col in (1, 2):
            k = self._agent_of[pairs[:, col]]
            ok = k >= 0
            hit[pairs[ok, 0] * A + k[ok]] = True
        k = self._agent_of[polys[:, 1]]
        ok = k >= 0
        hit[polys[ok, 0] * A + k[ok]] = True
        return hit.reshape(self.replicas, A)


class ActionMap:
    """How an agent's action becomes the engine's command (a force in the robot's frame,
    the unit of ``Command(kind="force")``: the actuator asks for the centre velocity
    u = F dt / m, v = u_x, omega = u_y / l).

    ``velocity``: the action is the velocity command (v, omega) itself.
    ``force``: the action is a force through the robot's dynamics: it changes the
    velocity the robot has, v' = v + F_x dt / m, omega' = omega + F_y dt / (m l) (so a zero
    force keeps the robot going as it goes; the wheels' bounds and acceleration limit
    then apply as to any command).
    ``residual``: the action is added to the expert's command (in velocity mode as a
    velocity change, in force mode as a force); a zero action is the expert's.
    ``scale`` (A, 2): the physical size of an action of 1 (:func:`action_bounds`).
    """

    def __init__(self, driver: Driver, kind: str, residual: bool) -> None:
        if kind not in ACTION_KINDS:
            raise ValueError(f"action: expected one of {ACTION_KINDS}, got {kind!r}")
        c, a = driver.context, driver.agents
        self.kind = kind
        self.residual = bool(residual)
        self.scale = action_bounds(c, a, kind)
        # velocity (v, omega) -> force: the inverse of the actuator's map
        self.gain = np.stack([c.mass[a] / c.dt, c.mass[a] * c.turn_length[a] / c.dt], axis=-1)

    def to_force(self, action: np.ndarray, driver: Driver) -> np.ndarray:
        """(R, A, 2) engine command of physical actions (R, A, 2)."""
        if self.residual:
            extra = action * self.gain if self.kind == "velocity" else action
            out: np.ndarray = driver.expert_force + extra
            return out
        if self.kind == "velocity":
            out = action * self.gain
            return out
        out = driver.velocity * self.gain + action
        return out

    def expert(self, driver: Driver) -> np.ndarray:
        """(R, A, 2) the physical action that gives the expert's command (zero in
        residual mode)."""
        ef = driver.expert_force
        if self.residual:
            return np.zeros_like(ef)
        if self.kind == "velocity":
            out: np.ndarray = ef / self.gain
            return out
        out = ef - driver.velocity * self.gain
        return out


def check_penalty(name: str, value: float) -> float:
    v = float(value)
    if not np.isfinite(v) or v < 0:
        raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}")
    return v
