"""Engine layer: state, sensing, behaviours, actuation and integration, vectorized."""

from .simulation import Engine, Record, State, StepInfo
from .team import NoiseLevels, Switches, Team, compile_team

__all__ = [
    "Engine",
    "NoiseLevels",
    "Record",
    "State",
    "StepInfo",
    "Switches",
    "Team",
    "compile_team",
]
