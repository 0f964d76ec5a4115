"""Paths for group leaders: the thesis' "1", "L" and "8", turns and waypoint lists.

API summary
-----------
Every builder returns a plain mapping for a robot's ``path`` field in one of the three
goal modes (``mode``: ``"speed-time"``, ``"position-time"``, ``"position-speed"``).
Position modes need the leader's start pose ``start = (x, y, heading_deg)`` because
their segments are world points; arcs become chords of at most ``arc_step`` degrees.
Lengths in metres, speeds in m/s, angles in degrees (+ = left / counter-clockwise)::

    straight(length, speed=0.3, *, mode="speed-time", start=(0, 0, 0))         # "1"
    turn(before, after, angle=90, radius=2, speed=0.3, *, mode=..., start=...)
    l_path(leg1, leg2, radius=2, speed=0.3, side="left", *, mode=..., start=...)  # "L"
    figure_eight(radius, speed=0.3, *, lead_in=0, lead_out=0, mode=..., start=...)  # "8"
    waypoints(points, speed=0.3, *, mode="position-speed", times=None)
    expand_path(spec, start) -> dict    # ``{template: "L", ...}`` as written in files
    path_points(path, start, step=0.1) -> np.ndarray   # (k, 2) polyline, for drawing
    path_length(path, start) -> float
    path_duration(path, start) -> float   # seconds the leader needs

``THESIS_PATHS["1" | "L" | "8"]`` are the thesis' paths (fig. 20) as the reproductions
of chapter 5 run them (``robosquad reproduce``; ``thesis_scenario``): "1" 24 m; "L" 10 m
arms with a left corner of radius 3 m; "8" loops of radius 5 m with 1 m lead-in and
lead-out; all at :data:`THESIS_LEADER_SPEED`. (The shipped group examples size their
own paths, more gently, in their files.)

Templates accepted by :func:`expand_path` (``template:`` key, case-insensitive):
``"1"``/``straight``/``line``, ``"L"``, ``turn``, ``"8"``/``eight``/``figure-eight``,
``waypoints``. The figure eight starts at its crossing point, loops left first, then
right, and ends where it began with the initial heading.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .model import PATH_MODES
from .templates import TemplateError
from .templates import round_nm as _r

__all__ = [
    "MODES",
    "THESIS_LEADER_SPEED",
    "THESIS_PATHS",
    "PATH_TEMPLATES",
    "expand_path",
    "figure_eight",
    "l_path",
    "path_duration",
    "path_length",
    "path_points",
    "straight",
    "turn",
    "waypoints",
]

MODES = PATH_MODES
Pose = Sequence[float]
#: the finest chord of an arc, degrees (a 360-degree arc becomes at most 36,000 chords)
MIN_ARC_STEP = 0.01
#: the most points :func:`path_points` returns; longer paths are sampled more coarsely
MAX_PATH_POINTS = 100_000


def _pos(name: str, v: Any, *, allow_zero: bool = False) -> float:
    ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
    if not ok or v < 0 or (v == 0 and not allow_zero):
        want = "a number >= 0" if allow_zero else "a positive number"
        raise TemplateError(name, f"expected {want}, got {v!r}")
    return float(v)


def _num(name: str, v: Any) -> float:
    if not (isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)):
        raise TemplateError(name, f"expected a finite number, got {v!r}")
    return float(v)


def _mode(mode: str) -> str:
    if mode not in MODES:
        raise TemplateError("mode", f"expected one of {', '.join(MODES)}, got {mode!r}")
    return mode


# Internal representation: a list of primitives (length m, signed turn deg); length 0
# with a turn would be a turn in place, which no template produces.
Prim = tuple[float, float]


def _render(
    prims: list[Prim], speed: float, mode: str, start: Pose, arc_step: float
) -> dict[str, Any]:
    mode = _mode(mode)
    speed = _pos("speed", speed)
    if mode == "speed-time":
        segs = []
        for length, ang in prims:
            if length <= 0:
                continue
            dur = length / speed
            seg: dict[str, Any] = {"speed": _r(speed), "duration": _r(dur)}
            if ang:
                seg["turn_rate"] = _r(ang / dur)
            segs.append(seg)
        return {"mode": mode, "segments": segs}
    pts = _points_of(prims, start, arc_step)
    segs = []
    prev = np.asarray(start[:2], dtype=float)
    for p in pts:
        d = float(np.hypot(*(p - prev)))
        if d < 1e-9:
            continue
        if mode == "position-speed":
            segs.append({"to": [_r(p[0]), _r(p[1])], "speed": _r(speed)})
        else:
            segs.append({"to": [_r(p[0]), _r(p[1])], "time": _r(d / speed)})
        prev = p
    return {"mode": mode, "segments": segs}


def _arc_step(v: Any) -> float:
    step = _pos("arc_step", v)
    if not MIN_ARC_STEP <= step <= 180.0:
        raise TemplateError(
            "arc_step", f"expected {MIN_ARC_STEP} to 180 degrees per chord, got {v!r}"
        )
    return step


def _points_of(prims: list[Prim], start: Pose, arc_step: float) -> list[np.ndarray]:
    """Chord end points (world) for the primitives; arcs split into <= arc_step degrees."""
    arc_step = _arc_step(arc_step)
    x, y, h = float(start[0]), float(start[1]), math.radians(float(start[2]))
    out = []
    for length, ang in prims:
        if length <= 0:
            continue
        if not ang:
            x, y = x + length * math.cos(h), y + length * math.sin(h)
            out.append(np.array([x, y]))
            continue
        pieces = max(1, math.ceil(abs(ang) / arc_step))
        radius = length / math.radians(abs(ang))
        sign = 1.0 if ang > 0 else -1.0
        cx, cy = x - sign * radius * math.sin(h), y + sign * radius * math.cos(h)
        for k in range(1, pieces + 1):
            hk = h + sign * math.radians(abs(ang)) * k / pieces
            out.append(
                np.array([cx + sign * radius * math.sin(hk), cy - sign * radius * math.cos(hk)])
            )
        h += math.radians(ang)
        x, y = out[-1]
    return out


def _arc(radius: float, angle: float) -> Prim:
    return (radius * math.radians(abs(angle)), angle)


# --------------------------------------------------------------------------- builders
def straight(
    length: float,
    speed: float = 0.3,
    *,
    mode: str = "speed-time",
    start: Pose = (0, 0, 0),
    arc_step: float = 15.0,
) -> dict[str, Any]:
    """The thesis' "1": a straight line of ``length`` metres."""
    return _render([(_pos("length", length), 0.0)], speed, mode, start, arc_step)


