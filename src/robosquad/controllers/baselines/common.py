"""What the baseline formation controllers share: slot tracking over sensed robots.

Every baseline here turns its robots' percepts into a *desired displacement* P,
in the robot's own frame, and from there runs exactly the built-in law's
machinery, so that only the formation rule differs between controllers:

* the force map of eq. 3.11: F = F_max P / max(|P|, r) (proportional inside the
  controlled radius r, saturated outside);
* a velocity feed-forward, the counterpart of Tang's dynamic prediction (3.12):
  P is shifted by K_c v_ff, where v_ff is the mean velocity of the robots the rule
  tracks, as they report it by radio (speed and heading). Under the force map a
  robot that is on its slot then moves at v_ff instead of lagging by K_c v_ff. It
  is on when the robot's ``prediction`` switch is on and it communicates;
* the blind rule (4.3.2 B): a robot that senses none of the robots its rule
  tracks holds its last formation force;
* goal, avoid obstacle and local-minimum escape, summed by eq. 4.1 (the
  compiled ``combine_behaviors`` of :mod:`robosquad.controllers.kernels`, the same
  code the built-in law runs).

Most rules track slots: with robot j sensed at B_j = d_j (cos b_j, sin b_j) and
the formation frame turned by phi relative to the robot's own heading,

    P = sum_j w_j (B_j - R(phi) (s_j - s_i)) / sum_j w_j      (w_j = 1)

(s the formation slots), which is zero exactly when every tracked robot sits
where the formation puts it relative to this robot. phi is the circular mean of
the tracked robots' communicated headings and the robot's own (zero); without
communication the robot takes its own heading as the formation's (phi = 0),
since nothing else tells it which way the formation faces.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar, Literal

import numpy as np

from ...law import Command, Context, ControllerError, Percepts
from ...scenario.model import SWITCH_NAMES


def check_params(
    name: str, params: Mapping[str, Any], defaults: Mapping[str, Any]
) -> dict[str, Any]:
    """``defaults`` updated from ``params``; unknown keys are refused naming the field."""
    unknown = sorted(set(params) - set(defaults))
    if unknown:
        expected = ", ".join(sorted(defaults)) or "none"
        raise ControllerError(f"controller.laws.{name}",
                              f"unknown parameter(s) {unknown}; expected: {expected}")
    return {**defaults, **params}


def positive(name: str, key: str, value: Any, *, integer: bool = False) -> float:
    """``value`` as a positive number (an integer >= 1 when ``integer``)."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0
    if integer:
        ok = ok and float(value).is_integer()
    if not ok or not np.isfinite(float(value)):
        what = "an integer >= 1" if integer else "a positive number"
        raise ControllerError(f"controller.laws.{name}.{key}", f"expected {what}, got {value!r}")
    return float(value)


