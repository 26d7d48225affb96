"""The coordinator core: pure, typed, numpy and shapely only; no I/O, no clock."""

from fleetlight.core.arrival import ArrivalEstimator, NominalSpeedArrival
from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.conflicts import Conflict
from fleetlight.core.coordinator import Coordinator
from fleetlight.core.resolution import (
    Candidate,
    PaperPolicy,
    ResolutionPolicy,
    ZoneQueue,
    policy_from_name,
)
from fleetlight.core.static_zones import StaticZone
from fleetlight.core.types import Box, InvalidReport, RobotReport, Signal, SignalMap, Zone

__all__ = [
    "ArrivalEstimator",
    "Box",
    "Candidate",
    "Conflict",
    "Coordinator",
    "CoordinatorConfig",
    "InvalidReport",
    "NominalSpeedArrival",
    "PaperPolicy",
    "ResolutionPolicy",
    "RobotReport",
    "Signal",
    "SignalMap",
    "StaticZone",
    "Zone",
    "ZoneQueue",
    "policy_from_name",
]
