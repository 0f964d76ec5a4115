"""The engine: one pure step for R replicas x N robots, and a stateful wrapper.

``step(model, state) -> (state, info)`` is a function of a frozen :class:`Model`
and a :class:`State` that holds everything a tick reads and changes; it never
modifies its arguments. Order of one tick (every robot, every replica):

1. sense (compass, leaders with range and occlusion, obstacles, the path's
   demand) from the state at the start of the tick;
2. the control law(s): a force (or a centre velocity) per robot in its frame;
3. wheel speeds (bounds, acceleration, motion error); exact arc integration;
   odometry of the tick;
4. contacts of the new state, counted against the contacts of the old one.

The tick is split at the law (the tick contract, :mod:`robosquad.law`): a compiled
sense kernel fills :class:`Percepts`, each law computes its robots' commands, a
compiled kernel moves the robots. When every robot runs one law that offers a
compiled stage (:class:`robosquad.law.Fused`) the engine runs the same sense and act
stages with that stage between them as one compiled call
(:func:`robosquad.engine.tick.fused_kernel`).

Random numbers are counter-based (:mod:`.rng`): a draw depends only on the seed,
the tick, the noise source and the robot, edge or reading it belongs to.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike

from ..law import PERCEPTS, ControllerError, Percepts, fused_offer
from ..scenario.events import event_tick
from ..scenario.model import SWITCH_NAMES, Scenario
from . import comms
from .checkpoint import Checkpoint, check_restorable, scenario_digest
from .jit import cached, compile_beside
from .kernels import ACTIVE, PRESENT
from .model import Model, compile_model
from .navigation import (
    between_ticks,
    frame_headings,
    frame_leaders,
    frame_turns,
    path_tables,
    run_events,
    with_path_tables,
)
from .packed import path_arrays, world_arrays
from .rng import seed_keys
from .state import State, StepInfo
from .team import PATH_POSITION_SPEED, NoiseLevels, Switches, Team
from .tick import ALL_NEAR, fused_kernel
from .tick import kernels as tick_kernels


def kernels(parallel: bool = False) -> dict[str, Callable[..., Any]]:
    """The tick's kernels (engine.tick) and the radio's stage (engine.comms)."""
    return {**tick_kernels(parallel), "radio": comms.radio_kernel(parallel)}


# --------------------------------------------------------------------------- pure functions
def initial_state(model: Model, seeds: ArrayLike) -> State:
    """The state at tick 0 of replicas seeded with ``seeds``."""
    t = model.team
    seeds = [int(s) for s in np.atleast_1d(seeds)]
    R, N = len(seeds), t.n
    if R != model.replicas:
        raise ValueError(f"expected {model.replicas} seeds, got {R}")
    z = np.zeros((R, N))
    x = np.tile(t.pose0[:, 0], (R, 1))
    y = np.tile(t.pose0[:, 1], (R, 1))
    a = model.arrays
    none = np.zeros(0, np.int64)
    s = State(
        x=x,
        y=y,
        theta=np.tile(t.pose0[:, 2], (R, 1)),
        v=z.copy(),
        omega=z.copy(),
        wheel_left=z.copy(),
        wheel_right=z.copy(),
        odometry=np.zeros((R, N, 3)),
        seg_index=np.zeros((R, N), dtype=np.int64),
        seg_start=z.copy(),
        contacts_rr=none,
        contacts_ro=none,
        keys=seed_keys(seeds),
        memory={**{law.name: law.controller.init_memory(R) for law in model.laws},
                **({comms.MEMORY_KEY: comms.init_memory(R, N, t.n_edges, t.message_depth)}
                   if t.radio_used else {})},
        step=0,
    )
    contacts = kernels(False)["contacts"]
    if model.fused and not cached(contacts):
        # a first run: a child compiles the first tick while this process compiles
        # the contacts (the state's contacts, of the same types, only typed there)
        compile_beside(*_fused_call(model, s, False)[:2])
    rr, ro, _, _, _ = contacts(x, y, a.robot_params, a.scalars, *world_arrays(a), none, none,
                               ALL_NEAR)
    return dataclasses.replace(s, contacts_rr=rr, contacts_ro=ro)


def _sleeping_waits() -> None:
    """Threads of the parallel ticks that wait (for the other's share, or between
    parallel loops and ticks) sleep instead of spinning, unless the user chose.

    numba's OpenMP layer (GNU libgomp) spins a waiting thread for up to about 300,000
    rounds before it sleeps; on a machine shared with other work the spinning thread
    holds a core that the thread with work left, or another process, needs (the
    2-thread tick 1.2-1.7x faster sleeping at load 3-4 on 2 cores, docs/benchmarks.md,
    "Two threads on a shared machine"). libgomp reads the
    variable when numba starts its threads (the first :func:`numba.set_num_threads`),
    so it is set before; the bits of a tick do not depend on it."""
    if "OMP_WAIT_POLICY" not in os.environ and "GOMP_SPINCOUNT" not in os.environ:
        os.environ["OMP_WAIT_POLICY"] = "PASSIVE"


def _use_threads(threads: int) -> bool:
    threads = int(threads)
    if threads < 1:
        raise ValueError(f"threads: expected an integer >= 1, got {threads}")
    if threads > 1:
        # numba sets this attribute at run time, so the checker cannot see it
        most = int(vars(numba.config)["NUMBA_NUM_THREADS"])
        if threads > most:
            raise ValueError(f"threads: at most {most} here, got {threads}")
        _sleeping_waits()
        numba.set_num_threads(threads)
        return True
    return False


def holding(model: Model, seg_index: np.ndarray, *, shared: bool = False) -> np.ndarray:
    """(R, N) the arrival rule's flag (docs/model.md, "Arrival"): the robot's group
    leader is on a row of speed 0 of its position-speed rows (the park row that ends
    every goal plan), so it has reached its last goal and holds. Read from the state at
    the start of the tick: every robot of a replica sees the same (the leader tells its
    group by local communication, like the slow-down report).

    ``shared``: for a caller that only reads the flag (the fused tick): where nobody is
    paced by position, one array of False per model and shape, not a new one each tick
    (a law's percepts get their own)."""
    a = model.arrays
    seg, count = a.path_segments, a.path_segment_count
    R = seg_index.shape[0]
    got = model.per_model.get("holding")
    if got is None:  # the group leaders, which are paced by position: once per model
        gl = np.asarray(model.team.group_leader, dtype=np.int64)
        by_position = a.path_mode[gl] == PATH_POSITION_SPEED
        got = model.per_model["holding"] = (gl, by_position,
                                            seg.shape[1] == 0 or not by_position.any())
    gl, by_position, none = got
    if none:  # nobody paced by position: none holds
        if not shared:
            return np.zeros((R, gl.size), dtype=np.bool_)
        zeros = model.per_model.get("no_hold")
        if zeros is None or zeros.shape[0] != R:
            zeros = model.per_model["no_hold"] = np.zeros((R, gl.size), dtype=np.bool_)
        return zeros
    k = seg_index[:, gl]
    on = by_position[None, :] & (k < count[gl][None, :])
    speed = seg[gl[None, :], np.minimum(k, seg.shape[1] - 1), 2]
    return np.ascontiguousarray(on & (speed == 0.0))


def step(model: Model, state: State, *, threads: int = 1) -> tuple[State, StepInfo]:
    """Advance every replica by one tick; returns the new state and what the tick saw.

    Pure: ``model`` and ``state`` are not changed, and the result depends on
    nothing else (``threads`` changes only the speed, never a bit of the result).
    """
    parallel = _use_threads(threads)
    if model.fused:  # one compiled call: the law's stage between the sense and act stages
        return _step_fused(model, state, parallel)
    return _step_split(kernels(parallel), model, state)


def _step_fused(model: Model, s: State, parallel: bool) -> tuple[State, StepInfo]:
    # the engine's sense and act stages around the law's own compiled stage, one call
    kernel, args, memory_out = _fused_call(model, s, parallel)
    ((x, y, th, v, om, wl, wr, odo), seg_idx, seg_start, rr, ro, vis, inr, sees,
     (form, goal, avoid, escf, pp, beta, shift), total, nread, c_rr, c_ro,
     c_now) = kernel(*args)
    overlay = dict(formation_force=form, goal_force=goal, avoid_force=avoid, escape_force=escf,
                   predicted_point=pp, beta=beta, prediction_shift=shift)
    return _ticked(s, (x, y, th, v, om, wl, wr, odo), seg_idx, seg_start, (rr, ro),
                   {model.laws[0].name: memory_out},
                   StepInfo(leader_visible=vis, leader_in_range=inr, sees_leader=sees,
                            total_force=total, obstacle_readings=nread,
                            collisions_robot=c_rr, collisions_obstacle=c_ro, contacts=c_now,
                            **overlay))


def _fused_call(model: Model, s: State,
                parallel: bool) -> tuple[Callable[..., Any], tuple[Any, ...], dict[str, Any]]:
    """The fused tick of ``s``: its kernel, its arguments and the law's memory it writes
    (by name; the arrays the kernel is given to write into)."""
    got = model.per_model.get("fused")
    if got is None:  # once per model: the law's offer and the arguments of the model alone
        a = model.arrays
        law = model.laws[0]
        # a law's offer is built anew at each call
        offer = fused_offer(law.controller)
        assert offer is not None  # compile_model fuses only a law that offers its stage
        got = model.per_model["fused"] = (
            law.name, offer, ("communication" in law.controller.needs, offer.compass),
            (a.robot_params, a.scalars, model.nz, model.sw),
            (a.has_leaders, a.edge_start, a.edge_leader, a.edge_distance, a.edge_angle_cos_sin,
             a.edge_weight, *path_arrays(a), *world_arrays(a)))
    name, offer, flags, constants, edges_paths_world = got
    m = s.memory[name]
    memory = tuple(m[k] for k in offer.memory)
    # filled by the kernel (a copy of the memory, block by block on the threads that
    # compute the blocks, before the law writes into it)
    memory_out = tuple(np.empty(arr.shape, arr.dtype) for arr in memory)
    args = (
        s.step, *flags, s.x, s.y, s.theta, s.v,
        s.wheel_left, s.wheel_right, s.odometry, s.seg_index, s.seg_start,
        holding(model, s.seg_index, shared=True), memory, memory_out,
        s.contacts_rr, s.contacts_ro, *constants, s.keys,
        *edges_paths_world, _turns(model, s))
    return fused_kernel(offer, parallel), args, dict(zip(offer.memory, memory_out, strict=True))


def _turns(model: Model, s: State) -> np.ndarray:
    """:func:`frame_turns` of ``s``; where no group steers by its own frame, one array of
    zeros per model and shape, which the ticks only read (not a new one each tick)."""
    nav = model.nav
    if nav is not None and nav.frames:
        return frame_turns(model, s)
    zeros = model.per_model.get("no_turns")
    if zeros is None or zeros.shape != s.x.shape:
        zeros = model.per_model["no_turns"] = np.zeros(s.x.shape)
    return zeros


def _ticked(s: State, moved: tuple[np.ndarray, ...], seg_index: np.ndarray,
            seg_start: np.ndarray, contacts: tuple[np.ndarray, np.ndarray],
            memory: dict[str, dict[str, np.ndarray]], info: StepInfo) -> tuple[State, StepInfo]:
    """The state after a tick, from what either tick computed: the poses, speeds, wheels
    and odometry (act), the path bookkeeping (sense), the contact keys (robot-robot,
    robot-polygon) and the laws' memory."""
    x, y, th, v, om, wl, wr, odo = moved
    rr, ro = contacts
    new = State(
        x=x, y=y, theta=th, v=v, omega=om, wheel_left=wl, wheel_right=wr, odometry=odo,
        seg_index=seg_index, seg_start=seg_start, contacts_rr=rr, contacts_ro=ro, keys=s.keys,
        memory=memory, step=s.step + 1,
    )
    return new, info


def _switch_map(model: Model) -> dict[str, np.ndarray]:
    return {n: model.sw[:, k].copy() for k, n in enumerate(SWITCH_NAMES)}


@dataclass(frozen=True)
class Sensed:
    """The first half of a tick (:meth:`Engine.sense`): what every robot sensed and what
    the scenario's laws command from it. :meth:`Engine.act` finishes the tick.

    ``percepts`` holds every group the engine senses (the laws' needs, plus those asked
    for); ``force`` (R, N, 2) is the laws' command of every robot as a force in its
    frame (velocity commands converted, as the engine does); ``info`` the laws' overlay
    arrays and ``memory`` their memory after the tick.
    """

    percepts: Percepts
    force: np.ndarray
    memory: dict[str, dict[str, np.ndarray]]
    info: dict[str, np.ndarray]
    seg_index: np.ndarray
    seg_start: np.ndarray
    obstacle_counts: np.ndarray


def _sense(ker: dict[str, Callable[..., Any]], model: Model, s: State,
           extra: frozenset[str] = frozenset()) -> Sensed:
    a = model.arrays
    t = model.team
    R = s.replicas
    want_comm = "communication" in extra or any(
        "communication" in law.controller.needs for law in model.laws)
    want_nbrs = "neighbors" in extra or any(
        "neighbors" in law.controller.needs for law in model.laws)
    (heading, d1m, am, inr, vis, beta_c, v_c, goal, seg_idx, seg_start, counts, okey, od, ob,
     _oin, n_start, n_j, n_d, n_b, n_h, n_v) = ker["sense"](
        s.step, s.x, s.y, s.theta, s.v, s.seg_index, s.seg_start, a.robot_params, a.scalars,
        model.nz, model.sw, s.keys, a.edge_start, a.edge_leader, *path_arrays(a),
        *world_arrays(a), frame_turns(model, s), want_comm, want_nbrs)
    memory_in = s.memory
    if t.radio_used:  # the radio stage replaces the perfect radio's percepts
        beta_c, v_c, _age, radio_mem = comms.run_radio(ker["radio"], model, s)
        memory_in = {**s.memory, comms.MEMORY_KEY: radio_mem}
    nbrs = {}
    if want_nbrs:
        nbrs = dict(neighbor_start=n_start, neighbor_index=n_j, neighbor_distance=n_d,
                    neighbor_bearing=n_b, neighbor_heading=n_h, neighbor_speed=n_v)
    percepts = Percepts(
        tick=s.step, time=s.step * t.dt, leader_distance=d1m, leader_bearing=am,
        leader_visible=vis, leader_in_range=inr, leader_heading=beta_c, leader_speed=v_c,
        obstacle_start=counts, obstacle_distance=od, obstacle_bearing=ob, obstacle_key=okey,
        heading=heading, odometry=s.odometry.copy(),
        velocity=np.stack([s.v, s.omega], axis=-1), goal=goal,
        goal_hold=holding(model, s.seg_index), replicas=R, **nbrs,
    )
    force, memory, info = _control(model, s, percepts)
    if t.radio_used:
        memory[comms.MEMORY_KEY] = memory_in[comms.MEMORY_KEY]
    return Sensed(percepts=percepts, force=force, memory=memory, info=info,
                  seg_index=seg_idx, seg_start=seg_start, obstacle_counts=counts)


def _control(model: Model, s: State, percepts: Percepts
             ) -> tuple[np.ndarray, dict[str, dict[str, np.ndarray]], dict[str, np.ndarray]]:
    t = model.team
    R, N, E = s.replicas, t.n, t.n_edges
    switches = _switch_map(model)
    force = np.zeros((R, N, 2))
    memory = {}
    info = {k: np.zeros((R, N, 2)) for k in
            ("formation_force", "goal_force", "avoid_force", "escape_force")}
    info.update(predicted_point=np.zeros((R, E, 2)), beta=np.zeros((R, E)),
                prediction_shift=np.zeros((R, E)))
    for law in model.laws:
        ctrl = law.controller
        cmd = ctrl.command(percepts.restricted(frozenset(ctrl.needs)), s.memory[law.name],
                           law.robots, switches)
        value = np.asarray(cmd.value, dtype=float)
        if value.shape != (R, N, 2):
            raise ControllerError(f"law {law.name!r}", f"command of shape {value.shape}, "
                                  f"expected {(R, N, 2)}")
        # a law of every robot (its robots are distinct indices below N, so N of them
        # are all): its rows by slices (the same copies, without the gathers)
        every = law.robots.size == N
        robots = slice(None) if every else law.robots
        rows = value[:, robots]
        if not np.isfinite(rows).all():
            raise ControllerError(f"law {law.name!r}", "command is not finite (NaN or inf)")
        if cmd.kind == "velocity":
            gain = (t.mass / t.dt)[law.robots]
            rows = np.stack([gain * rows[..., 0],
                             gain * t.turn_length[law.robots] * rows[..., 1]], axis=-1)
        elif cmd.kind != "force":
            raise ControllerError(f"law {law.name!r}", f"command kind {cmd.kind!r}, expected "
                                  "'force' or 'velocity'")
        force[:, robots] = rows
        memory[law.name] = cmd.memory
        mine: Any = slice(None) if every else None  # the edges of its robots, found once
        for k, arr in (cmd.info or {}).items():
            if k in info:
                if info[k].shape[1] == N:
                    info[k][:, robots] = arr[:, robots]
                else:  # per edge: the edges of its robots
                    if mine is None:
                        mine = np.isin(t.edge_follower, law.robots)
                    info[k][:, mine] = arr[:, mine]
    return force, memory, info


def _act(ker: dict[str, Callable[..., Any]], model: Model, s: State, sensed: Sensed,
         force: np.ndarray) -> tuple[State, StepInfo]:
    a = model.arrays
    t = model.team
    R, N, E = s.replicas, t.n, t.n_edges
    vis = sensed.percepts.leader_visible
    inr = sensed.percepts.leader_in_range
    assert vis is not None and inr is not None
    (x, y, th, v, om, wl, wr, odo, rr, ro, c_rr, c_ro, c_now) = ker["act"](
        s.step, force, s.x, s.y, s.theta, s.wheel_left, s.wheel_right, a.robot_params, a.scalars,
        model.nz, s.keys, *world_arrays(a), s.contacts_rr, s.contacts_ro)
    seen = np.zeros(R * N, dtype=bool)
    if E:
        g = (np.arange(R)[:, None] * N + t.edge_follower).ravel()
        # sees_leader is about the follow records: fallback links do not count
        seen = np.bincount(g, weights=(vis & t.primary_edges).ravel(), minlength=R * N) > 0
    sees = seen.reshape(R, N) | ~t.has_leaders | (a.robot_params[:, ACTIVE] == 0.0)
    return _ticked(s, (x, y, th, v, om, wl, wr, odo), sensed.seg_index, sensed.seg_start,
                   (rr, ro), sensed.memory,
                   StepInfo(leader_visible=vis, leader_in_range=inr, sees_leader=sees,
                            total_force=force,
                            obstacle_readings=np.diff(sensed.obstacle_counts).reshape(R, N),
                            collisions_robot=c_rr, collisions_obstacle=c_ro, contacts=c_now,
                            **sensed.info))


def _step_split(
    ker: dict[str, Callable[..., Any]], model: Model, s: State
) -> tuple[State, StepInfo]:
    sensed = _sense(ker, model, s)
    return _act(ker, model, s, sensed, sensed.force)


# --------------------------------------------------------------------------- stateful wrapper
class Engine:
    """R independent replicas of one scenario, advanced together.

    Replica r is seeded with ``seeds[r]`` and may have its own noise levels; its
    trajectory is bit-for-bit that of a lone run with the same seed and noise.
    ``threads`` > 1 runs the compiled kernels on that many threads (same bits).
    """

    def __init__(self, scenario: Scenario, seeds: ArrayLike | None = None,
                 noise: NoiseLevels | None = None, *, threads: int = 1) -> None:
        if not isinstance(scenario, Scenario):
            raise TypeError(
                f"Engine takes a validated Scenario, not {type(scenario).__name__}; "
                "read files with robosquad.load_scenario")
        self.scenario = scenario
        if seeds is None:
            seeds = [scenario.simulation.seed]
        self.seeds = [int(s) for s in np.atleast_1d(seeds)]
        self.R = len(self.seeds)
        self.threads = int(threads)
        _use_threads(self.threads)
        self.model: Model = compile_model(scenario, self.R, noise)
        self._compiled = self.model
        # the scenario's events in time order (ties in file order), with their ticks
        events = run_events(scenario)  # a group's narrowing adds formation events
        order = sorted(range(len(events)), key=lambda k: events[k].at)
        self.scheduled = [(event_tick(events[k].at, scenario.simulation.dt), events[k])
                          for k in order]
        self.reset()

    # ---------------------------------------------------------------- views
    @property
    def team(self) -> Team:
        return self.model.team

    @property
    def switches(self) -> Switches:
        """The current switches (a copy; change them with :meth:`set_switches`)."""
        return self.model.switches.copy()

    @property
    def noise(self) -> NoiseLevels:
        """The current noise levels (a copy; change them with :meth:`set_noise`)."""
        return self.model.noise.copy()

    @property
    def time(self) -> float:
        return self.state.step * self.team.dt

    @property
    def initial_contacts(self) -> np.ndarray:
        """(R,) pairs in contact in the current state (before the next tick)."""
        return self.state.contacts_now(self.team.n, self.team.polygons.count)

    # ---------------------------------------------------------------- changes
    def set_switches(self, switches: Switches) -> None:
        self.model = self.model.with_switches(switches.copy())

    def set_noise(self, noise: NoiseLevels) -> None:
        self.model = self.model.with_noise(noise.copy())

    # ---------------------------------------------------------------- lifecycle
    def reset(self, seeds: ArrayLike | None = None) -> State:
        if seeds is not None:
            given = [int(s) for s in np.atleast_1d(seeds)]
            if len(given) != self.R:
                raise ValueError(f"expected {self.R} seeds, got {len(given)}")
            self.seeds = given
        compiled = getattr(self, "_compiled", None)
        if compiled is not None and self.model is not compiled:
            # undo what events and replanning did to the team; keep switches and noise
            m = self.model
            self.model = dataclasses.replace(compiled, switches=m.switches, sw=m.sw,
                                             noise=m.noise, nz=m.nz)
        self.state = initial_state(self.model, self.seeds)
        self._sensed: Sensed | None = None
        self.last_info: StepInfo | None = None
        self.event_log: list[tuple[int, dict[str, Any]]] = []
        self._next_event = 0
        return self.state

    def apply(self, event: Any) -> None:
        """Apply an event now, before the next tick (:func:`.events.apply_event`);
        recorded in :attr:`event_log` with the tick it preceded."""
        from .events import apply_event, as_event

        ev = as_event(event)
        self._sensed = None
        self.model, self.state = apply_event(self.model, self.state, ev)
        self.event_log.append((self.state.step, ev.model_dump(mode="json", exclude_none=True)))

    def _due(self) -> None:
        while (self._next_event < len(self.scheduled)
               and self.scheduled[self._next_event][0] <= self.state.step):
            ev = self.scheduled[self._next_event][1]
            self._next_event += 1
            self.apply(ev)

    def step(self) -> StepInfo:
        self._sensed = None
        if self._next_event < len(self.scheduled):
            self._due()
        self.state, info = step(self.model, self.state, threads=self.threads)
        return self._finish(info)

    def _finish(self, info: StepInfo) -> StepInfo:
        if self.model.nav is not None:  # goal leaders replan and pace between ticks
            self.model, self.state = between_ticks(self.model, self.state, info)
        self.last_info = info
        return info

    def sense(self, percepts: frozenset[str] = frozenset()) -> Sensed:
        """The first half of the next tick, for a caller that commands some robots
        itself: the events due before it applied, every robot sensed (the groups the
        laws need, plus ``percepts``) and the laws' commands computed. :meth:`act`
        finishes it; ``sense`` then ``act()`` is bit for bit :meth:`step`."""
        unknown = sorted(set(percepts) - PERCEPTS)
        if unknown:
            raise ValueError(f"percepts: unknown groups {unknown}; expected some of "
                             f"{sorted(PERCEPTS)}")
        self._sensed = None
        if self._next_event < len(self.scheduled):
            self._due()
        ker = kernels(_use_threads(self.threads))
        self._sensed = _sense(ker, self.model, self.state, frozenset(percepts))
        return self._sensed

    def act(self, force: ArrayLike | None = None) -> StepInfo:
        """The second half of the tick :meth:`sense` began: the robots move under
        ``force`` (R, N, 2), every robot's command as a force in its frame (default:
        the laws' own, ``Sensed.force``); the laws keep the memory they computed."""
        sensed = getattr(self, "_sensed", None)
        if sensed is None:
            raise RuntimeError("act: no tick begun (call sense() first)")
        if force is None:
            f = sensed.force
        else:
            f = np.ascontiguousarray(force, dtype=float)
            if f.shape != sensed.force.shape:
                raise ValueError(f"force: expected shape {sensed.force.shape}, got {f.shape}")
            if not np.isfinite(f).all():
                raise ValueError("force: NaN or infinite values")
        self._sensed = None
        ker = kernels(_use_threads(self.threads))
        self.state, info = _act(ker, self.model, self.state, sensed, f)
        return self._finish(info)

    def run(self, steps: int | None = None, *, record: bool = True,
            progress: Callable[[int, int], object] | None = None) -> Record | None:
        """Advance ``steps`` ticks (default: the scenario's) and record the trajectory."""
        steps = self.scenario.simulation.steps if steps is None else int(steps)
        rec = Record.allocate(self, steps) if record else None
        for k in range(steps):
            info = self.step()
            if rec is not None:
                rec.store(k + 1, self.state, info, self.model)
            if progress is not None:
                progress(k + 1, steps)
        return rec

    # ---------------------------------------------------------------- checkpoints
    def checkpoint(self) -> Checkpoint:
        sw = self.model.switches
        nz = self.model.noise
        return Checkpoint(
            scenario_digest=scenario_digest(self.scenario),
            seeds=tuple(self.seeds),
            state=self.state.to_bytes(),
            switches={n: getattr(sw, n).copy() for n in SWITCH_NAMES},
            noise={n: getattr(nz, n).copy() for n in NoiseLevels.__dataclass_fields__},
            events=tuple(self.event_log),
            events_done=self._next_event,
            paths=path_tables(self.model),
        )

    def restore(self, cp: Checkpoint) -> None:
        if cp.scenario_digest != scenario_digest(self.scenario):
            raise ValueError("checkpoint: it belongs to another scenario")
        if len(cp.seeds) != self.R:
            raise ValueError(f"checkpoint: {len(cp.seeds)} replicas, this engine has {self.R}")
        from .events import apply_event

        # the model after the checkpoint's events (their model part reads no state); the
        # state they leave is the template the checkpoint's must fit (a live radio event
        # adds the radio's memory)
        model = self._compiled
        probe = initial_state(model, list(cp.seeds))
        for _, ev in getattr(cp, "events", ()):
            model, probe = apply_event(model, probe, ev)
        check_restorable(cp, self._compiled, probe)
        self.seeds = list(cp.seeds)
        paths = getattr(cp, "paths", None)
        if paths is not None:  # what replanning had changed by then
            model = with_path_tables(model, paths)
        self.model = model
        self.event_log = list(getattr(cp, "events", ()))
        self._next_event = int(getattr(cp, "events_done", 0))
        self.model = self.model.with_switches(Switches(**{k: v.copy() for k, v in
                                                          cp.switches.items()}))
        self.model = self.model.with_noise(NoiseLevels(**{k: v.copy() for k, v in
                                                          cp.noise.items()}))
        self.state = State.from_bytes(cp.state)
        self._sensed = None
        self.last_info = None


@dataclass
class Record:
    """Per-step arrays of a run: leading axis steps + 1 (row 0 is the state it started from)."""

    pose: np.ndarray  # (T+1, R, N, 3)
    velocity: np.ndarray  # (T+1, R, N, 2) v, omega
    wheels: np.ndarray  # (T+1, R, N, 2) left, right
    sees_leader: np.ndarray  # (T+1, R, N)
    collisions_robot: np.ndarray  # (T+1, R)
    collisions_obstacle: np.ndarray
    contacts: np.ndarray
    #: (T+1, R, N) robots in the formation at each step: present and active (joined,
    #: not failed) during the tick that ended there; row 0 is the model the run starts
    #: with. The metrics leave the others out (docs/model.md "Events and repair").
    in_formation: np.ndarray
    #: (T+1, R, N) its two parts: present (not vanished, joined) and active (not failed,
    #: joined); a robot that is not present is in no sensor, sight line or contact
    present: np.ndarray | None = None
    active: np.ndarray | None = None
    #: (T+1, R, S) the heading (radians, world) of the formation frame each group that
    #: steers by its own frame holds after each tick (``path.frame: group``, or ``auto``
    #: choosing it; the direction its shape faces, engine.navigation.frame_headings),
    #: for the group leaders ``frame_robots`` (S,); None when no group does
    frame: np.ndarray | None = None
    frame_robots: tuple[int, ...] = ()
    #: the model whose masks the last row written from a model holds, when every robot
    #: of it is in (a later row of the same model then keeps the allocated True)
    _all_in: Model | None = dataclasses.field(default=None, init=False, repr=False,
                                               compare=False)

    @classmethod
    def allocate(cls, engine: Engine, steps: int) -> Record:
        R, N = engine.R, engine.team.n
        T = steps + 1
        rec = cls(
            pose=np.zeros((T, R, N, 3)),
            velocity=np.zeros((T, R, N, 2)),
            wheels=np.zeros((T, R, N, 2)),
            sees_leader=np.ones((T, R, N), dtype=bool),
            collisions_robot=np.zeros((T, R), dtype=np.int64),
            collisions_obstacle=np.zeros((T, R), dtype=np.int64),
            contacts=np.zeros((T, R), dtype=np.int64),
            in_formation=np.ones((T, R, N), dtype=bool),
            present=np.ones((T, R, N), dtype=bool),
            active=np.ones((T, R, N), dtype=bool),
        )
        lead = frame_leaders(engine.model)
        if lead:  # groups in their own frames: one heading per group and tick
            rec.frame, rec.frame_robots = np.full((T, R, len(lead)), np.nan), lead
            frame_headings(engine.model, rec.frame[0])
        s = engine.state
        rec._presence(0, engine.model)
        rec._columns(0, s)
        rec.contacts[0] = engine.initial_contacts  # of the state the run starts from
        if s.step == 0:
            # contacts the scenario starts with count as collisions of step 0 (a run that
            # goes on from a later state counted them when they began)
            n, k = engine.team.n, engine.team.polygons.count
            rec.collisions_robot[0] = np.bincount(s.contacts_rr // max(n * n, 1),
                                                  minlength=R)[:R]
            if k:
                rec.collisions_obstacle[0] = np.bincount(s.contacts_ro // (n * k),
                                                         minlength=R)[:R]
        if engine.last_info is not None:
            rec.sees_leader[0] = engine.last_info.sees_leader
        return rec

    def store(self, k: int, s: State, info: StepInfo, model: Model | None = None) -> None:
        """Row ``k``: the state after tick ``k``; ``model`` is the one that tick ran
        with (the events before it applied), which says who was in the formation
        (left as in the previous row when not given)."""
        self._columns(k, s)
        self._presence(k, model)
        self.sees_leader[k] = info.sees_leader
        self.collisions_robot[k] = info.collisions_robot
        self.collisions_obstacle[k] = info.collisions_obstacle
        self.contacts[k] = info.contacts
        if self.frame is not None:  # the frames the navigation holds after the tick
            if model is None:
                self.frame[k] = self.frame[k - 1]
            else:
                frame_headings(model, self.frame[k])

    def _columns(self, k: int, s: State) -> None:
        """Row ``k`` of the pose, velocity and wheel records, written column by column
        (no stacked copy of the state per tick)."""
        for rec, cols in ((self.pose, (s.x, s.y, s.theta)), (self.velocity, (s.v, s.omega)),
                          (self.wheels, (s.wheel_left, s.wheel_right))):
            row = rec[k]
            for c, col in enumerate(cols):
                row[..., c] = col

    def _presence(self, k: int, model: Model | None) -> None:
        """Row ``k`` of the masks: from ``model``, or as in the previous row."""
        assert self.present is not None and self.active is not None
        if model is not None and model is self._all_in:
            return  # every robot in, as the rows were allocated
        if model is None:
            self.present[k], self.active[k] = self.present[k - 1], self.active[k - 1]
        else:
            rp = model.arrays.robot_params
            self.present[k], self.active[k] = rp[:, PRESENT] != 0.0, rp[:, ACTIVE] != 0.0
        self.in_formation[k] = self.present[k] & self.active[k]
        self._all_in = model if model is not None and self.in_formation[k].all() else None


def in_formation(model: Model) -> np.ndarray:
    """(N,) robots of ``model`` in the formation: present and active. Every replica
    gets the same events, so one row serves them all (broadcast over replicas)."""
    rp = model.arrays.robot_params
    out: np.ndarray = (rp[:, PRESENT] != 0.0) & (rp[:, ACTIVE] != 0.0)
    return out
