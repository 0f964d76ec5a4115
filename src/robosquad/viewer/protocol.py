"""Wire protocol between the viewer page and the server.

Page -> server: small JSON text messages, each validated by :data:`ClientMessage`
(a pydantic discriminated union on ``type``; unknown types or fields, wrong types,
out-of-range values and anything over :data:`MAX_MESSAGE_BYTES` get an ``error``
reply). Server -> page: JSON text messages for everything but the per-frame state,
which travels as one little-endian binary frame (:func:`encode_frame`).
"""

from __future__ import annotations

import functools
import operator
import struct
from typing import Annotated, Any, Literal, get_args

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

from ..scenario.model import PATH_MODES, SWITCH_NAMES
from ..scenario.noise import NOISE, NOISE_FIELDS  # noqa: F401 (BEHAVIORS: protocol API)

MAX_MESSAGE_BYTES = 16 * 1024
MAX_STEP = 10_000
MAX_SPEED = 100_000.0
SWITCHES = SWITCH_NAMES
NOISE_LEVELS = NOISE_FIELDS  # the scenario's noise fields, in its units
NoiseName = Literal[NOISE_LEVELS]  # type: ignore[valid-type]
Level = Annotated[float, Field(ge=0.0, le=10.0, allow_inf_nan=False)]
RobotId = Annotated[int, Field(ge=0, le=2**31)]


