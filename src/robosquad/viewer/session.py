"""The viewer's simulation session: one live :class:`~robosquad.api.Simulation` and its clock.

A :class:`Session` is everything the pages share: the simulation, whether it runs and
at what speed, the reset epoch, the status figures (:class:`Stats`), the cache of
encoded frames and the pacing of steps against time. It knows nothing about
websockets or pages (that is :mod:`robosquad.viewer.app`), and it reads the time only
through the ``clock`` it is given, so a test can hand it a fake clock and advance time
by hand: how many steps a period earns is then exact.

Concurrency: the app calls these methods from its event loop only, and every one that
changes the session does so holding :attr:`Session.lock`, so code on another thread (a
test, a notebook holding a running viewer) that takes the lock sees a consistent session.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..api import Simulation
from ..metrics import group_labels
from ..scenario import Scenario
from ..scenario.events import ACTIONS
from . import protocol
from .metrics_stream import LiveMetrics

#: seconds, increasing; time.perf_counter unless a test gives another
Clock = Callable[[], float]

#: share of a frame period spent stepping; the rest is left for encoding and sending
STEP_SHARE = 0.7
#: floor of the step-cost estimate, so that a step that measured 0 ms cannot mean
#: "any number of steps fit in a period"
MIN_STEP_MS = 0.01
RATE_WINDOW_S = 1.0


class Stats:
    """The server's figures for the status panel: time per step and per frame encoding
    (exponential averages, ms) and the steps per second achieved over the last second."""

    def __init__(self) -> None:
        self.step_ms = 0.0
        self.serialize_ms = 0.0
        self.rate = 0.0
        self._window: deque[tuple[float, int]] = deque(maxlen=240)

    @staticmethod
    def _smooth(old: float, new: float) -> float:
        # the first measurement stands alone; later ones move the average by a tenth,
        # which steadies the panel's figures without hiding a trend for long
        return new if old == 0 else 0.9 * old + 0.1 * new

    def stepped(self, ms_per_step: float, now: float, steps_done: int) -> None:
        self.step_ms = self._smooth(self.step_ms, ms_per_step)
        w = self._window
        w.append((now, steps_done))
        while w and now - w[0][0] > RATE_WINDOW_S:
            w.popleft()
        if len(w) >= 2:
            (t_a, s_a), (t_b, s_b) = w[0], w[-1]
            self.rate = (s_b - s_a) / (t_b - t_a) if t_b > t_a else 0.0

    def encoded(self, ms: float) -> None:
        self.serialize_ms = self._smooth(self.serialize_ms, ms)

    def restart_rate(self) -> None:
        """Forget the rate window (after a reset or load the step count starts again)."""
        self._window.clear()

    def as_dict(self) -> dict[str, float]:
        return {"step_ms": self.step_ms, "serialize_ms": self.serialize_ms, "rate": self.rate}


class Session:
    """The simulation the viewer's pages watch and drive.

    ``source`` is a scenario (path, mapping or :class:`~robosquad.scenario.Scenario`)
    shown under ``name``; ``speed`` is in steps per second (``None``: as fast as it
    goes); ``clock`` is the only source of time.
    """

    def __init__(
        self,
        source: str | Path | Mapping | Scenario,
        name: str,
        *,
        seed: int | None = None,
        speed: float | None = None,
        clock: Clock = time.perf_counter,
        chart_points: int = 600,
    ):
        self.clock = clock
        self.chart_points = chart_points
        self.seed = seed
        self.lock = threading.RLock()
        self.running = False
        self.speed = speed
        self.epoch = 0
        self.stats = Stats()
        self._credit = 0.0  # steps the set speed has earned and not yet taken
        self._last_tick: float | None = None
        self._frames: dict[tuple[bool, bool], bytes] = {}
        self.load(source, name)

    # ------------------------------------------------------------------ changes
    def load(self, source, name: str) -> None:
        """Replace the simulation (paused, a new epoch)."""
        # built before taking the lock: compiling a scenario can take a while, and a
        # bad file must leave the current simulation in place
        sim = Simulation(source, seed=self.seed)
        with self.lock:
            self.sim = sim
            self.current = name
            self.running = False
            self.leader_mask = [not r.follow for r in sim.scenario.robots]
            self.group_index = _group_index(sim)
            self.stop_at: int | None = sim.scenario.simulation.steps
            self.index_of = {rid: k for k, rid in enumerate(sim.robot_ids)}
            self.live = _live_metrics(sim, self.chart_points)
            self._new_epoch()

    def reset(self, seed: int | None = None) -> None:
        """Back to the initial poses (paused); switches and noise are kept."""
        with self.lock:
            self.running = False
            self.sim.reset(seed)
            self.stop_at = self.sim.scenario.simulation.steps
            self._new_epoch()

    def _new_epoch(self) -> None:
        # pages drop frames of an older epoch, so a frame in flight from before the
        # reset cannot be drawn over the new start
        self.epoch = (self.epoch + 1) % 65536
        self.live.reset(self.sim.pose, len(self.sim.edges))
        self.error = 0.0
        self.last_info = None
        self._credit = 0.0
        self._frames.clear()
        self.stats.restart_rate()

    def start(self) -> None:
        with self.lock:
            # a run that stopped at the scenario's last step goes on past it when asked
            if self.stop_at is not None and self.sim.steps_done >= self.stop_at:
                self.stop_at = None
            self.running = True
            self._credit = 0.0

    def pause(self) -> None:
        with self.lock:
            self.running = False

    def set_speed(self, steps_per_second: float | None) -> None:
        with self.lock:
            self.speed = steps_per_second
            self._credit = 0.0

    def check_robot(self, rid: int) -> None:
        if rid not in self.index_of:
            raise ValueError(f"unknown robot id {rid}")

    def set_switch(self, name: str, on: bool, robots: list[int] | None = None) -> None:
        if robots is not None:
            bad = sorted(set(robots) - set(self.index_of))
            if bad:
                raise ValueError(f"unknown robot id(s) {bad[:10]}")
        with self.lock:
            self.sim.set_switch(name, on, robots=robots)

    def apply_event(self, event: Mapping[str, Any]) -> None:
        """A scenario event, applied before the next step (``Simulation.apply``)."""
        with self.lock:
            self.sim.apply(dict(event))

    def set_noise(self, levels: Mapping[str, float]) -> None:
        with self.lock:
            self.sim.set_noise(dict(levels))

    # ------------------------------------------------------------------ stepping
    def advance(self, n: int) -> None:
        """Advance the simulation n steps, updating the live metrics after each one
        (the formation error of eq. 5.1 among them, :mod:`.metrics_stream`)."""
        with self.lock:
            t0 = self.clock()
            info = None
            dt = self.sim.scenario.simulation.dt
            for _ in range(n):
                info = self.sim.step()
                self.live.update(self.sim.pose, info, self.sim.time, dt, self.sim.frame)
            self.error = self.live.error
            self.last_info = info
            self._frames.clear()
            now = self.clock()
            self.stats.stepped((now - t0) * 1000 / max(n, 1), now, self.sim.steps_done)
            if self.stop_at is not None and self.sim.steps_done >= self.stop_at and self.running:
                self.running = False
                self.stop_at = None

    def slices(self, n: int) -> Iterator[int]:
        """Take n steps in slices of about 30 ms, yielding between slices so that the
        caller can let other messages and frames through; stops early when the session
        starts running or loads another simulation meanwhile. Nothing is yielded after
        the last slice: the caller's reply then goes out before any clock frame."""
        sim = self.sim
        while n > 0 and self.sim is sim and not self.running:
            k = max(1, min(n, self._steps_fitting(0.03)))
            self.advance(k)
            n -= k
            if n:
                yield k

    def _steps_fitting(self, seconds: float) -> int:
        return max(1, int(seconds * 1000 / max(self.stats.step_ms, MIN_STEP_MS)))

    def tick(self, now: float, period: float) -> None:
        """One frame period of the clock, at time ``now``.

        At a set speed the period earns ``speed x`` (time since the last tick) steps of
        credit and takes whole steps of it, as many as fit in 70% of the period; unused
        credit is kept up to one period's worth (or one step), so a slow machine falls
        behind the speed rather than bursting to catch up. As fast as it goes: steps
        until 70% of the period has passed.
        """
        with self.lock:
            last = self._last_tick if self._last_tick is not None else now
            self._last_tick = now
            if not self.running:
                return
            cap = self._steps_fitting(STEP_SHARE * period)
            if self.speed is None:
                deadline = now + STEP_SHARE * period
                self.advance(1)
                # the cap bounds the loop where the clock does not move while stepping
                # (a fake clock in a test, or a coarse one)
                for _ in range(cap - 1):
                    if not self.running or self.clock() >= deadline:
                        break
                    self.advance(1)
            else:
                self._credit += (now - last) * self.speed
                n = min(int(self._credit), cap)
                if n:
                    self.advance(n)
                    self._credit -= n
                self._credit = min(self._credit, max(1.0, self.speed * period))

    # ------------------------------------------------------------------ what pages get
    def frame(self, debug: bool) -> bytes:
        """The current binary frame (:func:`~robosquad.viewer.protocol.encode_frame`),
        encoded once per state for all the pages that want it."""
        with self.lock:
            debug = debug and self.last_info is not None
            key = (debug, self.running)
            data = self._frames.get(key)
            if data is None:
                data = self._frames[key] = self.encode_frame(debug)
            return data

    def encode_frame(self, debug: bool) -> bytes:
        """Encode the current frame afresh (no cache), timing it for the stats."""
        with self.lock:
            t0 = self.clock()
            data = protocol.encode_frame(
                step=self.sim.steps_done,
                time=self.sim.time,
                error=self.error,
                pose=self.sim.pose,
                running=self.running,
                rate=self.stats.rate if self.running else 0.0,
                epoch=self.epoch,
                info=self.last_info if debug and self.last_info is not None else None,
            )
            self.stats.encoded((self.clock() - t0) * 1000)
            return data

    def scene(self) -> dict[str, Any]:
        """What does not change while the simulation runs: robots, edges, world."""
        with self.lock:
            sim = self.sim
            sc = sim.scenario
            return {
                "name": self.current,
                "title": sc.name,
                "description": sc.description,
                "epoch": self.epoch,
                "ids": sim.robot_ids,
                "radii": [float(r) for r in sim.radii],
                "leaders": self.leader_mask,
                "groups": self.group_index,
                "edges": [list(e) for e in sim.edges],
                # per edge: a fallback link, drawn only while its follower is blind
                "fallback": sim.fallback_edges,
                "polygons": [np.round(p, 4).tolist() for p in sim.polygons],
                "bounds": list(sc.world.bounds) if sc.world.bounds else None,
                "ranges": list(sim.sensor_ranges),
                # fields of view of the robot and obstacle sensors, degrees (360: all round)
                "fovs": [sc.sensing.robot.field_of_view, sc.sensing.obstacle.field_of_view],
                "dt": sc.simulation.dt,
                "steps": sc.simulation.steps,
                # the scenario's events for the page's timeline: time and action
                "events": [{"at": ev.at, "action": next(a for a in ACTIONS
                                                          if getattr(ev, a) is not None)}
                           for ev in sc.events],
            }

    def state_message(self) -> dict[str, Any]:
        with self.lock:
            return {
                "type": "state",
                "running": self.running,
                "speed": self.speed,
                "step": self.sim.steps_done,
                "time": self.sim.time,
                "epoch": self.epoch,
                "switches": {n: self.sim.switch(n).astype(int).tolist() for n in protocol.SWITCHES},
                "noise": self.sim.noise,
                "stats": self.stats.as_dict(),
                # events applied so far (tick, action); with the follow edges they left
                "events_applied": [[k, next(a for a in ev if a != "at")]
                                   for k, ev in self.sim.events_applied],
                **({"edges": [list(e) for e in self.sim.edges]}
                   if self.sim.events_applied else {}),
                # goal leaders' planned routes: the first plans, then each replan
                "routes": self.routes_message(),
            }

    def route_count(self) -> int:
        with self.lock:
            return len(self.sim.routes())

    def routes_message(self) -> list[dict[str, Any]]:
        with self.lock:
            return [{"robot": int(i), "t": float(t), "points": np.round(p, 4).tolist()}
                    for i, t, p in self.sim.routes()]

    def metrics_message(self, feed, page, selected: int | None, now: float) -> dict[str, Any]:
        """The page's next live-metrics message (:class:`.metrics_stream.MetricsFeed`)."""
        with self.lock:
            sel = None
            if selected is not None and selected in self.index_of:
                sel = (selected, self.index_of[selected])
            return feed.message(page, self.live, self.epoch, now, sel)

    def robot_message(self, rid: int) -> dict[str, Any]:
        """Live details of one robot: pose, speeds, forces, leaders and their visibility."""
        with self.lock:
            sim = self.sim
            k = self.index_of[rid]
            pose = sim.pose[k]
            vel = sim.velocity[k]
            wheels = sim.wheel_speeds[k]
            info = self.last_info
            forces = {}
            if info is not None:
                for f in protocol.FORCE_ORDER:
                    fx, fy = getattr(info, f + "_force")[0, k]
                    forces[f] = [round(float(fx), 4), round(float(fy), 4)]
            leaders = []
            for j, (a, b) in enumerate(sim.edges):
                if a != k:
                    continue
                item: dict[str, Any] = {"id": sim.robot_ids[b]}
                if info is not None:
                    item["visible"] = bool(info.leader_visible[0, j])
                    item["in_range"] = bool(info.leader_in_range[0, j])
                leaders.append(item)
            return {
                "type": "robot",
                "id": rid,
                "step": sim.steps_done,
                "pose": [float(pose[0]), float(pose[1]), math.degrees(float(pose[2]))],
                "v": float(vel[0]),
                "omega": math.degrees(float(vel[1])),
                "wheels": [float(wheels[0]), float(wheels[1])],
                "forces": forces,
                "leaders": leaders,
                "followers": [sim.robot_ids[a] for a, b in sim.edges if b == k],
                "group_leader": self.leader_mask[k],
                "sees_leader": bool(info.sees_leader[0, k]) if info is not None else None,
                "switches": {n: bool(sim.switch(n)[k]) for n in protocol.SWITCHES},
                **self.live.robot(k),
            }


def _group_index(sim: Simulation) -> list[int]:
    """Each robot's group as 0, 1, ... in the order of the group leaders (the group of
    its first follow record, as the metrics count it): the page colours by it."""
    robots = sim.scenario.robots
    index = {r.id: k for k, r in enumerate(robots)}
    first = np.array([index[r.follow[0].robot] if r.follow else -1 for r in robots])
    _, dense = np.unique(group_labels(first), return_inverse=True)
    return [int(g) for g in dense]


def _live_metrics(sim: Simulation, points: int) -> LiveMetrics:
    """The live metrics of a simulation: groups by first follow record, as the run
    command's metrics (``robosquad.api``) take them."""
    robots = sim.scenario.robots
    index = {r.id: k for k, r in enumerate(robots)}
    first = np.array([index[r.follow[0].robot] if r.follow else -1 for r in robots])
    followers = np.array([bool(r.follow) for r in robots])
    return LiveMetrics(sim.formation, first, followers, sim.robot_ids, points=points)
