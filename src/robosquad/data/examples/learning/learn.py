"""Learn the followers' controller with Stable-Baselines3 (extra ``learn``): behaviour
cloning from the expert (neighbor following), PPO from the cloned policy, residual PPO
and PPO from scratch, each evaluated on 10 held-out seeds against neighbor following.

    python examples/learning/learn.py --task column3 --budget 300   # seconds per method
    python examples/learning/learn.py --task grid6 --budget 300
    python examples/learning/learn.py --task column3 --quick        # a smoke run

Methods (``--methods``, default all):

* ``bc``: an MLP (SB3's MlpPolicy, 64 x 64 tanh) fitted to the expert's actions on states
  visited by the expert with Gaussian noise on its actions (std 0.2 of the range), so
  that the data covers the states a learner drifts into;
* ``bc+ppo``: PPO started from that network (small action noise, log std -2);
* ``residual``: PPO on the residual environment (the action is added to the expert's
  command), its output layer zeroed so that it starts as the expert;
* ``scratch``: PPO with SB3's defaults from a random network.

Every method gets the same wall-clock budget; the learning curves (mean slot error of
the training episodes against time) and the held-out evaluation go to ``--out``
(``<task>.json``, ``<task>_curves.png``).
"""

from __future__ import annotations

import argparse
import io
import json
import os
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from robosquad.envs import FormationSB3VecEnv, Task

HERE = Path(__file__).resolve().parent
TASKS = {"column3": HERE / "column3_eight_noise.yaml", "grid6": HERE / "grid6_eight_noise.yaml"}
HELD_OUT = list(range(10000, 10010))


class Curve(BaseCallback):
    """Mean slot error of the training transitions of every rollout, against time."""

    def __init__(self, start: float, budget: float, tag: str) -> None:
        super().__init__()
        self.start, self.budget, self.tag = start, budget, tag
        self.points: list[tuple[float, int, float]] = []
        self._err: list[float] = []

    def _on_step(self) -> bool:
        self._err.extend(i["slot_error"] for i in self.locals["infos"])
        return time.perf_counter() - self.start < self.budget

    def _on_rollout_end(self) -> None:
        if self._err:
            t = time.perf_counter() - self.start
            self.points.append((t, int(self.num_timesteps), float(np.mean(self._err))))
            print(f"  [{self.tag}] {t:6.0f} s {self.num_timesteps:8d} steps  "
                  f"slot error {self.points[-1][2]:.3f} m", flush=True)
            self._err = []


def evaluate(scenario: Path, act, residual: bool, steps: int, units: str = "normalised") -> dict:
    """Mean slot error (m) and return over the held-out seeds."""
    task = Task(scenario, len(HELD_OUT), residual=residual, max_steps=steps, units=units)
    obs = task.reset(HELD_OUT)
    err = np.zeros(len(HELD_OUT))
    ret = np.zeros(len(HELD_OUT))
    contacts = 0.0
    for _ in range(steps):
        out = task.step(act(obs, task))
        obs = out.obs
        err += out.parts["slot_error"].mean(-1)
        ret += out.rewards.mean(-1)
        contacts += float(out.parts["contact"].sum())
    per_seed = err / steps
    return {"slot_error": float(per_seed.mean()), "slot_error_seeds": per_seed.tolist(),
            "return": float(ret.mean()), "contact_steps": contacts}


def model_actor(model: PPO):
    def act(obs: np.ndarray, task: Task) -> np.ndarray:
        flat = obs.reshape(-1, obs.shape[-1])
        a, _ = model.predict(flat, deterministic=True)
        return a.reshape(obs.shape[0], obs.shape[1], 2)
    return act


def expert_data(scenario: Path, seeds: list[int], steps: int, explore: float):
    task = Task(scenario, len(seeds), max_steps=steps)
    obs = task.reset(seeds)
    rng = np.random.default_rng(seeds[0])
    xs, ys = [], []
    for _ in range(steps):
        target = np.clip(task.expert_action(), -1, 1)
        xs.append(obs.reshape(-1, obs.shape[-1]))
        ys.append(target.reshape(-1, 2))
        act = np.clip(target + rng.normal(0, explore, target.shape), -1, 1)
        obs = task.step(act).obs
    return np.concatenate(xs), np.concatenate(ys)


