"""Run a sweep: expand, skip stored runs, batch, execute, store as batches finish.

A store remembers a fingerprint of what decides each run's numbers (see
:func:`sweep_fingerprint`); ``--resume`` against a store whose fingerprint differs
is refused, naming what changed, since run ids alone (base name, parameters,
replicate) cannot tell an old run from a new one.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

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


def sweep_fingerprint(sweep: ExpandedSweep) -> dict[str, Any]:
    """What decides the numbers of a run with a given id: the steps override, the
    seed derivation, each base scenario (resolved, hashed) and the robosquad version."""
    from importlib.metadata import PackageNotFoundError, version

    from ..scenario.loader import scenario_to_data

    try:
        installed = version("robosquad")
    except PackageNotFoundError:  # pragma: no cover - run from a source tree
        installed = "unknown"

    def digest(sc: Any) -> str:
        text = json.dumps(scenario_to_data(sc), sort_keys=True, default=str)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    spec = sweep.spec
    return {
        "robosquad": installed,
        "steps": spec.steps,
        "base_seed": spec.base_seed,
        "seed_scheme": spec.seed_scheme,
        "bases": {name: digest(sc) for name, sc in sweep.scenarios.items()},
    }


def fingerprint_changes(stored: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """One line per difference between a store's fingerprint and the sweep's."""
    out: list[str] = []
    for key in ("robosquad", "steps", "base_seed", "seed_scheme"):
        if stored.get(key) != now.get(key):
            what = "robosquad version" if key == "robosquad" else key
            out.append(f"{what}: {stored.get(key)!r} in the store, {now.get(key)!r} now")
    old, new = stored.get("bases", {}), now.get("bases", {})
    for name in sorted(set(old) & set(new)):
        if old[name] != new[name]:
            out.append(f"base scenario {name!r}: its contents changed")
    return out


def plan_sweep(sweep: ExpandedSweep, out: str | Path, *, resume: bool, workers: int) -> SweepPlan:
    db = Path(out) / DB_NAME
    done: set[str] = set()
    if db.exists():
        with ResultStore(db, sweep.metrics, create=False) as store:
            done = store.done_ids()
            stored_print = store.get_meta("fingerprint")
        if done and not resume:
            raise StoreError(
                f"{db} already holds {len(done)} runs; pass --resume to continue that sweep "
                "or choose another --out"
            )
        if done and stored_print is not None:
            try:
                previous = json.loads(stored_print)
            except ValueError:
                previous = {}
            changes = fingerprint_changes(previous, sweep_fingerprint(sweep))
            if changes:
                raise StoreError(
                    f"{db}: cannot resume, the stored runs were made with other settings "
                    "(resuming would mix old and new runs); choose another --out\n  "
                    + "\n  ".join(changes)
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
