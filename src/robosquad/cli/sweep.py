"""``robosquad sweep``, ``robosquad results`` and ``robosquad reproduce``."""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table
from rich.text import Text

from .common import (
    CliError,
    Executor,
    Scheduler,
    Workers,
    check_executor_options,
    err,
    out,
    printable,
    study_progress,
)


def sweep_command(
    spec: Annotated[Path, typer.Argument(help="sweep spec (YAML)")],
    out_dir: Annotated[
        Path, typer.Option("--out", help="output folder (results.sqlite goes here)")
    ],
    workers: Workers = None,
    executor: Executor = "local",
    scheduler: Scheduler = None,
    resume: Annotated[bool, typer.Option("--resume", help="skip runs already stored")] = False,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="print the plan, run nothing")] = False,
    max_runs: Annotated[
        int | None,
        typer.Option("--max-runs", help="refuse specs with more runs than this (default 100000)"),
    ] = None,
) -> None:
    """Run every point x replicate of a sweep spec; results go to OUT/results.sqlite."""
    from ..sweep import StoreError, SweepError, default_workers, load_sweep, plan_sweep, run_sweep

    check_executor_options(executor, workers)
    if max_runs is not None and max_runs < 1:
        err.print(f"--max-runs: expected a positive number, got {max_runs}")
        raise typer.Exit(2)
    try:
        sw = load_sweep(spec, max_runs=max_runs)
    except SweepError as exc:
        err.print(str(exc), markup=False, highlight=False)
        raise typer.Exit(2) from None
    if dry_run:
        from ..sweep import describe_plan

        try:
            plan = plan_sweep(sw, out_dir, resume=True, workers=workers or default_workers())
        except StoreError as exc:
            err.print(f"{exc}", highlight=False)
            raise typer.Exit(2) from None
        out.print_json(json.dumps(describe_plan(plan)))
        return
    with study_progress(sw.spec.name, len(sw.runs)) as progress:
        try:
            res = run_sweep(
                sw,
                out_dir,
                workers=workers,
                executor=executor,
                scheduler=scheduler,
                resume=resume,
                progress=progress,
            )
        except StoreError as exc:
            err.print(f"{exc}", highlight=False)
            raise typer.Exit(2) from None
    stored = res.skipped + res.new
    if res.interrupted:
        err.print(
            f"interrupted: {stored} of {res.total} runs stored in {out_dir}; "
            f"continue with `robosquad sweep {spec} --out {out_dir} --resume`"
        )
        raise typer.Exit(130)
    err.print(
        f"{res.new} runs done, {res.skipped} already stored, {res.total} in all; "
        f"{res.seconds:.1f} s -> {out_dir / 'results.sqlite'}"
    )


SUMMARY_METRICS = (
    "average_formation_error",
    "max_formation_error",
    "roughness",
    "collisions_total",
)


def _fmt(v: object) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return f"{v:.4g}"
    return str(v)


def _summary_csv(pcols, mcols, groups, metrics: str | None) -> None:
    """The per-point summary as CSV on stdout: every point, parameter columns by their
    full dotted paths, each metric's mean and standard deviation."""
    import csv as csv_module

    wanted = [m.strip() for m in metrics.split(",")] if metrics else list(mcols)
    shown = [c for c in wanted if c in mcols]
    header = ["base", *(c.removeprefix("param:") for c in pcols), "n"]
    for c in shown:
        header += [c, f"{c}:std"]
    if "formation_lost" in mcols:
        header.append("lost_fraction")
    writer = csv_module.writer(sys.stdout, lineterminator="\n")
    writer.writerow(header)
    for g in groups:
        row = [g["base"], *(g[c] for c in pcols), g["n"]]
        for c in shown:
            row += [g.get(c), g.get(c + ":std")]
        if "formation_lost" in mcols:
            row.append(g.get("lost_fraction"))
        writer.writerow(["" if v is None else json.dumps(v) if isinstance(v, dict | list)
                         else v for v in row])


