"""What a learning follower observes and how its action becomes a command.

Plain numpy over the controller interface's batched :class:`Percepts` (no gymnasium),
so the same code serves the environments and the ``policy`` control law: a policy
trained in an environment sees, inside a scenario run, exactly the numbers it saw
while it learned.

One observation row per follower (an *agent*: a robot with follow records), laid out
by :class:`ObservationLayout`:

* ``max_leaders`` record blocks, one per follow record in the scenario's order, padded
  with zeros for followers with fewer records: ``present, visible, in_range, d1,
  alpha, comm, beta, v_l, d2, gamma, weight`` (d1, alpha: the measured distance and
  bearing of the leader, thesis 3.2.3; zero where the leader is not visible. beta,
  v_l: the leader's heading relative to the follower and its speed by radio; zero
  and ``comm = 0`` where the radio says nothing. d2, gamma, weight: the follow
  record itself, eqs. 3.7-3.8 and 3.3);
* ``obstacle_slots`` obstacle blocks ``present, distance, bearing``: the nearest
  readings of the obstacle sensor (other robots included when the scenario says so),
  kept in the sensor's own order (ascending key), zero-padded;
* ``v, omega`` (wheel encoders), the odometry ``a, b, theta`` of the last tick
  (the frame change of eq. 3.16, which the estimator of eqs. 3.16-3.22 needs) and the
  compass ``heading`` (the robot's own heading as its compass reads it, quantized where
  the scenario says so; the built-in law's blind rule uses it).

All numbers are float64 and copied unchanged from the percepts, so
:func:`percepts_from_observation` rebuilds the percepts exactly (the test that the
thesis' controller, run as a policy on observations, reproduces ``simulate``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..controllers import Context, Percepts

RECORD_FIELDS = ("present", "visible", "in_range", "d1", "alpha", "comm", "beta", "v_l",
                 "d2", "gamma", "weight")
OBSTACLE_FIELDS = ("present", "distance", "bearing")
OWN_FIELDS = ("v", "omega", "odo_a", "odo_b", "odo_theta", "heading")
#: the percept groups an observation is built from
OBSERVATION_NEEDS = frozenset({"leaders", "communication", "obstacles", "velocity", "odometry",
                               "compass"})
ACTION_KINDS = ("velocity", "force")


@dataclass(frozen=True)
class ObservationLayout:
    """Where each number sits in an agent's observation row (see the module docstring)."""

    agents: np.ndarray  # (A,) robot indices of the followers, ascending
    max_leaders: int
    obstacle_slots: int
    #: (A, max_leaders) the edge index of each record block, -1 for padding
    edge_of: np.ndarray

    @classmethod
    def of(cls, context: Context, obstacle_slots: int = 4) -> ObservationLayout:
        if int(obstacle_slots) != obstacle_slots or obstacle_slots < 0:
            raise ValueError(f"obstacle_slots: expected an integer >= 0, got {obstacle_slots!r}")
        agents = np.flatnonzero(context.has_leaders)
        counts = np.bincount(context.edge_follower, minlength=context.n)
        L = int(counts[agents].max()) if len(agents) else 0
        start = np.concatenate([[0], np.cumsum(counts)])
        edge_of = np.full((len(agents), L), -1, dtype=np.int64)
        for a, i in enumerate(agents):
            edge_of[a, : counts[i]] = np.arange(start[i], start[i + 1])
        return cls(agents=agents, max_leaders=L, obstacle_slots=int(obstacle_slots),
                   edge_of=edge_of)

    @property
    def size(self) -> int:
        return (self.max_leaders * len(RECORD_FIELDS) + self.obstacle_slots * len(OBSTACLE_FIELDS)
                + len(OWN_FIELDS))

    def names(self) -> list[str]:
        """The name of every entry of a row, e.g. ``leader0.d1``, ``obstacle2.bearing``, ``v``."""
        out = [f"leader{j}.{f}" for j in range(self.max_leaders) for f in RECORD_FIELDS]
        out += [f"obstacle{k}.{f}" for k in range(self.obstacle_slots) for f in OBSTACLE_FIELDS]
        return out + list(OWN_FIELDS)

    def describe(self) -> str:
        return (f"{self.size} numbers ({self.max_leaders} leader records x "
                f"{len(RECORD_FIELDS)}, {self.obstacle_slots} obstacle slots x "
                f"{len(OBSTACLE_FIELDS)}, {len(OWN_FIELDS)} own)")


