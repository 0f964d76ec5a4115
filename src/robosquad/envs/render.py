"""Frames of an environment: robots, headings, follow links and obstacles, drawn with
matplotlib in a view that stays fixed for the whole episode (no auto-zoom, so that a
video of frames shows the motion, not the camera's)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import api
from ..scenario import Scenario

RENDER_MODES = ("rgb_array", "human")


def check_render_mode(mode: str | None) -> str | None:
    if mode is not None and mode not in RENDER_MODES:
        raise ValueError(f"render_mode: expected None or one of {RENDER_MODES}, got {mode!r}")
    if mode == "human":
        import matplotlib

        backend = matplotlib.get_backend().lower()
        if backend in ("agg", "pdf", "ps", "svg", "cairo", "template") or "inline" in backend:
            raise RuntimeError(
                "render_mode='human' opens a matplotlib window, but matplotlib has no "
                f"interactive backend here (backend {backend!r}; no display?). Use "
                "render_mode='rgb_array' for frames, or `robosquad view FILE` to watch the "
                "scenario in the browser viewer")
    return mode


def world_bounds(sc: Scenario, margin: float = 1.0) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax): what the team covers in a noise-free run of the scenario
    with its own laws, plus the obstacles, plus ``margin`` metres."""
    res = api.simulate(sc)
    xy = res.trajectory[..., :2].reshape(-1, 2)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    for p in api.Simulation(sc).polygons:
        if len(p) and np.abs(p).max() < 1e6:  # walls far away would shrink the team to a dot
            lo, hi = np.minimum(lo, p.min(axis=0)), np.maximum(hi, p.max(axis=0))
    # a square view: the robots keep their shape on a square frame
    c, half = (lo + hi) / 2, (hi - lo).max() / 2 + margin
    return (float(c[0] - half), float(c[0] + half), float(c[1] - half), float(c[1] + half))


class Renderer:
    def __init__(self, scenario: Scenario, mode: str, edges: np.ndarray, radii: np.ndarray,
                 polygons: list[np.ndarray], size: int = 480) -> None:
        self.scenario = scenario
        self.mode = mode
        self.edges = edges
        self.radii = radii
        self.polygons = polygons
        self.size = size
        self.bounds: tuple[float, float, float, float] | None = None
        self._fig = None

    def _figure(self):  # type: ignore[no-untyped-def]
        if self._fig is None:
            if self.mode == "human":
                import matplotlib.pyplot as plt

                self._fig = plt.figure(figsize=(6, 6))
                plt.ion()
                self._fig.show()
            else:
                from matplotlib.backends.backend_agg import FigureCanvasAgg
                from matplotlib.figure import Figure

                self._fig = Figure(figsize=(self.size / 100, self.size / 100), dpi=100)
                FigureCanvasAgg(self._fig)  # off-screen: frames without a display
        return self._fig

    def draw(self, pose: np.ndarray, agents: np.ndarray, time: float) -> np.ndarray | None:
        """pose (N, 3); returns (size, size, 3) uint8 for ``rgb_array``."""
        from matplotlib.patches import Circle, Polygon

        if self.bounds is None:
            self.bounds = world_bounds(self.scenario)
        fig = self._figure()
        fig.clf()
        ax = fig.add_axes((0, 0, 1, 1))
        x0, x1, y0, y1 = self.bounds
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_axis_off()
        for p in self.polygons:
            ax.add_patch(Polygon(p, closed=True, color="0.6"))
        for f, lead in self.edges:
            ax.plot(pose[[f, lead], 0], pose[[f, lead], 1], color="0.8", lw=0.8)
        is_agent = np.zeros(len(pose), dtype=bool)
        is_agent[agents] = True
        for i, (x, y, th) in enumerate(pose):
            color = "tab:blue" if is_agent[i] else "tab:red"
            r = self.radii[i]
            ax.add_patch(Circle((x, y), r, color=color))
            ax.plot([x, x + 1.5 * r * np.cos(th)], [y, y + 1.5 * r * np.sin(th)], color="k",
                    lw=1.0)
        ax.text(0.02, 0.97, f"t = {time:.1f} s", transform=ax.transAxes, va="top")
        fig.canvas.draw()
        if self.mode == "human":
            fig.canvas.flush_events()
            return None
        rgba = np.asarray(fig.canvas.buffer_rgba())
        return rgba[..., :3].copy()

    def close(self) -> None:
        if self._fig is not None and self.mode == "human":
            import matplotlib.pyplot as plt

            plt.close(self._fig)
        self._fig = None


class Rendering:
    """``render`` and ``close`` of an environment over a :class:`~.task.Task` (the
    Gymnasium and PettingZoo classes share them); the class sets ``task``,
    ``render_mode`` and ``_renderer`` (None)."""

    task: Any
    render_mode: str | None
    _renderer: Renderer | None

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render() called without a render_mode; pass "
                                  "render_mode='rgb_array' or 'human' to the constructor")
            return None
        d = self.task.driver
        if self._renderer is None:
            # the follow records; a picture without sensing cannot tell when a
            # fallback link is read
            edges = np.array([e for e, fb in zip(d.sim.edges, d.sim.fallback_edges, strict=True)
                              if not fb], dtype=np.int64).reshape(-1, 2)
            self._renderer = Renderer(self.task.scenario, self.render_mode, edges,
                                      d.sim.radii, d.sim.polygons)
        return self._renderer.draw(d.pose()[0], d.agents, d.sim.time)

    def close(self) -> None:
        self.task.close()
        if self._renderer is not None:
            self._renderer.close()

