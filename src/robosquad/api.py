"""Public API: ``simulate``, ``simulate_batch`` and the interactive ``Simulation``.

Sits above the engine and the metrics layer. The front ends (``cli``, ``sweep``,
``experiments``, ``viewer``, ``export``) use only this module, the scenario layer
(:mod:`robosquad.scenario` and its modules), :mod:`robosquad.metrics`,
:mod:`robosquad.examples`, :mod:`robosquad.fileio`, the registry and errors of
:mod:`robosquad.controllers`, and each other's package namespaces; never the
engine, and no underscore name of another package. ``tests/test_layers.py``
checks this on every import in the source tree.
"""

from __future__ import annotations

import contextlib
import copy
import gc
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

# robosquad's own laws, registered by name for the engines built here (an installed
# robosquad also declares them as entry points; a source tree on sys.path does not)
from . import controllers as _laws  # noqa: F401
from .scenario import Scenario, load_scenario
from .scenario.formation import formation_slots
from .scenario.model import SWITCH_NAMES
from .scenario.noise import NOISE as _NOISE_TABLE
from .scenario.noise import (
    NOISE_FIELDS,
    check_noise,
    levels_of,
    noise_value,
    scenario_value,
    set_noise_field,
)
from .scenario.overrides import with_overrides

#: the scenario loader and the override rule are the scenario layer's, re-exported
#: here: ``robosquad.load_scenario is robosquad.api.load_scenario``
__all__ = [
    "MAX_SEED",
    "MAX_STEPS",
    "NOISE_FIELDS",
    "BatchSimulation",
    "Result",
    "Simulation",
    "batch_noise",
    "check_controllers",
    "load_scenario",
    "results_of",
    "simulate",
    "simulate_batch",
    "with_overrides",
]

if TYPE_CHECKING:  # the engine (numba) is imported when a run needs it, not on import
    from .controllers import Context
    from .engine import Engine, NoiseLevels, Record, Sensed, StepInfo

# --------------------------------------------------------------------------- arguments
#: the largest seed (as the scenario's simulation.seed)
MAX_SEED = 2**63 - 1
#: the most ticks one call may record (as the scenario's simulation.steps)
MAX_STEPS = 10_000_000
#: bytes a recorded tick holds per robot and replica (pose, velocity, wheel speeds
#: as float64, with the engine's per-tick records about twice that)
_RECORD_BYTES = 120
#: share of the machine's memory a call's record may take
_RECORD_FRACTION = 0.5


def _integer(name: str, v: Any) -> int:
    """``v`` as an int, refusing bools, floats (even 2.0: a count is never a float)
    and text, with a message that names the argument."""
    if isinstance(v, bool | np.bool_) or not isinstance(v, int | np.integer):
        raise TypeError(f"{name}: expected an integer, got {v!r}")
    return int(v)


def _seed_arg(name: str, v: Any) -> int:
    seed = _integer(name, v)
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f"{name}: expected an integer from 0 to 2**63 - 1, got {seed}")
    return seed


def _seeds_arg(seeds: Any) -> list[int]:
    if isinstance(seeds, str | bytes) or not isinstance(seeds, Sequence | np.ndarray):
        raise TypeError(f"seeds: expected a sequence of integers, got {seeds!r}")
    out = [_seed_arg(f"seeds[{k}]", s) for k, s in enumerate(seeds)]
    if not out:
        raise ValueError("seeds: expected at least one seed")
    return out


def _threads_arg(v: Any) -> int:
    n = _integer("threads", v)
    if n < 1:
        raise ValueError(f"threads: expected an integer >= 1, got {n}")
    return n


