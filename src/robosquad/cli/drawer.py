"""The run's snapshot drawn by a child process that imports matplotlib while the run
simulates.

matplotlib's import is about half a second, a third of a short ``robosquad run``,
and the run needs it only at its end. When the command is the whole process, the
scenario is loaded and the machine can fork, :func:`start` forks the process right
after the scenario is loaded: the child imports what drawing needs while the parent
simulates, then receives the trajectory and the routes through a pipe (a JSON header
line and ``.npy`` arrays, no pickles) and calls the same
:func:`robosquad.cli.plots.save_snapshot` on its copy of the same scenario, so the
picture is the same file byte for byte. Whatever goes wrong in the child (it dies,
it cannot write, it does not answer within :data:`REPLY_TIMEOUT`), the parent draws
the picture itself as it always did, and a failure there is reported as before.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import signal
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..forking import can_fork, fork_child

if TYPE_CHECKING:  # pragma: no cover
    from ..scenario.model import Scenario
    from .plots import Route

#: above this many trajectory values (robots x steps) a run is long against the
#: import, and a forked copy of a large process is not worth its memory
MAX_ROBOT_STEPS = 2_000_000

#: how many snapshots a child of this process drew (for the tests)
drawn_by_child = 0

#: the longest the run waits for the child's answer after the run (seconds): a child
#: that hangs is killed and the run draws the picture itself. A snapshot within
#: MAX_ROBOT_STEPS draws in a few seconds even on a busy machine.
REPLY_TIMEOUT = 120.0


def _reply(fd: int, timeout: float) -> bytes | None:
    """What the child writes before it closes its end ("ok" when it drew), or None
    when it has not closed it within ``timeout`` seconds or writes more than an answer."""
    deadline = time.monotonic() + timeout
    got = b""
    while len(got) <= 16:
        left = deadline - time.monotonic()
        if left <= 0 or not select.select([fd], [], [], left)[0]:
            return None
        chunk = os.read(fd, 64)
        if not chunk:
            return got
        got += chunk
    return None


class _Writer:
    """A pipe as numpy's ``.npy`` writer sees a stream: ``write`` only (a real file
    object would be written with ``tofile``, which seeks)."""

    def __init__(self, raw: Any) -> None:
        self.raw = raw

    def write(self, data: bytes) -> None:
        self.raw.write(data)


class _Reader:
    """A pipe as numpy's ``.npy`` reader sees a stream: ``read`` only."""

    def __init__(self, raw: Any) -> None:
        self.raw = raw

    def read(self, n: int = -1) -> bytes:
        return bytes(self.raw.read(n))


def _read_array(src: Any) -> np.ndarray:
    return np.lib.format.read_array(_Reader(src), allow_pickle=False)


def _import_drawing() -> None:
    """matplotlib's figure and Agg canvas imported without the text of its artists'
    ``set()`` docstrings.

    Each ``Artist`` subclass matplotlib defines writes its ``set()`` docstring at import,
    a table of every property it has (``matplotlib.artist.kwdoc``), and the decorated
    plotting methods paste such tables into theirs: a third of the import's CPU (0.13-
    0.15 s of 0.39-0.45 s on this VM), for text that nothing in this child reads. The
    child draws one picture and exits, so here ``kwdoc`` gives an empty text while
    matplotlib is imported; it is put back after. What a drawing uses of an artist
    (its properties, their setters, ``set()`` itself) is built as before."""
    import matplotlib.artist as artist

    kwdoc = getattr(artist, "kwdoc", None)
    if callable(kwdoc):
        artist.kwdoc = lambda *_a, **_k: ""
    try:
        import matplotlib.backends.backend_agg  # noqa: F401  (what savefig draws with)
        import matplotlib.figure  # noqa: F401  (the cost this child is for)
    finally:
        if callable(kwdoc):
            artist.kwdoc = kwdoc


def _child(sc: Scenario, rfd: int, wfd: int) -> int:
    """The child's work: import, wait for the run, draw, say so."""
    _import_drawing()

    from .plots import save_snapshot

    with os.fdopen(rfd, "rb") as src:
        line = src.readline()
        if not line:  # the parent draws nothing (an error, or no snapshot after all)
            return 0
        head = json.loads(line)
        trajectory = _read_array(src)
        routes = None
        if head["routes"] is not None:
            routes = [(int(i), float(t), _read_array(src)) for i, t in head["routes"]]
    save_snapshot(Path(head["path"]), sc, trajectory, dt=head["dt"], title=head["title"],
                  steps=head["steps"], routes=routes)
    os.write(wfd, b"ok")
    return 0


