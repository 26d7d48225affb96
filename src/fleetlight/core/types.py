"""Value types of the coordinator: what robots report and what they are told.

Units are the caller's: one length unit (metres on robots, cells in the simulator)
and seconds. Angles are radians.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import MISSING, dataclass, field
from enum import Enum, StrEnum
from typing import Any

import numpy as np

from fleetlight.core._typing import Box, FloatArray

__all__ = [
    "Box",
    "Deadlock",
    "DeadlockKind",
    "InvalidReport",
    "ReplanReason",
    "ReplanRequest",
    "RobotReport",
    "Signal",
    "SignalMap",
    "Zone",
]


class InvalidReport(ValueError):
    """A robot report that cannot be used; names the robot and the offending field."""

    def __init__(self, robot_id: str, field: str, reason: str) -> None:
        self.robot_id = robot_id
        self.field = field
        self.reason = reason
        super().__init__(f"robot {robot_id!r}: {field}: {reason}")


class Signal(Enum):
    """What the virtual traffic light tells one robot."""

    GO = "GO"
    STOP = "STOP"


class DeadlockKind(StrEnum):
    """What kind of deadlock the coordinator found (``Deadlock.kind``); each compares
    equal to its value, so ``kind == "cycle"`` holds."""

    CYCLE = "cycle"
    """Held robots, each waiting for the next (``precedence``)."""
    HEAD_ON = "head-on"
    """Two robots in each other's way, neither able to go first."""
    OCCUPANT = "occupant"
    """A robot waiting for one that will not move (parked, stale, failed)."""
    STALLED = "stalled"
    """A robot waiting for one told GO that stands still (``precedence``)."""
    BLOCKED = "blocked"
    """``paper``: a held robot stands in the way of the robot it waits for."""


class ReplanReason(StrEnum):
    """Why the coordinator asks a robot to replan (``ReplanRequest.reason``): the
    deadlock kinds, and ``detour`` (a long wait behind a moving robot)."""

    CYCLE = "cycle"
    HEAD_ON = "head-on"
    OCCUPANT = "occupant"
    STALLED = "stalled"
    BLOCKED = "blocked"
    DETOUR = "detour"
    """``precedence``: waiting would take longer than ``detour_after``."""


def _finite(robot_id: str, name: str, value: Any) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidReport(robot_id, name, f"expected a number, got {value!r}") from None
    if not math.isfinite(x):
        raise InvalidReport(robot_id, name, f"must be finite, got {x}")
    return x


def _point(robot_id: str, name: str, value: Any) -> tuple[float, float]:
    try:
        x, y = value
    except (TypeError, ValueError):
        raise InvalidReport(robot_id, name, f"expected (x, y), got {value!r}") from None
    return (_finite(robot_id, f"{name}.x", x), _finite(robot_id, f"{name}.y", y))


def _path(robot_id: str, value: Any) -> FloatArray | None:
    if value is None:
        return None
    if (
        isinstance(value, np.ndarray)
        and value.dtype == np.float64
        and value.ndim == 2
        and value.shape[1] == 2
        and len(value) >= 2
        and not value.flags.writeable
    ):
        # an already frozen array (e.g. the same plan re-sent every step): no copy, so
        # the coordinator recognises an unchanged path by identity
        if not np.isfinite(value).all():
            bad = int(np.flatnonzero(~np.isfinite(value).all(axis=1))[0])
            raise InvalidReport(
                robot_id, f"path[{bad}]", f"must be finite, got {value[bad].tolist()}"
            )
        return value
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidReport(robot_id, "path", "expected a sequence of (x, y) points") from None
    if arr.size == 0:
        raise InvalidReport(robot_id, "path", "is empty (pass path=None for no path)")
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InvalidReport(robot_id, "path", f"expected shape (n, 2), got {arr.shape}")
    if arr.shape[0] < 2:
        raise InvalidReport(robot_id, "path", "needs at least two points")
    finite = np.isfinite(arr).all(axis=1)
    if not finite.all():
        i = int(np.flatnonzero(~finite)[0])
        raise InvalidReport(robot_id, f"path[{i}]", f"must be finite, got {arr[i].tolist()}")
    arr.setflags(write=False)
    return arr


