"""The live view's scene: what a viewer shows of one coordinator update, as plain values.

Pure: numpy and the coordinator's types only, no I/O, no clock, no ``foxglove`` import.
:mod:`fleetlight.adapters.foxglove.entities` turns a :class:`Scene` into Foxglove
messages; :mod:`fleetlight.adapters.foxglove.live` serves them and
:mod:`fleetlight.adapters.ros2.recording` writes them. Lengths are the caller's unit
(metres on robots, cells in the simulator), times seconds, angles radians.

A scene is built from the same values the coordinator decided with: the signals and
zones of one update, so a viewer's picture equals the coordinator's at that update.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum

from fleetlight.adapters.foxglove.paths import PathMemo, remaining_path
from fleetlight.core._typing import Box, FloatArray
from fleetlight.core.types import Deadlock, ReplanRequest, Signal, SignalMap, Zone

__all__ = [
    "DeadlockMark",
    "EventBuffer",
    "Light",
    "PathMemo",
    "RateLimit",
    "ReplanMark",
    "RobotMark",
    "RobotPose",
    "Scene",
    "Status",
    "ZoneMark",
    "build_scene",
    "light_of",
    "remaining_path",
]


class Light(Enum):
    """How a robot's disc is coloured: its signal, or why the coordinator cannot trust it."""

    GO = "GO"
    STOP = "STOP"
    STALE = "stale"
    """No report for longer than ``stale_after``: held as a remembered occupant."""
    REFUSED = "refused"
    """Its input was refused (wrong frame, undecodable): held at STOP by the service."""
    DISOBEYING = "disobeying"
    """Told STOP and not seen obeying it (its partners are held)."""
    UNKNOWN = "unknown"
    """No signal (no coordinator, or none yet)."""


def light_of(
    robot_id: str,
    signals: Mapping[str, Signal],
    result: SignalMap | None,
    refused: frozenset[str] = frozenset(),
) -> Light:
    """The light of ``robot_id``: refused, then stale, then disobeying, then its signal.

    >>> light_of("a", {"a": Signal.GO}, None), light_of("a", {}, None)
    (<Light.GO: 'GO'>, <Light.UNKNOWN: 'unknown'>)
    >>> light_of("a", {"a": Signal.STOP}, SignalMap({"a": Signal.STOP}, stale=frozenset("a")))
    <Light.STALE: 'stale'>
    """
    if robot_id in refused:
        return Light.REFUSED
    if result is not None:
        if robot_id in result.stale:
            return Light.STALE
        if robot_id in result.disobeying:
            return Light.DISOBEYING
    signal = signals.get(robot_id)
    if signal is None:
        return Light.UNKNOWN
    return Light.GO if signal is Signal.GO else Light.STOP


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class RobotPose:
    """What the view knows of one robot: where it is and the path it reported."""

    robot_id: str
    x: float
    y: float
    heading: float
    radius: float
    path: FloatArray | None
    """Its global path (n, 2), or None (parked, finished)."""


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class RobotMark:
    """A robot in the scene: a disc coloured by ``light``, its heading, id, the rest of
    its path and its critical point (the point it may drive up to, when it has one)."""

    robot_id: str
    x: float
    y: float
    heading: float
    radius: float
    light: Light
    signal: Signal | None
    path: FloatArray
    """The remaining path (m, 2), from the robot's position; (0, 2) without one."""
    critical_point: tuple[float, float] | None = None
    held_for: str | None = None
    """Held because this robot's partner is disobeying."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ZoneMark:
    """A zone: its box and stop area, whether a robot is inside, the robots it holds."""

    zone_id: int | str
    box: Box
    stop_area: Box
    robot_ids: tuple[str, ...]
    """Sorted."""
    occupied: bool
    static: bool


@dataclass(frozen=True, slots=True, kw_only=True)
class ReplanMark:
    """A replan request: the robot and the boxes its new path must avoid."""

    robot_id: str
    avoid: tuple[Box, ...]
    reason: str
    seq: int
    """Counts every request the view has seen, so each gets its own entity."""


@dataclass(frozen=True, slots=True, kw_only=True)
class DeadlockMark:
    """A deadlock found and its repair; ``points`` are the robots' positions, in order."""

    robots: tuple[str, ...]
    kind: str
    repair: str
    points: tuple[tuple[float, float], ...]
    seq: int


