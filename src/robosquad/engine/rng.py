"""Counter-based random numbers: Philox4x32-10, keyed by seed, addressed by use.

Every random number of a run is a pure function of

    (seed, tick, noise source, sub-draw, index, second index)

so a robot's noise does not depend on how many replicas share a batch, on the
order in which robots are processed, or on the number of threads. The seed is
turned into the 64-bit Philox key with ``numpy.random.SeedSequence`` (stable
across numpy versions, any size of integer seed). One Philox block gives four
32-bit words: two doubles on [0, 1) with 53 random bits each, then either two
uniforms on [-1, 1) or two standard normals (Box-Muller, its cosine and sine of
2 pi w in plain arithmetic: :func:`turn_cos_sin`). The counter layout:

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
_INV53 = 1.0 / 9007199254740992.0  # 2**-53
# Box-Muller's cos and sin of 2 pi w (w a multiple of 2**-53 in [0, 1)): 4 w = q + f
# exactly, q the nearest integer, |f| <= 1/2, so the angle is q quarter turns plus
# pi/2 f with no reduction error; sin(pi/2 f) / f and cos(pi/2 f) as Taylor series in
# f*f, each coefficient the exact rational (pi/2)**k / k! (pi to 60 digits) rounded
# once; the terms left out are below 0.03 ulp. Within 2 ulp of the exact values, the
# zeros included (libm's cos(2 pi w) rounds 2 pi w first: up to 6e-16 off)
(_Q0, _Q1, _Q2, _Q3, _Q4, _Q5, _Q6, _Q7, _Q8) = (
    1.5707963267948966, -0.6459640975062463, 0.07969262624616705, -0.004681754135318688,
    0.00016044118478735983, -3.598843235212085e-06, 5.692172921967927e-08,
    -6.688035109811468e-10, 6.0669357311061955e-12)
(_R0, _R1, _R2, _R3, _R4, _R5, _R6, _R7, _R8) = (
    1.0, -1.2337005501361697, 0.25366950790104803, -0.02086348076335296,
    0.0009192602748394266, -2.5202042373060607e-05, 4.710874778818172e-07,
    -6.386603083791852e-09, 6.565963114979473e-11)
_ROUND = 6755399441055744.0  # (t + 1.5 2**52) - 1.5 2**52: t to the nearest integer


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
def turn_cos_sin(w: float) -> tuple[float, float]:
    """(cos 2 pi w, sin 2 pi w) of a 53-bit uniform w in plain arithmetic (see the
    coefficients above): the quarter turn picked with no branch (the draws' quadrants
    are random). About a third of the C library's ``sincos`` of 2 pi w in the draws;
    the reference computes the same operations (``robosquad.reference.rng``)."""
    t = 4.0 * w
    q = (t + _ROUND) - _ROUND
    f = t - q
    z = f * f
    z2 = z * z
    z4 = z2 * z2
    s = f * _Q0 + (f * z) * ((_Q1 + z * _Q2) + z2 * (_Q3 + z * _Q4)
                             + z4 * ((_Q5 + z * _Q6) + z2 * (_Q7 + z * _Q8)))
    c = _R0 + z * ((_R1 + z * _R2) + z2 * (_R3 + z * _R4)
                   + z4 * ((_R5 + z * _R6) + z2 * (_R7 + z * _R8)))
    k = int(q)
    odd = (k & 1) == 1
    a = s if odd else c
    b = c if odd else s
    return a * (1.0 - 2.0 * (((k + 1) >> 1) & 1)), b * (1.0 - 2.0 * ((k >> 1) & 1))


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
    c, s = turn_cos_sin(w)
    return r * c, r * s


@njit(inline="always")
def normal_first(
    key: NDArray[np.uint64], tick: int, source: int, sub: int, index: int, index2: int
) -> float:
    """The first normal of :func:`normal_pair`, the same bits (a draw that uses one
    normal of its block: the compass, the odometry's theta)."""
    u, w = _unit_pair(key, tick, source, sub, index, index2)
    c, _ = turn_cos_sin(w)
    return math.sqrt(-2.0 * math.log(1.0 - u)) * c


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



@njit(_nrt=False)
def draw_units(
    k0: np.uint64, k1: np.uint64, tick: int, source: int, sub: int, first: int,
    u: NDArray[np.float64], w: NDArray[np.float64]
) -> None:
    """:func:`unit_pair` of (tick, source, sub, first + q, 0) into ``u[q]``, ``w[q]`` for
    every q of ``u``, the same bits, in a loop of integer Philox rounds and exact
    conversions that LLVM vectorises (a block of robots' or edges' draws at once, for
    the tick to read; a pure function of its counter, so that a draw made and not read
    changes nothing)."""
    c0 = np.uint64(tick) & _MASK
    c1 = ((np.uint64(source) << np.uint64(24)) | np.uint64(sub)) & _MASK
    c3 = np.uint64(0)
    for q in range(u.shape[0]):
        a, b, c, d = philox(c0, c1, np.uint64(first + q) & _MASK, c3, k0, k1)
        u[q] = float((a >> np.uint64(5)) * np.uint64(67108864) + (b >> np.uint64(6))) * _INV53
        w[q] = float((c >> np.uint64(5)) * np.uint64(67108864) + (d >> np.uint64(6))) * _INV53


@njit(_nrt=False)
def units_to_normals(
    u: NDArray[np.float64], w: NDArray[np.float64], s: NDArray[np.float64]
) -> None:
    """Box-Muller in place on :func:`draw_units`' u and w (``s`` a spare of their
    length): the two normals of :func:`normals` into u and w, the same operations in the
    same order. The turn's cosine and sine first, in a loop LLVM vectorises; then the
    radius, whose ``log`` is the C library's."""
    for q in range(u.shape[0]):
        c, sn = turn_cos_sin(w[q])
        w[q] = c
        s[q] = sn
    for q in range(u.shape[0]):
        r = math.sqrt(-2.0 * math.log(1.0 - u[q]))
        u[q] = r * w[q]
        w[q] = r * s[q]
