"""Hashes of goal-directed trajectories, batch and lone, to check that a change to the
navigation between ticks gives the same bits (docs/benchmarks.md, "Exploring batches").

    PYTHONPATH=TREE/src python benchmarks/goal_hashes.py [EXAMPLES_DIR] > TREE.txt

Run once per tree (before and after a change) and compare the outputs. For every
``examples/goal_*.yaml``, as shipped and with ``actuator.motion_error: 0.05`` (so that the
seeds' replicas differ), one JSON line per seed: a SHA-256 (first 16 hex digits) of that
replica's x, y, theta and v after every tick of the whole run, in a batch of seeds 0-3
and alone, and whether the two agree.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import yaml

from robosquad import controllers  # noqa: F401 (registers the built-in laws)
from robosquad.engine import Engine
from robosquad.scenario import load_scenario

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SEEDS = [0, 1, 2, 3]


def digests(scenario: dict, seeds: list[int]) -> list[str]:
    eng = Engine(load_scenario(scenario), seeds=seeds)
    hs = [hashlib.sha256() for _ in seeds]
    for _ in range(int(scenario["simulation"]["steps"])):
        eng.step()
        s = eng.state
        for r, h in enumerate(hs):
            for a in (s.x, s.y, s.theta, s.v):
                h.update(np.ascontiguousarray(a[r]).tobytes())
    return [h.hexdigest()[:16] for h in hs]


def main() -> None:
    root = Path(sys.argv[1]) if len(sys.argv) > 1 else EXAMPLES
    for path in sorted(root.glob("goal_*.yaml")):
        base = yaml.safe_load(path.read_text())
        for noisy in (False, True):
            d = dict(base)
            if noisy:
                d["actuator"] = {"motion_error": 0.05}
            batch = digests(d, SEEDS)
            for seed, hb in zip(SEEDS, batch, strict=True):
                (hl,) = digests(d, [seed])
                print(json.dumps({"case": path.stem, "noisy": noisy, "seed": seed,
                                  "batch": hb, "lone": hl, "same": hb == hl}), flush=True)


if __name__ == "__main__":
    main()
