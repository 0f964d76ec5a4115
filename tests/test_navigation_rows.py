"""The navigation's array passes over the replicas (engine.navigation.between_ticks) row
by row against the scalar rules they stand for (scenario.navigation: the reference
simulator's): every row bit for bit, edge cases included (NaN lags, unseen leaders, no
followers, a wait, the park row's missing next waypoint, turns and distances at the
thresholds)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosquad.scenario.navigation import (
    BOX_MARGIN,
    FRAME_AIM,
    WAIT_MAX,
    WAIT_TURN,
    GoalSetup,
    Plan,
    frame_flips,
    turn_error,
    turn_errors,
)

SQUARE = np.array([[2.0, -0.5], [3.0, -0.5], [3.0, 0.5], [2.0, 0.5]])
WALL = np.array([[5.0, 1.0], [5.4, 1.0], [5.4, 6.0], [5.0, 6.0]])
FAR = np.array([[20.0, 20.0], [21.0, 20.0], [21.0, 21.0]])


def _setup(slow: float | None = 1.0, followers: int = 3) -> GoalSetup:
    return GoalSetup(
        index=0, goals=((10.0, 0.0), (10.0, 8.0)), speeds=(0.3, 0.2), clearance=1.25,
        sight=2.0, replan=True, slow_distance=slow, slow_resume=0.5, slow_factor=0.5,
        polygons=(SQUARE, WALL, FAR), known0=frozenset(),
        followers=tuple(range(1, followers + 1)), offset=0.25,
        slot_offsets=tuple((-1.0, float(s)) for s in (-1.0, 0.0, 1.0))[:followers],
        slot_radii=(0.3,) * followers)


def _same(a: np.ndarray, b: np.ndarray) -> None:
    """Bit for bit (NaN at the same places; 0.0 and -0.0 told apart)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    assert a.tobytes() == b.tobytes()


def _angles(rng: np.random.Generator, n: int) -> np.ndarray:
    out = rng.uniform(-4 * math.pi, 4 * math.pi, n)
    out[:6] = [0.0, math.pi, -math.pi, math.tau, -0.0, np.nan]
    return out


def test_turn_errors_are_turn_error_row_by_row():
    rng = np.random.default_rng(1)
    n = 400
    x, y = rng.normal(size=n) * 5, rng.normal(size=n) * 5
    theta = _angles(rng, n)
    px, py = x + rng.normal(size=n), y + rng.normal(size=n)
    px[10:14], py[10:14] = x[10:14], y[10:14]  # at its point: atan2(0, 0)
    py[20] = np.nan
    # a point at exactly WAIT_TURN from the heading, rounding either way
    px[30], py[30], theta[30] = x[30] + math.cos(WAIT_TURN), y[30] + math.sin(WAIT_TURN), 0.0
    got = turn_errors(x, y, theta, px, py)
    want = [turn_error(float(x[r]), float(y[r]), float(theta[r]), (px[r], py[r]))
            for r in range(n)]
    _same(got, want)
    assert np.isnan(got[5]) and np.isnan(got[20])


