"""``robosquad.reference``: a plain, scalar re-implementation of the engine's tick.

It is the test oracle for :class:`robosquad.engine.Engine`: one replica, Python
loops over robots, follow edges and obstacles, :mod:`math` for every function,
and the same counter-based random numbers (Philox4x32-10 addressed by seed,
tick, source and robot / edge / reading), computed by its own plain-Python
generator (:mod:`robosquad.reference.rng`). Slow on purpose and easy to check
line by line against the thesis equations (see ``docs/reference.md``).
"""

from .simulation import (
    Reading,
    ReferenceRecord,
    ReferenceSimulation,
    TickInfo,
    run_reference,
)
from .world import World, read_world

__all__ = [
    "Reading",
    "ReferenceRecord",
    "ReferenceSimulation",
    "TickInfo",
    "World",
    "read_world",
    "run_reference",
]
