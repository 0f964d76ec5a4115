"""The scenario's noise fields: one table from their names and units to the
quantities the engine draws with (standard deviations and half-widths).

Every front end (API, sweeps, viewer) speaks the scenario's names and units; the
engine's :class:`robosquad.engine.NoiseLevels` takes the square root of the
variances. Runs that differ only in these fields can share one engine batch.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["NOISE", "NOISE_FIELDS", "NoiseField", "check_noise", "noise_value", "set_noise_field"]


@dataclass(frozen=True)
class NoiseField:
    path: str  # dotted scenario path
    level: str  # the engine's quantity (robosquad.engine.NoiseLevels field)
    variance: bool  # the scenario states a variance; the engine uses its square root
    unit: str  # unit of the scenario value
    label: str  # what it is, for front ends
    maximum: float = math.inf  # the scenario model's upper bound


NOISE: tuple[NoiseField, ...] = (
    NoiseField("sensing.robot.distance_variance", "robot_distance_sd", True, "m^2",
               "robot sensor distance variance"),
    NoiseField("sensing.robot.angle_variance", "robot_angle_sd", True, "rad^2",
               "robot sensor bearing variance"),
    NoiseField("sensing.obstacle.distance_variance", "obstacle_distance_sd", True, "m^2",
               "obstacle sensor distance variance"),
    NoiseField("sensing.obstacle.angle_variance", "obstacle_angle_sd", True, "rad^2",
               "obstacle sensor bearing variance"),
    NoiseField("sensing.compass.variance", "compass_sd", True, "rad^2", "compass variance"),
    NoiseField("sensing.odometry.distance_variance", "odometry_distance_sd", True, "m^2",
               "odometry distance variance (per tick, per axis)"),
    NoiseField("sensing.odometry.angle_variance", "odometry_angle_sd", True, "rad^2",
               "odometry angle variance (per tick)"),
    NoiseField("communication.orientation_error", "orientation_error", False, "rad",
               "communicated orientation error (half-width)", math.pi),
    NoiseField("actuator.motion_error", "motion_error", False, "1",
               "wheel motion error (half-width, fraction)", 1.0),
)
#: the scenario fields that may differ between the replicas of one batch (dotted paths)
NOISE_FIELDS: tuple[str, ...] = tuple(f.path for f in NOISE)
_BY_PATH = {f.path: f for f in NOISE}


def _field(path: str) -> NoiseField:
    try:
        return _BY_PATH[path]
    except KeyError:
        raise KeyError(
            f"unknown noise field {path!r}; expected one of {', '.join(NOISE_FIELDS)}"
        ) from None


def check_noise(path: str, value: Any) -> float:
    """The value as a float, if the field exists and the value is allowed; else an error
    that names the field and the bound."""
    f = _field(path)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{path}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < 0 or v > f.maximum:
        bound = "" if math.isinf(f.maximum) else f" and <= {f.maximum:g}"
        raise ValueError(f"{path}: expected a finite number >= 0{bound} ({f.unit}), got {v}")
    return v


def noise_value(scenario: Any, path: str) -> float:
    """The scenario's value of a noise field (scenario units)."""
    _field(path)
    cur = scenario
    for part in path.split("."):
        cur = getattr(cur, part)
    return float(cur)


def set_noise_field(scenario: Any, path: str, value: float) -> None:
    """Set a noise field of a (copied) scenario model in place, after :func:`check_noise`."""
    v = check_noise(path, value)
    *parents, last = path.split(".")
    cur = scenario
    for part in parents:
        cur = getattr(cur, part)
    setattr(cur, last, v)


def engine_level(path: str, value: float) -> float:
    """The engine's quantity for a scenario value (a standard deviation or a half-width)."""
    f = _field(path)
    return math.sqrt(value) if f.variance else value


def scenario_value(path: str, level: float) -> float:
    """The scenario value of an engine quantity (inverse of :func:`engine_level`)."""
    f = _field(path)
    return level * level if f.variance else level


def levels_of(values: Mapping[str, float]) -> dict[str, float]:
    """Engine quantities by level name for scenario values by path."""
    return {_field(p).level: engine_level(p, v) for p, v in values.items()}
