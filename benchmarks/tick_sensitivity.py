"""How far a fuzz case of the reference check carries a last-bit difference (docs/benchmarks.md,
"The libm route tried in the tick").

    python benchmarks/tick_sensitivity.py [--case 61] [--tick 25] [--robot 2] [--nudge 1e-15]

Runs case ``--case`` of ``tests/test_reference_fuzz.py`` through the engine and the scalar
reference side by side, as the test does, but moves the heading of robot ``--robot`` of the
reference by ``--nudge`` radians once, after tick ``--tick``, and prints the largest
difference of the poses and of the speeds (v, omega) at every fifth tick and the last ones,
without asserting anything. With this tree's engine (bit-equal to the reference on the case)
the printed differences are those the nudge alone grows to: a case that carries 1e-15 past
the test's 1e-9 cannot hold that tolerance against any change of the last bits on one side
only. Run it from the repository root with ``src`` on ``PYTHONPATH``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", type=int, default=61)
    ap.add_argument("--tick", type=int, default=25)
    ap.add_argument("--robot", type=int, default=2)
    ap.add_argument("--nudge", type=float, default=1e-15)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from tests import test_reference_fuzz as fuzz

    def record(where, eng, info, r, sim, ri):
        if r:
            return
        t = int(where.rsplit("tick ", 1)[1])
        if t == args.tick:
            sim.robots[args.robot].theta += args.nudge
        s = eng.state
        xy = np.abs(s.pose[r, :, :2] - np.array([(q.x, q.y) for q in sim.robots])).max()
        vel = np.abs(np.stack([s.v[r], s.omega[r]], -1)
                     - np.array([(q.v, q.omega) for q in sim.robots])).max()
        if t % 5 == 0 or t >= args.tick and t % 5 == args.tick % 5 or t >= 55:
            print(f"tick {t:3d}: poses {xy:.1e}, speeds {vel:.1e}", flush=True)

    fuzz.compare_tick = record  # the test's comparison, replaced by a printout
    fuzz.run_case(args.case)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