def results_command(
    out_dir: Annotated[
        Path, typer.Argument(help="a sweep's output folder (or its results.sqlite)")
    ],
    csv: Annotated[
        Path | None, typer.Option("--csv", help="write every run to this CSV file")
    ] = None,
    parquet: Annotated[
        Path | None, typer.Option("--parquet", help="write every run to a Parquet file")
    ] = None,
    limit: Annotated[int, typer.Option(help="at most this many rows in the printed table")] = 50,
    metrics: Annotated[
        str | None,
        typer.Option(help="comma-separated metric columns to show (default: the main ones)"),
    ] = None,
    fmt: Annotated[
        str,
        typer.Option("--format", help="table (for a terminal) or csv: every point, full "
                     "column names, to stdout"),
    ] = "table",
) -> None:
    """Summarize a sweep: mean (and sd) of each metric per parameter point."""
    from ..sweep import StoreError, export_csv, export_parquet, summarize

    if fmt not in ("table", "csv"):
        raise CliError(f"--format: expected 'table' or 'csv', got {fmt!r}")
    try:
        pcols, mcols, groups = summarize(out_dir)
    except StoreError as exc:
        err.print(f"{exc}", highlight=False)
        raise typer.Exit(2) from None
    if fmt == "csv":
        _summary_csv(pcols, mcols, groups, metrics)
        return
    n_runs = sum(g["n"] for g in groups)
    def cell(text: str) -> Text:  # names from the store are shown as spelled
        return Text(printable(text))

    table = Table(title=cell(f"{out_dir}: {n_runs} runs, {len(groups)} points"))
    table.add_column("base")
    for c in pcols:
        table.add_column(cell(".".join(c.removeprefix("param:").split(".")[-2:])))
    table.add_column("n", justify="right")
    wanted = [m.strip() for m in metrics.split(",")] if metrics else list(SUMMARY_METRICS)
    shown = [c for c in wanted if c in mcols and c != "formation_lost"]
    for c in shown:
        table.add_column(c, justify="right")
    if "formation_lost" in mcols:
        table.add_column("lost", justify="right")
    for g in groups[:limit]:
        cells = [g["base"], *(_fmt(g[c]) for c in pcols), str(g["n"])]
        for c in shown:
            sd = g.get(c + ":std")
            cells.append(_fmt(g[c]) + ("" if not sd else f" ± {_fmt(sd)}"))
        if "formation_lost" in mcols:
            cells.append(f"{100 * g['lost_fraction']:.0f}%")
        table.add_row(*(cell(c) for c in cells))
    out.print(table)
    if len(groups) > limit:
        out.print(f"... {len(groups) - limit} more points (use --csv for all)")
    if csv is not None:
        n = export_csv(out_dir, csv)
        err.print(f"{n} runs -> {csv}")
    if parquet is not None:
        try:
            n = export_parquet(out_dir, parquet)
        except StoreError as exc:
            raise CliError(str(exc)) from None
        err.print(f"{n} runs -> {parquet}")


