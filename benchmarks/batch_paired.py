"""The batch row's parts, two source trees in turn (docs/benchmarks.md).

    python benchmarks/batch_paired.py BEFORE_SRC AFTER_SRC [--rounds 3] [--calls 3]

Each ``*_SRC`` is a ``src`` folder holding a ``robosquad`` package (``git archive REV src |
tar -x -C DIR`` gives one of any commit). Each round runs, in a fresh interpreter per tree
and the trees alternating (both see the same load on a shared machine), ``--calls`` calls
of ``simulate_batch`` of the bench's 6-robot grid (1000 seeds, 200 steps, one thread,
metrics included) after a small one that loads the compiled code, each call cut at its
own ticks by its ``progress`` callback, as the bench's ``batch_row`` does (the same code
here for both trees, whatever their bench): up to the end of the first tick, the other
ticks, and what follows the last tick (the metrics and the results); CPU and system
seconds and minor page faults of each part, and the time Python's collector ran. The
first call of the process is printed apart (the first touches of its memory); of the
others, the one with the least CPU time, their median and the collector's time in all.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

_CALLS = """
import gc, json, resource, sys, time
from robosquad.api import simulate_batch
from robosquad.bench import grid6
from robosquad.scenario import load_scenario

def usage():
    u = resource.getrusage(resource.RUSAGE_SELF)
    return time.perf_counter(), u.ru_utime + u.ru_stime, u.ru_stime, u.ru_minflt

pause = [0.0, 0.0]
def collector(phase, info):
    if phase == "start":
        pause[1] = time.perf_counter()
    else:
        pause[0] += time.perf_counter() - pause[1]
gc.callbacks.append(collector)
sc = load_scenario(grid6())
seeds = list(range(1000))
simulate_batch(sc, seeds[:2], steps=2)
calls = []
for _ in range(int(sys.argv[1])):
    marks = []
    def progress(k, n):
        if k == 1 or k == n:
            marks.append(usage())
    pause[0] = 0.0
    a = usage()
    simulate_batch(sc, seeds, steps=200, progress=progress)
    b = usage()
    row = {"gc_s": pause[0]}
    for name, x, y in (("call", a, b), ("setup", a, marks[0]), ("ticks", marks[0], marks[-1]),
                       ("results", marks[-1], b)):
        row.update({name + "_s": y[0] - x[0], name + "_cpu_s": y[1] - x[1],
                    name + "_sys_s": y[2] - x[2], name + "_faults": y[3] - x[3]})
    calls.append(row)
print(json.dumps(calls))
"""


def _run(src: str, calls: int) -> list[dict]:
    env = dict(os.environ, PYTHONPATH=src, NUMBA_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-c", _CALLS, str(calls)], capture_output=True,
                       text=True, env=env, check=True)
    out: list[dict] = json.loads(p.stdout.strip().splitlines()[-1])
    return out


def _load() -> str:
    with open("/proc/loadavg", encoding="ascii") as f:
        return " ".join(f.read().split()[:3])


def _line(r: dict) -> str:
    return (f"call {r['call_cpu_s']:.3f} s CPU ({r['call_s']:.3f} wall, "
            f"{6 * 1000 * 200 / r['call_cpu_s'] / 1e6:.2f}e6 per CPU s), ticks "
            f"{r['ticks_cpu_s']:.3f}, results {r['results_cpu_s']:.3f} "
            f"({r['results_cpu_s'] / r['call_cpu_s']:.0%}; {r['results_faults']} faults, "
            f"{r['results_sys_s']:.3f} sys), collector {r['gc_s'] * 1e3:.0f} ms, "
            f"call faults {r['call_faults']}, sys {r['call_sys_s']:.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--calls", type=int, default=3, help="calls per process after the first")
    args = ap.parse_args()
    trees = {"before": args.before, "after": args.after}
    for src in trees.values():  # fill each tree's JIT cache: no round pays a compile
        _run(src, 1)
    rows: dict[str, list[list[dict]]] = {t: [] for t in trees}
    for k in range(args.rounds):
        for t, src in trees.items():
            load = _load()
            calls = _run(src, args.calls + 1)
            rows[t].append(calls)
            later = calls[1:]
            best = min(later, key=lambda c: c["call_cpu_s"])
            cpu = sorted(c["call_cpu_s"] for c in later)
            print(f"round {k + 1} {t:>6} (load {load})\n  first: {_line(calls[0])}\n"
                  f"  best:  {_line(best)}\n  the {len(later)} later calls: median "
                  f"{cpu[len(cpu) // 2]:.3f} s CPU, collector {sum(c['gc_s'] for c in later):.3f}"
                  f" s in all", flush=True)
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
