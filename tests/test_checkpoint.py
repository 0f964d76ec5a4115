"""Checkpoint and policy files are data: zips of ``.npy`` arrays (and a checkpoint's JSON
manifest), read by one reader (``robosquad.fileio.ArrayArchive``), nothing of which is
executed. Crafted files (a pickle whose loading would create a marker file, an archive
with an array of objects, a truncated or lying archive, a zip bomb) are refused with a
clear error before anything large is allocated or inflated, and the marker never
appears."""

from __future__ import annotations

import io
import json
import os
import pickle
import zipfile

import numpy as np
import pytest

import robosquad as rs
from robosquad.engine import Checkpoint, Engine
from robosquad.engine.checkpoint import CheckpointError

from .bounded import loads

CHECKPOINT = "robosquad.engine.checkpoint:Checkpoint.load"
POLICY = "robosquad.envs.policy:load_policy"


def refused(loader: str, *cases: tuple[os.PathLike | str, str], error: str) -> None:
    """Each (file, pattern): ``loader`` refuses the file with an ``error`` whose message
    matches the pattern, in a subprocess under the 2 GiB memory limit and a time limit
    (tests/bounded.py)."""
    import re

    results = loads(loader, *(f for f, _ in cases))
    for (f, pattern), got in zip(cases, results, strict=True):
        assert got["error"] == error, (f, got)
        assert re.search(pattern, got["message"], re.S), (pattern, got["message"])

SCENARIO = {
    "schema_version": 1,
    "simulation": {"dt": 0.1, "steps": 20, "seed": 4},
    "robots": [
        {"id": 0, "pose": [0, 0, 0],
         "path": {"mode": "speed-time", "segments": [{"speed": 0.2, "duration": 100}]}},
        {"id": 1, "pose": [-1, 0, 0], "follow": [{"robot": 0, "distance": 1, "angle": 180}]},
    ],
}