def _steps_arg(v: Any, robots: int, replicas: int = 1, name: str = "steps") -> int | None:
    """``steps`` checked before the engine allocates its record: an integer from 0 to
    :data:`MAX_STEPS` whose record fits in half the machine's memory."""
    if v is None:
        return None
    n = _integer(name, v)
    if not 0 <= n <= MAX_STEPS:
        raise ValueError(f"{name}: expected an integer from 0 to {MAX_STEPS}, got {n}")
    need = (n + 1) * robots * replicas * _RECORD_BYTES
    try:
        limit = int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") * _RECORD_FRACTION)
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not POSIX
        limit = None
    if limit is not None and need > limit:
        raise ValueError(
            f"{name}: {n} ticks of {robots} robots x {replicas} replicas need about "
            f"{need / 1024**3:.1f} GiB, more than half this machine's memory; "
            "run fewer steps per call (Simulation.step or run in pieces)"
        )
    return n


def _switch_arg(on: Any) -> bool:
    # bool("no") is True: only real booleans say on or off
    if not isinstance(on, bool | np.bool_):
        raise TypeError(f"on: expected True or False, got {on!r}")
    return bool(on)



@dataclass
class Result:
    """One run. ``trajectory`` is (steps + 1, robots, 3): x, y, theta (world, radians)."""

    scenario: Scenario
    seed: int
    robot_ids: list[int]
    trajectory: np.ndarray
    velocities: np.ndarray  # (steps + 1, robots, 2): v (m/s), omega (rad/s)
    wheel_speeds: np.ndarray  # (steps + 1, robots, 2): left, right (m/s)
    sees_leader: np.ndarray  # (steps + 1, robots)
    collisions_robot: np.ndarray  # (steps + 1,) contacts that began at each step
    collisions_obstacle: np.ndarray
    contacts: np.ndarray
    formation: np.ndarray  # (robots, 2) slot of each robot in the formation frame
    metrics: dict = field(default_factory=dict)
    #: (steps + 1, robots) robots in the formation at each step: present and active
    #: (joined, not failed; docs/model.md "Events and repair"); the formation metrics
    #: count only these. None (a result built by hand) means every robot throughout.
    in_formation: np.ndarray | None = None
    #: the goal leaders' planned routes (docs/model.md, "Goal-directed navigation"):
    #: ``(robot index, time planned (s), (k, 2) polyline from where it stood)``, the
    #: first plans then each replan; empty without goal paths
    routes: list[tuple[int, float, np.ndarray]] = field(default_factory=list)
    #: (steps + 1, robots) the two parts of ``in_formation`` (the ``present`` and
    #: ``active`` columns of trajectory.csv): present (not vanished, joined: a robot
    #: that is not is in no sensor or contact, its pose only kept) and active (not
    #: failed, joined: an inactive robot stands still). None: every robot throughout.
    present: np.ndarray | None = None
    active: np.ndarray | None = None
    #: (steps + 1, robots) the heading (radians, world) of the formation frame each
    #: group leader's group steers by where it steers by its own (``path.frame: group``,
    #: or ``auto`` choosing it; docs/model.md, "The group's frame"), at that leader's
    #: column after each tick, NaN elsewhere; None when no group does. The formation
    #: metrics of such a group are taken in it (``compute_metrics(..., frame=...)``).
    frame: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.in_formation is None:
            self.in_formation = np.ones(self.trajectory.shape[:2], dtype=bool)
        if self.present is None:
            self.present = np.ones(self.trajectory.shape[:2], dtype=bool)
        if self.active is None:
            self.active = np.ones(self.trajectory.shape[:2], dtype=bool)

    @property
    def dt(self) -> float:
        return self.scenario.simulation.dt

    @property
    def steps(self) -> int:
        return self.trajectory.shape[0] - 1

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.steps + 1) * self.dt

    def team_frame(self) -> np.ndarray | None:
        """(steps + 1,) the heading of the frame the team steers by, where the team is
        one group that steers by its own formation frame (:attr:`frame`), else None: the
        frame eq. 5.1 turns the team's desired formation to in the metrics
        (``instantaneous_errors(trajectory, formation, frame=result.team_frame())``;
        docs/model.md, "Formation shape and metrics")."""
        if self.frame is None:
            return None
        from .metrics import group_labels, team_steers

        robots = self.scenario.robots
        index = {rb.id: k for k, rb in enumerate(robots)}
        first = np.array([index[rb.follow[0].robot] if rb.follow else -1 for rb in robots])
        return team_steers(self.frame, group_labels(first))

    def formation_by_id(self) -> dict[int, list[float]]:
        return {
            int(i): [float(a), float(b)]
            for i, (a, b) in zip(self.robot_ids, self.formation, strict=True)
        }


