"""Run a sweep: plan it, execute its batches, store each batch's rows as it finishes."""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..api import simulate_batch
from ..study import Batch, ResultStore, make_executor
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


def _laws(scenario: dict) -> str:
    """Which control laws a batch's scenario (plain data) runs: what decides the
    compiled kernels its ticks need."""
    laws = {str((scenario.get("controller") or {}).get("law"))}
    laws |= {str(r.get("law")) for r in scenario.get("robots", []) if r.get("law")}
    return json.dumps(sorted(laws))


def warm_kernels(batches: Sequence[Batch], executor: str, workers: int) -> int:
    """Before a pool of local workers starts: one replica of two ticks, metrics
    included, of one batch per set of control laws, in this process. That compiles
    the kernels the batches need into numba's cache on disk, once, or loads them
    when the cache holds them (a fraction of a second); without it, with an empty or
    outdated cache (a fresh install, an engine change) every worker compiles the same
    kernels at once, tens of seconds of CPU each. A batch that fails here is left to
    fail in its worker, which reports it. Returns how many batches were tried."""
    if executor != "local" or workers <= 1:
        return 0
    seen: set[str] = set()
    for b in batches:
        key = _laws(b.scenario)
        if key in seen or not b.runs:
            continue
        seen.add(key)
        try:
            simulate_batch(b.scenario, [b.runs[0]["seed"]], steps=2)
        except Exception:  # noqa: BLE001 - only a warm-up: the batch's own run reports it
            pass
    return len(seen)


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
    warm_kernels(plan.batches, executor, ex.workers)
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
