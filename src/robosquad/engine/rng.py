"""Counter-based random numbers: Philox4x32-10, keyed by seed, addressed by use.

Every random number of a run is a pure function of

    (seed, tick, noise source, sub-draw, index, second index)

so a robot's noise does not depend on how many replicas share a batch, on the
order in which robots are processed, or on the number of threads. The seed is
turned into the 64-bit Philox key with ``numpy.random.SeedSequence`` (stable
across numpy versions, any size of integer seed). One Philox block gives four
32-bit words: two doubles on [0, 1) with 53 random bits each, then either two
uniforms on [-1, 1) or two standard normals (Box-Muller). The counter layout:

    c0 = tick, c1 = source << 24 | sub, c2 = index, c3 = second index

and, per source (``docs/model.md``, "Random numbers"):

=============== ============ ===================================================
source          index        draws
=============== ============ ===================================================
compass         robot        normal (first of the pair)
robot_sensor    edge         normals: distance, bearing
communication   edge         uniform (first of the pair); sub 2: the link's channel (radio)
obstacle_sensor robot, key   normals: distance, bearing (key: polygon k -> k, robot j -> K + j)
actuator        robot        uniforms: left, right wheel
odometry        robot        normals (a, b), then sub 1: normal (theta)
=============== ============ ===================================================

The functions here are compiled with numba; :mod:`robosquad.reference.rng` is
an independent plain-Python implementation of the same scheme, and the tests
check both against the Random123 known-answer vectors.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

from .jit import njit

COMPASS, ROBOT_SENSOR, COMMUNICATION, OBSTACLE_SENSOR, ACTUATOR, ODOMETRY = 1, 2, 3, 4, 5, 6
SOURCES = {
    "compass": COMPASS,
    "robot_sensor": ROBOT_SENSOR,
    "communication": COMMUNICATION,
    "obstacle_sensor": OBSTACLE_SENSOR,
    "actuator": ACTUATOR,
    "odometry": ODOMETRY,
}

_M0 = np.uint64(0xD2511F53)
_M1 = np.uint64(0xCD9E8D57)
_W0 = np.uint64(0x9E3779B9)
_W1 = np.uint64(0xBB67AE85)
_MASK = np.uint64(0xFFFFFFFF)
_S32 = np.uint64(32)
_TWO_PI = 2.0 * math.pi
_INV53 = 1.0 / 9007199254740992.0  # 2**-53


def seed_key(seed: int) -> tuple[int, int]:
    """The Philox key (k0, k1) of a seed: 64 bits from its SeedSequence."""
    k = int(np.random.SeedSequence(int(seed)).generate_state(1, np.uint64)[0])
    return k & 0xFFFFFFFF, k >> 32


def seed_keys(seeds: Iterable[int]) -> NDArray[np.uint64]:
    """(R, 2) uint64 array of keys, one row per replica seed."""
    return np.array([seed_key(s) for s in seeds], dtype=np.uint64).reshape(-1, 2)


@njit(inline="always")
def philox(
    c0: np.uint64, c1: np.uint64, c2: np.uint64, c3: np.uint64, k0: np.uint64, k1: np.uint64
) -> tuple[np.uint64, np.uint64, np.uint64, np.uint64]:
    """Philox4x32-10 of a counter (c0..c3) under key (k0, k1); all uint64 < 2**32."""
    for _ in range(10):
        p0 = _M0 * c0
        p1 = _M1 * c2
        hi0 = p0 >> _S32
        lo0 = p0 & _MASK
        hi1 = p1 >> _S32
        lo1 = p1 & _MASK
        c0 = (hi1 ^ c1 ^ k0) & _MASK
        c1 = lo1
        c2 = (hi0 ^ c3 ^ k1) & _MASK
        c3 = lo0
        k0 = (k0 + _W0) & _MASK
        k1 = (k1 + _W1) & _MASK
    return c0, c1, c2, c3


@njit(inline="always")
def _unit_pair(
    key: NDArray[np.uint64], tick: int, source: int, sub: int, index: int, index2: int
) -> tuple[float, float]:
    c0 = np.uint64(tick) & _MASK
    c1 = ((np.uint64(source) << np.uint64(24)) | np.uint64(sub)) & _MASK
    c2 = np.uint64(index) & _MASK
    c3 = np.uint64(index2) & _MASK
    a, b, c, d = philox(c0, c1, c2, c3, key[0], key[1])
    u = float((a >> np.uint64(5)) * np.uint64(67108864) + (b >> np.uint64(6))) * _INV53
    w = float((c >> np.uint64(5)) * np.uint64(67108864) + (d >> np.uint64(6))) * _INV53
    return u, w


@njit(inline="always")
def normals(
    key: NDArray[np.uint64], tick: int, source: int, sub: int, index: int, index2: int
) -> tuple[float, float]:
    """:func:`normal_pair` inlined where compiled code draws it on every robot-step (the
    robot sensor's follow edges, the odometry): a call of the compiled function costs
    about 8 ns more a draw. Each inlined draw is a copy of the Philox rounds for LLVM to
    optimise, so the draws of rarer paths (obstacle readings that push, the
    ``neighbors`` percepts) stay calls, for the first compile's sake."""
    u, w = _unit_pair(key, tick, source, sub, index, index2)
    r = math.sqrt(-2.0 * math.log(1.0 - u))  # 1 - u lies in (0, 1]
    return r * math.cos(_TWO_PI * w), r * math.sin(_TWO_PI * w)


@njit(inline="always")
def normal_first(
    key: NDArray[np.uint64], tick: int, source: int, sub: int, index: int, index2: int
) -> float:
    """The first normal of :func:`normal_pair`, the same bits, without the sine of the
    second (a draw that uses one normal of its block: the compass, the odometry's
    theta): ``cos`` alone costs about two thirds of the ``sincos`` pair here."""
    u, w = _unit_pair(key, tick, source, sub, index, index2)
    return math.sqrt(-2.0 * math.log(1.0 - u)) * math.cos(_TWO_PI * w)


@njit(inline="always")
def uniforms(
    key: NDArray[np.uint64], tick: int, source: int, sub: int, index: int, index2: int
) -> tuple[float, float]:
    """:func:`uniform_pair` inlined where compiled code draws it on every robot-step (the
    radio's orientation error of each follow edge, the actuator's motion error)."""
    u, w = _unit_pair(key, tick, source, sub, index, index2)
    return 2.0 * u - 1.0, 2.0 * w - 1.0


@njit()
def normal_pair(
    key: NDArray[np.uint64], tick: int, source: int, sub: int, index: int, index2: int
) -> tuple[float, float]:
    """Two independent standard normals (Box-Muller on one Philox block)."""
    return normals(key, tick, source, sub, index, index2)


@njit()
def uniform_pair(
    key: NDArray[np.uint64], tick: int, source: int, sub: int, index: int, index2: int
) -> tuple[float, float]:
    """Two independent uniforms on [-1, 1), as 2 U[0, 1) - 1."""
    return uniforms(key, tick, source, sub, index, index2)


@njit()
def unit_pair(
    key: NDArray[np.uint64], tick: int, source: int, sub: int, index: int, index2: int
) -> tuple[float, float]:
    """Two independent uniforms on [0, 1), 53 random bits each."""
    return _unit_pair(key, tick, source, sub, index, index2)


@njit()
def philox_block(
    c0: int, c1: int, c2: int, c3: int, k0: int, k1: int
) -> tuple[np.uint64, np.uint64, np.uint64, np.uint64]:
    """Philox4x32-10 on plain integers (for the known-answer tests)."""
    return philox(
        np.uint64(c0), np.uint64(c1), np.uint64(c2), np.uint64(c3), np.uint64(k0), np.uint64(k1)
    )
