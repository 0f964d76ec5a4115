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

More points cut the compile of a first run and change no instruction of what runs:
numba's inlining copies less (:func:`_inline_ir`), its post-processing leaves the
variables' lifetimes to be computed when first read where nothing reads them
(:func:`_post_process`), its SSA reconstruction visits only the blocks each variable is
in (:func:`_run_ssa`), and a tick's outer loop is optimised by LLVM before the stages it
calls are linked in (``link_last``, :class:`_LinkedLast`), not once more together with
them. numba's three are installed, on the numba version they were written for, when
something is first compiled (:func:`prepare_compiler`), not when the engine is imported.

A run that compiles nothing (every kernel in the cache) does not load numba's
compiler either: numba's cache installs every typing and lowering registry before it
loads a cached function (:func:`_load_overload`).

Processes that share a cache compile each function once between them: a function is
looked up, compiled and saved under a lock file beside its cache entry
(:func:`robosquad.compiling.alone`, which the metrics' and environments' kernels
compile under too), so the workers of a sweep, a tuning study or the test suite that
start on an empty cache wait for the one compiling a kernel and then load it, instead
of each compiling it again.

A first run compiles in two processes where it can (:func:`compile_beside`): the
engine forks a child that compiles the fused tick while the run itself compiles the
contacts of its initial state; the run then waits for the tick's lock and loads what
the child saved (a run of the api compiles the metrics' kernels it needs after the
ticks while it would wait: ``robosquad.api._metrics_beside``, :func:`compiling_beside`).
The two share the work by the same locks, so a child that fails or is killed leaves
the compile to the run, which then compiles the tick itself.
"""

from __future__ import annotations

import atexit
import contextlib
import copy
import hashlib
import os
import signal
import sys
import types
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar, cast

import numba
from numba.core import caching, codegen, compiler, compiler_machinery, ir
from numba.core import types as nbt
from numba.core.runtime import rtsys
from numba.core.typed_passes import AnnotateTypes

from .. import compiling
from ..forking import can_fork, fork_child

#: numba's ``types.unliteral`` (untyped): ``Literal[int](1)`` -> ``int64``, others as they are
_plain: Callable[[Any], Any] = nbt.unliteral

#: the modules whose functions are compiled (and may inline each other)
SOURCES = ("rng.py", "radio.py", "kernels.py", "tick.py", "comms.py", "jit.py")
_HERE = Path(__file__).resolve().parent
DIGEST = hashlib.sha256(b"".join((_HERE / f).read_bytes() for f in SOURCES)).hexdigest()[:12]

#: a compiled function is typed as the Python function it was compiled from: numba's
#: dispatcher takes the same arguments (numba has no type information of its own)
F = TypeVar("F", bound=Callable[..., Any])


# --------------------------------------------------------------------------- inlining
# numba inlines an ``inline="always"`` function by deep-copying the callee's IR twice,
# one block at a time; each block's copy copies the function's whole variable scope
# again (every variable of the callee, its own inlined callees' included), so that
# inlining cost as the callee's blocks times its variables: about a third of the
# compile of the fused tick. While it inlines, a scope is copied as a new mapping of
# the same variables instead (what the inlining reads of it: their names and places;
# the blocks' own variables are copied as before), and the IR it builds is the same.
_ir: Any = ir
_SCOPE_FIELDS = {"parent", "loc", "localvars", "redefined", "var_redefinitions"}
_inlining = [0]
_reconstruct: Callable[..., Any] = copy._reconstruct  # type: ignore[attr-defined]


def _scope_copy(self: Any, memo: dict[int, Any]) -> Any:
    if set(vars(self)) != _SCOPE_FIELDS:  # not the scope this was written for
        return _reconstruct(self, memo, *self.__reduce_ex__(4))
    out = _ir.Scope.__new__(_ir.Scope)
    memo[id(self)] = out
    out.parent = self.parent
    out.loc = self.loc
    out.localvars = _ir.VarMap()
    out.localvars._con = dict(self.localvars._con)
    out.redefined = copy.copy(self.redefined)
    out.var_redefinitions = copy.deepcopy(self.var_redefinitions, memo)
    return out


@contextmanager
def _light_scopes() -> Iterator[None]:
    """Scopes copied by :func:`_scope_copy` while the block runs (nested: inlining
    compiles a callee, which inlines its own callees)."""
    if not _inlining[0]:
        _ir.Scope.__deepcopy__ = _scope_copy
    _inlining[0] += 1
    try:
        yield
    finally:
        _inlining[0] -= 1
        if not _inlining[0]:
            del _ir.Scope.__deepcopy__


#: numba's own ``InlineWorker.inline_ir``, once :func:`prepare_compiler` has run
_numba_inline_ir: Callable[..., Any] | None = None
_prepared = [False]


def _inline_ir(self: Any, *args: Any, **kwargs: Any) -> Any:
    """numba's ``InlineWorker.inline_ir``, its scopes copied lightly."""
    assert _numba_inline_ir is not None
    with _light_scopes():
        return _numba_inline_ir(self, *args, **kwargs)


