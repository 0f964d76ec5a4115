"""What the command line writes: run folders replaced whole, locked against a second
writer, never left half-written by a kill; names printed literally; ``show``'s layout
framing; the version and the documented sample line."""

from __future__ import annotations

import fcntl
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

import robosquad as rs
from robosquad.cli import main
from robosquad.cli.plots import extent
from robosquad.scenario.obstacles import obstacle_polygons
from robosquad.scenario.paths import path_points

from .bounded import EXAMPLES, ROOT, SMALL, TIMEOUT, _limit_memory, clean_failure, cli


@pytest.mark.slow
def test_run_refuses_a_run_that_does_not_fit_and_touches_nothing(tmp_path):
    out = tmp_path / "out"
    err = clean_failure(cli("run", str(SMALL), "--out", str(out), "--max-memory", "10M"))
    assert "needs about" in err and "--max-memory" in err and "10.0 MiB" in err
    assert not out.exists()
    err = clean_failure(cli("run", str(SMALL), "--out", str(out), "--max-memory", "lots"))
    assert "--max-memory 'lots'" in err


def test_memory_estimate_grows_with_the_run():
    from robosquad.cli.outdir import parse_memory, run_memory_estimate

    small, big = run_memory_estimate(3, 100), run_memory_estimate(1_000_000, 600)
    assert small < 1024**3 < 100 * 1024**3 < big
    assert parse_memory("1.5G") == int(1.5 * 1024**3) and parse_memory("512MiB") == 512 * 1024**2


@pytest.mark.slow
def test_run_replaces_every_file_of_an_older_run(tmp_path):
    out = tmp_path / "out"
    assert cli("run", str(SMALL), "--out", str(out), "-q", "--steps", "5").returncode == 0
    assert (out / "snapshot.png").exists() and (out / "trajectory.csv").exists()
    (out / ".snapshot.abc123.png").write_bytes(b"left by a killed run")
    (out / ".run-stale").mkdir()
    proc = cli(
        "run",
        str(SMALL),
        "--out",
        str(out),
        "-q",
        "--steps",
        "6",
        "--no-snapshot",
        "--format",
        "parquet",
    )
    assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in out.iterdir() if p.name != ".robosquad.lock")
    assert names == ["metrics.json", "scenario.resolved.yaml", "trajectory.parquet"]
    assert json.loads((out / "metrics.json").read_text())["steps"] == 6


