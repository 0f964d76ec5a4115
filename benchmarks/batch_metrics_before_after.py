"""Before/after figures of the batch metrics (docs/benchmarks.md), two source trees.

    python benchmarks/batch_metrics_before_after.py BEFORE_SRC AFTER_SRC [--rounds 3]

Each ``*_SRC`` is a ``src`` folder holding a ``robosquad`` package (``git archive REV src |
tar -x -C DIR`` gives one of any commit). Each round runs, in a fresh interpreter per tree
and the trees alternating (so both see the same load on a shared machine), the bench's
``batch_row`` (``simulate_batch`` of the 6-robot grid, 1000 seeds, 200 steps, one thread,
metrics included, against an ``Engine`` run of the same replicas, best of 3 each) and then
the results and metrics alone (``simulate_batch``'s last stage on one recorded batch, best
of 3). Every round's figures are printed, CPU seconds of the process beside wall seconds.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

_ROW = """
import json, time
from robosquad import api
from robosquad.bench import batch_row, grid6
from robosquad.engine import Engine
from robosquad.scenario import load_scenario
row = batch_row({}, 1000, 200, 3)
sc = load_scenario(grid6())
seeds = list(range(1000))
eng = Engine(sc, seeds=seeds)
rec = eng.run(200)
best = float("inf")
for _ in range(3):
    c0 = time.process_time()
    api.results_of(eng, rec, [sc] * 1000)
    best = min(best, time.process_time() - c0)
row["results_only_cpu_s"] = best
print(json.dumps(row))
"""

_WARM = """
from robosquad.api import simulate_batch
from robosquad.bench import grid6
simulate_batch(grid6(), [0, 1], steps=3)
"""


def _run(src: str, code: str) -> dict | None:
    env = dict(os.environ, PYTHONPATH=src)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       check=True)
    lines = p.stdout.strip().splitlines()
    out: dict | None = json.loads(lines[-1]) if lines and lines[-1].startswith("{") else None
    return out


def _load() -> str:
    with open("/proc/loadavg", encoding="ascii") as f:
        return " ".join(f.read().split()[:3])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    trees = {"before": args.before, "after": args.after}
    for src in trees.values():  # fill each tree's JIT cache: no round pays a compile
        _run(src, _WARM)
    rows: dict[str, list[dict]] = {t: [] for t in trees}
    for k in range(args.rounds):
        for t, src in trees.items():
            load = _load()
            r = _run(src, _ROW)
            assert r is not None
            r["load"] = load
            rows[t].append(r)
            print(f"round {k + 1} {t:>6} (load {load}): call {r['call_cpu_s']:.2f} s CPU "
                  f"({r['call_s']:.2f} s wall), ticks {r['ticks_cpu_s']:.2f} s CPU, the rest "
                  f"{r['metrics_share_cpu']:.0%}; results and metrics alone "
                  f"{r['results_only_cpu_s']:.2f} s CPU; "
                  f"{6 * 1000 * 200 / r['call_cpu_s']:,.0f} robot-steps per CPU second",
                  flush=True)
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
