"""Group runs into engine batches and run one batch.

Runs of the same base scenario whose parameters differ only in seed and in the
noise fields of :data:`robosquad.api.NOISE_FIELDS` share one vectorized engine
(:func:`robosquad.api.simulate_batch`); every other override gives a separate
scenario. A group larger than the batch size is cut into chunks of near-equal size.
:func:`run_batch` is a plain top-level function of plain data, so a process pool
and a Dask cluster can both run it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from ..api import NOISE_FIELDS, simulate_batch, with_overrides
from .spec import ExpandedSweep, Run, column_name, params_token

#: budget of recorded values per batch (replicas x robots x steps), to bound memory
MAX_BATCH_ELEMENTS = 4_000_000


@dataclass
class Batch:
    """A picklable unit of work: one scenario (as plain data) and its replicas."""

    key: str
    scenario: dict[str, Any]
    steps: int | None
    metrics: list[str]
    runs: list[dict[str, Any]] = field(
        default_factory=list
    )  # run_id, base, replicate, seed, params, noise
    tag: str = ""  # free label for the caller (e.g. which figure a batch belongs to)
    trajectories: bool = False  # also return each run's trajectory and formation slots

    def __len__(self) -> int:
        return len(self.runs)


def split_params(params: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(structural overrides, noise overrides)."""
    noise = {k: v for k, v in params.items() if k in NOISE_FIELDS}
    rest = {k: v for k, v in params.items() if k not in NOISE_FIELDS}
    return rest, noise


def make_batches(
    sweep: ExpandedSweep,
    runs: Sequence[Run] | None = None,
    *,
    workers: int = 1,
    tag: str = "",
) -> list[Batch]:
    """Batches for ``runs`` (default: all of the sweep's), in first-run order."""
    runs = sweep.runs if runs is None else runs
    spec = sweep.spec
    groups: dict[str, list[tuple[Run, dict[str, Any]]]] = {}
    structural: dict[str, tuple[str, dict[str, Any]]] = {}
    for run in runs:
        rest, noise = split_params(run.params)
        key = f"{run.base}|{params_token(rest)}"
        groups.setdefault(key, []).append((run, noise))
        structural[key] = (run.base, rest)
    scen_cache: dict[str, dict[str, Any]] = {}
    sizes = {}
    for key, (base, rest) in structural.items():
        sc = sweep.scenarios[base]
        sc = with_overrides(sc, rest) if rest else sc
        scen_cache[key] = sc.model_dump(mode="json")
        steps = spec.steps if spec.steps is not None else sc.simulation.steps
        sizes[key] = max(1, len(sc.robots)) * (steps + 1)
    total_runs = len(runs)
    # enough batches to keep every worker busy, never below ~32 replicas a batch
    fair = max(32, math.ceil(total_runs / max(1, 2 * workers))) if workers > 1 else total_runs
    out: list[Batch] = []
    for key, members in groups.items():
        cap = min(spec.batch_size, max(1, MAX_BATCH_ELEMENTS // sizes[key]), max(1, fair))
        n_chunks = math.ceil(len(members) / cap)
        per = math.ceil(len(members) / n_chunks)
        for c in range(n_chunks):
            chunk = members[c * per : (c + 1) * per]
            b = Batch(
                key=f"{key}#{c}",
                scenario=scen_cache[key],
                steps=spec.steps,
                metrics=list(spec.metrics),
                tag=tag,
            )
            for run, noise in chunk:
                b.runs.append(
                    {
                        "run_id": run.run_id,
                        "base": run.base,
                        "replicate": run.replicate,
                        "seed": run.seed,
                        "params": run.params_json,
                        "noise": noise,
                    }
                )
            out.append(b)
    return out


def metric_value(metrics: dict[str, Any], name: str) -> Any:
    cur: Any = metrics
    for part in name.split("."):
        cur = cur[part]
    if isinstance(cur, list):
        return json.dumps(cur)
    if isinstance(cur, bool):
        return int(cur)
    return cur


def run_batch(batch: Batch) -> list[dict[str, Any]]:
    """Simulate one batch; one row (plain data) per run, in batch order."""
    seeds = [r["seed"] for r in batch.runs]
    noise = [r["noise"] for r in batch.runs]
    results = simulate_batch(
        batch.scenario, seeds, noise=noise if any(noise) else None, steps=batch.steps
    )
    rows = []
    for r, res in zip(batch.runs, results, strict=True):
        row = {k: r[k] for k in ("run_id", "base", "replicate", "seed", "params")}
        for m in batch.metrics:
            row[column_name(m)] = metric_value(res.metrics, m)
        if batch.trajectories:
            row["trajectory"] = res.trajectory
            row["formation"] = res.formation
        rows.append(row)
    return rows
