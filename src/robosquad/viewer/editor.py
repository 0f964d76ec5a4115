"""The server side of the viewer's scenario editor: the draft, its checks, saving.

The page edits a *draft*: a scenario document (plain data, the shape of a scenario
file) that the server holds, one for all pages. Every change arrives as a small list
of operations on field paths written the way the loader's messages write them
(``robots[2].pose``, ``world.obstacles[0].ngon.radius``), is applied to a copy, and
the copy is checked with the loader the CLI uses (:func:`robosquad.scenario.load_scenario`
with ``schema_version`` required, then the control laws): the problems go back with
their field paths, so the page shows each one next to its field. A draft may be
invalid while it is being edited, except in one way: a change that closes a cycle in
the follow graph is refused at once, with the loader's own message.

Saving writes YAML (``schema_version`` first) only inside the workspace folder: the
name must be a relative path of existing folders under it ending in ``.yaml``/``.yml``,
no component may be a symbolic link, and the file is written atomically (a temporary
file in the same folder, then a rename), each folder opened without following links
so that a link swapped in meanwhile cannot redirect the write.
"""

from __future__ import annotations

import copy
import math
import os
import re
import stat
import threading
import unicodedata
from collections.abc import Mapping
from pathlib import Path, PurePosixPath
from typing import Any

import yaml

from ..api import check_controllers
from ..scenario import SCHEMA_VERSION, Scenario, ScenarioError, load_scenario
from ..scenario.graph import FollowGraphError, check_follow_graph
from ..scenario.obstacles import regular_polygon
from ..scenario.paths import path_points
from ..scenario.templates import (
    GRAPHS,
    SHAPES,
    TemplateError,
    build_robots,
    follow_graph,
    shape_slots,
)

#: the draft of "start empty": valid once it has a robot
EMPTY = {"schema_version": SCHEMA_VERSION, "name": "untitled", "robots": []}
#: turn rate of the pivots a drawn speed-time path makes at its corners, deg/s
PIVOT_RATE = 30.0
MAX_LISTED_FILES = 500
_TOKEN = re.compile(r"\.?([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]|\.(\d+)")
_PROBLEM = re.compile(r"^([A-Za-z_]\w*(?:\[\d+\]|\.\w+)*): (.*)$", re.S)


class EditError(ValueError):
    """A change or a save the editor refuses; the message says why."""


# ----------------------------------------------------------------------------- documents
def document_of(sc: Scenario) -> dict[str, Any]:
    """The scenario as a compact document: the fields that differ from their defaults,
    ``schema_version`` first (templates in the source file come out expanded)."""
    data = sc.model_dump(mode="json", exclude_defaults=True)
    data.pop("schema_version", None)
    return {"schema_version": SCHEMA_VERSION, **data}


def parse_path(path: str) -> list[str | int]:
    """``robots[2].follow[0].robot`` -> ``["robots", 2, "follow", 0, "robot"]``."""
    parts: list[str | int] = []
    pos = 0
    while pos < len(path):
        m = _TOKEN.match(path, pos)
        if m is None or (pos == 0 and path.startswith(".")):
            raise EditError(f"{path!r}: not a field path (expected e.g. robots[2].pose)")
        name, index, key = m.groups()
        parts.append(name if name is not None else int(index if index is not None else key))
        pos = m.end()
    if not parts:
        raise EditError("empty field path")
    return parts


def _child(node: Any, key: str | int, path: str, create: bool) -> Any:
    if isinstance(node, dict):
        if key not in node and isinstance(key, int) and str(key) in node:
            key = str(key)
        if key not in node:
            if not create:
                raise EditError(f"{path}: no such field in the draft")
            node[key] = {}
        return node[key]
    if isinstance(node, list) and isinstance(key, int):
        if not 0 <= key < len(node):
            raise EditError(f"{path}: index {key} out of range (the list has {len(node)})")
        return node[key]
    raise EditError(f"{path}: no such field in the draft")


