"""``python -m robosquad.sweep``: the sweep commands alone (same as ``robosquad sweep ...``)."""

from __future__ import annotations

import typer

from ..cli.sweep import register

app = typer.Typer(
    add_completion=False, no_args_is_help=True, help="robosquad sweeps and reproductions"
)
register(app)

if __name__ == "__main__":
    app()
