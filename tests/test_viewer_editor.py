"""The viewer's scenario editor: draft operations checked by the loader, cycles refused,
saving confined to the workspace, and a scenario built by clicks in Chromium."""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys

import pytest
import yaml

from robosquad.scenario import load_scenario
from robosquad.viewer import RunningViewer, ViewerServer
from robosquad.viewer.app import HANDLERS
from robosquad.viewer.editor import (
    EditError,
    Editor,
    Workspace,
    document_of,
    path_from_points,
)
from robosquad.viewer.protocol import EDIT_MESSAGES, parse_message
from tests.test_viewer_support import ARTIFACTS, chromium, column3


def robot(i, x, y, **kw):
    return {"id": i, "pose": [x, y, 0], **kw}


def test_operations_are_checked_by_the_loader_with_field_paths(tmp_path):
    ed = Editor(Workspace(tmp_path))
    assert ed.problems == [
        {"path": "robots", "message": "expected a list with at least 1 item (got 0)"}
    ]
    ed.apply([{"op": "insert", "path": "robots", "value": robot(0, 0, 0)}])
    assert ed.problems == []
    ed.apply([{"op": "set", "path": "simulation.dt", "value": "fast"}])
    assert ed.problems[0]["path"] == "simulation.dt" and "number" in ed.problems[0]["message"]
    ed.apply([{"op": "delete", "path": "simulation.dt"}])  # back to the default
    ed.apply([{"op": "set", "path": "robots[0].pose", "value": [1, 2]}])
    assert ed.problems[0]["path"] == "robots[0].pose"
    # a bad path refuses the whole batch: the first op is not applied either
    before = ed.revision
    with pytest.raises(EditError, match="no such field"):
        ed.apply([{"op": "set", "path": "robots[0].pose", "value": [0, 0, 0]},
                  {"op": "delete", "path": "robots[7]"}])
    assert ed.revision == before and ed.doc["robots"][0]["pose"] == [1, 2]


def test_a_cycle_is_refused_with_the_loaders_message(tmp_path):
    ed = Editor(Workspace(tmp_path))
    ed.apply([{"op": "insert", "path": "robots", "value": robot(0, 0, 0)},
              {"op": "insert", "path": "robots", "value": robot(
                  1, -1, 0, follow=[{"robot": 0, "distance": 1, "angle": 180}])}])
    with pytest.raises(EditError) as info:
        ed.apply([{"op": "insert", "path": "robots[0].follow",
                   "value": {"robot": 1, "distance": 1, "angle": 0}}])
    assert "form a cycle (0 -> 1 -> 0" in str(info.value)
    assert "follow" not in ed.doc["robots"][0] and ed.problems == []


def test_documents_round_trip_every_shipped_example(tmp_path):
    from robosquad.viewer.examples import shipped_examples

    for name, path in shipped_examples().items():
        sc = load_scenario(path)
        assert load_scenario(document_of(sc), require_version=True) == sc, name


def test_drawn_paths_reach_their_points():
    from robosquad.scenario.paths import path_points

    pts = [[3.0, 0.0], [3.0, 4.0]]
    for mode in ("position-speed", "position-time", "speed-time"):
        path = path_from_points(mode, [0, 0, 0], pts, 0.5)
        end = path_points(path, (0, 0, 0))[-1]
        assert end == pytest.approx([3.0, 4.0], abs=1e-6), mode
    st = path_from_points("speed-time", [0, 0, 0], pts, 0.5)["segments"]
    # 3 m at 0.5 m/s, a 90 degree pivot at 30 deg/s, 4 m
    assert [s["duration"] for s in st] == pytest.approx([6.0, 3.0, 8.0])
    with pytest.raises(EditError, match="positive speed"):
        path_from_points("position-speed", [0, 0, 0], pts, 0)


