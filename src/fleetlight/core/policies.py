"""Stages 4 and 5 of an update, zones and resolution, behind one :class:`Policy`.

A policy turns this update's conflicts into zones and signals, keeping its own memory in
the :class:`~fleetlight.core.state.CoordinatorState`:

* :class:`ZoneQueues` runs a zone-queue policy (``resolution.PaperPolicy``, or your own
  :class:`~fleetlight.core.resolution.ResolutionPolicy`): transitive clusters, one zone
  and one queue each (``queues``), the policy per queue;
* :class:`Precedence` runs ``precedence.PrecedencePolicy``: local zones
  (``clustering.local_zones``), then passing orders, holds and repairs over all pairwise
  conflicts at once.

:func:`as_policy` picks the runner for a policy object, once, when the coordinator is made.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from fleetlight.core._typing import Box, FloatArray, IntArray
from fleetlight.core.clustering import (
    LocalZones,
    cluster_pairs,
    local_zones,
    stop_areas,
)
from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.conflicts import ConflictSet
from fleetlight.core.passing import History, Motion
from fleetlight.core.precedence import PrecedencePolicy
from fleetlight.core.queue_table import LazyQueues, paper_walk
from fleetlight.core.queues import Fleet, inside, zone_table
from fleetlight.core.resolution import (
    PaperPolicy,
    ResolutionPolicy,
    ZoneDecision,
    ZoneQueue,
)
from fleetlight.core.state import CoordinatorState
from fleetlight.core.types import Deadlock, ReplanRequest, Signal, Zone


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class Outcome:
    """What stages 4 and 5 decided."""

    zones: list[Zone]
    """Dynamic zones, by id."""
    stop: set[str]
    """Robots told STOP."""
    replans: list[ReplanRequest] = field(default_factory=list)
    deadlocks: list[Deadlock] = field(default_factory=list)
    critical: dict[str, float] = field(default_factory=dict)
    """Followers' critical points (arc length along their paths)."""
    waits: tuple[tuple[str, str], ...] = ()
    queues: Sequence[ZoneQueue] = ()


class Policy(Protocol):
    """Zones and signals for one update (stages 4 and 5)."""

    @property
    def name(self) -> str: ...

    def run(
        self,
        found: ConflictSet,
        fleet: Fleet,
        state: CoordinatorState,
        config: CoordinatorConfig,
        zoned: Callable[[], None],
    ) -> Outcome:
        """Decide; call ``zoned()`` once the zones are made (stage timing)."""
        ...


def stop_distance(
    speed: FloatArray, decel: FloatArray, buffer: FloatArray | float, reaction: float = 0.0
) -> FloatArray:
    """v^2 / (2 a) + v * reaction + buffer, per robot (length units)."""
    return np.asarray(speed**2 / (2 * decel) + speed * reaction + buffer)


def fleet_arrays_reference(
    n: int,
    slots: IntArray,
    rows: FloatArray,
    brake_time: float,
    stop_buffer_diameters: float,
    simplify: float,
    reaction_time: float,
) -> tuple[FloatArray, ...]:
    """``_kernels.fleet_arrays`` in numpy (the reference it is tested against)."""
    pos = np.zeros((n, 2))
    speed = np.zeros(n)
    vmax = np.ones(n)
    decel, buffer = np.ones(n), np.zeros(n)
    noise, radius = np.zeros(n), np.zeros(n)
    if len(rows):
        cols = rows.T
        pos[slots, 0], pos[slots, 1] = cols[0], cols[1]
        speed[slots], vmax[slots] = cols[2], cols[3]
        decel[slots] = np.where(np.isnan(cols[5]), cols[3] / brake_time, cols[5])
        buffer[slots] = stop_buffer_diameters * 2 * cols[4]
        noise[slots], radius[slots] = simplify * cols[4], cols[4]
    reach = stop_distance(vmax, decel, 0.0, reaction_time)
    return pos, speed, vmax, decel, buffer, noise, radius, reach