def turn(
    before: float,
    after: float,
    angle: float = 90.0,
    radius: float = 2.0,
    speed: float = 0.3,
    *,
    mode: str = "speed-time",
    start: Pose = (0, 0, 0),
    arc_step: float = 15.0,
) -> dict[str, Any]:
    """Straight ``before`` m, an arc of ``angle`` deg (+ left), straight ``after`` m."""
    before = _pos("before", before, allow_zero=True)
    after = _pos("after", after, allow_zero=True)
    angle = _num("angle", angle)
    if not -360.0 <= angle <= 360.0 or angle == 0:
        raise TemplateError(
            "angle", f"expected a non-zero turn within +-360 degrees, got {angle!r}"
        )
    radius = _pos("radius", radius)
    return _render([(before, 0.0), _arc(radius, angle), (after, 0.0)], speed, mode, start, arc_step)


def l_path(
    leg1: float,
    leg2: float,
    radius: float = 2.0,
    speed: float = 0.3,
    side: str = "left",
    *,
    mode: str = "speed-time",
    start: Pose = (0, 0, 0),
    arc_step: float = 15.0,
) -> dict[str, Any]:
    """The thesis' "L": straight, a 90-degree turn to ``side``, straight.

    ``leg1``/``leg2`` are the lengths of the two arms measured to the corner of the L
    (the arc of ``radius`` rounds the corner), so both must be at least ``radius``.
    """
    leg1, leg2, radius = _pos("leg1", leg1), _pos("leg2", leg2), _pos("radius", radius)
    if side not in ("left", "right"):
        raise TemplateError("side", f"expected 'left' or 'right', got {side!r}")
    if leg1 < radius or leg2 < radius:
        raise TemplateError(
            "radius", f"radius {radius} m is longer than a leg of the L ({leg1}, {leg2})"
        )
    ang = 90.0 if side == "left" else -90.0
    return turn(
        leg1 - radius, leg2 - radius, ang, radius, speed, mode=mode, start=start, arc_step=arc_step
    )


def figure_eight(
    radius: float,
    speed: float = 0.3,
    *,
    lead_in: float = 0.0,
    lead_out: float = 0.0,
    mode: str = "speed-time",
    start: Pose = (0, 0, 0),
    arc_step: float = 15.0,
) -> dict[str, Any]:
    """The thesis' "8": a full left circle then a full right circle, both of ``radius``."""
    radius = _pos("radius", radius)
    prims = [
        (_pos("lead_in", lead_in, allow_zero=True), 0.0),
        _arc(radius, 360.0),
        _arc(radius, -360.0),
        (_pos("lead_out", lead_out, allow_zero=True), 0.0),
    ]
    return _render(prims, speed, mode, start, arc_step)