def test_saving_stays_in_the_workspace(tmp_path):
    ws = tmp_path / "ws"
    (ws / "sub").mkdir(parents=True)
    outside = tmp_path / "outside"
    outside.mkdir()
    (ws / "link").symlink_to(outside, target_is_directory=True)
    (ws / "file_link.yaml").symlink_to(outside / "x.yaml")
    (ws / "inner_link.yaml").symlink_to(ws / "sub" / "target.yaml")
    ed = Editor(Workspace(ws), document_of(load_scenario(column3())))
    path, size = ed.save("sub/mine.yaml")
    assert path == ws / "sub" / "mine.yaml" and path.stat().st_size == size
    assert path.read_text().splitlines()[1] == "schema_version: 1"
    assert load_scenario(path) == load_scenario(column3())
    for bad, why in [
        ("../escape.yaml", "leaves the workspace"),
        (str(outside / "abs.yaml"), "absolute path"),
        ("link/through.yaml", "resolves outside the workspace"),
        ("file_link.yaml", "resolves outside the workspace"),
        ("inner_link.yaml", "symbolic link"),
        ("sub/../../escape.yaml", "leaves the workspace"),
        ("nofolder/x.yaml", "does not exist"),
        ("notes.txt", ".yaml or .yml"),
        ("sub/mine.yaml", "exists"),
    ]:
        with pytest.raises(EditError, match=why):
            ed.save(bad)
    assert list(outside.iterdir()) == []
    assert not (tmp_path / "escape.yaml").exists()
    ed.save("sub/mine.yaml", overwrite=True)
    # an invalid draft is not saved
    ed.apply([{"op": "set", "path": "simulation.steps", "value": -1}])
    with pytest.raises(EditError, match="simulation.steps"):
        ed.save("other.yaml")
    assert Workspace(ws).files() == ["sub/mine.yaml"]


def test_every_editor_message_has_a_handler_and_is_validated():
    for m in EDIT_MESSAGES:
        kind = m.model_fields["type"].annotation.__args__[0]
        assert kind in HANDLERS
    _, err = parse_message('{"type": "edit", "ops": [{"op": "chmod", "path": "x"}]}')
    assert err is not None and "op" in err
    _, err = parse_message('{"type": "edit_path", "robot": 0, "mode": "teleport", '
                           '"speed": 1, "points": []}')
    assert err is not None and "mode" in err


def test_run_replaces_the_simulation_with_the_draft(tmp_path):
    viewer = ViewerServer(None, examples={}, workspace=tmp_path)
    assert viewer.edit_start and viewer.editor.doc["robots"] == []

    class Sink:
        def __init__(self):
            self.json = []

        async def send_json(self, data):
            self.json.append(data)

        async def send_bytes(self, data):
            pass

    from robosquad.viewer.app import Page
    from robosquad.viewer.protocol import ClientMessage

    page = Page(Sink())
    viewer.pages.add(page)

    async def main():
        for raw in [
            {"type": "edit", "ops": [{"op": "insert", "path": "robots", "value": robot(5, 0, 0)}]},
            {"type": "edit_path", "robot": 0, "mode": "position-speed", "speed": 0.4,
             "points": [[2, 0]]},
            {"type": "edit_run"},
        ]:
            await viewer.handle(page, ClientMessage.validate_python(raw))

    asyncio.run(main())
    assert viewer.session.current == "@editor"
    assert viewer.session.sim.robot_ids == [5]
    kinds = [m["type"] for m in page.ws.json]
    assert kinds.count("draft") == 2 and "scene" in kinds


