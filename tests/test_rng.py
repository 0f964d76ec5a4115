"""The counter-based random numbers: engine (numba) and reference (plain Python).

Both Philox4x32-10 implementations must reproduce the Random123 known-answer
vectors, and the engine's normals and uniforms must equal the reference's, bit
for bit, at any address (seed, tick, source, sub-draw, index, second index).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosquad.engine import rng as engine_rng
from robosquad.reference import rng as reference_rng

M32 = 0xFFFFFFFF

# Random123 kat_vectors, philox4x32_10: (counter, key, result)
KAT = [
    ((0, 0, 0, 0), (0, 0), (0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8)),
    ((M32, M32, M32, M32), (M32, M32), (0x408F276D, 0x41C83B0E, 0xA20BC7C6, 0x6D5451FD)),
    ((0x243F6A88, 0x85A308D3, 0x13198A2E, 0x03707344), (0xA4093822, 0x299F31D0),
     (0xD16CFE09, 0x94FDCCEB, 0x5001E420, 0x24126EA1)),
]


@pytest.mark.parametrize(("ctr", "key", "want"), KAT, ids=["zeros", "ones", "pi"])
def test_philox_known_answers(ctr, key, want):
    assert tuple(int(w) for w in engine_rng.philox_block(*ctr, *key)) == want
    assert reference_rng.philox4x32(ctr, key) == want


def test_sources_and_keys_agree():
    assert engine_rng.SOURCES == reference_rng.SOURCES
    assert sorted(engine_rng.SOURCES.values()) == list(range(1, 7))
    for seed in (0, 1, 7, 2**32 - 1, 2**32, 2**63 - 1, 2**64 + 5, 10**30):
        k = engine_rng.seed_key(seed)
        assert k == reference_rng.key_of(seed)
        assert all(0 <= w <= M32 for w in k)
        assert engine_rng.seed_keys([seed])[0].tolist() == list(k)
    assert engine_rng.seed_key(1) != engine_rng.seed_key(2)


def random_addresses(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    out = []
    for q in range(n):
        key = (int(rng.integers(0, 2**32)), int(rng.integers(0, 2**32)))
        if q % 4 == 0:  # small addresses, as runs use them
            addr = (int(rng.integers(0, 5000)), int(rng.integers(1, 7)), int(rng.integers(0, 2)),
                    int(rng.integers(0, 100)), int(rng.integers(0, 100)))
        else:  # anywhere in the counter space
            addr = (int(rng.integers(0, 2**32)), int(rng.integers(0, 256)),
                    int(rng.integers(0, 2**24)), int(rng.integers(0, 2**32)),
                    int(rng.integers(0, 2**32)))
        out.append((key, addr))
    return out


def by_the_docs(key, tick, source, sub, index, index2):
    """The documented scheme, from the (known-answer checked) block function: counter
    (tick, source << 24 | sub, index, index2); two 53-bit doubles from the block."""
    a, b, c, d = reference_rng.philox4x32((tick, (source << 24) | sub, index, index2), key)
    u = ((a >> 5) * 2**26 + (b >> 6)) * 2.0**-53
    w = ((c >> 5) * 2**26 + (d >> 6)) * 2.0**-53
    return u, w


def test_normals_and_uniforms_agree_bit_for_bit():
    us, zs = [], []
    for key, (tick, source, sub, index, index2) in random_addresses(3000):
        kk = np.array(key, dtype=np.uint64)
        e_n = engine_rng.normal_pair(kk, tick, source, sub, index, index2)
        r_n = reference_rng.normal_pair(key, tick, source, sub, index, index2)
        e_u = engine_rng.uniform_pair(kk, tick, source, sub, index, index2)
        r_u = reference_rng.uniform_pair(key, tick, source, sub, index, index2)
        assert e_n == r_n, (key, tick, source, sub, index, index2)
        assert e_u == r_u, (key, tick, source, sub, index, index2)
        u, w = by_the_docs(key, tick, source, sub, index, index2)
        assert r_u == (2.0 * u - 1.0, 2.0 * w - 1.0)
        r = math.sqrt(-2.0 * math.log(1.0 - u))
        # Box-Muller; the cosine and sine of 2 pi w in plain arithmetic, within a few
        # ulp of the C library's (which rounds 2 pi w first)
        assert r_n == (r * reference_rng.turn_cos_sin(w)[0], r * reference_rng.turn_cos_sin(w)[1])
        assert abs(r_n[0] - r * math.cos(2.0 * math.pi * w)) <= 1e-15 * max(r, 1.0)
        assert abs(r_n[1] - r * math.sin(2.0 * math.pi * w)) <= 1e-15 * max(r, 1.0)
        us.extend(r_u)
        zs.extend(r_n)
    # and they look like what they claim to be
    us, zs = np.array(us), np.array(zs)
    assert us.min() >= -1.0 and us.max() < 1.0
    assert abs(us.mean()) < 0.03 and abs(us.var() - 1 / 3) < 0.02
    assert abs(zs.mean()) < 0.04 and abs(zs.var() - 1.0) < 0.06
    assert np.isfinite(zs).all()


def test_every_address_field_matters():
    """Changing any one field of the address (or the key) changes the numbers."""
    key = reference_rng.key_of(3)
    base = (10, reference_rng.OBSTACLE_SENSOR, 0, 4, 7)
    ref = reference_rng.normal_pair(key, *base)
    for pos in range(5):
        addr = list(base)
        addr[pos] += 1
        assert reference_rng.normal_pair(key, *addr) != ref, pos
    assert reference_rng.normal_pair(reference_rng.key_of(4), *base) != ref


@pytest.mark.skipif(np.finfo(np.longdouble).nmant < 63, reason="needs an 80-bit long double")
def test_turn_cos_sin_within_two_ulp_of_the_exact_values():
    """Box-Muller's (cos, sin) of 2 pi w, w = k 2**-53: the engine's and the reference's
    the same bits, within 2 ulp of 2 pi w's exact cosine and sine (absolute 2**-53 by
    the zeros), at random w and at every quarter turn's edges."""
    rng = np.random.default_rng(5)
    k = rng.integers(0, 2**53, 20_000, dtype=np.int64)
    edges = np.array([0, 1, 2**51, 2**52, 3 * 2**51, 2**53 - 1], dtype=np.int64)
    k = np.concatenate([k, (edges[:, None] + np.arange(-3, 4)).ravel() % 2**53,
                        np.arange(2**51 - 2**40, 2**51 + 2**40, 2**37)])
    w = k.astype(float) * 2.0**-53
    assert np.array_equal(w * 2.0**53, k.astype(float))
    got = np.array([reference_rng.turn_cos_sin(float(x)) for x in w])
    eng = np.array([engine_rng.turn_cos_sin(float(x)) for x in w[:2000]])
    assert np.array_equal(got[:2000], eng)
    pi = np.longdouble("3.14159265358979323846264338327950288")
    a = 2 * pi * w.astype(np.longdouble)
    for j, f in ((0, np.cos), (1, np.sin)):
        exact = f(a)
        err = np.abs(got[:, j] - exact) / np.maximum(np.spacing(np.abs(exact.astype(float))),
                                                     2.0**-53)
        assert float(err.max()) <= 2.0, (j, float(err.max()))
