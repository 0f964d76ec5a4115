"""The radio's channel and the sensors' fields of view, as pure compiled functions.

Everything here is a function of its arguments: the random numbers are the
counter-based Philox draws of :mod:`.rng`, addressed by (seed, tick,
``communication``, sub-draw :data:`SUB_CHANNEL`, follow edge), so a link's channel
does not depend on the batch, the thread count or the order of work.
:mod:`robosquad.reference.radio` is the plain-Python counterpart the tests hold
these against; ``docs/model.md`` ("Radio", "Field of view") states the rules.

The channel of a link is a two-state (Gilbert-Elliott) chain stepped once a tick:
from the good state it turns bad when the first draw is below ``t_good``; in the
bad state it stays bad when the first draw is below ``t_bad``; a message in the
bad state is lost when the second draw is below ``loss_bad``, and none is lost in
the good state. So the burst model ``(p_good_to_bad, p_bad_to_good, loss_in_bad)``
is ``t_good = p_good_to_bad``, ``t_bad = 1 - p_bad_to_good``; and independent loss
with probability ``p`` is ``t_good = t_bad = p``, ``loss_bad = 1``: the chain is
then bad with probability ``p`` every tick whatever it was before, which is
independent loss (one draw below ``p``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .jit import njit
from .rng import COMMUNICATION, unit_pair

#: the communication source's sub-draw of the channel (sub 0: orientation error of
#: a follow edge, sub 1: of a ``neighbors`` reading)
SUB_CHANNEL = 2
#: communication.fallback, in the order of scenario.model.FALLBACKS
FALLBACK_ESTIMATE, FALLBACK_LAST = 0, 1

_BURST = ("p_good_to_bad", "p_bad_to_good", "loss_in_bad")
stage = njit(_nrt=False, inline="always")


def channel_parameters(loss: Any) -> tuple[float, float, float]:
    """(t_good, t_bad, loss_bad) of ``communication.loss``: a probability, or a
    burst model (anything with ``p_good_to_bad``, ``p_bad_to_good``,
    ``loss_in_bad``; a mapping with those keys as well)."""
    if isinstance(loss, int | float):
        p = float(loss)
        return p, p, 1.0
    d = loss if isinstance(loss, dict) else {k: getattr(loss, k) for k in _BURST}
    return float(d["p_good_to_bad"]), 1.0 - float(d["p_bad_to_good"]), float(d["loss_in_bad"])


@stage
def channel_step(bad: bool, u: float, w: float, t_good: float, t_bad: float,
                 loss_bad: float) -> tuple[bool, bool]:
    """One tick of a link's channel from its state ``bad``, given the tick's two
    draws ``u``, ``w`` on [0, 1): (bad after this tick, this tick's message lost)."""
    now_bad = u < (t_bad if bad else t_good)
    return now_bad, now_bad and w < loss_bad


@stage
def channel(key: NDArray[np.uint64], tick: int, e: int, bad: bool, t_good: float,
            t_bad: float, loss_bad: float) -> tuple[bool, bool]:
    """:func:`channel_step` of follow edge ``e`` at ``tick`` with its own draws; no
    draw when nothing can happen (a good link that never turns bad)."""
    if not bad and t_good <= 0.0:
        return False, False
    u, w = unit_pair(key, tick, COMMUNICATION, SUB_CHANNEL, e, 0)
    return channel_step(bad, u, w, t_good, t_bad, loss_bad)


@stage
def in_view(bearing: float, half: float) -> bool:
    """A bearing (robot frame, radians in [-pi, pi]) lies within a field of view
    of half-angle ``half`` centred on the heading; the edges belong to it, and a
    half-angle of pi or more is all round."""
    return half >= math.pi or abs(bearing) <= half


@stage
def message_slot(tick: int, depth: int) -> int:
    """Where the message sent at ``tick`` lives in a ring buffer of ``depth``."""
    return tick % depth


@njit()
def channel_run(key: NDArray[np.uint64], e: int, ticks: int, t_good: float, t_bad: float,
                loss_bad: float, out: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """The first ``ticks`` ticks of edge ``e``'s channel from the good state: lost
    or not into ``out`` (for the statistical tests and the study's plots)."""
    bad = False
    for t in range(ticks):
        bad, out[t] = channel(key, t, e, bad, t_good, t_bad, loss_bad)
    return out
