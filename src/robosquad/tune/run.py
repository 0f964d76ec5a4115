"""Run a tuning study: optuna with its SQLite storage in DIR, trials one after another.

Determinism rule (what makes ``--resume`` give the trials of an uninterrupted run):

* trials run one at a time, each after the previous one was told its value, so the
  history a trial's parameters are drawn from is the same in every run;
* trial n is drawn by a sampler built afresh for it, seeded with
  ``derive_seed(sampler.seed, "trial/<n>")``; nothing carries over in memory from
  one trial to the next, so a process that starts at trial n draws what a process
  that ran trials 0 .. n-1 itself would have drawn;
* a trial that was running when the process stopped (SIGKILL, a crash, Ctrl-C) is
  still marked RUNNING in the storage; ``--resume`` evaluates it again with the
  parameters it was given and tells it its value under its own number. (A process
  killed in the milliseconds between creating a trial and drawing its last
  parameter leaves it incomplete: the missing parameters are drawn then, and with
  TPE they may differ from those of an uninterrupted run.)

A trial's value depends only on its parameters and the training seeds
(:mod:`.objective`). The runs of one trial are spread over the executor's workers;
trials are never run side by side, which would make the history depend on timing.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import re
import secrets
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..study import StoreError, derive_seed, make_executor
from .objective import EvaluationError, evaluate
from .plan import TunePlan, plan_parameters
from .report import FinalResults, write_outputs
from .spec import params_of

DB_NAME = "study.sqlite"
SPEC_ATTR = "robosquad:spec"
ProgressFn = Callable[[int, int, float | None], None]  # (trials done, trials, best value)


class TuneStoreError(StoreError):
    """The output folder holds a study that this run may not continue."""


#: trial attributes in which optuna's CMA-ES sampler keeps its optimizer, a pickle
_PICKLED_STATE = re.compile(r"^(?:cma|sepcma|cmawm):optimizer")
SIGNATURE_ATTR = "robosquad:sampler-state"


def sampler_state_guard(study: Any, plan: TunePlan, trial: Any = None) -> None:
    """Keep optuna from unpickling sampler state that this user's robosquad did not write.

    optuna's CMA-ES sampler stores its optimizer in the study as a pickle and unpickles it
    for every later trial, so a study file from someone else could run code on
    ``--resume``. With ``trial``, sign what the sampler stored in it: an HMAC-SHA256, under
    a key kept in ``$XDG_STATE_HOME/robosquad/tune.key`` (created once, mode 0600), of the
    study name, the trial number and the stored text. Without, check every trial of the
    study before a sampler reads any: pickled state without this key's signature is a
    :class:`TuneStoreError` (with the ``tpe`` sampler, which keeps no pickles, nothing is
    read and nothing is checked).
    """
    if plan.spec.sampler.kind != "cmaes":
        return
    home = Path(os.environ.get("XDG_STATE_HOME") or Path.home() / ".local" / "state")
    key_file = home / "robosquad" / "tune.key"
    if not key_file.exists():
        key_file.parent.mkdir(parents=True, exist_ok=True)
        try:
            fd = os.open(key_file, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            pass
        else:
            with os.fdopen(fd, "w") as fh:
                fh.write(secrets.token_hex(32) + "\n")
    key = key_file.read_text(encoding="ascii").strip().encode()

    def signature(t: Any) -> str | None:
        state = {k: v for k, v in t.system_attrs.items() if _PICKLED_STATE.match(k)}
        if not state:
            return None
        text = json.dumps([study.study_name, t.number, state], sort_keys=True)
        return hmac.new(key, text.encode(), hashlib.sha256).hexdigest()

    if trial is not None:
        frozen = study._storage.get_trial(trial._trial_id)
        sig = signature(frozen)
        if sig is not None:
            trial.set_user_attr(SIGNATURE_ATTR, sig)
        return
    for t in study.get_trials(deepcopy=False):
        sig = signature(t)
        if sig is not None and not hmac.compare_digest(
                str(t.user_attrs.get(SIGNATURE_ATTR, "")), sig):
            raise TuneStoreError(
                f"trial {t.number} of study {study.study_name!r} holds CMA-ES sampler state "
                f"that robosquad did not write with this user's key ({key_file}); optuna "
                "keeps it as a pickle, which can run code, so the study is not resumed "
                "(resume only studies you made, or start afresh in another --out)")


def _optuna() -> Any:
    try:
        import optuna
    except ImportError as exc:  # pragma: no cover - dependency declared in pyproject
        raise ImportError("robosquad tune needs optuna: pip install 'robosquad[tune]'") from exc
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def storage_url(out: str | Path) -> str:
    return f"sqlite:///{(Path(out) / DB_NAME).resolve()}"


def make_sampler(plan: TunePlan, number: int) -> Any:
    """The sampler that draws trial ``number`` (see the determinism rule above)."""
    optuna = _optuna()
    s = plan.spec.sampler
    seed = derive_seed(s.seed, f"trial/{number}") % (2**32)  # numpy's seed range
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # experimental-feature notices
        if s.kind == "cmaes":
            return optuna.samplers.CmaEsSampler(
                seed=seed, n_startup_trials=s.startup_trials, warn_independent_sampling=False
            )
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=s.startup_trials)


def open_study(plan: TunePlan, out: str | Path, *, resume: bool, create: bool = True) -> Any:
    """The study of ``plan`` in ``out/study.sqlite``. Without ``resume`` a storage that
    already holds trials is refused; with it, a study of another spec is refused."""
    optuna = _optuna()
    db = Path(out) / DB_NAME
    if not db.exists() and not create:
        return None
    db.parent.mkdir(parents=True, exist_ok=True)
    storage = optuna.storages.RDBStorage(
        storage_url(out), engine_kwargs={"connect_args": {"timeout": 30}}
    )
    names = [s.study_name for s in optuna.get_all_study_summaries(storage)]
    key = json.dumps(plan.spec.study_key(), sort_keys=True)
    if plan.spec.name in names:
        study = optuna.load_study(study_name=plan.spec.name, storage=storage)
        stored = study.user_attrs.get(SPEC_ATTR)
        if study.trials and not resume:
            raise TuneStoreError(
                f"{db} already holds {len(study.trials)} trials of study {plan.spec.name!r}; "
                "pass --resume to continue it or choose another --out"
            )
        if stored is not None and stored != key:
            old = json.loads(stored)
            new = plan.spec.study_key()
            diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
            raise TuneStoreError(
                f"{db}: study {plan.spec.name!r} was made by a spec that differs in "
                f"{', '.join(diff)}; only trials, description and batch_size may change on "
                "--resume (choose another --out)"
            )
        try:
            sampler_state_guard(study, plan)
        except TuneStoreError as exc:
            raise TuneStoreError(f"{db}: {exc}") from None
        return study
    if not create:
        return None
    study = optuna.create_study(
        study_name=plan.spec.name, storage=storage, direction="minimize",
        sampler=make_sampler(plan, 0),
    )
    study.set_user_attr(SPEC_ATTR, key)
    return study


@dataclass
class TuneOutcome:
    trials: int  # finished trials in the study (complete or failed)
    new: int  # evaluated by this call (a resumed one included)
    seconds: float
    interrupted: bool = False
    results: Any = None  # a report.TuneResults when the study finished
    files: list[Path] = field(default_factory=list)


def finished(study: Any) -> list[Any]:
    optuna = _optuna()
    done = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL,
            optuna.trial.TrialState.PRUNED)
    return study.get_trials(deepcopy=False, states=done)


def _best_value(study: Any) -> float | None:
    optuna = _optuna()
    vals = [t.value for t in study.get_trials(deepcopy=False,
                                              states=(optuna.trial.TrialState.COMPLETE,))]
    return min(vals) if vals else None


def _run_trial(study: Any, plan: TunePlan, trial: Any, executor: Any) -> None:
    """Draw the trial's parameters (or read those it has), evaluate, tell."""
    optuna = _optuna()
    values: dict[str, Any] = {}
    for path, par in plan.parameters.items():
        if par.type == "int":
            values[path] = trial.suggest_int(path, int(par.low), int(par.high), log=par.log)
        else:
            values[path] = trial.suggest_float(path, par.low, par.high, log=par.log)
    sampler_state_guard(study, plan, trial)  # what the sampler stored while drawing them
    params = params_of(plan.spec, values)
    t0 = time.perf_counter()
    try:
        ev = evaluate(plan, params, plan.train_seeds, executor)
    except EvaluationError as exc:
        trial.set_user_attr("error", str(exc))
        study.tell(trial, state=optuna.trial.TrialState.FAIL)
        return
    trial.set_user_attr("per_seed", [float(x) for x in ev.per_seed])
    trial.set_user_attr("metrics", ev.metric_means())
    trial.set_user_attr("seconds", round(time.perf_counter() - t0, 3))
    study.tell(trial, ev.score)


