"""``robosquad examples``: list the scenarios shipped inside the package
(the catalogue itself is :mod:`robosquad.examples`)."""

from __future__ import annotations

from typing import Annotated

import typer

from ..examples import examples_dir, list_examples
from .common import out


def examples_command(
    paths: Annotated[bool, typer.Option("--paths", help="print the file paths instead")] = False,
) -> None:
    """List the shipped example scenarios, one line each (run one with `robosquad run NAME`)."""
    items = list_examples()
    if paths:
        for ex in items:
            out.print(str(ex.path), soft_wrap=True)
        return
    width = max((len(e.name) for e in items), default=0)
    for ex in items:
        out.print(f"{ex.name:<{width}}  {ex.description}", soft_wrap=True, markup=False)
    out.print(f"\n{len(items)} examples in {examples_dir()}", soft_wrap=True, markup=False)


def register(app: typer.Typer) -> None:
    app.command("examples")(examples_command)
