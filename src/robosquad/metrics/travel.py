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
#: a displacement below this fraction of the cruise displacement carries none either
CRUISE_FRACTION = 0.2
CRUISE_PERCENTILE = 90.0


def travelling(step: np.ndarray, axis: int = -1) -> np.ndarray:
    """Whether each centroid displacement magnitude ``step`` (along ``axis``, the
    measurements) counts as travel: above ``STILL`` and above ``CRUISE_FRACTION`` of
    the run's cruise displacement (its ``CRUISE_PERCENTILE``-th percentile)."""
    if step.shape[axis] == 0:
        return step > STILL
    if np.isnan(step).any():
        # NaN: a step with nobody in the formation at both ends, no displacement at all
        with warnings.catch_warnings():
            # a run with nobody in at any two consecutive steps: all NaN, no cruise
            warnings.simplefilter("ignore", RuntimeWarning)
            cruise = np.nanpercentile(step, CRUISE_PERCENTILE, axis=axis, keepdims=True)
        kept: np.ndarray = (step > STILL) & (step > CRUISE_FRACTION * cruise)
        return kept
    cruise = np.percentile(step, CRUISE_PERCENTILE, axis=axis, keepdims=True)
    moving: np.ndarray = (step > STILL) & (step > CRUISE_FRACTION * cruise)
    return moving


def partial(mask: np.ndarray | None) -> bool:
    """Whether ``mask`` (robots in the formation per step) leaves any robot out."""
    return mask is not None and not bool(np.all(mask))