def prepare_compiler() -> None:
    """Installs the light inlining in numba's inliner, once, before the first compile
    of an engine function (its compiler pipelines call this): the inliner's module
    imports numba's list and array lowering (40-80 ms), which a run whose kernels all
    come from the cache does not need."""
    global _numba_inline_ir
    if _prepared[0]:
        return
    _prepared[0] = True
    from numba.core import inline_closurecall

    worker: Any = inline_closurecall.InlineWorker
    _numba_inline_ir = getattr(worker, "inline_ir", None)
    # only where numba is as this was written for (0.68): its scopes copied by default
    if _numba_inline_ir is not None and not hasattr(_ir.Scope, "__deepcopy__"):
        worker.inline_ir = _inline_ir
    _install_lifetimes()
    _install_ssa()


# --------------------------------------------------------------------------- lifetimes
# numba's ``PostProcessor.run`` follows most of its passes (954 times for the first tick
# of fig. 10): it canonicalises the CFG, then computes every variable's lifetime (the
# blocks' use and def sets, a liveness fix-point over the whole function, the dead maps)
# and from those the variables live at each block's entry: about a tenth of that
# compile's CPU, most of it spent on results that nothing reads. Without ``emit_dels``
# (which inserts ``ir.Del`` from them at once) the entry variables are read only by
# object-mode lowering and a generator's analysis, and the lifetimes (a
# ``VariableLifetime``, a class of lazily computed properties, which numba's own
# CanonicalizeLoopExit and CanonicalizeLoopEntry passes leave uncomputed) only by
# with-lifting and literal_unroll's unroller; every later run replaces them. So for a
# nopython compile of a function that is not a generator and has neither a ``with``
# nor ``literal_unroll`` (numba's own test for the latter, its LiteralUnroll pass), the
# CFG is canonicalised as before and the lifetimes are computed when first read: no
# reader sees other values, and the IR is the same. Any other run is numba's own.
_numba_post_process: Callable[..., Any] | None = None
#: numba's ``ConfigStack``, ``canonicalize_cfg``, ``VariableLifetime`` and
#: ``literal_unroll``, bound by :func:`_install_lifetimes`
_numba: dict[str, Any] = {}


def _lifetimes_unread(func_ir: Any) -> bool:
    """Whether nothing can read what ``PostProcessor.run`` computes for ``func_ir`` (see
    above): a nopython compile (the compiler's flags in force), not a generator, no
    ``with`` block and no ``literal_unroll`` in its IR."""
    flags = _numba["ConfigStack"].top_or_none()
    if flags is None or flags.enable_pyobject or flags.force_pyobject or func_ir.is_generator:
        return False
    enter_with, assign, named = _ir.EnterWith, _ir.Assign, (_ir.Global, _ir.FreeVar)
    unroll = _numba["literal_unroll"]
    for block in func_ir.blocks.values():
        for stmt in block.body:
            kind = type(stmt)
            if kind is enter_with:
                return False
            if kind is assign and isinstance(stmt.value, named) and stmt.value.value is unroll:
                return False
    return True


