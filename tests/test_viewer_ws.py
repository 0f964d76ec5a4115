"""The viewer's server: websocket protocol (bad input included), static files, host checks."""

from __future__ import annotations

import asyncio
import json
import re
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import httpx
import numpy as np
import pytest
import websockets

from robosquad.api import Simulation
from robosquad.scenario.loader import ScenarioError
from robosquad.viewer import RunningViewer, ViewerConfig, ViewerServer, load_viewer_config
from robosquad.viewer.app import HANDLERS, Page
from robosquad.viewer.launcher import WS_MAX_BYTES, check_host
from robosquad.viewer.protocol import (
    MAX_MESSAGE_BYTES,
    MESSAGE_TYPES,
    decode_frame,
    encode_frame,
    parse_message,
)
from tests.test_viewer_support import column3, grid, write


@pytest.fixture(scope="module")
def running(tmp_path_factory):
    d = tmp_path_factory.mktemp("viewer")
    cli = write(d / "column.yaml", column3())
    other = write(d / "other.yaml", column3(name="other", steps=50))
    viewer = ViewerServer(cli, examples={"other": other})
    # compile the engine now: a cold JIT cache would otherwise eat the replies' timeouts
    viewer.session.advance(1)
    viewer.session.reset()
    with RunningViewer(viewer) as rv:
        yield rv


def ws_url(rv) -> str:
    return rv.url.replace("http://", "ws://") + "ws"


class Client:
    """A scripted page: JSON replies by type, binary frames decoded."""

    def __init__(self, ws):
        self.ws = ws

    async def recv(self, kind: str, timeout: float = 5.0):
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no {kind!r} message in {timeout} s")
            raw = await asyncio.wait_for(self.ws.recv(), left)
            if isinstance(raw, bytes):
                await self.ws.send('{"type": "ack"}')
                if kind == "frame":
                    return decode_frame(raw)
                continue
            msg = json.loads(raw)
            if msg["type"] == kind:
                return msg

    async def send(self, msg) -> None:
        await self.ws.send(msg if isinstance(msg, str) else json.dumps(msg))

    async def frame_at(self, step: int, timeout: float = 5.0):
        deadline = time.monotonic() + timeout
        while True:
            f = await self.recv("frame", max(0.1, deadline - time.monotonic()))
            if f["step"] == step:
                return f


def run(coro):
    return asyncio.run(coro)


BAD = [
    ("not json", "invalid message"),
    ("[1, 2]", "invalid message"),
    ('{"no_type": 1}', "invalid message"),
    ('{"type": "launch_missiles"}', "does not match"),
    ('{"type": "start", "extra": 1}', "extra"),
    ('{"type": "step", "n": 0}', "greater than or equal"),
    ('{"type": "step", "n": "many"}', "integer"),
    ('{"type": "speed", "steps_per_second": -3}', "greater than"),
    ('{"type": "switch", "name": "teleport", "on": true}', "name"),
    ('{"type": "switch", "name": "avoid", "on": true, "robots": [99]}', "unknown robot"),
    ('{"type": "noise", "levels": {"sensing.robot.distance_variance": -1}}', "greater than"),
    ('{"type": "noise", "levels": {"robot_distance_sd": 0.1}}', "sensing.robot.distance_variance"),
    ('{"type": "noise", "levels": {"actuator.motion_error": 2}}', "<= 1"),
    ('{"type": "noise", "levels": {"gremlins": 1}}', "gremlins"),
    ('{"type": "load", "name": "/etc/passwd"}', "unknown example"),
    ('{"type": "load", "name": "../../secret"}', "unknown example"),
    ('{"type": "select", "robot": 12345}', "unknown robot"),
    ("x" * (MAX_MESSAGE_BYTES + 1), "too large"),
    ('{"type": "step", "n": 1, "pad": "' + "y" * 100_000 + '"}', "too large"),
    (b"\x00\x01binary", "binary"),
]


