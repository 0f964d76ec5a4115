"""The engine against the scalar reference on seeded random scenarios.

``test_fuzz_case[k]`` builds scenario k from ``numpy.random.default_rng(BASE + k)``
(:func:`random_scenario`: 2 to 45 robots, a random follow DAG in random file order,
all three path modes, polygons convex and not, walls, every noise source,
communication on or off, occlusion on or off, robots as obstacles, per-robot
physics and switch overrides, the controller's constants; in some cases the radio's
range, occlusion, latency, loss and fallback and the sensors' fields of view,
:func:`random_radio`) and runs it for a few
tens of ticks through the engine and through the reference side by side, with
switches and noise levels changed between ticks in some cases, two replicas with
their own seeds and noise in others, and the split tick (sense -> control law ->
act) instead of the fused one in others. Every tick must agree: poses, wheel
speeds and velocities within 1e-9, forces within 1e-7, visibility, the escape
latch, the controller's memory, the obstacle readings and the contact counts.

Each case records what it reached (noise drawn, sight lines cut, readings, robots
inside polygons, contacts, escapes, goal points, ...), and
:func:`test_fuzz_set_reaches_every_feature` demands that, over the set, every
feature was reached by several cases: a feature the generator stopped reaching
fails there, instead of passing silently in every case.

``test_random_scenarios_tick_by_tick`` copies the engine's state into the
reference before every tick, so it also checks that the state holds everything
a tick reads.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

import robosquad
from robosquad.engine import Engine, NoiseLevels, Switches
from robosquad.engine import simulation as engine_simulation
from robosquad.engine.kernels import DENSE_MAX
from robosquad.engine.simulation import kernels  # the tick's kernels and the radio's
from robosquad.reference import ReferenceSimulation

from .test_reference import LAW, TOL, wrap

pytestmark = pytest.mark.slow  # `make test-fast` leaves these out

BASE = 20_240_000
N_CASES = 240
SOURCES = ("compass", "robot_sensor", "communication", "obstacle_sensor", "actuator",
           "odometry")
NOISE_NAMES = tuple(NoiseLevels.__dataclass_fields__)


# --------------------------------------------------------------------------- generator
def team_size(case: int, rng: np.random.Generator) -> int:
    """Mostly small teams; every 20th case above DENSE_MAX (the engine's cell grid), and
    the two sizes at the switch itself."""
    if case == 0:
        return DENSE_MAX
    if case == 1:
        return DENSE_MAX + 1
    if case % 20 == 7:
        return int(rng.integers(DENSE_MAX + 1, 46))
    if case % 10 == 3:
        return int(rng.integers(9, DENSE_MAX + 1))
    return int(rng.integers(2, 9))


def random_polygon(rng, span: float) -> dict:
    u = rng.uniform
    kind = rng.random()
    cx, cy = u(-span, span), u(-span, span)
    if kind < 0.4:
        return {"ngon": {"center": [cx, cy], "radius": u(0.15, 0.8),
                         "sides": int(rng.integers(3, 9)), "rotation": u(0, 360)}}
    if kind < 0.75:
        w, h = u(0.1, 1.2), u(0.1, 1.2)
        return {"polygon": [[cx, cy], [cx + w, cy], [cx + w, cy + h], [cx, cy + h]]}
    # star-shaped, usually not convex
    k = int(rng.integers(4, 9))
    angles = np.sort(rng.uniform(0, 2 * np.pi, k))
    radii = rng.uniform(0.15, 0.9, k)
    return {"polygon": [[cx + r * math.cos(a), cy + r * math.sin(a)]
                        for a, r in zip(angles, radii, strict=True)]}


def random_path(rng, span: float) -> dict:
    u = rng.uniform
    mode = ["speed-time", "position-time", "position-speed"][int(rng.integers(3))]
    k = int(rng.integers(1, 4))
    if mode == "speed-time":
        # short segments, so that segment changes happen within a short run
        segs = [{"speed": u(-0.15, 0.45), "turn_rate": u(-40, 40), "duration": u(0.3, 3)}
                for _ in range(k)]
    elif mode == "position-time":
        segs = [{"to": [u(-span, span), u(-span, span)], "time": u(0.5, 8)} for _ in range(k)]
    else:
        segs = []
        for _ in range(k):
            segs.append({"to": [u(-span, span), u(-span, span)], "speed": u(0.1, 0.6)})
    if mode != "speed-time" and rng.random() < 0.5:
        # a goal point close to the start pose's neighbourhood: reached within the run
        segs[0]["to"] = [u(-0.6, 0.6), u(-0.6, 0.6)]
    return {"mode": mode, "segments": segs}


def random_scenario(rng: np.random.Generator, n: int | None = None, steps: int = 40) -> dict:
    """A random scenario touching most options (see the module docstring)."""
    u = rng.uniform
    n = int(rng.integers(3, 9)) if n is None else n
    span = max(3.0, 0.9 * math.sqrt(n))
    ids = [int(v) for v in rng.choice(10 * n + 10, size=n, replace=False)]
    rank = rng.permutation(n)  # the follow DAG: leaders have a lower rank
    by_rank = np.argsort(rank)
    robots = []
    for i in range(n):
        rob = {"id": ids[i], "pose": [u(-span, span), u(-span, span), u(-180, 180)]}
        earlier = by_rank[: rank[i]]
        if len(earlier) and rng.random() < 0.8:
            m = int(rng.integers(1, min(3, len(earlier)) + 1))
            leaders = rng.choice(earlier, size=m, replace=False)
            rob["follow"] = [{"robot": ids[int(j)], "distance": u(0.0, 2.5) if rng.random()
                              < 0.95 else 0.0, "angle": u(-180, 180), "weight": u(0.2, 4)}
                             for j in leaders]
            if rng.random() < 0.3:
                # start near the slot of the first leader, facing its way
                lead = robots_by_index(robots, ids, int(leaders[0]))
                if lead is not None:
                    f = rob["follow"][0]
                    th = math.radians(lead["pose"][2]) + math.radians(f["angle"])
                    rob["pose"] = [lead["pose"][0] + f["distance"] * math.cos(th) + u(-.2, .2),
                                   lead["pose"][1] + f["distance"] * math.sin(th) + u(-.2, .2),
                                   lead["pose"][2] + u(-20, 20)]
        elif rank[i] == 0 or rng.random() < 0.9:  # the first in rank always drives
            rob["path"] = random_path(rng, span)
        if rng.random() < 0.25:
            phys = {}
            for key, lo, hi in (("diameter", 0.15, 0.6), ("mass", 1.0, 10.0),
                                ("max_wheel_speed", 0.2, 1.0),
                                ("max_wheel_acceleration", 0.3, 5.0)):
                if rng.random() < 0.6:
                    phys[key] = u(lo, hi)
            rob["physics"] = phys
        if rank[i] > 0 and rng.random() < 0.2:
            rob["behaviors"] = {["goal", "follow", "avoid"][int(rng.integers(3))]:
                                bool(rng.random() < 0.3)}
        robots.append(rob)
    # robots and leaders in file order; shuffle the file order (edges follow it)
    order = rng.permutation(n)
    robots = [robots[k] for k in order]
    obstacles = [random_polygon(rng, span) for _ in range(int(rng.integers(0, 6)))]

    def some(v, p=0.5):
        return v if rng.random() < p else 0.0

    bound = span + 1.5
    return {
        "name": "random",
        "simulation": {"dt": float(rng.choice([0.05, 0.1, 0.2])), "steps": steps},
        "robots": robots,
        "robot": {"diameter": u(0.2, 0.45)},
        "behaviors": {"avoid": bool(rng.random() < 0.9)},
        "world": {"obstacles": obstacles, "bounds": [-bound, -bound, bound, bound],
                  "walls": bool(rng.random() < 0.5)},
        "sensing": {
            "robot": {"range": u(1.0, 6.0), "distance_variance": some(u(0, 0.005)),
                      "angle_variance": some(u(0, 0.005)),
                      "occlusion": bool(rng.random() < 0.75)},
            "obstacle": {"range": u(0.4, 1.5), "distance_variance": some(u(0, 0.005)),
                         "angle_variance": some(u(0, 0.005)),
                         "detect_robots": bool(rng.random() < 0.7)},
            "compass": {"directions": [None, 4, 8, 36, 360][int(rng.integers(5))],
                        "variance": some(u(0, 2e-3))},
            "odometry": {"distance_variance": some(u(0, 1e-5)),
                         "angle_variance": some(u(0, 1e-5))},
        },
        "communication": {"enabled": bool(rng.random() < 0.5),
                          "orientation_error": some(u(0, 0.1))},
        "actuator": {"motion_error": some(u(0, 0.15))},
        "controller": {
            "max_force": u(10, 40),
            "controlled_radius": u(0.4, 1.5),
            "prediction": bool(rng.random() < 0.6),
            "turn_length": None if rng.random() < 0.5 else u(0.1, 0.6),
            "stationary_threshold": u(0.0, 0.02),
            "weights": {"goal": u(0.3, 1.5), "avoid": u(0.05, 1.5)},
            "avoid": {"max_force": u(5, 50), "influence": u(0.1, 0.6),
                      "escape_force": u(0, 25), "stagnation_ratio": u(0.05, 0.5),
                      "clear_angle": u(20, 120)},
            "goal": {"tolerance": u(0.05, 0.3)},
        },
    }


def random_radio(rng: np.random.Generator, sc: dict) -> dict:
    """Radio limits and fields of view for some cases (their own generator, so the
    other draws of a case stay as they were): range, occlusion, latency, loss
    (independent or bursty), either fallback; cones for both sensors."""
    if rng.random() < 0.35:
        com = sc["communication"]
        com["enabled"] = bool(rng.random() < 0.8)
        if rng.random() < 0.5:
            com["range"] = float(rng.uniform(0.5, 4.0))
        com["occlusion"] = bool(rng.random() < 0.4)
        com["latency"] = int(rng.choice([0, 1, 2, 5]))
        kind = rng.random()
        if kind < 0.4:
            com["loss"] = float(rng.uniform(0.0, 0.7))
        elif kind < 0.8:
            com["loss"] = {"model": "burst", "p_good_to_bad": float(rng.uniform(0.0, 0.4)),
                           "p_bad_to_good": float(rng.uniform(0.05, 1.0)),
                           "loss_in_bad": float(rng.uniform(0.3, 1.0))}
        com["fallback"] = "last" if rng.random() < 0.5 else "estimate"
    if rng.random() < 0.3:
        sc["sensing"]["robot"]["field_of_view"] = float(rng.uniform(60.0, 300.0))
    if rng.random() < 0.3:
        sc["sensing"]["obstacle"]["field_of_view"] = float(rng.uniform(60.0, 300.0))
    return sc


def robots_by_index(robots, ids, j):
    want = ids[j]
    for r in robots:
        if r["id"] == want:
            return r
    return None


def random_changes(rng, sc, steps: int) -> dict[int, list]:
    """Live changes between ticks: switches for some robots (or all), noise levels."""
    out: dict[int, list] = {}
    ids = [r.id for r in sc.robots]
    for _ in range(int(rng.integers(1, 4))):
        t = int(rng.integers(1, steps))
        if rng.random() < 0.7:
            name = ("goal", "follow", "avoid", "prediction", "communication")[
                int(rng.integers(5))]
            who = None if rng.random() < 0.3 else [int(v) for v in rng.choice(
                ids, size=int(rng.integers(1, len(ids) + 1)), replace=False)]
            out.setdefault(t, []).append(("switch", name, bool(rng.random() < 0.5), who))
        else:
            names = rng.choice(NOISE_NAMES, size=int(rng.integers(1, 4)), replace=False)
            scale = {"orientation_error": 0.1, "motion_error": 0.15}
            levels = {str(k): float(rng.choice([0.0, rng.uniform(0, scale.get(str(k), 0.05))]))
                      for k in names}
            out.setdefault(t, []).append(("noise", levels))
    return out


# --------------------------------------------------------------------------- one case
def apply_switch(eng: Engine, name: str, on: bool, who) -> None:
    sw: Switches = eng.switches  # a copy
    ids = list(eng.team.ids)
    arr = getattr(sw, name)
    if who is None:
        arr[:] = on
    else:
        arr[[ids.index(i) for i in who]] = on
    eng.set_switches(sw)


def apply_noise(eng: Engine, levels: dict) -> None:
    nz: NoiseLevels = eng.noise  # a copy
    for k, v in levels.items():
        getattr(nz, k)[:] = v
    eng.set_noise(nz)


def engine_step(eng: Engine, split: bool):
    if not split:
        return eng.step()
    eng.state, info = engine_simulation._step_split(kernels(False), eng.model, eng.state)
    eng.last_info = info
    return info


def compare_tick(where: str, eng: Engine, info, r: int, sim: ReferenceSimulation, ri) -> None:
    """Replica r of the engine after one tick against the reference after the same tick."""
    s = eng.state
    mem = s.memory[LAW]
    n = sim.n
    rs = sim.robots
    problems = []

    def near(name, a, b, tol, angle=False):
        a = np.asarray(a, dtype=float)
        b = np.asarray(b, dtype=float).reshape(a.shape)
        d = np.abs(wrap(a - b)) if angle else np.abs(a - b)
        if d.size and (not np.isfinite(d).all() or d.max() > tol):
            problems.append(f"{name}: max |diff| {np.nanmax(d):.3g} at "
                            f"{np.unravel_index(np.nanargmax(d), d.shape)}")

    def same(name, a, b):
        a = np.asarray(a)
        b = np.asarray(b).reshape(a.shape)
        if not np.array_equal(a, b):
            problems.append(f"{name}: differ at {np.argwhere(a != b)[:5].tolist()}")

    same("visible", info.leader_visible[r], np.array(ri.visible, dtype=bool))
    same("in_range", info.leader_in_range[r], np.array(ri.in_range, dtype=bool))
    same("sees_leader", info.sees_leader[r], np.array(ri.sees_leader, dtype=bool))
    per_robot = np.bincount(np.array([rd.robot for rd in ri.readings], dtype=np.int64),
                            minlength=n)
    same("obstacle readings", info.obstacle_readings[r], per_robot)
    near("total_force", info.total_force[r], ri.total_force, 1e-7)
    if len(ri.leader_beta):
        near("beta", info.beta[r], ri.leader_beta, TOL, angle=True)
    same("escape_side", mem["escape_side"][r], [q.escape_side for q in rs])
    near("held_force", mem["held_force"][r], [q.held_force for q in rs], 1e-7)
    if sim.edges:
        same("prev_valid", mem["prev_valid"][r], [m.prev_valid for m in sim.edges])
        near("prev_meas", mem["prev_meas"][r], [m.prev_meas for m in sim.edges], TOL)
        near("beta_memory", mem["beta_memory"][r], [m.beta_memory for m in sim.edges], TOL,
             angle=True)
    radio = s.memory.get("@radio")
    if radio is not None and sim.edges:
        same("radio channel", radio["bad"][r], [m.channel_bad for m in sim.edges])
        same("radio last sent", radio["last"][r, :, 2],
             [-1.0 if m.last_message is None else m.last_message[2] for m in sim.edges])
    near("x, y", s.pose[r, :, :2], [(q.x, q.y) for q in rs], TOL)
    near("theta", s.theta[r], [q.theta for q in rs], TOL, angle=True)
    near("wheels", np.stack([s.wheel_left[r], s.wheel_right[r]], -1),
         [(q.wheel_left, q.wheel_right) for q in rs], TOL)
    near("velocity", np.stack([s.v[r], s.omega[r]], -1), [(q.v, q.omega) for q in rs], TOL)
    near("odometry", s.odometry[r], [q.odometry for q in rs], TOL)
    same("seg_index", s.seg_index[r], [q.seg_index for q in rs])
    near("seg_start", s.seg_start[r], [q.seg_start for q in rs], TOL)
    same("contacts", (int(info.collisions_robot[r]), int(info.collisions_obstacle[r]),
                      int(info.contacts[r])),
         (ri.collisions_robot, ri.collisions_obstacle, ri.contacts))
    assert not problems, f"{where}: engine and reference disagree:\n  " + "\n  ".join(problems)


def replica_noise(rng, sc) -> dict[str, float]:
    """Noise levels of a second replica (NoiseLevels names), some of them switched on."""
    base = NoiseLevels.from_scenario(sc, 1)
    out = {k: float(getattr(base, k)[0]) for k in NOISE_NAMES}
    for k in rng.choice(NOISE_NAMES, size=3, replace=False):
        out[str(k)] = float(rng.uniform(0, 0.1 if k in ("orientation_error", "motion_error")
                                        else 0.05))
    return out


@functools.cache
def run_case(case: int, steps: int | None = None) -> dict:
    """Run fuzz case ``case`` through both implementations, tick by tick; returns what
    it reached (asserts agreement on the way). ``steps`` overrides the run length."""
    rng = np.random.default_rng(BASE + case)
    plan = np.random.default_rng([BASE, case]).random(4)  # how the case is run
    n = team_size(case, rng)
    if steps is None:
        steps = 30 if n > DENSE_MAX else 40 if n > 8 else 60
    sc = robosquad.load_scenario(random_radio(np.random.default_rng([BASE, case, 25]),
                                              random_scenario(rng, n, steps)))
    seeds = [int(rng.integers(0, 2**63 if plan[0] < 0.3 else 1000))]
    split = bool(plan[1] < 0.12)  # sense -> law -> act instead of the fused tick
    changes = random_changes(rng, sc, steps) if plan[2] < 0.25 else {}
    levels = None
    sims = [ReferenceSimulation(sc, seeds[0])]
    if plan[3] < 0.17:  # two replicas: their own seeds and noise levels
        seeds.append(int(rng.integers(0, 1000)))
        second = replica_noise(rng, sc)
        first = NoiseLevels.from_scenario(sc, 1)
        levels = NoiseLevels(**{k: np.array([getattr(first, k)[0], second[k]])
                                for k in NOISE_NAMES})
        sims.append(ReferenceSimulation(sc, seeds[1]))
        sims[1].set_noise_levels(**second)
    eng = Engine(sc, seeds=seeds, noise=levels)
    K = len(sims[0].world.polygons)
    fired = dict.fromkeys(
        ("visible", "hidden_by_polygon", "hidden_by_robot", "out_of_range", "readings",
         "polygon_readings", "robot_readings", "inside_readings", "collisions_robot",
         "collisions_obstacle", "initial_contacts", "escape", "estimated_moving",
         "goal_reached", "blind_hold", "radio_silent", "radio_stale", "fov_hidden"), 0)
    fired.update({f"noise:{k}": 0 for k in SOURCES})
    fired.update(n=n, replicas=len(seeds), split=split, changes=len(changes))
    fired["initial_contacts"] = int(eng.initial_contacts[0])
    assert fired["initial_contacts"] == sims[0].initial_contacts
    for t in range(steps):
        for kind, *args in changes.get(t, []):
            for sim in sims:
                if kind == "switch":
                    sim.set_switch(*args)
                else:
                    sim.set_noise_levels(**args[0])
            if kind == "switch":
                apply_switch(eng, *args)
            else:
                apply_noise(eng, args[0])
        info = engine_step(eng, split)
        for r, sim in enumerate(sims):
            ri = sim.step()
            compare_tick(f"case {case} (seed {seeds[r]}, replica {r}), tick {t}", eng, info,
                         r, sim, ri)
            if r:
                continue
            fired["visible"] += sum(ri.visible)
            fired["hidden_by_polygon"] += sum(ri.blocked_by_polygon)
            fired["hidden_by_robot"] += sum(ri.blocked_by_robot)
            fired["out_of_range"] += sum(not v for v in ri.in_range)
            fired["readings"] += len(ri.readings)
            fired["polygon_readings"] += sum(rd.key < K for rd in ri.readings)
            fired["robot_readings"] += sum(rd.key >= K for rd in ri.readings)
            fired["inside_readings"] += sum(rd.inside for rd in ri.readings)
            fired["collisions_robot"] += ri.collisions_robot
            fired["collisions_obstacle"] += ri.collisions_obstacle
            fired["escape"] += sum(side != 0 for side in ri.escape_side)
            fired["estimated_moving"] += sum(
                v > 0 for k, v in enumerate(ri.leader_speed)
                if not sim.world.robots[sim.world.edges[k].follower].communication_on)
            fired["blind_hold"] += sum(
                not seen and sim.world.robots[i].has_leaders
                for i, seen in enumerate(ri.sees_leader))
            if sim.world.depth > 1 or sim.world.fallback == "last" or sim.world.loss != 0.0 \
                    or not math.isinf(sim.world.comm_range) or sim.world.comm_occlusion:
                comm = [sim.world.robots[e.follower].communication_on
                        and e.leader != e.follower for e in sim.world.edges]
                fired["radio_silent"] += sum(c and a != a for c, a in
                                             zip(comm, ri.message_age, strict=True))
                fired["radio_stale"] += sum(c and a > 0 for c, a in
                                            zip(comm, ri.message_age, strict=True))
            if sim.world.robot_fov < 360.0:
                fired["fov_hidden"] += sum(not v for v in ri.in_range)
    fired["goal_reached"] = sum(q.seg_index > 0 for q in sims[0].robots)
    for k in SOURCES:
        fired[f"noise:{k}"] = sims[0].draws[k]
    start = np.array([r.pose for r in sims[0].world.robots])
    end = sims[0].pose()
    fired["moved"] = float(np.abs(end[:, :2] - start[:, :2]).max())
    fired["turned"] = float(np.abs(wrap(end[:, 2] - start[:, 2])).max())
    return fired


@pytest.mark.parametrize("case", range(N_CASES))
def test_fuzz_case(case):
    fired = run_case(case)
    assert fired["moved"] > 0.0 or fired["turned"] > 0.0, f"case {case}: nothing moved ({fired})"


def test_fuzz_set_reaches_every_feature():
    """Over the whole set, every feature was reached by several cases (a case that never
    reached a feature does not count for it)."""
    runs = [run_case(c) for c in range(N_CASES)]
    counts = {k: sum(1 for f in runs if f[k] > 0) for k in runs[0] if k not in ("n",)}
    need = {k: 5 for k in counts}
    need.update(replicas=0, changes=20, split=10)
    low = {k: f"{counts[k]} cases (need {need[k]})" for k in counts if counts[k] < need[k]}
    assert not low, f"features reached by too few fuzz cases: {low}"
    sizes = [f["n"] for f in runs]
    assert min(sizes) == 2 and max(sizes) >= 40
    assert DENSE_MAX in sizes and DENSE_MAX + 1 in sizes
    assert sum(f["replicas"] == 2 for f in runs) >= 20
    assert sum(f["moved"] > 0.2 for f in runs) >= 0.8 * N_CASES
    # the engine's cell-grid side (more than DENSE_MAX robots) reached the features
    # that depend on the neighbour search
    big = [f for f in runs if f["n"] > DENSE_MAX]
    assert len(big) >= 10
    for k in ("hidden_by_robot", "robot_readings", "collisions_robot", "split", "changes",
              "noise:obstacle_sensor"):
        assert sum(1 for f in big if f[k] > 0) >= 2, f"{k}: too few cases above DENSE_MAX"
    assert sum(1 for f in big if f["replicas"] == 2) >= 1


# --------------------------------------------------------------------------- tick by tick
def sync_reference(sim: ReferenceSimulation, eng: Engine, r: int = 0) -> None:
    """Put the engine's state of replica r into the reference: poses, speeds, wheels,
    odometry, goal segments, the control law's memory, contacts and the tick (which,
    with the seed, addresses every random number)."""
    s = eng.state
    m = s.memory[LAW]
    for i, st in enumerate(sim.robots):
        st.x, st.y, st.theta = float(s.x[r, i]), float(s.y[r, i]), float(s.theta[r, i])
        st.v, st.omega = float(s.v[r, i]), float(s.omega[r, i])
        st.wheel_left, st.wheel_right = float(s.wheel_left[r, i]), float(s.wheel_right[r, i])
        st.held_force = (float(m["held_force"][r, i, 0]), float(m["held_force"][r, i, 1]))
        st.odometry = tuple(float(v) for v in s.odometry[r, i])
        st.escape_side = float(m["escape_side"][r, i])
        st.seg_index, st.seg_start = int(s.seg_index[r, i]), float(s.seg_start[r, i])
    for k, em in enumerate(sim.edges):
        em.prev_meas = (float(m["prev_meas"][r, k, 0]), float(m["prev_meas"][r, k, 1]))
        em.prev_valid = bool(m["prev_valid"][r, k])
        em.beta_memory = float(m["beta_memory"][r, k])
    radio = s.memory.get("@radio")
    if radio is not None:  # the radio's memory: channels, last messages, messages sent
        for k, em in enumerate(sim.edges):
            em.channel_bad = bool(radio["bad"][r, k])
            h, v, when = (float(x) for x in radio["last"][r, k])
            em.last_message = None if when < 0 else (h, v, int(when))
        depth = radio["sent"].shape[2]
        sim.sent = {}
        for when in range(max(0, int(s.step) - depth + 1), int(s.step)):
            q = when % depth
            sim.sent[when] = [(float(radio["sent"][r, j, q, 0]), float(radio["sent"][r, j, q, 1]),
                               bool(radio["sent"][r, j, q, 2])) for j in range(len(sim.robots))]
    sim.step_count = int(s.step)
    sim.contact_set = sim._contacts()


@pytest.mark.parametrize("case", range(6))
def test_random_scenarios_tick_by_tick(case):
    """One tick at a time from the engine's own state, the reference starting from a
    state it did not compute itself: every tick must agree, in any scenario."""
    rng = np.random.default_rng(1000 + case)
    n = [5, 3, 8, 12, DENSE_MAX + 4, 6][case]
    raw = random_scenario(rng, n, 40)
    if case % 2:  # a limited radio with a latency, and cones: their memory synced too
        raw["communication"].update(enabled=True, latency=3, fallback="last", range=3.0,
                                    loss={"model": "burst", "p_good_to_bad": 0.2,
                                          "p_bad_to_good": 0.4})
        raw["sensing"]["robot"]["field_of_view"] = 180.0
    sc = robosquad.load_scenario(raw)
    seed = int(rng.integers(1000))
    eng = Engine(sc, seeds=[seed])
    for _ in range(int(rng.integers(1, 10))):  # start the engine somewhere into the run
        eng.step()
    sim = ReferenceSimulation(sc, seed)
    moved = 0.0
    for t in range(30):
        sync_reference(sim, eng)
        start = sim.pose()
        info = eng.step()
        ri = sim.step()
        compare_tick(f"case {case}, tick {t}", eng, info, 0, sim, ri)
        moved += float(np.abs(sim.pose()[:, :2] - start[:, :2]).max())
    assert moved > 0.01
