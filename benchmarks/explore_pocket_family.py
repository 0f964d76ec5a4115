"""Exploring an unknown map, on the pocket map and on small changes of it (docs/model.md,
"Exploring").

    python benchmarks/explore_pocket_family.py [--set KEY=VALUE ...] [NAME ...]
    python benchmarks/explore_pocket_family.py --drawn N [--seed S[,S...]] [--set KEY=VALUE ...]
    python benchmarks/explore_pocket_family.py --oracle X
    python benchmarks/explore_pocket_family.py --trace NAME [--set KEY=VALUE ...]
    python benchmarks/explore_pocket_family.py --why [--drawn N --seed S ...] [NAME ...]

``goal_grid9_pocket`` (a 3 x 3 grid, ``known: none``, a dead-end pocket before a wall with
one passage) and variants of it: the passage narrower or lower, the pocket moved 0.4 m
sideways, 1 m farther or 1 m deeper, the grid at 0.9 m spacing; and ``goal_grid6_explore``
(the field of 30 random polygons). For each: when the leader reaches its goal with the
map known (``known: all``) and exploring, their ratio, collisions (with obstacles / with
robots) and when the formation was first lost (``metrics.lost_after``). Simulated seconds,
noise-free, so the figures are the same on any machine. A rule that helps the shipped map
alone and not its neighbours is tuned to that map; this is the check.

``--set KEY=VALUE`` (repeatable) changes a scenario setting on every map and in both runs
(``robosquad.with_overrides`` paths, the value read as YAML), e.g.
``--set robots.0.path.slow_down.distance=1.5``.

``--drawn N [--seed S]`` runs N maps drawn at random instead (numpy's generator seeded
with S, default 0; ``--seed 0,1,2`` runs N maps for each seed): the pocket moved by dx
in [-1, 1.5] m and dy in [-0.6, 0.6] m, its back wall moved by [0, 1.5] m, the passage
[2.8, 4.2] m wide starting at y in [2.5, 5], the grid's spacing in [0.8, 0.9] m. The nine
named maps have been looked at while designing the exploring rules; drawn maps have not
(seeds 0 to 2 have now, seeds 3 to 5 have served twice as the held-out check and seeds 6
to 8 once, in docs/model.md), so they check a rule chosen on the nine; seeds 9 to 14 (and
6 to 8 again) have checked the group's frame (``--set robots.0.path.frame=group``, chosen
on seeds 0 to 2), and seeds 15 to 17 once, it and a variant (docs/model.md, "The
group's frame"); seeds 18 to 20 (and 21 to 23, a second check) have checked the
frame's full speed while it swings (chosen on seeds 0 to 2 and 9 to 14), seeds 24
to 26 the reversed frame aimed along the way, and seeds 27 to 29 the frame turned by
the distance the leader is asked to travel (with ``frame: auto``, the default), so a
next rule should be checked on seeds 30 and on. The maps are the
shipped example's, which follows the teammates in sight (``controller.repair_links:
group``); ``--set controller.repair_after=null`` gives the runs without. Since
``path.frame: auto`` became the default, the exploring runs place the slots in the
group's frame (the known-map runs, ``known: all``, in each leader's); ``--set
robots.0.path.frame=leader`` gives the runs of the tables measured before it (docs/model.md,
"The group's frame").
The last line counts the maps reached, those reached within 1.6 x the known map's time
(strictly: ratio <= 1.6 from the unrounded times) and those on which the formation was
lost; with several seeds, a line per seed counts the same.

``--oracle X`` bounds what an exploring rule can win on the shipped map: the leader first
goes straight to ``(X, 0)`` and then on to its goal, knowing the whole map from the start
(``narrow: false``, so the group does not form a column for the pocket). Exploring, the
group first sees the pocket's back wall with its leader at (11.63, 0), and no rule can
leave the straight line before; X up to 11.2 (nearer, the goal lies within the group's
clearance of the back wall) gives about the time of a leader that learns the whole map
at that moment, under the same following, slowing and waiting rules.

``--why`` adds to each row how the formation was first lost (read from the record): the
follower that stayed blind and when its blindness began, where the leader was (in the
pocket, at the wall across, between), how far its heading swung in the 20 s before,
whether that follower's slot about the leader lay in an obstacle, and what hid its
leader (a robot's body, an obstacle, or the range).

``--trace NAME`` (a named map, ``goal_grid6_explore``, or ``drawn S.K``: map K of seed S)
prints where an exploring run's time goes: the leader's time line every 10 s and at each
replan and change of pace (position, heading, full speed / slowed / waiting, its next
waypoint, how many obstacles it knows, its followers' largest report), then the seconds
at each pace.
"""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np
import yaml

