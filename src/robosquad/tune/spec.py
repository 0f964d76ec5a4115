"""Tuning specs: which scenario parameters to tune, within which bounds, against what.

A spec is a YAML file validated like a sweep spec (unknown keys with a "did you
mean", wrong types, out-of-range values), then against the scenarios it names:
every tuned path is applied at both of its bounds to every scenario, which must
stay a valid scenario whose control laws accept it, so a misspelt path or a bound
outside a field's range is reported before anything runs. Every message names the
spec file and the field path. Nothing here runs a simulation.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..api import check_controllers, with_overrides
from ..controllers import ControllerError
from ..examples import example_path
from ..scenario import Scenario, ScenarioError, load_scenario
from ..scenario.loader import read_yaml, validate_document
from ..sweep import METRICS, derive_seed

#: scenario names become file names (DIR/tuned/<name>.yaml) and run ids
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")
PATH = re.compile(r"[A-Za-z0-9_\-]+(\.[A-Za-z0-9_\-]+)*")

#: metrics an objective may use: the sweep layer's numeric ones (lists are not scores)
OBJECTIVE_METRICS = [m for m, kind in METRICS.items() if kind in ("REAL", "INTEGER")]


class TuneError(ScenarioError):
    """Invalid tuning input; ``str(err)`` names the spec file and each bad field's path."""

    def __init__(self, source: str, problems: list[str]):
        self.source = source
        self.problems = problems
        lines = "\n".join(f"  {p}" for p in problems)
        ValueError.__init__(self, f"{source}: invalid tuning spec\n{lines}")


def canonical_metric(name: str) -> str | None:
    """``collisions_total`` and ``collisions.total`` both name ``collisions.total``."""
    for m in OBJECTIVE_METRICS:
        if name in (m, m.replace(".", "_")):
            return m
    return None


# --------------------------------------------------------------------------- the model
class Parameter(BaseModel):
    """One tuned scenario field: ``{low: 5, high: 60}``, optionally ``log: true``, ``type: int``."""

    model_config = ConfigDict(extra="forbid")
    low: float = Field(allow_inf_nan=False, description="smallest value tried")
    high: float = Field(allow_inf_nan=False, description="largest value tried")
    log: bool = Field(False, description="sample on a log scale (low > 0)")
    type: Literal["float", "int"] = "float"

    @model_validator(mode="after")
    def _bounds(self) -> Parameter:
        if not self.low < self.high:
            raise ValueError(f"expected low < high (got low {self.low:g}, high {self.high:g})")
        if self.log and self.low <= 0:
            raise ValueError(f"log: a log scale needs low > 0 (got low {self.low:g})")
        if self.type == "int":
            for side in ("low", "high"):
                v = getattr(self, side)
                if v != int(v):
                    raise ValueError(f"{side}: type int needs whole-number bounds (got {v:g})")
        return self

    def cast(self, v: float) -> float | int:
        return int(round(v)) if self.type == "int" else float(v)


class Objective(BaseModel):
    """Score of a run: ``metric`` plus the sum of ``weight * extra metric``; minimized."""

    model_config = ConfigDict(extra="forbid")
    metric: str = Field("average_formation_error", description="the metric minimized")
    extras: dict[str, float] = Field(
        default_factory=dict,
        description="metric -> weight, added to the score (negative weights reward)",
    )

    @field_validator("metric")
    @classmethod
    def _metric(cls, v: str) -> str:
        m = canonical_metric(v)
        if m is None:
            raise ValueError(
                f"unknown metric {v!r}; expected one of {', '.join(OBJECTIVE_METRICS)}"
            )
        return m

    @field_validator("extras")
    @classmethod
    def _extras(cls, v: dict[str, float]) -> dict[str, float]:
        out: dict[str, float] = {}
        for name, w in v.items():
            m = canonical_metric(name)
            if m is None:
                raise ValueError(
                    f"{name}: unknown metric; expected one of {', '.join(OBJECTIVE_METRICS)}"
                )
            if m in out:
                raise ValueError(f"{name}: {m} given twice")
            out[m] = float(w)
        return out

    @property
    def metrics(self) -> list[str]:
        return list(dict.fromkeys([self.metric, *self.extras]))


