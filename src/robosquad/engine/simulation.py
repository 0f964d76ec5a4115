"""The engine: the state of R replicas x N robots in arrays, one step for all.

Order of one tick (every robot, every replica, at once):

1. sense (compass, leaders, obstacles) from the state at the start of the tick;
2. leader heading/speed, communicated or estimated; keep formation per edge and
   combine per robot; goal; avoid; local-minimum escape; weighted sum (eq. 4.1);
3. wheel speeds (bounds, acceleration, motion error); exact arc integration;
   odometry of the tick;
4. contacts of the new state, counted.

Random numbers come from per-replica streams (:mod:`.noise`) in the order
compass, robot sensors, communication, obstacle sensors, actuator, odometry.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..scenario.loader import load_scenario
from ..scenario.model import Scenario
from . import actuation, behaviors, collisions, sensing
from .neighbors import NeighborCache
from .noise import NoiseStreams
from .team import NoiseLevels, Switches, Team, compile_team

#: Verlet-list margin (m): the list is rebuilt once a robot has moved half of it.
NEIGHBOR_SKIN = 0.3


@dataclass
class State:
    """Arrays of shape (R, N) unless noted; poses in the world frame (radians)."""

    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    wheel_left: np.ndarray
    wheel_right: np.ndarray
    held_force: np.ndarray  # (R, N, 2) last formation force, robot frame
    prev_meas: np.ndarray  # (R, E, 2) last leader measurement B, follower frame
    prev_valid: np.ndarray  # (R, E)
    beta_memory: np.ndarray  # (R, E) last estimated beta
    odometry: np.ndarray  # (R, N, 3) measured (a, b, theta) of the last tick
    escape_side: np.ndarray  # (R, N) -1 right, +1 left, 0 none
    seg_index: np.ndarray  # (R, N) current goal segment (position modes)
    seg_start: np.ndarray  # (R, N) time the segment began, s
    step: int = 0

    def copy(self) -> State:
        return State(**{f.name: _copy(getattr(self, f.name)) for f in fields(self)})

    @property
    def pose(self) -> np.ndarray:
        """(R, N, 3): x, y, theta."""
        return np.stack([self.x, self.y, self.theta], axis=-1)


def _copy(v):
    return v.copy() if isinstance(v, np.ndarray) else v


@dataclass
class StepInfo:
    """What one tick computed, for recording, metrics and the viewer's debug overlay."""

    leader_visible: np.ndarray  # (R, E)
    leader_in_range: np.ndarray  # (R, E)
    sees_leader: np.ndarray  # (R, N): some leader visible (group leaders: True)
    formation_force: np.ndarray  # (R, N, 2), robot frame
    goal_force: np.ndarray
    avoid_force: np.ndarray
    escape_force: np.ndarray
    total_force: np.ndarray
    predicted_point: np.ndarray  # (R, E, 2) P with the prediction shift, follower frame
    beta: np.ndarray  # (R, E) leader heading relative to the follower, as used
    prediction_shift: np.ndarray  # (R, E) d_c = K_c v_l (0 where prediction is off)
    collisions_robot: np.ndarray  # (R,) robot-robot contacts that began this tick
    collisions_obstacle: np.ndarray  # (R,)
    contacts: np.ndarray  # (R,) pairs in contact after the tick

    @property
    def desired_point(self) -> np.ndarray:
        """(R, E, 2) P without the prediction shift (eqs. 3.7-3.8), follower frame.

        Derived on demand: only the viewer's debug overlay needs it.
        """
        d = self.prediction_shift[..., None] * np.stack(
            [np.cos(self.beta), np.sin(self.beta)], axis=-1
        )
        return self.predicted_point - d


