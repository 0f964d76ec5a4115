"""Per-cell statistics and paired differences over common seeds.

Every controller ran the same scenarios with the same seeds (common random
numbers), so the difference between controller c and the reference at seed r,
``d_r = m(c, r) - m(ref, r)``, cancels the noise draws both runs shared. The
interval of the mean difference is a Student t interval over the seeds,
``mean(d) +- t_{(1+conf)/2, n-1} sd(d) / sqrt(n)``, or a percentile bootstrap of
the mean (resampling seeds, with a generator seeded from the spec so the numbers
repeat bit for bit). ``formation_lost`` (the time the formation was lost, NULL when
it never was) enters the differences as a 0/1 "lost" indicator, i.e. the change
in the share of lost runs.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..metrics.statistics import Interval, interval
from ..study import METRICS, column_name, derive_seed
from .plan import Cell, ComparePlan

LOST = "formation_lost"


def analysed_metrics(metrics: Sequence[str]) -> list[str]:
    """The kept metrics that are numbers (lists stored as JSON text are left out)."""
    return [m for m in metrics if METRICS.get(m) in ("REAL", "INTEGER")]


@dataclass
class Analysis:
    metrics: list[str]
    reference: str
    controllers: list[str]
    scenarios: list[str]
    noise: list[float]
    communication: list[bool]
    replicates: int
    seeds: list[int]
    confidence: float
    method: str
    values: dict[Cell, dict[str, np.ndarray]]  # per cell, per metric: one value per replicate
    runs: list[dict[str, Any]] = field(default_factory=list)  # one decoded row per run
    summary: list[dict[str, Any]] = field(default_factory=list)  # one row per cell
    differences: list[dict[str, Any]] = field(default_factory=list)

    summary_index: dict[Cell, dict[str, Any]] = field(default_factory=dict)
    difference_index: dict[tuple[Cell, str], dict[str, Any]] = field(default_factory=dict)


def _number(v: Any) -> float:
    if v is None or isinstance(v, str):
        return math.nan
    return float(v)


def analyse(plan: ComparePlan, cols: Sequence[str], rows: Sequence[tuple]) -> Analysis:
    """Decode the stored runs of ``plan`` and compute the summaries and differences."""
    spec = plan.spec
    metrics = analysed_metrics(spec.metrics)
    reps = spec.replicates
    index = {c: k for k, c in enumerate(cols)}
    values: dict[Cell, dict[str, np.ndarray]] = {}
    runs = []
    for row in rows:
        rid = row[index["run_id"]]
        cell = plan.cells.get(rid)
        if cell is None:
            continue  # another spec's run in the same store
        r = plan.replicate[rid]
        per = values.setdefault(cell, {m: np.full(reps, math.nan) for m in metrics})
        rec: dict[str, Any] = {
            "run_id": rid,
            "controller": cell.controller,
            "scenario": cell.scenario,
            "noise": cell.noise,
            "communication": cell.communication,
            "replicate": r,
            "seed": row[index["seed"]],
        }
        for m in spec.metrics:
            raw = row[index[column_name(m)]]
            rec[column_name(m)] = raw
            if m in per:
                per[m][r] = _number(raw)
        runs.append(rec)
    runs.sort(key=lambda d: (plan.scenario_names.index(d["scenario"]),
                             list(spec.controllers).index(d["controller"]),
                             d["communication"] is False, d["noise"], d["replicate"]))
    a = Analysis(
        metrics=metrics,
        reference=spec.reference_name,
        controllers=list(spec.controllers),
        scenarios=list(plan.scenario_names),
        noise=list(spec.noise.levels),
        communication=spec.comm_values,
        replicates=reps,
        seeds=list(plan.seeds),
        confidence=spec.confidence,
        method=spec.interval,
        values=values,
        runs=runs,
    )
    kw = {"confidence": spec.confidence, "method": spec.interval,
          "samples": spec.bootstrap_samples}
    for cell in _ordered(a):
        per = values[cell]
        row: dict[str, Any] = {"controller": cell.controller, "scenario": cell.scenario,
                               "noise": cell.noise, "communication": cell.communication,
                               "n": reps}
        for m in metrics:
            x = per[m]
            if m == LOST:
                lost = np.isfinite(x)
                row["lost_share"] = float(lost.mean())
                row[f"{m}:mean"] = float(x[lost].mean()) if lost.any() else None
                continue
            iv = interval(x, seed=derive_seed(spec.base_seed, f"cell/{_key(cell)}/{m}"), **kw)
            row[f"{m}:mean"] = iv.mean
            row[f"{m}:sd"] = float(np.std(x[np.isfinite(x)], ddof=1)) if iv.n > 1 else None
            row[f"{m}:lo"] = iv.lo
            row[f"{m}:hi"] = iv.hi
        a.summary.append(row)
        a.summary_index[cell] = row
        if cell.controller == a.reference:
            continue
        ref = Cell(a.reference, cell.scenario, cell.noise, cell.communication)
        if ref not in values:
            continue
        for m in metrics:
            mine, theirs = per[m], values[ref][m]
            if m == LOST:
                d = np.isfinite(mine).astype(float) - np.isfinite(theirs).astype(float)
            else:
                d = mine - theirs  # NaN where either run lacks the metric: left out
            iv = interval(d, seed=derive_seed(spec.base_seed, f"diff/{_key(cell)}/{m}"), **kw)
            drow = {
                "controller": cell.controller, "reference": a.reference,
                "scenario": cell.scenario, "noise": cell.noise,
                "communication": cell.communication, "metric": m, "n": iv.n,
                "mean": iv.mean, "lo": iv.lo, "hi": iv.hi,
                "verdict": verdict(iv),
            }
            a.differences.append(drow)
            a.difference_index[(cell, m)] = drow
    return a


def verdict(iv: Interval) -> str:
    """'lower' / 'higher' when the interval lies wholly below / above zero."""
    if iv.mean is None:
        return "no data"
    if iv.lo is None:
        return "one seed"
    if iv.hi is not None and iv.hi < 0:
        return "lower"
    if iv.lo > 0:
        return "higher"
    return "unclear"


def _key(cell: Cell) -> str:
    return json.dumps([cell.controller, cell.scenario, cell.noise, cell.communication])


def _ordered(a: Analysis) -> list[Cell]:
    out = []
    for s in a.scenarios:
        for c in a.controllers:
            for on in a.communication:
                for x in a.noise:
                    cell = Cell(c, s, x, on)
                    if cell in a.values:
                        out.append(cell)
    return out


def pooled_mean(a: Analysis, metric: str, *, controller: str, scenario: str | None = None,
                communication: bool | None = None, noise: float | None = None) -> float | None:
    """Mean of ``metric`` over every run matching the given coordinates."""
    vals: list[np.ndarray] = []
    for cell, per in a.values.items():
        if cell.controller != controller:
            continue
        if scenario is not None and cell.scenario != scenario:
            continue
        if communication is not None and cell.communication != communication:
            continue
        if noise is not None and cell.noise != noise:
            continue
        vals.append(per[metric])
    if not vals:
        return None
    v = np.concatenate(vals)
    if metric == LOST:
        return float(np.isfinite(v).mean())
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else None
