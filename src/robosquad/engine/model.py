"""The frozen, compiled model of a run: the team's constants packed for the kernels,
the behavior switches, the noise levels of every replica, and the control laws.

A :class:`Model` never changes during a tick. Switches and noise levels may change
between ticks (the viewer flips them live): :meth:`Model.with_switches` and
:meth:`Model.with_noise` return a new model that shares everything else.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..law import LawAssignment, fused_offer
from ..scenario.model import Scenario
from .goals import Navigation, initial_navigation
from .laws import assign_laws
from .packed import Packed, pack, pack_noise, pack_switches, packed_weights
from .team import NoiseLevels, Switches, Team, compile_team

__all__ = ["LawAssignment", "Model", "Packed", "compile_model", "pack", "pack_noise",
           "pack_switches", "packed_weights"]


@dataclass(frozen=True)
class Model:
    team: Team
    switches: Switches
    noise: NoiseLevels
    laws: tuple[LawAssignment, ...]
    #: the team's constants as the kernels take them (engine.packed.Packed)
    arrays: Packed = field(repr=False)
    sw: np.ndarray = field(repr=False)  # (N, 5) bool, columns SWITCH_NAMES
    nz: np.ndarray = field(repr=False)  # (R, 9) noise levels, NoiseLevels' field order
    #: every robot runs one law that offers a compiled stage (robosquad.law.Fused):
    #: one compiled call per tick
    fused: bool = False
    #: goal leaders' plans and what each replica's leader knows (engine.goals)
    nav: Navigation | None = None
    #: what the ticks work out once per model (engine.simulation: the law's offer, which
    #: robots may hold): not a field of the model's own, so ``dataclasses.replace`` (every
    #: change of a model, an event's included) starts a new model without it
    per_model: dict[str, Any] = field(default_factory=dict, init=False, repr=False,
                                      compare=False)

    @property
    def replicas(self) -> int:
        return int(self.nz.shape[0])

    def with_switches(self, switches: Switches) -> Model:
        return dataclasses.replace(self, switches=switches, sw=pack_switches(switches))

    def with_noise(self, noise: NoiseLevels) -> Model:
        if noise.replicas() != self.replicas:
            raise ValueError(f"noise levels for {noise.replicas()} replicas, model has "
                             f"{self.replicas}")
        return dataclasses.replace(self, noise=noise, nz=pack_noise(noise))


def compile_model(
    scenario: Scenario, replicas: int = 1, noise: NoiseLevels | None = None
) -> Model:
    """Compile a validated scenario (the engine reads no files)."""
    if not isinstance(scenario, Scenario):
        raise TypeError(f"compile_model takes a validated Scenario, not {type(scenario).__name__}"
                        "; read files with robosquad.load_scenario")
    team = compile_team(scenario)
    noise = noise.copy() if noise is not None else NoiseLevels.from_scenario(scenario, replicas)
    if noise.replicas() != replicas:
        raise ValueError(f"noise levels for {noise.replicas()} replicas, seeds for {replicas}")
    switches = Switches.from_scenario(scenario)
    arrays = pack(team)
    laws = assign_laws(scenario, team, arrays)
    return Model(
        team=team,
        switches=switches,
        noise=noise,
        laws=laws,
        arrays=arrays,
        sw=pack_switches(switches),
        nz=pack_noise(noise),
        # one law that offers its compiled stage: the whole tick in one compiled call
        # (and a perfect radio: the radio's stage runs on the split tick, engine.comms)
        fused=(len(laws) == 1 and fused_offer(laws[0].controller) is not None
               and not team.radio_used),
        nav=initial_navigation(scenario, replicas),
    )
