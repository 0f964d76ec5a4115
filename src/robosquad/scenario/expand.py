"""Expand the template syntax of scenario files into the plain scenario model.

A file may describe its robots one by one (the plain model: every follower lists
its ``follow`` records with distance and angle), or declare a shape and a follow
graph and let robosquad derive the records::

    formation:
      template: grid          # any shape of robosquad.scenario.templates
      rows: 3
      cols: 2
      spacing: 1.0            # m between neighbouring slots
      origin: [0.0, 0.0]      # world position of the first robot at the start, m
      heading: 0.0            # initial heading of the whole formation, deg
      jitter: 0.0             # uniform half-width on initial x and y, m
      heading_jitter: 0.0     # uniform half-width on initial headings, deg
      jitter_seed: 0
      ids: [0, 1, 2, 3, 4, 5] # robot ids in slot order (default 0, 1, ...)
    follow:
      template: two-leader    # chain | nearest | two-leader | complete | triangle
      # or explicit edges, by robot id:  edges: {1: [0], 2: [0], 3: [1, 2]}
      group_leaders: [0]      # ids that follow nobody (default: the first robot)
    robots:                   # optional per-robot additions, matched by id
      - id: 0
        path: {template: "8", radius: 6.0, speed: 0.3}

Instead of ``template`` the shape may be given slot by slot:
``formation: {slots: {0: [0, 0], 1: [-1, 0]}}`` (formation frame, +x ahead, +y
left); with a ``follow`` section the robots are then derived from those slots.

Per-robot entries may set ``path``, ``physics``, ``behaviors``, ``pose`` (override
the derived start pose) and ``follow``: a list of leader records whose ``distance``
and ``angle`` may be omitted (derived from the shape) or given explicitly, in which
case they must agree with the shape (to 1 mm and 0.1 degree at the slot).

A ``path`` anywhere may itself be a template (``{template: "L", leg1: 10, ...}``,
see :mod:`robosquad.scenario.paths`); it is expanded from that robot's start pose.

:func:`thesis_scenario` builds the thesis' groups A-C on its "1"/"L"/"8" paths in
this syntax. :func:`expand_scenario` does all of this and returns a plain mapping for
:class:`~robosquad.scenario.model.Scenario`; front ends (sweeps, viewer) call it, or
:func:`~robosquad.scenario.loader.load_scenario`, which calls it.
"""

from __future__ import annotations

import copy
import difflib
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .paths import THESIS_PATHS, expand_path, path_duration
from .templates import (
    SHAPE_PARAMS,
    SHAPES,
    THESIS_GROUPS,
    TemplateError,
    canonical,
    follow_graph,
    follow_records,
    initial_poses,
    offset_of,
    shape_slots,
)

#: keys of ``formation:`` that place the shape in the world rather than describe it
PLACEMENT_KEYS = ("origin", "heading", "jitter", "heading_jitter", "jitter_seed", "ids")
ROBOT_EXTRA_KEYS = ("id", "pose", "follow", "path", "physics", "behaviors")
FOLLOW_KEYS = ("template", "edges", "group_leaders", "ratio")
TOL_DISTANCE = 1e-3  # m