def _path_times(robot_id: str, value: Any, path: FloatArray | None) -> FloatArray | None:
    if value is None:
        return None
    if path is None:
        raise InvalidReport(robot_id, "path_times", "given without a path")
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidReport(robot_id, "path_times", "expected a sequence of numbers") from None
    if arr.shape != (len(path),):
        raise InvalidReport(
            robot_id,
            "path_times",
            f"expected {len(path)} times (one per path point), got shape {arr.shape}",
        )
    finite = np.isfinite(arr)
    if not finite.all():
        i = int(np.flatnonzero(~finite)[0])
        raise InvalidReport(robot_id, f"path_times[{i}]", f"must be finite, got {arr[i]}")
    back = np.flatnonzero(np.diff(arr) < 0)
    if len(back):
        i = int(back[0]) + 1
        raise InvalidReport(
            robot_id, f"path_times[{i}]", f"goes backwards: {arr[i]} after {arr[i - 1]}"
        )
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class RobotReport:
    """One robot's state and plan, as sent to the coordinator (paper, Section 3).

    Validated on construction: bad values raise :class:`InvalidReport`.

    >>> r = RobotReport(robot_id="a", position=(0, 0), heading=0.0, speed=0.0,
    ...                 max_speed=1.0, radius=0.5, path=[(0, 0), (4, 0)], stamp=0.0)
    >>> r.path.shape
    (2, 2)
    """

    robot_id: str
    position: tuple[float, float]
    heading: float
    speed: float
    max_speed: float
    radius: float
    path: FloatArray | None
    """Planned path, an ``(n, 2)`` polyline from the robot to its goal; ``None`` for no plan."""
    stamp: float
    """Time of the measurement, seconds, on the coordinator's clock."""
    max_decel: float | None = None
    """Optional: the robot's braking deceleration (length/s^2). The ``precedence`` policy
    uses it for stopping distances; without it, ``CoordinatorConfig.brake_time``."""
    intent: str | None = None
    """Optional movement label for static zones (for example ``"north:left"``)."""
    path_version: int | None = field(default=None)
    """Optional: a counter the robot bumps at every (re)plan. When given, the coordinator
    recomputes path geometry only when it changes; otherwise it compares the points."""
    path_times: FloatArray | None = None
    """Optional: the robot's own arrival time at each point of ``path`` (absolute seconds
    on the coordinator's clock, one per point, non-decreasing), e.g. VDA 5050 ETAs.
    Conflict detection then uses them for this robot instead of its arrival estimator."""
    stop_refused: bool = False
    """Optional: the robot's own side says it is not obeying its last STOP (an adapter's
    judgement: the command was refused, failed or never confirmed, e.g. a VDA 5050 FAILED
    ``startPause``). The coordinator then treats the robot as one that will not stop:
    every robot in conflict with it is held until it is seen standing or past."""

    def __post_init__(self) -> None:
        rid = self.robot_id
        if not isinstance(rid, str) or not rid:
            raise InvalidReport(str(rid), "robot_id", "must be a non-empty string")
        object.__setattr__(self, "position", _point(rid, "position", self.position))
        object.__setattr__(self, "heading", _finite(rid, "heading", self.heading))
        for name in ("speed", "max_speed", "radius"):
            v = _finite(rid, name, getattr(self, name))
            if v < 0:
                raise InvalidReport(rid, name, f"must be >= 0, got {v}")
            object.__setattr__(self, name, v)
        if self.max_speed == 0:
            raise InvalidReport(rid, "max_speed", "must be > 0")
        if self.max_decel is not None:
            v = _finite(rid, "max_decel", self.max_decel)
            if not v > 0:
                raise InvalidReport(rid, "max_decel", f"must be > 0, got {v}")
            object.__setattr__(self, "max_decel", v)
        object.__setattr__(self, "stamp", _finite(rid, "stamp", self.stamp))
        object.__setattr__(self, "path", _path(rid, self.path))
        object.__setattr__(self, "path_times", _path_times(rid, self.path_times, self.path))
        if self.intent is not None and not isinstance(self.intent, str):
            raise InvalidReport(rid, "intent", f"expected a string, got {self.intent!r}")
        if not isinstance(self.stop_refused, bool):
            raise InvalidReport(
                rid, "stop_refused", f"expected true or false, got {self.stop_refused!r}"
            )

    @classmethod
    def trusted(
        cls,
        *,
        robot_id: str,
        position: tuple[float, float],
        heading: float,
        speed: float,
        max_speed: float,
        radius: float,
        path: FloatArray | None,
        stamp: float,
        max_decel: float | None = None,
        intent: str | None = None,
        path_version: int | None = None,
        path_times: FloatArray | None = None,
        stop_refused: bool = False,
    ) -> RobotReport:
        """A report built without validation, for trusted in-process callers that
        already hold clean values (the simulator): ``path`` must be a read-only float
        ``(n, 2)`` array, n >= 2, or None, and ``path_times`` a read-only float ``(n,)``
        array, non-decreasing, or None. Untrusted input goes through the constructor.
        """
        r = object.__new__(cls)
        for name, value in (
            ("robot_id", robot_id),
            ("position", position),
            ("heading", heading),
            ("speed", speed),
            ("max_speed", max_speed),
            ("radius", radius),
            ("path", path),
            ("stamp", stamp),
            ("max_decel", max_decel),
            ("intent", intent),
            ("path_version", path_version),
            ("path_times", path_times),
            ("stop_refused", stop_refused),
        ):
            object.__setattr__(r, name, value)
        return r

    def revised(
        self, *, stamp: float | None = None, stop_refused: bool | None = None
    ) -> RobotReport:
        """This report with a new ``stamp`` or ``stop_refused``, checked as the constructor
        checks them; the other fields were checked when it was made and are not checked
        again (``dataclasses.replace`` would: an adapter re-posts a robot's last report
        with its latest command state, thousands of times a second in a large fleet)."""
        r = object.__new__(type(self))
        for name in _REPORT_FIELDS:
            object.__setattr__(r, name, getattr(self, name))
        if stamp is not None:
            object.__setattr__(r, "stamp", _finite(self.robot_id, "stamp", stamp))
        if stop_refused is not None:
            if not isinstance(stop_refused, bool):
                raise InvalidReport(
                    self.robot_id, "stop_refused", f"expected true or false, got {stop_refused!r}"
                )
            object.__setattr__(r, "stop_refused", stop_refused)
        return r

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> RobotReport:
        """Build a report from a mapping (for example decoded JSON); unknown keys are an error."""
        if not isinstance(data, Mapping):
            raise InvalidReport("?", "report", f"expected a mapping, got {type(data).__name__}")
        rid = str(data.get("robot_id", "?"))
        allowed = set(cls.__dataclass_fields__)
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise InvalidReport(rid, unknown[0], "unknown field")
        missing = sorted(
            k for k, f in cls.__dataclass_fields__.items() if k not in data and f.default is MISSING
        )
        if missing:
            raise InvalidReport(rid, missing[0], "missing")
        return cls(**dict(data))


