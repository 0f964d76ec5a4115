"""Tang's neighbor following (thesis ch. 3-4), the default law.

Keep formation toward the desired point of eqs. 3.7-3.11 with dynamic prediction
(3.12-3.15); leader heading and speed communicated or estimated (3.16-3.22);
several leaders combined by a weighted mean (3.3); the blind rule (hold the last
formation force while no leader is visible, 4.3.2 B); goal, avoid obstacle and
local-minimum escape (4.3.2 A, C, D); all summed by eq. 4.1.

Its arithmetic is compiled (:mod:`robosquad.controllers.kernels`): the law offers
its per-robot stage to the engine (:meth:`NeighborFollowing.fused`), which runs it
inside the fused tick when every robot runs this law; beside other laws,
:meth:`NeighborFollowing.command` runs the same stage over the split tick's
percepts.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar, Literal

import numpy as np

from ..law import PERCEPTS, Command, Context, ControllerError, Fused, Percepts


class NeighborFollowing:
    name: ClassVar[str] = "neighbor-following"
    needs: ClassVar[frozenset[str]] = PERCEPTS - {"neighbors"}
    communication: ClassVar[Literal["none", "optional", "required"]] = "optional"

    def __init__(self, context: Context, params: Mapping[str, Any]) -> None:
        if params:
            raise ControllerError(
                "controller.laws.neighbor-following",
                f"takes no parameters here (they are the controller section's own fields), "
                f"got {sorted(params)}",
            )
        if context.engine_arrays is None:
            raise ControllerError("controller.law", "neighbor-following needs the engine's "
                                  "packed constants")
        self.context = context
        self.arrays = context.engine_arrays

    #: the memory arrays, in the order the compiled kernels take and return them
    MEMORY = ("held_force", "prev_meas", "prev_valid", "beta_memory", "escape_side",
              "reckoned", "blind_ticks", "held_heading", "history", "history_count")

    def stage(self) -> Fused:
        """The law's compiled stage (:class:`robosquad.law.Fused`), the same on both
        ticks: the compass is read by the hold-world rule only."""
        from ..engine.kernels import BLIND_HOLD_WORLD, BLIND_MODE
        from .kernels import DIGEST, avoid_reach, nf_stage

        return Fused(robot=nf_stage, memory=self.MEMORY, key=f"neighbor_following_{DIGEST}",
                     compass=bool(self.arrays.scalars[BLIND_MODE] == BLIND_HOLD_WORLD),
                     reading_reach=avoid_reach)

    #: the offer to run inside the engine's fused tick (a subclass states its own)
    fused = stage

    def init_memory(self, replicas: int) -> dict[str, np.ndarray]:
        from ..engine.kernels import (  # compiled: imported when a run starts
            BLIND_DEAD_RECKON,
            BLIND_MODE,
            EST_WINDOW,
        )

        R, N, E = replicas, self.context.n, self.context.n_edges
        window = int(self.arrays.scalars[EST_WINDOW])
        # the rules' memory is sized to nothing when their rule is off: every tick
        # copies the memory, and these would be copied unread
        e_reck = E if self.arrays.scalars[BLIND_MODE] == BLIND_DEAD_RECKON else 0
        e_hist = E if window > 1 else 0
        return {
            "held_force": np.zeros((R, N, 2)),  # last formation force (blind rule)
            "prev_meas": np.zeros((R, E, 2)),  # last visible measurement B, follower frame
            "prev_valid": np.zeros((R, E), dtype=bool),
            "beta_memory": np.zeros((R, E)),  # last estimated beta
            "escape_side": np.zeros((R, N)),  # -1 right, +1 left, 0 not escaping
            # dead-reckon: each leader as last seen or reckoned: x, y (own frame), beta,
            # speed, 1 once it has been seen
            "reckoned": np.zeros((R, e_reck, 5)),
            "blind_ticks": np.zeros((R, N)),  # ticks since a leader was last seen
            "held_heading": np.zeros((R, N)),  # compass heading when the force was held
            # estimation window: the last sightings (x, y, tick), own frame, and how many
            "history": np.zeros((R, e_hist, window, 3)),
            "history_count": np.zeros((R, e_hist), dtype=np.int64),
        }

    def command(
        self,
        percepts: Percepts,
        memory: dict[str, np.ndarray],
        robots: np.ndarray,
        switches: Mapping[str, np.ndarray],
    ) -> Command:
        from ..engine.laws import stage_command  # the stage of the fused tick, split

        return stage_command(self.stage(), percepts, memory, robots, switches, self.arrays)
