"""`robosquad compare`: spec validation, common seeds, paired intervals, outputs, resume."""

from __future__ import annotations

import csv
import math
import re
import sqlite3
import textwrap
from pathlib import Path

import numpy as np
import pytest

import robosquad.controllers as controllers
from robosquad.api import simulate, with_overrides
from robosquad.cli import main as cli_main
from robosquad.compare import CompareError, interval, load_compare
from robosquad.scenario.expand import thesis_scenario
from robosquad.sweep import derive_seed

ROOT = Path(__file__).resolve().parents[1]

TWO = """
name: two
controllers:
  prediction: {law: neighbor-following}
  no-prediction:
    law: neighbor-following
    overrides: {controller.prediction: false}
scenarios:
  thesis: {groups: [A], paths: [L]}
noise: {levels: [0.0, 0.004]}
communication: [on, off]
replicates: 2
base_seed: 7
steps: 80
"""


def write(tmp_path: Path, body: str, name: str = "spec.yaml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(body), encoding="utf-8")
    return p


def rows(db: Path, table: str) -> list[dict]:
    conn = sqlite3.connect(db)
    conn.row_factory = sqlite3.Row
    try:
        return [dict(r) for r in conn.execute(f"SELECT * FROM {table}")]
    finally:
        conn.close()


@pytest.fixture(scope="module")
def two_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("compare")
    spec = write(tmp, TWO)
    out = tmp / "out"
    assert cli_main(["compare", str(spec), "--out", str(out), "--workers", "1"]) == 0
    return spec, out


# --------------------------------------------------------------------------- intervals
def test_t_interval_matches_the_textbook_value():
    # 1..5: mean 3, sd sqrt(2.5), t(0.975, 4) = 2.7764451 (printed tables)
    iv = interval([1, 2, 3, 4, 5])
    half = 2.7764451 * math.sqrt(2.5) / math.sqrt(5)
    assert iv.n == 5 and iv.mean == 3.0
    assert iv.lo == pytest.approx(3 - half, abs=1e-6) and iv.hi == pytest.approx(3 + half, abs=1e-6)
    assert iv.excludes_zero


def test_interval_edge_cases_and_bootstrap():
    assert interval([0.2]).lo is None and interval([0.2]).mean == 0.2
    assert interval([math.nan, math.nan]).mean is None
    flat = interval([0.5, 0.5, 0.5], method="bootstrap", seed=3)
    assert flat.lo == flat.hi == 0.5
    x = np.linspace(-1.0, 3.0, 9)
    a = interval(x, method="bootstrap", seed=11)
    b = interval(x, method="bootstrap", seed=11)
    assert a == b  # seeded: the same numbers every time
    assert a.lo < a.mean < a.hi
    t = interval(x)
    assert a.hi - a.lo < 1.5 * (t.hi - t.lo)  # same order of width as the t interval


# --------------------------------------------------------------------------- a run
def test_two_controllers_two_seeds_run_with_common_seeds(two_run):
    spec, out = two_run
    for name in ("comparison.sqlite", "comparison.csv", "summary.csv", "differences.csv",
                 "report.md", "eave_vs_noise.png", "boxplots_noise0.png", "boxplots_noise1.png",
                 "results.sqlite"):
        assert (out / name).stat().st_size > 0, name
    runs = rows(out / "comparison.sqlite", "runs")
    assert len(runs) == 2 * 1 * 2 * 2 * 2
    # common random numbers: replicate r has the documented seed in every cell
    for r in runs:
        assert r["seed"] == derive_seed(7, f"r{r['replicate']}")
    # a stored run is the same simulation as a direct one with the same settings
    pick = next(r for r in runs if r["controller"] == "no-prediction" and r["noise"] == 0.004
                and r["communication"] == 0 and r["replicate"] == 1)
    sc = with_overrides(thesis_scenario("A", "L"), {
        "controller.law": "neighbor-following", "controller.prediction": False,
        "communication.enabled": False, "sensing.robot.distance_variance": 0.004,
        "sensing.robot.angle_variance": 0.004, "simulation.steps": 80,
        "simulation.seed": pick["seed"],
    })
    direct = simulate(sc).metrics
    assert pick["average_formation_error"] == direct["average_formation_error"]
    assert pick["collisions_total"] == direct["collisions"]["total"]


def test_differences_are_paired_by_seed(two_run):
    _, out = two_run
    runs = rows(out / "comparison.sqlite", "runs")
    diffs = rows(out / "comparison.sqlite", "differences")
    e = [d for d in diffs if d["metric"] == "average_formation_error"]
    assert len(e) == 4  # one per (noise, communication) for the one non-reference controller
    for d in e:
        def at(c, r, d=d):
            return next(x["average_formation_error"] for x in runs
                        if x["controller"] == c and x["noise"] == d["noise"]
                        and x["communication"] == d["communication"] and x["replicate"] == r)
        pairs = [at("no-prediction", r) - at("prediction", r) for r in (0, 1)]
        assert d["reference"] == "prediction" and d["n"] == 2
        assert d["mean"] == pytest.approx(sum(pairs) / 2, rel=1e-12)
        # two seeds: half width = t(0.975, 1) * |d0 - d1| / 2, t(0.975, 1) = 12.7062047
        half = 12.7062047 * abs(pairs[0] - pairs[1]) / 2
        assert d["hi"] - d["mean"] == pytest.approx(half, rel=1e-6, abs=1e-12)
        want = "lower" if d["hi"] < 0 else "higher" if d["lo"] > 0 else "unclear"
        assert d["verdict"] == want


def test_report_numbers_come_from_the_tables(two_run):
    _, out = two_run
    text = (out / "report.md").read_text(encoding="utf-8")
    assert "## groupA_L" in text and "## Summary" in text
    diffs = [d for d in rows(out / "comparison.sqlite", "differences")
             if d["metric"] == "average_formation_error"]
    lower = sum(d["verdict"] == "lower" for d in diffs)
    higher = sum(d["verdict"] == "higher" for d in diffs)
    m = re.search(r"no-prediction against prediction: .* below zero \(lower error\) in (\d+) of "
                  r"(\d+) settings, above zero in (\d+)", text)
    assert m and (int(m[1]), int(m[2]), int(m[3])) == (lower, len(diffs), higher)
    # the scenario table has one row per (controller, communication, noise)
    table = [ln for ln in text.split("## groupA_L", 1)[1].splitlines() if ln.startswith("| ")]
    assert len(table) == 1 + 2 * 2 * 2
    summary = list(csv.DictReader((out / "summary.csv").open(encoding="utf-8")))
    first = next(s for s in summary if s["controller"] == "prediction" and s["noise"] == "0.0"
                 and s["communication"] == "True")
    shown = float(f"{float(first['average_formation_error:mean']):.4g}")
    assert f"| prediction | on | 0 | {shown:.4g}" in text


def test_same_spec_same_bytes_and_resume(two_run, tmp_path):
    spec, out = two_run
    again = tmp_path / "again"
    # another number of workers (a process pool, other batches): the same outputs
    assert cli_main(["compare", str(spec), "--out", str(again), "--workers", "2"]) == 0
    for name in ("comparison.csv", "summary.csv", "differences.csv", "report.md",
                 "eave_vs_noise.png", "boxplots_noise1.png"):
        assert (again / name).read_bytes() == (out / name).read_bytes(), name
    # a folder with runs needs --resume; with it nothing runs again
    assert cli_main(["compare", str(spec), "--out", str(again), "--workers", "1"]) == 2
    assert cli_main(["compare", str(spec), "--out", str(again), "--workers", "1", "--resume"]) == 0
    assert len(rows(again / "results.sqlite", "runs")) == 16
    assert (again / "report.md").read_bytes() == (out / "report.md").read_bytes()


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (("{law: neighbor-following}", "{law: neighbour-following}"),
         ["controllers.prediction.law: unknown law 'neighbour-following'",
          "did you mean 'neighbor-following'"]),
        (("replicates: 2", "replicate: 2"), ["replicate: unknown key; did you mean 'replicates'"]),
        (("levels: [0.0, 0.004]", "levels: [0.0, -0.1]"), ["noise.levels", ">= 0"]),
        (("noise: {levels", "noise: {fields: [sensing.robot.range], levels"),
         ["noise.fields", "unknown noise field 'sensing.robot.range'"]),
        (("groups: [A]", "groups: [D]"), ["scenarios.thesis.groups", "expected one of A, B, C"]),
        (("{controller.prediction: false}", "{controller.predicton: false}"),
         ["controllers.no-prediction.overrides", "predicton", "did you mean 'prediction'"]),
        (("{controller.prediction: false}", "{communication.enabled: false}"),
         ["controllers.no-prediction.overrides", "set by the comparison itself"]),
        (("base_seed: 7", "base_seed: 7\nreference: nobody"), ["reference: 'nobody' is not"]),
        (("{controller.prediction: false}", "{}"), ["controllers", "must differ"]),
        (("communication: [on, off]", "communication: [on, on]"), ["communication", "repeat"]),
        (("{law: neighbor-following}", "{law: consensus, params: {gian: 2}}"),
         ["controllers.prediction.params", "gian", "runs none of the scenarios"]),
    ],
)
def test_bad_specs_name_the_file_and_field(tmp_path, capsys, edit, expected):
    spec = write(tmp_path, TWO.replace(*edit))
    assert cli_main(["compare", str(spec), "--out", str(tmp_path / "o")]) == 2
    msg = capsys.readouterr().err
    assert str(spec) in msg and "invalid comparison spec" in msg
    for part in expected:
        assert part in msg, (part, msg)
    assert "Traceback" not in msg and not (tmp_path / "o").exists()


