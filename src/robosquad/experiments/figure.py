"""What a reproduced figure is, and the plan most figures share.

A :class:`Figure` bundles everything one thesis figure needs, so the driver
(:mod:`.reproduce`) and the report (:mod:`.report`) treat every figure alike:

* ``plan``: the runs it needs, as sweep run specs (one expanded sweep per group);
* ``analyse``: its runs' results -> the numbers of ``summary.json``;
* ``plot``: those numbers (and, for trajectory figures, the runs) -> ``FIGURE.png``;
* ``claims``: the thesis' claims it tests, each numbers -> :class:`Verdict`.

The registry of figures is :data:`robosquad.experiments.figures.REGISTRY`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from ..api import NOISE_FIELDS
from ..sweep import ExpandedSweep, expand, parse_spec
from . import thesis

D = "sensing.robot.distance_variance"
A = "sensing.robot.angle_variance"
#: what every reproduction run measures (one list, so runs shared by figures match)
METRICS = [
    "average_formation_error",
    "max_formation_error",
    "roughness",
    "collisions.robot_robot",
    "collisions.robot_obstacle",
    "collisions.total",
    "formation_lost",
    "slot_lag",
]


@functools.cache
def _setups_text() -> str:
    return resources.files("robosquad.experiments").joinpath("data/figures.yaml").read_text()


def load_setups() -> dict[str, Any]:
    """``data/figures.yaml``, freshly parsed (callers may change their copy)."""
    return yaml.safe_load(_setups_text())


# --------------------------------------------------------------------------- plans and runs
@dataclass
class FigurePlan:
    """The runs of one figure: per group its scenario and its expanded sweep."""

    name: str
    setup: dict[str, Any]
    quick: bool
    scenarios: dict[str, dict[str, Any]] = field(default_factory=dict)
    sweeps: dict[str, ExpandedSweep] = field(default_factory=dict)
    levels: dict[str, tuple[list[float], list[float]]] = field(default_factory=dict)

    @property
    def runs(self) -> int:
        return sum(len(s.runs) for s in self.sweeps.values())


class Traj:
    """The parts of a run a figure needs: trajectory, formation slots, dt, metrics."""

    def __init__(self, row: dict[str, Any], dt: float):
        self.trajectory = row["trajectory"]
        self.formation = row["formation"]
        self.dt = dt
        self.metrics = {"average_formation_error": row["average_formation_error"]}


@dataclass
class FigureRuns:
    """A figure's plan with the result rows of its runs, per group in plan order."""

    plan: FigurePlan
    rows: dict[str, list[dict[str, Any]]]

    @property
    def setup(self) -> dict[str, Any]:
        return self.plan.setup

    def group(self, group: str) -> list[dict[str, Any]]:
        return self.rows.get(group, [])

    def lone(self, group: str, replicate: int = 0) -> Traj:
        """One run of ``group`` with its trajectory (trajectory figures only)."""
        rr = [r for r in self.group(group) if r["replicate"] == replicate]
        return Traj(rr[0], self.plan.scenarios[group]["simulation"]["dt"])


# --------------------------------------------------------------------------- claims
class Verdict(NamedTuple):
    verdict: str  # "holds", "partly holds", "does not hold" or "not checked"
    measured: str
    rule: str
    reading: str


Summaries = Mapping[str, Mapping[str, Any]]  # figure id -> its summary.json


@dataclass(frozen=True)
class Claim:
    """A claim of THESIS-NOTES section 4 and the fixed rule that grades it."""

    id: str  # "fig<thesis figure>-<topic>"; the report lists claims by thesis figure
    thesis: str
    check: Callable[[Summaries], Verdict]
    needs: tuple[str, ...] = ()  # figures besides its own whose numbers it reads

    @property
    def thesis_figure(self) -> int:
        return int(self.id.split("-", 1)[0].removeprefix("fig"))


def grade(flags) -> str:
    """The one grading rule: every test passes -> holds, some -> partly holds, none ->
    does not hold (a test per group, per case or per part of a claim)."""
    flags = list(flags)
    return "holds" if all(flags) else ("partly holds" if any(flags) else "does not hold")


def fmt(x: Any, nd: int = 3) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float):
        return f"{x:.{nd}f}"
    return str(x)


def pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def change(x: float) -> str:
    """A relative reduction as words: "12.0% lower", or "9.9% higher" when negative."""
    return f"{pct(abs(x))} {'lower' if x >= 0 else 'higher'}"


def join_and(items) -> str:
    """"A", "A and B", "A, B and C"."""
    items = [str(x) for x in items]
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


