"""GIF and MP4 animations of a run with matplotlib."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..api import Result
from ..fileio import atomic_write_with
from .scene import scene_of


@dataclass
class ExportInfo:
    path: Path
    kind: str
    frames: int
    steps: list[int]  # the simulation step shown in each frame


def frame_indices(steps: int, max_frames: int, every: int | None = None) -> np.ndarray:
    """Which of the ``steps + 1`` recorded states become frames: every ``every``-th,
    or evenly spaced so that there are at most ``max_frames`` (first and last kept)."""
    if max_frames < 2:
        raise ValueError("max_frames must be at least 2")
    if every is not None:
        idx = np.arange(0, steps + 1, max(1, int(every)))
        if idx[-1] != steps:
            idx = np.append(idx, steps)
        return idx
    count = min(steps + 1, max_frames)
    return np.unique(np.round(np.linspace(0, steps, count)).astype(int))


def _animation(
    result: Result, idx: np.ndarray, *, size: float, dpi: int, paths: bool, title: str | None
):
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.animation import FuncAnimation
    from matplotlib.collections import EllipseCollection, LineCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    scene = scene_of(result)
    traj = result.trajectory
    x0, y0, x1, y1 = scene.bounds
    aspect = (y1 - y0) / (x1 - x0)
    w = size if aspect <= 1 else size / aspect
    h = w * aspect
    fig = Figure(
        figsize=(max(2.0, round(w * dpi / 2) * 2 / dpi), max(2.0, round(h * dpi / 2) * 2 / dpi)),
        dpi=dpi,
    )
    ax = fig.add_axes((0.06, 0.06, 0.9, 0.86))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xticks([])  # tick labels would be laid out again for every frame
    ax.set_yticks([])
    for p in scene.polygons:
        ax.add_patch(Polygon(p, closed=True, facecolor="#4a5568", edgecolor="none"))
    colours = np.where(scene.leaders, "#c05621", "#2b6cb0")
    d = 2 * scene.radii
    discs = EllipseCollection(
        d,
        d,
        np.zeros_like(d),
        units="xy",
        offsets=traj[0, :, :2],
        offset_transform=ax.transData,
        facecolors=colours,
        edgecolors="none",
    )
    ax.add_collection(discs)
    heads = LineCollection([], colors="white", linewidths=1.0)
    ax.add_collection(heads)
    trail = LineCollection([], colors="#90cdf4", linewidths=0.8, zorder=0.5)
    if paths:
        ax.add_collection(trail)
    # goal leaders' planned routes: the one each follows now dashed, replaced ones dotted
    routes = list(getattr(result, "routes", []) or [])
    route_now = LineCollection([], colors="#805ad5", linewidths=1.0, linestyles="--",
                               zorder=0.6)
    route_old = LineCollection([], colors="#b794f4", linewidths=0.8, linestyles=":",
                               zorder=0.55)
    if routes:
        ax.add_collection(route_old)
        ax.add_collection(route_now)
    label = ax.set_title(title or result.scenario.name, fontsize=9)
    name = title or result.scenario.name

    def update(k: int):
        s = int(idx[k])
        p = traj[s]
        discs.set_offsets(p[:, :2])
        tip = p[:, :2] + scene.radii[:, None] * np.stack([np.cos(p[:, 2]), np.sin(p[:, 2])], axis=1)
        heads.set_segments(np.stack([p[:, :2], tip], axis=1))
        if paths:
            upto = idx[: k + 1]
            segs = np.transpose(traj[upto, :, :2], (1, 0, 2))  # (N, frames so far, 2)
            trail.set_segments(list(segs) if len(upto) > 1 else [])
        if routes:
            now = s * result.dt + 1e-9
            made = [(i, pts) for i, t, pts in routes if t <= now]
            latest = {i: pts for i, pts in made}  # in the order planned: the last wins
            route_now.set_segments(list(latest.values()))
            route_old.set_segments([pts for i, pts in made
                                    if not any(pts is q for q in latest.values())])
        label.set_text(f"{name}   t = {s * result.dt:.1f} s (step {s})")
        return discs, heads, trail, label, route_now, route_old

    anim = FuncAnimation(fig, update, frames=len(idx), blit=False, repeat=False)
    return fig, anim


def _export(result, path, kind, writer_factory, *, fps, max_frames, every, size, dpi, paths, title):
    idx = frame_indices(result.steps, max_frames, every)
    path = Path(path)
    fig, anim = _animation(result, idx, size=size, dpi=dpi, paths=paths, title=title)
    # drawn into a temporary file beside the target and moved into place: an export
    # cut short (Ctrl-C, a full disk) leaves the earlier file, not half an animation
    atomic_write_with(path, lambda tmp: anim.save(str(tmp), writer=writer_factory(fps), dpi=dpi))
    return ExportInfo(path, kind, len(idx), [int(i) for i in idx])


def export_gif(
    result: Result,
    path,
    *,
    fps: float = 15,
    max_frames: int = 150,
    every: int | None = None,
    size: float = 6.0,
    dpi: int = 80,
    paths: bool = True,
    title: str | None = None,
) -> ExportInfo:
    """Animated GIF of ``result`` (Pillow writer). Returns the path and frame count."""
    from matplotlib.animation import PillowWriter

    return _export(
        result,
        path,
        "gif",
        lambda f: PillowWriter(fps=f),
        fps=fps,
        max_frames=max_frames,
        every=every,
        size=size,
        dpi=dpi,
        paths=paths,
        title=title,
    )


def ffmpeg_exe() -> str:
    """The ffmpeg binary shipped by the imageio-ffmpeg package."""
    import imageio_ffmpeg

    return imageio_ffmpeg.get_ffmpeg_exe()


def export_mp4(
    result: Result,
    path,
    *,
    fps: float = 25,
    max_frames: int = 600,
    every: int | None = None,
    size: float = 7.0,
    dpi: int = 100,
    paths: bool = True,
    title: str | None = None,
) -> ExportInfo:
    """H.264 MP4 of ``result`` through imageio-ffmpeg's ffmpeg."""
    import matplotlib
    from matplotlib.animation import FFMpegWriter

    matplotlib.rcParams["animation.ffmpeg_path"] = ffmpeg_exe()

    def writer(f):
        return FFMpegWriter(fps=f, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])

    return _export(
        result,
        path,
        "mp4",
        writer,
        fps=fps,
        max_frames=max_frames,
        every=every,
        size=size,
        dpi=dpi,
        paths=paths,
        title=title,
    )
