"""Run a sweep: plan it, execute its batches, store each batch's rows as it finishes."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..study import ResultStore, make_executor
from .plan import plan_sweep, sweep_fingerprint
from .spec import ExpandedSweep


@dataclass
class SweepOutcome:
    total: int
    skipped: int
    new: int
    seconds: float
    interrupted: bool = False


ProgressFn = Callable[[int, int], None]  # (runs done so far incl. skipped, total)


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
    ex = make_executor(executor, workers, scheduler, processes=dask_processes)
    plan = plan_sweep(sweep, out, resume=resume, workers=ex.workers)
    done = plan.stored
    new = 0
    if progress:
        progress(done, plan.total)
    with ResultStore.in_dir(out, sweep.metrics) as store:
        if store.get_meta("spec") is None:
            store.set_meta("spec", sweep.spec.model_dump(mode="json"))
            store.set_meta("source", sweep.source)
        if store.get_meta("fingerprint") is None:
            store.set_meta("fingerprint", sweep_fingerprint(sweep))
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
