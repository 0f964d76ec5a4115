"""The scenario reference stays in step with the model and its examples load."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from robosquad.scenario import load_scenario
from robosquad.scenario.fieldtable import BEGIN, END, field_rows, markdown_table
from robosquad.scenario.model import Scenario

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_field_table_is_current():
    text = (DOCS / "scenario.md").read_text(encoding="utf-8")
    table = text.split(BEGIN, 1)[1].split(END, 1)[0].strip()
    assert table == markdown_table().strip(), (
        "docs/scenario.md is stale: run "
        "python -m robosquad.scenario.fieldtable --write docs/scenario.md"
    )


def test_field_table_covers_every_model_field():
    paths = {row[0] for row in field_rows()}
    for name in Scenario.model_fields:
        assert name in paths
    for want in (
        "robots[].follow[].angle",
        "controller.avoid.influence",
        "world.obstacles[].ngon.sides",
        "robots[].path.segments (position-speed)[].speed",
    ):
        assert want in paths
    assert all(row[2] for row in field_rows())  # every row states a default or "required"


def test_yaml_examples_in_docs_load():
    text = (DOCS / "scenario.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```yaml\n(.*?)```", text, flags=re.S)
    scenarios = [b for b in blocks if b.startswith("schema_version")]
    assert len(scenarios) >= 2
    for block in scenarios:
        sc = load_scenario(yaml.safe_load(block), require_version=True)
        assert sc.robots
    plain = load_scenario(yaml.safe_load(scenarios[0]))
    assert plain.robots[2].physics.mass == 6.0 and len(plain.world.obstacles) == 2


def test_readme_python_example_runs(monkeypatch):
    """The README's Python block runs as written (from the repository root)."""
    root = DOCS.parent
    text = (root / "README.md").read_text(encoding="utf-8")
    block = re.findall(r"```python\n(.*?)```", text, flags=re.S)[0]
    monkeypatch.chdir(root)
    env: dict = {}
    exec(compile(block, "README.md", "exec"), env)  # noqa: S102 - our own documentation
    assert env["res"].trajectory.shape[1:] == (3, 3)
    assert len(env["batch"]) == 100
    assert env["sim"].steps_done == 51 and env["state"].step == 1
