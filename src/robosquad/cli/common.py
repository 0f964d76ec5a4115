"""Helpers shared by the command modules: loading, overrides, atomic writes, errors."""

from __future__ import annotations

import gc
import os
import re
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console

from ..fileio import atomic_write_bytes, atomic_write_json, atomic_write_text, atomic_write_with  # noqa: F401

if TYPE_CHECKING:  # pragma: no cover
    from ..scenario.model import Scenario

_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def printable(text: str) -> str:
    """``text`` with terminal control characters (escape sequences, bells, carriage
    returns) shown as ``\\xNN``: names and paths from files or the command line are
    printed as they are spelled, never obeyed by the terminal."""
    return _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", text)


class _PlainConsole(Console):
    """A console that prints text literally: no Rich markup (``--out 'x[/]y'`` is a
    folder name, not a closing tag) and no control characters."""

    def print(self, *objects: Any, **kwargs: Any) -> None:  # type: ignore[override]
        kwargs.setdefault("markup", False)
        kwargs.setdefault("highlight", False)
        super().print(
            *(printable(o) if isinstance(o, str) else o for o in objects), **kwargs
        )


err = _PlainConsole(stderr=True, highlight=False, soft_wrap=True)
out = _PlainConsole(highlight=False, soft_wrap=True)


class CliError(Exception):
    """A user error: printed as one message, exit status ``code`` (2 by default)."""

    def __init__(self, message: str, code: int = 2):
        self.code = code
        super().__init__(message)


# --------------------------------------------------------------------------- executors
#: the options of every command that spreads runs over workers (sweep, reproduce,
#: compare, tune)
Workers = Annotated[int | None, typer.Option(help="parallel workers (default: all cores)")]
Executor = Annotated[str, typer.Option(help="local (process pool) or dask")]
Scheduler = Annotated[
    str | None, typer.Option(help="Dask scheduler address (default: start a LocalCluster)")
]


@contextmanager
def study_progress(
    label: str, total: int | None, unit: str = "runs"
) -> Iterator[Callable[..., None]]:
    """A progress bar on stderr for a study command (sweep, compare, tune, reproduce):
    ``label``, the bar, done of ``total`` ``unit``, a free note, elapsed time and ETA.
    Yields ``update(done, total, note="")``."""
    from rich.markup import escape
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    with Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
        TextColumn(unit + "{task.fields[note]}"), TimeElapsedColumn(), TextColumn("ETA"),
        TimeRemainingColumn(), console=err, transient=False,
    ) as bar:
        task = bar.add_task(escape(printable(label)), total=total, note="")

        def update(done: int, total: int | None, note: str = "") -> None:
            bar.update(task, completed=done, total=total, note=f" {note}" if note else "")

        yield update


def check_executor_options(executor: str, workers: int | None) -> None:
    """Refuse an unknown executor or a worker count below 1 (exit status 2)."""
    if executor not in ("local", "dask"):
        err.print(f"--executor: expected 'local' or 'dask', got {executor!r}", markup=False)
        raise typer.Exit(2)
    if workers is not None and workers < 1:
        err.print(f"--workers: expected a positive number, got {workers}", markup=False)
        raise typer.Exit(2)


# --------------------------------------------------------------------------- scenarios
def resolve_scenario_path(arg: str | os.PathLike[str]) -> Path:
    """A scenario file path, or the name of a shipped example (``fig10_column_prediction``)."""
    from ..scenario.loader import resolve_scenario_path as resolve

    return resolve(arg)


def parse_set(items: Sequence[str]) -> dict[str, Any]:
    """``["a.b=1", "robots[2].pose=[0, 1, 90]"]`` -> ``{"a.b": 1, "robots.2.pose": [0, 1, 90]}``.

    Values are parsed as YAML (numbers, booleans, lists, null); ``robots[2]`` and
    ``robots.2`` are the same path.
    """
    outd: dict[str, Any] = {}
    for item in items:
        if "=" not in item:
            raise CliError(f"--set {item!r}: expected dotted.path=value")
        key, raw = item.split("=", 1)
        key = re.sub(r"\[(\d+)\]", r".\1", key.strip()).strip(".")
        if not key or not re.fullmatch(r"[A-Za-z0-9_\-]+(\.[A-Za-z0-9_\-]+)*", key):
            raise CliError(f"--set {item!r}: bad path {key!r}; expected e.g. controller.prediction")
        from ..scenario.loader import ScenarioError, YAMLLimitError, parse_yaml

        try:
            value = parse_yaml(raw, f"--set {item}") if raw.strip() else ""
        except YAMLLimitError as exc:  # an alias bomb is refused, not taken as text
            raise CliError(f"--set {item!r}: {exc.problems[0]}") from None
        except ScenarioError:
            value = raw
        outd[key] = value
    return outd


