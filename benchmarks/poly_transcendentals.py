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

The second part (``--second``) measures the versions tried in the engine's tick
(docs/benchmarks.md, "A route past the libm bound"): the Box-Muller turn cos/sin(2 pi w) of
a 53-bit w with the quarter turns taken off exactly (no reduction error at all), and a
general sin/cos pair with a three-part reduction by pi/2; both with Taylor coefficients
rounded once from exact rationals (the first terms left out are under 0.03 ulp on
|r| <= pi/4), the leading term apart and the rest in Estrin's scheme, the quadrant picked
with no branch. It prints their largest error against long double and, against libm's
``sincos``, the time per call both in a loop of independent calls (which LLVM may
vectorise) and in a dependent chain (the latency that a scalar tick sees).
"""

from __future__ import annotations

import argparse
import math
import time
from fractions import Fraction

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


# ------------------------------------------------------------------ second generation
_PI = Fraction("3.14159265358979323846264338327950288419716939937510582097494459")


def _terms(scale: Fraction, odd: bool) -> tuple[float, ...]:
    """The nine Taylor coefficients of sin(scale r) / r (odd) or cos(scale r) in r^2."""
    return tuple(float((-1) ** k * scale ** (2 * k + int(odd)) / math.factorial(2 * k + int(odd)))
                 for k in range(9))


def _split(value: Fraction, bits: int) -> float:
    """``value`` rounded to ``bits`` significant bits (so small multiples are exact)."""
    e = math.floor(math.log2(float(value)))
    q = Fraction(2) ** (bits - 1 - e)
    return float(Fraction(round(value * q)) / q)


_Q0, _Q1, _Q2, _Q3, _Q4, _Q5, _Q6, _Q7, _Q8 = _terms(_PI / 2, True)  # sin(pi/2 f) / f
_R0, _R1, _R2, _R3, _R4, _R5, _R6, _R7, _R8 = _terms(_PI / 2, False)  # cos(pi/2 f)
_S0, _S1, _S2, _S3, _S4, _S5, _S6, _S7, _S8 = _terms(Fraction(1), True)
_C0, _C1, _C2, _C3, _C4, _C5, _C6, _C7, _C8 = _terms(Fraction(1), False)
_H1 = _split(_PI / 2, 33)  # pi/2 in three parts: k * _H1, k * _H2 exact for |k| < 2**20
_H2 = _split(_PI / 2 - Fraction(_H1), 33)
_H3 = float(_PI / 2 - Fraction(_H1) - Fraction(_H2))
_TWO_OVER_PI = float(2 / _PI)
_ROUND = 6755399441055744.0  # (y + 1.5 2**52) - 1.5 2**52: y to the nearest integer


@numba.njit(inline="always")
def _quarter(k, c, s):
    """(cos, sin) of k quarter turns plus the angle of (c, s), with no branch."""
    odd = (k & 1) == 1
    a = s if odd else c
    b = c if odd else s
    return a * (1.0 - 2.0 * (((k + 1) >> 1) & 1)), b * (1.0 - 2.0 * ((k >> 1) & 1))


@numba.njit(inline="always")
def turn_cos_sin(w):
    """(cos, sin) of 2 pi w, w a multiple of 2**-53 in [0, 1): 4 w = q + f exactly."""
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
    return _quarter(int(q), c, s)


@numba.njit(inline="always")
def cos_sin(x):
    """(cos x, sin x) for |x| <= 1e5 (the C library beyond, and for non-finite x)."""
    if not abs(x) <= 1.0e5:
        return math.cos(x), math.sin(x)
    k = (x * _TWO_OVER_PI + _ROUND) - _ROUND
    r = ((x - k * _H1) - k * _H2) - k * _H3
    z = r * r
    z2 = z * z
    z4 = z2 * z2
    s = r + (r * z) * ((_S1 + z * _S2) + z2 * (_S3 + z * _S4)
                       + z4 * ((_S5 + z * _S6) + z2 * (_S7 + z * _S8)))
    c = _C0 + z * ((_C1 + z * _C2) + z2 * (_C3 + z * _C4)
                   + z4 * ((_C5 + z * _C6) + z2 * (_C7 + z * _C8)))
    return _quarter(int(k), c, s)


@numba.njit
def _each2(x, w, o):
    for i in range(len(x)):
        o[i, 0], o[i, 1] = cos_sin(x[i])
        o[i, 2], o[i, 3] = turn_cos_sin(w[i])


@numba.njit
def _thr_libm(x, out):
    for i in range(len(x)):
        out[i] = math.cos(x[i]) + math.sin(x[i])


@numba.njit
def _thr_pair(x, out):
    for i in range(len(x)):
        c, s = cos_sin(x[i])
        out[i] = c + s


@numba.njit
def _lat_libm(x0, n):
    a = x0
    for _ in range(n):
        a = math.cos(a) * 3.0 + math.sin(a)
    return a


@numba.njit
def _lat_pair(x0, n):
    a = x0
    for _ in range(n):
        c, s = cos_sin(a)
        a = c * 3.0 + s
    return a


@numba.njit
def _thr_normal_libm(u, w, out):
    for i in range(len(u)):
        r = math.sqrt(-2.0 * math.log(1.0 - u[i]))
        out[i] = r * math.cos(2.0 * math.pi * w[i]) + r * math.sin(2.0 * math.pi * w[i])


@numba.njit
def _thr_normal_turn(u, w, out):
    for i in range(len(u)):
        r = math.sqrt(-2.0 * math.log(1.0 - u[i]))
        c, s = turn_cos_sin(w[i])
        out[i] = r * c + r * s


@numba.njit
def _lat_normal_libm(u, n):
    a = 0.3
    for i in range(n):
        w = (a * 1e-3 + u[i]) % 1.0
        a = math.cos(2.0 * math.pi * w) * 3.0 + math.sin(2.0 * math.pi * w)
    return a


@numba.njit
def _lat_normal_turn(u, n):
    a = 0.3
    for i in range(n):
        w = (a * 1e-3 + u[i]) % 1.0
        c, s = turn_cos_sin(w)
        a = c * 3.0 + s
    return a


def _ulp_exact(got: np.ndarray, want: np.ndarray) -> float:
    """Largest error in ulp of the exact (long double) value, zeros' neighbours included."""
    exact = want.astype(np.float64)
    err = np.abs(got.astype(np.longdouble) - want).astype(np.float64)
    return float((err / np.maximum(np.spacing(np.abs(exact)), 5e-324)).max())