@pytest.mark.slow
def test_build_save_validate_and_run_a_scenario_by_clicks(tmp_path):
    ARTIFACTS.mkdir(exist_ok=True)
    ws = tmp_path / "ws"
    ws.mkdir()
    viewer = ViewerServer(None, examples={}, workspace=ws)
    # compile the engine before the page's timed waits (a cold JIT cache takes a while)
    viewer.session.advance(1)
    viewer.session.reset()
    with RunningViewer(viewer) as rv, chromium() as page:
        page.goto(rv.url)
        page.wait_for_function("() => window.editor.draft !== null && window.viewer.editing")
        page.wait_for_function("() => document.getElementById('f-simulation.dt') !== null")

        def at(x, y):
            return page.evaluate(
                """([x, y]) => { const V = window.viewer;
                    const r = document.getElementById('view').getBoundingClientRect();
                    return [r.left + r.width / 2 + (x - V.view.cx) * V.view.scale,
                            r.top + r.height / 2 - (y - V.view.cy) * V.view.scale]; }""", [x, y])

        def revision():
            return page.evaluate("window.editor.draft.revision")

        def click(x, y):
            rev = revision()
            page.mouse.click(*at(x, y))
            return rev

        def settled(rev):
            page.wait_for_function(f"() => window.editor.draft.revision > {rev}")

        page.evaluate("Object.assign(window.viewer.view, {cx: 2, cy: 0, scale: 50})")
        page.check("#tool-robot")
        for x in (0.0, -1.0, -2.0):
            settled(click(x, 0.0))
        assert [r["id"] for r in viewer.editor.doc["robots"]] == [0, 1, 2]
        # follow links by dragging follower -> leader: 1 -> 0, 2 -> 1
        page.check("#tool-link")
        for a, b in ((-1.0, 0.0), (-2.0, -1.0)):
            rev = revision()
            page.mouse.move(*at(a, 0.0))
            page.mouse.down()
            page.mouse.move(*at(b, 0.0), steps=4)
            page.mouse.up()
            settled(rev)
        # a cycle (0 -> 2) is refused with the server's message
        page.mouse.move(*at(0.0, 0.0))
        page.mouse.down()
        page.mouse.move(*at(-2.0, 0.0), steps=4)
        page.mouse.up()
        page.wait_for_function("() => window.viewer.errors.some((e) => e.includes('cycle'))")
        assert "follow" not in viewer.editor.doc["robots"][0]
        # the leader's path: two waypoints
        page.check("#tool-path")
        page.select_option("#ed-path-mode", "position-speed")
        settled(click(3.0, 0.0))
        settled(click(5.0, 1.0))
        # one obstacle, a hexagon dragged out from its centre
        page.check("#tool-ngon")
        rev = revision()
        page.mouse.move(*at(3.0, 2.5))
        page.mouse.down()
        page.mouse.move(*at(3.5, 2.5), steps=4)
        page.mouse.up()
        settled(rev)
        # a parameter from the generated form, first a bad value: its message by the field
        page.fill("#f-simulation\\.steps", "many")
        rev = revision()
        page.press("#f-simulation\\.steps", "Tab")
        settled(rev)
        assert "integer" in page.text_content("#m-simulation\\.steps")
        page.fill("#f-simulation\\.steps", "150")
        rev = revision()
        page.press("#f-simulation\\.steps", "Tab")
        settled(rev)
        page.wait_for_function("() => window.editor.draft.valid")
        page.screenshot(path=str(ARTIFACTS / "viewer-editor.png"))
        # save outside the workspace: refused
        page.fill("#ed-save-name", "../outside.yaml")
        page.click("#ed-save")
        page.wait_for_function(
            "() => window.viewer.errors.some((e) => e.includes('leaves the workspace'))"
        )
        assert not (tmp_path / "outside.yaml").exists()
        page.fill("#ed-save-name", "built.yaml")
        page.click("#ed-save")
        page.wait_for_function(
            "() => document.getElementById('ed-saved').dataset.path === 'built.yaml'"
        )
        # Run: the live simulation is what was on screen
        page.click("#ed-run")
        page.wait_for_function(
            "() => window.viewer.scene.name === '@editor' && !window.viewer.editing"
        )
        assert viewer.session.sim.robot_ids == [0, 1, 2]
        page.click("#start")
        page.wait_for_function("() => window.viewer.metrics && window.viewer.metrics.step > 5")
        assert "E_ave" in page.text_content("#metrics")
        assert page.errors == [], page.errors

    saved = ws / "built.yaml"
    doc = yaml.safe_load(saved.read_text())
    assert doc["schema_version"] == 1 and doc["simulation"]["steps"] == 150
    assert [r.get("follow", [{}])[0].get("robot") for r in doc["robots"]] == [None, 0, 1]
    assert doc["robots"][0]["path"]["mode"] == "position-speed"
    obstacles = doc["world"]["obstacles"]
    assert len(obstacles) == 1 and obstacles[0]["ngon"]["sides"] == 6
    env = {**os.environ, "COLUMNS": "200"}
    cli = [sys.executable, "-m", "robosquad.cli"]
    v = subprocess.run([*cli, "validate", str(saved)], capture_output=True, text=True, env=env)
    assert v.returncode == 0, v.stdout + v.stderr
    r = subprocess.run([*cli, "run", str(saved), "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (tmp_path / "out" / "metrics.json").exists()


def test_view_command_refuses_a_missing_workspace(tmp_path):
    r = subprocess.run([sys.executable, "-m", "robosquad.cli", "view", "--no-browser",
                        "--workspace", str(tmp_path / "nope")], capture_output=True, text=True)
    assert r.returncode == 2 and "--workspace" in (r.stdout + r.stderr)
    assert "Traceback" not in r.stderr