def run_tune(
    plan: TunePlan,
    out: str | Path,
    *,
    workers: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    resume: bool = False,
    progress: ProgressFn | None = None,
    dask_processes: bool = True,
    report: bool = True,
) -> TuneOutcome:
    """Run the trials ``out/study.sqlite`` lacks, then (``report``) score the best
    parameters and the defaults on the held-out seeds and write every output.
    KeyboardInterrupt stops the trial in progress; it is run again on ``--resume``."""
    optuna = _optuna()
    t0 = time.perf_counter()
    out = Path(out)
    study = open_study(plan, out, resume=resume)
    total = plan.spec.trials
    ex = make_executor(executor, workers, scheduler, processes=dask_processes)
    new = 0
    try:
        with ex:
            # trials left RUNNING by a process that stopped: evaluate them again
            for frozen in study.get_trials(deepcopy=False,
                                           states=(optuna.trial.TrialState.RUNNING,)):
                study.sampler = make_sampler(plan, frozen.number)
                trial = optuna.trial.Trial(study, frozen._trial_id)
                _run_trial(study, plan, trial, ex)
                new += 1
                if progress:
                    progress(len(finished(study)), total, _best_value(study))
            if progress:
                progress(len(finished(study)), total, _best_value(study))
            while len(finished(study)) < total:
                number = len(study.get_trials(deepcopy=False))
                study.sampler = make_sampler(plan, number)
                trial = study.ask()
                assert trial.number == number, "another process adds trials to this study"
                _run_trial(study, plan, trial, ex)
                new += 1
                if progress:
                    progress(len(finished(study)), total, _best_value(study))
            if not report:
                return TuneOutcome(len(finished(study)), new, time.perf_counter() - t0)
            results = final_results(plan, study, ex)
    except KeyboardInterrupt:
        return TuneOutcome(len(finished(study)), new, time.perf_counter() - t0, True)
    files = write_outputs(plan, study, results, out)
    return TuneOutcome(len(finished(study)), new, time.perf_counter() - t0, False, results, files)