def apply_op(doc: dict[str, Any], op: Mapping[str, Any]) -> None:
    """Apply one operation in place: ``set`` (a value at a path, creating mappings on
    the way), ``delete`` (a key or list item), ``insert`` (into a list at an index;
    the list's length appends)."""
    kind, path = op["op"], op["path"]
    parts = parse_path(path)
    node: Any = doc
    for k in parts[:-1]:
        node = _child(node, k, path, create=kind in ("set", "insert"))
    last = parts[-1]
    if kind == "set":
        if isinstance(node, list):
            if not isinstance(last, int) or not 0 <= last < len(node):
                raise EditError(f"{path}: index out of range (the list has {len(node)})")
            node[last] = copy.deepcopy(op.get("value"))
        elif isinstance(node, dict):
            node[last] = copy.deepcopy(op.get("value"))
        else:
            raise EditError(f"{path}: the field above is not a mapping or list")
    elif kind == "delete":
        if isinstance(node, list) and isinstance(last, int) and 0 <= last < len(node):
            del node[last]
        elif isinstance(node, dict) and last in node:
            del node[last]
        elif not (isinstance(node, dict) and last not in node):
            raise EditError(f"{path}: no such field in the draft")
    elif kind == "insert":
        if isinstance(node, dict) and last not in node:
            node[last] = []
        target = node[last] if not isinstance(last, int) else node
        if isinstance(last, int):
            if not isinstance(node, list) or not 0 <= last <= len(node):
                raise EditError(f"{path}: expected a list position")
            node.insert(last, copy.deepcopy(op.get("value")))
        elif isinstance(target, list):
            target.append(copy.deepcopy(op.get("value")))
        else:
            raise EditError(f"{path}: not a list")
    else:  # pragma: no cover - the protocol allows only these
        raise EditError(f"unknown operation {kind!r}")


def problems_of(doc: Mapping[str, Any]) -> list[dict[str, str]]:
    """The loader's problems with ``doc`` as ``{path, message}`` (path "" when a
    problem belongs to no one field), then any control-law problem."""
    try:
        sc = load_scenario(doc, require_version=True)
    except ScenarioError as exc:
        return [_split(p) for p in exc.problems]
    try:
        check_controllers(sc)
    except ValueError as exc:
        return [_split(str(exc))]
    return []


def _split(problem: str) -> dict[str, str]:
    m = _PROBLEM.match(problem)
    return {"path": m.group(1), "message": m.group(2)} if m else {"path": "", "message": problem}


def refuse_cycles(doc: Mapping[str, Any]) -> None:
    """Raise :class:`EditError` with the loader's message when the draft's follow
    records close a cycle (other graph problems are reported, not refused)."""
    robots = doc.get("robots")
    if not isinstance(robots, list):
        return
    ids, leaders = [], []
    for r in robots:
        if not isinstance(r, Mapping) or not isinstance(r.get("id"), int):
            return  # malformed robots: the loader's messages say what is wrong
        ids.append(r["id"])
        fol = r.get("follow") or []
        leaders.append(
            [f["robot"] for f in fol if isinstance(f, Mapping) and isinstance(f.get("robot"), int)]
            if isinstance(fol, list) else []
        )
    known = set(ids)
    leaders = [[x for x in ls if x in known] for ls in leaders]
    try:
        check_follow_graph(ids, leaders, [False] * len(ids))
    except FollowGraphError as exc:
        if "cycle" in str(exc):
            raise EditError(f"refused: {exc}") from None


