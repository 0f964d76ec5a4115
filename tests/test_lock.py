"""`make` stops when an install took a package the lock does not pin (a dependency a new
release brought in, or an extra changed without `make lock`): requirements/check_pinned.py."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHECK = ROOT / "requirements" / "check_pinned.py"
LOCK = ROOT / "requirements" / "test.lock"


def _check(lock: Path, *extras: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(CHECK), str(lock), *extras],
                          capture_output=True, text=True, timeout=60)


def test_this_venv_is_the_lock():
    """The suite runs in the venv `make test` built from the lock: nothing unpinned."""
    proc = _check(LOCK, "test")
    assert proc.returncode == 0, proc.stderr


def test_a_package_missing_from_the_lock_or_at_another_version_is_named(tmp_path):
    lines = LOCK.read_text(encoding="utf-8").splitlines()
    assert any(ln.startswith("mypy==") for ln in lines)  # a test tool the extra pulls in
    bad = [ln for ln in lines if not ln.startswith("mypy==")]
    bad = ["numpy==0.0.1" if ln.startswith("numpy==") else ln for ln in bad]
    lock = tmp_path / "test.lock"
    lock.write_text("\n".join(bad) + "\n", encoding="utf-8")
    proc = _check(lock, "test")
    assert proc.returncode == 1
    assert "mypy==" in proc.stderr and "(lock: not listed)" in proc.stderr
    assert "(lock: 0.0.1)" in proc.stderr and "make lock" in proc.stderr
    # the core alone needs numpy but not mypy
    core = _check(lock)
    assert core.returncode == 1 and "numpy" in core.stderr and "mypy" not in core.stderr


def test_every_tool_of_the_test_extra_is_pinned_at_the_locks_version():
    """Whatever installs the test extra, with the lock or without, gets these tools."""
    import re
    import tomllib

    from packaging.requirements import Requirement

    def key(name: str) -> str:
        return re.sub(r"[-_.]+", "-", name).lower()

    locked = {key(n): v for n, _, v in (ln.partition("==") for ln in
              LOCK.read_text(encoding="utf-8").splitlines() if ln and not ln.startswith("#"))}
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"][
        "optional-dependencies"]
    tools = [Requirement(r) for r in extras["test"] if not r.startswith("robosquad")]
    assert {key(t.name) for t in tools} >= {"pytest", "ruff", "mypy", "playwright"}
    for req in tools:
        (spec,) = req.specifier  # one exact pin each
        assert spec.operator == "==", req
        assert locked[key(req.name)] == spec.version, req