import robosquad as rs
from robosquad.engine import Engine
from robosquad.examples import example_path
from robosquad.metrics import formation_lost

#: name -> changes of the pocket map (passage: its y range; dy, dx: the pocket moved;
#: depth: its back wall moved; spacing: the grid's)
VARIANTS: dict[str, dict[str, Any]] = {
    "pocket": {},
    "passage 2.6 m": {"passage": (4.7, 7.3)},
    "passage 3.0 m": {"passage": (4.5, 7.5)},
    "pocket y+0.4": {"dy": 0.4},
    "pocket y-0.4": {"dy": -0.4},
    "pocket x+1": {"dx": 1.0},
    "pocket 1 m deeper": {"depth": 1.0},
    "spacing 0.9, passage 4 m": {"spacing": 0.9, "passage": (4.0, 8.0)},
    "passage lower (2.8-6.2)": {"passage": (2.8, 6.2)},
}


def pocket(dy: float = 0.0, dx: float = 0.0, depth: float = 0.0,
           passage: tuple[float, float] = (4.3, 7.7), spacing: float = 0.8) -> Any:
    path = example_path("goal_grid9_pocket")
    assert path is not None
    doc = yaml.safe_load(path.read_text())
    obs = doc["world"]["obstacles"]
    for k in range(3):  # the pocket: two side walls and its back wall (x >= 12.6)
        obs[k]["polygon"] = [[x + dx + (depth if x >= 12.6 else 0.0), y + dy]
                             for x, y in obs[k]["polygon"]]
    lo, hi = passage
    obs[3]["polygon"] = [[20, -10], [20.4, -10], [20.4, lo], [20, lo]]
    obs[4]["polygon"] = [[20, hi], [20.4, hi], [20.4, 10], [20, 10]]
    doc["formation"]["spacing"] = spacing
    return rs.load_scenario(doc)


def reached(sc: Any) -> tuple[Any, float]:
    """The record and when the leader first comes within the goal tolerance (inf: never)."""
    rec = Engine(sc).run()
    goal = np.array(sc.robots[0].path.segments[-1].to)
    d = np.hypot(*(rec.pose[:, 0, 0, :2] - goal).T)
    hit = np.flatnonzero(d < sc.controller.goal.tolerance)
    return rec, float(hit[0] * sc.simulation.dt) if hit.size else math.inf


def oracle(x: float) -> Any:
    """The shipped pocket map, known, its leader sent first to ``(x, 0)``."""
    path = example_path("goal_grid9_pocket")
    assert path is not None
    doc = yaml.safe_load(path.read_text())
    doc["robots"][0]["path"] = {"goal": [{"to": [x, 0.0], "speed": 0.3},
                                         {"to": [30.0, 0.0], "speed": 0.3}],
                                "known": "all", "narrow": False}
    return rs.load_scenario(doc)


