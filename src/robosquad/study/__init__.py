"""The study kit: what ``sweep``, ``compare`` and ``tune`` are built from.

Every study goes spec -> plan -> run -> store -> report, one module a stage:

* :mod:`.spec`: read and validate a spec, load the scenarios it names (files
  relative to it, or shipped examples), check its overrides;
* :mod:`.plan`: runs with content-derived ids and derived seeds, cut into engine
  batches;
* :mod:`.run`: simulate a batch, in this process, a local pool or on Dask;
* :mod:`.store`: the SQLite results store (resumable) and analysed snapshots;
* :mod:`.report`: numbers as text, Markdown tables, CSV files;

with one error family (:mod:`.errors`) and one rule for metric names
(:mod:`.metric_names`). Each front end has modules of the same names for the same
stages (``sweep/spec.py``, ``compare/spec.py``, ``tune/spec.py``, ...) holding only
what is its own.
"""

from .errors import SpecError, StoreError
from .metric_names import (
    DEFAULT_METRICS,
    METRICS,
    NUMERIC_METRICS,
    canonical_metric,
    column_name,
    known_metrics,
    metric_value,
)
from .plan import (
    MAX_BATCH_ELEMENTS,
    Batch,
    Run,
    derive_seed,
    make_batches,
    make_run_id,
    params_token,
    split_params,
)
from .report import fmt, markdown_table, write_csv
from .run import (
    DaskExecutor,
    InlineExecutor,
    LocalExecutor,
    default_workers,
    make_executor,
    run_batch,
    warm_kernels,
)
from .spec import NAME, PATH, load_base, override_problem, parse_spec, read_spec, scenario_ref
from .store import DB_NAME, FIXED_COLUMNS, ResultStore, read_runs, write_tables

__all__ = [
    "DB_NAME",
    "DEFAULT_METRICS",
    "FIXED_COLUMNS",
    "MAX_BATCH_ELEMENTS",
    "METRICS",
    "NAME",
    "NUMERIC_METRICS",
    "PATH",
    "Batch",
    "DaskExecutor",
    "InlineExecutor",
    "LocalExecutor",
    "ResultStore",
    "Run",
    "SpecError",
    "StoreError",
    "canonical_metric",
    "column_name",
    "default_workers",
    "derive_seed",
    "fmt",
    "known_metrics",
    "load_base",
    "make_batches",
    "make_executor",
    "make_run_id",
    "markdown_table",
    "metric_value",
    "override_problem",
    "params_token",
    "parse_spec",
    "read_runs",
    "read_spec",
    "run_batch",
    "warm_kernels",
    "scenario_ref",
    "split_params",
    "write_csv",
    "write_tables",
]
