"""Which scenarios the page may load: the shipped examples and the command-line file."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def shipped_examples() -> dict[str, Path]:
    """Name -> path of every example scenario shipped with the package."""
    try:  # the command line's listing helper, when it is there
        from ..cli import examples as cli_examples  # type: ignore[attr-defined]

        listing = getattr(cli_examples, "list_examples", None)
        if callable(listing):
            out = {}
            for item in listing():
                path = Path(getattr(item, "path", item))
                name = getattr(item, "name", None) or path.stem
                out[str(name)] = path
            if out:
                return dict(sorted(out.items()))
    except Exception:  # noqa: BLE001 - fall back to the package folder
        pass
    root = resources.files("robosquad") / "data" / "examples"
    out: dict[str, Path] = {}
    try:
        for entry in root.iterdir():
            if entry.name.endswith((".yaml", ".yml")):
                out[entry.name.rsplit(".", 1)[0]] = Path(str(entry))
    except (FileNotFoundError, NotADirectoryError):
        pass
    return dict(sorted(out.items()))
