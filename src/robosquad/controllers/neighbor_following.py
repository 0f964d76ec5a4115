"""Tang's neighbor following (thesis ch. 3-4), the default law.

Keep formation toward the desired point of eqs. 3.7-3.11 with dynamic prediction
(3.12-3.15); leader heading and speed communicated or estimated (3.16-3.22);
several leaders combined by a weighted mean (3.3); the blind rule (hold the last
formation force while no leader is visible, 4.3.2 B); goal, avoid obstacle and
local-minimum escape (4.3.2 A, C, D); all summed by eq. 4.1.

Its arithmetic lives in :func:`robosquad.engine.tick.nf_robot` (compiled), used
both by the fused tick when every robot runs this law and, through
:meth:`NeighborFollowing.command`, on the split path beside other laws.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar, Literal

import numpy as np

from ..law import PERCEPTS, Command, Context, ControllerError, Fused, Percepts
from ..scenario.model import SWITCH_NAMES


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

    def fused(self) -> Fused:
        """The offer to run inside the engine's compiled tick (:class:`robosquad.law.Fused`)."""
        from ..engine.jit import DIGEST
        from ..engine.tick import nf_robot

        return Fused(robot=nf_robot, memory=self.MEMORY, key=f"neighbor_following_{DIGEST}")

    def init_memory(self, replicas: int) -> dict[str, np.ndarray]:
        from ..engine.kernels import (  # compiled: imported when a run starts
            BLIND_DEAD_RECKON,
            BLIND_MODE,
            EST_WINDOW,
        )

        R, N, E = replicas, self.context.n, self.context.n_edges
        window = int(self.arrays["sc"][EST_WINDOW])
        # the rules' memory is sized to nothing when their rule is off: every tick
        # copies the memory, and these would be copied unread
        e_reck = E if self.arrays["sc"][BLIND_MODE] == BLIND_DEAD_RECKON else 0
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
        from ..engine.tick import kernels

        a = self.arrays
        sw = np.ascontiguousarray(np.stack([switches[n] for n in SWITCH_NAMES], axis=1),
                                  dtype=np.bool_)
        p = percepts
        R = p.replica_count()  # the leaders' arrays' first axis: this law needs them
        goal = p.goal if p.goal is not None else np.zeros((R, self.context.n, 2))
        out = kernels(False)["control_nf"](
            p.tick, p.leader_distance, p.leader_bearing, p.leader_visible, p.leader_heading,
            p.leader_speed, goal, p.heading, p.obstacle_start, p.obstacle_distance,
            p.obstacle_bearing, p.odometry, *(memory[k] for k in self.MEMORY), a["rp"],
            a["sc"], sw, a["has_leaders"], a["estart"], a["ed2"], a["egcs"], a["eweight"],
            np.ascontiguousarray(robots, dtype=np.int64),
        )
        (force, held, prev_meas, prev_valid, beta_mem, esc, blind, _seen, form, goal_f,
         avoid_f, esc_f, pp, beta, shift) = out
        mem = dict(zip(self.MEMORY, (held, prev_meas, prev_valid, beta_mem, esc, *blind),
                       strict=True))
        info = {"formation_force": form, "goal_force": goal_f, "avoid_force": avoid_f,
                "escape_force": esc_f, "predicted_point": pp, "beta": beta,
                "prediction_shift": shift}
        return Command(force, mem, "force", info)
