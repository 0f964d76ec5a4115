"""What every export draws besides the trajectory: obstacles, radii, leaders, extent."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..api import Result, Simulation


@dataclass
class SceneData:
    polygons: list[np.ndarray]
    radii: np.ndarray
    leaders: np.ndarray  # (N,) bool: group leaders (no follow records)
    edges: list[tuple[int, int]]  # the follow records (fallback links left out)
    bounds: tuple[float, float, float, float]


def scene_of(result: Result) -> SceneData:
    sim = Simulation(result.scenario, seed=result.seed)  # public accessors only
    polys = sim.polygons
    leaders = np.array([not r.follow for r in result.scenario.robots])
    b = result.scenario.world.bounds
    if b is None:
        xy = result.trajectory[..., :2].reshape(-1, 2)
        pts = [xy] + [p for p in polys]
        allp = np.concatenate(pts)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        m = 1.0 + 0.05 * float(max(hi - lo))
        b = (lo[0] - m, lo[1] - m, hi[0] + m, hi[1] + m)
    edges = [e for e, fb in zip(sim.edges, sim.fallback_edges, strict=True) if not fb]
    return SceneData(polys, sim.radii, leaders, edges, tuple(float(v) for v in b))
