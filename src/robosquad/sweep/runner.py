"""Run a sweep: expand, skip stored runs, batch, execute, store as batches finish."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from .batches import Batch, make_batches
from .executors import make_executor
from .spec import ExpandedSweep
from .store import DB_NAME, ResultStore, StoreError


@dataclass
class SweepPlan:
    sweep: ExpandedSweep
    stored: int  # runs of this sweep already in the database
    todo: list  # runs still to do
    batches: list[Batch]

    @property
    def total(self) -> int:
        return len(self.sweep.runs)


@dataclass
class SweepOutcome:
    total: int
    skipped: int
    new: int
    seconds: float
    interrupted: bool = False


ProgressFn = Callable[[int, int], None]  # (runs done so far incl. skipped, total)


def plan_sweep(sweep: ExpandedSweep, out: str | Path, *, resume: bool, workers: int) -> SweepPlan:
    db = Path(out) / DB_NAME
    done: set[str] = set()
    if db.exists():
        with ResultStore(db, sweep.metrics, create=False) as store:
            done = store.done_ids()
        if done and not resume:
            raise StoreError(
                f"{db} already holds {len(done)} runs; pass --resume to continue that sweep "
                "or choose another --out"
            )
    todo = [r for r in sweep.runs if r.run_id not in done]
    stored = len(sweep.runs) - len(todo)
    return SweepPlan(sweep, stored, todo, make_batches(sweep, todo, workers=workers))


def run_sweep(
    sweep: ExpandedSweep,
    out: str | Path,
    *,
    workers: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    resume: bool = False,
    progress: ProgressFn | None = None,
    dask_processes: bool = True,
) -> SweepOutcome:
    """Run every run of ``sweep`` not yet in ``out/results.sqlite`` and store each batch's
    rows as it finishes. KeyboardInterrupt stops the workers; what was stored stays."""
    t0 = time.perf_counter()
    kw = {"processes": dask_processes} if executor == "dask" else {}
    ex = make_executor(executor, workers, scheduler, **kw)
    plan = plan_sweep(sweep, out, resume=resume, workers=ex.workers)
    done = plan.stored
    new = 0
    if progress:
        progress(done, plan.total)
    with ResultStore.in_dir(out, sweep.metrics) as store:
        if store.get_meta("spec") is None:
            store.set_meta("spec", sweep.spec.model_dump(mode="json"))
            store.set_meta("source", sweep.source)
        interrupted = False
        try:
            with ex:
                for _batch, rows in ex.run(plan.batches):
                    new += store.insert(rows)
                    done += len(rows)
                    if progress:
                        progress(done, plan.total)
        except KeyboardInterrupt:
            interrupted = True
    return SweepOutcome(plan.total, plan.stored, new, time.perf_counter() - t0, interrupted)


def describe_plan(plan: SweepPlan) -> dict:
    """What ``--dry-run`` prints (JSON-ready)."""
    sw = plan.sweep
    return {
        "name": sw.spec.name,
        "bases": list(sw.scenarios),
        "runs": plan.total,
        "stored": plan.stored,
        "to_run": len(plan.todo),
        "batches": len(plan.batches),
        "largest_batch": max((len(b) for b in plan.batches), default=0),
        "metrics": sw.metrics,
        "grid": {k: v for k, v in sw.spec.grid_values().items()},
        "explicit_points": len(sw.spec.runs),
        "replicates": sw.spec.replicates,
        "first_runs": [
            {"run_id": r.run_id, "seed": r.seed, "params": json.loads(r.params_json)}
            for r in plan.todo[:5]
        ],
    }