def _post_process(self: Any, emit_dels: bool = False, extend_lifetimes: bool = False) -> None:
    """numba's ``PostProcessor.run``, the lifetimes left to be computed when first read
    where nothing reads them (:func:`_lifetimes_unread`)."""
    fir = self.func_ir
    if emit_dels or not _lifetimes_unread(fir):
        assert _numba_post_process is not None
        _numba_post_process(self, emit_dels, extend_lifetimes)
        return
    fir.blocks = _numba["canonicalize_cfg"](fir.blocks)
    fir.variable_lifetime = _numba["VariableLifetime"](fir.blocks)
    fir.generator_info = None


def _install_lifetimes() -> None:
    """Installs :func:`_post_process` where numba is the version it was written for
    (0.68; the other numba versions compile with their own)."""
    global _numba_post_process
    from numba.core import postproc, transforms
    from numba.core.targetconfig import ConfigStack
    from numba.misc.special import literal_unroll

    pp: Any = postproc.PostProcessor
    if (_numba_post_process is None and numba.__version__.startswith("0.68.")
            and callable(getattr(pp, "run", None))
            and hasattr(postproc, "VariableLifetime")):
        _numba.update(ConfigStack=ConfigStack, canonicalize_cfg=transforms.canonicalize_cfg,
                      VariableLifetime=postproc.VariableLifetime, literal_unroll=literal_unroll)
        _numba_post_process = pp.run
        pp.run = _post_process


# --------------------------------------------------------------------------- SSA
# numba's SSA reconstruction (``ssa._run_ssa``) rewrites the whole function once per
# variable assigned more than once: for each it builds every block anew, passing every
# statement through its handlers twice (a fresh name for each assignment, then each use
# pointed at its reaching definition), though only the blocks that assign or read that
# variable change: about a million statement visits for the first tick of fig. 10. Here
# the blocks that assign a variable, and those that read it, are found once; each
# variable's two rewrites visit only those, in numba's order and by numba's handlers
# (so its fresh names and phi nodes come out the same), a block that gains phi nodes
# elsewhere is copied first, and every block is returned as a new block of the same
# statements, as numba returns them: the same IR.


def _rewrite_block(label: Any, blk: Any, states: dict[str, Any], handler: Any) -> Any:
    """numba's ``ssa._run_block_rewrite`` for one block."""
    new = _ir.Block(scope=blk.scope, loc=blk.loc)
    states["label"] = label
    states["block"] = blk
    new.body = list(_numba["ssa"]._run_ssa_block_pass(states, blk, handler))
    return new


def _copy_block(blk: Any) -> Any:
    new = _ir.Block(scope=blk.scope, loc=blk.loc)
    new.body = list(blk.body)
    return new


def _run_ssa(blocks: dict[Any, Any]) -> dict[Any, Any]:
    """numba's ``ssa._run_ssa``, each variable's rewrites confined to the blocks that
    assign or read it (see above)."""
    ssa = _numba["ssa"]
    if not blocks:
        return {}
    cfg = ssa.compute_cfg_from_blocks(blocks)
    df_plus = ssa._iterated_domfronts(cfg)
    violators = ssa._find_defs_violators(blocks, cfg)
    cache_list_vars = ssa._CacheListVars()
    # the labels where each variable is assigned, and where numba's _FixSSAVars reads
    # it: an assignment's value (an instruction's variables, or the variable itself),
    # any other statement's variables; the rewrites of one variable leave every other
    # variable where it was
    assigned: dict[str, set[Any]] = {}
    read: dict[str, set[Any]] = {}
    for label, blk in blocks.items():
        for stmt in blk.body:
            if isinstance(stmt, _ir.Assign):
                assigned.setdefault(stmt.target.name, set()).add(label)
                rhs = stmt.value
                if isinstance(rhs, _ir.Inst):
                    used = cache_list_vars.get(rhs)
                elif isinstance(rhs, _ir.Var):
                    used = [rhs]
                else:
                    continue
            else:
                used = cache_list_vars.get(stmt)
            for var in used:
                read.setdefault(var.name, set()).add(label)
    given = {label: blk for label, blk in blocks.items()}
    for varname in violators:
        # numba's _fresh_vars
        states = ssa._make_states(blocks)
        states["varname"] = varname
        states["defmap"] = defmap = ssa.defaultdict(list)
        where = assigned.get(varname, ())
        handler = ssa._FreshVarHandler()
        blocks = {label: _rewrite_block(label, blk, states, handler) if label in where else blk
                  for label, blk in blocks.items()}
        # numba's _fix_ssa_vars
        states = ssa._make_states(blocks)
        states["varname"] = varname
        states["defmap"] = defmap
        states["phimap"] = phimap = ssa.defaultdict(list)
        states["cfg"] = cfg
        states["phi_locations"] = ssa._compute_phi_locations(df_plus, defmap)
        where = read.get(varname, ())
        handler = ssa._FixSSAVars(cache_list_vars)
        rewritten = {}
        for label, blk in blocks.items():
            rewritten[label] = (_rewrite_block(label, blk, states, handler) if label in where
                                else blk)
        for label, philist in phimap.items():
            if philist:
                blk = rewritten[label]
                if label not in where:
                    blk = rewritten[label] = _copy_block(blk)
                blk.body = philist + blk.body
        blocks = rewritten
    if violators:  # numba returns every block anew
        blocks = {label: _copy_block(blk) if blk is given.get(label) else blk
                  for label, blk in blocks.items()}
    if ssa.compute_cfg_from_blocks(blocks) != cfg:
        raise ssa.errors.CompilerError("CFG mutated in SSA pass")
    return blocks


