"""Dotted-path overrides of plain scenario data (``controller.prediction``,
``robots.3.pose``, ``formation.slots.3``): the one setter every front end uses."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

__all__ = ["OverrideError", "apply_overrides", "set_dotted"]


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
    out = copy.deepcopy(dict(data))
    for dotted, value in overrides.items():
        set_dotted(out, dotted, value)
    return out