def build_observation(p: Percepts, ctx: Context, layout: ObservationLayout) -> np.ndarray:
    """(R, A, size) observations of the agents from one tick's percepts (float64).

    One compiled pass (:func:`.kernels.observe`) over the agents; the numbers are those
    of the numpy expression :func:`observation_numpy`, bit for bit."""
    from .kernels import observe  # compiled: imported when an environment steps

    R = p.replica_count()
    A, L, K = len(layout.agents), layout.max_leaders, layout.obstacle_slots
    out = np.empty((R, A, layout.size))
    if out.size == 0:
        return out
    if p.velocity is None or p.odometry is None or p.heading is None:
        raise ValueError("percepts: an observation needs the velocity, odometry and "
                         "compass groups")
    f8, b1, i8 = np.float64, np.bool_, np.int64
    empty_e = np.zeros((R, 0))
    if L:
        need = (p.leader_visible, p.leader_in_range, p.leader_distance, p.leader_bearing,
                p.leader_heading, p.leader_speed)
        if any(x is None for x in need):
            raise ValueError("percepts: an observation needs the leaders and "
                             "communication groups")
        leaders = [np.ascontiguousarray(x, dtype=d) for x, d in
                   zip(need, (b1, b1, f8, f8, f8, f8), strict=True)]
    else:
        leaders = [empty_e.astype(b1), empty_e.astype(b1), empty_e, empty_e, empty_e, empty_e]
    if K:
        if p.obstacle_start is None or p.obstacle_distance is None or \
                p.obstacle_bearing is None:
            raise ValueError("percepts: an observation needs the obstacles group")
        obstacles = (np.ascontiguousarray(p.obstacle_start, dtype=i8),
                     np.ascontiguousarray(p.obstacle_distance, dtype=f8),
                     np.ascontiguousarray(p.obstacle_bearing, dtype=f8))
    else:
        obstacles = (np.zeros(R * ctx.n + 1, dtype=i8), np.zeros(0), np.zeros(0))
    observe(np.ascontiguousarray(layout.agents, dtype=i8),
            np.ascontiguousarray(layout.edge_of, dtype=i8), int(ctx.n), int(K), *leaders,
            np.ascontiguousarray(ctx.edge_distance, dtype=f8),
            np.ascontiguousarray(ctx.edge_angle, dtype=f8),
            np.ascontiguousarray(ctx.edge_weight, dtype=f8), *obstacles,
            np.ascontiguousarray(p.velocity, dtype=f8),
            np.ascontiguousarray(p.odometry, dtype=f8),
            np.ascontiguousarray(p.heading, dtype=f8), out)
    return out


def observation_numpy(p: Percepts, ctx: Context, layout: ObservationLayout) -> np.ndarray:
    """:func:`build_observation` as numpy passes: the expression the compiled pass
    follows (the tests hold the two equal, bit for bit)."""
    R = p.replica_count()
    A, L, K = len(layout.agents), layout.max_leaders, layout.obstacle_slots
    rec = np.zeros((R, A, L, len(RECORD_FIELDS)))
    if L:
        e = np.maximum(layout.edge_of, 0)
        pad = layout.edge_of >= 0
        vis = p.leader_visible[:, e] & pad
        heading = p.leader_heading[:, e]
        speed = p.leader_speed[:, e]
        comm = np.isfinite(heading) & np.isfinite(speed) & pad
        rec[..., 0] = pad
        rec[..., 1] = vis
        rec[..., 2] = p.leader_in_range[:, e] & pad
        rec[..., 3] = np.where(vis, p.leader_distance[:, e], 0.0)
        rec[..., 4] = np.where(vis, p.leader_bearing[:, e], 0.0)
        rec[..., 5] = comm
        rec[..., 6] = np.where(comm, heading, 0.0)
        rec[..., 7] = np.where(comm, speed, 0.0)
        rec[..., 8] = np.where(pad, ctx.edge_distance[e], 0.0)
        rec[..., 9] = np.where(pad, ctx.edge_angle[e], 0.0)
        rec[..., 10] = np.where(pad, ctx.edge_weight[e], 0.0)
    obs = np.zeros((R, A, K, len(OBSTACLE_FIELDS)))
    if K:
        _nearest_obstacles(p, ctx.n, layout.agents, K, obs)
    own = np.concatenate([p.velocity[:, layout.agents], p.odometry[:, layout.agents],
                          p.heading[:, layout.agents, None]], axis=-1)
    return np.concatenate([rec.reshape(R, A, -1), obs.reshape(R, A, -1), own], axis=-1)


