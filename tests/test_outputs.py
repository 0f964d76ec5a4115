"""What a run's outputs say about it: the present/active masks in trajectory.csv and
the results, parquet types from a schema with the run's metadata, and each group's
E_ave in the summary line."""

from __future__ import annotations

import csv
import hashlib
from importlib.metadata import version

import numpy as np
import pytest
import yaml

import robosquad as rs
from robosquad.cli import main

LINE = {"mode": "speed-time", "segments": [{"speed": 0.2, "duration": 100}]}


def _events_scenario() -> dict:
    # robot 1 fails (stops) at 0.5 s, robot 2 vanishes at 1.0 s, robot 3 joins at 1.5 s
    return {
        "schema_version": 1, "simulation": {"steps": 25, "dt": 0.1},
        "robots": [
            {"id": 0, "pose": [0, 0, 0], "path": LINE},
            {"id": 1, "pose": [-1, 0, 0], "follow": [{"robot": 0, "distance": 1, "angle": 180}]},
            {"id": 2, "pose": [-2, 0, 0], "follow": [{"robot": 0, "distance": 2, "angle": 180}]},
            {"id": 3, "pose": [-3, 0, 0], "follow": [{"robot": 0, "distance": 3, "angle": 180}]},
        ],
        "events": [
            {"at": 0.5, "fail": {"robots": [1], "mode": "stop"}},
            {"at": 1.0, "fail": {"robots": [2], "mode": "vanish"}},
            {"at": 1.5, "join": {"robot": 3}},
        ],
    }


def test_present_and_active_follow_the_events_in_results_and_csv(tmp_path, capsys):
    res = rs.simulate(_events_scenario())
    # row k: the tick that ended at step k ran with the events due before it
    t = np.arange(res.steps + 1)
    np.testing.assert_array_equal(res.active[:, 1], t <= 5)
    np.testing.assert_array_equal(res.present[:, 1], np.ones_like(t, dtype=bool))
    np.testing.assert_array_equal(res.present[:, 2], t <= 10)
    np.testing.assert_array_equal(res.present[:, 3], t > 15)
    np.testing.assert_array_equal(res.active[:, 3], t > 15)
    np.testing.assert_array_equal(res.in_formation, res.present & res.active)
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(_events_scenario()))
    assert main(["run", str(f), "--out", str(tmp_path / "o"), "--no-snapshot", "-q"]) == 0
    with open(tmp_path / "o" / "trajectory.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        k, i = int(r["step"]), int(r["robot"])
        assert int(r["present"]) == int(res.present[k, i]), r
        assert int(r["active"]) == int(res.active[k, i]), r


def test_parquet_types_come_from_the_schema_and_carry_the_run(tmp_path, capsys):
    pq = pytest.importorskip("pyarrow.parquet")
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(_events_scenario()))
    out = tmp_path / "o"
    assert main(["run", str(f), "--out", str(out), "--format", "parquet", "--no-snapshot",
                 "--seed", "7", "-q"]) == 0
    t = pq.read_table(out / "trajectory.parquet")
    kinds = {c: str(t.schema.field(c).type) for c in t.column_names}
    assert kinds["step"] == kinds["robot"] == "int64"
    assert kinds["present"] == kinds["active"] == "bool"
    assert kinds["x"] == kinds["left_wheel"] == "double"
    md = {k.decode(): v.decode() for k, v in t.schema.metadata.items()}
    assert md["robosquad.seed"] == "7" and md["robosquad.version"] == version("robosquad")
    text = md["robosquad.scenario"]
    assert "events:" in text and "seed: 7" in text
    again = rs.load_scenario(yaml.safe_load(text))
    digest = hashlib.sha256(again.model_dump_json().encode()).hexdigest()
    assert md["robosquad.scenario_digest"] == digest


def _two_groups() -> dict:
    return {
        "schema_version": 1, "simulation": {"steps": 60},
        "robots": [
            {"id": 0, "pose": [0, 0, 0], "path": LINE},
            {"id": 1, "pose": [-1, 0, 0], "follow": [{"robot": 0, "distance": 1, "angle": 180}]},
            {"id": 10, "pose": [0, 20, 0], "path": {"mode": "speed-time", "segments": [
                {"speed": 0.2, "turn_rate": 10, "duration": 100}]}},
            {"id": 11, "pose": [-1, 20, 0],
             "follow": [{"robot": 10, "distance": 1, "angle": 180}]},
        ],
    }


