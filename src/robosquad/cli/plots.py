"""Static pictures: run snapshots (in the manner of Tang's figs. 9, 10, 17, 18, 29)
and the initial layout with the follow graph. Matplotlib with the Agg backend."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..scenario.model import Scenario
from ..scenario.paths import path_points


def _save(fig, path: Path) -> None:
    # the tight bounding box crops the margins itself: a tight_layout pass before it
    # would lay every tick label out once more for the same picture
    fig.savefig(path, format="png", bbox_inches="tight")


def _polygons(sc: Scenario) -> list[np.ndarray]:
    from ..scenario.obstacles import obstacle_polygons

    return obstacle_polygons(sc)


def _colors(n: int):
    from matplotlib import colormaps

    if n <= 10:
        cmap = colormaps["tab10"]
        return [cmap(k) for k in range(n)]
    cmap = colormaps["viridis"]
    return [cmap(k / max(1, n - 1)) for k in range(n)]


def _robot_colors(sc: Scenario, n: int):
    """One colour per robot; with several group leaders one colour per group, so that
    the groups tell apart (shades of it would not survive the small discs)."""
    from ..scenario.graph import group_leaders

    heads = group_leaders(sc)
    order = sorted(set(heads))
    if len(order) < 2:
        return _colors(n)
    palette = _colors(len(order))
    return [palette[order.index(h)] for h in heads]


def _draw_world(ax, sc: Scenario) -> None:
    from matplotlib.patches import Polygon, Rectangle

    for poly in _polygons(sc):
        ax.add_patch(
            Polygon(poly, closed=True, facecolor="0.55", edgecolor="0.25", lw=0.8, zorder=1)
        )
    if sc.world.bounds is not None:
        x0, y0, x1, y1 = sc.world.bounds
        ax.add_patch(
            Rectangle(
                (x0, y0),
                x1 - x0,
                y1 - y0,
                fill=False,
                ls="-" if sc.world.walls else ":",
                edgecolor="0.3",
                lw=1.0,
                zorder=1,
            )
        )


Route = tuple[int, float, np.ndarray]  # robot index, time planned (s), (k, 2) polyline


def planned_routes(sc: Scenario) -> list[Route]:
    """The goal leaders' first plans, from where they start (scenario.navigation); empty
    without goal paths or when one has no way (``validate`` reports that)."""
    from ..scenario.model import GoalPath

    if not any(isinstance(r.path, GoalPath) for r in sc.robots):
        return []
    from ..scenario.navigation import PlanningError, first_plan, goal_setups

    try:
        out = []
        for s in goal_setups(sc):
            pose = sc.robots[s.index].pose
            p = first_plan(s, pose, s.index)
            out.append((s.index, 0.0, np.array([pose[:2], *p.points], dtype=float)))
        return out
    except PlanningError:
        return []


def _path_lines(sc: Scenario, routes: Sequence[Route] | None) -> list[tuple[np.ndarray, str]]:
    """What to draw for each leader's path: ``(points, kind)``, kind ``"path"`` (a given
    path), ``"route"`` (a goal leader's plan at the start) or ``"replan"`` (a later one).
    A goal path is drawn as planned, around the obstacles, never as the straight line."""
    from ..scenario.model import GoalPath

    if routes is None:
        routes = planned_routes(sc)
    out = []
    for k, r in enumerate(sc.robots):
        if r.path is None:
            continue
        if isinstance(r.path, GoalPath):
            mine = [(t, pts) for i, t, pts in routes if i == k]
            for j, (_, pts) in enumerate(mine):
                out.append((np.asarray(pts, dtype=float), "route" if j == 0 else "replan"))
        else:
            # as far as the leader gets in the run (a path may outlast it by far)
            until = sc.simulation.steps * sc.simulation.dt
            out.append((path_points(r.path, r.pose, until=until), "path"))
    return out


def _draw_paths(ax, sc: Scenario, routes: Sequence[Route] | None = None) -> None:
    labelled: set[str] = set()
    names = {"path": "leader path", "route": "planned route", "replan": "replanned route"}
    for pts, kind in _path_lines(sc, routes):
        style = {"path": ("--", "0.4", 0.9), "route": ("--", "tab:purple", 1.1),
                 "replan": (":", "tab:purple", 1.0)}[kind]
        ax.plot(pts[:, 0], pts[:, 1], ls=style[0], color=style[1], lw=style[2], zorder=2,
                alpha=0.6 if kind == "replan" else 1.0,
                label=None if kind in labelled else names[kind])
        labelled.add(kind)


def _draw_robots(
    ax, pose: np.ndarray, radii: np.ndarray, colors, alpha: float, labels=None
) -> None:
    from matplotlib.collections import EllipseCollection, LineCollection

    xy = pose[:, :2]
    ax.add_collection(
        EllipseCollection(
            2 * radii,
            2 * radii,
            np.zeros(len(radii)),
            units="xy",
            offsets=xy,
            offset_transform=ax.transData,
            facecolors=colors,
            edgecolors="k",
            linewidths=0.5,
            alpha=alpha,
            zorder=4,
        )
    )
    tip = xy + radii[:, None] * np.column_stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])])
    ax.add_collection(
        LineCollection(
            np.stack([xy, tip], axis=1), colors="k", linewidths=0.9, alpha=alpha, zorder=5
        )
    )
    if labels is not None:
        for (x, y), lab in zip(xy, labels, strict=True):
            ax.text(
                x,
                y,
                str(lab),
                fontsize=7,
                ha="center",
                va="center",
                zorder=6,
                color="w",
                fontweight="bold",
            )


def extent(sc: Scenario, pts: np.ndarray, margin: float = 1.0,
           routes: Sequence[Route] | None = None) -> tuple[float, ...]:
    """The box around everything drawn: ``pts`` (robots, tracks), the obstacles, the
    leaders' paths and ``world.bounds`` (the whole box, so walls and open space show)."""
    allpts = [np.asarray(pts, dtype=float).reshape(-1, 2), *_polygons(sc)]
    allpts += [p for p, _ in _path_lines(sc, routes)]
    a = np.concatenate(allpts)
    x0, y0 = a.min(axis=0) - margin
    x1, y1 = a.max(axis=0) + margin
    if sc.world.bounds is not None:
        bx0, by0, bx1, by1 = sc.world.bounds
        x0, y0 = min(x0, bx0 - 0.2), min(y0, by0 - 0.2)
        x1, y1 = max(x1, bx1 + 0.2), max(y1, by1 + 0.2)
    return float(x0), float(y0), float(x1), float(y1)


def _figure(box: tuple[float, ...], width: float, lo: float, hi: float):
    """A figure ``width`` inches wide, its height from the box's aspect within [lo, hi],
    and its axes. Drawn by Agg and made without pyplot: nothing here needs pyplot's
    figure registry, and not importing it saves a start-up cost on every run."""
    from matplotlib.figure import Figure

    x0, y0, x1, y1 = box
    h = float(np.clip(width * (y1 - y0) / max(x1 - x0, 1e-6), lo, hi))
    fig = Figure(figsize=(width, h), dpi=110)
    # narrow fixed margins; the tight bounding box at saving keeps the labels in view
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.07, top=0.95)
    return fig, fig.add_subplot()