def test_bad_messages_get_error_replies_and_the_server_keeps_running(running):
    viewer = running.viewer

    async def main():
        async with websockets.connect(ws_url(running), max_size=None) as ws:
            c = Client(ws)
            await c.recv("scene")
            for raw, expect in BAD:
                await c.send(raw) if isinstance(raw, str) else await ws.send(raw)
                reply = await c.recv("error")
                assert expect in reply["error"], (raw[:60], reply)
            # still serving this connection: a valid command works
            await c.send({"type": "hello"})
            scene = await c.recv("scene")
            assert scene["ids"] == [0, 1, 2]

    before = viewer.errors_sent
    steps_before = viewer.session.sim.steps_done
    avoid_before = viewer.session.sim.switch("avoid").tolist()
    run(main())
    assert viewer.errors_sent - before == len(BAD)
    # the refused steps, loads and switches left the simulation as it was
    assert viewer.session.sim.steps_done == steps_before
    assert viewer.session.sim.switch("avoid").tolist() == avoid_before
    assert running.thread.is_alive()


def test_message_beyond_the_websocket_limit_closes_only_that_connection(running):
    async def main():
        async with websockets.connect(ws_url(running), max_size=None) as ws:
            await ws.send("z" * (WS_MAX_BYTES + 10))
            with pytest.raises(websockets.ConnectionClosed) as info:
                for _ in range(100):
                    await ws.recv()
            assert info.value.rcvd is not None and info.value.rcvd.code == 1009
        async with websockets.connect(ws_url(running)) as ws:  # a new page is served
            scene = await Client(ws).recv("scene")
            assert scene["title"] == running.viewer.session.sim.scenario.name

    run(main())
    assert running.thread.is_alive()


def test_commands_change_the_server_state(running):
    viewer = running.viewer

    async def main():
        async with websockets.connect(ws_url(running)) as ws:
            c = Client(ws)
            await c.recv("scene")
            await c.send({"type": "load", "name": ""})
            await c.recv("scene")
            await c.send({"type": "step", "n": 5})
            f = await c.frame_at(5)
            assert viewer.session.sim.steps_done == 5
            np.testing.assert_allclose(f["pose"], viewer.session.sim.pose, atol=1e-5)
            await c.send({"type": "switch", "name": "avoid", "on": False, "robots": [2]})
            st = await c.recv("state")
            assert st["switches"]["avoid"] == [1, 1, 0]
            assert viewer.session.sim.switch("avoid").tolist() == [True, True, False]
            await c.send({"type": "switch", "name": "communication", "on": False})
            st = await c.recv("state")
            assert st["switches"]["communication"] == [0, 0, 0]
            await c.send({"type": "noise", "levels": {"sensing.robot.distance_variance": 0.0025}})
            st = await c.recv("state")
            assert st["noise"]["sensing.robot.distance_variance"] == 0.0025
            await c.send({"type": "select", "robot": 1})
            rob = await c.recv("robot")
            assert rob["id"] == 1 and rob["leaders"][0]["id"] == 0 and "formation" in rob["forces"]
            await c.send({"type": "debug", "on": True})
            f = await c.recv("frame")
            assert f["debug"] and f["forces"].shape == (5, 3, 2) and f["visible"].shape == (2,)
            await c.send({"type": "speed", "steps_per_second": None})
            await c.send({"type": "start"})
            deadline = time.monotonic() + 10
            while viewer.session.sim.steps_done < 40:
                await c.recv("frame")
                assert time.monotonic() < deadline
            await c.send({"type": "pause"})
            st = await c.recv("state")
            assert st["running"] is False
            await c.send({"type": "reset"})
            f = await c.frame_at(0)
            assert viewer.session.sim.steps_done == 0
            # switches and noise survive a reset
            assert viewer.session.sim.switch("avoid").tolist() == [True, True, False]
            await c.send({"type": "load", "name": "other"})
            scene = await c.recv("scene")
            assert scene["name"] == "other" and scene["title"] == "other"
            assert viewer.session.current == "other" and viewer.session.sim.scenario.name == "other"
            await c.send({"type": "load", "name": ""})
            scene = await c.recv("scene")
            assert scene["title"] == "column3"

    run(main())


