"""The reference table of every scenario field, generated from the pydantic model.

``python -m robosquad.scenario.fieldtable`` prints the Markdown table;
``python -m robosquad.scenario.fieldtable --write docs/scenario.md`` replaces the
text between the ``<!-- fields:begin -->`` and ``<!-- fields:end -->`` markers.
A test checks that the document is up to date, so the table cannot drift.
"""

from __future__ import annotations

import re
import sys
import typing
from pathlib import Path
from typing import Any

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from .model import Scenario

BEGIN = "<!-- fields:begin -->"
END = "<!-- fields:end -->"

#: Units/meaning of fields whose model description is empty.
EXTRA_NOTES = {
    "schema_version": "file format version (required in files)",
    "name": "label used in outputs",
    "description": "free text; its first line is shown by `robosquad examples`",
    "behaviors.goal": "switch: group leaders pursue their path",
    "behaviors.follow": "switch: followers keep formation",
    "behaviors.avoid": "switch: obstacle and robot avoidance",
    "communication.enabled": "switch: leaders send heading and speed (off = estimate them)",
    "controller.weights.goal": "W of the goal behavior, dimensionless",
    "controller.weights.avoid": "W of the avoid behavior, dimensionless",
    "formation.slots": "robot id -> [x, y] slot in the formation frame, m",
    "robots[].physics": "per-robot override of `robot` (same fields)",
    "robots[].behaviors": "per-robot override of `behaviors` (same fields)",
    "robots[].path.mode": "speed-time, position-time, position-speed or goal",
    "world.obstacles[].ngon.center": "centre in the world frame, m",
    "world.obstacles": "each item is either `polygon: ...` or `ngon: {...}`",
    "world.obstacles[].ngon": "regular polygon",
    "sensing.compass.directions": "directions the compass resolves (null = continuous)",
    "formation": "explicit shape (optional: derived from the follow records otherwise)",
    "robots": "one entry per robot (template syntax: optional per-robot additions)",
    "robots[].path.segments (speed-time)": "hold speed and turn rate for a duration, in order",
    "robots[].path.segments (position-time)": "reach each point within its time, in order",
    "robots[].path.segments (position-speed)": "reach each point at the cruise speed, in order",
    "robots[].path.segments (goal)": "goals, reached in order along a planned way "
    "(`goal: {to, speed}` or `goal: [...]` is shorthand)",
    "robots[].path.known (goal)": "all, none, or a list of indices into world.obstacles",
    "world.obstacles[].ngon.sides": "number of sides",
}
_TAGS = {
    "SpeedTimePath": "speed-time",
    "PositionTimePath": "position-time",
    "PositionSpeedPath": "position-speed",
    "GoalPath": "goal",
}
_SKIP_OVERRIDES = {"RobotPhysicsOverride", "BehaviorSwitchesOverride"}


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    out: list[type[BaseModel]] = []
    for a in typing.get_args(annotation):
        out += _models_in(a)
    return out


def _is_list(annotation: Any) -> bool:
    origin = typing.get_origin(annotation)
    if origin is list:
        return True
    if origin is typing.Annotated:
        return _is_list(typing.get_args(annotation)[0])
    return any(_is_list(a) for a in typing.get_args(annotation) if typing.get_origin(a) is not None)


def _kind(annotation: Any) -> str:
    """A short, human type label."""
    models = _models_in(annotation)
    text = repr(annotation)
    if models:
        if _is_list(annotation):
            return "list"
        return "number or mapping" if re.search(r"\bfloat\b", text) else "mapping"
    if "Literal" in text:
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(args) == 1 and typing.get_origin(args[0]) is typing.Literal:
            args = list(typing.get_args(args[0]))  # Literal[...] | None
        return " / ".join(repr(a) for a in args) or text
    if "dict[" in text:
        return "mapping"
    if "list[tuple" in text:
        return "list of [x, y]"
    if text.startswith("tuple") or "tuple[" in text:
        n = text.count("Finite") or text.count("float")
        return f"[{', '.join(['number'] * n)}]" if n else "list"
    if "list[" in text:
        return "list"
    if "dict[" in text:
        return "mapping"
    parts = []
    for word, label in (("bool", "bool"), ("int", "int"), ("float", "number"), ("str", "text")):
        if re.search(rf"\b{word}\b", text) and label not in parts:
            parts.append(label)
    if "None" in text:
        parts.append("null")
    return " or ".join(parts) or text


def _constraints(field: Any) -> str:
    out = []
    for m in field.metadata:
        for attr, sym in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
            v = getattr(m, attr, None)
            if v is not None:
                out.append(f"{sym} {v:g}" if isinstance(v, float) else f"{sym} {v}")
        if getattr(m, "min_length", None):
            out.append(f"at least {m.min_length} item(s)")
    return ", ".join(out)


def _default(field: Any) -> str:
    if field.default_factory is not None:
        value = field.default_factory()
        if isinstance(value, BaseModel):
            return "(section)"
        return f"`{value!r}`" if value != [] else "`[]`"
    if field.default is PydanticUndefined:
        return "required"
    if field.default is None:
        return "`null`"
    if isinstance(field.default, bool):
        return f"`{str(field.default).lower()}`"
    return f"`{field.default!r}`"


def field_rows(model: type[BaseModel] = Scenario, prefix: str = "") -> list[tuple[str, ...]]:
    """(path, type, default, constraints, unit / meaning) for every field, depth first."""
    rows: list[tuple[str, ...]] = []
    for name, field in model.model_fields.items():
        path = f"{prefix}{name}"
        models = [m for m in _models_in(field.annotation) if m.__name__ not in _SKIP_OVERRIDES]
        listy = _is_list(field.annotation)
        note = field.description or EXTRA_NOTES.get(path, "")
        for key, text in EXTRA_NOTES.items():
            if not note and key.split(" (")[0] == path and " (" not in key:
                note = text
        rows.append((path, _kind(field.annotation), _default(field), _constraints(field), note))
        sub = f"{path}[]." if listy else f"{path}."
        if len(models) > 1 and all(m.__name__ in _TAGS for m in models):
            for m in models:
                for r in field_rows(m, f"{sub}"):
                    if r[0].endswith(".mode"):
                        continue
                    tag = _TAGS[m.__name__]
                    label = r[0].replace(f"{sub}segments", f"{sub}segments ({tag})", 1)
                    note = r[4] or EXTRA_NOTES.get(label, "")
                    rows.append((label, *r[1:4], note))
            rows.append((f"{sub}mode", "text", "required", "", EXTRA_NOTES[f"{sub}mode"]))
            continue
        for m in models:
            rows += field_rows(m, sub)
    return rows


def markdown_table() -> str:
    lines = [
        "| field | type | default | limits | unit / meaning |",
        "|---|---|---|---|---|",
    ]
    for path, kind, default, limits, note in field_rows():
        kind = kind.replace("|", "/")
        note = note.replace("|", "\\|")
        lines.append(f"| `{path}` | {kind} | {default} | {limits} | {note} |")
    return "\n".join(lines) + "\n"


def replace_table(text: str) -> str:
    if BEGIN not in text or END not in text:
        raise ValueError(f"markers {BEGIN} ... {END} not found")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{markdown_table()}{END}{tail}"


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args[:1] == ["--write"] and len(args) == 2:
        p = Path(args[1])
        p.write_text(replace_table(p.read_text(encoding="utf-8")), encoding="utf-8")
        return 0
    sys.stdout.write(markdown_table())
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