@pytest.mark.slow
def test_a_second_writer_is_locked_out(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    fd = os.open(out / ".robosquad.lock", os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        err = clean_failure(cli("run", str(SMALL), "--out", str(out), "--steps", "5"))
        assert "another robosquad run is writing there" in err
    finally:
        os.close(fd)
    assert cli("run", str(SMALL), "--out", str(out), "-q", "--steps", "5").returncode == 0


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_a_killed_run_leaves_no_partial_set(tmp_path, sig):
    out = tmp_path / "out"
    scenario = tmp_path / "long.yaml"
    data = yaml.safe_load(SMALL.read_text())
    data["simulation"]["steps"] = 200_000
    scenario.write_text(yaml.safe_dump(data))
    proc = subprocess.Popen(
        [sys.executable, "-m", "robosquad.cli", "run", str(scenario), "--out", str(out), "-q"],
        preexec_fn=_limit_memory,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while (
        not any(p.name.startswith(".run-") for p in out.glob(".*")) and time.monotonic() < deadline
    ):
        time.sleep(0.2)
    time.sleep(1.0)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    assert "Traceback" not in stderr
    left = sorted(p.name for p in out.iterdir())
    assert "metrics.json" not in left
    if sig == signal.SIGTERM:  # cleaned up on the way out
        assert left == [".robosquad.lock"]
    # the next run clears whatever a SIGKILL left, and completes the set
    assert cli("run", str(SMALL), "--out", str(out), "-q", "--steps", "5").returncode == 0
    assert not [p for p in out.iterdir() if p.name.startswith(".run-")]


@pytest.mark.slow
def test_output_names_are_printed_literally(tmp_path):
    out = tmp_path / "x[/]y"
    proc = cli("run", str(SMALL), "--out", str(out), "--steps", "5", "--no-snapshot")
    assert proc.returncode == 0, proc.stderr
    assert f"{out}/metrics.json" in proc.stdout


@pytest.mark.slow
def test_an_output_file_that_is_a_folder_is_a_clear_error(tmp_path):
    out = tmp_path / "out"
    (out / "trajectory.csv").mkdir(parents=True)
    err = clean_failure(cli("run", str(SMALL), "--out", str(out), "--steps", "5"))
    assert "trajectory.csv: is a folder" in err


def test_printed_text_has_no_control_characters():
    from robosquad.cli.common import printable

    assert printable("a\x1b[31mb\x07\rc\n") == "a\\x1b[31mb\\x07\\x0dc\n"


def _no_bigger_than(limit: int):
    def pre() -> None:
        _limit_memory()
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit: EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return pre


@pytest.mark.slow
def test_an_output_that_does_not_fit_is_exit_2_with_its_path(tmp_path):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("ROBOSQUAD_DEBUG", None)
    args = ["run", str(EXAMPLES / "fig10_column_prediction.yaml"), "--steps", "200",
            "--no-snapshot"]
    # the same run once without the limit, so that every kernel it needs is in the JIT
    # cache: the limit holds for each file the process writes, the cache's files as well
    # as the run's, and this test is about the run's
    assert main([*args, "--out", str(tmp_path / "unlimited")]) == 0
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "robosquad.cli", *args, "--out", str(out)],
        capture_output=True, text=True, timeout=TIMEOUT, preexec_fn=_no_bigger_than(20_000),
        env=env, cwd=ROOT)
    text = clean_failure(proc)
    assert f"--out {out / 'trajectory.csv'}: cannot write (File too large)" in text
    assert not (out / "metrics.json").exists()
    assert [p.name for p in out.iterdir() if not p.name.startswith(".")] == []


@pytest.mark.parametrize("err, why", [(28, "No space left on device"),
                                      (30, "Read-only file system")])
def test_a_full_disk_or_read_only_folder_is_exit_2_with_the_path(tmp_path, monkeypatch,
                                                                capsys, err, why):
    import robosquad.fileio as fileio
    from robosquad.cli import main

    real = fileio.tempfile.mkstemp

    def refuse(*a, **kw):
        if kw.get("suffix") == ".yaml":
            raise OSError(err, why)
        return real(*a, **kw)

    monkeypatch.setattr(fileio.tempfile, "mkstemp", refuse)
    out = tmp_path / "o"
    rc = main(["run", str(SMALL), "--out", str(out), "--steps", "3"])
    text = capsys.readouterr().err
    assert rc == 2, text
    assert f"--out {out / 'scenario.resolved.yaml'}: cannot write ({why})" in text
    assert "internal error" not in text


# --------------------------------------------------------------------------- show
def test_show_frames_obstacles_bounds_and_the_whole_leader_path(tmp_path):
    sc = rs.with_overrides("fig18_row_right_turn_obstacles", {"world.bounds": [-5, -30, 40, 8]})
    pose = np.array([r.pose[:2] for r in sc.robots], dtype=float)
    x0, y0, x1, y1 = extent(sc, pose)
    pts = [pose, *obstacle_polygons(sc), path_points(sc.robots[0].path, sc.robots[0].pose)]
    a = np.concatenate(pts)
    assert x0 <= a[:, 0].min() and a[:, 0].max() <= x1
    assert y0 <= a[:, 1].min() and a[:, 1].max() <= y1
    assert (x0, y0) <= (-5, -30) and (x1, y1) >= (40, 8)
    assert main(["show", "fig18_row_right_turn_obstacles", "-o", str(tmp_path / "l.png")]) == 0
    assert (tmp_path / "l.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# --------------------------------------------------------------------------- cli
def test_version(capsys):
    from importlib.metadata import version

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"robosquad {version('robosquad')}"


def test_cli_doc_sample_line_is_what_the_run_prints():

    doc = (Path(__file__).resolve().parents[1] / "docs" / "cli.md").read_text(encoding="utf-8")
    (line,) = [ln for ln in doc.splitlines() if ln.startswith("fig10_column_prediction: 3 robots")]
    m = rs.simulate("fig10_column_prediction").metrics
    assert f"E_ave = {m['average_formation_error']:.4f} m" in line
    assert f"collisions {m['collisions']['total']}," in line