class ExpansionError(ValueError):
    """A template section is wrong; ``problems`` are ``"field.path: message"`` lines."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("; ".join(problems))


def uses_templates(data: Mapping[str, Any]) -> bool:
    """True when the mapping uses the template syntax (shape/follow sections or path templates)."""
    form = data.get("formation")
    if isinstance(form, Mapping) and "template" in form:
        return True
    if "follow" in data:
        return True
    robots = data.get("robots")
    if isinstance(robots, list):
        return any(
            isinstance(r, Mapping)
            and isinstance(r.get("path"), Mapping)
            and "template" in r["path"]
            for r in robots
        )
    return False


def _unknown(key: str, allowed: list[str] | tuple[str, ...], where: str) -> str:
    close = difflib.get_close_matches(str(key), list(allowed), n=1)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    return f"{where}.{key}: unknown key{hint} (allowed: {', '.join(allowed)})"


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _shape(form: Mapping[str, Any]) -> tuple[np.ndarray, list[int] | None]:
    """Slots (n, 2) and explicit ids (from ``slots`` keys) of the ``formation`` section."""
    if "template" in form:
        try:
            key = canonical(form["template"], SHAPES, "formation template")
        except TemplateError as exc:
            raise ExpansionError([f"formation.template: {exc}"]) from None
        allowed = ["template", "count", "spacing", *SHAPE_PARAMS[key], *PLACEMENT_KEYS]
        bad = [_unknown(k, allowed, "formation") for k in form if k not in allowed]
        if bad:
            raise ExpansionError(bad)
        params = {k: form[k] for k in SHAPE_PARAMS[key] if k in form}
        try:
            slots = shape_slots(key, form.get("count"), spacing=form.get("spacing", 1.0), **params)
        except TemplateError as exc:
            raise ExpansionError([f"formation.{exc.field or 'template'}: {exc}"]) from None
        return slots, None
    allowed = ["slots", *PLACEMENT_KEYS]
    bad = [_unknown(k, allowed, "formation") for k in form if k not in allowed]
    if bad:
        raise ExpansionError(bad)
    raw = form.get("slots")
    if not isinstance(raw, Mapping) or not raw:
        raise ExpansionError(
            ["formation: expected 'template: <shape>' or a non-empty 'slots: {id: [x, y]}' mapping"]
        )
    ids, pts = [], []
    for rid, xy in raw.items():
        try:
            rid_i = int(rid)
        except (TypeError, ValueError):
            raise ExpansionError([f"formation.slots.{rid}: expected an integer robot id"]) from None
        ok = isinstance(xy, list | tuple) and len(xy) == 2 and all(_is_num(v) for v in xy)
        if not ok:
            raise ExpansionError([f"formation.slots.{rid}: expected [x, y] in metres (got {xy!r})"])
        ids.append(rid_i)
        pts.append([float(xy[0]), float(xy[1])])
    return np.asarray(pts, dtype=float), ids


def _ids(form: Mapping[str, Any], n: int, explicit: list[int] | None) -> list[int]:
    if explicit is not None:
        if "ids" in form:
            raise ExpansionError(
                ["formation.ids: not allowed with 'slots' (the slot keys are the ids)"]
            )
        return explicit
    ids = form.get("ids")
    if ids is None:
        return list(range(n))
    if not isinstance(ids, list) or not all(_is_int(i) and i >= 0 for i in ids):
        raise ExpansionError([f"formation.ids: expected a list of integer ids >= 0 (got {ids!r})"])
    if len(ids) != n:
        raise ExpansionError([f"formation.ids: expected {n} ids (one per slot), got {len(ids)}"])
    if len(set(ids)) != n:
        dup = sorted({i for i in ids if ids.count(i) > 1})
        raise ExpansionError([f"formation.ids: duplicate ids {dup}"])
    return [int(i) for i in ids]


def _graph(follow: Any, slots: np.ndarray, ids: list[int]) -> list[list[int]]:
    """Leader indices per robot from the ``follow`` section (template or edges)."""
    n = len(ids)
    index = {rid: k for k, rid in enumerate(ids)}
    if follow is None:
        follow = {"template": "nearest"}
    if isinstance(follow, str):
        follow = {"template": follow}
    if not isinstance(follow, Mapping):
        raise ExpansionError(
            [f"follow: expected a mapping with 'template' or 'edges' (got {follow!r})"]
        )
    bad = [_unknown(k, FOLLOW_KEYS, "follow") for k in follow if k not in FOLLOW_KEYS]
    if bad:
        raise ExpansionError(bad)
    heads = follow.get("group_leaders", [ids[0]])
    if not isinstance(heads, list) or not heads:
        raise ExpansionError(
            [f"follow.group_leaders: expected a non-empty list of robot ids (got {heads!r})"]
        )
    head_idx = []
    for j, h in enumerate(heads):
        if not _is_int(h) or h not in index:
            raise ExpansionError(
                [f"follow.group_leaders[{j}]: unknown robot id {h!r}; expected one of {ids[:20]}"]
            )
        head_idx.append(index[h])
    if ("template" in follow) == ("edges" in follow):
        raise ExpansionError(["follow: expected exactly one of 'template' or 'edges'"])
    if "template" in follow:
        if index[ids[0]] not in head_idx or ids[0] not in heads:
            raise ExpansionError(
                [
                    f"follow.group_leaders: with a template the first robot ({ids[0]}) "
                    "leads the group"
                ]
            )
        params = {"ratio": follow["ratio"]} if "ratio" in follow else {}
        try:
            return follow_graph(follow["template"], slots, group_leaders=head_idx, **params)
        except TemplateError as exc:
            raise ExpansionError([f"follow.{exc.field or 'template'}: {exc}"]) from None
    if "ratio" in follow:
        raise ExpansionError(["follow.ratio: only used with 'template: two-leader'"])
    edges = follow["edges"]
    leaders: list[list[int]] = [[] for _ in range(n)]
    if isinstance(edges, Mapping):
        items = list(edges.items())
    elif isinstance(edges, list):
        items = []
        for j, e in enumerate(edges):
            if not (isinstance(e, list) and len(e) == 2):
                raise ExpansionError(
                    [f"follow.edges[{j}]: expected [follower, leader] (got {e!r})"]
                )
            items.append((e[0], [e[1]]))
    else:
        raise ExpansionError(
            [
                "follow.edges: expected {follower: [leaders]} or [[follower, leader], ...] "
                f"(got {edges!r})"
            ]
        )
    for f, ls in items:
        try:
            fi = int(f)
        except (TypeError, ValueError):
            fi = None
        if fi not in index:
            raise ExpansionError(
                [f"follow.edges.{f}: unknown robot id {f!r}; expected one of {ids[:20]}"]
            )
        if _is_int(ls):
            ls = [ls]
        if not isinstance(ls, list):
            raise ExpansionError([f"follow.edges.{f}: expected a list of leader ids (got {ls!r})"])
        for leader in ls:
            if not _is_int(leader) or leader not in index:
                raise ExpansionError(
                    [f"follow.edges.{f}: unknown leader id {leader!r}; expected one of {ids[:20]}"]
                )
            if index[leader] not in leaders[index[fi]]:
                leaders[index[fi]].append(index[leader])
    orphans = [ids[k] for k in range(n) if not leaders[k] and k not in head_idx]
    if orphans:
        shown = ", ".join(map(str, orphans[:10])) + (" ..." if len(orphans) > 10 else "")
        raise ExpansionError(
            [
                f"follow.edges: robots {shown} have no leader; give them edges or list them in "
                "follow.group_leaders"
            ]
        )
    for h in head_idx:
        if leaders[h]:
            raise ExpansionError(
                [
                    f"follow.edges.{ids[h]}: robot {ids[h]} is a group leader "
                    "(follow.group_leaders) "
                    "and cannot follow others"
                ]
            )
    return leaders


def _robot_extras(data: Mapping[str, Any], ids: list[int]) -> dict[int, tuple[int, dict]]:
    robots = data.get("robots", [])
    if robots is None:
        robots = []
    if not isinstance(robots, list):
        raise ExpansionError(
            [f"robots: expected a list of per-robot entries (got {type(robots).__name__})"]
        )
    out: dict[int, tuple[int, dict]] = {}
    for k, r in enumerate(robots):
        if not isinstance(r, Mapping):
            raise ExpansionError([f"robots[{k}]: expected a mapping with 'id' (got {r!r})"])
        bad = [
            _unknown(key, ROBOT_EXTRA_KEYS, f"robots[{k}]")
            for key in r
            if key not in ROBOT_EXTRA_KEYS
        ]
        if bad:
            raise ExpansionError(bad)
        rid = r.get("id")
        if rid is None:
            raise ExpansionError(
                [f"robots[{k}].id: required (which robot of the formation this entry is for)"]
            )
        if rid not in ids:
            raise ExpansionError(
                [
                    f"robots[{k}].id: no robot {rid!r} in the formation; expected one of {ids[:20]}"
                    + (" ..." if len(ids) > 20 else "")
                ]
            )
        if rid in out:
            raise ExpansionError(
                [f"robots[{k}].id: robot {rid} has two entries (also robots[{out[rid][0]}])"]
            )
        out[rid] = (k, dict(r))
    return out


def _check_follow_override(
    k: int, rid: int, recs: Any, slots: np.ndarray, index: dict[int, int]
) -> list[dict]:
    """Complete (or check) explicit follow records of a robot against the shape."""
    if not isinstance(recs, list):
        raise ExpansionError(
            [f"robots[{k}].follow: expected a list of leader records (got {recs!r})"]
        )
    out = []
    me = slots[index[rid]]
    for j, rec in enumerate(recs):
        where = f"robots[{k}].follow[{j}]"
        if _is_int(rec):
            rec = {"robot": rec}
        if not isinstance(rec, Mapping):
            raise ExpansionError([f"{where}: expected {{robot: id}} (got {rec!r})"])
        rec = dict(rec)
        leader = rec.get("robot")
        if not _is_int(leader) or leader not in index:
            raise ExpansionError(
                [f"{where}.robot: unknown robot id {leader!r}; expected one of {list(index)[:20]}"]
            )
        d, a = offset_of(me, slots[index[leader]])
        given_d, given_a = rec.get("distance"), rec.get("angle")
        if given_d is None and given_a is None:
            rec["distance"], rec["angle"] = d, a
        elif given_d is None or given_a is None:
            raise ExpansionError([f"{where}: give both 'distance' and 'angle', or neither"])
        else:
            if not (_is_num(given_d) and _is_num(given_a)):
                raise ExpansionError([f"{where}: distance and angle must be numbers"])
            g = math.radians(given_a)
            want = slots[index[leader]] + given_d * np.array([math.cos(g), math.sin(g)])
            err = float(np.hypot(*(want - me)))
            if err > TOL_DISTANCE:
                raise ExpansionError(
                    [
                        f"{where}: distance {given_d} m at angle {given_a} deg puts robot {rid} "
                        f"{err:.3g} m from its slot; the shape wants distance {d} m, angle {a} deg"
                    ]
                )
        out.append(rec)
    return out


def _expand_paths(robots: list[dict], where: dict[int, str]) -> None:
    for r in robots:
        p = r.get("path")
        if isinstance(p, Mapping) and "template" in p:
            pose = r.get("pose", (0.0, 0.0, 0.0))
            try:
                start = tuple(float(v) for v in pose)
                if len(start) != 3:
                    raise ValueError
            except (TypeError, ValueError):
                raise ExpansionError(
                    [
                        f"{where.get(r.get('id'), 'robots')}.pose: expected [x, y, heading] "
                        f"(got {pose!r})"
                    ]
                ) from None
            try:
                r["path"] = expand_path(p, start)
            except TemplateError as exc:
                field = f".{exc.field}" if exc.field else ""
                raise ExpansionError(
                    [f"{where.get(r.get('id'), 'robots')}.path{field}: {exc}"]
                ) from None


def expand_scenario(data: Mapping[str, Any]) -> dict[str, Any]:
    """Return a plain-model mapping: templates expanded, the input left untouched.

    Raises :class:`ExpansionError` (lines ``field.path: message``).
    """
    data = copy.deepcopy(dict(data))
    form = data.get("formation")
    shape_mode = isinstance(form, Mapping) and ("template" in form or "follow" in data)
    if not shape_mode:
        if "follow" in data:
            raise ExpansionError(
                ["follow: a follow-graph section needs a 'formation' section (template or slots)"]
            )
        robots = data.get("robots")
        if isinstance(robots, list):
            where = {}
            for k, r in enumerate(robots):
                if isinstance(r, Mapping):
                    where.setdefault(r.get("id"), f"robots[{k}]")
            good = [r for r in robots if isinstance(r, dict)]
            _expand_paths(good, where)
        return data

    assert isinstance(form, Mapping)
    slots, explicit_ids = _shape(form)
    n = len(slots)
    if n == 0:
        raise ExpansionError(["formation: the shape has no robots"])
    ids = _ids(form, n, explicit_ids)
    index = {rid: k for k, rid in enumerate(ids)}
    leaders = _graph(data.get("follow"), slots, ids)
    origin = form.get("origin", [0.0, 0.0])
    if not (
        isinstance(origin, list | tuple) and len(origin) == 2 and all(_is_num(v) for v in origin)
    ):
        raise ExpansionError([f"formation.origin: expected [x, y] in metres (got {origin!r})"])
    for key in ("heading", "jitter", "heading_jitter"):
        v = form.get(key, 0.0)
        if not _is_num(v) or (key != "heading" and v < 0):
            want = "a finite number" if key == "heading" else "a number >= 0"
            raise ExpansionError([f"formation.{key}: expected {want} (got {v!r})"])
    seed = form.get("jitter_seed", 0)
    if not _is_int(seed) or seed < 0:
        raise ExpansionError([f"formation.jitter_seed: expected an integer >= 0 (got {seed!r})"])
    poses = initial_poses(
        slots,
        origin,
        float(form.get("heading", 0.0)),
        jitter=float(form.get("jitter", 0.0)),
        heading_jitter=float(form.get("heading_jitter", 0.0)),
        seed=seed,
    )
    recs = follow_records(slots, leaders, ids)
    extras = _robot_extras(data, ids)
    robots: list[dict] = []
    where: dict[int, str] = {}
    for k, rid in enumerate(ids):
        robot: dict[str, Any] = {"id": rid, "pose": list(poses[k]), "follow": recs[k]}
        if rid in extras:
            pos, extra = extras[rid]
            where[rid] = f"robots[{pos}]"
            for key, v in extra.items():
                if key == "follow":
                    robot["follow"] = _check_follow_override(pos, rid, v, slots, index)
                elif key != "id":
                    robot[key] = v
        robots.append(robot)
    _expand_paths(robots, where)
    # The model derives the shape from the follow records when there is one group
    # leader; write the slots only when they say more (given one by one, or several
    # group leaders whose relative placement the records do not fix).
    heads = sum(1 for r in robots if not r["follow"])
    if explicit_ids is not None or heads > 1:
        centred = slots - slots.mean(axis=0)
        data["formation"] = {
            "slots": {
                rid: [float(round(x, 9)), float(round(y, 9))]
                for rid, (x, y) in zip(ids, centred, strict=True)
            }
        }
    else:
        data.pop("formation", None)
    data.pop("follow", None)
    data["robots"] = robots
    return data


def thesis_scenario(
    group: str,
    path: str,
    *,
    follow: str | Mapping[str, Any] = "nearest",
    mode: str = "speed-time",
    dt: float = 0.1,
    name: str | None = None,
    **sections: Any,
) -> dict[str, Any]:
    """A template-form scenario mapping for one of the thesis' groups on one of its paths.

    ``group`` is "A", "B" or "C" (:data:`~.templates.THESIS_GROUPS`), ``path`` is "1",
    "L" or "8" (:data:`~.paths.THESIS_PATHS`); ``follow`` a follow template name or a
    ``follow:`` section (e.g. ``{"edges": ...}``). ``steps`` is set so the run ends just
    before the leader reaches the end of its path (a stopped leader has no direction
    of motion for the metric). Extra keyword arguments are top-level sections
    (``sensing={...}``, ``communication={...}``) merged in as given.
    """
    g, p = str(group).upper(), str(path).upper()
    if g not in THESIS_GROUPS:
        raise ExpansionError([f"group: expected one of {', '.join(THESIS_GROUPS)}, got {group!r}"])
    if p not in THESIS_PATHS:
        raise ExpansionError([f"path: expected one of {', '.join(THESIS_PATHS)}, got {path!r}"])
    spec = dict(THESIS_PATHS[p], mode=mode)
    expanded = expand_path(spec, (0.0, 0.0, 0.0))
    steps = max(1, int(path_duration(expanded, (0.0, 0.0, 0.0)) / dt) - 10)
    data: dict[str, Any] = {
        "schema_version": 1,
        "name": name or f"group{g}_{p}",
        "simulation": {"dt": dt, "steps": steps, "seed": 0},
        "formation": dict(THESIS_GROUPS[g]),
        "follow": {"template": follow} if isinstance(follow, str) else dict(follow),
        "robots": [{"id": 0, "path": spec}],
    }
    for key, value in sections.items():
        if isinstance(value, Mapping) and isinstance(data.get(key), dict):
            data[key] = {**data[key], **value}
        else:
            data[key] = value
    return data