class _Msg(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Start(_Msg):
    type: Literal["start"]


class Pause(_Msg):
    type: Literal["pause"]


class Step(_Msg):
    type: Literal["step"]
    n: int = Field(1, ge=1, le=MAX_STEP)


class Reset(_Msg):
    type: Literal["reset"]
    seed: int | None = Field(None, ge=0, le=2**63 - 1)


class Speed(_Msg):
    """Steps per second; ``null`` runs as fast as the machine allows."""

    type: Literal["speed"]
    steps_per_second: float | None = Field(..., gt=0.0, le=MAX_SPEED, allow_inf_nan=False)


class Switch(_Msg):
    """Turn a switch on/off for the given robot ids (all robots when ``robots`` is null)."""

    type: Literal["switch"]
    name: Literal[SWITCHES]  # type: ignore[valid-type]
    on: bool
    robots: list[RobotId] | None = Field(None, max_length=100_000)


class Noise(_Msg):
    type: Literal["noise"]
    levels: dict[NoiseName, Level] = Field(min_length=1)


class ApplyEvent(_Msg):
    """Apply a scenario event now (``{"fail": {"robots": [4]}}``, docs/scenario.md
    "Events"); the engine validates it and names the field of a bad one."""

    type: Literal["event"]
    event: dict[str, Any] = Field(min_length=1, max_length=2)


class Debug(_Msg):
    """Whether this page's frames carry the debug arrays (forces, points, visibility)."""

    type: Literal["debug"]
    on: bool


class Select(_Msg):
    """Ask for a live detail message about one robot (null: none)."""

    type: Literal["select"]
    robot: RobotId | None


class Load(_Msg):
    """Load a shipped example by name, or the command-line scenario (``name`` = ``""``)."""

    type: Literal["load"]
    name: str = Field(max_length=200)


class Ack(_Msg):
    """The page has drawn the last frame: the server may send the next one."""

    type: Literal["ack"]


class Hello(_Msg):
    type: Literal["hello"]


# ----------------------------------------------------------------------------- editor
FieldPath = Annotated[str, Field(min_length=1, max_length=300)]
Coord = Annotated[float, Field(allow_inf_nan=False, ge=-1e6, le=1e6)]


class EditOp(_Msg):
    """One change of the draft: ``set`` a value at a field path, ``delete`` it, or
    ``insert`` into a list (``robots[3]``; a list's own path appends)."""

    op: Literal["set", "delete", "insert"]
    path: FieldPath
    value: Any = None


class Edit(_Msg):
    """Changes applied together, or not at all."""

    type: Literal["edit"]
    ops: list[EditOp] = Field(min_length=1, max_length=500)


class EditGet(_Msg):
    """Ask for the editor's set-up (schema, templates) and the draft."""

    type: Literal["edit_get"]


class EditOpen(_Msg):
    """Open a draft: the running scenario, an empty one, a shipped example, the
    command-line scenario or a YAML file under the workspace (by relative name)."""

    type: Literal["edit_open"]
    source: Literal["current", "empty", "example", "cli", "file"]
    name: str = Field("", max_length=500)


class EditPath(_Msg):
    """A group leader's path through drawn points (none: remove the path)."""

    type: Literal["edit_path"]
    robot: int = Field(ge=0, le=2**31)
    mode: Literal[PATH_MODES]  # type: ignore[valid-type]
    speed: float = Field(gt=0, le=100, allow_inf_nan=False)
    points: list[tuple[Coord, Coord]] = Field(max_length=1000)


class EditTemplate(_Msg):
    """Place the robots as a formation template linked by a follow-graph template."""

    type: Literal["edit_template"]
    formation: str = Field(max_length=50)
    follow: str = Field(max_length=50)
    spacing: float = Field(gt=0, le=1000, allow_inf_nan=False)
    count: int | None = Field(None, ge=1, le=10_000)


class EditSave(_Msg):
    """Save the draft as YAML under the workspace (a relative file name)."""

    type: Literal["edit_save"]
    path: str = Field(max_length=500)
    overwrite: bool = False


class EditRun(_Msg):
    """Replace the live simulation by the draft."""

    type: Literal["edit_run"]


class EditFiles(_Msg):
    """List the YAML files under the workspace."""

    type: Literal["edit_files"]


EDIT_MESSAGES = (Edit, EditGet, EditOpen, EditPath, EditTemplate, EditSave, EditRun, EditFiles)

#: every message a page may send
MESSAGES = (
    Start, Pause, Step, Reset, Speed, Switch, Noise, ApplyEvent, Debug, Select, Load, Ack,
    Hello,
    *EDIT_MESSAGES,
)
#: their ``type`` tags, in the same order
MESSAGE_TYPES = tuple(get_args(m.model_fields["type"].annotation)[0] for m in MESSAGES)

ClientMessage = TypeAdapter(
    Annotated[functools.reduce(operator.or_, MESSAGES), Field(discriminator="type")]
)


def parse_message(raw: str | bytes | None) -> tuple[BaseModel | None, str | None]:
    """(message, None) or (None, reason) for a raw websocket payload."""
    if raw is None:
        return None, "empty message"
    if isinstance(raw, bytes | bytearray):
        return None, "binary messages are not accepted; send JSON text"
    size = len(raw.encode("utf-8", "replace"))
    if size > MAX_MESSAGE_BYTES:
        return None, f"message too large ({size} bytes > {MAX_MESSAGE_BYTES})"
    try:
        return ClientMessage.validate_json(raw), None
    except ValueError as exc:  # pydantic.ValidationError is a ValueError
        errors = getattr(exc, "errors", None)
        if callable(errors):
            parts = []
            for e in errors()[:5]:
                loc = ".".join(str(p) for p in e.get("loc", ()))
                parts.append(f"{loc}: {e.get('msg')}" if loc else str(e.get("msg")))
            return None, "invalid message: " + "; ".join(parts)
        return None, f"invalid message: {exc}"


# ----------------------------------------------------------------------------- frames
FRAME_KIND = 1
FLAG_DEBUG = 1
FLAG_RUNNING = 2
HEADER = struct.Struct("<BBHIdfIIf")  # kind, flags, epoch, step, time, error, N, E, rate
FORCE_ORDER = ("formation", "goal", "avoid", "escape", "total")


def _pad4(b: bytes) -> bytes:
    return b + b"\0" * (-len(b) % 4)


def encode_frame(
    *,
    step: int,
    time: float,
    error: float,
    pose: np.ndarray,
    running: bool,
    rate: float,
    epoch: int = 0,
    info=None,
) -> bytes:
    """One binary frame. Layout (little-endian; every block starts 4-byte aligned):

    header ``<B kind, B flags, H epoch, I step, d time, f error, I N, I E, f steps/s>`` (32 bytes),
    ``float32[N, 3]`` pose (x, y, theta). With ``flags & 1`` (debug) follow
    ``float32[5, N, 2]`` forces in the robot frame (formation, goal, avoid, escape,
    total), ``float32[2, E, 2]`` desired and predicted points in the follower frame,
    ``uint8[E]`` leader visible, ``uint8[E]`` leader in range, ``uint8[N]`` sees a
    leader (each padded to 4 bytes).
    """
    n = int(pose.shape[0])
    e = int(info.leader_visible.shape[1]) if info is not None else 0
    flags = (FLAG_DEBUG if info is not None else 0) | (FLAG_RUNNING if running else 0)
    parts = [
        HEADER.pack(
            FRAME_KIND,
            flags,
            int(epoch) % 65536,
            int(step),
            float(time),
            float(error),
            n,
            e,
            float(rate),
        ),
        np.ascontiguousarray(pose, dtype="<f4").tobytes(),
    ]
    if info is not None:
        forces = np.stack([getattr(info, f + "_force")[0] for f in FORCE_ORDER])
        parts.append(np.ascontiguousarray(forces, dtype="<f4").tobytes())
        pts = np.stack([info.desired_point[0], info.predicted_point[0]])
        parts.append(np.ascontiguousarray(pts, dtype="<f4").tobytes())
        parts.append(_pad4(info.leader_visible[0].astype(np.uint8).tobytes()))
        parts.append(_pad4(info.leader_in_range[0].astype(np.uint8).tobytes()))
        parts.append(_pad4(info.sees_leader[0].astype(np.uint8).tobytes()))
    return b"".join(parts)


def decode_frame(buf: bytes) -> dict:
    """Inverse of :func:`encode_frame` (tests and tools)."""
    kind, flags, epoch, step, time, error, n, e, rate = HEADER.unpack_from(buf, 0)
    off = HEADER.size
    out: dict = {
        "kind": kind,
        "epoch": epoch,
        "step": step,
        "time": time,
        "error": error,
        "n": n,
        "e": e,
        "rate": rate,
        "running": bool(flags & FLAG_RUNNING),
        "debug": bool(flags & FLAG_DEBUG),
    }
    out["pose"] = np.frombuffer(buf, "<f4", n * 3, off).reshape(n, 3)
    off += n * 12
    if flags & FLAG_DEBUG:
        out["forces"] = np.frombuffer(buf, "<f4", 5 * n * 2, off).reshape(5, n, 2)
        off += 5 * n * 8
        out["points"] = np.frombuffer(buf, "<f4", 2 * e * 2, off).reshape(2, e, 2)
        off += 2 * e * 8
        for key, count in (("visible", e), ("in_range", e), ("sees", n)):
            out[key] = np.frombuffer(buf, np.uint8, count, off).astype(bool)
            off += count + (-count % 4)
    return out
