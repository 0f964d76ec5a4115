"""Sweep specs, stores and processes as input: resume with other settings, the run-count
cap, broken results databases, and workers that exit with their parent."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from .bounded import SMALL, _limit_memory, clean_failure, cli


# --------------------------------------------------------------------------- sweeps
def _sweep_spec(
    tmp_path: Path, steps: int, base_seed: int = 0, replicates: int = 2, grid: dict | None = None
) -> Path:
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        yaml.safe_dump(
            {
                "name": "tiny",
                "base": "base.yaml",
                "grid": grid or {"sensing.robot.distance_variance": [0.0, 0.01]},
                "replicates": replicates,
                "base_seed": base_seed,
                "steps": steps,
            }
        )
    )
    return spec


@pytest.mark.slow
def test_resume_with_other_settings_is_refused(tmp_path):
    base = yaml.safe_load(SMALL.read_text())
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    out = tmp_path / "out"
    spec = _sweep_spec(tmp_path, steps=5)
    proc = cli("sweep", str(spec), "--out", str(out), "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    # more replicates with the same settings: a legitimate resume
    _sweep_spec(tmp_path, steps=5, replicates=3)
    proc = cli("sweep", str(spec), "--out", str(out), "--workers", "1", "--resume")
    assert proc.returncode == 0, proc.stderr
    _sweep_spec(tmp_path, steps=6, base_seed=1)
    err = clean_failure(cli("sweep", str(spec), "--out", str(out), "--workers", "1", "--resume"))
    assert "cannot resume" in err and "steps: 5 in the store, 6 now" in err
    assert "base_seed: 0 in the store, 1 now" in err
    _sweep_spec(tmp_path, steps=5)
    base["simulation"]["dt"] = 0.05
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    err = clean_failure(cli("sweep", str(spec), "--out", str(out), "--workers", "1", "--resume"))
    assert "base scenario 'base': its contents changed" in err


@pytest.mark.slow
def test_max_runs_raises_the_cap(tmp_path):
    (tmp_path / "base.yaml").write_text(SMALL.read_text())
    spec = _sweep_spec(tmp_path, steps=5, replicates=3)  # 6 runs
    err = clean_failure(
        cli("sweep", str(spec), "--out", str(tmp_path / "o"), "--dry-run", "--max-runs", "5")
    )
    assert "asks for 6 runs" in err and "limit of 5" in err
    proc = cli("sweep", str(spec), "--out", str(tmp_path / "o"), "--dry-run", "--max-runs", "6")
    assert proc.returncode == 0 and json.loads(proc.stdout)["runs"] == 6


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["garbage", "truncated", "foreign"])
def test_results_of_a_broken_database_is_a_clear_error(tmp_path, kind):
    db = tmp_path / "results.sqlite"
    if kind == "garbage":
        db.write_bytes(os.urandom(4096))
    else:
        conn = sqlite3.connect(db)
        table = "runs (run_id TEXT PRIMARY KEY, x REAL)" if kind == "truncated" else "other (a)"
        conn.execute(f"CREATE TABLE {table}")
        conn.executemany(
            f"INSERT INTO {table.split()[0]} VALUES (?{', ?' if kind == 'truncated' else ''})",
            [((str(i), 1.0) if kind == "truncated" else (i,)) for i in range(2000)],
        )
        conn.commit()
        conn.close()
        if kind == "truncated":
            data = db.read_bytes()
            db.write_bytes(data[: len(data) // 3])
    err = clean_failure(cli("results", str(tmp_path), timeout=60))
    assert str(db) in err


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_sweep_workers_exit_with_their_parent(tmp_path, sig):
    (tmp_path / "base.yaml").write_text(SMALL.read_text())
    # structural points run as separate batches, so both workers get one
    spec = _sweep_spec(
        tmp_path, steps=200_000, grid={"controller.max_force": [20.0, 22.0, 24.0, 26.0]}
    )
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "robosquad.cli",
            "sweep",
            str(spec),
            "--out",
            str(tmp_path / "o"),
            "--workers",
            "2",
        ],
        preexec_fn=_limit_memory,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 90
        kids: list[int] = []
        while time.monotonic() < deadline and len(kids) < 3:  # 2 workers + resource tracker
            time.sleep(0.5)
            kids = _children(proc.pid)
        assert len(kids) >= 2, "the pool never started"
        time.sleep(3.0)  # let the workers finish importing and start a batch
        proc.send_signal(sig)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and any(_alive(k) for k in kids):
            time.sleep(0.2)
        assert not [k for k in kids if _alive(k)], "orphaned workers"
    finally:
        with_kill = [k for k in _children(proc.pid) if _alive(k)]
        for k in with_kill:
            os.kill(k, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()
