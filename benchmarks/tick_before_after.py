"""Before/after figures of the per-core tick (docs/benchmarks.md), two source trees side by side.

    python benchmarks/tick_before_after.py BEFORE_SRC AFTER_SRC [--rounds 3] [--robots 10000]
        [--threads 1 2] [--obstacles 0] [--steps 10] [--blocks 3]

Each ``*_SRC`` is a ``src`` folder holding a ``robosquad`` package (``git archive REV src |
tar -x -C DIR`` gives one of any commit). The case is the bench's lattice
(``robosquad.bench.lattice_team`` of the after tree, passed to both as data): N robots,
two leaders per follower, robot and obstacle sensor noise, communication, robots sensing
each other as obstacles, occlusion on. Each figure is taken in a fresh interpreter per
tree and thread count, the trees alternating, so that both see the same load on a shared
machine: the best of ``--blocks`` (3) blocks of ``--steps`` ticks after one warm-up tick,
in robot-steps per second of wall time and of the process's CPU time. A case's figure is
the best over ``--rounds`` alternations. The first round of a new tree compiles (numba's
cache), so run once before measuring, or use ``--rounds`` of 2 or more.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

_CHILD = """
import json, math, sys, time
data, threads, steps, blocks = json.loads(sys.stdin.read())
from robosquad import controllers  # noqa: F401 (registers the built-in laws)
from robosquad.engine import Engine
from robosquad.scenario import load_scenario
eng = Engine(load_scenario(data), seeds=[0], threads=threads)
eng.step()
n = eng.state.x.shape[1]
wall = cpu = math.inf
for _ in range(blocks):
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(steps):
        eng.step()
    wall = min(wall, time.perf_counter() - t0)
    cpu = min(cpu, time.process_time() - c0)
print(json.dumps({"wall": n * steps / wall, "cpu": n * steps / cpu}))
"""


def _run(src: str, data: dict, threads: int, steps: int, blocks: int = 3) -> dict:
    env = {**os.environ, "PYTHONPATH": src}
    out = subprocess.run([sys.executable, "-c", _CHILD],
                         input=json.dumps([data, threads, steps, blocks]),
                         env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--robots", type=int, default=10_000)
    ap.add_argument("--obstacles", type=int, default=0)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--blocks", type=int, default=3,
                    help="timed blocks per process (the best counts; more and shorter "
                         "blocks find the quiet moments of a loaded machine)")
    args = ap.parse_args(argv)
    sys.path.insert(0, args.after)
    from robosquad.bench import lattice_team

    data = lattice_team(args.robots, args.obstacles)
    best: dict[tuple[str, int], dict] = {}
    for k in range(args.rounds):
        for threads in args.threads:
            for name, src in (("before", args.before), ("after", args.after)):
                got = _run(src, data, threads, args.steps, args.blocks)
                key = (name, threads)
                old = best.get(key, {"wall": 0.0, "cpu": 0.0})
                best[key] = {f: max(old[f], got[f]) for f in ("wall", "cpu")}
                print(f"round {k + 1} {name:6s} threads {threads}: {got['wall']:,.0f} "
                      f"robot-steps/s wall, {got['cpu']:,.0f} per CPU second "
                      f"(load {os.getloadavg()[0]:.1f})", flush=True)
    for threads in args.threads:
        b, a = best[("before", threads)], best[("after", threads)]
        print(f"N = {args.robots}, K = {args.obstacles}, {threads} thread(s): before "
              f"{b['wall']:,.0f} wall / {b['cpu']:,.0f} CPU; after {a['wall']:,.0f} wall / "
              f"{a['cpu']:,.0f} CPU; after / before {a['wall'] / b['wall']:.2f} (wall), "
              f"{a['cpu'] / b['cpu']:.2f} (CPU)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
