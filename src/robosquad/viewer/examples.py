"""Which scenarios the page may load: the shipped examples (and the command-line file)."""

from __future__ import annotations

from pathlib import Path

from ..examples import list_examples


def shipped_examples() -> dict[str, Path]:
    """Name -> path of every example scenario shipped with the package."""
    return {ex.name: ex.path for ex in list_examples()}
