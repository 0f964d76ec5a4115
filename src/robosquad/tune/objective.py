"""Evaluate one parameter set: every scenario x every seed, in engine batches.

A trial's runs go through the sweep layer (:class:`robosquad.sweep.Batch` and the
executors' :func:`~robosquad.sweep.run_batch`), so a local pool and a Dask cluster
give the same rows. The score of a run is

    s = m + sum_j w_j x_j

with ``m`` the objective's metric and ``x_j`` its extra metrics with weights
``w_j``; the score at one seed is the mean of ``s`` over the scenarios, and a
trial's value the mean of that over the seeds. Rows are put back in (scenario,
seed) order before any sum, so the value does not depend on which batch finished
first: the same parameters and seeds give the same value bit for bit.

Metrics that may be NULL enter as numbers: ``formation_lost`` (the time the
formation was lost) as 1 for a lost run and 0 otherwise, ``settling_time`` (NULL
when the run never settled) as the run's whole duration.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..api import with_overrides
from ..sweep import MAX_BATCH_ELEMENTS, Batch
from .spec import TunePlan


class EvaluationError(RuntimeError):
    """A trial whose runs gave no number for a metric of the objective."""


@dataclass
class Evaluation:
    """The runs of one parameter set over a set of seeds."""

    params: dict[str, Any]
    seeds: list[int]
    #: scenario -> metric -> one value per seed (NULLs already turned into numbers)
    values: dict[str, dict[str, np.ndarray]]
    per_seed: np.ndarray  # the score at each seed (mean over the scenarios)

    @property
    def score(self) -> float:
        return float(self.per_seed.mean())

    def metric_means(self) -> dict[str, dict[str, float]]:
        return {s: {m: float(v.mean()) for m, v in per.items()} for s, per in self.values.items()}


def _column(metric: str) -> str:
    return metric.replace(".", "_")


def _number(metric: str, raw: Any, duration: float) -> float:
    if metric == "formation_lost":
        return 0.0 if raw is None else 1.0
    if raw is None:
        return duration if metric == "settling_time" else math.nan
    return float(raw)


def make_batches(
    plan: TunePlan, params: Mapping[str, Any], seeds: Sequence[int], *, workers: int = 1
) -> list[Batch]:
    """One batch per scenario and chunk of seeds: at most ``batch_size`` replicas (and
    the sweep layer's memory budget), and enough chunks to give every worker one."""
    spec = plan.spec
    metrics = spec.objective.metrics
    per_scenario = max(1, math.ceil(workers / max(1, len(plan.scenarios))))
    out: list[Batch] = []
    for name, base in plan.scenarios.items():
        sc = with_overrides(base, params) if params else base
        steps = spec.steps if spec.steps is not None else sc.simulation.steps
        size = max(1, len(sc.robots)) * (steps + 1)
        cap = min(spec.batch_size, max(1, MAX_BATCH_ELEMENTS // size))
        cap = min(cap, max(1, math.ceil(len(seeds) / per_scenario)))
        data = sc.model_dump(mode="json")
        for c in range(0, len(seeds), cap):
            b = Batch(key=f"{name}#{c // cap}", scenario=data, steps=spec.steps,
                      metrics=list(metrics), tag=name)
            for k in range(c, min(c + cap, len(seeds))):
                b.runs.append({"run_id": f"{name}|r{k}", "base": name, "replicate": k,
                               "seed": int(seeds[k]), "params": "{}", "noise": {}})
            out.append(b)
    return out


def collect(
    plan: TunePlan,
    params: Mapping[str, Any],
    seeds: Sequence[int],
    rows: Sequence[Mapping[str, Any]],
) -> Evaluation:
    """Turn the batches' rows (any order) into an :class:`Evaluation`."""
    spec = plan.spec
    obj = spec.objective
    by_id = {r["run_id"]: r for r in rows}
    values: dict[str, dict[str, np.ndarray]] = {}
    scores = np.zeros((len(plan.scenarios), len(seeds)))
    for i, (name, sc) in enumerate(plan.scenarios.items()):
        steps = spec.steps if spec.steps is not None else sc.simulation.steps
        duration = steps * sc.simulation.dt
        per = {m: np.empty(len(seeds)) for m in obj.metrics}
        for k in range(len(seeds)):
            row = by_id[f"{name}|r{k}"]
            for m in obj.metrics:
                per[m][k] = _number(m, row[_column(m)], duration)
        bad = [m for m, v in per.items() if not np.isfinite(v).all()]
        if bad:
            raise EvaluationError(f"scenario {name!r}: no value of {', '.join(bad)} in some runs")
        s = per[obj.metric].copy()
        for m, w in obj.extras.items():
            s += w * per[m]
        scores[i] = s
        values[name] = per
    return Evaluation(dict(params), [int(s) for s in seeds], values, scores.mean(axis=0))


def evaluate(
    plan: TunePlan, params: Mapping[str, Any], seeds: Sequence[int], executor: Any
) -> Evaluation:
    """Run ``params`` (dotted path -> value; {} for the defaults) on every scenario and
    seed through ``executor`` (a :func:`robosquad.sweep.make_executor`, entered)."""
    batches = make_batches(plan, params, seeds, workers=getattr(executor, "workers", 1))
    rows: list[dict[str, Any]] = []
    for _batch, got in executor.run(batches):
        rows += got
    return collect(plan, params, seeds, rows)
