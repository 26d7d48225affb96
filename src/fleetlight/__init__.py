"""fleetlight: virtual traffic lights for robot fleets.

Robots plan their own paths; the :class:`Coordinator` detects conflicts between the
planned paths, forms zones and tells each robot STOP or GO. The coordinator and its
policies load on first use (they start numba); the values load with the package.
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING, Any

from fleetlight.core import (
    ArrivalEstimator,
    Box,
    CoordinatorConfig,
    Deadlock,
    DeadlockKind,
    InvalidReport,
    NominalSpeedArrival,
    ReplanReason,
    ReplanRequest,
    RobotReport,
    Signal,
    SignalMap,
    StaticZone,
    Zone,
)

if TYPE_CHECKING:
    from fleetlight.core import (
        Candidate,
        Conflict,
        Coordinator,
        PaperPolicy,
        PrecedencePolicy,
        ResolutionPolicy,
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

_FROM_CORE = frozenset(
    {
        "Candidate",
        "Conflict",
        "Coordinator",
        "PaperPolicy",
        "PrecedencePolicy",
        "ResolutionPolicy",
        "ZoneDecision",
        "ZoneQueue",
        "policy_from_name",
    }
)
"""Names :mod:`fleetlight.core` loads on first use (with numba), read through it."""


def __getattr__(name: str) -> Any:
    if name not in _FROM_CORE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module("fleetlight.core"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
