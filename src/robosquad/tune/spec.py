"""Tuning specs: which scenario parameters to tune, within which bounds, against what.

A spec is a YAML file validated like every study spec (unknown keys with a "did you
mean", wrong types, out-of-range values); :mod:`.plan` then checks it against the
scenarios it names. Every message names the spec file and the field path.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..study import NAME, NUMERIC_METRICS, PATH, SpecError, canonical_metric, derive_seed
from ..study import parse_spec as _parse

#: metrics an objective may use: the study kit's numeric ones (lists are not scores)
OBJECTIVE_METRICS = NUMERIC_METRICS


class TuneError(SpecError):
    """Invalid tuning input; ``str(err)`` names the spec file and each bad field's path."""

    what = "tuning spec"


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
        m = canonical_metric(v, OBJECTIVE_METRICS)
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
            m = canonical_metric(name, OBJECTIVE_METRICS)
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


def parse_tune(data: Any, source: str = "<spec>") -> TuneSpec:
    """Validate plain data as a :class:`TuneSpec`; :class:`TuneError` if it is not one."""
    return _parse(TuneSpec, data, source, TuneError)


def params_of(spec: TuneSpec, values: Mapping[str, Any]) -> dict[str, Any]:
    """The trial's values in spec order, ints as ints."""
    return {p: spec.parameters[p].cast(values[p]) for p in spec.parameters}


def seeds_text(seeds: Sequence[int]) -> str:
    shown = ", ".join(str(s) for s in seeds[:3])
    return shown + (", ..." if len(seeds) > 3 else "")