def waypoints(
    points: Sequence[Sequence[float]],
    speed: float = 0.3,
    *,
    mode: str = "position-speed",
    times: Sequence[float] | None = None,
) -> dict[str, Any]:
    """Visit world ``points`` in order: at ``speed`` (position-speed) or within ``times``
    (position-time; default: each leg's length / speed from the previous point)."""
    mode = _mode(mode)
    if mode == "speed-time":
        raise TemplateError(
            "mode", "waypoints need a position mode (position-speed or position-time)"
        )
    if not isinstance(points, Sequence) or isinstance(points, str) or len(points) == 0:
        raise TemplateError("points", f"expected a non-empty list of [x, y] points, got {points!r}")
    pts = []
    for k, p in enumerate(points):
        if not (isinstance(p, Sequence) and not isinstance(p, str) and len(p) == 2):
            raise TemplateError(f"points[{k}]", f"expected [x, y], got {p!r}")
        pts.append((_num(f"points[{k}]", p[0]), _num(f"points[{k}]", p[1])))
    speed = _pos("speed", speed)
    if mode == "position-speed":
        return {"mode": mode, "segments": [{"to": list(p), "speed": speed} for p in pts]}
    if times is None:
        times = [1.0] + [math.dist(a, b) / speed for a, b in zip(pts, pts[1:], strict=False)]
        times = [max(t, 1e-3) for t in times]
    if not isinstance(times, list | tuple) or len(times) != len(pts):
        got = len(times) if isinstance(times, list | tuple) else repr(times)
        raise TemplateError("times", f"expected {len(pts)} times (one per point), got {got}")
    return {
        "mode": mode,
        "segments": [
            {"to": list(p), "time": _pos(f"times[{k}]", t)}
            for k, (p, t) in enumerate(zip(pts, times, strict=True))
        ],
    }


# --------------------------------------------------------------------------- file syntax
PATH_TEMPLATES = {
    "1": ("straight", ("length",)),
    "straight": ("straight", ("length",)),
    "line": ("straight", ("length",)),
    "l": ("l", ("leg1", "leg2", "radius", "side")),
    "turn": ("turn", ("before", "after", "angle", "radius")),
    "8": ("eight", ("radius", "lead_in", "lead_out")),
    "eight": ("eight", ("radius", "lead_in", "lead_out")),
    "figure-eight": ("eight", ("radius", "lead_in", "lead_out")),
    "waypoints": ("waypoints", ("points", "times")),
}
_COMMON = ("template", "mode", "speed", "arc_step")

#: The group leader's speed in the reproductions of chapter 5, m/s.
THESIS_LEADER_SPEED = 0.4
#: The thesis' paths (fig. 20) as ``path:`` template sections, sized for groups A-C: the
#: one catalogue behind ``thesis_scenario`` and ``robosquad reproduce``.
THESIS_PATHS: dict[str, dict[str, Any]] = {
    "1": {"template": "1", "length": 24.0, "speed": THESIS_LEADER_SPEED},
    "L": {
        "template": "L", "leg1": 10.0, "leg2": 10.0, "radius": 3.0, "side": "left",
        "speed": THESIS_LEADER_SPEED,
    },
    "8": {
        "template": "8", "radius": 5.0, "lead_in": 1.0, "lead_out": 1.0,
        "speed": THESIS_LEADER_SPEED,
    },
}


def expand_path(spec: Mapping[str, Any], start: Pose = (0.0, 0.0, 0.0)) -> dict[str, Any]:
    """Expand a ``{template: ..., ...}`` path mapping into a plain model path.

    Raises :class:`TemplateError` whose ``field`` names the bad key.
    """
    import difflib

    name = str(spec.get("template", "")).strip().lower()
    if name not in PATH_TEMPLATES:
        close = difflib.get_close_matches(name, list(PATH_TEMPLATES), n=1)
        hint = f"; did you mean '{close[0]}'?" if close else ""
        raise TemplateError(
            "template",
            f"unknown path template {spec.get('template')!r}{hint} "
            f"(expected one of {', '.join(repr(k) for k in PATH_TEMPLATES)})",
        )
    kind, params = PATH_TEMPLATES[name]
    allowed = set(_COMMON) | set(params)
    for key in spec:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), sorted(allowed), n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise TemplateError(
                str(key),
                f"unknown key for path template '{name}'{hint} "
                f"(allowed: {', '.join(sorted(allowed))})",
            )
    kw = {k: spec[k] for k in params if k in spec}
    common: dict[str, Any] = {"speed": spec.get("speed", 0.3)}
    if "arc_step" in spec:
        common["arc_step"] = _arc_step(spec["arc_step"])
    mode = spec.get("mode", "position-speed" if kind == "waypoints" else "speed-time")
    try:
        if kind == "straight":
            if "length" not in kw:
                raise TemplateError("length", "path template '1' needs 'length' (m)")
            return straight(kw["length"], mode=mode, start=start, **common)
        if kind == "l":
            for need in ("leg1", "leg2"):
                if need not in kw:
                    raise TemplateError(need, f"path template 'L' needs '{need}' (m)")
            return l_path(mode=mode, start=start, **kw, **common)
        if kind == "turn":
            for need in ("before", "after"):
                if need not in kw:
                    raise TemplateError(need, f"path template 'turn' needs '{need}' (m)")
            return turn(mode=mode, start=start, **kw, **common)
        if kind == "eight":
            if "radius" not in kw:
                raise TemplateError("radius", "path template '8' needs 'radius' (m)")
            return figure_eight(mode=mode, start=start, **kw, **common)
        common.pop("arc_step", None)
        if "points" not in kw:
            raise TemplateError("points", "path template 'waypoints' needs 'points'")
        return waypoints(kw["points"], mode=mode, times=kw.get("times"), **common)
    except TypeError as exc:  # pragma: no cover - defensive
        raise TemplateError("", str(exc)) from None