#: the process runs one command and ends (set by the script's entry point; false when
#: ``main([...])`` is called from Python, as the tests do)
ONE_COMMAND = False


def load_for_cli(
    scenario: str | os.PathLike[str],
    sets: Sequence[str] = (),
    *,
    seed: int | None = None,
    steps: int | None = None,
    loaded: Callable[[Scenario], None] | None = None,
) -> tuple[Scenario, Path, dict[str, Any]]:
    """Load a scenario file with ``--set`` overrides and ``--seed``/``--steps``, by the
    one override rule (:func:`robosquad.scenario.overrides.with_overrides`: set on the
    file's own data, before template expansion); returns (scenario, path, overrides).
    ``loaded(scenario)`` is called once the scenario is valid, before its control laws
    are checked (which imports the engine and numba)."""
    from ..scenario.overrides import OverrideError, with_overrides

    path = resolve_scenario_path(scenario)
    overrides = parse_set(sets)
    if seed is not None:
        if seed < 0:
            raise CliError(f"--seed: expected an integer >= 0, got {seed}")
        overrides["simulation.seed"] = seed
    if steps is not None:
        if steps < 0:
            raise CliError(f"--steps: expected an integer >= 0, got {steps}")
        overrides["simulation.steps"] = steps
    source = str(path)
    if sets:
        source += " (with --set " + ", ".join(sets) + ")"
    try:
        sc = with_overrides(path, overrides, source=source)
    except OverrideError as exc:
        raise CliError(f"--set {exc}") from None
    if ONE_COMMAND:
        # the scenario lives as long as the process: out of the cycle collector's way
        # (it would walk its objects again and again, a second of a 100k-event file)
        gc.freeze()
    if loaded is not None:
        loaded(sc)
    check_laws(sc, source)
    return sc, path, overrides


def warn_scenario(sc: Scenario, source: str | os.PathLike[str]) -> list[str]:
    """Print the scenario's warnings (:mod:`robosquad.scenario.feasibility`) on stderr,
    one ``warning: FILE: ...`` line each, and return them (without the file name)."""
    from ..scenario.feasibility import scenario_warnings

    found = scenario_warnings(sc)
    for w in found:
        err.print(f"warning: {source}: {w}", markup=False, highlight=False)
    return found


def check_laws(sc: Scenario, source: str) -> None:
    """The scenario's control laws exist, accept their parameter blocks and have the
    communication they need; else a :class:`ScenarioError` naming ``source`` and the
    field (``controller.law``, ``robots[k].law``, ``controller.laws.<name>``)."""
    from ..api import check_controllers
    from ..controllers import ControllerError
    from ..scenario.loader import ScenarioError

    try:
        check_controllers(sc)
    except ControllerError as exc:
        raise ScenarioError(source, [str(exc)]) from None


# --------------------------------------------------------------------------- files
# Atomic writers live in robosquad.fileio (shared with the benchmark and sweeps).


def ensure_out_dir(out_dir: Path) -> Path:
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise CliError(f"--out {out_dir}: exists and is not a folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliError(f"--out {out_dir}: cannot create folder ({exc.strerror})") from None
    return out_dir


def run_metadata(result) -> dict[str, str]:
    """What a run's data files say about the run (parquet key-value metadata, the MCAP
    log's metadata record): the robosquad version, the scenario's digest, the seed and
    the resolved scenario's text, which runs again to the same trajectory."""
    from importlib.metadata import PackageNotFoundError, version

    from ..api import scenario_digest
    from ..scenario.loader import dump_scenario

    try:
        installed = version("robosquad")
    except PackageNotFoundError:  # pragma: no cover - run from a source tree
        installed = "unknown"
    sc = result.scenario
    return {
        "robosquad.version": installed,
        "robosquad.scenario_digest": scenario_digest(sc),
        "robosquad.seed": str(int(result.seed)),
        "robosquad.steps": str(int(result.steps)),
        "robosquad.scenario": dump_scenario(sc),
    }
