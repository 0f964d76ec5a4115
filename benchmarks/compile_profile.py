"""Where a first run's compile time goes (docs/benchmarks.md, "Cold start and the warm run").

    NUMBA_CACHE_DIR=$(mktemp -d) python benchmarks/compile_profile.py [SCENARIO] [--top 25]
        [--own] [--llvm FILE]

Builds a ``Simulation`` of SCENARIO (default: the fig. 10 example) and runs one tick in
this process, recording numba's compile events: the wall and CPU seconds of the whole,
each compiled function's own compilations (nested ones indented under the function that
triggered them), the functions compiled for more than one signature, and numba's pass
timings of the costliest. Point ``NUMBA_CACHE_DIR`` at an empty folder, or everything
loads from the cache and nothing is compiled.

``--own`` also times the parts of numba's and llvmlite's compiler that hold most of it,
each part's CPU seconds less those of the other parts it calls (the process's own clock
around each call; the run is then slower by about 1 s): LLVM's optimisation and machine
code (numba's code library's ``finalize`` and ``add_ir_module``), the lowering's
statements, the post-processing after numba's passes, the inlining's copies, the SSA
reconstruction, the typing of calls, and every other pass's own time.

``--llvm FILE`` writes, for every function compiled and signature, the sha256 and line
count of its LLVM IR (numba's ``library.get_llvm_str()``) as JSON, the source digests in
the names (``engine.jit.DIGEST``, ``controllers.kernels.DIGEST``) replaced by a constant:
two trees that compile the same code write the same file.
"""

from __future__ import annotations

import argparse
import collections
import functools
import hashlib
import importlib
import json
import time
from typing import Any

from numba.core import event


class _Compiles(event.Listener):
    """(wall s, CPU s, qualified name, depth, dispatcher) of every compilation."""

    def __init__(self) -> None:
        self.records: list[tuple[float, float, str, int, object]] = []
        self._open: list[tuple[float, float]] = []

    def on_start(self, ev: event.Event) -> None:
        self._open.append((time.perf_counter(), time.process_time()))

    def on_end(self, ev: event.Event) -> None:
        t0, c0 = self._open.pop()
        d = ev.data.get("dispatcher")
        self.records.append((time.perf_counter() - t0, time.process_time() - c0,
                             getattr(d, "__qualname__", str(d)), len(self._open), d))


#: (module, qualified name, what it is) of the parts ``--own`` times
_PARTS = (
    ("numba.core.codegen", "CPUCodeLibrary.finalize", "LLVM: optimisation, machine code"),
    ("numba.core.codegen", "CPUCodeLibrary.add_ir_module", "LLVM: a module's function passes"),
    ("llvmlite.ir.module", "Module.__repr__", "llvmlite: the LLVM IR written as text"),
    ("numba.core.lowering", "Lower.lower_inst", "lowering: numba IR to llvmlite's IR builder"),
    ("numba.core.postproc", "PostProcessor.run", "post-processing: CFG, variable lifetimes"),
    ("numba.core.inline_closurecall", "InlineWorker.inline_ir", "inlining: callee IR copied in"),
    ("numba.core.ssa", "_run_ssa", "SSA reconstruction"),
    ("numba.core.types.functions", "BaseFunction.get_call_type", "typing: templates of a call"),
    ("numba.core.typeinfer", "TypeInferer.propagate", "typing: constraint propagation"),
    ("numba.core.targetconfig", "TargetConfig.values", "typing: compile flags compared"),
    ("numba.core.interpreter", "Interpreter.interpret", "bytecode to numba IR"),
    ("numba.core.compiler_machinery", "PassManager._runPass", "every other pass's own"),
)


