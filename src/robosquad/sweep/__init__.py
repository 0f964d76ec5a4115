"""Parameter sweeps: specs, batching, executors (local pool, Dask) and the SQLite store.

>>> from robosquad.sweep import load_sweep, run_sweep  # doctest: +SKIP
>>> run_sweep(load_sweep("examples/sweeps/grid6_noise.yaml"), "out/grid6")  # doctest: +SKIP
"""

from .batches import MAX_BATCH_ELEMENTS, Batch, make_batches, run_batch, split_params
from .executors import DaskExecutor, InlineExecutor, LocalExecutor, default_workers, make_executor
from .results import export_csv, export_parquet, flat_rows, summarize
from .runner import SweepOutcome, SweepPlan, describe_plan, plan_sweep, run_sweep
from .spec import (
    DEFAULT_METRICS,
    METRICS,
    ExpandedSweep,
    Run,
    SweepError,
    SweepSpec,
    derive_seed,
    expand,
    load_sweep,
    make_run_id,
    parse_spec,
)
from .store import DB_NAME, ResultStore, StoreError, read_runs

__all__ = [
    "DB_NAME",
    "MAX_BATCH_ELEMENTS",
    "DEFAULT_METRICS",
    "METRICS",
    "Batch",
    "DaskExecutor",
    "ExpandedSweep",
    "InlineExecutor",
    "LocalExecutor",
    "ResultStore",
    "Run",
    "StoreError",
    "SweepError",
    "SweepOutcome",
    "SweepPlan",
    "SweepSpec",
    "default_workers",
    "derive_seed",
    "describe_plan",
    "expand",
    "export_csv",
    "export_parquet",
    "flat_rows",
    "load_sweep",
    "make_batches",
    "make_executor",
    "make_run_id",
    "parse_spec",
    "plan_sweep",
    "read_runs",
    "run_batch",
    "split_params",
    "run_sweep",
    "summarize",
]
