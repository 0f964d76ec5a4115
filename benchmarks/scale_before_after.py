"""Before/after figures of the scale work (docs/benchmarks.md), two source trees side by side.

    python benchmarks/scale_before_after.py BEFORE_SRC AFTER_SRC [--blocks 3] [--sizes 50000]

Each ``*_SRC`` is a ``src`` folder holding a ``robosquad`` package (``git archive REV src |
tar -x -C DIR`` gives one of any commit). Every figure is taken in a fresh interpreter per
tree, the two trees alternating, so both see the same load on a shared machine; a case's
figure is the best of ``--blocks`` alternations. Cases:

* ``batch``: ``simulate_batch`` of the 6-robot grid of ``robosquad.bench`` (two leaders per
  follower, noise on), 1000 seeds, 200 steps, one thread, metrics included; and its ticks
  alone (an ``Engine`` run of the same replicas);
* ``build N``: N robots from the grid template with the two-leader follow template
  (``robosquad.bench.grid_team`` of the after tree, passed to both as data):
  ``expand_scenario``, the ``Scenario`` validation, ``Engine()`` (kernels from the JIT
  cache), in CPU seconds of the process (on a shared machine its wall time mostly
  measures the others), and the peak memory of the process.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

_BATCH = """
import json, sys, time
from robosquad.api import simulate_batch
from robosquad.bench import grid6
from robosquad.engine import Engine
from robosquad.scenario import load_scenario
sc = load_scenario(grid6())
seeds = list(range(1000))
simulate_batch(sc, seeds[:2], steps=2)
c = time.process_time
t0, u0 = time.perf_counter(), c(); simulate_batch(sc, seeds, steps=200)
t1, u1 = time.perf_counter(), c()
eng = Engine(sc, seeds=seeds)
t2, u2 = time.perf_counter(), c(); eng.run(200); t3, u3 = time.perf_counter(), c()
print(json.dumps({"call_s": t1 - t0, "ticks_s": t3 - t2, "call_cpu_s": u1 - u0,
                  "ticks_cpu_s": u3 - u2}))
"""

_BUILD = """
import json, resource, sys, time
data = json.loads(sys.stdin.read())
from robosquad.engine import Engine
from robosquad.scenario.expand import expand_scenario
from robosquad.scenario.model import Scenario
t1 = time.process_time()
plain = expand_scenario(data)
t2 = time.process_time()
sc = Scenario.model_validate(plain)
del plain
t3 = time.process_time()
Engine(sc)
t4 = time.process_time()
print(json.dumps({"expand_s": t2 - t1, "validate_s": t3 - t2, "engine_s": t4 - t3,
                  "peak_gib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20}))
"""


def _run(src: str, code: str, stdin: str = "") -> dict:
    env = dict(os.environ, PYTHONPATH=src)
    p = subprocess.run([sys.executable, "-c", code], input=stdin, capture_output=True,
                       text=True, env=env, check=True)
    out: dict = json.loads(p.stdout.strip().splitlines()[-1])
    return out


def _best(rows: list[dict]) -> dict:
    return {k: min(r[k] for r in rows) for k in rows[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--blocks", type=int, default=3)
    ap.add_argument("--sizes", type=int, nargs="*", default=[50_000])
    ap.add_argument("--no-batch", action="store_true")
    args = ap.parse_args()
    trees = {"before": args.before, "after": args.after}
    sys.path.insert(0, args.after)
    from robosquad.bench import grid_team

    results: dict = {}
    for src in trees.values():  # fill each tree's JIT cache: no block pays a compile
        _run(src, _BATCH.replace("range(1000)", "range(4)").replace("steps=200", "steps=3")
             .replace("run(200)", "run(3)"))
    if not args.no_batch:
        rows: dict[str, list[dict]] = {t: [] for t in trees}
        for _ in range(args.blocks):
            for t, src in trees.items():
                rows[t].append(_run(src, _BATCH))
        for t in trees:
            b = _best(rows[t])
            b["robot_steps_per_s"] = 6 * 1000 * 200 / b["call_s"]
            b["not_ticks_share"] = 1 - b["ticks_s"] / b["call_s"]
            b["not_ticks_cpu_share"] = 1 - b["ticks_cpu_s"] / b["call_cpu_s"]
            results[f"batch {t}"] = b
            print(f"batch {t:>6}: call {b['call_s']:.2f} s ({b['robot_steps_per_s']:,.0f} "
                  f"robot-steps/s), ticks {b['ticks_s']:.2f} s, the rest "
                  f"{b['not_ticks_share']:.0%} (CPU: call {b['call_cpu_s']:.2f} s, ticks "
                  f"{b['ticks_cpu_s']:.2f} s, the rest {b['not_ticks_cpu_share']:.0%})",
                  flush=True)
    for n in args.sizes:
        data = json.dumps(grid_team(n))
        rows = {t: [] for t in trees}
        for _ in range(1 if n > 20_000 else args.blocks):
            for t, src in trees.items():
                rows[t].append(_run(src, _BUILD, data))
        for t in trees:
            b = _best(rows[t])
            results[f"build {n} {t}"] = b
            print(f"build N={n} {t:>6} (CPU s): expand {b['expand_s']:.1f}, validate "
                  f"{b['validate_s']:.1f}, Engine() {b['engine_s']:.1f}, peak "
                  f"{b['peak_gib']:.2f} GiB", flush=True)
    print(json.dumps(results))


if __name__ == "__main__":
    main()
