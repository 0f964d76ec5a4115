"""The engine's compile-time shortcuts (robosquad.engine.jit) change how code is
compiled, never what it computes: numba's inlining with light scope copies builds the
same LLVM IR as numba's own, and so do the variables' lifetimes left to be computed
when first read and the SSA reconstruction confined to the blocks each variable is
in, a loop whose callees are linked in after its own
optimisation returns what the plain pipeline returns, and a function compiled
without Python wrappers is refused from Python but called from compiled code. The IR
comparison itself holds where numba's function counter gains a digit between compiles."""

from __future__ import annotations

import itertools
import os
import re

import numba
import numpy as np
import pytest
from numba import literal_unroll
from numba.core import bytecode, compiler, inline_closurecall, postproc, ssa
from numba.core.targetconfig import ConfigStack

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


def _llvm(fn, *args) -> str:
    d = numba.njit(fn)
    d(*args)
    text = d.inspect_llvm(d.signatures[0])
    # mangled names, block labels and inlined variables carry numba's global counters,
    # which any second compile of the same function advances
    text = re.sub(r"B\d+v\d+", "", text)
    text = re.sub(r"_v\d+_", "_v_", re.sub(r"\bB\d+", "B", text))
    # a counter that gains a digit (v99 -> v100) lengthens the constants that hold a
    # mangled name and shifts the padding before a label's comment; the text of both
    # is still compared
    text = re.sub(r"\[\d+ x i8\] c\"", '[n x i8] c"', text)
    return re.sub(r" +;", " ;", text)


def test_the_comparison_holds_where_numbas_counter_gains_a_digit() -> None:
    # the first compile's functions get ids just below a power of ten and the second's
    # at or above it; the counter only moves forward, as compiles move it, so no name
    # of this worker's earlier or later functions can repeat
    ids = bytecode.FunctionIdentity
    edge = 10 ** (len(str(next(ids._unique_ids))) + 1)
    ids._unique_ids = itertools.count(edge - 1)
    a = np.arange(5.0)
    below = _llvm(_outer, a)
    assert next(ids._unique_ids) > edge
    assert f"v{edge - 1}" not in below  # the id is normalised away
    assert _llvm(_outer, a) == below


def test_light_scope_copies_build_the_same_code() -> None:
    jit.prepare_compiler()  # what the engine's pipelines do before a compile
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


def test_lifetimes_left_unread_build_the_same_code(monkeypatch) -> None:
    jit.prepare_compiler()
    pp = postproc.PostProcessor
    if jit._numba_post_process is None or pp.run is not jit._post_process:
        pytest.fail("the lazy lifetimes are not installed on the pinned numba")
    left: list[bool] = []
    unread = jit._lifetimes_unread
    monkeypatch.setattr(jit, "_lifetimes_unread", lambda fir: left.append(unread(fir)) or left[-1])
    a = np.arange(5.0)
    lazy = _llvm(_outer, a)
    assert any(left)  # some runs left the lifetimes to their readers
    monkeypatch.setattr(pp, "run", jit._numba_post_process)  # numba's own, all computed
    assert lazy == _llvm(_outer, a)


def _gen(n):
    i = 0
    while i < n:
        yield i
        i += 1


def _unrolled(t):
    s = 0.0
    for x in literal_unroll(t):  # a global, as numba's LiteralUnroll pass looks for it
        s += x
    return s


def _with_block(a):
    with numba.objmode(b="float64"):
        b = float(a)
    return b


def test_lifetimes_are_computed_where_something_reads_them() -> None:
    jit.prepare_compiler()
    flags = compiler.Flags()  # nopython, as numba's njit sets them
    with ConfigStack().enter(flags):
        assert jit._lifetimes_unread(compiler.run_frontend(_outer))
        for fn in (_gen, _unrolled, _with_block):  # generator, literal_unroll, with
            assert not jit._lifetimes_unread(compiler.run_frontend(fn))
        lazy, eager = compiler.run_frontend(_outer), compiler.run_frontend(_outer)
        postproc.PostProcessor(lazy).run()
        jit._numba_post_process(postproc.PostProcessor(eager))
    assert eager.block_entry_vars and not lazy.block_entry_vars  # not computed
    # computed when read, they are what numba computed at once
    for name in ("livemap", "usedefs"):
        assert getattr(lazy.variable_lifetime, name) == getattr(eager.variable_lifetime, name)
    assert lazy.variable_lifetime.deadmaps.combined == eager.variable_lifetime.deadmaps.combined
    objmode = compiler.Flags()
    objmode.force_pyobject = True
    with ConfigStack().enter(objmode):
        assert not jit._lifetimes_unread(compiler.run_frontend(_outer))
    assert not jit._lifetimes_unread(compiler.run_frontend(_outer))  # no compile under way


