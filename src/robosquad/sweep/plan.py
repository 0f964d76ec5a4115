"""Plan a sweep: its runs cut into engine batches, less those a store already holds.

A store remembers a fingerprint of what decides each run's numbers (see
:func:`sweep_fingerprint`); ``--resume`` against a store whose fingerprint differs
is refused, naming what changed, since run ids alone (base name, parameters,
replicate) cannot tell an old run from a new one.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..study import DB_NAME, Batch, ResultStore, Run, StoreError
from ..study import make_batches as _make_batches
from .spec import ExpandedSweep


def make_batches(
    sweep: ExpandedSweep,
    runs: Sequence[Run] | None = None,
    *,
    workers: int = 1,
    tag: str = "",
) -> list[Batch]:
    """Batches for ``runs`` (default: all of the sweep's), in first-run order
    (:func:`robosquad.study.make_batches` with the sweep's steps, metrics and batch size)."""
    spec = sweep.spec
    return _make_batches(
        sweep.scenarios, sweep.runs if runs is None else runs, steps=spec.steps,
        metrics=spec.metrics, batch_size=spec.batch_size, workers=workers, tag=tag,
    )


@dataclass
class SweepPlan:
    sweep: ExpandedSweep
    stored: int  # runs of this sweep already in the database
    todo: list  # runs still to do
    batches: list[Batch]

    @property
    def total(self) -> int:
        return len(self.sweep.runs)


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
