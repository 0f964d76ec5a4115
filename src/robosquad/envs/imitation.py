"""Behaviour cloning of the expert (neighbor following) into the ``policy`` law's
network, in numpy: deterministic, seconds on a laptop core, no torch.

* :func:`expert_data` runs the expert in the vector environment and keeps, for every
  follower and tick, its observation (physical units) and the expert's action
  (normalised, clipped to [-1, 1]);
* :func:`clone` fits the network of :mod:`robosquad.envs.policy` (features, one tanh
  layer, tanh output) to them by full-batch Adam on the mean squared error;
* :func:`rollout` runs a policy (or the expert, or zeros) on seeds and reports the
  mean slot error and return.

``save_policy(path, params, layout, action="velocity")`` then writes weights that the
``policy`` law runs in any scenario whose followers observe rows of the same size.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..scenario import Scenario
from .policy import FEATURES, features, forward
from .task import Task

Policy = Callable[[np.ndarray, Task], np.ndarray]


def expert_data(scenario: Scenario | Mapping | str, seeds: Sequence[int], steps: int, *,
                explore: float = 0.0, policy: Policy | None = None, mix: float = 0.0,
                **options: Any) -> tuple[np.ndarray, np.ndarray, Task]:
    """(X, Y, task): observations (T * R * A, size), physical, and the expert's
    normalised actions (T * R * A, 2) clipped to [-1, 1], from ``len(seeds)`` replicas
    run for ``steps`` ticks (velocity actions).

    The robots are driven by the expert's action plus Gaussian noise of standard
    deviation ``explore`` (normalised units; drawn from ``seeds[0]``), or, where a
    ``policy`` is given, by that policy in a share ``mix`` of the ticks (DAgger): the
    states a learner drifts into, labelled with what the expert does there."""
    task = Task(scenario, len(seeds), action="velocity", units="physical",
                max_steps=steps, **options)
    obs = task.reset(list(seeds))
    rng = np.random.default_rng(int(seeds[0]) if len(seeds) else 0)
    xs, ys = [], []
    for _ in range(steps):
        target = np.clip(task.expert_action() / task.actions.scale, -1.0, 1.0)
        xs.append(obs)
        ys.append(target)
        act = target
        if policy is not None and rng.random() < mix:
            act = np.clip(policy(obs, task), -1.0, 1.0)
        if explore > 0:
            act = np.clip(act + rng.normal(0.0, explore, act.shape), -1.0, 1.0)
        obs = task.step(act * task.actions.scale).obs
    size = task.layout.size
    return np.concatenate(xs).reshape(-1, size), np.concatenate(ys).reshape(-1, 2), task


def clone(x: np.ndarray, y: np.ndarray, layout: Any, *, hidden: int = 16, iters: int = 1500,
          lr: float = 0.01, seed: int = 0) -> dict[str, np.ndarray]:
    """The policy network's weights fitted to expert pairs (x observations, physical;
    y normalised actions) by full-batch Adam on the squared error."""
    f = features(x, layout)
    mu, sd = f.mean(0), f.std(0) + 1e-6
    z = (f - mu) / sd  # standardised features; folded into the first layer at the end
    rng = np.random.default_rng(seed)
    F = len(FEATURES)
    p = {"w1": rng.normal(0, 1 / np.sqrt(F), (F, hidden)), "b1": np.zeros(hidden),
         "w2": rng.normal(0, 1 / np.sqrt(hidden), (hidden, 2)), "b2": np.zeros(2)}
    m = {k: np.zeros_like(v) for k, v in p.items()}
    v = {k: np.zeros_like(v) for k, v in p.items()}
    n = len(z)
    b1, b2, eps = 0.9, 0.999, 1e-8
    for t in range(1, iters + 1):
        h = np.tanh(z @ p["w1"] + p["b1"])
        out = np.tanh(h @ p["w2"] + p["b2"])
        g_out = 2.0 * (out - y) / n * (1.0 - out * out)
        g = {"w2": h.T @ g_out, "b2": g_out.sum(0)}
        g_h = (g_out @ p["w2"].T) * (1.0 - h * h)
        g["w1"] = z.T @ g_h
        g["b1"] = g_h.sum(0)
        for k in p:
            m[k] = b1 * m[k] + (1 - b1) * g[k]
            v[k] = b2 * v[k] + (1 - b2) * g[k] ** 2
            p[k] = p[k] - lr * (m[k] / (1 - b1**t)) / (np.sqrt(v[k] / (1 - b2**t)) + eps)
    # x -> (x - mu) / sd inside the first layer: w1' = w1 / sd, b1' = b1 - mu / sd @ w1
    w1 = p["w1"] / sd[:, None]
    return {"w1": w1, "b1": p["b1"] - mu @ w1, "w2": p["w2"], "b2": p["b2"]}


def network_policy(params: Mapping[str, np.ndarray]) -> Policy:
    """A policy of physical observations: the network's normalised velocity action."""
    def act(obs: np.ndarray, task: Task) -> np.ndarray:
        out: np.ndarray = forward(features(obs, task.layout), params["w1"], params["b1"],
                                  params["w2"], params["b2"])
        return out
    return act


def expert_policy(obs: np.ndarray, task: Task) -> np.ndarray:
    out: np.ndarray = task.expert_action() / task.actions.scale
    return out


def zero_policy(obs: np.ndarray, task: Task) -> np.ndarray:
    return np.zeros((task.replicas, len(task.agents), 2))


def rollout(scenario: Scenario | Mapping | str, policy: Policy, seeds: Sequence[int],
            steps: int, **options: Any) -> dict[str, float]:
    """Mean slot error (m, over followers and ticks, then seeds), mean return (per
    follower) and contacts of ``policy`` (normalised velocity actions of physical
    observations) on ``seeds``."""
    task = Task(scenario, len(seeds), action="velocity", units="physical",
                max_steps=steps, **options)
    obs = task.reset(list(seeds))
    err = np.zeros(len(seeds))
    ret = np.zeros(len(seeds))
    contacts = 0.0
    for _ in range(steps):
        a = np.clip(policy(obs, task), -1.0, 1.0) * task.actions.scale
        out = task.step(a)
        obs = out.obs
        err += out.parts["slot_error"].mean(-1)
        ret += out.rewards.mean(-1)
        contacts += float(out.parts["contact"].sum())
    return {"slot_error": float(err.mean() / steps), "return": float(ret.mean()),
            "contact_steps": contacts}
