"""Load and validate scenarios from YAML files or plain mappings.

Pipeline (:func:`load_scenario`): read the YAML (file errors, YAML syntax errors
with line and column) -> require a top-level mapping -> require ``schema_version``
(files only; mappings built in code may omit it) -> reject NaN/inf anywhere ->
expand the template syntax (:mod:`.expand`) -> validate against the pydantic model
-> check explicit formation slots against the follow records.

Every failure raises :class:`ScenarioError`, whose message names the source (file),
then one line per problem: the field path (``robots[3].follow[0].robot``), what
was expected, the bad value, and for a misspelt key the closest valid one.

:func:`scenario_to_data` / :func:`dump_scenario` give the fully resolved scenario
(every default filled in) as plain data / YAML text that loads back to an equal
scenario.
"""

from __future__ import annotations

import difflib
import math
import os
import re
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from .expand import ExpansionError, expand_scenario
from .model import PATH_MODES, SCHEMA_VERSION, Scenario

__all__ = [
    "ScenarioError",
    "describe_errors",
    "dump_scenario",
    "format_loc",
    "load_scenario",
    "read_yaml",
    "scenario_to_data",
    "validate_mapping",
]

#: Union tags pydantic puts into error locations; they are not keys of the file.
_UNION_TAGS = {"speed-time", "position-time", "position-speed", "PolygonObstacle", "NgonObstacle"}
_FIELD_PREFIX = re.compile(r"^[A-Za-z_]\w*(\[\d+\])*(\.[A-Za-z_]\w*(\[\d+\])*)*: ")

#: What a value of a fixed-length field looks like (shown when its shape is wrong).
_SHAPES = {
    "pose": "[x (m), y (m), heading (deg)]",
    "to": "[x, y] in metres",
    "center": "[x, y] in metres",
    "bounds": "[xmin, ymin, xmax, ymax] in metres",
    "polygon": "a list of at least 3 [x, y] vertices in metres",
}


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


def _unwrap(annotation: Any) -> Any:
    args = typing.get_args(annotation)
    if typing.get_origin(annotation) is typing.Annotated:
        return _unwrap(args[0])
    for a in args:
        inner = _unwrap(a)
        if isinstance(inner, type) and issubclass(inner, BaseModel):
            return inner
    return annotation


