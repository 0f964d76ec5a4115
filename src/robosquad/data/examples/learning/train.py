"""Train a small formation-keeping policy for the grid of 6 on the "8" with noise, by
the cross-entropy method (CEM) on the batched environment, then compare it with
neighbor following on held-out seeds.

    python examples/learning/train.py            # the full run (a few minutes, 2 cores)
    python examples/learning/train.py --quick    # a smoke run (seconds): tests and docs

Each generation samples a population of weight vectors around a Gaussian, runs every
candidate on the same training seeds (common random numbers: candidates are compared
on the same noise), keeps the best fifth and refits the Gaussian to them. All
candidates of a generation run in one ``FormationVectorEnv``: replica p * S + s is
candidate p on seed s, and each replica's followers act with their candidate's weights
(the network of ``robosquad.envs.policy`` evaluated for all replicas in one einsum).

Writes the weights (``--out``, .npz, run by the ``policy`` law) and a JSON summary of the
held-out comparison beside them.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

import robosquad as rs
from robosquad.envs import FEATURES, FormationVectorEnv, features, save_policy

HERE = Path(__file__).resolve().parent
TASK = HERE / "grid6_eight_noise.yaml"
POLICY_SCENARIO = HERE / "grid6_eight_policy.yaml"


def unpack(theta: np.ndarray, hidden: int) -> dict[str, np.ndarray]:
    """Weight vectors (P, D) -> the network's arrays with a leading candidate axis."""
    F, H = len(FEATURES), hidden
    sizes = {"w1": (F, H), "b1": (H,), "w2": (H, 2), "b2": (2,)}
    out, k = {}, 0
    for name, shape in sizes.items():
        n = int(np.prod(shape))
        out[name] = theta[:, k: k + n].reshape(len(theta), *shape)
        k += n
    return out


def n_params(hidden: int) -> int:
    return len(FEATURES) * hidden + hidden + 2 * hidden + 2


def rollout(env: FormationVectorEnv, theta: np.ndarray, hidden: int, seeds: list[int],
            steps: int) -> np.ndarray:
    """Mean return per candidate (P,) over ``seeds``; replica p * S + s runs candidate p
    on seeds[s]."""
    P, S = len(theta), len(seeds)
    w = unpack(np.repeat(theta, S, axis=0), hidden)  # per replica
    bounds = env.task.bounds
    layout = env.task.layout
    obs, _ = env.reset(seed=[s for _ in range(P) for s in seeds])
    total = np.zeros(P * S)
    for _ in range(steps):
        x = features(obs, layout)  # (R, A, F)
        h = np.tanh(np.einsum("raf,rfh->rah", x, w["w1"]) + w["b1"][:, None])
        act = np.tanh(np.einsum("rah,rho->rao", h, w["w2"]) + w["b2"][:, None]) * bounds
        obs, reward, term, trunc, _ = env.step(act)
        total += reward
        if (term | trunc).all():
            break
    return total.reshape(P, S).mean(axis=1)


def train(args: argparse.Namespace) -> tuple[np.ndarray, list[dict]]:
    rng = np.random.default_rng(args.seed)
    D = n_params(args.hidden)
    mean = np.zeros(D)
    std = np.full(D, args.init_std)
    n_elite = max(2, args.population // 5)
    train_seeds = list(range(args.seeds))
    env = FormationVectorEnv(TASK, args.population * args.seeds, max_steps=args.steps)
    history = []
    for g in range(args.generations):
        t0 = time.perf_counter()
        theta = mean + std * rng.standard_normal((args.population, D))
        theta[0] = mean  # the current mean is always scored too
        seeds = [args.seed * 1000 + g * args.seeds + s for s in train_seeds]
        score = rollout(env, theta, args.hidden, seeds, args.steps)
        elite = theta[np.argsort(-score)[:n_elite]]
        mean = elite.mean(axis=0)
        # a decaying floor keeps the search from collapsing in the first generations
        std = elite.std(axis=0) + args.init_std * 0.1 * (1 - g / args.generations)
        history.append({"generation": g, "best": float(score.max()),
                        "mean_candidate": float(score[0]), "median": float(np.median(score)),
                        "seconds": round(time.perf_counter() - t0, 2)})
        print(f"generation {g:3d}: best return {score.max():9.2f}, mean's {score[0]:9.2f}, "
              f"median {np.median(score):9.2f} ({history[-1]['seconds']} s)", flush=True)
    layout = env.task.layout
    env.close()
    params = {k: v[0] for k, v in unpack(mean[None], args.hidden).items()}
    save_policy(args.out, params, layout)
    return mean, history


def compare(weights: Path, seeds: list[int], steps: int) -> dict[str, dict[str, float]]:
    """E_ave, collisions and roughness of the policy and of neighbor following, mean over
    the held-out ``seeds`` (one batch each)."""
    policy = rs.with_overrides(POLICY_SCENARIO, {"controller.laws.policy.weights": str(weights)})
    runs = {"policy": policy, "neighbor-following": rs.load_scenario(TASK)}
    out = {}
    for name, sc in runs.items():
        res = rs.simulate_batch(sc, seeds, steps=steps)
        m = [r.metrics for r in res]
        out[name] = {
            "average_formation_error": float(np.mean([x["average_formation_error"] for x in m])),
            "collisions": float(np.mean([x["collisions"]["total"] for x in m])),
            "roughness": float(np.mean([x["roughness"] for x in m])),
            "seeds": len(seeds),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a smoke run of a few seconds")
    ap.add_argument("--out", type=Path, default=HERE / "policy.npz")
    ap.add_argument("--generations", type=int, default=30)
    ap.add_argument("--population", type=int, default=40)
    ap.add_argument("--seeds", type=int, default=2, help="training seeds per candidate")
    ap.add_argument("--steps", type=int, default=None, help="ticks per episode (default all)")
    ap.add_argument("--hidden", type=int, default=8)
    ap.add_argument("--init-std", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--held-out", type=int, default=10, help="held-out seeds to compare on")
    args = ap.parse_args(argv)
    if args.quick:
        args.generations, args.population, args.seeds = 2, 6, 1
        args.steps = args.steps or 40
        args.held_out = 2
    full = rs.load_scenario(TASK).simulation.steps
    args.steps = full if args.steps is None else args.steps
    t0 = time.perf_counter()
    _, history = train(args)
    trained_s = time.perf_counter() - t0
    # held-out seeds: far from the training ones (training uses seed * 1000 + small)
    held = [10_000 + k for k in range(args.held_out)]
    result = compare(args.out, held, args.steps)
    for name, row in result.items():
        print(f"{name:20s} E_ave {row['average_formation_error']:.4f} m, "
              f"collisions {row['collisions']:.2f}, roughness {row['roughness']:.4f}")
    summary = {"settings": {k: (str(v) if isinstance(v, Path) else v)
                            for k, v in vars(args).items()},
               "train_seconds": round(trained_s, 1), "history": history,
               "held_out_seeds": held, "comparison": result}
    path = args.out.with_suffix(".json")
    tmp = path.with_name(path.name + f".tmp-{os.getpid()}")
    tmp.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    print(f"wrote {args.out} and {path} (training {trained_s:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