def why(sc: Any, rec: Any, pocket_map: bool = True) -> str:
    """Where and how the formation was first lost (``--why``), read from the record: the
    follower that stayed blind, when its blindness began, the place of the leader (robot
    0) then (in
    the pocket: inside the hull of the pocket's three walls; at the wall across: within
    3 m of it; else between), how far the leader's heading swung over the 20 s before,
    whether that follower's slot about the leader lay within its radius of an obstacle
    (the whole map), and what stood on its line of sight to its first leader: a
    robot's body or an obstacle (else out of range)."""
    import shapely

    from robosquad.metrics.motion import blind_runs
    from robosquad.scenario.formation import formation_slots

    dt, after = sc.simulation.dt, sc.metrics.lost_after
    followers = np.array([bool(r.follow) for r in sc.robots])
    run = blind_runs(rec.sees_leader[:, 0], followers)
    over = np.argwhere(run > after / dt + 1e-9)
    if not len(over):
        return "never lost"
    j, col = (int(v) for v in over[0])  # row j: tick j + 1; columns: the followers
    f = int(np.flatnonzero(followers)[col])
    # the first blind tick sensed from the poses at its start (the record's row before)
    k0 = j + 1 - int(run[j, col])
    pose = rec.pose[:, 0]
    lx, ly, lth = (float(v) for v in pose[k0, 0])
    polys = [shapely.Polygon(o.polygon) for o in sc.world.obstacles]
    pocket_hull = shapely.unary_union(polys[:3]).convex_hull if pocket_map else None
    here = shapely.Point(lx, ly)
    place = ("" if not pocket_map
             else "in the pocket" if pocket_hull.contains(here)
             else "at the wall across" if shapely.unary_union(polys[3:5]).distance(here) < 3.0
             else "between")
    lo = max(0, k0 - round(20.0 / dt))
    th = np.unwrap(pose[lo:k0 + 1, 0, 2])
    swing = math.degrees(float(th.max() - th.min()))
    slots = formation_slots(sc)
    off = slots[f] - slots[0]
    c, s_ = math.cos(lth), math.sin(lth)
    spot = shapely.Point(lx + c * off[0] - s_ * off[1], ly + s_ * off[0] + c * off[1])
    radius = [sc.physics_of(r).diameter / 2 for r in sc.robots]
    in_wall = min(p.distance(spot) for p in polys) < radius[f]
    index = {r.id: k for k, r in enumerate(sc.robots)}
    lead = index[sc.robots[f].follow[0].robot]
    a, b = pose[k0, f, :2], pose[k0, lead, :2]
    sight = shapely.LineString([tuple(a), tuple(b)])
    bodies = [r.id for q, r in enumerate(sc.robots) if q not in (f, lead)
              and sight.distance(shapely.Point(*pose[k0, q, :2])) < radius[q]]
    walls = [p for p in polys if sight.intersects(p)]
    hidden = (f"hidden by robot {', '.join(map(str, bodies))}" if bodies
              else "hidden by an obstacle" if walls else "out of sight range")
    where = f" {place}" if place else ""
    gap = float(np.hypot(*(a - b)))
    return (f"robot {sc.robots[f].id} blind from {k0 * dt:.1f} s, leader at "
            f"({lx:.1f}, {ly:.1f}){where}, heading swung {swing:.0f} deg in 20 s, slot "
            f"{'in' if in_wall else 'clear of'} an obstacle, {hidden} "
            f"(robot {sc.robots[lead].id} {gap:.1f} m away)")


#: ``--why``: each row also says how the formation was first lost
OPTIONS = {"why": False}


def row(name: str, sc: Any, changes: dict[str, Any] | None = None,
        t_known: float | None = None) -> tuple[float, bool]:
    if changes:
        sc = rs.with_overrides(sc, changes)
    if t_known is None:
        _, t_known = reached(rs.with_overrides(sc, {"robots.0.path.known": "all"}))
    rec, t = reached(sc)
    followers = np.array([bool(r.follow) for r in sc.robots])
    lost = formation_lost(rec.sees_leader[:, 0], followers, sc.simulation.dt,
                          sc.metrics.lost_after)
    ratio = t / t_known
    shown = "never" if not math.isfinite(t) else f"{t:.1f} s"
    print(f"| {name} | {t_known:.1f} s | {shown} | {ratio:.2f} x | "
          f"{int(rec.collisions_obstacle.sum())} / {int(rec.collisions_robot.sum())} | "
          f"{'never' if lost is None else f'{lost:.1f} s'} |"
          + (f" {why(sc, rec, name != 'goal_grid6_explore')} |" if OPTIONS["why"] else ""),
          flush=True)
    return ratio, lost is not None


PACES = ("full speed", "slowed", "waiting")


