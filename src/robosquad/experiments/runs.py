"""Run the plans of several figures as one sweep.

Runs are merged by what they simulate, not by who asked for them: runs whose
scenarios differ only in name are one *unit* (they can share engine batches across
groups and figures), and a (unit, seed, noise) wanted by several figures (the
single-following grid of 6 on the 8 is fig 23's B, fig 27's single and fig 31's A)
is simulated once and its row given to each. The merged runs form one
:class:`~robosquad.sweep.ExpandedSweep`, which the sweep layer cuts into batches
(:func:`~robosquad.sweep.make_batches`).

The same merge works across several *sets* of plans (:func:`run_plan_sets`): the
sensitivity study hands in every setting's reproduction at once, so all its runs
share one worker pool and one largest-first queue, and a run two settings ask for
alike is simulated once.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from ..api import with_overrides
from ..sweep import (
    Batch,
    ExpandedSweep,
    Run,
    default_workers,
    make_batches,
    make_executor,
    parse_spec,
    split_params,
)
from .figure import METRICS, FigurePlan, FigureRuns

Consumer = tuple[str, str, Run]  # (figure, group, that figure's run)
KeyedConsumer = tuple[str, str, str, Run]  # (set of plans, figure, group, run)


def merge(
    plans: Iterable[FigurePlan], trajectories: set[str]
) -> tuple[ExpandedSweep, dict[str, list[Consumer]], set[str]]:
    """(the merged sweep, who wants each merged run, the units whose runs must also
    return trajectories: those wanted by a figure in ``trajectories``)."""
    sweep, keyed, with_traj = merge_sets({"": list(plans)}, {"": set(trajectories)})
    consumers = {rid: [c[1:] for c in cs] for rid, cs in keyed.items()}
    return sweep, consumers, with_traj


def merge_sets(
    sets: Mapping[str, Iterable[FigurePlan]], trajectories: Mapping[str, set[str]]
) -> tuple[ExpandedSweep, dict[str, list[KeyedConsumer]], set[str]]:
    """As :func:`merge` over several sets of plans at once (the sensitivity study's
    settings, each a whole reproduction): a run is shared by every set and figure that
    asks for the same scenario, seed and noise, whatever the set. Consumers are
    ``(set, figure, group, run)``; ``trajectories`` names per set the figures whose
    runs must return trajectories."""
    units: dict[str, str] = {}  # scenario structure -> unit name
    scenarios: dict[str, Any] = {}
    dumps: dict[str, dict[str, Any]] = {}
    runs: dict[str, Run] = {}
    consumers: dict[str, list[KeyedConsumer]] = {}
    with_traj: set[str] = set()
    for key, plans in sets.items():
        traj = trajectories.get(key, set())
        for p in plans:
            for group, sw in p.sweeps.items():
                base = sw.scenarios[group]
                by_rest: dict[str, str] = {}  # structural overrides -> unit, once per group
                for run in sw.runs:
                    rest, noise = split_params(run.params)
                    token = json.dumps(rest, sort_keys=True)
                    if token not in by_rest:
                        sc = with_overrides(base, rest) if rest else base
                        dumped = sc.model_dump(mode="json")
                        ukey = json.dumps({k: v for k, v in dumped.items() if k != "name"},
                                          sort_keys=True)
                        unit = units.setdefault(ukey, f"u{len(units)}")
                        scenarios.setdefault(unit, sc)
                        dumps.setdefault(unit, dumped)
                        by_rest[token] = unit
                    unit = by_rest[token]
                    if p.name in traj:
                        with_traj.add(unit)
                    rid = f"{unit}|{json.dumps(noise, sort_keys=True)}|seed={run.seed}"
                    if rid not in runs:
                        runs[rid] = Run(rid, unit, noise, run.replicate, run.seed)
                    consumers.setdefault(rid, []).append((key, p.name, group, run))
    spec = parse_spec(
        {"name": "reproduce", "bases": dumps, "metrics": METRICS},
        "reproduce",
    )
    return ExpandedSweep(spec, "reproduce", scenarios, list(runs.values())), consumers, with_traj


def _cost(b: Batch) -> float:
    return len(b) * len(b.scenario["robots"]) * b.scenario["simulation"]["steps"]


def run_plans(
    plans: Iterable[FigurePlan],
    *,
    trajectories: set[str],
    workers: int | None,
    executor: str,
    scheduler: str | None,
    progress: Callable[[int, int], None] | None,
) -> tuple[dict[str, FigureRuns], int]:
    """Run every plan's runs; (each figure's runs with their rows, runs simulated)."""
    got, total, _ = run_plan_sets({"": list(plans)}, trajectories={"": set(trajectories)},
                               workers=workers, executor=executor, scheduler=scheduler,
                               progress=progress)
    return got[""], total


def run_plan_sets(
    sets: Mapping[str, Iterable[FigurePlan]],
    *,
    trajectories: Mapping[str, set[str]],
    workers: int | None,
    executor: str,
    scheduler: str | None,
    progress: Callable[[int, int], None] | None,
) -> tuple[dict[str, dict[str, FigureRuns]], int, dict[str, int]]:
    """Run the runs of several sets of plans as one sweep, each shared run once, on one
    executor; (per set, each figure's runs with their rows in plan order; runs simulated;
    per set, how many of them it uses).
    The rows do not depend on how the runs were grouped: a batch simulates its replicas
    independently (each its own seed and noise), so a set's rows are the ones it would
    get run alone."""
    sets = {k: list(v) for k, v in sets.items()}
    nw = workers or default_workers()
    sweep, consumers, with_traj = merge_sets(sets, trajectories)
    batches = make_batches(sweep, workers=nw, tag="reproduce")
    for b in batches:
        b.trajectories = b.runs[0]["base"] in with_traj
    # largest first, so no long batch starts last while the other workers idle
    batches.sort(key=_cost, reverse=True)
    total = sum(len(b) for b in batches)
    rows: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    if progress:
        progress(0, total)
    if batches:
        done = 0
        ex = make_executor(executor, nw if executor == "dask" else workers, scheduler)
        with ex:
            for _b, got in ex.run(batches):
                for row in got:
                    for key, fig, group, run in consumers[row["run_id"]]:
                        r = dict(row)
                        r.update(run_id=run.run_id, base=run.base, replicate=run.replicate,
                                 seed=run.seed, params=run.params_json)
                        rows.setdefault((key, fig, group), []).append(r)
                done += len(got)
                if progress:
                    progress(done, total)
    out: dict[str, dict[str, FigureRuns]] = {}
    for key, plans in sets.items():
        out[key] = {}
        for p in plans:
            per_group = {}
            for group, sw in p.sweeps.items():
                # batches finish in any order; plan order makes every sum over seeds the same
                order = {run.run_id: k for k, run in enumerate(sw.runs)}
                got = rows.get((key, p.name, group), [])
                per_group[group] = sorted(got, key=lambda r: order[r["run_id"]])
            out[key][p.name] = FigureRuns(p, per_group)
    used = {key: 0 for key in sets}
    for cs in consumers.values():
        for key in {c[0] for c in cs}:
            used[key] += 1
    return out, total, used
