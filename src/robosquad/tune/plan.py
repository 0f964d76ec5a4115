"""Plan a tuning study: load its scenarios (with the spec's overrides) and check every
tuned path at both of its bounds against each of them.

Every tuned path is applied at both of its bounds to every scenario, which must
stay a valid scenario whose control laws accept it, so a misspelt path or a bound
outside a field's range is reported before anything runs. Every message names the
spec file and the field path. Nothing here runs a simulation.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..api import with_overrides
from ..scenario import Scenario
from ..scenario.loader import scenario_document
from ..study import NAME, load_base, override_problem, parse_spec, read_spec
from .spec import Parameter, TuneError, TuneSpec


@dataclass
class TunePlan:
    """A validated spec with its scenarios loaded and its seeds resolved."""

    spec: TuneSpec
    source: str
    scenarios: dict[str, Scenario]  # name -> scenario with the spec's overrides applied
    train_seeds: list[int]
    held_out_seeds: list[int]

    @property
    def parameters(self) -> dict[str, Parameter]:
        return self.spec.parameters


def _laws_of(sc: Scenario) -> set[str]:
    laws = {sc.controller.law}
    for rb in sc.robots:
        law = getattr(rb, "law", None)
        if law:
            laws.add(law)
    return laws


def _check_parameters(
    spec: TuneSpec, scenarios: Mapping[str, Scenario], source: str
) -> None:
    problems: list[str] = []
    for path, par in spec.parameters.items():
        where = f"parameters.{path}"
        parts = path.split(".")
        if parts[:2] == ["controller", "laws"] and len(parts) >= 4:
            law = parts[2]
            idle = [n for n, sc in scenarios.items() if law not in _laws_of(sc)]
            if idle:
                problems.append(
                    f"{where}: no robot of scenario {idle[0]!r} runs law {law!r}, so the "
                    "parameter would change nothing (set controller.law in 'overrides')"
                )
                continue
        for name, sc in scenarios.items():
            bad = None
            for v in (par.cast(par.low), par.cast(par.high)):
                err = override_problem(sc, {path: v}, laws=True)
                if err:
                    bad = f"{where}: {err} (scenario {name!r}, value {v!r})"
                    break
            if bad:
                problems.append(bad)
                break
    if problems:
        raise TuneError(source, problems)


def plan_tune(
    spec: TuneSpec, root: str | os.PathLike[str] = ".", source: str = "<spec>"
) -> TunePlan:
    """Load the scenarios (with the spec's overrides) and check every tuned path at both
    of its bounds against each of them."""
    root = Path(root)
    refs = spec.scenario_refs()
    problems: list[str] = []
    if not refs:
        raise TuneError(source, ["scenarios: expected at least one scenario"])
    for name in refs:
        if not NAME.fullmatch(name):
            problems.append(f"scenarios.{name}: a name is letters, digits and _ . + - only")
    if len(refs) != (len(spec.scenarios)):
        problems.append("scenarios: two files have the same name; give them names (a mapping)")
    if problems:
        raise TuneError(source, problems)
    scenarios: dict[str, Scenario] = {}
    for name, ref in refs.items():
        where = f"scenarios.{name}"
        base = load_base(ref, root, where, source, TuneError)
        err = override_problem(base, spec.overrides, laws=True)
        if err:
            raise TuneError(
                source,
                [f"overrides: {err} (scenario {name!r})" if spec.overrides else f"{where}: {err}"],
            )
        if spec.overrides:
            base = with_overrides(base, spec.overrides)
        scenarios[name] = base
    _check_parameters(spec, scenarios, source)
    return TunePlan(
        spec, source, scenarios, spec.seeds.resolve("train"), spec.seeds.resolve("held_out")
    )


def load_tune(
    source: str | os.PathLike[str] | Mapping[str, Any], root: str | None = None
) -> TunePlan:
    """Read, validate and plan a tuning spec (a YAML file or a mapping).

    Relative scenario files resolve against the spec's folder (or ``root``); a name
    that is no file there is looked up among the shipped examples.
    """
    spec, label, folder = read_spec(TuneSpec, source, TuneError)
    return plan_tune(spec, root or folder, label)


# --------------------------------------------------------------------------- budgets
def runs_per_trial(plan: TunePlan) -> int:
    """The simulations one trial costs: every scenario at every training seed."""
    return len(plan.scenarios) * len(plan.train_seeds)


def trials_for_budget(plan: TunePlan, budget: int) -> int:
    """How many trials a budget of ``budget`` simulations buys: whole trials only,
    ``budget // runs_per_trial``; a :class:`TuneError` when it buys none. (The final
    scoring on the held-out seeds comes on top.)"""
    per = runs_per_trial(plan)
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < per:
        raise TuneError(plan.source, [
            f"budget: {budget!r} runs buy no trial; one trial is {per} runs "
            f"({len(plan.scenarios)} scenario(s) x {len(plan.train_seeds)} training seeds)"])
    return budget // per


def plan_parameters(
    scenarios: Mapping[str, Scenario | Mapping[str, Any] | str],
    parameters: Mapping[str, Mapping[str, Any]],
    *,
    budget: int | None = None,
    source: str = "<tuning>",
    **spec: Any,
) -> TunePlan:
    """A tuning plan built in code, as :func:`load_tune` builds one from a spec file:
    ``scenarios`` (name -> a scenario, a mapping, a file or a shipped example's name),
    ``parameters`` (dotted path -> ``{low, high[, log, type]}``) and any other field of
    a spec (``objective``, ``seeds``, ``sampler``, ``overrides``, ``steps``, ``name``,
    ``trials``) by keyword. With ``budget``, the number of trials is what that many
    simulations buy (:func:`trials_for_budget`), so that several studies (a law each,
    say) get the same budget whatever their scenarios and seeds.

    Every value is checked as in a spec file; a problem is a :class:`TuneError` naming
    ``source`` and the field."""
    refs = {name: scenario_document(sc) if isinstance(sc, Scenario) else sc
            for name, sc in scenarios.items()}
    data = {**spec, "scenarios": refs, "parameters": dict(parameters)}
    plan = plan_tune(parse_spec(TuneSpec, data, source, TuneError), ".", source)
    if budget is not None:
        if "trials" in spec:
            raise TuneError(source, ["budget: give trials or a budget, not both"])
        plan.spec.trials = trials_for_budget(plan, budget)
    return plan
