"""Files that are no regular scenario files (devices, FIFOs, oversized files): refused
without being read, or read to exactly the limit."""

from __future__ import annotations

import os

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
