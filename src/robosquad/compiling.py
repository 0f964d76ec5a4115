"""One compile of a numba function between the processes that share its cache.

numba's cache has no notion of another process compiling: processes that start
together on an empty cache (the workers of a sweep, a tuning study or the test suite)
would each compile the same function. A function compiled by :func:`njit` here is
looked up, compiled and saved under a lock file beside its cache entry (``NAME.lock``
next to numba's ``NAME.nbi``, :func:`alone`), so a second process waits for the one
compiling it and then loads what it saved.

This module is below every layer (numba and the standard library only): the engine's
own dispatcher (:mod:`robosquad.engine.jit`) and the metrics' and environments'
kernels (:mod:`robosquad.metrics.kernels`, :mod:`robosquad.envs.kernels`) all compile
by it. What is compiled is numba's own compile of the function; only when is chosen.
"""

from __future__ import annotations

import contextlib
import os
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar, cast

import numba
from numba.core import registry
from numba.core.caching import FunctionCache
from numba.core.compiler_lock import global_compiler_lock

try:
    import fcntl
except ImportError:  # not POSIX: every process compiles for itself, as numba does
    fcntl = None  # type: ignore[assignment]

F = TypeVar("F", bound=Callable[..., Any])

#: the lock files this process holds, by path, with their descriptors (numba's compiler
#: lock held): a function whose compile needs itself again (another signature) does not
#: wait for its own lock
_held: dict[str, int] = {}


def _forget_held() -> None:
    """In a child forked while a lock was held (by another thread): its copy of the
    descriptor would keep the parent's lock held as long as the child lives."""
    for fd in _held.values():
        with contextlib.suppress(OSError):
            os.close(fd)
    _held.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_held)


def cache_index(dispatcher: Any) -> str | None:
    """The path of numba's index file (``NAME.nbi``) of ``dispatcher``'s cache, or None
    for a function without a cache."""
    index = getattr(getattr(getattr(dispatcher, "_cache", None), "_cache_file", None),
                    "_index_path", None)
    return None if index is None else str(index)


@contextmanager
def alone(dispatcher: Any) -> Iterator[None]:
    """Holds a lock file beside ``dispatcher``'s cache entry (``NAME.lock`` next to
    numba's ``NAME.nbi``) while its body runs; no lock without a cache or where the
    file cannot be made.

    Called with numba's compiler lock held, so one thread of a process takes file
    locks at a time, and a compile takes its callees' locks inside its own: the
    callee graph has no cycle, so two processes never wait on each other."""
    index = cache_index(dispatcher)
    if fcntl is None or index is None:
        yield
        return
    path = index[: -len(".nbi")] + ".lock"
    if path in _held:
        yield
        return
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError:  # a cache folder this process may read but not write
        yield
        return
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError:  # a file system without locks (some network mounts)
            locked = False
        else:
            locked = True
            _held[path] = fd
        try:
            yield
        finally:
            if locked:
                _held.pop(path, None)
    finally:
        os.close(fd)  # closing the file releases its lock


class _SavedWherePossible(FunctionCache):
    """numba's cache of one function, where a save that the file system refuses (a
    full disk, a file-size limit, a quota) is a warning and not the caller's error:
    the function is compiled and runs, only the next process compiles it again. numba
    writes each file under a temporary name and removes it when the write fails, so
    nothing partial is left."""

    def save_overload(self, sig: Any, data: Any) -> None:
        try:
            super().save_overload(sig, data)
        except OSError as e:
            name = getattr(self._py_func, "__qualname__", self._name)
            warnings.warn(f"{name}: compiled, but not saved in numba's cache at "
                          f"{self.cache_path} ({e.strerror or e}); the next process "
                          "compiles it again", RuntimeWarning, stacklevel=2)


class Dispatcher(registry.CPUDispatcher):
    """numba's CPU dispatcher, compiling a function only after another process that
    compiles it has saved it to the cache (:func:`alone`), which numba then loads."""

    def enable_caching(self) -> None:
        self._cache = _SavedWherePossible(self.py_func)

    def compile(self, sig: Any) -> Any:
        # numba's compile looks in memory, then in the cache, then compiles and saves:
        # all of it under the lock, so a waiting process finds the saved entry
        with global_compiler_lock, alone(self):
            return super().compile(sig)


def njit(**options: Any) -> Callable[[F], F]:
    """``numba.njit(cache=True, **options)``, compiled by :class:`Dispatcher` (one
    compile between processes); the plain function where numba's JIT is disabled."""

    def decorate(fn: F) -> F:
        if vars(numba.config).get("DISABLE_JIT"):  # set by numba at run time
            return fn
        d = Dispatcher(py_func=fn, locals={},
                       targetoptions={**options, "nopython": True, "boundscheck": None})
        d.enable_caching()
        return cast(F, d)

    return decorate
