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


# sin(pi/2 f) / f and cos(pi/2 f) in powers of f*f: (pi/2)**k / k!, pi to 60 digits,
# each rounded once (the engine's coefficients, robosquad.engine.rng)
_SIN_Q = (1.5707963267948966, -0.6459640975062463, 0.07969262624616705,
          -0.004681754135318688, 0.00016044118478735983, -3.598843235212085e-06,
          5.692172921967927e-08, -6.688035109811468e-10, 6.0669357311061955e-12)
_COS_Q = (1.0, -1.2337005501361697, 0.25366950790104803, -0.02086348076335296,
          0.0009192602748394266, -2.5202042373060607e-05, 4.710874778818172e-07,
          -6.386603083791852e-09, 6.565963114979473e-11)


def turn_cos_sin(w: float) -> tuple[float, float]:
    """(cos 2 pi w, sin 2 pi w) for w a multiple of 2**-53 in [0, 1), as the compiled
    engine computes it (the same operations in the same order, each correctly rounded,
    so the same bits): 4 w = q + f exactly (q the nearest integer, |f| <= 1/2), the
    angle q quarter turns plus pi/2 f; cos and sin of pi/2 f by their Taylor series
    (the terms left out below 0.03 ulp), then turned by the q quarter turns."""
    t = 4.0 * w
    q = (t + 6755399441055744.0) - 6755399441055744.0  # the nearest integer
    f = t - q
    z = f * f
    z2 = z * z
    z4 = z2 * z2
    q0, q1, q2, q3, q4, q5, q6, q7, q8 = _SIN_Q
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = _COS_Q
    s = f * q0 + (f * z) * ((q1 + z * q2) + z2 * (q3 + z * q4)
                            + z4 * ((q5 + z * q6) + z2 * (q7 + z * q8)))
    c = r0 + z * ((r1 + z * r2) + z2 * (r3 + z * r4) + z4 * ((r5 + z * r6) + z2 * (r7 + z * r8)))
    k = int(q)
    if k & 1:  # cos(x + pi/2) = -sin x, sin(x + pi/2) = cos x
        c, s = s, c
    cos_sign = -1.0 if ((k + 1) >> 1) & 1 else 1.0
    sin_sign = -1.0 if (k >> 1) & 1 else 1.0
    return c * cos_sign, s * sin_sign


def normal_pair(key, tick, source, sub, index, index2=0) -> tuple[float, float]:
    """Two independent standard normals (Box-Muller on one block; the cosine and sine
    of the angle by :func:`turn_cos_sin`)."""
    u, w = _units(key, tick, source, sub, index, index2)
    r = math.sqrt(-2.0 * math.log(1.0 - u))
    c, s = turn_cos_sin(w)
    return r * c, r * s


def uniform_pair(key, tick, source, sub, index, index2=0) -> tuple[float, float]:
    """Two independent uniforms on [-1, 1), as 2 U[0, 1) - 1."""
    u, w = _units(key, tick, source, sub, index, index2)
    return 2.0 * u - 1.0, 2.0 * w - 1.0


def unit_pair(key, tick, source, sub, index, index2=0) -> tuple[float, float]:
    """Two independent uniforms on [0, 1), 53 random bits each."""
    return _units(key, tick, source, sub, index, index2)