def test_frames_next_and_swinging_are_the_scalar_rules_row_by_row():
    s = _setup()
    rng = np.random.default_rng(2)
    n = 500
    phi, theta = _angles(rng, n), _angles(rng, n)
    phi[5] = 0.1  # theta NaN in row 5, not phi as well
    flip = rng.random(n) < 0.5
    x, y = rng.normal(size=n), rng.normal(size=n)
    ang = rng.uniform(-math.pi, math.pi, n)
    dist = rng.choice([0.0, 0.1, FRAME_AIM, 0.31, 2.0], n)
    px, py = x + dist * np.cos(ang), y + dist * np.sin(ang)
    speed = rng.choice([0.0, -0.2, 0.05, 0.3, np.nan], n)
    asked = rng.choice([0.0, 0.15, 0.3], n)
    turn = rng.choice([0.0, WAIT_TURN, np.nextafter(WAIT_TURN, 4.0), 2.0, np.nan], n)
    dt = 0.1
    got = s.frames_next(phi, flip, theta, speed, dt, x, y, px, py, asked, turn)
    want = [s.frame_next(float(phi[r]), bool(flip[r]), float(theta[r]), float(speed[r]), dt,
                         None, (float(x[r]), float(y[r])), (float(px[r]), float(py[r])),
                         float(asked[r]), float(turn[r]))
            for r in range(n)]
    _same(got, [w[0] for w in want])
    assert all(w[1] == bool(flip[r]) for r, w in enumerate(want))  # no replan: kept
    # a replan's first waypoint sets flip first (the engine: frame_flips, then the rows)
    first = (x[:40] + rng.normal(size=40), y[:40] + rng.normal(size=40))
    flips = np.array([frame_flips((x[r], y[r]), (first[0][r], first[1][r]), phi[r])
                      for r in range(40)])
    got = s.frames_next(phi[:40], flips, theta[:40], speed[:40], dt, x[:40], y[:40],
                        px[:40], py[:40], asked[:40], turn[:40])
    want = [s.frame_next(float(phi[r]), bool(flip[r]), float(theta[r]), float(speed[r]), dt,
                         (first[0][r], first[1][r]), (float(x[r]), float(y[r])),
                         (float(px[r]), float(py[r])), float(asked[r]), float(turn[r]))
            for r in range(40)]
    _same(got, [w[0] for w in want])
    assert flips.tolist() == [w[1] for w in want]
    swing = s.frames_swinging(got, flips, theta[:40])
    assert swing.tolist() == [s.frame_swinging(float(got[r]), bool(flips[r]), float(theta[r]))
                              for r in range(40)]
    assert swing.any() and not swing.all()


@pytest.mark.parametrize("slow,followers", [(1.0, 3), (None, 3), (1.0, 0)])
def test_pace_rows_is_pace_row_by_row(slow, followers):
    """Levels 0-2, lags with NaN (first or later in a row: Python's max keeps the first
    only), inf (a follower seeing none of its leaders), no followers at all, waits begun
    at the thresholds or never (-inf), turns at WAIT_TURN, a swinging frame, and slots
    blocked by a known obstacle (the real slots_blocked, asked only where it matters)."""
    s = _setup(slow, followers)
    rng = np.random.default_rng(3)
    n = 3000
    level = rng.integers(0, 3, n)
    lags = rng.choice([0.0, 0.4, 0.5, 0.6, 1.0, 1.5, 2.0, 2.5, np.inf, np.nan],
                      (n, followers), p=[.1, .1, .1, .1, .1, .1, .1, .1, .1, .1])
    turn = rng.choice([0.0, WAIT_TURN, np.nextafter(WAIT_TURN, 4.0), 3.0, np.nan], n)
    waited = rng.choice([np.inf, 0.0, WAIT_MAX - 1e-9, WAIT_MAX, 2 * WAIT_MAX - 1e-9,
                         2 * WAIT_MAX, 100.0], n)
    swinging = rng.random(n) < 0.2
    # leaders beside the square: some followers' slots in it, some not
    x, y = rng.uniform(1.0, 4.0, n), rng.uniform(-2.0, 2.0, n)
    heading = rng.uniform(-math.pi, math.pi, n)
    known = [frozenset(), frozenset({0}), frozenset({0, 1}), frozenset({2})]
    kn = [known[j] for j in rng.integers(0, 4, n)]
    asked = []

    def blocked(r: int) -> bool:
        asked.append(r)
        return s.slots_blocked(float(x[r]), float(y[r]), float(heading[r]), kn[r])

    got = s.pace_rows(level, lags, turn, waited, swinging, blocked)
    want = [s.pace(int(level[r]), lags[r].tolist(), float(turn[r]), float(waited[r]),
                   (float(x[r]), float(y[r]), float(heading[r])), kn[r], bool(swinging[r]))
            for r in range(n)]
    assert got.tolist() == want
    again = s.level_rows(level, lags, turn, waited, np.zeros(n, dtype=bool), swinging)
    assert again.tolist() == [s.level_next(int(level[r]), lags[r].tolist(), float(turn[r]),
                                           float(waited[r]), False, bool(swinging[r]))
                              for r in range(n)]
    if slow is not None and followers:
        assert set(got.tolist()) == {0, 1, 2}
        assert 0 < len(asked) < n  # blocked asked of some rows only
        assert any(blocked(r) for r in asked)


