"""The one parameter set behind every reproduction of Tang (1995), chapter 5.

The thesis reports none of its physical or controller constants, so they are
chosen here once, for a small lab robot, and used unchanged by every figure
(``robosquad reproduce``). What differs between figures (group, path, follow
graph, noise axes, communication) is data: ``experiments/data/figures.yaml``.

Robot and controller
--------------------
* disc of 0.3 m diameter = wheelbase, 5 kg, wheels bounded to 2 m/s^2; control
  tick 0.1 s; leader speed 0.4 m/s;
* the *saturated* regime (the model's defaults, the set of every reproduction
  before issue 10): wheels <= 0.5 m/s, F_max = 25 N, controlled radius r = 1 m,
  so K_c = r m / (F_max dt) = 2 s and the commanded speed is capped at
  F_max dt / m = 0.5 m/s;
* the *default* regime: F_max, r and the wheel bound scaled together by
  :data:`DEFAULT_SCALE`, the smallest scale of :data:`CANDIDATE_SCALES` that
  satisfies the headroom rule below on every figure's scenarios. The gain
  F_max / r and K_c stay as they were; only the caps move;
* avoid: 40 N at contact, acting below 0.5 m clearance; escape 15 N;
* robot sensor range 5 m with occlusion; obstacle sensor range 1 m.

The headroom rule (not blind: written when the fig 27 result under x2 was known)
--------------------------------------------------------------------------------
On every scenario of every figure, the fastest wheel's required speed is at most
:data:`HEADROOM` (75%) of min(wheel bound, F_max dt / m). Required speeds come from
the scenario: a robot's slot is rigid in its group leader's frame, so on a leader
segment of speed v and turn rate w a slot at (x, y) in that frame (x ahead, y to
the left) moves at |(v - w y, w x)|, and its outer wheel at that plus |w| b / 2
(b = wheelbase). With the old set the column of fig 10 needs 0.60 m/s on its 2 m
turn and the outer robot of the line on the "L" 0.55 m/s, above the 0.5 m/s caps:
any steering there costs speed and the followers fall behind their slots. The request
for the rule already quoted fig 27 under x2 (two-leader about 26% below single), and
over the candidates x1, x2, x3 any share from 60% to 119% picks x2; fig 10, the
scenario that binds, gives the same numbers bit for bit under all three.
``robosquad reproduce regime`` (:mod:`.regime`) reruns every claim from x1 to x3.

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
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..scenario import depth as graph_depth
from ..scenario import paths, templates
from ..scenario.overrides import set_dotted

SPACING = templates.THESIS_GROUPS["A"]["spacing"]  # m between neighbouring slots
LEADER_SPEED = paths.THESIS_LEADER_SPEED  # m/s

#: The saturated regime's scenario sections (values = the model's defaults, written out
#: so the parameter set is visible in one place and in the output files).
SATURATED_BASE: dict[str, Any] = {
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

#: the headroom rule: required speed <= this share of min(wheel bound, F_max dt / m)
HEADROOM = 0.75
#: scales of (F_max, r, wheel bound) tried in this order; the first that satisfies the
#: rule on every figure is the default regime (1 = the saturated regime)
CANDIDATE_SCALES = (1.0, 2.0, 3.0)
DEFAULT_SCALE = 2.0
REGIMES = ("default", "saturated")


def scaled_base(scale: float) -> dict[str, Any]:
    """The saturated set with F_max, the controlled radius and the wheel-speed bound
    multiplied by ``scale``: the gain F_max / r and K_c (eq. 3.13) are unchanged,
    the caps F_max dt / m and the wheel bound grow by ``scale``."""
    b = copy.deepcopy(SATURATED_BASE)
    b["robot"]["max_wheel_speed"] *= scale
    b["controller"]["max_force"] *= scale
    b["controller"]["controlled_radius"] *= scale
    return b


@dataclass(frozen=True)
class ParameterSet:
    """One parameter set: the shared scenario sections, the leader speed and any
    further dotted overrides (the sensitivity study's settings), applied to every
    scenario a reproduction builds."""

    name: str
    scale: float = DEFAULT_SCALE
    leader_speed: float = LEADER_SPEED
    overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def base(self) -> dict[str, Any]:
        return scaled_base(self.scale)

    @property
    def dt(self) -> float:
        return float(self.base["simulation"]["dt"])

    @property
    def k_c(self) -> float:
        """K_c = r m / (F_max dt), eq. 3.13."""
        b = self.base
        c = b["controller"]
        return float(c["controlled_radius"] * b["robot"]["mass"] / (c["max_force"] * self.dt))

    @property
    def speed_cap(self) -> float:
        """min(wheel bound, F_max dt / m), m/s: the fastest any robot can be told to go."""
        b = self.base
        return float(min(b["robot"]["max_wheel_speed"],
                         b["controller"]["max_force"] * self.dt / b["robot"]["mass"]))

    def with_overrides(self, name: str, **changes: Any) -> ParameterSet:
        return replace(self, name=name, **changes)

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "scale": self.scale,
            "leader_speed": self.leader_speed,
            "k_c": self.k_c,
            "dt": self.dt,
            "speed_cap": self.speed_cap,
            "overrides": dict(self.overrides),
        }


DEFAULT = ParameterSet("default", DEFAULT_SCALE)
SATURATED = ParameterSet("saturated", 1.0)
#: the default regime's scenario sections
BASE: dict[str, Any] = DEFAULT.base


def regime(name: str) -> ParameterSet:
    """The parameter set of ``--regime NAME``."""
    if name == "default":
        return DEFAULT
    if name == "saturated":
        return SATURATED
    raise ValueError(f"unknown regime {name!r}; expected one of {', '.join(REGIMES)}")


def params_of(setups: dict[str, Any]) -> ParameterSet:
    """The parameter set a reproduction runs with (the driver puts it in the setups
    under ``parameters``; without one, the default regime)."""
    p = setups.get("parameters")
    return p if isinstance(p, ParameterSet) else DEFAULT


def required_speeds(scenario: dict[str, Any]) -> dict[str, float]:
    """The fastest speeds a scenario asks of its robots if every robot holds its slot,
    rigid in the group leader's frame (slots from the start poses): ``robot`` (m/s, the
    fastest slot speed |(v - w y, w x)| over the leader's segments) and ``wheel`` (that
    robot's outer wheel, + |w| b / 2). A position-speed segment counts as straight."""
    robots = scenario["robots"]
    leaders = [r for r in robots if r.get("path")]
    b = float(scenario["robot"]["diameter"])
    fastest_robot = fastest_wheel = 0.0
    for lead in leaders:
        lx, ly, lt = (float(v) for v in lead["pose"])
        cs, sn = math.cos(lt), math.sin(lt)
        offsets = []
        for r in robots:
            dx, dy = float(r["pose"][0]) - lx, float(r["pose"][1]) - ly
            offsets.append((cs * dx + sn * dy, -sn * dx + cs * dy))
        for seg in lead["path"]["segments"]:
            v = float(seg["speed"])
            w = math.radians(float(seg.get("turn_rate", 0.0)))
            for x, y in offsets:
                speed = math.hypot(v - w * y, w * x)
                fastest_robot = max(fastest_robot, speed)
                fastest_wheel = max(fastest_wheel, speed + abs(w) * b / 2)
    return {"robot": fastest_robot, "wheel": fastest_wheel}


def headroom_ratio(scenario: dict[str, Any]) -> float:
    """The fastest wheel's required speed over min(wheel bound, F_max dt / m)."""
    cap = min(float(scenario["robot"]["max_wheel_speed"]),
              float(scenario["controller"]["max_force"]) * float(scenario["simulation"]["dt"])
              / float(scenario["robot"]["mass"]))
    return required_speeds(scenario)["wheel"] / cap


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
    speed: float | None = None,
    params: ParameterSet = DEFAULT,
) -> dict[str, Any]:
    """A plain scenario mapping: a parameter set (default: the default regime), a group,
    its graph and path (at ``speed``, default the set's leader speed); the set's
    overrides are applied after the figure's own ``overrides``."""
    speed = params.leader_speed if speed is None else speed
    slots = formation_slots(formation)
    leaders = leaders_of(graph, slots)
    robots = templates.build_robots(slots, leaders)
    p = path_of(path, speed) if isinstance(path, str) else dict(path)
    robots[0]["path"] = p
    for r in robots:
        if not r["follow"]:
            del r["follow"]
    sc = params.base
    sc["name"] = name
    dt = sc["simulation"]["dt"]
    sc["simulation"]["steps"] = int(math.floor(path_duration(p) / dt + 1e-9))
    sc["robots"] = robots
    if obstacles:
        sc["world"] = {"obstacles": obstacles}
    for key, value in {**(overrides or {}), **params.overrides}.items():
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


def parameter_table(params: ParameterSet = DEFAULT) -> dict[str, Any]:
    """The parameter set as plain data (written into every reproduction's output)."""
    return {
        "regime": params.describe(),
        "headroom_rule": {"share": HEADROOM, "candidate_scales": list(CANDIDATE_SCALES)},
        "base": params.base,
        "spacing": SPACING,
        "leader_speed": params.leader_speed,
        "formations": {k: dict(v) for k, v in FORMATIONS.items()},
        "paths": {k: dict(v) for k, v in PATHS.items()},
    }
