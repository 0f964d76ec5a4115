"""``robosquad tune SPEC --out DIR``: tune scenario parameters with optuna."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from .common import Executor, Scheduler, Workers, check_executor_options, err, out, study_progress


def tune_command(
    spec: Annotated[Path, typer.Argument(help="tuning spec (YAML)")],
    out_dir: Annotated[Path, typer.Option("--out", help="output folder (holds study.sqlite)")],
    workers: Workers = None,
    executor: Executor = "local",
    scheduler: Scheduler = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="continue the study stored in OUT")
    ] = False,
    trials: Annotated[
        int | None, typer.Option(help="override the spec's number of trials")
    ] = None,
    budget: Annotated[
        int | None,
        typer.Option(help="simulations to spend: as many whole trials as they buy "
                          "(scenarios x training seeds a trial); instead of --trials"),
    ] = None,
    dry_run: Annotated[
        bool, typer.Option("--dry-run", help="print the plan, run nothing")
    ] = False,
) -> None:
    """Minimize SPEC's objective over its parameters (optuna, stored in OUT/study.sqlite);
    write report.md, best.json, trials.csv, history.png and tuned/<scenario>.yaml to OUT."""
    from ..tune import (
        TuneError,
        TuneStoreError,
        load_tune,
        open_study,
        run_tune,
        runs_per_trial,
        trials_for_budget,
    )

    check_executor_options(executor, workers)
    if trials is not None and trials < 1:
        err.print(f"--trials: expected a positive number, got {trials}", markup=False)
        raise typer.Exit(2)
    if trials is not None and budget is not None:
        err.print("--budget: give --trials or --budget, not both", markup=False)
        raise typer.Exit(2)
    if out_dir.exists() and not out_dir.is_dir():
        err.print(f"--out {out_dir}: exists and is not a folder", markup=False)
        raise typer.Exit(2)
    try:
        plan = load_tune(spec)
    except TuneError as exc:
        err.print(str(exc), markup=False)
        raise typer.Exit(2) from None
    if trials is not None:
        plan.spec.trials = trials
    if budget is not None:
        try:
            plan.spec.trials = trials_for_budget(plan, budget)
        except TuneError as exc:
            err.print(str(exc).replace("\n  budget: ", "\n  --budget: "), markup=False)
            raise typer.Exit(2) from None
    if dry_run:
        try:
            study = open_study(plan, out_dir, resume=True, create=False)
        except TuneStoreError as exc:
            err.print(str(exc), markup=False)
            raise typer.Exit(2) from None
        s = plan.spec
        out.print_json(json.dumps({
            "name": s.name,
            "scenarios": list(plan.scenarios),
            "parameters": {p: par.model_dump() for p, par in s.parameters.items()},
            "objective": s.objective.model_dump(),
            "sampler": s.sampler.model_dump(),
            "trials": s.trials,
            "stored_trials": 0 if study is None else len(study.trials),
            "train_seeds": plan.train_seeds,
            "held_out_seeds": plan.held_out_seeds,
            "runs_per_trial": runs_per_trial(plan),
        }))
        return
    with study_progress(plan.spec.name, plan.spec.trials, "trials") as update:

        def progress(done: int, total: int, best: float | None) -> None:
            update(done, total, "" if best is None else f"(best {best:.4g})")

        try:
            res = run_tune(plan, out_dir, workers=workers, executor=executor,
                           scheduler=scheduler, resume=resume, progress=progress)
        except TuneStoreError as exc:
            err.print(str(exc), markup=False)
            raise typer.Exit(2) from None
    if res.interrupted:
        err.print(
            f"interrupted: {res.trials} of {plan.spec.trials} trials stored in {out_dir}; "
            f"continue with `robosquad tune {spec} --out {out_dir} --resume`", markup=False
        )
        raise typer.Exit(130)
    r = res.results
    line = f"{res.new} trials run, {res.trials} in the study; {res.seconds:.1f} s"
    if r is not None and r.best_number is not None and r.best_held_out is not None:
        line += (f"; best trial {r.best_number}: held-out {r.best_held_out.score:.4g} "
                 f"(defaults {r.defaults_held_out.score:.4g})")
    err.print(line, markup=False)
    for f in res.files:
        out.print(f"  {f}", markup=False)


def register(app: typer.Typer) -> None:
    app.command("tune")(tune_command)
