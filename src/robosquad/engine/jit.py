"""numba compilation with an on-disk cache that knows the engine's own dependencies.

numba's cache checks only the source file of the function it compiled; a kernel
that inlined functions from another module would be loaded stale after that
module changed (an editable install after ``git pull``, say). Every cached
function of the engine is therefore compiled under a name that carries a digest
of all the engine's compiled sources: change any of them, and every kernel is
compiled afresh (and cached again).
"""

from __future__ import annotations

import hashlib
import types
from pathlib import Path

import numba as nb

#: the modules whose functions are compiled (and may inline each other)
SOURCES = ("rng.py", "kernels.py", "tick.py", "jit.py")
_HERE = Path(__file__).resolve().parent
DIGEST = hashlib.sha256(b"".join((_HERE / f).read_bytes() for f in SOURCES)).hexdigest()[:12]


def _renamed(fn, suffix: str):
    g = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__, fn.__defaults__,
                           fn.__closure__)
    g.__qualname__ = f"{fn.__qualname__}_{suffix}"
    g.__module__ = fn.__module__
    g.__doc__ = fn.__doc__
    return g


def njit(**options):
    """``numba.njit(cache=True, **options)`` under a digest-carrying cache name."""

    def decorate(fn):
        return nb.njit(cache=True, **options)(_renamed(fn, DIGEST))

    return decorate


def variant(fn, parallel: bool):
    """A compiled copy of ``fn``, serial or with ``parallel=True``; each its own cache."""
    return nb.njit(cache=True, parallel=parallel)(
        _renamed(fn, ("parallel_" if parallel else "serial_") + DIGEST)
    )
