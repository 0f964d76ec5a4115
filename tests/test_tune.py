"""robosquad tune: specs, the objective, optuna studies, resume, reports and the CLI."""

from __future__ import annotations

import csv
import json
import sqlite3
import sys
from pathlib import Path

import numpy as np
import optuna
import pytest
import yaml

import robosquad.tune.objective as objective_module
from robosquad.api import simulate, with_overrides
from robosquad.cli import main as cli_main
from robosquad.scenario import load_scenario
from robosquad.sweep import InlineExecutor, derive_seed
from robosquad.tune import (
    DB_NAME,
    TuneError,
    evaluate,
    load_tune,
    make_batches,
    run_tune,
    runs_per_trial,
    storage_url,
    trials_for_budget,
    tune_parameters,
)
from robosquad.tune.objective import collect

from .helpers import kill_mid_run

D, A = "sensing.robot.distance_variance", "sensing.robot.angle_variance"


def spec_data(**kw):
    data = {
        "name": "tiny",
        "scenarios": ["groupA_line3_L"],  # a shipped example, by name
        "overrides": {D: 0.01, A: 0.01},  # noise, so that the seeds matter
        "parameters": {
            "controller.max_force": {"low": 5, "high": 60},
            "controller.controlled_radius": {"low": 0.3, "high": 3.0, "log": True},
        },
        "objective": {"metric": "average_formation_error", "extras": {"roughness": 0.5}},
        "seeds": {"train": 2, "held_out": 2},
        "sampler": {"kind": "tpe", "seed": 3, "startup_trials": 2},
        "trials": 3,
        "steps": 120,
    }
    data.update(kw)
    return data


def write_spec(tmp_path: Path, name: str = "spec.yaml", **kw) -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(spec_data(**kw)))
    return p


def trials_of(out: Path, name: str = "tiny"):
    study = optuna.load_study(study_name=name, storage=storage_url(out))
    return study, [
        (t.number, t.state.name, dict(t.params), t.value) for t in study.get_trials()
    ]


def lone_score(plan, params, seed):
    """The objective at one seed, from lone `simulate` runs (not the batch path)."""
    obj = plan.spec.objective
    scores = []
    for sc in plan.scenarios.values():
        m = simulate(with_overrides(sc, params), seed=seed, steps=plan.spec.steps).metrics
        scores.append(m[obj.metric] + sum(w * m[k] for k, w in obj.extras.items()))
    return float(np.mean(scores))