# ----------------------------------------------------------------------------- drawing
def geometry_of(doc: Mapping[str, Any]) -> dict[str, Any]:
    """What the page draws that the document does not spell out: each obstacle's
    vertices and each group leader's intended path, item by item (a bad item is left
    out, the rest still drawn)."""
    world = doc.get("world") if isinstance(doc.get("world"), Mapping) else {}
    polys: list[list[list[float]] | None] = []
    for ob in world.get("obstacles") or []:
        try:
            if "ngon" in ob:
                g = ob["ngon"]
                v = regular_polygon(float(g["center"][0]), float(g["center"][1]),
                                    float(g["radius"]), int(g["sides"]),
                                    math.radians(float(g.get("rotation", 0.0))))
                polys.append([[float(x), float(y)] for x, y in v])
            else:
                polys.append([[float(x), float(y)] for x, y in ob["polygon"]])
        except (KeyError, TypeError, ValueError, IndexError):
            polys.append(None)
    paths: dict[str, list[list[float]]] = {}
    for k, r in enumerate(doc.get("robots") or []):
        try:
            if isinstance(r, Mapping) and r.get("path"):
                pts = path_points(r["path"], tuple(float(v) for v in r["pose"]), step=0.1)
                paths[str(k)] = [[round(float(x), 6), round(float(y), 6)] for x, y in pts]
        except (KeyError, TypeError, ValueError, IndexError):
            pass
    return {"obstacles": polys, "paths": paths}


def path_from_points(mode: str, pose: Any, points: list[Any], speed: float) -> dict | None:
    """A group leader's path through ``points`` (world, m) from ``pose`` at ``speed``:
    position-speed (each point at that speed), position-time (each leg's time at that
    speed) or speed-time (a pivot at ``PIVOT_RATE`` to face each point, then a straight
    leg). No points: no path."""
    if not points:
        return None
    if not (isinstance(speed, int | float) and math.isfinite(speed) and speed > 0):
        raise EditError(f"path speed: expected a positive speed in m/s, got {speed!r}")
    pts = [(float(p[0]), float(p[1])) for p in points]
    if mode == "position-speed":
        return {"mode": mode, "segments": [{"to": list(p), "speed": speed} for p in pts]}
    x, y, h = float(pose[0]), float(pose[1]), float(pose[2])
    segs: list[dict[str, Any]] = []
    for px, py in pts:
        leg = math.hypot(px - x, py - y)
        if mode == "position-time":
            segs.append({"to": [px, py], "time": round(max(leg, 1e-3) / speed, 6)})
        elif mode == "speed-time":
            if leg < 1e-9:
                continue
            want = math.degrees(math.atan2(py - y, px - x))
            turn = (want - h + 180.0) % 360.0 - 180.0
            if abs(turn) > 1e-6:
                segs.append({"speed": 0.0, "turn_rate": math.copysign(PIVOT_RATE, turn),
                             "duration": round(abs(turn) / PIVOT_RATE, 9)})
            segs.append({"speed": speed, "duration": round(leg / speed, 9)})
            h = want
        else:
            raise EditError(f"path mode: unknown mode {mode!r}")
        x, y = px, py
    if not segs:
        return None
    return {"mode": mode, "segments": segs}


