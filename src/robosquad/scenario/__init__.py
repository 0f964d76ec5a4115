"""Scenario layer: declarative, validated data. Imports nothing from the engine."""

from .graph import FollowGraphError, depth, find_cycle, topological_order
from .loader import ScenarioError, load_scenario
from .model import SCHEMA_VERSION, Scenario

__all__ = [
    "SCHEMA_VERSION",
    "FollowGraphError",
    "Scenario",
    "ScenarioError",
    "depth",
    "find_cycle",
    "load_scenario",
    "topological_order",
]