def _install_ssa() -> None:
    """Installs :func:`_run_ssa` where numba is the version it was written for (0.68)."""
    from numba.core import ssa

    names = ("_run_ssa", "_run_ssa_block_pass", "_make_states", "_FreshVarHandler",
             "_FixSSAVars", "_CacheListVars", "_compute_phi_locations", "_iterated_domfronts",
             "_find_defs_violators", "compute_cfg_from_blocks", "defaultdict", "errors")
    if ("ssa" not in _numba and numba.__version__.startswith("0.68.")
            and all(hasattr(ssa, n) for n in names)):
        _numba.update(ssa=ssa, numba_run_ssa=ssa._run_ssa)
        ssa._run_ssa = _run_ssa


# --------------------------------------------------------------------------- loading
_Cache: Any = caching.Cache


def _load_overload(self: Any, sig: Any, target_context: Any) -> Any:
    """numba's ``Cache.load_overload`` without refreshing the target context first.

    numba refreshes it before loading a cached function, which on the first load
    imports and installs every typing and lowering registry it has (its numpy support
    among them, whose BLAS check imports ``scipy.linalg``): 0.3-0.4 s of a run that
    compiles nothing. Running loaded code needs only numba's runtime (NRT), started
    here as the refresh would start it; a compile refreshes both contexts itself
    before it types anything (numba's ``CompilerBase``), so nothing a compile needs
    is missing later."""
    rtsys.initialize(target_context)
    with self._guard_against_spurious_io_errors():
        return self._load_overload(sig, target_context)


# only where numba's cache is as this was written for (0.68)
if callable(getattr(_Cache, "_load_overload", None)) and callable(
        getattr(_Cache, "_guard_against_spurious_io_errors", None)):
    _Cache.load_overload = _load_overload


# --------------------------------------------------------------------------- linking
_JITCodeLibrary: Any = codegen.JITCodeLibrary
_AnalysisPass: Any = compiler_machinery.AnalysisPass
_CompilerBase: Any = compiler.CompilerBase
_NumbaCompiler: Any = compiler.Compiler
_passes: Any = compiler.DefaultPassBuilder
_register: Any = compiler_machinery.register_pass


#: the code library's hooks :class:`_LinkedLast` overrides, as numba 0.68 has them; a
#: numba without them compiles every function by its own pipeline (the same code,
#: its first compile slower)
LINK_LAST = all(callable(getattr(_JITCodeLibrary, m, None))
                for m in ("finalize", "_optimize_final_module", "_get_module_for_linking"))


