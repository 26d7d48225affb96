"""The central node (paper, Section 3): every update is a pipeline of stages, each in
its own module, data in and data out:

1. ``accept``      reports in, validated; paths compared by value with the last ones;
2. ``paths``       path geometry, rebuilt only for new paths; occupants as points;
3. ``conflicts``   pairwise conflicts: footprints within reach *and* arrival times close;
4. zones           ``clustering`` (+ ``queues`` for the paper policy): which robots meet where;
5. resolution      the policy: ``resolution.PaperPolicy`` per zone queue, or
                   ``precedence`` over all pairwise conflicts at once;
6. signals         STOP / GO per robot, plus problems, deadlocks, replan requests and
                   critical points (this module), and static zones (``static_zones``).

:class:`Coordinator` only keeps the state between updates and calls the stages in order.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fleetlight.core._typing import FloatArray
from fleetlight.core.accept import Tracked, accept
from fleetlight.core.arrival import ArrivalEstimator, NominalSpeedArrival
from fleetlight.core.clustering import LocalZones, assign_zone_ids, cluster_pairs, local_zones
from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.conflicts import Conflict, ConflictIndex, ConflictSet
from fleetlight.core.geometry import point_segment
from fleetlight.core.obedience import StopWatch, hold_partners, watch_stops
from fleetlight.core.paths import (
    PathGeometry,
    TimedPath,
    TimeTables,
    point_at,
    refresh_geometry,
    timed_path,
)
from fleetlight.core.precedence import History, Motion, Pair, PrecedencePolicy
from fleetlight.core.queues import Fleet, inside, zone_queues
from fleetlight.core.resolution import ResolutionPolicy, ZoneDecision, ZoneQueue, policy_from_name
from fleetlight.core.static_zones import StaticZone, StaticZoneState, Visitor, resolve_static
from fleetlight.core.types import (
    Deadlock,
    InvalidReport,
    ReplanRequest,
    RobotReport,
    Signal,
    SignalMap,
    Zone,
)

STAGES = ("accept", "geometry", "conflicts", "zones", "resolution", "signals")
"""Stage names of :attr:`Coordinator.stage_times`, in pipeline order."""

_TRIM_TOLERANCE = 0.25
"""A trimmed path's first point may lie this fraction of the radius off the old path."""


@dataclass(slots=True, eq=False, kw_only=True)
class _Snapshot:
    zones: tuple[Zone, ...] = ()
    found: ConflictSet = field(default_factory=ConflictSet.empty)
    signals: SignalMap = field(default_factory=lambda: SignalMap({}))
    queues: list[ZoneQueue] = field(default_factory=list)
    waits: tuple[tuple[str, str], ...] = ()