def _frames(rec: Record) -> np.ndarray | None:
    """(T+1, R, N) the record's group frames at their leaders' columns, NaN elsewhere
    (:attr:`Result.frame`); None without any."""
    if rec.frame is None:
        return None
    out = np.full(rec.pose.shape[:3], np.nan)
    out[..., list(rec.frame_robots)] = rec.frame
    return out


def _batch_metrics(sc: Scenario, slots, rec: Record, radii: np.ndarray,
                   frame: np.ndarray | None = None) -> list[dict]:
    """The metrics of every replica of ``rec``, computed together (metrics.batch_metrics)."""
    followers = np.array([bool(rb.follow) for rb in sc.robots])
    leader = next(k for k, rb in enumerate(sc.robots) if not rb.follow)
    index = {rb.id: k for k, rb in enumerate(sc.robots)}
    # groups follow each robot's first follow record (the one that places its slot)
    first_leader = np.array([index[rb.follow[0].robot] if rb.follow else -1 for rb in sc.robots])
    from .metrics import batch_metrics

    def runs_first(a: np.ndarray) -> np.ndarray:  # (T+1, R, ...) -> (R, T+1, ...), a view
        return np.moveaxis(a, 1, 0)

    return batch_metrics(
        runs_first(rec.pose),
        slots,
        dt=sc.simulation.dt,
        followers=followers,
        leader=leader,
        sees_leader=runs_first(rec.sees_leader),
        collisions_robot=runs_first(rec.collisions_robot),
        collisions_obstacle=runs_first(rec.collisions_obstacle),
        lost_after=sc.metrics.lost_after,
        wheels=runs_first(rec.wheels),
        radii=radii,
        first_leader=first_leader,
        robot_ids=[rb.id for rb in sc.robots],
        in_formation=runs_first(rec.in_formation),
        frame=None if frame is None else runs_first(frame),
    )


def _metrics_beside(engine: Engine) -> None:
    """Compiles the metrics' kernels while a child compiles the first tick.

    On a first run the engine forks a child that compiles the fused tick
    (:func:`robosquad.engine.jit.compile_beside`) while this process compiles the
    contacts; this process would then wait for the tick, and compile the metrics'
    kernels only after the run. Measuring a record of two ticks at the initial state
    instead (the arrays of the run's record, the same types: the run's metrics load
    what this compiled) does that compile during the wait. Nothing of it is kept; no
    child, nothing done. A record at rest is not a run: whatever its numbers warn of or
    raise is not the run's (its own metrics, after the ticks, say that), so none of it
    reaches the caller."""
    import contextlib
    import warnings

    from .engine import Record, compiling_beside

    if not compiling_beside():
        return
    rec = Record.allocate(engine, 2)
    for a in (rec.pose, rec.velocity, rec.wheels, rec.sees_leader, rec.in_formation):
        a[1:] = a[0]
    # a compile ahead of time only: see above
    with warnings.catch_warnings(), np.errstate(all="ignore"), contextlib.suppress(Exception):
        warnings.simplefilter("ignore")
        _batch_metrics(engine.scenario, formation_slots(engine.scenario), rec,
                       engine.team.radius)


