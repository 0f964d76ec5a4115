"""Commands run as a hostile input would run them: ``python -m robosquad.cli`` in a
subprocess under an address-space limit (``RLIMIT_AS``) and a wall-clock timeout, so
that a regression fails the test instead of taking the machine down; and the check that
a command failed as a user error (exit 2, a message, no traceback). Files that only the
Python API reads (checkpoints, policy files) go through :func:`loads`: a loader called
on each file in such a subprocess."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
#: address space a command may use (numba and matplotlib need about 1 GiB of it)
MEMORY_LIMIT = 2 * 1024**3
TIMEOUT = 120


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def cli(*args: str, timeout: float = TIMEOUT, **kw) -> subprocess.CompletedProcess[str]:
    """``python -m robosquad.cli ARGS`` bounded in memory and time."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("ROBOSQUAD_DEBUG", None)
    return subprocess.run(
        [sys.executable, "-m", "robosquad.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=_limit_memory,
        env=env,
        cwd=kw.pop("cwd", ROOT),
        **kw,
    )


#: what :func:`loads` runs: the loader named as ``module:attribute.path`` called on each
#: file given, one JSON line per file (the exception's class and message, or none)
_LOADS = """
import importlib, json, sys
module, _, attr = sys.argv[1].partition(":")
load = importlib.import_module(module)
for part in attr.split("."):
    load = getattr(load, part)
for path in sys.argv[2:]:
    try:
        load(path)
        out = {"error": None, "message": ""}
    except Exception as exc:  # a MemoryError too: reported, and the test fails on it
        out = {"error": type(exc).__name__, "message": str(exc)}
    print(json.dumps(out), flush=True)
"""


def loads(loader: str, *paths: str | os.PathLike[str], timeout: float = 60) -> list[dict]:
    """``loader`` (``"robosquad.engine.checkpoint:Checkpoint.load"``) called on each file
    in one subprocess under the memory limit and ``timeout``: per file, ``{"error": the
    exception's class name or None, "message": its text}``."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.run(
        [sys.executable, "-c", _LOADS, loader, *map(os.fspath, paths)],
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=_limit_memory,
        env=env,
        cwd=ROOT,
    )
    assert proc.returncode == 0, f"exit {proc.returncode}:\n{proc.stdout}{proc.stderr}"
    results = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert len(results) == len(paths), proc.stdout + proc.stderr
    return results


def clean_failure(proc: subprocess.CompletedProcess[str]) -> str:
    """The process failed as a user error: exit 2, a message, no traceback."""
    text = proc.stdout + proc.stderr
    assert proc.returncode == 2, f"exit {proc.returncode}:\n{text}"
    assert "Traceback" not in text and "internal error" not in text, text
    return proc.stderr


# --------------------------------------------------------------------------- run outputs
SMALL = EXAMPLES / "groupA_line3_L.yaml"


# --------------------------------------------------------------------------- the Python API
API_SCENARIO = EXAMPLES / "groupA_line3_L.yaml"
