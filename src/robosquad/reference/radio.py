"""The radio's channel and the fields of view, in plain Python (the engine's
counterpart is :mod:`robosquad.engine.radio`; the rules are docs/model.md's
"Radio" and "Field of view").

A follow link's channel is a two-state chain, good or bad, stepped once a tick
with two uniforms on [0, 1) drawn at (tick, communication, sub-draw 2, edge):

* good: it turns bad when the first is below ``p_good_to_bad``;
* bad: it turns good when the first is at least ``1 - p_bad_to_good`` (it stays
  bad below that);
* after the step, a message in the bad state is lost when the second is below
  ``loss_in_bad``; in the good state none is.

Independent loss with probability ``p`` is the chain with ``p`` for both
thresholds and ``loss_in_bad = 1``: bad (lost) whenever the first draw is below
``p``, whatever the state was.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from . import rng as philox

SUB_CHANNEL = 2


@dataclass(frozen=True)
class Channel:
    """The thresholds of a link's chain (see the module text)."""

    to_bad: float  # good -> bad below this
    stay_bad: float  # bad stays bad below this
    loss_in_bad: float

    @classmethod
    def of(cls, loss: Any) -> Channel:
        """The channel of ``communication.loss`` (a probability or a burst model)."""
        if isinstance(loss, int | float):
            return cls(float(loss), float(loss), 1.0)
        if isinstance(loss, dict):
            gb, bg, lb = loss["p_good_to_bad"], loss["p_bad_to_good"], loss["loss_in_bad"]
        else:
            gb, bg, lb = loss.p_good_to_bad, loss.p_bad_to_good, loss.loss_in_bad
        return cls(float(gb), 1.0 - float(bg), float(lb))

    def step(self, bad: bool, key, tick: int, edge: int) -> tuple[bool, bool]:
        """(bad after this tick, this tick's message lost) of link ``edge``."""
        if not bad and self.to_bad <= 0.0:
            return False, False  # a good link that never turns bad: nothing drawn
        u, w = philox.unit_pair(key, tick, philox.COMMUNICATION, SUB_CHANNEL, edge)
        bad = u < (self.stay_bad if bad else self.to_bad)
        return bad, bad and w < self.loss_in_bad


def in_view(bearing: float, field_of_view_deg: float) -> bool:
    """The bearing (radians, robot frame) lies in a field of view of that many
    degrees centred on the heading, edges included; 360 is all round."""
    half = math.radians(field_of_view_deg) / 2.0
    return half >= math.pi or abs(bearing) <= half