def final_results(plan: TunePlan, study: Any, executor: Any) -> FinalResults:
    """The defaults on both seed sets and the best trial on the held-out seeds (its
    training runs are evaluated again, which gives its stored value bit for bit)."""
    optuna = _optuna()
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    d_train = evaluate(plan, {}, plan.train_seeds, executor)
    d_held = evaluate(plan, {}, plan.held_out_seeds, executor)
    if not complete:
        return FinalResults(None, {}, None, None, d_train, d_held)
    best = min(complete, key=lambda t: (t.value, t.number))
    params = params_of(plan.spec, best.params)
    b_train = evaluate(plan, params, plan.train_seeds, executor)
    b_held = evaluate(plan, params, plan.held_out_seeds, executor)
    return FinalResults(best.number, params, b_train, b_held, d_train, d_held)


def tune_parameters(
    scenarios: Mapping[str, Any],
    parameters: Mapping[str, Mapping[str, Any]],
    out: str | Path,
    *,
    budget: int,
    workers: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    resume: bool = False,
    progress: ProgressFn | None = None,
    report: bool = True,
    **spec: Any,
) -> TuneOutcome:
    """Tune ``parameters`` on ``scenarios`` with ``budget`` simulations' worth of trials
    (:func:`~.plan.plan_parameters`; the other fields of a spec by keyword) into the
    study ``out/study.sqlite``, then (``report``) score the best parameters and the
    defaults on the held-out seeds and write the outputs, as ``robosquad tune SPEC
    --budget RUNS`` does. ``outcome.results.best_params`` holds what was found."""
    plan = plan_parameters(scenarios, parameters, budget=budget, **spec)
    return run_tune(plan, out, workers=workers, executor=executor, scheduler=scheduler,
                    resume=resume, progress=progress, report=report)
