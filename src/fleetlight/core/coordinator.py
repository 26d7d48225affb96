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
from fleetlight.core.clustering import assign_zone_ids, cluster_conflicts
from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.conflicts import Conflict, ConflictIndex, PathGeometry, SegmentTable
from fleetlight.core.geometry import box_contains, clip_arc, inflate_box
from fleetlight.core.resolution import Candidate, PaperPolicy, ResolutionPolicy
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


@dataclass(slots=True, eq=False)
class _Snapshot:
    zones: tuple[Zone, ...] = ()
    conflicts: tuple[Conflict, ...] = ()
    signals: SignalMap = field(default_factory=lambda: SignalMap({}))
    futures: dict[str, FloatArray] = field(default_factory=dict)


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
        self._segments = SegmentTable([])
        self._segment_geoms: tuple[PathGeometry, ...] = ()
        self._zone_members: dict[int, frozenset[str]] = {}
        self._next_zone_id = 1
        self._last = _Snapshot()

    # -- read access -------------------------------------------------------------
    @property
    def zones(self) -> tuple[Zone, ...]:
        """Zones of the last update: dynamic ones (by id), then static ones."""
        return self._last.zones

    @property
    def conflicts(self) -> tuple[Conflict, ...]:
        return self._last.conflicts

    @property
    def signals(self) -> SignalMap:
        return self._last.signals

    @property
    def future_paths(self) -> Mapping[str, FloatArray]:
        """Future paths (over the horizon) of the robots queued in a zone last update."""
        return self._last.futures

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
        stale = frozenset(
            rid for rid, rb in self._robots.items() if now - rb.report.stamp > cfg.stale_after
        )
        ids = sorted(self._robots)
        for rid in ids:
            self._refresh_geometry(rid, occupant=rid in stale or self._robots[rid].failed)
        geoms = {rid: g for rid in ids if (g := self._robots[rid].geom) is not None}
        self._index.set_paths(geoms)
        geom_ids = self._index.robot_ids
        progress = self._progress(geom_ids, geoms)

        reps = {rid: self._robots[rid].report for rid in ids}
        conflicts = self._index.evaluate(
            progress,
            {r: reps[r].speed for r in geom_ids},
            {r: reps[r].max_speed for r in geom_ids},
            threshold=cfg.arrival_threshold,
            estimator=self.arrival,
            latch=cfg.latch,
        )
        clusters = cluster_conflicts(conflicts)
        zone_ids, self._next_zone_id = assign_zone_ids(
            clusters, self._zone_members, self._next_zone_id
        )
        signals: dict[str, Signal] = {rid: Signal.GO for rid in ids}
        for rid in stale | {r for r in ids if self._robots[r].failed}:
            signals[rid] = Signal.STOP

        pos = np.array([reps[r].position for r in geom_ids]).reshape(-1, 2)
        zones: list[Zone] = []
        futures: dict[str, FloatArray] = {}
        for cl, zid in sorted(zip(clusters, zone_ids, strict=True), key=lambda p: p[1]):
            margin = cfg.stop_margin
            if margin is None:
                margin = cfg.stop_margin_diameters * 2 * max(geoms[r].radius for r in cl.robot_ids)
            stop_area = inflate_box(cl.box, margin)
            in_stop = box_contains(stop_area, pos)
            in_box = box_contains(cl.box, pos)
            zone = Zone(
                zone_id=zid,
                box=cl.box,
                stop_area=stop_area,
                robot_ids=cl.robot_ids,
                occupied=bool(in_box.any()),
            )
            zones.append(zone)
            cx, cy = zone.centre
            cands = []
            # the zone's queue: the cluster's robots inside its stop area. Other robots
            # there do not conflict in time (else they would be in the cluster).
            for i in np.flatnonzero(in_stop).tolist():
                rid = geom_ids[i]
                if rid not in cl.robot_ids:
                    continue
                g = geoms[rid]
                if rid not in futures:
                    futures[rid] = self._future(reps[rid], g, progress[rid])
                cands.append(
                    Candidate(
                        robot_id=rid,
                        distance=float(np.hypot(pos[i, 0] - cx, pos[i, 1] - cy)),
                        inside_box=bool(in_box[i]),
                        occupant=g.occupant,
                        future=futures[rid],
                        radius=g.radius,
                    )
                )
            for rid, sig in self.policy.resolve(zone, cands).items():
                if sig is Signal.STOP:
                    signals[rid] = Signal.STOP
        self._zone_members = dict(zip(sorted(zone_ids), [z.robot_ids for z in zones], strict=True))
        zones.extend(self._resolve_static(reps, signals))

        result = SignalMap(signals, problems, stale)
        self._last = _Snapshot(tuple(zones), tuple(conflicts), result, futures)
        return result

    # -- stages ----------------------------------------------------------------------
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

    def _refresh_geometry(self, rid: str, *, occupant: bool) -> None:
        rb = self._robots[rid]
        r = rb.report
        g = rb.geom
        if occupant:
            if g is None or not g.occupant or tuple(g.points[0]) != r.position:
                rb.geom = PathGeometry.of_occupant(r.position, r.radius)
        elif r.path is None:
            rb.geom = None
        elif g is None or g.occupant:
            seg = self.config.max_segment or max(r.radius, 1e-6)
            rb.geom = PathGeometry.of_path(r.path, r.radius, seg)

    def _progress(self, ids: Sequence[str], geoms: Mapping[str, PathGeometry]) -> dict[str, float]:
        order = tuple(geoms[r] for r in ids)
        if len(order) != len(self._segment_geoms) or any(
            a is not b for a, b in zip(order, self._segment_geoms, strict=True)
        ):
            self._segments = SegmentTable(order)
            self._segment_geoms = order
        pos = np.array([self._robots[r].report.position for r in ids]).reshape(-1, 2)
        return dict(zip(ids, self._segments.progress(pos).tolist(), strict=True))

    def _future(self, r: RobotReport, g: PathGeometry, progress: float) -> FloatArray:
        if g.occupant:
            return g.points
        reach = max(self.config.horizon * r.max_speed, 2 * r.radius)
        return clip_arc(g.points, g.cum, progress, progress + reach)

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
