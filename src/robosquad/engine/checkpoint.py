"""Checkpoints: a run's state with its switches, noise levels, seeds and events, as data.

A checkpoint file is a zip archive of uncompressed members: ``manifest.json`` (the
format name and version, the scenario's digest, the seeds, the events applied and
the goal leaders' plans, all plain JSON) and one ``.npy`` array per member named
in the manifest, read by :class:`robosquad.fileio.ArrayArchive` (no pickle, no
objects, sizes checked before anything is read). Nothing in the file is
executed or unpickled: a crafted pickle, an array of Python objects, a truncated
archive or a manifest that is not what this version writes is refused with a
:class:`CheckpointError` that names the file and what was wrong.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import math
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..fileio import ArchiveError, ArrayArchive
from ..scenario.model import Scenario
from .goals import Block, Navigation
from .state import State

__all__ = ["FORMAT", "VERSION", "Checkpoint", "CheckpointError", "scenario_digest"]

#: what ``manifest.json`` calls the format, and the version this module writes and reads
FORMAT = "robosquad-checkpoint"
VERSION = 1
#: the largest checkpoint read, bytes, and the most its members may unpack to (they are
#: stored uncompressed: no member can unpack to more than the file holds)
MAX_CHECKPOINT_BYTES = 1 << 31
_MANIFEST = "manifest.json"
_MAX_MANIFEST_BYTES = 64 * 1024 * 1024


class CheckpointError(ValueError):
    """A file that is not a checkpoint this version can read (nothing of it was run)."""


def scenario_digest(sc: Scenario) -> str:
    return hashlib.sha256(sc.model_dump_json().encode()).hexdigest()


@dataclass(frozen=True)
class Checkpoint:
    """A run's state with its switches, noise levels and seeds, tied to its scenario.

    ``save(path)`` writes it as data only (module docstring); ``load(path)`` reads it
    back; :meth:`Engine.restore` continues bit-identically to an uninterrupted run.
    """

    scenario_digest: str
    seeds: tuple[int, ...]
    state: bytes  # State.to_bytes()
    switches: dict[str, np.ndarray]
    noise: dict[str, np.ndarray]
    #: events applied so far, in order, as (tick, event data); the scenario's own
    #: first ``events_done`` of them (in time order) among them
    events: tuple[tuple[int, dict[str, Any]], ...] = ()
    events_done: int = 0
    #: goal leaders' replanned path tables and navigation (engine.navigation.path_tables)
    paths: dict[str, Any] | None = None

    # ------------------------------------------------------------------ writing
    def to_bytes(self) -> bytes:
        arrays: dict[str, np.ndarray] = {}
        st = State.from_bytes(self.state)
        state_names = []
        for f in dataclasses.fields(st):
            v = getattr(st, f.name)
            if f.name == "memory":
                for law, m in v.items():
                    for k, a in m.items():
                        arrays[f"state/memory/{law}/{k}"] = a
            elif f.name != "step":
                arrays[f"state/{f.name}"] = v
                state_names.append(f.name)
        for k, a in self.switches.items():
            arrays[f"switches/{k}"] = a
        for k, a in self.noise.items():
            arrays[f"noise/{k}"] = a
        paths: dict[str, Any] | None = None
        if self.paths is not None:
            for k in ("seg", "seg_count", "seg_end_time", "path_mode"):
                arrays[f"paths/{k}"] = np.asarray(self.paths[k])
            paths = {"nav": _nav_json(self.paths["nav"], arrays)}
        manifest = {
            "format": FORMAT,
            "version": VERSION,
            "scenario_digest": self.scenario_digest,
            "seeds": [int(s) for s in self.seeds],
            "step": int(st.step),
            "events": [[int(t), ev] for t, ev in self.events],
            "events_done": int(self.events_done),
            "paths": paths,
            "arrays": sorted(arrays),
        }
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as z:
            z.writestr(_MANIFEST, json.dumps(manifest, sort_keys=True))
            for name in sorted(arrays):
                a = np.asarray(arrays[name])
                if a.dtype.hasobject:
                    raise TypeError(f"checkpoint: {name} holds Python objects")
                with z.open(f"{name}.npy", "w") as fh:
                    np.lib.format.write_array(fh, a, allow_pickle=False)
        return buf.getvalue()

    def save(self, path: str | os.PathLike[str]) -> None:
        from ..fileio import atomic_write_bytes

        atomic_write_bytes(Path(path), self.to_bytes())

    # ------------------------------------------------------------------ reading
    @classmethod
    def from_bytes(cls, data: bytes, name: str = "checkpoint") -> Checkpoint:
        try:
            return _read(data)
        except (CheckpointError, ArchiveError) as exc:
            raise CheckpointError(f"{name}: not a robosquad checkpoint: {exc}") from None
        except (zipfile.BadZipFile, ValueError, KeyError, TypeError, OSError, EOFError,
                RecursionError) as exc:
            raise CheckpointError(
                f"{name}: not a robosquad checkpoint ({type(exc).__name__}: {exc})") from None

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Checkpoint:
        from ..fileio import InputFileError, read_bounded

        try:
            data = read_bounded(path, MAX_CHECKPOINT_BYTES)
        except InputFileError as exc:
            raise CheckpointError(f"{path}: {exc}") from None
        return cls.from_bytes(data, str(path))


# --------------------------------------------------------------------------- the manifest
def _expect(cond: bool, what: str) -> None:
    if not cond:
        raise CheckpointError(what)


def _read(data: bytes) -> Checkpoint:
    with ArrayArchive(data, max_unpacked=MAX_CHECKPOINT_BYTES, compressed=False) as z:
        _expect(_MANIFEST in z.members, f"no {_MANIFEST}")
        try:
            m = json.loads(z.read(_MANIFEST, _MAX_MANIFEST_BYTES).decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise CheckpointError(f"{_MANIFEST} is not JSON ({exc})") from None
        _expect(isinstance(m, dict) and m.get("format") == FORMAT,
                f"{_MANIFEST}: format is not {FORMAT!r}")
        _expect(m.get("version") == VERSION,
                f"{_MANIFEST}: version {m.get('version')!r}; this robosquad reads version "
                f"{VERSION}")
        names = m.get("arrays")
        _expect(isinstance(names, list) and all(isinstance(n, str) for n in names),
                f"{_MANIFEST}: arrays must be a list of names")
        arrays: dict[str, np.ndarray] = {}
        for n in names:
            member = f"{n}.npy"
            _expect(member in z.members, f"array {n!r} is missing")
            arrays[n] = z.array(member, n)
    digest = m.get("scenario_digest")
    _expect(isinstance(digest, str) and len(digest) == 64, "scenario_digest must be a digest")
    seeds = m.get("seeds")
    _expect(isinstance(seeds, list) and len(seeds) > 0
            and all(isinstance(s, int) and not isinstance(s, bool) for s in seeds),
            "seeds must be a list of integers")
    step = m.get("step")
    _expect(isinstance(step, int) and step >= 0, "step must be a count of ticks")
    events = m.get("events")
    _expect(isinstance(events, list) and all(
        isinstance(e, list) and len(e) == 2 and isinstance(e[0], int) and isinstance(e[1], dict)
        for e in events), "events must be a list of [tick, event] pairs")
    done = m.get("events_done")
    _expect(isinstance(done, int) and 0 <= done <= len(events),
            "events_done must count events applied")

    def group(prefix: str) -> dict[str, np.ndarray]:
        return {k[len(prefix):]: a for k, a in arrays.items() if k.startswith(prefix)}

    plain = {k: a for k, a in group("state/").items() if not k.startswith("memory/")}
    memory: dict[str, dict[str, np.ndarray]] = {}
    for k, a in group("state/memory/").items():
        law, sep, name = k.partition("/")
        _expect(bool(sep and law and name), f"array state/memory/{k!r} names no law")
        memory.setdefault(law, {})[name] = a
    state_fields = [f.name for f in dataclasses.fields(State) if f.name not in ("memory", "step")]
    _expect(sorted(plain) == sorted(state_fields),
            f"the state's arrays are {sorted(plain)}, expected {sorted(state_fields)}")
    state = State(memory=memory, step=step, **plain)
    paths: dict[str, Any] | None = None
    pj = m.get("paths")
    if pj is not None:
        _expect(isinstance(pj, dict), "paths must be an object")
        tables = group("paths/")
        for k in ("seg", "seg_count", "seg_end_time", "path_mode"):
            _expect(k in tables, f"array paths/{k} is missing")
        paths = dict(tables)
        paths["nav"] = _nav_from(pj.get("nav"), arrays)
    return Checkpoint(
        scenario_digest=digest, seeds=tuple(seeds), state=state.to_bytes(),
        switches=group("switches/"), noise=group("noise/"),
        events=tuple((int(t), ev) for t, ev in events), events_done=done, paths=paths)


# --------------------------------------------------------------------------- navigation
# The goal leaders' bookkeeping (engine.goals.Navigation) as JSON: numbers and lists
# of them; tuples become lists, frozensets sorted lists with a tag, arrays members of the
# archive. The types come from the dataclasses' own fields, never from the file.
def _encode(v: Any, key: str, arrays: dict[str, np.ndarray]) -> Any:
    if isinstance(v, np.ndarray):
        arrays[key] = v
        return {"array": key}
    if isinstance(v, frozenset):
        return {"set": sorted(int(x) for x in v)}
    if isinstance(v, tuple | list):
        return [_encode(x, f"{key}/{k}", arrays) for k, x in enumerate(v)]
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return {f.name: _encode(getattr(v, f.name), f"{key}/{f.name}", arrays)
                for f in dataclasses.fields(v)}
    if isinstance(v, bool | int | float | str) or v is None:
        return v.item() if isinstance(v, np.generic) else v
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(f"checkpoint: cannot store {type(v).__name__} at {key}")


def _decode(v: Any, arrays: dict[str, np.ndarray], where: str) -> Any:
    if isinstance(v, dict):
        if set(v) == {"array"}:
            _expect(isinstance(v["array"], str) and v["array"] in arrays,
                    f"{where}: names no array of the file")
            return arrays[v["array"]]
        if set(v) == {"set"}:
            _expect(isinstance(v["set"], list) and all(isinstance(x, int) for x in v["set"]),
                    f"{where}: a set of integers expected")
            return frozenset(v["set"])
        raise CheckpointError(f"{where}: unexpected object")
    if isinstance(v, list):
        return tuple(_decode(x, arrays, f"{where}[{k}]") for k, x in enumerate(v))
    _expect(isinstance(v, bool | int | float | str) or v is None, f"{where}: unexpected value")
    return v


def _build(cls: type, v: Any, arrays: dict[str, np.ndarray], where: str) -> Any:
    _expect(isinstance(v, dict), f"{where}: an object expected")
    names = [f.name for f in dataclasses.fields(cls)]
    _expect(sorted(v) == sorted(names), f"{where}: fields {sorted(v)}, expected {sorted(names)}")
    return cls(**{n: _decode(v[n], arrays, f"{where}.{n}") for n in names})


def _nav_json(nav: Navigation | None, arrays: dict[str, np.ndarray]) -> Any:
    if nav is None:
        return None
    return {
        "setups": [_encode(s, f"nav/setups/{k}", arrays) for k, s in enumerate(nav.setups)],
        "blocks": [[{"start": b.start, "slowed": b.slowed, "twin": b.twin,
                     "plan": _encode(b.plan, "nav/plan", arrays)} for b in bs]
                   for bs in nav.blocks],
        "known": [[sorted(int(x) for x in k) for k in per] for per in nav.known],
        # when each replica's leader last began to wait (null: never)
        "waits": [[float(w) if math.isfinite(w) else None for w in per] for per in nav.waits],
        # each replica's group frame (heading, reversed) of a ``frame: group`` leader
        "frames": [[[float(h), bool(f)] for h, f in per] for per in nav.frames],
    }


def _nav_from(v: Any, arrays: dict[str, np.ndarray]) -> Navigation | None:
    if v is None:
        return None
    from ..scenario.navigation import GoalSetup, Plan

    _expect(isinstance(v, dict) and sorted(v) in (["blocks", "known", "setups"],
                                                  ["blocks", "known", "setups", "waits"],
                                                  ["blocks", "frames", "known", "setups",
                                                   "waits"]),
            "paths.nav: setups, blocks, known, waits and frames expected")
    frames = v.get("frames", [])
    _expect(isinstance(frames, list) and all(
        isinstance(per, list) and all(
            isinstance(f, list) and len(f) == 2 and isinstance(f[0], float)
            and math.isfinite(f[0]) and isinstance(f[1], bool) for f in per)
        for per in frames), "paths.nav.frames: lists of [heading, reversed] expected")
    waits = v.get("waits", [])
    _expect(isinstance(waits, list) and all(
        isinstance(per, list) and all(w is None or (isinstance(w, float) and math.isfinite(w))
                                      for w in per) for per in waits),
        "paths.nav.waits: lists of times (or null) expected")
    for part in ("setups", "blocks", "known"):
        _expect(isinstance(v[part], list), f"paths.nav.{part}: a list expected")
    setups = tuple(_build(GoalSetup, s, arrays, f"paths.nav.setups[{k}]")
                   for k, s in enumerate(v["setups"]))
    blocks = []
    for k, bs in enumerate(v["blocks"]):
        _expect(isinstance(bs, list), f"paths.nav.blocks[{k}]: a list expected")
        row = []
        for j, b in enumerate(bs):
            w = f"paths.nav.blocks[{k}][{j}]"
            _expect(isinstance(b, dict) and sorted(b) == ["plan", "slowed", "start", "twin"],
                    f"{w}: start, plan, slowed and twin expected")
            _expect(isinstance(b["start"], int) and isinstance(b["twin"], int)
                    and isinstance(b["slowed"], bool), f"{w}: integers and a flag expected")
            plan = _build(Plan, b["plan"], arrays, f"{w}.plan")
            row.append(Block(start=b["start"], plan=plan, slowed=b["slowed"], twin=b["twin"]))
        blocks.append(tuple(row))
    known = []
    for k, per in enumerate(v["known"]):
        _expect(isinstance(per, list) and all(
            isinstance(s, list) and all(isinstance(x, int) for x in s) for s in per),
            f"paths.nav.known[{k}]: lists of obstacle numbers expected")
        known.append(tuple(frozenset(s) for s in per))
    _expect(len(setups) == len(blocks) == len(known),
            "paths.nav: one setup, block list and known list per goal leader")
    _expect(not waits or (len(waits) == len(known) and all(
        len(w) == len(k) for w, k in zip(waits, known, strict=True))),
        "paths.nav.waits: one time per goal leader and replica")
    _expect(not frames or (len(frames) == len(known) and all(
        len(f) in (0, len(k)) for f, k in zip(frames, known, strict=True))),
        "paths.nav.frames: one frame per goal leader with frame: group and replica")
    return Navigation(setups=setups, blocks=tuple(blocks), known=tuple(known),
                      waits=tuple(tuple(-math.inf if w is None else w for w in per)
                                  for per in waits),
                      frames=tuple(tuple((float(h), bool(f)) for h, f in per)
                                   for per in frames))


def check_restorable(cp: Checkpoint, model: Any, template: State) -> None:
    """Refuse a checkpoint whose arrays do not fit ``model`` (a state of the same
    scenario and replica count: ``template``), before any of it reaches a kernel."""
    st = State.from_bytes(cp.state)
    for f in dataclasses.fields(State):
        if f.name in ("step", "memory"):
            continue
        a, want = getattr(st, f.name), getattr(template, f.name)
        variable = f.name in ("contacts_rr", "contacts_ro")  # sorted keys, any count
        if a.dtype != want.dtype or a.ndim != want.ndim or (
                not variable and a.shape != want.shape):
            raise CheckpointError(
                f"checkpoint: state {f.name} is {a.dtype}{list(a.shape)}, this scenario's is "
                f"{want.dtype}{list(want.shape)}")
    for law, m in template.memory.items():
        got = st.memory.get(law, {})
        if sorted(got) != sorted(m):
            raise CheckpointError(f"checkpoint: memory of {law!r} holds {sorted(got)}, "
                                  f"expected {sorted(m)}")
        for k, want in m.items():
            if got[k].dtype != want.dtype or got[k].shape != want.shape:
                raise CheckpointError(f"checkpoint: memory {law}/{k} has the wrong shape")
    if sorted(st.memory) != sorted(template.memory):
        raise CheckpointError(f"checkpoint: memories of {sorted(st.memory)}, expected "
                              f"{sorted(template.memory)}")
    for what, have, ref in (("switches", cp.switches, model.switches),
                            ("noise", cp.noise, model.noise)):
        names = [f.name for f in dataclasses.fields(ref)]
        if sorted(have) != sorted(names):
            raise CheckpointError(f"checkpoint: {what} {sorted(have)}, expected {sorted(names)}")
        for n in names:
            want = getattr(ref, n)
            if have[n].shape != want.shape:
                raise CheckpointError(f"checkpoint: {what} {n} has shape {list(have[n].shape)}, "
                                      f"expected {list(want.shape)}")
