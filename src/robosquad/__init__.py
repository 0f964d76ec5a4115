"""robosquad: decentralized formation marching of differential-drive robots.

Scenario (declarative data) -> engine (a pure compiled step over arrays) -> metrics ->
front ends (CLI, sweeps, viewer). See README.md and docs/.
"""

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover - the names below, for type checkers
    from .api import NOISE_FIELDS, Result, Simulation, simulate, simulate_batch, with_overrides
    from .engine import Checkpoint
    from .scenario import Scenario, ScenarioError, load_scenario

# Imported on first use (PEP 562): `import robosquad` alone, which every command of
# the CLI does, must not pay for numba and pydantic before it has parsed its options.
_LAZY = {
    "NOISE_FIELDS": "api",
    "Result": "api",
    "Simulation": "api",
    "simulate": "api",
    "simulate_batch": "api",
    "with_overrides": "api",
    "Checkpoint": "engine",
    "Scenario": "scenario",
    "ScenarioError": "scenario",
    "load_scenario": "scenario",
}


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'robosquad' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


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
