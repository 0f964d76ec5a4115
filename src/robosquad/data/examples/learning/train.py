"""Train a small formation-keeping policy for the grid of 6 on the "8" with noise, then
compare it with neighbor following on held-out seeds.

    python examples/learning/train.py            # the full run (a few minutes, 2 cores)
    python examples/learning/train.py --quick    # a smoke run (seconds): tests and docs

Two stages, both on the network of ``robosquad.envs.policy`` (the ``policy`` law):

1. behaviour cloning (``robosquad.envs.imitation``, numpy): the network fitted to the
   expert's (neighbor following's) velocity actions on states the expert visits with
   noise on its actions (``--explore``), so that the data covers the states a learner
   drifts into (``--init zero`` skips it and starts from zero weights);
2. CMA-ES (optuna's ``CmaEsSampler``) on the return, started at the cloned weights.
   Each generation asks optuna for ``--population`` candidates, runs every candidate on
   the same training seeds (common random numbers) in one ``FormationVectorEnv``
   (replica p * S + s is candidate p on seed s; the network evaluated for all replicas
   in one einsum) and tells optuna the mean returns.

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
import optuna

import robosquad as rs
from robosquad.envs import FEATURES, FormationVectorEnv, features, imitation, save_policy

HERE = Path(__file__).resolve().parent
TASK = HERE / "grid6_eight_noise.yaml"
POLICY_SCENARIO = HERE / "grid6_eight_policy.yaml"
SIZES = {"w1": (len(FEATURES), None), "b1": (None,), "w2": (None, 2), "b2": (2,)}


def shapes(hidden: int) -> dict[str, tuple[int, ...]]:
    return {k: tuple(hidden if d is None else d for d in v) for k, v in SIZES.items()}


def pack(params: dict[str, np.ndarray], hidden: int) -> np.ndarray:
    return np.concatenate([np.asarray(params[k], dtype=float).ravel() for k in shapes(hidden)])


def unpack(theta: np.ndarray, hidden: int) -> dict[str, np.ndarray]:
    """Weight vectors (P, D) -> the network's arrays with a leading candidate axis."""
    out, k = {}, 0
    for name, shape in shapes(hidden).items():
        n = int(np.prod(shape))
        out[name] = theta[:, k: k + n].reshape(len(theta), *shape)
        k += n
    return out


def rollout(env: FormationVectorEnv, theta: np.ndarray, hidden: int, seeds: list[int],
            steps: int) -> np.ndarray:
    """Mean return per candidate (P,) over ``seeds``; replica p * S + s runs candidate p
    on seeds[s]."""
    P, S = len(theta), len(seeds)
    w = unpack(np.repeat(theta, S, axis=0), hidden)  # per replica
    scale = env.task.actions.scale
    layout = env.task.layout
    A = len(layout.agents)
    obs, _ = env.reset(seed=[s for _ in range(P) for s in seeds])
    total = np.zeros(P * S)
    for _ in range(steps):
        x = features(obs.reshape(P * S, A, -1), layout)  # (R, A, F)
        h = np.tanh(np.einsum("raf,rfh->rah", x, w["w1"]) + w["b1"][:, None])
        act = np.tanh(np.einsum("rah,rho->rao", h, w["w2"]) + w["b2"][:, None]) * scale
        obs, reward, term, trunc, _ = env.step(act.reshape(P * S, -1))
        total += reward
        if (term | trunc).all():
            break
    return total.reshape(P, S).mean(axis=1)


def clone(args: argparse.Namespace) -> dict[str, np.ndarray]:
    seeds = [args.seed * 1000 + 500 + k for k in range(args.clone_seeds)]
    x, y, task = imitation.expert_data(TASK, seeds, args.steps, explore=args.explore)
    return imitation.clone(x, y, task.layout, hidden=args.hidden, iters=args.clone_iters,
                           seed=args.seed)


def train(args: argparse.Namespace) -> tuple[np.ndarray, list[dict]]:
    D = int(sum(np.prod(s) for s in shapes(args.hidden).values()))
    x0 = pack(clone(args), args.hidden) if args.init == "bc" else np.zeros(D)
    names = [f"x{k:03d}" for k in range(D)]
    # the search box: each weight within 3 sigma of its start, so that optuna's CMA-ES
    # starts at the box's centre (x0) with its step size a sixth of the box (sigma)
    half = 3.0 * args.sigma
    dists = {n: optuna.distributions.FloatDistribution(float(v) - half, float(v) + half)
             for n, v in zip(names, x0, strict=True)}
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.CmaEsSampler(seed=args.seed, popsize=args.population)
    study = optuna.create_study(direction="maximize", sampler=sampler)
    env = FormationVectorEnv(TASK, args.population * args.seeds, max_steps=args.steps,
                             units="physical")
    first = [args.seed * 1000 + s for s in range(args.seeds)]  # generation 0's seeds
    start = rollout(env, np.repeat(x0[None], args.population, axis=0), args.hidden, first,
                    args.steps)[0]
    print(f"start ({args.init}): return {start:9.2f}", flush=True)
    best, best_score = x0, float(start)  # CMA-ES keeps the start unless it finds better
    history = [{"generation": -1, "best": float(start), "median": float(start),
                "seconds": 0.0}]
    for g in range(args.generations):
        t0 = time.perf_counter()
        trials = [study.ask(dists) for _ in range(args.population)]
        theta = np.array([[t.params[n] for n in names] for t in trials])
        seeds = [args.seed * 1000 + g * args.seeds + s for s in range(args.seeds)]
        score = rollout(env, theta, args.hidden, seeds, args.steps)
        for t, v in zip(trials, score, strict=True):
            study.tell(t, float(v))
        if score.max() > best_score:
            best, best_score = theta[int(np.argmax(score))], float(score.max())
        history.append({"generation": g, "best": float(score.max()),
                        "median": float(np.median(score)),
                        "seconds": round(time.perf_counter() - t0, 2)})
        print(f"generation {g:3d}: best return {score.max():9.2f}, "
              f"median {np.median(score):9.2f} ({history[-1]['seconds']} s)", flush=True)
    layout = env.task.layout
    env.close()
    params = {k: v[0] for k, v in unpack(best[None], args.hidden).items()}
    save_policy(args.out, params, layout, action="velocity")
    return best, history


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
    ap.add_argument("--generations", type=int, default=4)
    ap.add_argument("--population", type=int, default=8)
    ap.add_argument("--seeds", type=int, default=2, help="training seeds per candidate")
    ap.add_argument("--steps", type=int, default=None, help="ticks per episode (default all)")
    ap.add_argument("--hidden", type=int, default=16)
    ap.add_argument("--init", choices=["bc", "zero"], default="bc",
                    help="CMA-ES starts at the cloned weights or at zero")
    ap.add_argument("--explore", type=float, default=0.2,
                    help="noise on the expert's actions while cloning (normalised units)")
    ap.add_argument("--clone-seeds", type=int, default=3)
    ap.add_argument("--clone-iters", type=int, default=1500)
    ap.add_argument("--sigma", type=float, default=0.02,
                    help="CMA-ES's first step size; each weight stays within 3 sigma of its start")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--held-out", type=int, default=10, help="held-out seeds to compare on")
    args = ap.parse_args(argv)
    if args.quick:
        args.generations, args.population, args.seeds = 2, 4, 1
        args.clone_seeds, args.clone_iters = 2, 200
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
