"""``robosquad bench``: the engine benchmark (:func:`robosquad.bench.main`)."""

from __future__ import annotations

import typer


def bench_command(ctx: typer.Context) -> None:
    """Run the engine benchmark; options go to `python -m robosquad.bench` (try `-- --help`)."""
    from .. import bench

    code = bench.main(list(ctx.args))
    raise typer.Exit(int(code or 0))


def register(app: typer.Typer) -> None:
    app.command(
        "bench",
        context_settings={"allow_extra_args": True, "ignore_unknown_options": True},
    )(bench_command)