class Seeds(BaseModel):
    """Training seeds (the objective) and held-out seeds (the report), as counts or lists."""

    model_config = ConfigDict(extra="forbid")
    train: int | list[int] = Field(4, description="seeds per trial: a count, or the seeds")
    held_out: int | list[int] = Field(
        8, description="seeds of the final check: a count, or the seeds"
    )
    base_seed: int = Field(0, ge=0, description="root of the seed derivation of the counts")

    @field_validator("train", "held_out")
    @classmethod
    def _seeds(cls, v: int | list[int]) -> int | list[int]:
        if isinstance(v, int):
            if not 1 <= v <= 100_000:
                raise ValueError(f"expected a count from 1 to 100000 (got {v})")
            return v
        if not v:
            raise ValueError("expected at least one seed")
        for k, s in enumerate(v):
            if s < 0:
                raise ValueError(f"[{k}]: expected a seed >= 0 (got {s})")
        if len(set(v)) != len(v):
            raise ValueError("seeds repeat; give each seed once")
        return v

    def resolve(self, which: str) -> list[int]:
        """The seeds themselves: a list as given, a count as ``derive_seed(base_seed,
        "<which>/r<k>")`` for k = 0, 1, ... (the sweep layer's derivation)."""
        v = getattr(self, which)
        if isinstance(v, list):
            return list(v)
        tag = which.replace("_", "-")
        return [derive_seed(self.base_seed, f"{tag}/r{k}") for k in range(v)]

    @model_validator(mode="after")
    def _disjoint(self) -> Seeds:
        both = sorted(set(self.resolve("train")) & set(self.resolve("held_out")))
        if both:
            raise ValueError(
                f"held_out: seeds {both} are also training seeds; held-out seeds must be new"
            )
        return self


class SamplerSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    kind: Literal["tpe", "cmaes"] = Field("tpe", description="optuna's TPE or CMA-ES sampler")
    seed: int = Field(0, ge=0, description="root of every trial's sampler seed")
    startup_trials: int = Field(
        10, ge=0, le=100_000, description="trials sampled at random before the model takes over"
    )


class TuneSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str = Field("tune", description="the optuna study's name and the report's title")
    description: str = ""
    scenarios: dict[str, str | dict[str, Any]] | list[str] = Field(
        description="name -> scenario (a file relative to the spec, a shipped example's name, "
        "or a mapping), or a list of files / example names"
    )
    overrides: dict[str, Any] = Field(
        default_factory=dict,
        description="dotted path -> value, set in every scenario before tuning (defaults too)",
    )
    parameters: dict[str, Parameter] = Field(description="dotted scenario path -> bounds")
    objective: Objective = Field(default_factory=Objective)
    seeds: Seeds = Field(default_factory=Seeds)
    sampler: SamplerSpec = Field(default_factory=SamplerSpec)
    trials: int = Field(50, ge=1, le=1_000_000, description="trials to evaluate")
    steps: int | None = Field(
        None, ge=1, le=10_000_000, description="override every scenario's steps"
    )
    batch_size: int = Field(
        128, ge=1, le=100_000, description="at most this many replicas per engine batch"
    )

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not NAME.fullmatch(v):
            raise ValueError(f"{v!r}: a name is letters, digits and _ . + - only")
        return v

    @field_validator("parameters")
    @classmethod
    def _parameters(cls, v: dict[str, Parameter]) -> dict[str, Parameter]:
        if not v:
            raise ValueError("expected at least one parameter to tune")
        for path in v:
            if not PATH.fullmatch(path):
                raise ValueError(
                    f"{path!r}: not a dotted scenario path (e.g. controller.max_force)"
                )
        return v

    @field_validator("overrides")
    @classmethod
    def _overrides(cls, v: dict[str, Any]) -> dict[str, Any]:
        for path in v:
            if not PATH.fullmatch(path):
                raise ValueError(f"{path!r}: not a dotted scenario path")
        return v

    @model_validator(mode="after")
    def _not_both(self) -> TuneSpec:
        both = sorted(set(self.parameters) & set(self.overrides))
        if both:
            raise ValueError(f"overrides: {both} are also tuned parameters; give each once")
        for path in self.parameters:
            for other in self.parameters:
                if other != path and other.startswith(path + "."):
                    raise ValueError(f"parameters: {other} lies inside {path}; tune one of them")
        return self

    def scenario_refs(self) -> dict[str, str | dict[str, Any]]:
        if isinstance(self.scenarios, list):
            return {Path(ref).stem: ref for ref in self.scenarios}
        return dict(self.scenarios)

    def study_key(self) -> dict[str, Any]:
        """What makes two specs the same study: everything but the number of trials, the
        description and the batch size, which change no value (so ``trials: 200`` and
        ``--resume`` continue a finished study)."""
        data = self.model_dump(mode="json")
        for k in ("trials", "description", "batch_size"):
            data.pop(k, None)
        return data


