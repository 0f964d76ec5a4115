"""Files that are no regular scenario files (devices, FIFOs, oversized files): refused
without being read, or read to exactly the limit."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from .bounded import clean_failure, cli


# --------------------------------------------------------------------------- reading files
@pytest.mark.slow
@pytest.mark.parametrize("target", ["/dev/zero", "/dev/urandom"])
def test_devices_are_refused(target):
    err = clean_failure(cli("validate", target, timeout=30))
    assert "expected a regular file" in err


@pytest.mark.slow
def test_a_fifo_does_not_block(tmp_path):
    fifo = tmp_path / "scenario.yaml"
    os.mkfifo(fifo)
    err = clean_failure(cli("validate", str(fifo), timeout=30))
    assert "expected a regular file" in err


def test_oversized_file_is_refused_without_reading_it(tmp_path):
    from robosquad.fileio import MAX_INPUT_BYTES
    from robosquad.scenario import ScenarioError, load_scenario

    big = tmp_path / "big.yaml"
    with open(big, "wb") as fh:  # sparse: the size is there, the bytes are not
        fh.truncate(MAX_INPUT_BYTES + 1)
    with pytest.raises(ScenarioError, match=f"at most {MAX_INPUT_BYTES} bytes"):
        load_scenario(big)


def test_read_bounded_reads_exactly_the_limit(tmp_path):
    from robosquad.fileio import InputFileError, read_bounded

    p = tmp_path / "f"
    p.write_bytes(b"x" * 100)
    assert read_bounded(p, limit=100) == b"x" * 100
    with pytest.raises(InputFileError, match="99"):
        read_bounded(p, limit=99)


def test_a_json_document_reads_as_yaml_reads_it(monkeypatch):
    """JSON syntax goes through the json module (YAML 1.2 reads it the same way); what
    JSON refuses or YAML reads its own way falls back to the YAML reading and words."""
    import json

    import yaml

    from robosquad.scenario import loader as L
    from robosquad.scenario.loader import ScenarioError, YAMLLimitError, parse_yaml

    doc = {"a": [1, 1.5, 1e20, -0.0, 0, True, False, None, "x\u00e9\n\t\"", "on", "1e5"],
           "b": {"c": {"d": []}, "e": {}}, "n": 12345678901234567890}
    for text in (json.dumps(doc), json.dumps(doc, indent=2), json.dumps([doc])):
        assert parse_yaml(text) == yaml.load(text, Loader=L._UniqueKeyLoader)  # noqa: S506
        assert parse_yaml(text) == json.loads(text)
    with pytest.raises(ScenarioError, match="duplicate key 'a'"):
        parse_yaml('{"a": 1, "a": 2}')
    assert parse_yaml('{"a": NaN}') == {"a": "NaN"}  # YAML's reading: text
    with pytest.raises(YAMLLimitError, match="nested deeper than 64"):
        parse_yaml("[" * 70 + "]" * 70)
    assert parse_yaml("[" * 63 + "1" + "]" * 63) is not None  # the value at depth 64
    for text in ("[" * 64 + "1" + "]" * 64, '{"a": ' * 64 + "1" + "}" * 64):
        with pytest.raises(YAMLLimitError, match="nested deeper than 64"):
            parse_yaml(text)
        with pytest.raises(YAMLLimitError, match="nested deeper than 64"):
            parse_yaml(text.replace('"a": ', "a: ").replace("[", "- [", 1))
    monkeypatch.setattr(L, "MAX_YAML_NODES", 100)
    assert parse_yaml(json.dumps([0] * 99)) == [0] * 99
    with pytest.raises(YAMLLimitError, match="more than 100 values"):
        parse_yaml(json.dumps([0] * 100))


# --------------------------------------------------------------------------- the two YAML readings
#: a document of most of what a scenario file may hold, in block and flow style
VARIED = """\
ints: [0, 7, -12, +3, 017, 1_000, 0o17, 0x1F, 0xff, 12345678901234567890]
floats: [1e3, -2.5E-2, 1.5, .5, 1., +1e+2, 6.02e23, 1_000.5, .inf, -.inf, +.inf, .Inf]
texts: [0b101, 1:30, 2001-12-14, 0o9, 0x, 1e, x1e3, -0x1F, 1e3x, .nan., '1e3', "0x1F", inf]
nulls: [~, null, Null, NULL, 'null', nULL]
nothing written:
booleans: [true, True, TRUE, tRuE, false, FALSE, 'true', on, off, yes, no, y, n, On, NO]
on: off
yes: 1
2: two
-2.5: minus
~: nothing
true: key
quoted:
  single: 'it''s # not a comment'
  double: "tab\\there\\u00e9\\n"
  empty: ''
plain text: a plain scalar with spaces, commas, a:colon and a # comment
literal: |
  line one
    indented
  line three
folded: >-
  folded
  into one line

  and a paragraph
defaults: &defaults {dt: 0.05, steps: 7, names: &names [a, b]}
robot: &r0
  id: 0
  pose: [0, 0, 0]
robots:
  - *r0
  - {<<: *r0, id: 1}
  - <<: [*defaults, {dt: 0.1, extra: x}]
    steps: 9
  - *names