@contextlib.contextmanager
def _collector_held() -> Iterator[None]:
    """Python's cyclic collector held off while a batch's results are built, then left
    as it was. Those are some ten container objects per replica (the mappings of its
    metrics, their lists, the ``Result``), with no reference cycle among them: a
    collection while they are built frees none of them, yet each young collection
    moves the ones built so far to an older generation, and their number soon sets off
    a full collection of every object of the process (50-120 ms on this VM after
    numba and pydantic are loaded, one batch call in four or five of 1000 replicas;
    docs/benchmarks.md, "The batch row measured within its own call"). Held, the
    objects of the call count as one young collection's when it next runs."""
    if not gc.isenabled():
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


def results_of(engine: Engine, rec: Record, scenarios: Sequence[Scenario]) -> list[Result]:
    """One :class:`Result` per replica of ``engine``'s run recorded in ``rec``, its metrics
    computed for all replicas together (what :func:`simulate_batch` returns after its
    ticks; ``scenarios[r]`` is the scenario replica ``r`` reports)."""
    with _collector_held():
        return _results(engine, rec, scenarios)


def _results(engine: Engine, rec: Record, scenarios: Sequence[Scenario]) -> list[Result]:
    from .engine import planned_routes

    out = []
    slots = formation_slots(engine.scenario)
    frame = _frames(rec)
    metrics = _batch_metrics(engine.scenario, slots, rec, engine.team.radius, frame)
    ids = [int(i) for i in engine.team.ids]
    for r, seed in enumerate(engine.seeds):
        pose = rec.pose[:, r]
        res = Result(
            scenario=scenarios[r],
            seed=seed,
            robot_ids=list(ids),
            trajectory=pose,
            velocities=rec.velocity[:, r],
            wheel_speeds=rec.wheels[:, r],
            sees_leader=rec.sees_leader[:, r],
            collisions_robot=rec.collisions_robot[:, r],
            collisions_obstacle=rec.collisions_obstacle[:, r],
            contacts=rec.contacts[:, r],
            formation=slots,
            in_formation=rec.in_formation[:, r],
            routes=[(i, t * engine.scenario.simulation.dt, pts)
                    for i, t, pts in planned_routes(engine.model, r)],
            present=None if rec.present is None else rec.present[:, r],
            active=None if rec.active is None else rec.active[:, r],
            frame=None if frame is None else frame[:, r],
        )
        res.metrics = metrics[r]
        out.append(res)
    return out


def scenario_digest(scenario: Scenario) -> str:
    """The SHA-256 of the validated scenario (what a checkpoint is tied to, and what the
    run's parquet and MCAP files name)."""
    from .engine import scenario_digest as digest

    return digest(scenario)


def check_controllers(scenario: Scenario) -> None:
    """The scenario's control laws exist, accept their parameter blocks and have the
    communication they need; else :class:`robosquad.controllers.ControllerError`
    naming the field (``controller.law``, ``robots[k].law``, ``controller.laws.<name>``)."""
    from .controllers import NeighborFollowing, assign_laws, get

    names = {r.law if r.law is not None else scenario.controller.law for r in scenario.robots}
    if (names == {NeighborFollowing.name} and not scenario.controller.laws
            and get(NeighborFollowing.name) is NeighborFollowing):
        # the built-in law takes no parameter block and runs with or without radio:
        # nothing to check, and no need to compile the team (and import numba) for it
        return
    from .engine import compile_team

    assign_laws(scenario, compile_team(scenario))


def simulate(
    scenario: Scenario | Mapping | str,
    *,
    seed: int | None = None,
    steps: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    threads: int = 1,
) -> Result:
    """Run one scenario and return its trajectory and metrics.

    ``seed`` and ``steps`` default to the scenario's ``simulation`` section;
    ``threads`` > 1 runs the compiled tick on that many threads (same result).
    """
    sc = load_scenario(scenario)
    seed = sc.simulation.seed if seed is None else _seed_arg("seed", seed)
    steps = _steps_arg(steps, len(sc.robots))
    threads = _threads_arg(threads)
    from .engine import Engine

    engine = Engine(sc, seeds=[seed], threads=threads)
    _metrics_beside(engine)
    rec = engine.run(steps, progress=progress)
    assert rec is not None
    return results_of(engine, rec, [sc])[0]