def reproduce_command(
    figure: Annotated[
        str,
        typer.Argument(
            help="fig10, fig23, fig24, fig25, fig27, fig29, fig31, all, sensitivity (every "
            "claim over the thesis' unreported choices), regime (every claim over the cap "
            "scale, x1 to x3) or radio (a lossy, late radio against estimation; fig 27 with "
            "a 120-degree field of view)"
        ),
    ],
    out_dir: Annotated[Path, typer.Option("--out", help="output folder")],
    quick: Annotated[
        bool, typer.Option("--quick", help="coarse grids, few seeds (for CI)")
    ] = False,
    workers: Workers = None,
    executor: Executor = "local",
    scheduler: Scheduler = None,
    regime: Annotated[
        str,
        typer.Option(help="default (chosen by the headroom rule) or saturated (the set before)"),
    ] = "default",
    sensitivity: Annotated[
        Path | None,
        typer.Option(help="a `reproduce sensitivity` output folder for report.md (default: "
                     "OUT/sensitivity when it holds one)"),
    ] = None,
) -> None:
    """Reproduce a figure of Tang (1995) chapter 5: OUT/FIGURE/summary.json and FIGURE.png."""
    from ..experiments import FIGURES, REGIMES, SensitivityFileError, reproduce

    studies = ("all", "sensitivity", "regime", "radio")
    names = list(FIGURES) if figure in studies else [figure]
    if figure not in studies and figure not in FIGURES:
        err.print(
            f"unknown figure {figure!r}; expected one of {', '.join(FIGURES)}, all, sensitivity, "
            "regime or radio"
        )
        raise typer.Exit(2)
    if figure == "radio":
        _reproduce_radio(out_dir, quick, regime != "default" and "--regime"
                         or sensitivity is not None and "--sensitivity"
                         or (executor != "local" or scheduler is not None) and "--executor"
                         or workers is not None and "--workers" or None)
        return
    if regime not in REGIMES:
        err.print(f"--regime: unknown regime {regime!r}; expected one of {', '.join(REGIMES)}")
        raise typer.Exit(2)
    if sensitivity is not None and figure != "all":
        err.print("--sensitivity: only for `reproduce all` (the study goes into its report.md)")
        raise typer.Exit(2)
    if figure in ("sensitivity", "regime"):
        from ..experiments import run_regime, run_sensitivity

        if regime != "default":
            err.print(f"--regime: the {figure} study varies the regime itself; leave it out")
            raise typer.Exit(2)
        t0 = time.perf_counter()
        study = run_sensitivity if figure == "sensitivity" else run_regime
        with study_progress(figure, None) as progress:
            info = study(
                out_dir, quick=quick, workers=workers, executor=executor, scheduler=scheduler,
                progress=progress,
            )
        written = "sensitivity.json" if figure == "sensitivity" else "regime.json, regime.png"
        err.print(f"report: {out_dir / 'report.md'}, {out_dir / written}")
        err.print(f"{info['runs']} runs ({info['simulated']} simulated) in "
                  f"{time.perf_counter() - t0:.1f} s")
        return
    t0 = time.perf_counter()
    with study_progress("reproduce " + figure, None) as progress:
        try:
            summary = reproduce(
                names,
                out_dir,
                quick=quick,
                workers=workers,
                executor=executor,
                scheduler=scheduler,
                progress=progress,
                report=(figure == "all"),
                regime=regime,
                sensitivity=sensitivity,
            )
        except SensitivityFileError as exc:
            raise CliError(str(exc)) from None
    for name in names:
        err.print(f"{name}: {out_dir / name / 'summary.json'}, {out_dir / name / (name + '.png')}")
    if figure == "all":
        err.print(f"report: {out_dir / 'report.md'}")
    err.print(f"{summary['runs']} runs in {time.perf_counter() - t0:.1f} s")


def _reproduce_radio(out_dir: Path, quick: bool, refused: str | None) -> None:
    """``reproduce radio`` (robosquad.experiments.radio)."""
    from ..experiments import run_radio

    if refused:
        err.print(f"{refused}: not for `reproduce radio` (it runs in this process, in the "
                  "default regime)")
        raise typer.Exit(2)
    t0 = time.perf_counter()
    with study_progress("radio", None, "cells") as progress:
        info = run_radio(out_dir, quick=quick, progress=progress)
    err.print(f"report: {out_dir / 'report.md'}, {out_dir / 'summary.json'}, "
              f"{out_dir / 'radio.png'}, {out_dir / 'fov.png'}")
    err.print(f"{info['runs']} runs in {time.perf_counter() - t0:.1f} s")


def register(app: typer.Typer) -> None:
    app.command("sweep")(sweep_command)
    app.command("results")(results_command)
    app.command("reproduce")(reproduce_command)


if __name__ == "__main__":  # pragma: no cover
    _app = typer.Typer(add_completion=False)
    register(_app)
    sys.exit(_app())
