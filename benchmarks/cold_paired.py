"""First runs of source trees in turn, each on an empty JIT cache, then once more warm
(docs/benchmarks.md, "The first compile in two processes").

    python benchmarks/cold_paired.py BEFORE AFTER [AFTER@ROBOSQUAD_COMPILE_BESIDE=1]
        [--rounds 2] [--cases bench,demo]

A TREE is a folder holding ``src/`` (``git archive REV src | tar -x -C TREE``); TREE@VAR=VALUE
runs it with that environment variable set. Cases: ``bench`` is the bench's cold start
(``robosquad.bench._CHILD``: 10 robots from the grid template, imports to the second
tick), ``demo`` is ``robosquad run fig10_column_prediction`` (what ``robosquad demo``
runs). Each run is a fresh process with ``NUMBA_CACHE_DIR`` at a new empty folder; the
order of the trees is reversed every round. CPU is user + system of the process and of
every process it waited for (the compile child included); the load average is read
before and after each line. The demo's line ends with its trajectory's sha256.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_RUN = ("import sys; from robosquad.cli import main; sys.argv[0] = 'robosquad'; "
        "sys.exit(main())")


def _load() -> str:
    return Path("/proc/loadavg").read_text().split()[0] if Path("/proc/loadavg").exists() else "?"


def _once(tree: str, env_extra: dict[str, str], case: str, cache: str) -> tuple[float, float, str]:
    env = dict(os.environ, PYTHONPATH=str(Path(tree) / "src"), NUMBA_CACHE_DIR=cache,
               **env_extra)
    out = Path(tempfile.mkdtemp(prefix="cold-out-")) / "o"
    if case == "bench":
        child = subprocess.run(
            [sys.executable, "-c", "import robosquad.bench as b; print(b._CHILD)"],
            env=env, capture_output=True, text=True, check=True).stdout
        cmd = [sys.executable, "-c", child, "10", "1"]
    else:
        cmd = [sys.executable, "-c", _RUN, "run", "fig10_column_prediction", "--out", str(out)]
    r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tree)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode:
        raise SystemExit(f"{tree} {case}: exit {p.returncode}\n{p.stderr[-2000:]}")
    cpu = r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime
    if case == "bench":
        note = f"first tick {json.loads(p.stdout.strip().splitlines()[-1])['first_tick_s']:.1f} s"
    else:
        digest = hashlib.sha256((out / "trajectory.csv").read_bytes()).hexdigest()
        note = "trajectory " + digest[:12]
    return wall, cpu, note


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs="+")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--cases", default="bench,demo")
    args = ap.parse_args(argv)
    for rnd in range(args.rounds):
        for case in args.cases.split(","):
            for spec in args.trees if rnd % 2 == 0 else args.trees[::-1]:
                tree, _, kv = spec.partition("@")
                extra = dict([kv.split("=", 1)]) if kv else {}
                cache = tempfile.mkdtemp(prefix="cold-cache-")
                l0 = _load()
                w, c, note = _once(tree, extra, case, cache)
                w2, c2, _ = _once(tree, extra, case, cache)
                print(f"round {rnd} {case:5s} {spec:40s} cold {w:5.1f} s wall {c:5.1f} s CPU | "
                      f"warm {w2:4.2f} s wall {c2:4.2f} s CPU | load {l0}->{_load()} {note}",
                      flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