# --------------------------------------------------------------------------- the CLI run
def test_tune_three_trials_two_seeds(tmp_path, capsys):
    spec = write_spec(tmp_path)
    out = tmp_path / "out"
    assert cli_main(["tune", str(spec), "--out", str(out), "--workers", "1"]) == 0
    plan = load_tune(spec)
    assert len(plan.train_seeds) == 2 and len(plan.held_out_seeds) == 2
    assert not set(plan.train_seeds) & set(plan.held_out_seeds)
    # the seeds of a count follow the documented derivation
    assert plan.train_seeds == [derive_seed(0, f"train/r{k}") for k in range(2)]
    assert plan.held_out_seeds == [derive_seed(0, f"held-out/r{k}") for k in range(2)]

    study, trials = trials_of(out)
    assert [t[1] for t in trials] == ["COMPLETE"] * 3
    for _, _, params, value in trials:
        assert 5 <= params["controller.max_force"] <= 60
        assert 0.3 <= params["controller.controlled_radius"] <= 3.0
        # each value is the mean over the training seeds of the lone runs' scores
        expect = np.mean([lone_score(plan, params, s) for s in plan.train_seeds])
        assert value == pytest.approx(expect, rel=1e-12, abs=1e-15)

    best = json.loads((out / "best.json").read_text())
    values = [t[3] for t in trials]
    assert best["best_trial"] == int(np.argmin(values))
    assert best["params"] == trials[best["best_trial"]][2]
    assert best["train"]["mean"] == pytest.approx(min(values), rel=1e-12)
    # held-out scores: lone runs at the held-out seeds, for the tuned and default values
    held = [lone_score(plan, best["params"], s) for s in plan.held_out_seeds]
    dflt = [lone_score(plan, {}, s) for s in plan.held_out_seeds]
    assert best["held_out"]["per_seed"] == pytest.approx(held, rel=1e-12)
    assert best["defaults_held_out"]["per_seed"] == pytest.approx(dflt, rel=1e-12)
    # the interval: a percentile bootstrap of the mean of two seeds' values a, b. A
    # resample's mean is a, (a + b) / 2 or b with chances 1/4, 1/2, 1/4, so of 2000
    # resamples about 500 are each end (never under 2.5 %): the 2.5 and 97.5
    # percentiles are min and max
    assert best["interval"]["resamples"] == 2000
    assert best["held_out"]["mean"] == pytest.approx(np.mean(held), rel=1e-12)
    assert best["held_out"]["lo"] == pytest.approx(min(held), rel=1e-12)
    assert best["held_out"]["hi"] == pytest.approx(max(held), rel=1e-12)

    rows = list(csv.DictReader((out / "trials.csv").open()))
    assert [int(r["number"]) for r in rows] == [0, 1, 2]
    assert [float(r["value"]) for r in rows] == values
    assert (out / "history.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (out / "report.md").read_text()
    assert f"number {best['best_trial']}" in report
    assert "held-out" in report and "history.png" in report

    # the tuned scenario holds the best values and `robosquad run` takes it
    tuned = out / "tuned" / "groupA_line3_L.yaml"
    sc = load_scenario(tuned)
    assert sc.controller.max_force == best["params"]["controller.max_force"]
    assert sc.controller.controlled_radius == best["params"]["controller.controlled_radius"]
    assert sc.sensing.robot.distance_variance == 0.01  # the spec's overrides are kept
    run_out = tmp_path / "run"
    assert cli_main(["run", str(tuned), "--out", str(run_out), "--steps", "120",
                     "--seed", str(plan.held_out_seeds[0]), "--no-snapshot", "-q"]) == 0
    m = json.loads((run_out / "metrics.json").read_text())
    lone = simulate(with_overrides(next(iter(plan.scenarios.values())), best["params"]),
                    seed=plan.held_out_seeds[0], steps=120).metrics
    assert m["average_formation_error"] == lone["average_formation_error"]


# --------------------------------------------------------------------------- determinism
def test_same_spec_same_trials_other_seed_other_trials(tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    plan = load_tune(spec_data(trials=4))
    run_tune(plan, a, workers=1, report=False)
    run_tune(plan, b, workers=1, report=False)
    run_tune(load_tune(spec_data(trials=4, sampler={"kind": "tpe", "seed": 4})), c,
             workers=1, report=False)
    assert trials_of(a)[1] == trials_of(b)[1]
    assert [t[2] for t in trials_of(a)[1]] != [t[2] for t in trials_of(c)[1]]


@pytest.mark.parametrize("kind", ["tpe", "cmaes"])
def test_interrupted_trial_is_rerun_with_its_parameters(tmp_path, monkeypatch, kind):
    """Ctrl-C in the middle of trial 3 leaves it RUNNING; --resume evaluates it again and
    the study ends with the trials (numbers, parameters, values) of an uninterrupted run."""
    data = spec_data(trials=9, steps=40,
                     sampler={"kind": kind, "seed": 5, "startup_trials": 1})
    clean, cut = tmp_path / "clean", tmp_path / "cut"
    run_tune(load_tune(data), clean, workers=1, report=False)

    real = objective_module.collect
    calls = {"n": 0}

    def interrupt_fourth(*args, **kw):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt
        return real(*args, **kw)

    monkeypatch.setattr(objective_module, "collect", interrupt_fourth)
    res = run_tune(load_tune(data), cut, workers=1, report=False)
    assert res.interrupted and res.trials == 3
    study, trials = trials_of(cut)
    assert [t[1] for t in trials] == ["COMPLETE"] * 3 + ["RUNNING"]
    monkeypatch.setattr(objective_module, "collect", real)
    res = run_tune(load_tune(data), cut, workers=1, resume=True, report=False)
    assert not res.interrupted and res.new == 6  # trial 3 again, then 4 .. 8
    assert trials_of(cut)[1] == trials_of(clean)[1]
    assert all(t[1] == "COMPLETE" for t in trials_of(clean)[1])


def test_resume_with_more_trials_keeps_the_first_ones(tmp_path):
    out = tmp_path / "o"
    run_tune(load_tune(spec_data(trials=2)), out, workers=1, report=False)
    first = trials_of(out)[1]
    res = run_tune(load_tune(spec_data(trials=4)), out, workers=1, resume=True, report=False)
    assert res.new == 2
    assert trials_of(out)[1][:2] == first
    ref = tmp_path / "ref"
    run_tune(load_tune(spec_data(trials=4)), ref, workers=1, report=False)
    assert trials_of(out)[1] == trials_of(ref)[1]


# --------------------------------------------------------------------------- objective
def test_row_order_and_chunking_do_not_change_the_value():
    plan = load_tune(spec_data(seeds={"train": 5, "held_out": 1}))
    params = {"controller.max_force": 30.0, "controller.controlled_radius": 1.5}
    seeds = plan.train_seeds
    one = make_batches(plan, params, seeds, workers=1)
    three = make_batches(plan, params, seeds, workers=3)
    assert [len(b) for b in one] == [5]
    assert sorted(len(b) for b in three) == [1, 2, 2]  # ceil(5 / 3) = 2 a batch
    with InlineExecutor() as ex:
        rows = [r for _, got in ex.run(three) for r in got]
        ev = evaluate(plan, params, seeds, ex)
    back = collect(plan, params, seeds, list(reversed(rows)))
    assert back.per_seed.tobytes() == ev.per_seed.tobytes()
    lone = [lone_score(plan, params, s) for s in seeds]
    assert ev.per_seed.tolist() == pytest.approx(lone, rel=1e-12)


def test_lost_and_unsettled_runs_count_as_numbers():
    plan = load_tune(spec_data(objective={
        "metric": "settling_time", "extras": {"formation_lost": 2.0}}))
    seeds = plan.train_seeds[:1]
    name = next(iter(plan.scenarios))
    # settling_time NULL (never settled) counts as the whole run: 120 ticks of 0.1 s
    row = {"run_id": f"{name}|r0", "settling_time": None, "formation_lost": 3.5}
    ev = collect(plan, {}, seeds, [row])
    assert ev.values[name]["settling_time"][0] == pytest.approx(12.0)
    assert ev.values[name]["formation_lost"][0] == 1.0  # lost: 1, whatever the time
    assert ev.score == pytest.approx(12.0 + 2.0)
    row = {"run_id": f"{name}|r0", "settling_time": 4.0, "formation_lost": None}
    assert collect(plan, {}, seeds, [row]).score == pytest.approx(4.0)


def test_int_parameters_are_whole_numbers(tmp_path):
    data = spec_data(parameters={"controller.avoid.max_force": {"low": 10, "high": 50,
                                                                  "type": "int"}})
    run_tune(load_tune(data), tmp_path, workers=1, report=False)
    for _, _, params, _ in trials_of(tmp_path)[1]:
        v = params["controller.avoid.max_force"]
        assert isinstance(v, int) and 10 <= v <= 50


def test_a_laws_parameter_block_can_be_tuned(tmp_path):
    data = spec_data(
        overrides={"controller.law": "consensus", D: 0.01},
        parameters={"controller.laws.consensus.gain": {"low": 0.2, "high": 2.0}},
        trials=2,
    )
    plan = load_tune(data)
    run_tune(plan, tmp_path, workers=1)
    best = json.loads((tmp_path / "best.json").read_text())
    sc = load_scenario(tmp_path / "tuned" / "groupA_line3_L.yaml")
    assert sc.controller.law == "consensus"
    assert sc.controller.laws["consensus"]["gain"] == best["params"][
        "controller.laws.consensus.gain"]


# --------------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    "change, needle",
    [
        ({"trails": 3}, "trails: unknown key; did you mean 'trials'?"),
        ({"parameters": {"controller.max_force": {"low": 9, "high": 5}}},
         "parameters.controller.max_force: expected low < high"),
        ({"parameters": {"controller.controlled_radius": {"low": 0, "high": 2, "log": True}}},
         "log: a log scale needs low > 0"),
        ({"parameters": {"controller.max_forse": {"low": 1, "high": 5}}},
         "parameters.controller.max_forse: controller.max_forse: unknown key; did you mean "
         "'max_force'?"),
        ({"parameters": {"controller.max_force": {"low": -1, "high": 5}}},
         "parameters.controller.max_force: controller.max_force: expected a value greater "
         "than 0"),
        ({"parameters": {"controller.laws.consensus.gain": {"low": 1, "high": 2}}},
         "no robot of scenario 'groupA_line3_L' runs law 'consensus'"),
        ({"objective": {"metric": "E_ave"}}, "objective.metric: unknown metric 'E_ave'"),
        ({"objective": {"extras": {"per_robot_formation_error": 1}}},
         "per_robot_formation_error: unknown metric"),
        ({"seeds": {"train": [1, 2], "held_out": [2, 3]}},
         "held_out: seeds [2] are also training seeds"),
        ({"sampler": {"kind": "grid"}}, "sampler.kind"),
        ({"scenarios": ["no_such_file.yaml"]}, "scenarios.no_such_file"),
        ({"overrides": {"controller.max_force": 3}},
         "overrides: ['controller.max_force'] are also tuned parameters"),
    ],
)
def test_bad_specs_name_the_file_and_field(tmp_path, capsys, change, needle):
    spec = write_spec(tmp_path, **change)
    with pytest.raises(TuneError) as exc:
        load_tune(spec)
    assert str(spec) in str(exc.value)
    assert needle in str(exc.value)
    assert cli_main(["tune", str(spec), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert needle in " ".join(err.split()) and "Traceback" not in err
    assert not (tmp_path / "o" / DB_NAME).exists()


def test_cli_refuses_a_stored_study_without_resume_and_another_spec(tmp_path, capsys):
    spec = write_spec(tmp_path, trials=1)
    out = tmp_path / "o"
    assert cli_main(["tune", str(spec), "--out", str(out), "--workers", "1"]) == 0
    assert cli_main(["tune", str(spec), "--out", str(out), "--workers", "1"]) == 2
    assert "pass --resume" in capsys.readouterr().err
    other = write_spec(tmp_path, "other.yaml", trials=1, steps=100)
    assert cli_main(["tune", str(other), "--out", str(out), "--resume"]) == 2
    assert "differs in steps" in capsys.readouterr().err
    assert cli_main(["tune", str(spec), "--out", str(out), "--executor", "mpi"]) == 2
    assert cli_main(["tune", str(spec), "--out", str(out), "--trials", "0"]) == 2
    capsys.readouterr()
    assert cli_main(["tune", str(spec), "--out", str(out), "--dry-run", "--trials", "5"]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["trials"] == 5 and plan["stored_trials"] == 1 and plan["runs_per_trial"] == 2


def test_shipped_example_spec_plans():
    root = Path(__file__).resolve().parents[1]
    plan = load_tune(root / "examples" / "tune" / "grid6_eight.yaml")
    assert plan.spec.trials >= 50
    assert set(plan.train_seeds).isdisjoint(plan.held_out_seeds)


# --------------------------------------------------------------------------- SIGKILL
def _complete(db: Path) -> int:
    try:
        con = sqlite3.connect(db, timeout=5)
        try:
            return int(con.execute(
                "SELECT COUNT(*) FROM trials WHERE state = 'COMPLETE'").fetchone()[0])
        finally:
            con.close()
    except sqlite3.OperationalError:  # not created yet
        return 0


@pytest.mark.slow
def test_sigkill_then_resume_gives_the_uninterrupted_trials(tmp_path):
    spec = write_spec(tmp_path, trials=8, steps=200)
    killed = tmp_path / "killed"
    cmd = [sys.executable, "-m", "robosquad.cli", "tune", str(spec), "--out", str(killed),
           "--workers", "1"]
    stored = kill_mid_run(cmd, killed / DB_NAME, _complete, 2, "study")
    assert 2 <= stored < 8
    assert cli_main(["tune", str(spec), "--out", str(killed), "--workers", "1",
                     "--resume"]) == 0
    clean = tmp_path / "clean"
    assert cli_main(["tune", str(spec), "--out", str(clean), "--workers", "1"]) == 0
    _, got = trials_of(killed)
    _, want = trials_of(clean)
    assert [t for t in got if t[1] == "COMPLETE"] == want
    assert (killed / "best.json").read_text() == (clean / "best.json").read_text()


# --------------------------------------------------------------------------- docs
ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "tuning.md"


def test_the_spec_reference_in_the_docs_validates():
    import re

    text = DOC.read_text(encoding="utf-8")
    block = next(b for b in re.findall(r"```yaml\n(.*?)```", text, flags=re.S)
                 if b.startswith("name:"))
    # the reference's scenario path is written as seen from examples/tune/
    plan = load_tune(yaml.safe_load(block), root=str(ROOT / "examples" / "tune"))
    assert list(plan.parameters) == ["controller.max_force", "controller.controlled_radius",
                                     "controller.avoid.max_force"]
    assert plan.parameters["controller.avoid.max_force"].type == "int"
    assert len(plan.train_seeds) == 6 and len(plan.held_out_seeds) == 16


@pytest.mark.slow
def test_the_python_example_in_the_docs_runs(tmp_path, monkeypatch):
    import re

    text = DOC.read_text(encoding="utf-8")
    block = re.findall(r"```python\n(.*?)```", text, flags=re.S)[0]
    block = block.replace('"out/tune_short"', repr(str(tmp_path / "short")))
    monkeypatch.chdir(ROOT)
    env: dict = {}
    exec(compile(block, "docs/tuning.md", "exec"), env)  # noqa: S102 - our own documentation
    res = env["res"]
    assert res.trials == 10 and set(res.results.best_params) == set(env["plan"].parameters)
    assert (tmp_path / "short" / "report.md").exists()


@pytest.mark.slow
def test_a_process_pool_gives_the_inline_values_bit_for_bit():
    from robosquad.sweep import make_executor

    plan = load_tune(spec_data(seeds={"train": 4, "held_out": 1}))
    params = {"controller.max_force": 44.0, "controller.controlled_radius": 0.7}
    with make_executor("local", 1) as ex:
        inline = evaluate(plan, params, plan.train_seeds, ex)
    with make_executor("local", 2) as ex:
        pooled = evaluate(plan, params, plan.train_seeds, ex)
    assert pooled.per_seed.tobytes() == inline.per_seed.tobytes()


@pytest.mark.slow
def test_dask_gives_the_trials_of_the_inline_executor(tmp_path):
    plan = load_tune(spec_data(trials=2))
    run_tune(plan, tmp_path / "inline", workers=1)
    run_tune(load_tune(spec_data(trials=2)), tmp_path / "dask", workers=2, executor="dask",
             dask_processes=False)
    assert trials_of(tmp_path / "dask")[1] == trials_of(tmp_path / "inline")[1]
    assert (tmp_path / "dask" / "best.json").read_text() == (
        tmp_path / "inline" / "best.json").read_text()


# --------------------------------------------------------------------------- budgets
def test_a_budget_buys_whole_trials(tmp_path, capsys):
    plan = load_tune(spec_data(seeds={"train": 3, "held_out": 2}))
    assert runs_per_trial(plan) == 1 * 3  # one scenario x three training seeds
    assert trials_for_budget(plan, 3) == 1 and trials_for_budget(plan, 11) == 3
    with pytest.raises(TuneError, match=r"budget: 2 runs buy no trial; one trial is 3 runs"):
        trials_for_budget(plan, 2)
    spec = write_spec(tmp_path, seeds={"train": 3, "held_out": 2})
    assert cli_main(["tune", str(spec), "--out", str(tmp_path / "o"), "--budget", "11",
                     "--dry-run"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["trials"] == 3 and shown["runs_per_trial"] == 3
    assert cli_main(["tune", str(spec), "--out", str(tmp_path / "o"), "--budget", "2"]) == 2
    assert "--budget: 2 runs buy no trial" in capsys.readouterr().err
    assert cli_main(["tune", str(spec), "--out", str(tmp_path / "o"), "--budget", "9",
                     "--trials", "2"]) == 2
    assert not (tmp_path / "o").exists()


def test_tuning_in_code_on_a_budget_is_the_spec_files_study(tmp_path):
    """The same study built from scenario objects with a budget of runs, and from a spec
    file with that many trials, draws the same parameters and scores them the same."""
    data = spec_data()
    run_tune(load_tune(data), tmp_path / "file", workers=1, report=False)
    sc = load_scenario("groupA_line3_L")
    rest = {k: v for k, v in data.items() if k not in ("scenarios", "parameters", "trials")}
    res = tune_parameters({"groupA_line3_L": sc}, data["parameters"], tmp_path / "code",
                          budget=data["trials"] * 2 + 1, workers=1, report=False, **rest)
    assert res.trials == data["trials"] == res.new
    _, from_file = trials_of(tmp_path / "file")
    _, from_code = trials_of(tmp_path / "code")
    assert from_code == from_file
    assert len({t[3] for t in from_code}) == data["trials"]  # three different trials
