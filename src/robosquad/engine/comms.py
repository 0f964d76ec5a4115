"""The radio stage of a tick: what each follower hears from its leaders.

Run before the rest of the tick when the scenario's radio is not the perfect one
(``Team.radio_used``), from the state at the start of the tick, it replaces the
communicated heading and speed of every follow edge (the ``communication``
percepts) and advances the radio's memory (``State.memory["@radio"]``):

* ``bad`` (R, E): each link's channel is in its bad state (engine.radio);
* ``last`` (R, E, 3): the last message heard on each link: the leader's compass
  heading and speed it carried and the tick it was sent (-1: none yet);
* ``sent`` (R, N, D, 3): the messages every robot sent in the last D ticks (D = the
  run's longest latency + 1), heading, speed and 1 if it was working, at
  ``tick % D``.

The rules are docs/model.md's "Radio"; :meth:`robosquad.reference.ReferenceSimulation
._communicated` is the same stage in plain Python. Each follower's edges and each
robot's row are written by that robot alone, from the arrays at the start of the
tick, so the loop over robots runs in any order and on any number of threads.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import prange

from .jit import njit, variant
from .kernels import (
    ACTIVE,
    CH_BAD,
    CH_GOOD,
    CH_LOSS,
    COMM_OCCLUSION,
    COMM_RANGE,
    FALLBACK,
    LATENCY,
    NZ_ORIENT,
    PAIR_RADIUS,
    PRESENT,
    SW_COMMUNICATION,
    build_grid,
    compass,
    sight_blocked,
    wrap_angle,
)
from .radio import FALLBACK_LAST, channel
from .rng import COMMUNICATION, uniform_pair

#: the key of the radio's memory in ``State.memory`` (not a law name: those have no @)
MEMORY_KEY = "@radio"


def init_memory(replicas: int, n: int, n_edges: int, depth: int) -> dict[str, np.ndarray]:
    """The radio's memory before the first tick: good links, nothing heard, nothing sent."""
    last = np.full((replicas, n_edges, 3), np.nan)
    last[:, :, 2] = -1.0
    return {"bad": np.zeros((replicas, n_edges), dtype=np.bool_), "last": last,
            "sent": np.zeros((replicas, n, depth, 3))}


@njit(_nrt=False, inline="always")
def _robot(r, i, tick, world, polys, grid, pbuf, mem, mem_out, out):
    """Robot i of replica r: send this tick's message, then hear its leaders. The
    arrays come in tuples (few arguments, so numba can inline the call)."""
    x, y, th, v, rp, sc, nz, sw, keys, estart, eleader = world
    pa, pb, nv, plo, phi, gmeta, gshape, gstart, gflat = polys
    meta, shape, start, order = grid
    bad, last, sent = mem
    o_bad, o_last, o_sent = mem_out
    beta_c, v_c, age = out
    depth = sent.shape[2]
    h_i = compass(r, i, tick, th, sc, nz, keys)
    if depth > 1:
        q = tick % depth
        o_sent[r, i, q, 0] = h_i
        o_sent[r, i, q, 1] = v[r, i]
        o_sent[r, i, q, 2] = 1.0 if rp[i, ACTIVE] != 0.0 else 0.0
    lat = int(sc[LATENCY])
    when = tick - lat  # the tick the message heard now was sent
    listens = sw[i, SW_COMMUNICATION]
    for e in range(estart[i], estart[i + 1]):
        l = eleader[e]
        # the link's channel runs every tick, heard or not
        o_bad[r, e], lost = channel(keys[r], tick, e, bad[r, e], sc[CH_GOOD], sc[CH_BAD],
                                    sc[CH_LOSS])
        if not listens:
            continue
        heard = False
        hl = 0.0
        vl = 0.0
        if when >= 0 and l != i and rp[l, PRESENT] != 0.0 and not lost:
            if lat == 0:
                hl = compass(r, l, tick, th, sc, nz, keys)
                vl = v[r, l]
                heard = rp[l, ACTIVE] != 0.0
            else:
                q = when % depth
                hl = sent[r, l, q, 0]
                vl = sent[r, l, q, 1]
                heard = sent[r, l, q, 2] != 0.0
            if heard and sc[COMM_RANGE] < math.inf:
                heard = math.hypot(x[r, l] - x[r, i], y[r, l] - y[r, i]) <= sc[COMM_RANGE]
            if heard and sc[COMM_OCCLUSION] != 0.0:
                heard = not sight_blocked(r, i, l, x, y, rp, sc, pa, pb, nv, plo, phi, gmeta,
                                          gshape, gstart, gflat, meta, shape, start, order,
                                          pbuf)
        sent_at = float(when)
        if heard:
            o_last[r, e, 0] = hl
            o_last[r, e, 1] = vl
            o_last[r, e, 2] = sent_at
        elif sc[FALLBACK] == FALLBACK_LAST and last[r, e, 2] >= 0.0:
            hl = last[r, e, 0]
            vl = last[r, e, 1]
            sent_at = last[r, e, 2]
        else:
            continue  # nothing to go by: the follower estimates (NaN)
        beta = hl - h_i
        if nz[r, NZ_ORIENT] != 0.0:
            u, _ = uniform_pair(keys[r], tick, COMMUNICATION, 0, e, 0)
            beta = beta + nz[r, NZ_ORIENT] * u
        beta_c[r, e] = wrap_angle(beta)
        v_c[r, e] = vl
        age[r, e] = tick - sent_at


