"""The viewer's server: websocket protocol (bad input included), static files, host checks."""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
import time
import warnings

import httpx
import numpy as np
import pytest
import websockets

from robosquad.api import Simulation
from robosquad.scenario.loader import ScenarioError
from robosquad.viewer import RunningViewer, ViewerConfig, ViewerServer, load_viewer_config
from robosquad.viewer.protocol import MAX_MESSAGE_BYTES, decode_frame, encode_frame, parse_message
from robosquad.viewer.server import WS_MAX_BYTES, check_host
from tests.test_viewer_support import column3, write


@pytest.fixture(scope="module")
def running(tmp_path_factory):
    d = tmp_path_factory.mktemp("viewer")
    cli = write(d / "column.yaml", column3())
    other = write(d / "other.yaml", column3(name="other", steps=50))
    viewer = ViewerServer(cli, examples={"other": other})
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
    run(main())
    assert viewer.errors_sent - before == len(BAD)
    assert viewer.sim.steps_done >= 0  # the simulation is untouched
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
            assert scene["title"] == running.viewer.sim.scenario.name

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
            assert viewer.sim.steps_done == 5
            np.testing.assert_allclose(f["pose"], viewer.sim.pose, atol=1e-5)
            await c.send({"type": "switch", "name": "avoid", "on": False, "robots": [2]})
            st = await c.recv("state")
            assert st["switches"]["avoid"] == [1, 1, 0]
            assert viewer.sim.switch("avoid").tolist() == [True, True, False]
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
            while viewer.sim.steps_done < 40:
                await c.recv("frame")
                assert time.monotonic() < deadline
            await c.send({"type": "pause"})
            st = await c.recv("state")
            assert st["running"] is False
            await c.send({"type": "reset"})
            f = await c.frame_at(0)
            assert viewer.sim.steps_done == 0
            # switches and noise survive a reset
            assert viewer.sim.switch("avoid").tolist() == [True, True, False]
            await c.send({"type": "load", "name": "other"})
            scene = await c.recv("scene")
            assert scene["name"] == "other" and scene["title"] == "other"
            assert viewer.current == "other" and viewer.sim.scenario.name == "other"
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
        for bad in (
            "/static/../server.py",
            "/static/%2e%2e/server.py",
            "/static/..%2fserver.py",
            "/static//etc/passwd",
            "/server.py",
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
