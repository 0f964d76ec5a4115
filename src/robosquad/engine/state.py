"""The state of a run: everything that a tick reads and that changes.

Arrays have shape (R, N) (replicas x robots) unless noted; poses are in the
world frame (radians). The random numbers are counter-based (:mod:`.rng`): the
replicas' Philox keys and the tick number are all that "the position of the
random streams" means, so they are part of the state as well. The control laws'
memories (the built-in law's held forces, previous measurements, escape sides)
live in ``memory``, by law name.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike


@dataclass
class State:
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    wheel_left: np.ndarray
    wheel_right: np.ndarray
    odometry: np.ndarray  # (R, N, 3) measured (a, b, theta) of the last tick
    seg_index: np.ndarray  # (R, N) current goal segment (position modes)
    seg_start: np.ndarray  # (R, N) time the segment began, s
    contacts_rr: np.ndarray  # sorted keys (r N + i) N + j (i < j) of touching robot pairs
    contacts_ro: np.ndarray  # sorted keys (r N + i) K + k of robots touching polygon k
    keys: np.ndarray  # (R, 2) uint64 Philox key of each replica's seed
    memory: dict[str, dict[str, np.ndarray]]  # law name -> {array name: array}
    step: int = 0

    def copy(self) -> State:
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "memory":
                v = {law: {k: a.copy() for k, a in m.items()} for law, m in v.items()}
            elif isinstance(v, np.ndarray):
                v = v.copy()
            out[f.name] = v
        return State(**out)

    @property
    def replicas(self) -> int:
        return int(self.x.shape[0])

    @property
    def pose(self) -> np.ndarray:
        """(R, N, 3): x, y, theta."""
        return np.stack([self.x, self.y, self.theta], axis=-1)

    def contacts_now(self, n_robots: int, n_polygons: int) -> np.ndarray:
        """(R,) pairs in contact in this state."""
        R = self.replicas
        now = np.bincount(self.contacts_rr // max(n_robots * n_robots, 1), minlength=R)
        if n_polygons:
            now = now + np.bincount(self.contacts_ro // (n_robots * n_polygons), minlength=R)
        return now[:R]

    def select(self, replicas: ArrayLike, n_polygons: int) -> State:
        """The state of some replicas (e.g. one of a batch), renumbered from 0."""
        idx = np.atleast_1d(np.asarray(replicas, dtype=np.int64))
        N = self.x.shape[1]
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "memory":
                v = {law: {k: a[idx].copy() for k, a in m.items()} for law, m in v.items()}
            elif f.name in ("contacts_rr", "contacts_ro"):
                continue
            elif isinstance(v, np.ndarray):
                v = v[idx].copy()
            out[f.name] = v
        out["contacts_rr"] = _renumber(self.contacts_rr, idx, N * N)
        K = n_polygons
        out["contacts_ro"] = _renumber(self.contacts_ro, idx, N * K) if K else np.zeros(
            0, np.int64)
        return State(**out)

    # ------------------------------------------------------------------ files
    def to_bytes(self) -> bytes:
        """The state as an ``.npz`` archive (no pickled objects)."""
        # Any, not ndarray: numpy's stubs would match `**arrays` to savez's bool flag
        arrays: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "memory":
                for law, m in v.items():
                    for k, a in m.items():
                        arrays[f"memory/{law}/{k}"] = a
            elif f.name == "step":
                arrays["step"] = np.array(v, dtype=np.int64)
            else:
                arrays[f.name] = v
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        return buf.getvalue()

    @classmethod
    def from_bytes(cls, data: bytes) -> State:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        memory: dict[str, dict[str, np.ndarray]] = {}
        plain: dict[str, Any] = {}
        for k, a in arrays.items():
            if k.startswith("memory/"):
                _, law, name = k.split("/", 2)
                memory.setdefault(law, {})[name] = a
            else:
                plain[k] = a
        plain["step"] = int(plain["step"])
        return cls(memory=memory, **plain)


def _renumber(keys: np.ndarray, idx: np.ndarray, per: int) -> np.ndarray:
    """Keys of the selected replicas, with replica idx[k] renumbered k."""
    if per == 0 or keys.size == 0:
        return np.zeros(0, np.int64)
    rep = keys // per
    out = []
    for k, r in enumerate(idx):
        sel = keys[rep == r]
        out.append(sel - (r - k) * per)
    return np.sort(np.concatenate(out)) if out else np.zeros(0, np.int64)


@dataclass
class StepInfo:
    """What one tick computed, for recording, metrics and the viewer's debug overlay."""

    leader_visible: np.ndarray  # (R, E)
    leader_in_range: np.ndarray  # (R, E)
    sees_leader: np.ndarray  # (R, N): some leader visible (group leaders: True)
    formation_force: np.ndarray  # (R, N, 2), robot frame
    goal_force: np.ndarray
    avoid_force: np.ndarray
    escape_force: np.ndarray
    total_force: np.ndarray  # the command as a force (velocity commands converted)
    predicted_point: np.ndarray  # (R, E, 2) P with the prediction shift, follower frame
    beta: np.ndarray  # (R, E) leader heading relative to the follower, as used
    prediction_shift: np.ndarray  # (R, E) d_c = K_c v_l (0 where prediction is off)
    obstacle_readings: np.ndarray  # (R, N) obstacle-sensor readings taken
    collisions_robot: np.ndarray  # (R,) robot-robot contacts that began this tick
    collisions_obstacle: np.ndarray  # (R,)
    contacts: np.ndarray  # (R,) pairs in contact after the tick

    @property
    def desired_point(self) -> np.ndarray:
        """(R, E, 2) P without the prediction shift (eqs. 3.7-3.8), follower frame."""
        d = self.prediction_shift[..., None] * np.stack(
            [np.cos(self.beta), np.sin(self.beta)], axis=-1
        )
        point: np.ndarray = self.predicted_point - d
        return point
