"""The benchmark's output format (figures are printed, never asserted)."""

from __future__ import annotations

import json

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


def test_lattice_team_gives_followers_two_leaders():
    sc = load_scenario(lattice_team(100, obstacles=20))
    followers = [r for r in sc.robots if r.follow]
    assert len(followers) == 99
    assert sum(len(r.follow) == 2 for r in followers) >= 97
    assert len(sc.world.obstacles) == 20
