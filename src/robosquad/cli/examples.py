"""``robosquad examples``: the scenarios shipped inside the package.

The package folder ``robosquad/data/examples`` is the source of truth; the
repository's top-level ``examples/`` is a symbolic link to it, so editable and
regular installs both find the files through :func:`examples_dir`.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated

import typer
import yaml

from .common import out


@dataclass(frozen=True)
class Example:
    name: str
    path: Path
    description: str


def examples_dir() -> Path:
    """Folder of the shipped example scenarios."""
    return Path(str(resources.files("robosquad") / "data" / "examples"))


def _summary(path: Path) -> str:
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError):
        return "(unreadable)"
    if not isinstance(data, dict):
        return ""
    text = str(data.get("description") or data.get("name") or "").strip()
    return text.splitlines()[0] if text else ""


def list_examples() -> list[Example]:
    """Every shipped example, sorted by name."""
    root = examples_dir()
    if not root.is_dir():
        return []
    return [
        Example(p.stem, p, _summary(p))
        for p in sorted(root.iterdir())
        if p.suffix in (".yaml", ".yml") and p.is_file()
    ]


def example_path(name: str) -> Path | None:
    """The path of the example called ``name`` (with or without ``.yaml``), or None."""
    stem = name[:-5] if name.endswith(".yaml") else name
    for ex in list_examples():
        if ex.name == stem:
            return ex.path
    return None


def examples_command(
    paths: Annotated[bool, typer.Option("--paths", help="print the file paths instead")] = False,
) -> None:
    """List the shipped example scenarios, one line each (run one with `robosquad run NAME`)."""
    items = list_examples()
    if paths:
        for ex in items:
            out.print(str(ex.path), soft_wrap=True)
        return
    width = max((len(e.name) for e in items), default=0)
    for ex in items:
        out.print(f"{ex.name:<{width}}  {ex.description}", soft_wrap=True, markup=False)
    out.print(f"\n{len(items)} examples in {examples_dir()}", soft_wrap=True, markup=False)


def register(app: typer.Typer) -> None:
    app.command("examples")(examples_command)
