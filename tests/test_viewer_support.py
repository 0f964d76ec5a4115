"""Shared helpers of the viewer and export tests (no tests here)."""

from __future__ import annotations

import contextlib
from pathlib import Path

import yaml

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
ARTIFACTS = Path(__file__).resolve().parent.parent / "test-artifacts"


def column3(name: str = "column3", steps: int = 300) -> dict:
    """Three robots in a column behind a leader that turns left, one obstacle aside."""
    return {
        "schema_version": 1,
        "name": name,
        "description": "three robots in a column",
        "simulation": {"dt": 0.1, "steps": steps, "seed": 1},
        "world": {
            "bounds": [-3, -4, 12, 8],
            "obstacles": [{"ngon": {"center": [5.0, 2.5], "radius": 0.6, "sides": 6}}],
        },
        "robots": [
            {
                "id": 0,
                "pose": [0, 0, 0],
                "path": {
                    "mode": "speed-time",
                    "segments": [
                        {"speed": 0.3, "duration": 10},
                        {"speed": 0.3, "turn_rate": 9, "duration": 10},
                        {"speed": 0.3, "duration": 20},
                    ],
                },
            },
            {"id": 1, "pose": [-1, 0, 0], "follow": [{"robot": 0, "distance": 1.0, "angle": 180}]},
            {"id": 2, "pose": [-2, 0, 0], "follow": [{"robot": 1, "distance": 1.0, "angle": 180}]},
        ],
    }


def grid(rows: int = 25, cols: int = 40, name: str = "grid1000") -> dict:
    """rows x cols robots (1,000 by default): a leader in the middle of the front row,
    the front row follows outwards from it, every other robot follows the one ahead."""
    ids = {(r, c): r * cols + c for r in range(rows) for c in range(cols)}
    mid = cols // 2
    robots = []
    for (r, c), i in ids.items():
        rb: dict = {"id": i, "pose": [-1.0 * r, 1.0 * (c - mid), 0.0]}
        if r == 0 and c == mid:
            rb["path"] = {
                "mode": "speed-time",
                "segments": [
                    {"speed": 0.3, "duration": 20},
                    {"speed": 0.3, "turn_rate": 4, "duration": 40},
                    {"speed": 0.3, "duration": 100},
                ],
            }
        elif r == 0:
            toward = c + 1 if c < mid else c - 1
            rb["follow"] = [
                {"robot": ids[(0, toward)], "distance": 1.0, "angle": 90 if c > mid else -90}
            ]
        else:
            rb["follow"] = [{"robot": ids[(r - 1, c)], "distance": 1.0, "angle": 180}]
        robots.append(rb)
    return {
        "schema_version": 1,
        "name": name,
        "description": f"{rows * cols} robots in a {rows} x {cols} grid",
        "simulation": {"dt": 0.1, "steps": 1600, "seed": 0},
        "robots": robots,
    }


def write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


@contextlib.contextmanager
def chromium(viewport=(1280, 800)):
    """A Playwright page in Debian's chromium; fails (never skips) if it is missing."""
    assert Path(CHROMIUM).exists(), (
        f"{CHROMIUM} is missing: install it with `apt-get install -y chromium` (`make test` does)"
    )
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
            page.errors = []
            page.on("pageerror", lambda e: page.errors.append(str(e)))
            yield page
        finally:
            browser.close()
