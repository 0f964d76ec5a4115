"""What the reference keeps per robot and per follow edge between ticks (its
simulation and its events both change them)."""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["EdgeState", "RobotState"]


@dataclass
class RobotState:
    x: float
    y: float
    theta: float
    v: float = 0.0
    omega: float = 0.0
    wheel_left: float = 0.0
    wheel_right: float = 0.0
    held_force: tuple[float, float] = (0.0, 0.0)  # last formation force (occlusion, 4.3.2 B)
    odometry: tuple[float, float, float] = (0.0, 0.0, 0.0)  # measured a, b, theta of last tick
    escape_side: float = 0.0  # -1 right, +1 left, 0 not escaping
    seg_index: int = 0
    seg_start: float = 0.0
    blind_ticks: int = 0  # ticks since a leader was last seen
    held_heading: float = 0.0  # compass heading when the force was held (hold-world)
    # dead-reckoned pose (x, y, heading) from the start pose and the measured odometry:
    # what a leader-referenced robot broadcasts as its position
    reckoned: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass
class EdgeState:
    prev_meas: tuple[float, float] = (0.0, 0.0)  # last visible measurement B (follower frame)
    prev_valid: bool = False  # the leader was visible at the previous tick
    beta_memory: float = 0.0  # last estimated beta
    # estimation window: the last sightings (x, y in the follower's frame, tick)
    history: list[tuple[float, float, int]] = field(default_factory=list)
    # dead reckoning: the leader as last seen or reckoned (x, y, beta, speed), or None
    reckoned: tuple[float, float, float, float] | None = None
    # the radio: the link's channel is bad; the last message heard (compass heading,
    # speed, tick it was sent), or None
    channel_bad: bool = False
    last_message: tuple[float, float, int] | None = None
