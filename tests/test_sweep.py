"""Sweep specs: expansion, seeds, validation errors, batching, store and exports."""

from __future__ import annotations

import csv
import io
import json
import sqlite3
import textwrap
from pathlib import Path

import pytest

from robosquad.api import simulate, with_overrides
from robosquad.cli import main as cli_main
from robosquad.sweep import (
    ResultStore,
    StoreError,
    SweepError,
    derive_seed,
    export_csv,
    export_parquet,
    load_sweep,
    make_batches,
    make_run_id,
    read_runs,
    run_batch,
    run_sweep,
    summarize,
)

D = "sensing.robot.distance_variance"
A = "sensing.robot.angle_variance"


def column_base(steps: int = 60) -> dict:
    return {
        "schema_version": 1,
        "name": "col3",
        "simulation": {"steps": steps},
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


def write_spec(tmp_path: Path, body: str, base: dict | None = None) -> Path:
    import yaml

    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base or column_base()))
    p = tmp_path / "spec.yaml"
    p.write_text(textwrap.dedent(body))
    return p


# --------------------------------------------------------------------------- expansion
def test_grid_times_explicit_points_times_replicates(tmp_path):
    spec = write_spec(
        tmp_path,
        f"""
        name: t
        base: base.yaml
        grid:
          {D}: [0.0, 0.01]
          {A}: {{start: 0.0, stop: 0.1, num: 3}}
        runs:
          - {{controller.prediction: true}}
          - {{controller.prediction: false}}
        replicates: 4
        base_seed: 7
        """,
    )
    sw = load_sweep(spec)
    assert len(sw.runs) == 2 * 3 * 2 * 4
    ids = [r.run_id for r in sw.runs]
    assert len(set(ids)) == len(ids)
    assert sw.spec.grid_values()[A] == [0.0, 0.05, 0.1]
    first = sw.runs[0]
    assert first.params == {"controller.prediction": True, D: 0.0, A: 0.0}
    assert first.run_id == make_run_id("base", first.params, 0)
    assert first.run_id == (
        "base|controller.prediction=true,sensing.robot.angle_variance=0.0,"
        "sensing.robot.distance_variance=0.0|r0"
    )
    # seeds: documented derivation, deterministic, distinct per run
    assert first.seed == derive_seed(7, first.run_id)
    assert len({r.seed for r in sw.runs}) == len(sw.runs)
    again = load_sweep(spec)
    assert [(r.run_id, r.seed) for r in again.runs] == [(r.run_id, r.seed) for r in sw.runs]
    # the default metrics always include E_ave
    assert sw.metrics[0] == "average_formation_error"


def test_run_ids_do_not_depend_on_grid_order_and_common_seeds(tmp_path):
    a = load_sweep({"base": column_base(), "grid": {D: [0.0, 0.1], A: [0.0]}, "replicates": 2})
    b = load_sweep({"base": column_base(), "grid": {A: [0.0], D: [0.1, 0.0]}, "replicates": 2})
    assert {(r.run_id, r.seed) for r in a.runs} == {(r.run_id, r.seed) for r in b.runs}
    c = load_sweep(
        {
            "bases": {"x": column_base(), "y": column_base(80)},
            "grid": {D: [0.0, 0.1]},
            "replicates": 3,
            "seed_scheme": "common",
            "base_seed": 5,
        }
    )
    by_rep: dict[int, set[int]] = {}
    for r in c.runs:
        by_rep.setdefault(r.replicate, set()).add(r.seed)
    assert all(len(s) == 1 for s in by_rep.values())  # same seed at every point and base
    assert len({next(iter(s)) for s in by_rep.values()}) == 3
    assert by_rep[0] == {derive_seed(5, "r0")}


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ("base: base.yaml\ngird: {}\n", "gird: unknown key; did you mean 'grid'?"),
        (
            "base: base.yaml\ngrid: {sensing.robot.distnce_variance: [0.1]}\n",
            "grid.sensing.robot.distnce_variance: sensing.robot.distnce_variance: unknown key",
        ),
        (
            f"base: base.yaml\ngrid: {{{D}: [0.1, -1.0]}}\n",
            f"grid.{D}: sensing.robot.distance_variance: ",
        ),
        (
            "base: base.yaml\nreplicates: 0\n",
            "replicates: expected a value greater than or equal to 1 (got 0)",
        ),
        (
            "base: base.yaml\nmetrics: [average_formation_error, speed]\n",
            "metrics[1]: unknown metric 'speed'",
        ),
        ("base: missing.yaml\n", "base: "),
        ("base: base.yaml\nbases: {a: base.yaml}\n", "give exactly one of 'base'"),
        (f"base: base.yaml\ngrid: {{{D}: []}}\n", f"grid.{D}: expected at least one value"),
        (f"base: base.yaml\ngrid: {{{D}: [0.1]}}\nruns: [{{{D}: 0.2}}]\n", "also in grid"),
        (
            "base: base.yaml\nruns: [{robots.7.pose: [0, 0, 0]}]\n",
            "runs[0].robots.7.pose: cannot apply override",
        ),
    ],
)
def test_validation_errors_name_file_and_field(tmp_path, body, needle):
    spec = write_spec(tmp_path, body)
    with pytest.raises(SweepError) as ei:
        load_sweep(spec)
    msg = str(ei.value)
    assert msg.startswith(f"{spec}: invalid sweep spec"), msg
    assert needle in msg, msg


