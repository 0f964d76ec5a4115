"""The example scenarios shipped inside the package: one catalogue for every front end.

The package folder ``robosquad/data/examples`` is the source of truth; the
repository's top-level ``examples/`` is a symbolic link to it, so editable and
regular installs both find the files through :func:`examples_dir`.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import yaml

__all__ = ["Example", "example_path", "examples_dir", "list_examples"]


@dataclass(frozen=True)
class Example:
    name: str
    path: Path
    description: str  # the first line of its description (or its name)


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


def _example_files() -> list[Path]:
    root = examples_dir()
    if not root.is_dir():
        return []
    return [p for p in sorted(root.iterdir()) if p.suffix in (".yaml", ".yml") and p.is_file()]


def list_examples() -> list[Example]:
    """Every shipped example, sorted by name."""
    return [Example(p.stem, p, _summary(p)) for p in _example_files()]


def example_path(name: str) -> Path | None:
    """The path of the example called ``name`` (with or without ``.yaml``), or None.

    Matched against the folder's listing, never joined onto it, so a name with a path in
    it finds nothing; and no file is parsed (a run names its example on every start)."""
    stem = name[:-5] if name.endswith(".yaml") else name
    for path in _example_files():
        if path.stem == stem:
            return path
    return None
