"""A sweep killed with SIGKILL mid-way and resumed loses nothing and duplicates nothing."""

from __future__ import annotations

import sqlite3
import sys
from pathlib import Path

import pytest
import yaml

from robosquad.sweep import load_sweep, read_runs, run_sweep

from .helpers import kill_mid_run

pytestmark = pytest.mark.slow  # `make test-fast` leaves these out

D = "sensing.robot.distance_variance"


def _spec(tmp_path: Path) -> Path:
    base = {
        "schema_version": 1,
        "name": "col3",
        "simulation": {"steps": 1000},  # a batch takes a good fraction of a second
        "robots": [
            {
                "id": 0,
                "pose": [0, 0, 0],
                "path": {"mode": "speed-time", "segments": [{"speed": 0.3, "duration": 100}]},
            },
            {"id": 1, "pose": [-1, 0, 0], "follow": [{"robot": 0, "distance": 1, "angle": 180}]},
            {"id": 2, "pose": [-2, 0, 0], "follow": [{"robot": 1, "distance": 1, "angle": 180}]},
        ],
    }
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    spec = {
        "name": "killme",
        "base": "base.yaml",
        "grid": {D: [0.0, 0.01, 0.02, 0.03], "controller.prediction": [True, False]},
        "replicates": 5,
        "batch_size": 2,  # 20 small batches: the kill lands between commits
    }
    p = tmp_path / "spec.yaml"
    p.write_text(yaml.safe_dump(spec))
    return p


def _count(db: Path) -> int:
    try:
        con = sqlite3.connect(db, timeout=5)
        try:
            return int(con.execute("SELECT COUNT(*) FROM runs").fetchone()[0])
        finally:
            con.close()
    except sqlite3.OperationalError:
        return 0


def test_sigkill_then_resume_equals_uninterrupted(tmp_path):
    spec = _spec(tmp_path)
    total = len(load_sweep(spec).runs)
    assert total == 40
    killed = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "robosquad.cli",
        "sweep",
        str(spec),
        "--out",
        str(killed),
        "--workers",
        "1",
    ]
    stored = kill_mid_run(cmd, killed / "results.sqlite", _count, 4, "sweep", 90.0)
    assert 4 <= stored < total  # killed mid-way; what was committed is there
    assert stored % 2 == 0  # whole batches only

    res = run_sweep(load_sweep(spec), killed, workers=1, resume=True)
    assert res.skipped == stored and res.new == total - stored
    again = run_sweep(load_sweep(spec), killed, workers=1, resume=True)
    assert again.new == 0 and again.skipped == total

    clean = tmp_path / "clean"
    run_sweep(load_sweep(spec), clean, workers=1)
    cols_k, rows_k = read_runs(killed)
    cols_c, rows_c = read_runs(clean)
    assert cols_k == cols_c
    assert len(rows_k) == total and len({r[0] for r in rows_k}) == total
    assert rows_k == rows_c  # same ids, seeds, params and bit-identical metrics
