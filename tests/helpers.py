"""Small scenario builders shared by the engine tests (plain mappings, as a YAML file holds),
and the engine-against-reference stepping they share."""

from __future__ import annotations


def column(speed=0.2, prediction=True, steps=600, communication=True, noise=0.0, n=3, **extra):
    """Leader 0 drives straight along +x; robot k follows robot k-1 at 1 m behind."""
    robots = [
        {
            "id": 0,
            "pose": [0.0, 0.0, 0.0],
            "path": {"mode": "speed-time", "segments": [{"speed": speed, "duration": 1e5}]},
        }
    ]
    for k in range(1, n):
        robots.append(
            {
                "id": k,
                "pose": [-float(k), 0.0, 0.0],
                "follow": [{"robot": k - 1, "distance": 1.0, "angle": 180.0}],
            }
        )
    sc = {
        "schema_version": 1,
        "simulation": {"dt": 0.1, "steps": steps, "seed": 1},
        "controller": {"prediction": prediction},
        "communication": {"enabled": communication},
        "sensing": {"robot": {"distance_variance": noise, "angle_variance": noise}},
        "robots": robots,
    }
    for k, v in extra.items():
        sc[k] = v
    return sc


def grid6(path=None, steps=400, noise=0.0, communication=True):
    """2 x 3 grid, robot 0 leads; 1 and 2 follow 0; 3, 4, 5 follow the robot ahead and 0/1/2."""
    path = path or {"mode": "speed-time", "segments": [{"speed": 0.2, "duration": 1e5}]}
    slots = {0: (0, 0), 1: (0, 1), 2: (0, -1), 3: (-1, 0), 4: (-1, 1), 5: (-1, -1)}
    import math

    def rel(a, b):
        dx, dy = slots[a][0] - slots[b][0], slots[a][1] - slots[b][1]
        return {
            "robot": b,
            "distance": math.hypot(dx, dy),
            "angle": math.degrees(math.atan2(dy, dx)),
        }

    follow = {1: [0], 2: [0], 3: [0, 1], 4: [1, 3], 5: [2, 3]}
    robots = []
    for i, (x, y) in slots.items():
        r = {"id": i, "pose": [float(x), float(y), 0.0]}
        if i == 0:
            r["path"] = path
        else:
            r["follow"] = [rel(i, b) for b in follow[i]]
        robots.append(r)
    return {
        "schema_version": 1,
        "simulation": {"dt": 0.1, "steps": steps, "seed": 0},
        "communication": {"enabled": communication},
        "sensing": {"robot": {"distance_variance": noise, "angle_variance": noise}},
        "robots": robots,
    }


def assert_matches_reference(sc, steps: int, *, seed: int | None = None,
                             each_tick: bool = True) -> None:
    """The engine and the scalar reference (:mod:`robosquad.reference`) stepped side by
    side for ``steps`` ticks on replica ``seed`` (the scenario's own by default): the
    poses agree to 1e-9 after every tick, or after the last one only."""
    import numpy as np

    from robosquad.engine import Engine
    from robosquad.reference import ReferenceSimulation

    eng = Engine(sc, seeds=[sc.simulation.seed if seed is None else seed])
    ref = ReferenceSimulation(sc)
    for t in range(steps):
        eng.step()
        ref.step()
        if each_tick or t == steps - 1:
            np.testing.assert_allclose(eng.state.pose[0], ref.pose(), rtol=0, atol=1e-9)


def kill_mid_run(cmd, db, count, at_least: int, what: str, timeout: float = 120.0) -> int:
    """Start ``cmd`` (a robosquad command line) in a new process group, wait until
    ``count(db)`` reaches ``at_least``, then SIGKILL it while holding the SQLite file's
    write lock, so that it cannot commit more first, whatever the machine's speed.
    Returns what was stored by then."""
    import os
    import signal
    import sqlite3
    import subprocess
    import time

    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.monotonic() + timeout
    try:
        while count(db) < at_least:
            assert proc.poll() is None, f"the {what} finished before it could be killed"
            assert time.monotonic() < deadline, "no progress"
            time.sleep(0.02)
        lock = sqlite3.connect(db, timeout=30, isolation_level=None)
        lock.execute("BEGIN EXCLUSIVE")
        assert proc.poll() is None, f"the {what} finished before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        lock.execute("ROLLBACK")
        lock.close()
    finally:
        if proc.poll() is None:  # pragma: no cover
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL
    return count(db)


def restored_engine(sc, seeds, cp, tmp_path):
    """A new ``Engine`` of ``sc`` restored from checkpoint ``cp`` by way of a file
    (saved, then loaded: what resuming a run in another process does)."""
    from robosquad.engine import Engine

    path = tmp_path / "cp.ckpt"
    cp.save(path)
    other = Engine(sc, seeds=seeds)
    other.restore(type(cp).load(path))
    return other

