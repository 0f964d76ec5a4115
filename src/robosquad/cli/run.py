"""``robosquad run``: simulate a scenario file and write its outputs.

Outputs in ``--out DIR`` (each written atomically: temporary file + ``os.replace``):

* ``metrics.json``: scenario, seed, steps, dt, robots, robot_ids, the headline
  metrics of :func:`robosquad.api.simulate` and ``formation`` (slot of each robot id);
* ``trajectory.csv`` (or ``.parquet`` with ``--format parquet``, ``both`` for both):
  ``step,time,robot,x,y,theta,v,omega,left_wheel,right_wheel`` (world frame, radians);
* ``snapshot.png``: obstacles, paths, tracks and the robots at a few steps;
* ``scenario.resolved.yaml``: the expanded scenario with every default, the seed and
  steps used; ``robosquad run DIR/scenario.resolved.yaml`` repeats the run exactly.

Exports (``--gif/--mp4/--html``) go through ``robosquad.cli.exports.write_exports``;
see :mod:`robosquad.cli`. ``--mcap FILE`` writes the run as ROS 2 messages to FILE
(``robosquad.cli.exports.write_mcap``; the ``ros`` extra, docs/ros.md).
"""

from __future__ import annotations

import gc
import importlib
import io
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.markup import escape

from . import common
from .common import (
    CliError,
    atomic_write_json,
    atomic_write_text,
    atomic_write_with,
    ensure_out_dir,
    err,
    load_for_cli,
    out,
    printable,
    run_metadata,
    warn_scenario,
)
from .outdir import check_memory, parse_memory, staged_outputs

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

TRAJECTORY_COLUMNS = (
    "step",
    "time",
    "robot",
    "x",
    "y",
    "theta",
    "v",
    "omega",
    "left_wheel",
    "right_wheel",
    "present",
    "active",
)
#: the columns that are 0/1 in the CSV and bool in parquet (api.Result.present, .active)
MASK_COLUMNS = ("present", "active")
FORMATS = ("csv", "parquet", "both")
#: runs with at least this many robot-steps show a progress bar
PROGRESS_THRESHOLD = 20_000


def trajectory_table(result) -> dict[str, np.ndarray]:
    """Columns of the long-format trajectory table (one row per step and robot)."""
    import numpy as np  # here, not at the top: `robosquad --help` does not need it

    T1, N, _ = result.trajectory.shape
    steps = np.repeat(np.arange(T1), N)
    return {
        "step": steps,
        "time": steps * result.dt,
        "robot": np.tile(np.asarray(result.robot_ids, dtype=np.int64), T1),
        "x": result.trajectory[:, :, 0].ravel(),
        "y": result.trajectory[:, :, 1].ravel(),
        "theta": result.trajectory[:, :, 2].ravel(),
        "v": result.velocities[:, :, 0].ravel(),
        "omega": result.velocities[:, :, 1].ravel(),
        "left_wheel": result.wheel_speeds[:, :, 0].ravel(),
        "right_wheel": result.wheel_speeds[:, :, 1].ravel(),
        "present": np.asarray(result.present, dtype=bool).ravel(),
        "active": np.asarray(result.active, dtype=bool).ravel(),
    }


def write_csv(path: Path, result) -> Path:
    import numpy as np

    cols = trajectory_table(result)
    buf = io.StringIO()
    buf.write(",".join(TRAJECTORY_COLUMNS) + "\n")
    ints = np.column_stack([cols["step"], cols["robot"]])
    floats = np.column_stack([cols[c] for c in TRAJECTORY_COLUMNS
                              if c not in ("step", "robot", *MASK_COLUMNS)])
    masks = np.column_stack([cols[c].astype(np.int64) for c in MASK_COLUMNS])
    # repr-precision floats so the file holds the exact trajectory
    body = np.column_stack(
        [ints[:, 0].astype(object), floats[:, 0], ints[:, 1].astype(object), floats[:, 1:],
         masks.astype(object)]
    )
    fmt = (["%d", "%.17g", "%d"] + ["%.17g"] * (len(TRAJECTORY_COLUMNS) - 3 - len(MASK_COLUMNS))
           + ["%d"] * len(MASK_COLUMNS))
    np.savetxt(buf, body, fmt=fmt, delimiter=",")
    return atomic_write_text(path, buf.getvalue())


