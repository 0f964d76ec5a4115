"""``robosquad view``: the interactive web viewer (see docs/viewer.md)."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Annotated

import typer

from .common import CliError, check_laws, err, out, resolve_scenario_path


def view_command(
    scenario: Annotated[
        str | None,
        typer.Argument(help="scenario YAML file, or the name of a shipped example "
                       "(none: start the editor on an empty scenario)"),
    ] = None,
    host: Annotated[
        str, typer.Option(help="address to bind; anything but loopback is reachable by others")
    ] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="TCP port (0: any free port)", min=0, max=65535)] = 0,
    browser: Annotated[
        bool, typer.Option("--browser/--no-browser", help="open the page in a web browser")
    ] = True,
    config: Annotated[
        Path | None, typer.Option("--config", help="viewer settings (YAML; see docs/viewer.md)")
    ] = None,
    seed: Annotated[int | None, typer.Option(help="random seed (default: simulation.seed)")] = None,
    edit: Annotated[
        bool, typer.Option("--edit", help="open the page in the scenario editor")
    ] = False,
    workspace: Annotated[
        Path | None,
        typer.Option(help="the only folder the editor saves to and opens from "
                     "(default: the current folder)"),
    ] = None,
    allow_host: Annotated[
        list[str] | None,
        typer.Option("--allow-host", help="another name the page may be opened by "
                     "(repeatable; this machine's own names are allowed)"),
    ] = None,
) -> None:
    """Run SCENARIO live in a local web page: start, pause, step, switch behaviors, set
    noise, inspect robots. Prints the URL; Ctrl-C stops the server."""
    from ..scenario import load_scenario

    try:
        from ..viewer import load_viewer_config, serve
    except ImportError as exc:
        raise CliError(
            f"robosquad view needs the viewer extra ({exc.name} is missing): "
            "pip install 'robosquad[viewer]'"
        ) from None

    path = None
    if scenario is not None:
        path = resolve_scenario_path(scenario)
        # a bad file is an error here, before any server starts
        check_laws(load_scenario(path), str(path))
    ws = Path.cwd() if workspace is None else workspace
    if not ws.is_dir():
        raise CliError(f"--workspace {ws}: expected an existing folder")
    cfg = load_viewer_config(config)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        from ..viewer import check_host

        check_host(host)
    for w in caught:
        err.print(f"warning: {w.message}", markup=False)
    try:
        serve(
            None if path is None else str(path),
            host=host,
            port=port,
            open_browser=browser,
            seed=seed,
            config=cfg,
            announce=lambda line: out.print(line, markup=False, soft_wrap=True),
            check=False,
            workspace=ws,
            edit=edit,
            allow_hosts=tuple(allow_host or ()),
        )
    except OSError as exc:
        raise CliError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None


def register(app: typer.Typer) -> None:
    app.command("view")(view_command)
