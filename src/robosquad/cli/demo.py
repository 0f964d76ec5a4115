"""``robosquad demo``: run the figure-10 example and say where the outputs are."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .common import out

DEMO_EXAMPLE = "fig10_column_prediction"


def demo_command(
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path("out/demo"),
    example: Annotated[str, typer.Option(help="shipped example to run")] = DEMO_EXAMPLE,
) -> None:
    """Run the 3-robot column with dynamic prediction (thesis fig. 10) into out/demo."""
    from .run import run_scenario

    doc, written = run_scenario(example, out_dir)
    out.print(f"robosquad demo: {doc['scenario']} ({doc['robots']} robots, {doc['steps']} steps)")
    out.print(f"outputs in {out_dir}/:", soft_wrap=True)
    for p in written:
        out.print(f"  {p.name}")
    out.print(
        f"average formation error E_ave = {doc['average_formation_error']:.4f} m "
        f"(max {doc['max_formation_error']:.3f} m, collisions {doc['collisions']['total']})"
    )
    out.print(f"picture: {out_dir / 'snapshot.png'}", soft_wrap=True)


def register(app: typer.Typer) -> None:
    app.command("demo")(demo_command)
