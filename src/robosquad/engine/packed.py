"""The team's constants packed as the contiguous arrays the compiled kernels take.

:func:`pack` builds them from a compiled :class:`~robosquad.engine.team.Team`; the
column indices of ``rp`` (robot parameters) and ``sc`` (scalars) are named in
:mod:`.kernels`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..scenario.model import BLIND_RULES, SWITCH_NAMES
from . import kernels
from .team import NoiseLevels, Switches, Team


def pack_switches(sw: Switches) -> np.ndarray:
    return np.ascontiguousarray(np.stack([getattr(sw, n) for n in SWITCH_NAMES], axis=1),
                                dtype=np.bool_)


def pack_noise(nz: NoiseLevels) -> np.ndarray:
    cols = [f.name for f in dataclasses.fields(NoiseLevels)]
    return np.ascontiguousarray(np.stack([getattr(nz, c) for c in cols], axis=1), dtype=float)


def pack(team: Team) -> dict[str, np.ndarray]:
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
    rmax = float(team.radius.max()) if N else 0.0
    sc = np.zeros(kernels.N_SCALARS)
    sc[kernels.DT] = team.dt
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
    return {
        "rp": c(rp),
        "sc": c(sc),
        "has_leaders": c(team.has_leaders, dtype=np.bool_),
        "estart": c(estart),
        "efollower": c(ef, dtype=np.int64),
        "eleader": c(team.edge_leader, dtype=np.int64),
        "ed2": c(team.edge_d2, dtype=float),
        # the slot angle gamma as (cos, sin), by the C library like every other angle
        "egcs": c(np.array([[math.cos(g), math.sin(g)] for g in team.edge_gamma],
                           dtype=float).reshape(-1, 2)),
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
    }


def packed_weights(team: Team) -> np.ndarray:
    """The edge weights as the kernels take them: a fallback link's weight negated,
    which is how the per-robot law tells it from a follow record (and keeps it out
    of the normal sum of eq. 3.3)."""
    w = np.asarray(team.edge_weight, dtype=float).copy()
    if len(team.edge_fallback):
        w[team.edge_fallback] = -w[team.edge_fallback]
    return w
