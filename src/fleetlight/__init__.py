"""fleetlight: virtual traffic lights for robot fleets.

Robots plan their own paths; the :class:`Coordinator` detects conflicts between the
planned paths, forms zones and tells each robot STOP or GO.
"""

from importlib.metadata import PackageNotFoundError, version

from fleetlight.core import (
    ArrivalEstimator,
    Box,
    Candidate,
    Conflict,
    Coordinator,
    CoordinatorConfig,
    Deadlock,
    DeadlockKind,
    InvalidReport,
    NominalSpeedArrival,
    PaperPolicy,
    PrecedencePolicy,
    ReplanReason,
    ReplanRequest,
    ResolutionPolicy,
    RobotReport,
    Signal,
    SignalMap,
    StaticZone,
    Zone,
    ZoneDecision,
    ZoneQueue,
    policy_from_name,
)

try:
    __version__ = version("fleetlight")
except PackageNotFoundError:  # running from a source tree without installing
    __version__ = "0+unknown"

__all__ = [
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
    "__version__",
    "policy_from_name",
]
