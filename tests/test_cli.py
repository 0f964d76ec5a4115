"""The command line through its real entry point: ``robosquad.cli.main`` in-process
(same code path as the console script) and, for a few cases, the installed script."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from robosquad.cli import COMMAND_MODULES, main
from robosquad.cli.common import atomic_write_text, atomic_write_with
from robosquad.examples import examples_dir, list_examples
from robosquad.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.yaml"))
ROBOSQUAD = Path(sys.executable).with_name("robosquad")
COLUMNS = "step,time,robot,x,y,theta,v,omega,left_wheel,right_wheel,present,active".split(",")
METRIC_KEYS = {
    "scenario",
    "seed",
    "steps",
    "dt",
    "robots",
    "robot_ids",
    "average_formation_error",
    "max_formation_error",
    "per_robot_formation_error",
    "leader_referenced_error",
    "roughness",
    "collisions",
    "formation_lost",
    "formation",
}


def run_ok(args: list[str], capsys) -> str:
    rc = main(args)
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    return captured.out


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open() as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


# --------------------------------------------------------------------------- examples
def test_examples_shipped_in_package_and_linked_at_root():
    assert len(EXAMPLES) >= 12
    pkg = examples_dir()
    assert pkg.is_dir() and pkg.parts[-3:] == ("robosquad", "data", "examples")
    assert (ROOT / "examples").resolve() == pkg.resolve()
    assert {e.name for e in list_examples()} == {p.stem for p in EXAMPLES}
    assert all(e.description for e in list_examples())


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_validates(path, capsys):
    out = run_ok(["validate", str(path)], capsys)
    assert f"{path}: ok" in out
    sc = load_scenario(path)
    assert sc.schema_version == 1 and sc.name == path.stem
    assert all(r.path is not None for r in sc.robots if not r.follow)


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs_short(path, tmp_path, capsys):
    steps = 10 if "swarm" in path.stem else 25
    out_dir = tmp_path / "out"
    run_ok(["run", str(path), "--out", str(out_dir), "--steps", str(steps), "-q"], capsys)
    doc = json.loads((out_dir / "metrics.json").read_text())
    assert METRIC_KEYS <= set(doc)
    n = doc["robots"]
    assert doc["steps"] == steps and len(doc["robot_ids"]) == n
    assert len(doc["per_robot_formation_error"]) == n
    assert set(doc["formation"]) == {str(i) for i in doc["robot_ids"]}
    assert np.allclose(np.mean(list(doc["formation"].values()), axis=0), 0.0, atol=1e-9)
    header, table = read_csv(out_dir / "trajectory.csv")
    assert header == COLUMNS and table.shape == ((steps + 1) * n, len(COLUMNS))
    assert (out_dir / "snapshot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    resolved = yaml.safe_load((out_dir / "scenario.resolved.yaml").read_text())
    assert resolved["simulation"]["steps"] == steps and "follow" not in resolved
    assert not list(out_dir.glob(".*tmp*"))  # no temporary files left behind


def test_full_length_prediction_removes_lag(tmp_path, capsys):
    """Figs. 9/10: without prediction the followers settle K_c * v = 0.6 m behind."""
    docs = {}
    for name in ("fig09_column_no_prediction", "fig10_column_prediction"):
        run_ok(["run", name, "--out", str(tmp_path / name), "-q"], capsys)
        docs[name] = json.loads((tmp_path / name / "metrics.json").read_text())
        assert docs[name]["steps"] == 600 and docs[name]["collisions"]["total"] == 0
    _, table = read_csv(tmp_path / "fig09_column_no_prediction" / "trajectory.csv")
    at = table[(table[:, 0] == 180)]  # 18 s: straight stretch, before the turn
    lead_x = at[at[:, 2] == 0][0, 3]
    follower_x = at[at[:, 2] == 1][0, 3]
    assert lead_x - follower_x == pytest.approx(1.0 + 0.6, abs=0.1)
    e9 = docs["fig09_column_no_prediction"]["average_formation_error"]
    e10 = docs["fig10_column_prediction"]["average_formation_error"]
    assert e10 < 0.5 * e9


def test_resolved_scenario_reruns_identically(tmp_path, capsys):
    first, second = tmp_path / "a", tmp_path / "b"
    run_ok(
        [
            "run",
            "fig18_row_right_turn_obstacles",
            "--out",
            str(first),
            "--steps",
            "120",
            "--seed",
            "7",
            "--set",
            "sensing.robot.distance_variance=0.0004",
            "--set",
            "actuator.motion_error=0.05",
            "-q",
        ],
        capsys,
    )
    run_ok(["run", str(first / "scenario.resolved.yaml"), "--out", str(second), "-q"], capsys)
    assert (first / "trajectory.csv").read_bytes() == (second / "trajectory.csv").read_bytes()
    m1 = json.loads((first / "metrics.json").read_text())
    m2 = json.loads((second / "metrics.json").read_text())
    assert m1["seed"] == m2["seed"] == 7 and m1["steps"] == m2["steps"] == 120
    for key in ("average_formation_error", "per_robot_formation_error", "roughness"):
        assert m1[key] == m2[key]
    # the noise is really on: a different seed gives a different trajectory
    run_ok(
        ["run", str(first / "scenario.resolved.yaml"), "--out", str(second), "--seed", "8", "-q"],
        capsys,
    )
    assert (first / "trajectory.csv").read_bytes() != (second / "trajectory.csv").read_bytes()
    # and the resolved file loads to the very same scenario object
    sc = load_scenario(first / "scenario.resolved.yaml")
    assert load_scenario(sc.model_dump(mode="json")) == sc


def test_csv_holds_exact_values_and_parquet_agrees(tmp_path, capsys):
    import pyarrow.parquet as pa

    out_dir = tmp_path / "o"
    run_ok(
        [
            "run",
            "fig05_triangle",
            "--out",
            str(out_dir),
            "--steps",
            "40",
            "--format",
            "both",
            "-q",
            "--no-snapshot",
        ],
        capsys,
    )
    assert not (out_dir / "snapshot.png").exists()
    header, table = read_csv(out_dir / "trajectory.csv")
    pq = pa.read_table(out_dir / "trajectory.parquet").to_pydict()
    assert list(pq) == COLUMNS
    np.testing.assert_array_equal(np.column_stack([pq[c] for c in COLUMNS]), table)
    assert set(pq["robot"]) == {1, 2, 3, 4, 5, 6}


def test_set_overrides_template_keys(tmp_path, capsys):
    out_dir = tmp_path / "o"
    run_ok(
        [
            "run",
            "geese_v9",
            "--out",
            str(out_dir),
            "--steps",
            "5",
            "--set",
            "formation.count=5",
            "--set",
            "controller.prediction=false",
            "-q",
        ],
        capsys,
    )
    doc = json.loads((out_dir / "metrics.json").read_text())
    assert doc["robots"] == 5
    assert doc["overrides"] == {
        "formation.count": 5,
        "controller.prediction": False,
        "simulation.steps": 5,
    }
    resolved = load_scenario(out_dir / "scenario.resolved.yaml")
    assert resolved.controller.prediction is False and len(resolved.robots) == 5


def test_run_prints_headline_and_files(tmp_path, capsys):
    out = run_ok(
        ["run", "groupA_line3_L", "--out", str(tmp_path), "--steps", "30", "--progress"], capsys
    )
    assert "E_ave = " in out and "3 robots, 30 steps" in out
    for name in ("metrics.json", "trajectory.csv", "snapshot.png", "scenario.resolved.yaml"):
        assert str(tmp_path / name) in out


def test_show_and_examples_and_demo(tmp_path, capsys):
    png = tmp_path / "layout.png"
    out = run_ok(["show", "fig05_triangle", "--out", str(png)], capsys)
    assert str(png) in out and png.read_bytes()[:4] == b"\x89PNG"
    listing = run_ok(["examples"], capsys)
    for ex in list_examples():
        assert ex.name in listing
    assert len([ln for ln in listing.splitlines() if ln.strip()]) >= len(EXAMPLES)
    paths = run_ok(["examples", "--paths"], capsys).split()
    assert all(Path(p).is_file() for p in paths) and len(paths) == len(EXAMPLES)
    demo = run_ok(["demo", "--out", str(tmp_path / "demo")], capsys)
    assert "E_ave =" in demo and str(tmp_path / "demo") in demo
    assert (tmp_path / "demo" / "metrics.json").exists()


def test_help_everywhere(capsys):
    assert main(["--help"]) == 0
    text = capsys.readouterr().out
    for cmd in ("run", "validate", "show", "examples", "bench", "demo"):
        assert cmd in text
        assert main([cmd, "--help"]) == 0
        assert "Usage" in capsys.readouterr().out
    assert "robosquad.cli.run" in COMMAND_MODULES


def test_atomic_writes_leave_nothing_on_failure(tmp_path):
    target = tmp_path / "metrics.json"
    atomic_write_text(target, "old")

    def broken(tmp: Path) -> None:
        tmp.write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        atomic_write_with(target, broken)
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.json"]


def test_console_script_end_to_end(tmp_path):
    """The installed ``robosquad`` script: run, then validate its resolved output."""
    out_dir = tmp_path / "o"
    proc = subprocess.run(
        [
            str(ROBOSQUAD),
            "run",
            str(ROOT / "examples" / "fig10_column_prediction.yaml"),
            "--out",
            str(out_dir),
            "--steps",
            "30",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "E_ave" in proc.stdout and "Traceback" not in proc.stderr
    assert json.loads((out_dir / "metrics.json").read_text())["steps"] == 30
    proc = subprocess.run(
        [str(ROBOSQUAD), "validate", str(out_dir / "scenario.resolved.yaml")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0 and ": ok" in proc.stdout
    proc = subprocess.run(
        [sys.executable, "-m", "robosquad.cli", "--help"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0 and "validate" in proc.stdout


def test_snapshot_steps_option(tmp_path, capsys):
    from robosquad.cli.run import parse_snapshots

    assert parse_snapshots("0,172,351,598", 600) == [0, 172, 351, 598]
    assert parse_snapshots("3", 600) == [0, 300, 600]
    assert parse_snapshots(None, 600) is None
    run_ok(
        [
            "run",
            "fig10_column_prediction",
            "--out",
            str(tmp_path),
            "--steps",
            "40",
            "--snapshots",
            "0,20,40",
            "-q",
        ],
        capsys,
    )
    assert (tmp_path / "snapshot.png").stat().st_size > 1000
    for bad, msg in (("0,41", "steps must lie in 0..40"), ("many", "expected a count")):
        rc = main(
            [
                "run",
                "fig10_column_prediction",
                "--out",
                str(tmp_path),
                "--steps",
                "40",
                "--snapshots",
                bad,
            ]
        )
        assert rc == 2 and msg in capsys.readouterr().err


def test_run_threads_gives_the_same_result_and_checks_its_value(tmp_path, capsys):
    docs = []
    for th in (1, 2):
        out = tmp_path / f"t{th}"
        assert main(["run", "fig18_row_right_turn_obstacles", "--out", str(out), "--steps",
                     "60", "--threads", str(th), "--no-snapshot", "-q"]) == 0
        docs.append((out / "trajectory.csv").read_text())
    assert docs[0] == docs[1]
    capsys.readouterr()
    rc = main(["run", "fig18_row_right_turn_obstacles", "--threads", "0", "--out",
               str(tmp_path / "bad")])
    assert rc == 2 and "--threads" in capsys.readouterr().err
