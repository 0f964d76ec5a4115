"""Per-replica random streams.

Each replica owns one :class:`numpy.random.Generator` per noise source, spawned
from ``SeedSequence(seed)`` in the order of :data:`SOURCES`. A source draws only
while some replica has a non-zero noise level for it; it then draws, every tick,
a fixed layout (see ``docs/model.md``, "Random numbers"). Draws are buffered in
blocks: numpy gives the same values whether a stream is read in one block or
value by value, so the buffering is invisible and the reference can read the
same streams one scalar at a time.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

SOURCES = ("compass", "robot_sensor", "communication", "obstacle_sensor", "actuator", "odometry")
NORMAL = {"compass", "robot_sensor", "obstacle_sensor", "odometry"}


def source_generators(seed: int) -> dict[str, np.random.Generator]:
    children = np.random.SeedSequence(seed).spawn(len(SOURCES))
    return {
        name: np.random.Generator(np.random.PCG64(ss))
        for name, ss in zip(SOURCES, children, strict=True)
    }


def draw(gen: np.random.Generator, normal: bool, n: int) -> np.ndarray:
    """Standard normals, or uniforms on [-1, 1) (as 2 U[0,1) - 1)."""
    if normal:
        return gen.standard_normal(n)
    return 2.0 * gen.random(n) - 1.0


class Stream:
    """One noise source across R replicas, with a buffer per replica."""

    def __init__(self, gens: Sequence[np.random.Generator], normal: bool):
        self.gens = list(gens)
        self.normal = normal
        self.buf = np.zeros((len(self.gens), 0))
        self.pos = np.zeros(len(self.gens), dtype=np.int64)

    def _refill(self, need: np.ndarray) -> None:
        R = len(self.gens)
        length = self.buf.shape[1]
        short = self.pos + need > length
        if not short.any():
            return
        want = int(max(need.max() * 4, max(1024, 400_000 // max(R, 1))))
        rest = length - self.pos
        new_len = int(max(want, (rest + need).max()))
        new = np.empty((R, new_len))
        for r in range(R):
            keep = self.buf[r, self.pos[r] :]
            new[r, : len(keep)] = keep
            new[r, len(keep) :] = draw(self.gens[r], self.normal, new_len - len(keep))
        self.buf = new
        self.pos = np.zeros(R, dtype=np.int64)

    def take_fixed(self, n: int) -> np.ndarray:
        """``(R, n)``: the next n values of every replica."""
        R = len(self.gens)
        self._refill(np.full(R, n, dtype=np.int64))
        p = int(self.pos[0])
        if (self.pos == p).all():
            out = self.buf[:, p : p + n]
        else:  # pragma: no cover - fixed draws keep replicas in step
            idx = self.pos[:, None] + np.arange(n)
            out = np.take_along_axis(self.buf, idx, axis=1)
        self.pos += n
        return out

    def take_ragged(self, counts: np.ndarray) -> np.ndarray:
        """Concatenation over replicas of the next ``counts[r]`` values of replica r."""
        counts = counts.astype(np.int64)
        self._refill(counts)
        total = int(counts.sum())
        if len(self.gens) == 1:
            p = int(self.pos[0])
            self.pos += counts
            return self.buf[0, p : p + total]
        rep = np.repeat(np.arange(len(self.gens)), counts)
        starts = np.cumsum(counts) - counts
        offs = np.arange(total) - np.repeat(starts, counts)
        out = np.take(self.buf.ravel(), rep * self.buf.shape[1] + self.pos[rep] + offs)
        self.pos += counts
        return out


class NoiseStreams:
    def __init__(self, seeds: Sequence[int]):
        per = [source_generators(int(s)) for s in seeds]
        self.streams = {name: Stream([p[name] for p in per], name in NORMAL) for name in SOURCES}

    def __getitem__(self, name: str) -> Stream:
        return self.streams[name]
