"""Layers point one way: every import in the source tree obeys the rules of
``robosquad.api``'s docstring (scenario -> engine -> metrics -> api -> front ends)."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "robosquad"

BASE = {"scenario", "fileio", "examples"}
FRONT = {"cli", "sweep", "experiments", "viewer", "export", "compare", "design", "tune",
         "envs"}
#: package (first name under robosquad) -> packages it may import from
ALLOWED = {
    "scenario": {"fileio", "examples"},
    "fileio": set(),
    "examples": set(),
    "metrics": set(),
    # the tick contract (robosquad.law) sits below both; the engine imports no law
    "law": set(),
    "engine": BASE | {"law"},
    "controllers": BASE | {"engine", "law"},
    "reference": {"scenario"},
    "api": BASE | {"engine", "metrics", "controllers"},
    "sweep": BASE | {"api", "metrics", "controllers"},
    "experiments": BASE | {"api", "metrics", "controllers", "sweep"},
    "viewer": BASE | {"api", "metrics", "controllers"},
    "compare": BASE | {"api", "metrics", "controllers", "sweep"},
    "tune": BASE | {"api", "metrics", "controllers", "sweep"},
    "export": BASE | {"api", "metrics"},
    "design": BASE | {"api", "metrics", "controllers"},
    "envs": BASE | {"api", "metrics", "controllers"},
    "data": {"__init__", "envs"},  # the shipped example scripts, written as a user would
    "cli": BASE | {"api", "metrics", "controllers", "bench"} | FRONT,
    "bench": BASE | {"engine", "reference", "controllers"},  # measures the engine itself
    "__init__": {"api", "scenario", "engine"},
}
#: where any module of the package may be imported; elsewhere only the package itself
OPEN_PACKAGES = {"scenario", "fileio", "examples", "metrics"}
#: packages of one layer that may use each other's modules
SAME_LAYER = {frozenset({"engine", "controllers"})}


def _imports(path: Path):
    rel = path.relative_to(SRC.parent).with_suffix("").parts  # ("robosquad", "cli", "run")
    pkg = list(rel[:-1]) if path.name == "__init__.py" else list(rel[:-1])
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith("robosquad"):
                continue
            names = [a.name for a in node.names]
            if target == "robosquad":  # `from robosquad import bench`: the module itself
                for n in names:
                    if (SRC / f"{n}.py").exists() or (SRC / n).is_dir():
                        yield node.lineno, f"robosquad.{n}", []
                    else:
                        yield node.lineno, target, [n]
                continue
            yield node.lineno, target, names
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("robosquad"):
                    yield node.lineno, a.name, []


def _package(dotted: str) -> str:
    parts = dotted.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def test_every_import_follows_the_layer_rules():
    problems = []
    files = sorted(SRC.rglob("*.py"))
    assert len(files) > 50
    for f in files:
        rel = f.relative_to(SRC.parent).with_suffix("").parts
        me = rel[1] if len(rel) > 2 else rel[1].replace(".py", "")
        if len(rel) == 2:
            me = "__init__" if rel[1] == "__init__" else rel[1]
        for line, target, names in _imports(f):
            other = _package(target)
            if other == me:
                continue
            where = f"{f.relative_to(SRC.parent)}:{line} imports {target}"
            if other not in ALLOWED.get(me, set()):
                problems.append(f"{where}: {me} may not import {other}")
                continue
            private = [n for n in names if n.startswith("_")]
            if private:
                problems.append(f"{where}: private names {private} of another package")
            deep = len(target.split(".")) > 2
            if deep and other not in OPEN_PACKAGES and frozenset({me, other}) not in SAME_LAYER:
                problems.append(f"{where}: use the package robosquad.{other}, not its modules")
    assert not problems, "\n".join(problems)


def test_the_engine_imports_no_control_law():
    """The engine meets its laws through robosquad.law only (docs/architecture.md, "The
    tick contract"): no module of the engine imports robosquad.controllers, at the top
    or inside a function."""
    bad = [f"{f.relative_to(SRC.parent)}:{line} imports {target}"
           for f in sorted((SRC / "engine").rglob("*.py"))
           for line, target, _ in _imports(f) if _package(target) == "controllers"]
    assert not bad, "\n".join(bad)


def test_the_engine_imports_no_front_end():
    for f in sorted((SRC / "engine").rglob("*.py")) + sorted((SRC / "controllers").rglob("*.py")):
        for _, target, _ in _imports(f):
            assert _package(target) not in FRONT | {"api"}, (f, target)