class _Marker:
    """Unpickling this creates ``path``: the proof that a loader ran code."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


@pytest.fixture(scope="module")
def engine():
    e = Engine(rs.load_scenario(SCENARIO), seeds=[4])
    e.run(7, record=False)
    return e


def test_round_trip_continues_bit_for_bit(engine, tmp_path):
    cp = engine.checkpoint()
    cp.save(tmp_path / "run.ckpt")
    with zipfile.ZipFile(tmp_path / "run.ckpt") as z:
        manifest = json.loads(z.read("manifest.json"))
        assert all(n.endswith(".npy") for n in z.namelist() if n != "manifest.json")
    assert manifest["format"] == "robosquad-checkpoint" and manifest["version"] == 1
    assert manifest["scenario_digest"] == cp.scenario_digest and manifest["seeds"] == [4]
    # restored from the file and from the object in memory: the same run onwards
    from_file = Engine(engine.scenario, seeds=[4])
    from_file.restore(Checkpoint.load(tmp_path / "run.ckpt"))
    in_memory = Engine(engine.scenario, seeds=[4])
    in_memory.restore(cp)
    from_file.run(5, record=False)
    in_memory.run(5, record=False)
    assert from_file.state.step == 12
    np.testing.assert_array_equal(from_file.state.pose, in_memory.state.pose)
    np.testing.assert_array_equal(from_file.state.keys, in_memory.state.keys)


@pytest.mark.slow  # a subprocess under the memory and time limits
def test_a_pickle_is_refused_and_runs_nothing(tmp_path):
    marker = tmp_path / "marker"
    bad = tmp_path / "evil.ckpt"
    bad.write_bytes(pickle.dumps(_Marker(str(marker))))
    # the payload is real: unpickling it does create the marker
    probe = tmp_path / "probe"
    pickle.loads(pickle.dumps(_Marker(str(probe)))).close()
    assert probe.exists()
    refused(CHECKPOINT, (bad, "evil.ckpt: not a robosquad checkpoint.*zip"),
            error="CheckpointError")
    assert not marker.exists()


def _archive(members: dict[str, bytes], compression=zipfile.ZIP_STORED) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=compression) as z:
        for k, v in members.items():
            z.writestr(k, v)
    return buf.getvalue()


def _members(cp: Checkpoint) -> dict[str, bytes]:
    with zipfile.ZipFile(io.BytesIO(cp.to_bytes())) as z:
        return {n: z.read(n) for n in z.namelist()}


def _object_npy(marker: str) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.array([_Marker(marker)], dtype=object), allow_pickle=True)
    return buf.getvalue()


@pytest.mark.slow  # a subprocess under the memory and time limits
def test_an_array_of_objects_is_refused_and_runs_nothing(engine, tmp_path):
    marker = tmp_path / "marker"
    m = _members(engine.checkpoint())
    m["state/x.npy"] = _object_npy(str(marker))
    f = tmp_path / "objects.ckpt"
    f.write_bytes(_archive(m))
    # np.savez of objects is refused the same way
    buf = io.BytesIO()
    np.savez(buf, manifest=np.array([_Marker(str(marker))], dtype=object))
    g = tmp_path / "savez.ckpt"
    g.write_bytes(buf.getvalue())
    refused(CHECKPOINT, (f, "state/x.*Python objects"), (g, "not a robosquad checkpoint"),
            error="CheckpointError")
    assert not marker.exists()


@pytest.mark.slow  # a subprocess under the memory and time limits
def test_a_truncated_file_is_refused(engine, tmp_path):
    data = engine.checkpoint().to_bytes()
    cases = []
    for k, cut in enumerate([10, 200, 0.5, -30]):
        n = int(len(data) * cut) if isinstance(cut, float) else cut
        f = tmp_path / f"cut{k}.ckpt"
        f.write_bytes(data[:n])
        cases.append((f, f"cut{k}.ckpt: not a robosquad checkpoint"))
    refused(CHECKPOINT, *cases, error="CheckpointError")


@pytest.mark.slow  # a subprocess under the memory and time limits
def test_a_header_that_claims_a_huge_array_is_refused_before_allocating(engine, tmp_path):
    m = _members(engine.checkpoint())
    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        hdr, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
    m["state/x.npy"] = b"\x93NUMPY\x01\x00" + hdr.getvalue()[8:] + b"\0" * 64
    f = tmp_path / "huge.ckpt"
    f.write_bytes(_archive(m))
    refused(CHECKPOINT, (f, "state/x.*header says"), error="CheckpointError")


@pytest.mark.slow  # a subprocess under the memory and time limits
def test_a_manifest_that_is_not_ours_is_refused(engine, tmp_path):
    edits = [
        (lambda m: m.update(version=2), "version 2"),
        (lambda m: m.update(format="other"), "format"),
        (lambda m: m.update(seeds=["1"]), "seeds"),
        (lambda m: m.update(events_done=99), "events_done"),
        (lambda m: m["arrays"].append("state/extra"), "missing"),
    ]
    cases = []
    for k, (edit, match) in enumerate(edits):
        m = _members(engine.checkpoint())
        man = json.loads(m["manifest.json"])
        edit(man)
        m["manifest.json"] = json.dumps(man).encode()
        f = tmp_path / f"m{k}.ckpt"
        f.write_bytes(_archive(m))
        cases.append((f, match))
    refused(CHECKPOINT, *cases, error="CheckpointError")


@pytest.mark.slow  # a subprocess under the memory and time limits
def test_compressed_members_are_refused(engine, tmp_path):
    f = tmp_path / "z.ckpt"
    f.write_bytes(_archive(_members(engine.checkpoint()), zipfile.ZIP_DEFLATED))
    g = tmp_path / "bomb.ckpt"  # a deflated member of 96 MiB of zeros
    g.write_bytes(_deflated_zeros("manifest.json", 96 << 20))
    refused(CHECKPOINT, (f, "compressed"), (g, "compressed"), error="CheckpointError")


def test_arrays_that_do_not_fit_the_scenario_are_refused_before_a_tick(engine, tmp_path):
    m = _members(engine.checkpoint())
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.zeros((1, 9)))
    m["state/x.npy"] = buf.getvalue()
    f = tmp_path / "shape.ckpt"
    f.write_bytes(_archive(m))
    cp = Checkpoint.load(f)  # well-formed data ...
    other = Engine(engine.scenario, seeds=[4])
    with pytest.raises(CheckpointError, match="state x is float64\\[1, 9\\]"):
        other.restore(cp)  # ... but not this scenario's
    assert other.state.step == 0


@pytest.mark.slow  # a subprocess under the memory and time limits
def test_a_directory_or_device_is_refused(tmp_path):
    cases = [(tmp_path, "directory")]
    if os.path.exists("/dev/zero"):
        cases.append(("/dev/zero", "regular file"))
    fifo = tmp_path / "fifo.ckpt"
    os.mkfifo(fifo)
    cases.append((fifo, "regular file"))
    refused(CHECKPOINT, *cases, error="CheckpointError")


# --------------------------------------------------------------------------- the archive reader
# robosquad.fileio.ArrayArchive reads checkpoints and policy files (np.savez archives)
def _declare(data: bytes, member: str, size: int, crc: int | None = None) -> bytes:
    """The archive ``data`` with ``member``'s declared unpacked size (and CRC) changed in
    its local header and in the central directory: an archive that lies."""
    import struct

    out = bytearray(data)
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        local = z.getinfo(member).header_offset
    assert out[local:local + 4] == b"PK\x03\x04"
    struct.pack_into("<I", out, local + 22, size)
    if crc is not None:
        struct.pack_into("<I", out, local + 14, crc)
    end = out.rfind(b"PK\x05\x06")
    (pos,) = struct.unpack_from("<I", out, end + 16)
    while out[pos:pos + 4] == b"PK\x01\x02":
        n, e, c = struct.unpack_from("<HHH", out, pos + 28)
        if out[pos + 46:pos + 46 + n].decode() == member:
            struct.pack_into("<I", out, pos + 24, size)
            if crc is not None:
                struct.pack_into("<I", out, pos + 16, crc)
        pos += 46 + n + e + c
    return bytes(out)


def _deflated_zeros(name: str, size: int) -> bytes:
    """A zip whose one member inflates to ``size`` zero bytes (a zip bomb, ~1000:1)."""
    buf = io.BytesIO()
    info = zipfile.ZipInfo(name)
    info.compress_type = zipfile.ZIP_DEFLATED
    with zipfile.ZipFile(buf, "w") as z:
        with z.open(info, "w") as fh:
            zeros = bytes(1 << 20)
            for _ in range(size >> 20):
                fh.write(zeros)
    return buf.getvalue()


def test_a_zip_bomb_is_refused_from_its_directory_before_inflating(monkeypatch):
    from robosquad.fileio import ArchiveError, ArrayArchive

    bomb = _deflated_zeros("w1.npy", 96 << 20)
    assert len(bomb) < (1 << 20)  # under 1 MB on disk, 96 MiB unpacked
    opened = []
    monkeypatch.setattr(zipfile.ZipFile, "open",
                        lambda *a, **k: opened.append(a) or pytest.fail("a member was read"))
    with pytest.raises(ArchiveError, match="more than 67108864 bytes.*'w1.npy' declares "
                                           "100663296"):
        ArrayArchive(bomb, max_unpacked=64 << 20)
    assert not opened


def test_a_member_that_holds_more_than_it_declares_is_not_inflated_past_it():
    import zlib

    from robosquad.fileio import ArchiveError, ArrayArchive

    bomb = _deflated_zeros("w1.npy", 8 << 20)
    for crc in (None, zlib.crc32(bytes(1000))):  # the CRC of the first 1000 bytes too
        liar = _declare(bomb, "w1.npy", 1000, crc)
        z = ArrayArchive(liar, max_unpacked=1 << 20)
        with pytest.raises(ArchiveError, match="w1.npy"):
            z.array("w1.npy")  # at most 1000 bytes inflated, then refused


@pytest.mark.slow  # a subprocess under the memory and time limits
def test_a_stored_member_larger_than_its_file_is_refused(engine, tmp_path):
    data = _declare(engine.checkpoint().to_bytes(), "manifest.json", 1 << 30)
    f = tmp_path / "liar.ckpt"
    f.write_bytes(data)
    refused(CHECKPOINT, (f, "liar.ckpt: not a robosquad checkpoint: member 'manifest.json' "
                            "is larger than the file"), error="CheckpointError")


# --------------------------------------------------------------------------- policy files
def _policy(tmp_path) -> tuple[dict, object]:
    from robosquad.envs.observation import ObservationLayout
    from robosquad.envs.policy import FEATURES, save_policy

    rng = np.random.default_rng(0)
    params = {"w1": rng.normal(size=(len(FEATURES), 4)), "b1": np.zeros(4),
              "w2": rng.normal(size=(4, 2)), "b2": np.zeros(2)}
    layout = ObservationLayout(agents=np.array([1]), max_leaders=1, obstacle_slots=2,
                               edge_of=np.zeros((1, 1), dtype=np.int64))
    save_policy(tmp_path / "good.npz", params, layout)
    return params, layout


def test_a_policy_file_round_trips(tmp_path):
    from robosquad.envs.policy import load_policy

    params, layout = _policy(tmp_path)
    data = load_policy(tmp_path / "good.npz")
    for k, v in params.items():
        np.testing.assert_array_equal(data[k], v)
    assert int(data["observation_size"]) == layout.size and str(data["action"]) == "velocity"


@pytest.mark.slow  # a subprocess under the memory and time limits
def test_hostile_policy_files_are_refused_and_run_nothing(tmp_path):
    from robosquad.controllers import ControllerError
    from robosquad.envs.policy import load_policy

    _policy(tmp_path)
    marker = tmp_path / "marker"
    cases = {}
    cases["pickle"] = pickle.dumps(_Marker(str(marker)))
    buf = io.BytesIO()  # np.savez pickles an array of objects into its member
    np.savez(buf, w1=np.array([_Marker(str(marker))], dtype=object))
    cases["objects"] = buf.getvalue()
    cases["bomb"] = _deflated_zeros("w1.npy", 80 << 20)
    with zipfile.ZipFile(tmp_path / "good.npz") as z:
        members = {n: z.read(n) for n in z.namelist()}
    cases["truncated"] = (tmp_path / "good.npz").read_bytes()[:300]
    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        hdr, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
    cases["huge header"] = _archive({**members, "w1.npy": hdr.getvalue()})
    want = {"pickle": "pickles are not read", "objects": "Python objects",
            "bomb": "unpack to more than", "truncated": "not a readable zip archive",
            "huge header": "header says"}
    files = []
    for case, payload in cases.items():
        f = tmp_path / f"{case}.npz"
        f.write_bytes(payload)
        files.append((f, f"controller.laws.policy.weights.*{f}.*{want[case]}"))
    fifo = tmp_path / "fifo.npz"
    os.mkfifo(fifo)
    files += [("/dev/zero", "expected a regular file"), (fifo, "expected a regular file")]
    refused(POLICY, *files, error="ControllerError")
    assert not marker.exists()
    with pytest.raises(ControllerError, match="pickles are not read") as err:
        load_policy(tmp_path / "pickle.npz")  # in this process too: the field it names
    assert err.value.field_path == "controller.laws.policy.weights"