def trace(sc: Any, every: float = 10.0) -> None:
    """The leader's time line on an exploring run (``--trace``)."""
    from robosquad.scenario.navigation import follower_lag

    eng = Engine(sc)
    dt = sc.simulation.dt
    goal = np.array(sc.robots[0].path.segments[-1].to)
    plans, level = len(eng.model.nav.blocks[0]), 0
    at = [0.0, 0.0, 0.0]
    print("|   t, s | leader (x, y), m | heading, deg | pace | next waypoint | known "
          "| largest lag, m | |")
    print("|---|---|---|---|---|---|---|---|")
    for k in range(1, sc.simulation.steps + 1):
        info = eng.step()
        nav, st, team = eng.model.nav, eng.state, eng.model.team
        setup = nav.setups[0]
        i = setup.index
        seg = int(st.seg_index[0, i])
        b = next(b for b in nav.blocks[0] if b.holds(seg))
        at[b.level] += dt
        notes = []
        if len(nav.blocks[0]) != plans:
            plans = len(nav.blocks[0])
            notes.append("replan")
        if b.level != level:
            notes.append(f"{PACES[level]} -> {PACES[b.level]}")
            level = b.level
        x, y = float(st.x[0, i]), float(st.y[0, i])
        t = k * dt
        near = math.hypot(x - goal[0], y - goal[1]) < sc.controller.goal.tolerance
        if notes or k % max(1, round(every / dt)) == 0 or near:
            off = seg - b.start
            wp = (f"({b.plan.points[off][0]:.2f}, {b.plan.points[off][1]:.2f})"
                  if off < len(b.plan.points) else "park")
            lags = follower_lag(info.desired_point[0],
                                info.leader_visible[0] & team.primary_edges,
                                team.edge_follower, setup.followers)
            worst = max(lags) if lags else 0.0
            if nav.frames and nav.frames[0]:  # the group's frame: heading, reversed
                phi, flip = nav.frames[0][0]
                notes.append(f"frame {math.degrees(phi):.0f}{' reversed' if flip else ''}")
            print(f"| {t:6.1f} | ({x:.2f}, {y:.2f}) | {math.degrees(float(st.theta[0, i])):.0f} "
                  f"| {PACES[b.level]} | {wp} | {len(nav.known[0][0])} | {worst:.2f} "
                  f"| {', '.join(notes)} |", flush=True)
        if near:
            break
    end = (f"goal reached at {t:.1f} s" if near
           else f"goal not reached in {sc.simulation.steps * dt:.1f} s")
    print(f"\n{end}; " + ", ".join(f"{p} {s:.1f} s" for p, s in zip(PACES, at, strict=True)))


def drawn(n: int, seed: int, label: str = "") -> dict[str, dict[str, Any]]:
    """``n`` pocket maps drawn at random (the ranges of the module's docstring)."""
    rng = np.random.default_rng(seed)
    out = {}
    for k in range(n):
        lo = float(rng.uniform(2.5, 5.0))
        wide = float(rng.uniform(2.8, 4.2))
        ch = {"dx": float(rng.uniform(-1.0, 1.5)), "dy": float(rng.uniform(-0.6, 0.6)),
              "depth": float(rng.uniform(0.0, 1.5)), "passage": (lo, lo + wide),
              "spacing": float(rng.uniform(0.8, 0.9))}
        name = (f"drawn {label}{k}: dx {ch['dx']:+.2f}, dy {ch['dy']:+.2f}, "
                f"depth {ch['depth']:.2f}, passage {lo:.2f}-{lo + wide:.2f}, "
                f"spacing {ch['spacing']:.2f}")
        out[name] = ch
    return out


