"""An output folder that never holds a mix of two runs, and the memory a run needs.

``robosquad run`` writes its files through :func:`staged_outputs`:

* a lock (``fcntl.flock`` on ``DIR/.robosquad.lock``) keeps a second writer out of
  the folder while the first one works; the kernel drops it when the process dies,
  so a killed run never leaves the folder locked;
* the outputs of an earlier run (every name of :data:`RUN_OUTPUTS`) and the
  leftovers of a killed one (``.run-*`` staging folders, ``.name.*`` temporary
  files of the atomic writers) are removed before anything new appears, so a
  failure can never leave an old ``metrics.json`` beside a new trajectory;
* the new files are written into a staging folder inside ``DIR`` and moved into
  place at the end, ``metrics.json`` last: its presence means the set is complete.

SIGTERM is turned into an ordinary exit while the outputs are staged, so that the
staging folder is removed then too; after SIGKILL the next run clears it.

:func:`run_memory_estimate` is the arithmetic ``run --max-memory`` checks before
anything is allocated.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import tempfile
from collections.abc import Iterator
from pathlib import Path

from ..fileio import OutputError
from .common import CliError

#: every file name ``robosquad run`` may write into its folder
RUN_OUTPUTS = (
    "metrics.json",
    "trajectory.csv",
    "trajectory.parquet",
    "snapshot.png",
    "scenario.resolved.yaml",
    "animation.gif",
    "animation.mp4",
    "replay.html",
)
LOCK_NAME = ".robosquad.lock"
_STAGE_PREFIX = ".run-"
#: temporary files of robosquad.fileio's atomic writers: ``.{stem}.{random}{suffix}``
_TEMP = re.compile(
    r"^\.(" + "|".join(re.escape(Path(n).stem) for n in RUN_OUTPUTS) + r")\.[A-Za-z0-9_]+"
)

#: bytes per robot and step that a run holds: the trajectory, velocities and wheel
#: speeds (7 float64) and the engine's per-step records, measured at about 2x that
BYTES_PER_ROBOT_STEP = 120
#: bytes per robot and step of the trajectory file built in memory before writing
#: (CSV: text and the row table, about 10 columns of ~20 characters plus objects)
FILE_BYTES_PER_ROW = {"csv": 700, "parquet": 200, "both": 900}
#: what the interpreter, numba and matplotlib take before the first robot
BASE_BYTES = 400 * 1024**2
#: share of the machine's memory a run may plan for unless --max-memory says otherwise
DEFAULT_MEMORY_FRACTION = 0.5


def run_memory_estimate(robots: int, steps: int, fmt: str = "csv") -> int:
    """Bytes a run of ``robots`` for ``steps`` ticks needs, writing ``fmt`` files."""
    rows = int(robots) * (int(steps) + 1)
    return BASE_BYTES + rows * (BYTES_PER_ROBOT_STEP + FILE_BYTES_PER_ROW.get(fmt, 900))


def machine_memory() -> int | None:
    """Physical memory in bytes, or None where the platform does not say."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):
        return None


_UNITS = {"": 1, "k": 1024, "m": 1024**2, "g": 1024**3, "t": 1024**4}


def parse_memory(text: str | None, option: str = "--max-memory") -> int | None:
    """``"4G"``, ``"512M"``, ``"1.5GiB"`` or plain bytes -> bytes; None -> the default
    (:data:`DEFAULT_MEMORY_FRACTION` of the machine, or no limit where unknown)."""
    if text is None:
        total = machine_memory()
        return None if total is None else int(total * DEFAULT_MEMORY_FRACTION)
    m = re.fullmatch(r"\s*([0-9]+(?:\.[0-9]*)?)\s*([kKmMgGtT]?)(?:i?[bB])?\s*", str(text))
    if m is None:
        raise CliError(f"{option} {text!r}: expected a size such as 4G, 512M or 1073741824")
    value = float(m.group(1)) * _UNITS[m.group(2).lower()]
    if not value >= 1:
        raise CliError(f"{option} {text!r}: expected a size of at least 1 byte")
    return int(value)


def human(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.1f} TiB"  # pragma: no cover


def check_memory(robots: int, steps: int, fmt: str, limit: int | None) -> None:
    """Refuse a run whose estimate exceeds ``limit`` bytes, naming both (exit 2)."""
    need = run_memory_estimate(robots, steps, fmt)
    if limit is not None and need > limit:
        raise CliError(
            f"this run needs about {human(need)} ({robots} robots x {steps} steps, "
            f"--format {fmt}), more than the limit of {human(limit)}; run fewer steps or "
            "robots, or raise the limit with --max-memory"
        )


def _clear(folder: Path) -> None:
    """Remove the outputs of an earlier run and the leftovers of a killed one."""
    for name in RUN_OUTPUTS:  # metrics.json first: the old set stops looking complete
        p = folder / name
        if p.is_dir() and not p.is_symlink():
            raise CliError(f"--out {p}: is a folder where robosquad writes a file; remove it")
        with contextlib.suppress(FileNotFoundError):
            p.unlink()
    for p in folder.iterdir():
        if p.name.startswith(_STAGE_PREFIX) and p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        elif _TEMP.match(p.name) and p.is_file():
            with contextlib.suppress(FileNotFoundError):
                p.unlink()


def _sigterm(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


@contextlib.contextmanager
def staged_outputs(folder: Path) -> Iterator[Path]:
    """Lock ``folder``, clear it of older outputs and yield a staging folder inside
    it; on success move the staged files into ``folder`` (``metrics.json`` last)."""
    import fcntl

    folder = Path(folder)
    try:
        lock = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    except OSError as exc:
        raise CliError(f"--out {folder}: cannot write there ({exc.strerror})") from None
    previous = None
    stage: Path | None = None
    try:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise CliError(
                f"--out {folder}: another robosquad run is writing there; wait for it "
                "or choose another folder"
            ) from None
        with contextlib.suppress(ValueError):  # not the main thread: no handler
            previous = signal.signal(signal.SIGTERM, _sigterm)
        try:
            _clear(folder)
            stage = Path(tempfile.mkdtemp(prefix=_STAGE_PREFIX, dir=folder))
        except OSError as exc:
            raise CliError(f"--out {folder}: cannot write there ({exc.strerror})") from None
        try:
            yield stage
        except OutputError as exc:  # a full disk, a read-only folder: the user's to fix
            name = Path(exc.filename or "").name
            where = folder / name if name else folder
            cause = exc.__cause__
            why = getattr(cause, "strerror", None) or str(exc)
            raise CliError(f"--out {where}: cannot write ({why})") from None
        names = sorted(p.name for p in stage.iterdir() if p.is_file())
        names.sort(key=lambda n: n == "metrics.json")
        try:
            for name in names:
                os.replace(stage / name, folder / name)
        except OSError as exc:
            raise CliError(
                f"--out {folder / name}: cannot write ({exc.strerror})"
            ) from None
    finally:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        os.close(lock)