def _time_parts() -> tuple[collections.Counter[str], collections.Counter[str]]:
    """Wraps each of :data:`_PARTS` to add its CPU seconds, less its timed callees', to
    the first counter and its calls to the second."""
    own: collections.Counter[str] = collections.Counter()
    calls: collections.Counter[str] = collections.Counter()
    stack: list[list[float]] = []
    from robosquad.engine import jit

    jit.prepare_compiler()  # the engine's replacements first, so they are what is timed
    for module, qualname, what in _PARTS:
        owner: Any = importlib.import_module(module)
        *path, name = qualname.split(".")
        for part in path:
            owner = getattr(owner, part)
        fn = getattr(owner, name)

        def timed(*args: Any, _fn: Any = fn, _what: str = what, **kwargs: Any) -> Any:
            stack.append([0.0])
            t0 = time.process_time()
            try:
                return _fn(*args, **kwargs)
            finally:
                spent = time.process_time() - t0
                own[_what] += spent - stack.pop()[0]
                calls[_what] += 1
                if stack:
                    stack[-1][0] += spent

        setattr(owner, name, functools.wraps(fn)(timed))
    return own, calls


def _write_llvm(path: str, dispatchers: list[object]) -> None:
    from robosquad.controllers import kernels
    from robosquad.engine import jit

    def plain(text: str) -> str:
        return text.replace(jit.DIGEST, "D" * 12).replace(kernels.DIGEST, "C" * 12)

    out: dict[str, tuple[str, int]] = {}
    for d in {id(d): d for d in dispatchers}.values():
        for sig, ol in getattr(d, "overloads", {}).items():
            text = plain(ol.library.get_llvm_str())
            out[plain(f"{getattr(d, '__qualname__', d)}{sig}")] = (
                hashlib.sha256(text.encode()).hexdigest(), text.count("\n"))
    with open(path, "w") as fh:
        json.dump(out, fh, indent=1, sort_keys=True)
    print(f"\nLLVM IR of {len(out)} compiled functions' signatures: {path}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="examples/fig10_column_prediction.yaml")
    ap.add_argument("--top", type=int, default=25, help="functions listed (costliest first)")
    ap.add_argument("--own", action="store_true",
                    help="also the CPU seconds of the compiler's main parts, each its own")
    ap.add_argument("--llvm", metavar="FILE", help="write the LLVM IR's digests to FILE")
    args = ap.parse_args(argv)
    parts = _time_parts() if args.own else None
    listener = _Compiles()
    event.register("numba:compile", listener)
    import robosquad as rs

    t0, c0 = time.perf_counter(), time.process_time()
    sim = rs.Simulation(args.scenario, seed=1)
    sim.step(1)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rec = listener.records
    print(f"Simulation() and one tick: {wall:.1f} s wall, {cpu:.1f} s of CPU; "
          f"{len(rec)} compilations")
    # numba reports a function's compile when it ends, after those it triggered: a
    # record's nested compilations are the deeper ones just before it
    costly = sorted(range(len(rec)), key=lambda k: -rec[k][1])[: args.top]
    print(f"\ncompilations, costliest {args.top} (CPU s, wall s, depth):")
    for k in sorted(costly):
        w, c, name, depth, _ = rec[k]
        print(f"  {c:6.2f} {w:6.2f}  {'  ' * depth}{name}")
    seen: dict[int, tuple[str, object]] = {id(r[4]): (r[2], r[4]) for r in rec}
    multi = [(n, len(getattr(d, "overloads", {}))) for n, d in seen.values()
             if len(getattr(d, "overloads", {})) > 1]
    print("\ncompiled for more than one signature:", multi or "none")
    for k in sorted(range(len(rec)), key=lambda k: -rec[k][1])[:2]:
        d = rec[k][4]
        for ol in getattr(d, "overloads", {}).values():
            for pipe, passes in ol.metadata.get("pipeline_times", {}).items():
                total = sum(v.run for v in passes.values())
                print(f"\n{rec[k][2]}: numba's {pipe} passes, {total:.1f} s wall in all")
                for name, v in sorted(passes.items(), key=lambda kv: -kv[1].run)[:5]:
                    print(f"  {v.run:6.2f}  {name}")
            print("  LLVM (llvm_lock):", f"{ol.metadata.get('timers', {}).get('llvm_lock', 0):.1f}"
                  " s wall")
    if args.llvm:
        _write_llvm(args.llvm, [r[4] for r in rec])
    if parts is not None:
        own, calls = parts
        print(f"\nthe compiler's parts, CPU s of their own ({sum(own.values()):.1f} s "
              f"of {cpu:.1f}):")
        for what, spent in own.most_common():
            print(f"  {spent:6.2f}  {calls[what]:7d} calls  {what}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