# --------------------------------------------------------------------------- geometry
def _get(obj: Any, key: str, default: Any = None) -> Any:
    if isinstance(obj, Mapping):
        return obj.get(key, default)
    return getattr(obj, key, default)


def path_points(path: Any, start: Pose, step: float = 0.1,
                until: float | None = None) -> np.ndarray:
    """The intended path as an ``(k, 2)`` polyline from ``start`` (a model path or mapping).

    Speed-time paths are integrated exactly (arcs sampled every ``step`` metres);
    position paths are the straight legs between their points. ``until`` (seconds, e.g.
    the run's length) ends a speed-time path where the leader is at that time. An arc
    that turns more than once round is drawn once round (its later turns lie on the
    same circle), so the points depend on the path's shape and the run, never on how
    long a segment lasts; at most :data:`MAX_PATH_POINTS` points come back (longer
    paths are sampled more coarsely), so that drawing any valid path is bounded.
    """
    mode = _get(path, "mode")
    x, y, h = float(start[0]), float(start[1]), math.radians(float(start[2]))
    pts = [(x, y)]
    segments = list(_get(path, "segments"))
    if mode != "speed-time":
        for seg in segments:
            to = _get(seg, "to")
            pts.append((float(to[0]), float(to[1])))
        return np.asarray(pts, dtype=float)
    left = math.inf if until is None else max(0.0, float(until))
    pieces = []  # (speed, turn rate rad/s, seconds run, seconds drawn)
    for seg in segments:
        if left <= 0:
            break
        v = float(_get(seg, "speed"))
        w = math.radians(float(_get(seg, "turn_rate") or 0.0))
        dur = min(float(_get(seg, "duration")), left)
        left -= dur
        drawn = dur if abs(w) < 1e-12 else min(dur, 2 * math.pi / abs(w))
        pieces.append((v, w, dur, drawn))
    wanted = sum(math.ceil(abs(v) * d / step) if abs(w) >= 1e-12 else 1
                 for v, w, _, d in pieces)
    if wanted > MAX_PATH_POINTS - 1 - 2 * len(pieces):
        step *= wanted / max(1, MAX_PATH_POINTS - 1 - 2 * len(pieces))

    def advance(x: float, y: float, h: float, v: float, w: float,
                t: float) -> tuple[float, float, float]:
        if abs(w) < 1e-12:
            return x + v * t * math.cos(h), y + v * t * math.sin(h), h
        return (x + v / w * (math.sin(h + w * t) - math.sin(h)),
                y - v / w * (math.cos(h + w * t) - math.cos(h)), h + w * t)

    for v, w, dur, drawn in pieces:
        n = max(1, math.ceil(abs(v) * drawn / step)) if abs(w) >= 1e-12 else 1
        x0, y0, h0 = x, y, h
        for k in range(1, n + 1):
            x, y, _ = advance(x0, y0, h0, v, w, drawn * k / n)
            pts.append((x, y))
        x, y, h = advance(x0, y0, h0, v, w, dur)  # the exact end, after every turn
        if drawn < dur:
            pts.append((x, y))
    return np.asarray(pts, dtype=float)


def path_length(path: Any, start: Pose) -> float:
    pts = path_points(path, start)
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())


def path_duration(path: Any, start: Pose) -> float:
    """Seconds the leader needs for a model path (position-speed: length / speed)."""
    mode = _get(path, "mode")
    segs = list(_get(path, "segments"))
    if mode == "speed-time":
        return float(sum(float(_get(s, "duration")) for s in segs))
    if mode == "position-time":
        return float(sum(float(_get(s, "time")) for s in segs))
    pts = path_points(path, start)
    legs = np.hypot(*np.diff(pts, axis=0).T)
    return float(sum(leg / float(_get(s, "speed")) for leg, s in zip(legs, segs, strict=True)))
