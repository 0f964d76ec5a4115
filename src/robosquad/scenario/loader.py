"""Load and validate scenarios from YAML files or plain mappings."""

from __future__ import annotations

import difflib
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from .model import Scenario


class ScenarioError(ValueError):
    """Invalid scenario input. ``str(err)`` names the source, field path and expectation."""

    def __init__(self, source: str, problems: list[str]):
        self.source = source
        self.problems = problems
        lines = "\n".join(f"  {p}" for p in problems)
        super().__init__(f"{source}: invalid scenario\n{lines}")


def format_loc(loc: tuple[Any, ...]) -> str:
    """``("robots", 3, "follow", 0, "robot")`` -> ``robots[3].follow[0].robot``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _model_at(model: type[BaseModel], loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """Walk the model types along ``loc`` to find the model that owns the last key."""
    import typing

    current: Any = model
    for part in loc:
        if isinstance(part, int):
            continue
        if not (isinstance(current, type) and issubclass(current, BaseModel)):
            return None
        field = current.model_fields.get(str(part))
        if field is None:
            # discriminated-union tags show up as a loc part (e.g. "speed-time")
            continue
        current = _unwrap(field.annotation, typing)
    return current if isinstance(current, type) and issubclass(current, BaseModel) else None


def _unwrap(annotation: Any, typing: Any) -> Any:
    args = typing.get_args(annotation)
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _unwrap(args[0], typing)
    if args:
        for a in args:
            inner = _unwrap(a, typing)
            if isinstance(inner, type) and issubclass(inner, BaseModel):
                return inner
    return annotation


def describe_errors(err: ValidationError, root: type[BaseModel] = Scenario) -> list[str]:
    problems = []
    for e in err.errors():
        loc = tuple(e["loc"])
        path = format_loc(loc)
        msg = e["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        if e["type"] == "extra_forbidden":
            owner = _model_at(root, loc[:-1])
            hint = ""
            if owner is not None:
                close = difflib.get_close_matches(str(loc[-1]), list(owner.model_fields), n=1)
                if close:
                    hint = f"; did you mean '{close[0]}'?"
                allowed = ", ".join(owner.model_fields)
                hint += f" (allowed: {allowed})"
            problems.append(f"{path}: unknown key{hint}")
            continue
        value = e.get("input")
        shown = ""
        if e["type"] not in ("missing",) and not isinstance(value, dict | list):
            shown = f" (got {value!r})"
        if path and msg.startswith(path.split(".")[0]):
            problems.append(f"{msg}{shown}")
        elif path:
            problems.append(f"{path}: {msg}{shown}")
        else:
            problems.append(msg)
    return problems


def _check_finite(data: Any, loc: tuple[Any, ...] = ()) -> list[str]:
    """NaN and inf anywhere in the input are errors (YAML spells them .nan and .inf)."""
    out: list[str] = []
    if isinstance(data, float) and not math.isfinite(data):
        out.append(f"{format_loc(loc)}: expected a finite number (got {data!r})")
    elif isinstance(data, Mapping):
        for k, v in data.items():
            out += _check_finite(v, (*loc, k))
    elif isinstance(data, list | tuple):
        for i, v in enumerate(data):
            out += _check_finite(v, (*loc, i))
    return out


def read_yaml(path: str | os.PathLike[str]) -> Any:
    p = Path(path)
    if not p.exists():
        raise ScenarioError(str(p), ["file not found"])
    if p.is_dir():
        raise ScenarioError(str(p), ["expected a YAML file, got a directory"])
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(str(p), [f"cannot read file: {exc}"]) from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        where = ""
        mark = getattr(exc, "problem_mark", None)
        if mark is not None:
            where = f" at line {mark.line + 1}, column {mark.column + 1}"
        problem = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError(str(p), [f"not valid YAML{where}: {problem}"]) from None


def validate_mapping(data: Any, source: str = "<mapping>", model: type[BaseModel] = Scenario):
    if not isinstance(data, Mapping):
        kind = "empty document" if data is None else type(data).__name__
        raise ScenarioError(source, [f"expected a mapping at the top level, got {kind}"])
    bad = _check_finite(data)
    if bad:
        raise ScenarioError(source, bad)
    try:
        return model.model_validate(dict(data))
    except ValidationError as exc:
        raise ScenarioError(source, describe_errors(exc, model)) from None


def load_scenario(source: str | os.PathLike[str] | Mapping[str, Any] | Scenario) -> Scenario:
    """Return a validated :class:`Scenario` from a YAML file path or a plain mapping.

    Raises :class:`ScenarioError` whose message names the source, each bad field's
    dotted path (``robots[3].follow[0].robot``), the value and what was expected.
    """
    if isinstance(source, Scenario):
        return source
    if isinstance(source, Mapping):
        return validate_mapping(source)
    data = read_yaml(source)
    return validate_mapping(data, str(source))