class _LinkedLast(_JITCodeLibrary):  # type: ignore[misc]
    """A code library that LLVM optimises before the libraries it calls are linked in.

    numba links every compiled callee into the caller's module and optimises the
    whole again, so a tick's outer loop optimised once more the block function and
    the contacts it calls (about 4 s of CPU on a first run). The outer loop calls
    them once a block or a tick, where inlining gains nothing: its own code is
    optimised alone, then the callees' already optimised code is linked in."""

    def finalize(self) -> None:
        me: Any = self
        me._later = []
        if hasattr(me, "_linking_libraries") and hasattr(me, "_reload_init"):
            me._later = list(dict.fromkeys(me._linking_libraries))
            me._linking_libraries = []
        super().finalize()

    def _optimize_final_module(self) -> None:
        super()._optimize_final_module()
        for library in self._later:
            self._reload_init.update(library._reload_init)
            self._final_module.link_in(library._get_module_for_linking(), preserve=True)


@_register(mutates_CFG=False, analysis_only=True)
class _OwnLibrary(_AnalysisPass):  # type: ignore[misc]
    """Gives the function being compiled a :class:`_LinkedLast` library."""

    _name = "robosquad_linked_last"

    def __init__(self) -> None:
        _AnalysisPass.__init__(self)

    def run_pass(self, state: Any) -> bool:
        if state.library is None:
            state.library = _LinkedLast(state.targetctx.codegen(), state.func_id.func_qualname)
            state.library.enable_object_caching()
        return False


class _Compiler(_NumbaCompiler):  # type: ignore[misc]
    """numba's compiler, :func:`prepare_compiler` run first."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        prepare_compiler()
        super().__init__(*args, **kwargs)


class _LinkLast(_CompilerBase):  # type: ignore[misc]
    """numba's nopython pipeline, the code in a :class:`_LinkedLast` library."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        prepare_compiler()
        super().__init__(*args, **kwargs)

    def define_pipelines(self) -> list[Any]:
        pm = _passes.define_nopython_pipeline(self.state)
        pm.add_pass_after(_OwnLibrary, AnnotateTypes)
        pm.finalize()
        return [pm]


# --------------------------------------------------------------------------- one compile
#: the compile lock (:mod:`robosquad.compiling`, shared with the metrics' and the
#: environments' kernels)
_alone = compiling.alone
fcntl = compiling.fcntl


class Dispatcher(compiling.Dispatcher):
    """numba's CPU dispatcher, typing a call from compiled code by its arguments' plain
    types (``int64``, not ``Literal[int](1)``): one compilation per callee and
    signature, not one per constant passed; and compiling a function only after
    another process that compiles it has saved it to the cache
    (:class:`robosquad.compiling.Dispatcher`), which numba then loads."""

    def get_call_template(self, args: Any, kws: Any) -> Any:
        return super().get_call_template(
            tuple(_plain(a) for a in args), {k: _plain(v) for k, v in kws.items()})

    def compile(self, sig: Any) -> Any:
        out = super().compile(sig)
        if _beside:
            _reap()
        return out