def _nearest_obstacles(p: Percepts, N: int, agents: np.ndarray, K: int, out: np.ndarray) -> None:
    R, A = out.shape[:2]
    start = p.obstacle_start
    counts = np.diff(start).reshape(R, N)[:, agents]  # (R, A)
    M = int(counts.max()) if counts.size else 0
    if M == 0:
        return
    # every agent's readings padded to M (distance inf beyond its count), in sensor order
    slot = np.arange(M)
    first = start[:-1].reshape(R, N)[:, agents]
    idx = first[..., None] + slot
    real = slot < counts[..., None]
    idx = np.where(real, idx, 0)
    dist = np.where(real, p.obstacle_distance[idx] if len(p.obstacle_distance) else 0.0, np.inf)
    # the K nearest (stable: ties to the earlier reading), then back in sensor order so
    # that a law summing over them adds in the same order as over all the readings
    pick = np.sort(np.argsort(dist, axis=-1, kind="stable")[..., :K], axis=-1)
    k = pick.shape[-1]
    chosen = np.take_along_axis(idx, pick, axis=-1)
    ok = np.take_along_axis(real, pick, axis=-1)
    out[..., :k, 0] = ok
    out[..., :k, 1] = np.where(ok, p.obstacle_distance[chosen], 0.0)
    out[..., :k, 2] = np.where(ok, p.obstacle_bearing[chosen], 0.0)


def percepts_from_observation(obs: np.ndarray, ctx: Context, layout: ObservationLayout,
                              tick: int = 0, time: float = 0.0) -> Percepts:
    """The percepts an observation was built from, as far as it holds them: the agents'
    edges, obstacle readings (the nearest ``obstacle_slots``), velocity and odometry;
    rows of other robots zero, absent radio NaN. With as many obstacle slots as
    readings it is exact: a law run on it computes what it computes in the engine."""
    R = obs.shape[0]
    A, L, K = len(layout.agents), layout.max_leaders, layout.obstacle_slots
    N, E = ctx.n, ctx.n_edges
    nrec = L * len(RECORD_FIELDS)
    rec = obs[..., :nrec].reshape(R, A, L, len(RECORD_FIELDS))
    ob = obs[..., nrec: nrec + K * 3].reshape(R, A, K, 3)
    own = obs[..., nrec + K * 3:]
    d1 = np.zeros((R, E))
    alpha = np.zeros((R, E))
    vis = np.zeros((R, E), dtype=bool)
    inr = np.zeros((R, E), dtype=bool)
    beta = np.full((R, E), np.nan)
    speed = np.full((R, E), np.nan)
    pad = layout.edge_of >= 0
    a_idx, j_idx = np.nonzero(pad)
    e = layout.edge_of[a_idx, j_idx]
    r = rec[:, a_idx, j_idx]
    d1[:, e], alpha[:, e] = r[..., 3], r[..., 4]
    vis[:, e], inr[:, e] = r[..., 1] > 0.5, r[..., 2] > 0.5
    comm = r[..., 5] > 0.5
    beta[:, e] = np.where(comm, r[..., 6], np.nan)
    speed[:, e] = np.where(comm, r[..., 7], np.nan)
    # obstacle readings, flat, grouped by replica then robot (sensor order kept)
    present = np.zeros((R, N, K), dtype=bool)
    dist = np.zeros((R, N, K))
    bear = np.zeros((R, N, K))
    present[:, layout.agents] = ob[..., 0] > 0.5
    dist[:, layout.agents] = ob[..., 1]
    bear[:, layout.agents] = ob[..., 2]
    counts = present.sum(axis=-1).ravel()
    o_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    velocity = np.zeros((R, N, 2))
    odometry = np.zeros((R, N, 3))
    heading = np.zeros((R, N))
    velocity[:, layout.agents] = own[..., :2]
    odometry[:, layout.agents] = own[..., 2:5]
    heading[:, layout.agents] = own[..., 5]
    return Percepts(
        tick=tick, time=time, leader_distance=d1, leader_bearing=alpha, leader_visible=vis,
        leader_in_range=inr, leader_heading=beta, leader_speed=speed,
        obstacle_start=o_start, obstacle_distance=dist[present], obstacle_bearing=bear[present],
        obstacle_key=np.zeros(int(o_start[-1]), dtype=np.int64),
        heading=heading, velocity=velocity, odometry=odometry, goal=np.zeros((R, N, 2)),
        replicas=R,
    )