def batch_noise(
    scenario: Scenario, noise: Sequence[Mapping[str, float]]
) -> tuple[NoiseLevels, list[Scenario]]:
    """Per-replica noise levels from dotted-path overrides of :data:`NOISE_FIELDS`.

    Only the nine noise numbers are set (checked against the scenario model's bounds):
    no template expansion or re-validation per replica. Returns the engine's levels and,
    per replica, a copy of the scenario with its overrides (what its result records).
    """
    base = {p: noise_value(scenario, p) for p in NOISE_FIELDS}
    cols: dict[str, list[float]] = {f.level: [] for f in _NOISE_TABLE}
    scs: list[Scenario] = []
    copies: dict[tuple, Scenario] = {}
    for k, ov in enumerate(noise):
        bad = sorted(set(ov) - set(NOISE_FIELDS))
        if bad:
            raise ValueError(
                f"noise[{k}]: only noise fields may differ between replicas, not {bad}; "
                f"allowed: {', '.join(NOISE_FIELDS)}"
            )
        try:
            values = {**base, **{p: check_noise(p, v) for p, v in ov.items()}}
        except ValueError as exc:
            raise ValueError(f"noise[{k}]: {exc}") from None
        for level, v in levels_of(values).items():
            cols[level].append(v)
        key = tuple(sorted((p, values[p]) for p in ov))
        if not ov:
            copies.setdefault(key, scenario)
        elif key not in copies:
            sc = scenario.model_copy(deep=True)
            for p, v in ov.items():
                set_noise_field(sc, p, v)
            copies[key] = sc
        scs.append(copies[key])
    from .engine import NoiseLevels

    levels = NoiseLevels(**{name: np.array(v, dtype=float) for name, v in cols.items()})
    return levels, scs


def simulate_batch(
    scenario: Scenario | Mapping | str,
    seeds: Sequence[int],
    *,
    noise: Sequence[Mapping[str, float]] | None = None,
    steps: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    threads: int = 1,
) -> list[Result]:
    """Run R replicas of one scenario in one vectorized engine.

    Replica r uses ``seeds[r]`` and, if given, the noise overrides ``noise[r]``
    (dotted paths from :data:`NOISE_FIELDS`). Each result equals, bit for bit, the
    lone :func:`simulate` of the same scenario, overrides and seed.
    """
    sc = load_scenario(scenario)
    seeds = _seeds_arg(seeds)
    steps = _steps_arg(steps, len(sc.robots), len(seeds))
    threads = _threads_arg(threads)
    if noise is None:
        levels, scs = None, [sc] * len(seeds)
    else:
        if len(noise) != len(seeds):
            raise ValueError(f"noise has {len(noise)} entries, seeds {len(seeds)}")
        levels, scs = batch_noise(sc, noise)
    from .engine import Engine

    engine = Engine(sc, seeds=seeds, noise=levels, threads=threads)
    _metrics_beside(engine)
    rec = engine.run(steps, progress=progress)
    assert rec is not None
    return results_of(engine, rec, scs)


class _EngineView:
    """What :class:`Simulation` and :class:`BatchSimulation` read alike of the engine
    they drive (its clock, its team and its switches)."""

    _engine: Any
    SWITCHES = SWITCH_NAMES

    @property
    def time(self) -> float:
        return self._engine.time

    @property
    def steps_done(self) -> int:
        return self._engine.state.step

    @property
    def last_info(self) -> StepInfo | None:
        return self._engine.last_info

    @property
    def edges(self) -> list[tuple[int, int]]:
        """Follow edges as (follower index, leader index), in engine edge order: the
        follow records and, with ``controller.repair_after``, the fallback links
        (:attr:`fallback_edges` tells which)."""
        t = self._engine.team
        return [(int(a), int(b)) for a, b in zip(t.edge_follower, t.edge_leader, strict=True)]

    @property
    def fallback_edges(self) -> list[bool]:
        """Per edge of :attr:`edges`, True for a fallback link: read only while its
        follower sees none of its leaders, so drawings leave it out otherwise."""
        return [not p for p in self._engine.team.primary_edges.tolist()]

    @property
    def polygons(self) -> list[np.ndarray]:
        return [p.copy() for p in self._engine.team.polygons.vertices]

    @property
    def radii(self) -> np.ndarray:
        return self._engine.team.radius.copy()

    def switch(self, name: str) -> np.ndarray:
        """The (N,) behavior switch ``name`` (a copy)."""
        if name not in self.SWITCHES:
            raise KeyError(f"unknown switch {name!r}; expected one of {self.SWITCHES}")
        return getattr(self._engine.switches, name)


