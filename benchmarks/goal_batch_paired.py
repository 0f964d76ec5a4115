"""CPU per replica-tick of a goal-directed batch, two source trees in turn
(docs/benchmarks.md, "Exploring batches").

    python benchmarks/goal_batch_paired.py BEFORE/src AFTER/src [MORE/src ...] [--replicas 100]
        [--skip 0] [--ticks 50] [--rounds 3] [--examples goal_grid6_field,goal_grid6_explore]
        [--motion-error E]

For each example and tree, a fresh process builds ``Engine(sc, seeds=range(R))``, runs
3 warming ticks recorded and 1 + ``--skip`` unrecorded (``--skip``: a later part of the
run, the plans replanned, the tables grown), then times ``--ticks`` ticks of
``run(ticks, record=False)`` by process CPU time (the ticks and the navigation between
them; the first run of either kind in a process loads its compiled code, which timed
made one tree look 1.8 times slower than another of the same code); the
trees alternate, ``--rounds`` times, and the best of each is printed (us per tick and per
replica-tick) with the machine's load. ``--motion-error`` sets ``actuator.motion_error``
(the examples have no noise: without it every replica of a batch is the same run).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

CHILD = r"""
import json, sys, time
import yaml
from robosquad import controllers  # noqa: F401
from robosquad.engine import Engine
from robosquad.scenario import load_scenario
path, R, skip, ticks = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
doc = yaml.safe_load(open(path))
if float(sys.argv[5]) > 0:
    doc["actuator"] = {"motion_error": float(sys.argv[5])}
eng = Engine(load_scenario(doc), seeds=list(range(R)))
eng.run(3)  # the recorded run's code and arrays touched once
eng.run(1 + skip, record=False)  # and the unrecorded run's (its kernel loaded)
t = time.process_time()
eng.run(ticks, record=False)
print(json.dumps({"s": (time.process_time() - t) / ticks}))
"""


def once(src: str, path: Path, replicas: int, skip: int, ticks: int, noise: float) -> float:
    env = dict(os.environ, PYTHONPATH=src)
    # the child as a script file, not ``python -c``: run by ``-c``, an archived tree in
    # /tmp measured 1.3-1.8 times slower than the worktree of the same code (as a
    # script, the two alike); the cause was not found
    with tempfile.TemporaryDirectory() as d:
        script = Path(d) / "child.py"
        script.write_text(CHILD)
        out = subprocess.run([sys.executable, str(script), str(path), str(replicas),
                              str(skip), str(ticks), str(noise)], env=env,
                             capture_output=True, text=True, check=True)
    return float(json.loads(out.stdout.strip().splitlines()[-1])["s"])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("trees", nargs="+")
    ap.add_argument("--replicas", type=int, default=100)
    ap.add_argument("--skip", type=int, default=0)
    ap.add_argument("--ticks", type=int, default=50)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--examples", default="goal_grid6_field,goal_grid6_explore")
    ap.add_argument("--motion-error", type=float, default=0.0)
    a = ap.parse_args()
    for name in a.examples.split(","):
        best = {t: float("inf") for t in a.trees}
        for _ in range(a.rounds):
            for t in a.trees:
                best[t] = min(best[t], once(t, EXAMPLES / f"{name}.yaml", a.replicas, a.skip,
                                            a.ticks, a.motion_error))
        print(json.dumps({"example": name, "replicas": a.replicas, "skip": a.skip,
                          "motion_error": a.motion_error,
                          "load": os.getloadavg()[0],
                          **{t: {"us_tick": round(s * 1e6, 1),
                                 "us_replica_tick": round(s * 1e6 / a.replicas, 2)}
                             for t, s in best.items()}}), flush=True)


if __name__ == "__main__":
    main()