def _radio(tick, x, y, th, v, rp, sc, nz, sw, keys, estart, eleader, pa, pb, nv, plo, phi,
           gmeta, gshape, gstart, gflat, bad, last, sent):
    """The radio stage of every robot of every replica: (beta, speed, age of the
    message used) per edge, NaN where the follower hears nothing and falls back to
    estimating, and the radio's memory after the tick."""
    R, N = x.shape
    E = eleader.shape[0]
    K = plo.shape[0]
    meta, shape, start, order = build_grid(x, y, sc[PAIR_RADIUS])
    o_bad = bad.copy()
    o_last = last.copy()
    o_sent = sent.copy()
    beta_c = np.full((R, E), np.nan)
    v_c = np.full((R, E), np.nan)
    age = np.full((R, E), np.nan)
    for g in prange(R * N):
        r = g // N
        i = g - r * N
        pbuf = np.empty(K + 1, dtype=np.int64)
        _robot(r, i, tick, (x, y, th, v, rp, sc, nz, sw, keys, estart, eleader),
               (pa, pb, nv, plo, phi, gmeta, gshape, gstart, gflat), (meta, shape, start, order),
               pbuf, (bad, last, sent), (o_bad, o_last, o_sent), (beta_c, v_c, age))
    return beta_c, v_c, age, o_bad, o_last, o_sent


_CACHE: dict[bool, Callable[..., Any]] = {}


def radio_kernel(parallel: bool = False) -> Callable[..., Any]:
    """The radio stage, serial or parallel, compiled on first use (cached on disk)."""
    if parallel not in _CACHE:
        _CACHE[parallel] = variant(_radio, parallel)
    return _CACHE[parallel]


def run_radio(ker: Callable[..., Any], model: Any, state: Any) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """(beta_c, v_c, age, the radio memory after the tick) of the tick of ``state`` (an
    engine.state.State) under ``model`` (an engine.model.Model; both untyped here, so
    that this module stays below them)."""
    a = model.arrays
    mem = state.memory[MEMORY_KEY]
    beta_c, v_c, age, bad, last, sent = ker(
        state.step, state.x, state.y, state.theta, state.v, a["rp"], a["sc"], model.nz,
        model.sw, state.keys, a["estart"], a["eleader"], a["pa"], a["pb"], a["nv"], a["plo"],
        a["phi"], a["gmeta"], a["gshape"], a["gstart"], a["gflat"], mem["bad"], mem["last"],
        mem["sent"])
    return beta_c, v_c, age, {"bad": bad, "last": last, "sent": sent}
