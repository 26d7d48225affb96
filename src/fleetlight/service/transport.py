"""The seam between the service loop and a middleware: one small Protocol and its mailbox.

A transport turns what its robots send into :class:`Arrival` items (a report) or
:class:`Refusal` items (a message it could not use, naming robot and field), posts them to
the loop's :class:`Inbox` from whatever thread its middleware calls back on (or defers the
decoding to the loop's thread, :meth:`Inbox.defer`, as the ROS 2 and VDA 5050 transports
do), and publishes each :class:`Tick` the loop hands it. Everything middleware-specific
(topics, encodings, when to republish) stays inside the transport; the loop only sees
reports and signals.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from fleetlight.core.types import InvalidReport, RobotReport, Signal, SignalMap, Zone

__all__ = ["Arrival", "Inbox", "Refusal", "Tick", "Transport"]

log = logging.getLogger("fleetlight.service")

MAX_DEFERRED = 100_000
"""Deferred messages an :class:`Inbox` holds at most (about a minute of 200 AGVs at
10 Hz): past it the oldest are dropped, so a stuck loop cannot grow without bound."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Arrival:
    """A robot's new report, as its transport received it."""

    report: RobotReport
    received: float
    """When the message that completed the report arrived, on the loop's clock (s)."""
    source: str
    """The transport's name."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Refusal:
    """A message refused at the edge. Its robot is held at STOP until a good one arrives."""

    problem: InvalidReport
    """Names the robot and the field, with the reason."""
    received: float
    source: str
    expected: bool = False
    """Not a fault but a state the robot announced (a VDA 5050 AGV that went OFFLINE
    cleanly): it is held all the same, and logged as information, not as a warning."""

    @property
    def robot_id(self) -> str:
        return self.problem.robot_id


Item = Arrival | Refusal


class Inbox:
    """A thread-safe mailbox: transports ``post`` from their threads, the loop drains it.

    Only the newest item per robot is kept between drains: the coordinator decides on the
    latest state of each robot, and a robot that sent ten poses since the last update
    costs one. ``wait`` returns as soon as anything is posted (or the timeout passes).

    >>> from fleetlight.core.types import InvalidReport
    >>> box = Inbox()
    >>> box.post(Refusal(problem=InvalidReport("a", "pose", "bad"), received=1.0, source="t"))
    >>> box.post(Refusal(problem=InvalidReport("a", "plan", "bad"), received=2.0, source="t"))
    >>> [i.problem.field for i in box.drain()], box.drain()
    (['plan'], [])
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        """The loop's clock: transports stamp reports and arrivals with it."""
        self._cond = threading.Condition()
        self._items: dict[str, Item] = {}
        self._deferred: deque[Callable[[], None]] = deque(maxlen=MAX_DEFERRED)
        self.posted = 0
        """Items posted so far (including those a newer item replaced)."""
        self.dropped = 0
        """Deferred work dropped unrun, the oldest first, past ``MAX_DEFERRED`` waiting
        (a loop that stopped draining: the newest input is kept)."""

    def post(self, item: Item) -> None:
        rid = item.report.robot_id if isinstance(item, Arrival) else item.robot_id
        with self._cond:
            self._items.pop(rid, None)  # re-insert: drain order is arrival order
            self._items[rid] = item
            self.posted += 1
            self._cond.notify_all()

    def defer(self, work: Callable[[], None]) -> None:
        """Queue ``work`` for the thread that drains: the next :meth:`drain` runs it, in
        the order deferred, before it takes the items (which ``work`` may post).

        For a transport whose middleware calls back on threads of its own, once per
        message: its callback only stamps the arrival and defers the decoding, so the
        callbacks hold the interpreter for microseconds instead of taking it from the
        loop's update for the whole decoding of every message."""
        with self._cond:
            if len(self._deferred) == MAX_DEFERRED:
                if not self.dropped:
                    log.warning(
                        "the loop is not draining its inbox: over %d messages wait;"
                        " the oldest are dropped", MAX_DEFERRED,
                    )  # fmt: skip
                self.dropped += 1
            self._deferred.append(work)
            self._cond.notify_all()

    def wait(self, timeout: float) -> bool:
        """Block until something is posted or deferred, or ``timeout`` seconds pass; True
        if something waits."""
        with self._cond:
            if not self._items and not self._deferred and timeout > 0:
                self._cond.wait(timeout)
            return bool(self._items or self._deferred)

    def wake(self) -> None:
        """Wake a waiting loop without posting (used to stop it)."""
        with self._cond:
            self._cond.notify_all()

    def drain(self) -> list[Item]:
        """Run the deferred work, then take the newest item of every robot."""
        with self._cond:
            work = list(self._deferred)
            self._deferred.clear()
        for w in work:
            try:
                w()
            except Exception:  # one message must not stop the others (or the loop)
                log.exception("deferred input handling failed")
        with self._cond:
            items = list(self._items.values())
            self._items.clear()
            return items


@dataclass(frozen=True, slots=True, kw_only=True)
class Tick:
    """One loop cycle's outcome, handed to every transport to publish.

    ``signals`` covers every robot the service knows of: the coordinator's answer, and STOP
    for robots it cannot judge yet (refused input, or a plan without a pose).
    """

    now: float
    """The loop's clock at the update (s)."""
    signals: Mapping[str, Signal]
    result: SignalMap
    """The coordinator's full answer (problems, stale, deadlocks, replans, critical points)."""
    zones: tuple[Zone, ...]
    fresh: frozenset[str] = frozenset()
    """Robots whose new input this update consumed: their signals are due now."""
    changed: frozenset[str] = frozenset()
    """Robots whose signal differs from the previous tick's."""
    full: bool = False
    """A periodic tick (at the loop's ``rate_hz``): zones and other views are republished."""
    final: bool = False
    """The service is stopping: every signal is STOP."""
    reasons: Mapping[str, str] = field(default_factory=dict)
    """Why a robot is held at STOP by the service itself (not by a conflict)."""
    kept: frozenset[str] | None = None
    """Robots whose signal is republished on this tick to keep it alive (lock topics
    with a timeout): the loop's choice, those not published for about a period. None
    (a tick built by hand): every robot on a full tick."""

    def due(self) -> frozenset[str]:
        """Robots whose signal should be published on this tick: every robot on the final
        tick; else the fresh, the changed and the kept-alive ones."""
        if self.final or (self.full and self.kept is None):
            return frozenset(self.signals)
        return (self.fresh | self.changed | (self.kept or frozenset())) & frozenset(self.signals)


@runtime_checkable
class Transport(Protocol):
    """What the service loop needs of a middleware."""

    name: str

    def open(self, inbox: Inbox) -> None:
        """Connect and start posting this middleware's robots' input to ``inbox``."""

    def robots(self) -> frozenset[str]:
        """Every robot this transport has heard of (ids are unique across transports)."""

    def send(self, tick: Tick) -> None:
        """Publish ``tick`` to this transport's robots (only those it knows)."""

    def close(self) -> None:
        """Disconnect; idempotent."""