class Simulation(_EngineView):
    """Interactive, step-by-step simulation of one scenario (one replica).

    >>> sim = Simulation("examples/fig10_column_prediction.yaml", seed=1)  # doctest: +SKIP
    >>> info = sim.step(); sim.pose.shape  # doctest: +SKIP
    (3, 3)

    Behavior switches (``goal``, ``follow``, ``avoid``, ``prediction``,
    ``communication``) are per-robot boolean arrays that may change between steps:
    ``sim.set_switch("avoid", False, robots=[2])``. Noise levels likewise, by scenario
    field: ``sim.set_noise({"sensing.robot.distance_variance": 0.0025})``.
    """

    def __init__(
        self, scenario: Scenario | Mapping | str, seed: int | None = None, *, threads: int = 1
    ):
        self.scenario = load_scenario(scenario)
        self.seed = self.scenario.simulation.seed if seed is None else _seed_arg("seed", seed)
        from .engine import Engine

        self._engine = Engine(self.scenario, seeds=[self.seed], threads=_threads_arg(threads))
        self.formation = formation_slots(self.scenario)
        self._noise_values = {p: noise_value(self.scenario, p) for p in NOISE_FIELDS}
        self.robot_ids = [int(i) for i in self._engine.team.ids]

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Back to the initial poses; the switches and noise levels are kept."""
        if seed is not None:  # checked before it is kept, so a bad one changes nothing
            self.seed = _seed_arg("seed", seed)
        self._engine.reset([self.seed])
        return self.pose

    def apply(self, event: Mapping[str, Any]) -> None:
        """Apply a scenario event now, before the next step: ``{"fail": {"robots": [4],
        "mode": "stop"}}`` and the other actions of ``events:`` (docs/scenario.md,
        "Events"); ``at`` may be left out. Recorded in :attr:`events_applied`."""
        self._engine.apply(_event_now(event, self.time))

    @property
    def events_applied(self) -> list[tuple[int, dict[str, Any]]]:
        """(tick, event) of every event applied so far, the scenario's and by hand."""
        return list(self._engine.event_log)

    def step(self, n: int = 1) -> StepInfo:
        """``n`` ticks (n >= 1); the information of the last."""
        n = _integer("n", n)
        if n < 1:
            raise ValueError(f"n: expected an integer >= 1 (ticks to advance), got {n}")
        info = None
        for _ in range(n):
            info = self._engine.step()
        assert info is not None
        return info

    # ---- read-only views of the state
    @property
    def state(self):
        """The engine state (arrays with a leading replica axis of length 1), a copy."""
        return self._engine.state.copy()

    def checkpoint(self):
        """Everything needed to continue this run later: state, switches, noise levels.

        ``cp.save(path)`` writes it to a file, ``Checkpoint.load(path)`` reads it;
        :meth:`restore` continues bit-identically to a run that was never stopped.
        """
        return self._engine.checkpoint()

    def restore(self, checkpoint) -> None:
        """Continue from a :meth:`checkpoint` of this scenario (seed included)."""
        self._engine.restore(checkpoint)
        self.seed = self._engine.seeds[0]
        nz = self._engine.noise
        self._noise_values = {
            f.path: scenario_value(f.path, float(getattr(nz, f.level)[0])) for f in _NOISE_TABLE
        }

    @property
    def pose(self) -> np.ndarray:
        """(N, 3) x, y, theta."""
        return self._engine.state.pose[0].copy()

    @property
    def velocity(self) -> np.ndarray:
        s = self._engine.state
        return np.stack([s.v[0], s.omega[0]], axis=-1)

    @property
    def wheel_speeds(self) -> np.ndarray:
        s = self._engine.state
        return np.stack([s.wheel_left[0], s.wheel_right[0]], axis=-1)

    @property
    def frame(self) -> np.ndarray | None:
        """(N,) the heading (radians, world) of the formation frame each group that
        steers by its own frame holds now, at its leader's column, NaN elsewhere; None
        when no group does (a row of :attr:`Result.frame`)."""
        from .engine import frame_headings, frame_leaders

        model = self._engine.model
        lead = frame_leaders(model)
        if not lead:
            return None
        heads = np.empty((self._engine.R, len(lead)))
        frame_headings(model, heads)
        out = np.full(len(self.robot_ids), np.nan)
        out[list(lead)] = heads[0]
        return out

    def routes(self) -> list[tuple[int, float, np.ndarray]]:
        """The goal leaders' planned routes so far, as :attr:`Result.routes` has them:
        ``(robot index, time planned (s), (k, 2) polyline)``, the first plans then each
        replan (empty without goal paths)."""
        from .engine import planned_routes

        dt = self.scenario.simulation.dt
        return [(i, t * dt, pts) for i, t, pts in planned_routes(self._engine.model, 0)]

    @property
    def sensor_ranges(self) -> tuple[float, float]:
        t = self._engine.team
        return t.robot_range, t.obstacle_range

    # ---- switches and noise
    def set_switch(self, name: str, on: bool, robots: Sequence[int] | None = None) -> None:
        """Turn a behavior on/off for the given robot *ids* (all when None)."""
        if name not in self.SWITCHES:
            raise KeyError(f"unknown switch {name!r}; expected one of {self.SWITCHES}")
        on = _switch_arg(on)
        switches = self._engine.switches  # a copy
        arr = getattr(switches, name)
        if robots is None:
            arr[:] = bool(on)
        else:
            index = {rid: k for k, rid in enumerate(self.robot_ids)}
            for rid in robots:
                if rid not in index:
                    raise KeyError(f"unknown robot id {rid}")
                arr[index[rid]] = bool(on)
        self._engine.set_switches(switches)

    @property
    def noise(self) -> dict[str, float]:
        """The noise levels now, by scenario field and in its units (variances, half-widths)."""
        return dict(self._noise_values)

    def set_noise(self, levels: Mapping[str, float]) -> None:
        """Change noise levels from the next step on, by scenario field and in its units:
        ``sim.set_noise({"sensing.robot.angle_variance": 0.01})`` (see :data:`NOISE_FIELDS`)."""
        nz = self._engine.noise  # a copy
        checked = {p: check_noise(p, v) for p, v in levels.items()}
        for name, v in levels_of(checked).items():
            getattr(nz, name)[:] = v
        self._engine.set_noise(nz)
        self._noise_values.update(checked)

    def run(self, steps: int | None = None) -> Result:
        """Run from the current state for ``steps`` ticks and return a :class:`Result`
        covering those ticks (its first row is the current state)."""
        steps = _steps_arg(steps, len(self.robot_ids))
        rec = self._engine.run(steps)
        assert rec is not None
        sc = copy.deepcopy(self.scenario)
        return results_of(self._engine, rec, [sc])[0]


