"""Prototype: the tick's transcendental functions as fixed polynomials in plain arithmetic.

    python benchmarks/poly_transcendentals.py [--n 1000000] [--blocks 5]

The engine's per-robot body calls the C library's ``sin``, ``cos``, ``atan2``, ``log`` and
``sqrt`` about sixty times per robot-step (docs/benchmarks.md), and LLVM cannot vectorise
a loop that calls libm. Written as range reduction plus a polynomial, in ``+ - * /``,
``floor``, ``sqrt`` and ``frexp``/``ldexp`` only, the same functions are loops LLVM can
vectorise, and give the same bits on any IEEE-754 machine (no C library involved).

This script measures, in compiled loops over ``--n`` arguments (numba, no fastmath):

* nanoseconds per call of each libm function and of its polynomial stand-in, in a loop
  over arrays (where the polynomial may be vectorised) and for the sine/cosine pair;
* the largest error of each stand-in against libm over those arguments, in units in the
  last place (ulp) of the libm result.

The polynomials are fitted here (numpy's Chebyshev least squares on many nodes, then
converted to monomials), not taken from anywhere: sin and cos on [-pi/4, pi/4] after a
three-part Cody-Waite reduction by pi/2; atan on [0, tan(pi/8)] after folding the plane
into the first octant (atan2) and one step of atan(x) = pi/4 + atan((x - 1) / (x + 1));
log through frexp and log(m) = 2 atanh((m - 1) / (m + 1)) on m in [sqrt(1/2), sqrt(2)).
"""

from __future__ import annotations

import argparse
import math
import time

import numba
import numpy as np


def _fit(g, half: float, terms: int) -> np.ndarray:
    """Coefficients c of g(x) ~ sum c_k x^(2k) on [0, half], least squares in the
    relative error over Chebyshev-spaced t = x^2 (powers of t directly: a small
    interval keeps them well conditioned)."""
    t = (1 - np.cos(np.linspace(0.0, np.pi, 20001))) / 2 * half * half
    v = g(np.sqrt(t))
    fit = np.polynomial.polynomial.Polynomial.fit(t, v, terms - 1, w=1 / np.abs(v),
                                                  domain=[0, half * half], window=[0, half * half])
    return np.asarray(fit.coef, dtype=float)


