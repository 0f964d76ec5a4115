"""The type checker passes on the packages held to mypy's strict rules.

``[tool.mypy]`` in pyproject.toml names the checked packages (engine, scenario,
metrics, controllers) and turns mypy's strict flags on for them; the package ships
``py.typed``, so users' own type checkers rely on those annotations.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
STRICT = ("engine", "scenario", "metrics", "controllers")


def _mypy(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"), *args],
        cwd=cwd, capture_output=True, text=True, timeout=600,
    )


@pytest.mark.slow
def test_strict_packages_type_check():
    proc = _mypy()
    assert proc.returncode == 0, f"mypy found errors:\n{proc.stdout}{proc.stderr}"
    assert "Success" in proc.stdout


def test_strict_rules_apply_to_each_package(tmp_path):
    """An unannotated function in any strict package is an error; elsewhere it is not.

    Probe modules laid out as ``robosquad.<pkg>.probe`` in a scratch tree make the
    configuration's per-module sections apply to them as to the real modules."""
    top = tmp_path / "robosquad"
    files = []
    for pkg in (*STRICT, "cli"):
        d = top / pkg
        d.mkdir(parents=True)
        (d / "__init__.py").write_text("")
        (d / "probe.py").write_text("def untyped(x):\n    return x\n")
        files.append(str(d / "probe.py"))
    (top / "__init__.py").write_text("")
    proc = _mypy("--cache-dir", str(tmp_path / "cache"), "--no-site-packages", *files,
                 cwd=tmp_path)
    flagged = {
        line.split("/")[-2]
        for line in proc.stdout.splitlines()
        if "[no-untyped-def]" in line
    }
    assert flagged == set(STRICT), proc.stdout
