"""Engine layer: state, sensing, controllers, actuation and integration, compiled.

``step(model, state) -> (state, info)`` is the pure tick; :class:`Engine` keeps a
model and a state for callers that step a run by hand.
"""

from .checkpoint import Checkpoint, scenario_digest
from .jit import compiling_beside
from .model import Model, compile_model
from .navigation import frame_headings, frame_leaders, planned_routes
from .simulation import Engine, Record, Sensed, initial_state, step
from .state import State, StepInfo
from .team import NoiseLevels, Switches, Team, compile_team

__all__ = [
    "Checkpoint",
    "Engine",
    "Model",
    "NoiseLevels",
    "Record",
    "Sensed",
    "State",
    "StepInfo",
    "Switches",
    "Team",
    "compile_model",
    "compile_team",
    "compiling_beside",
    "frame_headings",
    "frame_leaders",
    "initial_state",
    "scenario_digest",
    "planned_routes",
    "step",
]
