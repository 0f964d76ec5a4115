"""The machinery the environments share: a control law that hands the engine the
actions it is given, a driver that pauses the engine inside that law, and the reward.

Why a worker thread. One engine tick senses, calls the control laws, then moves the
robots. An environment must return the observation of the new state *before* it is
given the next action, that is, stop a tick between sensing and control. The engine
runs in a worker thread; the environment law, called with the tick's percepts, hands
them over and waits for the actions. The two threads never run at the same time (each
waits for the other), so the result is as deterministic as a plain run, and every tick
senses once, exactly as in ``robosquad.simulate``.
"""

from __future__ import annotations

import itertools
import queue
import threading
import weakref
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Literal

import numpy as np

from .. import api
from ..controllers import Command, Context, ControllerError, Percepts, register
from ..scenario import Scenario, load_scenario
from .observation import (
    OBSERVATION_NEEDS,
    ObservationLayout,
    action_bounds,
    build_observation,
)

#: the registered name of the law that drives the learning followers
ENV_LAW = "robosquad-env"
_channels: weakref.WeakValueDictionary[int, _Exchange] = weakref.WeakValueDictionary()
_next_channel = itertools.count()


class _Cancelled(BaseException):
    """Unwinds a worker blocked inside a tick (a reset or close abandons that tick).
    A BaseException so that no ``except Exception`` on the way swallows it."""


class _Exchange:
    """The two mailboxes between the environment and the law in the worker."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self.to_law: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self.to_env: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self.context: Context | None = None


class EnvironmentLaw:
    """Commands the learning followers with the actions their environment was given for
    this tick (registered as ``robosquad-env``; environments put it in their scenario,
    a scenario file never needs to name it)."""

    name: ClassVar[str] = ENV_LAW
    needs: ClassVar[frozenset[str]] = OBSERVATION_NEEDS
    communication: ClassVar[Literal["none", "optional", "required"]] = "optional"

    def __init__(self, context: Context, params: Mapping[str, Any]) -> None:
        ex = _channels.get(params.get("channel", -1))
        if ex is None:
            raise ControllerError(f"controller.laws.{ENV_LAW}", "this law is run by "
                                  "robosquad.envs environments only; choose another law")
        ex.context = context
        self.exchange = ex

    def init_memory(self, replicas: int) -> dict[str, np.ndarray]:
        return {}

    def command(self, percepts: Percepts, memory: dict[str, np.ndarray], robots: np.ndarray,
                switches: Mapping[str, np.ndarray]) -> Command:
        ex = self.exchange
        ex.to_env.put(("percepts", percepts))
        value = ex.to_law.get()
        if value is None:
            raise _Cancelled
        return Command(value, {}, kind=ex.kind)  # type: ignore[arg-type]


register(ENV_LAW, EnvironmentLaw)


def _work(sim: api.BatchSimulation, ex: _Exchange) -> None:
    try:
        while True:
            sim.step()
    except _Cancelled:
        pass
    except BaseException as exc:  # noqa: BLE001 - handed to the environment's thread
        ex.to_env.put(("error", exc))


def _stop(ex: _Exchange, holder: list[threading.Thread | None]) -> None:
    t = holder[0]
    if t is not None and t.is_alive():
        ex.to_law.put(None)
        t.join()
    holder[0] = None


def _env_scenario(sc: Scenario, channel: int) -> Scenario:
    """The scenario with every follower on the environment law; group leaders keep the
    law they had (their paths)."""
    data = sc.model_dump(mode="json", exclude_none=True)
    default = sc.controller.law
    for k, rb in enumerate(sc.robots):
        data["robots"][k]["law"] = ENV_LAW if rb.follow else (rb.law or default)
    data["controller"].setdefault("laws", {})[ENV_LAW] = {"channel": channel}
    return load_scenario(data)


class Driver:
    """R replicas of a scenario whose followers take their commands from outside.

    ``reset(seeds)`` and ``advance(actions)`` return the observation (R, A, size) of the
    state they leave, built from the percepts that state's tick has just sensed.
    """

    def __init__(self, scenario: Scenario | Mapping | str, replicas: int = 1, *,
                 action: str = "force", obstacle_slots: int = 4,
                 noise: Sequence[Mapping[str, float]] | None = None, threads: int = 1) -> None:
        self.scenario = load_scenario(scenario)
        if not any(rb.follow for rb in self.scenario.robots):
            raise ValueError(f"scenario {self.scenario.name!r}: no robot has follow records, "
                             "so there is no follower to learn")
        if action not in ("force", "velocity"):
            raise ValueError(f"action: expected 'force' or 'velocity', got {action!r}")
        self.kind = action
        self.exchange = _Exchange(action)
        self.channel = next(_next_channel)
        _channels[self.channel] = self.exchange
        self.sim = api.BatchSimulation(
            _env_scenario(self.scenario, self.channel),
            [self.scenario.simulation.seed] * int(replicas), noise=noise, threads=threads)
        ctx = self.exchange.context
        assert ctx is not None  # set by the law, built with the simulation
        self.context = ctx
        self.layout = ObservationLayout.of(ctx, obstacle_slots)
        self.agents = self.layout.agents
        self.bounds = action_bounds(ctx, self.agents, action)
        self.replicas = int(replicas)
        self.robot_ids = self.sim.robot_ids
        self._holder: list[threading.Thread | None] = [None]
        self._finalizer = weakref.finalize(self, _stop, self.exchange, self._holder)
        self._edges = np.array(self.sim.edges, dtype=np.int64).reshape(-1, 2)
        self._polygons = self.sim.polygons
        self._radii = self.sim.radii
        self.percepts: Percepts | None = None

    # ------------------------------------------------------------------ lifecycle
    def reset(self, seeds: Sequence[int]) -> np.ndarray:
        self.close()
        self.sim.reset(seeds)
        t = threading.Thread(target=_work, args=(self.sim, self.exchange), daemon=True,
                             name=f"robosquad-env-{self.channel}")
        self._holder[0] = t
        t.start()
        return self._receive()

    def advance(self, actions: np.ndarray) -> np.ndarray:
        """One tick with the agents' actions (R, A, 2).

        Not clipped to :attr:`bounds`: the actuator saturates a larger command as it
        does any (both wheels scaled together), which is also what the robot's built-in
        law relies on (its formation and avoid forces add up beyond the bound near
        obstacles); every outcome of such a command is also reached from inside the
        bounds, so a policy loses nothing by keeping to them.
        """
        if self._holder[0] is None:
            raise RuntimeError("call reset() before step()")
        value = np.zeros((self.replicas, self.context.n, 2))
        value[:, self.agents] = actions
        self.exchange.to_law.put(value)
        return self._receive()

    def _receive(self) -> np.ndarray:
        kind, payload = self.exchange.to_env.get()
        if kind == "error":
            t = self._holder[0]
            if t is not None:
                t.join()
            self._holder[0] = None
            raise payload
        self.percepts = payload
        return build_observation(payload, self.context, self.layout)

    def close(self) -> None:
        _stop(self.exchange, self._holder)

    # ------------------------------------------------------------------ state
    @property
    def steps_done(self) -> int:
        return self.sim.steps_done

    def pose(self) -> np.ndarray:
        return self.sim.pose

    def slot_error(self, pose: np.ndarray) -> np.ndarray:
        """(R, A) distance of each agent from its desired point, world frame, noise-free:
        the weighted mean (3.3) of its records' points d2 (cos(theta_l + gamma),
        sin(theta_l + gamma)) from the leader's true pose (eqs. 3.7-3.8)."""
        c = self.context
        R, N = pose.shape[:2]
        if not len(self._edges):
            return np.zeros((R, len(self.agents)))
        f, lead = self._edges[:, 0], self._edges[:, 1]
        ang = pose[:, lead, 2] + c.edge_angle
        px = pose[:, lead, 0] + c.edge_distance * np.cos(ang)
        py = pose[:, lead, 1] + c.edge_distance * np.sin(ang)
        w = c.edge_weight
        sx = np.zeros((R, N))
        sy = np.zeros((R, N))
        sw = np.bincount(f, weights=w, minlength=N)
        np.add.at(sx, (slice(None), f), w * px)
        np.add.at(sy, (slice(None), f), w * py)
        a = self.agents
        dx = pose[:, a, 0] - sx[:, a] / sw[a]
        dy = pose[:, a, 1] - sy[:, a] / sw[a]
        return np.hypot(dx, dy)

    def in_contact(self, pose: np.ndarray) -> np.ndarray:
        """(R, A) the agent's disc overlaps another robot's or an obstacle polygon."""
        R, N = pose.shape[:2]
        xy = pose[..., :2]
        rad = self._radii
        d = np.linalg.norm(xy[:, :, None] - xy[:, None, :], axis=-1)
        np.einsum("rii->ri", d)[...] = np.inf
        hit = (d < rad[:, None] + rad[None, :]).any(axis=-1)
        for poly in self._polygons:
            hit |= _polygon_distance(xy, poly) < rad
        return hit[:, self.agents]


