"""Scenario files as input: the corpus of attacks in ``tests/data/hostile/`` (each file's
``# command:`` (``validate`` unless it says ``sweep``) and ``# expect:`` lines name the
command and the substrings its message must contain), YAML aliases, merge keys and
numbers, the ranges of every field a run needs, and bounded work for long paths and
many events: each refused clearly, quickly and without a traceback, or done in bounded
time and memory."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from .bounded import TIMEOUT, clean_failure, cli

CORPUS = Path(__file__).parent / "data" / "hostile"
FILES = sorted(CORPUS.glob("*.yaml"))


def header(path: Path, key: str) -> list[str]:
    return [
        line.split(f"{key}:", 1)[1].strip()
        for line in path.read_text(encoding="utf-8").splitlines()
        if line.startswith(f"# {key}:")
    ]


# --------------------------------------------------------------------------- the corpus
def test_corpus_is_annotated():
    assert len(FILES) >= 25
    for f in FILES:
        assert header(f, "expect"), f"{f.name} has no '# expect:' line"


@pytest.mark.slow
@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_corpus_file_is_refused_clearly_and_quickly(path, tmp_path):
    command = (header(path, "command") or ["validate"])[0]
    args = [command, str(path)] + (
        ["--out", str(tmp_path / "o"), "--dry-run"] if command == "sweep" else []
    )
    t0 = time.monotonic()
    err = clean_failure(cli(*args, timeout=60))
    assert time.monotonic() - t0 < 60
    assert str(path) in err
    for want in header(path, "expect"):
        assert want in err, f"{want!r} not in:\n{err}"
    # names from the file reach the terminal as text, never as escape sequences
    assert "\x1b" not in err


def test_alias_bomb_is_refused_before_it_is_walked():
    # 9 levels of 9 aliases: 9**9 leaves; refused while composing, in well under a second
    from robosquad.scenario import ScenarioError, load_scenario

    t0 = time.monotonic()
    with pytest.raises(ScenarioError, match="expands to more than"):
        load_scenario(CORPUS / "alias_bomb.yaml")
    assert time.monotonic() - t0 < 5


def test_aliases_within_the_budget_and_merge_keys_still_work():
    from robosquad.scenario.loader import parse_yaml

    data = parse_yaml("a: &x {b: 1, c: 2}\nd:\n  <<: *x\n  c: 3\ne: [*x, *x]\n")
    assert data["d"] == {"b": 1, "c": 3}  # the mapping's own key wins over the merged one
    assert data["e"] == [{"b": 1, "c": 2}] * 2


def test_exponent_floats_are_numbers():
    from robosquad.scenario.loader import parse_yaml

    assert parse_yaml("[1e3, -2.5E-2, 1e+2, 7, 1_000, 1.5]") == [
        1000.0,
        -0.025,
        100.0,
        7,
        1000,
        1.5,
    ]
    assert parse_yaml("[x1e3, 1e, '1e3']") == ["x1e3", "1e", "1e3"]


def test_merge_key_in_a_scenario_file(tmp_path):
    p = tmp_path / "merge.yaml"
    p.write_text(
        "schema_version: 1\n"
        "simulation: &sim {dt: 0.05, steps: 7, seed: 3}\n"
        "robots:\n"
        "  - &r0 {id: 0, pose: [0, 0, 0]}\n"
        "  - {<<: *r0, id: 1, follow: [{robot: 0, distance: 1, angle: 180}]}\n"
    )
    from robosquad.scenario import load_scenario

    sc = load_scenario(p)
    assert sc.simulation.steps == 7 and [r.id for r in sc.robots] == [0, 1]
    assert sc.robots[1].pose == (0.0, 0.0, 0.0)


# --------------------------------------------------------------------------- scenario ranges
def _scenario(**sections) -> dict:
    data = {
        "schema_version": 1,
        "simulation": {"steps": 5},
        "robots": [
            {"id": 0, "pose": [0, 0, 0]},
            {"id": 1, "pose": [-1, 0, 0], "follow": [{"robot": 0, "distance": 1, "angle": 180}]},
        ],
    }
    data.update(sections)
    return data


@pytest.mark.parametrize(
    "sections, where",
    [
        ({"simulation": {"dt": 1e-300}}, "simulation.dt"),
        ({"simulation": {"steps": True}}, "simulation.steps"),
        ({"simulation": {"seed": 2**64}}, "simulation.seed"),
        ({"schema_version": True}, "schema_version"),
        ({"controller": {"max_force": 1e-300}}, "controller.max_force"),
        ({"controller": {"controlled_radius": 1e-300}}, "controller.controlled_radius"),
        ({"robot": {"diameter": 1e-9}}, "robot.diameter"),
        ({"world": {"bounds": [-1e300, 0, 1, 1]}}, "world.bounds[0]"),
        ({"behaviors": {"goal": 1}}, "behaviors.goal"),
    ],
)
def test_ranges_the_run_needs_are_validated(sections, where):
    from robosquad.scenario import ScenarioError, load_scenario

    with pytest.raises(ScenarioError) as info:
        load_scenario(_scenario(**sections))
    assert where in str(info.value)


def test_valid_extremes_still_validate():
    from robosquad.scenario import load_scenario

    sc = load_scenario(
        _scenario(
            simulation={"dt": 1e-6, "steps": 1, "seed": 2**63 - 1}, controller={"max_force": 1e-6}
        )
    )
    assert sc.simulation.seed == 2**63 - 1


def test_path_points_are_bounded():
    from robosquad.scenario.paths import MAX_PATH_POINTS, path_points

    path = {"mode": "speed-time", "segments": [{"speed": 1e3, "turn_rate": 1, "duration": 1e8}]}
    t0 = time.monotonic()
    pts = path_points(path, (0.0, 0.0, 0.0))
    assert len(pts) <= MAX_PATH_POINTS and time.monotonic() - t0 < 5
    # a short path keeps its 0.1 m sampling: a circle of 2 pi m has 63 chords
    circle = {
        "mode": "speed-time",
        "segments": [{"speed": 1.0, "turn_rate": 57.29577951308232, "duration": 6.283185307179586}],
    }
    assert len(path_points(circle, (0.0, 0.0, 0.0))) == 64


@pytest.mark.slow
def test_nearest_template_scales_and_matches_the_direct_search():
    """The k-d tree search gives exactly the graph of the direct O(n^2) search (its
    oracle here), and 100k robots take seconds."""
    import numpy as np

    from robosquad.scenario import templates as T

    rng = np.random.default_rng(7)
    cases = [
        T.shape_slots("grid", 4200, cols=60),
        T.shape_slots("closed-line", 4500),
        np.round(rng.uniform(-40, 40, (5000, 2)), 1),  # many exact distance ties
    ]
    for slots in cases:
        for ratio in (None, 1.25):
            fast = T._graph_two(slots, {0}, ratio=ratio)
            direct = []
            depth: list[int] = []
            for k in range(len(slots)):
                if k == 0:
                    direct.append([])
                    depth.append(0)
                    continue
                near = T._nearest_lower(slots, k, depth)
                pick = [near[0][1]]
                if ratio is not None and len(near) > 1 and near[1][0] <= ratio * near[0][0] + 1e-9:
                    pick.append(near[1][1])
                direct.append(pick)
                depth.append(1 + max(depth[j] for j in pick))
            assert fast == direct
    t0 = time.monotonic()
    T.follow_graph("nearest", T.shape_slots("grid", 100_000, cols=300))
    assert time.monotonic() - t0 < 60


def test_complete_template_is_capped():
    from robosquad.scenario.templates import TemplateError, follow_graph, shape_slots

    with pytest.raises(TemplateError, match="'complete' on 2000 robots"):
        follow_graph("complete", shape_slots("column", 2000))
    assert len(follow_graph("complete", shape_slots("column", 1000))[-1]) == 999


# ---------------------------------------------------------------- bounded work (issue 23)
def _write_yaml(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def test_path_points_depend_on_the_run_not_on_the_segments_duration():
    from robosquad.scenario.paths import path_points

    arc = {"mode": "speed-time", "segments": [{"speed": 0.3, "turn_rate": 5.0,
                                               "duration": 3e7}]}
    pts = path_points(arc, (0, 0, 0))
    # one turn round a circle of radius 0.3 / (5 deg/s) = 3.44 m, sampled every 0.1 m,
    # then the exact end point: about 2 pi 3.44 / 0.1 = 216 points, not 9e7
    r = 0.3 / np.radians(5.0)
    assert len(pts) < 300
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1] - r), r, atol=1e-9)
    h = np.radians(5.0) * 3e7  # the closed-form end pose after every turn
    np.testing.assert_allclose(pts[-1], [r * np.sin(h), r - r * np.cos(h)], atol=1e-6)
    # until: as far as the leader gets in a 2 s run
    short = path_points(arc, (0, 0, 0), until=2.0)
    np.testing.assert_allclose(np.hypot(*np.diff(short, axis=0).T).sum(), 0.6, rtol=1e-3)
    line = {"mode": "speed-time", "segments": [{"speed": 0.3, "duration": 3e7}]}
    assert len(path_points(line, (0, 0, 0), until=2.0)) == 2


@pytest.mark.slow
def test_a_long_arc_in_a_short_run_is_fast_and_small(tmp_path):
    f = _write_yaml(tmp_path / "arc.yaml", _scenario(
        simulation={"steps": 20},
        robots=[
            {"id": 0, "pose": [0, 0, 0], "path": {"mode": "speed-time", "segments": [
                {"speed": 0.3, "turn_rate": 0.1, "duration": 3e7}]}},
            {"id": 1, "pose": [-1, 0, 0], "follow": [{"robot": 0, "distance": 1, "angle": 180}]},
        ]))
    # the bound is on the work the arc makes (a drawn 3e7 s path would take far longer and
    # write far more), not on compiling: on an empty JIT cache at load the first run
    # compiles for most of a minute, so the limit leaves room for that
    proc = cli("run", str(f), "--out", str(tmp_path / "out"), timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (tmp_path / "out" / "snapshot.png").stat().st_size < 1_000_000


def _many_events(n: int) -> dict:
    kinds = [
        {"switch": {"name": "avoid", "on": False}},
        {"communication": {"on": True}},
        {"noise": {"sensing.robot.angle_variance": 0.001}},
        {"fail": {"robots": [1], "mode": "stop"}},
        {"formation": {"follow": {1: [{"robot": 0, "distance": 1, "angle": 180}]}}},
        {"path": {"robot": 0, "path": {"mode": "speed-time",
                                       "segments": [{"speed": 0.1, "duration": 1}]}}},
    ]
    return _scenario(events=[{"at": 0.01 * k, **kinds[k % len(kinds)]} for k in range(n)])


#: the six kinds of _many_events in block YAML, each value written out where it is used
#: (as a person or a script writes a file; no anchors)
_BLOCK_KINDS = [
    "  switch:\n    name: avoid\n    on: false\n",
    "  communication:\n    on: true\n",
    "  noise:\n    sensing.robot.angle_variance: 0.001\n",
    "  fail:\n    robots:\n    - 1\n    mode: stop\n",
    "  formation:\n    follow:\n      1:\n      - robot: 0\n        distance: 1\n"
    "        angle: 180\n",
    "  path:\n    robot: 0\n    path:\n      mode: speed-time\n      segments:\n"
    "      - speed: 0.1\n        duration: 1\n",
]


def _many_events_block(n: int) -> str:
    """_many_events(n) as block YAML text (yaml.dump would take a minute for 100k)."""
    head = yaml.safe_dump({k: v for k, v in _many_events(0).items() if k != "events"})
    body = "".join(f"- at: {0.01 * k!r}\n{_BLOCK_KINDS[k % 6]}" for k in range(n))
    return f"{head}events:\n{body}"


def test_the_block_yaml_of_many_events_is_the_same_document():
    from robosquad.scenario.loader import parse_yaml

    assert parse_yaml(_many_events_block(50)) == _many_events(50)


@pytest.mark.slow
def test_a_file_of_many_events_validates_under_the_limits(tmp_path):
    """100k events of six kinds validate under the memory limit and the time limit, in
    JSON syntax (7.4 MB) and in block YAML (7.5 MB, every value written out): about 4 to
    5 s of CPU here, the figures in docs/benchmarks.md."""
    f = tmp_path / "events.yaml"
    events = _many_events(100_000)
    f.write_text(json.dumps(events), encoding="utf-8")  # JSON is YAML
    proc = cli("validate", str(f), timeout=TIMEOUT)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "ok (scenario: 2 robots" in proc.stdout
    f.write_text(_many_events_block(100_000), encoding="utf-8")
    proc = cli("validate", str(f), timeout=TIMEOUT)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "ok (scenario: 2 robots" in proc.stdout
