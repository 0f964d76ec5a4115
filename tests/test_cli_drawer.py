"""`robosquad run` as its own process draws the snapshot in a forked child
(robosquad.cli.drawer) that imports matplotlib while the run simulates: the picture is
the file the run draws itself, byte for byte (a goal scenario's routes included), a
child that fails or hangs leaves the drawing to the run, and no child outlives the command.
The cycle collector, paused while the run imports, runs again after."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

_SCRIPT = r"""
import gc, json, os, sys
from robosquad.cli import common, drawer, main

mode, out = sys.argv[1], sys.argv[2]
args = sys.argv[3:]
common.ONE_COMMAND = mode != "inline"  # what the installed script sets
if mode == "broken":
    def _fails(*a, **k):
        raise RuntimeError("the child cannot draw")
    drawer._child = _fails
if mode == "hung":  # a child that never answers
    import time
    def _hangs(*a, **k):
        time.sleep(600)
    drawer._child = _hangs
    drawer.REPLY_TIMEOUT = 1.0
rc = main(["run", *args, "--out", out])
try:
    os.waitpid(-1, os.WNOHANG)
    children = 1
except ChildProcessError:
    children = 0
print(json.dumps({"rc": rc, "child": drawer.drawn_by_child, "children": children,
                  "gc": gc.isenabled()}))
"""


def _run(tmp_path, mode: str, *args: str) -> tuple[dict, bytes | None]:
    out = tmp_path / mode
    env = {**os.environ, "ROBOSQUAD_DEBUG": "1"}
    p = subprocess.run([sys.executable, "-c", _SCRIPT, mode, str(out), *args], env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    got = json.loads(p.stdout.strip().splitlines()[-1])
    png = out / "snapshot.png"
    if got["rc"] == 0:  # the run's files and nothing else (no child's temporary file)
        assert sorted(os.listdir(out)) == [".robosquad.lock", "metrics.json",
                                           "scenario.resolved.yaml", "snapshot.png",
                                           "trajectory.csv"]
    return got, png.read_bytes() if png.exists() else None


@pytest.mark.slow
@pytest.mark.parametrize("example", ["fig10_column_prediction", "goal_wedge7_door"])
def test_the_child_draws_the_snapshot_the_run_draws_itself(tmp_path, example) -> None:
    args = (example, "--steps", "120")
    inline, own = _run(tmp_path, "inline", *args)
    forked, theirs = _run(tmp_path, "forked", *args)
    assert inline == {"rc": 0, "child": 0, "children": 0, "gc": True}
    # the cycle collector, paused while the run imports, is on again
    assert forked == {"rc": 0, "child": 1, "children": 0, "gc": True}
    assert own is not None and own[:8] == b"\x89PNG\r\n\x1a\n"
    assert theirs == own


@pytest.mark.slow
def test_a_child_that_cannot_draw_or_hangs_leaves_it_to_the_run(tmp_path) -> None:
    args = ("fig10_column_prediction", "--steps", "60")
    _, own = _run(tmp_path, "inline", *args)
    broken, theirs = _run(tmp_path, "broken", *args)
    assert broken == {"rc": 0, "child": 0, "children": 0, "gc": True}
    assert own is not None and theirs == own
    # killed after REPLY_TIMEOUT, and reaped: no child left
    hung, late = _run(tmp_path, "hung", *args)
    assert hung == {"rc": 0, "child": 0, "children": 0, "gc": True}
    assert late == own


@pytest.mark.slow
def test_a_failed_run_leaves_no_child(tmp_path) -> None:
    # the scenario loads (the child is forked), then --threads is refused
    got, png = _run(tmp_path, "forked", "fig10_column_prediction", "--threads", "999")
    assert got == {"rc": 2, "child": 0, "children": 0, "gc": True}
    assert png is None


def _state(pid: int) -> str | None:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return None


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the child is Linux's")
def test_a_killed_command_takes_its_child_with_it(tmp_path) -> None:
    import signal
    import time

    cmd = [sys.executable, "-m", "robosquad.cli", "run", "fig10_column_prediction",
           "--steps", "40000", "--out", str(tmp_path / "out")]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        children: list[int] = []
        deadline = time.monotonic() + 120
        while not children and p.poll() is None and time.monotonic() < deadline:
            with open(f"/proc/{p.pid}/task/{p.pid}/children") as f:
                children = [int(c) for c in f.read().split()]
            time.sleep(0.02)
        assert children, "no child was forked"
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=30)
        deadline = time.monotonic() + 10
        while _state(children[0]) not in (None, "Z") and time.monotonic() < deadline:
            time.sleep(0.02)
        assert _state(children[0]) in (None, "Z")  # killed with it (reaped or not yet)
    finally:
        if p.poll() is None:
            p.kill()


_IMPORT = r"""
import sys
from robosquad.cli import drawer

assert "matplotlib" not in sys.modules
drawer._import_drawing()
import matplotlib.artist as artist
from matplotlib.lines import Line2D

# the empty docstrings were only matplotlib's import's: kwdoc is matplotlib's own again
# and writes the property table, and set() takes the properties as before
assert artist.kwdoc.__module__ == "matplotlib.artist", artist.kwdoc
assert "linewidth" in artist.kwdoc(Line2D)
line = Line2D([0, 1], [0, 1])
line.set(lw=2.5, color="k")
assert line.get_linewidth() == 2.5
assert "matplotlib.backends.backend_agg" in sys.modules
print("ok")
"""


@pytest.mark.slow
def test_the_child_imports_matplotlib_whole_but_its_docstrings(tmp_path) -> None:
    p = subprocess.run([sys.executable, "-c", _IMPORT], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "ok"
