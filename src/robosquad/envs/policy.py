"""A learned policy as a control law: ``controller.law: policy`` with
``controller.laws.policy: {weights: FILE}`` (an ``.npz`` written by :func:`save_policy`).

The policy is a small network (one tanh hidden layer, tanh output scaled to the action
bounds) on a fixed feature map of the observation (:mod:`robosquad.envs.observation`):

* the desired point P of eqs. 3.7-3.8 per visible record, P = d1 (cos alpha, sin alpha)
  + d2 (cos(beta + gamma), sin(beta + gamma)), combined by the records' weights (3.3);
  beta = 0 where the radio says nothing (the follower then takes its leader to face
  its own way);
* the leaders' reported velocity v_l (cos beta, sin beta), combined the same way (the
  feed-forward that dynamic prediction, eq. 3.12, adds);
* the robot's own v and omega;
* a repulsion summary of the obstacle slots, sum (cos b, sin b) exp(-distance / 0.3 m);
* a flag that no leader is visible.

Every number the network sees comes from the robot's own percepts, so the law runs in
any scenario whose followers' observations have the size the policy was trained on;
another size is refused (the feature map reads the observation by position).
Group leaders under this law drive their path's demand (it has no formation to keep).
Needs numpy only.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

from ..controllers import Command, Context, ControllerError, Percepts, register
from ..fileio import ArchiveError, ArrayArchive, InputFileError, atomic_write_with, read_bounded
from .observation import (
    OBSERVATION_NEEDS,
    OBSTACLE_FIELDS,
    RECORD_FIELDS,
    ObservationLayout,
    action_bounds,
    build_observation,
)

FEATURES = ("p_x", "p_y", "ff_x", "ff_y", "v", "omega", "rep_x", "rep_y", "blind")
#: the length scale of the obstacle summary, m (a robot's size)
REPULSION_SCALE = 0.3
FORMAT = 2  # 2: "force" actions act through the dynamics (v + F dt / m)
#: the largest policy file read, and the most its arrays may unpack to, bytes (a policy
#: of a thousand hidden units is under 100 kB)
MAX_POLICY_BYTES = 64 * 1024 * 1024


def features(obs: np.ndarray, layout: ObservationLayout) -> np.ndarray:
    """(..., len(FEATURES)) from observation rows (..., layout.size)."""
    L, K = layout.max_leaders, layout.obstacle_slots
    nrec = L * len(RECORD_FIELDS)
    rec = obs[..., :nrec].reshape(*obs.shape[:-1], L, len(RECORD_FIELDS))
    vis, d1, alpha = rec[..., 1], rec[..., 3], rec[..., 4]
    comm, beta, vl = rec[..., 5], rec[..., 6], rec[..., 7]
    d2, gamma, w = rec[..., 8], rec[..., 9], rec[..., 10]
    beta = np.where(comm > 0.5, beta, 0.0)
    px = d1 * np.cos(alpha) + d2 * np.cos(beta + gamma)
    py = d1 * np.sin(alpha) + d2 * np.sin(beta + gamma)
    fx, fy = vl * np.cos(beta), vl * np.sin(beta)
    wv = w * (vis > 0.5)
    total = wv.sum(-1)
    seen = total > 0
    norm = np.where(seen, total, 1.0)

    def mean(a: np.ndarray) -> np.ndarray:
        return (wv * a).sum(-1) / norm

    ob = obs[..., nrec: nrec + K * len(OBSTACLE_FIELDS)].reshape(*obs.shape[:-1], K, 3)
    pull = ob[..., 0] * np.exp(-ob[..., 1] / REPULSION_SCALE)
    own = obs[..., nrec + K * len(OBSTACLE_FIELDS):]
    return np.stack([mean(px), mean(py), mean(fx), mean(fy), own[..., 0], own[..., 1],
                     (pull * np.cos(ob[..., 2])).sum(-1), (pull * np.sin(ob[..., 2])).sum(-1),
                     (~seen).astype(float)], axis=-1)


def forward(x: np.ndarray, w1: np.ndarray, b1: np.ndarray, w2: np.ndarray,
            b2: np.ndarray) -> np.ndarray:
    """The network on features (..., F): tanh(tanh(x W1 + b1) W2 + b2), in [-1, 1]."""
    return np.tanh(np.tanh(x @ w1 + b1) @ w2 + b2)


def save_policy(path: str | os.PathLike[str], params: Mapping[str, np.ndarray],
                layout: ObservationLayout, action: str = "velocity") -> None:
    """Write weights ``w1, b1, w2, b2`` with what they were trained on, atomically."""
    meta = {"format": np.array(FORMAT), "observation_size": np.array(layout.size),
            "obstacle_slots": np.array(layout.obstacle_slots),
            "max_leaders": np.array(layout.max_leaders), "action": np.array(action)}
    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            np.savez(fh, **{k: np.asarray(params[k], dtype=float)
                            for k in ("w1", "b1", "w2", "b2")}, **meta)

    atomic_write_with(Path(path), write)


def resolve_weights(path: str | os.PathLike[str]) -> str | os.PathLike[str]:
    """A relative weights path as given when it exists from the current directory;
    else, when it names a file of the shipped examples (``examples/...``), that file
    (so the shipped policy scenario runs from anywhere, an installed package too)."""
    p = Path(path)
    if p.is_absolute() or p.exists() or not p.parts or p.parts[0] != "examples":
        return path
    from ..examples import examples_dir

    shipped = examples_dir().joinpath(*p.parts[1:])
    return shipped if shipped.exists() else path


def load_policy(path: str | os.PathLike[str],
                field: str = "controller.laws.policy.weights") -> dict[str, Any]:
    """The arrays and settings of a policy file; :class:`ControllerError` naming
    ``field`` when it cannot be read or is not a policy. The file is data only: read
    by :class:`robosquad.fileio.ArrayArchive` (no pickle, no arrays of objects, at most
    :data:`MAX_POLICY_BYTES` read and unpacked, a zip bomb refused before inflating)."""
    path = resolve_weights(path)
    try:
        raw = read_bounded(path, MAX_POLICY_BYTES)
    except InputFileError as exc:
        what = "no such file" if str(exc) == "file not found" else str(exc)
        raise ControllerError(field, f"{what}: {os.fspath(path)!r}") from None
    try:
        with ArrayArchive(raw, max_unpacked=MAX_POLICY_BYTES) as z:
            data = {m[: -len(".npy")]: z.array(m) for m in z.members if m.endswith(".npy")}
    except ArchiveError as exc:
        raise ControllerError(field, f"{os.fspath(path)!r} is not a policy file (.npz): "
                              f"{exc}") from None
    need = ("w1", "b1", "w2", "b2", "format", "observation_size", "obstacle_slots", "action")
    missing = [k for k in need if k not in data]
    if missing:
        raise ControllerError(field, f"{os.fspath(path)!r} lacks {missing} (write it with "
                              "robosquad.envs.policy.save_policy)")
    if int(data["format"]) != FORMAT:
        raise ControllerError(field, f"{os.fspath(path)!r}: format {int(data['format'])}, "
                              f"this robosquad reads format {FORMAT}")
    F, H = len(FEATURES), data["w1"].shape[-1] if data["w1"].ndim == 2 else -1
    shapes = {"w1": (F, H), "b1": (H,), "w2": (H, 2), "b2": (2,)}
    for k, shape in shapes.items():
        if data[k].shape != shape or not np.isfinite(data[k]).all():
            raise ControllerError(field, f"{os.fspath(path)!r}: {k} has shape "
                                  f"{data[k].shape}, expected {shape} of finite numbers")
    return data


class PolicyLaw:
    """``controller.law: policy``: the followers run a learned policy (see module doc)."""

    name: ClassVar[str] = "policy"
    needs: ClassVar[frozenset[str]] = OBSERVATION_NEEDS | {"goal"}
    communication: ClassVar[Literal["none", "optional", "required"]] = "optional"

    def __init__(self, context: Context, params: Mapping[str, Any]) -> None:
        where = f"controller.laws.{self.name}"
        unknown = sorted(set(params) - {"weights"})
        if unknown:
            raise ControllerError(where, f"unknown parameters {unknown}; expected 'weights'")
        if "weights" not in params or not isinstance(params["weights"], str):
            raise ControllerError(f"{where}.weights", "expected the path of a policy file "
                                  "(.npz, relative to the current directory)")
        field = f"{where}.weights"
        data = load_policy(params["weights"], field)
        self.layout = ObservationLayout.of(context, int(data["obstacle_slots"]))
        trained = int(data["observation_size"])
        if self.layout.size != trained:
            raise ControllerError(
                field, f"{params['weights']!r} was trained on observations of {trained} "
                f"numbers, but this scenario's followers observe {self.layout.describe()}")
        self.action = str(data["action"])
        self.params = {k: data[k] for k in ("w1", "b1", "w2", "b2")}
        self.context = context
        self.bounds = action_bounds(context, self.layout.agents, self.action)

    def init_memory(self, replicas: int) -> dict[str, np.ndarray]:
        return {}

    def act(self, obs: np.ndarray) -> np.ndarray:
        """(R, A, 2) the actions of observation rows (R, A, size), in the action's units."""
        p = self.params
        return forward(features(obs, self.layout), p["w1"], p["b1"], p["w2"], p["b2"]) * self.bounds

    def command(self, percepts: Percepts, memory: dict[str, np.ndarray], robots: np.ndarray,
                switches: Mapping[str, np.ndarray]) -> Command:
        c = self.context
        # group leaders: their path's demand as a force (u = F dt / m)
        goal = percepts.goal if percepts.goal is not None else 0.0
        value = goal * (c.mass / c.dt)[None, :, None] * np.ones((percepts.replica_count(),
                                                                c.n, 2))
        action = self.act(build_observation(percepts, c, self.layout))
        a = self.layout.agents
        # the environments' action map (robosquad.envs.core.ActionMap)
        gain = np.stack([c.mass[a] / c.dt, c.mass[a] * c.turn_length[a] / c.dt], axis=-1)
        if self.action == "velocity":
            action = action * gain
        else:  # a force through the dynamics: it changes the velocity the robot has
            assert percepts.velocity is not None
            action = percepts.velocity[:, a] * gain + action
        value[:, a] = action
        return Command(value, {}, kind="force")


register(PolicyLaw.name, PolicyLaw)
