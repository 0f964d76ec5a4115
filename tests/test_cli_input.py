"""Command-line options as input: ``--set`` values parsed under the YAML limits, an
unwritable ``--out``."""

from __future__ import annotations

import os
import time

from .bounded import API_SCENARIO, SMALL


def test_an_unwritable_out_is_a_clear_error(tmp_path, monkeypatch, capsys):
    # a read-only folder cannot be made as root, so the refusal is simulated where
    # the first write happens
    from robosquad.cli import main, outdir

    real_open = os.open

    def refuse(path, *a, **kw):
        if str(path).endswith(outdir.LOCK_NAME):
            raise PermissionError(13, "Permission denied")
        return real_open(path, *a, **kw)

    monkeypatch.setattr(outdir.os, "open", refuse)
    rc = main(["run", str(SMALL), "--out", str(tmp_path / "ro"), "--steps", "3"])
    err = capsys.readouterr().err
    assert rc == 2 and "cannot write there (Permission denied)" in err


def test_an_alias_bomb_in_set_is_refused(capsys):
    from robosquad.cli import main

    levels = ["a: &a [x, x, x, x, x, x, x, x, x]"]
    for prev, name in zip("abcdef", "bcdefg", strict=True):
        levels.append(f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 9) + "]")
    bomb = "{" + ", ".join(levels) + "}"
    t0 = time.monotonic()
    rc = main(["validate", str(API_SCENARIO), "--set", f"description={bomb}"])
    assert rc == 2 and time.monotonic() - t0 < 10
    assert "expands to more than" in capsys.readouterr().err
