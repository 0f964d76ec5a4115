"""Animation exports of a finished run: GIF, MP4 (matplotlib) and a self-contained HTML replay.

>>> from robosquad.api import simulate  # doctest: +SKIP
>>> from robosquad.export import export_gif, export_mp4, export_html
>>> res = simulate("examples/fig10_column_prediction.yaml")  # doctest: +SKIP
>>> export_gif(res, "run.gif").frames  # doctest: +SKIP
120

GIF and MP4 are drawn with matplotlib's animation writers (Pillow for GIF; for MP4
the ``ffmpeg`` binary that the ``imageio-ffmpeg`` package ships). The HTML file
holds the trajectory and a small player (play, pause, scrub, speed, paths) inline:
it loads nothing from anywhere and needs no server. ``export_mcap`` writes the run as
ROS 2 messages in an MCAP file (the ``ros`` extra; docs/ros.md).
"""

from __future__ import annotations

from .animate import ExportInfo, export_gif, export_mp4, frame_indices
from .html import export_html
from .mcap import export_mcap

__all__ = [
    "ExportInfo",
    "export_all",
    "export_gif",
    "export_html",
    "export_mcap",
    "export_mp4",
    "frame_indices",
]


def export_all(result, out_dir, *, gif=False, mp4=False, html=False, stem="animation", **kw):
    """Write the requested exports into ``out_dir``; returns the list of ExportInfo."""
    from pathlib import Path

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    done = []
    if gif:
        done.append(export_gif(result, out / f"{stem}.gif", **kw))
    if mp4:
        done.append(export_mp4(result, out / f"{stem}.mp4", **kw))
    if html:
        done.append(export_html(result, out / f"{stem}.html"))
    return done
