"""Engine benchmark: robot-steps per second (``python -m robosquad.bench``).

Configurations (issue "Simulation core", section 7):

* a wedge-shaped team of N = 10, 100, 1000, 10000 robots on a 1 m lattice in which
  every follower but the first row's second robot has two leaders, with sensor
  noise, actuator noise and communication on, robots sensing each other as
  obstacles; K = 0 or K = 20 hexagonal obstacles whose size scales with the
  team's area;
* R = 1, 100, 1000 replicas of the 6-robot grid (two leaders per follower, noise on);
* N = 10,000 and the large replica batches again on 2 threads (same bits, faster);
* N = 10,000 with a control law written in plain numpy (:class:`NumpyPursuit`), which
  runs the split tick (compiled sensing, the law, compiled actuation);
* ``simulate_batch`` of the 6-robot grid, 1000 seeds, 200 steps, metrics included,
  cut at its own ticks (:func:`batch_row`);
* N = 100,000 (1 and 2 threads; steady ticks, the first ones apart: :func:`large_rows`)
  and N = 1,000,000 from the grid template in a fresh process: load and validation,
  engine build, one tick, and its peak memory;
* the first tick of a fresh process with an empty and with a filled JIT cache
  (``cold_start_s``, ``warm_start_s``);
* the scalar reference implementation at N = 10, 100, 1000 (K = 0), for the ratio;
* the learning environments (:func:`env_rows`): N = 1000 in one world, and 256
  replicas of the grid of 6, in agent-steps per second.

Figures, not assertions: the numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

# robosquad's own laws, registered by name for the engines measured here
from . import controllers as _laws  # noqa: F401
from .engine import Engine
from .fileio import atomic_write_json
from .scenario import load_scenario


def lattice_team(n: int, obstacles: int = 0, seed: int = 0) -> dict:
    """N robots on a 1 m lattice, cols ~ sqrt(N); robot (r, c) follows (r-1, c) and a
    neighbour of it; row 0 follows along the row. Robot 0 leads straight ahead (+x)."""
    cols = max(1, math.ceil(math.sqrt(n)))
    robots = []
    for k in range(n):
        r, c = divmod(k, cols)
        # rows stack behind the first one (-x); columns go sideways (+y)
        pose = [-float(r), float(c), 0.0]
        follow = []
        if k == 0:
            robots.append(
                {
                    "id": 0,
                    "pose": pose,
                    "path": {"mode": "speed-time", "segments": [{"speed": 0.2, "duration": 1e6}]},
                }
            )
            continue
        if r == 0:
            follow.append((k - 1, 1.0, 90.0))  # to the left of the previous one
            if c >= 2:
                follow.append((k - 2, 2.0, 90.0))
        else:
            up = k - cols
            follow.append((up, 1.0, 180.0))
            side = up + 1 if c == 0 else up - 1
            dy = float(c - (side % cols))
            follow.append((side, math.hypot(1.0, dy), math.degrees(math.atan2(dy, -1.0))))
        robots.append(
            {
                "id": k,
                "pose": pose,
                "follow": [{"robot": a, "distance": d, "angle": g} for a, d, g in follow],
            }
        )
    rows = math.ceil(n / cols)
    world: dict = {"obstacles": []}
    if obstacles:
        rng = np.random.default_rng(seed)
        area = rows * cols
        size = 0.05 * math.sqrt(area)
        for _ in range(obstacles):
            cx = float(rng.uniform(-rows, rows + 20))
            cy = float(rng.uniform(-1, cols + 1))
            world["obstacles"].append(
                {"ngon": {"center": [cx, cy], "radius": max(size, 0.2), "sides": 6}}
            )
    return {
        "schema_version": 1,
        "name": f"bench-lattice-{n}",
        "simulation": {"dt": 0.1, "steps": 100, "seed": seed},
        "sensing": {
            "robot": {"range": 3.0, "distance_variance": 1e-4, "angle_variance": 1e-4},
            "obstacle": {"range": 1.0, "distance_variance": 1e-4, "angle_variance": 1e-4},
        },
        "communication": {"enabled": True, "orientation_error": 0.01},
        "actuator": {"motion_error": 0.02},
        "world": world,
        "robots": robots,
    }


def grid_team(n: int, seed: int = 0) -> dict:
    """N robots from the grid template (cols ~ sqrt(N), 1 m apart) with the two-leader
    follow template and the sensing of :func:`lattice_team`: the million-robot build."""
    cols = max(1, round(math.sqrt(n)))
    data = lattice_team(1, seed=seed)
    data.update(
        name=f"bench-grid-{n}",
        formation={"template": "grid", "cols": cols, "count": n, "spacing": 1.0,
                   "rows": math.ceil(n / cols)},
        follow={"template": "two-leader"},
        robots=[{"id": 0, "path": {"mode": "speed-time",
                                   "segments": [{"speed": 0.2, "duration": 1e6}]}}],
    )
    return data


def grid6() -> dict:
    """The thesis' 6-robot grid (2 rows x 3), each follower with two leaders."""
    sc = lattice_team(6)
    return sc


