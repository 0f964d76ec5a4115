"""Layers point one way: every import in the source tree obeys the rules of
``robosquad.api``'s docstring (scenario -> engine -> metrics -> api -> front ends)."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "robosquad"

#: below every layer: the standard library and numba only (docs/architecture.md)
BOTTOM = {"fileio", "compiling", "forking"}
BASE = {"scenario", "examples"} | BOTTOM
FRONT = {"cli", "sweep", "experiments", "viewer", "export", "compare", "design", "tune",
         "envs", "study"}
#: package (first name under robosquad) -> packages it may import from
ALLOWED = {
    "scenario": {"fileio", "examples"},
    "fileio": set(),
    "compiling": set(),
    "forking": set(),
    "examples": set(),
    "metrics": {"compiling"},
    # the tick contract (robosquad.law) sits below both; the engine imports no law
    "law": set(),
    "engine": BASE | {"law"},
    "controllers": BASE | {"engine", "law"},
    "reference": {"scenario"},
    "api": BASE | {"engine", "metrics", "controllers"},
    "study": BASE | {"api", "metrics", "controllers"},  # the kit the study tools share
    "sweep": BASE | {"api", "metrics", "controllers", "study"},
    "experiments": BASE | {"api", "metrics", "controllers", "sweep", "study"},
    "viewer": BASE | {"api", "metrics", "controllers"},
    "compare": BASE | {"api", "metrics", "controllers", "sweep", "study", "tune"},  # --tune
    "tune": BASE | {"api", "metrics", "controllers", "study"},
    "export": BASE | {"api", "metrics"},
    "design": BASE | {"api", "metrics", "controllers"},
    "envs": BASE | {"api", "metrics", "controllers"},
    "data": {"__init__", "envs"},  # the shipped example scripts, written as a user would
    "cli": BASE | {"api", "metrics", "controllers", "bench"} | FRONT,
    # measures the engine itself, the API's batch call with its metrics, and the
    # learning environments over the API
    "bench": BASE | {"engine", "reference", "controllers", "api", "envs"},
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


# --------------------------------------------------------------------------- circles
#: circles between modules still to be removed, each by its files (dotted names under
#: robosquad); empty now, and it only shrinks: a circle not listed fails
KNOWN_CIRCLES: list[frozenset[str]] = []


def _module_of(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(rel[:-1] if rel[-1] == "__init__" else rel)


def _module_graph() -> dict[str, set[str]]:
    """Every module of the source tree -> the modules it imports, at the top, inside
    functions or for the type checker alike (``from pkg import sub`` imports the
    submodule ``pkg.sub``; ``from pkg import name`` the package)."""
    modules = {_module_of(f): f for f in sorted(SRC.rglob("*.py"))}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for m, f in modules.items():
        for _, target, names in _imports(f):
            subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in modules]
            for t in subs or [target]:
                if t in modules and t != m:
                    graph[m].add(t)
    return graph


def _circles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[frozenset[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(frozenset(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_sees_a_circle_through_a_function_local_import():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert _circles(graph) == [frozenset({"a", "b", "c"})]
    assert _circles({"a": {"b"}, "b": set()}) == []
    # the real tree's edges include imports inside functions and for the checker
    real = _module_graph()
    assert "robosquad.engine.kernels" in real["robosquad.engine.tick"]


def test_no_import_circle_between_modules():
    """No module imports itself back through others (docs/architecture.md): a circle
    ties its modules into one, whatever package they sit in."""
    circles = _circles(_module_graph())
    new = [sorted(c) for c in circles if c not in KNOWN_CIRCLES]
    assert not new, "import circles:\n" + "\n".join(" <-> ".join(c) for c in new)
    gone = [sorted(c) for c in KNOWN_CIRCLES if c not in circles]
    assert not gone, f"no longer circles, drop them from KNOWN_CIRCLES: {gone}"