_REPORT_FIELDS = tuple(RobotReport.__dataclass_fields__)


@dataclass(frozen=True, slots=True, kw_only=True)
class ReplanRequest:
    """The coordinator asks one robot to plan a new path that avoids ``avoid``.

    Part of the signal contract (the paper's future work): adapters pass it on (a Nav2
    robot gets a new goal request with the region in its costmap, a VDA 5050 vehicle a
    new order). The robot keeps its current signal until its path changes.
    """

    robot_id: str
    avoid: tuple[Box, ...]
    """Boxes ``(xmin, ymin, xmax, ymax)`` the new path should keep out of."""
    reason: ReplanReason
    """Why (a :class:`ReplanReason`; a string with its value is taken too)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "reason", ReplanReason(self.reason))


@dataclass(frozen=True, slots=True, kw_only=True)
class Deadlock:
    """A deadlock the coordinator found and how it repaired it."""

    robots: tuple[str, ...]
    """The robots involved (a waits-for cycle in order, or a pair)."""
    kind: DeadlockKind
    """What kind (a :class:`DeadlockKind`; a string with its value is taken too)."""
    repair: str
    """What was done: ``"b before a"`` (an order reversed) or ``"replan a"``."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", DeadlockKind(self.kind))


class SignalMap(Mapping[str, Signal]):
    """The result of one coordinator update: ``signals[robot_id]`` is GO or STOP.

    Also carries what went wrong with this update's input (``problems``), which robots
    are only remembered (``stale``), the deadlocks found and repaired (``deadlocks``, new
    ones only), the replans asked for (``replans``, by robot id) and, for robots told GO
    that follow another robot through a conflict, the point on their path they may drive
    up to but not past (``critical_points``, ``(x, y)``), the robots seen not obeying a
    STOP (``disobeying``, id -> why) and those held for them (``held_for``), and those held
    where they stand because they were seen far off their own paths (``lost``,
    ``CoordinatorConfig.path_lost``), so nothing is silently swallowed.
    """

    __slots__ = (
        "_signals",
        "critical_points",
        "deadlocks",
        "disobeying",
        "held_for",
        "lost",
        "problems",
        "replans",
        "stale",
    )

    def __init__(
        self,
        signals: Mapping[str, Signal],
        problems: Sequence[InvalidReport] = (),
        stale: frozenset[str] = frozenset(),
        *,
        deadlocks: Sequence[Deadlock] = (),
        replans: Mapping[str, ReplanRequest] | None = None,
        critical_points: Mapping[str, tuple[float, float]] | None = None,
        disobeying: Mapping[str, str] | None = None,
        held_for: Mapping[str, str] | None = None,
        lost: frozenset[str] = frozenset(),
    ) -> None:
        self._signals = dict(signals)
        self.problems: tuple[InvalidReport, ...] = tuple(problems)
        self.stale = stale
        self.deadlocks: tuple[Deadlock, ...] = tuple(deadlocks)
        self.replans: dict[str, ReplanRequest] = dict(replans or {})
        self.critical_points: dict[str, tuple[float, float]] = dict(critical_points or {})
        self.disobeying: dict[str, str] = dict(disobeying or {})
        """Robots told STOP that are not seen obeying it, and why (they are still told
        STOP; every robot in conflict with them is held)."""
        self.held_for: dict[str, str] = dict(held_for or {})
        """Robots held because a robot they conflict with is disobeying: id -> its id."""
        self.lost = lost
        """Robots told STOP and held as occupants where they stand: seen farther from their
        own paths than ``CoordinatorConfig.path_lost`` allows."""

    def __getitem__(self, key: str) -> Signal:
        return self._signals[key]

    def get(self, key: str, default: Any = None) -> Any:
        # the dict's own get: Mapping.get goes through a KeyError for every missing key
        return self._signals.get(key, default)

    def __iter__(self) -> Iterator[str]:
        return iter(self._signals)

    def __len__(self) -> int:
        return len(self._signals)

    def __repr__(self) -> str:
        inner = ", ".join(f"{k!r}: {v.value}" for k, v in sorted(self._signals.items()))
        return (
            f"SignalMap({{{inner}}}, problems={len(self.problems)}, stale={sorted(self.stale)},"
            f" deadlocks={len(self.deadlocks)}, replans={sorted(self.replans)})"
        )


@dataclass(frozen=True, slots=True, kw_only=True)
class Zone:
    """A conflict zone (an "intersection" of the paper): one cluster's conflicts.

    ``box`` covers the cluster's conflicts; ``stop_area`` is the box inflated by the
    configured margin: robots inside it are queued for the zone.
    """

    zone_id: int | str
    """Dynamic zones: an int, stable while the zone persists. Static zones: the caller's id."""
    box: Box
    stop_area: Box
    robot_ids: frozenset[str]
    """Robots of the cluster (their paths conflict directly or transitively)."""
    occupied: bool = False
    """Whether any robot's centre is inside ``box``."""
    static: bool = False

    @property
    def centre(self) -> tuple[float, float]:
        return ((self.box[0] + self.box[2]) / 2, (self.box[1] + self.box[3]) / 2)