def test_cli_exit_2_on_bad_spec_and_on_existing_results(tmp_path, capsys):
    bad = write_spec(tmp_path, "base: base.yaml\nreplicates: -3\n")
    assert cli_main(["sweep", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "replicates" in capsys.readouterr().err
    good = tmp_path / "good.yaml"
    good.write_text("base: base.yaml\nreplicates: 2\n")
    out = tmp_path / "o"
    assert cli_main(["sweep", str(good), "--out", str(out), "--workers", "1"]) == 0
    assert cli_main(["sweep", str(good), "--out", str(out), "--workers", "1"]) == 2
    assert "--resume" in capsys.readouterr().err
    assert cli_main(["sweep", str(good), "--out", str(out), "--workers", "1", "--resume"]) == 0
    assert cli_main(["sweep", str(good), "--out", str(out), "--executor", "ray"]) == 2
    assert cli_main(["results", str(tmp_path / "nowhere")]) == 2


def test_dry_run_runs_nothing(tmp_path, capsys):
    spec = write_spec(tmp_path, f"base: base.yaml\ngrid: {{{D}: [0.0, 0.1]}}\nreplicates: 3\n")
    assert cli_main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--dry-run"]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["runs"] == 6 and plan["to_run"] == 6 and plan["batches"] >= 1
    assert not (tmp_path / "o" / "results.sqlite").exists()


# --------------------------------------------------------------------------- batching
def test_noise_points_share_a_batch_and_match_lone_runs():
    sw = load_sweep(
        {
            "base": column_base(50),
            "grid": {D: [0.0, 0.02], A: [0.0, 0.05], "controller.prediction": [True, False]},
            "replicates": 2,
            "batch_size": 100,
        }
    )
    batches = make_batches(sw)
    assert len(batches) == 2  # one per prediction value; noise levels and seeds batched
    assert sorted(len(b) for b in batches) == [8, 8]
    rows = {r["run_id"]: r for b in batches for r in run_batch(b)}
    assert len(rows) == len(sw.runs)
    for run in sw.runs[::3]:
        lone = simulate(with_overrides(sw.scenarios["col3"], run.params), seed=run.seed)
        assert (
            rows[run.run_id]["average_formation_error"] == lone.metrics["average_formation_error"]
        )
        assert rows[run.run_id]["roughness"] == lone.metrics["roughness"]


def test_batch_size_and_worker_count_split_groups():
    sw = load_sweep(
        {
            "base": column_base(20),
            "grid": {D: [0.0, 0.01, 0.02]},
            "replicates": 30,
            "batch_size": 40,
        }
    )
    sizes = [len(b) for b in make_batches(sw)]
    assert sum(sizes) == 90 and max(sizes) <= 40 and len(sizes) == 3
    assert len(make_batches(sw, workers=2)) >= 3


def test_kernels_are_warmed_once_per_set_of_laws_before_a_pool_starts(monkeypatch):
    """One two-tick replica per set of control laws, in the parent, for a local pool
    only (and once per pool); a batch that fails there is left to its worker to report."""
    from concurrent.futures import Future

    import robosquad.study.run as study_run
    from robosquad.study import LocalExecutor, make_executor, warm_kernels

    sw = load_sweep({"base": column_base(20), "grid": {D: [0.0, 0.01]}, "replicates": 3,
                     "batch_size": 2})
    batches = make_batches(sw)
    assert len(batches) == 3
    calls = []

    def fake(scenario, seeds, *, steps):
        calls.append((scenario["controller"].get("law"), list(seeds), steps))
        raise RuntimeError("a scenario the engine refuses")

    monkeypatch.setattr(study_run, "simulate_batch", fake)
    # one worker runs in this process: no pool, nothing warmed ahead
    assert not isinstance(make_executor("local", 1), LocalExecutor)
    other = make_batches(sw)[0]
    other.scenario = {**other.scenario, "controller": {**other.scenario["controller"],
                                                       "law": "consensus"}}

    class Pool:  # a pool that runs nothing: what the executor sends before it
        def submit(self, fn, batch):
            done: Future = Future()
            done.set_result([])
            return done

    ex = LocalExecutor(2)
    ex._pool = Pool()  # type: ignore[assignment]
    assert len(list(ex.run(batches))) == 3
    assert len(list(ex.run([*batches, other]))) == 4  # the first set of laws not again
    assert calls == [(batches[0].scenario["controller"].get("law"),
                      [batches[0].runs[0]["seed"]], 2), ("consensus", [other.runs[0]["seed"]], 2)]
    assert warm_kernels([*batches, other]) == 2 and len(calls) == 4


# --------------------------------------------------------------------------- store, results
def test_store_never_duplicates(tmp_path):
    with ResultStore.in_dir(tmp_path, ["average_formation_error"]) as st:
        row = {
            "run_id": "a",
            "base": "b",
            "replicate": 0,
            "seed": 1,
            "params": "{}",
            "average_formation_error": 0.5,
        }
        assert st.insert([row]) == 1
        assert st.insert([row, {**row, "run_id": "c"}]) == 1
        assert st.count() == 2
    with pytest.raises(StoreError, match="lacks columns"):
        ResultStore.in_dir(tmp_path, ["average_formation_error", "roughness"])


def test_results_summary_and_exports(tmp_path, capsys):
    sw = load_sweep(
        {
            "base": column_base(40),
            "grid": {D: [0.0, 0.05]},
            "replicates": 3,
            "metrics": [
                "average_formation_error",
                "collisions.total",
                "formation_lost",
                "per_robot_formation_error",
            ],
        }
    )
    res = run_sweep(sw, tmp_path, workers=1)
    assert (res.new, res.skipped, res.total) == (6, 0, 6)
    cols = [
        r[1]
        for r in sqlite3.connect(tmp_path / "results.sqlite").execute("PRAGMA table_info(runs)")
    ]
    assert cols[:5] == ["run_id", "base", "replicate", "seed", "params"]
    assert {"average_formation_error", "collisions_total", "formation_lost"} <= set(cols)
    pcols, mcols, groups = summarize(tmp_path)
    assert pcols == [f"param:{D}"] and len(groups) == 2 and all(g["n"] == 3 for g in groups)
    assert groups[0]["average_formation_error"] > 0
    assert export_csv(tmp_path, tmp_path / "r.csv") == 6
    header = (tmp_path / "r.csv").read_text().splitlines()[0].split(",")
    assert header[:5] == ["run_id", "base", "replicate", "seed", f"param:{D}"]
    import pyarrow.parquet as pq

    assert export_parquet(tmp_path, tmp_path / "r.parquet") == 6
    t = pq.read_table(tmp_path / "r.parquet")
    assert t.num_rows == 6 and "average_formation_error" in t.column_names
    assert cli_main(["results", str(tmp_path), "--csv", str(tmp_path / "c2.csv")]) == 0
    out = capsys.readouterr().out
    assert "6 runs, 2 points" in out
    assert (tmp_path / "c2.csv").read_text() == (tmp_path / "r.csv").read_text()
    # the summary as CSV on stdout: every point, full column names, never cut to a width
    assert cli_main(["results", str(tmp_path), "--format", "csv"]) == 0
    rows = list(csv.reader(io.StringIO(capsys.readouterr().out)))
    assert rows[0][:3] == ["base", D, "n"]
    assert {"average_formation_error", "average_formation_error:std",
            "lost_fraction"} <= set(rows[0])
    assert len(rows) == 3 and [float(r[1]) for r in rows[1:]] == [0.0, 0.05]
    k = rows[0].index("average_formation_error")
    assert float(rows[1][k]) == pytest.approx(groups[0]["average_formation_error"], rel=1e-12)
    assert cli_main(["results", str(tmp_path), "--format", "xml"]) == 2


def test_shipped_example_specs_expand():
    root = Path(__file__).resolve().parents[1] / "examples" / "sweeps"
    specs = sorted(root.glob("*.yaml"))
    assert specs
    sizes = {p.name: len(load_sweep(p).runs) for p in specs}
    assert sizes["grid6_noise.yaml"] >= 50


def test_a_template_key_can_be_swept(tmp_path):
    """Overrides follow the one rule of --set: on the base's document as written, so a
    sweep over formation.count runs formations of that many robots."""
    sw = load_sweep({"base": "geese_v9", "grid": {"formation.count": [3, 5]}, "steps": 2,
                     "metrics": ["per_robot_formation_error"]})
    assert run_sweep(sw, tmp_path, workers=1).new == 2
    cols, rows = read_runs(tmp_path)
    sizes = {json.loads(r[cols.index("params")])["formation.count"]:
             len(json.loads(r[cols.index("per_robot_formation_error")])) for r in rows}
    assert sizes == {3: 3, 5: 5}
