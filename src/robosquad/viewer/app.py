"""The viewer's web application: pages, the message dispatch table and the clock loop.

:class:`ViewerServer` holds one :class:`~robosquad.viewer.session.Session` and the
pages connected to it. Its clock loop (:meth:`ViewerServer.run_clock`) advances the
session at the requested speed and sends each page a binary frame
(:func:`~robosquad.viewer.protocol.encode_frame`) at most ``max_fps`` times a second,
and only while the page has fewer than two frames unacknowledged, so a slow page never
builds a backlog. Commands from pages are validated JSON messages
(:mod:`robosquad.viewer.protocol`), each handled by the function :data:`HANDLERS` holds
for its type; a bad one gets an ``error`` reply.

Sending never waits for a page: each connected page has its own bounded outbox,
drained by its own writer task. The clock and the handlers only put messages in
it; a frame finds no room while an older frame still waits (a page that does not
read loses frames, never the clock or the other pages), and a page whose outbox
of replies overflows (:data:`MAX_QUEUED_MESSAGES`) is disconnected.

Everything here runs on one event loop: the clock loop and the handlers are coroutines
of it and never run at once, and changes to the session go through its methods, which
take the session's lock.

Only the package's ``static`` folder is served; a page may load only the shipped
examples (by name) and the scenario given on the command line.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import math
import secrets
import socket
import time
from collections import deque
from collections.abc import Awaitable, Callable, Iterable, Mapping
from dataclasses import dataclass, field
from http.cookies import SimpleCookie
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlsplit

from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, PlainTextResponse
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketClose, WebSocketDisconnect

from ..scenario import Scenario
from . import editor, protocol
from .config import ViewerConfig
from .examples import shipped_examples
from .metrics_stream import MetricsFeed
from .session import Clock, Session

STATIC = Path(__file__).with_name("static")
LOOPBACK = {"127.0.0.1", "localhost", "::1"}
#: frames that may wait in a page's outbox (a newer one is dropped while one waits)
MAX_QUEUED_FRAMES = 1
#: JSON replies that may wait in a page's outbox before the page is disconnected
MAX_QUEUED_MESSAGES = 256


def allowed_hosts(host: str, extra: Iterable[str] = ()) -> list[str]:
    """The names a request's ``Host`` (and a websocket's ``Origin``) may carry.

    Loopback names always; for a viewer bound beyond loopback also the bound address
    (unless a wildcard), this machine's name and the addresses it resolves to, and
    ``extra`` (``robosquad view --allow-host``). A name that is none of these, such as
    one an attacker's page rebinds to this machine, is refused.
    """
    bound = host.strip().strip("[]").lower()
    names = {"127.0.0.1", "localhost", "::1", "[::1]"}
    if bound not in ("0.0.0.0", "::", ""):
        names |= {bound, f"[{bound}]"} if ":" in bound else {bound}
    if not is_loopback(host):
        for name in {socket.gethostname(), socket.getfqdn()}:
            if name:
                names.add(name.lower())
                with contextlib.suppress(OSError):
                    names.update(socket.gethostbyname_ex(name)[2])
    for e in extra:
        e = e.strip().lower()
        if e:
            names |= {e, f"[{e.strip('[]')}]"} if ":" in e else {e}
    return sorted(names)


class TokenGate:
    """ASGI middleware: every HTTP request and websocket must carry the viewer's token,
    as ``?token=`` in the URL (the page's first request: the reply sets a same-site,
    HTTP-only cookie that its later requests and its websocket carry), that cookie, or
    ``Authorization: Bearer``. Anything else gets 403 (a websocket: close 1008)."""

    def __init__(self, app: Any, token: str) -> None:
        self.app = app
        self.token = token

    def _cookie_name(self, scope: Any) -> str:
        server = scope.get("server") or ("", 0)
        return f"robosquad_view_{server[1]}"

    def _check(self, scope: Any) -> tuple[bool, bool]:
        """(allowed, came in the URL)."""
        want = self.token.encode()
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        for t in query.get("token", [])[:1]:
            if hmac.compare_digest(t.encode(), want):
                return True, True
        headers = {k.lower(): v for k, v in scope.get("headers", [])}
        auth = headers.get(b"authorization", b"").decode("latin-1")
        if auth.startswith("Bearer ") and hmac.compare_digest(auth[7:].encode(), want):
            return True, False
        jar: SimpleCookie = SimpleCookie()
        with contextlib.suppress(Exception):
            jar.load(headers.get(b"cookie", b"").decode("latin-1"))
        c = jar.get(self._cookie_name(scope))
        if c is not None and hmac.compare_digest(c.value.encode(), want):
            return True, False
        return False, False

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        ok, in_url = self._check(scope)
        if not ok:
            if scope["type"] == "websocket":
                await WebSocketClose(code=1008)(scope, receive, send)
            else:
                await PlainTextResponse(
                    "this viewer needs the token of the URL that robosquad view printed\n",
                    status_code=403, headers=_headers())(scope, receive, send)
            return
        if not (in_url and scope["type"] == "http"):
            await self.app(scope, receive, send)
            return
        cookie = (f"{self._cookie_name(scope)}={self.token}; Path=/; HttpOnly; "
                  "SameSite=Strict").encode("latin-1")

        async def send_cookie(message: Any) -> None:
            if message["type"] == "http.response.start":
                message = {**message,
                           "headers": [*message.get("headers", []), (b"set-cookie", cookie)]}
            await send(message)

        await self.app(scope, receive, send_cookie)


def is_loopback(host: str) -> bool:
    """``localhost`` or any loopback address (127.0.0.0/8, ::1), however written."""
    name = host.strip().strip("[]").lower()
    if name == "localhost":
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False
CLI_NAME = ""  # the name under which the page asks for the command-line scenario
MAX_IN_FLIGHT = 2  # frames a page may have unacknowledged
#: seconds after which a page that acknowledged nothing gets frames again (a lost ack
#: must not freeze it for good)
ACK_TIMEOUT_S = 1.0

#: what runs while an editor started empty has nothing to run yet
PLACEHOLDER: dict[str, Any] = {
    "name": "empty", "simulation": {"steps": 0}, "robots": [{"id": 0, "pose": [0, 0, 0]}],
}

CSP = (
    "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
    "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
)


@dataclass(eq=False)
class Page:
    """One connected page and what the server remembers about it."""

    ws: Any  # a starlette WebSocket, or anything with async send_json / send_bytes
    debug: bool = False
    selected: int | None = None
    in_flight: int = 0  # frames sent and not yet acknowledged
    last_send: float = -math.inf  # clock time of the last frame sent
    sent_step: int = -1
    sent_epoch: int = -1
    # a JSON reply and a clock frame must not interleave on the one socket
    lock: asyncio.Lock = field(default_factory=asyncio.Lock)
    dropped_frames: int = 0  # frames that found the outbox full
    gone: bool = False  # the socket failed or the page fell too far behind
    _outbox: deque = field(default_factory=deque)  # ("json" | "bytes", payload)
    _wake: asyncio.Event | None = None
    _writer: asyncio.Task | None = None

    def start_writer(self) -> None:
        """From now on sends only queue; a task of this page writes to the socket.
        (Without it, as in tests with stand-in sockets, each send awaits the socket.)"""
        self._wake = asyncio.Event()
        self._writer = asyncio.get_running_loop().create_task(self._drain())

    async def stop_writer(self) -> None:
        if self._writer is not None:
            self._writer.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await self._writer
            self._writer = None

    async def _drain(self) -> None:
        assert self._wake is not None
        try:
            while True:
                while self._outbox:
                    kind, payload = self._outbox.popleft()
                    async with self.lock:
                        if kind == "json":
                            await self.ws.send_json(payload)
                        else:
                            await self.ws.send_bytes(payload)
                self._wake.clear()
                await self._wake.wait()
        except asyncio.CancelledError:
            raise
        except Exception:  # noqa: BLE001 - the socket closed: stop writing, quietly
            self.gone = True
            self._outbox.clear()

    def _queue(self, kind: str, payload: Any) -> None:
        if self.gone:
            return
        if kind == "bytes":
            if sum(1 for k, _ in self._outbox if k == "bytes") >= MAX_QUEUED_FRAMES:
                self.dropped_frames += 1
                return
        elif len(self._outbox) >= MAX_QUEUED_MESSAGES:
            self.gone = True  # it has read nothing for a long while; let it go
            self._outbox.clear()
            if self._writer is not None:
                self._writer.cancel()
            return
        self._outbox.append((kind, payload))
        assert self._wake is not None
        self._wake.set()

    async def send_json(self, data: dict) -> None:
        if self._writer is not None:
            self._queue("json", data)
            return
        async with self.lock:
            await self.ws.send_json(data)

    async def send_bytes(self, data: bytes) -> None:
        if self._writer is not None:
            self._queue("bytes", data)
            return
        async with self.lock:
            await self.ws.send_bytes(data)


#: message type -> handler(server, page, message); a handler returns True when it
#: changed the session, and then every page gets the new state and a frame
Handler = Callable[["ViewerServer", Page, Any], Awaitable[bool]]
HANDLERS: dict[str, Handler] = {}


def _handles(kind: str):
    def register(fn: Handler) -> Handler:
        if kind not in protocol.MESSAGE_TYPES:
            raise ValueError(f"no page message has type {kind!r}")
        HANDLERS[kind] = fn
        return fn

    return register


# the editor's commands (robosquad.viewer.editor) share the dispatch table
for _kind, _fn in editor.HANDLERS.items():
    _handles(_kind)(_fn)


class ViewerServer:
    """The viewer application around one scenario.

    ``scenario`` is the command-line scenario (a path, mapping or Scenario);
    ``examples`` maps names to the shipped example files the page may load
    (default: :func:`~robosquad.viewer.examples.shipped_examples`); ``clock`` is the
    session's source of time (default ``time.perf_counter``; tests pass a fake one).
    The Starlette application is :attr:`app`.
    """

    def __init__(
        self,
        scenario: str | Path | Mapping | Scenario,
        *,
        seed: int | None = None,
        config: ViewerConfig | None = None,
        examples: Mapping[str, str | Path] | None = None,
        host: str = "127.0.0.1",
        clock: Clock = time.perf_counter,
        workspace: str | Path | None = None,
        edit: bool = False,
        token: str | None = None,
        allow_hosts: Iterable[str] = (),
    ):
        self.config = config or ViewerConfig()
        #: the secret every request must carry (:class:`TokenGate`); bound beyond loopback
        #: the viewer always has one, on loopback only when one is given
        self.token = token or (None if is_loopback(host) else secrets.token_urlsafe(24))
        self.allowed_hosts = allowed_hosts(host, allow_hosts)
        # no scenario: the page starts in the editor on an empty draft, over a
        # one-robot placeholder simulation
        self.edit_start = edit or scenario is None
        if scenario is None:
            scenario = PLACEHOLDER
        self.examples = {
            str(k): Path(v)
            for k, v in (shipped_examples() if examples is None else examples).items()
        }
        self.cli_source = scenario
        self.cli_label = Path(scenario).name if isinstance(scenario, str | Path) else "scenario"
        self.host = host
        self.session = Session(
            scenario, CLI_NAME, seed=seed, speed=self.config.speed, clock=clock,
            chart_points=self.config.chart_points,
        )
        self.metrics = MetricsFeed(self.config.metrics_hz)
        self.editor = editor.Editor(
            editor.Workspace(Path.cwd() if workspace is None else workspace),
            None if scenario is PLACEHOLDER else editor.document_of(self.session.sim.scenario),
        )
        self.pages: set[Page] = set()
        self.messages_handled = 0
        self.errors_sent = 0
        self.app = self._make_app()

    # ------------------------------------------------------------------ messages out
    def scene_message(self) -> dict[str, Any]:
        return {
            "type": "scene",
            **self.session.scene(),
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

    async def _broadcast_json(self, data: dict) -> None:
        for p in list(self.pages):
            with contextlib.suppress(Exception):
                await p.send_json(data)

    async def send_frame(self, page: Page, force: bool = False) -> None:
        """Send the page the current frame, unless it has it already or has too many
        unacknowledged (``force``: send anyway, as the reply to its own command)."""
        s = self.session
        now = s.clock()
        recent = now - page.last_send < ACK_TIMEOUT_S
        if not force and page.in_flight >= MAX_IN_FLIGHT and recent:
            return
        if not force and page.sent_step == s.sim.steps_done and page.sent_epoch == s.epoch:
            return
        data = s.frame(page.debug)
        page.in_flight = page.in_flight + 1 if recent else 1
        page.last_send = now
        page.sent_step, page.sent_epoch = s.sim.steps_done, s.epoch
        await page.send_bytes(data)
        if page.selected is not None and page.selected in s.index_of:
            await page.send_json(s.robot_message(page.selected))
        if force or self.metrics.due(page, now, s.sim.steps_done, s.epoch):
            await page.send_json(s.metrics_message(self.metrics, page, page.selected, now))

    # ------------------------------------------------------------------ messages in
    async def handle(self, page: Page, msg) -> None:
        """Dispatch one validated message; ValueError or KeyError mean a bad request."""
        self.messages_handled += 1
        if await HANDLERS[msg.type](self, page, msg):
            await self._broadcast_json(self.session.state_message())
            for other in list(self.pages):
                with contextlib.suppress(Exception):
                    await self.send_frame(other, force=other is page)

    @_handles("ack")
    async def _ack(self, page: Page, msg) -> bool:
        page.in_flight = max(0, page.in_flight - 1)
        return False

    @_handles("hello")
    async def _hello(self, page: Page, msg) -> bool:
        await page.send_json(self.scene_message())
        await page.send_json(self.session.state_message())
        await self.send_frame(page, force=True)
        return False

    @_handles("start")
    async def _start(self, page: Page, msg) -> bool:
        self.session.start()
        return True

    @_handles("pause")
    async def _pause(self, page: Page, msg) -> bool:
        self.session.pause()
        return True

    @_handles("step")
    async def _step(self, page: Page, msg) -> bool:
        self.session.pause()
        for _ in self.session.slices(msg.n):
            await asyncio.sleep(0)  # let other pages' messages and frames through
        return True

    @_handles("reset")
    async def _reset(self, page: Page, msg) -> bool:
        self.session.reset(msg.seed)
        return True

    @_handles("speed")
    async def _speed(self, page: Page, msg) -> bool:
        self.session.set_speed(msg.steps_per_second)
        return True

    @_handles("switch")
    async def _switch(self, page: Page, msg) -> bool:
        self.session.set_switch(msg.name, msg.on, msg.robots)
        return True

    @_handles("event")
    async def _event(self, page: Page, msg) -> bool:
        self.session.apply_event(msg.event)
        return True

    @_handles("noise")
    async def _noise(self, page: Page, msg) -> bool:
        self.session.set_noise(msg.levels)
        return True

    @_handles("debug")
    async def _debug(self, page: Page, msg) -> bool:
        page.debug = msg.on
        await self.send_frame(page, force=True)
        return False

    @_handles("select")
    async def _select(self, page: Page, msg) -> bool:
        if msg.robot is not None:
            self.session.check_robot(msg.robot)
        page.selected = msg.robot
        if msg.robot is not None:
            await page.send_json(self.session.robot_message(msg.robot))
        return False

    @_handles("load")
    async def _load(self, page: Page, msg) -> bool:
        if msg.name == CLI_NAME:
            source = self.cli_source
        elif msg.name in self.examples:
            source = self.examples[msg.name]
        else:
            raise ValueError(
                f"unknown example {msg.name!r}; the page may load: {list(self.examples)}"
            )
        self.session.load(source, msg.name)
        for other in self.pages:
            other.selected = None  # robot ids of the old scenario mean nothing now
        await self._broadcast_json(self.scene_message())
        return True

    # ------------------------------------------------------------------ clock
    async def run_clock(self, sleep: Callable[[float], Awaitable[Any]] = asyncio.sleep) -> None:
        """The server's clock: once a frame period, let the session step, then offer
        every page the new frame. Runs until cancelled; ``sleep`` waits between
        periods (tests pass one that advances a fake clock instead)."""
        s = self.session
        was_running = False
        routes_seen = 0
        while True:
            period = 1.0 / self.config.max_fps
            t0 = s.clock()
            try:
                s.tick(t0, period)
            except Exception as exc:  # noqa: BLE001 - report it, keep serving
                s.pause()
                await self._broadcast_json({"type": "error", "error": f"simulation stopped: {exc}"})
            planned = s.route_count()
            if was_running != s.running or planned != routes_seen:
                await self._broadcast_json(s.state_message())  # a replan shows at once
                was_running = s.running
                routes_seen = planned
            for p in list(self.pages):
                if p.gone:
                    self.pages.discard(p)
                    continue
                try:
                    await self.send_frame(p)
                except Exception:  # noqa: BLE001 - a page that went away
                    self.pages.discard(p)
            await sleep(max(0.001, period - (s.clock() - t0)))

    # ------------------------------------------------------------------ web app
    def snapshot(self) -> dict[str, Any]:
        """Read-only summary of the server's state (``/status``; tools and tests)."""
        st = self.session.state_message()
        st.update(
            name=self.session.current,
            title=self.session.sim.scenario.name,
            robots=len(self.session.sim.robot_ids),
            clients=len(self.pages),
            messages=self.messages_handled,
            errors=self.errors_sent,
        )
        return st

    async def _index(self, request: Request):
        return FileResponse(STATIC / "index.html", headers=_headers())

    async def _status(self, request: Request):
        return JSONResponse(self.snapshot(), headers=_headers())

    async def _ws(self, ws: WebSocket) -> None:
        origin = ws.headers.get("origin")
        host = ws.headers.get("host", "")
        # another site's page must not drive the viewer: its Origin must be this Host, and
        # a name of this viewer's (a rebound name gives a matching Origin and Host)
        if origin is not None:
            o = urlsplit(origin)
            if o.netloc != host or (o.hostname or "").lower() not in self.allowed_hosts:
                await ws.close(code=1008)
                return
        await ws.accept()
        page = Page(ws, debug=self.config.debug)
        page.start_writer()
        self.pages.add(page)
        try:
            await page.send_json(self.scene_message())
            await page.send_json(self.session.state_message())
            await self.send_frame(page, force=True)
            while not page.gone:
                event = await ws.receive()
                if event["type"] == "websocket.disconnect":
                    break
                raw = event.get("text")
                if raw is None:
                    raw = event.get("bytes")
                msg, err = protocol.parse_message(raw)
                if err is None:
                    try:
                        await self.handle(page, msg)
                    except (ValueError, KeyError) as exc:  # EditError, ScenarioError too
                        err = str(exc.args[0]) if exc.args else str(exc)
                    except Exception as exc:  # noqa: BLE001 - keep serving
                        err = f"{type(exc).__name__}: {exc}"
                if err is not None:
                    self.errors_sent += 1
                    await page.send_json({"type": "error", "error": err})
        except WebSocketDisconnect:
            pass
        except (RuntimeError, OSError):  # the socket closed under us: nothing to report
            pass
        finally:
            self.pages.discard(page)
            await page.stop_writer()

    @contextlib.asynccontextmanager
    async def _lifespan(self, app):
        task = asyncio.create_task(self.run_clock())
        try:
            yield
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task

    def _make_app(self) -> Starlette:
        middleware = [Middleware(TrustedHostMiddleware, allowed_hosts=self.allowed_hosts)]
        if self.token is not None:
            middleware.append(Middleware(TokenGate, token=self.token))
        return Starlette(
            routes=[
                Route("/", self._index),
                Route("/status", self._status),
                WebSocketRoute("/ws", self._ws),
                Mount("/static", app=_with_headers(StaticFiles(directory=STATIC)), name="static"),
            ],
            middleware=middleware,
            lifespan=self._lifespan,
        )


def _with_headers(app: Any) -> Any:
    """The ASGI app with :func:`_headers` added to every HTTP response it starts
    (the static files get the same CSP and ``nosniff`` as the pages)."""
    extra = [(k.lower().encode("latin-1"), v.encode("latin-1")) for k, v in _headers().items()]

    async def wrapped(scope: Any, receive: Any, send: Any) -> None:
        async def send_with(message: Any) -> None:
            if message["type"] == "http.response.start":
                names = {k for k, _ in extra}
                kept = [(k, v) for k, v in message.get("headers", []) if k.lower() not in names]
                message = {**message, "headers": kept + extra}
            await send(message)

        await app(scope, receive, send_with if scope["type"] == "http" else send)

    return wrapped


def _headers() -> dict[str, str]:
    return {
        "Content-Security-Policy": CSP,
        "X-Content-Type-Options": "nosniff",
        "Cache-Control": "no-store",
        "Referrer-Policy": "no-referrer",
    }
