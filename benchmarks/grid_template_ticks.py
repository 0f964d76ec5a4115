"""CPU cost of a grid-template tick at N = 10,000, 100,000 and 1,000,000 (docs/benchmarks.md).

    python benchmarks/grid_template_ticks.py [--sizes 10000 100000 1000000]

Each size: ``robosquad.bench.grid_team(N)`` loaded and built (one thread), one warm-up
tick, then the best of 3 blocks of ticks (200,000 robot-steps each, at least one tick:
20, 2 and 1 ticks), in CPU seconds of the process (``time.process_time``: on a shared
machine the wall clock mostly measures the other processes). Prints one JSON line per
size: the build's CPU seconds, one tick's, and the cost per robot-step.
"""

from __future__ import annotations

import argparse
import json
import time

from robosquad.bench import grid_team
from robosquad.engine import Engine
from robosquad.scenario import load_scenario


def measure(n: int, blocks: int = 3) -> dict:
    clock = time.process_time
    ticks = max(1, 200_000 // n)
    c0 = clock()
    eng = Engine(load_scenario(grid_team(n)), threads=1)
    build = clock() - c0
    eng.step()  # warm-up: the kernels loaded, the first cell grids
    best = float("inf")
    for _ in range(blocks):
        t = clock()
        for _ in range(ticks):
            eng.step()
        best = min(best, (clock() - t) / ticks)
    return {"robots": n, "build_cpu_s": build, "tick_cpu_s": best,
            "us_per_robot_step": best / n * 1e6}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    for n in ap.parse_args().sizes:
        print(json.dumps(measure(n)), flush=True)


if __name__ == "__main__":
    main()