class Readings:
    """The ``neighbors`` percepts of one tick, flat, with each reading's robot.

    ``g`` is the reading's robot as r N + i, ``r``/``i`` its replica and robot,
    ``j`` the robot sensed, ``bx, by`` its measured position in i's frame,
    ``heading``/``speed`` what j reports by radio (NaN: no radio).
    """

    def __init__(self, p: Percepts, n: int):
        assert p.neighbor_start is not None and p.neighbor_index is not None
        assert p.neighbor_distance is not None and p.neighbor_bearing is not None
        self.R = p.replica_count()
        self.N = n
        start = p.neighbor_start
        self.g = np.repeat(np.arange(self.R * n), np.diff(start))
        self.r, self.i = np.divmod(self.g, n)
        self.j = p.neighbor_index
        self.d = p.neighbor_distance
        self.bx = self.d * np.cos(p.neighbor_bearing)
        self.by = self.d * np.sin(p.neighbor_bearing)
        nan = np.full(len(self.j), np.nan)
        self.heading = nan if p.neighbor_heading is None else p.neighbor_heading
        self.speed = nan if p.neighbor_speed is None else p.neighbor_speed

    def total(self, values: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """(R, N) sum of ``values`` over each robot's selected readings (in reading
        order, ascending j)."""
        w = np.where(mask, values, 0.0)
        return np.bincount(self.g, weights=w, minlength=self.R * self.N).reshape(self.R, self.N)


def slot_tracking(ctx: Context, rd: Readings, mask: np.ndarray,
                  switches: Mapping[str, np.ndarray], *, self_weight: float = 0.0,
                  gain: float = 1.0, normalize: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """P over the selected readings (module docstring) with the feed-forward shift,
    and whether each robot tracked anything: ((R, N, 2), (R, N)).

    ``normalize``: divide the sum by the number of robots tracked plus
    ``self_weight`` (1 counts the robot itself, on its own slot, into a centroid);
    otherwise P is ``gain`` times the plain sum (consensus)."""
    count = rd.total(np.ones(len(rd.j)), mask)
    comm = np.isfinite(rd.heading) & mask
    ex, ey = slot_errors(ctx, rd, comm)
    seen = count > 0
    if normalize:
        scale = gain / np.where(seen, count + self_weight, 1.0)
    else:
        scale = np.full(count.shape, gain)
    px = rd.total(ex, mask) * scale
    py = rd.total(ey, mask) * scale
    fx, fy = feed_forward(ctx, rd, comm, switches)
    return np.stack([px + fx, py + fy], axis=-1), seen


def slot_errors(ctx: Context, rd: Readings, comm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per reading, B_j - R(phi) (s_j - s_i): where j is, less where the formation
    puts it relative to the reader, in the reader's frame; phi from the headings
    reported by the readings in ``comm`` (module docstring)."""
    assert ctx.slots is not None
    h = np.where(comm, rd.heading, 0.0)
    # circular mean of the tracked robots' headings and our own (0)
    phi = np.arctan2(rd.total(np.sin(h), comm), 1.0 + rd.total(np.cos(h), comm))
    c, s = np.cos(phi)[rd.r, rd.i], np.sin(phi)[rd.r, rd.i]
    ox = ctx.slots[rd.j, 0] - ctx.slots[rd.i, 0]
    oy = ctx.slots[rd.j, 1] - ctx.slots[rd.i, 1]
    return rd.bx - (c * ox - s * oy), rd.by - (s * ox + c * oy)


def feed_forward(ctx: Context, rd: Readings, comm: np.ndarray,
                 switches: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """K_c v_ff per robot: the tracked robots' mean reported velocity in the robot's
    frame, where its prediction switch is on (zero where no tracked robot reports)."""
    assert ctx.k_c is not None
    n_c = rd.total(np.ones(len(rd.j)), comm)
    spd = np.where(comm, rd.speed, 0.0)
    hd = np.where(comm, rd.heading, 0.0)
    safe = np.where(n_c > 0, n_c, 1.0)
    on = switches["prediction"][None, :] & (n_c > 0)
    fx = np.where(on, ctx.k_c * rd.total(spd * np.cos(hd), comm) / safe, 0.0)
    fy = np.where(on, ctx.k_c * rd.total(spd * np.sin(hd), comm) / safe, 0.0)
    return fx, fy


def same_group(ctx: Context, rd: Readings) -> np.ndarray:
    """Readings of robots in the reader's own group (the robots know who is who)."""
    assert ctx.group_leader is not None
    same: np.ndarray = ctx.group_leader[rd.j] == ctx.group_leader[rd.i]
    return same


def _hold(p: Percepts) -> np.ndarray:
    """The arrival rule's flag (a group leader holding at its last goal stops; the slot
    laws' followers keep their own law), all False when the goal is not perceived."""
    if p.goal_hold is not None:
        return np.ascontiguousarray(p.goal_hold, dtype=np.bool_)
    assert p.goal is not None
    return np.zeros(p.goal.shape[:2], dtype=np.bool_)


def force_map(ctx: Context, p: np.ndarray) -> np.ndarray:
    """Eq. 3.11 along P: F_max |P| / r inside the controlled radius r, F_max outside."""
    mag = np.hypot(p[..., 0], p[..., 1])
    scale = ctx.max_force / np.maximum(mag, ctx.control_radius)
    force: np.ndarray = p * scale[..., None]
    return force


class SlotLaw:
    """Base of the baselines: subclasses give :meth:`desired` (P and seen, per robot);
    this class holds the memory, the blind rule and the behaviors' sum."""

    name: ClassVar[str]
    needs: ClassVar[frozenset[str]] = frozenset(
        {"neighbors", "communication", "obstacles", "goal"})
    communication: ClassVar[Literal["none", "optional", "required"]] = "optional"
    DEFAULTS: ClassVar[dict[str, Any]] = {}

    def __init__(self, context: Context, params: Mapping[str, Any]) -> None:
        if context.engine_arrays is None or context.slots is None:
            raise ControllerError("controller.law",
                                  f"{self.name} needs the engine's compiled team")
        self.ctx = context
        self.params = check_params(self.name, params, self.DEFAULTS)
        self.arrays = context.engine_arrays

    def init_memory(self, replicas: int) -> dict[str, np.ndarray]:
        n = self.ctx.n
        return {"held_force": np.zeros((replicas, n, 2)),  # blind rule (4.3.2 B)
                "escape_side": np.zeros((replicas, n))}  # -1 right, +1 left, 0 none

    def desired(self, percepts: Percepts, switches: Mapping[str, np.ndarray],
                ) -> tuple[np.ndarray, np.ndarray]:
        """(R, N, 2) desired displacement P in each robot's frame; (R, N) whether the
        robot sensed what its rule tracks."""
        raise NotImplementedError

    def desired_with_memory(self, percepts: Percepts, memory: dict[str, np.ndarray],
                            switches: Mapping[str, np.ndarray],
                            ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """:meth:`desired`, for a rule with memory of its own: also the rule's memory
        after the tick (the keys it added to :meth:`init_memory`)."""
        p, seen = self.desired(percepts, switches)
        return p, seen, {}

    def command(self, percepts: Percepts, memory: dict[str, np.ndarray], robots: np.ndarray,
                switches: Mapping[str, np.ndarray]) -> Command:
        from ..kernels import behaviors  # compiled, shared with the built-in law

        p, seen, kept = self.desired_with_memory(percepts, memory, switches)
        form = np.where(seen[..., None], force_map(self.ctx, p), memory["held_force"])
        a = self.arrays
        sw = np.ascontiguousarray(np.stack([switches[n] for n in SWITCH_NAMES], axis=1),
                                  dtype=np.bool_)
        assert percepts.goal is not None and percepts.obstacle_start is not None
        force, esc, i_form, i_goal, i_avoid, i_esc = behaviors(
            np.ascontiguousarray(form), percepts.goal, _hold(percepts), percepts.obstacle_start,
            percepts.obstacle_distance, percepts.obstacle_bearing, memory["escape_side"],
            a.robot_params, a.scalars, sw, a.has_leaders,
            np.ascontiguousarray(robots, dtype=np.int64))
        info = {"formation_force": i_form, "goal_force": i_goal, "avoid_force": i_avoid,
                "escape_force": i_esc}
        return Command(force, {**kept, "held_force": form, "escape_side": esc}, "force", info)