# ----------------------------------------------------------------------------- workspace
class Workspace:
    """The one folder the editor may read scenario files from and write them to."""

    def __init__(self, root: str | os.PathLike[str]):
        self.root = Path(root).resolve()
        if not self.root.is_dir():
            raise EditError(f"workspace {root}: not a folder")

    def _parts(self, name: str) -> list[str]:
        if not isinstance(name, str) or not name.strip():
            raise EditError("save: expected a file name such as my_scenario.yaml")
        p = PurePosixPath(name.replace("\\", "/"))
        if p.is_absolute() or re.match(r"^[A-Za-z]:", name):
            raise EditError(f"{name}: refused, an absolute path; give a name inside the "
                            f"workspace {self.root}")
        bad = [c for c in name if unicodedata.category(c) in ("Cc", "Cf", "Zl", "Zp")]
        if bad:
            raise EditError(f"{ascii(name)}: refused, the name holds control or text-direction "
                            f"characters ({', '.join(f'U+{ord(c):04X}' for c in bad[:3])})")
        parts = list(p.parts)
        stems = [*parts[:-1], PurePosixPath(parts[-1]).stem] if parts else []
        if any(x != x.strip() or not x.strip() for x in [*parts, *stems]):
            raise EditError(f"{name!r}: refused, a file or folder name that starts or ends "
                            "with a space (or is only one)")
        if any(part in ("..", ".") or part.startswith("~") for part in parts) or not parts:
            raise EditError(f"{name}: refused, the path leaves the workspace {self.root}")
        if p.suffix.lower() not in (".yaml", ".yml"):
            raise EditError(f"{name}: expected a name ending in .yaml or .yml")
        return parts

    def resolve(self, name: str) -> Path:
        """The file ``name`` under the workspace; refuses anything that leaves it."""
        parts = self._parts(name)
        path = self.root.joinpath(*parts)
        real = path.resolve()
        if not real.is_relative_to(self.root):
            raise EditError(f"{name}: refused, it resolves outside the workspace {self.root}")
        probe = self.root
        for part in parts:
            probe = probe / part
            if probe.is_symlink():
                raise EditError(f"{name}: refused, {probe.relative_to(self.root)} is a "
                                "symbolic link (the editor does not write through links)")
        if not path.parent.is_dir():
            raise EditError(f"{name}: the folder {path.parent.relative_to(self.root)} does "
                            "not exist in the workspace")
        return path

    def write(self, name: str, text: str, overwrite: bool) -> Path:
        path = self.resolve(name)
        if path.exists() and not overwrite:
            raise EditError(f"{name}: exists; tick 'replace' to overwrite it")
        if os.open in os.supports_dir_fd and hasattr(os, "O_NOFOLLOW"):
            self._write_nofollow(self._parts(name), text.encode("utf-8"))
        else:  # pragma: no cover - platforms without dir_fd (Windows)
            from ..fileio import atomic_write_text

            atomic_write_text(path, text)
        return path

    def _write_nofollow(self, parts: list[str], data: bytes) -> None:
        flags = os.O_RDONLY | getattr(os, "O_DIRECTORY", 0)
        fd = os.open(self.root, flags)
        try:
            for part in parts[:-1]:
                nfd = os.open(part, flags | os.O_NOFOLLOW, dir_fd=fd)
                os.close(fd)
                fd = nfd
            name = parts[-1]
            try:
                st = os.stat(name, dir_fd=fd, follow_symlinks=False)
                if stat.S_ISLNK(st.st_mode) or not stat.S_ISREG(st.st_mode):
                    raise EditError(f"{'/'.join(parts)}: refused, not a regular file")
            except FileNotFoundError:
                pass
            tmp = f".{name}.{os.getpid()}.{threading.get_ident()}.tmp"
            mask = os.umask(0o022)
            os.umask(mask)
            out = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW,
                          0o666 & ~mask, dir_fd=fd)
            try:
                with os.fdopen(out, "wb") as fh:
                    fh.write(data)
                    fh.flush()
                    os.fsync(fh.fileno())
                os.replace(tmp, name, src_dir_fd=fd, dst_dir_fd=fd)
            except BaseException:
                try:
                    os.unlink(tmp, dir_fd=fd)
                except FileNotFoundError:
                    pass
                raise
        finally:
            os.close(fd)

    def files(self) -> list[str]:
        """The YAML files under the workspace (relative names, links not followed)."""
        out: list[str] = []
        for dirpath, dirnames, filenames in os.walk(self.root):
            dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
            for f in sorted(filenames):
                p = Path(dirpath) / f
                if p.suffix.lower() in (".yaml", ".yml") and not p.is_symlink():
                    out.append(p.relative_to(self.root).as_posix())
                    if len(out) >= MAX_LISTED_FILES:
                        return out
        return out


def yaml_text(doc: Mapping[str, Any]) -> str:
    """The draft as a scenario file: ``schema_version`` first, short number lists inline."""
    body = {k: v for k, v in doc.items() if k != "schema_version"}
    head = f"# written by the robosquad viewer's editor\nschema_version: {SCHEMA_VERSION}\n"
    if not body:
        return head
    return head + yaml.safe_dump(body, sort_keys=False, default_flow_style=None, width=100)


