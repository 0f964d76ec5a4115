"""Expand a comparison into sweeps over the sweep layer: one store, common seeds.

Every (controller, noise level, communication) triple becomes an explicit sweep
point; the scenarios are the sweep's bases; ``seed_scheme: common`` gives
replicate r the same seed in every run (common random numbers, so a difference
between two controllers is not blurred by different noise draws). A law that
refuses a scenario or a communication setting (it needs the radio, or a rigid
graph the formation does not have) is left out of those cells, and the report
says so, instead of failing the whole comparison; scenarios that run different
sets of points get separate sweeps into the same store.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..api import check_controllers, with_overrides
from ..controllers import ControllerError, get
from ..scenario import Scenario, ScenarioError
from ..scenario.expand import thesis_scenario
from ..study import NAME, load_base, scenario_ref
from ..sweep import ExpandedSweep, SweepError, load_sweep
from .spec import CompareError, CompareSpec, read_compare


@dataclass(frozen=True)
class Cell:
    """What a run measures, apart from its seed."""

    controller: str
    scenario: str
    noise: float  # the level every noise field of the spec is set to
    communication: bool


@dataclass(frozen=True)
class Skipped:
    controller: str
    scenario: str
    communication: bool
    reason: str


@dataclass
class ComparePlan:
    spec: CompareSpec
    source: str
    sweeps: list[ExpandedSweep]  # usually one; more when laws refuse only some scenarios
    cells: dict[str, Cell]  # run id -> cell
    replicate: dict[str, int]  # run id -> replicate
    seeds: list[int]  # seed of replicate r (the same in every cell)
    scenario_names: list[str]
    skipped: list[Skipped] = field(default_factory=list)

    @property
    def runs(self) -> int:
        return len(self.cells)


def scenario_refs(spec: CompareSpec, root: Path, source: str) -> dict[str, Any]:
    """name -> scenario mapping (thesis groups x paths) or absolute file path (a file
    relative to the spec, or a shipped example's)."""
    refs: dict[str, Any] = {}
    for name, ref in spec.scenarios.files.items():
        found = scenario_ref(ref, root)
        refs[name] = str(Path(found).resolve()) if isinstance(found, str) else found
    th = spec.scenarios.thesis
    if th is not None:
        for g in th.groups:
            for p in th.paths:
                name = f"group{g}_{p}"
                if name in refs:
                    raise CompareError(source, [f"scenarios.files.{name}: the name of a thesis "
                                                "scenario; choose another"])
                refs[name] = thesis_scenario(g, str(p), follow=th.follow, name=name)
    for name in refs:
        if not NAME.fullmatch(name):
            raise CompareError(source, [f"scenarios.files.{name}: a name is letters, digits "
                                        "and _ . + - only"])
    return refs


def _refusal(sc: Scenario, point: Mapping[str, Any]) -> str | None:
    try:
        check_controllers(with_overrides(sc, point))
    except ControllerError as exc:
        return str(exc)
    return None


def _entry_field(name: str, law: str, message: str) -> str:
    """A law's message about scenario fields, re-addressed to the spec's entry."""
    for path, mine in ((f"controller.laws.{law}", "params"), ("controller.law", "law")):
        if message.startswith(path):
            return f"controllers.{name}.{mine}{message[len(path):]}"
    return f"controllers.{name}: {message}"


def plan_compare(spec: CompareSpec, root: Path | str = ".", source: str = "<spec>") -> ComparePlan:
    """Check the controllers against every scenario and expand the comparison into sweeps."""
    root = Path(root)
    problems: list[str] = []
    for name, entry in spec.controllers.items():
        try:
            get(entry.law, f"controllers.{name}.law")
        except ControllerError as exc:
            problems.append(str(exc))
    if problems:
        raise CompareError(source, problems)
    refs = scenario_refs(spec, root, source)
    scenarios = {
        n: load_base(r, root, f"scenarios.files.{n}" if n in spec.scenarios.files
                     else f"scenarios.thesis ({n})", source, CompareError)
        for n, r in refs.items()
    }
    # which (controller, communication) pairs each scenario can run
    comms = spec.comm_values
    skipped: list[Skipped] = []
    runnable: dict[str, list[tuple[str, bool]]] = {}
    for sname, sc in scenarios.items():
        ok = []
        for cname, entry in spec.controllers.items():
            for on in comms:
                point = {**entry.point(), "communication.enabled": on}
                try:
                    why = _refusal(sc, point)
                except ScenarioError as exc:
                    problems += [f"controllers.{cname}.overrides: {p} (scenario {sname!r})"
                                 for p in exc.problems]
                    break
                except (KeyError, IndexError, ValueError, TypeError) as exc:
                    problems.append(f"controllers.{cname}: cannot apply to scenario {sname!r}: "
                                    f"{exc}")
                    break
                if why is None:
                    ok.append((cname, on))
                else:
                    skipped.append(Skipped(cname, sname, on, why))
        runnable[sname] = ok
    # a law may refuse some scenarios (a rigid graph needs a 2-D formation, a law may
    # need the radio): those cells are left out and reported; refusing every scenario
    # means the entry itself is wrong (a bad parameter block, say)
    for cname in spec.controllers:
        named = any(p.startswith(f"controllers.{cname}") for p in problems)
        if not named and not any(c == cname for ok in runnable.values() for c, _ in ok):
            why = next((s.reason for s in skipped if s.controller == cname), "")
            problems.append(_entry_field(cname, spec.controllers[cname].law, why)
                            + " (so it runs none of the scenarios)")
    if problems:
        raise CompareError(source, list(dict.fromkeys(problems)))
    # scenarios that run the same points share one sweep (one set of explicit points)
    groups: dict[tuple, list[str]] = {}
    for sname, ok in runnable.items():
        groups.setdefault(tuple(ok), []).append(sname)
    sweeps: list[ExpandedSweep] = []
    cells: dict[str, Cell] = {}
    replicate: dict[str, int] = {}
    for ok, names in groups.items():
        points, labels = [], []
        for cname, on in ok:
            for level in spec.noise.levels:
                p = {**spec.controllers[cname].point(), "communication.enabled": on}
                p.update({f: level for f in spec.noise.fields})
                points.append(p)
                labels.append((cname, level, on))
        if not points:
            continue
        data = {
            "name": spec.name,
            "description": spec.description,
            "bases": {n: refs[n] for n in names},
            "runs": points,
            "replicates": spec.replicates,
            "base_seed": spec.base_seed,
            "seed_scheme": "common",
            "steps": spec.steps,
            "metrics": spec.metrics,
            "batch_size": spec.batch_size,
        }
        try:
            sw = load_sweep(data, root=str(root))
        except SweepError as exc:  # pragma: no cover - the checks above catch these first
            raise CompareError(source, exc.problems) from None
        # expand() lists bases, then points, then replicates (documented order)
        k = 0
        for sname in names:
            for cname, level, on in labels:
                for r in range(spec.replicates):
                    run = sw.runs[k]
                    assert run.base == sname and run.replicate == r
                    cells[run.run_id] = Cell(cname, sname, level, on)
                    replicate[run.run_id] = r
                    k += 1
        sweeps.append(sw)
    if not sweeps:
        raise CompareError(source, ["no controller can run any scenario with the communication "
                                    "settings given"])
    seeds = [sweeps[0].runs[r].seed for r in range(spec.replicates)]
    return ComparePlan(spec, source, sweeps, cells, replicate, seeds, list(scenarios), skipped)


def load_compare(source: Any) -> ComparePlan:
    """Read, validate and plan a comparison spec (a YAML file or a mapping)."""
    spec, label, root = read_compare(source)
    return plan_compare(spec, root, label)
