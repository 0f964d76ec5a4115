"""A child process forked to do one piece of work beside the process that needs it.

Two things fork such a child: a command's snapshot drawer (:mod:`robosquad.cli.drawer`,
matplotlib imported and the picture drawn while the run goes on) and a first run's
compile (:func:`robosquad.engine.jit.compile_beside`, the fused tick compiled while the
run compiles the rest). Both need the same care, which lives here: fork only where a
fork copies everything the child needs (Linux, one thread: a fork copies only the
calling thread, so a lock another thread held would stay held in the child), write
out what the streams buffer first (else the child writes it a second time), and let
the child die with its parent however the parent ends (Linux's parent-death signal),
so that no child outlives a command that was killed.

This module is below every layer (the standard library only).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable

__all__ = ["can_fork", "fork_child"]


def can_fork() -> bool:
    """Whether this process may fork a worker child: Linux, ``os.fork``, and no other
    thread running that the fork would cut off mid-way."""
    return (sys.platform.startswith("linux") and hasattr(os, "fork")
            and threading.active_count() == 1)


def _die_with(parent: int) -> None:
    """In the child: killed when ``parent`` ends (``PR_SET_PDEATHSIG``); if the parent
    ended before the signal was asked for, the child ends at once."""
    import ctypes

    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    if os.getppid() != parent:
        os._exit(1)


def fork_child(work: Callable[[], int]) -> int | None:
    """Forks a child that runs ``work()`` and exits with the code it returns (1 when it
    raises: the parent then does the work itself); the child never returns into the
    caller. Returns the child's pid, or None when the fork failed."""
    for stream in (sys.stdout, sys.stderr):  # nothing buffered is written twice
        with contextlib.suppress(Exception):
            stream.flush()
    parent = os.getpid()
    try:
        pid = os.fork()
    except OSError:
        return None
    if pid == 0:
        code = 1
        try:
            _die_with(parent)
            code = work()
        except BaseException:  # noqa: BLE001 - whatever the child's work raises, it exits
            code = 1
        finally:
            os._exit(code)
    return pid