def test_frames_round_trip_the_step_info():
    sim = Simulation(column3())
    info = sim.step(3)
    buf = encode_frame(
        step=3, time=0.3, error=0.5, pose=sim.pose, running=True, rate=7.0, epoch=9, info=info
    )
    f = decode_frame(buf)
    assert (f["step"], f["epoch"], f["running"], f["debug"]) == (3, 9, True, True)
    np.testing.assert_allclose(f["pose"], sim.pose, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(f["forces"][4], info.total_force[0], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(f["points"][1], info.predicted_point[0], rtol=1e-5, atol=1e-5)
    assert f["visible"].tolist() == info.leader_visible[0].tolist()
    small = decode_frame(
        encode_frame(step=0, time=0, error=0, pose=sim.pose, running=False, rate=0)
    )
    assert not small["debug"] and len(buf) > 32 + 3 * 12


def test_parse_message_accepts_every_known_command():
    good = [
        {"type": "start"},
        {"type": "pause"},
        {"type": "step", "n": 3},
        {"type": "reset", "seed": 4},
        {"type": "speed", "steps_per_second": 12.5},
        {"type": "speed", "steps_per_second": None},
        {"type": "switch", "name": "goal", "on": False},
        {"type": "noise", "levels": {"actuator.motion_error": 0.1}},
        {"type": "debug", "on": True},
        {"type": "select", "robot": None},
        {"type": "load", "name": "x"},
        {"type": "ack"},
        {"type": "hello"},
    ]
    for m in good:
        msg, err = parse_message(json.dumps(m))
        assert err is None and msg.type == m["type"], (m, err)


def test_only_the_static_folder_is_served(running):
    base = running.url.rstrip("/")
    with httpx.Client() as h:
        page = h.get(base + "/")
        assert page.status_code == 200 and "robosquad viewer" in page.text
        assert "default-src 'none'" in page.headers["content-security-policy"]
        assert h.get(base + "/static/app.js").status_code == 200
        # app.py and api.py exist just outside static/, so only confinement makes these 404
        for bad in (
            "/static/../app.py",
            "/static/%2e%2e/app.py",
            "/static/..%2fapp.py",
            "/static//etc/passwd",
            "/app.py",
            "/etc/passwd",
            "/static/nope.js",
            "/static/%2e%2e/%2e%2e/api.py",
        ):
            r = h.get(base + bad)
            assert r.status_code == 404, (bad, r.status_code)
            assert "import" not in r.text
        # DNS rebinding: a foreign Host header is refused
        assert h.get(base + "/", headers={"host": "evil.example"}).status_code == 400
        assert h.get(base + "/status").json()["robots"] == 3


def test_cross_site_pages_cannot_open_the_websocket(running):
    async def main():
        with pytest.raises(websockets.InvalidStatus):
            async with websockets.connect(ws_url(running), origin="http://evil.example"):
                pass

    run(main())


def test_other_hosts_warn_and_loopback_does_not():
    with pytest.warns(RuntimeWarning, match="anyone who can reach"):
        check_host("0.0.0.0")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_host("127.0.0.1")


def test_viewer_config_file(tmp_path):
    p = tmp_path / "viewer.yaml"
    p.write_text("viewer:\n  theme: mono\n  zoom_step: 2\n  colour: {robot: '#ff0000'}\n")
    cfg = load_viewer_config(p)
    assert cfg.theme == "mono" and cfg.zoom_step == 2 and cfg.colour.robot == "#ff0000"
    assert cfg.colour.background == ViewerConfig().colour.background  # the rest kept
    p.write_text("theme: sepia\n")
    with pytest.raises(ScenarioError, match="theme"):
        load_viewer_config(p)
    p.write_text("zoom: 2\n")
    with pytest.raises(ScenarioError, match="unknown key"):
        load_viewer_config(p)


def test_view_command_prints_the_url_and_serves(tmp_path):
    scen = write(tmp_path / "c.yaml", column3())
    proc = subprocess.Popen(
        [sys.executable, "-m", "robosquad.cli", "view", str(scen), "--no-browser", "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        assert "http://127.0.0.1:" in line, (line, proc.stderr.read() if proc.poll() else "")
        url = line.split()[2]
        for _ in range(50):
            try:
                r = httpx.get(url + "status", timeout=2)
                break
            except httpx.TransportError:
                time.sleep(0.1)
        assert r.status_code == 200 and r.json()["title"] == "column3"
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_view_command_warns_for_other_hosts_and_rejects_bad_files(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("schema_version: 1\nrobots: []\n")
    r = subprocess.run(
        [sys.executable, "-m", "robosquad.cli", "view", str(bad), "--no-browser"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "robots" in r.stderr
    scen = write(tmp_path / "c.yaml", column3())
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "robosquad.cli",
            "view",
            str(scen),
            "--no-browser",
            "--host",
            "0.0.0.0",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        assert "http://" in line
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=10)
    assert "warning" in err and "0.0.0.0" in err


# ----------------------------------------------------------------------------- the clock
ACK = parse_message('{"type": "ack"}')[0]


class FakeClock:
    """Time that moves only when the test moves it."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class Sink:
    """A page's socket that keeps what the server sends it."""

    def __init__(self) -> None:
        self.frames: list[dict] = []
        self.json: list[dict] = []

    async def send_bytes(self, data: bytes) -> None:
        self.frames.append(decode_frame(data))

    async def send_json(self, data: dict) -> None:
        self.json.append(data)


class Horizon(Exception):
    pass


def clocked_server(tmp_path, *, speed, max_fps):
    """A server on a fake clock, its simulation long enough never to stop on its own."""
    cfg = ViewerConfig(speed=speed, max_fps=max_fps)
    clock = FakeClock()
    viewer = ViewerServer(column3(steps=100_000), examples={}, config=cfg, clock=clock)
    return viewer, clock


def run_clock_for(viewer, clock, seconds, *, acks=True, debug=False) -> Sink:
    """Run the server's own clock loop, with one page, for ``seconds`` of fake time:
    its sleep moves the fake clock instead of waiting. With ``acks`` the page
    acknowledges every frame before the next period (it draws each one in time)."""
    sink = Sink()
    page = Page(sink, debug=debug)

    async def sleep(delay):
        if acks:
            for _ in range(page.in_flight):
                await viewer.handle(page, ACK)
        if clock.t + delay > seconds:
            raise Horizon
        clock.t += delay
        await asyncio.sleep(0)

    async def main():
        viewer.pages.add(page)
        with pytest.raises(Horizon):
            await viewer.run_clock(sleep=sleep)

    run(main())
    return sink


# 64 frames/s and speeds that are multiples of 1/2 step per period keep every time and
# credit exact in binary floating point, so the counts below are exact.
def test_the_clock_steps_at_the_set_speed_and_sends_a_frame_per_new_step(tmp_path):
    viewer, clock = clocked_server(tmp_path, speed=32, max_fps=64)
    viewer.session.start()
    sink = run_clock_for(viewer, clock, 2.0)
    # 32 steps/s for 2 s of clock time; frames: the first state, then one per step
    assert viewer.session.sim.steps_done == 64
    assert [f["step"] for f in sink.frames] == list(range(65))
    assert viewer.session.stats.rate == 32.0  # steps over the last second of clock time
    assert sink.frames[-1]["rate"] == 32.0 and sink.frames[-1]["running"]


def test_the_clock_sends_at_most_max_fps_frames_while_stepping_faster(tmp_path):
    viewer, clock = clocked_server(tmp_path, speed=200, max_fps=64)
    viewer.session.start()
    sink = run_clock_for(viewer, clock, 2.0)
    assert viewer.session.sim.steps_done == 400  # 200 steps/s x 2 s
    # periods at t = 0, 1/64, ..., 2: one frame each, every one a newer state
    steps = [f["step"] for f in sink.frames]
    assert len(steps) == 1 + 64 * 2
    assert steps[0] == 0 and steps[-1] == 400
    assert all(3 <= b - a <= 4 for a, b in zip(steps, steps[1:], strict=False))


def test_a_thousand_robots_get_a_frame_per_step_at_30_steps_per_second():
    """What the page's frame-rate floor used to check by the wall clock, exactly: at 30
    steps/s (about 32 here, to keep times exact) a page on the debug overlay gets every
    step of 1,000 robots, forces and points included."""
    clock = FakeClock()
    cfg = ViewerConfig(speed=32, max_fps=64)
    viewer = ViewerServer(grid(), examples={}, config=cfg, clock=clock)
    viewer.session.start()
    sink = run_clock_for(viewer, clock, 0.5, debug=True)
    assert [f["step"] for f in sink.frames] == list(range(17))  # 32 steps/s x 0.5 s
    assert all(f["n"] == 1000 for f in sink.frames)
    # step 0 has no step info yet, so its frame cannot carry the debug arrays
    assert not sink.frames[0]["debug"]
    assert all(
        f["debug"] and f["e"] == 999 and f["forces"].shape == (5, 1000, 2) for f in sink.frames[1:]
    )
    np.testing.assert_allclose(sink.frames[-1]["pose"], viewer.session.sim.pose, atol=1e-4)


def test_a_page_that_does_not_acknowledge_gets_two_frames_a_second(tmp_path):
    viewer, clock = clocked_server(tmp_path, speed=200, max_fps=64)
    viewer.session.start()
    sink = run_clock_for(viewer, clock, 2.0, acks=False)
    # two frames in flight at t = 0 and 1/64; the ack timeout (1 s) lets two more go at
    # t = 1 + 1/64 and 1 + 2/64; the simulation does not wait for the page
    assert [f["step"] for f in sink.frames] == [0, 3, 203, 206]
    assert viewer.session.sim.steps_done == 400


def test_the_default_frame_rate_paces_a_set_speed_within_one_step(tmp_path):
    viewer, clock = clocked_server(tmp_path, speed=30, max_fps=60)
    viewer.session.start()
    sink = run_clock_for(viewer, clock, 2.0)
    # 1/60 s is not exact in binary: rounding may move one step across the horizon
    assert abs(viewer.session.sim.steps_done - 60) <= 1
    assert [f["step"] for f in sink.frames] == list(range(viewer.session.sim.steps_done + 1))


def test_as_fast_as_it_goes_still_sends_one_frame_per_period(tmp_path):
    viewer, clock = clocked_server(tmp_path, speed=None, max_fps=64)
    viewer.session.start()
    sink = run_clock_for(viewer, clock, 3 / 64)
    steps = [f["step"] for f in sink.frames]
    assert len(steps) == 4  # periods at t = 0, 1/64, 2/64, 3/64
    assert steps[0] > 0 and all(b > a for a, b in zip(steps, steps[1:], strict=False))
    assert steps[-1] == viewer.session.sim.steps_done


def test_a_paused_session_takes_no_steps_and_sends_one_frame(tmp_path):
    viewer, clock = clocked_server(tmp_path, speed=200, max_fps=64)
    sink = run_clock_for(viewer, clock, 1.0)
    assert viewer.session.sim.steps_done == 0
    assert [f["step"] for f in sink.frames] == [0]


def test_every_page_message_type_has_a_handler():
    assert set(HANDLERS) == set(MESSAGE_TYPES)


CHANGES = [
    ({"type": "step", "n": 3}, lambda s: s.sim.steps_done == 3),
    ({"type": "start"}, lambda s: s.running),
    ({"type": "pause"}, lambda s: not s.running),
    ({"type": "speed", "steps_per_second": 7}, lambda s: s.speed == 7),
    ({"type": "switch", "name": "goal", "on": False}, lambda s: not s.sim.switch("goal").any()),
    ({"type": "noise", "levels": {"actuator.motion_error": 0.2}},
     lambda s: s.sim.noise["actuator.motion_error"] == 0.2),
    ({"type": "reset"}, lambda s: s.sim.steps_done == 0),
    ({"type": "load", "name": "other"}, lambda s: s.current == "other"),
]


def test_commands_change_the_session_only_under_its_lock(tmp_path):
    """One concurrency model: while another thread holds the session's lock, no
    command changes the session; each goes through once the lock is free."""
    other = write(tmp_path / "other.yaml", column3(name="other"))
    viewer = ViewerServer(column3(), examples={"other": other})
    session = viewer.session
    for raw, changed in CHANGES:
        msg, err = parse_message(json.dumps(raw))
        assert err is None
        page = Page(Sink())
        viewer.pages.add(page)
        worker = threading.Thread(target=lambda m=msg, p=page: run(viewer.handle(p, m)))
        with session.lock:
            before = session.state_message()
            worker.start()
            worker.join(timeout=0.1)
            assert worker.is_alive(), raw  # waiting for the lock
            assert session.state_message() == before, raw
        worker.join(timeout=30)
        assert not worker.is_alive() and changed(session), raw
        viewer.pages.discard(page)


def test_the_manual_clock_example_in_the_docs_runs(capsys):
    """docs/viewer.md's contributor example runs as written and prints what it says."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "viewer.md").read_text("utf-8")
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, flags=re.S) if "ManualClock" in b]
    assert len(blocks) == 1
    exec(compile(blocks[0], "docs/viewer.md", "exec"), {})  # noqa: S102 - our own documentation
    assert capsys.readouterr().out.split() == ["32"]  # 1 s at 32 steps/s
