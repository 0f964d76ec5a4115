"""The one rule for metric names in study specs and stores.

A study keeps the metrics of :data:`METRICS` by their dotted names
(``collisions.total``); a store's column is the name with its dots made
underscores (:func:`column_name`), and a spec may give either spelling
(:func:`canonical_metric`). Sweeps, comparisons and tuning objectives all read
names through this module.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from typing import Any

__all__ = [
    "DEFAULT_METRICS",
    "METRICS",
    "NUMERIC_METRICS",
    "canonical_metric",
    "column_name",
    "known_metrics",
    "metric_value",
]

#: Metrics a study can keep: name -> SQL column type. Dotted names address nested
#: metrics (``collisions.total``); in the table the dot becomes an underscore.
METRICS: dict[str, str] = {
    "average_formation_error": "REAL",
    "max_formation_error": "REAL",
    "leader_referenced_error": "REAL",
    "slot_lag": "REAL",
    "roughness": "REAL",
    "collisions.robot_robot": "INTEGER",
    "collisions.robot_obstacle": "INTEGER",
    "collisions.total": "INTEGER",
    "formation_lost": "REAL",
    "per_robot_formation_error": "TEXT",
    "formation_lost_time": "REAL",
    "group_formation_error": "REAL",
    "settling_time": "REAL",
    "min_surface_distance": "REAL",
    "path_length": "REAL",
    "control_effort": "REAL",
    # one JSON list per run: each group's leader, robots, E_ave, max, per robot,
    # roughness and formation lost (docs/sweeps.md, "Several groups")
    "groups": "TEXT",
}
#: the metrics stored as numbers (lists, kept as JSON text, are no scores)
NUMERIC_METRICS = [m for m, kind in METRICS.items() if kind in ("REAL", "INTEGER")]
#: kept when a sweep spec lists none: the metrics sweeps kept before the comparison
#: measures were added, so that --resume on an older database finds its columns
DEFAULT_METRICS = [
    "average_formation_error",
    "max_formation_error",
    "leader_referenced_error",
    "roughness",
    "collisions.robot_robot",
    "collisions.robot_obstacle",
    "collisions.total",
    "formation_lost",
]


def column_name(metric: str) -> str:
    """The store's column of a metric: ``collisions.total`` -> ``collisions_total``."""
    return metric.replace(".", "_")


def canonical_metric(name: str, among: Iterable[str] = METRICS) -> str | None:
    """``collisions_total`` and ``collisions.total`` both name ``collisions.total``;
    None for a name that is neither spelling of a metric of ``among``."""
    for m in among:
        if name in (m, column_name(m)):
            return m
    return None


def known_metrics(names: Iterable[str], *, first: str = "average_formation_error") -> list[str]:
    """The canonical names of a spec's ``metrics`` list, each once, in order, with
    ``first`` in front if missing (every study reports E_ave). A ValueError names the
    item (``metrics[2]``) and the unknown name, for a field validator of ``metrics``."""
    out: list[str] = []
    for k, name in enumerate(names):
        m = canonical_metric(name)
        if m is None:
            raise ValueError(
                f"metrics[{k}]: unknown metric {name!r}; expected one of {', '.join(METRICS)}"
            )
        if m not in out:
            out.append(m)
    if first not in out:
        out.insert(0, first)
    return out


def metric_value(metrics: Mapping[str, Any], name: str) -> Any:
    """A run's value of ``name`` as the store keeps it: a nested metric by its dotted
    path, a list as JSON text, a bool as 0/1."""
    cur: Any = metrics
    for part in name.split("."):
        cur = cur[part]
    if isinstance(cur, list):
        return json.dumps(cur)
    if isinstance(cur, bool):
        return int(cur)
    return cur
