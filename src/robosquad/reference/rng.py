"""The counter-based random numbers of :mod:`robosquad.engine.rng`, in plain Python.

Written separately from the compiled version (Python integers, :mod:`math`), so
that the reference does not share the engine's code for its noise: the two must
agree on every number, and both are checked against the Random123 known-answer
vectors of Philox4x32-10 (``tests/test_rng.py``).

A draw is addressed by (tick, source, sub-draw, index, second index): the
Philox counter is ``(tick, source << 24 | sub, index, index2)`` under the key of
the seed (64 bits of ``numpy.random.SeedSequence(seed)``). One block gives two
doubles on [0, 1) with 53 random bits each, turned into two uniforms on [-1, 1)
or two standard normals (Box-Muller).
"""

from __future__ import annotations

import math

import numpy as np

M0, M1 = 0xD2511F53, 0xCD9E8D57  # Philox4x32 multipliers
W0, W1 = 0x9E3779B9, 0xBB67AE85  # Weyl key increments
MASK = 0xFFFFFFFF

COMPASS, ROBOT_SENSOR, COMMUNICATION, OBSTACLE_SENSOR, ACTUATOR, ODOMETRY = 1, 2, 3, 4, 5, 6
SOURCES = {
    "compass": COMPASS,
    "robot_sensor": ROBOT_SENSOR,
    "communication": COMMUNICATION,
    "obstacle_sensor": OBSTACLE_SENSOR,
    "actuator": ACTUATOR,
    "odometry": ODOMETRY,
}


def key_of(seed: int) -> tuple[int, int]:
    """The Philox key (k0, k1) of a seed: the 64-bit word of its SeedSequence, split."""
    k = int(np.random.SeedSequence(int(seed)).generate_state(1, np.uint64)[0])
    return k & MASK, k >> 32


def philox4x32(ctr: tuple[int, int, int, int], key: tuple[int, int]) -> tuple[int, int, int, int]:
    """Philox4x32-10: ten rounds on the counter (c0..c3), the key bumped between rounds."""
    c0, c1, c2, c3 = ctr
    k0, k1 = key
    for _ in range(10):
        p0 = M0 * c0
        p1 = M1 * c2
        c0, c1, c2, c3 = ((p1 >> 32) ^ c1 ^ k0) & MASK, p1 & MASK, ((p0 >> 32) ^ c3 ^ k1) & MASK, (
            p0 & MASK
        )
        k0 = (k0 + W0) & MASK
        k1 = (k1 + W1) & MASK
    return c0, c1, c2, c3


def _units(key, tick, source, sub, index, index2) -> tuple[float, float]:
    a, b, c, d = philox4x32(
        (tick & MASK, ((source << 24) | sub) & MASK, index & MASK, index2 & MASK), key
    )
    u = ((a >> 5) * 67108864 + (b >> 6)) / 9007199254740992.0
    w = ((c >> 5) * 67108864 + (d >> 6)) / 9007199254740992.0
    return u, w


def normal_pair(key, tick, source, sub, index, index2=0) -> tuple[float, float]:
    """Two independent standard normals (Box-Muller on one block)."""
    u, w = _units(key, tick, source, sub, index, index2)
    r = math.sqrt(-2.0 * math.log(1.0 - u))
    return r * math.cos(2.0 * math.pi * w), r * math.sin(2.0 * math.pi * w)


def uniform_pair(key, tick, source, sub, index, index2=0) -> tuple[float, float]:
    """Two independent uniforms on [-1, 1), as 2 U[0, 1) - 1."""
    u, w = _units(key, tick, source, sub, index, index2)
    return 2.0 * u - 1.0, 2.0 * w - 1.0


def unit_pair(key, tick, source, sub, index, index2=0) -> tuple[float, float]:
    """Two independent uniforms on [0, 1), 53 random bits each."""
    return _units(key, tick, source, sub, index, index2)