def action_bounds(ctx: Context, agents: np.ndarray, kind: str) -> np.ndarray:
    """(A, 2) the physical size of an action of 1 per component.

    Velocity: |v| <= v_max and |omega| <= 2 v_max / d cover every wheel command the
    robot can carry out (the wheels run at v -/+ omega d / 2, both scaled down together
    to the wheel bound). Force: the force that changes the velocity by as much in one
    tick (u = F dt / m, v = u_x, omega = u_y / l): f_x up to m v_max / dt, f_y up to
    2 m l v_max / (d dt) (25 N each for the thesis-sized robots of the examples, F_max's
    own value).
    """
    if kind not in ACTION_KINDS:
        raise ValueError(f"action: expected one of {ACTION_KINDS}, got {kind!r}")
    m, vmax = ctx.mass[agents], ctx.max_wheel[agents]
    d, ll = ctx.diameter[agents], ctx.turn_length[agents]
    if kind == "velocity":
        return np.stack([vmax, 2.0 * vmax / d], axis=-1)
    return np.stack([m * vmax / ctx.dt, 2.0 * m * ll * vmax / (d * ctx.dt)], axis=-1)


#: normalised observations are clipped to +- this many scales
OBSERVATION_CLIP = 10.0


def formation_spacing(ctx: Context) -> float:
    """The length scale of a team: the median slot distance d2 of its follow records
    (1 m when there is none)."""
    d2 = np.asarray(ctx.edge_distance, dtype=float)
    d2 = d2[d2 > 0]
    return float(np.median(d2)) if len(d2) else 1.0


def observation_scale(ctx: Context, layout: ObservationLayout) -> np.ndarray:
    """(size,) the scale of every entry of an observation row: lengths (d1, d2, obstacle
    distance) by the formation spacing s, angles (alpha, beta, gamma, bearings, the
    compass heading) by pi, speeds (v_l, v) by the largest wheel bound v_max, omega by
    2 v_max / d, the odometry by what one tick at those speeds covers; flags and
    weights 1. A normalised row is ``clip(row / scale, -10, 10)``."""
    s = formation_spacing(ctx)
    vmax = float(np.max(ctx.max_wheel))
    wmax = float(np.max(2.0 * ctx.max_wheel / ctx.diameter))
    rec = {"present": 1.0, "visible": 1.0, "in_range": 1.0, "d1": s, "alpha": np.pi,
           "comm": 1.0, "beta": np.pi, "v_l": vmax, "d2": s, "gamma": np.pi, "weight": 1.0}
    ob = {"present": 1.0, "distance": s, "bearing": np.pi}
    own = {"v": vmax, "omega": wmax, "odo_a": vmax * ctx.dt, "odo_b": vmax * ctx.dt,
           "odo_theta": wmax * ctx.dt, "heading": np.pi}
    out = ([rec[f] for f in RECORD_FIELDS] * layout.max_leaders
           + [ob[f] for f in OBSTACLE_FIELDS] * layout.obstacle_slots
           + [own[f] for f in OWN_FIELDS])
    return np.asarray(out, dtype=float)


def normalise(obs: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Observation rows (..., size) in scales, clipped, as float32: ``clip(obs / scale,
    -10, 10).astype(float32)``, in one compiled pass over rows of ``size`` scales."""
    x = np.asarray(obs, dtype=float)
    s = np.asarray(scale, dtype=float)
    if x.ndim == 0 or s.shape != x.shape[-1:]:
        out: np.ndarray = np.clip(x / s, -OBSERVATION_CLIP, OBSERVATION_CLIP).astype(
            np.float32)
        return out
    from .kernels import normalise_rows

    x = np.ascontiguousarray(x)
    out = np.empty(x.shape, dtype=np.float32)
    if out.size:
        normalise_rows(x.reshape(-1, x.shape[-1]), np.ascontiguousarray(s),
                       OBSERVATION_CLIP, out.reshape(-1, x.shape[-1]))
    return out
