"""Static zones: intersections given up front (the paper's Duckietown demonstration).

Each zone is a polygon with a larger approach area. Robots are granted access first
come, first served: ordered by the time they entered the approach area (ties by id),
one at a time unless the caller declared their movements (``RobotReport.intent``)
compatible. A grant lasts until the robot leaves both the zone and its approach area.
Global paths are not needed.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely

from fleetlight.core._typing import Box
from fleetlight.core.types import RobotReport, Signal, Zone


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class StaticZone:
    """A pre-defined intersection.

    ``compatible`` lists pairs of intents that may cross together, e.g.
    ``{("north:straight", "south:straight")}``; a robot without an intent is compatible
    with nobody.
    """

    zone_id: int | str
    polygon: Sequence[tuple[float, float]]
    approach: Sequence[tuple[float, float]]
    compatible: Iterable[tuple[str, str]] = ()
    _shape: shapely.Geometry = field(init=False, repr=False)
    _area: shapely.Geometry = field(init=False, repr=False)
    _pairs: frozenset[frozenset[str]] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        shape = shapely.polygons(np.asarray(self.polygon, dtype=np.float64))
        approach = shapely.polygons(np.asarray(self.approach, dtype=np.float64))
        for name, g in (("polygon", shape), ("approach", approach)):
            if not shapely.is_valid(g) or shapely.area(g) <= 0:
                raise ValueError(f"static zone {self.zone_id!r}: {name} is not a valid polygon")
        object.__setattr__(self, "_shape", shape)
        object.__setattr__(self, "_area", shapely.union(shape, approach))
        object.__setattr__(self, "_pairs", frozenset(frozenset(p) for p in self.compatible))

    def compatible_with(self, a: str | None, b: str | None) -> bool:
        return a is not None and b is not None and frozenset((a, b)) in self._pairs

    def contains(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(inside the zone, inside the zone or its approach area) for points (n, 2)."""
        x, y = xy[:, 0], xy[:, 1]
        return shapely.contains_xy(self._shape, x, y), shapely.intersects_xy(self._area, x, y)

    @property
    def box(self) -> Box:
        b = shapely.bounds(self._shape)
        return (float(b[0]), float(b[1]), float(b[2]), float(b[3]))

    @property
    def stop_area(self) -> Box:
        b = shapely.bounds(self._area)
        return (float(b[0]), float(b[1]), float(b[2]), float(b[3]))


@dataclass(frozen=True, slots=True)
class StaticZoneState:
    """First-come-first-served bookkeeping of one static zone."""

    arrivals: Mapping[str, float] = field(default_factory=dict)
    granted: frozenset[str] = frozenset()


@dataclass(frozen=True, slots=True, kw_only=True)
class Visitor:
    robot_id: str
    stamp: float
    intent: str | None
    inside: bool


def resolve_static(
    zone: StaticZone, state: StaticZoneState, visitors: Sequence[Visitor]
) -> tuple[dict[str, Signal], StaticZoneState, Zone]:
    """One update of a static zone: signals for the visitors and the new state.

    Strict first come, first served: the queue is walked in arrival order and stops at
    the first robot that cannot be granted, so nobody overtakes a waiting robot. A robot
    found inside the zone without a grant (it started there, or entered while its
    signal was lost) is granted at once: it is never stopped inside.
    """
    present = {v.robot_id: v for v in visitors}
    arrivals = {r: t for r, t in state.arrivals.items() if r in present}
    for v in visitors:
        arrivals.setdefault(v.robot_id, v.stamp)
    granted = {r for r in state.granted if r in present}
    granted |= {v.robot_id for v in visitors if v.inside}
    queue = sorted(present, key=lambda r: (arrivals[r], r))
    blocked = False
    out: dict[str, Signal] = {}
    for rid in queue:
        if rid in granted:
            out[rid] = Signal.GO
            continue
        intent = present[rid].intent
        if not blocked and all(zone.compatible_with(intent, present[g].intent) for g in granted):
            granted.add(rid)
            out[rid] = Signal.GO
        else:
            blocked = True
            out[rid] = Signal.STOP
    view = Zone(
        zone_id=zone.zone_id,
        box=zone.box,
        stop_area=zone.stop_area,
        robot_ids=frozenset(present),
        occupied=any(v.inside for v in visitors),
        static=True,
    )
    return out, StaticZoneState(arrivals=arrivals, granted=frozenset(granted)), view


def resolve_static_zones(
    zones: Sequence[StaticZone],
    states: dict[int | str, StaticZoneState],
    reports: Mapping[str, RobotReport],
) -> tuple[set[str], list[Zone]]:
    """One update of every static zone, from every robot's last report: the robots to
    hold, and each zone as a :class:`Zone`; ``states`` (by zone id) is updated in place."""
    ids = sorted(reports)
    xy = np.array([reports[r].position for r in ids]).reshape(-1, 2)
    held: set[str] = set()
    views = []
    for z in zones:
        inside, near = z.contains(xy)
        visitors = [
            Visitor(
                robot_id=ids[i],
                stamp=reports[ids[i]].stamp,
                intent=reports[ids[i]].intent,
                inside=bool(inside[i]),
            )
            for i in np.flatnonzero(near).tolist()
        ]
        signals, states[z.zone_id], view = resolve_static(z, states[z.zone_id], visitors)
        held.update(rid for rid, s in signals.items() if s is Signal.STOP)
        views.append(view)
    return held, views
