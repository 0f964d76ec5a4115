"""Comparison specs: which controllers race on which scenarios, under which noise.

A spec is a YAML file validated like a sweep spec (unknown keys with a "did you
mean", wrong types, out-of-range values), and then against the scenarios it names:
each controller's law must be registered (:func:`robosquad.controllers.available`),
its parameter block and overrides must fit every scenario. Every message names the
spec file and the field path. Nothing here runs a simulation.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..api import NOISE_FIELDS
from ..scenario.paths import THESIS_PATHS
from ..scenario.templates import THESIS_GROUPS
from ..study import NAME, NUMERIC_METRICS, SpecError, known_metrics, read_spec
from ..study import parse_spec as _parse

#: paths a controller entry may not override: the comparison sets them itself
RESERVED = ("controller.law", "communication.enabled", *NOISE_FIELDS)

DEFAULT_NOISE_FIELDS = ["sensing.robot.distance_variance", "sensing.robot.angle_variance"]


class CompareError(SpecError):
    """Invalid comparison input; ``str(err)`` names the spec file and each bad field."""

    what = "comparison spec"


class ControllerEntry(BaseModel):
    """One contestant: a registered law, its parameter block and scenario overrides."""

    model_config = ConfigDict(extra="forbid")
    law: str = Field(description="a registered control law (robosquad.controllers.available())")
    params: dict[str, Any] = Field(
        default_factory=dict, description="the law's parameter block (controller.laws.<law>)"
    )
    overrides: dict[str, Any] = Field(
        default_factory=dict, description="dotted scenario path -> value, for this entry only"
    )
    description: str = ""

    @field_validator("overrides")
    @classmethod
    def _not_reserved(cls, v: dict[str, Any]) -> dict[str, Any]:
        for key in v:
            if key in RESERVED or key.startswith("controller.laws"):
                raise ValueError(
                    f"{key}: set by the comparison itself (law, params, noise, communication); "
                    "use this entry's 'law'/'params' or the spec's 'noise'/'communication'"
                )
            if not key or any(part == "" for part in key.split(".")):
                raise ValueError(f"{key!r}: not a dotted scenario path")
        return v

    def point(self) -> dict[str, Any]:
        """This entry's scenario overrides as dotted paths (law and params included)."""
        p = dict(self.overrides)
        p["controller.law"] = self.law
        if self.params:
            p[f"controller.laws.{self.law}"] = dict(self.params)
        return p


class ThesisScenarios(BaseModel):
    """The thesis' groups on its paths (chapter 5): every group on every path."""

    model_config = ConfigDict(extra="forbid")
    groups: list[str] = Field(default_factory=lambda: list(THESIS_GROUPS))
    paths: list[str | int] = Field(default_factory=lambda: list(THESIS_PATHS))
    follow: str = Field("nearest", description="follow-graph template of every group")

    @field_validator("groups")
    @classmethod
    def _groups(cls, v: list[str]) -> list[str]:
        out = []
        for k, g in enumerate(v):
            if str(g).upper() not in THESIS_GROUPS:
                raise ValueError(f"[{k}]: expected one of {', '.join(THESIS_GROUPS)}, got {g!r}")
            out.append(str(g).upper())
        if not out:
            raise ValueError("expected at least one group")
        return list(dict.fromkeys(out))

    @field_validator("paths")
    @classmethod
    def _paths(cls, v: list[str | int]) -> list[str | int]:
        out: list[str | int] = []
        for k, p in enumerate(v):
            # YAML reads the paths "1" and "8" as numbers unless they are quoted
            name = str(p).upper()
            if name not in THESIS_PATHS:
                raise ValueError(f"[{k}]: expected one of {', '.join(THESIS_PATHS)}, got {p!r}")
            out.append(name)
        if not out:
            raise ValueError("expected at least one path")
        return list(dict.fromkeys(out))


class ScenarioSet(BaseModel):
    model_config = ConfigDict(extra="forbid")
    files: dict[str, str | dict[str, Any]] = Field(
        default_factory=dict, description="name -> scenario file (relative to the spec) or mapping"
    )
    thesis: ThesisScenarios | None = None

    @model_validator(mode="after")
    def _some(self) -> ScenarioSet:
        if not self.files and self.thesis is None:
            raise ValueError("give 'files' (name -> scenario) and/or 'thesis' (groups x paths)")
        return self


