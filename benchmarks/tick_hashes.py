"""Hashes of trajectories, to check that an engine change gives the same bits (docs/benchmarks.md).

    PYTHONPATH=TREE/src python benchmarks/tick_hashes.py > TREE.txt

Run once per tree (before and after a change) and compare the outputs. One JSON line per
case: a SHA-256 (first 16 hex digits) of x, y, theta, v, the odometry, the left wheel and the
contact keys after every tick. The cases: the bench's N = 10,000 lattice with full sensing
(5 ticks, 1 and 2 threads) and the grid template of the same size (5 ticks); the 600-robot
lattice with 8 hexagons (30 ticks); lattices drawn 0.45 m (400 robots, 3 hexagons, seeds 0
and 3), 0.33 m (1000 robots, 5 hexagons, seeds 0 and 1) and 0.2 m apart (2000 robots, seed
7), where avoidance acts, robots touch and the neighbour scratch grows (1 and 2 threads);
four shipped examples with polygons or a crowd (120 ticks, seeds 0 and 1).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from robosquad import controllers  # noqa: F401 (registers the built-in laws)
from robosquad.bench import grid_team, lattice_team
from robosquad.engine import Engine
from robosquad.scenario import load_scenario

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def scaled(n: int, obstacles: int, f: float, seed: int = 0) -> dict:
    """``lattice_team(n, obstacles)`` with its poses and follow distances times ``f``."""
    d = lattice_team(n, obstacles, seed)
    for rb in d["robots"]:
        if "pose" in rb:
            rb["pose"] = [rb["pose"][0] * f, rb["pose"][1] * f, rb["pose"][2]]
        for fl in rb.get("follow", []):
            fl["distance"] *= f
    return d


def digest(scenario: object, seeds: list[int], ticks: int, threads: int) -> str:
    eng = Engine(load_scenario(scenario), seeds=seeds, threads=threads)  # type: ignore[arg-type]
    h = hashlib.sha256()
    for _ in range(ticks):
        eng.step()
        s = eng.state
        for a in (s.x, s.y, s.theta, s.v, s.odometry, s.wheel_left, s.contacts_rr,
                  s.contacts_ro):
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def main() -> None:
    cases = [
        ("lattice10k", lambda: lattice_team(10000), [0], 5, (1, 2)),
        ("grid10k", lambda: grid_team(10000), [0], 5, (1,)),
        ("lattice600_8hex", lambda: lattice_team(600, 8), [0], 30, (1, 2)),
        ("dense400_045_3hex", lambda: scaled(400, 3, 0.45), [0, 3], 40, (1, 2)),
        ("dense1000_033_5hex", lambda: scaled(1000, 5, 0.33), [0, 1], 30, (1, 2)),
        ("dense2000_02", lambda: scaled(2000, 0, 0.2), [7], 20, (1, 2)),
    ]
    for name, make, seeds, ticks, threads in cases:
        for t in threads:
            print(json.dumps({"case": name, "threads": t,
                              "hash": digest(make(), seeds, ticks, t)}), flush=True)
    for ex in ("fig18_row_right_turn_obstacles", "fig29_grid6_obstacles_two_leader",
               "goal_wedge7_door", "swarm_500"):
        print(json.dumps({"case": ex, "threads": 1,
                          "hash": digest(EXAMPLES / f"{ex}.yaml", [0, 1], 120, 1)}), flush=True)


if __name__ == "__main__":
    main()
