"""Starting the viewer: listening sockets, the URL, the browser, and uvicorn.

:func:`serve` is what ``robosquad view`` runs (in the foreground, until Ctrl-C);
:class:`RunningViewer` runs a :class:`~robosquad.viewer.app.ViewerServer` on a
background thread, for tests and notebooks.
"""

from __future__ import annotations

import socket
import threading
import time
import warnings
from collections.abc import Mapping
from pathlib import Path
from urllib.parse import quote

from .app import ViewerServer, is_loopback
from .config import ViewerConfig

WS_MAX_BYTES = 1 << 20  # the websocket layer closes the connection above this (1009)


def bind_socket(host: str, port: int) -> socket.socket:
    """A listening socket on host:port (port 0: any free port)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def url_of(sock: socket.socket, host: str, token: str | None = None) -> str:
    """The page's URL; with the viewer's token as ``?token=`` when it has one."""
    port = sock.getsockname()[1]
    shown = f"[{host}]" if ":" in host else host
    if host in ("0.0.0.0", "::"):
        shown = "127.0.0.1"  # a wildcard address is not one a browser can open
    query = "" if token is None else f"?token={quote(token, safe='')}"
    return f"http://{shown}:{port}/{query}"


def check_host(host: str) -> None:
    """Warn (``RuntimeWarning``) when ``host`` is not a loopback address."""
    if not is_loopback(host):
        warnings.warn(
            f"binding the viewer to {host}: anyone who can reach this address and has the "
            "printed URL (its token) can watch and control the simulation and save files "
            "in the workspace; share the URL only with people you trust",
            RuntimeWarning,
            stacklevel=2,
        )


def _uvicorn_server(viewer: ViewerServer):
    import uvicorn

    cfg = uvicorn.Config(viewer.app, log_level="warning", ws_max_size=WS_MAX_BYTES, lifespan="on")
    return uvicorn.Server(cfg)


class RunningViewer:
    """A viewer server running on a background thread (``with`` block or start/stop)."""

    def __init__(self, viewer: ViewerServer, host: str = "127.0.0.1", port: int = 0):
        self.viewer = viewer
        self.sock = bind_socket(host, port)
        self.url = url_of(self.sock, host, viewer.token)
        self.server = _uvicorn_server(viewer)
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
    workspace: str | Path | None = None,
    edit: bool = False,
    allow_hosts: tuple[str, ...] = (),
) -> None:
    """Run the viewer in the foreground until interrupted (Ctrl-C).

    ``check``: warn (``RuntimeWarning``) when ``host`` is not a loopback address.
    ``workspace``: the folder the editor may save to (default: the current folder);
    ``edit``: the page opens in the editor (always so without a scenario).
    ``allow_hosts``: more names the page may be reached by (``app.allowed_hosts``).
    Beyond loopback the printed URL carries a secret token (``app.TokenGate``).
    """
    if check:
        check_host(host)
    viewer = ViewerServer(
        scenario, seed=seed, config=config, examples=examples, host=host,
        workspace=workspace, edit=edit, allow_hosts=allow_hosts,
    )
    sock = bind_socket(host, port)
    url = url_of(sock, host, viewer.token)
    announce(f"robosquad viewer: {url}  (Ctrl-C to stop)")
    if open_browser:
        import webbrowser

        # after uvicorn has had a moment to start serving the socket
        threading.Timer(0.5, webbrowser.open, args=(url,)).start()
    _uvicorn_server(viewer).run(sockets=[sock])
