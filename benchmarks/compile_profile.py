"""Where a first run's compile time goes (docs/benchmarks.md, "Cold start and the warm run").

    NUMBA_CACHE_DIR=$(mktemp -d) python benchmarks/compile_profile.py [SCENARIO] [--top 25]

Builds a ``Simulation`` of SCENARIO (default: the fig. 10 example) and runs one tick in
this process, recording numba's compile events: the wall and CPU seconds of the whole,
each compiled function's own compilations (nested ones indented under the function that
triggered them), the functions compiled for more than one signature, and numba's pass
timings of the costliest. Point ``NUMBA_CACHE_DIR`` at an empty folder, or everything
loads from the cache and nothing is compiled.
"""

from __future__ import annotations

import argparse
import time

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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", default="examples/fig10_column_prediction.yaml")
    ap.add_argument("--top", type=int, default=25, help="functions listed (costliest first)")
    args = ap.parse_args(argv)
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
