"""Dotted-path overrides of scenarios (``controller.prediction``, ``formation.count``,
``robots.0.pose``): the one rule every front end uses.

An override is set on the scenario's document *as written*, before its template
sections are expanded, and the document is then validated (and expanded) afresh:
``formation.count`` grows a template formation, ``follow.template`` changes its
graph. :func:`with_overrides` does this for the command line's ``--set``, the Python
API (``robosquad.with_overrides``), sweeps, comparisons and tuning alike. A
scenario built in code or changed since it was loaded has no document of its own;
its resolved data stands in (:func:`~robosquad.scenario.loader.scenario_document`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from .loader import (
    plain_copy,
    read_yaml,
    resolve_scenario_path,
    scenario_document,
    validate_mapping,
)

if TYPE_CHECKING:  # pragma: no cover
    from .model import Scenario

__all__ = ["OverrideError", "apply_overrides", "set_dotted", "with_overrides"]


class OverrideError(ValueError):
    """A dotted path that does not fit the data; ``str(err)`` starts with the path."""


def set_dotted(data: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``a.b.c`` in nested plain data, in place: list items by index, missing
    mappings created; an error names the path and what was found there."""
    parts = dotted.split(".")
    cur: Any = data
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        where = ".".join(parts[: depth + 1])
        if isinstance(cur, list):
            if not part.isdigit():
                raise OverrideError(
                    f"{dotted}: {'.'.join(parts[:depth])} is a list; expected an index"
                )
            k = int(part)
            if k >= len(cur):
                raise OverrideError(
                    f"{dotted}: {'.'.join(parts[:depth])} has {len(cur)} items, no index {k}"
                )
            if last:
                cur[k] = value
            else:
                cur = cur[k]
        elif isinstance(cur, dict):
            key: Any = part
            if part.isdigit() and part not in cur and int(part) in cur:
                key = int(part)  # e.g. formation.slots.3
            if last:
                cur[key] = value
            else:
                if key not in cur or cur[key] is None:
                    cur[key] = {}
                cur = cur[key]
        else:
            raise OverrideError(f"{dotted}: {where} is inside a value ({cur!r}), not a section")


def apply_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A deep copy of ``data`` with every dotted-path override set."""
    out: dict[str, Any] = plain_copy(dict(data))
    for dotted, value in overrides.items():
        set_dotted(out, dotted, value)
    return out


def with_overrides(
    scenario: Scenario | Mapping[str, Any] | str | os.PathLike[str],
    overrides: Mapping[str, Any],
    *,
    source: str | None = None,
) -> Scenario:
    """A new validated scenario: ``scenario`` (a scenario, a plain document, a YAML
    path or a shipped example's name) with every dotted-path override set on its
    document as written, then validated and expanded.

    A path that does not fit the document raises :class:`OverrideError` (naming the
    path); an invalid result raises :class:`~robosquad.scenario.ScenarioError`
    naming ``source`` (default: the file, or ``<mapping>``)."""
    from .model import Scenario

    if isinstance(scenario, Scenario):
        data: Any = scenario_document(scenario)  # a fresh copy
        label, need, fresh = "<scenario>", False, True
    elif isinstance(scenario, Mapping) or not isinstance(scenario, str | os.PathLike):
        data, label, need, fresh = scenario, "<mapping>", False, False
    else:
        path = resolve_scenario_path(scenario)
        data, label, need, fresh = read_yaml(path), str(path), True, True
    if not isinstance(data, Mapping):
        validate_mapping(data, label, require_version=need)  # says what it is instead
    # a document read (or copied) here and an overridden copy are new: handed over uncopied
    doc = apply_overrides(data, overrides) if overrides or not fresh else dict(data)
    return validate_mapping(doc, source or label, require_version=need, owned=True)
