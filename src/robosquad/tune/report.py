"""A finished study's outputs, each written atomically: report.md, best.json,
trials.csv, history.png and one tuned scenario per scenario (``tuned/<name>.yaml``).

Every sentence of the report that states a result is built here from the numbers
(trial values, held-out scores, intervals); none is typed in by hand.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..api import with_overrides
from ..fileio import atomic_write_json, atomic_write_text, atomic_write_with
from ..metrics.statistics import Interval, interval
from ..scenario.loader import dump_scenario
from ..study import derive_seed, fmt, markdown_table, write_csv
from .objective import Evaluation
from .plan import TunePlan
from .spec import seeds_text

CONFIDENCE = 0.95
BOOTSTRAP_SAMPLES = 2000


@dataclass
class FinalResults:
    best_number: int | None
    best_params: dict[str, Any]
    best_train: Evaluation | None  # the best trial's runs on the training seeds
    best_held_out: Evaluation | None
    defaults_train: Evaluation
    defaults_held_out: Evaluation


def seed_interval(x: Sequence[float] | np.ndarray, plan: TunePlan, what: str) -> Interval:
    """Mean of ``x`` (one value per seed) and its percentile bootstrap interval
    (``scipy.stats.bootstrap`` through the comparisons' :func:`interval`):
    ``BOOTSTRAP_SAMPLES`` resamples of the seeds drawn by a generator seeded with
    ``derive_seed(seeds.base_seed, "interval/" + what)``, so a rerun gives the same
    interval and each score (``what``) its own stream."""
    return interval(x, confidence=CONFIDENCE, method="bootstrap", samples=BOOTSTRAP_SAMPLES,
                    seed=derive_seed(plan.spec.seeds.base_seed, f"interval/{what}"))


def ci_text(iv: Interval) -> str:
    if iv.lo is None:
        return f"{fmt(iv.mean)} (one seed, no interval)"
    return f"{fmt(iv.mean)} [{fmt(iv.lo)}, {fmt(iv.hi)}]"


def objective_text(plan: TunePlan) -> str:
    obj = plan.spec.objective
    text = obj.metric
    for m, w in obj.extras.items():
        text += f" {'+' if w >= 0 else '-'} {fmt(abs(w))} x {m}"
    return text


# --------------------------------------------------------------------------- trials
def trial_rows(plan: TunePlan, study: Any) -> list[dict[str, Any]]:
    rows = []
    for t in study.get_trials(deepcopy=False):
        row: dict[str, Any] = {"number": t.number, "state": t.state.name, "value": t.value}
        for p in plan.parameters:
            row[p] = t.params.get(p)
        row["seconds"] = t.user_attrs.get("seconds")
        row["error"] = t.user_attrs.get("error", "")
        rows.append(row)
    return rows


def write_trials_csv(rows: list[dict[str, Any]], path: Path) -> Path:
    return write_csv(rows, path, columns=None if rows else ["number", "state", "value"])


# --------------------------------------------------------------------------- figure
def plot_history(plan: TunePlan, study: Any, res: FinalResults, path: Path) -> Path:
    """Every complete trial's value, the best so far, and the defaults' training score."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    done = [t for t in study.get_trials(deepcopy=False) if t.value is not None]
    xs = [t.number for t in done]
    ys = [t.value for t in done]
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    if xs:
        ax.plot(xs, ys, "o", ms=3.5, alpha=0.6, label="trial")
        ax.step(xs, np.minimum.accumulate(ys), where="post", lw=1.8, label="best so far")
    ax.axhline(res.defaults_train.score, ls="--", color="grey", lw=1.2,
               label=f"defaults ({fmt(res.defaults_train.score)})")
    vals = [*ys, res.defaults_train.score]
    if min(vals) > 0 and max(vals) > 5 * min(vals):
        ax.set_yscale("log")  # a few poor early trials would flatten the rest
    ax.set_xlabel("trial")
    ax.set_ylabel(f"objective ({len(plan.train_seeds)} training seeds)")
    ax.set_title(f"{plan.spec.name}: {plan.spec.sampler.kind} optimization history")
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()

    def write(tmp: Path) -> None:
        # no timestamp in the file, so the same study gives the same bytes
        fig.savefig(tmp, format="png", dpi=110, metadata={"Software": None})

    try:
        return atomic_write_with(path, write)
    finally:
        plt.close(fig)


# --------------------------------------------------------------------------- scenarios
def tuned_scenarios(plan: TunePlan, res: FinalResults, out: Path) -> list[Path]:
    """``tuned/<name>.yaml``: each scenario (with the spec's overrides) and the best
    parameters, resolved; ``robosquad run`` takes it as it is."""
    files = []
    if res.best_number is None:
        return files
    for name, base in plan.scenarios.items():
        sc = with_overrides(base, {**res.best_params, "name": f"{base.name}_tuned"})
        header = (
            f"{base.name} with the parameters of trial {res.best_number} of the tuning study "
            f"{plan.spec.name!r} ({plan.source}):\n"
            + "\n".join(f"  {k}: {json.dumps(v)}" for k, v in res.best_params.items())
        )
        files.append(atomic_write_text(out / "tuned" / f"{name}.yaml", dump_scenario(sc, header)))
    return files


# --------------------------------------------------------------------------- report
def _score_json(ev: Evaluation | None, plan: TunePlan, what: str) -> dict[str, Any] | None:
    if ev is None:
        return None
    iv = seed_interval(ev.per_seed, plan, what)
    return {"seeds": ev.seeds, "per_seed": [float(x) for x in ev.per_seed], "mean": iv.mean,
            "lo": iv.lo, "hi": iv.hi, "metrics": ev.metric_means()}


def best_json(plan: TunePlan, study: Any, res: FinalResults) -> dict[str, Any]:
    diff = None
    if res.best_held_out is not None:
        d = seed_interval(res.best_held_out.per_seed - res.defaults_held_out.per_seed, plan,
                          "held_out_difference")
        diff = {"mean": d.mean, "lo": d.lo, "hi": d.hi}
    return {
        "study": plan.spec.name,
        "sampler": plan.spec.sampler.kind,
        "objective": objective_text(plan),
        "trials": len(study.trials),
        "best_trial": res.best_number,
        "params": res.best_params,
        "confidence": CONFIDENCE,
        "interval": {"method": "percentile bootstrap over the seeds (scipy.stats.bootstrap)",
                     "resamples": BOOTSTRAP_SAMPLES},
        "train": _score_json(res.best_train, plan, "train"),
        "held_out": _score_json(res.best_held_out, plan, "held_out"),
        "defaults_train": _score_json(res.defaults_train, plan, "defaults_train"),
        "defaults_held_out": _score_json(res.defaults_held_out, plan, "defaults_held_out"),
        "held_out_difference": diff,
    }


def summary_sentences(plan: TunePlan, study: Any, res: FinalResults) -> list[str]:
    states: dict[str, int] = {}
    for t in study.trials:
        states[t.state.name] = states.get(t.state.name, 0) + 1
    counts = ", ".join(f"{n} {s.lower()}" for s, n in sorted(states.items()))
    out = [f"{len(study.trials)} trials ({counts}) with the {plan.spec.sampler.kind} sampler "
           f"(seed {plan.spec.sampler.seed}), each on {len(plan.scenarios)} scenario(s) x "
           f"{len(plan.train_seeds)} training seeds."]
    if res.best_number is None or res.best_train is None or res.best_held_out is None:
        out.append("No trial completed, so there are no tuned parameters.")
        return out
    pct = f"{100 * CONFIDENCE:g} %"
    tr, dtr = res.best_train.score, res.defaults_train.score
    text = (f"The best trial, number {res.best_number}, scores {fmt(tr)} on the training "
            f"seeds against {fmt(dtr)} for the defaults")
    if dtr:
        rel = 100 * (tr - dtr) / abs(dtr)
        text += f" ({fmt(abs(rel), 3)} % {'below' if rel < 0 else 'above'} them)"
    if tr >= dtr:
        text += "; no trial beat the defaults on the training seeds"
    out.append(text + ".")
    held = seed_interval(res.best_held_out.per_seed, plan, "held_out")
    dheld = seed_interval(res.defaults_held_out.per_seed, plan, "defaults_held_out")
    out.append(
        f"On the {held.n} held-out seeds it scores {ci_text(held)}, the defaults "
        f"{ci_text(dheld)} (mean [{pct} percentile bootstrap interval over the seeds])."
    )
    d = seed_interval(res.best_held_out.per_seed - res.defaults_held_out.per_seed, plan,
                      "held_out_difference")
    if d.lo is None:
        out.append(f"Tuned minus defaults on the held-out seed: {fmt(d.mean)}.")
    else:
        where = ("below zero: the tuned parameters do better on seeds they never saw"
                 if d.hi is not None and d.hi < 0 else
                 "above zero: the tuned parameters do worse on seeds they never saw"
                 if d.lo > 0 else "around zero: no difference shows on the held-out seeds")
        out.append(f"Tuned minus defaults, paired by held-out seed: {ci_text(d)}; the "
                   f"interval lies {where}.")
    return out


def render(plan: TunePlan, study: Any, res: FinalResults) -> str:
    spec = plan.spec
    lines = [f"# Tuning: {spec.name}", ""]
    if spec.description:
        lines += [spec.description.strip(), ""]
    lines += [
        f"Objective (minimized): mean over scenarios and seeds of {objective_text(plan)}. "
        f"Scenarios: {', '.join(plan.scenarios)}. Training seeds: {seeds_text(plan.train_seeds)} "
        f"({len(plan.train_seeds)}); held-out seeds: {seeds_text(plan.held_out_seeds)} "
        f"({len(plan.held_out_seeds)}).",
        "",
        "## Summary",
        "",
        *(f"- {s}" for s in summary_sentences(plan, study, res)),
        "",
        "## Parameters",
        "",
    ]
    rows = []
    for p, par in spec.parameters.items():
        default = _default_value(plan, p)
        best = res.best_params.get(p)
        rows.append([f"`{p}`", f"{fmt(par.low)} .. {fmt(par.high)}"
                     + (" (log)" if par.log else "") + (" (int)" if par.type == "int" else ""),
                     default, fmt(best) if best is not None else "-"])
    lines += markdown_table(["parameter", "range", "default", "tuned"], rows)
    lines.append("")
    if res.best_held_out is not None:
        lines += ["## Held-out seeds, per scenario", "",
                  "Mean over the held-out seeds of each metric of the objective:", ""]
        rows = []
        for name in plan.scenarios:
            for m in spec.objective.metrics:
                dv = float(res.defaults_held_out.values[name][m].mean())
                tv = float(res.best_held_out.values[name][m].mean())
                rows.append([name, m, fmt(dv), fmt(tv)])
        lines += markdown_table(["scenario", "metric", "defaults", "tuned"], rows)
        lines.append("")
    done = sorted((t for t in study.trials if t.value is not None),
                  key=lambda t: (t.value, t.number))[:5]
    if done:
        lines += ["## Best trials", ""]
        lines += markdown_table(["trial", "value", *(f"`{p}`" for p in spec.parameters)],
                        [[str(t.number), fmt(t.value),
                          *(fmt(t.params.get(p)) for p in spec.parameters)] for t in done])
        lines.append("")
    lines += ["![optimization history](history.png)", ""]
    return "\n".join(lines)


def _default_value(plan: TunePlan, path: str) -> str:
    """The value the path has in the (first) scenario, or '-' when it is unset there."""
    sc = next(iter(plan.scenarios.values()))
    cur: Any = sc.model_dump(mode="json")
    for part in path.split("."):
        if isinstance(cur, dict) and part in cur:
            cur = cur[part]
        elif isinstance(cur, list) and part.isdigit() and int(part) < len(cur):
            cur = cur[int(part)]
        else:
            return "-"
    if cur is None:
        return "null"
    return fmt(cur) if isinstance(cur, int | float) and not isinstance(cur, bool) else str(cur)


def write_outputs(plan: TunePlan, study: Any, res: FinalResults, out: Path) -> list[Path]:
    out = Path(out)
    files = [write_trials_csv(trial_rows(plan, study), out / "trials.csv")]
    files.append(atomic_write_json(out / "best.json", best_json(plan, study, res)))
    files.append(plot_history(plan, study, res, out / "history.png"))
    files += tuned_scenarios(plan, res, out)
    files.append(atomic_write_text(out / "report.md", render(plan, study, res)))
    return files
