"""``robosquad reproduce``: plan every requested figure, run all their runs as one
sweep, then analyse, plot and (for ``all``) grade each.

All runs of all requested figures are merged (:mod:`.runs`) and cut into batches by
the sweep layer, which go to one executor largest first, so the workers stay busy
from the first batch to the last. Runs of a figure use common random numbers
(``seed_scheme: common``): replicate r has the same seed in every cell and every
group of that figure, which makes surfaces and comparisons smoother without
favouring any setting.
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ..fileio import atomic_write_text
from . import thesis
from .analysis import jsonable, mean_of
from .figure import Figure, FigurePlan, FigureRuns, load_setups
from .figures import FIGURES, REGISTRY
from .report import find_sensitivity
from .runs import run_plans


@dataclass
class Planned:
    """A reproduction planned but not yet run: its figures, their plans, the parameter
    set and the mode."""

    figures: list[Figure]
    plans: dict[str, FigurePlan]
    params: thesis.ParameterSet
    quick: bool

    @property
    def runs(self) -> int:
        return sum(p.runs for p in self.plans.values())

    @property
    def trajectories(self) -> set[str]:
        return {f.id for f in self.figures if f.trajectories}


def plan(
    names: Sequence[str],
    *,
    quick: bool = False,
    regime: str | thesis.ParameterSet = "default",
    sizes: dict[str, Any] | None = None,
) -> Planned:
    """The plans of the named figures under one parameter set (see :func:`reproduce`)."""
    params = thesis.regime(regime) if isinstance(regime, str) else regime
    for n in names:
        if n not in REGISTRY:
            raise ValueError(f"unknown figure {n!r}; expected one of {', '.join(FIGURES)}")
    setups = load_setups()
    setups["parameters"] = params
    if sizes:
        setups["quick" if quick else "full"] = dict(sizes)
    figures = [REGISTRY[n] for n in names]
    return Planned(figures, {f.id: f.plan(setups, quick) for f in figures}, params, quick)


def reproduce(
    names: Sequence[str],
    out: str | Path,
    *,
    quick: bool = False,
    workers: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    report: bool = False,
    regime: str | thesis.ParameterSet = "default",
    sizes: dict[str, Any] | None = None,
    sensitivity: str | Path | None = None,
) -> dict[str, Any]:
    """Reproduce the named figures into ``out/<fig>/``; with ``report``, ``out/report.md``.

    ``regime``: ``"default"`` (the set chosen by the headroom rule), ``"saturated"`` (the
    set before it) or any :class:`~.thesis.ParameterSet`. ``sizes`` replaces the grid
    levels and seeds of the chosen mode (``{"levels": n, "seeds": k}``).
    ``sensitivity``: the output folder of a ``reproduce sensitivity`` run whose table
    ``report.md`` should include (default: ``out/sensitivity`` if it holds one)."""
    t0 = time.perf_counter()
    planned = plan(names, quick=quick, regime=regime, sizes=sizes)
    # read before the runs, so a bad sensitivity.json stops us before the long part
    sens = find_sensitivity(out, sensitivity) if report else None
    results, simulated = run_plans(
        planned.plans.values(),
        trajectories=planned.trajectories,
        workers=workers,
        executor=executor,
        scheduler=scheduler,
        progress=progress,
    )
    return write(planned, results, out, t0=t0, t_runs=time.perf_counter() - t0,
                 simulated=simulated, report=report, sensitivity=sens)


def write(
    planned: Planned,
    results: dict[str, FigureRuns],
    out: str | Path,
    *,
    t0: float,
    t_runs: float,
    simulated: int,
    report: bool,
    sensitivity: dict[str, Any] | None = None,
    timing_note: str = "",
) -> dict[str, Any]:
    """Analyse, plot and write a planned reproduction whose runs are ``results``.

    ``t0`` is when the work began (``time.perf_counter``), ``t_runs`` the seconds spent
    simulating; ``sensitivity`` a study for the report (:func:`.report.find_sensitivity`);
    ``timing_note`` is added to the report's time where the runs were shared
    with other work (the sensitivity study)."""
    out = Path(out)
    params, plans, quick = planned.params, planned.plans, planned.quick
    summaries: dict[str, Any] = {}
    for f in planned.figures:
        d = out / f.id
        d.mkdir(parents=True, exist_ok=True)
        numbers = f.analyse(results[f.id])
        f.plot(results[f.id], numbers, d / f"{f.id}.png")
        s = jsonable(numbers)
        # the lag diagnostic: mean over each group's runs of the followers' lag (m)
        # behind their leader-referenced slots; the same measure in every figure
        s["slot_lag"] = {
            g: mean_of(rows, "slot_lag") for g, rows in results[f.id].rows.items()
        }
        s["_meta"] = {
            "quick": quick,
            "runs": plans[f.id].runs,
            "setup": plans[f.id].setup,
            "parameters": {
                **params.describe(),
                "headroom": {
                    g: thesis.headroom_ratio(sc) for g, sc in plans[f.id].scenarios.items()
                },
            },
        }
        atomic_write_text(d / "summary.json", json.dumps(s, indent=1, sort_keys=False))
        atomic_write_text(
            d / "scenarios.yaml",
            yaml.safe_dump(jsonable(copy.deepcopy(plans[f.id].scenarios)), sort_keys=False),
        )
        summaries[f.id] = s
    atomic_write_text(
        out / "parameters.yaml",
        yaml.safe_dump(jsonable(thesis.parameter_table(params)), sort_keys=False),
    )
    elapsed = time.perf_counter() - t0
    total_runs = planned.runs
    if report:
        from .report import write_report

        write_report(
            out / "report.md",
            summaries,
            quick=quick,
            seconds=elapsed,
            runs=total_runs,
            simulated=simulated,
            params=params,
            sensitivity=sensitivity,
            timing_note=timing_note,
        )
    return {
        "runs": total_runs,
        "simulated": simulated,
        "seconds": elapsed,
        "seconds_simulating": t_runs,
        "summaries": summaries,
    }