class ZoneQueues:
    """A zone-queue policy run over transitive clusters (the paper's resolution)."""

    def __init__(self, policy: ResolutionPolicy) -> None:
        self.policy = policy

    @property
    def name(self) -> str:
        return self.policy.name

    def run(
        self,
        found: ConflictSet,
        fleet: Fleet,
        state: CoordinatorState,
        config: CoordinatorConfig,
        zoned: Callable[[], None],
    ) -> Outcome:
        index = state.index
        names = index.names
        clusters = cluster_pairs(found.a, found.b, found.boxes, len(names), names, rank=index.rank)
        member_ids = [frozenset(str(names[k]) for k in m) for m in clusters.members]
        zone_ids = state.zones.ids(
            index,
            np.array([k for m in clusters.members for k in m], dtype=np.int64),
            np.array([len(m) for m in clusters.members], dtype=np.int64),
        )
        zones, table = zone_table(
            clusters,
            found,
            member_ids,
            zone_ids,
            fleet,
            held_before=state.held,
            cleared_before=state.cleared,
            stop_margin=config.stop_margin,
            stop_margin_diameters=config.stop_margin_diameters,
            horizon=config.horizon,
            queue_held=config.queue_held,
            rank=index.rank,
        )
        zoned()
        # the paper's own policy: every zone in one pass over the arrays; any other (a
        # subclass of it too, which may override resolve) zone by zone, as objects
        if type(self.policy) is PaperPolicy:
            go, replans, deadlocks = paper_walk(table)
            queues: Sequence[ZoneQueue] = LazyQueues(table)
            go_l: list[bool] = go.tolist()
            start: list[int] = table.start.tolist()
            qnames = table.names
            cleared: dict[int, frozenset[str]] = {}
            held: dict[int, frozenset[str]] = {}
            for c, zone in enumerate(zones):
                zid = int(zone.zone_id)
                places = range(start[c], start[c + 1])
                cleared[zid] = frozenset(qnames[q] for q in places if go_l[q])
                held[zid] = frozenset(qnames[q] for q in places if not go_l[q])
            stop = {qnames[q] for q, g in enumerate(go_l) if not g}
        else:
            queues = table.queues()
            stop, replans, deadlocks, cleared, held = self._resolve(zones, queues)
        state.cleared, state.held = cleared, held
        order = sorted(range(len(zones)), key=lambda i: int(zones[i].zone_id))
        return Outcome(
            zones=[zones[i] for i in order],
            queues=_in_order(queues, order),
            stop=stop,
            replans=replans,
            deadlocks=deadlocks,
        )

    def _resolve(
        self, zones: Sequence[Zone], queues: Sequence[ZoneQueue]
    ) -> tuple[
        set[str],
        list[ReplanRequest],
        list[Deadlock],
        dict[int, frozenset[str]],
        dict[int, frozenset[str]],
    ]:
        """Any zone-queue policy, zone by zone: the robots told STOP, the replans and
        deadlocks, and each zone's robots told GO and STOP."""
        stop: set[str] = set()
        replans: list[ReplanRequest] = []
        deadlocks: list[Deadlock] = []
        cleared: dict[int, frozenset[str]] = {}
        held: dict[int, frozenset[str]] = {}
        for zone, queue in zip(zones, queues, strict=True):
            got = self.policy.resolve(zone, queue)
            if isinstance(got, ZoneDecision):
                decided = got.signals
                replans.extend(got.replans)
                deadlocks.extend(got.deadlocks)
            else:
                decided = got
            zid = int(zone.zone_id)
            cleared[zid] = frozenset(r for r, s in decided.items() if s is Signal.GO)
            held[zid] = frozenset(r for r, s in decided.items() if s is Signal.STOP)
            stop |= held[zid]
        return stop, replans, deadlocks, cleared, held


def _in_order(queues: Sequence[ZoneQueue], order: Sequence[int]) -> Sequence[ZoneQueue]:
    if isinstance(queues, LazyQueues):
        return LazyQueues(queues.table, tuple(order))
    return [queues[i] for i in order]