class Engine:
    """R independent replicas of one scenario, advanced together.

    Replica r is seeded with ``seeds[r]`` and may have its own noise levels; its
    trajectory is bit-for-bit that of a lone run with the same seed and noise.
    """

    def __init__(
        self,
        scenario: Scenario | str | dict,
        seeds=None,
        noise: NoiseLevels | None = None,
    ):
        self.scenario = load_scenario(scenario)
        self.team: Team = compile_team(self.scenario)
        if seeds is None:
            seeds = [self.scenario.simulation.seed]
        self.seeds = [int(s) for s in np.atleast_1d(seeds)]
        self.R = len(self.seeds)
        self.noise = (
            noise.copy() if noise is not None else NoiseLevels.from_scenario(self.scenario, self.R)
        )
        if self.noise.replicas() != self.R:
            raise ValueError(
                f"noise levels for {self.noise.replicas()} replicas, seeds for {self.R}"
            )
        self.switches = Switches.from_scenario(self.scenario)
        rmax = float(self.team.radius.max())
        # One neighbour search per tick serves obstacle sensing, contacts and, for
        # follow edges no longer than typical, occlusion by other robots.
        self._pair_radius = 2.0 * rmax
        if self.team.detect_robots:
            self._pair_radius = max(self._pair_radius, self.team.obstacle_range + rmax)
        if self.team.occlusion and self.team.n_edges:
            typical = float(np.quantile(self.team.edge_d2, 0.9)) + 0.3 + rmax
            self._pair_radius = max(self._pair_radius, min(typical, self.team.robot_range + rmax))
        self.reset()

    # ----------------------------------------------------------------- lifecycle
    def reset(self, seeds=None) -> State:
        if seeds is not None:
            seeds = [int(s) for s in np.atleast_1d(seeds)]
            if len(seeds) != self.R:
                raise ValueError(f"expected {self.R} seeds, got {len(seeds)}")
            self.seeds = seeds
        t = self.team
        R, N, E = self.R, t.n, t.n_edges
        z = np.zeros((R, N))
        self.state = State(
            x=np.tile(t.pose0[:, 0], (R, 1)),
            y=np.tile(t.pose0[:, 1], (R, 1)),
            theta=np.tile(t.pose0[:, 2], (R, 1)),
            v=z.copy(),
            omega=z.copy(),
            wheel_left=z.copy(),
            wheel_right=z.copy(),
            held_force=np.zeros((R, N, 2)),
            prev_meas=np.zeros((R, E, 2)),
            prev_valid=np.zeros((R, E), dtype=bool),
            beta_memory=np.zeros((R, E)),
            odometry=np.zeros((R, N, 3)),
            escape_side=z.copy(),
            seg_index=np.zeros((R, N), dtype=np.int64),
            seg_start=z.copy(),
            step=0,
        )
        self.streams = NoiseStreams(self.seeds)
        self._neighbors = NeighborCache(self._pair_radius, skin=NEIGHBOR_SKIN)
        self._pairs = self._neighbors.update(self.state.x, self.state.y)
        self._contacts = collisions.contact_keys(t, self.state.x, self.state.y, self._pairs)
        self.initial_contacts = collisions.count_new(
            R, N, t.polygons.count, (np.zeros(0, np.int64), np.zeros(0, np.int64)), self._contacts
        )[2]
        self.last_info: StepInfo | None = None
        return self.state

    @property
    def time(self) -> float:
        return self.state.step * self.team.dt

    # ----------------------------------------------------------------- one tick
    def step(self) -> StepInfo:
        t, st, nz, sw = self.team, self.state, self.noise, self.switches
        streams = self.streams
        R, N = self.R, t.n
        now = st.step * t.dt
        x, y, th = st.x, st.y, st.theta

        # 1. sensing
        heading = sensing.compass(t, th, nz, streams)
        lead = sensing.sense_leaders(t, x, y, th, self._neighbors, self._pairs, nz, streams)
        bx = lead.d1_measured * np.cos(lead.alpha_measured)
        by = lead.d1_measured * np.sin(lead.alpha_measured)
        beta_c, v_c = behaviors.communicated(t, heading, st.v, nz, streams)
        beta_e, v_e = behaviors.estimated(
            t, bx, by, lead.visible, st.prev_meas, st.prev_valid, st.beta_memory, st.odometry
        )
        obstacles = sensing.sense_obstacles(t, x, y, th, self._pairs, nz, streams)

        # 2. behaviours
        f = t.edge_follower
        comm = sw.communication[f]
        beta = np.where(comm, beta_c, beta_e)
        v_lead = np.where(comm, v_c, v_e)
        fx, fy, px, py, pred_shift = behaviors.keep_formation(
            t, bx, by, beta, v_lead, sw.prediction[f]
        )
        form, seen = behaviors.combine_leaders(t, fx, fy, lead.visible, st.held_force)
        follow_on = (sw.follow & t.has_leaders)[:, None]
        form_used = np.where(follow_on, form, 0.0)
        goal_f, seg_index, seg_start = behaviors.goal(t, now, x, y, th, st.seg_index, st.seg_start)
        goal_used = np.where(sw.goal[:, None], t.w_goal * goal_f, 0.0)
        avoid_f, nearest = behaviors.avoid(t, obstacles, R)
        avoid_on = np.broadcast_to(sw.avoid, (R, N))
        avoid_used = np.where(avoid_on[..., None], t.w_avoid * avoid_f, 0.0)
        attraction = form_used + goal_used
        esc_f, side = behaviors.escape(t, attraction, avoid_used, nearest, st.escape_side, avoid_on)
        total = attraction + avoid_used + esc_f  # eq. 4.1, formation weight 1

        # 3. actuation and motion
        wl, wr = actuation.wheel_speeds(t, total, st.wheel_left, st.wheel_right, nz, streams)
        nx, ny, nth, v, w, true_odo = actuation.integrate(t, x, y, th, wl, wr)
        odo = actuation.odometry(t, true_odo, nz, streams)

        # 4. contacts of the new state
        self._pairs = self._neighbors.update(nx, ny)
        contacts = collisions.contact_keys(t, nx, ny, self._pairs)
        c_rr, c_ro, now_contacts = collisions.count_new(
            R, N, t.polygons.count, self._contacts, contacts
        )
        self._contacts = contacts

        vis = lead.visible
        self.state = State(
            x=nx,
            y=ny,
            theta=nth,
            v=v,
            omega=w,
            wheel_left=wl,
            wheel_right=wr,
            held_force=np.where(seen[..., None], form, st.held_force),
            prev_meas=np.where(vis[..., None], np.stack([bx, by], axis=-1), st.prev_meas),
            prev_valid=vis,
            beta_memory=beta_e,
            odometry=odo,
            escape_side=side,
            seg_index=seg_index,
            seg_start=seg_start,
            step=st.step + 1,
        )
        info = StepInfo(
            leader_visible=vis,
            leader_in_range=lead.in_range,
            sees_leader=seen | ~t.has_leaders,
            formation_force=form_used,
            goal_force=goal_used,
            avoid_force=avoid_used,
            escape_force=esc_f,
            total_force=total,
            predicted_point=np.stack([px, py], axis=-1),
            beta=beta,
            prediction_shift=pred_shift,
            collisions_robot=c_rr,
            collisions_obstacle=c_ro,
            contacts=now_contacts,
        )
        self.last_info = info
        return info

    # ----------------------------------------------------------------- a whole run
    def run(self, steps: int | None = None, *, record: bool = True, progress=None) -> Record | None:
        """Advance ``steps`` ticks (default: the scenario's) and record the trajectory."""
        steps = self.scenario.simulation.steps if steps is None else int(steps)
        rec = Record.allocate(self, steps) if record else None
        for k in range(steps):
            info = self.step()
            if rec is not None:
                rec.store(k + 1, self.state, info)
            if progress is not None:
                progress(k + 1, steps)
        return rec