def _polygon_distance(xy: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance of points (..., 2) from a closed polygon (V, 2); 0 inside."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    ab = b - a
    ap = xy[..., None, :] - a
    t = np.clip((ap * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0.0, 1.0)
    near = a + t[..., None] * ab
    dist = np.linalg.norm(xy[..., None, :] - near, axis=-1).min(axis=-1)
    # crossing number: a horizontal ray from the point crosses the boundary an odd
    # number of times when the point is inside
    y = xy[..., 1][..., None]
    x = xy[..., 0][..., None]
    straddle = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[:, 0] + (y - a[:, 1]) * ab[:, 0] / ab[:, 1]
    inside = (straddle & (x < xc)).sum(-1) % 2 == 1
    return np.where(inside, 0.0, dist)


def rewards(driver: Driver, actions: np.ndarray, *, collision_penalty: float,
            effort_penalty: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(R, A) reward of the tick just done and its parts: ``-slot_error -
    collision_penalty * in_contact - effort_penalty * effort``, effort the mean square
    of the action as a fraction of its bound (1 at the bound in both components)."""
    pose = driver.pose()
    err = driver.slot_error(pose)
    contact = driver.in_contact(pose)
    frac = actions / driver.bounds
    effort = 0.5 * (frac ** 2).sum(-1)
    r = -err - collision_penalty * contact - effort_penalty * effort
    return r, {"slot_error": err, "in_contact": contact, "effort": effort}


def check_penalty(name: str, value: float) -> float:
    v = float(value)
    if not np.isfinite(v) or v < 0:
        raise ValueError(f"{name}: expected a finite number >= 0, got {value!r}")
    return v
