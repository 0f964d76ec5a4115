"""Commands run as a hostile input would run them: ``python -m robosquad.cli`` in a
subprocess under an address-space limit (``RLIMIT_AS``) and a wall-clock timeout, so
that a regression fails the test instead of taking the machine down; and the check that
a command failed as a user error (exit 2, a message, no traceback)."""

from __future__ import annotations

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