@dataclass(frozen=True, slots=True, kw_only=True)
class Status:
    """The status channel: the figures of ``serve``'s status line, at one update."""

    t: float
    robots: int
    stops: int
    go: int
    stale: int
    refused: int
    disobeying: int
    zones: int
    occupied_zones: int
    deadlocks: int
    """Deadlocks found so far (all updates, not only those shown)."""
    replans: int
    """Replan requests so far."""
    latency_p50_ms: float | None = None
    """Report-to-signal latency (the service); None where not measured (a simulation)."""
    latency_p99_ms: float | None = None

    def to_json(self) -> dict[str, float | int | None]:
        """The message of the status channel (:data:`~.entities.STATUS_SCHEMA`)."""
        return {
            "t": self.t,
            "robots": self.robots,
            "stops": self.stops,
            "go": self.go,
            "stale": self.stale,
            "refused": self.refused,
            "disobeying": self.disobeying,
            "zones": self.zones,
            "occupied_zones": self.occupied_zones,
            "deadlocks": self.deadlocks,
            "replans": self.replans,
            "latency_p50_ms": _finite_or_none(self.latency_p50_ms),
            "latency_p99_ms": _finite_or_none(self.latency_p99_ms),
        }


def _finite_or_none(x: float | None) -> float | None:
    return x if x is not None and math.isfinite(x) else None


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Scene:
    """One update as a viewer shows it, at time ``t`` (seconds, the log time)."""

    t: float
    frame: str
    robots: tuple[RobotMark, ...]
    zones: tuple[ZoneMark, ...]
    replans: tuple[ReplanMark, ...] = ()
    deadlocks: tuple[DeadlockMark, ...] = ()
    status: Status = field(
        default_factory=lambda: Status(
            t=0.0,
            robots=0,
            stops=0,
            go=0,
            stale=0,
            refused=0,
            disobeying=0,
            zones=0,
            occupied_zones=0,
            deadlocks=0,
            replans=0,
        )
    )


_SLACK = 1e-6
"""Seconds of clock rounding forgiven: simulated steps of exactly one period, added to a
Unix epoch, must not fall a rounding error short of the next slot."""


@dataclass(slots=True)
class RateLimit:
    """At most one scene per ``period`` seconds of the clock the caller passes in, and,
    with ``share`` < 1, no more often than keeps the time spent on scenes (reported with
    :meth:`spent`) under that share of the clock's time: a large fleet, or a loaded
    machine, gets fewer scenes rather than a slower run.

    >>> r = RateLimit(0.1)
    >>> [r.due(t) for t in (0.0, 0.05, 0.1, 0.12, 0.25)]
    [True, False, True, False, True]
    >>> r = RateLimit(0.1, share=0.05)
    >>> r.due(0.0), r.spent(0.01), r.due(0.1), r.due(0.2)  # 10 ms a scene: one per 0.2 s
    (True, None, False, True)
    """

    period: float
    share: float = 1.0
    _next: float = -math.inf
    _last: float = -math.inf

    def due(self, now: float) -> bool:
        if now + _SLACK < self._next:
            return False
        self._last = now
        self._next = now + self.period
        return True

    def spent(self, seconds: float) -> None:
        """The scene allowed at the last :meth:`due` took ``seconds``."""
        self._next = max(self._next, self._last + seconds / self.share)


