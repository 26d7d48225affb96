"""The coordinator core: pure and typed (numpy, shapely, scipy, networkx); no I/O, no clock."""

from fleetlight.core.arrival import ArrivalEstimator, NominalSpeedArrival
from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.conflicts import Conflict
from fleetlight.core.coordinator import STAGES, Coordinator
from fleetlight.core.precedence import PrecedencePolicy
from fleetlight.core.resolution import (
    Candidate,
    PaperPolicy,
    ResolutionPolicy,
    ZoneDecision,
    ZoneQueue,
    policy_from_name,
)
from fleetlight.core.static_zones import StaticZone
from fleetlight.core.types import (
    Box,
    Deadlock,
    DeadlockKind,
    InvalidReport,
    ReplanReason,
    ReplanRequest,
    RobotReport,
    Signal,
    SignalMap,
    Zone,
)

__all__ = [
    "STAGES",
    "ArrivalEstimator",
    "Box",
    "Candidate",
    "Conflict",
    "Coordinator",
    "CoordinatorConfig",
    "Deadlock",
    "DeadlockKind",
    "InvalidReport",
    "NominalSpeedArrival",
    "PaperPolicy",
    "PrecedencePolicy",
    "ReplanReason",
    "ReplanRequest",
    "ResolutionPolicy",
    "RobotReport",
    "Signal",
    "SignalMap",
    "StaticZone",
    "Zone",
    "ZoneDecision",
    "ZoneQueue",
    "policy_from_name",
]