class BatchSimulation(_EngineView):
    """R replicas of one scenario advanced tick by tick together (the engine's replica
    axis), for front ends that drive a batch interactively (``robosquad.envs``).

    Replica r uses ``seeds[r]`` and, if given, the noise overrides ``noise[r]`` (as in
    :func:`simulate_batch`); each replica's ticks are bit for bit those of a lone
    :class:`Simulation` with the same seed and noise.
    """

    def __init__(
        self,
        scenario: Scenario | Mapping | str,
        seeds: Sequence[int],
        *,
        noise: Sequence[Mapping[str, float]] | None = None,
        threads: int = 1,
    ):
        self.scenario = load_scenario(scenario)
        seeds = _seeds_arg(seeds)
        threads = _threads_arg(threads)
        levels = None
        if noise is not None:
            if len(noise) != len(seeds):
                raise ValueError(f"noise has {len(noise)} entries, seeds {len(seeds)}")
            levels, _ = batch_noise(self.scenario, noise)
        from .engine import Engine

        self._engine = Engine(self.scenario, seeds=seeds, noise=levels, threads=threads)
        self.formation = formation_slots(self.scenario)
        self.robot_ids = [int(i) for i in self._engine.team.ids]

    @property
    def replicas(self) -> int:
        return self._engine.R

    @property
    def seeds(self) -> list[int]:
        return list(self._engine.seeds)

    def reset(self, seeds: Sequence[int] | None = None) -> np.ndarray:
        """Back to the initial poses (with new seeds, one per replica, if given)."""
        if seeds is not None:
            seeds = _seeds_arg(seeds)
            if len(seeds) != self.replicas:
                raise ValueError(f"seeds: expected {self.replicas} seeds, got {len(seeds)}")
        self._engine.reset(seeds)
        return self.pose

    def apply(self, event: Mapping[str, Any]) -> None:
        """Apply a scenario event to every replica now (as :meth:`Simulation.apply`)."""
        self._engine.apply(_event_now(event, self.time))

    def step(self) -> StepInfo:
        """One tick of every replica."""
        return self._engine.step()

    def sense(self, percepts: Sequence[str] = ()) -> Sensed:
        """The first half of the next tick (``Engine.sense``): the percepts of every robot
        (the laws' groups plus ``percepts``) and the laws' commands as forces; finish it
        with :meth:`act`, which may command some robots otherwise."""
        return self._engine.sense(frozenset(percepts))

    def act(self, force: np.ndarray | None = None) -> StepInfo:
        """The second half of the tick :meth:`sense` began: every robot moves under
        ``force`` (R, N, 2; default the laws' commands)."""
        return self._engine.act(force)

    @property
    def context(self) -> Context:
        """What a control law is told about the team (``robosquad.controllers.Context``)."""
        from .controllers import context_of

        return context_of(self._engine.team)

    def contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """The contacts of the current state (present robots only), as the engine keeps
        them: robot pairs (P, 3) ``replica, i, j`` (i < j) and robot-polygon contacts
        (Q, 3) ``replica, robot, polygon``, robot indices in engine order."""
        s, t = self._engine.state, self._engine.team
        N, K = t.n, t.polygons.count
        rr = s.contacts_rr
        pairs = np.stack([rr // (N * N), (rr // N) % N, rr % N], axis=-1)
        ro = s.contacts_ro
        if K:
            polys = np.stack([ro // (N * K), (ro // K) % N, ro % K], axis=-1)
        else:
            polys = np.zeros((0, 3), dtype=np.int64)
        return pairs.reshape(-1, 3), polys.reshape(-1, 3)

    @property
    def pose(self) -> np.ndarray:
        """(R, N, 3) x, y, theta (world frame, radians)."""
        return self._engine.state.pose.copy()

    @property
    def velocity(self) -> np.ndarray:
        """(R, N, 2) v (m/s), omega (rad/s)."""
        s = self._engine.state
        return np.stack([s.v, s.omega], axis=-1)



def _event_now(event: Mapping[str, Any], now: float) -> dict[str, Any]:
    """An event for ``apply``: ``at`` is the current time unless given."""
    if not isinstance(event, Mapping):
        raise TypeError(f"an event is a mapping like a scenario's events item, not "
                        f"{type(event).__name__}")
    data = dict(event)
    data.setdefault("at", now)
    return data
