"""The viewer's server: one live :class:`~robosquad.api.Simulation`, streamed to pages.

The server owns the clock. A background task advances the simulation at the
requested speed (or as fast as it goes) and sends each connected page a binary
frame (:func:`~robosquad.viewer.protocol.encode_frame`) at most ``max_fps`` times a
second, and only once the page has acknowledged the previous one, so a slow page
never builds a backlog. Commands from pages are validated JSON messages
(:mod:`robosquad.viewer.protocol`); a bad one gets an ``error`` reply.

Only the package's ``static`` folder is served; a page may load only the shipped
examples (by name) and the scenario given on the command line.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import socket
import threading
import time
import warnings
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import numpy as np
from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from ..api import Simulation
from ..metrics import instantaneous_errors
from ..scenario import Scenario
from . import protocol
from .config import ViewerConfig
from .examples import shipped_examples

STATIC = Path(__file__).with_name("static")
LOOPBACK = {"127.0.0.1", "localhost", "::1"}
CLI_NAME = ""  # the name under which the page asks for the command-line scenario
WS_MAX_BYTES = 1 << 20  # the websocket layer closes the connection above this (1009)
MAX_IN_FLIGHT = 2  # frames a page may have unacknowledged

CSP = (
    "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
    "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
)


@dataclass(eq=False)
class _Client:
    ws: WebSocket
    debug: bool = False
    selected: int | None = None
    in_flight: int = 0  # frames sent and not yet acknowledged
    last_send: float = 0.0
    sent_step: int = -1
    sent_epoch: int = -1
    lock: asyncio.Lock = field(default_factory=asyncio.Lock)

    async def send_json(self, data: dict) -> None:
        async with self.lock:
            await self.ws.send_json(data)

    async def send_bytes(self, data: bytes) -> None:
        async with self.lock:
            await self.ws.send_bytes(data)


class ViewerServer:
    """The viewer application around one scenario.

    ``scenario`` is the command-line scenario (a path, mapping or Scenario);
    ``examples`` maps names to the shipped example files the page may load
    (default: :func:`~robosquad.viewer.examples.shipped_examples`).
    """

    def __init__(
        self,
        scenario: str | Path | Mapping | Scenario,
        *,
        seed: int | None = None,
        config: ViewerConfig | None = None,
        examples: Mapping[str, str | Path] | None = None,
        host: str = "127.0.0.1",
    ):
        self.config = config or ViewerConfig()
        self.examples = {
            str(k): Path(v)
            for k, v in (shipped_examples() if examples is None else examples).items()
        }
        self.cli_source = scenario
        self.cli_label = Path(scenario).name if isinstance(scenario, str | Path) else "scenario"
        self.seed = seed
        self.host = host
        self.clients: set[_Client] = set()
        self.running = False
        self.speed: float | None = self.config.speed
        self.epoch = 0
        self.stats = {"step_ms": 0.0, "serialize_ms": 0.0, "rate": 0.0}
        # One concurrency model: every change happens on the server's event loop (the
        # clock and the message handlers are coroutines of one loop, so they never run
        # at once), and every change to the session (simulation, running, speed, clock
        # credit) is made holding this lock, so that code on another thread (a test, a
        # notebook holding a RunningViewer) that takes it sees a consistent session.
        self._lock = threading.RLock()
        self._credit = 0.0
        self._rate_window: deque[tuple[float, int]] = deque(maxlen=240)
        self._task: asyncio.Task | None = None
        self._frame_cache: dict[tuple[bool, bool], bytes] = {}
        self.messages_handled = 0
        self.errors_sent = 0
        self._load(scenario, CLI_NAME)
        self.app = self._make_app()

    # ------------------------------------------------------------------ simulation
    def _load(self, source, name: str) -> None:
        sim = Simulation(source, seed=self.seed)
        with self._lock:
            self.sim = sim
            self.current = name
            self.running = False
            self._after_reset()
            sc = sim.scenario
            self.leader_mask = [not r.follow for r in sc.robots]
            self.stop_at: int | None = sc.simulation.steps
            self.index_of = {rid: k for k, rid in enumerate(sim.robot_ids)}

    def _after_reset(self) -> None:
        self.epoch = (self.epoch + 1) % 65536
        self.prev_pose = self.sim.pose
        self.error = 0.0
        self.last_info = None
        self._credit = 0.0
        self._frame_cache.clear()
        self._rate_window.clear()

    def advance(self, n: int) -> None:
        """Advance the simulation n steps (the clock calls this; so do step commands)."""
        with self._lock:
            t0 = time.perf_counter()
            info = None
            for _ in range(n):
                info = self.sim.step()
            pose = self.sim.pose
            e = instantaneous_errors(np.stack([self.prev_pose, pose]), self.sim.formation)
            self.error = float(e.mean()) if e.size else 0.0
            self.prev_pose = pose
            self.last_info = info
            self._frame_cache.clear()
            dt = (time.perf_counter() - t0) * 1000 / max(n, 1)
            self.stats["step_ms"] = (
                dt if self.stats["step_ms"] == 0 else 0.9 * self.stats["step_ms"] + 0.1 * dt
            )
            now = time.perf_counter()
            self._rate_window.append((now, self.sim.steps_done))
            while self._rate_window and now - self._rate_window[0][0] > 1.0:
                self._rate_window.popleft()
            if len(self._rate_window) >= 2:
                (t_a, s_a), (t_b, s_b) = self._rate_window[0], self._rate_window[-1]
                self.stats["rate"] = (s_b - s_a) / (t_b - t_a) if t_b > t_a else 0.0
            if self.stop_at is not None and self.sim.steps_done >= self.stop_at and self.running:
                self.running = False
                self.stop_at = None

    async def _step_many(self, n: int) -> None:
        """n steps in slices of about 30 ms, letting other messages and frames through."""
        sim = self.sim
        while n > 0 and self.sim is sim and not self.running:
            step_s = max(self.stats["step_ms"], 0.01) / 1000
            k = max(1, min(n, int(0.03 / step_s)))
            self.advance(k)
            n -= k
            if n:
                await asyncio.sleep(0)

    def frame(self, debug: bool) -> bytes:
        debug = debug and self.last_info is not None
        key = (debug, self.running)
        cached = self._frame_cache.get(key)
        if cached is not None:
            return cached
        with self._lock:
            t0 = time.perf_counter()
            data = protocol.encode_frame(
                step=self.sim.steps_done,
                time=self.sim.time,
                error=self.error,
                pose=self.sim.pose,
                running=self.running,
                rate=self.stats["rate"] if self.running else 0.0,
                epoch=self.epoch,
                info=self.last_info if debug else None,
            )
            ms = (time.perf_counter() - t0) * 1000
            s = self.stats["serialize_ms"]
            self.stats["serialize_ms"] = ms if s == 0 else 0.9 * s + 0.1 * ms
        self._frame_cache[key] = data
        return data

    # ------------------------------------------------------------------ messages out
    def scene_message(self) -> dict[str, Any]:
        sim = self.sim
        sc = sim.scenario
        return {
            "type": "scene",
            "name": self.current,
            "title": sc.name,
            "description": sc.description,
            "epoch": self.epoch,
            "ids": sim.robot_ids,
            "radii": [float(r) for r in sim.radii],
            "leaders": self.leader_mask,
            "edges": [list(e) for e in sim.edges],
            "polygons": [np.round(p, 4).tolist() for p in sim.polygons],
            "bounds": list(sc.world.bounds) if sc.world.bounds else None,
            "ranges": list(sim.sensor_ranges),
            "dt": sc.simulation.dt,
            "steps": sc.simulation.steps,
            "examples": list(self.examples),
            "cli": self.cli_label,
            "config": self.config.model_dump(mode="json"),
            "noise_names": list(protocol.NOISE_LEVELS),
            "noise_fields": [
                {"name": f.path, "label": f.label, "unit": f.unit,
                 "max": None if f.maximum == float("inf") else f.maximum}
                for f in protocol.NOISE
            ],
        }

    def state_message(self) -> dict[str, Any]:
        with self._lock:
            return {
                "type": "state",
                "running": self.running,
                "speed": self.speed,
                "step": self.sim.steps_done,
                "time": self.sim.time,
                "epoch": self.epoch,
                "switches": {n: self.sim.switch(n).astype(int).tolist() for n in protocol.SWITCHES},
                "noise": self.sim.noise,
                "stats": dict(self.stats),
            }

    def robot_message(self, rid: int) -> dict[str, Any]:
        with self._lock:
            sim = self.sim
            k = self.index_of[rid]
            pose = sim.pose[k]
            vel = sim.velocity[k]
            wheels = sim.wheel_speeds[k]
            info = self.last_info
            forces = {}
            if info is not None:
                for f in protocol.FORCE_ORDER:
                    fx, fy = getattr(info, f + "_force")[0, k]
                    forces[f] = [round(float(fx), 4), round(float(fy), 4)]
            leaders = []
            for j, (a, b) in enumerate(sim.edges):
                if a != k:
                    continue
                item: dict[str, Any] = {"id": sim.robot_ids[b]}
                if info is not None:
                    item["visible"] = bool(info.leader_visible[0, j])
                    item["in_range"] = bool(info.leader_in_range[0, j])
                leaders.append(item)
            followers = [sim.robot_ids[a] for a, b in sim.edges if b == k]
            return {
                "type": "robot",
                "id": rid,
                "step": sim.steps_done,
                "pose": [float(pose[0]), float(pose[1]), math.degrees(float(pose[2]))],
                "v": float(vel[0]),
                "omega": math.degrees(float(vel[1])),
                "wheels": [float(wheels[0]), float(wheels[1])],
                "forces": forces,
                "leaders": leaders,
                "followers": followers,
                "group_leader": self.leader_mask[k],
                "sees_leader": bool(info.sees_leader[0, k]) if info is not None else None,
                "switches": {n: bool(sim.switch(n)[k]) for n in protocol.SWITCHES},
            }

    async def _broadcast_json(self, data: dict) -> None:
        for c in list(self.clients):
            with contextlib.suppress(Exception):
                await c.send_json(data)

    async def _send_frame(self, c: _Client, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and c.in_flight >= MAX_IN_FLIGHT and now - c.last_send < 1.0:
            return
        if not force and c.sent_step == self.sim.steps_done and c.sent_epoch == self.epoch:
            return
        data = self.frame(c.debug)
        c.in_flight = c.in_flight + 1 if now - c.last_send < 1.0 else 1
        c.last_send = now
        c.sent_step, c.sent_epoch = self.sim.steps_done, self.epoch
        await c.send_bytes(data)
        if c.selected is not None and c.selected in self.index_of:
            await c.send_json(self.robot_message(c.selected))

    # ------------------------------------------------------------------ commands
    async def handle(self, c: _Client, msg) -> None:
        self.messages_handled += 1
        kind = msg.type
        if kind == "ack":
            c.in_flight = max(0, c.in_flight - 1)
            return
        if kind == "hello":
            await c.send_json(self.scene_message())
        elif kind == "start":
            with self._lock:
                if self.stop_at is not None and self.sim.steps_done >= self.stop_at:
                    self.stop_at = None
                self.running = True
                self._credit = 0.0
        elif kind == "pause":
            with self._lock:
                self.running = False
        elif kind == "step":
            with self._lock:
                self.running = False
            await self._step_many(msg.n)
        elif kind == "reset":
            with self._lock:
                self.running = False
                self.sim.reset(msg.seed)
                self.stop_at = self.sim.scenario.simulation.steps
                self._after_reset()
        elif kind == "speed":
            with self._lock:
                self.speed = msg.steps_per_second
                self._credit = 0.0
        elif kind == "switch":
            robots = msg.robots
            if robots is not None:
                bad = sorted(set(robots) - set(self.index_of))
                if bad:
                    raise ValueError(f"unknown robot id(s) {bad[:10]}")
            with self._lock:
                self.sim.set_switch(msg.name, msg.on, robots=robots)
        elif kind == "noise":
            with self._lock:
                self.sim.set_noise(msg.levels)
        elif kind == "debug":
            c.debug = msg.on
            await self._send_frame(c, force=True)
            return
        elif kind == "select":
            if msg.robot is not None and msg.robot not in self.index_of:
                raise ValueError(f"unknown robot id {msg.robot}")
            c.selected = msg.robot
            if msg.robot is not None:
                await c.send_json(self.robot_message(msg.robot))
            return
        elif kind == "load":
            if msg.name == CLI_NAME:
                source = self.cli_source
            elif msg.name in self.examples:
                source = self.examples[msg.name]
            else:
                raise ValueError(
                    f"unknown example {msg.name!r}; the page may load: {list(self.examples)}"
                )
            self._load(source, msg.name)
            for other in self.clients:
                other.selected = None
            await self._broadcast_json(self.scene_message())
        await self._broadcast_json(self.state_message())
        for other in list(self.clients):
            with contextlib.suppress(Exception):
                await self._send_frame(other, force=other is c)

    # ------------------------------------------------------------------ clock
    def _tick_clock(self, t0: float, last: float, period: float) -> None:
        """One frame period's steps: as many as fit in 70% of it (fastest), or the
        credit the set speed has earned since the last frame."""
        if self.speed is None:
            deadline = t0 + 0.7 * period
            self.advance(1)
            while self.running and time.perf_counter() < deadline:
                self.advance(1)
        else:
            self._credit += (t0 - last) * self.speed
            step_s = max(self.stats["step_ms"], 0.01) / 1000
            cap = max(1, int(0.7 * period / step_s))
            n = min(int(self._credit), cap)
            if n:
                self.advance(n)
                self._credit -= n
            self._credit = min(self._credit, max(1.0, self.speed * period))

    async def _clock(self) -> None:
        last = time.perf_counter()
        was_running = False
        while True:
            period = 1.0 / self.config.max_fps
            t0 = time.perf_counter()
            if self.running:
                try:
                    with self._lock:
                        self._tick_clock(t0, last, period)
                except Exception as exc:  # noqa: BLE001 - report it, keep serving
                    with self._lock:
                        self.running = False
                    await self._broadcast_json(
                        {"type": "error", "error": f"simulation stopped: {exc}"}
                    )
            last = t0
            if was_running != self.running:
                await self._broadcast_json(self.state_message())
                was_running = self.running
            for c in list(self.clients):
                try:
                    await self._send_frame(c)
                except Exception:  # noqa: BLE001 - a page that went away
                    self.clients.discard(c)
            await asyncio.sleep(max(0.001, period - (time.perf_counter() - t0)))

    # ------------------------------------------------------------------ web app
    async def _index(self, request: Request):
        return FileResponse(STATIC / "index.html", headers=_headers())

    async def _status(self, request: Request):
        """Read-only summary of the server's state (for tools and tests)."""
        return JSONResponse(self.snapshot(), headers=_headers())

    def snapshot(self) -> dict[str, Any]:
        st = self.state_message()
        st.update(
            name=self.current,
            title=self.sim.scenario.name,
            robots=len(self.sim.robot_ids),
            clients=len(self.clients),
            messages=self.messages_handled,
            errors=self.errors_sent,
        )
        return st

    async def _ws(self, ws: WebSocket) -> None:
        origin = ws.headers.get("origin")
        host = ws.headers.get("host", "")
        if origin is not None and urlsplit(origin).netloc != host:
            await ws.close(code=1008)
            return
        await ws.accept()
        c = _Client(ws, debug=self.config.debug)
        self.clients.add(c)
        try:
            await c.send_json(self.scene_message())
            await c.send_json(self.state_message())
            await self._send_frame(c, force=True)
            while True:
                event = await ws.receive()
                if event["type"] == "websocket.disconnect":
                    break
                raw = event.get("text")
                if raw is None:
                    raw = event.get("bytes")
                msg, err = protocol.parse_message(raw)
                if err is None:
                    try:
                        await self.handle(c, msg)
                    except (ValueError, KeyError) as exc:
                        err = str(exc.args[0]) if exc.args else str(exc)
                    except Exception as exc:  # noqa: BLE001 - keep serving
                        err = f"{type(exc).__name__}: {exc}"
                if err is not None:
                    self.errors_sent += 1
                    await c.send_json({"type": "error", "error": err})
        except WebSocketDisconnect:
            pass
        finally:
            self.clients.discard(c)

    @contextlib.asynccontextmanager
    async def _lifespan(self, app):
        self._task = asyncio.create_task(self._clock())
        try:
            yield
        finally:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task

    def _make_app(self) -> Starlette:
        allowed = ["*"] if self.host not in LOOPBACK else ["127.0.0.1", "localhost", "[::1]", "::1"]
        return Starlette(
            routes=[
                Route("/", self._index),
                Route("/status", self._status),
                WebSocketRoute("/ws", self._ws),
                Mount("/static", app=StaticFiles(directory=STATIC), name="static"),
            ],
            middleware=[Middleware(TrustedHostMiddleware, allowed_hosts=allowed)],
            lifespan=self._lifespan,
        )


