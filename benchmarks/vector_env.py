"""Agent-steps per second of robosquad.envs.FormationVectorEnv (docs/envs.md).

    python benchmarks/vector_env.py [--replicas 256] [--steps 200] [--threads 1]

An agent-step is one follower's observation, action and reward: a step of the vector
env over R replicas of the grid of 6 (5 followers each) is 5 R agent-steps. Zero
actions (the policy's own cost is not measured); best of three timed blocks after a
warm-up, like robosquad.bench.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from robosquad.envs import FormationVectorEnv

GRID = Path(__file__).resolve().parents[1] / "examples" / "groupB_grid6_eight.yaml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--replicas", type=int, default=256)
    ap.add_argument("--steps", type=int, default=200, help="env steps per timed block")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    env = FormationVectorEnv(GRID, args.replicas, max_steps=10**9, threads=args.threads)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape)
    for _ in range(10):
        env.step(action)
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(args.steps):
            env.step(action)
        best = min(best, (time.perf_counter() - t0) / args.steps)
    env.close()
    agents = args.replicas * env.agents_per_env
    print(f"{args.replicas} replicas x {env.agents_per_env} agents, {args.threads} thread(s): "
          f"{best * 1e3:.2f} ms per step, {agents / best:,.0f} agent-steps/s")


if __name__ == "__main__":
    main()
