"""Controller comparisons (``robosquad compare SPEC --out DIR``).

A spec names controllers (a law, its parameters, scenario overrides), scenarios
(files, or the thesis' groups x paths), noise levels, communication on/off and a
number of seeds. :func:`load_compare` validates and expands it into sweeps of
:mod:`robosquad.sweep` with common random numbers; :func:`run_compare` runs them
into one SQLite store (resumable) and writes comparison.sqlite, CSV tables,
figures and report.md. See ``docs/compare.md``.

>>> from robosquad.compare import load_compare, run_compare  # doctest: +SKIP
>>> run_compare(load_compare("examples/compare/tiny.yaml"), "out/tiny")  # doctest: +SKIP
"""

from .analysis import Analysis, Interval, analyse, interval
from .plan import Cell, ComparePlan, Skipped, load_compare, plan_compare
from .run import CompareOutcome, run_compare, stored_runs
from .spec import CompareError, CompareSpec, parse_compare, read_compare
from .tune import run_compare_tuned

__all__ = [
    "Analysis",
    "Cell",
    "CompareError",
    "CompareOutcome",
    "ComparePlan",
    "CompareSpec",
    "Interval",
    "Skipped",
    "analyse",
    "interval",
    "load_compare",
    "parse_compare",
    "plan_compare",
    "read_compare",
    "run_compare",
    "run_compare_tuned",
    "stored_runs",
]
