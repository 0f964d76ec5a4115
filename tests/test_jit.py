"""The engine's compile-time shortcuts (robosquad.engine.jit) change how code is
compiled, never what it computes: numba's inlining with light scope copies builds the
same LLVM IR as numba's own, a loop whose callees are linked in after its own
optimisation returns what the plain pipeline returns, and a function compiled
without Python wrappers is refused from Python but called from compiled code."""

from __future__ import annotations

import re

import numba
import numpy as np
import pytest
from numba.core import inline_closurecall

from robosquad.engine import jit


@numba.njit(inline="always")
def _stage(a, i):
    s = 0.0
    for k in range(3):
        if a[i] > k:
            s += a[i] * k
        else:
            s -= k
    return s


def _outer(a):
    t = 0.0
    for i in range(a.shape[0]):
        t += _stage(a, i) + 2.0 * _stage(a, i)
    return t


def _python_outer(a):
    def stage(i):
        return sum(a[i] * k if a[i] > k else -k for k in range(3))

    return sum(stage(i) + 2.0 * stage(i) for i in range(a.shape[0]))


def _llvm(fn, a) -> str:
    d = numba.njit(fn)
    d(a)
    text = d.inspect_llvm(d.signatures[0])
    # mangled names, block labels and inlined variables carry numba's global counters,
    # which any second compile of the same function advances
    text = re.sub(r"B\d+v\d+", "", text)
    return re.sub(r"_v\d+_", "_v_", re.sub(r"\bB\d+", "B", text))


def test_light_scope_copies_build_the_same_code() -> None:
    if jit._numba_inline_ir is None or inline_closurecall.InlineWorker.inline_ir is not (
        jit._inline_ir
    ):
        pytest.fail("the light inlining is not installed on the pinned numba")
    a = np.arange(5.0)
    light = _llvm(_outer, a)
    worker = inline_closurecall.InlineWorker
    worker.inline_ir = jit._numba_inline_ir  # numba's own, deep copies
    try:
        deep = _llvm(_outer, a)
    finally:
        worker.inline_ir = jit._inline_ir
    assert light == deep
    assert numba.njit(_outer)(a) == pytest.approx(_python_outer(a), abs=0.0)


@jit.njit(inner=True)
def _inner_stage(a, i):
    return a[i] * a[i] - 1.0


def _loop(a):
    t = 0.0
    for i in range(a.shape[0]):
        t += _inner_stage(a, i)
    return t


def _dispatcher(fn, link_last: bool):
    return jit.Dispatcher(
        py_func=fn, locals={}, targetoptions={"nopython": True},
        pipeline_class=jit._LinkLast if link_last else numba.core.compiler.Compiler)


def test_a_loop_linked_last_computes_what_the_plain_pipeline_does() -> None:
    assert jit.LINK_LAST  # numba as pinned has the hooks it overrides
    a = np.linspace(-2.0, 3.0, 11)
    expected = sum(x * x - 1.0 for x in a)
    linked_last = _dispatcher(_loop, True)
    assert linked_last(a) == pytest.approx(expected, rel=1e-15)
    assert linked_last(a) == _dispatcher(_loop, False)(a)
    assert isinstance(linked_last.overloads[linked_last.signatures[0]].library,
                      jit._LinkedLast)


def test_an_inner_function_is_refused_from_python() -> None:
    with pytest.raises(TypeError, match="called by compiled code only"):
        _inner_stage(np.ones(2), 0)
