"""Contacts between robots and with obstacles: detected and counted, never hidden.

robosquad has no contact dynamics: bodies may overlap, and every overlap is
recorded. A *collision* is a contact that begins (a pair not in contact at the
previous step); ``contacts`` is how many pairs touch now.
"""

from __future__ import annotations

import numpy as np

from .team import Team


def contact_keys(team: Team, x, y, pairs):
    """Sorted unique keys of touching pairs: robot-robot (i < j) and robot-polygon."""
    R, N = x.shape
    rep, i, j, d = pairs
    touch = (i < j) & (d < team.radius[i] + team.radius[j])
    rr = (rep[touch] * N + i[touch]) * N + j[touch]
    K = team.polygons.count
    if K:
        polys = team.polygons
        m, k = polys.near(x.ravel(), y.ravel(), np.tile(team.radius, R))
        r2, i2 = np.divmod(m, N)
        dist, _, _, inside = polys.nearest(x[r2, i2], y[r2, i2], k)
        hit = inside | (dist < team.radius[i2])
        ro = (r2[hit] * N + i2[hit]) * K + k[hit]
    else:
        ro = np.zeros(0, dtype=np.int64)
    return np.unique(rr), np.unique(ro)


def count_new(R: int, N: int, K: int, old, new):
    """Per replica: contacts that began now (robot-robot, robot-obstacle) and contacts now."""
    rr_old, ro_old = old
    rr_new, ro_new = new
    start_rr = rr_new[~np.isin(rr_new, rr_old, assume_unique=True)]
    start_ro = ro_new[~np.isin(ro_new, ro_old, assume_unique=True)]
    per = N * N
    c_rr = np.bincount(start_rr // per, minlength=R)
    c_ro = np.bincount(start_ro // (N * max(K, 1)), minlength=R) if K else np.zeros(R, np.int64)
    now = np.bincount(rr_new // per, minlength=R)
    if K:
        now = now + np.bincount(ro_new // (N * K), minlength=R)
    return c_rr, c_ro, now