# ----------------------------------------------------------------------------- the draft
class Editor:
    """The draft all pages edit, its revision and its problems.

    Like :class:`~robosquad.viewer.session.Session`, it is changed only on the
    server's event loop and every change holds :attr:`lock`.
    """

    def __init__(self, workspace: Workspace, doc: Mapping[str, Any] | None = None):
        self.workspace = workspace
        self.lock = threading.RLock()
        self.revision = 0
        self.saved_as: str | None = None
        self.open(doc if doc is not None else EMPTY)

    def open(self, doc: Mapping[str, Any]) -> None:
        with self.lock:
            self.doc = copy.deepcopy(dict(doc))
            self._changed()

    def open_scenario(self, source: Any) -> None:
        """Open a scenario (path, mapping or Scenario) as a compact document."""
        self.open(document_of(load_scenario(source)))

    def open_file(self, name: str) -> None:
        self.open_scenario(self.workspace.resolve(name))

    def _changed(self) -> None:
        self.revision += 1
        self.problems = problems_of(self.doc)

    def apply(self, ops: list[Mapping[str, Any]]) -> None:
        """Apply the operations together, or none of them (a bad path, a cycle)."""
        with self.lock:
            draft = copy.deepcopy(self.doc)
            for op in ops:
                apply_op(draft, op)
            refuse_cycles(draft)
            self.doc = draft
            self._changed()

    def set_path(self, robot: int, mode: str, speed: float, points: list[Any]) -> None:
        """Give robot index ``robot`` a path through ``points`` (none: no path)."""
        with self.lock:
            robots = self.doc.get("robots") or []
            if not 0 <= robot < len(robots):
                raise EditError(f"robots[{robot}]: no such robot in the draft")
            r = robots[robot]
            if r.get("follow"):
                raise EditError(f"robots[{robot}].path: robot {r.get('id')} follows other "
                                "robots; only group leaders take a path")
            path = path_from_points(mode, r.get("pose", [0, 0, 0]), points, speed)
            op = {"op": "set", "path": f"robots[{robot}].path", "value": path}
            if path is None:
                op = {"op": "delete", "path": f"robots[{robot}].path"}
            self.apply([op])

    def template(self, formation: str, follow: str, spacing: float, count: int | None) -> None:
        """Place the robots as a formation template and link them as a follow-graph
        template (:mod:`robosquad.scenario.templates`), round the first robot's pose;
        the first robot keeps its path, the others their ids in order."""
        with self.lock:
            robots = list(self.doc.get("robots") or [])
            n = int(count) if count else max(len(robots), 1)
            try:
                slots = shape_slots(formation, n, spacing=spacing)
                leaders = follow_graph(follow, slots)
            except TemplateError as exc:
                raise EditError(f"template: {exc}") from None
            n = len(slots)
            ids = [r["id"] for r in robots[:n] if isinstance(r.get("id"), int)]
            nxt = max(ids, default=-1) + 1
            while len(ids) < n:
                ids.append(nxt)
                nxt += 1
            first = robots[0] if robots else {"pose": [0.0, 0.0, 0.0]}
            pose = first.get("pose", [0.0, 0.0, 0.0])
            built = build_robots(slots, leaders, ids=ids, origin=pose[:2], heading=pose[2])
            for k, b in enumerate(built):
                if not b["follow"]:
                    del b["follow"]
                old = robots[k] if k < len(robots) else {}
                for key in ("physics", "behaviors", "law"):
                    if key in old:
                        b[key] = old[key]
                if k == 0 and "path" in first:
                    b["path"] = first["path"]
            self.apply([{"op": "set", "path": "robots", "value": built}])

    def scenario(self) -> Scenario:
        """The draft as a validated scenario; :class:`EditError` listing its problems."""
        with self.lock:
            if self.problems:
                lines = "; ".join(
                    f"{p['path']}: {p['message']}" if p["path"] else p["message"]
                    for p in self.problems[:5]
                )
                raise EditError(f"the draft is not a valid scenario yet: {lines}")
            return load_scenario(self.doc, require_version=True)

    def save(self, name: str, overwrite: bool = False) -> tuple[Path, int]:
        """Write the (valid) draft to ``name`` under the workspace."""
        with self.lock:
            self.scenario()
            text = yaml_text(self.doc)
            path = self.workspace.write(name, text, overwrite)
            self.saved_as = path.relative_to(self.workspace.root).as_posix()
            return path, len(text.encode("utf-8"))

    def message(self) -> dict[str, Any]:
        with self.lock:
            return {
                "type": "draft",
                "revision": self.revision,
                "doc": self.doc,
                "problems": self.problems,
                "valid": not self.problems,
                "geometry": geometry_of(self.doc),
                "saved_as": self.saved_as,
            }