def _odd_fit(f, half: float, terms: int) -> np.ndarray:
    """f odd: f(x) ~ x * sum c_k x^(2k)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return _fit(lambda x: np.where(x > 0, f(x) / np.where(x > 0, x, 1.0), 1.0), half, terms)


def _even_fit(f, half: float, terms: int) -> np.ndarray:
    """f even: f(x) ~ sum c_k x^(2k)."""
    return _fit(f, half, terms)


SIN = _odd_fit(np.sin, math.pi / 4, 8)
COS = _even_fit(np.cos, math.pi / 4, 9)
ATAN = _odd_fit(np.arctan, math.tan(math.pi / 8), 11)
ATANH = _odd_fit(np.arctanh, 3 - 2 * math.sqrt(2), 9)  # s = (m-1)/(m+1), |s| <= 0.1716
# pi/2 in three parts: the first two with trailing zero bits, so k * part is exact
_P1 = float(np.float64(np.float32(math.pi / 2)))
_P2 = float(np.float64(np.float32(math.pi / 2 - _P1)))
# pi/2 = math.pi/2 + 6.123233995736766e-17 (the double nearest pi/2, then the rest)
_P3 = (math.pi / 2 - _P1 - _P2) + 6.123233995736766e-17
_LN2 = math.log(2.0)


@numba.njit(inline="always")
def _horner(c, t):
    acc = c[len(c) - 1]
    for k in range(len(c) - 2, -1, -1):
        acc = acc * t + c[k]
    return acc


@numba.njit(inline="always")
def poly_sincos(x, s_c, c_c):
    k = math.floor(x * (2.0 / math.pi) + 0.5)
    r = ((x - k * _P1) - k * _P2) - k * _P3
    t = r * r
    s = r * _horner(s_c, t)
    c = _horner(c_c, t)
    q = int(k) & 3
    # quadrant: (sin, cos) = (s, c), (c, -s), (-s, -c), (-c, s)
    sn = s if q == 0 else (c if q == 1 else (-s if q == 2 else -c))
    cs = c if q == 0 else (-s if q == 1 else (-c if q == 2 else s))
    return sn, cs


@numba.njit(inline="always")
def poly_atan2(y, x, a_c):
    ax, ay = abs(x), abs(y)
    swap = ay > ax
    num = ax if swap else ay
    den = ay if swap else ax
    z = num / den if den > 0 else 0.0
    big = z > 0.41421356237309503
    z2 = (z - 1.0) / (z + 1.0) if big else z
    a = z2 * _horner(a_c, z2 * z2)
    a = a + math.pi / 4 if big else a
    a = math.pi / 2 - a if swap else a
    a = math.pi - a if x < 0 else a
    return -a if y < 0 else a


@numba.njit(inline="always")
def poly_log(v, h_c):
    m, e = math.frexp(v)  # v = m 2^e, m in [0.5, 1)
    if m < 0.7071067811865476:
        m *= 2.0
        e -= 1
    s = (m - 1.0) / (m + 1.0)
    return 2.0 * s * _horner(h_c, s * s) + e * _LN2


@numba.njit
def _loop_libm_sincos(x, out):
    for i in range(len(x)):
        out[i] = math.sin(x[i]) + math.cos(x[i])


@numba.njit
def _loop_poly_sincos(x, out, s_c, c_c):
    for i in range(len(x)):
        s, c = poly_sincos(x[i], s_c, c_c)
        out[i] = s + c


@numba.njit
def _loop_libm_atan2(y, x, out):
    for i in range(len(x)):
        out[i] = math.atan2(y[i], x[i])


@numba.njit
def _loop_poly_atan2(y, x, out, a_c):
    for i in range(len(x)):
        out[i] = poly_atan2(y[i], x[i], a_c)


@numba.njit
def _loop_libm_log(x, out):
    for i in range(len(x)):
        out[i] = math.log(x[i])


@numba.njit
def _loop_poly_log(x, out, h_c):
    for i in range(len(x)):
        out[i] = poly_log(x[i], h_c)


@numba.njit
def _loop_libm_hypot(y, x, out):
    for i in range(len(x)):
        out[i] = math.hypot(x[i], y[i])


@numba.njit
def _loop_sqrt(y, x, out):
    for i in range(len(x)):
        out[i] = math.sqrt(x[i] * x[i] + y[i] * y[i])


@numba.njit
def _each_poly(x, y, sin_o, cos_o, at_o, lg_o, s_c, c_c, a_c, h_c):
    for i in range(len(x)):
        sin_o[i], cos_o[i] = poly_sincos(x[i], s_c, c_c)
        at_o[i] = poly_atan2(y[i], x[i], a_c)
        lg_o[i] = poly_log(abs(x[i]) + 1e-300, h_c)


def _best(fn, blocks: int) -> float:
    """Best of ``blocks`` runs in CPU seconds of this process (on a shared machine the
    wall clock mostly measures the others)."""
    best = math.inf
    for _ in range(blocks):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def _ulp(got: np.ndarray, want: np.ndarray) -> str:
    """Largest error in ulp of the libm result where that is at least 1e-3 in size, and
    the largest absolute error anywhere (near a zero of sin or cos the three-part
    reduction by pi/2 leaves an absolute error of about k 1e-17, many ulp of a tiny
    result)."""
    big = np.abs(want) >= 1e-3
    ulp = float(np.max(np.abs(got - want)[big] / np.spacing(np.abs(want[big]))))
    return f"{ulp:.1f} ulp, {float(np.max(np.abs(got - want))):.1e} absolute"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--blocks", type=int, default=5)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    n = args.n
    ang = rng.uniform(-50.0, 50.0, n)  # the angles of a tick: bearings, headings, sums
    x, y = rng.normal(size=n), rng.normal(size=n)
    pos = rng.uniform(1e-12, 1.0, n)  # Box-Muller's uniform
    out = np.empty(n)
    sin_o, cos_o, at_o, lg_o = (np.empty(n) for _ in range(4))
    _each_poly(ang, y, sin_o, cos_o, at_o, lg_o, SIN, COS, ATAN, ATANH)
    print(f"largest error against libm over {n:,} arguments:")
    print(f"  sin {_ulp(sin_o, np.sin(ang))}; cos {_ulp(cos_o, np.cos(ang))} (|x| <= 50)")
    _each_poly(x, y, sin_o, cos_o, at_o, lg_o, SIN, COS, ATAN, ATANH)
    print(f"  atan2 {_ulp(at_o, np.arctan2(y, x))} (normal x, y)")
    _each_poly(pos, y, sin_o, cos_o, at_o, lg_o, SIN, COS, ATAN, ATANH)
    print(f"  log {_ulp(lg_o, np.log(pos + 1e-300))} (x in (0, 1])")
    cases = [
        ("sin + cos", lambda: _loop_libm_sincos(ang, out),
         lambda: _loop_poly_sincos(ang, out, SIN, COS)),
        ("atan2", lambda: _loop_libm_atan2(y, x, out),
         lambda: _loop_poly_atan2(y, x, out, ATAN)),
        ("log", lambda: _loop_libm_log(pos, out), lambda: _loop_poly_log(pos, out, ATANH)),
        ("hypot / sqrt(x*x+y*y)", lambda: _loop_libm_hypot(y, x, out),
         lambda: _loop_sqrt(y, x, out)),
    ]
    print(f"CPU ns per element, compiled loop over {n:,}, best of {args.blocks}:")
    for name, libm, poly in cases:
        libm(), poly()  # compiled
        a, b = _best(libm, args.blocks) / n * 1e9, _best(poly, args.blocks) / n * 1e9
        print(f"  {name:<22} libm {a:6.2f}   plain arithmetic {b:6.2f}   ({a / b:.1f}x)")


if __name__ == "__main__":
    main()