def test_missing_spec_and_bad_options(tmp_path, capsys):
    assert cli_main(["compare", str(tmp_path / "nope.yaml"), "--out", str(tmp_path)]) == 2
    assert "file not found" in capsys.readouterr().err
    spec = write(tmp_path, TWO)
    assert cli_main(["compare", str(spec), "--out", str(tmp_path), "--executor", "mpi"]) == 2
    assert cli_main(["compare", str(spec), "--out", str(tmp_path), "--workers", "0"]) == 2


class _NeedsRadio:
    """A stand-in law that cannot run without communication (velocity = path demand)."""

    needs = frozenset({"goal"})
    communication = "required"

    def __init__(self, context, params):
        self.n = context.n

    def init_memory(self, replicas):
        return {}

    def command(self, percepts, memory, robots, switches):
        return controllers.Command(np.zeros((percepts.replicas, self.n, 2)), {}, kind="velocity")


def test_a_law_that_needs_communication_is_left_out_without_it(tmp_path, capsys):
    controllers.register("test-needs-radio", _NeedsRadio, replace=True)
    try:
        body = TWO.replace("  prediction: {law: neighbor-following}",
                           "  prediction: {law: neighbor-following}\n"
                           "  radio: {law: test-needs-radio}")
        plan = load_compare(write(tmp_path, body))
        assert {(s.controller, s.communication) for s in plan.skipped} == {("radio", False)}
        assert "needs communication" in plan.skipped[0].reason
        # 3 controllers x 2 noise x 2 seeds with communication on, 2 without the radio law
        assert plan.runs == 3 * 2 * 2 + 2 * 2 * 2
        cells = {(c.controller, c.communication) for c in plan.cells.values()}
        assert ("radio", False) not in cells and ("radio", True) in cells
        # the same spec with communication off only leaves the law nothing: an error
        only_off = write(tmp_path, body.replace("[on, off]", "[off]"), "off.yaml")
        with pytest.raises(CompareError, match=r"controllers.radio.law: law 'test-needs-radio' "
                           r"needs communication.*runs none of the scenarios"):
            load_compare(only_off)
    finally:
        controllers.unregister("test-needs-radio")
    with pytest.raises(CompareError, match=r"controllers.radio.law: unknown law"):
        load_compare(write(tmp_path, body, "again.yaml"))


