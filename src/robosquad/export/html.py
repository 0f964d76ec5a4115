"""One self-contained HTML file that replays a run: play, pause, scrub, speed, paths.

The trajectory travels inside the file as base64 float32 (x, y, heading per robot
and frame); the player is a few lines of inline JavaScript drawing on a canvas.
Nothing is fetched from anywhere: the file works offline, from disk.
"""

from __future__ import annotations

import base64
import html
import json
from importlib import resources
from pathlib import Path

import numpy as np

from ..api import Result
from ..fileio import atomic_write_text
from .animate import ExportInfo, frame_indices
from .scene import scene_of

DATA_ID = "robosquad-replay"


def player_template() -> str:
    """The player page (``player.html`` beside this module) with its placeholders."""
    return (resources.files(__package__) / "player.html").read_text(encoding="utf-8")


def replay_data(result: Result, max_frames: int = 2000) -> dict:
    """The JSON document the player reads (also what tests parse back)."""
    scene = scene_of(result)
    idx = frame_indices(result.steps, max_frames)
    pose = np.ascontiguousarray(result.trajectory[idx], dtype="<f4")
    return {
        "format": "robosquad-replay/1",
        "name": result.scenario.name,
        "seed": int(result.seed),
        "dt": float(result.dt),
        "ids": [int(i) for i in result.robot_ids],
        "radii": [float(r) for r in scene.radii],
        "leaders": [bool(v) for v in scene.leaders],
        "edges": [list(e) for e in scene.edges],
        "polygons": [np.round(p, 4).tolist() for p in scene.polygons],
        "bounds": list(scene.bounds),
        # goal leaders' planned routes: the first plans, then each replan
        "routes": [{"robot": int(i), "t": float(t), "points": np.round(pts, 4).tolist()}
                   for i, t, pts in getattr(result, "routes", [])],
        "steps": [int(i) for i in idx],
        "frames": len(idx),
        "robots": int(pose.shape[1]),
        "pose": base64.b64encode(pose.tobytes()).decode("ascii"),
        "metrics": {
            "average_formation_error": result.metrics.get("average_formation_error"),
        },
    }


def export_html(
    result: Result, path, *, max_frames: int = 2000, title: str | None = None
) -> ExportInfo:
    data = replay_data(result, max_frames)
    doc = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    text = (
        player_template()
        .replace("%%TITLE%%", html.escape(title or f"robosquad replay: {data['name']}"))
        .replace("%%DATA_ID%%", DATA_ID)
        .replace("%%DATA%%", doc)
    )
    path = atomic_write_text(Path(path), text)
    return ExportInfo(path, "html", data["frames"], data["steps"])


def read_replay(path) -> dict:
    """Parse the embedded data of an exported HTML file back (pose as an array)."""
    text = Path(path).read_text(encoding="utf-8")
    start = text.index(f'<script type="application/json" id="{DATA_ID}">')
    start = text.index(">", start) + 1
    end = text.index("</script>", start)
    data = json.loads(text[start:end])
    raw = base64.b64decode(data["pose"])
    data["pose"] = np.frombuffer(raw, "<f4").reshape(data["frames"], data["robots"], 3)
    return data