def _headers() -> dict[str, str]:
    return {
        "Content-Security-Policy": CSP,
        "X-Content-Type-Options": "nosniff",
        "Cache-Control": "no-store",
        "Referrer-Policy": "no-referrer",
    }


def bind_socket(host: str, port: int) -> socket.socket:
    """A listening socket on host:port (port 0: any free port)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def url_of(sock: socket.socket, host: str) -> str:
    port = sock.getsockname()[1]
    shown = f"[{host}]" if ":" in host else host
    if host in ("0.0.0.0", "::"):
        shown = "127.0.0.1"
    return f"http://{shown}:{port}/"


def check_host(host: str) -> None:
    if host not in LOOPBACK:
        warnings.warn(
            f"binding the viewer to {host}: anyone who can reach this address can watch and "
            "control the simulation (there is no authentication)",
            RuntimeWarning,
            stacklevel=2,
        )


class RunningViewer:
    """A viewer server running on a background thread (``with`` block or start/stop)."""

    def __init__(self, viewer: ViewerServer, host: str = "127.0.0.1", port: int = 0):
        import uvicorn

        self.viewer = viewer
        self.sock = bind_socket(host, port)
        self.url = url_of(self.sock, host)
        cfg = uvicorn.Config(
            viewer.app, log_level="warning", ws_max_size=WS_MAX_BYTES, lifespan="on"
        )
        self.server = uvicorn.Server(cfg)
        self.thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [self.sock]}, daemon=True
        )

    def start(self) -> RunningViewer:
        self.thread.start()
        deadline = time.monotonic() + 10
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("viewer server did not start")
            time.sleep(0.02)
        return self

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=10)
        self.sock.close()

    def __enter__(self) -> RunningViewer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def serve(
    scenario,
    *,
    host: str = "127.0.0.1",
    port: int = 0,
    open_browser: bool = True,
    seed: int | None = None,
    config: ViewerConfig | None = None,
    examples: Mapping[str, str | Path] | None = None,
    announce=print,
    check: bool = True,
) -> None:
    """Run the viewer in the foreground until interrupted (Ctrl-C).

    ``check``: warn (``RuntimeWarning``) when ``host`` is not a loopback address.
    """
    import uvicorn

    if check:
        check_host(host)
    viewer = ViewerServer(scenario, seed=seed, config=config, examples=examples, host=host)
    sock = bind_socket(host, port)
    url = url_of(sock, host)
    announce(f"robosquad viewer: {url}  (Ctrl-C to stop)")
    if open_browser:
        import webbrowser

        threading.Timer(0.5, webbrowser.open, args=(url,)).start()
    cfg = uvicorn.Config(viewer.app, log_level="warning", ws_max_size=WS_MAX_BYTES, lifespan="on")
    uvicorn.Server(cfg).run(sockets=[sock])