def _fit(ax, box: tuple[float, ...]) -> None:
    x0, y0, x1, y1 = box
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")


#: above this many robots the snapshot draws no tracks (the picture says so)
MAX_TRACKED = 60


def snapshot_steps(steps: int, count: int = 4) -> list[int]:
    """``count`` steps evenly spread over the run, first and last included."""
    if steps <= 0:
        return [0]
    count = max(2, count)
    return sorted({int(round(k * steps / (count - 1))) for k in range(count)})


def save_snapshot(
    path: Path,
    sc: Scenario,
    trajectory: np.ndarray,
    *,
    dt: float,
    steps: Sequence[int] | None = None,
    title: str = "",
    routes: Sequence[Route] | None = None,
) -> None:
    """Obstacles, leader paths, robot tracks and the robots at a few steps, one picture.
    Goal leaders' ``routes`` (``Result.routes``: the first plans and each replan) are
    drawn as planned; without them, the plans at the start."""
    T = trajectory.shape[0] - 1
    n = trajectory.shape[1]
    if steps is None:
        steps = snapshot_steps(T, 4 if n <= MAX_TRACKED else 2)
    steps = [s for s in steps if 0 <= s <= T]
    radii = np.array([sc.physics_of(r).diameter / 2 for r in sc.robots])
    colors = _robot_colors(sc, n)
    pts = trajectory[:, :, :2].reshape(-1, 2)
    box = extent(sc, pts, routes=routes)
    fig, ax = _figure(box, 9.0, 3.5, 11.0)
    _draw_world(ax, sc)
    _draw_paths(ax, sc, routes)
    if n > MAX_TRACKED:
        ax.text(0.01, 0.01, f"tracks not drawn above {MAX_TRACKED} robots ({n} here)",
                transform=ax.transAxes, fontsize=7, color="0.3", ha="left", va="bottom",
                zorder=8)
    else:
        for k in range(n):
            ax.plot(
                trajectory[:, k, 0],
                trajectory[:, k, 1],
                color=colors[k],
                lw=0.7,
                alpha=0.8,
                zorder=3,
            )
    leaders = [k for k, r in enumerate(sc.robots) if not r.follow]
    for j, s in enumerate(steps):
        alpha = 0.35 + 0.65 * (j + 1) / len(steps)
        labels = [r.id for r in sc.robots] if n <= 30 and s == steps[-1] else None
        _draw_robots(ax, trajectory[s], radii, colors, alpha, labels)
        lk = leaders[0] if leaders else 0
        x, y = trajectory[s, lk, :2]
        ax.annotate(
            f"step {s}\n{s * dt:.1f} s",
            (x, y),
            xytext=(6, 8) if j % 2 == 0 else (6, -20),
            textcoords="offset points",
            fontsize=7,
            color="0.15",
            zorder=7,
        )
    _fit(ax, box)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_title(title or sc.name, fontsize=10)
    _save(fig, path)