def main(args: list[str]) -> None:
    changes: dict[str, Any] = {}
    names: list[str] = []
    variants = dict(VARIANTS)
    n_drawn, seeds, at, traced = 0, [0], None, None
    it = iter(args)
    for a in it:
        if a == "--set":
            key, sep, value = next(it, "").partition("=")
            if not sep or not key:
                sys.exit("--set: expected KEY=VALUE")
            changes[key] = yaml.safe_load(value)
        elif a == "--drawn":
            v = next(it, "")
            if not v.isdigit() or not 1 <= int(v) <= 100:
                sys.exit("--drawn: expected a whole number from 1 to 100")
            n_drawn = int(v)
        elif a == "--seed":
            v = next(it, "").split(",")
            if not all(x.isdigit() for x in v) or not 1 <= len(v) <= 20:
                sys.exit("--seed: expected whole numbers, comma-separated (at most 20)")
            seeds = [int(x) for x in v]
        elif a == "--oracle":
            v = next(it, "")
            try:
                at = float(v)
            except ValueError:
                sys.exit("--oracle: expected the x coordinate of the first goal, m")
            if not 0.0 < at < 12.0:
                sys.exit("--oracle: expected an x between 0 and 12 m (inside the pocket)")
        elif a == "--why":
            OPTIONS["why"] = True
        elif a == "--trace":
            traced = next(it, "")
        elif a not in VARIANTS and a != "goal_grid6_explore":
            sys.exit(f"unknown map {a!r}; expected some of {[*VARIANTS, 'goal_grid6_explore']}")
        else:
            names.append(a)
    if changes:
        print("settings: " + ", ".join(f"{k} = {v!r}" for k, v in changes.items()) + "\n")
    if traced is not None:
        if traced == "goal_grid6_explore":
            sc = rs.load_scenario(example_path(traced))
        elif traced in VARIANTS:
            sc = pocket(**VARIANTS[traced])
        else:
            sd, dot, k = traced.removeprefix("drawn ").partition(".")
            if not (dot and sd.isdigit() and k.isdigit() and int(k) < 100):
                sys.exit(f"--trace: expected a map of {[*VARIANTS, 'goal_grid6_explore']} "
                         f"or 'drawn S.K', got {traced!r}")
            sc = pocket(**list(drawn(int(k) + 1, int(sd)).values())[int(k)])
        trace(rs.with_overrides(sc, changes) if changes else sc)
        return
    print("| map | known map | exploring | ratio | collisions (obstacle / robot) "
          "| formation lost |")
    print("|---|---|---|---|---|---|")
    out = []
    if at is not None:
        _, t_known = reached(rs.with_overrides(pocket(), {"robots.0.path.known": "all"}))
        try:
            sc = oracle(at)
        except rs.ScenarioError as exc:
            sys.exit(f"--oracle {at:g}: {exc}")
        out.append(row(f"known from the start, first to ({at:g}, 0)", sc, changes, t_known))
        names = ["-"]
    if n_drawn:
        variants = {}
        for sd in seeds:
            variants.update(drawn(n_drawn, sd, f"{sd}." if len(seeds) > 1 else ""))
        names = names or list(variants)
    by_seed: dict[str, list[tuple[float, bool]]] = {}
    for name in names or [*VARIANTS, "goal_grid6_explore"]:
        if name == "-":
            continue
        if name == "goal_grid6_explore":
            out.append(row(name, rs.load_scenario(example_path(name)), changes))
        else:
            out.append(row(name, pocket(**variants[name]), changes))
            if n_drawn and len(seeds) > 1:
                by_seed.setdefault(name.split(".")[0].removeprefix("drawn "), []).append(out[-1])
    for sd, rows in by_seed.items():  # strictly within 1.6 x: a printed 1.60 may be 1.604
        print(f"\nseed {sd}: reached {sum(math.isfinite(r) for r, _ in rows)} of {len(rows)}, "
              f"within 1.6 x {sum(r <= 1.6 for r, _ in rows)}, "
              f"formation lost on {sum(x for _, x in rows)}", end="")
    done = [r for r, _ in out if math.isfinite(r)]
    lost = sum(1 for _, x in out if x)
    if done:
        within = sum(1 for r in done if r <= 1.6)  # strictly: a printed 1.60 may be 1.604
        print(f"\nreached {len(done)} of {len(out)}; ratio mean {np.mean(done):.2f} x, "
              f"largest {max(done):.3f} x; within 1.6 x {within} of {len(out)}; "
              f"formation lost on {lost} of {len(out)}")
    else:
        print(f"\nreached 0 of {len(out)}; formation lost on {lost} of {len(out)}")


if __name__ == "__main__":
    main(sys.argv[1:])
