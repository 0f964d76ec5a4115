"""``robosquad compare SPEC --out DIR``: controllers side by side on common seeds."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from .common import Executor, Scheduler, Workers, check_executor_options, err, out, study_progress


def compare_command(
    spec: Annotated[Path, typer.Argument(help="comparison spec (YAML)")],
    out_dir: Annotated[Path, typer.Option("--out", help="output folder")],
    workers: Workers = None,
    executor: Executor = "local",
    scheduler: Scheduler = None,
    resume: Annotated[bool, typer.Option("--resume", help="skip runs already stored")] = False,
    dry_run: Annotated[
        bool, typer.Option("--dry-run", help="print the plan, run nothing")
    ] = False,
    tune: Annotated[
        int | None, typer.Option("--tune", metavar="BUDGET",
                                 help="first tune every controller with BUDGET simulations "
                                      "each, then compare the defaults and tuned")
    ] = None,
) -> None:
    """Run every controller of SPEC on the same scenarios and seeds; write report.md,
    comparison.sqlite, CSV tables and figures to OUT."""
    from ..compare import CompareError, load_compare, run_compare, stored_runs
    from ..study import StoreError

    check_executor_options(executor, workers)
    try:
        plan = load_compare(spec)
    except CompareError as exc:
        err.print(str(exc), markup=False)
        raise typer.Exit(2) from None
    if tune is not None:
        _compare_tuned(plan, out_dir, tune, workers=workers, executor=executor,
                       scheduler=scheduler, resume=resume, dry_run=dry_run)
        return
    if dry_run:
        try:
            stored = stored_runs(plan, out_dir)
        except StoreError as exc:
            err.print(str(exc), markup=False)
            raise typer.Exit(2) from None
        out.print_json(json.dumps({
            "name": plan.spec.name,
            "controllers": list(plan.spec.controllers),
            "reference": plan.spec.reference_name,
            "scenarios": plan.scenario_names,
            "noise_levels": plan.spec.noise.levels,
            "communication": plan.spec.comm_values,
            "seeds": plan.seeds,
            "runs": plan.runs,
            "stored": stored,
            "sweeps": len(plan.sweeps),
            "skipped": [vars(s) for s in plan.skipped],
        }))
        return
    with study_progress(plan.spec.name, plan.runs) as progress:
        try:
            res = run_compare(
                plan, out_dir, workers=workers, executor=executor, scheduler=scheduler,
                resume=resume, progress=progress,
            )
        except StoreError as exc:
            err.print(str(exc), markup=False)
            raise typer.Exit(2) from None
    if res.interrupted:
        err.print(
            f"interrupted: {res.skipped + res.new} of {res.total} runs stored in {out_dir}; "
            f"continue with `robosquad compare {spec} --out {out_dir} --resume`", markup=False
        )
        raise typer.Exit(130)
    err.print(f"{res.new} runs done, {res.skipped} already stored, {res.total} in all; "
              f"{res.seconds:.1f} s", markup=False)
    for f in res.files:
        out.print(f"  {f}", markup=False)


def register(app: typer.Typer) -> None:
    app.command("compare")(compare_command)


def _compare_tuned(plan, out_dir: Path, budget: int, *, workers, executor, scheduler,
                   resume: bool, dry_run: bool) -> None:
    """``--tune BUDGET``: the studies, then both comparisons (robosquad.compare.tune)."""
    from ..compare import run_compare_tuned
    from ..sweep import StoreError
    from ..tune import TuneError

    if resume or dry_run:
        err.print("--tune: runs from scratch; leave out --resume and --dry-run", markup=False)
        raise typer.Exit(2)
    if budget < 1:
        err.print(f"--tune: expected a positive number of simulations, got {budget}",
                  markup=False)
        raise typer.Exit(2)
    try:
        res = run_compare_tuned(plan, out_dir, budget, workers=workers, executor=executor,
                                scheduler=scheduler,
                                progress=lambda name: err.print(f"tuning {name}", markup=False))
    except (TuneError, StoreError) as exc:
        err.print(str(exc), markup=False)
        raise typer.Exit(2) from None
    err.print(f"{len(res['studies'])} controllers tuned with {budget} runs each", markup=False)
    out.print(str(out_dir / "tuned.md"), markup=False)