def _plan() -> Plan:
    # two goals: waypoint 1 is goal 0's last (nothing of the same goal after it)
    return Plan(points=((1.0, 0.0), (4.0, 0.0), (4.0, 3.0), (10.0, 3.0)),
                goal_of=(0, 0, 1, 1), length=12.0)


def test_passed_near_holds_every_row_passed_holds():
    """``passed_near`` is false only where ``passed`` is: leaders round each waypoint,
    at exactly the clearance (3-4-5), just beyond, level with it (dot 0), with and
    without known obstacles; the last waypoint and a goal's last have no next one (NaN,
    as the engine's tables hold them, the park row too)."""
    s = _setup()
    p = _plan()
    rng = np.random.default_rng(4)
    rows = []
    for off in range(len(p.points)):
        w = p.points[off]
        for _ in range(300):
            a, d = rng.uniform(-math.pi, math.pi), rng.choice([0.3, 1.0, 1.25, 1.3, 2.0])
            rows.append((off, w[0] + d * math.cos(a), w[1] + d * math.sin(a)))
        rows += [(off, w[0] + 0.75, w[1] + 1.0), (off, w[0] + 1.0, w[1] - 0.75),  # 1.25 m
                 (off, w[0], w[1] + 1.0), (off, w[0], w[1]), (off, np.nan, w[1])]
    off = np.array([r[0] for r in rows])
    x = np.array([r[1] for r in rows])
    y = np.array([r[2] for r in rows])
    pts = np.array(p.points)
    w = pts[off]
    nxt = np.full((len(rows), 2), np.nan)
    for j, o in enumerate(off):
        if o + 1 < len(p.points) and p.goal_of[o + 1] == p.goal_of[o]:
            nxt[j] = pts[o + 1]
    near = s.passed_near(x, y, w, nxt)
    for known in (frozenset(), frozenset({0}), frozenset({0, 1, 2})):
        # a NaN position passes where nothing is known (each test false on NaN); GEOS
        # refuses it against a polygon
        ok = ~np.isnan(x) if known else np.ones(len(rows), dtype=bool)
        want = np.array([bool(ok[j]) and s.passed(float(x[j]), float(y[j]), p, int(off[j]),
                                                  known) for j in range(len(rows))])
        assert not (want & ~near).any()
        # the wall cuts the way on from waypoint 2, the square that from waypoint 0
        assert want.any() == (1 not in known)
        if not known:
            assert want[np.isnan(x) & ~np.isnan(nxt[:, 0])].all()
    assert 0 < near.sum() < len(rows) / 2


@pytest.mark.filterwarnings("ignore:invalid value encountered in distance")  # the NaN robot
def test_maybe_seen_holds_every_replica_newly_seen_finds_something():
    s = _setup()
    rng = np.random.default_rng(5)
    R, M = 400, 4
    x = rng.uniform(-2.0, 9.0, (R, M))
    y = rng.uniform(-4.0, 9.0, (R, M))
    x[0], y[0] = 3.0 + 2.0, 0.5 + 2.0  # all at sight plus a little from a box corner
    x[0] += 1e-7
    choices = [frozenset(), frozenset({0}), frozenset({1}), frozenset({0, 1, 2})]
    known = [choices[j] for j in rng.integers(0, 4, R)]
    unknown = np.array([[k not in kn for k in range(3)] for kn in known])
    x[1, 0] = np.nan  # a robot lost: the others still see
    x[2], y[2] = 3.0 + 2.0 + BOX_MARGIN, 0.0  # at sight plus the margin from the box
    unknown[1:3] = True
    maybe = s.maybe_seen(unknown, x, y)
    seen = np.array([bool(s.newly_seen(kn, x[r], y[r])) for r, kn in enumerate(known)])
    assert not (seen & ~maybe).any()
    # and exactly newly_seen's box step, robot by robot, obstacle by obstacle
    reach = s.sight + BOX_MARGIN
    box = np.array([[p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max()]
                    for p in s.polygons])
    def sq(d: float) -> float:
        return d * d

    step = np.array([any(unknown[r, k] and sq(max(box[k, 0] - x[r, m], x[r, m] - box[k, 2], 0.0))
                         + sq(max(box[k, 1] - y[r, m], y[r, m] - box[k, 3], 0.0)) <= reach * reach
                         for k in range(3) for m in range(M)) for r in range(R)])
    assert maybe.tolist() == step.tolist()
    assert maybe[1] and maybe[2]
    assert seen.any() and not maybe.all()
    assert not maybe[[r for r, kn in enumerate(known) if len(kn) == 3]].any()