class EventBuffer:
    """Collects replan requests and deadlocks of every update between two scenes (a
    rate-limited scene must not lose the events of the updates it skips)."""

    __slots__ = ("_deadlocks", "_replans", "deadlocks_total", "replans_total")

    def __init__(self) -> None:
        self._replans: list[ReplanRequest] = []
        self._deadlocks: list[Deadlock] = []
        self.replans_total = 0
        self.deadlocks_total = 0

    def add(self, result: Mapping[str, Signal]) -> None:
        """Take the events of one update (a :class:`SignalMap`; other mappings have none)."""
        if isinstance(result, SignalMap):
            if result.replans:
                self._replans.extend(result.replans[k] for k in sorted(result.replans))
            if result.deadlocks:
                self._deadlocks.extend(result.deadlocks)

    def take(
        self, positions: Mapping[str, tuple[float, float]]
    ) -> tuple[tuple[ReplanMark, ...], tuple[DeadlockMark, ...]]:
        """The events since the last call, numbered, and forget them."""
        replans = []
        for req in self._replans:
            replans.append(
                ReplanMark(
                    robot_id=req.robot_id,
                    avoid=tuple(req.avoid),
                    reason=str(req.reason),
                    seq=self.replans_total,
                )
            )
            self.replans_total += 1
        deadlocks = []
        for d in self._deadlocks:
            deadlocks.append(
                DeadlockMark(
                    robots=tuple(d.robots),
                    kind=str(d.kind),
                    repair=d.repair,
                    points=tuple(positions[r] for r in d.robots if r in positions),
                    seq=self.deadlocks_total,
                )
            )
            self.deadlocks_total += 1
        self._replans.clear()
        self._deadlocks.clear()
        return tuple(replans), tuple(deadlocks)


def build_scene(
    *,
    t: float,
    frame: str,
    robots: Iterable[RobotPose],
    signals: Mapping[str, Signal],
    zones: Sequence[Zone],
    events: EventBuffer | None = None,
    refused: frozenset[str] = frozenset(),
    latency_ms: tuple[float, float] | None = None,
    paths: PathMemo | None = None,
) -> Scene:
    """The scene of one update: every robot with its light, every zone, the events
    collected in ``events`` since the last scene, and the status figures.

    ``signals``: the update's answer; a :class:`SignalMap` also gives stale, disobeying,
    critical points and held-for. ``refused``: robots whose input the service refused.
    ``paths``: a memo of the robots' paths across scenes (the same scene, faster).
    """
    result = signals if isinstance(signals, SignalMap) else None
    robots = list(robots)
    ahead = (
        [remaining_path(r.x, r.y, r.path) for r in robots]
        if paths is None
        else paths.remaining_all([(r.robot_id, r.x, r.y, r.path) for r in robots])
    )
    marks = []
    for r, rest in zip(robots, ahead, strict=True):
        marks.append(
            RobotMark(
                robot_id=r.robot_id,
                x=r.x,
                y=r.y,
                heading=r.heading,
                radius=r.radius,
                light=light_of(r.robot_id, signals, result, refused),
                signal=signals.get(r.robot_id),
                path=rest,
                critical_point=None if result is None else result.critical_points.get(r.robot_id),
                held_for=None if result is None else result.held_for.get(r.robot_id),
            )
        )
    zone_marks = tuple(
        ZoneMark(
            zone_id=z.zone_id,
            box=z.box,
            stop_area=z.stop_area,
            robot_ids=tuple(sorted(z.robot_ids)),
            occupied=z.occupied,
            static=z.static,
        )
        for z in zones
    )
    if events is not None:
        replans, deadlocks = events.take({m.robot_id: (m.x, m.y) for m in marks})
        replans_total, deadlocks_total = events.replans_total, events.deadlocks_total
    else:
        replans, deadlocks, replans_total, deadlocks_total = (), (), 0, 0
    lights = [m.light for m in marks]
    p50, p99 = latency_ms if latency_ms is not None else (None, None)
    status = Status(
        t=t,
        robots=len(marks),
        stops=sum(1 for m in marks if m.signal is Signal.STOP),
        go=sum(1 for m in marks if m.signal is Signal.GO),
        stale=lights.count(Light.STALE),
        refused=lights.count(Light.REFUSED),
        disobeying=0 if result is None else len(result.disobeying),
        zones=len(zone_marks),
        occupied_zones=sum(1 for z in zone_marks if z.occupied),
        deadlocks=deadlocks_total,
        replans=replans_total,
        latency_p50_ms=p50,
        latency_p99_ms=p99,
    )
    return Scene(
        t=t,
        frame=frame,
        robots=tuple(marks),
        zones=zone_marks,
        replans=replans,
        deadlocks=deadlocks,
        status=status,
    )
