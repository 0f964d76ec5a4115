"""The world's obstacles as polygons (world frame, metres): the scenario's polygons and
regular n-gons, and the walls round ``world.bounds`` when ``world.walls`` is on."""

from __future__ import annotations

import math

import numpy as np

from .model import NgonObstacle, Scenario

#: walls are boxes of this thickness just outside the bounds, m
WALL_THICKNESS = 1.0


def regular_polygon(cx: float, cy: float, radius: float, sides: int, rotation: float) -> np.ndarray:
    """Vertices of a regular n-gon (counter-clockwise), rotation in radians."""
    ang = rotation + np.arange(sides) * (2.0 * np.pi / sides)
    return np.stack([cx + radius * np.cos(ang), cy + radius * np.sin(ang)], axis=1)


def obstacle_polygons(sc: Scenario) -> list[np.ndarray]:
    """Every obstacle as an (n, 2) array of vertices, in file order, then the walls."""
    polys: list[np.ndarray] = []
    for ob in sc.world.obstacles:
        if isinstance(ob, NgonObstacle):
            g = ob.ngon
            polys.append(
                regular_polygon(
                    g.center[0], g.center[1], g.radius, g.sides, math.radians(g.rotation)
                )
            )
        else:
            polys.append(np.array(ob.polygon, dtype=float))
    if sc.world.walls and sc.world.bounds is not None:
        x0, y0, x1, y1 = sc.world.bounds
        t = WALL_THICKNESS
        for bx0, by0, bx1, by1 in (
            (x0 - t, y0 - t, x1 + t, y0),
            (x0 - t, y1, x1 + t, y1 + t),
            (x0 - t, y0, x0, y1),
            (x1, y0, x1 + t, y1),
        ):
            polys.append(np.array([[bx0, by0], [bx1, by0], [bx1, by1], [bx0, by1]], dtype=float))
    return polys
