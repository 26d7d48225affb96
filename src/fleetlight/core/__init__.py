"""The coordinator core: pure and typed (numpy, shapely, scipy, networkx); no I/O, no clock.

The values (reports, signals, zones, configs) load with the package; the stages that run
numba kernels (:class:`Coordinator`, the policies, :class:`Conflict`) load on first use, so
that a module needing only the vocabulary (an adapter's conversions, a config parser) does
not start numba.

>>> import fleetlight.core as core
>>> core.Signal.GO.value, core.Coordinator.__name__
('GO', 'Coordinator')
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from fleetlight.core.arrival import ArrivalEstimator, NominalSpeedArrival
from fleetlight.core.config import CoordinatorConfig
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

if TYPE_CHECKING:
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

_ON_FIRST_USE = {
    "Conflict": "fleetlight.core.conflicts",
    "STAGES": "fleetlight.core.coordinator",
    "Coordinator": "fleetlight.core.coordinator",
    "PrecedencePolicy": "fleetlight.core.precedence",
    "Candidate": "fleetlight.core.resolution",
    "PaperPolicy": "fleetlight.core.resolution",
    "ResolutionPolicy": "fleetlight.core.resolution",
    "ZoneDecision": "fleetlight.core.resolution",
    "ZoneQueue": "fleetlight.core.resolution",
    "policy_from_name": "fleetlight.core.resolution",
}
"""The names that load their module (and numba) when first read (PEP 562)."""


def __getattr__(name: str) -> Any:
    module = _ON_FIRST_USE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # read once: later lookups are plain attributes
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