# --------------------------------------------------------------------------- the plan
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


def _resolve_ref(ref: str | Mapping[str, Any], root: Path) -> str | dict[str, Any]:
    if not isinstance(ref, str):
        return dict(ref)
    p = Path(ref)
    if not p.is_absolute():
        p = root / p
    if p.exists():
        return str(p)
    found = example_path(ref)
    return str(found) if found is not None else str(p)


def _apply_error(sc: Scenario, overrides: Mapping[str, Any]) -> str | None:
    try:
        check_controllers(with_overrides(sc, overrides))
    except ScenarioError as exc:
        return "; ".join(exc.problems)
    except ControllerError as exc:
        return str(exc)
    except (KeyError, IndexError, ValueError, TypeError) as exc:
        return f"cannot apply: {exc}"
    return None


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
                err = _apply_error(sc, {path: v})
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
        try:
            base = load_scenario(_resolve_ref(ref, root))
        except ScenarioError as exc:
            lines = [f"{where}: {line}" for line in str(exc).splitlines()]
            raise TuneError(source, lines) from None
        if spec.overrides:
            err = _apply_error(base, spec.overrides)
            if err:
                raise TuneError(source, [f"overrides: {err} (scenario {name!r})"])
            base = with_overrides(base, spec.overrides)
        else:
            err = _apply_error(base, {})
            if err:
                raise TuneError(source, [f"{where}: {err}"])
        scenarios[name] = base
    _check_parameters(spec, scenarios, source)
    return TunePlan(
        spec, source, scenarios, spec.seeds.resolve("train"), spec.seeds.resolve("held_out")
    )


def parse_tune(data: Any, source: str = "<spec>") -> TuneSpec:
    """Validate plain data as a :class:`TuneSpec`; :class:`TuneError` if it is not one."""
    spec = validate_document(TuneSpec, data)
    if isinstance(spec, list):
        raise TuneError(source, spec)
    return spec


def load_tune(
    source: str | os.PathLike[str] | Mapping[str, Any], root: str | None = None
) -> TunePlan:
    """Read, validate and plan a tuning spec (a YAML file or a mapping).

    Relative scenario files resolve against the spec's folder (or ``root``); a name
    that is no file there is looked up among the shipped examples.
    """
    if isinstance(source, Mapping):
        return plan_tune(parse_tune(source), root or ".", "<spec>")
    try:
        data = read_yaml(source)
    except ScenarioError as exc:
        raise TuneError(str(source), exc.problems) from None
    spec = parse_tune(data, str(source))
    return plan_tune(spec, root or Path(source).parent, str(source))


def params_of(spec: TuneSpec, values: Mapping[str, Any]) -> dict[str, Any]:
    """The trial's values in spec order, ints as ints."""
    return {p: spec.parameters[p].cast(values[p]) for p in spec.parameters}


def seeds_text(seeds: Sequence[int]) -> str:
    shown = ", ".join(str(s) for s in seeds[:3])
    return shown + (", ..." if len(seeds) > 3 else "")
