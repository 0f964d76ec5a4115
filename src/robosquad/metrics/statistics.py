"""Intervals over seeds: a mean and its confidence interval, for comparing runs.

Shared by the front ends that compare controllers or parameter sets over common
seeds (``robosquad compare``, ``robosquad tune``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class Interval:
    n: int
    mean: float | None
    lo: float | None
    hi: float | None

    @property
    def excludes_zero(self) -> bool:
        return self.lo is not None and self.hi is not None and (self.lo > 0 or self.hi < 0)


def interval(
    x: Sequence[float] | np.ndarray,
    *,
    confidence: float = 0.95,
    method: str = "t",
    samples: int = 2000,
    seed: int = 0,
) -> Interval:
    """Mean of the finite values of ``x`` and its ``confidence`` interval (t or bootstrap);
    no interval (None) with fewer than two values."""
    v = np.asarray(x, dtype=float)
    v = v[np.isfinite(v)]
    n = int(v.size)
    if n == 0:
        return Interval(0, None, None, None)
    mean = float(v.mean())
    if n < 2:
        return Interval(n, mean, None, None)
    if method == "t":
        sd = float(v.std(ddof=1))
        half = float(stats.t.ppf(0.5 + confidence / 2, n - 1)) * sd / math.sqrt(n)
        return Interval(n, mean, mean - half, mean + half)
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, n, size=(samples, n))].mean(axis=1)
    lo, hi = np.quantile(means, [0.5 - confidence / 2, 0.5 + confidence / 2])
    return Interval(n, mean, float(lo), float(hi))
