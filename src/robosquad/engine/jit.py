"""numba compilation with an on-disk cache that knows the engine's own dependencies.

numba's cache checks only the source file of the function it compiled; a kernel
that inlined functions from another module would be loaded stale after that
module changed (an editable install after ``git pull``, say). Every cached
function of the engine is therefore compiled under a name that carries a digest
of all the engine's compiled sources: change any of them, and every kernel is
compiled afresh (and cached again).

Every function is compiled by :class:`Dispatcher`, numba's own but for one point:
a call from compiled code is compiled for the plain types of its arguments. numba
would otherwise compile the callee once more for every distinct constant argument
(``normal_pair(keys, g, 1, 0, tick, 0)`` and ``normal_pair(keys, g, 2, 0, tick, 0)``
were two compilations of the same function, five in all for one tick), which
costs compile time on a first run and gives the same arithmetic.
"""

from __future__ import annotations

import hashlib
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

from numba.core import registry
from numba.core import types as nbt

#: numba's ``types.unliteral`` (untyped): ``Literal[int](1)`` -> ``int64``, others as they are
_plain: Callable[[Any], Any] = nbt.unliteral

#: the modules whose functions are compiled (and may inline each other)
SOURCES = ("rng.py", "radio.py", "kernels.py", "tick.py", "comms.py", "jit.py")
_HERE = Path(__file__).resolve().parent
DIGEST = hashlib.sha256(b"".join((_HERE / f).read_bytes() for f in SOURCES)).hexdigest()[:12]

#: a compiled function is typed as the Python function it was compiled from: numba's
#: dispatcher takes the same arguments (numba has no type information of its own)
F = TypeVar("F", bound=Callable[..., Any])


class Dispatcher(registry.CPUDispatcher):
    """numba's CPU dispatcher, typing a call from compiled code by its arguments' plain
    types (``int64``, not ``Literal[int](1)``): one compilation per callee and
    signature, not one per constant passed."""

    def get_call_template(self, args: Any, kws: Any) -> Any:
        return super().get_call_template(
            tuple(_plain(a) for a in args), {k: _plain(v) for k, v in kws.items()})


def _compiled(fn: F, options: dict[str, Any]) -> F:
    """``numba.njit(cache=True, **options)(fn)``, by :class:`Dispatcher`."""
    d = Dispatcher(py_func=fn, locals={},
                   targetoptions={"nopython": True, "boundscheck": None, **options})
    d.enable_caching()
    return cast(F, d)


def _renamed(fn: F, suffix: str) -> F:
    f = cast(types.FunctionType, fn)  # only plain functions are compiled here
    g = types.FunctionType(f.__code__, f.__globals__, f.__name__, f.__defaults__,
                           f.__closure__)
    g.__qualname__ = f"{f.__qualname__}_{suffix}"
    g.__module__ = f.__module__
    g.__doc__ = f.__doc__
    return cast(F, g)


def rebound(fn: F, names: dict[str, Any], suffix: str, **options: Any) -> F:
    """``fn`` compiled (``numba.njit(cache=True, **options)``) with its global names
    looked up in ``names``: a template compiled around another compiled function (see
    :func:`robosquad.engine.tick.fused_kernel`), cached under its name and ``suffix``,
    which must tell apart what ``names`` binds."""
    f = cast(types.FunctionType, fn)
    g = types.FunctionType(f.__code__, names, f.__name__, f.__defaults__, f.__closure__)
    g.__qualname__ = f"{f.__qualname__}_{suffix}"
    g.__module__ = f.__module__
    g.__doc__ = f.__doc__
    return _compiled(cast(F, g), options)


def njit(**options: Any) -> Callable[[F], F]:
    """``numba.njit(cache=True, **options)`` under a digest-carrying cache name."""

    def decorate(fn: F) -> F:
        return _compiled(_renamed(fn, DIGEST), options)

    return decorate


def variant(fn: F, parallel: bool) -> F:
    """A compiled copy of ``fn``, serial or with ``parallel=True``; each its own cache."""
    return _compiled(_renamed(fn, ("parallel_" if parallel else "serial_") + DIGEST),
                     {"parallel": parallel})
