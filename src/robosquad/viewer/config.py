"""Viewer configuration: themes, drawing area and defaults.

Read from a YAML file (``robosquad view SCENARIO --config viewer.yaml``), whose
keys may sit at the top level or under a ``viewer:`` key. Unknown keys are errors.
"""

from __future__ import annotations

import os
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ..scenario.loader import ScenarioError, describe_errors, read_yaml

Colour = Annotated[str, Field(pattern=r"^#(?:[0-9a-fA-F]{3}|[0-9a-fA-F]{6}|[0-9a-fA-F]{8})$")]


class Theme(BaseModel):
    """Colours of the drawing (CSS hex: #rgb, #rrggbb or #rrggbbaa)."""

    model_config = ConfigDict(extra="forbid")

    background: Colour
    grid: Colour
    robot: Colour
    leader: Colour
    selected: Colour
    obstacle: Colour
    path: Colour
    text: Colour
    edge: Colour
    occluded: Colour
    formation_force: Colour
    goal_force: Colour
    avoid_force: Colour
    escape_force: Colour
    total_force: Colour
    desired_point: Colour
    predicted_point: Colour
    sensor_range: Colour
    chart: Colour
    #: followers' colours by group, when a scenario has several group leaders
    groups: list[Colour] = Field(default_factory=lambda: list(GROUP_COLOURS), min_length=1)


GROUP_COLOURS = ("#2b6cb0", "#2f855a", "#805ad5", "#b7791f", "#00838f", "#c53030",
                 "#4c51bf", "#718096")
COLOUR = Theme(
    background="#f7f7f2",
    grid="#e2e2da",
    robot="#2b6cb0",
    leader="#c05621",
    selected="#d69e2e",
    obstacle="#4a5568",
    path="#90cdf4",
    text="#1a202c",
    edge="#718096",
    occluded="#e53e3e",
    formation_force="#2f855a",
    goal_force="#805ad5",
    avoid_force="#e53e3e",
    escape_force="#dd6b20",
    total_force="#1a202c",
    desired_point="#38a169",
    predicted_point="#d53f8c",
    sensor_range="#a0aec0",
    chart="#2b6cb0",
)
MONO = Theme(
    background="#ffffff",
    grid="#eeeeee",
    robot="#000000",
    leader="#000000",
    selected="#000000",
    obstacle="#555555",
    path="#aaaaaa",
    text="#000000",
    edge="#777777",
    occluded="#000000",
    formation_force="#000000",
    goal_force="#444444",
    avoid_force="#666666",
    escape_force="#888888",
    total_force="#000000",
    desired_point="#000000",
    predicted_point="#555555",
    sensor_range="#bbbbbb",
    chart="#000000",
    groups=["#000000", "#666666", "#999999", "#333333"],
)


class ViewerConfig(BaseModel):
    """Everything the page lets you configure ahead of time."""

    model_config = ConfigDict(extra="forbid")

    theme: Literal["colour", "mono"] = Field("colour", description="theme at start")
    colour: Theme = Field(default_factory=lambda: COLOUR.model_copy())
    mono: Theme = Field(default_factory=lambda: MONO.model_copy())
    zoom_step: float = Field(1.25, gt=1.0, le=10.0, description="scale factor of one zoom click")
    pan_step: float = Field(80.0, gt=0, le=10_000, description="pixels panned by an arrow key")
    speed: float | None = Field(
        20.0, gt=0, le=100_000, description="steps per second at start; null = as fast as it goes"
    )
    max_fps: float = Field(60.0, ge=1, le=240, description="most frames per second sent to a page")
    force_scale: float = Field(0.04, gt=0, le=100, description="debug arrows: metres per newton")
    path_points: int = Field(60_000, ge=100, le=2_000_000, description="path samples kept in all")
    chart_points: int = Field(600, ge=10, le=100_000, description="samples in the error chart")
    metrics_hz: float = Field(
        10.0, ge=0.5, le=60, description="most metrics-panel messages per second to a page"
    )
    show_paths: bool = False
    debug: bool = False
    show_ids: bool = True

    @field_validator("colour", "mono", mode="before")
    @classmethod
    def _partial_theme(cls, v, info):
        """A theme in a file may name only the colours it changes."""
        if isinstance(v, dict):
            base = (COLOUR if info.field_name == "colour" else MONO).model_dump()
            base.update(v)
            return base
        return v


def load_viewer_config(path: str | os.PathLike[str] | None) -> ViewerConfig:
    if path is None:
        return ViewerConfig()
    data = read_yaml(path)
    if isinstance(data, dict) and set(data) == {"viewer"}:
        data = data["viewer"]
    if data is None:
        return ViewerConfig()
    if not isinstance(data, dict):
        raise ScenarioError(str(path), ["expected a mapping of viewer settings"])
    try:
        return ViewerConfig.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(str(path), describe_errors(exc, ViewerConfig)) from None
