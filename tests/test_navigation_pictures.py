"""Pictures of goal navigation: snapshots, GIF/HTML exports and the viewer draw each
goal leader's planned route and every replan, not the straight line to the goal
(issue 21 sec. 2, "Pictures")."""

from __future__ import annotations

import numpy as np
import shapely

import robosquad as rs
from robosquad.cli.plots import _path_lines, save_snapshot
from robosquad.examples import example_path
from robosquad.export.html import replay_data
from robosquad.scenario.obstacles import obstacle_polygons

DOOR = example_path("goal_wedge7_door")


def _crosses(sc: rs.Scenario, pts: np.ndarray) -> bool:
    line = shapely.LineString(pts)
    return any(line.crosses(shapely.Polygon(p)) or line.within(shapely.Polygon(p))
               for p in obstacle_polygons(sc))


def test_the_picture_of_a_goal_path_is_the_planned_route_round_the_wall():
    sc = rs.load_scenario(DOOR)
    lines = _path_lines(sc, None)
    assert [kind for _, kind in lines] == ["route"]
    pts = lines[0][0]
    assert np.allclose(pts[0], sc.robots[0].pose[:2]) and np.allclose(pts[-1], (18, 0))
    assert len(pts) > 3 and not _crosses(sc, pts)  # the straight line runs into the wall
    assert _crosses(sc, np.array([pts[0], pts[-1]]))


def _unknown_door(steps: int) -> rs.Scenario:
    return rs.with_overrides(DOOR, {"robots.0.path.known": "none", "simulation.steps": steps})


def test_results_carry_every_replan_and_the_exports_draw_them(tmp_path):
    sc = _unknown_door(400)
    res = rs.simulate(sc)
    assert len(res.routes) >= 2 and res.routes[0][1] == 0.0
    times = [t for _, t, _ in res.routes]
    assert times == sorted(times) and times[-1] > 0
    assert all(i == 0 and p.shape[1] == 2 for i, _, p in res.routes)
    # a replan starts where the leader stood when it was made
    k = int(round(res.routes[1][1] / res.dt))
    assert np.allclose(res.routes[1][2][0], res.trajectory[k, 0, :2])
    kinds = [kind for _, kind in _path_lines(sc, res.routes)]
    assert kinds[0] == "route" and kinds[1:] == ["replan"] * (len(res.routes) - 1)
    save_snapshot(tmp_path / "s.png", sc, res.trajectory, dt=res.dt, routes=res.routes)
    assert (tmp_path / "s.png").stat().st_size > 0
    data = replay_data(res)
    assert [r["t"] for r in data["routes"]] == times
    assert np.allclose(data["routes"][-1]["points"], res.routes[-1][2], atol=1e-4)


def test_the_viewer_sends_the_routes_and_a_replan_when_it_happens():
    from robosquad.viewer.session import Session

    s = Session(_unknown_door(400), "door")
    first = s.state_message()["routes"]
    assert len(first) == 1 and first[0]["t"] == 0.0
    s.advance(400)
    assert s.route_count() > 1
    assert len(s.state_message()["routes"]) == s.route_count()
