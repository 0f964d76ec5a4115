"""Parameter tuning (``robosquad tune SPEC --out DIR``).

A spec names scenario fields (dotted paths) with bounds, an objective (a metric,
optionally plus weighted extras such as collisions and roughness), scenarios and
training / held-out seeds. :func:`load_tune` validates it; :func:`run_tune` runs an
optuna study (TPE or CMA-ES) stored in ``DIR/study.sqlite`` (resumable after a
kill), each trial a batch of replicas through the study kit's executors
(:mod:`robosquad.study`), and writes report.md, best.json, trials.csv, history.png
and the tuned scenarios. See ``docs/tuning.md``.

Modules, as in every study front end: :mod:`.spec` (the spec), :mod:`.plan` (its
scenarios and seeds, checked), :mod:`.objective` (one parameter set's runs and
score), :mod:`.run` (the optuna study), :mod:`.report` (the outputs).

>>> from robosquad.tune import load_tune, run_tune  # doctest: +SKIP
>>> run_tune(load_tune("examples/tune/grid6_eight.yaml"), "out/tune")  # doctest: +SKIP
"""

from .objective import Evaluation, EvaluationError, collect, evaluate, make_batches
from .plan import (
    TunePlan,
    load_tune,
    plan_parameters,
    plan_tune,
    runs_per_trial,
    trials_for_budget,
)
from .report import FinalResults, Interval, seed_interval
from .run import (
    DB_NAME,
    TuneOutcome,
    TuneStoreError,
    final_results,
    make_sampler,
    open_study,
    run_tune,
    storage_url,
    tune_parameters,
)
from .spec import (
    OBJECTIVE_METRICS,
    Objective,
    Parameter,
    TuneError,
    TuneSpec,
    parse_tune,
)

__all__ = [
    "DB_NAME",
    "OBJECTIVE_METRICS",
    "Evaluation",
    "EvaluationError",
    "FinalResults",
    "Interval",
    "Objective",
    "Parameter",
    "TuneError",
    "TuneOutcome",
    "TunePlan",
    "TuneSpec",
    "TuneStoreError",
    "collect",
    "evaluate",
    "final_results",
    "load_tune",
    "make_batches",
    "make_sampler",
    "open_study",
    "parse_tune",
    "plan_parameters",
    "plan_tune",
    "run_tune",
    "runs_per_trial",
    "seed_interval",
    "storage_url",
    "trials_for_budget",
    "tune_parameters",
]
