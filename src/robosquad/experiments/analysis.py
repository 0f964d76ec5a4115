"""Numbers from result rows, shared by the figures: grid means, linear fits, curvature."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from .figure import A, D


def _cells(rows: list[dict[str, Any]], dl: list[float], al: list[float]):
    """(row, i, j) for each row: its cell on the (distance, angle) variance grid."""
    di = {v: i for i, v in enumerate(dl)}
    ai = {v: i for i, v in enumerate(al)}
    for r in rows:
        p = json.loads(r["params"])
        yield r, di[float(p[D])], ai[float(p[A])]


def grid_means(
    rows: list[dict[str, Any]], dl: list[float], al: list[float], col: str
) -> np.ndarray:
    """Mean of ``col`` per grid cell over the seeds (rows without a value left out)."""
    acc = np.zeros((len(dl), len(al)))
    cnt = np.zeros((len(dl), len(al)))
    for r, i, j in _cells(rows, dl, al):
        v = r[col]
        if v is None:
            continue
        acc[i, j] += v
        cnt[i, j] += 1
    return acc / np.maximum(cnt, 1)


def lost_fraction(rows, dl, al, spacing: float) -> np.ndarray:
    """Per cell, the fraction of runs that lost the formation: a follower blind for
    longer than ``lost_after``, or E_ave above one spacing."""
    lost = np.zeros((len(dl), len(al)))
    cnt = np.zeros((len(dl), len(al)))
    for r, i, j in _cells(rows, dl, al):
        lost[i, j] += r["formation_lost"] is not None or r["average_formation_error"] > spacing
        cnt[i, j] += 1
    return lost / np.maximum(cnt, 1)


def linear_fit(dl: list[float], al: list[float], e: np.ndarray) -> dict[str, float]:
    """Least squares E = c0 + c_d * var_d + c_a * var_a over the cells; R^2."""
    x, y = np.meshgrid(dl, al, indexing="ij")
    X = np.column_stack([np.ones(x.size), x.ravel(), y.ravel()])
    z = e.ravel()
    coef, *_ = np.linalg.lstsq(X, z, rcond=None)
    resid = z - X @ coef
    ss_tot = float(((z - z.mean()) ** 2).sum())
    r2 = 1.0 - float((resid**2).sum()) / ss_tot if ss_tot > 0 else 1.0
    return {
        "r2": r2,
        "intercept": float(coef[0]),
        "slope_distance": float(coef[1]),
        "slope_angle": float(coef[2]),
    }


def diagonal_curvature(e: np.ndarray) -> float:
    """(upper-half rise - lower-half rise) / total rise along the diagonal of the grid:
    > 0 grows faster than linearly, < 0 slower (saturating), 0 linear."""
    n = min(e.shape)
    d = np.array([e[k, k] for k in range(n)])
    mid = (n - 1) / 2
    lo = np.interp(mid, np.arange(n), d) - d[0]
    hi = d[-1] - np.interp(mid, np.arange(n), d)
    total = d[-1] - d[0]
    return float((hi - lo) / total) if total != 0 else 0.0


def finite(x: Any) -> Any:
    """JSON has no inf or nan: None instead."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def lists(a: np.ndarray) -> list:
    return [[finite(float(v)) for v in row] for row in a]


def jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return jsonable(x.item())
    return finite(x)


def surface(rows: list[dict[str, Any]], dl: list[float], al: list[float]) -> dict[str, Any]:
    """A group's E_ave over the variance grid (figs 23-25) and what is read off it."""
    e = grid_means(rows, dl, al, "average_formation_error")
    fit = linear_fit(dl, al, e)
    return {
        "distance_variances": dl,
        "angle_variances": al,
        "average_formation_error": lists(e),
        "linear_fit_r2": fit["r2"],
        "linear_fit": fit,
        "diagonal_curvature": diagonal_curvature(e),
        "mean_over_grid": float(e.mean()),
        "noise_free": float(e[0, 0]),
        "at_max_noise": float(e[-1, -1]),
        "seeds_per_cell": len(rows) // max(1, e.size),
    }


def mean_of(rows: list[dict[str, Any]], col: str) -> float | None:
    """Plain mean of ``col`` over the rows that have it (None when none has): the lag
    diagnostic of every figure's summary is the mean of its runs' ``slot_lag``."""
    vals = [float(r[col]) for r in rows if r.get(col) is not None]
    return float(np.mean(vals)) if vals else None
