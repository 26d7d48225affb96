"""What the coordinator keeps between updates, as one explicit value.

:class:`CoordinatorState` holds every robot's last report and geometry, the conflict
index, the zones' memory and each policy's memory (passing orders, cleared and held
robots), the replan requests sent and the STOPs being watched. Each stage of an update
reads what it needs from it and writes back its own part; following one report from
``Coordinator.update`` to its signal means reading the stages in order with this state
beside them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from fleetlight.core._typing import IntArray
from fleetlight.core.accept import Tracked
from fleetlight.core.clustering import assign_zone_ids_by_serial
from fleetlight.core.conflicts import ConflictIndex, ConflictSet
from fleetlight.core.obedience import StopWatch
from fleetlight.core.passing import Pair
from fleetlight.core.paths import PathGeometry, TimedPath
from fleetlight.core.resolution import ZoneQueue
from fleetlight.core.static_zones import StaticZoneState
from fleetlight.core.types import RobotReport, Signal, SignalMap, Zone


@dataclass(slots=True, kw_only=True, eq=False)
class ZoneMemory:
    """Zone ids stay stable across updates: each zone's robots (as serials) of the last
    update, and the next unused id (ids of zones that are gone are never reused)."""

    zone: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    serial: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    next_id: int = 1

    def ids(self, index: ConflictIndex, slots: IntArray, sizes: IntArray) -> list[int]:
        """Ids for this update's zones (members ``slots``, zone after zone, ``sizes``
        each): a zone keeps the id of the previous zone it shares most robots with
        (``clustering.assign_zone_ids``, over robot serials); remembers them."""
        serial = index.serial[slots]
        zone_of = np.repeat(np.arange(len(sizes)), sizes)
        ids, self.next_id = assign_zone_ids_by_serial(
            zone_of, serial, len(sizes), self.zone, self.serial, self.next_id
        )
        self.zone, self.serial = np.repeat(ids, sizes), serial
        return [int(x) for x in ids.tolist()]


@dataclass(slots=True, eq=False, kw_only=True)
class Snapshot:
    """The last update's results, for read access between updates."""

    zones: tuple[Zone, ...] = ()
    found: ConflictSet = field(default_factory=ConflictSet.empty)
    signals: SignalMap = field(default_factory=lambda: SignalMap({}))
    told: dict[str, Signal] = field(default_factory=dict)
    """``signals`` as a plain dict (the next update looks every robot up in it)."""
    queues: Sequence[ZoneQueue] = ()
    waits: tuple[tuple[str, str], ...] = ()


@dataclass(slots=True, kw_only=True, eq=False)
class CoordinatorState:
    """Everything the coordinator carries from one update to the next."""

    robots: dict[str, Tracked] = field(default_factory=dict)
    """Every known robot's last good report (stage 1)."""
    geoms: dict[str, PathGeometry] = field(default_factory=dict)
    """Every robot's path geometry, the same object while unchanged (stage 2)."""
    progress: dict[str, float] = field(default_factory=dict)
    """Arc length of each robot along its path at the last update (moves windows on)."""
    grown: dict[str, float] = field(default_factory=dict)
    """``path_deviation``: how much each robot seen off its path has its footprint grown
    by (length units; robots on their paths are not listed)."""
    lost: frozenset[str] = frozenset()
    """``path_lost``: robots held as occupants because they were seen far off their paths."""
    index: ConflictIndex = field(default_factory=ConflictIndex)
    """The incremental conflict index (stages 2 and 3)."""
    zones: ZoneMemory = field(default_factory=ZoneMemory)
    cleared: dict[int, frozenset[str]] = field(default_factory=dict)
    """``paper``: robots told GO in each zone's queue at the last update."""
    held: dict[int, frozenset[str]] = field(default_factory=dict)
    """``paper``: robots told STOP in each zone's queue at the last update."""
    orders: dict[Pair, str] = field(default_factory=dict)
    """``precedence``: the leader of every pair still in conflict."""
    pinned: frozenset[Pair] = frozenset()
    """``precedence``: pairs whose order was reversed to break a deadlock."""
    held_followers: frozenset[str] = frozenset()
    """``precedence``: robots the policy held at the last update (release hysteresis)."""
    still_since: dict[str, float] = field(default_factory=dict)
    """Since when each robot told GO has stood still (stall detection)."""
    now: float = 0.0
    asked: dict[str, float] = field(default_factory=dict)
    """When each robot was last asked to replan."""
    timed: dict[str, tuple[RobotReport, TimedPath]] = field(default_factory=dict)
    """Arrival-time tables of robots that report their own (one per report)."""
    watches: dict[str, StopWatch] = field(default_factory=dict)
    """Robots told STOP, watched for obedience."""
    stopped_since: dict[str, float] = field(default_factory=dict)
    """``min_stop``: when each robot told STOP was first told it, this time."""
    static: dict[int | str, StaticZoneState] = field(default_factory=dict)
    """Each pre-defined intersection's first-come-first-served state."""
    last: Snapshot = field(default_factory=Snapshot)


__all__ = ["CoordinatorState", "Snapshot", "ZoneMemory"]
