"""``robosquad validate`` and ``robosquad show``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .common import atomic_write_with, err, load_for_cli, out, warn_scenario


def validate_command(
    scenarios: Annotated[list[str], typer.Argument(help="scenario YAML files (or example names)")],
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", help="override a field: dotted.path=value; repeatable"),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="print nothing when valid")] = False,
) -> None:
    """Check scenario files; exit 2 with the file, field and problem if one is invalid."""
    from ..scenario.loader import ScenarioError

    failed = 0
    for s in scenarios:
        try:
            sc, path, _ = load_for_cli(s, set_ or [])
        except ScenarioError as exc:
            failed += 1
            err.print(f"error: {exc}", markup=False, highlight=False)
            continue
        warn_scenario(sc, path)  # on stderr, even with --quiet: the file is valid all the same
        if not quiet:
            leaders = sum(1 for r in sc.robots if not r.follow)
            edges = sum(len(r.follow) for r in sc.robots)
            out.print(
                f"{path}: ok ({sc.name}: {len(sc.robots)} robots, {leaders} group leader(s), "
                f"{edges} follow edges, {sc.simulation.steps} steps of {sc.simulation.dt} s)",
                soft_wrap=True,
                markup=False,
            )
    if failed:
        if len(scenarios) > 1:
            err.print(f"{failed} of {len(scenarios)} scenario files are invalid")
        raise typer.Exit(2)


def show_command(
    scenario: Annotated[str, typer.Argument(help="scenario YAML file (or example name)")],
    output: Annotated[
        Path | None, typer.Option("--out", "-o", help="PNG to write (default: NAME-layout.png)")
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", help="override a field: dotted.path=value; repeatable"),
    ] = None,
) -> None:
    """Draw the initial layout with the follow graph as arrows (follower -> leader) to a PNG."""
    from .plots import save_layout

    sc, path, _ = load_for_cli(scenario, set_ or [])
    target = output if output is not None else Path(f"{path.stem}-layout.png")
    atomic_write_with(target, lambda tmp: save_layout(tmp, sc))
    out.print(str(target), soft_wrap=True, markup=False)


def register(app: typer.Typer) -> None:
    app.command("validate")(validate_command)
    app.command("show")(show_command)
