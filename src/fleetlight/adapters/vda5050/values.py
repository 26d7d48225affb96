"""The values of VDA 5050 messages as fleetlight reads and builds them (robot footprint,
errors, visualization, zone requests and responses, instant actions, a state as read), the
standard's timestamps and action ids, and the instant action types fleetlight sends.
:mod:`.messages` converts messages to and from them (and re-exports them).
"""

from __future__ import annotations

import datetime as _dt
import uuid
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from fleetlight.adapters.vda5050.profiles import Profile
from fleetlight.adapters.vda5050.topics import Release, Version
from fleetlight.core.types import RobotReport

__all__ = [
    "PAUSE",
    "REPLAN",
    "RESUME",
    "Action",
    "AgvError",
    "ConnectionState",
    "Footprint",
    "StateInfo",
    "Visualization",
    "ZoneRequest",
    "ZoneResponse",
    "iso_timestamp",
    "new_action_id",
    "parse_timestamp",
]

Spoken = Profile | Release | Version
"""What the functions of :mod:`.messages` and :mod:`.builders` accept as "how the fleet
speaks": a :class:`~.profiles.Profile`, a release, or a major version (``Version.V2`` is
2.1.0)."""

PAUSE = "startPause"
RESUME = "stopPause"
REPLAN = "fleetlight.replan"
"""fleetlight's own instant action asking for a new path (not in the standard; see
:func:`~.builders.replan_action`)."""

ConnectionState = str
"""``ONLINE``, ``OFFLINE``, ``HIBERNATING`` or ``CONNECTION_BROKEN`` (2.x:
``CONNECTIONBROKEN``, no ``HIBERNATING``)."""


def iso_timestamp(t: float) -> str:
    """POSIX seconds as VDA 5050 writes them: ISO 8601, UTC, milliseconds, ``Z``."""
    d = _dt.datetime.fromtimestamp(t, tz=_dt.UTC)
    return d.strftime("%Y-%m-%dT%H:%M:%S.") + f"{d.microsecond // 1000:03d}Z"


def parse_timestamp(s: str) -> float:
    """An ISO 8601 timestamp as POSIX seconds (``Z`` or an offset; no zone means UTC)."""
    d = _dt.datetime.fromisoformat(s.replace("Z", "+00:00").replace("z", "+00:00"))
    if d.tzinfo is None:
        d = d.replace(tzinfo=_dt.UTC)
    return d.timestamp()


def new_action_id() -> str:
    """A fresh, unique actionId (a UUID, as the standard suggests)."""
    return str(uuid.uuid4())


@dataclass(frozen=True, slots=True, kw_only=True)
class Footprint:
    """What the coordinator needs of a robot besides its state: disc radius (m), top
    speed (m/s) and, if known, braking deceleration (m/s^2)."""

    radius: float = 0.5
    max_speed: float = 1.0
    max_decel: float | None = None
    state_interval: float | None = None
    """The factsheet's ``protocolLimits.timing.defaultStateInterval`` (s), if given."""


@dataclass(frozen=True, slots=True, kw_only=True)
class AgvError:
    """One entry of ``state.errors``: type, level (``WARNING`` / ``FATAL``, 3.0 also
    ``URGENT`` / ``CRITICAL``), description and references (key, value)."""

    error_type: str
    level: str
    description: str = ""
    references: tuple[tuple[str, str], ...] = ()

    def refers_to(self, key: str, value: str) -> bool:
        return (key, value) in self.references


@dataclass(frozen=True, slots=True, kw_only=True)
class Visualization:
    """A ``visualization`` message as fleetlight reads it: where the robot is now."""

    timestamp: float
    map_id: str
    position: tuple[float, float]
    theta: float
    speed: float | None
    """|(vx, vy)| (m/s); None when the message has no velocity."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ZoneRequest:
    """One entry of ``state.zoneRequests``."""

    request_id: str
    request_type: str
    """``ACCESS`` or ``REPLANNING``."""
    zone_id: str
    zone_set_id: str
    status: str
    """``REQUESTED``, ``GRANTED``, ``REVOKED`` or ``EXPIRED``."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ZoneResponse:
    """One entry of a ``responses`` message."""

    request_id: str
    grant_type: str
    """``GRANTED``, ``QUEUED``, ``REVOKED`` or ``REJECTED``."""
    lease_expiry: float | None = None
    """POSIX seconds, or None for no lease."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Action:
    """An instant action: type, id and parameters (key, JSON value)."""

    action_type: str
    action_id: str
    parameters: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True, slots=True, kw_only=True)
class StateInfo:
    """A state as fleetlight reads it."""

    report: RobotReport
    timestamp: float
    """The message's own ``timestamp`` (POSIX seconds, the robot's clock)."""
    map_id: str
    paused: bool | None
    """``state.paused`` (None when the robot does not send it)."""
    driving: bool
    action_states: Mapping[str, str]
    """actionId -> actionStatus, from ``instantActionStates`` and ``actionStates``."""
    zone_requests: tuple[ZoneRequest, ...]
    errors: tuple[AgvError, ...] = ()
