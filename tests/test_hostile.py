"""Hostile input (issue 14): no file, option or API call may exhaust memory or CPU,
mix or lose results, or end in a traceback.

Every command runs in a subprocess under an address-space limit (``RLIMIT_AS``)
and a wall-clock timeout, so that a regression fails the test instead of taking
the machine down. The corpus ``tests/data/hostile/`` holds the attacks as files:
``# command:`` (``validate`` unless it says ``sweep``) and ``# expect:`` lines
name the command and the substrings its message must contain.
"""

from __future__ import annotations

import fcntl
import json
import os
import random
import resource
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
CORPUS = Path(__file__).parent / "data" / "hostile"
FILES = sorted(CORPUS.glob("*.yaml"))
EXAMPLES = ROOT / "examples"
#: address space a command may use (numba and matplotlib need about 1 GiB of it)
MEMORY_LIMIT = 2 * 1024**3
TIMEOUT = 120


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def cli(*args: str, timeout: float = TIMEOUT, **kw) -> subprocess.CompletedProcess[str]:
    """``python -m robosquad.cli ARGS`` bounded in memory and time."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("ROBOSQUAD_DEBUG", None)
    return subprocess.run(
        [sys.executable, "-m", "robosquad.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=_limit_memory,
        env=env,
        cwd=kw.pop("cwd", ROOT),
        **kw,
    )


def clean_failure(proc: subprocess.CompletedProcess[str]) -> str:
    """The process failed as a user error: exit 2, a message, no traceback."""
    text = proc.stdout + proc.stderr
    assert proc.returncode == 2, f"exit {proc.returncode}:\n{text}"
    assert "Traceback" not in text and "internal error" not in text, text
    return proc.stderr


def header(path: Path, key: str) -> list[str]:
    return [
        line.split(f"{key}:", 1)[1].strip()
        for line in path.read_text(encoding="utf-8").splitlines()
        if line.startswith(f"# {key}:")
    ]


# --------------------------------------------------------------------------- the corpus
def test_corpus_is_annotated():
    assert len(FILES) >= 25
    for f in FILES:
        assert header(f, "expect"), f"{f.name} has no '# expect:' line"


@pytest.mark.slow
@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_corpus_file_is_refused_clearly_and_quickly(path, tmp_path):
    command = (header(path, "command") or ["validate"])[0]
    args = [command, str(path)] + (
        ["--out", str(tmp_path / "o"), "--dry-run"] if command == "sweep" else []
    )
    t0 = time.monotonic()
    err = clean_failure(cli(*args, timeout=60))
    assert time.monotonic() - t0 < 60
    assert str(path) in err
    for want in header(path, "expect"):
        assert want in err, f"{want!r} not in:\n{err}"
    # names from the file reach the terminal as text, never as escape sequences
    assert "\x1b" not in err


def test_alias_bomb_is_refused_before_it_is_walked():
    # 9 levels of 9 aliases: 9**9 leaves; refused while composing, in well under a second
    from robosquad.scenario import ScenarioError, load_scenario

    t0 = time.monotonic()
    with pytest.raises(ScenarioError, match="expands to more than"):
        load_scenario(CORPUS / "alias_bomb.yaml")
    assert time.monotonic() - t0 < 5


def test_aliases_within_the_budget_and_merge_keys_still_work():
    from robosquad.scenario.loader import parse_yaml

    data = parse_yaml("a: &x {b: 1, c: 2}\nd:\n  <<: *x\n  c: 3\ne: [*x, *x]\n")
    assert data["d"] == {"b": 1, "c": 3}  # the mapping's own key wins over the merged one
    assert data["e"] == [{"b": 1, "c": 2}] * 2


def test_exponent_floats_are_numbers():
    from robosquad.scenario.loader import parse_yaml

    assert parse_yaml("[1e3, -2.5E-2, 1e+2, 7, 1_000, 1.5]") == [
        1000.0,
        -0.025,
        100.0,
        7,
        1000,
        1.5,
    ]
    assert parse_yaml("[x1e3, 1e, '1e3']") == ["x1e3", "1e", "1e3"]


def test_merge_key_in_a_scenario_file(tmp_path):
    p = tmp_path / "merge.yaml"
    p.write_text(
        "schema_version: 1\n"
        "simulation: &sim {dt: 0.05, steps: 7, seed: 3}\n"
        "robots:\n"
        "  - &r0 {id: 0, pose: [0, 0, 0]}\n"
        "  - {<<: *r0, id: 1, follow: [{robot: 0, distance: 1, angle: 180}]}\n"
    )
    from robosquad.scenario import load_scenario

    sc = load_scenario(p)
    assert sc.simulation.steps == 7 and [r.id for r in sc.robots] == [0, 1]
    assert sc.robots[1].pose == (0.0, 0.0, 0.0)


# --------------------------------------------------------------------------- reading files
@pytest.mark.slow
@pytest.mark.parametrize("target", ["/dev/zero", "/dev/urandom"])
def test_devices_are_refused(target):
    err = clean_failure(cli("validate", target, timeout=30))
    assert "expected a regular file" in err


@pytest.mark.slow
def test_a_fifo_does_not_block(tmp_path):
    fifo = tmp_path / "scenario.yaml"
    os.mkfifo(fifo)
    err = clean_failure(cli("validate", str(fifo), timeout=30))
    assert "expected a regular file" in err


def test_oversized_file_is_refused_without_reading_it(tmp_path):
    from robosquad.fileio import MAX_INPUT_BYTES
    from robosquad.scenario import ScenarioError, load_scenario

    big = tmp_path / "big.yaml"
    with open(big, "wb") as fh:  # sparse: the size is there, the bytes are not
        fh.truncate(MAX_INPUT_BYTES + 1)
    with pytest.raises(ScenarioError, match=f"at most {MAX_INPUT_BYTES} bytes"):
        load_scenario(big)


def test_read_bounded_reads_exactly_the_limit(tmp_path):
    from robosquad.fileio import InputFileError, read_bounded

    p = tmp_path / "f"
    p.write_bytes(b"x" * 100)
    assert read_bounded(p, limit=100) == b"x" * 100
    with pytest.raises(InputFileError, match="99"):
        read_bounded(p, limit=99)


# --------------------------------------------------------------------------- scenario ranges
def _scenario(**sections) -> dict:
    data = {
        "schema_version": 1,
        "simulation": {"steps": 5},
        "robots": [
            {"id": 0, "pose": [0, 0, 0]},
            {"id": 1, "pose": [-1, 0, 0], "follow": [{"robot": 0, "distance": 1, "angle": 180}]},
        ],
    }
    data.update(sections)
    return data


@pytest.mark.parametrize(
    "sections, where",
    [
        ({"simulation": {"dt": 1e-300}}, "simulation.dt"),
        ({"simulation": {"steps": True}}, "simulation.steps"),
        ({"simulation": {"seed": 2**64}}, "simulation.seed"),
        ({"schema_version": True}, "schema_version"),
        ({"controller": {"max_force": 1e-300}}, "controller.max_force"),
        ({"controller": {"controlled_radius": 1e-300}}, "controller.controlled_radius"),
        ({"robot": {"diameter": 1e-9}}, "robot.diameter"),
        ({"world": {"bounds": [-1e300, 0, 1, 1]}}, "world.bounds[0]"),
        ({"behaviors": {"goal": 1}}, "behaviors.goal"),
    ],
)
def test_ranges_the_run_needs_are_validated(sections, where):
    from robosquad.scenario import ScenarioError, load_scenario

    with pytest.raises(ScenarioError) as info:
        load_scenario(_scenario(**sections))
    assert where in str(info.value)


def test_valid_extremes_still_validate():
    from robosquad.scenario import load_scenario

    sc = load_scenario(
        _scenario(
            simulation={"dt": 1e-6, "steps": 1, "seed": 2**63 - 1}, controller={"max_force": 1e-6}
        )
    )
    assert sc.simulation.seed == 2**63 - 1


def test_path_points_are_bounded():
    from robosquad.scenario.paths import MAX_PATH_POINTS, path_points

    path = {"mode": "speed-time", "segments": [{"speed": 1e3, "turn_rate": 1, "duration": 1e8}]}
    t0 = time.monotonic()
    pts = path_points(path, (0.0, 0.0, 0.0))
    assert len(pts) <= MAX_PATH_POINTS and time.monotonic() - t0 < 5
    # a short path keeps its 0.1 m sampling: a circle of 2 pi m has 63 chords
    circle = {
        "mode": "speed-time",
        "segments": [{"speed": 1.0, "turn_rate": 57.29577951308232, "duration": 6.283185307179586}],
    }
    assert len(path_points(circle, (0.0, 0.0, 0.0))) == 64


@pytest.mark.slow
def test_nearest_template_scales_and_matches_the_direct_search():
    """The k-d tree search gives exactly the graph of the direct O(n^2) search (its
    oracle here), and 100k robots take seconds."""
    import numpy as np

    from robosquad.scenario import templates as T

    rng = np.random.default_rng(7)
    cases = [
        T.shape_slots("grid", 4200, cols=60),
        T.shape_slots("closed-line", 4500),
        np.round(rng.uniform(-40, 40, (5000, 2)), 1),  # many exact distance ties
    ]
    for slots in cases:
        for ratio in (None, 1.25):
            fast = T._graph_two(slots, {0}, ratio=ratio)
            direct = []
            depth: list[int] = []
            for k in range(len(slots)):
                if k == 0:
                    direct.append([])
                    depth.append(0)
                    continue
                near = T._nearest_lower(slots, k, depth)
                pick = [near[0][1]]
                if ratio is not None and len(near) > 1 and near[1][0] <= ratio * near[0][0] + 1e-9:
                    pick.append(near[1][1])
                direct.append(pick)
                depth.append(1 + max(depth[j] for j in pick))
            assert fast == direct
    t0 = time.monotonic()
    T.follow_graph("nearest", T.shape_slots("grid", 100_000, cols=300))
    assert time.monotonic() - t0 < 60


def test_complete_template_is_capped():
    from robosquad.scenario.templates import TemplateError, follow_graph, shape_slots

    with pytest.raises(TemplateError, match="'complete' on 2000 robots"):
        follow_graph("complete", shape_slots("column", 2000))
    assert len(follow_graph("complete", shape_slots("column", 1000))[-1]) == 999


# --------------------------------------------------------------------------- run outputs
SMALL = EXAMPLES / "groupA_line3_L.yaml"


@pytest.mark.slow
def test_run_refuses_a_run_that_does_not_fit_and_touches_nothing(tmp_path):
    out = tmp_path / "out"
    err = clean_failure(cli("run", str(SMALL), "--out", str(out), "--max-memory", "10M"))
    assert "needs about" in err and "--max-memory" in err and "10.0 MiB" in err
    assert not out.exists()
    err = clean_failure(cli("run", str(SMALL), "--out", str(out), "--max-memory", "lots"))
    assert "--max-memory 'lots'" in err


def test_memory_estimate_grows_with_the_run():
    from robosquad.cli.outdir import parse_memory, run_memory_estimate

    small, big = run_memory_estimate(3, 100), run_memory_estimate(1_000_000, 600)
    assert small < 1024**3 < 100 * 1024**3 < big
    assert parse_memory("1.5G") == int(1.5 * 1024**3) and parse_memory("512MiB") == 512 * 1024**2


@pytest.mark.slow
def test_run_replaces_every_file_of_an_older_run(tmp_path):
    out = tmp_path / "out"
    assert cli("run", str(SMALL), "--out", str(out), "-q", "--steps", "5").returncode == 0
    assert (out / "snapshot.png").exists() and (out / "trajectory.csv").exists()
    (out / ".snapshot.abc123.png").write_bytes(b"left by a killed run")
    (out / ".run-stale").mkdir()
    proc = cli(
        "run",
        str(SMALL),
        "--out",
        str(out),
        "-q",
        "--steps",
        "6",
        "--no-snapshot",
        "--format",
        "parquet",
    )
    assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in out.iterdir() if p.name != ".robosquad.lock")
    assert names == ["metrics.json", "scenario.resolved.yaml", "trajectory.parquet"]
    assert json.loads((out / "metrics.json").read_text())["steps"] == 6


@pytest.mark.slow
def test_a_second_writer_is_locked_out(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    fd = os.open(out / ".robosquad.lock", os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        err = clean_failure(cli("run", str(SMALL), "--out", str(out), "--steps", "5"))
        assert "another robosquad run is writing there" in err
    finally:
        os.close(fd)
    assert cli("run", str(SMALL), "--out", str(out), "-q", "--steps", "5").returncode == 0


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_a_killed_run_leaves_no_partial_set(tmp_path, sig):
    out = tmp_path / "out"
    scenario = tmp_path / "long.yaml"
    data = yaml.safe_load(SMALL.read_text())
    data["simulation"]["steps"] = 200_000
    scenario.write_text(yaml.safe_dump(data))
    proc = subprocess.Popen(
        [sys.executable, "-m", "robosquad.cli", "run", str(scenario), "--out", str(out), "-q"],
        preexec_fn=_limit_memory,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    while (
        not any(p.name.startswith(".run-") for p in out.glob(".*")) and time.monotonic() < deadline
    ):
        time.sleep(0.2)
    time.sleep(1.0)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    assert "Traceback" not in stderr
    left = sorted(p.name for p in out.iterdir())
    assert "metrics.json" not in left
    if sig == signal.SIGTERM:  # cleaned up on the way out
        assert left == [".robosquad.lock"]
    # the next run clears whatever a SIGKILL left, and completes the set
    assert cli("run", str(SMALL), "--out", str(out), "-q", "--steps", "5").returncode == 0
    assert not [p for p in out.iterdir() if p.name.startswith(".run-")]


@pytest.mark.slow
def test_output_names_are_printed_literally(tmp_path):
    out = tmp_path / "x[/]y"
    proc = cli("run", str(SMALL), "--out", str(out), "--steps", "5", "--no-snapshot")
    assert proc.returncode == 0, proc.stderr
    assert f"{out}/metrics.json" in proc.stdout


@pytest.mark.slow
def test_an_output_file_that_is_a_folder_is_a_clear_error(tmp_path):
    out = tmp_path / "out"
    (out / "trajectory.csv").mkdir(parents=True)
    err = clean_failure(cli("run", str(SMALL), "--out", str(out), "--steps", "5"))
    assert "trajectory.csv: is a folder" in err


def test_an_unwritable_out_is_a_clear_error(tmp_path, monkeypatch, capsys):
    # a read-only folder cannot be made as root, so the refusal is simulated where
    # the first write happens
    from robosquad.cli import main, outdir

    real_open = os.open

    def refuse(path, *a, **kw):
        if str(path).endswith(outdir.LOCK_NAME):
            raise PermissionError(13, "Permission denied")
        return real_open(path, *a, **kw)

    monkeypatch.setattr(outdir.os, "open", refuse)
    rc = main(["run", str(SMALL), "--out", str(tmp_path / "ro"), "--steps", "3"])
    err = capsys.readouterr().err
    assert rc == 2 and "cannot write there (Permission denied)" in err


def test_printed_text_has_no_control_characters():
    from robosquad.cli.common import printable

    assert printable("a\x1b[31mb\x07\rc\n") == "a\\x1b[31mb\\x07\\x0dc\n"


# --------------------------------------------------------------------------- sweeps
def _sweep_spec(
    tmp_path: Path, steps: int, base_seed: int = 0, replicates: int = 2, grid: dict | None = None
) -> Path:
    spec = tmp_path / "spec.yaml"
    spec.write_text(
        yaml.safe_dump(
            {
                "name": "tiny",
                "base": "base.yaml",
                "grid": grid or {"sensing.robot.distance_variance": [0.0, 0.01]},
                "replicates": replicates,
                "base_seed": base_seed,
                "steps": steps,
            }
        )
    )
    return spec


@pytest.mark.slow
def test_resume_with_other_settings_is_refused(tmp_path):
    base = yaml.safe_load(SMALL.read_text())
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    out = tmp_path / "out"
    spec = _sweep_spec(tmp_path, steps=5)
    proc = cli("sweep", str(spec), "--out", str(out), "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    # more replicates with the same settings: a legitimate resume
    _sweep_spec(tmp_path, steps=5, replicates=3)
    proc = cli("sweep", str(spec), "--out", str(out), "--workers", "1", "--resume")
    assert proc.returncode == 0, proc.stderr
    _sweep_spec(tmp_path, steps=6, base_seed=1)
    err = clean_failure(cli("sweep", str(spec), "--out", str(out), "--workers", "1", "--resume"))
    assert "cannot resume" in err and "steps: 5 in the store, 6 now" in err
    assert "base_seed: 0 in the store, 1 now" in err
    _sweep_spec(tmp_path, steps=5)
    base["simulation"]["dt"] = 0.05
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    err = clean_failure(cli("sweep", str(spec), "--out", str(out), "--workers", "1", "--resume"))
    assert "base scenario 'base': its contents changed" in err


@pytest.mark.slow
def test_max_runs_raises_the_cap(tmp_path):
    (tmp_path / "base.yaml").write_text(SMALL.read_text())
    spec = _sweep_spec(tmp_path, steps=5, replicates=3)  # 6 runs
    err = clean_failure(
        cli("sweep", str(spec), "--out", str(tmp_path / "o"), "--dry-run", "--max-runs", "5")
    )
    assert "asks for 6 runs" in err and "limit of 5" in err
    proc = cli("sweep", str(spec), "--out", str(tmp_path / "o"), "--dry-run", "--max-runs", "6")
    assert proc.returncode == 0 and json.loads(proc.stdout)["runs"] == 6


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["garbage", "truncated", "foreign"])
def test_results_of_a_broken_database_is_a_clear_error(tmp_path, kind):
    db = tmp_path / "results.sqlite"
    if kind == "garbage":
        db.write_bytes(os.urandom(4096))
    else:
        conn = sqlite3.connect(db)
        table = "runs (run_id TEXT PRIMARY KEY, x REAL)" if kind == "truncated" else "other (a)"
        conn.execute(f"CREATE TABLE {table}")
        conn.executemany(
            f"INSERT INTO {table.split()[0]} VALUES (?{', ?' if kind == 'truncated' else ''})",
            [((str(i), 1.0) if kind == "truncated" else (i,)) for i in range(2000)],
        )
        conn.commit()
        conn.close()
        if kind == "truncated":
            data = db.read_bytes()
            db.write_bytes(data[: len(data) // 3])
    err = clean_failure(cli("results", str(tmp_path), timeout=60))
    assert str(db) in err


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_sweep_workers_exit_with_their_parent(tmp_path, sig):
    (tmp_path / "base.yaml").write_text(SMALL.read_text())
    # structural points run as separate batches, so both workers get one
    spec = _sweep_spec(
        tmp_path, steps=200_000, grid={"controller.max_force": [20.0, 22.0, 24.0, 26.0]}
    )
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "robosquad.cli",
            "sweep",
            str(spec),
            "--out",
            str(tmp_path / "o"),
            "--workers",
            "2",
        ],
        preexec_fn=_limit_memory,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 90
        kids: list[int] = []
        while time.monotonic() < deadline and len(kids) < 3:  # 2 workers + resource tracker
            time.sleep(0.5)
            kids = _children(proc.pid)
        assert len(kids) >= 2, "the pool never started"
        time.sleep(3.0)  # let the workers finish importing and start a batch
        proc.send_signal(sig)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and any(_alive(k) for k in kids):
            time.sleep(0.2)
        assert not [k for k in kids if _alive(k)], "orphaned workers"
    finally:
        with_kill = [k for k in _children(proc.pid) if _alive(k)]
        for k in with_kill:
            os.kill(k, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()


# --------------------------------------------------------------------------- fuzzing
#: values a mutation puts in place of a number, a string or a section
_ODD = [
    True,
    False,
    None,
    -1,
    0,
    0.5,
    1e-300,
    1e300,
    -1e300,
    2**63,
    10**40,
    "x",
    "1e3",
    "",
    [],
    {},
    [1, 2],
    {"a": 1},
    "\x1b[31m",
    "[bold]x[/]",
]


def _mutate(node, rng: random.Random, depth: int = 0):
    """One structural mutation somewhere in ``node``: a value of another type, a list
    grown large, a section nested deeper, or an unknown key."""
    if isinstance(node, dict) and node and rng.random() < 0.8:
        key = rng.choice(list(node))
        choice = rng.random()
        if choice < 0.55:
            node[key] = _mutate(node[key], rng, depth + 1)
        elif choice < 0.7:
            node[key] = rng.choice(_ODD)
        elif choice < 0.8:
            node[key] = {"nested": node[key]}
        elif choice < 0.9:
            node[f"{key}_typo"] = node[key]
        else:
            del node[key]
        return node
    if isinstance(node, list) and node and rng.random() < 0.8:
        k = rng.randrange(len(node))
        choice = rng.random()
        if choice < 0.5:
            node[k] = _mutate(node[k], rng, depth + 1)
        elif choice < 0.7:
            node.extend([node[k]] * rng.choice([1, 10, 300]))
        else:
            node[k] = rng.choice(_ODD)
        return node
    return rng.choice(_ODD)


def _alias_text(data) -> str:
    """The document with its first mapping section repeated through an alias."""
    text = yaml.safe_dump(data, sort_keys=False)
    for value in data.values() if isinstance(data, dict) else ():
        if isinstance(value, dict):
            return text + f"x_alias: &a {json.dumps(value)}\nx_again: [*a, *a, *a]\n"
    return text


@pytest.mark.slow
def test_seeded_structural_fuzz(tmp_path):
    """Mutated examples and sweep specs: every one exits 0 or 2, never with a
    traceback, within the time and memory limits. Seeded, so a failure repeats."""
    rng = random.Random(14)
    sources = sorted(EXAMPLES.glob("*.yaml"))[:8] + sorted((EXAMPLES / "sweeps").glob("*.yaml"))
    cases = []
    for k in range(24):
        src = sources[k % len(sources)]
        data = yaml.safe_load(src.read_text())
        for _ in range(rng.choice([1, 2, 4])):
            data = _mutate(data, rng)
        text = _alias_text(data) if rng.random() < 0.3 else yaml.safe_dump(data, sort_keys=False)
        if rng.random() < 0.1:
            text = "description: " + "[" * (n := rng.choice([10, 70, 400])) + "]" * n + "\n" + text
        path = (src.parent if src.parent.name == "sweeps" else tmp_path) / f"fuzz_{k}.yaml"
        if src.parent.name == "sweeps":  # keep the spec's relative base path working
            path = tmp_path / "sweeps" / f"fuzz_{k}.yaml"
            path.parent.mkdir(exist_ok=True)
            text = text.replace("../", str(EXAMPLES) + "/")
        path.write_text(text)
        cases.append((src, path))
    for src, path in cases:
        if src.parent.name == "sweeps":
            args = ["sweep", str(path), "--out", str(tmp_path / f"o_{path.stem}"), "--dry-run"]
        else:
            args = ["validate", str(path)]
        t0 = time.monotonic()
        proc = cli(*args, timeout=90)
        text = proc.stdout + proc.stderr
        assert proc.returncode in (0, 2), (
            f"{path.name} from {src.name}: exit {proc.returncode}\n{text}"
        )
        assert "Traceback" not in text and "internal error" not in text, f"{path.name}:\n{text}"
        assert time.monotonic() - t0 < 90


# --------------------------------------------------------------------------- the Python API
API_SCENARIO = EXAMPLES / "groupA_line3_L.yaml"


@pytest.mark.parametrize(
    "call, error, words",
    [
        (lambda api: api.simulate(API_SCENARIO, steps=-5), ValueError, "steps"),
        (lambda api: api.simulate(API_SCENARIO, steps=2.7), TypeError, "steps"),
        (lambda api: api.simulate(API_SCENARIO, steps=True), TypeError, "steps"),
        (lambda api: api.simulate(API_SCENARIO, steps=10**9), ValueError, "steps"),
        (lambda api: api.simulate(API_SCENARIO, seed=1.9), TypeError, "seed"),
        (lambda api: api.simulate(API_SCENARIO, seed=-1), ValueError, "seed"),
        (lambda api: api.simulate(API_SCENARIO, threads=0), ValueError, "threads"),
        (lambda api: api.simulate_batch(API_SCENARIO, seeds="12"), TypeError, "seeds"),
        (lambda api: api.simulate_batch(API_SCENARIO, seeds=[1, "2"]), TypeError, "seeds[1]"),
        (lambda api: api.simulate_batch(API_SCENARIO, seeds=[]), ValueError, "seeds"),
        (lambda api: api.Simulation(API_SCENARIO, seed=2**64), ValueError, "seed"),
    ],
)
def test_api_arguments_are_checked_by_name(call, error, words):
    import robosquad.api as api

    with pytest.raises(error, match=words.replace("[", r"\[").replace("]", r"\]")):
        call(api)


def test_a_refused_argument_leaves_the_simulation_usable():
    import numpy as np

    from robosquad.api import Simulation

    sim = Simulation(API_SCENARIO, seed=3)
    start = sim.pose.copy()
    with pytest.raises(ValueError, match="seed"):
        sim.reset(seed=-1)
    assert sim.seed == 3
    np.testing.assert_array_equal(sim.reset(), start)  # reset() works as before
    with pytest.raises(TypeError, match="on: expected True or False"):
        sim.set_switch("avoid", "no")
    assert sim.switch("avoid").all()  # unchanged: the string did not turn it on or off
    with pytest.raises(ValueError, match="n: expected an integer >= 1"):
        sim.step(0)
    with pytest.raises(TypeError, match="n: expected an integer"):
        sim.step(1.5)
    with pytest.raises(KeyError, match="unknown robot id 99"):
        sim.set_switch("avoid", False, robots=[0, 99])
    assert sim.switch("avoid").all()  # robot 0 was not switched before the bad id
    sim.set_switch("avoid", False, robots=[0])
    assert not sim.switch("avoid")[0]
    sim.step(2)
    assert sim.steps_done == 2


# --------------------------------------------------------------------------- the viewer
def test_a_page_that_never_reads_stalls_neither_the_clock_nor_the_other_pages(tmp_path):
    import asyncio

    from robosquad.viewer.app import MAX_QUEUED_MESSAGES, Page
    from tests.test_viewer_ws import ACK, Horizon, Sink, clocked_server

    viewer, clock = clocked_server(tmp_path, speed=32, max_fps=64)
    viewer.session.start()

    class Stalled:
        """A socket whose peer never reads: every send waits forever."""

        def __init__(self) -> None:
            self.sends = 0

        async def send_json(self, data) -> None:
            self.sends += 1
            await asyncio.Event().wait()

        async def send_bytes(self, data) -> None:
            self.sends += 1
            await asyncio.Event().wait()

    live_sink, stuck = Sink(), Stalled()

    async def main():
        live, stalled = Page(live_sink), Page(stuck)
        live.start_writer()
        stalled.start_writer()
        viewer.pages |= {live, stalled}

        async def sleep(delay):
            for _ in range(live.in_flight):
                await viewer.handle(live, ACK)
            if clock.t + delay > 2.0:
                raise Horizon
            clock.t += delay
            for _ in range(3):  # let the writers run
                await asyncio.sleep(0)

        await viewer.handle(live, ACK)
        with pytest.raises(Horizon):
            await asyncio.wait_for(viewer.run_clock(sleep=sleep), timeout=30)
        assert stuck.sends == 1  # its writer still waits on the first send
        # the clock offered it frames (few: it acknowledges none); they were dropped
        assert stalled.dropped_frames >= 1 and len(stalled._outbox) <= MAX_QUEUED_MESSAGES
        # replies pile up no further than the bound: then the page is let go
        for _ in range(MAX_QUEUED_MESSAGES + 1):
            await stalled.send_json({"type": "state"})
        assert stalled.gone and not stalled._outbox
        await live.stop_writer()
        await stalled.stop_writer()

    asyncio.run(main())
    assert viewer.session.sim.steps_done == 64  # the clock kept its pace
    steps = [f["step"] for f in live_sink.frames]
    assert steps[-1] == 64 and len(steps) >= 60


def test_a_closed_socket_is_dropped_quietly():
    import asyncio

    from robosquad.viewer.app import Page

    class Closed:
        async def send_json(self, data):
            raise RuntimeError('Cannot call "send" once a close message has been sent.')

        send_bytes = send_json

    async def main():
        page = Page(Closed())
        page.start_writer()
        await page.send_json({"type": "error", "error": "x"})  # queues, never raises
        for _ in range(5):
            await asyncio.sleep(0)
        assert page.gone
        await page.send_bytes(b"frame")  # still quiet
        await page.stop_writer()

    asyncio.run(main())


@pytest.mark.parametrize(
    "host, loop",
    [
        ("127.0.0.1", True),
        ("127.0.0.2", True),
        ("127.255.1.9", True),
        ("::1", True),
        ("[::1]", True),
        ("localhost", True),
        ("LOCALHOST", True),
        ("0.0.0.0", False),
        ("192.168.1.4", False),
        ("::", False),
        ("example.org", False),
    ],
)
def test_loopback_is_recognised_by_address(host, loop):
    from robosquad.viewer.app import is_loopback

    assert is_loopback(host) is loop


def test_host_check_holds_on_any_loopback_address_and_static_files_carry_the_headers():
    import asyncio

    import httpx

    from robosquad.viewer import ViewerServer

    viewer = ViewerServer(str(API_SCENARIO), examples={}, host="127.0.0.2")

    async def main():
        # no lifespan: these requests need no clock
        transport = httpx.ASGITransport(app=viewer.app)
        async with httpx.AsyncClient(transport=transport, base_url="http://127.0.0.2:8765") as c:
            forged = await c.get("/status", headers={"host": "evil.example"})
            status = await c.get("/status")
            static = await c.get("/static/app.js")
        return forged, status, static

    forged, status, static = asyncio.run(main())
    assert forged.status_code == 400 and status.status_code == 200
    assert static.status_code == 200
    assert static.headers["x-content-type-options"] == "nosniff"
    assert "default-src 'none'" in static.headers["content-security-policy"]


def test_an_alias_bomb_in_set_is_refused(capsys):
    from robosquad.cli import main

    levels = ["a: &a [x, x, x, x, x, x, x, x, x]"]
    for prev, name in zip("abcdef", "bcdefg", strict=True):
        levels.append(f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 9) + "]")
    bomb = "{" + ", ".join(levels) + "}"
    t0 = time.monotonic()
    rc = main(["validate", str(API_SCENARIO), "--set", f"description={bomb}"])
    assert rc == 2 and time.monotonic() - t0 < 10
    assert "expands to more than" in capsys.readouterr().err


# ---------------------------------------------------------------- bounded work (issue 23)
def _write_yaml(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def test_path_points_depend_on_the_run_not_on_the_segments_duration():
    from robosquad.scenario.paths import path_points

    arc = {"mode": "speed-time", "segments": [{"speed": 0.3, "turn_rate": 5.0,
                                               "duration": 3e7}]}
    pts = path_points(arc, (0, 0, 0))
    # one turn round a circle of radius 0.3 / (5 deg/s) = 3.44 m, sampled every 0.1 m,
    # then the exact end point: about 2 pi 3.44 / 0.1 = 216 points, not 9e7
    r = 0.3 / np.radians(5.0)
    assert len(pts) < 300
    np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1] - r), r, atol=1e-9)
    h = np.radians(5.0) * 3e7  # the closed-form end pose after every turn
    np.testing.assert_allclose(pts[-1], [r * np.sin(h), r - r * np.cos(h)], atol=1e-6)
    # until: as far as the leader gets in a 2 s run
    short = path_points(arc, (0, 0, 0), until=2.0)
    np.testing.assert_allclose(np.hypot(*np.diff(short, axis=0).T).sum(), 0.6, rtol=1e-3)
    line = {"mode": "speed-time", "segments": [{"speed": 0.3, "duration": 3e7}]}
    assert len(path_points(line, (0, 0, 0), until=2.0)) == 2


@pytest.mark.slow
def test_a_long_arc_in_a_short_run_is_fast_and_small(tmp_path):
    f = _write_yaml(tmp_path / "arc.yaml", _scenario(
        simulation={"steps": 20},
        robots=[
            {"id": 0, "pose": [0, 0, 0], "path": {"mode": "speed-time", "segments": [
                {"speed": 0.3, "turn_rate": 0.1, "duration": 3e7}]}},
            {"id": 1, "pose": [-1, 0, 0], "follow": [{"robot": 0, "distance": 1, "angle": 180}]},
        ]))
    proc = cli("run", str(f), "--out", str(tmp_path / "out"), timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (tmp_path / "out" / "snapshot.png").stat().st_size < 1_000_000


def _many_events(n: int) -> dict:
    kinds = [
        {"switch": {"name": "avoid", "on": False}},
        {"communication": {"on": True}},
        {"noise": {"sensing.robot.angle_variance": 0.001}},
        {"fail": {"robots": [1], "mode": "stop"}},
        {"formation": {"follow": {1: [{"robot": 0, "distance": 1, "angle": 180}]}}},
        {"path": {"robot": 0, "path": {"mode": "speed-time",
                                       "segments": [{"speed": 0.1, "duration": 1}]}}},
    ]
    return _scenario(events=[{"at": 0.01 * k, **kinds[k % len(kinds)]} for k in range(n)])


@pytest.mark.slow
def test_a_file_of_many_events_validates_under_the_limits(tmp_path):
    """20k events of six kinds (1.5 MB) validate under the memory limit and the time
    limit; the figures of 100k events are a benchmark (docs/benchmarks.md)."""
    f = tmp_path / "events.yaml"
    f.write_text(json.dumps(_many_events(20_000)), encoding="utf-8")  # JSON is YAML
    proc = cli("validate", str(f), timeout=TIMEOUT)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "ok (scenario: 2 robots" in proc.stdout


def _no_bigger_than(limit: int):
    def pre() -> None:
        _limit_memory()
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit: EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return pre


@pytest.mark.slow
def test_an_output_that_does_not_fit_is_exit_2_with_its_path(tmp_path):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("ROBOSQUAD_DEBUG", None)
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "robosquad.cli", "run",
         str(EXAMPLES / "fig10_column_prediction.yaml"), "--out", str(out), "--steps", "200",
         "--no-snapshot"],
        capture_output=True, text=True, timeout=TIMEOUT, preexec_fn=_no_bigger_than(20_000),
        env=env, cwd=ROOT)
    text = clean_failure(proc)
    assert f"--out {out / 'trajectory.csv'}: cannot write (File too large)" in text
    assert not (out / "metrics.json").exists()
    assert [p.name for p in out.iterdir() if not p.name.startswith(".")] == []


@pytest.mark.parametrize("err, why", [(28, "No space left on device"),
                                      (30, "Read-only file system")])
def test_a_full_disk_or_read_only_folder_is_exit_2_with_the_path(tmp_path, monkeypatch,
                                                                capsys, err, why):
    import robosquad.fileio as fileio
    from robosquad.cli import main

    real = fileio.tempfile.mkstemp

    def refuse(*a, **kw):
        if kw.get("suffix") == ".yaml":
            raise OSError(err, why)
        return real(*a, **kw)

    monkeypatch.setattr(fileio.tempfile, "mkstemp", refuse)
    out = tmp_path / "o"
    rc = main(["run", str(SMALL), "--out", str(out), "--steps", "3"])
    text = capsys.readouterr().err
    assert rc == 2, text
    assert f"--out {out / 'scenario.resolved.yaml'}: cannot write ({why})" in text
    assert "internal error" not in text