def editor_info(workspace: Workspace, start: bool) -> dict[str, Any]:
    """What the page needs once to build the editor: the scenario model's JSON schema
    (the parameter form is generated from it), the template and path-mode names."""
    from ..scenario.model import PATH_MODES

    return {
        "type": "editor",
        "workspace": str(workspace.root),
        "start": start,
        "schema": Scenario.model_json_schema(),
        "formations": list(SHAPES),
        "follows": list(GRAPHS),
        "path_modes": list(PATH_MODES),
        "pivot_rate": PIVOT_RATE,
    }


# ----------------------------------------------------------------------------- handlers
#: the name under which the running draft appears in the scene (not a loadable name)
EDITOR_NAME = "@editor"

#: message type -> handler(server, page, message), merged into the app's dispatch table;
#: like the app's own, a handler returns True when it changed the session
HANDLERS: dict[str, Any] = {}


def _handles(kind: str):
    def register(fn):
        HANDLERS[kind] = fn
        return fn

    return register


async def _broadcast_draft(server) -> None:
    await server._broadcast_json(server.editor.message())


@_handles("edit_get")
async def _get(server, page, msg) -> bool:
    await page.send_json(editor_info(server.editor.workspace, server.edit_start))
    await page.send_json(server.editor.message())
    return False


@_handles("edit_open")
async def _open(server, page, msg) -> bool:
    ed = server.editor
    if msg.source == "empty":
        ed.open(EMPTY)
    elif msg.source == "current":
        ed.open_scenario(server.session.sim.scenario)
    elif msg.source == "cli":
        ed.open_scenario(server.cli_source)
    elif msg.source == "example":
        if msg.name not in server.examples:
            known = list(server.examples)
            raise EditError(f"unknown example {msg.name!r}; expected one of {known}")
        ed.open_scenario(server.examples[msg.name])
    else:
        ed.open_file(msg.name)
    ed.saved_as = msg.name if msg.source == "file" else None
    await _broadcast_draft(server)
    return False


@_handles("edit")
async def _edit(server, page, msg) -> bool:
    server.editor.apply([op.model_dump() for op in msg.ops])
    await _broadcast_draft(server)
    return False


@_handles("edit_path")
async def _path(server, page, msg) -> bool:
    server.editor.set_path(msg.robot, msg.mode, msg.speed, [list(p) for p in msg.points])
    await _broadcast_draft(server)
    return False


@_handles("edit_template")
async def _template(server, page, msg) -> bool:
    server.editor.template(msg.formation, msg.follow, msg.spacing, msg.count)
    await _broadcast_draft(server)
    return False


@_handles("edit_save")
async def _save(server, page, msg) -> bool:
    path, size = server.editor.save(msg.path, msg.overwrite)
    rel = path.relative_to(server.editor.workspace.root).as_posix()
    await page.send_json({"type": "saved", "path": rel, "full_path": str(path), "bytes": size})
    await _broadcast_draft(server)
    return False


@_handles("edit_files")
async def _files(server, page, msg) -> bool:
    await page.send_json({"type": "files", "files": server.editor.workspace.files()})
    return False


@_handles("edit_run")
async def _run(server, page, msg) -> bool:
    sc = server.editor.scenario()
    try:
        check_controllers(sc)
    except ValueError as exc:
        raise EditError(str(exc)) from None
    server.session.load(sc, EDITOR_NAME)
    for other in server.pages:
        other.selected = None  # robot ids of the old scenario mean nothing now
    await server._broadcast_json(server.scene_message())
    return True