def _reassigning(a, n):
    s = 0.0
    k = 0
    for i in range(n):
        if a[i] > 0.0:
            s = s + a[i]
            k += 1
        else:
            s = s - 1.0
        if k > 2:
            break
    t = s
    while t > 1.0:
        t = t / 2.0
    return s, k, t


def test_the_sparse_ssa_builds_numbas_ir() -> None:
    jit.prepare_compiler()
    if jit._numba.get("numba_run_ssa") is None or ssa._run_ssa is not jit._run_ssa:
        pytest.fail("the sparse SSA is not installed on the pinned numba")
    for fn in (_reassigning, _outer, _stage.py_func):
        given, numbas = compiler.run_frontend(fn), compiler.run_frontend(fn)
        before = dict(given.blocks)
        assert ssa._find_defs_violators(given.blocks, ssa.compute_cfg_from_blocks(given.blocks))
        given.blocks = jit._run_ssa(given.blocks)
        numbas.blocks = jit._numba["numba_run_ssa"](numbas.blocks)
        assert given.dump_to_string() == numbas.dump_to_string()  # names, phis, order
        assert given.blocks.keys() == before.keys()
        assert not {id(b) for b in given.blocks.values()} & {id(b) for b in before.values()}
    a = np.arange(-2.0, 6.0)
    sparse = _llvm(_reassigning, a, 8)
    ssa._run_ssa = jit._numba["numba_run_ssa"]
    try:
        assert sparse == _llvm(_reassigning, a, 8)
    finally:
        ssa._run_ssa = jit._run_ssa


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


_CHILD = '''
import sys

import numba
import numpy as np

from robosquad.engine import jit  # noqa: F401  (installs the cache loading)


@numba.njit(cache=True)
def cached_sum(a):  # a loop: a.sum() would take numba's numpy support into its code
    t = 0.0
    for x in a:
        t += x
    return t


a = np.arange(6.0)
print(cached_sum(a), sum(cached_sum.stats.cache_hits.values()))
print("numba.np.arraymath" in sys.modules, "scipy.linalg" in sys.modules)


@numba.njit
def reversed_sort(a):  # compiled after the load: needs what the load did not install
    return np.sort(a)[::-1].copy()


print(reversed_sort(a[::-1] * 2.0).tolist())
'''


@pytest.mark.slow
def test_a_cached_function_loads_without_the_compilers_registries(tmp_path) -> None:
    """numba's cache loads a function without importing its numpy support first (the
    BLAS check there imports scipy.linalg; what a function's code uses of it is still
    imported with the function), and a compile after that finds every implementation
    it needs."""
    import os
    import subprocess
    import sys

    script = tmp_path / "child.py"
    script.write_text(_CHILD)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    runs = [subprocess.run([sys.executable, str(script)], env=env, capture_output=True,
                           text=True, timeout=120, check=True).stdout.split("\n")
            for _ in range(2)]
    assert runs[0][0] == "15.0 0"  # compiled and saved
    assert runs[1][0] == "15.0 1"  # loaded from the cache
    assert runs[1][1] == "False False"
    assert runs[1][2] == "[10.0, 8.0, 6.0, 4.0, 2.0, 0.0]"


_KERNEL = '''
from robosquad.engine import jit


@jit.njit()
def halved_sum(a):
    t = 0.0
    for x in a:
        t += 0.5 * x
    return t
'''

_WAITER = '''
import sys

import numpy as np

sys.path.insert(0, sys.argv[1])
from shared_kernel import halved_sum

print("ready", flush=True)
value = halved_sum(np.arange(4.0))  # the compile waits for the lock the test holds
print(value, sum(halved_sum.stats.cache_hits.values()),
      sum(halved_sum.stats.cache_misses.values()), flush=True)
'''


@pytest.mark.slow
def test_a_second_process_loads_what_the_first_compiles_instead_of_compiling_it(
        tmp_path) -> None:
    """Two processes on one cache compile a function once: while this process holds
    the function's lock (as while compiling it), the other waits, then loads the entry
    this process saved instead of compiling it again."""
    import subprocess
    import sys
    import time

    if jit.fcntl is None:
        pytest.fail("the compile lock needs POSIX file locks")
    (tmp_path / "shared_kernel.py").write_text(_KERNEL)
    (tmp_path / "waiter.py").write_text(_WAITER)
    sys.path.insert(0, str(tmp_path))
    try:
        from shared_kernel import halved_sum  # type: ignore[import-not-found]
    finally:
        sys.path.remove(str(tmp_path))
    child = subprocess.Popen([sys.executable, str(tmp_path / "waiter.py"), str(tmp_path)],
                             stdout=subprocess.PIPE, text=True)
    try:
        with jit._alone(halved_sum):
            assert child.stdout is not None
            assert child.stdout.readline() == "ready\n"
            time.sleep(0.5)  # the child reaches the lock (or, without it, compiles)
            assert child.poll() is None  # it waits
            assert halved_sum(np.arange(4.0)) == 3.0  # compiled and saved here
        out, _ = child.communicate(timeout=120)
    finally:
        child.kill()
    assert sum(halved_sum.stats.cache_misses.values()) == 1
    assert out.split() == ["3.0", "1", "0"]  # loaded from the cache, nothing compiled
    assert child.returncode == 0


