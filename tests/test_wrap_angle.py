"""The engine's wrap_angle against Python's ``(a + pi) % (2 pi) - pi`` (what the
reference computes), bit for bit, signed zeros included, at the edges of its fast path
(one and two turns either side) and beyond it."""

from __future__ import annotations

import math

import numpy as np

from robosquad.engine.kernels import TWO_PI, wrap_angle


def _python(a: float) -> float:
    return (a + math.pi) % TWO_PI - math.pi


def _edges() -> list[float]:
    out = [0.0, -0.0, math.pi, -math.pi, 5e-324, -5e-324, 1e-300, -1e-300]
    for turns in (-3, -2, -1, 0, 1, 2, 3):
        for base in (turns * TWO_PI - math.pi, turns * TWO_PI, turns * TWO_PI + math.pi):
            v = base
            for _ in range(4):  # a few ulp either side
                out += [v, -v]
                v = math.nextafter(v, math.inf)
            v = base
            for _ in range(4):
                v = math.nextafter(v, -math.inf)
                out += [v, -v]
    return out


def test_wrap_angle_is_python_modulo_bit_for_bit():
    rng = np.random.default_rng(2)
    values = np.concatenate([
        rng.uniform(-4 * math.pi, 4 * math.pi, 50_000),  # the fast path and its edges
        rng.uniform(-1e6, 1e6, 2_000), np.array(_edges()),
        np.array([1e300, -1e300, math.inf, -math.inf]),
    ])
    for a in values.tolist():
        got, want = wrap_angle(a), _python(a)
        assert np.float64(got).view(np.int64) == np.float64(want).view(np.int64), a
        assert -math.pi <= got <= math.pi or not math.isfinite(a), a  # pi: a rounding
    assert math.isnan(wrap_angle(math.nan))
    assert math.isnan(wrap_angle(math.inf))
