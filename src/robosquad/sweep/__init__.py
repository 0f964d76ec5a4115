"""Parameter sweeps: a grid of scenario overrides x replicates, run into a SQLite store.

Built on the study kit (:mod:`robosquad.study`): :mod:`.spec` (the spec and its
expansion into runs), :mod:`.plan` (batches, resume), :mod:`.run` (:func:`run_sweep`),
:mod:`.report` (summaries and exports). The kit's executors, store and run records
are re-exported here.

>>> from robosquad.sweep import load_sweep, run_sweep  # doctest: +SKIP
>>> run_sweep(load_sweep("examples/sweeps/grid6_noise.yaml"), "out/grid6")  # doctest: +SKIP
"""

from ..study import (
    DB_NAME,
    DEFAULT_METRICS,
    MAX_BATCH_ELEMENTS,
    METRICS,
    Batch,
    DaskExecutor,
    InlineExecutor,
    LocalExecutor,
    ResultStore,
    Run,
    StoreError,
    default_workers,
    derive_seed,
    make_executor,
    make_run_id,
    read_runs,
    run_batch,
    split_params,
)
from .plan import SweepPlan, describe_plan, make_batches, plan_sweep
from .report import export_csv, export_parquet, flat_rows, summarize
from .run import SweepOutcome, run_sweep
from .spec import ExpandedSweep, SweepError, SweepSpec, expand, load_sweep, parse_spec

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
