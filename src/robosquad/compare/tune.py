"""``robosquad compare SPEC --out DIR --tune BUDGET``: every law tuned alike, then compared
with its defaults and tuned.

Each controller of the comparison gets one tuning study (``robosquad tune``'s machinery,
:func:`robosquad.tune.plan_parameters` and :func:`robosquad.tune.run_tune`) with the same
budget of simulations, over the same training set: every scenario of the comparison at
every noise level, communication on, on training seeds that are none of the
comparison's seeds. What is tuned (:func:`tune_space`): the formation pull every law
shares (``controller.max_force`` and ``controller.controlled_radius``) and the law's own
parameters (consensus and distance-rigid ``gain``, local-center ``k``). The best
parameters of each study become that controller's tuned entry; the comparison is run
twice, with the defaults (``DIR/default``) and tuned (``DIR/tuned``), and
``DIR/tuned.md`` sets their overview side by side. The studies are in ``DIR/tune/NAME``.
"""

# ruff: noqa: E501  (the report is prose; its sentences stay on one line)

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import atomic_write_text
from .plan import CompareError, ComparePlan, load_compare, scenario_refs

#: the formation pull every law shares (dotted scenario path -> bounds)
COMMON_SPACE: dict[str, dict[str, Any]] = {
    "controller.max_force": {"low": 10.0, "high": 100.0},
    "controller.controlled_radius": {"low": 0.5, "high": 4.0, "log": True},
}
#: each law's own parameters (its ``controller.laws.<law>`` block)
LAW_SPACE: dict[str, dict[str, dict[str, Any]]] = {
    "consensus": {"gain": {"low": 0.1, "high": 2.0, "log": True}},
    "distance-rigid": {"gain": {"low": 0.2, "high": 3.0, "log": True}},
    "local-center": {"k": {"low": 1, "high": 6, "type": "int"}},
}
#: training and held-out seeds of the studies: counted from these roots, and refused
#: if any is one of the comparison's own seeds
TRAIN_ROOT, HELD_OUT_ROOT = 7_000_001, 8_000_001


def tune_space(law: str) -> dict[str, dict[str, Any]]:
    """Dotted path -> bounds of what a study of ``law`` tunes."""
    own = {f"controller.laws.{law}.{k}": dict(v) for k, v in LAW_SPACE.get(law, {}).items()}
    return {**{k: dict(v) for k, v in COMMON_SPACE.items()}, **own}


def study_seeds(plan: ComparePlan, train: int, held_out: int) -> dict[str, list[int]]:
    seeds = {"train": [TRAIN_ROOT + k for k in range(train)],
             "held_out": [HELD_OUT_ROOT + k for k in range(held_out)]}
    clash = sorted(set(plan.seeds) & {*seeds["train"], *seeds["held_out"]})
    if clash:  # pragma: no cover - the comparison's seeds are derived, large numbers
        raise CompareError(plan.source, [f"--tune: training seeds {clash} are comparison seeds"])
    return seeds


def _training_scenarios(plan: ComparePlan) -> dict[str, Any]:
    """Every scenario of the comparison at every noise level, as plain mappings."""
    from ..scenario import load_scenario
    from ..scenario.loader import scenario_to_data
    from ..scenario.overrides import set_dotted

    refs = scenario_refs(plan.spec, Path(plan.source).parent if plan.source != "<spec>" else Path("."), plan.source)
    out: dict[str, Any] = {}
    for name, ref in refs.items():
        data = scenario_to_data(load_scenario(ref))
        for k, level in enumerate(plan.spec.noise.levels):
            doc = json.loads(json.dumps(data))
            for field in plan.spec.noise.fields:
                set_dotted(doc, field, level)
            doc["name"] = f"{name}_n{k}"
            if plan.spec.steps is not None:
                doc["simulation"]["steps"] = plan.spec.steps
            out[f"{name}_n{k}"] = doc
    return out


def tune_controllers(
    plan: ComparePlan, budget: int, out: Path, *, workers: int | None = None,
    executor: str = "local", scheduler: str | None = None, train: int = 2, held_out: int = 4,
    seed: int = 2026, progress: Callable[[str], None] | None = None,
) -> dict[str, dict[str, Any]]:
    """One study per controller with ``budget`` simulations; returns per controller its
    best parameters, trials and scores (training and held-out, default and best)."""
    from ..scenario.overrides import set_dotted
    from ..tune import plan_parameters, run_tune

    scenarios = _training_scenarios(plan)
    seeds = study_seeds(plan, train, held_out)
    result: dict[str, dict[str, Any]] = {}
    for name, entry in plan.spec.controllers.items():
        if progress:
            progress(name)
        # the controller's own settings go into the scenarios, so that the study's
        # "defaults" are this entry's values
        docs = {}
        for sname, doc in scenarios.items():
            d = json.loads(json.dumps(doc))
            set_dotted(d, "controller.law", entry.law)
            set_dotted(d, "communication.enabled", True)
            for path, v in dict(entry.overrides).items():
                set_dotted(d, path, v)
            if entry.params:
                d.setdefault("controller", {}).setdefault("laws", {})[entry.law] = dict(entry.params)
            docs[sname] = d
        tp = plan_parameters(docs, tune_space(entry.law), budget=budget,
                             seeds=seeds, name=f"compare_{name}",
                             sampler={"kind": "tpe", "seed": seed, "startup_trials": 5},
                             source=f"{plan.source} (--tune {name})")
        oc = run_tune(tp, out / "tune" / name, workers=workers, executor=executor,
                      scheduler=scheduler, report=True)
        res = oc.results
        best = dict(res.best_params) if res is not None else {}
        result[name] = {
            "law": entry.law, "trials": oc.trials, "best": best,
            "default_train": None if res is None else res.defaults_train.score,
            "best_train": None if res is None or res.best_train is None else res.best_train.score,
            "default_held_out": None if res is None else res.defaults_held_out.score,
            "best_held_out": None if res is None or res.best_held_out is None else res.best_held_out.score,
        }
    return result


