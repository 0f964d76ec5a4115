"""The team's constants packed as the contiguous arrays the compiled kernels take.

:func:`pack` builds them from a compiled :class:`~robosquad.engine.team.Team`; the
column indices of ``rp`` (robot parameters) and ``sc`` (scalars) are named in
:mod:`.kernels`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np

from ..scenario.model import BLIND_RULES, SWITCH_NAMES
from ..scenario.radio import FALLBACKS
from . import kernels
from .team import NoiseLevels, Switches, Team


def pack_switches(sw: Switches) -> np.ndarray:
    return np.ascontiguousarray(np.stack([getattr(sw, n) for n in SWITCH_NAMES], axis=1),
                                dtype=np.bool_)


def pack_noise(nz: NoiseLevels) -> np.ndarray:
    cols = [f.name for f in dataclasses.fields(NoiseLevels)]
    return np.ascontiguousarray(np.stack([getattr(nz, c) for c in cols], axis=1), dtype=float)


@dataclass(frozen=True)
class Packed(Mapping[str, np.ndarray]):
    """The team's constants as the compiled kernels take them (contiguous arrays), by
    names that say what they hold. N robots, E follow edges, K obstacle polygons of at
    most V sides, S path segments per robot.

    The kernels' own short names (``rp``, ``estart``, ...; :data:`SHORT`) index it as
    a mapping, for the calls into the kernels and the scripts written against them.
    """

    #: (N, N_ROBOT_PARAMS) per robot: radius, diameter, mass, wheel bound, ... (columns
    #: kernels.RADIUS ... kernels.ACTIVE; PRESENT and ACTIVE change with events)
    robot_params: np.ndarray
    #: (N_SCALARS,) the run's scalars: dt, F_max, sensor ranges, rule codes (kernels.DT ...)
    scalars: np.ndarray
    #: (N,) bool: the robot has a live follow record
    has_leaders: np.ndarray
    #: (N + 1,) robot i's edges are edge_start[i] .. edge_start[i + 1] - 1
    edge_start: np.ndarray
    #: (E,) the follower and the leader of each edge (robot indices)
    edge_follower: np.ndarray
    edge_leader: np.ndarray
    #: (E,) d2, the slot distance, m
    edge_distance: np.ndarray
    #: (E, 2) the slot angle gamma as (cos, sin)
    edge_angle_cos_sin: np.ndarray
    #: (E,) the weight; a fallback link's negated (packed_weights)
    edge_weight: np.ndarray
    #: (N,) the path mode of each robot (team.PATH_*)
    path_mode: np.ndarray
    #: (N, S, 3) the path's segment rows, (N,) how many, (N, S) when each ends (s)
    path_segments: np.ndarray
    path_segment_count: np.ndarray
    path_segment_end: np.ndarray
    #: (K, V, 2) each polygon side from polygon_side_from[k, v] to polygon_side_to[k, v]
    polygon_side_from: np.ndarray
    polygon_side_to: np.ndarray
    #: (K,) sides of each polygon; (K, 2) its bounding box, low and high corner
    polygon_sides: np.ndarray
    polygon_low: np.ndarray
    polygon_high: np.ndarray
    #: the polygons' cell index: (4,) origin x, y, cell size, reach; (2,) cells in x and
    #: y; (cells + 1,) each cell's start in polygon_grid_cells; the polygons by cell
    polygon_grid: np.ndarray
    polygon_grid_shape: np.ndarray
    polygon_grid_start: np.ndarray
    polygon_grid_cells: np.ndarray

    def __getitem__(self, short: str) -> np.ndarray:
        try:
            value: np.ndarray = getattr(self, SHORT[short])
        except KeyError:
            raise KeyError(short) from None
        return value

    def __iter__(self) -> Iterator[str]:
        return iter(SHORT)

    def __len__(self) -> int:
        return len(SHORT)

    def __eq__(self, other: object) -> bool:  # arrays: the same container, not equal values
        return self is other

    __hash__ = object.__hash__

    def replace(self, **changes: np.ndarray) -> Packed:
        """A copy with some arrays replaced, named by their long or short names."""
        return dataclasses.replace(self, **{SHORT.get(k, k): v for k, v in changes.items()})

    @classmethod
    def of(cls, arrays: Mapping[str, np.ndarray]) -> Packed:
        """From a mapping of the short names (``dict(packed)`` with changes, say)."""
        if isinstance(arrays, Packed):
            return arrays
        return cls(**{SHORT[k]: v for k, v in arrays.items()})


#: the kernels' short name of each array of :class:`Packed`
SHORT: dict[str, str] = {
    "rp": "robot_params", "sc": "scalars", "has_leaders": "has_leaders",
    "estart": "edge_start", "efollower": "edge_follower", "eleader": "edge_leader",
    "ed2": "edge_distance", "egcs": "edge_angle_cos_sin", "eweight": "edge_weight",
    "mode": "path_mode", "seg": "path_segments", "seg_count": "path_segment_count",
    "seg_end": "path_segment_end", "pa": "polygon_side_from", "pb": "polygon_side_to",
    "nv": "polygon_sides", "plo": "polygon_low", "phi": "polygon_high",
    "gmeta": "polygon_grid", "gshape": "polygon_grid_shape", "gstart": "polygon_grid_start",
    "gflat": "polygon_grid_cells",
}


def path_arrays(p: Packed) -> tuple[np.ndarray, ...]:
    """The group leaders' paths, in the order the kernels take them."""
    return p.path_mode, p.path_segments, p.path_segment_count, p.path_segment_end