@pytest.mark.skipif(not hasattr(os, "fork"), reason="fork is POSIX's")
def test_a_child_forked_while_a_lock_is_held_does_not_keep_it() -> None:
    """A process forked while this one holds a function's compile lock (a sweep's
    worker forked by another thread, say) drops its copy of the lock, so the lock is
    free as soon as this process is done with it."""
    import fcntl
    import time

    index = _inner_stage._cache._cache_file._index_path
    ready, told = os.pipe()
    with jit._alone(_inner_stage):
        child = os.fork()
        if child == 0:  # the child: lives on a while, then leaves without cleaning up
            os.write(told, b"1")  # its Python runs after the fork's hooks
            time.sleep(3.0)
            os._exit(0)
        assert os.read(ready, 1) == b"1"
    os.close(ready)
    os.close(told)
    probe = os.open(index[: -len(".nbi")] + ".lock", os.O_RDWR)
    try:
        fcntl.flock(probe, fcntl.LOCK_EX | fcntl.LOCK_NB)  # raises while anyone holds it
    finally:
        os.close(probe)
        os.kill(child, 9)
        os.waitpid(child, 0)


_BESIDE = '''
import os
import signal
import sys
import time

import numpy as np

sys.path.insert(0, sys.argv[1])
from shared_kernel import halved_sum, twice_sum

from robosquad.engine import jit

a = np.arange(4.0)
# a child compiles and saves; this process waits for the entry, then loads it
started = jit.compile_beside(halved_sum, (a,))
child = jit._beside[0]
index = halved_sum._cache._cache_file._index_path
end = time.monotonic() + 120
while not os.path.exists(index) and time.monotonic() < end:
    time.sleep(0.05)  # the child holds the lock until the entry is saved
value = halved_sum(a)
end = time.monotonic() + 30
while jit._beside and time.monotonic() < end:
    time.sleep(0.05)
    jit._reap()
print(started, value, sum(halved_sum.stats.cache_hits.values()),
      sum(halved_sum.stats.cache_misses.values()), jit._beside)
# in the cache now, or turned off: no child
os.environ[jit.BESIDE_VAR] = "0"
print(jit.compile_beside(halved_sum, (a,)), jit.compile_beside(twice_sum, (a,)))
os.environ[jit.BESIDE_VAR] = "1"
# a child killed before it saved anything: this process compiles for itself
started = jit.compile_beside(twice_sum, (a,))
os.kill(jit._beside[0], signal.SIGKILL)
value = twice_sum(a)
print(started, value, sum(twice_sum.stats.cache_misses.values()))
'''


@pytest.mark.slow
def test_a_child_compiles_beside_and_this_process_loads_or_compiles_itself(tmp_path) -> None:
    """A function compiled by a forked child (a first run's tick, compiled while the
    run compiles its contacts) is loaded from the entry the child saved, not compiled
    again; with the function in the cache, or turned off, no child is started; and
    where the child dies first, the process compiles the function itself."""
    import subprocess
    import sys

    if not (hasattr(os, "fork") and sys.platform.startswith("linux")) or jit.fcntl is None:
        pytest.skip("the child is forked on Linux only")
    (tmp_path / "shared_kernel.py").write_text(_KERNEL + '''

@jit.njit()
def twice_sum(a):
    t = 0.0
    for x in a:
        t += 2.0 * x
    return t
''')
    (tmp_path / "beside.py").write_text(_BESIDE)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    env[jit.BESIDE_VAR] = "1"  # however busy the machine
    out = subprocess.run([sys.executable, str(tmp_path / "beside.py"), str(tmp_path)], env=env,
                         capture_output=True, text=True, timeout=240, check=True).stdout
    assert out.split("\n")[:3] == [
        "True 3.0 1 0 []",  # the child's entry loaded, the child reaped
        "False False",
        "True 12.0 1",  # compiled here after the child was killed
    ]