class Precedence:
    """The ``precedence`` policy over local zones."""

    def __init__(self, policy: PrecedencePolicy) -> None:
        self.policy = policy

    @property
    def name(self) -> str:
        return self.policy.name

    def run(
        self,
        found: ConflictSet,
        fleet: Fleet,
        state: CoordinatorState,
        config: CoordinatorConfig,
        zoned: Callable[[], None],
    ) -> Outcome:
        index = state.index
        names = index.names
        radius = fleet.segments.radius
        extent = config.zone_extent_diameters * 2 * float(radius.max() if len(radius) else 0.0)
        local = local_zones(
            found.run_boxes,
            found.run_pair,
            found.a,
            found.b,
            names,
            max_extent=extent,
            rank=index.rank,
        )
        zone_ids = state.zones.ids(
            index, local.slots, np.diff(np.concatenate((local.offsets, [len(local.slots)])))
        )
        zones = precedence_zones(local, zone_ids, fleet, config)
        zoned()
        hold = fleet.brake_reach + fleet.stop_buffer
        release = None
        if config.release_time is not None:
            was_held = np.array([nm in state.held_followers for nm in names], dtype=bool)
            release = np.where(was_held, hold + config.release_time * fleet.max_speed, hold)
        stopping = stop_distance(fleet.speed, fleet.decel, 0.0, config.reaction_time)
        motion = Motion(
            names=tuple(names),
            progress=fleet.progress,
            speed=fleet.speed,
            max_speed=fleet.max_speed,
            stop_distance=stopping,
            hold_distance=hold,
            occupant=fleet.segments.occupant,
            position=fleet.position,
            radius=fleet.segments.radius,
            release_distance=release,
            ask_distance=(
                None if config.ask_ahead is None else hold + config.ask_ahead * fleet.max_speed
            ),
            step_reach=(
                None if config.ask_ahead is None else fleet.max_speed * config.reaction_time
            ),
            led_gap=None if config.ask_ahead is None else stopping,
        )
        # only pairs still in conflict keep their order
        live_pairs = {
            (a, b) if a < b else (b, a)
            for a, b in (
                (str(names[x]), str(names[y]))
                for x, y in zip(found.a.tolist(), found.b.tolist(), strict=False)
            )
        }
        now, asked = state.now, state.asked
        history = History(
            orders={k: v for k, v in state.orders.items() if k in live_pairs},
            pinned=frozenset(p for p in state.pinned if p in live_pairs),
            asked=asked,
            recent=frozenset(r for r, t in asked.items() if now - t < config.replan_retry),
            stalled=frozenset(
                r for r, t in state.still_since.items() if now - t >= config.stall_after
            ),
            held=None if config.release_time is None else frozenset(state.held_followers),
        )
        decision = self.policy.decide(
            found, motion, history, fleet.blocks, detour_after=config.detour_after
        )
        state.orders = decision.orders
        state.pinned = decision.pinned
        state.held_followers = decision.stop
        return Outcome(
            zones=zones,
            stop=set(decision.stop),
            replans=list(decision.replans),
            deadlocks=list(decision.deadlocks),
            critical=decision.critical,
            waits=decision.waits,
        )


def precedence_zones(
    local: LocalZones, zone_ids: Sequence[int], fleet: Fleet, config: CoordinatorConfig
) -> list[Zone]:
    """The ``precedence`` zones as :class:`Zone` values, by id: stop areas padded by the
    margin (or a diameter of the zone's largest robot), occupied if a member's centre is
    inside the box."""
    if not len(local.boxes):
        return []
    boxes, slots, offsets = local.boxes, local.slots, local.offsets
    zone_of = np.repeat(np.arange(len(boxes)), np.diff(np.concatenate((offsets, [len(slots)]))))
    areas = stop_areas(
        boxes,
        slots,
        offsets,
        fleet.segments.radius,
        stop_margin=config.stop_margin,
        stop_margin_diameters=config.stop_margin_diameters,
    )
    occupied = np.logical_or.reduceat(inside(fleet.position[slots], boxes[zone_of]), offsets)
    # boxes as tuples straight from the columns (no list per zone for the collector)
    boxes_t: list[Box] = list(zip(*boxes.T.tolist(), strict=True))
    areas_t: list[Box] = list(zip(*areas.T.tolist(), strict=True))
    occupied_l, members = occupied.tolist(), local.members
    return [
        _zone(zone_ids[i], boxes_t[i], areas_t[i], members[i], occupied_l[i])
        for i in sorted(range(len(boxes_t)), key=zone_ids.__getitem__)
    ]


_new_zone = object.__new__
_ZONE_FIELDS = ("zone_id", "box", "stop_area", "robot_ids", "occupied", "static")
if tuple(Zone.__dataclass_fields__) != _ZONE_FIELDS or hasattr(
    Zone, "__post_init__"
):  # pragma: no cover - a guard for whoever changes Zone
    raise ImportError("precedence_zones' _zone must follow Zone's fields")
_set_fields = tuple(getattr(Zone, f).__set__ for f in _ZONE_FIELDS)


def _zone(zone_id: int, box: Box, area: Box, robots: frozenset[str], occupied: bool) -> Zone:
    """``Zone(zone_id=..., box=..., stop_area=..., robot_ids=..., occupied=...)``, filled
    through its slots (hundreds of zones an update; Zone has no checks to run)."""
    z: Zone = _new_zone(Zone)
    sid, sbox, sarea, srobots, socc, sstatic = _set_fields
    sid(z, zone_id)
    sbox(z, box)
    sarea(z, area)
    srobots(z, robots)
    socc(z, occupied)
    sstatic(z, False)
    return z


def as_policy(policy: ResolutionPolicy | PrecedencePolicy) -> Policy:
    """The runner for a policy object: ``PrecedencePolicy`` decides over all pairwise
    conflicts, anything else is a zone-queue policy."""
    if isinstance(policy, PrecedencePolicy):
        return Precedence(policy)
    return ZoneQueues(policy)


__all__ = ["Outcome", "Policy", "Precedence", "ZoneQueues", "as_policy", "stop_distance"]