def _can_fork(sc: Scenario) -> bool:
    from . import common

    return (common.ONE_COMMAND and can_fork()
            and len(sc.robots) * (sc.simulation.steps + 1) <= MAX_ROBOT_STEPS)


class Drawer:
    """The forked child that will draw the snapshot: :meth:`send` hands it the run
    (written by a thread, so the run goes on with its other files while the child
    reads and draws), :meth:`finish` takes the picture it drew."""

    def __init__(self, pid: int, to_child: int, from_child: int) -> None:
        self.pid: int | None = pid
        self.to_child: int | None = to_child
        self.from_child: int | None = from_child
        self.path: Path | None = None  # where the child draws
        self.sending: threading.Thread | None = None
        self.sent = False

    def send(self, folder: Path, trajectory: np.ndarray, *, dt: float, title: str,
             steps: Sequence[int] | None, routes: Sequence[Route] | None) -> None:
        """Starts the child drawing into a temporary file in ``folder``."""
        if self.to_child is None:
            return
        try:
            fd, name = tempfile.mkstemp(prefix=".snapshot.", suffix=".png", dir=folder)
        except OSError:  # the caller's own write reports what is wrong with the folder
            return
        os.close(fd)
        self.path = Path(name)
        head = {"path": name, "dt": float(dt), "title": title,
                "steps": None if steps is None else [int(s) for s in steps],
                "routes": None if routes is None
                else [[int(i), float(t)] for i, t, _ in routes]}
        arrays = [np.asarray(trajectory), *(np.asarray(pts) for _, _, pts in routes or ())]
        to_child, self.to_child = self.to_child, None

        def write() -> None:
            with contextlib.suppress(OSError), os.fdopen(to_child, "wb") as dst:
                dst.write(json.dumps(head).encode() + b"\n")
                for a in arrays:
                    np.lib.format.write_array(_Writer(dst), a, allow_pickle=False)
                dst.flush()
                self.sent = True

        self.sending = threading.Thread(target=write, name="robosquad-snapshot", daemon=True)
        self.sending.start()

    def finish(self, path: Path) -> bool:
        """The child's picture moved to ``path``: True when it drew it, False when the
        caller must draw it (nothing was sent, the child died or could not draw)."""
        global drawn_by_child
        if self.sending is None or self.from_child is None or self.pid is None:
            return False
        try:
            # the answer first: a child that hangs unread would hold the sender too
            reply = _reply(self.from_child, REPLY_TIMEOUT)
            if reply is None:
                return False  # close() below kills the child, which ends the sender
            self.sending.join()
            pid, self.pid = self.pid, None
            _, status = os.waitpid(pid, 0)
            done = (self.sent and reply == b"ok" and os.waitstatus_to_exitcode(status) == 0
                    and self.path is not None)
            if done:
                assert self.path is not None
                os.replace(self.path, path)
                self.path = None
        except OSError:
            done = False
        finally:
            self.close()
        drawn_by_child += done
        return done

    def close(self) -> None:
        """Ends the child if it still runs (the run failed, or drew nothing) and removes
        what it may have drawn."""
        for name in ("to_child", "from_child"):
            fd = getattr(self, name)
            if fd is not None:
                setattr(self, name, None)
                with contextlib.suppress(OSError):
                    os.close(fd)
        if self.pid is not None:
            pid, self.pid = self.pid, None
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
            with contextlib.suppress(OSError):
                os.waitpid(pid, 0)
        if self.sending is not None:
            self.sending.join()  # the pipe is closed: the writer stops
        if self.path is not None:
            path, self.path = self.path, None
            with contextlib.suppress(OSError):
                path.unlink()


def start(sc: Scenario) -> Drawer | None:
    """A child forked to draw ``sc``'s snapshot, or None where this process must draw
    it itself (called from Python, not on Linux, other threads running, a long run)."""
    if not _can_fork(sc):
        return None
    to_r, to_w = os.pipe()
    from_r, from_w = os.pipe()

    def draw_here() -> int:  # the child: draws, answers and leaves
        os.close(to_w)
        os.close(from_r)
        return _child(sc, to_r, from_w)

    pid = fork_child(draw_here)
    if pid is None:
        for fd in (to_r, to_w, from_r, from_w):
            os.close(fd)
        return None
    os.close(to_r)
    os.close(from_w)
    return Drawer(pid, to_w, from_r)