def test_the_child_types_the_first_tick_as_the_run_calls_it(monkeypatch) -> None:
    """The child compiles the fused tick for a state whose contacts are not yet known
    (empty key arrays): the types of every argument are those of the first tick's call
    on the initial state, so what the child saves is what the run loads."""
    import dataclasses

    from robosquad import load_scenario
    from robosquad.engine.simulation import Engine, _fused_call

    monkeypatch.setenv(jit.BESIDE_VAR, "0")  # no child from this test
    root = os.path.join(os.path.dirname(__file__), "..", "examples")
    for name in ("fig10_column_prediction.yaml", "fig29_grid6_obstacles_two_leader.yaml"):
        e = Engine(load_scenario(os.path.join(root, name)), seeds=[1, 2])
        none = np.zeros(0, np.int64)
        first = dataclasses.replace(e.state, contacts_rr=none, contacts_ro=none)
        kernel, args, _ = _fused_call(e.model, e.state, False)
        _, typed, _ = _fused_call(e.model, first, False)
        assert len(args) == len(typed) > 40
        assert [kernel.typeof_pyval(v) for v in typed] == [kernel.typeof_pyval(v) for v in args]


def test_the_metrics_and_environments_kernels_compile_once_between_processes() -> None:
    """Every compiled kernel of the metrics and of the environments is compiled under
    the same lock as the engine's (robosquad.compiling), with numba's options as
    before: nogil, nopython, and IEEE division for the environments."""
    from numba.core.registry import CPUDispatcher

    from robosquad import compiling
    from robosquad.envs import kernels as envs_kernels
    from robosquad.metrics import kernels as metrics_kernels

    for module, options in ((metrics_kernels, {"nogil": True}),
                            (envs_kernels, {"nogil": True, "error_model": "numpy"})):
        found = [v for v in vars(module).values() if isinstance(v, CPUDispatcher)]
        assert len(found) >= 5
        for d in found:
            assert isinstance(d, compiling.Dispatcher), d.py_func.__name__
            assert d.targetoptions == {**options, "nopython": True, "boundscheck": None}
            assert d._cache is not None and d._cache._cache_file is not None


def test_the_metrics_compiled_beside_the_child_are_those_the_run_measures(monkeypatch) -> None:
    """While a compile child compiles the first tick, a run compiles the metrics'
    kernels on a record of its initial state (``robosquad.api._metrics_beside``): for
    the types of the run's own record, so the run's metrics add no signature."""
    from numba.core.registry import CPUDispatcher

    from robosquad import api, load_scenario
    from robosquad.engine.simulation import Engine
    from robosquad.metrics import kernels as metrics_kernels

    monkeypatch.setenv(jit.BESIDE_VAR, "0")  # no child from this test
    found = [v for v in vars(metrics_kernels).values() if isinstance(v, CPUDispatcher)]
    sc = load_scenario(os.path.join(os.path.dirname(__file__), "..", "examples",
                                    "fig10_column_prediction.yaml"))
    e = Engine(sc, seeds=[1])
    import robosquad.engine

    monkeypatch.setattr(robosquad.engine, "compiling_beside", lambda: True)  # as if a child
    # compiled the tick
    api._metrics_beside(e)
    warmed = {d.py_func.__name__: set(d.signatures) for d in found}
    assert sum(1 for s in warmed.values() if s) >= 5
    assert e.state.step == 0  # the engine did not move
    api.results_of(e, e.run(5), [sc])
    assert {d.py_func.__name__: set(d.signatures) for d in found} == warmed


def test_what_the_metrics_compiled_beside_warn_of_or_raise_is_not_the_runs(monkeypatch) -> None:
    """The record at rest measured while the child compiles is not the run: a warning or
    an error of its metrics does not reach the caller (the run's own metrics come after
    the ticks)."""
    import warnings

    import robosquad.engine
    from robosquad import api, load_scenario
    from robosquad.engine.simulation import Engine

    monkeypatch.setenv(jit.BESIDE_VAR, "0")  # no child from this test
    e = Engine(load_scenario(os.path.join(os.path.dirname(__file__), "..", "examples",
                                          "fig10_column_prediction.yaml")), seeds=[1])
    calls = []

    def failing(*args: object) -> None:
        calls.append(len(args))
        warnings.warn("at rest", RuntimeWarning, stacklevel=1)
        raise ZeroDivisionError("at rest")

    monkeypatch.setattr(api, "_batch_metrics", failing)
    monkeypatch.setattr(robosquad.engine, "compiling_beside", lambda: False)
    api._metrics_beside(e)
    assert calls == []  # no child: nothing measured
    monkeypatch.setattr(robosquad.engine, "compiling_beside", lambda: True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        api._metrics_beside(e)
    assert calls == [4]
