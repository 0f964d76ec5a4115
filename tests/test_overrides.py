"""One loader and one override rule for every entry point: the package's
``load_scenario`` and ``with_overrides`` are the API's and the scenario layer's, an
example's name works wherever a scenario is taken, and ``--set`` on the command line
gives the same scenario as the Python overrides (set on the document as written,
before template expansion)."""

from __future__ import annotations

import pytest
import yaml

import robosquad as rs
import robosquad.api
import robosquad.scenario
import robosquad.scenario.overrides
from robosquad.cli import main
from robosquad.examples import example_path
from robosquad.scenario import ScenarioError
from robosquad.scenario.loader import scenario_document, scenario_to_data
from robosquad.scenario.overrides import OverrideError

GEESE = "geese_v9"  # formation {template: v, count: 9}, follow {template: nearest}


def test_one_loader_and_one_override_function():
    assert rs.load_scenario is robosquad.api.load_scenario is robosquad.scenario.load_scenario
    assert rs.with_overrides is robosquad.api.with_overrides
    assert rs.with_overrides is robosquad.scenario.overrides.with_overrides


def test_example_names_work_in_every_python_entry_point():
    by_path = rs.load_scenario(example_path("fig10_column_prediction"))
    by_name = rs.load_scenario("fig10_column_prediction")
    assert by_name == by_path and len(by_name.robots) == 3
    assert rs.load_scenario("fig10_column_prediction.yaml") == by_path
    assert rs.with_overrides("fig10_column_prediction", {}) == by_path
    a = rs.simulate("fig10_column_prediction", steps=5, seed=2)
    b = rs.simulate(by_path, steps=5, seed=2)
    assert (a.trajectory == b.trajectory).all()
    sim = rs.Simulation("fig10_column_prediction", seed=2)
    sim.step(5)
    assert (sim.pose == b.trajectory[-1]).all()
    batch = rs.simulate_batch("fig10_column_prediction", seeds=[2], steps=5)
    assert (batch[0].trajectory == b.trajectory).all()


def test_a_missing_file_names_the_closest_example():
    with pytest.raises(ScenarioError) as exc:
        rs.load_scenario("fig10_column_predicton")
    assert "file not found" in str(exc.value)
    assert "did you mean the example 'fig10_column_prediction'" in str(exc.value)


def test_formation_count_grows_a_template_formation():
    sc = rs.with_overrides(GEESE, {"formation.count": 7})
    assert len(sc.robots) == 7
    # the same from a loaded scenario and from its document: the rule is the same
    assert rs.with_overrides(rs.load_scenario(GEESE), {"formation.count": 7}) == sc
    doc = scenario_document(rs.load_scenario(GEESE))
    assert doc["formation"] == {"template": "v", "count": 9, "spacing": 1.0, "angle": 40}
    assert rs.with_overrides(doc, {"formation.count": 7}) == sc
    # overrides of an overridden scenario start from its (overridden) document
    assert len(rs.with_overrides(sc, {"formation.spacing": 0.8}).robots) == 7


def test_a_scenario_changed_after_loading_keeps_its_change():
    sc = rs.load_scenario(GEESE)
    sc.simulation.steps = 17  # the document it came from no longer describes it
    out = rs.with_overrides(sc, {"controller.prediction": False})
    assert out.simulation.steps == 17 and out.controller.prediction is False
    # the resolved data stands in: robots by index, no template keys
    assert "count" not in (scenario_document(sc).get("formation") or {})
    with pytest.raises(ScenarioError):
        rs.with_overrides(sc, {"formation.count": 7})


def test_a_path_that_does_not_fit_names_itself():
    with pytest.raises(OverrideError, match=r"^robots\.4\.pose: robots has 1 items"):
        rs.with_overrides(GEESE, {"robots.4.pose": [0, 0, 0]})
    # by index in the resolved data, as written there
    sc = rs.with_overrides(scenario_to_data(rs.load_scenario(GEESE)), {"robots.4.pose": [0, 0, 0]})
    assert sc.robots[4].pose == (0.0, 0.0, 0.0)


CASES = [
    {"formation.count": 7},
    {"formation.count": 5, "formation.spacing": 1.5},
    {"formation.angle": 30, "follow.template": "chain"},
    {"controller.prediction": False, "sensing.robot.range": 4.0},
    {"robots.0.path.speed": 0.2, "name": "geese_slow"},
]


@pytest.mark.parametrize("overrides", CASES, ids=[",".join(c) for c in CASES])
def test_cli_set_and_python_overrides_give_the_same_scenario(overrides, tmp_path, capsys):
    sets = []
    for k, v in overrides.items():
        sets += ["--set", f"{k}={yaml.safe_dump(v, default_flow_style=True).strip()}"]
    assert main(["run", GEESE, *sets, "--steps", "1", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    from_cli = rs.load_scenario(tmp_path / "scenario.resolved.yaml")
    want = {**overrides, "simulation.steps": 1}
    assert from_cli == rs.with_overrides(GEESE, want)
    assert from_cli == rs.with_overrides(rs.load_scenario(GEESE), want)
    if "formation.count" in overrides:
        assert len(from_cli.robots) == overrides["formation.count"]


def test_cli_and_python_refuse_the_same_override(capsys):
    assert main(["validate", GEESE, "--set", "formation.count=0"]) == 2
    cli_err = capsys.readouterr().err
    with pytest.raises(ScenarioError) as exc:
        rs.with_overrides(GEESE, {"formation.count": 0})
    problem = exc.value.problems[0]
    assert problem.startswith("formation.count") and problem in cli_err
