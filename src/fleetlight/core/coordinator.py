"""The central node: conflict detection, clustering and resolution every update
(paper, Section 3), plus static zones (the Duckietown mode).

:class:`Coordinator` is the thin stateful wrapper; the stages live in their own
modules and are pure functions of their inputs (see ``conflicts``, ``clustering``,
``resolution``, ``static_zones``).
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fleetlight.core.arrival import ArrivalEstimator, NominalSpeedArrival
from fleetlight.core.clustering import Clusters, assign_zone_ids, cluster_pairs
from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.conflicts import Conflict, ConflictIndex, ConflictSet, PathGeometry
from fleetlight.core.resolution import (
    Candidate,
    PaperPolicy,
    ResolutionPolicy,
    ZoneQueue,
    future_conflicts,
)
from fleetlight.core.static_zones import StaticZone, StaticZoneState, Visitor, resolve_static
from fleetlight.core.types import FloatArray, InvalidReport, RobotReport, Signal, SignalMap, Zone

log = logging.getLogger("fleetlight.coordinator")


@dataclass(slots=True, eq=False)
class _Robot:
    """What the coordinator remembers of one robot."""

    report: RobotReport
    geom: PathGeometry | None = None
    failed: bool = False
    """Its latest input was invalid: held (STOP) as an occupant until a good report."""


@dataclass(slots=True, eq=False, kw_only=True)
class _Snapshot:
    zones: tuple[Zone, ...] = ()
    found: ConflictSet = field(default_factory=ConflictSet.empty)
    signals: SignalMap = field(default_factory=lambda: SignalMap({}))
    queues: list[ZoneQueue] = field(default_factory=list)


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
    """

    def __init__(
        self,
        config: CoordinatorConfig | None = None,
        *,
        policy: ResolutionPolicy | None = None,
        static_zones: Sequence[StaticZone] = (),
        arrival: ArrivalEstimator | None = None,
    ) -> None:
        self.config = config or CoordinatorConfig()
        self.policy: ResolutionPolicy = policy or PaperPolicy()
        self.arrival: ArrivalEstimator = arrival or NominalSpeedArrival()
        ids = [z.zone_id for z in static_zones]
        if len(set(ids)) != len(ids):
            raise ValueError(f"static zone ids must be unique, got {ids}")
        self.static_zones = tuple(static_zones)
        self._static_state = {z.zone_id: StaticZoneState() for z in static_zones}
        self._robots: dict[str, _Robot] = {}
        self._index = ConflictIndex()
        self._zone_members: dict[int, frozenset[str]] = {}
        self._cleared: dict[int, frozenset[str]] = {}
        self._held: dict[int, frozenset[str]] = {}
        self._still_since: dict[str, float] = {}
        self._next_zone_id = 1
        self._last = _Snapshot()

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
        """Each dynamic zone's queue of the last update (same order as ``zones``)."""
        return tuple(self._last.queues)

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
        """Forget a robot that has left the fleet (it is no longer an occupant)."""
        self._robots.pop(robot_id, None)

    # -- the update ----------------------------------------------------------------
    def update(self, reports: Iterable[RobotReport | Mapping[str, Any]], now: float) -> SignalMap:
        """Take this step's reports and decide every known robot's signal.

        ``reports`` may be :class:`RobotReport` objects or mappings of their fields
        (e.g. decoded JSON). Bad input never stops the update: the offending robot gets
        STOP, stays in the picture at its last good position, and the problem is listed
        in the result's ``problems``. Robots not reported this time keep their last
        report; past ``stale_after`` seconds they are stale occupants told STOP.
        """
        problems = self._accept(reports)
        cfg = self.config
        robots = self._robots
        stalled = self._stalled(now)
        stale = frozenset(
            rid for rid, rb in robots.items() if now - rb.report.stamp > cfg.stale_after
        )
        held = stale | {rid for rid, rb in robots.items() if rb.failed}
        geoms: dict[str, PathGeometry] = {}
        for rid, rb in robots.items():
            g = self._refresh_geometry(rb, occupant=rid in held)
            if g is not None:
                geoms[rid] = g
        index = self._index
        index.set_paths(geoms)

        # per-slot state arrays
        n = index.n_slots
        pos = np.zeros((n, 2))
        speed = np.zeros(n)
        vmax = np.ones(n)
        for rid, k in index.slot.items():
            r = robots[rid].report
            pos[k] = r.position
            speed[k] = r.speed
            vmax[k] = r.max_speed
        progress = index.segments.progress(pos)
        found = index.evaluate(
            progress,
            speed,
            vmax,
            threshold=cfg.arrival_threshold,
            estimator=self.arrival,
            latch=cfg.latch,
        )
        clusters = cluster_pairs(found.a, found.b, found.boxes, n, index.names)
        member_ids = [frozenset(str(index.names[k]) for k in m) for m in clusters.members]
        zone_ids, self._next_zone_id = assign_zone_ids(
            member_ids, self._zone_members, self._next_zone_id
        )

        signals: dict[str, Signal] = dict.fromkeys(sorted(robots), Signal.GO)
        for rid in held:
            signals[rid] = Signal.STOP
        zones, queues = self._queues(
            clusters, found, member_ids, zone_ids, pos, progress, vmax, stalled
        )
        cleared: dict[int, frozenset[str]] = {}
        held_here: dict[int, frozenset[str]] = {}
        for zone, queue in zip(zones, queues, strict=True):
            decided = self.policy.resolve(zone, queue)
            for rid, sig in decided.items():
                if sig is Signal.STOP:
                    signals[rid] = Signal.STOP
            cleared[int(zone.zone_id)] = frozenset(
                r for r, sig in decided.items() if sig is Signal.GO
            )
            held_here[int(zone.zone_id)] = frozenset(
                r for r, sig in decided.items() if sig is Signal.STOP
            )
        self._cleared, self._held = cleared, held_here
        self._zone_members = {int(z.zone_id): z.robot_ids for z in zones}
        order = sorted(range(len(zones)), key=lambda i: int(zones[i].zone_id))
        zones = [zones[i] for i in order]
        queues = [queues[i] for i in order]
        reps = {rid: rb.report for rid, rb in robots.items()}
        zones.extend(self._resolve_static(reps, signals))

        result = SignalMap(signals, problems, stale)
        self._last = _Snapshot(zones=tuple(zones), found=found, signals=result, queues=queues)
        return result

    def _queues(
        self,
        clusters: Clusters,
        found: ConflictSet,
        member_ids: Sequence[frozenset[str]],
        zone_ids: Sequence[int],
        pos: FloatArray,
        progress: FloatArray,
        vmax: FloatArray,
        stalled: frozenset[str],
    ) -> tuple[list[Zone], list[ZoneQueue]]:
        """Zones with their stop areas, and each zone's queue: the cluster's robots inside
        its stop area. Other robots there do not conflict in time (else they would be in
        the cluster), so they are not queued. Two candidates are in each other's way if
        their future paths over the horizon conflict or they are a detected conflict."""
        cfg = self.config
        index = self._index
        seg = index.segments
        nc = len(clusters.members)
        if nc == 0:
            return [], []
        boxes = clusters.boxes
        if cfg.stop_margin is not None:
            margin = np.full(nc, cfg.stop_margin)
        else:
            margin = np.array(
                [
                    cfg.stop_margin_diameters * 2 * seg.radius[list(m)].max()
                    for m in clusters.members
                ]
            )
        stops = boxes + np.column_stack([-margin, -margin, margin, margin])
        mem = np.flatnonzero(clusters.label >= 0)
        lab = clusters.label[mem]
        p = pos[mem]
        in_stop = _inside(p, stops[lab])
        # A robot the zone held at the last update stays queued while the zone lasts,
        # even if the stop area shrank past it (boxes shrink as robots pass): else it
        # would be let go and caught again a moment later.
        names = index.names
        held_before = [self._held.get(zone_ids[c], frozenset()) for c in range(nc)]
        in_stop |= np.array(
            [
                str(names[m]) in held_before[c]
                for m, c in zip(mem.tolist(), lab.tolist(), strict=True)
            ],
            dtype=bool,
        )
        in_box = _inside(p, boxes[lab])
        centre = (boxes[:, :2] + boxes[:, 2:]) / 2
        dist = np.hypot(*(p - centre[lab]).T)
        occupied = np.zeros(nc, dtype=bool)
        np.logical_or.at(occupied, lab, in_box)

        cand = mem[in_stop]
        cand_lab = lab[in_stop]
        reach = np.maximum(cfg.horizon * vmax, 2 * seg.radius)
        owner, p0, p1 = seg.futures(cand, progress, reach)
        pairs = future_conflicts(owner, p0, p1, cand, cand_lab, seg.radius)

        # group candidates per cluster (cand is ascending by slot)
        per: list[list[int]] = [[] for _ in range(nc)]
        for i, c in enumerate(cand_lab.tolist()):
            per[c].append(i)
        # Two robots in a detected conflict never both get GO while it stands, whatever
        # their horizons say; without this a waiting robot is released as soon as its
        # horizon clears the other's and then caught again: the signal flickers.
        where = {int(k): i for i, k in enumerate(cand.tolist())}
        direct = [
            (where[x], where[y])
            for x, y in zip(found.a.tolist(), found.b.tolist(), strict=True)
            if x in where and y in where
        ]
        adj: dict[int, set[int]] = {}
        for i, j in [*pairs, *direct]:
            adj.setdefault(i, set()).add(j)
            adj.setdefault(j, set()).add(i)
        starts = np.searchsorted(owner, cand)
        ends = np.searchsorted(owner, cand, side="right")
        cin_box = in_box[in_stop]
        cdist = dist[in_stop]
        zones: list[Zone] = []
        queues: list[ZoneQueue] = []
        for c in range(nc):
            b = boxes[c]
            st = stops[c]
            zones.append(
                Zone(
                    zone_id=zone_ids[c],
                    box=(float(b[0]), float(b[1]), float(b[2]), float(b[3])),
                    stop_area=(float(st[0]), float(st[1]), float(st[2]), float(st[3])),
                    robot_ids=member_ids[c],
                    occupied=bool(occupied[c]),
                )
            )
            idx = sorted(per[c], key=lambda i: str(index.names[cand[i]]))
            local = {g: li for li, g in enumerate(idx)}
            before = self._cleared.get(zone_ids[c], frozenset())
            cands = tuple(
                Candidate(
                    robot_id=(rid := str(index.names[cand[i]])),
                    distance=float(cdist[i]),
                    inside_box=bool(cin_box[i]),
                    occupant=bool(seg.occupant[cand[i]]),
                    committed=rid in before,
                    stalled=rid in stalled,
                    radius=float(seg.radius[cand[i]]),
                    position=(float(pos[cand[i], 0]), float(pos[cand[i], 1])),
                )
                for i in idx
            )
            neighbours = tuple(
                frozenset(local[j] for j in adj.get(i, ()) if j in local) for i in idx
            )
            seg_idx = [np.arange(starts[i], ends[i]) for i in idx]
            bounds = np.zeros(len(idx) + 1, dtype=np.int64)
            bounds[1:] = np.cumsum([len(x) for x in seg_idx])
            take = np.concatenate(seg_idx) if seg_idx else np.zeros(0, dtype=np.int64)
            queues.append(
                ZoneQueue(
                    candidates=cands,
                    neighbours=neighbours,
                    segments=(p0[take], p1[take], bounds),
                )
            )
        return zones, queues

    # -- stages ----------------------------------------------------------------------
    def _stalled(self, now: float) -> frozenset[str]:
        """Robots told GO at the last update that have stood still for ``stall_after``."""
        cfg = self.config
        last = self._last.signals
        still = self._still_since
        for rid, rb in self._robots.items():
            r = rb.report
            if last.get(rid) is Signal.GO and r.speed < cfg.stall_speed * r.max_speed:
                still.setdefault(rid, r.stamp)
            else:
                still.pop(rid, None)
        for rid in [r for r in still if r not in self._robots]:
            del still[rid]
        if cfg.stall_after is None:
            return frozenset()
        return frozenset(r for r, t in still.items() if now - t >= cfg.stall_after)

    def _accept(self, reports: Iterable[RobotReport | Mapping[str, Any]]) -> list[InvalidReport]:
        problems: list[InvalidReport] = []
        parsed: list[RobotReport] = []
        for item in reports:
            if isinstance(item, RobotReport):
                parsed.append(item)
                continue
            try:
                parsed.append(RobotReport.from_mapping(item))
            except InvalidReport as exc:
                problems.append(exc)
                self._fail(exc.robot_id)
        counts = Counter(r.robot_id for r in parsed)
        for rid, k in sorted(counts.items()):
            if k > 1:
                problems.append(InvalidReport(rid, "robot_id", f"reported {k} times in one update"))
                self._fail(rid)
        for r in parsed:
            if counts[r.robot_id] > 1:
                continue
            known = self._robots.get(r.robot_id)
            if known is not None and r.stamp < known.report.stamp:
                problems.append(
                    InvalidReport(
                        r.robot_id,
                        "stamp",
                        f"went backwards: {r.stamp} after {known.report.stamp}",
                    )
                )
                self._fail(r.robot_id)
                continue
            if known is None:
                self._robots[r.robot_id] = _Robot(report=r)
            else:
                keep = known.geom if _same_path(known.report, r) and not known.failed else None
                known.report, known.geom, known.failed = r, keep, False
        for p in problems:
            log.warning("%s", p)
        return problems

    def _fail(self, robot_id: str) -> None:
        rb = self._robots.get(robot_id)
        if rb is not None:
            rb.failed = True

    def _refresh_geometry(self, rb: _Robot, *, occupant: bool) -> PathGeometry | None:
        r = rb.report
        g = rb.geom
        if occupant:
            if g is None or not g.occupant or tuple(g.points[0]) != r.position:
                rb.geom = PathGeometry.of_occupant(r.position, r.radius)
        elif r.path is None:
            rb.geom = None
        elif g is None or g.occupant:
            seg = self.config.max_segment or max(r.radius, 1e-6)
            rb.geom = PathGeometry.of_path(r.path, r.radius, seg, self.config.simplify * r.radius)
        return rb.geom

    def _resolve_static(
        self, reps: Mapping[str, RobotReport], signals: dict[str, Signal]
    ) -> list[Zone]:
        if not self.static_zones:
            return []
        ids = sorted(reps)
        xy = np.array([reps[r].position for r in ids]).reshape(-1, 2)
        views = []
        for z in self.static_zones:
            inside, near = z.contains(xy)
            visitors = [
                Visitor(
                    robot_id=ids[i],
                    stamp=reps[ids[i]].stamp,
                    intent=reps[ids[i]].intent,
                    inside=bool(inside[i]),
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


def _inside(xy: FloatArray, boxes: FloatArray) -> np.ndarray:
    """Row-wise: is point i inside box i (closed)?"""
    return np.asarray(
        (xy[:, 0] >= boxes[:, 0])
        & (xy[:, 0] <= boxes[:, 2])
        & (xy[:, 1] >= boxes[:, 1])
        & (xy[:, 1] <= boxes[:, 3])
    )


def _same_path(old: RobotReport, new: RobotReport) -> bool:
    if old.radius != new.radius:
        return False
    if old.path_version is not None and new.path_version is not None:
        return old.path_version == new.path_version
    if old.path is None or new.path is None:
        return old.path is new.path
    return old.path is new.path or (
        old.path.shape == new.path.shape and bool(np.array_equal(old.path, new.path))
    )
