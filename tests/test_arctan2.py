"""The tick's atan2 in plain arithmetic (``engine.kernels.arctan2``): the reference's
copy gives the same bits, it is within 2.5 ulp of the exact angle, and the special
arguments are the C library's."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from robosquad.engine.kernels import TAN_PI_8, arctan2
from robosquad.reference.geometry import arctan2 as ref_arctan2


@numba.njit
def _each(y, x, out):
    for k in range(len(x)):
        out[k] = arctan2(y[k], x[k])


def _arguments() -> tuple[np.ndarray, np.ndarray]:
    """Random directions and lengths, every octant's edges (the axes, the diagonals,
    the fold at tan(pi/8)) a few ulp either side, signed zeros, tiny and huge sizes."""
    rng = np.random.default_rng(20)
    n = 40_000
    ys = [rng.normal(size=n), rng.uniform(-1, 1, n) * 10.0 ** rng.uniform(-12, 8, n)]
    xs = [rng.normal(size=n), rng.uniform(-1, 1, n) * 10.0 ** rng.uniform(-12, 8, n)]
    ratio = np.array([0.0, TAN_PI_8, 1.0, 1.0 / TAN_PI_8])
    for step in range(-4, 5):
        r = ratio * (1.0 + step * 2.0**-52)
        for sx in (1.0, -1.0):
            for sy in (1.0, -1.0):
                ys.append(sy * r * 3.7)
                xs.append(np.full(r.shape, sx * 3.7))
                ys.append(np.full(r.shape, sy * 3.7))
                xs.append(sx * r * 3.7)
    special = [0.0, -0.0, 1.0, -1.0, 5e-324, -5e-324, 1e-300, 2e300, -2e300, math.inf,
               -math.inf, math.nan]
    sy, sx = np.meshgrid(special, special)
    ys.append(sy.ravel())
    xs.append(sx.ravel())
    return np.concatenate(ys), np.concatenate(xs)


def test_reference_gives_the_same_bits():
    y, x = _arguments()
    got = np.empty_like(x)
    _each(y, x, got)
    want = np.array([ref_arctan2(float(a), float(b)) for a, b in zip(y, x, strict=True)])
    same = (got.view(np.int64) == want.view(np.int64)) | (np.isnan(got) & np.isnan(want))
    assert same.all(), (y[~same][:5], x[~same][:5], got[~same][:5], want[~same][:5])


def test_special_arguments_are_the_c_librarys():
    y, x = _arguments()
    got = np.empty_like(x)
    _each(y, x, got)
    odd = ~(np.isfinite(x) & np.isfinite(y)) | ((x == 0) & (y == 0)) | (np.abs(x) > 1e300) | (
        np.abs(y) > 1e300)
    want = np.arctan2(y[odd], x[odd])
    assert odd.sum() > 50
    assert np.array_equal(got[odd], want, equal_nan=True)
    assert np.array_equal(np.signbit(got[odd]), np.signbit(want))
    # a zero y keeps its sign, as atan2's does
    assert math.copysign(1.0, ref_arctan2(-0.0, 2.0)) == -1.0
    assert ref_arctan2(-0.0, -2.0) == -math.pi
    assert ref_arctan2(0.0, -2.0) == math.pi


@pytest.mark.skipif(np.finfo(np.longdouble).nmant < 63, reason="needs an 80-bit long double")
def test_within_two_and_a_half_ulp_of_the_exact_angle():
    y, x = _arguments()
    ok = np.isfinite(x) & np.isfinite(y) & ((x != 0) | (y != 0))
    y, x = y[ok], x[ok]
    got = np.empty_like(x)
    _each(y, x, got)
    exact = np.arctan2(y.astype(np.longdouble), x.astype(np.longdouble))
    ulp = np.spacing(np.abs(exact.astype(float)))
    err = np.abs((got.astype(np.longdouble) - exact) / ulp).astype(float)
    assert err.max() <= 2.5, (err.max(), y[err.argmax()], x[err.argmax()])
    assert err.mean() < 0.5
