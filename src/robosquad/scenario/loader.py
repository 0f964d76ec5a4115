"""Load and validate scenarios from YAML files or plain mappings.

Pipeline (:func:`load_scenario`): read the YAML (file errors, YAML syntax errors
with line and column) -> require a top-level mapping -> require ``schema_version``
(files only; mappings built in code may omit it) -> reject NaN/inf anywhere ->
validate the file as written and expand its template syntax (:mod:`.expand`) ->
validate the result against the :class:`~.model.Scenario` model -> check explicit
formation slots against the follow records.

Every failure raises :class:`ScenarioError`, whose message names the source (file),
then one line per problem: the field path (``robots[3].follow[0].robot``), what
was expected, the bad value, and for a misspelt key the closest valid one. One
formatter, :func:`describe_errors`, renders the pydantic errors of any model (the
file model, the scenario, sweep specs, viewer settings): it decodes each error
location by walking that model's annotations, so union tags are dropped, mapping
keys read ``.key`` and list positions ``[i]``, whatever the classes are called.

:func:`scenario_to_data` / :func:`dump_scenario` give the fully resolved scenario
(every default filled in) as plain data / YAML text that loads back to an equal
scenario.
"""

from __future__ import annotations

import contextlib
import copy
import difflib
import gc
import hashlib
import json
import math
import os
import re
import sys
import types
import typing
import weakref
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, TypeVar

import yaml
from pydantic import BaseModel, Tag, ValidationError
from pydantic.fields import FieldInfo

from ..examples import example_path, list_examples
from ..fileio import InputFileError, read_bounded
from .expand import ScenarioFile, expand_scenario
from .model import SCHEMA_VERSION, RobotTable, Scenario

M = TypeVar("M", bound=BaseModel)

__all__ = [
    "ScenarioError",
    "YAMLLimitError",
    "describe_errors",
    "dump_scenario",
    "format_loc",
    "load_scenario",
    "parse_yaml",
    "read_yaml",
    "resolve_scenario_path",
    "scenario_document",
    "scenario_to_data",
    "validate_mapping",
]

#: a validator's message that names its own field, relative to where it sits
#: (``hook: ...`` from the formation section) or from the top (``robots[3].path: ...``)
_FIELD_PREFIX = re.compile(r"^[A-Za-z_]\w*(\[\d+\]|\.\w+)*: ")

