"""Fails when ``make`` installed a package at a version the lock does not name.

    python requirements/check_pinned.py requirements/test.lock [EXTRA ...]

``pip install -c LOCK`` pins only the packages the lock lists: a dependency that a
new release of a test tool brings in, or one added to pyproject.toml's extras without
``make lock``, would be installed at whatever release is newest, and a fresh clone
could break on it. So after each install the Makefile walks what robosquad with the
given extras requires (transitively, markers evaluated here) and stops, naming them,
on any such package the venv holds at another version than the lock's, or that the
lock does not list. Packages outside that set (``make test-learn``'s, say) are not
this install's and are left alone.
"""

from __future__ import annotations

import re
import sys
from importlib import metadata

try:
    from packaging.requirements import Requirement
except ImportError:  # the core alone may not bring packaging; pip always carries it
    from pip._vendor.packaging.requirements import Requirement  # type: ignore[no-redef]


def _name(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _lock(path: str) -> dict[str, str]:
    out = {}
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            line = line.strip()
            if line and not line.startswith("#"):
                name, _, version = line.partition("==")
                out[_name(name)] = version
    return out


def required(root: str, extras: list[str]) -> set[str]:
    """The distributions ``root[extras]`` needs, itself excluded, as installed."""
    seen: set[str] = set()
    todo = [(root, frozenset(extras))]
    done: set[tuple[str, frozenset[str]]] = set()
    while todo:
        dist, want = todo.pop()
        if (dist, want) in done:
            continue
        done.add((dist, want))
        for text in metadata.requires(dist) or []:
            req = Requirement(text)
            envs = [{"extra": e} for e in want] or [{"extra": ""}]
            if req.marker is not None and not any(req.marker.evaluate(e) for e in envs):
                continue
            name = _name(req.name)
            if name != _name(root):
                seen.add(name)
            todo.append((req.name, frozenset(req.extras)))
    return seen


def main(argv: list[str]) -> int:
    lock = _lock(argv[0])
    wrong = []
    for name in sorted(required("robosquad", argv[1:])):
        version = metadata.version(name)
        if lock.get(name) != version:
            wrong.append(f"{name}=={version} (lock: {lock.get(name, 'not listed')})")
    if wrong:
        print(f"{argv[0]}: installed at versions the lock does not name; run `make lock`, then "
              "`make clean test`, and commit the lock:\n  " + "\n  ".join(wrong), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