def world_arrays(p: Packed) -> tuple[np.ndarray, ...]:
    """The obstacle polygons and their cell index, in the order the kernels take them."""
    return (p.polygon_side_from, p.polygon_side_to, p.polygon_sides, p.polygon_low,
            p.polygon_high, p.polygon_grid, p.polygon_grid_shape, p.polygon_grid_start,
            p.polygon_grid_cells)


def pack(team: Team) -> Packed:
    """The team's constants as the contiguous arrays the kernels take."""
    N = team.n
    rp = np.zeros((N, kernels.N_ROBOT_PARAMS))
    rp[:, kernels.RADIUS] = team.radius
    rp[:, kernels.DIAMETER] = team.diameter
    rp[:, kernels.MASS] = team.mass
    rp[:, kernels.MAX_WHEEL] = team.max_wheel
    rp[:, kernels.MAX_ACCEL] = team.max_accel
    rp[:, kernels.TURN_LENGTH] = team.turn_length
    rp[:, kernels.K_C] = team.k_c
    # every robot is in the world and working until an event says otherwise, except
    # those that join later (engine.events)
    rp[:, kernels.PRESENT] = ~team.joins_later
    rp[:, kernels.ACTIVE] = ~team.joins_later
    rp[:, kernels.FRAME_ROOT] = (np.arange(N) if team.frame_root is None
                                 else team.frame_root)
    rmax = float(team.radius.max()) if N else 0.0
    sc = np.zeros(kernels.N_SCALARS)
    sc[kernels.DT] = team.dt
    sc[kernels.FRAME_GROUP] = float(team.frame_root is not None)
    sc[kernels.F_MAX] = team.f_max
    sc[kernels.R_CTRL] = team.r_ctrl
    sc[kernels.STATIONARY] = team.stationary
    sc[kernels.W_GOAL] = team.w_goal
    sc[kernels.W_AVOID] = team.w_avoid
    sc[kernels.AVOID_MAX] = team.avoid_max
    sc[kernels.AVOID_INFLUENCE] = team.avoid_influence
    sc[kernels.ESCAPE_FORCE] = team.escape_force
    sc[kernels.STAGNATION] = team.stagnation_ratio
    sc[kernels.CLEAR_ANGLE] = team.clear_angle
    sc[kernels.GOAL_TOL] = team.goal_tolerance
    sc[kernels.SETTLE] = team.goal_settle
    sc[kernels.ROBOT_RANGE] = team.robot_range
    sc[kernels.OBSTACLE_RANGE] = team.obstacle_range
    sc[kernels.OCCLUSION] = float(team.occlusion)
    sc[kernels.DETECT_ROBOTS] = float(team.detect_robots)
    sc[kernels.COMPASS_N] = float(team.compass_directions)
    sc[kernels.R_MAX] = rmax
    sc[kernels.BLIND_MODE] = float(BLIND_RULES.index(team.blind))
    # a follower may steer blind for this many ticks (dead-reckon)
    sc[kernels.BLIND_TICKS] = float(round(team.blind_timeout / team.dt))
    sc[kernels.EST_WINDOW] = float(team.estimation_window)
    # a follower blind for more ticks than this follows its fallback links (never: inf)
    sc[kernels.REPAIR_TICKS] = (math.inf if team.repair_after is None
                                else float(round(team.repair_after / team.dt)))
    # fields of view as half-angles, and the radio (engine.radio, engine.comms)
    sc[kernels.ROBOT_FOV] = math.radians(team.robot_fov) / 2.0
    sc[kernels.OBSTACLE_FOV] = math.radians(team.obstacle_fov) / 2.0
    pack_radio(sc, team.comm_range, team.comm_occlusion, team.latency, team.channel,
               team.fallback)
    # grid cells: the obstacle sensor's reach (robots as obstacles) or a contact
    sc[kernels.PAIR_RADIUS] = max(team.obstacle_range + rmax, 2.0 * rmax, 1e-3)
    polys = team.polygons
    if polys.count:
        if polys._grid is None:  # pragma: no cover - compile_team indexes them
            raise ValueError("obstacle polygons must be indexed (Polygons.index) first")
        nv = np.array([len(p) for p in polys.vertices], dtype=np.int64)
        pa, pb = polys.a, polys.b
        plo, phi = polys.lo, polys.hi
        glo, h, shape, start, flat, reach = polys._grid
        gmeta = np.array([glo[0], glo[1], h, reach], dtype=float)
        gshape = np.asarray(shape, dtype=np.int64)
        gstart = np.asarray(start, dtype=np.int64)
        gflat = np.asarray(flat, dtype=np.int64)
    else:
        nv = np.zeros(0, dtype=np.int64)
        pa = pb = np.zeros((0, 1, 2))
        plo = phi = np.zeros((0, 2))
        gmeta = np.zeros(4)
        gshape = np.ones(2, dtype=np.int64)
        gstart = np.zeros(2, dtype=np.int64)
        gflat = np.zeros(0, dtype=np.int64)
    ef = team.edge_follower
    if len(ef) and np.any(np.diff(ef) < 0):  # pragma: no cover - compile_team orders them
        raise ValueError("follow edges must be grouped by follower")
    estart = np.searchsorted(ef, np.arange(N + 1)).astype(np.int64)
    c = np.ascontiguousarray
    return Packed.of({
        "rp": c(rp),
        "sc": c(sc),
        "has_leaders": c(team.has_leaders, dtype=np.bool_),
        "estart": c(estart),
        "efollower": c(ef, dtype=np.int64),
        "eleader": c(team.edge_leader, dtype=np.int64),
        "ed2": c(team.edge_d2, dtype=float),
        # the slot angle gamma as (cos, sin), by the C library like every other angle
        "egcs": c(_cos_sin(team.edge_gamma)),
        "eweight": c(packed_weights(team), dtype=float),
        "mode": c(team.path_mode, dtype=np.int64),
        "seg": c(team.seg, dtype=float),
        "seg_count": c(team.seg_count, dtype=np.int64),
        "seg_end": c(team.seg_end_time, dtype=float),
        "pa": c(pa, dtype=float),
        "pb": c(pb, dtype=float),
        "nv": c(nv),
        "plo": c(plo, dtype=float),
        "phi": c(phi, dtype=float),
        "gmeta": c(gmeta),
        "gshape": c(gshape),
        "gstart": c(gstart),
        "gflat": c(gflat),
    })


