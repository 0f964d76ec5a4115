"""When the group is travelling: the rule that turns the formation frame of eq. 5.1.

The frame of the formation error turns to the group centroid's displacement between
two consecutive measurements, but only while that displacement is travel (the module
docstring of :mod:`.formation` says why). :mod:`.formation` and :mod:`.groups` both
apply this rule; it lives here so that neither imports the other for it.
"""

from __future__ import annotations

import warnings

import numpy as np

STILL = 1e-4  # m: a centroid displacement below this carries no direction
#: a displacement at or below this fraction of the cruise displacement is slow; a long
#: enough run of slow ones (``STOP_STEPS``) is a stop, which carries no direction either
CRUISE_FRACTION = 0.2
CRUISE_PERCENTILE = 90.0
#: measurements the centroid must stay slow for the group to count as stopped (1 s at 0.1 s)
STOP_STEPS = 10


def travelling(step: np.ndarray, axis: int = -1, stop_steps: int | None = None) -> np.ndarray:
    """Whether each centroid displacement magnitude ``step`` (along ``axis``, the
    measurements) counts as travel: above ``STILL``, and not inside a stop. A stop is
    a run of consecutive displacements at or below ``CRUISE_FRACTION`` of the run's
    cruise displacement (its ``CRUISE_PERCENTILE``-th percentile) that lasts at least
    ``stop_steps`` measurements (default ``STOP_STEPS``) or reaches the last one (so a
    prefix's latest slow step, as the viewer streams it, counts as stopped).
    ``stop_steps=1`` is the rule before this window (every slow displacement is a
    stop); ``0`` turns the stop rule off (only ``STILL``). NaN (nobody in the
    formation at both ends) is no travel."""
    k = STOP_STEPS if stop_steps is None else int(stop_steps)
    if step.shape[axis] == 0 or k <= 0:
        return step > STILL
    if np.isnan(step).any():
        # NaN: a step with nobody in the formation at both ends, no displacement at all
        with warnings.catch_warnings():
            # a run with nobody in at any two consecutive steps: all NaN, no cruise
            warnings.simplefilter("ignore", RuntimeWarning)
            cruise = np.nanpercentile(step, CRUISE_PERCENTILE, axis=axis, keepdims=True)
    else:
        cruise = np.percentile(step, CRUISE_PERCENTILE, axis=axis, keepdims=True)
    slow = ~(step > CRUISE_FRACTION * cruise)  # NaN steps are slow
    if k > 1:
        slow = _long_runs(np.moveaxis(slow, axis, -1), k)
        slow = np.moveaxis(slow, -1, axis)
    moving: np.ndarray = (step > STILL) & ~slow
    return moving


def _long_runs(slow: np.ndarray, k: int) -> np.ndarray:
    """Of the True entries of ``slow`` (runs along the last axis), those in a run of at
    least ``k`` or in the run that reaches the last entry."""
    shape = slow.shape
    if slow.size == 0:
        return slow
    s = slow.reshape(-1, shape[-1])
    rows, t = s.shape
    # label the runs: a new label where a True follows a False or starts a row
    start = s & ~np.concatenate([np.zeros((rows, 1), dtype=bool), s[:, :-1]], axis=1)
    label = np.cumsum(start.ravel()).reshape(rows, t) * s
    length = np.bincount(label.ravel())
    keep = length >= k
    keep[0] = False  # label 0: not slow
    keep[label[:, -1]] = True  # a row's last run, if slow, runs to the end
    keep[0] = False
    out: np.ndarray = keep[label].reshape(shape)
    return out


def steered(phi: np.ndarray, frame: np.ndarray | None, *, axis: int = -1) -> np.ndarray:
    """The directions ``phi`` (..., T) of the frame of eq. 5.1 at measurements 1..T, with
    the heading of the frame the group steers by, ``frame`` (..., T+1) at measurements
    0..T (NaN: none), put in wherever it has one (:mod:`.formation`, "The frame the
    group steers by"); ``phi`` itself when ``frame`` is None. ``axis``: the steps' axis
    (-2 for the groups' (..., T, G) layout)."""
    if frame is None:
        return phi
    f = np.asarray(frame, dtype=float)
    later = [slice(None)] * f.ndim
    later[axis] = slice(1, None)
    f = f[tuple(later)]
    out: np.ndarray = np.where(np.isnan(f), phi, f)
    return out


def partial(mask: np.ndarray | None) -> bool:
    """Whether ``mask`` (robots in the formation per step) leaves any robot out."""
    return mask is not None and not bool(np.all(mask))
