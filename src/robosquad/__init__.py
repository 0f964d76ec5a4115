"""robosquad: decentralized formation marching of differential-drive robots.

Scenario (declarative data) -> engine (a pure compiled step over arrays) -> metrics ->
front ends (CLI, sweeps, viewer). See README.md and docs/.
"""

from .api import (
    NOISE_FIELDS,
    Result,
    Simulation,
    simulate,
    simulate_batch,
    with_overrides,
)
from .engine import Checkpoint
from .scenario import Scenario, ScenarioError, load_scenario

__version__ = "0.1.0"

__all__ = [
    "NOISE_FIELDS",
    "Checkpoint",
    "Result",
    "Scenario",
    "ScenarioError",
    "Simulation",
    "__version__",
    "load_scenario",
    "simulate",
    "simulate_batch",
    "with_overrides",
]