class Coordinator:
    """The virtual traffic light. Feed it reports, get STOP/GO per robot.

    >>> import fleetlight as fl
    >>> coord = fl.Coordinator()
    >>> r = lambda rid, p, path: fl.RobotReport(robot_id=rid, position=p, heading=0.0,
    ...     speed=0.0, max_speed=1.0, radius=0.5, path=path, stamp=0.0)
    >>> s = coord.update([r("a", (3, 5), [(3, 5), (10, 5)]),
    ...                   r("b", (5, 3), [(5, 3), (5, 10)])], now=0.0)
    >>> s["a"], s["b"]  # equal distance to the crossing: ties go by id
    (<Signal.GO: 'GO'>, <Signal.STOP: 'STOP'>)
    >>> [z.zone_id for z in coord.zones]
    [1]

    ``policy`` overrides ``config.policy`` with your own zone-queue policy
    (:class:`~fleetlight.core.resolution.ResolutionPolicy`). ``timing=True`` accumulates
    wall seconds per stage (:data:`STAGES`) in :attr:`stage_times`.
    """

    def __init__(
        self,
        config: CoordinatorConfig | None = None,
        *,
        policy: ResolutionPolicy | PrecedencePolicy | None = None,
        static_zones: Sequence[StaticZone] = (),
        arrival: ArrivalEstimator | None = None,
        timing: bool = False,
    ) -> None:
        self.config = config or CoordinatorConfig()
        self.policy: ResolutionPolicy | PrecedencePolicy = policy or policy_from_name(
            self.config.policy
        )
        self.arrival: ArrivalEstimator = arrival or NominalSpeedArrival()
        ids = [z.zone_id for z in static_zones]
        if len(set(ids)) != len(ids):
            raise ValueError(f"static zone ids must be unique, got {ids}")
        self.static_zones = tuple(static_zones)
        self._static_state = {z.zone_id: StaticZoneState() for z in static_zones}
        self._robots: dict[str, Tracked] = {}
        self._geoms: dict[str, PathGeometry] = {}
        self._progress: dict[str, float] = {}
        self._index = ConflictIndex()
        self._zone_members: dict[int, frozenset[str]] = {}
        self._cleared: dict[int, frozenset[str]] = {}
        self._held: dict[int, frozenset[str]] = {}
        self._orders: dict[Pair, str] = {}
        self._pinned: frozenset[Pair] = frozenset()
        self._still_since: dict[str, float] = {}
        self._now = 0.0
        self._asked: dict[str, float] = {}
        self._timed: dict[str, tuple[RobotReport, TimedPath]] = {}
        self._watches: dict[str, StopWatch] = {}
        self._next_zone_id = 1
        self._last = _Snapshot()
        self._timing = timing
        self.stage_times: dict[str, float] = dict.fromkeys(STAGES, 0.0)
        """Wall seconds per stage over all updates so far (only with ``timing=True``)."""

    # -- read access -------------------------------------------------------------
    @property
    def zones(self) -> tuple[Zone, ...]:
        """Zones of the last update: dynamic ones (by id), then static ones."""
        return self._last.zones

    @property
    def conflicts(self) -> tuple[Conflict, ...]:
        """Conflicts of the last update, sorted by robot pair."""
        return tuple(self._last.found.as_conflicts(self._index.names))

    @property
    def signals(self) -> SignalMap:
        return self._last.signals

    @property
    def queues(self) -> tuple[ZoneQueue, ...]:
        """``paper``: each dynamic zone's queue of the last update (same order as ``zones``)."""
        return tuple(self._last.queues)

    @property
    def orders(self) -> dict[Pair, str]:
        """``precedence``: the leader of every conflicting pair (ids ascending)."""
        return dict(self._orders)

    @property
    def waits(self) -> tuple[tuple[str, str], ...]:
        """``precedence``: the waits-for graph of the last update, (held robot, leader)."""
        return self._last.waits

    @property
    def future_paths(self) -> dict[str, FloatArray]:
        """Future paths (over the horizon) of the robots queued in a zone last update."""
        return {
            c.robot_id: q.future(i) for q in self._last.queues for i, c in enumerate(q.candidates)
        }

    @property
    def robot_ids(self) -> list[str]:
        return sorted(self._robots)

    def remove(self, robot_id: str) -> None:
        """Forget a robot that has left the fleet for good (it is no longer an occupant)."""
        self._robots.pop(robot_id, None)
        self._geoms.pop(robot_id, None)
        self._progress.pop(robot_id, None)

    def stopping_distance(self, report: RobotReport, speed: float | None = None) -> float:
        """How far ``report``'s robot travels before it stands, from ``speed`` (default:
        its reported speed), with the configured reaction time and buffer (``precedence``)."""
        v = report.speed if speed is None else speed
        cfg = self.config
        decel = np.array([_decel(report, cfg)])
        buffer = cfg.stop_buffer_diameters * 2 * report.radius
        return float(_stop_distance(np.array([v]), decel, buffer, cfg.reaction_time)[0])

    # -- the update ----------------------------------------------------------------
    def update(
        self, reports: Iterable[RobotReport | Mapping[str, Any] | InvalidReport], now: float
    ) -> SignalMap:
        """Take this step's reports and decide every known robot's signal.

        ``reports`` may be :class:`RobotReport` objects or mappings of their fields
        (e.g. decoded JSON). Bad input never stops the update: the offending robot gets
        STOP, stays in the picture at its last good position, and the problem is listed
        in the result's ``problems``; an adapter passes what it refused at its own edge
        (a message it could not decode) as an :class:`InvalidReport`. Robots not
        reported this time keep their last report; past ``stale_after`` seconds they are
        stale occupants told STOP. Robots without a path (at their goal) stay in the
        picture as occupants: others keep clear of them.
        """
        cfg = self.config
        clock = time.perf_counter if self._timing else None
        t0 = clock() if clock else 0.0

        # 1. accept
        robots, problems = accept(self._robots, reports, trim_tolerance=_TRIM_TOLERANCE)
        self._robots = robots
        self._track_still(now)
        stale = frozenset(
            rid for rid, t in robots.items() if now - t.report.stamp > cfg.stale_after
        )
        occupants = stale | {rid for rid, t in robots.items() if t.failed}
        disobeying = self._watch_stops(occupants)
        t1 = self._lap("accept", clock, t0)

        # 2. path geometry
        self._geoms = refresh_geometry(self._geoms, robots, occupants, cfg, self._progress)
        index = self._index
        index.set_paths(self._geoms)
        fleet = self._fleet()
        slots = list(index.slot.values())
        self._progress = dict(zip(index.slot, fleet.progress[slots].tolist(), strict=True))
        t2 = self._lap("geometry", clock, t1)

        # 3. conflict detection
        found = index.evaluate(
            fleet.progress,
            fleet.speed,
            fleet.max_speed,
            threshold=cfg.arrival_threshold,
            estimator=self.arrival,
            latch=cfg.latch,
            timed=self._time_tables(now, occupants, fleet.max_speed),
        )
        t3 = self._lap("conflicts", clock, t2)

        # 4. + 5. zones and resolution
        stop: set[str] = set(occupants)
        queues: list[ZoneQueue] = []
        if isinstance(self.policy, PrecedencePolicy):
            zones, decided, replans, deadlocks, critical, waits, t4 = self._precedence(
                found, fleet, clock, t3
            )
        else:
            zones, queues, decided, replans, deadlocks, t4 = self._zone_queues(
                found, fleet, clock, t3
            )
            critical, waits = {}, ()
        stop |= decided
        held_for = hold_partners(stop, disobeying, found.a, found.b, index.names)
        t5 = self._lap("resolution", clock, t4)

        # 6. signals
        signals = {rid: Signal.STOP if rid in stop else Signal.GO for rid in sorted(robots)}
        zones.extend(self._resolve_static(robots, signals))
        asked, deadlocks = self._asked_now(replans, deadlocks, now)
        points = {
            rid: point_at(self._geoms[rid], arc)
            for rid, arc in critical.items()
            if signals.get(rid) is Signal.GO and rid in self._geoms
        }
        result = SignalMap(
            signals,
            problems,
            stale,
            deadlocks=deadlocks,
            replans=asked,
            critical_points=points,
            disobeying=disobeying,
            held_for=held_for,
        )
        self._last = _Snapshot(
            zones=tuple(zones), found=found, signals=result, queues=queues, waits=waits
        )
        self._lap("signals", clock, t5)
        return result

    def update_arrays(
        self,
        robot_ids: Sequence[str],
        position: FloatArray,
        heading: FloatArray,
        speed: FloatArray,
        max_speed: FloatArray,
        radius: FloatArray,
        paths: Sequence[FloatArray | None],
        *,
        now: float,
        max_decel: FloatArray | None = None,
        path_versions: Sequence[int] | None = None,
    ) -> SignalMap:
        """The batch entry point for trusted in-process callers (the simulator, adapters
        that already hold arrays): the fleet as arrays, row i for ``robot_ids[i]``, all
        stamped ``now``; no report is validated (paths must be read-only float
        ``(n, 2)`` arrays or None). Same result as :meth:`update` with the same values.
        """
        pos = np.asarray(position, dtype=np.float64).tolist()
        head = np.asarray(heading, dtype=np.float64).tolist()
        spd = np.abs(np.asarray(speed, dtype=np.float64)).tolist()
        vmax = np.asarray(max_speed, dtype=np.float64).tolist()
        rad = np.asarray(radius, dtype=np.float64).tolist()
        dec = None if max_decel is None else np.asarray(max_decel, dtype=np.float64).tolist()
        reports = [
            RobotReport.trusted(
                robot_id=rid,
                position=(pos[i][0], pos[i][1]),
                heading=head[i],
                speed=spd[i],
                max_speed=vmax[i],
                radius=rad[i],
                path=paths[i],
                stamp=now,
                max_decel=None if dec is None else dec[i],
                path_version=None if path_versions is None else int(path_versions[i]),
            )
            for i, rid in enumerate(robot_ids)
        ]
        return self.update(reports, now=now)

    # -- stages 4 and 5 ------------------------------------------------------------------
    def _precedence(
        self,
        found: ConflictSet,
        fleet: Fleet,
        clock: Any,
        t3: float,
    ) -> tuple[
        list[Zone],
        set[str],
        list[ReplanRequest],
        list[Deadlock],
        dict[str, float],
        tuple[tuple[str, str], ...],
        float,
    ]:
        assert isinstance(self.policy, PrecedencePolicy)
        cfg = self.config
        index = self._index
        names = index.names
        radius = fleet.segments.radius
        extent = cfg.zone_extent_diameters * 2 * float(radius.max() if len(radius) else 0.0)
        local = local_zones(
            found.run_boxes, found.run_pair, found.a, found.b, names, max_extent=extent
        )
        zone_ids, self._next_zone_id = assign_zone_ids(
            local.members, self._zone_members, self._next_zone_id
        )
        self._zone_members = dict(zip(zone_ids, local.members, strict=True))
        zones = self._zones_of(local, zone_ids, fleet)
        t4 = self._lap("zones", clock, t3)

        motion = Motion(
            names=tuple(names),
            progress=fleet.progress,
            speed=fleet.speed,
            max_speed=fleet.max_speed,
            stop_distance=_stop_distance(fleet.speed, fleet.decel, 0.0, cfg.reaction_time),
            hold_distance=fleet.brake_reach + fleet.stop_buffer,
            occupant=fleet.segments.occupant,
            position=fleet.position,
            radius=fleet.segments.radius,
        )
        # only pairs still in conflict keep their order
        live_pairs = {
            (a, b) if a < b else (b, a)
            for a, b in (
                (str(names[x]), str(names[y])) for x, y in zip(found.a, found.b, strict=False)
            )
        }
        history = History(
            orders={k: v for k, v in self._orders.items() if k in live_pairs},
            pinned=frozenset(p for p in self._pinned if p in live_pairs),
            asked=self._asked,
            recent=frozenset(r for r, t in self._asked.items() if self._now - t < cfg.replan_retry),
            stalled=self._stalled(),
        )
        decision = self.policy.decide(
            found,
            motion,
            history,
            lambda x, y: self._blocks(fleet, x, y),
            detour_after=cfg.detour_after,
        )
        self._orders = decision.orders
        self._pinned = decision.pinned
        return (
            zones,
            set(decision.stop),
            list(decision.replans),
            list(decision.deadlocks),
            decision.critical,
            decision.waits,
            t4,
        )

    def _zone_queues(
        self, found: ConflictSet, fleet: Fleet, clock: Any, t3: float
    ) -> tuple[list[Zone], list[ZoneQueue], set[str], list[ReplanRequest], list[Deadlock], float]:
        cfg = self.config
        names = self._index.names
        clusters = cluster_pairs(found.a, found.b, found.boxes, len(names), names)
        member_ids = [frozenset(str(names[k]) for k in m) for m in clusters.members]
        zone_ids, self._next_zone_id = assign_zone_ids(
            member_ids, self._zone_members, self._next_zone_id
        )
        zones, queues = zone_queues(
            clusters,
            found,
            member_ids,
            zone_ids,
            fleet,
            held_before=self._held,
            cleared_before=self._cleared,
            stop_margin=cfg.stop_margin,
            stop_margin_diameters=cfg.stop_margin_diameters,
            horizon=cfg.horizon,
        )
        t4 = self._lap("zones", clock, t3)
        stop: set[str] = set()
        replans: list[ReplanRequest] = []
        deadlocks: list[Deadlock] = []
        cleared: dict[int, frozenset[str]] = {}
        held: dict[int, frozenset[str]] = {}
        for zone, queue in zip(zones, queues, strict=True):
            got = self.policy.resolve(zone, queue)  # type: ignore[union-attr]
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
        self._cleared, self._held = cleared, held
        self._zone_members = {int(z.zone_id): z.robot_ids for z in zones}
        order = sorted(range(len(zones)), key=lambda i: int(zones[i].zone_id))
        return (
            [zones[i] for i in order],
            [queues[i] for i in order],
            stop,
            replans,
            deadlocks,
            t4,
        )

    # -- helpers -----------------------------------------------------------------------
    def _time_tables(
        self, now: float, occupants: frozenset[str], max_speed: FloatArray
    ) -> TimeTables | None:
        """Robots that reported their own arrival times (``path_times``), by slot; each
        report's table is built once (reports are immutable)."""
        cache = self._timed
        paths: dict[int, TimedPath] = {}
        slot = self._index.slot
        for rid, t in self._robots.items():
            r = t.report
            if r.path_times is None or rid in occupants or rid not in slot:
                continue
            hit = cache.get(rid)
            if hit is None or hit[0] is not r:
                p = timed_path(r)
                if p is None:
                    continue
                hit = cache[rid] = (r, p)
            paths[slot[rid]] = hit[1]
        for rid in [r for r in cache if r not in self._robots]:
            del cache[rid]
        if not paths:
            return None
        return TimeTables(paths, max_speed=max_speed, now=now)

    def _fleet(self) -> Fleet:
        """This update's fleet as arrays indexed by the conflict index's slots."""
        cfg = self.config
        index = self._index
        n = index.n_slots
        pos = np.zeros((n, 2))
        speed = np.zeros(n)
        vmax = np.ones(n)
        decel = np.ones(n)
        buffer = np.zeros(n)
        robots = self._robots
        for rid, k in index.slot.items():
            r = robots[rid].report
            pos[k] = r.position
            speed[k] = r.speed
            vmax[k] = r.max_speed
            decel[k] = _decel(r, cfg)
            buffer[k] = cfg.stop_buffer_diameters * 2 * r.radius
        seg = index.segments
        return Fleet(
            names=index.names,
            position=pos,
            progress=seg.progress(pos),
            speed=speed,
            max_speed=vmax,
            segments=seg,
            decel=decel,
            stop_buffer=buffer,
            brake_reach=_stop_distance(vmax, decel, 0.0, cfg.reaction_time),
        )

    def _zones_of(self, local: LocalZones, zone_ids: Sequence[int], fleet: Fleet) -> list[Zone]:
        """The ``precedence`` zones as :class:`Zone` values, by id: stop areas padded by
        the margin (or a diameter of the zone's largest robot), occupied if a member's
        centre is inside the box."""
        cfg = self.config
        if not len(local.boxes):
            return []
        boxes, slots, offsets = local.boxes, local.slots, local.offsets
        zone_of = np.repeat(np.arange(len(boxes)), np.diff(np.r_[offsets, len(slots)]))
        if cfg.stop_margin is not None:
            margin = np.full(len(boxes), cfg.stop_margin)
        else:
            biggest = np.maximum.reduceat(fleet.segments.radius[slots], offsets)
            margin = cfg.stop_margin_diameters * 2 * biggest
        occupied = np.logical_or.reduceat(inside(fleet.position[slots], boxes[zone_of]), offsets)
        pad = np.column_stack([-margin, -margin, margin, margin])
        out = [
            Zone(
                zone_id=zid,
                box=(box[0], box[1], box[2], box[3]),
                stop_area=(area[0], area[1], area[2], area[3]),
                robot_ids=robots,
                occupied=occ,
            )
            for box, area, robots, zid, occ in zip(
                boxes.tolist(),
                (boxes + pad).tolist(),
                local.members,
                zone_ids,
                occupied.tolist(),
                strict=True,
            )
        ]
        out.sort(key=lambda z: int(z.zone_id))
        return out

    def _blocks(self, fleet: Fleet, x: int, y: int) -> bool:
        """Robot ``x`` stands in front of robot ``y`` on ``y``'s remaining path: the point
        of that path closest to ``x`` lies ahead of ``y`` and within reach of ``x``."""
        seg = fleet.segments
        if seg.occupant[y] or seg.counts[y] == 0:
            return False
        lo = int(seg.starts[y])
        hi = lo + int(seg.counts[y])
        dist, t = point_segment(fleet.position[x], seg.a[lo:hi], seg.b[lo:hi])
        arc = seg.c0[lo:hi] + t * (seg.c1[lo:hi] - seg.c0[lo:hi])
        ahead = arc > fleet.progress[y]
        if not ahead.any():
            return False
        k = int(np.argmin(np.where(ahead, dist, np.inf)))
        reach = float(seg.radius[x] + seg.radius[y])
        return bool(dist[k] < reach and arc[k] > fleet.progress[y] + 0.5 * seg.radius[y])

    def _asked_now(
        self, replans: Sequence[ReplanRequest], deadlocks: Sequence[Deadlock], now: float
    ) -> tuple[dict[str, ReplanRequest], list[Deadlock]]:
        """The replan requests to send now: new ones, and those still needed after
        ``replan_retry`` seconds; deadlocks are reported when their repair is sent (an
        order reversal, or a replan request going out)."""
        asked = self._asked
        for rid in [r for r in asked if r not in self._robots]:
            del asked[rid]
        out: dict[str, ReplanRequest] = {}
        for req in replans:
            last = asked.get(req.robot_id)
            if last is None or now - last >= self.config.replan_retry:
                out[req.robot_id] = req
                asked[req.robot_id] = now
        kept = [
            d
            for d in deadlocks
            if not d.repair.startswith("replan ") or d.repair.removeprefix("replan ") in out
        ]
        return out, kept

    def _track_still(self, now: float) -> None:
        """Since when each robot told GO at the last update has stood still."""
        cfg = self.config
        last = self._last.signals
        still = self._still_since
        for rid, t in self._robots.items():
            r = t.report
            if last.get(rid) is Signal.GO and r.speed < cfg.stall_speed * r.max_speed:
                still.setdefault(rid, r.stamp)
            else:
                still.pop(rid, None)
        for rid in [r for r in still if r not in self._robots]:
            del still[rid]
        self._now = now

    def _watch_stops(self, occupants: frozenset[str]) -> dict[str, str]:
        """Watch every robot told STOP at the last update (``fleetlight.core.obedience``);
        the disobeying ones (not occupants: those are held as obstacles anyway), and why."""
        cfg = self.config
        if cfg.stop_grace is None:
            return {}
        told = self._last.signals
        robots = self._robots
        reports = {
            rid: robots[rid].report
            for rid, s in told.items()
            if s is Signal.STOP and rid in robots and rid not in occupants
        }
        decel = {rid: _decel(r, cfg) for rid, r in reports.items()}
        self._watches = watch_stops(
            self._watches,
            reports,
            told,
            decel,
            grace=cfg.reaction_time + cfg.stop_grace,
            stand_speed=cfg.stall_speed,
        )
        return {rid: w.disobeying for rid, w in self._watches.items() if w.disobeying}

    def _stalled(self) -> frozenset[str]:
        after = self.config.stall_after
        return frozenset(r for r, t in self._still_since.items() if self._now - t >= after)

    def _lap(self, stage: str, clock: Any, since: float) -> float:
        if clock is None:
            return 0.0
        t = float(clock())
        self.stage_times[stage] += t - since
        return t

    def _resolve_static(
        self, robots: Mapping[str, Tracked], signals: dict[str, Signal]
    ) -> list[Zone]:
        if not self.static_zones:
            return []
        ids = sorted(robots)
        reps = {rid: robots[rid].report for rid in ids}
        xy = np.array([reps[r].position for r in ids]).reshape(-1, 2)
        views = []
        for z in self.static_zones:
            inside_, near = z.contains(xy)
            visitors = [
                Visitor(
                    robot_id=ids[i],
                    stamp=reps[ids[i]].stamp,
                    intent=reps[ids[i]].intent,
                    inside=bool(inside_[i]),
                )
                for i in np.flatnonzero(near).tolist()
            ]
            sig, self._static_state[z.zone_id], view = resolve_static(
                z, self._static_state[z.zone_id], visitors
            )
            for rid, s in sig.items():
                if s is Signal.STOP:
                    signals[rid] = Signal.STOP
            views.append(view)
        return views


def _decel(report: RobotReport, config: CoordinatorConfig) -> float:
    """The robot's braking deceleration: reported, else nominal speed / ``brake_time``."""
    if report.max_decel is not None:
        return report.max_decel
    return report.max_speed / config.brake_time


def _stop_distance(
    speed: FloatArray, decel: FloatArray, buffer: FloatArray | float, reaction: float = 0.0
) -> FloatArray:
    """v^2 / (2 a) + v * reaction + buffer, per robot (length units)."""
    return np.asarray(speed**2 / (2 * decel) + speed * reaction + buffer)


__all__ = ["STAGES", "Coordinator", "InvalidReport"]
