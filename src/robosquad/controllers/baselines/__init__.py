"""Baseline formation controllers, for comparison with Tang's neighbor following.

Each is a plug-in law (:class:`robosquad.controllers.Controller`), registered
under its name by :mod:`robosquad.controllers`. They share the built-in law's
force map, blind rule, goal, avoid and escape behaviors and the engine's sensors
(:mod:`.common`); they differ only in whom they track and how. See
``docs/controllers.md`` ("Baseline controllers") and ``docs/compare.md``.
"""

from .consensus import Consensus
from .distance_rigid import DistanceRigid, rigidity_rank
from .leader_referenced import LeaderReferenced
from .local_center import LocalCenter
from .neighbor_referenced import NeighborReferenced
from .unit_center import UnitCenterReferenced

BASELINES = (LeaderReferenced, UnitCenterReferenced, NeighborReferenced, LocalCenter,
             Consensus, DistanceRigid)

__all__ = ["BASELINES", "Consensus", "DistanceRigid", "LeaderReferenced", "LocalCenter",
           "NeighborReferenced", "UnitCenterReferenced", "rigidity_rank"]
