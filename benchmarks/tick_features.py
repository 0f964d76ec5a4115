"""Where the per-core tick goes: N robots of the bench lattice with one feature switched off
at a time, all in one process, the variants alternating (docs/benchmarks.md).

    python benchmarks/tick_features.py [--robots 10000] [--rounds 3] [--steps 10]

Variants of ``robosquad.bench.lattice_team``: ``full`` (the bench case), ``no noise``
(every variance, the orientation and motion errors 0), ``no robots as obstacles``,
``no occlusion``, ``no radio`` (communication off), ``bare`` (all of these off). Each
figure: the best over ``--rounds`` of a block of ``--steps`` ticks, in robot-steps per
second of the process's CPU time, one thread, after one warm-up tick per variant.
"""

from __future__ import annotations

import argparse
import copy
import math
import time

from robosquad import controllers  # noqa: F401 (registers the built-in laws)
from robosquad.bench import lattice_team
from robosquad.engine import Engine
from robosquad.scenario import load_scenario


def _variants(n: int) -> dict[str, dict]:
    full = lattice_team(n)

    def off(*what: str) -> dict:
        sc = copy.deepcopy(full)
        if "noise" in what:
            for s in ("robot", "obstacle"):
                sc["sensing"][s].update(distance_variance=0.0, angle_variance=0.0)
            sc["communication"]["orientation_error"] = 0.0
            sc["actuator"]["motion_error"] = 0.0
        if "robots" in what:
            sc["sensing"]["obstacle"]["detect_robots"] = False
        if "occlusion" in what:
            sc["sensing"]["robot"]["occlusion"] = False
        if "radio" in what:
            sc["communication"]["enabled"] = False
        return sc

    return {"full": full, "no noise": off("noise"), "no robots as obstacles": off("robots"),
            "no occlusion": off("occlusion"), "no radio": off("radio"),
            "bare": off("noise", "robots", "occlusion", "radio")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=10_000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=10)
    args = ap.parse_args(argv)
    engines = {}
    for name, sc in _variants(args.robots).items():
        engines[name] = Engine(load_scenario(sc), seeds=[0])
        engines[name].step()
    best = dict.fromkeys(engines, math.inf)
    for _ in range(args.rounds):
        for name, eng in engines.items():
            c0 = time.process_time()
            for _ in range(args.steps):
                eng.step()
            best[name] = min(best[name], time.process_time() - c0)
    full = best["full"]
    for name, t in best.items():
        us = t / (args.steps * args.robots) * 1e6
        print(f"{name:24s} {args.robots * args.steps / t:12,.0f} robot-steps per CPU second"
              f"  {us:.3f} us per robot-step ({us - full / (args.steps * args.robots) * 1e6:+.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