def clone_into(model: PPO, x: np.ndarray, y: np.ndarray, epochs: int, seed: int) -> float:
    """Fit the policy's mean action to the expert's by mean squared error (Adam)."""
    pol = model.policy
    opt = torch.optim.Adam(pol.parameters(), lr=1e-3)
    xt, yt = torch.as_tensor(x), torch.as_tensor(y)
    g = torch.Generator().manual_seed(seed)
    loss = torch.tensor(0.0)
    for _ in range(epochs):
        for idx in torch.randperm(len(xt), generator=g).split(256):
            feats = pol.extract_features(xt[idx], pol.pi_features_extractor)
            mean = pol.action_net(pol.mlp_extractor.forward_actor(feats))
            loss = ((mean - yt[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    return float(loss.detach())


def ppo(env, seed: int, **kw) -> PPO:
    return PPO("MlpPolicy", env, n_steps=256, batch_size=512, n_epochs=5, gamma=0.98,
               learning_rate=3e-4, seed=seed, device="cpu", verbose=0, **kw)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", choices=sorted(TASKS), default="column3")
    ap.add_argument("--methods", default="bc,bc+ppo,residual,scratch")
    ap.add_argument("--budget", type=float, default=300.0, help="seconds of PPO per method")
    ap.add_argument("--replicas", type=int, default=8)
    ap.add_argument("--explore", type=float, default=0.2,
                    help="noise on the expert's actions while collecting the cloning data")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("learn_out"))
    ap.add_argument("--units", choices=["normalised", "physical"], default="normalised",
                    help="the environments' units for the PPO methods (bc needs normalised)")
    ap.add_argument("--tag", default="", help="a suffix for the output files' names")
    ap.add_argument("--quick", action="store_true", help="a smoke run (seconds)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    scenario = TASKS[args.task]
    steps = 60 if args.quick else Task(scenario).max_steps
    budget = 5.0 if args.quick else args.budget
    methods = args.methods.split(",")
    args.out.mkdir(parents=True, exist_ok=True)
    report: dict = {"task": args.task, "scenario": scenario.name, "held_out": HELD_OUT,
                    "explore": args.explore, "units": args.units,
                    "episode_steps": steps, "budget_s": budget, "methods": {}}
    t0 = time.perf_counter()
    zero = lambda obs, task: np.zeros((task.replicas, len(task.agents), 2))  # noqa: E731
    report["neighbor_following"] = evaluate(scenario, zero, True, steps)
    print(f"neighbor following: slot error {report['neighbor_following']['slot_error']:.4f} m")
    curves = {}

    def env(residual: bool) -> FormationSB3VecEnv:
        return FormationSB3VecEnv(scenario, args.replicas, residual=residual, max_steps=steps,
                                  seed=args.seed, units=args.units)

    bc_model = None
    if "bc" in methods or "bc+ppo" in methods:
        t = time.perf_counter()
        seeds = list(range(100, 100 + args.replicas))
        x, y = expert_data(scenario, seeds, steps, explore=args.explore)
        bc_model = ppo(env(False), args.seed, policy_kwargs={"log_std_init": -2.0})
        loss = clone_into(bc_model, x, y, epochs=3 if args.quick else 30, seed=args.seed)
        fit_s = time.perf_counter() - t
        res = evaluate(scenario, model_actor(bc_model), False, steps)
        res.update(train_s=fit_s, samples=len(x), loss=loss)
        report["methods"]["bc"] = res
        print(f"bc: {fit_s:.0f} s, {len(x)} samples, slot error {res['slot_error']:.4f} m")
    runs = {"bc+ppo": False, "residual": True, "scratch": False}
    for name in [m for m in methods if m in runs]:
        t = time.perf_counter()
        if name == "bc+ppo":
            assert bc_model is not None
            model = bc_model
        elif name == "residual":
            model = ppo(env(True), args.seed, policy_kwargs={"log_std_init": -2.0})
            with torch.no_grad():
                model.policy.action_net.weight.zero_()
                model.policy.action_net.bias.zero_()
        else:
            model = ppo(env(False), args.seed)
        cb = Curve(t, budget, name)
        model.learn(total_timesteps=10**9, callback=cb)
        train_s = time.perf_counter() - t
        res = evaluate(scenario, model_actor(model), runs[name], steps, args.units)
        res.update(train_s=train_s, timesteps=int(model.num_timesteps))
        report["methods"][name] = res
        curves[name] = cb.points
        print(f"{name}: {train_s:.0f} s, {model.num_timesteps} steps, "
              f"slot error {res['slot_error']:.4f} m", flush=True)
    report["curves"] = curves
    report["total_s"] = time.perf_counter() - t0
    nf = report["neighbor_following"]["slot_error"]
    for res in report["methods"].values():
        res["ratio_to_nf"] = res["slot_error"] / nf
    stem = args.out / (args.task + (f"_{args.tag}" if args.tag else ""))
    # an hour of training is not lost to a write cut short: the report and the curve
    # are moved into place whole
    write_whole(stem.with_suffix(".json"), json.dumps(report, indent=1).encode("utf-8"))
    if curves:
        plot(report, stem.with_name(stem.name + "_curves.png"))
    for name, res in report["methods"].items():
        print(f"{name:9s} slot error {res['slot_error']:.4f} m = {res['ratio_to_nf']:.2f} x NF")
    return 0


def plot(report: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for name, pts in report["curves"].items():
        if pts:
            t, _, e = zip(*pts, strict=True)
            ax.plot(t, e, label=f"{name} (training episodes)")
    nf = report["neighbor_following"]["slot_error"]
    ax.axhline(nf, color="k", ls="--", label="neighbor following (held out)")
    ax.axhline(1.2 * nf, color="k", ls=":", label="1.2 x neighbor following")
    if "bc" in report["methods"]:
        ax.axhline(report["methods"]["bc"]["slot_error"], color="tab:gray", ls="-.",
                   label="behaviour cloning (held out)")
    ax.set_yscale("log")
    ax.set_xlabel("training time (s, 2-core shared machine)")
    ax.set_ylabel("mean slot error (m)")
    ax.set_title(f"{report['task']} on the \"8\" with noise")
    ax.legend(fontsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    write_whole(path, buf.getvalue())


def write_whole(path: Path, data: bytes) -> None:
    """``data`` written under a temporary name and moved onto ``path``: a run cut short
    while it writes leaves the earlier file, not half of one."""
    tmp = path.with_name(path.name + f".tmp-{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)


if __name__ == "__main__":
    raise SystemExit(main())