@dataclass
class Record:
    """Per-step arrays of a run: leading axis steps + 1 (row 0 is the initial state)."""

    pose: np.ndarray  # (T+1, R, N, 3)
    velocity: np.ndarray  # (T+1, R, N, 2) v, omega
    wheels: np.ndarray  # (T+1, R, N, 2) left, right
    sees_leader: np.ndarray  # (T+1, R, N)
    collisions_robot: np.ndarray  # (T+1, R)
    collisions_obstacle: np.ndarray
    contacts: np.ndarray

    @classmethod
    def allocate(cls, engine: Engine, steps: int) -> Record:
        R, N = engine.R, engine.team.n
        T = steps + 1
        rec = cls(
            pose=np.zeros((T, R, N, 3)),
            velocity=np.zeros((T, R, N, 2)),
            wheels=np.zeros((T, R, N, 2)),
            sees_leader=np.ones((T, R, N), dtype=bool),
            collisions_robot=np.zeros((T, R), dtype=np.int64),
            collisions_obstacle=np.zeros((T, R), dtype=np.int64),
            contacts=np.zeros((T, R), dtype=np.int64),
        )
        s = engine.state
        rec.pose[0] = s.pose
        rec.velocity[0] = np.stack([s.v, s.omega], axis=-1)
        rec.wheels[0] = np.stack([s.wheel_left, s.wheel_right], axis=-1)
        rec.contacts[0] = engine.initial_contacts
        rec.collisions_robot[0] = 0
        return rec

    def store(self, k: int, s: State, info: StepInfo) -> None:
        self.pose[k] = s.pose
        self.velocity[k] = np.stack([s.v, s.omega], axis=-1)
        self.wheels[k] = np.stack([s.wheel_left, s.wheel_right], axis=-1)
        self.sees_leader[k] = info.sees_leader
        self.collisions_robot[k] = info.collisions_robot
        self.collisions_obstacle[k] = info.collisions_obstacle
        self.contacts[k] = info.contacts