#: What a value of a fixed-length field looks like (shown when its shape is wrong),
#: by the name of the field that holds it.
_SHAPES = {
    "pose": "[x (m), y (m), heading (deg)]",
    "to": "[x, y] in metres",
    "center": "[x, y] in metres",
    "origin": "[x, y] in metres",
    "slots": "[x, y] in metres",
    "bounds": "[xmin, ymin, xmax, ymax] in metres",
    "polygon": "a list of at least 3 [x, y] vertices in metres",
    "edges": "[follower, leader]",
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


# --------------------------------------------------------------------------- error locations
def _is_model(t: Any) -> bool:
    return isinstance(t, type) and issubclass(t, BaseModel)


def _is_union(t: Any) -> bool:
    return typing.get_origin(t) in (typing.Union, types.UnionType)


def _strip(t: Any) -> Any:
    """The annotation without ``Annotated`` metadata and ``| None``."""
    while True:
        if typing.get_origin(t) is typing.Annotated:
            t = typing.get_args(t)[0]
        elif _is_union(t):
            args = [a for a in typing.get_args(t) if a is not type(None)]
            if len(args) != 1:
                return t
            t = args[0]
        else:
            return t


def _tags(member: Any) -> set[Any]:
    """The names pydantic may give a union member in an error location: its ``Tag``,
    the values of its ``Literal`` fields (a discriminator), or its model's name."""
    tags: set[Any] = set()
    if typing.get_origin(member) is typing.Annotated:
        tags |= {m.tag for m in typing.get_args(member)[1:] if isinstance(m, Tag)}
    inner = _strip(member)
    if _is_model(inner):
        tags.add(inner.__name__)
        for f in inner.model_fields.values():
            if typing.get_origin(f.annotation) is Literal:
                tags |= set(typing.get_args(f.annotation))
    return tags


def _field(model: type[BaseModel], key: Any) -> tuple[str, FieldInfo] | None:
    for name, info in model.model_fields.items():
        if key in (info.alias, name):
            return name, info
    return None


def _keys(model: type[BaseModel]) -> list[str]:
    return [info.alias or name for name, info in model.model_fields.items()]


@dataclass
class _Where:
    """An error location decoded against the model: the file's path and the types there."""

    path: str = ""
    owner: type[BaseModel] | None = None  # the model of the last key on the way
    info: FieldInfo | None = None  # that key's field (None: not a field of the model)
    name: str = ""  # that key, as the file spells it
    target: Any = Any  # the annotation at the location
    key: bool = False  # the error is about a mapping's key, not its value


def _locate(root: type[BaseModel], loc: tuple[Any, ...]) -> _Where:
    """Walk ``loc`` through the annotations from ``root``.

    Union tags are dropped (they are not keys of the file), mapping keys are written
    ``.key`` and list or tuple positions ``[i]``.
    """
    w = _Where()
    t: Any = root
    key_type: Any = Any
    for part in loc:
        if part == "[key]":  # pydantic's marker after a mapping key that failed
            w.key, t = True, key_type
            continue
        t = _strip(t)
        if _is_union(t):
            hit = [m for m in typing.get_args(t) if part in _tags(m)]
            if hit:
                t = hit[0]
                continue
            t = Any
        if _is_model(t) and isinstance(part, str):
            found = _field(t, part)
            w.owner, w.name = t, part
            w.info = found[1] if found else None
            w.path += ("." if w.path else "") + part
            t = found[1].annotation if found else Any
            continue
        origin, args = typing.get_origin(t), typing.get_args(t)
        if origin in (dict, Mapping):
            w.path += f".{part}"
            key_type, t = (args[0], args[1]) if args else (Any, Any)
        elif origin is tuple and isinstance(part, int):
            w.path += f"[{part}]"
            if len(args) == 2 and args[1] is Ellipsis:
                t = args[0]
            else:
                t = args[part] if part < len(args) else Any
        elif isinstance(part, int):
            w.path += f"[{part}]"
            t = args[0] if origin in (list, set, frozenset) and args else Any
        else:
            w.path += ("." if w.path else "") + str(part)
            t = Any
    w.target = t
    return w


def _is_tuple(t: Any) -> bool:
    return typing.get_origin(_strip(t)) is tuple


def _member_tags(t: Any) -> list[str]:
    """Discriminator values of the members of the union at ``t`` (for 'expected one of')."""
    t = _strip(t)
    out: list[str] = []
    for m in typing.get_args(t) if _is_union(t) else ():
        inner = _strip(m)
        if _is_model(inner):
            for f in inner.model_fields.values():
                if typing.get_origin(f.annotation) is Literal:
                    out += [str(a) for a in typing.get_args(f.annotation)]
    return out


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _rephrase(msg: str) -> str:
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    for word in ("greater", "less"):
        msg = msg.replace(f"Input should be {word}", f"expected a value {word}")
    # the mapping a section should be, whatever model class pydantic names
    msg = re.sub(r"^Input should be a valid dictionary\b.*$", "expected a mapping", msg)
    if msg.startswith("Input should be "):
        msg = "expected " + msg[len("Input should be ") :]
    msg = msg.replace("List should have", "expected a list with")
    msg = msg.replace("Dictionary should have", "expected a mapping with")
    msg = msg.replace("Tuple should have", "expected")
    return re.sub(r" after validation, not (\d+)$", r" (got \1)", msg)


def _join(path: str, msg: str) -> str:
    """``path: msg``; a message that starts with a field path extends ``path``."""
    if not path:
        return msg
    if _FIELD_PREFIX.match(msg):
        head = re.split(r"[.\[:]", msg, maxsplit=1)[0]
        root_field = re.split(r"[.\[]", path, maxsplit=1)[0]
        return msg if head == root_field else f"{path}.{msg}"
    return f"{path}: {msg}"


def _describe(e: Any, root: type[BaseModel]) -> list[str]:
    loc = tuple(e["loc"])
    w = _locate(root, loc)
    path, kind, value = w.path, e["type"], e.get("input")
    ctx = e.get("ctx") or {}
    if "problems" in ctx:  # several located problems from one validator
        return [_join(path, p) for p in ctx["problems"]]
    if kind == "extra_forbidden":
        hint = ""
        if w.owner is not None:
            allowed = _keys(w.owner)
            close = difflib.get_close_matches(str(w.name), allowed, n=1)
            hint = (
                f"; did you mean '{close[0]}'?" if close else ""
            ) + f" (allowed: {', '.join(allowed)})"
        return [f"{path}: unknown key{hint}"]
    if kind == "union_tag_invalid":
        disc = str(ctx.get("discriminator", "")).strip("'")
        tag = ctx.get("tag", value)
        expected = [s.strip().strip("'") for s in str(ctx.get("expected_tags", "")).split(",")]
        close = difflib.get_close_matches(str(tag), expected, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        what = f"{w.name} {disc}" if w.name else disc
        return [
            _join(
                path,
                f"{disc}: unknown {what} {tag!r}{hint} (expected one of {', '.join(expected)})",
            )
        ]
    if kind == "union_tag_not_found":
        disc = str(ctx.get("discriminator", "")).strip("'")
        return [
            _join(path, f"{disc}: required (expected one of {', '.join(_member_tags(w.target))})")
        ]
    if kind == "variant_unknown":  # a callable discriminator found no variant
        if isinstance(value, Mapping):
            got = f"keys {', '.join(map(str, value))}" if value else "an empty mapping"
        else:
            got = _shown(value)
        return [_join(path, f"{e['msg']} (got {got})")]
    if kind == "missing":
        if loc and isinstance(loc[-1], int):
            parent = _locate(root, loc[:-1])
            want = _SHAPES.get(parent.name, "more values")
            return [f"{parent.path}: too few values; expected {want} (got {_shown(value)})"]
        what = f" ({w.info.description})" if w.info is not None and w.info.description else ""
        return [f"{path}: required field is missing{what}"]
    if kind == "too_long" and _is_tuple(w.target) and w.name in _SHAPES:
        return [f"{path}: too many values; expected {_SHAPES[w.name]} (got {_shown(value)})"]
    msg = _rephrase(e["msg"])
    shown = ""
    if not isinstance(value, dict | list) and kind not in ("value_error", "assertion_error"):
        shown = f" (got {_shown(value)})"
    elif kind.endswith("_type"):  # a whole section of the wrong kind: name the kind only
        shown = " (got a mapping)" if isinstance(value, dict) else " (got a list)"
    if kind in ("tuple_type", "list_type") and _is_tuple(w.target) and w.name in _SHAPES:
        msg = f"expected {_SHAPES[w.name]}"
    if kind == "literal_error" and loc == ("schema_version",):
        msg = f"unsupported schema version; this robosquad reads schema_version: {SCHEMA_VERSION}"
    if w.key:
        msg = f"invalid key; {msg}"
    if kind == "value_error":
        return [_join(path, msg)]
    return [f"{path}: {msg}{shown}" if path else f"{msg}{shown}"]


def describe_errors(err: ValidationError, root: type[BaseModel] = Scenario) -> list[str]:
    """One readable line per pydantic error of a ``root`` model: the field path as the
    file spells it, what was expected, the bad value, and for a misspelt key the
    closest valid one."""
    problems: list[str] = []
    for e in err.errors():
        problems += _describe(e, root)
    return problems


def validate_document(model: type[M], data: Any) -> M | list[str]:
    """``data`` (a document read from YAML, or a mapping) validated as ``model``: the
    model, or the problems as :func:`describe_errors` lines (top level not a mapping,
    NaN or inf anywhere, then pydantic's errors). For the spec files of the front ends
    (sweeps, comparisons, tuning), which wrap the lines in their own error type."""
    if not isinstance(data, Mapping):
        kind = "empty document" if data is None else type(data).__name__
        return [f"expected a mapping at the top level, got {kind}"]
    bad = check_finite(data)
    if bad:
        return bad
    try:
        return model.model_validate(dict(data))
    except ValidationError as exc:
        return describe_errors(exc, model)


def check_finite(data: Any, loc: tuple[Any, ...] = ()) -> list[str]:
    """NaN and inf anywhere in the input are errors (YAML spells them .nan and .inf)."""
    if not loc and not _any_nonfinite(data):
        return []  # the usual case, found without building every value's path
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


def _any_nonfinite(data: Any) -> bool:
    """Whether a NaN or inf is anywhere in ``data``: one pass over the containers, the
    usual text and numbers of a document passed over without a call each."""
    stack: list[Any] = [[data]]
    while stack:
        x = stack.pop()
        for v in x.values() if type(x) is dict else x:
            t = type(v)
            if t is str or t is int or t is bool or v is None:
                continue
            if t is float:
                if v - v != 0.0:  # inf - inf and nan - nan are nan; any finite x - x is 0
                    return True
            elif t is dict or t is list or t is tuple:
                stack.append(v)
            elif isinstance(v, float):
                if not math.isfinite(v):
                    return True
            elif isinstance(v, Mapping):
                stack.append(list(v.values()))
            elif isinstance(v, list | tuple):
                stack.append(v)
    return False


#: the most YAML nodes a document may hold, each alias counted at the full size of
#: what it repeats (so that a few hundred bytes of nested aliases cannot expand to
#: billions of values when the document is walked)
MAX_YAML_NODES = 2_000_000
#: the deepest nesting of mappings and lists in a document
MAX_YAML_DEPTH = 64

# --------------------------------------------------------------------------- YAML scalars
# The scalars of YAML 1.2's core schema, one set of rules for both readings below (the
# Python loader and the libyaml one): null is ``~``, ``null`` (three spellings) or
# nothing; booleans are only ``true`` and ``false`` (in any case); integers decimal
# (``017`` is 17), ``0o17`` or ``0x1F``; floats with a dot or an exponent (``1e3``,
# ``.5``, ``-2.5E-2``), ``.inf``, ``-.inf``, ``.nan``. Digits may be grouped with ``_``
# (``1_000``). Everything else is text: YAML 1.1's ``on``/``off``/``yes``/``no``,
# ``0b101``, ``1:30`` and dates, which PyYAML would read as booleans, numbers or dates.
# Merge keys (``<<: *defaults``) work as YAML 1.1 defines them.
_INT_RE = r"[-+]?[0-9][0-9_]*|0o[0-7][0-7_]*|0x[0-9a-fA-F][0-9a-fA-F_]*"
_FLOAT_RE = (r"[-+]?(?:\.[0-9][0-9_]*|[0-9][0-9_]*(?:\.[0-9_]*)?)(?:[eE][-+]?[0-9]+)?"
             r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN)")
_BOOL_RE = r"[Tt][Rr][Uu][Ee]|[Ff][Aa][Ll][Ss][Ee]"
_NULL_RE = r"~|null|Null|NULL|"
_INT = re.compile(_INT_RE)
_FLOAT = re.compile(_FLOAT_RE)
_NULLS = frozenset(("~", "null", "Null", "NULL", ""))


def _yaml_int(text: str) -> int:
    """An integer of the core schema (``_INT``) as a number."""
    digits = text.replace("_", "")
    if digits[:2] == "0o":
        return int(digits[2:], 8)
    if digits[:2] == "0x":
        return int(digits[2:], 16)
    return int(digits)  # decimal, leading zeros and all (ValueError past 4300 digits)


def _yaml_float(text: str) -> float:
    """A float of the core schema (``_FLOAT``) as a number."""
    digits = text.replace("_", "").lower()
    if digits.endswith("inf"):
        return -math.inf if digits[0] == "-" else math.inf
    if digits.endswith("nan"):
        return math.nan
    return float(digits)


class _Fallback(Exception):
    """The libyaml reading met what it leaves to the Python loader (its words, or the
    rarer parts of YAML: explicit tags, duplicate keys, self-referencing aliases)."""


_MERGE = object()


def _plain_scalar(text: str) -> Any:
    """What an untagged plain scalar means under the rules above."""
    first = text[:1]
    if first in _NUMBER_START:
        if _INT.fullmatch(text):
            return _yaml_int(text)
        if _FLOAT.fullmatch(text):
            return _yaml_float(text)
        return text
    if first in _BOOL_START:
        low = text.lower()
        if low == "true":
            return True
        if low == "false":
            return False
        return text
    if text in _NULLS:
        return None
    if text == "<<":
        return _MERGE
    return text


_NUMBER_START = frozenset("-+.0123456789")
_BOOL_START = frozenset("tTfF")


# --------------------------------------------------------------------------- the Python loader
class _LimitExceeded(yaml.composer.ComposerError):
    """A document over :data:`MAX_YAML_NODES` or :data:`MAX_YAML_DEPTH`, or with a
    self-referencing alias."""


class YAMLLimitError(ScenarioError):
    """YAML text refused for its size, depth or a self-referencing alias (not its syntax)."""


class _UniqueKeyLoader(yaml.SafeLoader):
    """The Python reading: PyYAML's SafeLoader with the scalars above, the limits of
    :data:`MAX_YAML_NODES` and :data:`MAX_YAML_DEPTH` checked while the document is
    composed (before any value is built), duplicate keys refused (YAML would keep the
    last). It gives the words for what the libyaml reading refuses or leaves to it."""

    def __init__(self, stream: Any) -> None:
        super().__init__(stream)
        self._depth = 0
        self._sizes: dict[int, int] = {}

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            target = self.anchors.get(event.anchor)
            if target is not None and id(target) not in self._sizes:
                raise _LimitExceeded(
                    None,
                    None,
                    f"alias *{event.anchor} refers to a node that contains it "
                    "(a self-referencing alias)",
                    event.start_mark,
                )
        self._depth += 1
        if self._depth > MAX_YAML_DEPTH:
            raise _LimitExceeded(
                None,
                None,
                f"mappings and lists nested deeper than {MAX_YAML_DEPTH} levels",
                self.peek_event().start_mark,
            )
        node = super().compose_node(parent, index)
        self._depth -= 1
        key = id(node)
        if key not in self._sizes:
            size = 1
            if isinstance(node, yaml.SequenceNode):
                size += sum(self._sizes[id(c)] for c in node.value)
            elif isinstance(node, yaml.MappingNode):
                size += sum(self._sizes[id(k)] + self._sizes[id(v)] for k, v in node.value)
            if size > MAX_YAML_NODES:
                raise _too_many(node.start_mark if node is not None else None)
            self._sizes[key] = size
        return node


def _too_many(mark: Any) -> _LimitExceeded:
    return _LimitExceeded(None, None, f"the document expands to more than {MAX_YAML_NODES} "
                          "values (counting each alias at the size of what it repeats)", mark)


def _construct_mapping(
    loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False
) -> dict[Any, Any]:
    seen: dict[Any, Any] = {}
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":
            continue  # merged keys may be overridden by the mapping's own
        key = loader.construct_object(key_node, deep=deep)
        try:
            dup = key in seen
        except TypeError:
            raise yaml.constructor.ConstructorError(
                "while constructing a mapping",
                node.start_mark,
                f"a key must be a scalar (text or number), got a {type(key).__name__}",
                key_node.start_mark,
            ) from None
        if dup:
            raise yaml.constructor.ConstructorError(
                "while constructing a mapping",
                node.start_mark,
                f"duplicate key {key!r}",
                key_node.start_mark,
            )
        seen[key] = True
    return loader.construct_mapping(node, deep=deep)


def _number_constructor(kind: str, pattern: re.Pattern[str], convert: Any) -> Any:
    def construct(loader: _UniqueKeyLoader, node: yaml.ScalarNode) -> Any:
        text = loader.construct_scalar(node)
        if not pattern.fullmatch(text):  # an explicit ``!!int`` or ``!!float`` tag
            raise yaml.constructor.ConstructorError(
                None, None, f"{text!r} is not {kind} (YAML 1.2 core schema)", node.start_mark)
        return convert(text)

    return construct


_TAG = "tag:yaml.org,2002:"
_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_UniqueKeyLoader.add_constructor(_TAG + "int", _number_constructor("an integer", _INT, _yaml_int))
_UniqueKeyLoader.add_constructor(_TAG + "float", _number_constructor("a float", _FLOAT,
                                                                     _yaml_float))
# the implicit resolvers: the rules above, in place of PyYAML's YAML 1.1 ones
_UniqueKeyLoader.yaml_implicit_resolvers = {}
for _tag, _rx, _first in (
    ("bool", _BOOL_RE, "tTfF"),
    ("int", _INT_RE, "-+0123456789"),
    ("float", _FLOAT_RE, "-+.0123456789"),
    ("null", _NULL_RE, ["~", "n", "N", ""]),
    ("merge", "<<", "<"),
):
    _UniqueKeyLoader.add_implicit_resolver(_TAG + _tag, re.compile(rf"(?:{_rx})\Z"), list(_first))


# --------------------------------------------------------------------------- the libyaml reading
_CParser: Any = None
try:  # libyaml's parser, where PyYAML was built with it
    from yaml.cyaml import CParser as _CParser  # type: ignore[attr-defined]
except ImportError:  # pragma: no cover - PyYAML without libyaml
    pass

#: the tags the libyaml composer gives untagged nodes here (compared by identity): a
#: plain scalar (its meaning by the rules above), text, a collection
_PLAIN_TAG = "!robosquad:plain"
_TEXT_TAG = "!robosquad:text"
_COLLECTION_TAG = "!robosquad:collection"


if _CParser is not None:

    class _FastLoader(_CParser):  # type: ignore[misc]
        """libyaml's parser and composer (in C), with a resolver that only marks plain
        scalars, text and collections; :func:`_build` makes the values."""

        def resolve(self, kind: Any, value: Any, implicit: Any) -> str:
            if kind is yaml.ScalarNode:
                return _PLAIN_TAG if implicit[0] else _TEXT_TAG
            return _COLLECTION_TAG

        def descend_resolver(self, parent: Any, index: Any) -> None:
            pass

        def ascend_resolver(self) -> None:
            pass


def _build(root: yaml.Node, aliases: bool = True) -> Any:
    """The values of a document composed by libyaml, in one pass over its nodes: scalars
    by the rules above, mappings and lists as dicts and lists (an alias gives the same
    object, as PyYAML does), merge keys as YAML 1.1 defines them; the size limit with
    each alias counted at the size of what it repeats. :class:`_Fallback` for what the
    Python loader reads or words better (explicit tags, duplicate or non-scalar keys,
    a bad merge, nesting past the limit, a node that contains itself). ``aliases``
    false: the text has no ``*``, so no node is met twice."""
    done: dict[int, tuple[Any, int] | None] = {}  # a collection's id -> (value, size)
    known: dict[str, Any] = {}  # plain scalar text -> its value
    count = 0
    scalar_t, mapping_t = yaml.ScalarNode, yaml.MappingNode
    plain, text, collection = _PLAIN_TAG, _TEXT_TAG, _COLLECTION_TAG

    def build(node: yaml.Node, depth: int) -> Any:
        nonlocal count
        if type(node) is scalar_t:
            count += 1
            tag = node.tag
            if tag is plain:
                v = node.value
                try:
                    value = known[v]
                except KeyError:
                    value = known[v] = _plain_scalar(v)
                if value is _MERGE:
                    raise _Fallback  # a merge key where no merge may be
                return value
            if tag is text:
                return node.value
            raise _Fallback  # an explicit tag
        if aliases:
            key = id(node)
            if key in done:
                hit = done[key]
                if hit is None:
                    raise _Fallback  # a node that contains itself
                count += hit[1]
                return hit[0]
            done[key] = None
        if node.tag is not collection:
            raise _Fallback  # an explicit tag
        if node.value and depth >= MAX_YAML_DEPTH:
            raise _Fallback  # the Python loader names the place
        start = count
        count += 1
        below = depth + 1
        if type(node) is mapping_t:
            out: Any = {}
            merged: list[dict[Any, Any]] | None = None
            for kn, vn in node.value:
                # the key, a scalar (here, not through build: most of a document's scalars)
                if type(kn) is not scalar_t:
                    raise _Fallback
                count += 1
                if kn.tag is plain:
                    kv = kn.value
                    try:
                        k = known[kv]
                    except KeyError:
                        k = known[kv] = _plain_scalar(kv)
                    if k is _MERGE:
                        merged = _merge_layers(build(vn, below), merged)
                        continue
                elif kn.tag is text:
                    k = kn.value
                else:
                    raise _Fallback  # an explicit tag
                if k in out:
                    raise _Fallback  # a duplicate key: the Python loader says where
                # the value: a plain scalar met before, here; anything else through build
                if type(vn) is scalar_t and vn.tag is plain and vn.value in known:
                    count += 1
                    value = known[vn.value]
                    if value is _MERGE:
                        raise _Fallback  # a merge key where no merge may be
                    out[k] = value
                else:
                    out[k] = build(vn, below)
            if merged is not None:
                result: dict[Any, Any] = {}
                for layer in merged:
                    result.update(layer)
                result.update(out)
                out = result
        else:
            out = [build(c, below) for c in node.value]
        size = count - start
        if size > MAX_YAML_NODES:
            raise _too_many(node.start_mark)
        if aliases:
            done[id(node)] = (out, size)
        return out

    return build(root, 1)


def _merge_layers(value: Any, layers: list[dict[Any, Any]] | None) -> list[dict[Any, Any]]:
    """The mappings a merge key adds, in the order in which later ones win: YAML 1.1's
    ``<<: [a, b]`` takes a key from ``a`` before ``b``, and a mapping's own keys win."""
    out = layers if layers is not None else []
    if type(value) is dict:
        out.append(value)
    elif type(value) is list and all(type(v) is dict for v in value):
        out.extend(reversed(value))
    else:
        raise _Fallback  # the Python loader says what a merge takes
    return out


class _NotJson(Exception):
    pass


def _json_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out = dict(pairs)
    if len(out) != len(pairs):
        raise _NotJson  # a duplicate key: the YAML reading says which, and where
    return out


def _json_constant(name: str) -> Any:
    raise _NotJson  # NaN, Infinity: not JSON, and not numbers in YAML


def _within_limits(doc: Any) -> bool:
    """No more than MAX_YAML_NODES values nested no deeper than MAX_YAML_DEPTH (a JSON
    document has no aliases: each value counted once)."""
    count = 1  # each value counted from its container: a mapping's keys and values
    stack: list[tuple[Any, int]] = [(doc, 1)]
    while stack:
        node, depth = stack.pop()
        if type(node) is dict:
            count += 2 * len(node)
            children: Any = node.values()
        else:
            count += len(node)
            children = node
        if count > MAX_YAML_NODES or (children and depth >= MAX_YAML_DEPTH):
            return False
        stack.extend([(v, depth + 1) for v in children if type(v) is dict or type(v) is list])
    return count <= MAX_YAML_NODES


def _load_json(text: str) -> Any:
    """A document in JSON syntax, which YAML 1.2 reads the same way (its core schema's
    numbers, true/false, null and strings), read by the json module in a fraction of the
    YAML composer's time; _NotJson for anything else (duplicate keys, NaN, an integer
    too long to convert, nesting or size beyond the limits), which is then read as YAML
    for its words."""
    try:
        doc = json.loads(text, object_pairs_hook=_json_pairs, parse_constant=_json_constant)
    except (ValueError, RecursionError):
        raise _NotJson from None
    if not _within_limits(doc):
        raise _NotJson
    return doc


def _load_libyaml(text: str | bytes) -> Any:
    """The document through libyaml's composer and :func:`_build`; :class:`_Fallback`
    for anything the Python loader is to read or refuse."""
    loader = _FastLoader(text)
    try:
        node = loader.get_single_node()
        aliases = ("*" in text) if isinstance(text, str) else (b"*" in text)
        return None if node is None else _build(node, aliases)
    except _LimitExceeded:
        raise
    except (yaml.YAMLError, ValueError, RecursionError):
        raise _Fallback from None  # the Python loader's words (or its verdict)
    finally:
        loader.dispose()


def _load_python(text: str | bytes) -> Any:
    """The document through PyYAML's Python loader (the reference reading)."""
    return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass


def _load(text: str | bytes) -> Any:
    """The document: a JSON document through the json module; else through libyaml where
    it is installed (many times faster than the Python loader), with the Python
    loader's reading and messages for anything libyaml refuses or leaves to it."""
    if isinstance(text, str) and text.lstrip()[:1] in ("{", "["):
        try:
            return _load_json(text)
        except _NotJson:
            pass
    if _CParser is not None:
        try:
            return _load_libyaml(text)
        except _Fallback:
            pass
    return _load_python(text)


@contextlib.contextmanager
def _collector_paused() -> Iterator[None]:
    """Python's cycle collector off while a document is read and validated: it would
    walk every value built so far, again and again as the document grows (two thirds
    of the time of a large file); the plain data holds no cycles, and what garbage
    there is goes when the collector runs again."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def parse_yaml(text: str | bytes, source: str = "<text>") -> Any:
    """Parse YAML text with the limits and readings of :func:`read_yaml`."""
    try:
        with _collector_paused():
            return _load(text)
    except _LimitExceeded as exc:
        mark = exc.problem_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise YAMLLimitError(source, [f"not valid YAML{where}: {exc.problem}"]) from None
    except yaml.YAMLError as exc:
        where = ""
        mark = getattr(exc, "problem_mark", None)
        if mark is not None:
            where = f" at line {mark.line + 1}, column {mark.column + 1}"
        problem = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError(source, [f"not valid YAML{where}: {problem}"]) from None
    except ValueError:  # an integer longer than Python converts from text
        limit = sys.get_int_max_str_digits()
        raise ScenarioError(
            source, [f"not valid YAML: an integer with more than {limit} digits"]
        ) from None
    except RecursionError:  # pragma: no cover - the depth limit comes first
        raise ScenarioError(source, ["not valid YAML: nested too deeply"]) from None


def read_yaml(path: str | os.PathLike[str]) -> Any:
    """Parse a YAML file; :class:`ScenarioError` for a missing/unreadable file or bad YAML.

    At most :data:`~robosquad.fileio.MAX_INPUT_BYTES` are read, from a regular file
    only; a document may hold at most :data:`MAX_YAML_NODES` values (aliases counted
    at full size) nested at most :data:`MAX_YAML_DEPTH` deep.
    """
    p = Path(path)
    if p.is_dir():
        raise ScenarioError(str(p), ["expected a YAML file, got a directory"])
    try:
        raw = read_bounded(p)
    except InputFileError as exc:
        raise ScenarioError(str(p), [str(exc)]) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(str(p), [f"cannot read file: not UTF-8 text ({exc.reason})"]) from None
    return parse_yaml(text, str(p))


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


def _check_goal_paths(sc: Scenario) -> list[str]:
    """The goal leaders' first plans (a compile step, not part of the model's validation):
    a goal that no way leads to is reported by its field, as ``run`` would meet it."""

    if not sc.has_goal_paths():
        return []
    from .navigation import check_goal_paths  # shapely, only for goal paths

    return check_goal_paths(sc)


def validate_mapping(
    data: Any,
    source: str = "<mapping>",
    model: type[BaseModel] = Scenario,
    *,
    require_version: bool = False,
    owned: bool = False,
) -> Scenario:
    """Validate plain data (as read from YAML) into a :class:`Scenario`; ``owned``: the
    caller hands ``data`` over (nothing else holds or changes it), so it is kept as the
    scenario's document without a copy."""
    with _collector_paused():
        sc = _validate_mapping(data, source, model, require_version)
    if isinstance(sc, Scenario):
        plan_problems = _check_goal_paths(sc)  # planning, with the collector running
        if plan_problems:
            raise ScenarioError(source, plan_problems)
        with _collector_paused():
            _remember_document(sc, data if owned else plain_copy(data))
    return sc  # type: ignore[return-value]


def _validate_mapping(
    data: Any, source: str, model: type[BaseModel], require_version: bool
) -> BaseModel:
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
        plain = expand_scenario(data, arrays=True)
    except ValidationError as exc:
        raise ScenarioError(source, describe_errors(exc, ScenarioFile)) from None
    except (TypeError, ValueError, KeyError, IndexError, AttributeError) as exc:
        # a value of a template section has a shape no check above anticipated
        section = "formation/follow/path template"
        raise ScenarioError(
            source, [f"{section}: invalid value ({type(exc).__name__}: {exc})"]
        ) from None
    try:
        sc = model.model_validate(plain)
    except ValidationError as exc:
        raise ScenarioError(source, describe_errors(exc, model)) from None
    if isinstance(sc, Scenario):
        slot_problems = _check_slots(sc)
        if slot_problems:
            raise ScenarioError(source, slot_problems)
    return sc


def resolve_scenario_path(arg: str | os.PathLike[str]) -> Path:
    """A scenario file path, or the name of a shipped example (``fig10_column_prediction``,
    with or without ``.yaml``) when no file of that name exists; else a
    :class:`ScenarioError` that says so and names the closest example."""
    p = Path(arg)
    if p.exists():
        return p
    found = example_path(os.fspath(arg))
    if found is not None:
        return found
    names = [e.name for e in list_examples()]
    close = difflib.get_close_matches(Path(os.fspath(arg)).stem, names, n=1)
    hint = f"; did you mean the example '{close[0]}'?" if close else ""
    raise ScenarioError(str(p), [f"file not found (and no shipped example of that name){hint}"])


def load_scenario(
    source: str | os.PathLike[str] | Mapping[str, Any] | Scenario,
    *,
    require_version: bool | None = None,
) -> Scenario:
    """Return a validated :class:`Scenario` from a YAML file path, the name of a shipped
    example (``"fig10_column_prediction"``, see :func:`robosquad.examples.list_examples`)
    when no file of that name exists, or a plain mapping. A :class:`Scenario` is
    returned as it is.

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
    path = resolve_scenario_path(source)
    data = read_yaml(path)
    need = True if require_version is None else require_version
    return validate_mapping(data, str(path), require_version=need, owned=True)


# --------------------------------------------------------------------------- documents
#: id(scenario) -> (the document it was validated from, its snapshot then: _snapshot);
#: an entry goes when its scenario is collected
_DOCUMENTS: dict[int, tuple[dict[str, Any], tuple[bytes, Any]]] = {}


def plain_copy(data: Any) -> Any:
    """A deep copy of YAML-like data: mappings and lists copied, text, numbers, booleans
    and None shared (they cannot change), anything else through ``copy.deepcopy``.
    Several times faster than ``copy.deepcopy`` on a large document."""
    if isinstance(data, dict):
        return {k: plain_copy(v) for k, v in data.items()}
    if isinstance(data, list):
        return [plain_copy(v) for v in data]
    if data is None or type(data) in (str, int, float, bool):
        return data
    return copy.deepcopy(data)


def _remember_document(sc: Scenario, data: Mapping[str, Any]) -> None:
    """Keep ``data`` (not copied: the caller's own) as the document ``sc`` came from."""
    key = id(sc)
    _DOCUMENTS[key] = (dict(data), _snapshot(sc))
    weakref.finalize(sc, _DOCUMENTS.pop, key, None)


def _snapshot(sc: Scenario) -> tuple[bytes, RobotTable | None]:
    """What tells whether ``sc`` changed: a digest of its resolved data (its JSON text
    is made in pydantic's core, and a digest holds none of the document's objects);
    robots in array form (read-only) by their table itself."""
    if isinstance(sc.robots, RobotTable):
        text = sc.model_dump_json(exclude={"robots"})
        return hashlib.sha256(text.encode()).digest(), sc.robots
    return hashlib.sha256(sc.model_dump_json().encode()).digest(), None


def scenario_document(sc: Scenario) -> dict[str, Any]:
    """The document ``sc`` was validated from, as written (template sections not
    expanded), as a fresh copy; or, for a scenario built another way or changed since
    (its fields assigned), its resolved data (:func:`scenario_to_data`). Validating
    the result gives a scenario equal to ``sc``: overrides are set on it
    (:func:`robosquad.scenario.overrides.with_overrides`)."""
    entry = _DOCUMENTS.get(id(sc))
    if entry is not None and _unchanged(entry[1], _snapshot(sc)):
        return copy.deepcopy(entry[0])
    plain: dict[str, Any] = _strip_none(scenario_to_data(sc))
    return plain


def _unchanged(then: tuple[bytes, Any], now: tuple[bytes, Any]) -> bool:
    return then[0] == now[0] and then[1] is now[1]


def _strip_none(data: Any) -> Any:
    if isinstance(data, dict):
        return {k: _strip_none(v) for k, v in data.items() if v is not None}
    if isinstance(data, list):
        return [_strip_none(v) for v in data]
    return data


# --------------------------------------------------------------------------- resolved form
def scenario_to_data(sc: Scenario) -> dict[str, Any]:
    """The fully resolved scenario as plain data (every default filled in, no templates)."""
    data = sc.model_dump(mode="json")
    if data.get("formation") and isinstance(data["formation"].get("slots"), dict):
        data["formation"]["slots"] = {int(k): v for k, v in data["formation"]["slots"].items()}
    return data


class _Dumper(yaml.SafeDumper):
    pass


def _short_lists(dumper: yaml.SafeDumper, data: list[Any]) -> yaml.Node:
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
