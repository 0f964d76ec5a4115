"""Interactive web viewer: a Starlette server that runs a simulation live for a canvas page.

Three parts: :mod:`~robosquad.viewer.session` (the simulation, its stats, frames and
clock), :mod:`~robosquad.viewer.app` (the web application: pages, the message
dispatch table, the clock loop) and :mod:`~robosquad.viewer.launcher` (sockets,
uvicorn, the browser; what ``robosquad view`` runs).

>>> from robosquad.viewer import ViewerServer, RunningViewer  # doctest: +SKIP
>>> with RunningViewer(ViewerServer("examples/column.yaml")) as rv:  # doctest: +SKIP
...     print(rv.url)
"""

from .app import ViewerServer
from .config import ViewerConfig, load_viewer_config
from .launcher import RunningViewer, check_host, serve
from .session import Session

__all__ = [
    "RunningViewer",
    "Session",
    "ViewerConfig",
    "ViewerServer",
    "check_host",
    "load_viewer_config",
    "serve",
]
