"""The ``robosquad`` command line (typer).

Layout
------
Each command group lives in its own module under ``robosquad.cli`` and exposes
``register(app: typer.Typer) -> None``, which adds its commands to the app.
:data:`COMMAND_MODULES` below is the one list of those modules: a new group adds
one line there (``"robosquad.cli.sweep"``, ``"robosquad.cli.view"``, ...).

Shared helpers (scenario loading with ``--set`` overrides, example lookup, atomic
writes, error reporting) are in :mod:`robosquad.cli.common`.

Extension point for exports
---------------------------
``robosquad run`` already accepts ``--gif``, ``--mp4`` and ``--html``. When any of
them is given, ``run`` imports ``robosquad.cli.exports`` and calls
``write_exports(result, out_dir, flags) -> list[pathlib.Path]`` after writing its
own files, where ``flags`` is a dict ``{"gif": bool, "mp4": bool, "html": bool}``
and ``result`` the :class:`robosquad.api.Result`; the returned paths are listed.
Without that module the flags fail with exit status 2 and a clear message.

Exit status
-----------
0 on success; 2 for invalid input (bad scenario, bad option, missing file, a control
law that cannot run the scenario) with a message that names the file and field and
never a traceback; 1 for other errors
(a traceback is printed only with ``ROBOSQUAD_DEBUG=1``); 130 on Ctrl-C.
"""

from __future__ import annotations

import importlib
import os
import sys

import typer

try:  # recent typer releases carry their own copy of click
    from typer._click import exceptions as _cx
except ImportError:  # pragma: no cover - older typer on top of click
    from click import exceptions as _cx

_EXIT: tuple[type[BaseException], ...] = tuple(
    {typer.Exit, *(getattr(_cx, "Exit", typer.Exit),)}
)
_ABORT: tuple[type[BaseException], ...] = tuple(
    {typer.Abort, *(getattr(_cx, "Abort", typer.Abort),)}
)
_USAGE: tuple[type[BaseException], ...] = (_cx.ClickException,)


def _click(name: str) -> tuple[type[BaseException], ...]:
    """The standalone click's exception ``name``, when something imported click (typer
    has its own copy; the standalone one is not imported for it, 15-40 ms)."""
    mod = sys.modules.get("click.exceptions")
    return (getattr(mod, name),) if mod is not None and mod is not _cx else ()


#: Modules that register commands; order is the order of ``robosquad --help``.
COMMAND_MODULES: list[str] = [
    "robosquad.cli.run",
    "robosquad.cli.check",
    "robosquad.cli.examples",
    "robosquad.cli.demo",
    "robosquad.cli.bench",
    "robosquad.cli.sweep",
    "robosquad.cli.compare",
    "robosquad.cli.tune",
    "robosquad.cli.view",
    "robosquad.cli.design",
]

app = typer.Typer(
    name="robosquad",
    help="Formation marching of differential-drive robots (after Tang 1995).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        from importlib.metadata import PackageNotFoundError, version

        try:
            v = version("robosquad")
        except PackageNotFoundError:  # pragma: no cover - run from a source tree
            v = "(version unknown: not installed)"
        typer.echo(f"robosquad {v}")
        raise typer.Exit(0)


@app.callback()
def _root(
    show_version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="print the version and exit"
    ),
) -> None:
    """Formation marching of differential-drive robots (after Tang 1995).

    Run `robosquad COMMAND --help` for the options of each command.
    """


def _register_all() -> None:
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(app)


_register_all()


def _loaded_class(module: str, name: str):
    """A callable giving ``(cls,)`` once ``module`` is imported, ``()`` before."""

    def get() -> tuple[type[BaseException], ...]:
        mod = sys.modules.get(module)
        return (getattr(mod, name),) if mod is not None else ()

    return get


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``robosquad`` script; returns the exit status."""
    from .common import CliError, err

    # the error classes of layers a command may never have loaded: looked up, not
    # imported, so that `robosquad --help` does not load pydantic and numba for them
    scenario_error = _loaded_class("robosquad.scenario.loader", "ScenarioError")
    controller_error = _loaded_class("robosquad.law.contract", "ControllerError")
    output_error = _loaded_class("robosquad.fileio", "OutputError")

    args = sys.argv[1:] if argv is None else list(argv)
    if argv is None:  # the process is this one command (the script, python -m)
        from . import common

        common.ONE_COMMAND = True
    command = typer.main.get_command(app)
    try:
        rv = command.main(args=args, prog_name="robosquad", standalone_mode=False)
    except _EXIT + _click("Exit") as exc:
        return int(getattr(exc, "exit_code", 0) or 0)
    except _ABORT + _click("Abort"):
        err.print("aborted")
        return 130
    except _USAGE + _click("ClickException") as exc:  # usage: unknown option, missing argument
        exc.show()
        return int(getattr(exc, "exit_code", 2) or 2)
    except CliError as exc:
        err.print(f"error: {exc}", markup=False, highlight=False)
        return exc.code
    except KeyboardInterrupt:
        err.print("interrupted")
        return 130
    except ImportError as exc:  # an optional dependency (extra) is not installed
        err.print(f"error: {exc}", markup=False, highlight=False)
        return 1
    except Exception as exc:  # noqa: BLE001 - last resort: one line, no traceback
        # a bad scenario, or a control law that refused it (both name the field)
        if isinstance(exc, scenario_error() + controller_error() + output_error()):
            err.print(f"error: {exc}", markup=False, highlight=False)
            return 2
        if os.environ.get("ROBOSQUAD_DEBUG"):
            raise
        err.print(f"internal error: {type(exc).__name__}: {exc}", markup=False, highlight=False)
        err.print("(set ROBOSQUAD_DEBUG=1 for a traceback)")
        return 1
    return rv if isinstance(rv, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
