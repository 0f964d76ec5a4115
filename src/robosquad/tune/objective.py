"""Evaluate one parameter set: every scenario x every seed, in engine batches.

A trial's runs go through the study kit (:func:`robosquad.study.make_batches` and
the executors' :func:`~robosquad.study.run_batch`), so a local pool and a Dask
cluster give the same rows. The score of a run is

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

from ..study import Batch, Run, column_name
from ..study import make_batches as _make_batches
from .plan import TunePlan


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


def _number(metric: str, raw: Any, duration: float) -> float:
    if metric == "formation_lost":
        return 0.0 if raw is None else 1.0
    if raw is None:
        return duration if metric == "settling_time" else math.nan
    return float(raw)


def make_batches(
    plan: TunePlan, params: Mapping[str, Any], seeds: Sequence[int], *, workers: int = 1
) -> list[Batch]:
    """The runs of ``params`` on every scenario and seed (run ``<scenario>|r<k>`` at
    ``seeds[k]``) in the study kit's batches, about one a worker: at most
    ``batch_size`` replicas and the kit's memory budget."""
    spec = plan.spec
    runs = [Run(f"{name}|r{k}", name, dict(params), k, int(seed))
            for name in plan.scenarios for k, seed in enumerate(seeds)]
    return _make_batches(plan.scenarios, runs, steps=spec.steps,
                         metrics=spec.objective.metrics, batch_size=spec.batch_size,
                         workers=workers, tag="", min_batch=1, per_worker=1)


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
                per[m][k] = _number(m, row[column_name(m)], duration)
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
    seed through ``executor`` (a :func:`robosquad.study.make_executor`, entered)."""
    batches = make_batches(plan, params, seeds, workers=getattr(executor, "workers", 1))
    rows: list[dict[str, Any]] = []
    for _batch, got in executor.run(batches):
        rows += got
    return collect(plan, params, seeds, rows)