class NoiseSpec(BaseModel):
    """Noise levels: at level x every listed noise field is set to x (scenario units)."""

    model_config = ConfigDict(extra="forbid")
    fields: list[str] = Field(default_factory=lambda: list(DEFAULT_NOISE_FIELDS))
    levels: list[float] = Field(default_factory=lambda: [0.0])

    @field_validator("fields")
    @classmethod
    def _fields(cls, v: list[str]) -> list[str]:
        for k, f in enumerate(v):
            if f not in NOISE_FIELDS:
                raise ValueError(f"[{k}]: unknown noise field {f!r}; expected some of "
                                 f"{', '.join(NOISE_FIELDS)}")
        if not v:
            raise ValueError("expected at least one noise field")
        return list(dict.fromkeys(v))

    @field_validator("levels")
    @classmethod
    def _levels(cls, v: list[float]) -> list[float]:
        if not v:
            raise ValueError("expected at least one level")
        for k, x in enumerate(v):
            if x < 0:
                raise ValueError(f"[{k}]: expected a level >= 0, got {x}")
        if len(set(v)) != len(v):
            raise ValueError("levels repeat; give each level once")
        return [float(f"{x:.12g}") for x in v]


class CompareSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str = "comparison"
    description: str = ""
    controllers: dict[str, ControllerEntry] = Field(description="name -> contestant")
    reference: str | None = Field(
        None, description="the controller the others are compared with (default: the first)"
    )
    scenarios: ScenarioSet
    noise: NoiseSpec = Field(default_factory=NoiseSpec)
    communication: list[bool | Literal["on", "off"]] = Field(
        default_factory=lambda: [True], description="communication.enabled values: on, off"
    )
    replicates: int = Field(3, ge=1, le=100_000, description="seeds, shared by every controller")
    base_seed: int = Field(0, ge=0)
    steps: int | None = Field(
        None, ge=1, le=10_000_000, description="override every scenario's steps"
    )
    metrics: list[str] = Field(
        default_factory=lambda: list(NUMERIC_METRICS),
        description="sweep metrics to keep (default: every one that is a number)",
    )
    interval: Literal["t", "bootstrap"] = "t"
    confidence: float = Field(0.95, gt=0.0, lt=1.0)
    bootstrap_samples: int = Field(2000, ge=100, le=1_000_000)
    batch_size: int = Field(128, ge=1, le=100_000)

    @field_validator("controllers")
    @classmethod
    def _names(cls, v: dict[str, ControllerEntry]) -> dict[str, ControllerEntry]:
        if not v:
            raise ValueError("expected at least one controller")
        for name in v:
            if not NAME.fullmatch(name):
                raise ValueError(f"{name!r}: a name is letters, digits and _ . + - only")
        return v

    @field_validator("communication")
    @classmethod
    def _comm(cls, v: list[bool | str]) -> list[bool | str]:
        out = [x if isinstance(x, bool) else x == "on" for x in v]
        if not out:
            raise ValueError("expected at least one of on, off")
        if len(set(out)) != len(out):
            raise ValueError("values repeat; give on and/or off once each")
        return list(out)

    @field_validator("metrics")
    @classmethod
    def _metrics(cls, v: list[str]) -> list[str]:
        return known_metrics(v)

    @model_validator(mode="after")
    def _reference(self) -> CompareSpec:
        if self.reference is not None and self.reference not in self.controllers:
            raise ValueError(
                f"reference: {self.reference!r} is not a controller of this spec "
                f"(expected one of {', '.join(self.controllers)})"
            )
        seen: dict[str, str] = {}
        for name, entry in self.controllers.items():
            key = repr(sorted(entry.point().items(), key=lambda kv: kv[0]))
            if key in seen:
                raise ValueError(
                    f"controllers.{name}: the same law, params and overrides as "
                    f"{seen[key]!r}; two entries must differ"
                )
            seen[key] = name
        return self

    @property
    def reference_name(self) -> str:
        return self.reference or next(iter(self.controllers))

    @property
    def comm_values(self) -> list[bool]:
        return [bool(x) for x in self.communication]


def parse_compare(data: Any, source: str = "<spec>") -> CompareSpec:
    """Validate plain data as a :class:`CompareSpec`; :class:`CompareError` if it is not one."""
    return _parse(CompareSpec, data, source, CompareError)


def read_compare(
    source: str | os.PathLike[str] | Mapping[str, Any],
) -> tuple[CompareSpec, str, Path]:
    """(spec, source label, folder that relative scenario files resolve against)."""
    return read_spec(CompareSpec, source, CompareError)
