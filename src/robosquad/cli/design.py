"""``robosquad design FORMATION --out DIR``: following-sequence design (docs/design.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .common import CliError, ensure_out_dir, out


def _params(items: list[str]) -> dict:
    import yaml

    params = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise CliError(f"--param {item!r}: expected name=value (e.g. rows=3)")
        try:
            params[key.strip()] = yaml.safe_load(raw)
        except yaml.YAMLError:
            params[key.strip()] = raw
    return params


_FORMATION_HELP = (
    "a thesis group (A, B, C, line3, grid6, pyramid10), a shape template (grid, pyramid, v, "
    "...; parameters with --param) or a scenario file / example name"
)
_PARAM_HELP = "shape parameter name=value (count=7, rows=3, spacing=1.5); repeatable"
_MODEL_HELP = ('ranking model: "loop" (the closed-loop model), "noise" (the noise model), '
               '"sim" (the noise model\'s best 40, ranked by 8 runs each) or '
               '"auto" (loop on a straight path, noise on one that turns)')
_PATH_HELP = 'leader path of the validation runs: "1", "L" or "8" (default: the file\'s, else "1")'


def design_command(
    formation: Annotated[str, typer.Argument(help=_FORMATION_HELP)],
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="output folder")] = Path(
        "out/design"
    ),
    param: Annotated[list[str] | None, typer.Option("--param", help=_PARAM_HELP)] = None,
    sensor_range: Annotated[
        float | None, typer.Option("--range", help="sensor range, m (default: the file's, else 5)")
    ] = None,
    diameter: Annotated[
        float | None, typer.Option(help="robot diameter, m (default: the file's, else 0.3)")
    ] = None,
    max_leaders: Annotated[int, typer.Option(help="leaders per robot at most (1: single)")] = 2,
    path: Annotated[str | None, typer.Option(help=_PATH_HELP)] = None,
    distance_variance: Annotated[float, typer.Option(help="sensor distance variance, m^2")] = 0.01,
    angle_variance: Annotated[float, typer.Option(help="sensor bearing variance, rad^2")] = 0.01,
    top: Annotated[int, typer.Option(help="simulate this many best-predicted graphs")] = 10,
    random: Annotated[int, typer.Option(help="... and this many others drawn at random")] = 14,
    seeds: Annotated[int, typer.Option(help="runs per simulated graph (common seeds)")] = 16,
    base_seed: Annotated[int, typer.Option(help="first seed of the runs")] = 1995,
    seed: Annotated[int, typer.Option(help="seed of the sampling and the random picks")] = 0,
    samples: Annotated[int, typer.Option(help="random graphs drawn when not enumerating")] = 3000,
    exhaustive_limit: Annotated[
        int, typer.Option(help="enumerate when there are at most this many leader assignments")
    ] = 300_000,
    steps: Annotated[int | None, typer.Option(help="ticks per run (default: the path's)")] = None,
    model: Annotated[str, typer.Option(help=_MODEL_HELP)] = "auto",
    screen: Annotated[
        int, typer.Option(help="the closed-loop model orders the noise model's best this many")
    ] = 400,
    no_plot: Annotated[bool, typer.Option("--no-plot", help="skip candidates.png")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="print only the summary")] = False,
) -> None:
    """Search follow graphs for a formation, rank them by predicted error, check the
    ranking by simulation and write the best graph as a scenario."""
    from ..design import DesignError, Options, resolve, run_design, table, write_outputs

    try:
        form = resolve(formation, _params(param or []), diameter=diameter,
                       sensor_range=sensor_range)
        opts = Options(
            max_leaders=max_leaders, exhaustive_limit=exhaustive_limit, samples=samples,
            top=top, random=random, seeds=seeds, base_seed=base_seed, seed=seed, path=path,
            steps=steps, distance_variance=distance_variance, angle_variance=angle_variance,
            model=model, screen=screen,
        )
        opts.check()
        target = ensure_out_dir(out_dir)
        res = run_design(form, opts)
    except DesignError as exc:
        raise CliError(str(exc)) from None
    files = write_outputs(res, target, picture=not no_plot)
    if not quiet:
        out.print(table(res), markup=False, highlight=False)
        for c in sorted(res["validated"], key=lambda c: c.predicted_rank):
            for label in c.labels:
                if label.startswith("fig30"):
                    out.print(
                        f"{label}: predicted rank {c.predicted_rank} of {len(res['candidates'])}, "
                        f"simulated rank {c.simulated_rank} of {len(res['validated'])}",
                        markup=False)
    corr, half = res["correlation"], res["correlation_top_half"]
    rho = "n/a" if corr["rho"] is None else f"{corr['rho']:.3f}"
    rho_half = "n/a" if half["rho"] is None else f"{half['rho']:.3f}"
    best = res["best"]
    out.print(
        f"{form.name}: {len(res['candidates'])} candidates ({res['method']}), "
        f"{len(res['validated'])} simulated x {opts.seeds} seeds; Spearman(predicted, "
        f"simulated) = {rho} over {corr['n']} graphs, {rho_half} over the better "
        f"{half['n']}; best E_ave {best.simulated['mean']:.4f} m",
        markup=False, highlight=False,
    )
    if not quiet:
        for f in files:
            out.print(f"  {f}", markup=False, highlight=False)


def register(app: typer.Typer) -> None:
    app.command("design")(design_command)
