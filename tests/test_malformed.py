"""A corpus of malformed scenario files: each must fail with exit status 2 and a
message naming the file and the field. The expected substrings are the
``# expect:`` lines at the top of each file."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from robosquad.cli import main
from robosquad.scenario import ScenarioError, load_scenario

CORPUS = Path(__file__).parent / "data" / "malformed"
FILES = sorted(CORPUS.glob("*.yaml"))
ROBOSQUAD = Path(sys.executable).with_name("robosquad")


def expectations(path: Path) -> list[str]:
    return [
        line.split("expect:", 1)[1].strip()
        for line in path.read_text(encoding="utf-8").splitlines()
        if line.startswith("# expect:")
    ]


def test_corpus_is_large_and_annotated():
    assert len(FILES) >= 30
    for f in FILES:
        assert expectations(f), f"{f.name} has no '# expect:' line"


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_validate_exits_2_and_names_the_field(path, capsys):
    rc = main(["validate", str(path)])
    captured = capsys.readouterr()
    assert rc == 2
    assert str(path) in captured.err
    for want in expectations(path):
        assert want in captured.err, f"{path.name}: {want!r} not in:\n{captured.err}"
    assert "Traceback" not in captured.err + captured.out


@pytest.mark.parametrize("path", FILES[:6], ids=[f.stem for f in FILES[:6]])
def test_run_reports_the_same(path, capsys, tmp_path):
    rc = main(["run", str(path), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2
    assert expectations(path)[0] in err
    assert not (tmp_path / "o" / "metrics.json").exists()


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_library_raises_scenario_error(path):
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.source == str(path)
    assert info.value.problems


def test_missing_file(capsys, tmp_path):
    missing = tmp_path / "nope.yaml"
    rc = main(["run", str(missing), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2
    assert f"{missing}: invalid scenario" in err and "file not found" in err


def test_missing_file_suggests_example(capsys):
    rc = main(["validate", "fig10_column_predicton"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "did you mean the example 'fig10_column_prediction'" in err


def test_directory_instead_of_file(capsys, tmp_path):
    rc = main(["validate", str(tmp_path)])
    assert rc == 2
    assert "expected a YAML file, got a directory" in capsys.readouterr().err


def test_bad_set_override(capsys, tmp_path):
    ex = "fig10_column_prediction"
    rc = main(["run", ex, "--set", "controller.max_force=-3", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2
    assert "controller.max_force" in err and "--set controller.max_force=-3" in err
    rc = main(["run", ex, "--set", "novalue", "--out", str(tmp_path)])
    assert rc == 2
    assert "expected dotted.path=value" in capsys.readouterr().err
    rc = main(["run", ex, "--set", "robots.7.pose=[0, 0, 0]", "--out", str(tmp_path)])
    assert rc == 2
    assert "no index 7" in capsys.readouterr().err


def test_real_entry_point_exit_status(tmp_path):
    """Through the installed console script: status 2, message on stderr, no traceback."""
    cases = [CORPUS / "unknown_leader.yaml", CORPUS / "not_yaml.yaml", tmp_path / "missing.yaml"]
    for path in cases:
        proc = subprocess.run(
            [str(ROBOSQUAD), "validate", str(path)], capture_output=True, text=True, timeout=60
        )
        assert proc.returncode == 2, proc.stderr
        assert str(path) in proc.stderr
        assert "Traceback" not in proc.stderr
    proc = subprocess.run(
        [str(ROBOSQUAD), "run", "--no-such-option"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2
    assert "No such option" in proc.stderr


def test_validate_many_reports_every_bad_file(capsys):
    good = Path(__file__).resolve().parents[1] / "examples" / "fig05_triangle.yaml"
    bad = [CORPUS / "cycle.yaml", CORPUS / "nan_value.yaml"]
    rc = main(["validate", str(good), *map(str, bad)])
    captured = capsys.readouterr()
    assert rc == 2
    assert f"{good}: ok" in captured.out
    for b in bad:
        assert f"{b}: invalid scenario" in captured.err
    assert "2 of 3 scenario files are invalid" in captured.err


# --------------------------------------------------------------------------- fuzzing
def _leaves(data, path=()):
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _leaves(v, (*path, i))
    yield path


def _replace(data, path, value):
    import copy

    data = copy.deepcopy(data)
    if not path:
        return value
    cur = data
    for p in path[:-1]:
        cur = cur[p]
    cur[path[-1]] = value
    return data


JUNK = [None, "x", -1, 0, 1e12, -1e-9, [], {}, [1, 2], {"a": 1}, True, float("nan"), "8"]


def test_mutated_examples_fail_only_with_scenario_errors():
    """Any leaf of a real file replaced by junk: it loads, or it raises ScenarioError."""
    import yaml
    from hypothesis import given, settings
    from hypothesis import strategies as st

    root = Path(__file__).resolve().parents[1] / "examples"
    sources = [
        yaml.safe_load(p.read_text()) for p in sorted(root.glob("*.yaml")) if "swarm" not in p.name
    ]
    outcomes = {"ok": 0, "error": 0}

    @settings(max_examples=150, deadline=None, derandomize=True)
    @given(st.integers(0, 10_000), st.integers(0, 10_000), st.sampled_from(JUNK))
    def check(i, j, junk):
        data = sources[i % len(sources)]
        paths = list(_leaves(data))
        mutated = _replace(data, paths[j % len(paths)], junk)
        try:
            load_scenario(mutated, require_version=True)
            outcomes["ok"] += 1
        except ScenarioError as exc:
            assert exc.problems and all(isinstance(p, str) and p for p in exc.problems)
            outcomes["error"] += 1

    check()
    assert outcomes["error"] > 50


# --------------------------------------------------------------------------- YAML 1.2 booleans
YAML11_WORDS = ["on", "off", "yes", "no", "y", "n", "On", "OFF", "Yes", "NO", "Y", "N"]


@pytest.mark.parametrize("word", YAML11_WORDS)
def test_yaml11_boolean_words_are_text_as_keys_and_values(word):
    from robosquad.scenario.loader import parse_yaml

    assert parse_yaml(f"{word}: {word}\n") == {word: word}
    assert parse_yaml(f"[{word}, {{{word}: 1}}]") == [word, {word: 1}]


@pytest.mark.parametrize("word, value", [("true", True), ("True", True), ("TRUE", True),
                                         ("tRuE", True), ("false", False), ("False", False),
                                         ("FALSE", False), ("fAlSe", False)])
def test_true_and_false_in_any_case_are_booleans(word, value):
    from robosquad.scenario.loader import parse_yaml

    assert parse_yaml(f"a: {word}") == {"a": value}
    assert parse_yaml(f"'{word}': 1") == {word: 1}  # quoted: text


def _events_file(tmp_path, events: str) -> Path:
    f = tmp_path / "events.yaml"
    f.write_text(
        "schema_version: 1\nsimulation: {steps: 30}\nrobots:\n"
        "  - {id: 0, pose: [0, 0, 0], path: {mode: speed-time, segments: "
        "[{speed: 0.2, duration: 60}]}}\n"
        "  - {id: 1, pose: [-1, 0, 0], follow: [{robot: 0, distance: 1, angle: 180}]}\n"
        f"events:\n{events}", encoding="utf-8")
    return f


def test_documented_switch_and_communication_events_load_from_a_file(tmp_path):
    f = _events_file(tmp_path, "  - {at: 1, switch: {name: follow, on: false}}\n"
                               "  - {at: 2, communication: {on: false}}\n")
    sc = load_scenario(f)
    assert sc.events[0].switch.on is False and sc.events[1].communication.on is False


@pytest.mark.parametrize("word", ["off", "no", "n"])
def test_a_yaml11_word_where_a_boolean_is_meant_is_a_clear_error(tmp_path, word, capsys):
    f = _events_file(tmp_path, f"  - {{at: 1, switch: {{name: follow, on: {word}}}}}\n")
    rc = main(["validate", str(f)])
    err = capsys.readouterr().err
    assert rc == 2
    assert "events[0].switch.on" in err and f"got '{word}'" in err