def groups_of(s: Summaries, fig: str) -> list[str]:
    """The groups a figure ran, in setup order (from its summary's ``_meta``)."""
    return list(s[fig]["_meta"]["setup"]["groups"])


def max_variance(s: Summaries, fig: str, group: str) -> tuple[float, float]:
    """The largest (distance, angle) variances of a figure's grid, from what it ran."""
    entry = s[fig][group]
    return float(max(entry["distance_variances"])), float(max(entry["angle_variances"]))


def factor_span(values) -> str:
    """Factors as the report writes them: "10x", or "10-100x" when they differ."""
    values = list(values)
    lo, hi = min(values), max(values)
    return f"{lo:.3g}x" if f"{lo:.3g}" == f"{hi:.3g}" else f"{lo:.3g}-{hi:.3g}x"


def noise_factor(s: Summaries, low: str, high: str, groups) -> str:
    """How many times ``high``'s largest sensing variances are ``low``'s, over ``groups``
    (both axes scale alike in every setup, so the distance axis speaks for both)."""
    return factor_span(max_variance(s, high, g)[0] / max_variance(s, low, g)[0] for g in groups)


# --------------------------------------------------------------------------- the figure
@dataclass(frozen=True)
class Figure:
    id: str
    plan: Callable[[dict[str, Any], bool], FigurePlan]  # (figures.yaml, quick) -> runs
    analyse: Callable[[FigureRuns], dict[str, Any]]
    plot: Callable[[FigureRuns, dict[str, Any], Path], None]
    claims: tuple[Claim, ...] = ()
    trajectories: bool = False  # its runs also return trajectories (for analyse or plot)

    @property
    def title(self) -> str:
        return load_setups()[self.id]["title"]


# --------------------------------------------------------------------------- the shared plan
def levels(max_value: float, n: int) -> list[float]:
    """``n`` equally spaced variances from 0 to ``max_value`` (one grid axis)."""
    if n == 1:
        return [0.0]
    return [float(f"{max_value * k / (n - 1):.12g}") for k in range(n)]


def path_spec(spec: Any, speed: float = thesis.LEADER_SPEED) -> Any:
    """A setup's path: a thesis path name or ``{builder: ..., args}``."""
    if isinstance(spec, dict):
        spec = dict(spec)
        builder = spec.pop("builder")
        return thesis.path_of(builder, speed, **spec)
    return thesis.path_of(str(spec), speed)


def sweep_of(name: str, scenario: dict[str, Any], replicates: int, base_seed: int,
             **points: Any) -> ExpandedSweep:
    """One group's runs as a sweep with common random numbers (the same seed for
    replicate r in every cell, group and figure)."""
    spec: dict[str, Any] = {
        "name": name,
        "bases": {name.split("/", 1)[1]: scenario},
        "replicates": replicates,
        "base_seed": base_seed,
        "seed_scheme": "common",
        "metrics": METRICS,
        **points,
    }
    return expand(parse_spec(spec, name), source=name)


def plan_groups(name: str, setups: dict[str, Any], quick: bool) -> FigurePlan:
    """The plan of a figure with ``groups``: per group a scenario and either a variance
    grid (``max_variance``) or one noise point (the figure's ``noise``)."""
    setup = setups[name]
    size = setups["quick" if quick else "full"]
    params = thesis.params_of(setups)
    plan = FigurePlan(name, setup, quick)
    overrides = dict(setup.get("overrides") or {})
    # noise overrides vary per run in the engine; everything else shapes the scenario
    noise_over = {k: v for k, v in overrides.items() if k in NOISE_FIELDS}
    structural = {k: v for k, v in overrides.items() if k not in NOISE_FIELDS}
    for group, g in setup["groups"].items():
        sc = thesis.build_scenario(
            f"{name}_{group}",
            g["formation"],
            path_spec(g["path"], params.leader_speed),
            g["graph"],
            overrides=structural,
            obstacles=setup.get("obstacles"),
            params=params,
        )
        plan.scenarios[group] = sc
        points: dict[str, Any] = {}
        if "max_variance" in g:
            dl = levels(g["max_variance"][0], size["levels"])
            al = levels(g["max_variance"][1], size["levels"])
            plan.levels[group] = (dl, al)
            points["grid"] = {D: dl, A: al}
            if noise_over:
                points["runs"] = [noise_over]
        else:
            points["runs"] = [{**(setup.get("noise") or {}), **noise_over}]
        plan.sweeps[group] = sweep_of(
            f"{name}/{group}", sc, size["seeds"], setups["base_seed"], **points
        )
    return plan
