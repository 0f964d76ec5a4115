"""Sweep specifications: a YAML file, validated, expanded into individual runs.

A spec names one or more *base* scenarios, a grid (and/or an explicit list) of
overrides on dotted scenario paths, a number of replicates and the metrics to
keep. :func:`expand` turns it into :class:`Run` records, each with a stable,
content-derived ``run_id`` and a seed derived from ``base_seed`` and that id
(see :func:`derive_seed`). Nothing here runs a simulation.
"""

from __future__ import annotations

import itertools
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictInt,
    field_validator,
    model_validator,
)

from ..api import NOISE_FIELDS
from ..scenario import Scenario
from ..study import (
    DEFAULT_METRICS,
    Run,
    SpecError,
    derive_seed,
    known_metrics,
    load_base,
    make_run_id,
    override_problem,
    params_token,
    read_spec,
)
from ..study import parse_spec as _parse


class SweepError(SpecError):
    """Invalid sweep input; ``str(err)`` names the spec file and each bad field's path."""

    what = "sweep spec"


# --------------------------------------------------------------------------- the model
class Linspace(BaseModel):
    """``{start: 0, stop: 0.1, num: 11}``: evenly spaced values, both ends included."""

    model_config = ConfigDict(extra="forbid")
    start: float = Field(allow_inf_nan=False)
    stop: float = Field(allow_inf_nan=False)
    num: StrictInt = Field(ge=1, le=100_000)

    def values(self) -> list[float]:
        if self.num == 1:
            return [self.start]
        step = (self.stop - self.start) / (self.num - 1)
        return [_tidy(self.start + k * step) for k in range(self.num)]


def _tidy(v: float) -> float:
    """Round away float noise (0.30000000000000004 -> 0.3) so ids stay readable."""
    return float(f"{v:.12g}")


class SweepSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str = "sweep"
    description: str = ""
    base: str | dict[str, Any] | None = Field(
        None, description="one base scenario: a file (relative to the spec) or a mapping"
    )
    bases: dict[str, str | dict[str, Any]] | None = Field(
        None, description="several base scenarios by name"
    )
    grid: dict[str, list[Any] | Linspace] = Field(
        default_factory=dict, description="dotted path -> values; the cartesian product"
    )
    runs: list[dict[str, Any]] = Field(
        default_factory=list,
        description="explicit parameter points (dotted path -> value), each crossed with the grid",
    )
    replicates: StrictInt = Field(1, ge=1, le=1_000_000, description="seeds per parameter point")
    base_seed: StrictInt = Field(
        0, ge=0, le=2**63 - 1, description="root of the per-run seed derivation"
    )
    seed_scheme: Literal["per-run", "common"] = Field(
        "per-run",
        description="per-run: seed from the whole run id; common: from the replicate "
        "index only (common random numbers across parameter points and bases)",
    )
    steps: StrictInt | None = Field(
        None, ge=1, le=10_000_000, description="override the scenarios' steps"
    )
    metrics: list[str] = Field(default_factory=lambda: list(DEFAULT_METRICS))
    batch_size: int = Field(
        128, ge=1, le=100_000, description="at most this many replicas per engine batch"
    )

    @field_validator("metrics")
    @classmethod
    def _known_metrics(cls, v: list[str]) -> list[str]:
        return known_metrics(v)

    @field_validator("grid")
    @classmethod
    def _grid_values(cls, v: dict[str, Any]) -> dict[str, Any]:
        for key, values in v.items():
            vals = values.values() if isinstance(values, Linspace) else values
            if len(vals) == 0:
                raise ValueError(f"grid.{key}: expected at least one value")
        return v

    @model_validator(mode="after")
    def _one_kind_of_base(self) -> SweepSpec:
        if (self.base is None) == (self.bases is None):
            raise ValueError(
                "give exactly one of 'base' (one scenario) or 'bases' (name -> scenario)"
            )
        if self.bases is not None and not self.bases:
            raise ValueError("bases: expected at least one scenario")
        for k, point in enumerate(self.runs):
            overlap = sorted(set(point) & set(self.grid))
            if overlap:
                raise ValueError(f"runs[{k}]: {overlap} also in grid; give each path in one place")
        return self

    def grid_values(self) -> dict[str, list[Any]]:
        return {
            k: (v.values() if isinstance(v, Linspace) else [_norm(x) for x in v])
            for k, v in self.grid.items()
        }


def _norm(x: Any) -> Any:
    return _tidy(x) if isinstance(x, float) else x


# --------------------------------------------------------------------------- runs
@dataclass
class ExpandedSweep:
    spec: SweepSpec
    source: str
    scenarios: dict[str, Scenario]  # base name -> validated base scenario
    runs: list[Run]

    @property
    def metrics(self) -> list[str]:
        return self.spec.metrics


def _points(spec: SweepSpec) -> list[dict[str, Any]]:
    grid = spec.grid_values()
    keys = list(grid)
    combos = [dict(zip(keys, vals, strict=True)) for vals in itertools.product(*grid.values())]
    explicit = [{k: _norm(v) for k, v in p.items()} for p in spec.runs] or [{}]
    return [{**e, **g} for e in explicit for g in combos]