def _time_engine(
    sc: dict, replicas: int, steps: int, repeats: int = 1, threads: int = 1
) -> float:
    """Seconds for ``steps`` ticks: the best of ``repeats`` consecutive blocks (the
    least disturbed by other load, as timeit reports)."""
    engine = Engine(load_scenario(sc), seeds=list(range(replicas)), threads=threads)
    engine.step()  # warm-up: compiled code loaded, first grid
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            engine.step()
        best = min(best, time.perf_counter() - t0)
    return best


def _time_reference(sc: dict, steps: int) -> float:
    from .reference import ReferenceSimulation

    ref = ReferenceSimulation(load_scenario(sc), seed=0)
    ref.step()
    t0 = time.perf_counter()
    for _ in range(steps):
        ref.step()
    return time.perf_counter() - t0


def _steps_for(work: int, lo: int, hi: int, budget: float = 3e6) -> int:
    return int(max(lo, min(hi, budget // max(work, 1))))


def _row(out: dict, n: int, r: int, k: int, steps: int, dt: float, threads: int, **extra) -> None:
    rate = n * r * steps / dt
    extra.setdefault("law", "neighbor-following")
    row = {
        "robots": n,
        "replicas": r,
        "obstacles": k,
        "threads": threads,
        "steps": steps,
        "robot_steps_per_s": rate,
        "tick_s": dt / steps,
        **extra,
    }
    out["engine"].append(row)
    _print_row("engine", n, r, k, rate, threads, dt / steps)
    if row["law"] != "neighbor-following":
        print(f"  (law {row['law']})", flush=True)


class NumpyPursuit:
    """A plain-numpy control law for the benchmark's plug-in row: each follower pulls
    toward the mean of its visible leaders' measured positions, shifted by the slot
    offset in its own frame (no prediction, no estimation); group leaders follow
    their paths. It exercises the split tick: sense kernel, a numpy law, act kernel."""

    name = "bench-numpy-pursuit"
    needs = frozenset({"leaders", "goal"})
    communication = "none"

    def __init__(self, context, params):
        self.c = context
        self.gain = context.mass / context.dt  # a velocity demand u needs m u / dt

    def init_memory(self, replicas):
        return {}

    def command(self, percepts, memory, robots, switches):
        from .controllers import Command

        c, p = self.c, percepts
        R, N = p.goal.shape[0], c.n
        f = c.edge_follower
        bx = p.leader_distance * np.cos(p.leader_bearing)
        by = p.leader_distance * np.sin(p.leader_bearing)
        tx = bx + c.edge_distance * np.cos(c.edge_angle)
        ty = by + c.edge_distance * np.sin(c.edge_angle)
        w = p.leader_visible.astype(float)
        idx = (np.arange(R)[:, None] * N + f).ravel()
        den = np.bincount(idx, weights=w.ravel(), minlength=R * N)
        sx = np.bincount(idx, weights=(w * tx).ravel(), minlength=R * N)
        sy = np.bincount(idx, weights=(w * ty).ravel(), minlength=R * N)
        safe = np.where(den > 0, den, 1.0)
        ux = (sx / safe).reshape(R, N) * 0.5
        uy = (sy / safe).reshape(R, N) * 0.5
        ux = np.where(c.has_leaders, ux, p.goal[..., 0])
        uy = np.where(c.has_leaders, uy, p.goal[..., 1])
        force = np.stack([self.gain * ux, self.gain * uy], axis=-1)
        return Command(force, {}, "force")


def _register_pursuit() -> None:
    from .controllers import available, register

    if NumpyPursuit.name not in available():
        register(NumpyPursuit.name, NumpyPursuit)


_CHILD = """
import json, resource, sys, time
clock = time.process_time  # CPU seconds: what the stage cost on a machine shared with others
t0, c0 = time.perf_counter(), clock()
from robosquad.bench import grid_team
from robosquad.engine import Engine
from robosquad.scenario import load_scenario
n, threads = int(sys.argv[1]), int(sys.argv[2])
steady = int(sys.argv[3]) if len(sys.argv) > 3 else 0
t1, c1 = time.perf_counter(), clock()
sc = load_scenario(grid_team(n))
t2, c2 = time.perf_counter(), clock()
eng = Engine(sc, threads=threads)
t3, c3 = time.perf_counter(), clock()
eng.step()
t4, c4 = time.perf_counter(), clock()
u4 = resource.getrusage(resource.RUSAGE_SELF)
eng.step()
t5, c5 = time.perf_counter(), clock()
u5 = resource.getrusage(resource.RUSAGE_SELF)
best = best_cpu = float("inf")
for _ in range(steady):  # later ticks: their memory is what the ticks before freed
    t6, c6 = time.perf_counter(), clock()
    eng.step()
    best, best_cpu = min(best, time.perf_counter() - t6), min(best_cpu, clock() - c6)
print(json.dumps({"import_s": t1 - t0, "load_s": t2 - t1, "engine_s": t3 - t2,
                  "first_tick_s": t4 - t3, "tick_s": t5 - t4, "total_s": t5 - t0,
                  "total_cpu_s": c5 - c0, "first_tick_cpu_s": c4 - c3,
                  "load_cpu_s": c2 - c1, "engine_cpu_s": c3 - c2, "tick_cpu_s": c5 - c4,
                  "tick_sys_s": u5.ru_stime - u4.ru_stime,
                  "tick_faults": u5.ru_minflt - u4.ru_minflt,
                  "steady_tick_s": best, "steady_tick_cpu_s": best_cpu,
                  "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}))
"""


def _child(n: int, threads: int = 1, cache_dir: str | None = None, steady: int = 0) -> dict:
    """Run a few ticks in a fresh interpreter (its own JIT state and peak memory): two,
    then ``steady`` more, the best of which is ``steady_tick_s`` (``inf`` without them).
    ``tree_cpu_s``: the CPU seconds of that process and of every process it waited for,
    the child a first run forks to compile the tick among them (``engine.jit``), which
    the process's own clock does not count."""
    import json
    import resource
    import subprocess

    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    p = subprocess.run(
        [sys.executable, "-c", _CHILD, str(n), str(threads), str(steady)],
        capture_output=True, text=True, env=env, check=True,
    )
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out["tree_cpu_s"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return out


def large_rows(out: dict, threads: list[int], repeats: int = 3, n: int = 100_000,
               steps: int = 5) -> list[dict]:
    """N = ``n`` robots of :func:`lattice_team` on each of ``threads`` (the scenario
    loaded once, an engine each): one tick that loads the compiled code, the next two
    reported apart, then the best of ``repeats`` blocks of ``steps`` ticks (``tick_s``,
    ``tick_cpu_s``: the steady ticks).

    The two ticks after the first (``first_ticks_s``, ``first_ticks_cpu_s``,
    ``first_ticks_sys_s``: each the mean of the two; ``first_ticks_faults``: their page
    faults) write the first output arrays of their size the process holds, whose pages
    it touches for the first time (at N = 100,000 about 4,000 page faults on this VM);
    later ticks reuse what the ticks before them freed. Until this row's change they
    were the first of its 3 x 5 timed ticks, as the million-robot row's second tick
    was of its row (:func:`million_row`; docs/benchmarks.md)."""
    sc = load_scenario(lattice_team(n))
    rows = []
    for th in threads:
        engine = Engine(sc, seeds=[0], threads=th)
        engine.step()  # the compiled code loaded
        a = _usage()
        engine.step()
        engine.step()
        b = _usage()
        best = best_cpu = math.inf
        for _ in range(repeats):
            x = _usage()
            for _ in range(steps):
                engine.step()
            y = _usage()
            best, best_cpu = min(best, y[0] - x[0]), min(best_cpu, y[1] - x[1])
        del engine  # its arrays freed before the next engine is built
        _row(out, n, 1, 0, steps, best, th, tick_cpu_s=best_cpu / steps,
             first_ticks_s=(b[0] - a[0]) / 2, first_ticks_cpu_s=(b[1] - a[1]) / 2,
             first_ticks_sys_s=(b[2] - a[2]) / 2, first_ticks_faults=b[3] - a[3])
        row = out["engine"][-1]
        rows.append(row)
        print(f"  steady ticks {best_cpu / steps * 1e3:.0f} ms of CPU each; the two before "
              f"them {row['first_ticks_s'] * 1e3:.0f} ms each ({row['first_ticks_cpu_s'] * 1e3:.0f}"
              f" ms of CPU, {row['first_ticks_sys_s'] * 1e3:.0f} ms of it system time, "
              f"{row['first_ticks_faults']} page faults in the two)", flush=True)
    return rows


def million_row(out: dict, threads: int, n: int = 1_000_000) -> dict:
    """The million-robot build in a fresh process: the grid template (:func:`grid_team`)
    loaded and validated, the engine built (and its kernels loaded), then ticks; the
    times of each stage and the peak memory of the process.

    ``tick_s`` is the best of two ticks after the first two: the second tick is
    reported apart (``second_tick_s``, its system time and page faults), because its
    output arrays are the first to come from memory the process has never touched
    (those of the first tick are still the state it reads): on this VM about 45,000
    page faults and 0.4-0.8 s of system CPU at N = 1,000,000, which later ticks do not
    pay (they reuse what the ticks before them freed; docs/benchmarks.md)."""
    c = _child(n, threads, steady=2)
    build = c["load_s"] + c["engine_s"]
    row = {
        "robots": n, "replicas": 1, "obstacles": 0, "threads": threads, "steps": 1,
        "robot_steps_per_s": n / c["steady_tick_s"], "tick_s": c["steady_tick_s"],
        "peak_rss_bytes": c["peak_rss_bytes"], "law": "neighbor-following",
        "case": "grid template build", "load_s": c["load_s"], "engine_s": c["engine_s"],
        "first_tick_s": c["first_tick_s"], "build_s": build,
        "load_cpu_s": c["load_cpu_s"], "engine_cpu_s": c["engine_cpu_s"],
        "build_cpu_s": c["load_cpu_s"] + c["engine_cpu_s"],
        "tick_cpu_s": c["steady_tick_cpu_s"], "second_tick_s": c["tick_s"],
        "second_tick_cpu_s": c["tick_cpu_s"], "second_tick_sys_s": c["tick_sys_s"],
        "second_tick_faults": c["tick_faults"],
    }
    out["engine"].append(row)
    _print_row("engine", n, 1, 0, n / c["steady_tick_s"], threads, c["steady_tick_s"])
    print(f"  grid template: load + validate {c['load_s']:.1f} s, engine {c['engine_s']:.1f} s "
          f"(build {build:.1f} s, {row['build_cpu_s']:.1f} s of CPU), first tick "
          f"{c['first_tick_s']:.2f} s, second {c['tick_s']:.2f} s ({c['tick_cpu_s']:.2f} s of "
          f"CPU, {c['tick_sys_s']:.2f} s of it system time, {c['tick_faults']} page faults), "
          f"one tick after them {c['steady_tick_cpu_s']:.2f} s of CPU; peak memory "
          f"{c['peak_rss_bytes'] / 2**30:.2f} GiB",
          flush=True)
    return row


def _usage() -> tuple[float, float, float, int]:
    """(wall, CPU, system CPU seconds, minor page faults) of this process, now."""
    import resource

    u = resource.getrusage(resource.RUSAGE_SELF)
    return time.perf_counter(), u.ru_utime + u.ru_stime, u.ru_stime, u.ru_minflt


def _timed_batch(sc, seeds: list[int], steps: int) -> dict:
    """One ``simulate_batch`` call, cut in three at its own ticks by its ``progress``
    callback (called after each tick): from the call to the end of the first tick (the
    scenario checked, ``Engine()``, the record allocated, one tick), the other ticks
    (each recorded), and what follows the last tick (the metrics of every replica and
    the ``Result`` objects). Each part's wall, CPU and system seconds and minor page
    faults, and the time Python's cyclic collector ran during the call."""
    import gc

    from .api import simulate_batch

    marks: list[tuple[float, float, float, int]] = []

    def progress(k: int, n: int) -> None:
        if k == 1 or k == n:
            marks.append(_usage())

    pause = [0.0, 0.0]
    runs = [0]

    def collector(phase: str, info: dict) -> None:
        if phase == "start":
            pause[1] = time.perf_counter()
        else:
            pause[0] += time.perf_counter() - pause[1]
            runs[0] += 1

    gc.callbacks.append(collector)
    try:
        start = _usage()
        simulate_batch(sc, seeds, steps=steps, progress=progress)
        end = _usage()
    finally:
        gc.callbacks.remove(collector)
    first, last = marks[0], marks[-1]
    out: dict = {"gc_s": pause[0], "gc_runs": runs[0]}
    for name, a, b in (("call", start, end), ("setup", start, first), ("ticks", first, last),
                       ("results", last, end)):
        out.update({f"{name}_s": b[0] - a[0], f"{name}_cpu_s": b[1] - a[1],
                    f"{name}_sys_s": b[2] - a[2], f"{name}_faults": b[3] - a[3]})
    return out


def batch_row(out: dict, replicas: int = 1000, steps: int = 200, repeats: int = 3) -> dict:
    """``simulate_batch`` of the 6-robot grid, metrics included, one thread, ``repeats``
    calls after a small one that loads the compiled code: the robot-steps per second of
    the whole call and the share of it that is not ticks, both measured within the same
    call (:func:`_timed_batch`; until this row's change, the share was the difference of
    two separately timed runs, the call and an ``Engine`` run of the same replicas, and
    read anywhere from 9% to 50% on this shared VM as its speed moved between them).

    The call with the least CPU time counts, all its parts together. The first call of
    the process is reported apart (``first_call_*``): its record and its metrics'
    arrays are the first of their size, whose pages the process touches for the first
    time (page faults and system time that later calls, reusing freed memory, pay
    less or not at all); that cost is the process's, not the metrics'."""
    from .api import simulate_batch

    if steps < 2:
        raise ValueError("batch_row: at least 2 steps (the ticks are timed between the first "
                         "and the last)")
    sc = load_scenario(grid6())
    seeds = list(range(replicas))
    simulate_batch(sc, seeds[:2], steps=2)  # compiled code loaded
    calls = [_timed_batch(sc, seeds, steps) for _ in range(max(1, repeats))]
    best = min(calls, key=lambda c: c["call_cpu_s"])
    first = calls[0]
    work = 6 * replicas * steps
    rate = work / best["call_s"]
    row = {"robots": 6, "replicas": replicas, "steps": steps, "threads": 1,
           "robot_steps_per_s": rate, **best,
           # the share of the call outside its ticks: what follows the last tick, timed in
           # the call itself (the setup before the first tick is in setup_s)
           "metrics_share": best["results_s"] / best["call_s"],
           "metrics_share_cpu": best["results_cpu_s"] / best["call_cpu_s"],
           "results_share_cpu": best["results_cpu_s"] / best["call_cpu_s"],
           "robot_steps_per_cpu_s": work / best["call_cpu_s"],
           **{f"first_{k}": v for k, v in first.items() if k.startswith("call_")
              or k.startswith("results_")}}
    out["batch"] = row
    print(f"batch      simulate_batch(grid of 6, {replicas} seeds, steps={steps}): "
          f"{rate:>12,.0f} robot-steps/s end to end, {best['call_s']:.2f} s "
          f"({best['call_cpu_s']:.2f} s of CPU, {row['robot_steps_per_cpu_s']:,.0f} robot-steps "
          f"per CPU s); in the call: to the first tick's end {best['setup_cpu_s']:.3f} s, "
          f"ticks {best['ticks_cpu_s']:.2f} s, metrics and results {best['results_cpu_s']:.3f} s "
          f"= {row['metrics_share_cpu']:.0%} of the call (CPU; {best['results_faults']} page "
          f"faults, {best['results_sys_s']:.3f} s system), collector {best['gc_s'] * 1e3:.0f} ms; "
          f"first call {first['call_cpu_s']:.2f} s of CPU, {first['call_faults']} page faults, "
          f"{first['call_sys_s']:.2f} s system", flush=True)
    return row


def goal_batch_row(out: dict, replicas: tuple[int, ...] = (100, 1000), steps: int = 50,
                   repeats: int = 3) -> list[dict]:
    """Batches of the goal-directed examples ``goal_grid6_field`` (a known map) and
    ``goal_grid6_explore`` (exploring it), one thread: process CPU per replica-tick of
    ``Engine(sc, seeds=range(R)).run(steps, record=False)`` after 3 warming ticks, best
    of ``repeats``
    fresh engines; the navigation between ticks (engine.navigation.between_ticks)
    included, which bound such a batch (docs/benchmarks.md, "Exploring batches")."""
    from .examples import example_path

    rows = []
    for name in ("goal_grid6_field", "goal_grid6_explore"):
        path = example_path(name)
        assert path is not None
        sc = load_scenario(path)
        Engine(sc, seeds=[0, 1]).run(2)  # compiled code loaded
        for r in replicas:
            best = math.inf
            for _ in range(repeats):
                engine = Engine(sc, seeds=list(range(r)))
                engine.run(3, record=False)
                c0 = time.process_time()
                engine.run(steps, record=False)
                best = min(best, time.process_time() - c0)
            row = {"example": name, "robots": 6, "replicas": r, "steps": steps,
                   "threads": 1, "cpu_s": best, "us_per_replica_tick": best / steps / r * 1e6}
            rows.append(row)
            print(f"goal batch {name}, {r} replicas, {steps} ticks: "
                  f"{row['us_per_replica_tick']:.1f} us of CPU a replica-tick", flush=True)
    out["goal_batch"] = rows
    return rows


def cold_start() -> dict:
    """First tick in a fresh interpreter with an empty JIT cache (compiles everything),
    then again with the cache it left (loads from disk). The CPU figures are of the
    process tree (:func:`_child`, ``tree_cpu_s``), the compile child included."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        cold = _child(10, 1, d)
        warm = _child(10, 1, d)
    return {"cold_start_s": cold["total_s"], "warm_start_s": warm["total_s"],
            "cold_first_tick_s": cold["first_tick_s"], "warm_first_tick_s": warm["first_tick_s"],
            # the CPU of the whole process tree: a first run may compile in a child
            "cold_start_cpu_s": cold["tree_cpu_s"], "warm_start_cpu_s": warm["tree_cpu_s"]}


def run(quick: bool = False, repeats: int = 3, large: bool = True) -> dict:
    import numba

    two = min(2, numba.config.NUMBA_NUM_THREADS)
    sizes = [10, 100, 1000] if quick else [10, 100, 1000, 10000]
    out: dict = {"engine": [], "reference": [], "machine": _machine(), "threads": two}
    for n in sizes:
        for k in (0, 20):
            sc = lattice_team(n, k)
            steps = _steps_for(n, 3 if quick else 10, 300 if not quick else 30)
            _row(out, n, 1, k, steps, _time_engine(sc, 1, steps, repeats), 1)
    if two > 1:
        n = sizes[-1]
        steps = _steps_for(n, 3 if quick else 10, 300 if not quick else 30)
        _row(out, n, 1, 0, steps, _time_engine(lattice_team(n), 1, steps, repeats, two), two)
    for r in [1, 100] if quick else [1, 100, 1000]:
        steps = _steps_for(6 * r, 3 if quick else 10, 300 if not quick else 30)
        for th in sorted({1, two if r >= 100 else 1}):
            _row(out, 6, r, 0, steps, _time_engine(grid6(), r, steps, repeats, th), th)
    batch_row(out, 100 if quick else 1000, 20 if quick else 200, repeats)
    goal_batch_row(out, (100,) if quick else (100, 1000), 20 if quick else 50, repeats)
    # the split tick: a control law written in numpy, and the built-in law beside nothing
    _register_pursuit()
    n = sizes[-1]
    steps = _steps_for(n, 3 if quick else 10, 300 if not quick else 30)
    sc = lattice_team(n)
    sc["controller"] = {"law": NumpyPursuit.name}
    _row(out, n, 1, 0, steps, _time_engine(sc, 1, steps, repeats), 1, law="numpy plug-in")
    # a baseline law: it senses every robot in range with occlusion (the neighbors
    # percepts), which costs far more than the follow edges alone
    n = 1000
    steps = _steps_for(n, 3, 30 if quick else 100)
    for law in ("neighbor-referenced", "consensus"):
        sc = lattice_team(n)
        sc["controller"] = {"law": law}
        _row(out, n, 1, 0, steps, _time_engine(sc, 1, steps, repeats), 1, law=law)
    if large and not quick:
        large_rows(out, sorted({1, two}), repeats)
        for th in sorted({1, two}):
            million_row(out, th)
    if not quick:
        out.update(cold_start())
        print(f"first tick in a new process: cold JIT cache {out['cold_start_s']:.1f} s "
              f"({out['cold_start_cpu_s']:.1f} s of CPU), warm {out['warm_start_s']:.1f} s "
              f"({out['warm_start_cpu_s']:.1f} s of CPU)")
    for n in [10, 100] if quick else [10, 100, 1000]:
        steps = {10: 100, 100: 20, 1000: 2}[n]
        dt = _time_reference(lattice_team(n, 0), steps)
        out["reference"].append(
            {
                "robots": n,
                "replicas": 1,
                "obstacles": 0,
                "steps": steps,
                "robot_steps_per_s": n * steps / dt,
            }
        )
        _print_row("reference", n, 1, 0, n * steps / dt)
    out["envs"] = env_rows(quick, repeats)
    eng = {
        (e["robots"], e["obstacles"], e["replicas"]): e["robot_steps_per_s"]
        for e in out["engine"]
        if e["threads"] == 1 and e.get("law", "neighbor-following") == "neighbor-following"
    }
    for ref in out["reference"]:
        key = (ref["robots"], 0, 1)
        if key in eng:
            ratio = eng[key] / ref["robot_steps_per_s"]
            ref["engine_speedup"] = ratio
            print(f"  engine / reference at N={ref['robots']}: {ratio:,.0f}x")
    return out


def env_rows(quick: bool = False, repeats: int = 3) -> list[dict]:
    """Agent-steps per second of the learning environments (``robosquad.envs``; an
    agent-step is one follower's observation, action and reward): one world of N = 1000
    robots, and 256 replicas of the grid of 6 (residual mode, zero actions: the policy's
    own cost is not measured). Needs the extra ``rl``; no rows without it."""
    try:
        from .envs import Task
    except ImportError:  # pragma: no cover - the extra is missing
        return []
    rows = []
    for name, sc, r in (("lattice N=1000", lattice_team(1000), 1),
                        ("grid of 6 x 256", grid6(), 256)):
        task = Task(sc, r, residual=True, max_steps=10**9)
        task.reset(list(range(r)))
        zero = np.zeros((r, len(task.agents), 2))
        task.step(zero)  # warm-up
        steps = 5 if quick else 50
        best = best_cpu = math.inf
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            for _ in range(steps):
                task.step(zero)
            best = min(best, (time.perf_counter() - t0) / steps)
            best_cpu = min(best_cpu, (time.process_time() - c0) / steps)
        agents = r * len(task.agents)
        rows.append({"case": name, "robots": len(task.context.robot_ids), "replicas": r,
                     "agents": agents, "step_s": best, "agent_steps_per_s": agents / best,
                     "step_cpu_s": best_cpu, "agent_steps_per_cpu_s": agents / best_cpu})
        print(f"env        {name:<16} {agents:>5} agents  {agents / best:>14,.0f} agent-steps/s"
              f"  {best * 1e3:>8.2f} ms/step (CPU: {agents / best_cpu:,.0f} agent-steps/s, "
              f"{best_cpu * 1e3:.2f} ms/step)", flush=True)
    return rows


def _machine() -> dict:
    import numba

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "numba_threads": numba.config.NUMBA_NUM_THREADS,
        "cpus": os.cpu_count(),
        "platform": platform.platform(),
    }


def _print_row(
    kind: str, n: int, r: int, k: int, rate: float, threads: int = 1, tick: float | None = None
) -> None:
    extra = f"  {tick * 1e6:>12,.1f} us/tick" if tick is not None else ""
    print(f"{kind:<10} N={n:>7} R={r:>5} K={k:>3} T={threads}  {rate:>14,.0f} robot-steps/s"
          f"{extra}", flush=True)



# --------------------------------------------------------------------------- the planner
def triangle_field(n: int, seed: int = 0) -> dict:
    """One goal leader crossing a square field of ``n`` random triangles (circumradius
    0.2-0.5 m, about one per 9 m^2), from one corner to the opposite one."""
    rng = np.random.default_rng(seed)
    side = 3.0 * math.sqrt(n)
    centres = rng.uniform(2.0, side - 2.0, (n, 2))
    turn = rng.uniform(0.0, 2.0 * math.pi, (n, 1)) + np.array([0.0, 2.1, 4.2])
    radius = rng.uniform(0.2, 0.5, (n, 1))
    xs = centres[:, :1] + radius * np.cos(turn)
    ys = centres[:, 1:] + radius * np.sin(turn)
    obstacles = [{"polygon": np.round(np.stack([x, y], axis=1), 3).tolist()}
                 for x, y in zip(xs, ys, strict=True)]
    return {"schema_version": 1, "name": f"triangles_{n}",
            "robots": [{"id": 0, "pose": [0.5, 0.5, 45.0],
                        "path": {"goal": {"to": [side - 0.5, side - 0.5], "speed": 0.3}}}],
            "world": {"obstacles": obstacles}}


_PLANNER_CHILD = """
import json, resource, sys, time
from robosquad.bench import triangle_field
from robosquad.scenario import load_scenario
from robosquad.scenario.navigation import first_plan, goal_setups
data = triangle_field(int(sys.argv[1]))
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
t0 = time.perf_counter()
sc = load_scenario(data)      # validates, and plans once (the loader's check)
t1 = time.perf_counter()
setup = goal_setups(sc)[0]
p = first_plan(setup, sc.robots[0].pose, 0)
t2 = time.perf_counter()
print(json.dumps({"validate_s": t1 - t0, "plan_s": t2 - t1, "waypoints": len(p.points),
                  "length_m": p.length, "base_rss_bytes": base,
                  "peak_rss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}))
"""


def planner(sizes: tuple[int, ...] = (1000, 10000)) -> list[dict]:
    """Planning among ``n`` triangles (:func:`triangle_field`), each in a fresh
    interpreter: the time ``load_scenario`` takes (it plans once), the time of one more
    plan, and the process's peak memory (and what it held before loading)."""
    import json
    import subprocess

    rows = []
    for n in sizes:
        p = subprocess.run([sys.executable, "-c", _PLANNER_CHILD, str(n)],
                           capture_output=True, text=True, check=True)
        row = {"polygons": n, **json.loads(p.stdout.strip().splitlines()[-1])}
        print(f"planner    polygons={n:>6}  validate {row['validate_s']:7.2f} s  plan "
              f"{row['plan_s']:7.2f} s  peak {row['peak_rss_bytes'] / 2**20:7.0f} MiB "
              f"(before loading {row['base_rss_bytes'] / 2**20:.0f} MiB)", flush=True)
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="robosquad bench", description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="smaller sizes, fewer steps")
    p.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    p.add_argument(
        "--repeats", type=int, default=3, help="timed blocks per engine case; the best counts"
    )
    p.add_argument(
        "--no-large", action="store_true", help="skip N = 100,000 and 1,000,000 robots"
    )
    p.add_argument("--planner", action="store_true",
                   help="only the goal planner among 1,000 and 10,000 triangles")
    p.add_argument("--batch", action="store_true",
                   help="only the batch row (simulate_batch of the grid of 6, metrics included)")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    if args.batch:
        out: dict = {"machine": _machine()}
        batch_row(out, 100 if args.quick else 1000, 20 if args.quick else 200,
                  1 if args.quick else max(1, args.repeats))
        out["seconds"] = time.perf_counter() - t0
        if args.json:
            atomic_write_json(Path(args.json), out)
        return 0
    if args.planner:
        rows = planner((1000,) if args.quick else (1000, 10000))
        if args.json:
            atomic_write_json(Path(args.json), {"planner": rows, "machine": _machine()})
        return 0
    out = run(
        quick=args.quick, repeats=1 if args.quick else max(1, args.repeats),
        large=not args.no_large,
    )
    out["seconds"] = time.perf_counter() - t0
    print(f"total {out['seconds']:.1f} s")
    if args.json:
        atomic_write_json(Path(args.json), out)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
