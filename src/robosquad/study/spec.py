"""Study specs: reading one, the scenarios it names, and checking its overrides.

Every study front end (sweep, compare, tune) reads its spec the same way: a YAML
file (or a mapping built in code) validated by its pydantic model, every problem
reported as a :class:`~.errors.SpecError` naming the file and the field path
(:func:`read_spec`). A scenario a spec names is a file relative to the spec's
folder, the name of a shipped example when no such file exists, or a mapping
(:func:`scenario_ref`, :func:`load_base`). An override a spec sets is checked by
building the scenario it gives (:func:`override_problem`): the one override rule
of :func:`robosquad.with_overrides`.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel

from ..api import check_controllers, with_overrides
from ..controllers import ControllerError
from ..examples import example_path
from ..scenario import Scenario, ScenarioError, load_scenario
from ..scenario.loader import read_yaml, validate_document
from ..scenario.overrides import OverrideError
from .errors import SpecError

__all__ = [
    "NAME",
    "PATH",
    "load_base",
    "override_problem",
    "parse_spec",
    "read_spec",
    "scenario_ref",
]

#: names of a study's scenarios, controllers and studies: they become run ids and file
#: names
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")
#: a dotted scenario path (``controller.max_force``)
PATH = re.compile(r"[A-Za-z0-9_\-]+(\.[A-Za-z0-9_\-]+)*")

M = TypeVar("M", bound=BaseModel)


def parse_spec(model: type[M], data: Any, source: str, error: type[SpecError]) -> M:
    """Validate plain data as ``model``; ``error(source, problems)`` if it is not one."""
    spec = validate_document(model, data)
    if isinstance(spec, list):
        raise error(source, spec)
    return spec


def read_spec(
    model: type[M],
    source: str | os.PathLike[str] | Mapping[str, Any],
    error: type[SpecError],
) -> tuple[M, str, Path]:
    """(spec, source label, folder that the spec's relative scenario files resolve
    against) of a YAML file or a mapping (label ``<spec>``, folder ``.``)."""
    if isinstance(source, Mapping):
        return parse_spec(model, source, "<spec>", error), "<spec>", Path(".")
    try:
        data = read_yaml(source)
    except ScenarioError as exc:
        raise error(str(source), exc.problems) from None
    return parse_spec(model, data, str(source), error), str(source), Path(source).parent


def scenario_ref(
    ref: str | Mapping[str, Any], root: str | os.PathLike[str]
) -> str | dict[str, Any]:
    """What a spec's scenario entry names: a mapping as it is; a path relative to
    ``root`` (the spec's folder), or, when no such file exists, the shipped example of
    that name; else the path, so that the error names it."""
    if not isinstance(ref, str):
        return dict(ref)
    p = Path(ref)
    if not p.is_absolute():
        p = Path(root) / p
    if p.exists():
        return str(p)
    found = example_path(ref)
    return str(found) if found is not None else str(p)


def load_base(
    ref: str | Mapping[str, Any],
    root: str | os.PathLike[str],
    where: str,
    source: str,
    error: type[SpecError],
) -> Scenario:
    """The scenario a spec's entry ``where`` names (:func:`scenario_ref`); a bad one is
    ``error(source, ["<where>: <problem>", ...])``."""
    try:
        return load_scenario(scenario_ref(ref, root))
    except ScenarioError as exc:
        raise error(source, [f"{where}: {line}" for line in str(exc).splitlines()]) from None


def override_problem(
    sc: Scenario, overrides: Mapping[str, Any], *, laws: bool = False
) -> str | None:
    """Why ``overrides`` do not give a valid scenario from ``sc`` (with ``laws``: one
    whose control laws accept it), or None when they do."""
    try:
        out = with_overrides(sc, overrides)
        if laws:
            check_controllers(out)
    except ScenarioError as exc:
        return "; ".join(exc.problems)
    except ControllerError as exc:
        return str(exc)
    except (OverrideError, KeyError, IndexError, ValueError, TypeError) as exc:
        return f"cannot apply override: {exc}"
    return None
