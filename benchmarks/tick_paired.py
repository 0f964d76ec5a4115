"""Before/after figures of the per-core tick in paired blocks: one warm process per tree, the
trees taking turns block by block (docs/benchmarks.md).

    python benchmarks/tick_paired.py BEFORE_SRC AFTER_SRC [--pairs 40] [--robots 10000]
        [--threads 1] [--obstacles 0] [--steps 2] [--compass 0] [--grid]

The case is ``benchmarks/tick_before_after.py``'s (the bench's lattice, full sensing); with
``--grid`` the bench's grid template of the same size instead (``robosquad.bench.grid_team``,
built in array form: the million-robot tick, ``--robots 1000000 --steps 1``). Each
tree runs in its own interpreter, built and warmed up once (``*_SRC`` as there); then the
two run ``--steps`` ticks each in turn, ``--pairs`` times, one waiting while the other
runs, so that neighbouring blocks see nearly the same load on a shared machine. Printed:
each tree's best and median block in robot-steps per second of CPU time and of wall time,
and the median over the pairs of after / before (CPU time), which the machine's load
phases move far less than a figure from separate processes.

With ``--threads`` above 1, also each tree's threads (Linux: ``/proc/self/task/*/schedstat``):
the median over its blocks of the busiest thread's run time less the mean of the others'
(what ran on one thread only: the serial parts, Python's included, and the blocks' imbalance),
its share of all the threads' run time (``s``, the serial share a one-thread tick would have)
and Amdahl's bound on the threads' speed-up from it, 1 / (s + (1 - s) / threads); and the
median time the threads waited for a core (the run queue: the other work on the machine).
These do not depend on how much of the run the machine's other work took.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

_CHILD = """
import glob, json, os, sys, time
def tasks():
    d = {}
    for p in glob.glob("/proc/self/task/*/schedstat"):
        try:
            run, wait, _ = open(p).read().split()
        except (OSError, ValueError):
            continue
        d[p] = (int(run), int(wait))
    return d
data, threads = json.loads(sys.stdin.readline())
from robosquad import controllers  # noqa: F401 (registers the built-in laws)
from robosquad.engine import Engine
from robosquad.scenario import load_scenario
eng = Engine(load_scenario(data), seeds=[0], threads=threads)
eng.step()
eng.step()
print(json.dumps({"n": int(eng.state.x.shape[1])}), flush=True)
for line in sys.stdin:
    steps = int(line)
    a = tasks()
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        eng.step()
    t1, c1 = time.perf_counter(), time.process_time()
    b = tasks()
    run = sorted((b[k][0] - a.get(k, (0, 0))[0] for k in b), reverse=True)
    wait = sum(b[k][1] - a.get(k, (0, 0))[1] for k in b)
    print(json.dumps([t1 - t0, c1 - c0, [r / 1e9 for r in run[:threads]], wait / 1e9]),
          flush=True)
"""


def _start(src: str, data: dict, threads: int) -> tuple[subprocess.Popen, int]:
    env = {**os.environ, "PYTHONPATH": src}
    p = subprocess.Popen([sys.executable, "-c", _CHILD], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, env=env, text=True)
    assert p.stdin is not None and p.stdout is not None
    p.stdin.write(json.dumps([data, threads]) + "\n")
    p.stdin.flush()
    return p, json.loads(p.stdout.readline())["n"]


def _block(p: subprocess.Popen, steps: int) -> tuple[float, float, list[float], float]:
    """One block's wall and CPU seconds, its threads' run seconds (the busiest first) and
    their seconds waiting for a core."""
    assert p.stdin is not None and p.stdout is not None
    p.stdin.write(f"{steps}\n")
    p.stdin.flush()
    wall, cpu, run, wait = json.loads(p.stdout.readline())
    return wall, cpu, run, wait


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--pairs", type=int, default=40)
    ap.add_argument("--robots", type=int, default=10_000)
    ap.add_argument("--obstacles", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--steps", type=int, default=2)
    ap.add_argument("--compass", type=float, default=0.0,
                    help="the compass' variance, rad^2 (the lattice's: 0, a noise-free compass)")
    ap.add_argument("--grid", action="store_true",
                    help="the grid template (robosquad.bench.grid_team) instead of the lattice")
    args = ap.parse_args(argv)
    sys.path.insert(0, args.after)
    from robosquad.bench import grid_team, lattice_team

    if args.grid and args.obstacles:
        ap.error("--grid has no obstacles")
    data = grid_team(args.robots) if args.grid else lattice_team(args.robots, args.obstacles)
    if args.compass:
        data["sensing"]["compass"] = {"variance": args.compass}
    procs = {}
    for name, src in (("before", args.before), ("after", args.after)):
        procs[name], n = _start(src, data, args.threads)
    load0 = os.getloadavg()[0]
    got: dict[str, list[tuple[float, float, list[float], float]]] = {"before": [], "after": []}
    ratios = []
    for k in range(args.pairs):
        order = ("before", "after") if k % 2 == 0 else ("after", "before")
        pair = {name: _block(procs[name], args.steps) for name in order}
        for name in pair:
            got[name].append(pair[name])
        ratios.append(pair["before"][1] / pair["after"][1])
    load1 = os.getloadavg()[0]
    for p in procs.values():
        assert p.stdin is not None
        p.stdin.close()
        p.wait()
    rs = n * args.steps
    for name, blocks in got.items():
        cpu = sorted(rs / b[1] for b in blocks)
        wall = sorted(rs / b[0] for b in blocks)
        print(f"{name:6s}: CPU best {cpu[-1]:,.0f} median {statistics.median(cpu):,.0f}; wall "
              f"best {wall[-1]:,.0f} median {statistics.median(wall):,.0f} robot-steps/s")
        if args.threads > 1 and all(len(b[2]) == args.threads for b in blocks):
            one = [(b[2][0] - sum(b[2][1:]) / (args.threads - 1)) / args.steps for b in blocks]
            share = [(b[2][0] - sum(b[2][1:]) / (args.threads - 1)) / sum(b[2]) for b in blocks]
            s = statistics.median(share)
            q = statistics.quantiles(one, n=4)
            print(f"        threads: one thread alone {statistics.median(one) * 1e3:.3f} ms a tick "
                  f"(quartiles {q[0] * 1e3:.3f}-{q[2] * 1e3:.3f}), serial share s = {s:.3f}, "
                  f"Amdahl's bound {1 / (s + (1 - s) / args.threads):.2f}x; waiting for a core "
                  f"{statistics.median(b[3] for b in blocks) / args.steps * 1e3:.2f} ms a tick")
    print(f"N = {n}, K = {args.obstacles}, {args.threads} thread(s), {args.pairs} pairs of "
          f"{args.steps} ticks, load {load0:.1f}-{load1:.1f}: after / before (CPU) median "
          f"{statistics.median(ratios):.3f}, quartiles "
          f"{statistics.quantiles(ratios, n=4)[0]:.3f}-{statistics.quantiles(ratios, n=4)[2]:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
