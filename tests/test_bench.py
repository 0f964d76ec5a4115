"""The benchmark's output format (figures are printed, never asserted)."""

from __future__ import annotations

import json

import pytest

from robosquad.bench import lattice_team, main
from robosquad.scenario import load_scenario


def test_quick_benchmark_writes_the_documented_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["--quick", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert {"engine", "reference"} <= set(data)
    for row in data["engine"] + data["reference"]:
        assert {"robots", "replicas", "obstacles", "robot_steps_per_s"} <= set(row)
        assert row["robot_steps_per_s"] > 0
    assert {(r["robots"], r["obstacles"]) for r in data["engine"] if r["replicas"] == 1} >= {
        (10, 0), (10, 20), (100, 0), (100, 20), (1000, 0), (1000, 20)
    }
    assert "robot-steps/s" in capsys.readouterr().out
    batch = data["batch"]
    assert batch["replicas"] == 100 and batch["call_s"] > 0 and 0 <= batch["metrics_share"] < 1
    goal = data["goal_batch"]
    assert [(g["example"], g["replicas"]) for g in goal] == [("goal_grid6_field", 100),
                                                             ("goal_grid6_explore", 100)]
    assert all(g["us_per_replica_tick"] > 0 for g in goal)


def test_the_batch_row_alone(tmp_path, capsys):
    out = tmp_path / "batch.json"
    assert main(["--batch", "--quick", "--json", str(out)]) == 0
    batch = json.loads(out.read_text())["batch"]
    assert batch["replicas"] == 100 and batch["steps"] == 20 and batch["call_s"] > 0
    assert 0 <= batch["metrics_share_cpu"] < 1
    # the call cut in three at its own ticks: the parts are the call's
    assert batch["setup_s"] + batch["ticks_s"] + batch["results_s"] == pytest.approx(
        batch["call_s"])
    assert batch["setup_faults"] + batch["ticks_faults"] + batch["results_faults"] == (
        batch["call_faults"])
    assert 0 < batch["results_cpu_s"] and 0 < batch["results_share_cpu"] < 1
    assert batch["metrics_share_cpu"] == pytest.approx(batch["results_cpu_s"]
                                                       / batch["call_cpu_s"])
    assert batch["first_call_s"] > 0 and batch["gc_s"] >= 0
    assert batch["robot_steps_per_cpu_s"] == pytest.approx(6 * 100 * 20 / batch["call_cpu_s"])
    assert "simulate_batch(grid of 6, 100 seeds, steps=20)" in capsys.readouterr().out


def test_lattice_team_gives_followers_two_leaders():
    sc = load_scenario(lattice_team(100, obstacles=20))
    followers = [r for r in sc.robots if r.follow]
    assert len(followers) == 99
    assert sum(len(r.follow) == 2 for r in followers) >= 97
    assert len(sc.world.obstacles) == 20


def test_grid_team_is_the_lattice_from_the_grid_template():
    from robosquad.bench import grid_team

    sc = load_scenario(grid_team(150))
    assert len(sc.robots) == 150 and sc.formation is None
    followers = [r for r in sc.robots if r.follow]
    assert len(followers) == 149
    # 12 files of 13 ranks (6 in the last): a second leader within 1.25 x the first,
    # so the front rank (11 followers) and the first file (12) have one leader each
    assert sum(len(r.follow) == 2 for r in followers) == 149 - 11 - 12
    assert sc.sensing.robot.range == lattice_team(150)["sensing"]["robot"]["range"]


@pytest.mark.slow
def test_the_large_build_row_reports_its_stages(capsys):
    """The million-robot row's child process, at a size that takes seconds."""
    from robosquad.bench import million_row

    out = {"engine": []}
    row = million_row(out, 1, n=400)
    assert row["robots"] == 400 and out["engine"] == [row]
    assert row["build_s"] == pytest.approx(row["load_s"] + row["engine_s"])
    assert row["peak_rss_bytes"] > 0 and row["tick_s"] > 0 and row["tick_cpu_s"] >= 0
    assert row["build_cpu_s"] == pytest.approx(row["load_cpu_s"] + row["engine_cpu_s"])
    assert "grid template: load + validate" in capsys.readouterr().out


def test_the_large_rows_report_steady_ticks_and_the_first_ones_apart(capsys):
    """The N = 100,000 rows' function at a size that takes a second."""
    from robosquad.bench import large_rows

    out = {"engine": []}
    (row,) = large_rows(out, [1], repeats=2, n=300, steps=2)
    assert out["engine"] == [row] and row["robots"] == 300 and row["threads"] == 1
    assert row["robot_steps_per_s"] == pytest.approx(300 / row["tick_s"])
    assert row["tick_cpu_s"] > 0 and row["first_ticks_s"] > 0 and row["first_ticks_cpu_s"] > 0
    assert row["first_ticks_sys_s"] >= 0 and row["first_ticks_faults"] >= 0
    assert "steady ticks" in capsys.readouterr().out