def test_dry_run_prints_the_plan(tmp_path, capsys):
    spec = write(tmp_path, TWO)
    assert cli_main(["compare", str(spec), "--out", str(tmp_path / "o"), "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert '"runs": 16' in text and str(derive_seed(7, "r0")) in text
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------- docs, examples
DOC = ROOT / "docs" / "compare.md"


def test_the_spec_reference_in_the_docs_validates():
    import yaml

    from robosquad.compare import parse_compare, plan_compare

    block = re.findall(r"```yaml\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)[0]
    spec = parse_compare(yaml.safe_load(block), "docs/compare.md")
    plan = plan_compare(spec, ROOT, "docs/compare.md")
    assert plan.runs == 2 * 1 * 2 * 2 * 2 and plan.spec.reference_name == "prediction"


def test_the_python_example_in_the_docs_runs(tmp_path, monkeypatch):
    block = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)[0]
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    monkeypatch.chdir(tmp_path)
    env: dict = {}
    exec(compile(block, "docs/compare.md", "exec"), env)  # noqa: S102 - our own documentation
    first = env["outcome"].analysis.differences[0]
    assert first["controller"] == "no-prediction" and first["reference"] == "prediction"
    assert (tmp_path / "out" / "tiny" / "report.md").exists()


SEVEN = {"neighbor-following", "leader-referenced", "unit-center", "neighbor-referenced",
         "local-center", "consensus", "distance-rigid"}  # Tang's law and the six baselines


def test_the_shipped_comparison_runs_tangs_law_and_the_six_baselines():
    plan = load_compare(ROOT / "examples" / "compare" / "controllers.yaml")
    laws = {e.law for e in plan.spec.controllers.values()}
    assert laws == SEVEN and laws <= set(controllers.available())
    # neighbor-referenced twice: as Balch and Arkin define it, and with the feed-forward
    ff = plan.spec.controllers["neighbor-referenced-ff"]
    assert ff.law == "neighbor-referenced" and ff.params == {"feed_forward": True}
    assert set(plan.scenario_names) == {f"group{g}_{p}" for g in "ABC" for p in ("1", "L", "8")}
    assert plan.spec.noise.levels == [0.0, 0.002, 0.01] and plan.spec.comm_values == [True, False]
    # every law runs every cell except the ones it refused, which the report lists
    full = len(plan.spec.controllers) * 9 * 3 * 2 * plan.spec.replicates
    refused = len(plan.skipped) * 3 * plan.spec.replicates
    assert plan.runs == full - refused


# --------------------------------------------------------------------------- equal footing
def test_neighbor_referenced_feed_forward_removes_the_lag_and_matches_the_reference():
    """With ``feed_forward`` the neighbour's reported velocity shifts the aim by K_c v,
    as the other slot laws do: robot 2 of the triangle then settles on its slot instead
    of K_c v (0.4 m at 0.2 m/s) behind it; the engine equals the scalar reference."""
    import math

    import numpy as np

    import robosquad as rs
    from tests.helpers import assert_matches_reference

    doc = {
        "schema_version": 1, "name": "ff", "simulation": {"dt": 0.1, "steps": 400, "seed": 3},
        "formation": {"template": "triangle", "spacing": 1.0, "ids": [1, 2, 3, 4, 5, 6]},
        "follow": {"template": "triangle"},
        "controller": {"law": "neighbor-referenced",
                       "laws": {"neighbor-referenced": {"feed_forward": True}}},
        "robots": [{"id": 1, "path": {"mode": "speed-time",
                                      "segments": [{"speed": 0.2, "duration": 200.0}]}}],
    }
    sc = rs.load_scenario(doc)
    res = rs.simulate(sc)
    pose = res.trajectory[-1]
    ids = sc.robot_ids
    f = sc.robots[ids.index(2)].follow[0]
    lead = pose[ids.index(f.robot)]
    g = math.radians(f.angle)
    slot = lead[:2] + f.distance * np.array([math.cos(lead[2] + g), math.sin(lead[2] + g)])
    assert np.hypot(*(slot - pose[ids.index(2), :2])) < 0.01  # K_c v = 0.4 m without it
    noisy = rs.with_overrides(sc, {"sensing.robot.angle_variance": 0.002,
                                   "communication.orientation_error": 0.05})
    assert_matches_reference(noisy, 60, seed=3, each_tick=False)


def test_neighbor_referenced_feed_forward_must_be_a_bool():
    import pytest

    import robosquad as rs
    from robosquad.controllers import ControllerError
    from robosquad.engine import Engine

    doc = {
        "schema_version": 1, "name": "ff", "simulation": {"dt": 0.1, "steps": 5, "seed": 3},
        "formation": {"template": "column", "count": 2, "spacing": 1.0},
        "follow": {"template": "nearest"},
        "controller": {"law": "neighbor-referenced",
                       "laws": {"neighbor-referenced": {"feed_forward": "yes"}}},
        "robots": [{"id": 0, "path": {"mode": "speed-time",
                                      "segments": [{"speed": 0.2, "duration": 1.0}]}}],
    }
    with pytest.raises(ControllerError) as err:
        Engine(rs.load_scenario(doc))
    assert err.value.field_path == "controller.laws.neighbor-referenced.feed_forward"


TINY_TUNE = {
    "name": "tinytune",
    "controllers": {"nf": {"law": "neighbor-following"},
                    "consensus": {"law": "consensus", "params": {"gain": 0.5}}},
    "scenarios": {"thesis": {"groups": ["A"], "paths": ["1"]}},
    "noise": {"levels": [0.01]},
    "communication": ["on"],
    "replicates": 2,
    "steps": 40,
}


def test_compare_tune_gives_every_law_the_same_budget_on_seeds_apart(tmp_path):
    """Two laws, one scenario at one noise level, 2 training seeds: a budget of 4 runs
    buys each study 2 trials; the studies' seeds are none of the comparison's; the
    tuned comparison runs each controller at its study's best parameters."""
    from robosquad.compare import load_compare
    from robosquad.compare.tune import run_compare_tuned, tune_space, tuned_spec

    assert set(tune_space("consensus")) == {"controller.max_force",
                                            "controller.controlled_radius",
                                            "controller.laws.consensus.gain"}
    assert set(tune_space("neighbor-following")) == {"controller.max_force",
                                                     "controller.controlled_radius"}
    plan = load_compare(TINY_TUNE)
    res = run_compare_tuned(plan, tmp_path, 4, workers=1)
    studies = res["studies"]
    assert {s["trials"] for s in studies.values()} == {2}
    best = studies["consensus"]["best"]
    assert set(best) == set(tune_space("consensus"))
    tuned = load_compare(tuned_spec(plan, studies))
    entry = tuned.spec.controllers["consensus"]
    assert entry.params["gain"] == best["controller.laws.consensus.gain"]
    assert entry.overrides["controller.max_force"] == best["controller.max_force"]
    assert tuned.seeds == plan.seeds  # the comparison's seeds, unchanged
    import json as _json

    import optuna

    for name in studies:
        st = optuna.load_study(study_name=f"compare_{name}",
                               storage=f"sqlite:///{tmp_path / 'tune' / name / 'study.sqlite'}")
        best_json = _json.loads((tmp_path / "tune" / name / "best.json").read_text())
        assert len(st.trials) == 2
        used = set(best_json["train"]["seeds"]) | set(best_json["held_out"]["seeds"])
        assert len(best_json["train"]["seeds"]) == 2 and not used & set(plan.seeds)
    text = (tmp_path / "tuned.md").read_text()
    assert "| nf |" in text and "| consensus |" in text
    assert (tmp_path / "default" / "report.md").exists()
    assert (tmp_path / "tuned" / "report.md").exists()


def test_compare_tune_refuses_resume_and_a_bad_budget(tmp_path, capsys):
    import yaml

    from robosquad.cli import main

    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump(TINY_TUNE))
    assert main(["compare", str(spec), "--out", str(tmp_path / "o"), "--tune", "4",
                 "--resume"]) == 2
    assert "--tune: runs from scratch" in capsys.readouterr().err
    assert main(["compare", str(spec), "--out", str(tmp_path / "o"), "--tune", "1"]) == 2
    assert "buy no trial" in capsys.readouterr().err


def test_the_controllers_table_says_what_each_law_reads():
    from robosquad.compare.report import READS, reads
    from robosquad.controllers import available

    assert {k.split("/")[0] for k in READS} <= set(available())
    assert "dead-reckoned position" in reads("leader-referenced", {})
    assert "position" not in reads("leader-referenced", {"radio_position": False})
    assert "speed" in reads("neighbor-referenced", {"feed_forward": True})
    assert "speed" not in reads("neighbor-referenced", {})
    assert reads("my-plugin-law", {}) == "see the law's documentation"
