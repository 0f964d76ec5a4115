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
