"""Where a design's formation comes from: a thesis group, a shape template or a
scenario file (its slots, robot size, sensor range and settings)."""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..scenario import ScenarioError, load_scenario
from ..scenario.formation import formation_slots
from ..scenario.loader import scenario_to_data
from ..scenario.templates import SHAPES, THESIS_GROUPS, TemplateError, canonical, shape_slots
from .candidates import DesignError, Formation

#: names accepted for the thesis' groups (ch. 5, figs. 19 and 22)
GROUP_NAMES = {"a": "A", "line3": "A", "b": "B", "grid6": "B", "c": "C", "pyramid10": "C"}
#: the robot and sensor of a group given by template: the scenario model's defaults
DEFAULT_DIAMETER = 0.3
DEFAULT_RANGE = 5.0


def thesis_group(name: str) -> str | None:
    """``"B"`` for ``b``, ``grid6`` or ``B``; ``None`` if ``name`` names no thesis group."""
    return GROUP_NAMES.get(str(name).strip().lower())


def from_template(
    spec: Mapping[str, Any],
    *,
    name: str | None = None,
    diameter: float | None = None,
    sensor_range: float | None = None,
) -> Formation:
    """A formation from a ``formation:`` template section (``{template: grid, rows: 3, ...}``);
    robot 0 leads, ids are the slot indices, the rest is the scenario model's defaults."""
    sp = dict(spec)
    if "template" not in sp:
        raise DesignError("formation.template", "expected a shape template name")
    tname = sp.pop("template")
    try:
        slots = shape_slots(tname, **sp)
        key = canonical(tname, SHAPES, "formation template")
    except TemplateError as exc:
        where = f"formation.{exc.field}" if exc.field else "formation"
        raise DesignError(where, str(exc)) from None
    except TypeError as exc:  # a parameter of the wrong kind reached a shape builder
        raise DesignError("formation", str(exc)) from None
    if len(slots) < 2:
        raise DesignError("formation.count", f"a design needs at least 2 robots, got {len(slots)}")
    label = name or key + "".join(f"_{k}{v}" for k, v in sorted(spec.items()) if k != "template")
    return _checked(
        Formation(
            name=label,
            slots=np.asarray(slots, float),
            ids=list(range(len(slots))),
            leader=0,
            diameter=DEFAULT_DIAMETER if diameter is None else diameter,
            sensor_range=DEFAULT_RANGE if sensor_range is None else sensor_range,
            base={},
        )
    )


def from_scenario(
    source: str | os.PathLike[str],
    *,
    diameter: float | None = None,
    sensor_range: float | None = None,
) -> Formation:
    """A scenario file's formation: its slots (``formation.slots`` or derived from the
    follow records), its one group leader and path, its robot diameter, sensor range
    and every other setting (the file's own follow graph is discarded)."""
    sc = load_scenario(source)
    heads = [k for k, r in enumerate(sc.robots) if not r.follow]
    if len(heads) != 1:
        ids = [sc.robots[k].id for k in heads]
        raise DesignError(
            f"{source}: robots",
            f"the design needs exactly one group leader (a robot without follow), got {ids}",
        )
    leader = heads[0]
    data = scenario_to_data(sc)
    path = data["robots"][leader].get("path")
    base = {k: v for k, v in data.items() if k not in ("robots", "formation", "name")}
    diam = max(sc.physics_of(r).diameter for r in sc.robots)
    return _checked(
        Formation(
            name=Path(str(source)).stem if not isinstance(source, Mapping) else sc.name,
            slots=formation_slots(sc),
            ids=[int(i) for i in sc.robot_ids],
            leader=leader,
            diameter=diam if diameter is None else diameter,
            sensor_range=sc.sensing.robot.range if sensor_range is None else sensor_range,
            base=base,
            path=path,
        )
    )


def _checked(form: Formation) -> Formation:
    for field, v in (("robot.diameter", form.diameter), ("sensing.robot.range", form.sensor_range)):
        if not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
            raise DesignError(field, f"expected a positive number of metres, got {v!r}")
    gaps = np.hypot(*(form.slots[:, None, :] - form.slots[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(gaps, np.inf)
    if float(gaps.min()) < form.diameter:
        i, j = np.unravel_index(int(np.argmin(gaps)), gaps.shape)
        raise DesignError(
            "formation",
            f"slots of robots {form.ids[i]} and {form.ids[j]} are {gaps[i, j]:.3g} m apart, "
            f"closer than the robot diameter {form.diameter:g} m",
        )
    return form


def resolve(
    arg: str,
    params: Mapping[str, Any] | None = None,
    *,
    diameter: float | None = None,
    sensor_range: float | None = None,
) -> Formation:
    """FORMATION of ``robosquad design``: a thesis group (``B``, ``grid6``), a scenario
    file or shipped example, or a shape template name with ``params``."""
    params = dict(params or {})
    group = thesis_group(arg)
    if group is not None and not params:
        spec = THESIS_GROUPS[group]
        names = {"A": "line3", "B": "grid6", "C": "pyramid10"}
        return from_template(spec, name=names[group], diameter=diameter, sensor_range=sensor_range)
    p = Path(arg)
    if p.suffix.lower() in (".yaml", ".yml", ".json") or p.exists():
        if params:
            raise DesignError("--param", "template parameters apply to a template name, not a file")
        if not p.exists():
            from ..examples import example_path

            found = example_path(arg)
            if found is None:
                raise DesignError("FORMATION", f"{arg}: file not found")
            p = found
        return from_scenario(p, diameter=diameter, sensor_range=sensor_range)
    try:
        canonical(arg, SHAPES, "formation template")
    except TemplateError as exc:
        from ..examples import example_path

        found = example_path(arg)
        if found is not None and not params:
            return from_scenario(found, diameter=diameter, sensor_range=sensor_range)
        raise DesignError(
            "FORMATION",
            f"{exc}; or a thesis group (A, B, C, line3, grid6, pyramid10), a scenario file "
            "or a shipped example",
        ) from None
    return from_template(
        {"template": arg, **params}, diameter=diameter, sensor_range=sensor_range
    )


def base_copy(form: Formation) -> dict[str, Any]:
    return copy.deepcopy(form.base)


__all__ = [
    "ScenarioError", "base_copy", "from_scenario", "from_template", "resolve", "thesis_group",
]
