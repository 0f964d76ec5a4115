"""The one parameter set behind every reproduction of Tang (1995), chapter 5.

The thesis reports none of its physical or controller constants, so they are
chosen here once, for a small lab robot, and used unchanged by every figure
(``robosquad reproduce``). What differs between figures (group, path, follow
graph, noise axes, communication) is data: ``experiments/data/figures.yaml``.

Robot and controller (the scenario model's defaults, repeated here explicitly)
-------------------------------------------------------------------------------
* disc of 0.3 m diameter = wheelbase, 5 kg, wheels bounded to 0.5 m/s and
  2 m/s^2; control tick 0.1 s;
* F_max = 25 N, controlled radius r = 1 m, so K_c = r m / (F_max dt) = 2 s;
* avoid: 40 N at contact, acting below 0.5 m clearance; escape 15 N;
* robot sensor range 5 m with occlusion; obstacle sensor range 1 m;
* leader speed 0.4 m/s: the outer robot of a 1 m wide group on the 5 m "8"
  needs 0.4 * (5 + 1) / 5 = 0.48 m/s, just inside the 0.5 m/s wheel bound.

Formations (spacing 1 m between neighbouring slots; ``scenario.templates``)
---------------------------------------------------------------------------
* A, ``line3``: three abreast (``front``), leader in the middle;
* B, ``grid6``: 3 ranks x 2 files, leader front left; ids row by row (fig. 26);
* C, ``pyramid10``: rows of 1-2-3-4, apex leading.

Paths (``scenario.paths.THESIS_PATHS``, the one catalogue)
----------------------------------------------------------
* "1": straight, 24 m (60 s);
* "L": 10 m, a left turn of radius 3 m, 10 m;
* "8": 1 m lead-in, a left then a right circle of radius 5 m, 1 m lead-out.

Each group starts at rest in its exact formation at the origin, heading +x; a
run lasts exactly as long as the group leader's path (whole ticks). It does not
go on after the leader stops: the formation metric takes the group's direction
from the centroid's displacement, and once the group stands still sub-millimetre
creep turns that direction at random (a noise-free pyramid scored 0.098 m with
5 s of standing at the end, 0.001 m without).
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np

from ..scenario import depth as graph_depth
from ..scenario import paths, templates
from ..scenario.overrides import set_dotted

SPACING = templates.THESIS_GROUPS["A"]["spacing"]  # m between neighbouring slots
LEADER_SPEED = paths.THESIS_LEADER_SPEED  # m/s

#: Scenario sections shared by every reproduction (values = the model's defaults,
#: written out so the parameter set is visible in one place and in the output files).
BASE: dict[str, Any] = {
    "schema_version": 1,
    "simulation": {"dt": 0.1, "seed": 0},
    "robot": {"diameter": 0.3, "mass": 5.0, "max_wheel_speed": 0.5, "max_wheel_acceleration": 2.0},
    "sensing": {
        "robot": {"range": 5.0, "distance_variance": 0.0, "angle_variance": 0.0, "occlusion": True},
        "obstacle": {"range": 1.0, "distance_variance": 0.0, "angle_variance": 0.0},
    },
    "communication": {"enabled": True, "orientation_error": 0.0},
    "actuator": {"motion_error": 0.0},
    "controller": {
        "max_force": 25.0,
        "controlled_radius": 1.0,
        "prediction": True,
        "avoid": {"max_force": 40.0, "influence": 0.5, "escape_force": 15.0},
    },
    "metrics": {"lost_after": 5.0},
}

#: Formation shapes: name -> (template, parameters).
FORMATIONS: dict[str, dict[str, Any]] = {
    "line3": templates.THESIS_GROUPS["A"],
    "grid6": templates.THESIS_GROUPS["B"],
    "pyramid10": templates.THESIS_GROUPS["C"],
    "column3": {"template": "column", "count": 3, "spacing": SPACING},  # figs. 9-10
}

#: Paths: the scenario layer's catalogue of the thesis' paths (template syntax).
PATHS = paths.THESIS_PATHS


def formation_slots(name: str) -> np.ndarray:
    spec = dict(FORMATIONS[name])
    return templates.shape_slots(spec.pop("template"), **spec)


def path_of(name: str, speed: float = LEADER_SPEED, **override: Any) -> dict[str, Any]:
    """A thesis path by name ("1", "L", "8"), or a builder of ``scenario.paths`` by name
    with its arguments (``turn``, ``straight``, ...), at ``speed``."""
    if name in PATHS:
        return paths.expand_path({**PATHS[name], "speed": speed, **override})
    return getattr(paths, name)(speed=speed, **override)


def path_duration(path: dict[str, Any]) -> float:
    """Seconds the leader needs for its path (the scenario layer's rule)."""
    return paths.path_duration(path, (0.0, 0.0, 0.0))


def leaders_of(graph: str | dict[int, list[int]], slots: np.ndarray) -> list[list[int]]:
    """A follow graph by template name, or explicit ``{follower: [leaders]}`` by index."""
    if isinstance(graph, str):
        return templates.follow_graph(graph, slots)
    out: list[list[int]] = [[] for _ in range(len(slots))]
    for k, ls in graph.items():
        out[int(k)] = [int(j) for j in ls]
    return out


def build_scenario(
    name: str,
    formation: str,
    path: str | dict[str, Any],
    graph: str | dict[int, list[int]] = "nearest",
    *,
    overrides: dict[str, Any] | None = None,
    obstacles: list[dict[str, Any]] | None = None,
    speed: float = LEADER_SPEED,
) -> dict[str, Any]:
    """A plain scenario mapping: the shared parameter set, a group, its graph and path."""
    slots = formation_slots(formation)
    leaders = leaders_of(graph, slots)
    robots = templates.build_robots(slots, leaders)
    p = path_of(path, speed) if isinstance(path, str) else dict(path)
    robots[0]["path"] = p
    for r in robots:
        if not r["follow"]:
            del r["follow"]
    sc = copy.deepcopy(BASE)
    sc["name"] = name
    dt = sc["simulation"]["dt"]
    sc["simulation"]["steps"] = int(math.floor(path_duration(p) / dt + 1e-9))
    sc["robots"] = robots
    if obstacles:
        sc["world"] = {"obstacles": obstacles}
    for key, value in (overrides or {}).items():
        set_dotted(sc, key, value)
    return sc


def graph_stats(scenario: dict[str, Any]) -> dict[str, float]:
    """Depth of the follow graph and the mean distance of a follower from its leaders."""
    leaders = {r["id"]: [f["robot"] for f in r.get("follow", [])] for r in scenario["robots"]}
    d = graph_depth(leaders)
    dists = [f["distance"] for r in scenario["robots"] for f in r.get("follow", [])]
    return {
        "depth": int(max(d.values())),
        "mean_leader_distance": float(np.mean(dists)) if dists else 0.0,
        "edges": len(dists),
    }


def parameter_table() -> dict[str, Any]:
    """The parameter set as plain data (written into every reproduction's output)."""
    return {
        "base": copy.deepcopy(BASE),
        "spacing": SPACING,
        "leader_speed": LEADER_SPEED,
        "formations": {k: dict(v) for k, v in FORMATIONS.items()},
        "paths": {k: dict(v) for k, v in PATHS.items()},
    }