def write_parquet(path: Path, result) -> Path:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise CliError("--format parquet needs pyarrow: pip install 'robosquad[parquet]'") from None
    cols = trajectory_table(result)
    # the types come from this schema, never from the values
    kinds = {"step": pa.int64(), "robot": pa.int64(), "present": pa.bool_(),
             "active": pa.bool_()}
    schema = pa.schema([pa.field(c, kinds.get(c, pa.float64()), nullable=False)
                        for c in TRAJECTORY_COLUMNS], metadata=run_metadata(result))
    table = pa.table({c: pa.array(cols[c], type=schema.field(c).type)
                      for c in TRAJECTORY_COLUMNS}, schema=schema)
    return atomic_write_with(path, lambda tmp: pq.write_table(table, tmp))


def parse_snapshots(spec: str | None, steps: int) -> list[int] | None:
    """``"4"`` -> 4 evenly spread steps; ``"0,172,351,598"`` -> those steps; None -> default."""
    if spec is None:
        return None
    from .plots import snapshot_steps

    text = str(spec).strip()
    try:
        if "," in text:
            wanted = [int(v) for v in text.split(",") if v.strip()]
        else:
            count = int(text)
            if count < 1:
                raise ValueError
            return snapshot_steps(steps, count) if count > 1 else [steps]
    except ValueError:
        raise CliError(
            f"--snapshots {spec!r}: expected a count (4) or comma-separated steps (0,172,351,598)"
        ) from None
    bad = [v for v in wanted if not 0 <= v <= steps]
    if bad or not wanted:
        raise CliError(f"--snapshots: steps must lie in 0..{steps}, got {bad or wanted}")
    return sorted(set(wanted))


def metrics_document(
    result, scenario_file: str, overrides: dict[str, Any], seconds: float,
    warnings: list[str] | None = None,
) -> dict:
    sc = result.scenario
    doc = {
        "scenario": sc.name,
        "scenario_file": scenario_file,
        "seed": int(result.seed),
        "steps": int(result.steps),
        "dt": float(result.dt),
        "robots": len(result.robot_ids),
        "robot_ids": [int(i) for i in result.robot_ids],
    }
    doc.update(result.metrics)
    doc["formation"] = {str(k): v for k, v in result.formation_by_id().items()}
    doc["overrides"] = overrides
    doc["wall_seconds"] = round(seconds, 3)
    # what validation let through but the run could not do as written (feasibility)
    doc["warnings"] = list(warnings or [])
    return doc


def check_threads(threads: int) -> None:
    """``--threads`` within numba's thread count (imports numba)."""
    import numba

    if not 1 <= threads <= numba.config.NUMBA_NUM_THREADS:
        raise CliError(
            f"--threads: expected an integer from 1 to {numba.config.NUMBA_NUM_THREADS}, "
            f"got {threads}"
        )


def _simulate(simulate, sc, path: Path, **kw):
    """``simulate(sc)``; a control law's error during the run names the file (exit 2)."""
    from ..controllers import ControllerError

    try:
        return simulate(sc, **kw)
    except ControllerError as exc:
        raise CliError(f"{path}: {exc}") from None