class Inner(Dispatcher):
    """A :class:`Dispatcher` of a function that only compiled code calls: compiled
    without the wrappers that let Python call it (numba's ``no_cpython_wrapper`` and
    ``no_cfunc_wrapper``; their code is a good part of a small function's compile, and
    all of it for arguments such as tuples of arrays), so a call from Python is
    refused."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        raise TypeError(f"{self.py_func.__name__} is called by compiled code only")


def _compiled(fn: F, options: dict[str, Any]) -> F:
    """``numba.njit(cache=True, **options)(fn)``, by :class:`Dispatcher`; with
    ``link_last=True``, its callees linked in after LLVM optimised it
    (:class:`_LinkedLast`: for a loop that calls compiled stages, not for a stage);
    with ``inner=True``, callable from compiled code only (:class:`Inner`)."""
    options = dict(options)
    link_last = options.pop("link_last", False)
    inner = options.pop("inner", False)
    if inner:
        options = {**options, "no_cpython_wrapper": True, "no_cfunc_wrapper": True}
    d = (Inner if inner else Dispatcher)(
        py_func=fn, locals={}, targetoptions={"nopython": True, "boundscheck": None, **options},
        pipeline_class=_LinkLast if link_last and LINK_LAST else _Compiler)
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


# --------------------------------------------------------------------------- beside
#: the child compiling a kernel beside this process (its pid), at most one at a time
_beside: list[int] = []
#: ``ROBOSQUAD_COMPILE_BESIDE=0``: everything compiled by the process that needs it;
#: ``=1``: a child even on a busy machine; unset: a child where a core is idle
BESIDE_VAR = "ROBOSQUAD_COMPILE_BESIDE"


def cached(dispatcher: Any) -> bool:
    """Whether ``dispatcher`` has an entry in the cache (numba's index file exists:
    something of it may be loaded; which signature is not told), or no cache."""
    index = compiling.cache_index(dispatcher)
    return index is None or os.path.exists(index)


def compiling_beside() -> bool:
    """Whether a child forked by :func:`compile_beside` still compiles (this process,
    when it calls that function, will wait for it: time for a compile of its own)."""
    _reap()
    return bool(_beside)


def _reap() -> None:
    """Waits for the children that have ended (none blocks)."""
    for pid in list(_beside):
        try:
            done, _ = os.waitpid(pid, os.WNOHANG)
        except ChildProcessError:  # reaped elsewhere
            done = pid
        if done:
            _beside.remove(pid)


def _end_beside() -> None:
    """At exit: a child still compiling is killed (numba writes each cache file under
    a temporary name and renames it, so a killed child leaves no partial entry)."""
    for pid in list(_beside):
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
        with contextlib.suppress(OSError):
            os.waitpid(pid, 0)
    _beside.clear()


atexit.register(_end_beside)
if hasattr(os, "register_at_fork"):  # a forked process is not the parent of those children
    os.register_at_fork(after_in_child=_beside.clear)


def _threads_launched() -> bool:
    """Whether numba's threading layer runs here (a fork would copy a thread pool)."""
    ufunc_parallel = sys.modules.get("numba.np.ufunc.parallel")
    return bool(getattr(ufunc_parallel, "_is_initialized", False))


def _core_free() -> bool:
    """Whether a core of this process's is idle: two at least, and the load average
    over the last minute half a core below their count (a child on a busy machine takes
    its CPU from the run itself, and the compile is no shorter). The run counts in that
    average itself, up to 1 as it imports and loads, and so does whatever ended in the
    last minute (the install before a first run): with the bar at one core less, the
    child was not forked on an idle 2-core machine (load 1.08-1.14 there)."""
    try:
        cores = len(os.sched_getaffinity(0))
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        return False
    return cores >= 2 and load < cores - 0.5


def compile_beside(dispatcher: Any, args: tuple[Any, ...]) -> bool:
    """Compiles ``dispatcher`` for the types of ``args`` in a forked child while this
    process goes on; returns whether a child was started.

    Only where it pays and is safe: the function is not in the cache (a cold start)
    and not yet compiled here for those types, no other child compiling, Linux with
    file locks, one thread in this process and numba's thread pool not started (a
    fork copies neither), and a core idle (:func:`_core_free`; a child on a busy
    machine takes its CPU from the run). ``ROBOSQUAD_COMPILE_BESIDE=0`` turns it
    off, ``=1`` starts the child however busy the machine.

    The child compiles under the function's lock (:func:`_alone`) and saves to the
    cache; this process, when it calls the function, waits for that lock and loads
    the entry, or compiles the function itself if the child failed (the same code
    either way: numba compiles a function for given types the same in any process).
    The child dies with this process (its parent-death signal), is killed at exit if
    it still compiles, and is reaped as soon as it has ended."""
    _reap()
    choice = os.environ.get(BESIDE_VAR, "")
    if (choice == "0" or _beside or fcntl is None or not can_fork() or cached(dispatcher)
            or _threads_launched() or (choice != "1" and not _core_free())):
        return False
    sig = tuple(dispatcher.typeof_pyval(a) for a in args)
    if sig in dispatcher.overloads:
        return False

    def compile_here() -> int:  # the child: compiles under the lock, saves and leaves
        dispatcher.compile(sig)
        return 0

    pid = fork_child(compile_here)
    if pid is None:
        return False
    _beside.append(pid)
    return True