def _model_at(model: type[BaseModel], loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """Walk the model types along ``loc`` (raw pydantic loc) to the model owning the last key."""
    current: Any = model
    for part in loc:
        if isinstance(part, int):
            continue
        if part in _UNION_TAGS:
            tagged = _tag_model(str(part))
            if tagged is not None:
                current = tagged
            continue
        if not (isinstance(current, type) and issubclass(current, BaseModel)):
            return None
        field = current.model_fields.get(str(part))
        if field is None:
            return None
        current = _unwrap(field.annotation)
    return current if isinstance(current, type) and issubclass(current, BaseModel) else None


def _tag_model(tag: str) -> type[BaseModel] | None:
    from . import model

    return {
        "speed-time": model.SpeedTimePath,
        "position-time": model.PositionTimePath,
        "position-speed": model.PositionSpeedPath,
        "PolygonObstacle": model.PolygonObstacle,
        "NgonObstacle": model.NgonObstacle,
    }.get(tag)


def _clean_loc(loc: tuple[Any, ...]) -> tuple[Any, ...]:
    return tuple(p for p in loc if p not in _UNION_TAGS)


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _rephrase(msg: str) -> str:
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    for word in ("greater", "less"):
        msg = msg.replace(f"Input should be {word}", f"expected a value {word}")
    if msg.startswith("Input should be "):
        msg = "expected " + msg[len("Input should be ") :]
    msg = msg.replace("List should have", "expected a list with")
    msg = msg.replace("Tuple should have", "expected")
    return msg


def _obstacle_filter(errors: list[dict], data: Any) -> list[dict]:
    """For the obstacle union keep only the errors of the variant the input looks like."""
    out = []
    for e in errors:
        loc = tuple(e["loc"])
        if len(loc) >= 4 and loc[:2] == ("world", "obstacles") and loc[3] in _UNION_TAGS:
            item = None
            try:
                item = data["world"]["obstacles"][loc[2]]
            except (KeyError, IndexError, TypeError):
                pass
            if isinstance(item, Mapping):
                wanted = "NgonObstacle" if "ngon" in item else "PolygonObstacle"
                if "ngon" not in item and "polygon" not in item:
                    wanted = ""
                if not wanted:
                    key = f"world.obstacles[{loc[2]}]"
                    if not any(x.get("_key") == key for x in out):
                        keys = ", ".join(map(str, item)) or "nothing"
                        out.append(
                            {
                                "_key": key,
                                "_text": f"{key}: expected an obstacle 'polygon: [[x, y], ...]' or "
                                f"'ngon: {{center, radius, sides}}' (got keys {keys})",
                            }
                        )
                    continue
                if loc[3] != wanted:
                    continue
        out.append(e)
    return out


def describe_errors(
    err: ValidationError, root: type[BaseModel] = Scenario, data: Any = None
) -> list[str]:
    """One readable line per pydantic error: path, expectation, bad value, suggestion."""
    problems: list[str] = []
    for e in _obstacle_filter(err.errors(), data):
        if "_text" in e:
            problems.append(e["_text"])
            continue
        raw_loc = tuple(e["loc"])
        loc = _clean_loc(raw_loc)
        path = format_loc(loc)
        kind = e["type"]
        value = e.get("input")
        if kind == "extra_forbidden":
            owner = _model_at(root, raw_loc[:-1])
            hint = ""
            if owner is not None:
                close = difflib.get_close_matches(str(loc[-1]), list(owner.model_fields), n=1)
                if close:
                    hint = f"; did you mean '{close[0]}'?"
                hint += f" (allowed: {', '.join(owner.model_fields)})"
            problems.append(f"{path}: unknown key{hint}")
            continue
        if kind == "union_tag_invalid":
            tag = e.get("ctx", {}).get("tag", value)
            close = difflib.get_close_matches(str(tag), PATH_MODES, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            problems.append(
                f"{path}.mode: unknown path mode {tag!r}{hint} "
                f"(expected one of {', '.join(PATH_MODES)})"
            )
            continue
        if kind == "union_tag_not_found":
            problems.append(f"{path}.mode: required (expected one of {', '.join(PATH_MODES)})")
            continue
        if kind == "missing":
            if loc and isinstance(loc[-1], int):
                parent = format_loc(loc[:-1])
                name = next((p for p in reversed(loc[:-1]) if isinstance(p, str)), "")
                want = _SHAPES.get(name, "more values")
                problems.append(f"{parent}: too few values; expected {want}")
            else:
                problems.append(f"{path}: required field is missing")
            continue
        if kind == "too_long" and loc:
            name = next((p for p in reversed(loc) if isinstance(p, str)), "")
            if name in _SHAPES and name != "polygon":
                problems.append(
                    f"{path}: too many values; expected {_SHAPES[name]} (got {_shown(value)})"
                )
                continue
        msg = _rephrase(e["msg"])
        shown = ""
        if not isinstance(value, dict | list) and kind not in ("value_error", "assertion_error"):
            shown = f" (got {_shown(value)})"
        if kind in ("tuple_type", "list_type") and loc:
            name = next((p for p in reversed(loc) if isinstance(p, str)), "")
            if name in _SHAPES:
                msg = f"expected {_SHAPES[name]}"
        if kind == "literal_error" and loc == ("schema_version",):
            msg = (
                f"unsupported schema version; this robosquad reads schema_version: {SCHEMA_VERSION}"
            )
        named = _FIELD_PREFIX.match(msg) if kind == "value_error" else None
        if not path:
            problems.append(f"{msg}{shown}")
        elif named:  # a model validator that names its own field, relative or absolute
            head = re.split(r"[.\[]", msg, maxsplit=1)[0]
            root_field = re.split(r"[.\[]", path, maxsplit=1)[0]
            problems.append(msg if head == root_field else f"{path}.{msg}")
        else:
            problems.append(f"{path}: {msg}{shown}")
    return problems


def check_finite(data: Any, loc: tuple[Any, ...] = ()) -> list[str]:
    """NaN and inf anywhere in the input are errors (YAML spells them .nan and .inf)."""
    out: list[str] = []
    if isinstance(data, float) and not math.isfinite(data):
        out.append(f"{format_loc(loc) or '<top>'}: expected a finite number (got {data!r})")
    elif isinstance(data, Mapping):
        for k, v in data.items():
            out += check_finite(v, (*loc, k))
    elif isinstance(data, list | tuple):
        for i, v in enumerate(data):
            out += check_finite(v, (*loc, i))
    return out


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that rejects duplicate keys in a mapping (YAML would keep the last)."""


def _construct_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False):
    seen: dict[Any, Any] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            dup = key in seen
        except TypeError:
            dup = False
        if dup:
            raise yaml.constructor.ConstructorError(
                "while constructing a mapping",
                node.start_mark,
                f"duplicate key {key!r}",
                key_node.start_mark,
            )
        seen[key] = True
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def read_yaml(path: str | os.PathLike[str]) -> Any:
    """Parse a YAML file; :class:`ScenarioError` for a missing/unreadable file or bad YAML."""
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
        return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        where = ""
        mark = getattr(exc, "problem_mark", None)
        if mark is not None:
            where = f" at line {mark.line + 1}, column {mark.column + 1}"
        problem = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError(str(p), [f"not valid YAML{where}: {problem}"]) from None


def _check_slots(sc: Scenario) -> list[str]:
    """Explicit ``formation.slots`` must agree with every follow record (to 1 mm)."""
    if sc.formation is None:
        return []
    import numpy as np

    from .formation import follow_offsets_consistent

    slots = np.array([sc.formation.slots[i] for i in sc.robot_ids], dtype=float)
    return [
        p + "; fix the record or formation.slots"
        for p in follow_offsets_consistent(sc, slots, tol=1e-3)
    ]


def validate_mapping(
    data: Any,
    source: str = "<mapping>",
    model: type[BaseModel] = Scenario,
    *,
    require_version: bool = False,
) -> Scenario:
    """Validate plain data (as read from YAML) into a :class:`Scenario`."""
    if not isinstance(data, Mapping):
        kind = "an empty document" if data is None else f"a YAML {type(data).__name__}"
        raise ScenarioError(
            source, [f"expected a mapping of scenario keys at the top level, got {kind}"]
        )
    bad_keys = [k for k in data if not isinstance(k, str)]
    if bad_keys:
        raise ScenarioError(source, [f"{bad_keys[0]!r}: top-level keys must be strings"])
    if require_version and "schema_version" not in data:
        raise ScenarioError(
            source,
            [f"schema_version: required in scenario files; add 'schema_version: {SCHEMA_VERSION}'"],
        )
    bad = check_finite(data)
    if bad:
        raise ScenarioError(source, bad)
    try:
        plain = expand_scenario(data)
    except ExpansionError as exc:
        raise ScenarioError(source, exc.problems) from None
    except (TypeError, ValueError, KeyError, IndexError, AttributeError) as exc:
        # a value of a template section has a shape no check above anticipated
        section = "formation/follow/path template"
        raise ScenarioError(
            source, [f"{section}: invalid value ({type(exc).__name__}: {exc})"]
        ) from None
    try:
        sc = model.model_validate(plain)
    except ValidationError as exc:
        raise ScenarioError(source, describe_errors(exc, model, plain)) from None
    if isinstance(sc, Scenario):
        slot_problems = _check_slots(sc)
        if slot_problems:
            raise ScenarioError(source, slot_problems)
    return sc  # type: ignore[return-value]


def load_scenario(
    source: str | os.PathLike[str] | Mapping[str, Any] | Scenario,
    *,
    require_version: bool | None = None,
) -> Scenario:
    """Return a validated :class:`Scenario` from a YAML file path or a plain mapping.

    ``schema_version`` is required in files and optional in mappings unless
    ``require_version`` says otherwise. Template sections are expanded. Raises
    :class:`ScenarioError` whose message names the source, each bad field's dotted
    path (``robots[3].follow[0].robot``), the value and what was expected.
    """
    if isinstance(source, Scenario):
        return source
    if isinstance(source, Mapping) or not isinstance(source, str | os.PathLike):
        # plain data (anything that is not a path) is checked as a document
        return validate_mapping(source, require_version=bool(require_version))
    data = read_yaml(source)
    need = True if require_version is None else require_version
    return validate_mapping(data, str(source), require_version=need)


# --------------------------------------------------------------------------- resolved form
def scenario_to_data(sc: Scenario) -> dict[str, Any]:
    """The fully resolved scenario as plain data (every default filled in, no templates)."""
    data = sc.model_dump(mode="json")
    if data.get("formation") and isinstance(data["formation"].get("slots"), dict):
        data["formation"]["slots"] = {int(k): v for k, v in data["formation"]["slots"].items()}
    return data


class _Dumper(yaml.SafeDumper):
    pass


def _short_lists(dumper: yaml.SafeDumper, data: list) -> yaml.Node:
    flow = len(data) <= 4 and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in data
    )
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_Dumper.add_representer(list, _short_lists)


def dump_scenario(sc: Scenario, header: str = "") -> str:
    """YAML text of the resolved scenario; loading it gives an equal scenario."""
    text = yaml.dump(scenario_to_data(sc), Dumper=_Dumper, sort_keys=False, width=100)
    if header:
        text = "".join(f"# {line}\n" for line in header.splitlines()) + text
    return text