def second(n: int, blocks: int) -> None:
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.uniform(-4.0, 4.0, n // 2), rng.uniform(-60.0, 60.0, n // 2)])
    k = rng.integers(0, 2**53, n)
    edges = (np.arange(9)[:, None] * 2**50 + np.arange(-64, 65)[None, :]).ravel()
    k[: edges.size] = np.clip(edges, 0, 2**53 - 1)
    w = k.astype(np.float64) * 2.0**-53
    o = np.empty((n, 4))
    _each2(x, w, o)
    xl = x.astype(np.longdouble)
    t = 4.0 * w
    q = np.floor(t + 0.5)
    f = (t - q).astype(np.longdouble) * (np.longdouble(np.pi) / 2
                                         + np.longdouble(6.123233995736766e-17))
    quarter = [(q.astype(np.int64) & 3) == j for j in range(4)]
    tc = np.select(quarter, [np.cos(f), -np.sin(f), -np.cos(f), np.sin(f)])
    ts = np.select(quarter, [np.sin(f), np.cos(f), -np.sin(f), -np.cos(f)])
    want_c, want_s = np.cos(xl), np.sin(xl)
    bc, bs = np.abs(want_c) >= 1e-3, np.abs(want_s) >= 1e-3
    absolute = float(np.abs(o[:, :2] - np.stack([want_c, want_s], -1)).max())
    print(f"largest error against long double over {n:,} arguments:")
    print(f"  cos_sin: cos {_ulp_exact(o[bc, 0], want_c[bc]):.2f} ulp, sin "
          f"{_ulp_exact(o[bs, 1], want_s[bs]):.2f} ulp (|value| >= 1e-3), "
          f"{absolute:.1e} absolute")
    print(f"  turn_cos_sin: cos {_ulp_exact(o[:, 2], tc):.2f} ulp, sin "
          f"{_ulp_exact(o[:, 3], ts):.2f} ulp (everywhere: the reduction is exact)")
    lc = np.cos(2.0 * np.pi * w).astype(np.longdouble)
    print(f"  libm's cos(2 pi w), for comparison: {float(np.abs(lc - tc).max()):.1e} absolute "
          "(2 pi w rounded first)")
    out = np.empty(n)
    u = rng.integers(0, 2**53, n).astype(np.float64) * 2.0**-53
    rows = [
        ("sin/cos pair, independent calls", lambda: _thr_libm(x, out), lambda: _thr_pair(x, out)),
        ("sin/cos pair, dependent chain", lambda: _lat_libm(0.3, n), lambda: _lat_pair(0.3, n)),
        ("normal pair, independent calls", lambda: _thr_normal_libm(u, w, out),
         lambda: _thr_normal_turn(u, w, out)),
        ("cos/sin(2 pi w), dependent chain", lambda: _lat_normal_libm(u, n),
         lambda: _lat_normal_turn(u, n)),
    ]
    print(f"CPU ns per call, best of {blocks}:")
    for name, libm, poly in rows:
        libm(), poly()
        a, b = _best(libm, blocks) / n * 1e9, _best(poly, blocks) / n * 1e9
        print(f"  {name:<34} libm {a:6.2f}   plain arithmetic {b:6.2f}   ({a / b:.1f}x)")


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
    ap.add_argument("--second", action="store_true",
                    help="the exact-turn Box-Muller cos/sin and the Estrin pair instead")
    args = ap.parse_args()
    if args.second:
        second(args.n, args.blocks)
        return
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