def tuned_spec(plan: ComparePlan, tuned: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The comparison spec with every controller at its tuned parameters: the shared ones
    as overrides, the law's own in its parameter block."""
    spec = plan.spec.model_dump(mode="json", exclude_none=True)
    root = Path(plan.source).parent if plan.source != "<spec>" else Path(".")
    spec["scenarios"]["files"] = {n: str((root / f).resolve()) if (root / f).exists() else f
                                  for n, f in spec["scenarios"].get("files", {}).items()}
    for name, t in tuned.items():
        c = spec["controllers"][name]
        law = c["law"]
        for path, value in t["best"].items():
            prefix = f"controller.laws.{law}."
            if path.startswith(prefix):
                c.setdefault("params", {})[path[len(prefix):]] = value
            else:
                c.setdefault("overrides", {})[path] = value
    return spec


def mean_by_controller(analysis: Any) -> dict[tuple[str, bool], float]:
    """(controller, communication) -> mean E_ave over every cell and seed it ran."""
    acc: dict[tuple[str, bool], list[float]] = {}
    for cell, vals in analysis.values.items():
        acc.setdefault((cell.controller, cell.communication), []).extend(
            float(x) for x in vals["average_formation_error"])
    return {k: float(np.mean(v)) for k, v in acc.items()}


def write_side_by_side(path: Path, default: Any, tuned: Any, studies: dict[str, dict[str, Any]],
                       budget: int) -> None:
    d, t = mean_by_controller(default), mean_by_controller(tuned)
    comms = sorted({c for _, c in d}, reverse=True)
    lines = ["# Defaults and tuned, side by side", "",
             f"Every controller tuned with the same budget of {budget} simulations (its own study in "
             "`tune/NAME`: the formation pull's F_max and controlled radius, and the law's own "
             "parameters; every scenario at every noise level, communication on, training seeds "
             "apart from the comparison's). Mean E_ave (m) over every scenario, noise level and "
             "seed of the comparison (`default/` and `tuned/` have the full reports):", "",
             "| controller | " + " | ".join(f"default, comm {'on' if c else 'off'} | tuned, comm {'on' if c else 'off'}" for c in comms) + " | trials | study's held-out score, default -> tuned | tuned parameters |",
             "|---|" + "---:|---:|" * len(comms) + "---:|---|---|"]
    for name, s in studies.items():
        cells = " | ".join(f"{d.get((name, c), float('nan')):.4g} | {t.get((name, c), float('nan')):.4g}" for c in comms)
        best = ", ".join(f"{k.split('.')[-1]} {v:.4g}" if isinstance(v, float) else f"{k.split('.')[-1]} {v}"
                         for k, v in s["best"].items())
        held = (f"{s['default_held_out']:.4g} -> {s['best_held_out']:.4g}"
                if s["default_held_out"] is not None and s["best_held_out"] is not None else "-")
        lines.append(f"| {name} | {cells} | {s['trials']} | {held} | {best} |")
    lines.append("")
    atomic_write_text(path, "\n".join(lines))


def run_compare_tuned(
    plan: ComparePlan, out: str | Path, budget: int, *, workers: int | None = None,
    executor: str = "local", scheduler: str | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Tune every controller, then run the comparison with the defaults and tuned."""
    from .run import run_compare

    out = Path(out)
    studies = tune_controllers(plan, budget, out, workers=workers, executor=executor,
                               scheduler=scheduler, progress=progress)
    default = run_compare(plan, out / "default", workers=workers, executor=executor,
                          scheduler=scheduler)
    tplan = load_compare(tuned_spec(plan, studies))
    tuned = run_compare(tplan, out / "tuned", workers=workers, executor=executor,
                        scheduler=scheduler)
    write_side_by_side(out / "tuned.md", default.analysis, tuned.analysis, studies, budget)
    atomic_write_text(out / "tuned.json", json.dumps(studies, indent=1, default=str))
    return {"studies": studies, "default": default, "tuned": tuned}
