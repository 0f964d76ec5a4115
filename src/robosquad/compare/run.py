"""Run a planned comparison through the sweep layer (one store, resumable), then
analyse it and write every output (:mod:`.report`)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..study import DB_NAME, StoreError, read_runs
from ..sweep import plan_sweep, run_sweep
from .analysis import Analysis, analyse
from .plan import ComparePlan
from .report import write_outputs


@dataclass
class CompareOutcome:
    total: int
    skipped: int  # already stored (resume)
    new: int
    seconds: float
    interrupted: bool
    analysis: Analysis | None
    files: list[Path]


def stored_runs(plan: ComparePlan, out: str | Path) -> int:
    """How many of the plan's runs ``out`` already holds (0 when there is no store)."""
    db = Path(out) / DB_NAME
    if not db.exists():
        return 0
    _, rows = read_runs(db)
    return sum(1 for row in rows if row[0] in plan.cells)


def run_compare(
    plan: ComparePlan,
    out: str | Path,
    *,
    workers: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    dask_processes: bool = True,
) -> CompareOutcome:
    """Run what ``out/results.sqlite`` lacks, then analyse and write the outputs.

    Without ``resume`` a store that already holds runs is refused (StoreError), as
    ``robosquad sweep`` does; the sweeps after the first always resume, since they
    share the store.
    """
    t0 = time.perf_counter()
    out = Path(out)
    if not resume:
        for sw in plan.sweeps:
            plan_sweep(sw, out, resume=False, workers=1)  # raises if runs are stored
    total = plan.runs
    offset = 0
    skipped = new = 0
    interrupted = False
    for sw in plan.sweeps:
        def part(done: int, _total: int, offset: int = offset) -> None:
            if progress:
                progress(offset + done, total)

        res = run_sweep(
            sw,
            out,
            workers=workers,
            executor=executor,
            scheduler=scheduler,
            resume=True,
            progress=part,
            dask_processes=dask_processes,
        )
        skipped += res.skipped
        new += res.new
        offset += res.total
        if res.interrupted:
            interrupted = True
            break
    if interrupted:
        return CompareOutcome(total, skipped, new, time.perf_counter() - t0, True, None, [])
    cols, rows = read_runs(out / DB_NAME)
    missing = total - sum(1 for row in rows if row[0] in plan.cells)
    if missing:  # pragma: no cover - every batch stores its rows or raises
        raise StoreError(f"{out / DB_NAME}: {missing} runs of the comparison are missing")
    analysis = analyse(plan, cols, rows)
    files = write_outputs(plan, analysis, out)
    return CompareOutcome(total, skipped, new, time.perf_counter() - t0, False, analysis, files)
