"""The scenario's basic quantities and the group leaders' path models, below both the
scenario model (:mod:`.model`, which re-exports every name here) and the events
(:mod:`.events`, whose ``path`` action takes a path), so neither imports the other.

Units and ranges as :mod:`.model` describes them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any, Final, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StrictBool,
    model_validator,
)

SCHEMA_VERSION: Final = 1

#: world coordinates (poses, goal points, obstacle vertices, bounds) lie within +-this, m
MAX_COORD: Final = 1e7
#: robot ids are below this (they are stored as 32-bit integers in outputs)
MAX_ROBOT_ID: Final = 2**31 - 1
#: the largest seed (a signed 64-bit integer: sweep stores and JSON keep it exactly)
MAX_SEED: Final = 2**63 - 1


def _not_bool(v: Any) -> Any:
    # pydantic reads True as 1 and False as 0; a file that writes a bool means no number
    if isinstance(v, bool):
        raise ValueError(f"expected a number, got {v!r}")
    return v


NoBool = BeforeValidator(_not_bool)


def AtLeast(lo: float) -> AfterValidator:  # noqa: N802 - reads as a constraint
    """A positive quantity's smallest usable value: the engine divides by it, and
    below ``lo`` the quotient overflows (checked after ``> 0``, whose message stays)."""

    def check(v: float) -> float:
        if v < lo:
            raise ValueError(f"expected a value of at least {lo:g} (got {v!r})")
        return v

    return AfterValidator(check)


PositiveFloat = Annotated[float, NoBool, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, NoBool, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[float, NoBool, Field(allow_inf_nan=False)]
#: an integer that is not a bool
Int = Annotated[int, NoBool]
#: a world coordinate, m
Coord = Annotated[Finite, Field(ge=-MAX_COORD, le=MAX_COORD)]
#: an angle in degrees (headings, follow angles); wider values lose all precision
Degrees = Annotated[Finite, Field(ge=-1e6, le=1e6)]
RobotId = Annotated[Int, Field(ge=0, le=MAX_ROBOT_ID)]
Point = tuple[Coord, Coord]
#: a control law's registered name (robosquad.controllers)
LawName = Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_.:-]+$")]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True, frozen=False)


# --------------------------------------------------------------------------- paths
class SpeedTimeSegment(_Model):
    speed: Finite = Field(ge=-1e3, le=1e3, description="linear speed, m/s")
    turn_rate: Finite = Field(0.0, ge=-1e6, le=1e6, description="angular speed, deg/s (+ = left)")
    duration: PositiveFloat = Field(le=1e8, description="s")


class PositionTimeSegment(_Model):
    to: Point = Field(description="goal point in the world frame, m")
    time: Annotated[PositiveFloat, AtLeast(1e-6)] = Field(
        le=1e8, description="time allowed for this segment, s"
    )


class PositionSpeedSegment(_Model):
    to: Point = Field(description="goal point in the world frame, m")
    speed: Annotated[PositiveFloat, AtLeast(1e-6)] = Field(le=1e3, description="cruise speed, m/s")


class SpeedTimePath(_Model):
    """Hold a linear and angular velocity for a duration, then the next segment."""

    mode: Literal["speed-time"]
    segments: list[SpeedTimeSegment] = Field(min_length=1, max_length=100_000)


class PositionTimePath(_Model):
    """Reach each point within its time, then the next one."""

    mode: Literal["position-time"]
    segments: list[PositionTimeSegment] = Field(min_length=1, max_length=100_000)


class PositionSpeedPath(_Model):
    """Reach each point at a nearly constant speed, then the next one."""

    mode: Literal["position-speed"]
    segments: list[PositionSpeedSegment] = Field(min_length=1, max_length=100_000)


class GoalSegment(_Model):
    to: Point = Field(description="goal in the world frame, m")
    speed: Annotated[PositiveFloat, AtLeast(1e-6)] = Field(le=1e3, description="cruise speed, m/s")


class SlowDown(_Model):
    """The leader waits for its group (docs/model.md, "Slowing down for the group")."""

    distance: PositiveFloat = Field(
        1.0, le=1e6, description="slow down once a follower reports more than this from its "
        "desired point (or sees none of its leaders), m")
    resume: NonNegFloat = Field(
        0.5, le=1e6, description="full speed again once every follower is within this, m")
    factor: Annotated[PositiveFloat, AtLeast(1e-3)] = Field(
        0.5, le=1.0, description="the slowed cruise speed as a fraction of the goal's speed")

    @model_validator(mode="after")
    def _hysteresis(self) -> SlowDown:
        if self.resume > self.distance:
            raise ValueError(f"resume: expected at most distance ({self.distance:g} m), "
                             f"got {self.resume:g}")
        return self


class GoalPath(_Model):
    """Reach each goal in turn along a path the leader plans itself (docs/model.md,
    "Goal-directed navigation"): around the obstacles it knows, grown by its group's
    half-width."""

    mode: Literal["goal"]
    segments: list[GoalSegment] = Field(
        min_length=1, max_length=10_000, description="goals, visited in order")
    clearance: NonNegFloat | None = Field(
        None, le=1e6, description="how far the planned path of the leader keeps from "
        "obstacles, m (null = the half-width of the group's footprint about its own centre "
        "line + margin, for a path planned for that centre line)")
    margin: NonNegFloat = Field(0.2, le=1e6, description="added to the half-width, m")
    approach: NonNegFloat = Field(
        2.0, le=1e6, description="the leader slows down in steps over this last stretch "
        "before its last goal, so that the group comes to rest there in formation, m "
        "(0 = full speed to the goal)")
    known: Literal["all", "none"] | list[int] = Field(
        "all", description="the obstacles (indices into world.obstacles) the leader knows "
        "from the start; walls are always known")
    replan: StrictBool = Field(
        True, description="replan when an obstacle seen on the way blocks it"
    )
    sight: PositiveFloat | None = Field(
        None, le=1e6, description="distance at which a robot of the leader's group sees an "
        "obstacle the leader did not know (and reports it to the leader), m (null = "
        "sensing.obstacle.range)")
    slow_down: SlowDown | None = Field(
        default_factory=SlowDown, description="wait for followers that fall behind (null = off)")
    narrow: StrictBool = Field(
        True, description="when no way fits the formation, pass the narrow part as a column "
        "(formation events: to a column before it, back after it; docs/model.md, "
        "'Narrowing')")
    frame: Literal["auto", "leader", "group"] = Field(
        "auto", description="the frame the group's followers place their slots in: each "
        "its own leader's heading (leader), or the formation frame of the group leader "
        "(group), relayed by radio, which turns at most 1 rad per 3 m the leader travels "
        "and keeps its place while the leader turns round to a replanned way that starts "
        "behind it (needs the perfect radio); auto = group for an exploring leader (known "
        "not every obstacle) with the perfect radio, else leader (docs/model.md, 'The "
        "group's frame')")


def _goal_shorthand(v: Any) -> Any:
    # `path: {goal: {to, speed}}` or `path: {goal: [{to, speed}, ...], ...}` reads as a
    # goal path, the way the mode is named in prose
    if isinstance(v, Mapping) and "goal" in v and "mode" not in v:
        rest = {k: x for k, x in v.items() if k != "goal"}
        goals = v["goal"]
        return {"mode": "goal", "segments": goals if isinstance(goals, list) else [goals],
                **rest}
    return v


Path = Annotated[
    SpeedTimePath | PositionTimePath | PositionSpeedPath | GoalPath,
    Field(discriminator="mode"),
    BeforeValidator(_goal_shorthand),
]