def save_layout(path: Path, sc: Scenario, title: str = "") -> None:
    """The initial poses with arrows from each follower to each of its leaders."""
    n = len(sc.robots)
    pose = np.array([[r.pose[0], r.pose[1], math.radians(r.pose[2])] for r in sc.robots])
    radii = np.array([sc.physics_of(r).diameter / 2 for r in sc.robots])
    index = {r.id: k for k, r in enumerate(sc.robots)}
    box = extent(sc, pose[:, :2], margin=1.5)
    fig, ax = _figure(box, 8.0, 3.5, 10.0)
    _draw_world(ax, sc)
    _draw_paths(ax, sc)
    colors = ["tab:red" if not r.follow else "tab:blue" for r in sc.robots]
    big = n > 200
    for k, r in enumerate(sc.robots):
        for f in r.follow:
            j = index[f.robot]
            a, b = pose[k, :2], pose[j, :2]
            gap = float(np.hypot(*(b - a)))
            if gap > 1e-9:  # from rim to rim, so the head is not hidden under a disc
                u = (b - a) / gap
                a, b = a + u * radii[k], b - u * radii[j] * 1.05
            ax.annotate(
                "",
                xy=b,
                xytext=a,
                arrowprops={
                    "arrowstyle": "-|>",
                    "color": "0.15",
                    "lw": 0.4 if big else 1.0,
                    "shrinkA": 0,
                    "shrinkB": 0,
                    "mutation_scale": 4 if big else 12,
                },
                zorder=6,
            )
    _draw_robots(ax, pose, radii, colors, 0.9, [r.id for r in sc.robots] if n <= 60 else None)
    _fit(ax, box)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_title(
        title or f"{sc.name}: initial layout (red: group leaders; arrows: follower -> leader)",
        fontsize=9,
    )
    _save(fig, path)
