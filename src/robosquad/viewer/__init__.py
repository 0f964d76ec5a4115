"""Interactive web viewer: a Starlette server that runs a simulation live for a canvas page.

>>> from robosquad.viewer import ViewerServer, RunningViewer  # doctest: +SKIP
>>> with RunningViewer(ViewerServer("examples/column.yaml")) as rv:  # doctest: +SKIP
...     print(rv.url)
"""

from .config import ViewerConfig, load_viewer_config
from .server import RunningViewer, ViewerServer, check_host, serve

__all__ = [
    "RunningViewer",
    "ViewerConfig",
    "ViewerServer",
    "check_host",
    "load_viewer_config",
    "serve",
]