def run_scenario(
    scenario: str,
    out_dir: Path,
    *,
    seed: int | None = None,
    steps: int | None = None,
    sets: list[str] | None = None,
    fmt: str = "csv",
    snapshot: bool = True,
    progress: bool | None = None,
    exports: dict[str, bool] | None = None,
    snapshots: str | None = None,
    threads: int = 1,
    max_memory: str | None = None,
    mcap: Path | None = None,
) -> tuple[dict, list[Path]]:
    """Everything ``robosquad run`` does; returns (metrics document, written paths)."""
    if fmt not in FORMATS:
        raise CliError(f"--format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    from .drawer import Drawer
    from .drawer import start as start_drawer

    drawer: Drawer | None = None

    def loaded(sc) -> None:
        nonlocal drawer
        # a child imports the snapshot's drawing while this process imports numba and
        # simulates (the scenario is all it needs from here)
        drawer = start_drawer(sc) if snapshot else None
        check_threads(threads)

    # the process's cycle collector paused while the scenario's models, numba and the
    # engine are imported (objects by the hundred thousand, none of them garbage, which
    # it would walk again and again: about a tenth of a short run's CPU), then what they
    # built is kept out of its way
    paused = common.ONE_COMMAND and gc.isenabled()
    try:
        try:
            if paused:
                gc.disable()
            if mcap is not None:
                from .exports import check_mcap

                check_mcap(Path(mcap))
            sc, path, overrides = load_for_cli(
                scenario, sets or [], seed=seed, steps=steps, loaded=loaded)
        except Exception:
            check_threads(threads)  # a bad --threads is reported first, as it is checked first
            raise
        finally:
            if paused:
                gc.enable()
                gc.freeze()
        warnings = warn_scenario(sc, path)
        snap_steps = parse_snapshots(snapshots, sc.simulation.steps)
        # before anything is allocated or any folder touched: can the run fit?
        check_memory(len(sc.robots), sc.simulation.steps, fmt, parse_memory(max_memory))
        out_dir = ensure_out_dir(out_dir)
        with staged_outputs(out_dir) as stage:
            doc, written = _run_into(
                sc, path, overrides, stage, out_dir, fmt=fmt, snapshot=snapshot,
                progress=progress, exports=exports, snap_steps=snap_steps, threads=threads,
                mcap=mcap, warnings=warnings, drawer=drawer,
            )
    finally:
        if drawer is not None:
            drawer.close()
    # the staged files now lie in out_dir under the same names
    return doc, [out_dir / p.name if p.parent == stage else p for p in written]


def _run_into(
    sc, path, overrides, stage, out_dir, *, fmt, snapshot, progress, exports, snap_steps, threads,
    mcap=None, warnings=None, drawer=None,
):
    """Simulate and write every output into ``stage`` (moved to ``out_dir`` after)."""
    from ..api import simulate
    from ..scenario.loader import dump_scenario
    from .plots import save_snapshot

    n_steps = sc.simulation.steps
    work = n_steps * len(sc.robots)
    show = (work >= PROGRESS_THRESHOLD) if progress is None else progress
    t0 = time.perf_counter()
    if show:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeRemainingColumn,
        )

        with Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("steps"),
            TimeRemainingColumn(),
            console=err,
            transient=True,
        ) as bar:
            task = bar.add_task(escape(printable(sc.name)), total=n_steps)
            every = max(1, n_steps // 200)

            def tick(done: int, total: int) -> None:
                if done % every == 0 or done == total:
                    bar.update(task, completed=done)

            result = _simulate(simulate, sc, path, progress=tick, threads=threads)
    else:
        result = _simulate(simulate, sc, path, threads=threads)
    seconds = time.perf_counter() - t0
    written: list[Path] = []
    late = event_range_warnings(result)
    for w in late:
        err.print(f"warning: {path}: {w}", markup=False, highlight=False)
    doc = metrics_document(result, str(path), overrides, seconds, [*(warnings or []), *late])
    if snapshot:
        e_ave = result.metrics["average_formation_error"]
        title = f"{sc.name}: E_ave = {e_ave:.3f} m, seed {result.seed}"
        kw = {"dt": result.dt, "title": title, "steps": snap_steps, "routes": result.routes}
        if drawer is not None:  # the child draws while the other files are written
            drawer.send(stage, result.trajectory, **kw)
    header = (
        f"robosquad resolved scenario: {path}"
        + (f" with {overrides}" if overrides else "")
        + f"\nre-run: robosquad run {out_dir / 'scenario.resolved.yaml'} --out DIR"
    )
    written.append(atomic_write_text(stage / "scenario.resolved.yaml", dump_scenario(sc, header)))
    if fmt in ("csv", "both"):
        written.append(write_csv(stage / "trajectory.csv", result))
    if fmt in ("parquet", "both"):
        written.append(write_parquet(stage / "trajectory.parquet", result))
    if snapshot:

        def draw(tmp: Path) -> None:
            if drawer is None or not drawer.finish(tmp):
                save_snapshot(tmp, sc, result.trajectory, **kw)

        written.append(atomic_write_with(stage / "snapshot.png", draw))
    if exports and any(exports.values()):
        try:
            mod = importlib.import_module("robosquad.cli.exports")
        except ModuleNotFoundError:
            raise CliError(
                "--gif/--mp4/--html: exports are not available in this installation "
                "(robosquad.cli.exports is missing)"
            ) from None
        written.extend(Path(p) for p in mod.write_exports(result, stage, dict(exports)))
    if mcap is not None:
        from .exports import write_mcap

        written.append(write_mcap(result, Path(mcap)))
    # metrics.json last: its presence means the run's outputs are complete
    written.append(atomic_write_json(stage / "metrics.json", doc))
    return doc, written


def run_command(
    scenario: Annotated[
        str, typer.Argument(help="scenario YAML file, or the name of a shipped example")
    ],
    out_dir: Annotated[
        Path, typer.Option("--out", "-o", help="output folder (created if needed)")
    ] = Path("out/run"),
    seed: Annotated[int | None, typer.Option(help="random seed (default: simulation.seed)")] = None,
    steps: Annotated[
        int | None, typer.Option(help="number of ticks (default: simulation.steps)")
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", help="override a field: dotted.path=value (YAML value); repeatable"),
    ] = None,
    fmt: Annotated[
        str, typer.Option("--format", help="trajectory file: csv, parquet or both")
    ] = "csv",
    snapshot: Annotated[bool, typer.Option(help="write snapshot.png")] = True,
    snapshots: Annotated[
        str | None,
        typer.Option(
            "--snapshots",
            help="robots drawn at N evenly spread steps, or at listed steps: 0,172,351,598",
        ),
    ] = None,
    progress: Annotated[
        bool | None, typer.Option(help="progress bar (default: on for long runs)")
    ] = None,
    gif: Annotated[
        bool, typer.Option("--gif", help="also write an animated GIF (viewer exports)")
    ] = False,
    mp4: Annotated[
        bool, typer.Option("--mp4", help="also write an MP4 video (viewer exports)")
    ] = False,
    html: Annotated[
        bool, typer.Option("--html", help="also write a self-contained HTML replay")
    ] = False,
    mcap: Annotated[
        Path | None,
        typer.Option(
            "--mcap", help="also write ROS 2 messages to this MCAP file (extra ros; docs/ros.md)"
        ),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="print nothing on success")] = False,
    max_memory: Annotated[
        str | None,
        typer.Option(
            "--max-memory",
            help="refuse a run estimated to need more (4G, 512M; default half the machine)",
        ),
    ] = None,
    threads: Annotated[
        int, typer.Option(help="threads for the compiled tick (the result is the same)")
    ] = 1,
) -> None:
    """Simulate SCENARIO; write metrics, trajectory, snapshot and resolved scenario to --out.

    Files: metrics.json, trajectory.csv (--format parquet/both), snapshot.png and
    scenario.resolved.yaml, which re-runs identically. --set applies to the file's own
    keys before templates are expanded (e.g. --set formation.count=12).
    """
    doc, written = run_scenario(
        scenario,
        out_dir,
        seed=seed,
        steps=steps,
        sets=set_ or [],
        fmt=fmt,
        snapshot=snapshot,
        progress=progress,
        exports={"gif": gif, "mp4": mp4, "html": html},
        snapshots=snapshots,
        max_memory=max_memory,
        threads=threads,
        mcap=mcap,
    )
    if not quiet:
        fl = doc["formation_lost"]
        lost = "no" if fl is None else f"at {fl:.1f} s"
        out.print(
            f"{doc['scenario']}: {doc['robots']} robots, {doc['steps']} steps, seed {doc['seed']}: "
            f"{summary_error(doc)}, "
            f"collisions {doc['collisions']['total']}, "
            f"formation lost {lost} "
            f"({doc['wall_seconds']:.1f} s)"
        )
        for p in written:
            out.print(f"  {p}")