def test_the_summary_line_shows_each_groups_error(tmp_path, capsys):
    f = tmp_path / "g.yaml"
    f.write_text(yaml.safe_dump(_two_groups()))
    assert main(["run", str(f), "--out", str(tmp_path / "o"), "--no-snapshot"]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    m = rs.simulate(_two_groups()).metrics
    g = {x["leader"]: x["average_formation_error"] for x in m["groups"]}
    assert f"E_ave per group: group 0 {g[0]:.4f}, group 10 {g[10]:.4f} m" in line
    assert "E_ave = " not in line  # the team-wide figure mixes the groups' distance


def test_sweep_parquet_types_come_from_the_store_schema(tmp_path):
    pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    from robosquad.study import ResultStore
    from robosquad.sweep import export_parquet

    store = ResultStore.in_dir(tmp_path, ["average_formation_error", "formation_lost",
                                          "collisions.total"])
    store.conn.execute(
        "INSERT INTO runs (run_id, base, replicate, seed, params, average_formation_error, "
        "formation_lost, collisions_total) VALUES ('a', 'b', 0, 1, '{}', 0.5, NULL, 0)")
    store.conn.commit()
    store.conn.close()
    export_parquet(tmp_path, tmp_path / "r.parquet")
    t = pq.read_table(tmp_path / "r.parquet")
    assert str(t.schema.field("formation_lost").type) == "double"  # no run lost: still s
    assert str(t.schema.field("collisions_total").type) == "int64"
    assert t.column("formation_lost").to_pylist() == [None]


def test_sweep_parquet_parameter_types_come_from_the_scenario_schema(tmp_path):
    """Integral values of a float field, an all-None optional float and a template count:
    typed by the fields they override, not by what the runs happen to hold."""
    pytest.importorskip("pyarrow")
    import json

    import pyarrow.parquet as pq

    from robosquad.study import ResultStore
    from robosquad.sweep import export_parquet

    store = ResultStore.in_dir(tmp_path, ["average_formation_error"])
    for k, (dt, turn, count, pred) in enumerate([(1, None, 3, True), (2, None, 5, False)]):
        params = {"simulation.dt": dt, "controller.turn_length": turn,
                  "formation.count": count, "controller.prediction": pred,
                  "robots.0.pose": [0, 0, k]}
        store.conn.execute(
            "INSERT INTO runs (run_id, base, replicate, seed, params, average_formation_error) "
            "VALUES (?, 'b', 0, 1, ?, 0.5)", (f"r{k}", json.dumps(params)))
    store.conn.commit()
    store.conn.close()
    export_parquet(tmp_path, tmp_path / "r.parquet")
    t = pq.read_table(tmp_path / "r.parquet")
    kind = {f.name: str(f.type) for f in t.schema}
    assert kind["param:simulation.dt"] == "double"  # seconds, though both runs held 1 and 2
    assert kind["param:controller.turn_length"] == "double"  # all None: still metres
    assert kind["param:formation.count"] == "int64"
    assert kind["param:controller.prediction"] == "bool"
    assert kind["param:robots.0.pose"] == "string"  # a tuple: its JSON text
    assert t.column("param:simulation.dt").to_pylist() == [1.0, 2.0]
    assert t.column("param:controller.turn_length").to_pylist() == [None, None]
    assert t.column("param:robots.0.pose").to_pylist() == ["[0, 0, 0]", "[0, 0, 1]"]


def test_a_formation_event_to_a_leader_out_of_range_warns(tmp_path, capsys):
    import json

    d = {
        "schema_version": 1, "simulation": {"steps": 30},
        "sensing": {"robot": {"range": 5.0}},
        "robots": [
            {"id": 0, "pose": [0, 0, 0], "path": LINE},
            {"id": 1, "pose": [-1, 0, 0], "follow": [{"robot": 0, "distance": 1, "angle": 180}]},
            {"id": 2, "pose": [-2, 0, 0], "follow": [{"robot": 1, "distance": 1, "angle": 180}]},
            {"id": 9, "pose": [-40, 0, 0], "path": LINE},
        ],
        "events": [
            {"at": 1.0, "formation": {"follow": {2: [{"robot": 9, "distance": 1, "angle": 180}]}}},
            {"at": 2.0, "formation": {"follow": {2: [{"robot": 0, "distance": 2, "angle": 180}]}}},
        ],
    }
    f = tmp_path / "e.yaml"
    f.write_text(yaml.safe_dump(d))
    assert main(["run", str(f), "--out", str(tmp_path / "o"), "--no-snapshot", "-q"]) == 0
    err = capsys.readouterr().err
    assert "events[0].formation.follow.2: at 1 s robot 2" in err and "range 5 m" in err
    assert "events[1]" not in err  # robot 0 is 2 m away: in range
    doc = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert [w for w in doc["warnings"] if w.startswith("events[0].formation")]
