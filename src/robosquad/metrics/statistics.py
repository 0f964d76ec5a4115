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
    """Mean of the finite values of ``x`` and its ``confidence`` interval; no interval
    (None) with fewer than two values.

    ``method="t"``: Student's t, ``mean +- t_{(1+conf)/2, n-1} sd / sqrt(n)``
    (``scipy.stats.t``). ``method="bootstrap"``: ``scipy.stats.bootstrap`` of the mean,
    its percentile method over ``samples`` resamples of the values, drawn by a
    generator seeded with ``seed`` (the same values and seed give the same interval).
    """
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
    if method != "bootstrap":
        raise ValueError(f"interval: method must be 't' or 'bootstrap', got {method!r}")
    res = stats.bootstrap((v,), np.mean, confidence_level=confidence, n_resamples=samples,
                          method="percentile", vectorized=True,
                          random_state=np.random.default_rng(seed))
    ci = res.confidence_interval
    return Interval(n, mean, float(ci.low), float(ci.high))