def _check_overrides(
    scenarios: Mapping[str, Scenario],
    spec: SweepSpec,
    points: Sequence[dict[str, Any]],
    source: str,
) -> None:
    """Each path/value alone, then each whole point, against every base scenario."""
    problems: list[str] = []
    single: dict[str, list[tuple[str, Any]]] = {}
    for key, vals in spec.grid_values().items():
        single[key] = [(f"grid.{key}", v) for v in vals]
    for k, p in enumerate(spec.runs):
        for key, v in p.items():
            single.setdefault(key, []).append((f"runs[{k}].{key}", v))
    for key, entries in single.items():
        if not key or any(part == "" for part in key.split(".")):
            problems.append(f"{entries[0][0]}: not a dotted scenario path")
            continue
        for name, sc in scenarios.items():
            seen: set[str] = set()
            for where, v in entries:
                tag = json.dumps(v, sort_keys=True, default=str)
                if tag in seen:
                    continue
                seen.add(tag)
                err = override_problem(sc, {key: v})
                if err:
                    problems.append(f"{where}: {err} (base {name!r}, value {v!r})")
                    break
    if problems:
        raise SweepError(source, problems)
    if all(k in NOISE_FIELDS for p in points for k in p):
        return  # independent scalar noise levels: checking each value alone is enough
    for p in points:
        for name, sc in scenarios.items():
            err = override_problem(sc, p)
            if err:
                raise SweepError(source, [f"point {params_token(p)}: {err} (base {name!r})"])


#: the most runs a sweep may plan unless ``max_runs`` (``--max-runs``) raises it
MAX_RUNS = 100_000


def count_runs(spec: SweepSpec) -> int:
    """How many runs ``spec`` asks for, counted without building any of them."""
    bases = len(spec.bases) if spec.bases is not None else 1
    n = bases * max(1, len(spec.runs)) * spec.replicates
    for vals in spec.grid.values():
        n *= vals.num if isinstance(vals, Linspace) else len(vals)
    return n


def check_run_count(spec: SweepSpec, max_runs: int | None, source: str) -> None:
    """Refuse a spec whose grid x points x bases x replicates exceed ``max_runs``."""
    limit = MAX_RUNS if max_runs is None else max_runs
    n = count_runs(spec)
    if n > limit:
        sizes = [f"{len(spec.bases) if spec.bases is not None else 1} base(s)"]
        if spec.runs:
            sizes.append(f"{len(spec.runs)} explicit points")
        sizes += [
            f"grid.{k} {v.num if isinstance(v, Linspace) else len(v)}" for k, v in spec.grid.items()
        ]
        sizes.append(f"replicates {spec.replicates}")
        raise SweepError(
            source,
            [
                f"the spec asks for {n} runs ({' x '.join(sizes)}), more than the limit of "
                f"{limit}; shrink the grid or raise the limit with --max-runs"
            ],
        )


def expand(
    spec: SweepSpec,
    *,
    root: str | os.PathLike[str] = ".",
    source: str = "<spec>",
    max_runs: int | None = None,
) -> ExpandedSweep:
    """Validate the base scenarios and every override, and list the runs in spec order
    (bases, then explicit points x grid points in row-major order, then replicates).

    The runs are counted first and refused above ``max_runs`` (default
    :data:`MAX_RUNS`), before any base is loaded or any run built.
    """
    check_run_count(spec, max_runs, source)
    root = Path(root)
    if spec.bases is not None:
        scenarios = {
            name: load_base(ref, root, f"bases.{name}", source, SweepError)
            for name, ref in spec.bases.items()
        }
    else:
        assert spec.base is not None
        ref = spec.base
        name = Path(ref).stem if isinstance(ref, str) else str(ref.get("name", "base"))
        scenarios = {name: load_base(ref, root, "base", source, SweepError)}
    points = _points(spec)
    _check_overrides(scenarios, spec, points, source)
    runs: list[Run] = []
    for name in scenarios:
        for p in points:
            for r in range(spec.replicates):
                rid = make_run_id(name, p, r)
                key = rid if spec.seed_scheme == "per-run" else f"r{r}"
                runs.append(Run(rid, name, dict(p), r, derive_seed(spec.base_seed, key)))
    ids = [r.run_id for r in runs]
    if len(set(ids)) != len(ids):  # pragma: no cover - points are distinct by construction
        raise SweepError(source, ["two parameter points give the same run id"])
    return ExpandedSweep(spec, source, scenarios, runs)


def parse_spec(data: Any, source: str = "<spec>") -> SweepSpec:
    """Validate plain data as a :class:`SweepSpec`; :class:`SweepError` if it is not one."""
    return _parse(SweepSpec, data, source, SweepError)


def load_sweep(
    source: str | os.PathLike[str] | Mapping[str, Any],
    root: str | None = None,
    *,
    max_runs: int | None = None,
) -> ExpandedSweep:
    """Read, validate and expand a sweep spec (a YAML file or a mapping).

    Relative scenario paths resolve against the spec file's folder (or ``root``); a
    name that is no file there is looked up among the shipped examples. Raises
    :class:`SweepError` naming the file and the field path of each problem, or the
    run count when it exceeds ``max_runs`` (default :data:`MAX_RUNS`).
    """
    spec, label, folder = read_spec(SweepSpec, source, SweepError)
    return expand(spec, root=root or folder, source=label, max_runs=max_runs)