def test_between_ticks_leaves_its_inputs_as_they_were(monkeypatch):
    """Every call of an exploring batch's first 150 ticks (obstacles seen, replans,
    frames turning, replicas apart by their motion error): the state, the model's path
    tables and the navigation it was given (its fields and the arrays it carries) are
    as they were after it; calling it twice gives the same."""
    import dataclasses

    import robosquad as rs
    import robosquad.engine.simulation as sim
    from robosquad.engine import Engine
    from robosquad.examples import example_path

    real = sim.between_ticks
    seen = {"calls": 0, "replans": 0, "learnt": 0}

    def arrays_of(model, state):
        out = [state.copy().x, state.seg_index.copy(), state.seg_start.copy(),
               model.team.seg.copy(), model.team.seg_count.copy()]
        for d in model.nav.derived or ():
            out += [d.known_mask.copy(), d.phi.copy(), d.flip.copy(), d.wait.copy(),
                    d.rows.block.copy(), d.rows.w.copy(), d.rows.asked.copy()]
        return out

    def checked(model, state, info):
        before = arrays_of(model, state)
        nav = model.nav
        fields = [getattr(nav, f.name) for f in dataclasses.fields(nav)]
        m1, s1 = real(model, state, info)
        m2, s2 = real(model, state, info)
        after = arrays_of(model, state)
        assert all(a.tobytes() == b.tobytes() for a, b in zip(before, after, strict=True))
        assert all(getattr(nav, f.name) is v
                   for f, v in zip(dataclasses.fields(nav), fields, strict=True))
        assert m1.nav == m2.nav and np.array_equal(s1.seg_index, s2.seg_index)
        seen["calls"] += 1
        seen["replans"] += len(m1.nav.blocks[0]) > len(nav.blocks[0])
        seen["learnt"] += m1.nav.known[0] is not nav.known[0]
        return m1, s1

    monkeypatch.setattr(sim, "between_ticks", checked)
    sc = rs.with_overrides(rs.load_scenario(example_path("goal_grid6_explore")),
                           {"actuator.motion_error": 0.05})
    Engine(sc, seeds=[0, 1, 2]).run(150, record=False)
    assert seen["calls"] == 150 and seen["replans"] > 0 and seen["learnt"] > 0


def test_a_replan_in_a_kept_region_is_the_plan_in_a_fresh_one():
    """GoalSetup.region keeps the last few grown regions, and the planner their index
    and corners: a route planned twice in the kept region (the offset footprint, which
    plans in it two or three times) is the route planned in a region grown afresh."""
    from robosquad.scenario.navigation import grow, plan_route

    s = _setup()
    known = frozenset({0, 1})
    kept = s.region(known)
    assert s.region(frozenset({0, 1})) is kept and s.region(frozenset({0})) is not kept
    fresh = grow([SQUARE, WALL], s.clearance)
    assert kept.equals_exact(fresh, 0.0)
    for start in ((0.0, 0.3), (0.0, -2.0), (4.0, 3.5)):
        a = plan_route(start, s.goals, [], s.clearance, region=kept)
        b = plan_route(start, s.goals, [], s.clearance, region=kept)
        c = plan_route(start, s.goals, [], s.clearance, region=fresh)
        assert a == b == c
        assert s.route(start, 0, known, 0.3) == s.route(start, 0, known, 0.3)
