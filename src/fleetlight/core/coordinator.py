"""The central node (paper, Section 3): every update is a pipeline of stages, each in
its own module, data in and data out:

1. ``accept``      reports in, validated; paths compared by value with the last ones;
                   ``obedience``: is every STOP of the last update obeyed?
2. ``paths``       path geometry, rebuilt only for new paths; occupants as points;
                   the incremental index (``segments``, ``spatial_hash``, ``entries``);
3. ``conflicts``   pairwise conflicts: footprints within reach *and* arrival times close;
4. + 5.            zones and resolution behind one ``policies.Policy``: transitive
                   clusters and a queue per zone for the paper's policy (``clustering``,
                   ``queues``, ``resolution``), or local zones, passing orders, holds and
                   repairs for ``precedence`` (``passing``, ``repairs``); partners of a
                   robot not obeying its STOP are held (``obedience``);
6. signals         STOP / GO per robot, plus problems, deadlocks, replan requests and
                   critical points (this module), and static zones (``static_zones``).

Everything kept between updates is one ``state.CoordinatorState``; :class:`Coordinator`
holds it and calls the stages in order.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from fleetlight.core import _kernels
from fleetlight.core._typing import FloatArray
from fleetlight.core.accept import Tracked, accept
from fleetlight.core.arrival import ArrivalEstimator, NominalSpeedArrival
from fleetlight.core.config import CoordinatorConfig
from fleetlight.core.conflicts import Conflict
from fleetlight.core.min_stop import keep_stopped
from fleetlight.core.obedience import hold_partners, watch_stops
from fleetlight.core.paths import (
    grown_footprints,
    lost_paths,
    refresh_geometry,
    still_lost,
    time_tables,
)
from fleetlight.core.policies import as_policy, stop_distance
from fleetlight.core.precedence import Pair, PrecedencePolicy
from fleetlight.core.queues import Fleet
from fleetlight.core.resolution import ResolutionPolicy, ZoneQueue, policy_from_name
from fleetlight.core.state import CoordinatorState, Snapshot
from fleetlight.core.static_zones import StaticZone, StaticZoneState, resolve_static_zones
from fleetlight.core.types import (
    Deadlock,
    InvalidReport,
    ReplanRequest,
    RobotReport,
    Signal,
    SignalMap,
    Zone,
)

log = logging.getLogger("fleetlight.coordinator")

STAGES = ("accept", "geometry", "conflicts", "zones", "resolution", "signals")
"""Stage names of :attr:`Coordinator.stage_times`, in pipeline order."""

_TRIM_TOLERANCE = 0.25
"""A trimmed path's first point may lie this fraction of the radius off the old path."""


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
        self.state = CoordinatorState(static={z.zone_id: StaticZoneState() for z in static_zones})
        """Everything kept between updates (:class:`~fleetlight.core.state.CoordinatorState`)."""
        self._policy = as_policy(self.policy)
        self._timing = timing
        self.stage_times: dict[str, float] = dict.fromkeys(STAGES, 0.0)
        """Wall seconds per stage over all updates so far (only with ``timing=True``)."""

    # -- read access -------------------------------------------------------------
    @property
    def zones(self) -> tuple[Zone, ...]:
        """Zones of the last update: dynamic ones (by id), then static ones."""
        return self.state.last.zones

    @property
    def conflicts(self) -> tuple[Conflict, ...]:
        """Conflicts of the last update, sorted by robot pair."""
        return tuple(self.state.last.found.as_conflicts(self.state.index.names))

    @property
    def signals(self) -> SignalMap:
        return self.state.last.signals

    @property
    def queues(self) -> tuple[ZoneQueue, ...]:
        """``paper``: each dynamic zone's queue of the last update (same order as ``zones``)."""
        return tuple(self.state.last.queues)

    @property
    def orders(self) -> dict[Pair, str]:
        """``precedence``: the leader of every conflicting pair (ids ascending)."""
        return dict(self.state.orders)

    @property
    def waits(self) -> tuple[tuple[str, str], ...]:
        """``precedence``: the waits-for graph of the last update, (held robot, leader)."""
        return self.state.last.waits

    @property
    def future_paths(self) -> dict[str, FloatArray]:
        """Future paths (over the horizon) of the robots queued in a zone last update."""
        return {
            c.robot_id: q.future(i)
            for q in self.state.last.queues
            for i, c in enumerate(q.candidates)
        }

    @property
    def robot_ids(self) -> list[str]:
        return sorted(self.state.robots)

    def remove(self, robot_id: str) -> None:
        """Forget a robot that has left the fleet for good (it is no longer an occupant)."""
        self.state.robots.pop(robot_id, None)
        self.state.geoms.pop(robot_id, None)
        self.state.progress.pop(robot_id, None)
        self.state.lost -= {robot_id}

    def stopping_distance(self, report: RobotReport, speed: float | None = None) -> float:
        """How far ``report``'s robot travels before it stands, from ``speed`` (default:
        its reported speed), with the configured reaction time and buffer (``precedence``)."""
        v = report.speed if speed is None else speed
        cfg = self.config
        decel = np.array([_decel(report, cfg)])
        buffer = cfg.stop_buffer_diameters * 2 * report.radius
        return float(stop_distance(np.array([v]), decel, buffer, cfg.reaction_time)[0])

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
        cfg, st = self.config, self.state
        clock = time.perf_counter if self._timing else None
        t0 = clock() if clock else 0.0

        # 1. accept
        robots, problems = accept(self.state.robots, reports, trim_tolerance=_TRIM_TOLERANCE)
        self.state.robots = robots
        self._track_still(now)
        stale = frozenset(
            rid for rid, t in robots.items() if now - t.report.stamp > cfg.stale_after
        )
        occupants = stale | {rid for rid, t in robots.items() if t.failed}
        disobeying = self._watch_stops(occupants)
        t1 = self._lap("accept", clock, t0)

        # 2. path geometry (robots that lost their paths become occupants)
        fleet, occupants = self._geometry(robots, occupants)
        index = st.index
        slots = list(index.slot.values())
        self.state.progress = dict(zip(index.slot, fleet.progress[slots].tolist(), strict=True))
        t2 = self._lap("geometry", clock, t1)

        # 3. conflict detection
        found = index.evaluate(
            fleet.progress,
            fleet.speed,
            fleet.max_speed,
            threshold=cfg.arrival_threshold,
            estimator=self.arrival,
            latch=cfg.latch,
            timed=time_tables(st.timed, robots, index.slot, occupants, fleet.max_speed, now),
        )
        t3 = self._lap("conflicts", clock, t2)

        # 4. + 5. zones and resolution
        laps = [t3]
        outcome = self._policy.run(
            found, fleet, st, cfg, lambda: laps.append(self._lap("zones", clock, t3))
        )
        stop: set[str] = set(occupants) | outcome.stop
        held_for = hold_partners(stop, disobeying, found.a, found.b, index.names)
        t5 = self._lap("resolution", clock, laps[-1])

        # 6. signals
        signals = {rid: Signal.STOP if rid in stop else Signal.GO for rid in sorted(robots)}
        zones = list(outcome.zones)
        if self.static_zones:
            reps = {rid: t.report for rid, t in robots.items()}
            held, views = resolve_static_zones(self.static_zones, st.static, reps)
            signals.update(dict.fromkeys(held, Signal.STOP))
            zones.extend(views)
        if cfg.min_stop is not None:
            signals, st.stopped_since = keep_stopped(
                signals, st.stopped_since, now=now, min_stop=cfg.min_stop
            )
        asked, deadlocks = self._asked_now(outcome.replans, outcome.deadlocks, now)
        points = self._critical_points(outcome.critical, signals)
        result = SignalMap(
            signals,
            problems,
            stale,
            deadlocks=deadlocks,
            replans=asked,
            critical_points=points,
            disobeying=disobeying,
            held_for=held_for,
            lost=st.lost,
        )
        self.state.last = Snapshot(
            zones=tuple(zones),
            found=found,
            signals=result,
            told=signals,
            queues=outcome.queues,
            waits=outcome.waits,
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

    # -- helpers -----------------------------------------------------------------------
    def _geometry(
        self, robots: Mapping[str, Tracked], occupants: frozenset[str]
    ) -> tuple[Fleet, frozenset[str]]:
        """Stage 2: every robot's geometry in the conflict index, and the fleet as arrays;
        with the occupants, now including the robots seen far off their paths
        (``path_lost``). Built again only when a robot loses its path or its footprint's
        growth changes (``path_deviation``)."""
        cfg, st = self.config, self.state
        limit = cfg.path_lost
        lost = frozenset() if limit is None else still_lost(st.lost, robots, limit)
        held = occupants | lost

        def build() -> Fleet:
            st.geoms = refresh_geometry(st.geoms, robots, held, cfg, st.progress, st.grown)
            st.index.set_paths(st.geoms, carry_latches=cfg.latch and cfg.latch_replans)
            return self._fleet()

        fleet = build()
        if limit is not None and (
            new := lost_paths(fleet.names, fleet.offset, fleet.radius, st.geoms, limit)
        ):
            for rid in sorted(new - st.lost):  # said once, when first seen lost
                off = float(fleet.offset[st.index.slot[rid]])
                log.warning(
                    "robot %r is %.2f from its path (more than %g radii): held where it is"
                    " until a report puts it back on its path",
                    rid,
                    off,
                    limit,
                )
            lost, held = lost | new, held | new
            fleet = build()
        for rid in sorted(st.lost - lost):
            log.info("robot %r is back on its path", rid)
        if (allowed := cfg.path_deviation) is not None:
            grown = grown_footprints(fleet.names, fleet.offset, fleet.radius, st.geoms, allowed)
            if grown != st.grown:  # a robot left its path, or came back to it
                st.grown = grown
                fleet = build()
        st.lost = lost
        return fleet, held

    def _critical_points(
        self, critical: Mapping[str, float], signals: Mapping[str, Signal]
    ) -> dict[str, tuple[float, float]]:
        """Where each follower told GO must be able to stop: the point at its critical arc
        length along its path (``paths.point_at``), all followers in one kernel pass."""
        geoms, slot = self.state.geoms, self.state.index.slot
        rids = [rid for rid in critical if signals.get(rid) is Signal.GO and rid in geoms]
        if not rids:
            return {}
        xy = self.state.index.segments.points_at(
            np.array([slot[rid] for rid in rids], dtype=np.int64),
            np.array([critical[rid] for rid in rids], dtype=np.float64),
        ).tolist()
        return {rid: (p[0], p[1]) for rid, p in zip(rids, xy, strict=True)}

    def _fleet(self) -> Fleet:
        """This update's fleet as arrays indexed by the conflict index's slots."""
        cfg = self.config
        index = self.state.index
        robots = self.state.robots
        nan = float("nan")  # no max_decel (a reported one is finite)
        rows = [
            (
                r.position[0],
                r.position[1],
                r.speed,
                r.max_speed,
                r.radius,
                nan if r.max_decel is None else r.max_decel,
            )
            for r in (robots[rid].report for rid in index.slot)
        ]
        # by slot, in one kernel pass (``policies.fleet_arrays_reference`` in numpy)
        pos, speed, vmax, decel, buffer, noise, radius, reach = _kernels.fleet_arrays(
            index.n_slots,
            np.fromiter(index.slot.values(), dtype=np.int64, count=len(rows)),
            np.array(rows, dtype=np.float64).reshape(len(rows), 6),
            float(cfg.brake_time),  # floats whatever the config holds: one signature
            float(cfg.stop_buffer_diameters),
            float(cfg.simplify),
            float(cfg.reaction_time),
        )
        progress, offset = index.segments.progress_offset(pos)
        return Fleet(
            names=index.names,
            position=pos,
            progress=progress,
            speed=speed,
            max_speed=vmax,
            segments=index.segments,
            decel=decel,
            stop_buffer=buffer,
            brake_reach=reach,
            noise=noise,
            offset=offset,
            radius=radius,
        )

    def _asked_now(
        self, replans: Sequence[ReplanRequest], deadlocks: Sequence[Deadlock], now: float
    ) -> tuple[dict[str, ReplanRequest], list[Deadlock]]:
        """The replan requests to send now: new ones, and those still needed after
        ``replan_retry`` seconds; deadlocks are reported when their repair is sent (an
        order reversal, or a replan request going out)."""
        asked = self.state.asked
        for rid in [r for r in asked if r not in self.state.robots]:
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
        stall = self.config.stall_speed
        told = self.state.last.told.get
        still = self.state.still_since
        go = Signal.GO
        for rid, t in self.state.robots.items():
            r = t.report
            if told(rid) is go and r.speed < stall * r.max_speed:
                still.setdefault(rid, r.stamp)
            else:
                still.pop(rid, None)
        for rid in [r for r in still if r not in self.state.robots]:
            del still[rid]
        self.state.now = now

    def _watch_stops(self, occupants: frozenset[str]) -> dict[str, str]:
        """Watch every robot told STOP at the last update (``fleetlight.core.obedience``);
        the disobeying ones (not occupants: those are held as obstacles anyway), and why."""
        cfg = self.config
        if cfg.stop_grace is None:
            return {}
        told = self.state.last.told
        robots = self.state.robots
        stop = Signal.STOP
        reports = {
            rid: robots[rid].report
            for rid, s in told.items()
            if s is stop and rid in robots and rid not in occupants
        }
        decel = {rid: _decel(r, cfg) for rid, r in reports.items()}
        self.state.watches = watch_stops(
            self.state.watches,
            reports,
            told,
            decel,
            grace=cfg.reaction_time + cfg.stop_grace,
            stand_speed=cfg.stall_speed,
        )
        return {rid: w.disobeying for rid, w in self.state.watches.items() if w.disobeying}

    def _lap(self, stage: str, clock: Any, since: float) -> float:
        if clock is None:
            return 0.0
        t = float(clock())
        self.stage_times[stage] += t - since
        return t


def _decel(report: RobotReport, config: CoordinatorConfig) -> float:
    """The robot's braking deceleration: reported, else nominal speed / ``brake_time``."""
    if report.max_decel is not None:
        return report.max_decel
    return report.max_speed / config.brake_time


__all__ = ["STAGES", "Coordinator", "InvalidReport"]