def pack_radio(sc: np.ndarray, comm_range: float, occlusion: bool, latency: int,
               channel: tuple[float, float, float], fallback: str) -> None:
    """Write the radio's settings into the scalar slots ``sc`` (in place)."""
    sc[kernels.COMM_RANGE] = comm_range
    sc[kernels.COMM_OCCLUSION] = float(occlusion)
    sc[kernels.LATENCY] = float(latency)
    sc[kernels.CH_GOOD], sc[kernels.CH_BAD], sc[kernels.CH_LOSS] = channel
    sc[kernels.FALLBACK] = float(FALLBACKS.index(fallback))


def packed_weights(team: Team) -> np.ndarray:
    """The edge weights as the kernels take them: a fallback link's weight negated,
    which is how the per-robot law tells it from a follow record (and keeps it out
    of the normal sum of eq. 3.3)."""
    w = np.asarray(team.edge_weight, dtype=float).copy()
    if len(team.edge_fallback):
        w[team.edge_fallback] = -w[team.edge_fallback]
    return w


def _cos_sin(angles: np.ndarray) -> np.ndarray:
    """``(E, 2)`` cos and sin of each angle by the C library (as every other angle),
    worked out once per distinct angle (a large grid has a handful)."""
    uniq, inv = np.unique(np.asarray(angles, dtype=float), return_inverse=True)
    cs = np.array([[math.cos(g), math.sin(g)] for g in uniq.tolist()],
                  dtype=float).reshape(-1, 2)
    out: np.ndarray = cs[np.asarray(inv).reshape(-1)]
    return out
