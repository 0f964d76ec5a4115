"""Run a study's batches: in this process, in a local process pool, or on a Dask cluster.

:func:`run_batch` simulates one :class:`~.plan.Batch` into one row per run. Every
executor takes the same batches and yields ``(batch, rows)`` as batches finish (in
completion order). A batch's rows depend only on the batch, so every executor gives
the same numbers.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
import uuid
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

from ..api import simulate_batch
from .metric_names import column_name, metric_value
from .plan import Batch

__all__ = [
    "DaskExecutor",
    "InlineExecutor",
    "LocalExecutor",
    "default_workers",
    "make_executor",
    "run_batch",
    "warm_kernels",
]


def run_batch(batch: Batch) -> list[dict[str, Any]]:
    """Simulate one batch; one row (plain data) per run, in batch order."""
    seeds = [r["seed"] for r in batch.runs]
    noise = [r["noise"] for r in batch.runs]
    results = simulate_batch(
        batch.scenario, seeds, noise=noise if any(noise) else None, steps=batch.steps
    )
    rows = []
    for r, res in zip(batch.runs, results, strict=True):
        row = {k: r[k] for k in ("run_id", "base", "replicate", "seed", "params")}
        for m in batch.metrics:
            row[column_name(m)] = metric_value(res.metrics, m)
        if batch.trajectories:
            row["trajectory"] = res.trajectory
            row["formation"] = res.formation
        rows.append(row)
    return rows


def _laws(scenario: dict) -> str:
    """Which control laws a batch's scenario (plain data) runs: what decides the
    compiled kernels its ticks need."""
    laws = {str((scenario.get("controller") or {}).get("law"))}
    laws |= {str(r.get("law")) for r in scenario.get("robots", []) if r.get("law")}
    return json.dumps(sorted(laws))


def warm_kernels(batches: Sequence[Batch], seen: set[str] | None = None) -> int:
    """One replica of two ticks, metrics included, of one batch per set of control laws
    not in ``seen`` (which it extends), in this process. That compiles the kernels the
    batches need into numba's cache on disk, once, or loads them when the cache holds
    them (a fraction of a second); a pool's workers then load them, where with an empty
    or outdated cache (a fresh install, an engine change) every worker would compile
    the same kernels at once, tens of seconds of CPU each. A batch that fails here is
    left to fail in its worker, which reports it. Returns how many batches were tried."""
    seen = set() if seen is None else seen
    tried = 0
    for b in batches:
        key = _laws(b.scenario)
        if key in seen or not b.runs:
            continue
        seen.add(key)
        tried += 1
        try:
            simulate_batch(b.scenario, [b.runs[0]["seed"]], steps=2)
        except Exception:  # noqa: BLE001 - only a warm-up: the batch's own run reports it
            pass
    return tried


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _ignore_sigint() -> None:
    # Ctrl-C is the parent's business: it stops the pool and keeps what is stored.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


#: how often a worker checks that the process that started it is still alive, s
PARENT_POLL_S = 0.5


def _worker_init(parent: int) -> None:
    """A pool worker: ignore Ctrl-C, and exit as soon as the study's process is gone.

    SIGKILL or SIGTERM of the parent would otherwise leave the workers (and, through
    them, multiprocessing's resource tracker) running as orphans. On Linux the kernel
    kills the worker with its parent (``PR_SET_PDEATHSIG``); everywhere a daemon
    thread also watches the parent id, which changes when the worker is orphaned.
    """
    import threading

    _ignore_sigint()
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass
    if os.getppid() != parent:  # the parent died before the line above
        os._exit(1)

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            threading.Event().wait(PARENT_POLL_S)

    threading.Thread(target=watch, name="robosquad-parent-watch", daemon=True).start()


class InlineExecutor:
    """Run batches one after the other in this process (``--workers 1``)."""

    name = "inline"

    def __init__(self) -> None:
        self.workers = 1

    def __enter__(self) -> InlineExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def run(self, batches: Sequence[Batch]) -> Iterator[tuple[Batch, list[dict[str, Any]]]]:
        for b in batches:
            yield b, run_batch(b)


class LocalExecutor:
    """A pool of ``workers`` processes (spawned fresh, so no state leaks from the parent).
    Before it sends a batch whose control laws it has not run yet, it compiles their
    kernels here (:func:`warm_kernels`), so that the workers load them once compiled."""

    name = "local"

    def __init__(self, workers: int | None = None):
        self.workers = workers or default_workers()
        self._pool: ProcessPoolExecutor | None = None
        self._warm: set[str] = set()  # the sets of control laws warmed

    def __enter__(self) -> LocalExecutor:
        self._pool = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=mp.get_context("spawn"),
            initializer=_worker_init,
            initargs=(os.getpid(),),
        )
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        assert self._pool is not None
        if exc_type is None:
            self._pool.shutdown(wait=True)
        else:
            # interrupted or failed: drop queued batches and stop the workers now
            procs = list(getattr(self._pool, "_processes", {}).values())
            self._pool.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                if p.is_alive():
                    p.terminate()
        self._pool = None

    def run(self, batches: Sequence[Batch]) -> Iterator[tuple[Batch, list[dict[str, Any]]]]:
        assert self._pool is not None, "use the executor as a context manager"
        warm_kernels(batches, self._warm)
        # keep a bounded number of batches in flight so an interrupt wastes little
        pending: dict[Future, Batch] = {}
        it = iter(batches)
        limit = 2 * self.workers
        for b in it:
            pending[self._pool.submit(run_batch, b)] = b
            if len(pending) >= limit:
                break
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                b = pending.pop(fut)
                yield b, fut.result()
                nxt = next(it, None)
                if nxt is not None:
                    pending[self._pool.submit(run_batch, nxt)] = nxt


class DaskExecutor:
    """Send batches to a ``dask.distributed`` scheduler at ``address``, or to a
    ``LocalCluster`` of ``workers`` single-threaded workers started here."""

    name = "dask"

    def __init__(
        self, address: str | None = None, workers: int | None = None, *, processes: bool = True
    ):
        self.address = address
        self.workers = workers or default_workers()
        self.processes = processes
        self._cluster: Any = None
        self._client: Any = None

    def __enter__(self) -> DaskExecutor:
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - dependency declared in pyproject
            raise ImportError(
                "the Dask executor needs dask.distributed: pip install 'robosquad[cluster]'"
            ) from exc
        if self.address:
            self._client = Client(self.address)
        else:
            self._cluster = LocalCluster(
                n_workers=self.workers,
                threads_per_worker=1,
                processes=self.processes,
                dashboard_address=None,
            )
            self._client = Client(self._cluster)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
        self._client = self._cluster = None

    def run(self, batches: Sequence[Batch]) -> Iterator[tuple[Batch, list[dict[str, Any]]]]:
        from distributed import as_completed

        assert self._client is not None, "use the executor as a context manager"
        futures = {}
        for b in batches:
            fut = self._client.submit(
                run_batch, b, pure=False, key=f"robosquad-batch-{uuid.uuid4().hex}"
            )
            futures[fut.key] = (fut, b)
        try:
            for fut in as_completed([f for f, _ in futures.values()]):
                yield futures[fut.key][1], fut.result()
        finally:
            for fut, _ in futures.values():
                if not fut.done():
                    fut.cancel()


def make_executor(
    kind: str = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    *,
    processes: bool = True,
) -> InlineExecutor | LocalExecutor | DaskExecutor:
    """The executor of a study's ``--executor`` (``local``, ``dask``, ``inline``) and
    ``--workers``; ``processes`` says whether a Dask LocalCluster's workers are processes
    (threads in tests). Enter it (``with``) before calling ``run``."""
    if kind == "dask":
        return DaskExecutor(scheduler, workers, processes=processes)
    if kind == "local":
        if workers == 1:
            return InlineExecutor()
        return LocalExecutor(workers)
    if kind == "inline":
        return InlineExecutor()
    raise ValueError(f"unknown executor {kind!r}; expected 'local' or 'dask'")