nested: {a: [{b: [[1, 2], [3, {c: d}]]}], e: []}
unicode: "r\\u00f6bot \\U0001F916"
"""


def test_the_libyaml_reading_agrees_with_the_python_loader():
    """The fast reading (libyaml's composer, one pass over its nodes) and the reference
    reading (PyYAML's Python loader, with the same YAML 1.2 scalars) give the same
    values, value types and key order; here checked against what YAML 1.2's core schema
    says each scalar is, written out by hand."""
    from robosquad.scenario import loader as L

    fast = L._load_libyaml(VARIED)
    reference = L._load_python(VARIED)
    assert fast == reference
    assert repr(fast) == repr(reference)  # the same types (1 and 1.0, True and 1) and order
    assert fast["ints"] == [0, 7, -12, 3, 17, 1000, 15, 31, 255, 12345678901234567890]
    assert all(type(x) is int for x in fast["ints"])
    inf = float("inf")
    assert fast["floats"] == [1000.0, -0.025, 1.5, 0.5, 1.0, 100.0, 6.02e23, 1000.5, inf, -inf,
                        inf, inf]
    assert all(type(x) is float for x in fast["floats"])
    assert fast["texts"] == ["0b101", "1:30", "2001-12-14", "0o9", "0x", "1e", "x1e3",
                             "-0x1F", "1e3x", ".nan.", "1e3", "0x1F", "inf"]
    assert fast["nulls"] == [None, None, None, None, "null", "nULL"]
    assert fast["nothing written"] is None
    assert fast["booleans"] == [True, True, True, True, False, False, "true", "on", "off",
                                "yes", "no", "y", "n", "On", "NO"]
    assert fast["on"] == "off" and fast["yes"] == 1 and fast[2] == "two"
    assert fast[-2.5] == "minus" and fast[None] == "nothing" and fast[True] == "key"
    assert fast["quoted"] == {"single": "it's # not a comment", "double": "tab\there\u00e9\n",
                              "empty": ""}
    assert fast["plain text"] == "a plain scalar with spaces, commas, a:colon and a"
    assert fast["literal"] == "line one\n  indented\nline three\n"
    assert fast["folded"] == "folded into one line\nand a paragraph"
    r0 = {"id": 0, "pose": [0, 0, 0]}
    assert fast["robots"] == [r0, {"id": 1, "pose": [0, 0, 0]},
                              {"dt": 0.05, "steps": 9, "names": ["a", "b"], "extra": "x"},
                              ["a", "b"]]
    assert fast["robots"][0] is fast["robot"]  # an alias is the same value, as in PyYAML
    assert fast["nested"] == {"a": [{"b": [[1, 2], [3, {"c": "d"}]]}], "e": []}
    assert fast["unicode"] == "r\u00f6bot \U0001F916"


@pytest.mark.parametrize("text", [
    "a: !!str 12\nb: !!float '3'\n",  # explicit tags
    "a: 1\na: 2\n",  # a duplicate key
    "[a, b]: 1\n",  # a key that is no scalar
    "a: &x [1, *x]\n",  # a node that contains itself
    "a: {<<: 3}\n",  # a merge of no mapping
    "a: [<<]\n",  # a merge key as a value
    "!!int x: 1\n",
])
def test_what_the_libyaml_reading_leaves_to_the_python_loader(text):
    """Explicit tags, duplicate or non-scalar keys, self-references and odd merges go to
    the Python loader, whose reading or message is the one given."""
    from robosquad.scenario import loader as L
    from robosquad.scenario.loader import ScenarioError, parse_yaml

    with pytest.raises(L._Fallback):
        L._load_libyaml(text)
    try:
        want: object = L._load_python(text)
    except Exception as exc:  # noqa: BLE001 - the Python loader's verdict
        with pytest.raises(ScenarioError):
            parse_yaml(text)
        assert type(exc).__name__ in ("ConstructorError", "_LimitExceeded")
    else:
        assert parse_yaml(text) == want


def test_the_size_limit_is_the_same_in_both_readings(monkeypatch):
    from robosquad.scenario import loader as L
    from robosquad.scenario.loader import YAMLLimitError, parse_yaml

    monkeypatch.setattr(L, "MAX_YAML_NODES", 30)
    ok = "a: &x [1, 2, 3, 4]\nb: [*x, *x, *x, *x]\n"  # 1 + 2 + 5 + 1 + 1 + 4 * 5 = 30
    assert L._load_libyaml(ok) == L._load_python(ok)
    over = ok + "c: 1\n"
    for reading in (L._load_libyaml, L._load_python):
        with pytest.raises(L._LimitExceeded, match="more than 30 values"):
            reading(over)
    with pytest.raises(YAMLLimitError, match="line 1, column 1: the document expands"):
        parse_yaml(over)


def test_both_readings_agree_on_every_shipped_file():
    """Every example scenario and spec, and the malformed corpus: the same values (or
    both refuse the text)."""
    from robosquad.scenario import loader as L

    root = Path(__file__).resolve().parents[1]
    files = sorted((root / "examples").rglob("*.yaml")) + sorted(
        (root / "tests" / "data").rglob("*.yaml"))
    assert len(files) > 50
    for f in files:
        text = f.read_text(encoding="utf-8", errors="replace")
        try:
            want = L._load_python(text)
        except Exception:  # noqa: BLE001 - refused: the fast reading refuses it too
            with pytest.raises((L._Fallback, L._LimitExceeded)):
                L._load_libyaml(text)
            continue
        try:
            got = L._load_libyaml(text)
        except L._Fallback:  # left to the Python loader (a tag, a duplicate key)
            continue
        assert repr(got) == repr(want), f.name