def event_range_warnings(result) -> list[str]:
    """``formation`` events that give a robot leaders of which none is within
    ``sensing.robot.range`` where the robots stood when the event applied: the robot sees
    no leader then (and stands still) - the events' twin of the start-pose warning."""
    import math

    from ..scenario.events import action_of, event_tick

    sc = result.scenario
    reach = sc.sensing.robot.range
    index = {int(i): k for k, i in enumerate(result.robot_ids)}
    out = []
    for n, ev in enumerate(sc.events):
        name, act = action_of(ev)
        k = event_tick(ev.at, sc.simulation.dt)
        if name != "formation" or k > result.steps:
            continue
        pose = result.trajectory[k]
        for rid, recs in act.follow.items():
            if not recs or rid not in index:
                continue
            me = pose[index[rid]]
            gaps = [math.hypot(*(pose[index[r.robot]][:2] - me[:2])) for r in recs
                    if r.robot in index]
            if gaps and min(gaps) > reach:
                leaders = ", ".join(str(r.robot) for r in recs)
                out.append(
                    f"events[{n}].formation.follow.{rid}: at {ev.at:g} s robot {rid} is "
                    f"{min(gaps):.3g} m from its nearest new leader (of {leaders}), beyond "
                    f"sensing.robot.range {reach:g} m; it sees no leader then")
    return out


def summary_error(doc: dict) -> str:
    """The summary line's formation error: E_ave of the team, or with several groups each
    group's own E_ave (the team-wide one mixes their distances apart). Where a group
    steers by its own frame (``along_motion`` in the metrics) the line says so and gives
    the team's E_ave along the motion too."""
    groups = doc.get("groups") or []
    along = doc.get("along_motion")
    also = "" if along is None else (
        f" in the frame the group steers by ({along['average_formation_error']:.4f} m "
        "along its motion)")
    if len(groups) < 2:
        return f"E_ave = {doc['average_formation_error']:.4f} m{also}"

    def num(v: Any) -> str:
        return "n/a" if v is None else f"{v:.4f}"

    each = ", ".join(f"group {g['leader']} {num(g['average_formation_error'])}" for g in groups)
    return f"E_ave per group: {each} m{also}"


def register(app: typer.Typer) -> None:
    app.command("run")(run_command)
